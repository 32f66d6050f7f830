"""Running the bench: every controller on every task, on the process pool, then its directory.

::

    out/bench.parquet, out/bench.csv   a row per (controller, task): score, quality, each metric and
                                       its sub-score, the trip verdict, times, the task's digest
    out/bench.json                     suite version, tasks (scenario, overrides, fault time, digest,
                                       seeds), controllers (spec, file SHA-256), --set overrides, package
                                       versions, the scoring (weights, halves, reasons), overall scores
    out/bench.png                      the controllers compared: a score per task and overall
    out/cases/<controller>/<task>.json each case's run summary (what its scores were computed from)
    out/.maglev_mj                     the marker (kind "bench", maglev_mj.atomic)

The directory is written atomically once every case finished -- or, on Ctrl-C, with the cases that
finished (``"interrupted": true`` in bench.json; the rest are absent from the table).
"""

from __future__ import annotations

import hashlib
import json
import platform
import re
import sys
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..params import Params, ScenarioError
from .scoring import COMPLETED_FLOOR, FAILED_CEILING, METRICS, metric_scores, overall_score, quality, task_score
from .suite import SUITE_VERSION, TASKS, BenchTask, digest, resolve

__all__ = ["BUILTIN", "BenchResult", "ControllerSpec", "parse_controllers", "run_bench", "write_bench",
           "TABLE_FILE", "CSV_FILE", "SPEC_FILE", "PLOT_FILE", "CASES_DIR"]

TABLE_FILE, CSV_FILE, SPEC_FILE, PLOT_FILE, CASES_DIR = "bench.parquet", "bench.csv", "bench.json", "bench.png", "cases"
#: the spec of the built-in vector controller (it runs compiled)
BUILTIN = "builtin"
_LABEL = re.compile(r"^[A-Za-z0-9_.+-]{1,64}$")
#: packages whose versions the bench records
_PACKAGES = ("maglev_mj", "mujoco", "numpy", "numba", "scipy", "control", "pyarrow", "torch", "stable_baselines3")


@dataclass(frozen=True)
class ControllerSpec:
    """A benched controller: its ``label`` (a file-name-safe word) and ``spec`` (:data:`BUILTIN`, or
    ``FILE.py:ClassName`` / ``package.module:ClassName`` as ``maglev run --controller`` takes)."""

    label: str
    spec: str

    @property
    def builtin(self) -> bool:
        return self.spec == BUILTIN


def parse_controllers(items: Sequence[str] | None) -> list[ControllerSpec]:
    """``[LABEL=]SPEC`` items (default: the built-in alone) -> specs; the label defaults to the class
    name (``builtin`` for the built-in). A bad item or a repeated label is a one-line ScenarioError."""
    specs: list[ControllerSpec] = []
    for item in items or [BUILTIN]:
        label, sep, spec = item.partition("=")
        if not sep:
            label, spec = "", item
        spec = spec.strip()
        if not spec:
            raise ScenarioError(f"--controller {item}: expected [LABEL=]SPEC, SPEC {BUILTIN} or FILE.py:ClassName "
                                "or package.module:ClassName")
        if not label:
            label = BUILTIN if spec == BUILTIN else spec.rpartition(":")[2]
        if not _LABEL.match(label):
            raise ScenarioError(f"--controller {item}: label {label!r} must be 1-64 letters, digits or _.+-")
        if any(s.label == label for s in specs):
            raise ScenarioError(f"--controller {item}: label {label!r} given twice; name them LABEL=SPEC")
        specs.append(ControllerSpec(label, spec))
    return specs


def check_controllers(specs: Sequence[ControllerSpec], params: Params) -> None:
    """Load and construct every non-built-in controller once for ``params`` here, so that a bad spec is
    one line before any run (:func:`maglev_mj.control.loading.load_controller`)."""
    from ..control.loading import load_controller

    for s in specs:
        if not s.builtin:
            load_controller(s.spec, params)


class _ZeroVolts:
    """A Python controller commanding 0 V on every drive: :func:`warm_loops` runs the Python engine with it."""

    def __init__(self, n_drives: int):
        self._zeros = np.zeros(n_drives)

    def reset(self, params: Params) -> None:
        pass

    def step(self, readings):
        from ..control import Command

        return Command(self._zeros.copy(), self._zeros.copy())


