"""The 2D reduced model: longitudinal motion plus the heave of primary and secondary.

The paper's own pairing: a 2D (vertical + longitudinal) model for the control study beside
the 6-DOF one. Same force laws (vehicle totals at one even gap), same sensors, same
controller, inverter and LSM (one drive), same wheels (the four of a kind in parallel);
only the mechanics differ, integrated with :func:`scipy.integrate.ode` (Dormand-Prince
5(4), adaptive) across each PWM period with the period-mean currents held, as in the 3D loop.

State ``y = (x, v, g1, g1_dot, z_s, z_s_dot)``: station (m) and speed (m/s) of the vehicle,
levitation gap g1 (m) of the primary and its rate, secondary height change (m) from its
rest and its rate. The secondary suspension spring carries the secondary's weight at zero
deflection, as in the MJCF model.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import ode

from .control.controller import VectorController
from .drive.inverter import Inverter
from .drive.lsm import LSM
from .magnetics import WAVENUMBER_PER_M, ForceLaws
from .model import Layout, suspension_constants
from .params import STANDARD_GRAVITY_M_S2, Params
from .sensing.sensors import Sensors
from .vehicle_design import modal_design_mass

__all__ = ["Reduced2D"]

G = STANDARD_GRAVITY_M_S2


class Reduced2D:
    """Vertical + longitudinal model of one scenario (straight track), one drive."""

    def __init__(self, params: Params):
        self.params = params
        v, w, mg = params.vehicle, params.wheels, params.magnets
        self.laws = ForceLaws()
        self.m_total = v.mass_kg
        self.m_p = v.primary_mass_kg
        self.m_s = v.secondary_mass_kg
        self.k_s, self.c_s = suspension_constants(params)["susp_vertical"]
        m_share = v.mass_kg / 4
        self.k_start = 4 * w.start_off_stiffness_n_m
        self.c_start = 4 * 2 * w.damping_ratio * math.sqrt(w.start_off_stiffness_n_m * m_share)
        self.k_up = 4 * w.guidance_stiffness_n_m
        self.c_up = 4 * 2 * w.damping_ratio * math.sqrt(w.guidance_stiffness_n_m * m_share)
        self.face_gap_m = mg.lev_gap_rest_m + w.shim_m  # g1 at which the start-off wheels touch
        self.upstop_gap_m = mg.lev_gap_rest_m + w.vertical_travel_m  # g1 at which the vertical limit wheels touch
        self.gap_sum_m = mg.gap_sum_m
        self.period_s = params.pwm_period_s
        self.n_periods = int(round(params.sim.duration_s / self.period_s))
        lay = Layout.from_params(params)
        n = mg.segments_per_side
        seg_xy = np.array([(x, y) for y in (lay.array_y_m, -lay.array_y_m) for x in lay.segment_x_m])
        self.n_seg = 2 * n
        self.lsm = LSM(params.lsm)
        self.inverter = Inverter(params.inverter)
        self.sensors = Sensors(params, n_segments=self.n_seg, n_drives=1, n_periods=self.n_periods)
        self.controller = VectorController(params, drive_of_segment=np.zeros(self.n_seg, int), segment_xy_m=seg_xy,
                                           modal_mass=modal_design_mass(params),
                                           initial_position_m=params.profile.start_station_m)
        self._ipu = (0.0, 0.0)

    # ---------------------------------------------------------------- forces

    def wheel_force_n(self, g1: float, g1_dot: float) -> tuple[float, float]:
        """(start-off up, vertical-limit down) wheel forces (N, >= 0)."""
        pen = self.face_gap_m - g1
        f_start = max(self.k_start * pen - self.c_start * g1_dot, 0.0) if pen > 0 else 0.0
        pen_up = g1 - self.upstop_gap_m
        f_up = max(self.k_up * pen_up + self.c_up * g1_dot, 0.0) if pen_up > 0 else 0.0
        return f_start, f_up

    def magnetic(self, g1: float, v: float, id_pu: float, iq_pu: float):
        """(thrust, drag magnitude, EDS lift, Lp, La) totals (N)."""
        L = self.laws
        g3 = self.gap_sum_m - g1
        return (L.thrust_per_pu_n(g3, 0.0) * iq_pu, L.eds_drag_n(g1, v), L.eds_lift_n(g1, v),
                L.lift_lsm_passive_n(g3, 0.0), L.lift_lsm_active_per_pu_n(g3, 0.0) * id_pu)

    def rhs(self, t, y):
        x, v, g1, g1d, zs, zsd = y
        id_pu, iq_pu = self._ipu
        th, dr, fl, lp, la = self.magnetic(g1, v, id_pu, iq_pu)
        f_start, f_up = self.wheel_force_n(g1, g1d)
        susp = -self.k_s * (zs - (g1 - self._g1_0)) - self.c_s * (zsd - g1d)  # on the secondary, beyond its weight
        acc_x = (th - math.copysign(dr, v) if v != 0.0 else th) / self.m_total
        acc_p = (fl + lp + la + f_start - f_up - self.m_total * G - susp) / self.m_p  # the spring passes m_s g down
        acc_s = susp / self.m_s
        return [v, acc_x, g1d, acc_p, zsd, acc_s]

    # ---------------------------------------------------------------- the loop

    def rest_gap_m(self) -> float:
        """g1 at rest on the (shimmed) start-off wheels, wheels deflected by W - Lp."""
        g = self.face_gap_m
        for _ in range(20):
            lp = self.laws.lift_lsm_passive_n(self.gap_sum_m - g, 0.0)
            g = self.face_gap_m - (self.m_total * G - lp) / self.k_start
        return g

    def run(self) -> dict[str, np.ndarray]:
        """Simulate to ``sim.duration_s``; returns channels (a subset of :mod:`maglev_mj.channels`)."""
        p = self.params
        T = self.period_s
        g1_0 = self._g1_0 = self.rest_gap_m()
        y0 = [p.profile.start_station_m, 0.0, g1_0, 0.0, 0.0, 0.0]
        solver = ode(self.rhs).set_integrator("dopri5", rtol=1e-8, atol=1e-10, nsteps=100000)
        solver.set_initial_value(y0, 0.0)
        names = ["time_s", "station_m", "speed_m_s", "lev_gap_mean_m", "secondary_gap_m", "thrust_n", "drag_n",
                 "lift_eds_n", "lift_lsm_passive_n", "lift_lsm_active_n", "id_a", "iq_a", "current_pu",
                 "power_w", "levitated", "speed_ref_m_s", "speed_est_m_s", "wheel_start_off_n", "wheel_limit_n"]
        every = p.record_every_periods
        out = np.full((self.n_periods // every + 1, len(names)), np.nan)
        n_rec = 0
        i_ref = p.lsm.i_ref_a
        vdc = p.inverter.dc_link_v
        v_mag, ang = 0.0, 0.0
        zero = np.zeros(self.n_seg)
        wall0 = time.perf_counter()
        for k in range(self.n_periods):
            t = solver.t
            x, v, g1, g1d, zs, zsd = solver.y
            theta, omega = WAVENUMBER_PER_M * x, WAVENUMBER_PER_M * v
            r = self.sensors.read(time_s=t, station_m=x, lev_gap_m=zero + g1, lateral_m=zero,
                                  line_current_a=[self.lsm.line_current_ab(theta)], dc_link_v=vdc)
            cmd = self.controller.step(r)
            psi = self.laws.thrust_per_pu_n(self.gap_sum_m - g1, 0.0) / (1.5 * WAVENUMBER_PER_M * i_ref)
            intervals = self.inverter.period(v_mag, ang, dc_link_v=vdc, period_s=T)
            res = self.lsm.step(intervals, theta_e_start=theta, omega_e=omega, psi_wb=psi)
            v_mag, ang = float(cmd.v_mag_v[0]), float(cmd.angle_rad[0])
            i = res.i_dq_mean
            self._ipu = (i.real / i_ref, i.imag / i_ref)
            th, dr, fl, lp, la = self.magnetic(g1, v, *self._ipu)
            f_start, f_up = self.wheel_force_n(g1, g1d)
            solver.integrate(t + T)
            if not solver.successful():
                raise RuntimeError(f"2D model: integrator failed at t = {t:.4f} s")
            if k % every:
                continue
            cs = self.controller.state
            out[n_rec] = (t, x, v, g1, g1_0 + zs, th, dr, fl, lp, la, i.real, i.imag, abs(i) / i_ref,
                      res.energy_in_j / T, 1.0 if f_start <= 0.0 else 0.0, cs.v_ref_m_s, cs.v_hat_m_s,
                      f_start, f_up)
            n_rec += 1
        self.wall_time_s = time.perf_counter() - wall0
        return {name: out[:n_rec, j].copy() for j, name in enumerate(names)}
