"""The simulations the validation needs: :class:`RunSpec` (what to run), :func:`plan` (the
list), :func:`execute` (one, in this process), :func:`compute_runs` (all, on a process pool),
:class:`RunData` (what a run returns) and :func:`reported_numbers` (the per-run numbers the
report prints, from the summary: :mod:`maglev_mj.metrics` defines them)."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .core import SCENARIOS

@dataclass(frozen=True)
class RunSpec:
    """One simulation (or test-stand table) the items need.

    ``scenario``: file name in ``scenarios/``; ``overrides``: dotted-key overrides (sorted
    pairs); ``keep``: channel-name prefixes returned to the caller (``None``: all).
    """

    key: str
    scenario: str
    overrides: tuple[tuple[str, Any], ...] = ()
    keep: tuple[str, ...] | None = None

    def params(self):
        from ..params import load_scenario

        return load_scenario(SCENARIOS / self.scenario, dict(self.overrides))

    def cost(self) -> float:
        """Relative wall-time estimate (for scheduling the longest first)."""
        p = self.params()
        if p.scenario.mode != "run":
            return 1.0
        return p.sim.duration_s * p.inverter.pwm_hz / 5000.0 * (1.0 + 0.4 * (p.sim.physics_substeps - 1))


@dataclass
class RunData:
    """What a run returns: parameters, channels (the ``keep`` subset), summary, energies.

    ``table``: the rows of a test-stand run (else ``None``); ``energy``: the simulation's
    integrated ``energy_in_j``, ``copper_loss_j``, ``airgap_j`` (J) and ``stored_j`` (magnetic
    energy left in the windings at the end); ``wall_s``: wall time of the whole job.
    """

    key: str
    params: Any
    channels: dict[str, np.ndarray]
    summary: dict
    completed: bool
    reason: str | None
    energy: dict[str, float]
    table: list[dict] | None
    wall_s: float

    def result(self):
        """A :class:`maglev_mj.results.Result` of this run (for :mod:`maglev_mj.plots`)."""
        from ..results import Result

        return Result(params=self.params, channels=self.channels, summary=self.summary)


#: Channels kept from the sweep-like runs (speed scan, masses, convergence): enough for their items.
SMALL_KEEP = ("time_s", "station_m", "speed_m_s", "speed_ref_m_s", "levitated", "lev_gap_mean_m", "lsm_gap_mean_m",
              "lateral_mean_m", "current_pu", "lift_", "thrust_n", "drag_n", "power_w", "wheel_force_n/guidance",
              "lateral_m/")

#: Maximum speeds of the curve-speed search (10 m/s is the baseline itself).
SCAN_SPEEDS = (2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0)
SCAN_SPEEDS_QUICK = (2.0, 3.0)
MASSES = (6000.0, 7500.0, 9000.0, 10250.0, 11500.0)
MASSES_QUICK = (6000.0, 9000.0, 11500.0)
SUBSTEPS = (1, 2, 4)
PWM_HZ = (2500.0, 5000.0, 10000.0)
#: Current-loop bandwidth of the PWM series: the largest the slowest rate allows (pwm >= 10 x bandwidth).
PWM_SERIES_BANDWIDTH_HZ = 250.0
#: Duration of the convergence runs in quick mode: through lift-off into the cruise, before the curve (8 s).
QUICK_CONVERGENCE_S = 7.6
STRAIGHT = (("track.arc_length_m", 0.0), ("track.straight_in_m", 60.0), ("track.straight_out_m", 60.0))
#: Straight the scan runs keep before the curve (after reaching v_max) and after it.
SCAN_MARGIN_M = 8.0


def _ov(**kw) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted((k.replace("__", "."), v) for k, v in kw.items()))


def scan_overrides(v_max: float) -> tuple[tuple[str, Any], ...]:
    """Overrides of a curve-speed-search run at maximum speed ``v_max`` (m/s).

    The vehicle starts as close to the curve as lets it reach ``v_max`` ``SCAN_MARGIN_M``
    before the curve, and the run ends once it is ``SCAN_MARGIN_M`` past the curve (0.5 s later):
    the straights before and after are the baseline's, the time on them is not simulated.
    """
    from ..control.profile import Profile
    from ..params import load_scenario

    base = load_scenario(SCENARIOS / "baseline.toml", {"profile.v_max_m_s": v_max})
    pr, tr = base.profile, base.track
    a, j = pr.a_max_m_s2, pr.jerk_m_s3
    t_acc = v_max / a + a / j if v_max >= a * a / j else 2.0 * math.sqrt(v_max / j)
    reach = v_max * t_acc / 2.0
    start = max(pr.start_station_m, round(tr.straight_in_m - reach - SCAN_MARGIN_M, 1))
    p = base.replace({"profile.start_station_m": start})
    prof = Profile.from_params(p)
    t = np.arange(0.0, prof.end_time_s, 0.01)
    s, _, _, _ = prof.sample_array(t)
    exit_station = tr.straight_in_m + tr.arc_length_m + SCAN_MARGIN_M
    t_exit = float(t[np.searchsorted(s, exit_station)]) if s[-1] > exit_station else prof.end_time_s
    duration = round(min(t_exit + 0.5, prof.end_time_s + 1.0), 2)
    return _ov(profile__v_max_m_s=v_max, profile__start_station_m=start, sim__duration_s=duration)


def plan(quick: bool = False) -> list[RunSpec]:
    """The runs of the validation (``quick``: fewer speeds, masses and convergence points)."""
    specs = [
        RunSpec("static_lift", "static_lift.toml"),
        RunSpec("locked_rotor", "locked_rotor.toml"),
        RunSpec("baseline", "baseline.toml"),
        RunSpec("missing_pulses", "missing_pulses.toml"),
        RunSpec("straight", "baseline.toml", STRAIGHT),
    ]
    for v in (SCAN_SPEEDS_QUICK if quick else SCAN_SPEEDS):
        specs.append(RunSpec(f"scan_{v:g}", "baseline.toml", scan_overrides(v), SMALL_KEEP))
    for m in (MASSES_QUICK if quick else MASSES):
        if m != 9000.0:
            specs.append(RunSpec(f"mass_{m:g}", "baseline.toml", _ov(vehicle__mass_kg=m), SMALL_KEEP))
    short = _ov(sim__duration_s=QUICK_CONVERGENCE_S) if quick else ()
    for n in (SUBSTEPS[:2] if quick else SUBSTEPS):
        if n != 1 or quick:  # the full series' first point is the baseline itself
            specs.append(RunSpec(f"substeps_{n}", "baseline.toml",
                                 tuple(sorted(short + _ov(sim__physics_substeps=n))), SMALL_KEEP))
    for f in (PWM_HZ[1:] if quick else PWM_HZ):
        specs.append(RunSpec(f"pwm_{f:g}", "baseline.toml",
                             tuple(sorted(short + _ov(inverter__pwm_hz=f,
                                                      controller__current_bandwidth_hz=PWM_SERIES_BANDWIDTH_HZ))),
                             SMALL_KEEP))
    return specs


def check_one_vehicle(params) -> None:
    """A one-line :class:`~maglev_mj.errors.ScenarioError` for a train (``train.cars > 1``) or a line
    (``line.trains > 1``): the validation compares one vehicle against the paper, whose figures are of the single
    test vehicle (a train runs with ``maglev run`` and sweeps with ``maglev sweep``)."""
    from ..errors import ScenarioError

    for key, n, what in (("train.cars", params.train.cars, "a train"), ("line.trains", params.line.trains, "a line")):
        if n > 1:
            raise ScenarioError(f"{params.source}: {key} = {n}: the validation compares one vehicle against the "
                                f"paper's figures, which are of the single test vehicle, not {what} (maglev run "
                                "runs it)")


def execute(spec: RunSpec) -> RunData:
    """Run one :class:`RunSpec` in this process."""
    from ..results import summarize

    wall0 = time.perf_counter()
    params = spec.params()
    check_one_vehicle(params)
    mode = params.scenario.mode
    table = None
    energy: dict[str, float] = {}
    if mode == "static_lift":
        from ..test_stand import static_lift_table

        table = static_lift_table(params)
        channels, completed, reason, summary = {}, True, None, {"completed": True}
    elif mode == "locked_rotor":
        from ..test_stand import locked_rotor_table

        table, channels = locked_rotor_table(params)
        completed, reason, summary = True, None, {"completed": True}
    else:
        from ..sim import Simulation

        sim = Simulation(params)
        channels, completed, reason = sim.run()
        energy = dict(sim.energy)
        energy["stored_j"] = float(sum(lsm.stored_energy_j() for lsm in sim.lsm))
        summary = summarize(params, channels, completed=completed, reason=reason, wall_time_s=sim.wall_time_s,
                            extra={"energy": dict(sim.energy)})
        if spec.keep is not None:
            channels = {k: v for k, v in channels.items() if k.startswith(spec.keep)}
    return RunData(key=spec.key, params=params, channels=channels, summary=summary, completed=completed,
                   reason=reason, energy=energy, table=table, wall_s=time.perf_counter() - wall0)


#: what a fork server imports once for every worker
_PRELOAD = ("maglev_mj.validate.runs", "maglev_mj.sim", "maglev_mj.results")


def forks() -> bool:
    """Whether the workers are forked from this process (Linux): after :func:`warm_up` here they
    inherit the compiled loop; elsewhere a fork server (or spawn) loads it once per worker."""
    import multiprocessing as mp

    return sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods()


def warm_up() -> float:
    """Compile the simulation loop in this process (one PWM period of the baseline); returns the wall time.

    Every process compiles the loop once, or loads it from numba's cache, which is keyed by the
    package's sources (after any edit the next process compiles again, about a minute); worker
    processes forked afterwards inherit it.
    """
    from ..params import load_scenario
    from ..sim import Simulation

    wall0 = time.perf_counter()
    p = load_scenario(SCENARIOS / "baseline.toml")
    Simulation(p.replace({"sim.duration_s": p.pwm_period_s})).run()
    return time.perf_counter() - wall0


def compute_runs(specs: Sequence[RunSpec], *, workers: int = 2,
                 progress: Callable[[int, int, RunData], None] | None = None,
                 warm: bool = True) -> dict[str, RunData]:
    """Run every spec; ``workers`` processes (1: in this process). Returns key -> :class:`RunData`.

    The simulation loop is compiled (or loaded from the cache) once per process; on Linux it is
    done here (:func:`warm_up`, unless ``warm`` is false: already done) and the workers are
    forked after it, so they inherit it. The runs are independent and scheduled longest first.
    ``progress(done, total, run)`` is called after each.
    """
    specs = list(specs)
    keys = [s.key for s in specs]
    if len(set(keys)) != len(keys):
        raise ValueError(f"duplicate run keys: {keys}")
    order = sorted(specs, key=lambda s: -s.cost())
    out: dict[str, RunData] = {}
    if workers <= 1 or len(specs) <= 1:
        for s in order:
            out[s.key] = execute(s)
            if progress is not None:
                progress(len(out), len(specs), out[s.key])
    else:
        from ..pool import Pool

        fork = forks()
        if fork and warm:
            warm_up()
        with Pool(min(workers, len(specs)), start_method="fork" if fork else None, preload=_PRELOAD,
                  name="validation run") as pool:
            for done in pool.imap_unordered(execute, order):
                if done.failure is not None:
                    raise RuntimeError(f"{done.item.key}: {done.failure.error}")
                out[done.value.key] = done.value
                if progress is not None:
                    progress(len(out), len(specs), done.value)
    return {k: out[k] for k in keys}


#: The per-run numbers of the report, summary keys (:mod:`maglev_mj.metrics` defines each).
REPORTED = ("liftoff_speed_m_s", "touchdown_speed_m_s", "peak_current_pu", "peak_current_speed_m_s",
            "time_above_rated_current_s", "guidance_wheel_contact_time_s", "max_lateral_displacement_m",
            "final_station_m", "trip_completed")


def reported_numbers(run: RunData) -> dict[str, Any]:
    """The numbers the report gives for ``run`` (:data:`REPORTED`): its summary's, never a second definition."""
    return {k: run.summary.get(k) for k in REPORTED}
