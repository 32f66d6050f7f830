"""A controller at current level: the user gives id, iq per drive, the built-in current loops do the rest.

:class:`CurrentController` implements :class:`~maglev_mj.control.protocol.Controller` from the
built-in controller's building blocks (core install only, no gymnasium): the two position
observers (:class:`~maglev_mj.sensing.estimator.PositionEstimator`) and, per drive, a
:class:`~maglev_mj.control.loops.CurrentLoop` with decoupling and back-EMF feed-forward. The
velocity and vertical loops are left out: the d and q winding-current commands of every drive
come from :meth:`CurrentController.currents`, which a subclass overrides (the default returns
:attr:`~CurrentController.current_command_a`, set from outside between periods: the
Gymnasium environment's path). Everything else is the built-in controller's
(:mod:`maglev_mj.control.controller`), step for step:

    position reading -> angle observer (every mark) -> theta_hat, omega_hat
                     -> gated motion observer      -> x_hat, v_hat (attributes, before currents())
    currents(readings) -> (n_drives,) id + j iq (A, winding current, estimated rotor frame)
                     -> limited to controller.current_limit_pu * lsm.i_ref_a (d first; lower with the
                        thermal foldback, controller.thermal_foldback_pu: control/foldback.py)
                     -> current loop per drive on the measured line current in the
                        estimated frame, back-EMF psi from the thrust law at the drive's
                        sensed LSM gap -> winding voltage, shortened to the linear range
                     -> pole voltage |V|, angle = arg + theta_hat + 1.5 omega_hat T

The observers predict with the thrust the commanded iq gives (the thrust law at the mean
sensed gap) less the drag the force laws estimate, over the operator's mass preset.

Sign convention (the package's, :mod:`maglev_mj.magnetics`): iq > 0 pushes forward; id < 0 adds
lift (the LSM's active lift per unit id is negative).

    class Hold(CurrentController):
        def currents(self, r):
            return np.full(self.n_drives, complex(-0.2, 0.1) * self.i_ref_a)  # some lift, some thrust

    maglev run scenarios/baseline.toml --controller my_file.py:Hold
"""

from __future__ import annotations

import math

import numpy as np

from ..drive.lsm import DELTA_CURRENT_FACTOR, DELTA_VOLTAGE_FACTOR
from ..magnetics import WAVENUMBER_PER_M, ForceLaws, lsm_per_unit, segment_forces
from ..params import Params
from ..sensing.estimator import PositionEstimator
from ..vehicle_design import DriveLayout, initial_station_m
from .controller import CS, STATUS
from .foldback import foldback_limit, foldback_replica_step
from .loops import CurrentLoop, limit_currents
from .protocol import Command, Readings

__all__ = ["CurrentController"]

_SQRT3 = math.sqrt(3.0)


