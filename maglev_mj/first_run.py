"""The first run after an install or an engine edit: is the compiled simulation loop cached?

numba compiles :func:`maglev_mj.sim.run_periods` on its first call (about a minute) and keeps
the machine code in its cache (``maglev_mj/__init__.py`` puts it under ``MAGLEV_CACHE_DIR``,
one directory per engine-source digest). :func:`loop_is_compiled` says, without compiling,
whether this process already holds the loop or the cache has a fresh entry for it, so the
command line can say why the first run waits (:func:`announce_compile`).

:func:`~maglev_mj.engine.compiling.compile_once` keeps processes that start together on a machine
without the loops (a sweep's workers, a test suite's) from compiling the same loop side by side: the
first compiles it, the others wait for its cache entry and load it.
"""

from __future__ import annotations

import sys
from typing import TextIO

from .engine.compiling import dispatcher_is_cached

__all__ = ["COMPILE_MESSAGE", "announce_compile", "loop_is_compiled"]

COMPILE_MESSAGE = "compiling the simulation loop (once per install, about a minute)"


def loop_is_compiled() -> bool:
    """True if running a scenario needs no compilation of the simulation loop."""
    from .sim import run_periods

    return dispatcher_is_cached(run_periods)


def announce_compile(stream: TextIO | None = None) -> bool:
    """Print :data:`COMPILE_MESSAGE` to ``stream`` (default stderr) if the loop is not compiled yet;
    return whether it printed."""
    if loop_is_compiled():
        return False
    print(COMPILE_MESSAGE, file=stream if stream is not None else sys.stderr, flush=True)
    return True
