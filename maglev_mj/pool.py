"""One process pool for the studies (sweeps, validation): a picklable function mapped over items.

::

    with Pool(workers=2, initializer=load_state, initargs=(base,), preload=("maglev_mj.sim",)) as pool:
        for done in pool.imap_unordered(run_case, cases):      # as they finish
            if done.failure: print(done.item, done.failure.error)
            else: keep(done.item, done.value)

A study whose runs need no per-worker state forks its workers after warming this process up::

    warm_up()                                        # e.g. compile or load the simulation loop here
    with Pool(2, start_method="fork") as pool:       # the workers inherit it
        for done in pool.imap_unordered(execute, specs_longest_first): ...

* **Warm workers.** The pool starts once, and its processes serve every map over it: an
  ``initializer(*initargs)`` runs once in each (state it keeps -- a compiled model, the base
  scenario -- serves every item), and with the ``forkserver`` start method (the default where
  it exists) each worker is forked from a server that imported ``preload`` once. ``start_method
  ="fork"`` forks the workers from this process instead: they inherit what it loaded (e.g. the
  compiled simulation loop after a warm-up run). ``workers=0`` runs the items here, in order.
* **Failures are results.** An item whose function raised yields a :class:`Done` with a
  :class:`Failure` (the error in one line, the worker's traceback); the map goes on. A worker
  process that dies is replaced and the items it may have been running are run again one at a
  time, so that a second death names its item, which is then a failure.
* **Ctrl-C.** The workers ignore SIGINT. While a local map runs (in the main thread), a Ctrl-C
  is held until the map's loop next looks (at most ``poll_s``, or a quarter of a second), and
  :class:`KeyboardInterrupt` is raised there, in this module: never inside
  :mod:`concurrent.futures` while it holds a future's lock, which can leave its manager thread
  waiting for that lock forever and the process unable to exit (seen on loaded machines). A
  second Ctrl-C before then is raised at once. The pool's processes are terminated when the
  map's iterator is closed, and everything yielded before stays the caller's.
* **Dask.** ``client=`` (a ``distributed.Client``) runs the same map on a cluster:
  ``(initializer, initargs)`` is scattered to the workers once and the initializer runs once per
  worker process and map.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import signal
import time
import traceback
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Done", "Failure", "Pool", "default_workers", "imap_unordered", "one_line"]


@dataclass(frozen=True)
class Failure:
    """Why an item has no value: ``error`` one line (``Type: message``), ``traceback`` the worker's."""

    error: str
    traceback: str = ""


@dataclass(frozen=True)
class Done:
    """One finished item: ``value`` = ``fn(item)``, or ``failure`` when it raised or killed its worker."""

    item: Any
    value: Any = None
    failure: Failure | None = None


def one_line(text: Any, limit: int = 500) -> str:
    """``text`` on one line (whitespace runs -> one space), at most ``limit`` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _failure(exc: BaseException) -> Failure:
    return Failure(one_line(f"{type(exc).__name__}: {exc}"), "".join(traceback.format_exception(exc)))


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _call(fn: Callable, item: Any) -> tuple:
    """In the worker: ``(True, fn(item))`` or ``(False, Failure)`` -- the traceback is the worker's."""
    try:
        return True, fn(item)
    except Exception as exc:
        return False, _failure(exc)


def _worker_init(initializer: Callable | None, initargs: tuple) -> None:
    # Ctrl-C is the consumer's to handle: it closes the map, which stops the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if initializer is not None:
        initializer(*initargs)


_INITIALISED: set[str] = set()  # on a Dask worker: the maps whose initializer ran in this process


def _dask_call(fn: Callable, item: Any, init: tuple | None, token: str) -> tuple:
    if init is not None and token not in _INITIALISED:
        initializer, initargs = init
        try:
            initializer(*initargs)
        except Exception as exc:
            return False, _failure(exc)
        _INITIALISED.add(token)
    return _call(fn, item)


def _context(start_method: str | None, preload: Sequence[str]):
    import multiprocessing as mp

    methods = mp.get_all_start_methods()
    method = start_method or ("forkserver" if "forkserver" in methods else "spawn")
    ctx = mp.get_context(method)
    if method == "forkserver":
        # the server imports these once; every worker forked from it starts with them loaded
        ctx.set_forkserver_preload(["__main__", *preload])
    return ctx


