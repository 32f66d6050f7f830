"""User controllers whose period runs compiled: a ``numba.cfunc`` step over documented arrays.

A controller that has a compiled step (:func:`compiled_step`, :class:`CompiledController`) is run by
the compiled engine inside its compiled loop (:func:`maglev_mj.engine.period.run_user_periods`):
no Python per period. The step is called once a PWM period as::

    step(readings, lev_gap_m, lateral_m, line_current_a, state, command)

``readings`` (8 + 2 n_drives,) float64 (:func:`user_readings_length`), the scalars in :data:`UR` order:
``time_s`` (s, the sampling instant t_k), ``position_m`` (m, the pulse counter's reading),
``position_mark_m`` (m), ``dc_link_v`` (V, the full drive's), ``gates_blocked`` (1.0 while the
inverters' undervoltage protection blocks their gates, else 0.0), ``pos_ref_m`` (m), ``speed_ref_m_s``
(m/s), ``accel_ref_m_s2`` (m/s^2) (the trip profile at t_k); then from :data:`UR_DRIVES` the drives'
status words (:mod:`maglev_mj.drive.status`): ``n_drives`` terminal states (0.0 switching, 1.0 the
diodes, 2.0 shorted, 3.0 contactor open, over the period just ended), then ``n_drives`` thermal
utilisations (1.0 at the trip); ``lev_gap_m``, ``lateral_m`` (n_segments,) float64 (m; lateral: left +);
``line_current_a`` (n_drives,) complex128 (A, stationary frame); ``state`` the controller's own float64
vector (its constants and its memory, laid out as it likes, kept between periods); ``command`` (2,
n_drives) float64, written by the step: row 0 ``v_mag_v`` (V, >= 0), row 1 ``angle_rad`` (rad,
stationary frame), applied over the NEXT period. Conventions, timing and signs:
:mod:`maglev_mj.control.protocol` (the same as :class:`~maglev_mj.control.protocol.Readings` and
:class:`~maglev_mj.control.protocol.Command`). All arrays are C-contiguous.

Why a ``cfunc``: the compiled loop calls it through its address (a first-class function of
:data:`STEP_SIGNATURE`), so one cached compilation of the loop serves every user controller; a
``numba.njit`` function passed instead would make numba compile the whole loop again for each
function, in every process (minutes: measured in docs/guide/compiled_controllers.md).
"""

from __future__ import annotations

import types as pytypes
import warnings

import numba
import numpy as np
from numba import types
from numba.core.ccallback import CFunc

from ..bundles import index_map
from ..params import Params
from ..vehicle_design import DriveLayout
from .protocol import Command, Readings

# The loop that calls a user's step takes it as a first-class function (its address), which numba marks
# experimental with a warning at each compilation: a user running a controller is told nothing by it.
warnings.filterwarnings("ignore", message="First-class function type feature is experimental")

__all__ = ["STEP_SIGNATURE", "USER_READINGS", "UR", "UR_DRIVES", "user_readings_length", "compiled_step",
           "CompiledController", "is_compiled"]

#: the scalar readings of the compiled step, in order (SI: s, m, m, V, 1.0 while the inverters' gates are blocked
#: else 0.0, m, m/s, m/s^2)
USER_READINGS = ("time_s", "position_m", "position_mark_m", "dc_link_v", "gates_blocked", "pos_ref_m",
                 "speed_ref_m_s", "accel_ref_m_s2")
UR = index_map("UserReadings", USER_READINGS)
#: where the drives' status words begin in the readings vector, after its scalars: ``readings[UR_DRIVES + j]`` drive
#: ``j``'s terminal state over the period just ended (a :data:`~maglev_mj.drive.faults.TERMINALS` entry as a float),
#: ``readings[UR_DRIVES + n_drives + j]`` its thermal utilisation (1.0 at its trip); :mod:`maglev_mj.drive.status`
UR_DRIVES = len(USER_READINGS)


def user_readings_length(n_drives: int) -> int:
    """The readings vector's length for ``n_drives`` drives: the :data:`UR` scalars, then two entries per drive."""
    return UR_DRIVES + 2 * int(n_drives)

