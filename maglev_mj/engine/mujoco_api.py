"""MuJoCo's C API for compiled code: ``mj_step1``/``mj_step2`` by name, and its timer hook switched off.

The compiled loop calls MuJoCo's C functions directly (no Python per step); the library
shipped inside the ``mujoco`` package is loaded into the JIT's symbol table for that.
"""

from __future__ import annotations

import contextlib
import ctypes
import threading
from pathlib import Path
from typing import NamedTuple

import llvmlite.binding as llvm_binding
import mujoco
import numba
import numpy as np
from numba.types import float64, int64, intp  # noqa: F401  (the bundle's field types)

from ..bundles import bundle

__all__ = ["MUJOCO_LIBRARY", "MjArrays", "mj_arrays", "mujoco_timers_off", "mj_step1", "mj_step2"]


def _load_mujoco_library() -> str:
    """Load MuJoCo's shared library (shipped inside the ``mujoco`` package) into the JIT's
    symbol table, so compiled code can call its C functions by name; returns its path."""
    here = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco*.dll"):
        for path in sorted(here.glob(pattern)):
            llvm_binding.load_library_permanently(str(path))
            return str(path)
    raise ImportError(f"maglev_mj: no MuJoCo shared library (libmujoco) in {here}; reinstall the mujoco package")


MUJOCO_LIBRARY = _load_mujoco_library()
# MuJoCo's per-stage profiling timers (mjData.timer) read the clock through the global
# hook mjcb_time, which the Python bindings always install: ~26 clock reads per step, a
# quarter of a bare step here (perf; benchmarks/closed_loop.py measures it). The loop
# does not use them, so it runs with the hook cleared and puts it back afterwards.
try:
    _TIMER_HOOK = ctypes.c_void_p.in_dll(ctypes.CDLL(MUJOCO_LIBRARY), "mjcb_time")
except (OSError, ValueError):  # a MuJoCo build without the global hook: nothing to switch off
    _TIMER_HOOK = None
_timer_lock = threading.Lock()
_timer_users = [0, None]  # runs in progress in this process, the hook they cleared


@contextlib.contextmanager
def mujoco_timers_off():
    """Clear MuJoCo's timer hook ``mjcb_time`` inside the block (``mjData.timer`` stays at
    zero); restored when the last concurrent user in this process leaves."""
    if _TIMER_HOOK is None:
        yield
        return
    with _timer_lock:
        if _timer_users[0] == 0:
            _timer_users[1] = _TIMER_HOOK.value
            _TIMER_HOOK.value = None
        _timer_users[0] += 1
    try:
        yield
    finally:
        with _timer_lock:
            _timer_users[0] -= 1
            if _timer_users[0] == 0:
                _TIMER_HOOK.value = _timer_users[1]


# mj_step1(const mjModel*, mjData*), mj_step2(...): pointers passed as integers (MjModel._address)
mj_step1 = numba.types.ExternalFunction("mj_step1", numba.types.void(numba.types.intp, numba.types.intp))
mj_step2 = numba.types.ExternalFunction("mj_step2", numba.types.void(numba.types.intp, numba.types.intp))


class MjArrays(NamedTuple):
    """MuJoCo's model and data as the compiled loop sees them (build with :func:`mj_arrays`).

    The C pointers, the physics step (s) and steps per PWM period, views of the ``mjData``
    arrays the loop reads and writes (valid while the ``MjData`` lives), the ids of the
    primary and secondary bodies and of the secondary's acceleration site, and ``module_ids``
    (N - 1,) the body ids of magnet modules 1 .. N-1 (empty for one module), whose poses are recorded.
    """

    model_ptr: intp
    data_ptr: intp
    timestep_s: float64
    substeps: int64
    site_xpos: float64[:, :]
    xpos: float64[:, :]
    xmat: float64[:, :]
    xquat: float64[:, :]
    xipos: float64[:, :]
    cvel: float64[:, :]
    subtree_com: float64[:, :]
    qpos: float64[:]
    qvel: float64[:]
    xfrc_applied: float64[:, :]
    primary_id: int64
    secondary_id: int64
    secondary_site: int64
    module_ids: int64[:]


def mj_arrays(model: mujoco.MjModel, data: mujoco.MjData, *, substeps: int, primary_id: int, secondary_id: int,
              secondary_site: int, module_ids: np.ndarray) -> MjArrays:
    """The :class:`MjArrays` of ``model`` and ``data``; ``module_ids`` (N - 1,) int body ids of modules 1 .. N-1."""
    d = data
    return bundle(MjArrays, model_ptr=model._address, data_ptr=d._address, timestep_s=model.opt.timestep,
                  substeps=substeps, site_xpos=d.site_xpos, xpos=d.xpos, xmat=d.xmat, xquat=d.xquat, xipos=d.xipos,
                  cvel=d.cvel, subtree_com=d.subtree_com, qpos=d.qpos, qvel=d.qvel, xfrc_applied=d.xfrc_applied, primary_id=primary_id,
                  secondary_id=secondary_id, secondary_site=secondary_site,
                  module_ids=np.ascontiguousarray(module_ids, dtype=np.int64))
