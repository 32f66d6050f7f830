"""Compiling the loops: whether numba has one already, and one process at a time compiling it.

:func:`dispatcher_is_cached` says, without compiling, whether a ``cache=True`` dispatcher is in this process or in
numba's on-disk cache; :func:`compile_once` holds a lock beside the cache while a loop no process has cached yet is
compiled (:mod:`maglev_mj.first_run` announces the wait).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Iterator

try:
    import fcntl
except ImportError:  # not POSIX (Windows): no lock, each process compiles what it needs as before
    fcntl = None

__all__ = ["compile_once", "dispatcher_is_cached"]


def dispatcher_is_cached(dispatcher) -> bool:
    """True if the numba ``dispatcher`` (``cache=True``) has a compiled version in this process or
    an entry in its on-disk cache that numba would load: the same source file stamp, the same
    bytecode and closure, the same CPU target. False when unsure (numba's cache API is private)."""
    if dispatcher.overloads:
        return True
    try:
        cache = dispatcher._cache
        index = cache._cache_file._load_index()  # {} if absent, another numba version or stale
        codegen = dispatcher.targetctx.codegen()
        return any(key == cache._index_key(key[0], codegen) for key in index)
    except Exception:  # noqa: BLE001 - a numba without this layout: say "not cached"
        return False


@contextlib.contextmanager
def compile_once(dispatcher) -> Iterator[None]:
    """Around the call of a compiled loop (a numba ``dispatcher`` with ``cache=True``): if neither this process nor
    the on-disk cache has it yet, hold an exclusive lock (a file beside numba's cache) for the call, so that another
    process compiling the same loop now is waited for and its cache entry loaded (numba reads the cache's index
    again when it compiles) instead of compiling it a second time beside it. A sweep's workers started on a fresh
    install compiled it once each, side by side, a minute or more of a core apiece (``maglev sweep --workers 8``:
    eight times over); the test suite's two workers and the worker processes its sweeps start did the same.
    Nothing is locked once the loop is cached, and nothing without POSIX locks or a writable cache directory."""
    if fcntl is None or not hasattr(dispatcher, "py_func") or dispatcher_is_cached(dispatcher):
        yield  # (not a numba dispatcher, e.g. a test's spy in its place: nothing to compile)
        return
    try:
        import numba

        folder = Path(numba.config.CACHE_DIR)
        folder.mkdir(parents=True, exist_ok=True)
        name = f"{dispatcher.py_func.__module__}.{dispatcher.py_func.__qualname__}.lock"
        handle = open(folder / name, "a")  # noqa: SIM115 - closed below, after the call
    except (OSError, AttributeError):
        yield
        return
    with handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
