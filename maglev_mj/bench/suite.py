"""The benchmark suite: a fixed, versioned list of tasks, each a scenario every controller flies.

A task is a shipped scenario (``scenarios/<name>.toml``) with fixed overrides; a fault task is the
baseline trip with one case of the fault catalogue (:data:`maglev_mj.faults.CASES`) injected at a
fixed place. The places come from the scenario's *reference* motion (the planned profile), never
from a run, so every controller meets the fault at the same time and station:

* ``curve``: when the reference reaches the first curve's full curvature (after its entry clothoid),
* ``top_speed``: the end of the reference's acceleration.

:data:`SUITE_VERSION` changes whenever a task, an override or a place changes (a score is comparable
only within one version); :func:`resolve` gives a task's parameters and :func:`digest` the SHA-256
of their resolved form, which the bench records beside every score.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from ..params import Params, ScenarioError, load_scenario
from ..resources import resolve_scenario

__all__ = ["SUITE_VERSION", "TASKS", "BenchTask", "digest", "fault_time_s", "resolve", "select_tasks"]

#: the suite's version: bump it whenever a task, its overrides or a fault place changes
SUITE_VERSION = "1"


@dataclass(frozen=True)
class BenchTask:
    """One task: ``name``, the shipped ``scenario`` it runs, fixed ``overrides``, and for a fault task
    the catalogue ``fault_case`` (a name of :data:`maglev_mj.faults.CASES`) injected at its place."""

    name: str
    scenario: str
    description: str
    overrides: tuple[tuple[str, Any], ...] = ()
    fault_case: str | None = None


#: the suite (version :data:`SUITE_VERSION`), in report order
TASKS: tuple[BenchTask, ...] = (
    BenchTask("baseline", "baseline", "the paper's Fig. 5 trip: 9000 kg, 5 mm shim, 10 m/s over 120 m"),
    BenchTask("heavy", "mass_11500", "the heaviest vehicle, 11500 kg: the LSM lifts to hold the gap"),
    BenchTask("light", "mass_6000", "the lightest vehicle, 6000 kg: the LSM pulls down to hold the gap"),
    BenchTask("irregular", "irregular", "the baseline over an irregular guideway (German low PSD, seed 0)"),
    BenchTask("curve_limit", "elements", "the test track built from elements (50 m arc, 3 deg cant, 10 m "
              "clothoids), level, with route.curve_limits: the curve taken at its derived speed limit (7.64 m/s)",
              # level: on the scenario's 2 % grade the built-in controller itself runs into its current limit
              # holding the curve limit uphill (and fails the trip): the task is the curve, not the grade;
              # the planned trip ends at 21.2 s: 3 s more to come to rest at the end station
              (("route.curve_limits", True), ("track.vertical", []), ("sim.duration_s", 24.0))),
    BenchTask("urban_line", "urban_line", "4.5 km, 4 stations, 25 m curve, 7 % grade, 160 km/h section"),
    BenchTask("fault_drive_off_curve", "baseline", "drive 0 (left front) off where the curve's full curvature "
              "starts", fault_case="drive_off_curve"),
    BenchTask("fault_gap_sensor_stuck_curve", "baseline", "gap sensor 0 stuck at its reading where the curve's "
              "full curvature starts", fault_case="gap_sensor_stuck_curve"),
    BenchTask("fault_dc_sag_top_speed", "baseline", "the DC link sags by 30 % at the end of the acceleration",
              fault_case="dc_sag_top_speed"),
)


def select_tasks(names: str | Sequence[str] | None) -> tuple[BenchTask, ...]:
    """The tasks ``names`` lists (a comma list or a sequence; None or "all": every task), in suite order.
    An unknown name is a :class:`ScenarioError` naming it and the known ones."""
    if names is None or names == "all":
        return TASKS
    asked = [n.strip() for n in (names.split(",") if isinstance(names, str) else names) if n.strip()]
    known = {t.name for t in TASKS}
    bad = [n for n in asked if n not in known]
    if bad or not asked:
        raise ScenarioError(f"--tasks {names if isinstance(names, str) else ','.join(names)}: unknown task "
                            f"{', '.join(bad) or '(none)'}; tasks: {', '.join(t.name for t in TASKS)}")
    return tuple(t for t in TASKS if t.name in asked)


def fault_time_s(params: Params, where: str) -> float:
    """The time, s, of the place ``where`` (``curve`` or ``top_speed``) in ``params``' reference motion."""
    from ..control.profile import Profile
    from ..track import Alignment

    profile = Profile.from_params(params)
    if where == "top_speed":
        return float(profile.start_time_s + profile.accel_time_s)
    if where == "curve":
        curves = Alignment.from_params(params.track).curves()
        if not curves:
            raise ScenarioError(f"{params.name}: no curve for a fault at the curve")
        station = curves[0][0] + curves[0][4]  # from_m + entry clothoid
        lo, hi = profile.start_time_s, profile.end_time_s
        for _ in range(60):  # the reference station is monotone in time: bisect to ~1e-15 of the trip
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if profile.sample(mid)[0] < station else (lo, mid)
        return float(hi)
    raise ValueError(f"fault place {where!r}: the bench knows curve and top_speed")


def resolve(task: BenchTask, overrides: Mapping[str, Any] | None = None) -> Params:
    """The parameters of ``task``: its scenario, its overrides, the fault at its place, then ``overrides``
    (the user's ``--set``, e.g. a shorter ``sim.duration_s`` for a quick check; such a bench is not the
    official suite and says so)."""
    from ..faults import CASES
    from ..faults.catalogue import case_overrides

    params = load_scenario(resolve_scenario(task.scenario), dict(task.overrides) or None)
    if task.fault_case is not None:
        case = next(c for c in CASES if c.name == task.fault_case)
        params = params.replace(case_overrides(case, params, fault_time_s(params, case.where)),
                                source=f"bench task {task.name}")
    if overrides:
        params = params.replace(dict(overrides), source=f"bench task {task.name} with --set")
    return params


def digest(params: Params) -> str:
    """SHA-256 (hex) of the resolved parameters (``Params.to_dict()``, JSON with sorted keys)."""
    text = json.dumps(params.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()
