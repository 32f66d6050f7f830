"""Processes that start together without the compiled loops compile each loop once between them
(:func:`maglev_mj.engine.compiling.compile_once`): the first holds a lock beside numba's cache while it compiles,
the others wait for it and load its cache entry. Shown here on a small cached kernel in two processes started together, each
of which waits two seconds inside the lock before it compiles: whichever takes the lock first, exactly one of the
two compiles, and the other enters only once it has left."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

KERNEL = """
import numba


@numba.njit(cache=True)
def twice(x):
    return 2.0 * x
"""

CHILD = """
import json, sys, time
import maglev_mj  # its numba cache directory, under MAGLEV_CACHE_DIR
from maglev_mj.engine.compiling import compile_once
sys.path.insert(0, sys.argv[1])
import lockmod
with compile_once(lockmod.twice):
    enter = time.time()
    time.sleep(float(sys.argv[2]))  # a long compilation: the other process meanwhile
    assert lockmod.twice(1.5) == 3.0
    leave = time.time()
st = lockmod.twice.stats
print(json.dumps({"hits": sum(st.cache_hits.values()), "misses": sum(st.cache_misses.values()), "enter": enter,
                  "leave": leave}))
"""


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX file locks only (elsewhere each process compiles)")
def test_two_processes_compile_a_cached_kernel_once_between_them(tmp_path):
    (tmp_path / "lockmod.py").write_text(KERNEL)
    env = {**os.environ, "MAGLEV_CACHE_DIR": str(tmp_path / "cache"),
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    procs = [subprocess.Popen([sys.executable, "-c", CHILD, str(tmp_path), hold], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for hold in ("2.0", "2.0")]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), [err[-2000:] for _, err in outs]
    stats = [json.loads(out.strip().splitlines()[-1]) for out, _ in outs]
    first, second = sorted(stats, key=lambda s: s["enter"])
    assert second["enter"] >= first["leave"], stats  # one at a time: without the lock both are in at once
    assert (first["misses"], first["hits"], second["misses"], second["hits"]) == (1, 0, 0, 1), stats
    assert list((tmp_path / "cache").rglob("*.lock")), "the lock lives beside the cache"