def _kill(ex) -> None:
    """Stop an executor now: terminate its processes, drop what was queued."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    terminate = getattr(ex, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        with contextlib.suppress(Exception):
            terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(5)
            if p.is_alive():
                p.kill()


class _HeldInterrupt:
    """SIGINT held as a flag while a local map runs in the main thread (see the module docstring).

    Installed on construction (a no-op off the main thread, or where SIGINT is ignored or
    handled by someone else); :meth:`raise_if_pressed` raises the held Ctrl-C as
    :class:`KeyboardInterrupt`; :meth:`restore` puts the previous handler back and says whether
    a Ctrl-C is still held.
    """

    LOOK_S = 0.25  # s, how long a held Ctrl-C waits at most without poll_s: a quarter second feels immediate

    def __init__(self) -> None:
        self.pressed = False
        self._previous = None
        try:
            if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
                self._previous = signal.signal(signal.SIGINT, self._hold)
        except ValueError:  # not the main thread: Python raises KeyboardInterrupt only there anyway
            self._previous = None

    def _hold(self, signum, frame) -> None:
        if self.pressed:  # a second Ctrl-C: the user insists
            raise KeyboardInterrupt
        self.pressed = True

    def raise_if_pressed(self) -> None:
        if self.pressed:
            self.pressed = False
            raise KeyboardInterrupt

    def restore(self) -> bool:
        if self._previous is not None:
            with contextlib.suppress(ValueError):
                signal.signal(signal.SIGINT, self._previous)
            self._previous = None
        held, self.pressed = self.pressed, False
        return held


class Pool:
    """Worker processes for :meth:`imap_unordered`; a context manager (see the module docstring).

    Args:
        workers: processes (default: every core); 0 runs the items in this process.
        initializer, initargs: ``initializer(*initargs)`` once in each worker (picklable).
        start_method: ``"forkserver"`` (default where available, else ``"spawn"``) or ``"fork"``.
        preload: modules the fork server imports once for every worker.
        client: a ``distributed.Client``: run on its cluster instead (``workers`` unused).
        name: what an item is, in failure messages (``"case"``).
    """

    def __init__(self, workers: int | None = None, *, initializer: Callable | None = None, initargs: tuple = (),
                 start_method: str | None = None, preload: Sequence[str] = (), client: Any = None,
                 name: str = "item"):
        self.workers = default_workers() if workers is None else workers
        self.initializer, self.initargs = initializer, tuple(initargs)
        self.start_method, self.preload = start_method, tuple(preload)
        self.client, self.name = client, name
        self._ex = None
        self._token = uuid.uuid4().hex
        self._init_future = None
        if self.workers == 0 and client is None and initializer is not None:
            initializer(*self.initargs)

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(kill=exc_type is not None)

    def close(self, *, kill: bool = False) -> None:
        """Shut the worker processes down (``kill``: now, without waiting for queued items)."""
        ex, self._ex = self._ex, None
        if ex is not None:
            if kill:
                _kill(ex)
            else:
                ex.shutdown(wait=True)

    def _executor(self):
        if self._ex is None:
            from concurrent.futures import ProcessPoolExecutor

            self._ex = ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_init,
                                           initargs=(self.initializer, self.initargs),
                                           mp_context=_context(self.start_method, self.preload))
        return self._ex

    def imap_unordered(self, fn: Callable, items: Iterable, *, poll_s: float | None = None,
                       max_inflight: int | None = None) -> Iterator[Done | None]:
        """``fn(item)`` for every item, as :class:`Done` in the order they finish.

        ``fn`` and the items must be picklable (a module-level function or a ``functools.partial``
        of one). At most ``max_inflight`` items (default twice the workers) are queued at once.
        With ``poll_s``, ``None`` is yielded whenever nothing finished for ``poll_s`` seconds (a
        chance to redraw progress). Closing the iterator early (``break``, an exception, Ctrl-C
        in the consumer) terminates the workers.
        """
        if self.client is not None:
            return self._dask_map(fn, list(items), poll_s)
        if self.workers == 0:
            return (Done(item, v) if ok else Done(item, failure=v) for item in items for ok, v in [_call(fn, item)])
        return self._local_map(fn, deque(enumerate(items)), poll_s, max_inflight or 2 * self.workers)

    def _local_map(self, fn, pending: deque, poll_s, limit: int) -> Iterator[Done | None]:
        from concurrent.futures import FIRST_COMPLETED, wait

        strikes: dict[int, int] = {}  # index of an item -> worker deaths it was in flight for
        inflight: dict = {}  # future -> (index, item)
        clean = False
        ctrl_c = _HeldInterrupt()
        try:
            while pending or inflight:
                ctrl_c.raise_if_pressed()
                # after a worker died, its suspects run one at a time, so a second death names the item
                suspect = any(i in strikes for i, _ in itertools.chain(pending, inflight.values()))
                while pending and len(inflight) < (1 if suspect else limit):
                    i, item = pending.popleft()
                    inflight[self._executor().submit(_call, fn, item)] = (i, item)
                done, _ = wait(list(inflight), timeout=poll_s or _HeldInterrupt.LOOK_S, return_when=FIRST_COMPLETED)
                if not done:
                    ctrl_c.raise_if_pressed()
                    if poll_s:
                        yield None
                    continue
                yield from self._collect(done, inflight, pending, strikes)
            clean = True
        finally:
            held = ctrl_c.restore()
            if not clean:
                self.close(kill=True)
            if held:  # pressed but not yet looked at (the map ended or was closed first): not lost
                raise KeyboardInterrupt

    def _collect(self, done, inflight: dict, pending: deque, strikes: dict) -> Iterator[Done]:
        from concurrent.futures import wait
        from concurrent.futures.process import BrokenProcessPool

        broken = False
        for f in done:
            i, item = inflight.pop(f)
            try:
                ok, value = f.result()
            except BrokenProcessPool:
                broken = True
                inflight[f] = (i, item)  # handled with the rest below
            except Exception as exc:  # e.g. the item could not be pickled
                yield Done(item, failure=_failure(exc))
            else:
                yield Done(item, value) if ok else Done(item, failure=value)
        if not broken:
            return
        # the executor fails every outstanding future; one that finished first is kept
        wait(list(inflight), timeout=5.0)
        retry = []
        for f, (i, item) in inflight.items():
            if f.done() and not f.cancelled() and f.exception() is None:
                ok, value = f.result()
                yield Done(item, value) if ok else Done(item, failure=value)
                continue
            strikes[i] = strikes.get(i, 0) + 1
            if strikes[i] >= 2:
                yield Done(item, failure=Failure(f"a worker process died while running this {self.name} (twice)"))
            else:
                retry.append((i, item))
        pending.extendleft(reversed(retry))
        inflight.clear()
        self.close(kill=True)  # a new executor starts for what is left

    def _dask_map(self, fn, items: list, poll_s) -> Iterator[Done | None]:
        from distributed import as_completed

        client = self.client
        if self.initializer is not None and self._init_future is None:
            # one object on every worker (scatter would spread a bare tuple's items)
            self._init_future = client.scatter([(self.initializer, self.initargs)], broadcast=True, hash=False)[0]
        futures: dict = {}
        clean = False
        try:
            for i, item in enumerate(items):
                key = f"maglev-{self.name}-{i}-{uuid.uuid4().hex[:8]}"
                futures[client.submit(_dask_call, fn, item, self._init_future, self._token, pure=False,
                                      key=key)] = item
            ac = as_completed(list(futures), loop=client.loop)
            while futures:
                batch = ac.next_batch(block=False) if ac.has_ready() else []
                if not batch:
                    time.sleep(poll_s or 0.05)
                    if poll_s:
                        yield None
                    continue
                for f in batch:
                    item = futures.pop(f)
                    try:
                        ok, value = f.result()
                    except Exception as exc:  # KilledWorker, CancelledError...
                        ok, value = False, _failure(exc)
                    f.release()
                    yield Done(item, value) if ok else Done(item, failure=value)
            clean = True
        finally:
            if not clean and futures:
                with contextlib.suppress(Exception):
                    client.cancel(list(futures), force=True)


def imap_unordered(fn: Callable, items: Iterable, *, workers: int | None = None, poll_s: float | None = None,
                   **pool_options) -> Iterator[Done | None]:
    """One map on a pool of its own (:class:`Pool` options), closed when the iterator ends or is closed."""
    with Pool(workers, **pool_options) as pool:
        yield from pool.imap_unordered(fn, items, poll_s=poll_s)
