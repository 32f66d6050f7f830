""":func:`sweep`: the design, the cases on the pool, the table and the plots, in that order."""

from __future__ import annotations

import contextlib
import hashlib
import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..params import Params, ScenarioError, load_scenario
from ..pool import default_workers
from ..atomic import MARKER_FILE, OutputRefused, atomic_file, claim_directory, results_kind, write_marker
from ..guards import check_run_resources
from ..results import json_ready
from . import engine, grid as _grid, plots as sweep_plots, tables
from .outcomes import CASES_DIR, PLOTS_DIR, CaseOutcome, SweepCounts, SweepInterrupted, SweepResult
from .progress import SweepProgress

__all__ = ["sweep"]

SPEC_FILE = "sweep.json"
Progress = Callable[[CaseOutcome, SweepCounts], None]


def _base(scenario: str | Path | Params, overrides: Mapping[str, Any] | None) -> Params:
    if isinstance(scenario, Params):
        return scenario.replace(dict(overrides), source=scenario.source) if overrides else scenario
    return load_scenario(scenario, overrides)


def _base_with(scenario: str | Path | Params, overrides: Mapping[str, Any] | None, axes) -> Params:
    """The sweep's base: ``scenario`` with ``overrides``; where that alone is refused only for want of a swept key's
    value (``--set wayside.substation_overload_trip=true`` needs the rating a ``--grid wayside.substation_rating_w``
    gives), with the first value of every axis too: every case replaces them with its own, and is checked with them.
    A base that no axis value makes valid is refused with its own one-line error."""
    try:
        return _base(scenario, overrides)
    except ScenarioError as refused:
        if not axes:
            raise
        try:
            return _base(scenario, {**dict(overrides or {}), **{a.key: a.values[0] for a in axes}})
        except ScenarioError:
            raise refused from None


def _check_engine(workers: int | None, scheduler: Any) -> None:
    if scheduler is not None and workers is not None:
        raise ScenarioError(f"--workers {workers}: not with --scheduler (the cluster has its own workers)")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ScenarioError(f"--workers {workers}: expected a number of processes >= 1")


def _check_run(run: engine.RunFn) -> None:
    import pickle

    try:
        pickle.dumps(run)
    except Exception as exc:
        raise TypeError(f"run={run!r} must be picklable for the process pool (a module-level function, "
                        f"or a functools.partial of one): {exc}") from None


def _sweep_dir(out: str | Path | None, base: Params, cases: Sequence[engine.Case]) -> Path:
    """The sweep directory, created with its marker file, with what a killed earlier sweep left half-written removed.

    A sweep writes into its directory case by case and resumes there, so ``out`` must be absent,
    empty or a sweep directory maglev_mj wrote (:func:`maglev_mj.atomic.claim_directory`); a file,
    a directory of the user's or one of another kind is refused (one line), never written into.
    """
    digest = hashlib.sha256(",".join(sorted(c.key for c in cases)).encode()).hexdigest()[:8]
    out = Path(out) if out is not None else Path("runs") / f"sweep-{base.name}-{digest}"
    try:
        claim_directory(out, kind="sweep", force=True)  # its own sweep directory: resumed
    except OutputRefused as exc:
        raise ScenarioError(f"--out {exc}") from None
    try:
        (out / CASES_DIR).mkdir(parents=True, exist_ok=True)
        if results_kind(out) is None or not (out / MARKER_FILE).is_file():
            write_marker(out, "sweep")
    except OSError as exc:
        raise ScenarioError(f"--out {out}: cannot create the sweep directory: {exc.strerror or exc}") from None
    for d in (out / CASES_DIR, out, out / PLOTS_DIR):
        engine.clean_stale(d)
    return out


def _write_spec(out: Path, base: Params, overrides, axes, cases, *, sample, seed, summaries_only) -> dict:
    from .. import ENGINE_VERSION

    spec = {
        "maglev_mj": ENGINE_VERSION,
        "scenario": base.source,
        "scenario_name": base.name,
        "overrides": json_ready(dict(overrides or {})),
        "grid": [{"key": a.key, "spec": a.spec, "values": json_ready(list(a.values))} for a in axes],
        "sample": sample,
        "seed": seed if sample is not None else None,
        "summaries_only": summaries_only,
        "cases": [{"case": c.index, "key": c.key, "values": json_ready(c.values)} for c in cases],
    }
    with atomic_file(out / SPEC_FILE) as tmp:
        tmp.write_text(json.dumps(spec, indent=2) + "\n", encoding="utf-8")
    return spec


