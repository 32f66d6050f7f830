"""Running the cases of a sweep: keys, resume, warm workers, failure capture, the pool.

**Keys and resume.** A case's key is the first 16 hex digits of the SHA-256 of the JSON (sorted
keys) of its resolved parameters (``Params.to_dict()``) and ``maglev_mj.ENGINE_VERSION`` (the
release and a digest of the engine sources). A case whose ``cases/<key>/summary.json`` exists
with the same parameters (and, unless ``summaries_only``, its ``channels.parquet``) is reused,
not run again. A case that raised is not stored as a result (only ``cases/<key>/error.txt``,
the traceback) and is run again next time; a run that stopped early is a result and is reused.

**Workers.** Cases run on one :class:`maglev_mj.pool.Pool`, started once per sweep: forkserver
processes that import the simulator once (:func:`preload`), each given the base scenario and the
run function once, in its initializer. A worker keeps its compiled simulation loop and the last
few compiled MuJoCo models (:data:`MODEL_CACHE`, by :func:`maglev_mj.model.structure_key`): a
case that changes only masses or the suspension edits a kept model in place
(:func:`maglev_mj.model.edit_model`); one that changes geometry (shim, track ...) reuses the
model of its geometry if kept, else builds it. Each local worker writes its case directory
itself; on a Dask cluster the worker returns the files and the client writes them.

**Trains.** A case with ``train.cars > 1`` runs the train as ``maglev run`` does
(:func:`maglev_mj.train.run_train`), each car on a kept model of that car's own parameters (a car's
structure key holds ``train.cars`` and its start, so no car ever gets a one-car model or another
car's; the worker keeps at least a whole train's models). Its case directory holds the train's
summary and channels as a single vehicle's does. Lines (``line.trains > 1``) are refused up front
(:data:`LINE_REFUSED`), as is a train that does not fit its scenario.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import shutil
import tempfile
import time
import traceback
from collections import OrderedDict
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..params import Params, ScenarioError, value_at
from ..pool import Pool, one_line
from ..atomic import atomic_directory
from ..results import json_ready
from .grid import Axis, fmt, make_cases
from .outcomes import CaseOutcome, status_of

__all__ = ["Case", "LINE_REFUSED", "Task", "case_key", "check_sweepable", "default_run", "open_pool", "outcome",
           "resolve_cases", "run_cases", "split_cached"]

SUMMARY_FILE = "summary.json"
CHANNELS_FILE = "channels.parquet"
ERROR_FILE = "error.txt"
#: How long to try to reach a Dask scheduler before giving up, s.
CONNECT_TIMEOUT_S = 10.0
#: Compiled models a worker keeps (about 2 MB each): a grid over a geometry parameter reuses them.
MODEL_CACHE = 4

RunFn = Callable[[Params], Any]  # params -> maglev_mj.results.Result


def case_key(params: Params, version: str | None = None) -> str:
    """The case key: 16 hex digits of SHA-256 over the resolved parameters and the version."""
    if version is None:
        from .. import ENGINE_VERSION as version
    text = json.dumps({"params": params.to_dict(), "maglev_mj": version}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Case:
    """One resolved case: its index, key, overrides of the base, swept values (resolved), parameters."""

    index: int
    key: str
    overrides: dict
    values: dict
    params: Params


#: why a sweep refuses a line (``line.trains > 1``)
LINE_REFUSED = ("sweeps run single vehicles and trains (train.cars), not lines: run a line with maglev run "
                "(--set line.trains=1 sweeps its first train alone)")


def check_sweepable(params: Params) -> None:
    """A one-line :class:`ScenarioError` if ``params`` is not a case a sweep runs: a line (``line.trains > 1``), or a
    train that does not fit its scenario (:func:`maglev_mj.train.consist.check_consist`)."""
    if params.line.trains > 1:
        raise ScenarioError(f"{params.source}: line.trains = {params.line.trains}: {LINE_REFUSED}")
    if params.train.cars > 1:
        from ..train.consist import check_consist

        check_consist(params)


def resolve_cases(base: Params, axes: Sequence[Axis], *, sample: int | None, seed: int) -> list[Case]:
    """Every case of the design, resolved up front: a value the scenario refuses, a line or a train that does
    not fit (:func:`check_sweepable`) is bad input (:class:`ScenarioError`, one line naming the case), not a
    failed case. Duplicates are dropped."""
    from .. import ENGINE_VERSION

    option = "--sample" if sample is not None else "--grid"
    keys = [a.key for a in axes]
    cases: list[Case] = []
    seen: set[str] = set()
    for overrides in make_cases(axes, sample=sample, seed=seed, base=base):
        try:
            params = base.replace(overrides, source=base.source)
            check_sweepable(params)
        except ScenarioError as exc:
            msg = str(exc).removeprefix(base.source + ": ")
            case_text = " ".join(f"{k}={fmt(v)}" for k, v in overrides.items())
            raise ScenarioError(f"{option}: case {case_text}: {msg}" if case_text else f"{base.source}: {msg}") \
                from None
        key = case_key(params, ENGINE_VERSION)
        if key in seen:
            continue
        seen.add(key)
        table = params.to_dict()
        values = {k: value_at(table, k) for k in keys}
        cases.append(Case(len(cases), key, overrides, values, params))
    return cases


@dataclass(frozen=True)
class Task:
    """What a worker needs to run a case; ``case_dir`` None: return its files instead of writing them."""

    index: int
    key: str
    overrides: dict
    summaries_only: bool
    case_plots: bool
    case_dir: str | None


def _load_cached(case_dir: Path, params: Params, summaries_only: bool) -> dict | None:
    """The stored summary of a finished case, or None if it must be run (again)."""
    try:
        summary = json.loads((case_dir / SUMMARY_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict) or "completed" not in summary:
        return None
    if summary.get("params") != json_ready(params.to_dict()):
        return None
    if str(summary.get("reason") or "").startswith("interrupted"):
        return None  # a run cut short by Ctrl-C (outside a sweep) is not a result
    if not summaries_only and not (case_dir / CHANNELS_FILE).is_file():
        return None  # full results wanted, only the summary is there
    summary.pop("params", None)
    return summary


def split_cached(cases: Sequence[Case], cases_root: Path, *, summaries_only: bool, case_plots: bool,
                 local: bool) -> tuple[list[CaseOutcome], list[Task]]:
    """(outcomes of the cases stored already, tasks for the others); ``local``: workers write the case dirs."""
    cached, tasks = [], []
    for c in cases:
        summary = _load_cached(cases_root / c.key, c.params, summaries_only)
        if summary is not None:
            cached.append(CaseOutcome(c.index, c.key, c.values, status_of(summary), summary, reused=True))
        else:
            tasks.append(Task(c.index, c.key, c.overrides, summaries_only, case_plots and not summaries_only,
                              str(cases_root / c.key) if local else None))
    return cached, tasks


def clean_stale(directory: Path) -> None:
    """Remove temporary files and directories a killed earlier sweep left behind."""
    if not directory.is_dir():
        return
    for pattern in (".*.tmp-*", ".*.old-*"):
        for p in directory.glob(pattern):
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                with contextlib.suppress(OSError):
                    p.unlink()


# --------------------------------------------------------------------------- in a worker

_MODELS: OrderedDict[str, Any] = OrderedDict()  # this worker's compiled models, by structure key, newest last


def _kept_model(params: Params, *, keep: int):
    """A compiled model of ``params``: this worker's kept model of its structure, edited for it, or a new one;
    kept (the newest of at most ``keep``)."""
    from ..model import build_model, edit_model, structure_key

    key = structure_key(params)
    model = _MODELS.pop(key, None)
    if model is None:
        model = build_model(params)
    else:
        model = edit_model(model, params)  # a vehicle of several magnet modules: a new model, built for params
    _MODELS[key] = model
    while len(_MODELS) > keep:
        _MODELS.popitem(last=False)
    return model


def default_run(params: Params):
    """Run a case on this worker's kept models (see the module docstring) -> ``Result``: a single vehicle
    (``train.cars = 1``) as :func:`maglev_mj.sim.run_scenario`, a train as :func:`maglev_mj.train.run_train` (what
    ``maglev run`` runs), each of its cars on a kept model of that car's own parameters
    (:func:`maglev_mj.train.car_params`: their structure key holds ``train.cars`` and the car's start, so a car
    of a train never gets a one-car model, nor another car's)."""
    check_sweepable(params)
    if params.train.cars > 1:
        from ..train import car_params, run_train

        n = params.train.cars
        keep = max(MODEL_CACHE, n)  # the whole train's models, or a mass grid would rebuild every car
        return run_train(params, models=[_kept_model(car_params(params, i), keep=keep) for i in range(n)])
    from ..sim import run_scenario

    return run_scenario(params, model=_kept_model(params, keep=MODEL_CACHE))


def _summary_bytes(summary: Mapping) -> bytes:
    return (json.dumps(json_ready(summary), indent=2, allow_nan=False) + "\n").encode()


def write_case_dir(target: Path, files: Mapping[str, bytes]) -> None:
    """Write ``files`` (relative path -> bytes) as the directory ``target``, atomically, replacing it."""
    with atomic_directory(target, kind="run", force=True) as tmp:
        for rel, data in files.items():
            path = tmp / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)