def warm_loops(specs: Sequence[ControllerSpec], params: Params) -> None:
    """One PWM period of ``params`` here in each loop the controllers in ``specs`` run in: the compiled loop
    (the built-in), the compiled user loop (a compiled controller, run itself), the Python engine (with
    :class:`_ZeroVolts`: a user's Python controller, which may start threads, e.g. torch's, is not stepped
    before the fork). Each loop is then compiled, or loaded from numba's cache, once, in this process, and
    the workers forked after it inherit it; otherwise every worker compiles the loops itself, side by side
    on a fresh install (about a minute of CPU per loop and worker)."""
    from ..control.compiled import is_compiled
    from ..control.loading import load_controller
    from ..sim import Simulation
    from ..vehicle_design import DriveLayout

    one = params.replace({"sim.duration_s": params.pwm_period_s})
    python = False
    for s in specs:
        ctrl = None if s.builtin else load_controller(s.spec, one)
        if ctrl is None or is_compiled(ctrl):
            Simulation(one, controller=ctrl).run()
        else:
            python = True
    if python:
        Simulation(one, controller=_ZeroVolts(DriveLayout.from_params(one).n_drives), engine="python").run()


def _file_sha256(spec: str) -> str | None:
    where = spec.rpartition(":")[0]
    path = Path(where)
    if where.endswith(".py") and path.is_file():
        return hashlib.sha256(path.read_bytes()).hexdigest()
    return None


def versions() -> dict[str, str | None]:
    """The versions of Python, the engine (release and source digest) and the packages that shape a score."""
    from .. import ENGINE_VERSION

    out: dict[str, str | None] = {"python": platform.python_version(), "maglev_mj_engine": ENGINE_VERSION}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name.replace("_", "-"))
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def run_case(job: tuple[str, str, str, Params]) -> dict:
    """In a worker: run task ``job = (label, spec, task, params)`` with its controller; its summary."""
    from ..control.loading import load_controller
    from ..sim import run_scenario

    label, spec, task, params = job
    controller = None if spec == BUILTIN else load_controller(spec, params)
    result = run_scenario(params, controller=controller)
    return result.summary


@dataclass
class BenchResult:
    """What a bench ran: the rows (a dict per case), the case summaries, the record of bench.json."""

    rows: list[dict]
    summaries: dict[tuple[str, str], dict]
    record: dict
    interrupted: bool = False
    failures: list[str] = field(default_factory=list)


def _row(label: str, spec: str, task: BenchTask, params: Params, summary: Mapping[str, Any] | None,
         error: str | None) -> dict:
    row: dict[str, Any] = {"controller": label, "task": task.name, "suite_version": SUITE_VERSION}
    s = summary or {}
    subs = metric_scores(s)
    row["score"] = task_score(s) if summary is not None else 0.0
    row["quality"] = quality(s) if summary is not None else 0.0
    row["trip_completed"] = s.get("trip_completed") is True
    row["completed"] = s.get("completed") is True
    row["reason"] = error or s.get("trip_reason") or s.get("reason")
    for m in METRICS:
        v = s.get(m.key)
        row[m.key] = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None
        row[f"{m.key}_score"] = subs[m.key]
    for key in ("sim_time_s", "wall_time_s", "real_time_factor"):
        row[key] = s.get(key)
    row["controller_class"], row["engine"] = s.get("controller"), s.get("engine")  # what closed the loop
    row["spec"] = spec
    row["digest"] = digest(params)
    return row


def _task_record(task: BenchTask, params: Params) -> dict:
    from ..faults import CASES

    fault_time = None
    if task.fault_case is not None:  # the case's [faults] time key, as resolve() set it
        case = next(c for c in CASES if c.name == task.fault_case)
        fault_time = getattr(params.faults, case.time_key.partition(".")[2])
    return {"name": task.name, "scenario": task.scenario, "description": task.description,
            "overrides": dict(task.overrides), "fault_case": task.fault_case, "fault_time_s": fault_time,
            "digest": digest(params), "duration_s": params.sim.duration_s,
            "seeds": {"track.irregularity.seed": params.track.irregularity.seed
                      if params.track.irregularity.enabled else None, "sim.seed": params.sim.seed}}


def _expected_wall_s(spec: ControllerSpec, params: Params) -> float:
    # longest first keeps both workers busy to the end: a Python controller runs ~20x slower
    return params.sim.duration_s * (1.0 if spec.builtin else 20.0)


