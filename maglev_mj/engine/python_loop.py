"""The Python engine: the plant compiled, only the controller's ``step`` in Python, any controller.

The periods run in the compiled loop :func:`~maglev_mj.engine.period.run_python_periods`, which calls
back into Python (a ``ctypes`` callback, :class:`PythonStep`) once a period for
``controller.step(readings)``. The loop's arguments -- every kernel bundle -- are unboxed once a noise
block (0.1-1 s of simulated time), not once a period: that per-call unboxing had been most of the
Python engine's time. The arithmetic is the compiled loop's (the same inlined kernels), so with the
built-in controller it gives the compiled engine's result bit for bit; the component-by-component
oracle stays :class:`~maglev_mj.engine.reference.ReferenceLoop` (``engine="reference"``).
"""

from __future__ import annotations

import ctypes
import sys
import weakref
from typing import Callable

import numba.experimental.function_type  # noqa: F401  (numba types a wrapper-address object)
import numpy as np
from numba.core import types

from ..control.compiled import UR, UR_DRIVES, USER_READINGS, user_readings_length
from ..control.controller import OUTPUTS, STATUS, VectorController
from ..control.protocol import Readings
from ..drive.status import status_arrays
from ..plant import FAIL_NONE
from .compiling import compile_once
from .failure import FAIL_COMMAND, failure_reason
from .period import run_python_periods
from .record import ControllerSignals
from .reference import ControllerFailed, controller_command

__all__ = ["PythonLoop", "PythonStep", "foreign_signals", "loop_readings"]

assert USER_READINGS == ("time_s", "position_m", "position_mark_m", "dc_link_v", "gates_blocked", "pos_ref_m",
                         "speed_ref_m_s", "accel_ref_m_s2"), "loop_readings unpacks the UR vector in this order"


def foreign_signals(n_drives: int) -> ControllerSignals:
    """The recorder's controller signals for a controller other than the built-in one: its internal
    channels unknown (NaN); the loop writes the profile's reference into ``status``."""
    return ControllerSignals(status=np.full(len(STATUS), np.nan), out=np.full((len(OUTPUTS), n_drives), np.nan),
                             out_vdq_v=np.full(n_drives, complex(np.nan, np.nan)))


def loop_readings(sim, ur: np.ndarray) -> Readings:
    """The :class:`~maglev_mj.control.protocol.Readings` of the period whose scalars are ``ur``
    (:data:`~maglev_mj.control.compiled.UR`) and whose array readings are in ``sim``'s scratch (copied)."""
    sc = sim._scratch
    time_s, position_m, mark_m, dc_link_v, blocked, pos_ref_m, speed_ref_m_s, accel_ref_m_s2 = (
        ur[:UR_DRIVES].tolist())  # UR order
    terminals, utilisation = status_arrays(ur[UR_DRIVES:])  # then the drives' status words
    return Readings(time_s=time_s, position_m=position_m, position_mark_m=mark_m, lev_gap_m=sc.gap_reading_m.copy(),
                    lateral_m=sc.lateral_reading_m.copy(), line_current_a=sc.line_current_reading_a.copy(),
                    dc_link_v=dc_link_v, pos_ref_m=pos_ref_m, speed_ref_m_s=speed_ref_m_s,
                    accel_ref_m_s2=accel_ref_m_s2, gates_blocked=blocked != 0.0,
                    drive_terminals=terminals, drive_thermal_utilisation=utilisation, layout=sim.layout)


class PythonStep(types.WrapperAddressProtocol):
    """A Python function of no arguments as the compiled loop's ``step``: a ``ctypes`` callback, handed to
    numba through its address (numba's wrapper-address protocol: a first-class function ``int32()``), so
    :func:`~maglev_mj.engine.period.run_python_periods` is one cached compilation for every controller.

    ``fn`` must not raise (anything that escapes a ``ctypes`` callback is printed and dropped): the loop
    sets its flag before each call and ``fn`` clears it when it has written its command, so a step that
    did not finish stops the run. Keep the object alive while the loop may call it.
    """

    def __init__(self, fn: Callable[[], int]):
        self._callback = _CALLBACK(fn)
        self._address = ctypes.cast(self._callback, ctypes.c_void_p).value

    def __wrapper_address__(self) -> int:
        return self._address

    def signature(self):
        return types.int32()


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int32)