def _case_files(result, task: Task) -> dict[str, bytes] | None:
    """Write the case's directory (``task.case_dir``) or return its files (None: written)."""
    if task.summaries_only:
        files = {SUMMARY_FILE: _summary_bytes(result.summary)}
        if task.case_dir is None:
            return files
        write_case_dir(Path(task.case_dir), files)
        return None
    from ..output import save_run  # presentation: plots only when the case keeps them

    if task.case_dir is not None:
        save_run(result, task.case_dir, force=True, plots=task.case_plots)
        return None
    with tempfile.TemporaryDirectory(prefix="maglev-case-") as td:
        save_run(result, Path(td) / "case", plots=task.case_plots)
        root = Path(td) / "case"
        return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def execute(base: Params, task: Task, run: RunFn) -> dict:
    """Run one case (in a worker): resolve, simulate, write or pack its files.

    Returns ``{"summary", "wall_s", "cpu_s"}`` and, when ``task.case_dir`` is None, ``"files"``;
    or ``{"error", "traceback", "wall_s", "cpu_s"}`` if anything raised.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        params = base.replace(task.overrides, source=base.source)
        key = case_key(params)
        if key != task.key:
            from .. import ENGINE_VERSION

            raise RuntimeError(f"the worker resolved this case to key {key}, not {task.key}: "
                               f"is maglev_mj {ENGINE_VERSION} on the worker the client's version?")
        result = run(params)
        out: dict[str, Any] = {"files": _case_files(result, task)}
        summary = dict(result.summary)
        summary.pop("params", None)
        out["summary"] = summary
    except Exception as exc:
        out = {"error": one_line(f"{type(exc).__name__}: {exc}"), "traceback": traceback.format_exc()}
    out.update(wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0)
    return out


_WORKER: dict[str, Any] = {}


def _init_worker(base: Params, run: RunFn) -> None:
    _WORKER["base"], _WORKER["run"] = base, run


#: queued after the last case when the sweep plots are drawn on the workers: a worker with no case
#: left loads matplotlib and its fonts (half a second) while the others finish, not after them
WARM_PLOTS = "warm-plots"


def _run_task(task: Task | str) -> dict | None:
    if task == WARM_PLOTS:
        from .plots import warm_up

        warm_up()
        return None
    return execute(_WORKER["base"], task, _WORKER["run"])


# --------------------------------------------------------------------------- in the client


def preload(*, full: bool) -> tuple[str, ...]:
    """Modules the fork server imports once for every worker: the simulator, the summary's
    ride-comfort filters (scipy.signal takes a second to import), the compiled loop
    (:mod:`maglev_mj.sweep.warm`); with full results the Parquet writer and matplotlib for the
    case plots."""
    mods = ("maglev_mj.sim", "maglev_mj.results", "maglev_mj.comfort", "maglev_mj.sweep.engine",
            "maglev_mj.sweep.warm")
    return mods + (("maglev_mj.plots", "pyarrow.parquet") if full else ())


def dask_client(scheduler) -> tuple[Any, bool]:
    """``(client, owned)`` for a scheduler address or a ``distributed.Client`` (owned: close it after)."""
    try:
        from distributed import Client
    except ImportError:
        raise ScenarioError(f"--scheduler {scheduler}: needs Dask distributed: pip install 'maglev_mj[cluster]'") \
            from None
    if isinstance(scheduler, Client):
        return scheduler, False
    try:
        return Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s", set_as_default=False), True
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ScenarioError(f"--scheduler {scheduler}: cannot connect: {one_line(exc, 200)}") from None


def open_pool(base: Params, run: RunFn, *, workers: int, client: Any = None, full: bool) -> Pool:
    """The sweep's pool: ``workers`` local processes (or ``client``'s cluster), each holding ``base`` and ``run``."""
    return Pool(workers, initializer=_init_worker, initargs=(base, run), preload=preload(full=full), client=client,
                name="case")


def run_cases(pool: Pool, tasks: Sequence[Task], *, poll_s: float = 0.25,
              warm_plots: bool = False) -> Iterator[tuple[Task, dict] | None]:
    """``(task, what the worker returned)`` as cases finish; None when nothing did for ``poll_s``.
    ``warm_plots``: the sweep plots will be drawn on these workers (see :data:`WARM_PLOTS`)."""
    items = [*tasks, *[WARM_PLOTS] * (pool.workers if warm_plots else 0)]
    for done in pool.imap_unordered(_run_task, items, poll_s=poll_s):
        if done is None:
            yield None
        elif isinstance(done.item, str):
            continue  # a warm-up: nothing to record, not even its failure
        elif done.failure is not None:
            yield done.item, {"error": done.failure.error, "traceback": done.failure.traceback}
        else:
            yield done.item, done.value


def outcome(task: Task, raw: Mapping, values: dict, cases_root: Path) -> CaseOutcome:
    """Turn what a worker returned into a :class:`CaseOutcome`; write what it handed back."""
    wall, cpu = float(raw.get("wall_s") or 0.0), float(raw.get("cpu_s") or 0.0)
    target = cases_root / task.key
    if "error" not in raw and raw.get("files") is not None:
        try:
            write_case_dir(target, raw["files"])
        except Exception as exc:
            raw = {"error": one_line(f"cannot write {target}: {type(exc).__name__}: {exc}"),
                   "traceback": traceback.format_exc()}
    if "error" in raw:
        error = raw["error"]
        with contextlib.suppress(OSError):  # the traceback, for the engineer; not a result
            write_case_dir(target, {ERROR_FILE: (raw.get("traceback") or error).encode()})
        return CaseOutcome(task.index, task.key, values, "failed", {"completed": False, "reason": error},
                           wall_s=wall, error=raw.get("traceback") or error, cpu_s=cpu)
    summary = raw["summary"]
    return CaseOutcome(task.index, task.key, values, status_of(summary), summary, wall_s=wall, cpu_s=cpu)
