"""Running a closed loop to its end in chunks: progress between them, Ctrl-C honoured.

:func:`run_in_chunks` is the loop of :meth:`maglev_mj.sim.Simulation.run` and
:meth:`maglev_mj.train.simulation.TrainSimulation.run` (one car or a train: the same loop).
"""

from __future__ import annotations

import time
from typing import Callable

from .mujoco_api import mujoco_timers_off

__all__ = ["run_in_chunks"]


def run_in_chunks(sim, *, progress: Callable[[float, float], None] | None = None, chunk_s: float = 0.1) -> str | None:
    """Advance ``sim`` to its last period, ``chunk_s`` of simulated time (s) per ``sim.advance`` call.

    ``sim``: anything with ``advance(n_periods) -> (done, reason)``, ``k``, ``n_periods``,
    ``period_s`` (s), ``failure``, ``time_s``, ``params`` and ``wall_time_s`` (a
    :class:`~maglev_mj.sim.Simulation` or a train's). ``progress(time_s, duration_s)`` after each
    chunk. Returns the reason the run stopped early (an earlier failure, a diverging state, a
    vehicle off the guideway, a controller's error, Ctrl-C: ``interrupted at t = ...``), None if it
    ran to the end; the wall time spent is added to ``sim.wall_time_s``.
    """
    chunk = max(1, int(round(chunk_s / sim.period_s)))
    wall0 = time.perf_counter()
    reason = sim.failure
    try:
        with mujoco_timers_off():  # for the whole run, progress reports included
            while reason is None and sim.k < sim.n_periods:
                _, reason = sim.advance(chunk)
                if progress is not None:
                    progress(sim.time_s, sim.params.sim.duration_s)
    except KeyboardInterrupt:
        reason = f"interrupted at t = {sim.time_s:.3f} s"
    sim.wall_time_s += time.perf_counter() - wall0
    return reason