def run_bench(controllers: Sequence[ControllerSpec], tasks: Sequence[BenchTask] = TASKS, *,
              overrides: Mapping[str, Any] | None = None, workers: int = 2,
              progress: Callable[[dict], None] | None = None) -> BenchResult:
    """Every controller on every task, ``workers`` cases at a time (0: here, in order).

    A case that raised is a row scoring 0 with its error as ``reason``. Ctrl-C stops the runs and
    returns what finished (``interrupted``). ``progress(row)`` after each case.
    """
    from ..pool import Pool
    from ..sim import Simulation
    from ..validate.runs import forks

    t0 = time.perf_counter()
    resolved = {t.name: resolve(t, overrides) for t in tasks}
    check_controllers(controllers, resolved[tasks[0].name])
    if forks():  # each controller's loop compiled (or loaded) here, once: the forked workers inherit it
        warm_loops(controllers, resolved[tasks[0].name])
    elif any(c.builtin for c in controllers):
        Simulation(resolved[tasks[0].name])
    jobs = [(c.label, c.spec, t.name, resolved[t.name]) for c in controllers for t in tasks]
    by_label = {c.label: c for c in controllers}
    jobs.sort(key=lambda j: -_expected_wall_s(by_label[j[0]], j[3]))
    task_of = {t.name: t for t in tasks}
    rows: dict[tuple[str, str], dict] = {}
    summaries: dict[tuple[str, str], dict] = {}
    failures: list[str] = []
    interrupted = False
    pool = Pool(min(workers, len(jobs)) if workers > 0 else 0, start_method="fork" if forks() else None,
                preload=("maglev_mj.sim", "maglev_mj.bench.run"), name="bench case")
    try:
        with pool:
            for done in pool.imap_unordered(run_case, jobs):
                label, spec, name, params = done.item
                error = None
                if done.failure is not None:
                    error = f"case failed: {done.failure.error}"
                    failures.append(f"{label} {name}: {done.failure.error}")
                else:
                    summaries[(label, name)] = done.value
                row = _row(label, spec, task_of[name], params, done.value if error is None else None, error)
                rows[(label, name)] = row
                if progress is not None:
                    progress(row)
    except KeyboardInterrupt:
        interrupted = True
    order = [(c.label, t.name) for c in controllers for t in tasks]
    table = [rows[k] for k in order if k in rows]
    overall = {}
    for c in controllers:
        mine = [r["score"] for r in table if r["controller"] == c.label]
        overall[c.label] = overall_score(mine) if len(mine) == len(tasks) else None
    for r in table:
        r["overall_score"] = overall[r["controller"]]
    record = {
        "suite_version": SUITE_VERSION,
        "official": not overrides and [t.name for t in tasks] == [t.name for t in TASKS],
        "interrupted": interrupted,
        "tasks": [_task_record(t, resolved[t.name]) for t in tasks],
        "controllers": [{"label": c.label, "spec": c.spec, "file_sha256": _file_sha256(c.spec)} for c in controllers],
        "overrides": dict(overrides or {}),
        "versions": versions(),
        "scoring": {"completed_floor": COMPLETED_FLOOR, "failed_ceiling": FAILED_CEILING,
                    "metrics": [{"key": m.key, "weight": m.weight, "half": m.half,
                                 "larger_is_better": m.larger_is_better, "why": m.why} for m in METRICS],
                    "overall": "mean of the task scores"},
        "overall": overall,
        "failures": failures,
        "wall_time_s": time.perf_counter() - t0,
        "command": " ".join(sys.argv),
    }
    return BenchResult(table, summaries, record, interrupted, failures)


def write_table(rows: Sequence[Mapping], out: Path) -> tuple[Path, Path]:
    """``out/bench.parquet`` and ``out/bench.csv``, each written atomically."""
    from ..atomic import write_rows

    return write_rows(rows, out / TABLE_FILE, out / CSV_FILE)


def write_bench(result: BenchResult, out: str | Path, *, force: bool = False) -> Path:
    """The bench directory ``out`` (module docstring), atomically, under the ``bench`` marker."""
    from ..atomic import atomic_directory
    from ..results import json_ready
    from .plots import bench_figure

    out = Path(out)
    with atomic_directory(out, kind="bench", force=force) as tmp:
        if result.rows:
            write_table(result.rows, tmp)
        (tmp / SPEC_FILE).write_text(json.dumps(json_ready(result.record), indent=2) + "\n", encoding="utf-8")
        bench_figure(result.rows, tmp / PLOT_FILE, title=f"maglev bench, suite v{SUITE_VERSION}"
                     + ("" if result.record.get("official") else " (not the official suite: subset or --set)")
                     + (" -- interrupted" if result.interrupted else ""))
        for (label, name), summary in result.summaries.items():
            d = tmp / CASES_DIR / label
            d.mkdir(parents=True, exist_ok=True)
            (d / f"{name}.json").write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    return out
