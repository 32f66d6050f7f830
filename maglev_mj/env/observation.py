"""What the agent observes: the sensor readings and the reference, element by element, normalised.

Each element is ``(raw - offset) / scale`` of a raw quantity in SI units, clipped to
``[-bound, bound]``, as :func:`observation_elements` lists them (name, unit, offset, scale,
meaning, bound). Only what the sensors give and the controller derives from them -- never
MuJoCo's state:

=========================  =====  ================================  =====  ======================================
element                    unit   normalisation                     bound  meaning
=========================  =====  ================================  =====  ======================================
time_s                     s      / sim.duration_s                  2      sampling instant of the readings
position_reading_m         m      (x - start) / trip distance       2      pulse counter: last 18 mm mark passed
position_est_m             m      (x - start) / trip distance       2      gated motion observer's position
speed_est_m_s              m/s    / profile.v_max_m_s               2      gated motion observer's speed
pos_ref_m                  m      (x - start) / trip distance       2      profile position
speed_ref_m_s              m/s    / profile.v_max_m_s               2      profile speed
accel_ref_m_s2             m/s^2  / profile.a_max_m_s2              2      profile acceleration
dc_link_v                  V      / inverter.dc_link_v              2      measured DC-link voltage (full drive)
lev_gap_m/<segment>        m      (g - lev_gap_ref) / 10 mm         5      gap sensor per segment (noisy, delayed)
lateral_m/<segment>        m      / 10 mm                           5      lateral sensor per segment (left +)
id_meas_a/<drive>          A      / (current_limit_pu i_ref_a)      2      measured winding current, d axis
iq_meas_a/<drive>          A      / (current_limit_pu i_ref_a)      2      measured winding current, q axis
=========================  =====  ================================  =====  ======================================

``start`` is ``profile.start_station_m`` and the trip distance the motion's, start to final
stop (:meth:`~maglev_mj.control.profile.Profile.from_params`: the S-curve or the routed trip); the measured
currents are the current sensors' line-current vectors turned into the ESTIMATED rotor
frame (the angle observer's theta_hat, as the current loop sees them) and into winding
quantities. With the vehicle on its trip the elements stay within a few units; the bounds
(the observation space's ``Box``) hold twice the physical range: positions and times within the
trip (0 to 1), speeds and accelerations up to their profile maxima, the DC link at its nominal
value and the currents at the limit (1); the gaps within the gap sum (-2.6 to +2.8 on the baseline:
0 to 54 mm) and the lateral sensors within the guidance wheels' few tens of mm. A reading beyond
its bound (a run about to diverge) is clipped, so the observation is always inside the space.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from ..control.controller import CS
from ..control.profile import Profile
from ..control.protocol import Readings
from ..params import Params
from ..vehicle_design import DriveLayout

__all__ = ["ObservationElement", "observation_elements", "Observer", "fill_observation"]

GAP_SCALE_M = 0.01  #: gap and lateral sensors: 10 mm per unit
BOUND = 2.0  #: the clip of the elements whose physical range is [-1, 1] at most (twice it)
GAP_BOUND = 5.0  #: the clip of the gap and lateral sensors (50 mm either side)


class ObservationElement(NamedTuple):
    name: str
    unit: str
    offset: float
    scale: float
    doc: str
    bound: float = BOUND  #: the normalised element is clipped to [-bound, bound]


def observation_elements(params: Params, layout: DriveLayout) -> tuple[ObservationElement, ...]:
    """Every observation element in order (see the module docstring)."""
    prof = Profile.from_params(params)  # the S-curve, or the planned Trip through the route's stops
    x0, dist = prof.start_station_m, prof.end_station_m - prof.start_station_m
    v_max, a_max = params.profile.v_max_m_s, params.profile.a_max_m_s2
    i_max = params.controller.current_limit_pu * params.lsm.i_ref_a
    E = ObservationElement
    out = [E("time_s", "s", 0.0, params.sim.duration_s, "sampling instant of the readings"),
           E("position_reading_m", "m", x0, dist, "pulse counter: the last position mark passed"),
           E("position_est_m", "m", x0, dist, "gated motion observer's position estimate"),
           E("speed_est_m_s", "m/s", 0.0, v_max, "gated motion observer's speed estimate"),
           E("pos_ref_m", "m", x0, dist, "profile position"),
           E("speed_ref_m_s", "m/s", 0.0, v_max, "profile speed"),
           E("accel_ref_m_s2", "m/s^2", 0.0, a_max, "profile acceleration"),
           E("dc_link_v", "V", 0.0, params.inverter.dc_link_v, "measured DC-link voltage of the full drive")]
    out += [E(f"lev_gap_m/{s}", "m", params.lev_gap_ref_m, GAP_SCALE_M, "gap sensor reading", GAP_BOUND) for s in
            layout.segment_names]
    out += [E(f"lateral_m/{s}", "m", 0.0, GAP_SCALE_M, "lateral sensor reading, left +", GAP_BOUND)
            for s in layout.segment_names]
    out += [E(f"id_meas_a/{d}", "A", 0.0, i_max, "measured d-axis winding current, estimated frame") for d in
            layout.drive_names]
    out += [E(f"iq_meas_a/{d}", "A", 0.0, i_max, "measured q-axis winding current, estimated frame") for d in
            layout.drive_names]
    return tuple(out)


class Observer:
    """Builds the observation vector from a :class:`Readings` and the controller's status vector.

    ``i_fac``: the connection's line/winding current factor (1 for Y).
    """

    def __init__(self, params: Params, layout: DriveLayout, *, i_fac: complex):
        el = observation_elements(params, layout)
        self.elements = el
        self.names = tuple(e.name for e in el)
        self.bound = np.array([e.bound for e in el], np.float32)  #: (size,) the clip of each element
        # (3, size): offset, 1/scale and bound of each element, the compiled fill's one normalisation argument
        self._norm = np.array([[e.offset for e in el], [1.0 / e.scale for e in el], self.bound.astype(float)])
        self._n_seg, self._n_drives = layout.n_segments, layout.n_drives
        self._i_fac = complex(i_fac)

    @property
    def size(self) -> int:
        return len(self.names)

    def __call__(self, r: Readings, status: np.ndarray) -> np.ndarray:
        """(size,) float32 observation (a new array), each element within its bound."""
        theta = float(status[CS.theta_hat_rad])
        to_rotor = complex(math.cos(theta), -math.sin(theta)) / self._i_fac  # line -> winding, estimated frame
        out = np.empty(self.size, np.float32)
        fill_observation(r.time_s, r.position_m, float(status[CS.x_hat_m]), float(status[CS.v_hat_m_s]), r.pos_ref_m,
                         r.speed_ref_m_s, r.accel_ref_m_s2, r.dc_link_v, r.lev_gap_m, r.lateral_m, r.line_current_a,
                         to_rotor, self._norm, out)
        return out


@numba.njit(cache=True)
def fill_observation(time_s, position_m, x_hat_m, v_hat_m_s, x_ref_m, v_ref_m_s, a_ref_m_s2, dc_link_v, lev_gap_m,
                     lateral_m, line_current_a, to_rotor, norm, out):
    """``out[i] = (raw_i - offset[i]) * inv_scale[i]``, clipped to ``[-bound[i], bound[i]]``, in
    :func:`observation_elements` order (compiled); ``norm`` (3, size): the rows offset, inv_scale, bound.

    ``lev_gap_m``, ``lateral_m`` (n_seg,) sensor readings; ``line_current_a`` (n_drives,)
    complex measured line currents, turned by ``to_rotor`` into winding currents in the
    estimated rotor frame (d, then q, per drive).
    """
    offset, inv_scale, bound = norm[0], norm[1], norm[2]
    k = 0
    for x in (time_s, position_m, x_hat_m, v_hat_m_s, x_ref_m, v_ref_m_s, a_ref_m_s2, dc_link_v):
        out[k] = (x - offset[k]) * inv_scale[k]
        k += 1
    for x in lev_gap_m:
        out[k] = (x - offset[k]) * inv_scale[k]
        k += 1
    for x in lateral_m:
        out[k] = (x - offset[k]) * inv_scale[k]
        k += 1
    nd = line_current_a.shape[0]
    for j in range(nd):
        i_w = line_current_a[j] * to_rotor
        out[k + j] = (i_w.real - offset[k + j]) * inv_scale[k + j]
        out[k + nd + j] = (i_w.imag - offset[k + nd + j]) * inv_scale[k + nd + j]
    for i in range(out.shape[0]):  # the bounds of the observation space
        out[i] = min(max(out[i], -bound[i]), bound[i])
