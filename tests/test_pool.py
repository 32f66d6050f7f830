"""The process-pool helper the studies share: warm workers, failures as results, worker deaths, Ctrl-C."""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path

import pytest

from maglev_mj.pool import Done, Failure, Pool, imap_unordered, one_line

pytestmark = pytest.mark.xdist_group("pool")

_STATE: dict = {}


def _init(token: str, marker_dir: str) -> None:
    _STATE["token"] = token
    Path(marker_dir, f"init-{os.getpid()}").touch()


def _work(x: int, *, fail: int | None = None, die: int | None = None, sleep_s: float = 0.0) -> tuple:
    if sleep_s:
        time.sleep(sleep_s)
    if x == fail:
        raise ValueError(f"no {x}\nsecond line")
    if x == die:
        os._exit(3)
    return x * x, _STATE.get("token"), os.getpid()


def test_every_item_once_with_the_initializer_run_once_per_worker(tmp_path):
    with Pool(2, initializer=_init, initargs=("warm", str(tmp_path))) as pool:
        first = list(pool.imap_unordered(_work, range(10)))
        again = list(pool.imap_unordered(_work, range(10, 14)))  # the same processes serve a second map
    assert sorted(d.item for d in first) == list(range(10)) and all(isinstance(d, Done) for d in first)
    assert all(d.failure is None and d.value[0] == d.item ** 2 and d.value[1] == "warm" for d in first + again)
    pids = {d.value[2] for d in first + again}
    assert len(pids) <= 2 and os.getpid() not in pids
    inits = [p.name for p in tmp_path.iterdir()]
    assert len(inits) <= 2 and {f"init-{p}" for p in pids} <= set(inits)  # once per worker, before its items


def test_a_raising_item_is_a_failure_with_the_workers_traceback_and_the_map_goes_on():
    out = {d.item: d for d in imap_unordered(functools.partial(_work, fail=3), range(6), workers=2)}
    assert sorted(out) == list(range(6))
    f = out[3].failure
    assert isinstance(f, Failure) and out[3].value is None
    assert f.error == "ValueError: no 3 second line"  # one line
    assert "Traceback" in f.traceback and "_work" in f.traceback and "raise ValueError" in f.traceback
    assert all(out[i].failure is None for i in (0, 1, 2, 4, 5))


def test_a_worker_that_dies_is_replaced_and_its_item_named_after_a_second_death():
    out = {d.item: d for d in imap_unordered(functools.partial(_work, die=2), range(6), workers=2, name="case")}
    assert sorted(out) == list(range(6))
    assert out[2].failure.error == "a worker process died while running this case (twice)"
    assert all(out[i].failure is None and out[i].value[0] == i * i for i in (0, 1, 3, 4, 5))


def _warm_state(_item) -> str | None:
    return _STATE.get("warmed")


@pytest.mark.skipif("fork" not in __import__("multiprocessing").get_all_start_methods(), reason="needs fork")
def test_fork_workers_inherit_what_this_process_warmed(monkeypatch):
    monkeypatch.setitem(_STATE, "warmed", "in the parent")  # e.g. the compiled loop after a warm-up run
    with Pool(2, start_method="fork") as pool:
        assert {d.value for d in pool.imap_unordered(_warm_state, range(4))} == {"in the parent"}
    with Pool(1) as pool:  # a forkserver worker starts from the server's imports, not this state
        assert [d.value for d in pool.imap_unordered(_warm_state, [0])] == [None]


def test_in_process_with_zero_workers(tmp_path):
    pool = Pool(0, initializer=_init, initargs=("here", str(tmp_path)))
    out = list(pool.imap_unordered(functools.partial(_work, fail=1), [0, 1, 2]))
    assert [d.item for d in out] == [0, 1, 2]  # in order
    assert out[0].value == (0, "here", os.getpid()) and out[1].failure.error.startswith("ValueError")
    assert [p.name for p in tmp_path.iterdir()] == [f"init-{os.getpid()}"]


def _work_until(x: int, *, release: str) -> int:
    deadline = time.monotonic() + 120.0
    while not os.path.exists(release) and time.monotonic() < deadline:
        time.sleep(0.01)
    return x


def test_poll_yields_none_while_nothing_finishes(tmp_path):
    release = tmp_path / "release"
    events = []
    # the work waits until the map has yielded a None: no race with the machine's load
    for event in imap_unordered(functools.partial(_work_until, release=str(release)), [1], workers=1, poll_s=0.1):
        events.append(event)
        if event is None:
            release.touch()
    assert events[-1].item == 1 and events[0] is None


def test_closing_the_map_early_stops_the_workers_and_keeps_what_finished():
    pool = Pool(2)
    events = pool.imap_unordered(functools.partial(_work, sleep_s=0.3), range(20))
    kept = [next(events)]
    procs = list(pool._ex._processes.values())
    assert procs and all(p.is_alive() for p in procs)
    with pytest.raises(KeyboardInterrupt):
        try:
            kept.append(next(events))
            raise KeyboardInterrupt  # Ctrl-C in the consumer
        finally:
            events.close()
    assert [d.failure for d in kept] == [None, None]
    deadline = time.monotonic() + 10
    while any(p.is_alive() for p in procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(p.is_alive() for p in procs)  # terminated, not left running the other 18


def test_a_real_ctrl_c_is_raised_by_the_map_itself_and_the_handler_restored():
    # a SIGINT while the map waits in concurrent.futures: raised from the pool's own loop, never
    # inside the library while it holds a future's lock (which can hang the process's exit)
    import signal
    import threading
    import traceback

    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    pool = Pool(1)
    events = pool.imap_unordered(functools.partial(_work, sleep_s=30.0), range(3), poll_s=0.1)
    assert next(events) is None  # the map is running, its one worker busy for 30 s
    procs = list(pool._ex._processes.values())
    threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
    with pytest.raises(KeyboardInterrupt) as info:
        for _ in range(100):  # 10 s of polls at most; the held Ctrl-C is looked at within one
            next(events)
    last = traceback.extract_tb(info.value.__traceback__)[-1]
    assert last.filename.endswith("pool.py") and last.name == "raise_if_pressed", last
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    deadline = time.monotonic() + 10
    while any(p.is_alive() for p in procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(p.is_alive() for p in procs)


def test_a_ctrl_c_held_while_the_consumer_works_is_not_lost():
    import signal

    with pytest.raises(KeyboardInterrupt):
        for done in imap_unordered(_work, range(4), workers=1):
            assert done.failure is None
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C while the consumer handles a result
            time.sleep(0.2)  # (delivered to the handler before the map is resumed)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_one_line():
    assert one_line("a\n  b\tc") == "a b c"
    assert one_line("x" * 600) == "x" * 497 + "..."
