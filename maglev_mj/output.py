"""A run's results directory with its pictures: the data of :meth:`Result.save` plus plots and recording.

The presentation layer's one writer of results directories: :mod:`maglev_mj.results` (data)
writes the summary, channels and scenario; this module adds the PNG plots
(:func:`maglev_mj.plots.save_all`) and the rerun recording (:func:`maglev_mj.viewer.record`)
into the same atomically written directory.
"""

from __future__ import annotations

from pathlib import Path

from .results import RECORDING_FILE, Result

__all__ = ["save_run"]


def _plots(result: Result, directory: Path) -> None:
    from .plots import save_all

    save_all(result, directory)
    if result.n_samples and result.params.scenario.mode == "run" and result.params.route.planned:
        from .trip_plots import trip

        trip(result, directory / "trip.png")
    if result.n_samples and result.params.lsm.stator == "sections":
        from .trip_plots import wayside

        wayside(result, directory / "wayside.png")
    if result.n_samples and result.params.line.trains > 1:
        from .line_plots import line_plot

        line_plot(result, directory / "line.png")


def _recording(result: Result, directory: Path) -> None:
    from .viewer import record

    record(result, rrd_path=directory / RECORDING_FILE)


def save_run(result: Result, directory: str | Path, *, force: bool = False, plots: bool = True,
             recording: bool = False) -> Path:
    """Write ``result``'s results directory atomically and return its path.

    ``plots``: add the PNG plots (``figure5.png``, ``drive.png``, ``lateral.png``, ``table.png``; and
    ``trip.png``, :func:`maglev_mj.trip_plots.trip`, for a scenario with a route; ``wayside.png``,
    :func:`maglev_mj.trip_plots.wayside`, for a run over stator sections; ``line.png``,
    :func:`maglev_mj.line_plots.line_plot`, for several trains on one line).
    ``recording``: add the rerun recording ``recording.rrd``.
    ``force``: replace an existing results directory (:meth:`Result.save`: never anything else).
    """
    writers = ([_plots] if plots else []) + ([_recording] if recording else [])
    return result.save(directory, force=force, writers=writers)