class _Run:
    """The state of one sweep while its cases run: outcomes by index, counts, who is told."""

    def __init__(self, total: int, progress: bool | Progress | None):
        self.outcomes: dict[int, CaseOutcome] = {}
        self.counts = SweepCounts(total=total)
        self.reporter = SweepProgress() if progress is None or progress is True else None
        self.notify = self.reporter if self.reporter is not None else (progress or None)

    def record(self, outcome: CaseOutcome) -> None:
        self.outcomes[outcome.index] = outcome
        c = self.counts
        c.done += 1
        c.failed += outcome.status == "failed"
        c.stopped += outcome.status == "stopped"
        c.reused += outcome.reused
        if self.notify is not None:
            self.notify(outcome, c)

    def tick(self) -> None:
        if self.reporter is not None:
            self.reporter.tick(self.counts)

    def finish(self) -> None:
        if self.reporter is not None:
            self.reporter.finish()


def _prefetch(modules: Sequence[str]) -> None:
    """Import ``modules`` on a background thread: what the table and plots need loads while the
    workers run (this process mostly waits for them), not after the last case."""
    import importlib
    import threading

    def load():
        for name in modules:
            with contextlib.suppress(Exception):
                importlib.import_module(name)

    threading.Thread(target=load, name="maglev-sweep-prefetch", daemon=True).start()


@contextlib.contextmanager
def _pool(tasks, base: Params, run: engine.RunFn, *, workers: int | None, scheduler: Any, full: bool):
    """``(pool or None, engine text)``: the sweep's workers, open while its cases and plots run."""
    if not tasks:
        yield None, "no worker"
        return
    client, own_client = engine.dask_client(scheduler) if scheduler is not None else (None, False)
    n_workers = min(workers or default_workers(), len(tasks))
    text = (f"Dask scheduler {client.scheduler.address}" if client is not None else
            f"{n_workers} local worker process{'es' if n_workers != 1 else ''}")
    try:
        with engine.open_pool(base, run, workers=n_workers, client=client, full=full) as pool:
            yield pool, text
    finally:
        if own_client:
            with contextlib.suppress(Exception):
                client.close(timeout=10)


def _run_tasks(state: _Run, pool, tasks: Sequence[engine.Task], values: Mapping[int, dict], cases_root: Path, *,
               warm_plots: bool) -> None:
    t0 = time.perf_counter()
    events = engine.run_cases(pool, tasks, warm_plots=warm_plots)
    with contextlib.closing(events):
        for event in events:
            state.counts.elapsed_s = time.perf_counter() - t0
            if event is None:
                state.tick()
                continue
            task, raw = event
            state.record(engine.outcome(task, raw, values[task.index], cases_root))


def _result(state: _Run, out: Path, keys: list[str], spec: dict, *, plots: bool, sampled: bool, name: str,
            interrupted: bool, one_car: Mapping[int, Params], pool=None) -> SweepResult:
    rows = [tables.row(state.outcomes[i], keys, train_of_one=one_car.get(i)) for i in sorted(state.outcomes)]
    table_path, csv_path = tables.write_table(rows, out, spec)
    plot_paths = []
    if plots and rows and not interrupted:
        plot_paths = sweep_plots.save_plots(rows, keys, out / PLOTS_DIR, sampled=sampled, name=name, pool=pool)
    return SweepResult(out=out, rows=rows, n_cases=state.counts.total, table_path=table_path, csv_path=csv_path,
                       plot_paths=plot_paths, interrupted=interrupted)


@dataclass(frozen=True)
class _Plan:
    """A sweep ready to run: what to run, on what base, into which directory, how to finish."""

    base: Params
    run: engine.RunFn
    out: Path
    keys: list[str]
    spec: dict
    values: dict[int, dict]  # case index -> swept values
    cached: list[CaseOutcome]
    tasks: list[engine.Task]
    finish: dict  # plots, sampled, name, one_car (case index -> a single vehicle's params, in a sweep with trains)


