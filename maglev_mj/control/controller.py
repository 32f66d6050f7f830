"""The vector controller of the paper's Figure 7: sensors in, inverter commands out.

Once per PWM period, on a :class:`~maglev_mj.sensing.sensors.Readings` only:

    position marks -> angle observer -> theta_hat, omega_hat; gated motion observer -> x_hat, v_hat
    profile(t) -> velocity loop -> thrust command -> IqCMD = F / Th_per_pu(g3_hat)
    mass preset + gap sensors -> vertical loop -> La command per drive -> IdCMD = La / La_per_pu(g3_hat)
    current limit (d first) -> current loops (measured line currents in the estimated frame)
    -> winding voltage dq -> pole voltage |V| and angle = arg(V_dq) + theta_hat + 1.5 w_hat T

The angle advance ``1.5 w_hat T`` accounts for the computation delay: the command computed
from the samples at ``t_k`` is applied over ``[t_k + T, t_k + 2T]``, whose mean rotor angle
lies 1.5 periods ahead of the sample.

The controller's model knowledge is design data (the fitted force laws, the layout of the
segments, the operator's mass preset, the windings' nominal R and L) -- never MuJoCo's state.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from ..drive.lsm import DELTA_CURRENT_FACTOR, DELTA_VOLTAGE_FACTOR
from ..magnetics import WAVENUMBER_PER_M, ForceLaws
from ..params import Params
from ..sensing.estimator import PositionEstimator
from ..sensing.sensors import Readings
from .loops import CurrentLoop, VelocityLoop, VerticalLoop, limit_currents
from .profile import Profile

_SQRT3 = math.sqrt(3.0)


@dataclass
class Command:
    """What the controller sends to the inverters for the next period (per drive, pole voltage)."""

    v_mag_v: np.ndarray  # (n_drives,) pole-voltage space-vector magnitude, V (phase peak)
    angle_rad: np.ndarray  # (n_drives,) its angle in the stationary frame, rad


@dataclass
class ControllerState:
    """The controller's internal signals of the last period, for recording (SI)."""

    x_hat_m: float = 0.0
    v_hat_m_s: float = 0.0
    theta_hat_rad: float = 0.0
    x_ref_m: float = 0.0
    v_ref_m_s: float = 0.0
    a_ref_m_s2: float = 0.0
    thrust_cmd_n: float = 0.0
    lift_active_cmd_n: float = 0.0
    vertical_engaged: bool = False
    lev_gap_ref_m: float = 0.0