class CurrentController:
    """Current loops per drive under the commands :meth:`currents` gives (Python, any engine).

    Subclass and override :meth:`currents` (call ``super().reset(params)`` first if you override
    :meth:`reset`). Constructed as ``ClassName(params)``, so ``--controller FILE.py:ClassName`` loads it.

    Attributes (read them in :meth:`currents`; SI units):
        params, layout: the scenario's parameters and :class:`~maglev_mj.vehicle_design.DriveLayout`.
        n_drives, i_ref_a, i_max_a: drives, the LSM's 1 pu current and the current limit (A).
        x_hat_m, v_hat_m_s: the gated motion observer's position and speed of this period
            (updated before :meth:`currents` is called); theta_hat_rad, omega_hat_rad_s: the
            angle observer's electrical angle and speed.
        current_command_a: (n_drives,) complex id + j iq (A): what the default :meth:`currents`
            returns, set in place between periods (the environment's action).
        status: the built-in controller's status vector (:data:`~maglev_mj.control.controller.CS`
            indices): x_hat, v_hat, theta_hat, the reference and the observers' model acceleration.
    """

    def __init__(self, params: Params):
        self.reset(params)

    def reset(self, params: Params) -> None:
        """Observers, current-loop integrators and the command back to zero for ``params``."""
        c, lsm = params.controller, params.lsm
        self.params = params
        self.layout = lay = DriveLayout.from_params(params)
        T = params.pwm_period_s
        x0 = initial_station_m(params)
        self.period_s = T
        self.n_drives = nd = lay.n_drives
        self.share = lay.drive_share
        self.segments_of_drive = [np.flatnonzero(lay.drive_of_segment == k) for k in range(nd)]
        self.laws_c = ForceLaws().constants
        self.gap_sum_m = params.magnets.gap_sum_m
        self.i_ref_a = lsm.i_ref_a
        self.limit_pu = c.current_limit_pu
        self.i_max_a = c.current_limit_pu * lsm.i_ref_a
        self.mass_kg = params.mass_preset_kg
        self.angle_estimator = PositionEstimator(period_s=T, bandwidth_hz=c.estimator_bandwidth_hz,
                                                 initial_position_m=x0)
        self.motion_estimator = PositionEstimator(period_s=T, bandwidth_hz=c.estimator_bandwidth_hz,
                                                  initial_position_m=x0, gate_fraction=0.25)
        self.loops = [CurrentLoop(resistance_ohm=lsm.resistance_ohm * s, inductance_h=lsm.inductance_h * s,
                                  bandwidth_hz=c.current_bandwidth_hz, period_s=T,
                                  predict=c.current_delay_compensation == "predictor") for s in self.share]
        self.v_fac = 1.0 + 0j if lsm.connection == "y" else DELTA_VOLTAGE_FACTOR
        self.i_fac = 1.0 + 0j if lsm.connection == "y" else DELTA_CURRENT_FACTOR
        self.current_command_a = np.zeros(nd, complex)
        #: (n_drives,) each drive's own heatsink replica (pu^2) of the thermal foldback (controller.thermal_foldback_pu)
        self.thermal_pu2 = np.zeros(nd)
        self._fb_from, self._fb_to = c.thermal_foldback_pu, params.inverter.heatsink_limit_pu
        self._fb_gain = -math.expm1(-T / params.inverter.heatsink_time_constant_s)
        self.status = np.zeros(len(STATUS))
        self.x_hat_m, self.v_hat_m_s, self.theta_hat_rad, self.omega_hat_rad_s = x0, 0.0, WAVENUMBER_PER_M * x0, 0.0

    def currents(self, readings: Readings) -> np.ndarray:
        """This period's (n_drives,) complex id + j iq commands (A, winding current, estimated rotor frame).

        Override it. The default returns :attr:`current_command_a` (set from outside). The
        estimates of this period (:attr:`x_hat_m`, :attr:`v_hat_m_s`, ...) are already updated.
        """
        return self.current_command_a

    def step(self, r: Readings) -> Command:
        """One PWM period: readings at ``t_k`` -> a fresh pole-voltage command for the next period."""
        accel = self.status[CS.accel_model_m_s2]
        x_ang, v_ang = self.angle_estimator.update(r.position_m, r.position_mark_m, accel)
        x_hat, v_hat = self.motion_estimator.update(r.position_m, r.position_mark_m, accel)
        theta = WAVENUMBER_PER_M * x_ang
        omega = WAVENUMBER_PER_M * v_ang
        self.x_hat_m, self.v_hat_m_s, self.theta_hat_rad, self.omega_hat_rad_s = x_hat, v_hat, theta, omega
        given_a = np.asarray(self.currents(r), complex)
        if given_a.shape != (self.n_drives,):
            raise ValueError(f"{type(self).__name__}.currents returned shape {given_a.shape}, "
                             f"expected ({self.n_drives},) complex id + j iq")
        gaps = np.asarray(r.lev_gap_m, float)
        g1_mean = float(np.sum(gaps)) / len(gaps)
        f_mean = segment_forces(self.laws_c, g1_mean, self.gap_sum_m - g1_mean, 0.0, v_hat, 0.0, 1.0)
        drag_hat, th_pu_total = f_mean[1], f_mean[2]
        to_rotor = complex(math.cos(theta), -math.sin(theta)) / self.i_fac
        ahead = theta + 1.5 * omega * self.period_s  # mean rotor angle over the period the command acts in
        to_pole = complex(math.cos(ahead), math.sin(ahead)) / self.v_fac
        iq_applied = 0.0
        v_mag, angle = np.empty(self.n_drives), np.empty(self.n_drives)  # the Command's own arrays
        for k, loop in enumerate(self.loops):
            share = self.share[k]
            given = given_a[k]
            limit = self.limit_pu
            if self._fb_from > 0.0:  # the drive's thermal foldback (control/foldback.py), from its own replica
                limit = foldback_limit.py_func(limit, self._fb_from, self._fb_to, self.thermal_pu2[k])
            id_pu, iq_pu = limit_currents(given.real / self.i_ref_a, given.imag / self.i_ref_a, limit)
            iq_applied += iq_pu * share
            segs = self.segments_of_drive[k]
            g3_k = self.gap_sum_m - float(np.sum(gaps[segs])) / len(segs)
            psi = lsm_per_unit(self.laws_c, g3_k, 0.0)[0] * share / (1.5 * WAVENUMBER_PER_M * self.i_ref_a)
            v_max = r.dc_link_v * share / _SQRT3 * abs(self.v_fac)
            i_meas = complex(r.line_current_a[k]) * to_rotor  # winding current in the estimated frame
            if self._fb_from > 0.0:
                self.thermal_pu2[k] = foldback_replica_step.py_func(self.thermal_pu2[k], self._fb_gain, i_meas,
                                                                    self.i_ref_a)
            v_dq = loop.update(i_cmd=complex(id_pu, iq_pu) * self.i_ref_a, i_meas=i_meas, omega_e=omega, psi_wb=psi,
                               v_max=v_max)
            v_pole = v_dq * to_pole
            v_mag[k] = math.sqrt(v_pole.real * v_pole.real + v_pole.imag * v_pole.imag)
            angle[k] = math.atan2(v_pole.imag, v_pole.real)
        drag_signed = drag_hat if v_hat >= 0 else -drag_hat
        st = self.status
        st[CS.accel_model_m_s2] = (iq_applied * th_pu_total - drag_signed) / self.mass_kg
        st[CS.x_hat_m], st[CS.v_hat_m_s], st[CS.theta_hat_rad], st[CS.iq_applied_pu] = x_hat, v_hat, theta, iq_applied
        st[CS.x_ref_m], st[CS.v_ref_m_s], st[CS.a_ref_m_s2] = r.pos_ref_m, r.speed_ref_m_s, r.accel_ref_m_s2
        return Command(v_mag, angle)