def _execute(plan: _Plan, state: _Run, *, workers: int | None, scheduler: Any, full: bool) -> SweepResult:
    """Run the plan's tasks, then write the table and the plots; on Ctrl-C the table of what finished."""
    finish = plan.finish
    try:
        with _pool(plan.tasks, plan.base, plan.run, workers=workers, scheduler=scheduler, full=full) as (pool, text):
            if state.reporter is not None:
                state.reporter.start(state.counts.total, len(plan.cached), len(plan.tasks), text, plan.out)
            for outcome in plan.cached:
                state.record(outcome)
            local = pool if pool is not None and scheduler is None else None  # plots drawn on the workers
            here = ["matplotlib.figure", "matplotlib.backends.backend_agg"] if finish["plots"] and local is None else []
            _prefetch(["pyarrow.parquet", "pyarrow.csv", *here])
            if plan.tasks:
                _run_tasks(state, pool, plan.tasks, plan.values, plan.out / CASES_DIR,
                           warm_plots=finish["plots"] and local is not None)
            state.finish()
            return _result(state, plan.out, plan.keys, plan.spec, interrupted=False, pool=local, **finish)
    except KeyboardInterrupt:
        state.finish()
        raise SweepInterrupted(_result(state, plan.out, plan.keys, plan.spec, interrupted=True, **finish)) from None
    finally:
        state.finish()


def sweep(scenario: str | Path | Params, grid: Mapping[str, Any] | Sequence[str] | str, *,
          overrides: Mapping[str, Any] | None = None, out: str | Path | None = None,
          workers: int | None = None, scheduler: Any = None, sample: int | None = None, seed: int | None = None,
          summaries_only: bool = False, case_plots: bool = True, plots: bool = True,
          progress: bool | Progress | None = None, run: engine.RunFn | None = None) -> SweepResult:
    """Run ``scenario`` over ``grid``; write and return the sweep (see :mod:`maglev_mj.sweep`).

    Parameters
    ----------
    scenario : a scenario TOML path, or :class:`Params`.
    grid : ``{"section.key": VALUES}`` with VALUES a string (``"6000:11500:500"``,
        ``"0,0.005"``) or a sequence of values; or ``["section.key=VALUES", ...]``.
    overrides : ``{"section.key": value}`` applied to the scenario before the sweep.
    out : the sweep directory (default ``runs/sweep-<scenario>-<8 hex of the case keys>``,
        so the same sweep resumes into the same directory).
    workers : processes of the local pool (default: every core); not with ``scheduler``.
    scheduler : a Dask scheduler address (``"tcp://host:8786"``) or a ``distributed.Client``.
    sample, seed : draw a ``sample``-case Latin hypercube over the axes (``seed`` default 0).
    summaries_only : keep only ``summary.json`` of each case (no channels, no case plots).
    case_plots : write each case's PNG plots (with full results); plots : the sweep plots.
    progress : None: :class:`SweepProgress` on stderr; False: silent; or a callable
        ``(CaseOutcome, SweepCounts)`` called after every case (reused ones first).
    run : ``params -> Result``, picklable (default :func:`maglev_mj.sweep.engine.default_run`).

    Raises :class:`ScenarioError` (one line) for bad input before anything runs, and
    :class:`SweepInterrupted` on Ctrl-C after writing the table of the finished cases.
    """
    axes = _grid.axes_from(grid)
    base = _base_with(scenario, overrides, axes)
    _grid.check_axes(base, axes, overrides, sample=sample)
    seed = _grid.check_design(axes, sample=sample, seed=seed)
    _check_engine(workers, scheduler)
    cases = engine.resolve_cases(base, axes, sample=sample, seed=seed)
    for case in cases:  # refuse the sweep before anything is written or run when a case cannot fit in memory
        check_run_resources(case.params, source=base.source)
    out = _sweep_dir(out, base, cases)
    spec = _write_spec(out, base, overrides, axes, cases, sample=sample, seed=seed, summaries_only=summaries_only)
    cached, tasks = engine.split_cached(cases, out / CASES_DIR, summaries_only=summaries_only,
                                        case_plots=case_plots, local=scheduler is None)
    run = run or engine.default_run
    if scheduler is None and tasks:
        _check_run(run)
    trains = any(c.params.train.cars > 1 for c in cases)
    one_car = {c.index: c.params for c in cases if trains and c.params.train.cars == 1}
    plan = _Plan(base, run, out, [a.key for a in axes], spec, {c.index: c.values for c in cases}, cached, tasks,
                 dict(plots=plots, sampled=sample is not None, name=base.name, one_car=one_car))
    return _execute(plan, _Run(len(cases), progress), workers=workers, scheduler=scheduler,
                    full=not summaries_only)
