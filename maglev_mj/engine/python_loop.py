"""The Python engine: the plant compiled, only the controller's ``step`` in Python, any controller.

Each period is one ``next()`` of the compiled generator :func:`~maglev_mj.engine.period.plant_periods`
(the rest of period k after the controller, then period k + 1 up to its readings) and one
``controller.step(readings)``. The generator's arguments -- every kernel bundle -- are unboxed once a
noise block (0.1-1 s of simulated time), not once a period: that per-call unboxing had been most of the
Python engine's time. The arithmetic is the compiled loop's (the same inlined kernels), so with the
built-in controller it gives the compiled engine's result bit for bit; the component-by-component
oracle stays :class:`~maglev_mj.engine.reference.ReferenceLoop` (``engine="reference"``).
"""

from __future__ import annotations

import numpy as np

from ..control.compiled import USER_READINGS
from ..control.controller import OUTPUTS, STATUS, VectorController
from ..control.protocol import Readings
from ..plant import FAIL_NONE
from .failure import failure_reason
from .period import plant_periods
from .record import ControllerSignals

__all__ = ["PythonLoop", "foreign_signals", "loop_readings"]

assert USER_READINGS == ("time_s", "position_m", "position_mark_m", "dc_link_v", "pos_ref_m", "speed_ref_m_s",
                         "accel_ref_m_s2"), "loop_readings unpacks the UR vector in this order"


def foreign_signals(n_drives: int) -> ControllerSignals:
    """The recorder's controller signals for a controller other than the built-in one: its internal
    channels unknown (NaN); the loop writes the profile's reference into ``status``."""
    return ControllerSignals(status=np.full(len(STATUS), np.nan), out=np.full((len(OUTPUTS), n_drives), np.nan),
                             out_vdq_v=np.full(n_drives, complex(np.nan, np.nan)))


def loop_readings(sim, ur: np.ndarray) -> Readings:
    """The :class:`~maglev_mj.control.protocol.Readings` of the period whose scalars are ``ur``
    (:data:`~maglev_mj.control.compiled.UR`) and whose array readings are in ``sim``'s scratch (copied)."""
    sc = sim._scratch
    time_s, position_m, mark_m, dc_link_v, pos_ref_m, speed_ref_m_s, accel_ref_m_s2 = ur.tolist()  # UR order
    return Readings(time_s=time_s, position_m=position_m, position_mark_m=mark_m, lev_gap_m=sc.gap_reading_m.copy(),
                    lateral_m=sc.lateral_reading_m.copy(), line_current_a=sc.line_current_reading_a.copy(),
                    dc_link_v=dc_link_v, pos_ref_m=pos_ref_m, speed_ref_m_s=speed_ref_m_s,
                    accel_ref_m_s2=accel_ref_m_s2, layout=sim.layout)


class PythonLoop:
    """The periods of one :class:`~maglev_mj.sim.Simulation` with its controller stepped from Python
    (state in the simulation, passed in, as for :class:`~maglev_mj.engine.reference.ReferenceLoop`)."""

    def __init__(self, sim):
        ctrl, nd = sim.controller, sim.n_drives
        self.foreign = not isinstance(ctrl, VectorController)
        self.signals = foreign_signals(nd) if self.foreign else ControllerSignals(status=ctrl.status, out=ctrl.out,
                                                                                     out_vdq_v=ctrl.v_dq)
        self.user_readings = np.zeros(len(USER_READINGS))
        self.command = np.zeros((2, nd))  # what the controller answered, over the next period
        self.readings: Readings | None = None

    def periods(self, sim, k0: int, k1: int) -> tuple[int, str | None]:
        """Periods ``k0 .. k1 - 1`` of ``sim``; returns ``(k_next, failure_reason_or_None)``."""
        from .reference import ControllerFailed, controller_command

        sens, ctrl, nd, cmd = sim.sensors, sim.controller, sim.n_drives, self.command
        profile = sim._profile
        k = k0
        while k < k1:
            if k >= sens.noise_base + sens.noise_block_periods:
                sens.next_noise_block()
            end = min(k1, sens.noise_base + sens.noise_block_periods)
            gen = plant_periods(sim._mj, sim.plant.kernel, sens.kernel, sim._drives, sim._recorder, sim._scratch,
                                sim._state, self.signals, (profile.table, profile.start_station_m), self.foreign,
                                (self.user_readings, cmd), k, end, sim._n_rec, sens.noise_base)
            kk, n_rec, code, idx = next(gen)
            while code == FAIL_NONE and kk < end:  # the readings of period kk are ready
                r = self.readings = loop_readings(sim, self.user_readings)
                try:
                    cmd[0], cmd[1] = controller_command(ctrl, r, nd, kk, r.time_s)
                except ControllerFailed as exc:  # period kk not done
                    return kk, str(exc)
                kk, n_rec, code, idx = next(gen)
                sim._n_rec = n_rec
            k = kk
            if code != FAIL_NONE:
                return k, failure_reason(sim.plant, code, idx, sim.data.time)
        return k, None
