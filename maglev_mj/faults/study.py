"""Run the fault catalogue of a scenario and write its table and figures (``maglev faults``).

::

    out/faults.parquet, out/faults.csv   a row per case (maglev_mj.faults.catalogue.case_row)
    out/summary.png                      every case's landing speed, decelerations and clearances
    out/cases/<case>.png                 each case's speed, gaps, roll and wheel forces around its fault

A train scenario (``train.cars > 1``) runs the train's catalogue (its rows: every car's outcome, the
train's worst, the couplers; a figure: the faulted car's).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

from ..atomic import atomic_directory, write_rows
from ..params import Params
from ..pool import Pool
from .catalogue import FaultCase, case_row, catalogue_for, fault_places, plan, plot_channels, run_case, simulation

__all__ = ["run_catalogue", "write_table", "TABLE_FILE", "CSV_FILE"]

TABLE_FILE, CSV_FILE = "faults.parquet", "faults.csv"


def run_catalogue(params: Params, *, settle_s: float | None = None, workers: int = 2,
                  cases: Sequence[FaultCase] | None = None,
                  progress: Callable[[dict], None] | None = None) -> tuple[list[dict], dict[str, dict]]:
    """The nominal run, then every case of ``cases`` where it hurts most, ``workers`` at a time.

    ``settle_s``: each faulted case runs only this long after its fault (default: the whole
    trip). ``cases``: default :func:`~maglev_mj.faults.catalogue.catalogue_for` the scenario (a
    train's :data:`~maglev_mj.faults.catalogue.TRAIN_CASES`, else
    :data:`~maglev_mj.faults.catalogue.CASES`). Returns ``(rows, channels)``: the rows in catalogue
    order (the nominal first) and per case the channels its figure plots. A case that raised is a row with its error as
    ``stop_reason``. ``progress(row)`` after each case.
    """
    from ..validate.runs import forks

    cases = catalogue_for(params) if cases is None else cases
    nominal = next((c for c in cases if c.nominal), catalogue_for(params)[0])
    sim = simulation(params)  # in this process: it compiles (or loads) the loop the forked workers inherit
    ch, completed, reason = sim.run()
    places = fault_places(params, ch)  # a train's: the lead's
    rows = {nominal.name: case_row(nominal, params, ch, fault_time_s=0.0, station_m=float(ch["station_m"][0]),
                                   completed=completed, reason=reason)}
    plots = {nominal.name: plot_channels(params, ch)}
    if progress is not None:
        progress(rows[nominal.name])
    del sim, ch
    jobs = plan(params, places, settle_s=settle_s, cases=cases)
    with Pool(min(workers, len(jobs)) if workers > 0 else 0, start_method="fork" if forks() else None,
              preload=("maglev_mj.sim", "maglev_mj.train", "maglev_mj.faults.catalogue"), name="fault case") as pool:
        for done in pool.imap_unordered(run_case, jobs):
            case, _, t_f, x_f = done.item
            if done.failure is not None:
                row = {"case": case.name, "fault": case.fault, "where": case.where, "fault_time_s": t_f,
                       "fault_station_m": x_f, "stop_reason": f"case failed: {done.failure.error}",
                       "limits_hold": False, "limits_broken": "the case did not run", "as_catalogued": False}
            else:
                row = done.value["row"]
                plots[case.name] = done.value["channels"]
            rows[case.name] = row
            if progress is not None:
                progress(row)
    order = [c.name for c in cases if c.name in rows]
    return [rows[n] for n in order], plots


def write_table(rows: Sequence[dict], out: Path) -> tuple[Path, Path]:
    """``out/faults.parquet`` and ``out/faults.csv``, each written atomically."""
    return write_rows(rows, out / TABLE_FILE, out / CSV_FILE)


def write_catalogue(rows: Sequence[dict], plots: dict[str, dict], out: str | Path, *, force: bool = False) -> Path:
    """The whole output directory ``out`` (module docstring), atomically."""
    from .plots import case_figure, summary_figure

    out = Path(out)
    with atomic_directory(out, kind="faults", force=force) as tmp:
        write_table(rows, tmp)
        summary_figure(rows, tmp / "summary.png")
        (tmp / "cases").mkdir()
        for row in rows:
            if row["case"] in plots:
                case_figure(row, plots[row["case"]], tmp / "cases" / f"{row['case']}.png")
    return out