#: ``step(readings, lev_gap_m, lateral_m, line_current_a, state, command) -> None`` (module docstring)
STEP_SIGNATURE = types.void(types.float64[::1], types.float64[::1], types.float64[::1], types.complex128[::1],
                            types.float64[::1], types.float64[:, ::1])


def compiled_step(fn):
    """Decorator: ``fn`` compiled as a ``numba.cfunc`` of :data:`STEP_SIGNATURE` (cached on disk).

    ``fn`` may call any ``numba.njit`` function. The result has ``.address`` (what the compiled loop
    calls) and ``.python_step``, the same function compiled as ``numba.njit`` for calls from Python
    (the Python engine; the same machine arithmetic).
    """
    cf = numba.cfunc(STEP_SIGNATURE, cache=True)(fn)
    # a copy under its own name: numba's cache files are named by the function's qualified name, and a
    # cfunc and a jit function of one name would load each other's code (a crash: measured)
    twin = pytypes.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__)
    twin.__qualname__ = fn.__qualname__ + "__python_step"
    cf.python_step = numba.njit(STEP_SIGNATURE, cache=True)(twin)
    return cf


def is_compiled(controller) -> bool:
    """Whether ``controller`` has a compiled step the compiled engine can run (:class:`CompiledController`)."""
    step = getattr(controller, "compiled_step", None)
    return isinstance(step, CFunc) and isinstance(getattr(controller, "compiled_state", None),
                                                                         np.ndarray)


class CompiledController:
    """Base of a controller with a compiled step: subclass it, set ``kernel``, implement ``initial_state``.

    ``kernel``: a :func:`compiled_step` (class attribute). ``initial_state(params) -> (n,) float64``:
    the state vector at t = 0 (constants and memory). The object is a protocol
    :class:`~maglev_mj.control.protocol.Controller` too: ``step(readings)`` runs the same kernel from
    Python (``engine="python"``, the Gymnasium environment), so both engines close the same loop.
    """

    kernel = None

    def __init__(self, params: Params):
        self.reset(params)

    def initial_state(self, params: Params) -> np.ndarray:  # pragma: no cover - the subclass's
        raise NotImplementedError

    def reset(self, params: Params) -> None:
        """The state vector and the command back to t = 0 for a run of ``params``."""
        if self.kernel is None:
            raise TypeError(f"{type(self).__name__}: set kernel = compiled_step(fn) on the class")
        self.state = np.ascontiguousarray(self.initial_state(params), dtype=np.float64)
        n_drives = DriveLayout.from_params(params).n_drives
        self.command = np.zeros((2, n_drives))
        self._ur = np.zeros(user_readings_length(n_drives))

    @property
    def compiled_step(self):
        return type(self).kernel

    @property
    def compiled_state(self) -> np.ndarray:
        return self.state

    def step(self, r: Readings) -> Command:
        """One period from Python: the readings into the kernel's arrays, the kernel, a fresh Command."""
        ur = self._ur
        ur[UR.time_s], ur[UR.position_m], ur[UR.position_mark_m], ur[UR.dc_link_v] = (
            r.time_s, r.position_m, r.position_mark_m, r.dc_link_v)
        ur[UR.gates_blocked] = 1.0 if r.gates_blocked else 0.0
        ur[UR.pos_ref_m], ur[UR.speed_ref_m_s], ur[UR.accel_ref_m_s2] = r.pos_ref_m, r.speed_ref_m_s, r.accel_ref_m_s2
        n = (ur.shape[0] - UR_DRIVES) // 2
        if r.drive_terminals is not None:
            ur[UR_DRIVES:UR_DRIVES + n] = r.drive_terminals
        if r.drive_thermal_utilisation is not None:
            ur[UR_DRIVES + n:] = r.drive_thermal_utilisation
        self.kernel.python_step(ur, np.ascontiguousarray(r.lev_gap_m, np.float64),
                                np.ascontiguousarray(r.lateral_m, np.float64),
                                np.ascontiguousarray(r.line_current_a, np.complex128), self.state, self.command)
        return Command(self.command[0].copy(), self.command[1].copy())