class PythonLoop:
    """The periods of one :class:`~maglev_mj.sim.Simulation` with its controller stepped from Python
    (state in the simulation, passed in, as for :class:`~maglev_mj.engine.reference.ReferenceLoop`)."""

    def __init__(self, sim):
        ctrl, nd = sim.controller, sim.n_drives
        self.foreign = not isinstance(ctrl, VectorController)
        self.signals = foreign_signals(nd) if self.foreign else ControllerSignals(status=ctrl.status, out=ctrl.out,
                                                                                     out_vdq_v=ctrl.v_dq)
        self.user_readings = np.zeros(user_readings_length(sim._drives.terminals.shape[0]))
        self.command = np.zeros((2, nd))  # what the controller answered, over the next period
        self.flag = np.zeros(1, np.int32)  # set by the loop before each step, cleared by a step that finished
        self.readings: Readings | None = None
        self._sim = None  # the simulation, for the callback, while periods() runs (no reference back after)
        self._k = 0  # the period whose readings the next callback gets
        self._failure: str | None = None
        self._raised: BaseException | None = None
        me = weakref.ref(self)  # the callback holds no reference to the loop: no cycle through ctypes

        def step() -> int:
            loop = me()
            return loop._controller_step() if loop is not None else 0

        self._step_fn = step
        self._step = PythonStep(step)

    def _unraisable(self, hook_args) -> None:
        """``sys.unraisablehook`` while the loop runs: an exception that escaped the callback itself (Ctrl-C
        often lands at the callback's first instruction: ``ctypes`` would print it and drop it) is kept, to
        be raised once the loop has returned; anything else goes to the hook before."""
        if hook_args.object is self._step_fn:
            if self._raised is None:
                self._raised = hook_args.exc_value
        else:
            self._previous_hook(hook_args)

    def _controller_step(self) -> int:
        """The controller's command for period ``self._k`` into ``self.command`` (the loop's callback)."""
        try:
            sim, k = self._sim, self._k
            r = self.readings = loop_readings(sim, self.user_readings)
            try:
                self.command[0], self.command[1] = controller_command(sim.controller, r, sim.n_drives, k, r.time_s)
            except ControllerFailed as exc:  # period k not done
                self._failure = str(exc)
                return 0
            self._k = k + 1
            self.flag[0] = 0
        except BaseException as exc:  # noqa: BLE001 -- Ctrl-C included: raised again once the loop has returned
            self._raised = exc
        return 0

    def periods(self, sim, k0: int, k1: int) -> tuple[int, str | None]:
        """Periods ``k0 .. k1 - 1`` of ``sim``; returns ``(k_next, failure_reason_or_None)``."""
        self._sim = sim
        try:
            return self._periods(sim, k0, k1)
        finally:
            self._sim = None

    def _periods(self, sim, k0: int, k1: int) -> tuple[int, str | None]:
        sens = sim.sensors
        profile = sim._profile
        k = k0
        while k < k1:
            if k >= sens.noise_base + sens.noise_block_periods:
                sens.next_noise_block()
            end = min(k1, sens.noise_base + sens.noise_block_periods)
            self._k, self._failure, self._raised = k, None, None
            self._previous_hook, sys.unraisablehook = sys.unraisablehook, self._unraisable
            try:
                with compile_once(run_python_periods):
                    k, sim._n_rec, code, idx = run_python_periods(
                        (self._step, self.foreign), sim._mj, sim.plant.kernel, sens.kernel, sim._drives,
                        sim._recorder, sim._scratch, sim._state, self.signals, (profile.table, profile.start_station_m),
                        (self.user_readings, self.command, self.flag), k, end, sim._n_rec, sens.noise_base)
            finally:
                sys.unraisablehook = self._previous_hook
            if self._raised is not None:
                raised, self._raised = self._raised, None
                raise raised
            if self._failure is not None:
                return k, self._failure
            if code == FAIL_COMMAND:  # the callback did not finish, and said nothing
                return k, (f"controller {type(sim.controller).__name__}: its step did not return "
                           f"at period {k} (t = {float(self.user_readings[UR.time_s]):.4f} s)")
            if code != FAIL_NONE:
                return k, failure_reason(sim.plant, code, idx, sim.data.time)
        return k, None