class Controller:
    """Velocity, vertical and current loops around a position observer.

    Args:
        params: scenario parameters (the controller uses only design data from them).
        drive_of_segment: (n_seg,) index of the drive feeding each magnet segment.
        segment_xy_m: (n_seg, 2) body-frame x, y of each segment (m).
        modal_mass: heave mass (kg), pitch and roll inertia (kg m^2) the vertical loop designs for.
        initial_position_m: where the vehicle is known to stand at start.
    """

    def __init__(self, params: Params, *, drive_of_segment: np.ndarray, segment_xy_m: np.ndarray,
                 modal_mass: tuple[float, float, float], initial_position_m: float):
        c, lsm, inv = params.controller, params.lsm, params.inverter
        self.params = params
        self.period_s = T = params.pwm_period_s
        self.drive_of_segment = np.asarray(drive_of_segment, int)
        self.n_seg = len(self.drive_of_segment)
        self.n_drives = nd = int(self.drive_of_segment.max()) + 1
        self.seg_count = np.bincount(self.drive_of_segment, minlength=nd).astype(float)
        self.share = self.seg_count / self.n_seg  # each drive's share of the machine
        self.laws = ForceLaws()
        self.gap_sum_m = params.magnets.gap_sum_m
        self.i_ref_a = lsm.i_ref_a
        self.limit_pu = c.current_limit_pu
        self.mass_kg = params.mass_preset_kg
        self.connection = lsm.connection
        self.profile = Profile.from_params(params)

        # the motor angle follows every position reading; the velocity loop's motion estimate
        # rejects readings the thrust/mass model cannot explain (innovation > a quarter mark)
        self.angle_estimator = PositionEstimator(period_s=T, bandwidth_hz=c.estimator_bandwidth_hz,
                                                 initial_position_m=initial_position_m)
        self.motion_estimator = PositionEstimator(period_s=T, bandwidth_hz=c.estimator_bandwidth_hz,
                                                  initial_position_m=initial_position_m, gate_fraction=0.25)
        self.velocity = VelocityLoop(mass_kg=self.mass_kg, bandwidth_hz=c.speed_bandwidth_hz,
                                     position_gain=c.position_gain)
        self.vertical = VerticalLoop(
            laws=self.laws, segment_xy_m=segment_xy_m, drive_of_segment=self.drive_of_segment,
            mass_kg=self.mass_kg, modal_mass=modal_mass, gap_sum_m=self.gap_sum_m,
            lev_gap_ref_m=params.lev_gap_ref_m, bandwidth_hz=c.gap_bandwidth_hz,
            damping_ratio=c.gap_damping_ratio, observer_hz=c.gap_observer_hz, period_s=T,
            gap_ramp_m_s=c.gap_ramp_m_s, liftoff_speed_m_s=c.liftoff_speed_m_s)
        self.current = [CurrentLoop(resistance_ohm=lsm.resistance_ohm * s, inductance_h=lsm.inductance_h * s,
                                    bandwidth_hz=c.current_bandwidth_hz, period_s=T) for s in self.share]
        # delta: winding voltage = DELTA_VOLTAGE_FACTOR * pole voltage, line current = DELTA_CURRENT_FACTOR * winding
        self._v_fac = 1.0 + 0j if self.connection == "y" else DELTA_VOLTAGE_FACTOR
        self._i_fac = 1.0 + 0j if self.connection == "y" else DELTA_CURRENT_FACTOR
        self.dc_share = self.share  # each drive's DC link is its share of the nominal link
        self.state = ControllerState()
        self.id_cmd_a = np.zeros(nd)
        self.iq_cmd_a = np.zeros(nd)
        self.v_dq = np.zeros(nd, complex)
        self.i_meas_dq = np.zeros(nd, complex)
        self.saturated = np.zeros(nd, bool)
        self._accel_model = 0.0
        self._segments_of_drive = [np.flatnonzero(self.drive_of_segment == k).tolist() for k in range(nd)]
        self._cmd = Command(np.zeros(nd), np.zeros(nd))

    def step(self, r: Readings) -> Command:
        """One PWM period: readings at ``t_k`` -> inverter command for the next period."""
        st = self.state
        T = self.period_s
        laws = self.laws
        x_ang, v_ang = self.angle_estimator.update(r.position_m, r.position_mark_m, self._accel_model)
        x_hat, v_hat = self.motion_estimator.update(r.position_m, r.position_mark_m, self._accel_model)
        theta = WAVENUMBER_PER_M * x_ang
        omega = WAVENUMBER_PER_M * v_ang

        # sensed gaps per drive
        g1 = r.lev_gap_m
        g1_mean = float(np.mean(g1))
        g3_mean = self.gap_sum_m - g1_mean

        # profile and velocity loop
        x_ref, v_p, a_p, _ = self.profile.sample(r.time_s)
        drag_hat = laws.eds_drag_n(g1_mean, v_hat)
        f_cmd = self.velocity.thrust_command_n(x_ref_m=x_ref, v_ref_m_s=v_p, a_ref_m_s2=a_p,
                                               x_hat_m=x_hat, v_hat_m_s=v_hat, drag_hat_n=drag_hat)
        th_pu_total = laws.thrust_per_pu_n(g3_mean, 0.0)
        iq_pu = f_cmd / th_pu_total

        # vertical loop
        lift_cmd = self.vertical.update(lev_gap_m=g1, speed_m_s=v_hat)

        nd = self.n_drives
        vdc = r.dc_link_v
        iq_applied_pu = 0.0
        g1_list = g1.tolist()
        for k in range(nd):
            segs = self._segments_of_drive[k]
            g3_k = self.gap_sum_m - sum(g1_list[i] for i in segs) / len(segs)
            share = self.share[k]
            la_pu = laws.lift_lsm_active_per_pu_n(g3_k, 0.0) * share
            id_pu = lift_cmd[k] / la_pu if lift_cmd[k] != 0.0 else 0.0
            id_pu, iq_k = limit_currents(id_pu, iq_pu, self.limit_pu)
            iq_applied_pu += iq_k * share
            i_cmd = complex(id_pu, iq_k) * self.i_ref_a
            self.id_cmd_a[k], self.iq_cmd_a[k] = i_cmd.real, i_cmd.imag
            # measured current in the estimated rotor frame (winding quantity)
            i_w = r.line_current_a[k] / self._i_fac * cmath.exp(-1j * theta)
            self.i_meas_dq[k] = i_w
            psi = laws.thrust_per_pu_n(g3_k, 0.0) * share / (1.5 * WAVENUMBER_PER_M * self.i_ref_a)
            v_max = vdc * self.dc_share[k] / _SQRT3 * abs(self._v_fac)
            v_dq = self.current[k].update(i_cmd=i_cmd, i_meas=i_w, omega_e=omega, psi_wb=psi, v_max=v_max)
            self.v_dq[k] = v_dq
            self.saturated[k] = self.current[k].saturated
            v_pole = v_dq / self._v_fac * cmath.exp(1j * (theta + 1.5 * omega * T))
            self._cmd.v_mag_v[k] = abs(v_pole)
            self._cmd.angle_rad[k] = cmath.phase(v_pole)

        # observer's model acceleration: the thrust actually commanded, less the drag estimate
        drag_signed = drag_hat if v_hat >= 0 else -drag_hat
        self._accel_model = (iq_applied_pu * th_pu_total - drag_signed) / self.mass_kg

        st.x_hat_m, st.v_hat_m_s, st.theta_hat_rad = x_hat, v_hat, theta
        st.x_ref_m, st.v_ref_m_s, st.a_ref_m_s2 = x_ref, v_p, a_p
        st.thrust_cmd_n = f_cmd
        st.lift_active_cmd_n = float(lift_cmd.sum())
        st.vertical_engaged = self.vertical.engaged
        st.lev_gap_ref_m = self.vertical.g_ref_m if self.vertical.engaged else float("nan")
        return self._cmd
