"""The three loops of the paper's vector controller (Figure 7), each testable alone.

* :class:`VelocityLoop` -- profile speed vs estimated speed -> thrust command, with the
  feed-forward of mass x acceleration and of the estimated EDS drag.
* :class:`VerticalLoop` -- the LSM active vertical force: preset from the vehicle mass,
  modulated from the gap sensors to hold a reference gap and stabilise heave (and, with one
  drive per segment, pitch and roll) -> active-force command per drive.
* :class:`CurrentLoop` -- d and q PI current control with decoupling and back-EMF
  feed-forward -> the winding voltage vector of one drive.

Everything here runs once per PWM period on sensor-derived quantities only. Signs follow
:mod:`maglev_mj.magnetics` (lift up, La per unit id negative) and :mod:`maglev_mj.drive.lsm`
(dq frame, amplitude-invariant vectors).
"""

from __future__ import annotations

import math

import numpy as np

from ..magnetics import WAVENUMBER_PER_M, ForceLaws
from ..params import STANDARD_GRAVITY_M_S2

TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- velocity


class VelocityLoop:
    """Thrust command from the profile and the estimated motion.

    ``F = m (a_ref + kv (v_ref - v_hat) + kx (x_ref - x_hat)) + D_hat``

    A PI speed loop written in its position form: the integral of the speed error is the
    position error against the profile, which is measured directly, so there is no
    integrator to wind up and the vehicle stops where the profile stops. Gains place a
    critically damped pair at ``bandwidth_hz`` (``kv = 2 w``, ``kx = position_gain * w^2``).
    ``D_hat`` is the drag the force laws predict at the sensed gap and estimated speed.

    Args:
        mass_kg: the operator's mass preset.
        bandwidth_hz: loop bandwidth.
        position_gain: weight of the position term (1 = critically damped, 0 = speed only).
    """

    def __init__(self, *, mass_kg: float, bandwidth_hz: float, position_gain: float = 1.0):
        w = TWO_PI * bandwidth_hz
        self.mass_kg = mass_kg
        self.kv = 2.0 * w
        self.kx = position_gain * w * w

    def thrust_command_n(self, *, x_ref_m: float, v_ref_m_s: float, a_ref_m_s2: float,
                         x_hat_m: float, v_hat_m_s: float, drag_hat_n: float) -> float:
        """Thrust command (N, forward)."""
        acc = a_ref_m_s2 + self.kv * (v_ref_m_s - v_hat_m_s) + self.kx * (x_ref_m - x_hat_m)
        drag = drag_hat_n if v_hat_m_s >= 0.0 else -drag_hat_n
        return self.mass_kg * acc + drag


# --------------------------------------------------------------------------- vertical


class GapObserver:
    """Position and rate of one modal gap coordinate from noisy, sampled gap readings.

    A two-state observer (coordinate, rate) driven by the modelled modal acceleration and
    corrected by the reading, poles at ``bandwidth_hz`` (damping 0.8). Differentiating the
    0.1 mm sensor noise directly at 5 kHz would put metres per second of noise on the rate.
    """

    def __init__(self, *, period_s: float, bandwidth_hz: float, initial: float = 0.0):
        from ..sensing.estimator import observer_gains

        self.dt = period_s
        self.l1, self.l2 = observer_gains(TWO_PI * bandwidth_hz, 0.8, period_s)
        self.x = initial
        self.v = 0.0

    def reset(self, value: float) -> None:
        self.x, self.v = value, 0.0

    def update(self, reading: float, accel: float) -> tuple[float, float]:
        dt = self.dt
        self.x += self.v * dt + 0.5 * accel * dt * dt
        self.v += accel * dt
        err = reading - self.x
        self.x += self.l1 * err
        self.v += self.l2 * err
        return self.x, self.v


class VerticalLoop:
    """Active vertical force per drive: mass preset plus modal gap control.

    The segment gaps ``g_i`` (from the gap sensors) are fitted by a rigid-body plane
    ``g_i = h + x_i theta + y_i phi`` (heave h, pitch theta nose-up, roll phi left-up; x_i,
    y_i the segments' body positions). With one drive (``drive_matrix`` of one row of ones)
    only heave is controlled; with one drive per segment, all three.

    Per mode a PID places ``(s^2 + 2 z w s + w^2)(s + w/4)`` for the modal mass or inertia
    the design data give (primary plus the share of the secondary the suspension passes at
    ``w``), the negative magnetic stiffness at the reference gap compensated in the
    proportional gain. The preset: the force the laws say the operator's mass needs at the
    reference gap and estimated speed, ``W - FL(g_ref, v) - Lp(g_ref)``, split over the
    segments. The command is the preset plus the modal forces, mapped back to the segments
    by least squares.

    Engagement: the pitch and roll loops run from the speed at which the passive lift at
    the sensed rest gap reaches :attr:`ATTITUDE_FRACTION` of the weight (the thrust's pitch
    moment unloads the front wheels before the rear, and pitch is as unstable as heave);
    the heave loop takes over at :attr:`ENGAGE_FRACTION` (``liftoff_speed_m_s`` overrides)
    or as soon as a segment's gap rises off the wheels, and releases below the engagement
    speed minus :attr:`RELEASE_MARGIN_M_S`. Its gap reference ramps
    with speed from 1 mm above the sensed rest gap at engagement to ``lev_gap_ref_m`` over
    ``gap_ramp_m_s``, so lift-off and landing are gentle on the reference but sudden in
    the physics, as in the paper.

    Args:
        laws: total force laws (vehicle totals).
        segment_xy_m: (n_seg, 2) body x, y of each segment (m).
        drive_of_segment: (n_seg,) index of the drive feeding each segment.
        mass_kg: the operator's mass preset (total vehicle).
        modal_mass: (3,) heave mass (kg), pitch and roll inertia (kg m^2) for the PD design.
        gap_sum_m: g1 + g3 (m).
        lev_gap_ref_m, bandwidth_hz, damping_ratio, observer_hz, period_s: see
            :class:`~maglev_mj.params.ControllerParams`.
    """

    ENGAGE_FRACTION = 0.99  # heave loop on at 99% of the weight: just before the passive lift-off
    ATTITUDE_FRACTION = 0.8  # pitch and roll loops on from 80%: thrust's pitch moment unloads the front first
    LIFT_DETECT_M = 0.0015  # 1.5 mm above the rest gap (3x the wheel deflection at rest) is lifting: heave engages
    RELEASE_MARGIN_M_S = 0.3  # hysteresis: release 0.3 m/s below the engagement speed

    def __init__(self, *, laws: ForceLaws, segment_xy_m: np.ndarray, drive_of_segment: np.ndarray,
                 mass_kg: float, modal_mass: tuple[float, float, float], gap_sum_m: float,
                 lev_gap_ref_m: float, bandwidth_hz: float, damping_ratio: float, observer_hz: float,
                 period_s: float, gap_ramp_m_s: float, liftoff_speed_m_s: float = 0.0):
        self.laws = laws
        xy = np.asarray(segment_xy_m, float)
        self.n_seg = n = len(xy)
        self.drive_of_segment = np.asarray(drive_of_segment, int)
        self.n_drives = int(self.drive_of_segment.max()) + 1
        self.weight_n = mass_kg * STANDARD_GRAVITY_M_S2
        self.gap_sum_m = gap_sum_m
        self.g_ref_final = lev_gap_ref_m
        self.ramp_m_s = gap_ramp_m_s
        self.liftoff_override = liftoff_speed_m_s
        self.dt = period_s

        # modal geometry: g = M q, q = (h, theta, phi)
        self.M = np.column_stack([np.ones(n), xy[:, 0], xy[:, 1]])
        self.M_pinv = np.linalg.pinv(self.M)  # (3, n): q from gaps
        # drive-level allocation: a drive's force acts on its segments equally
        B = np.zeros((n, self.n_drives))
        B[np.arange(n), self.drive_of_segment] = 1.0
        self.B = B
        gen = self.M.T @ B  # (3, n_drives): modal generalized force per unit drive force
        rank = np.linalg.matrix_rank(gen)
        self.controlled = np.zeros(3, bool)
        if rank >= 3:
            self.controlled[:] = True
        else:
            self.controlled[0] = True  # heave only (single drive, or too few drives)
        G = gen[self.controlled]
        self.alloc = np.linalg.pinv(G)  # (n_drives, n_controlled): drive forces from modal forces
        self.modal_mass = np.asarray(modal_mass, float)
        self.geom_sq = np.array([n, np.sum(xy[:, 0] ** 2), np.sum(xy[:, 1] ** 2)]) / n  # stiffness scaling
        w = TWO_PI * bandwidth_hz
        z = damping_ratio
        # (s^2 + 2 z w s + w^2)(s + a), a = w/4
        a = w / 4.0
        self.kp_c = w * w + 2.0 * z * w * a
        self.kd_c = 2.0 * z * w + a
        self.ki_c = w * w * a
        self.observers = [GapObserver(period_s=period_s, bandwidth_hz=observer_hz) for _ in range(3)]
        self.integral = np.zeros(3)
        self.engaged = False
        self.rest_gap_m: float | None = None
        self.engage_speed_m_s = float("nan")
        self.attitude_speed_m_s = float("nan")
        self.attitude_active = False
        self._speeds_for_gap = -1.0
        self.g_ref_m = lev_gap_ref_m
        self.preset_n = 0.0
        self.modal_force = np.zeros(3)
        self._last_modal_cmd = np.zeros(3)

    # ---------------------------------------------------------------- helpers

    def passive_lift_n(self, lev_gap_m: float, speed_m_s: float) -> float:
        """EDS lift + Lp (vehicle total, N) the laws give at an even gap."""
        return (self.laws.eds_lift_n(lev_gap_m, speed_m_s)
                + self.laws.lift_lsm_passive_n(self.gap_sum_m - lev_gap_m, 0.0))

    def _engage_speed(self, rest_gap_m: float, fraction: float) -> float:
        """Speed at which the passive lift at the rest gap reaches ``fraction`` of the weight."""
        if self.liftoff_override > 0:
            return self.liftoff_override * fraction / self.ENGAGE_FRACTION
        target = fraction * self.weight_n
        lo, hi = 0.0, 100.0
        if self.passive_lift_n(rest_gap_m, hi) < target:
            return float("inf")  # never lifts at this mass
        for _ in range(60):  # bisection on speed: passive lift rises with speed
            mid = 0.5 * (lo + hi)
            if self.passive_lift_n(rest_gap_m, mid) < target:
                lo = mid
            else:
                hi = mid
        return hi

    def gap_reference_m(self, speed_m_s: float) -> float:
        """Heave gap reference for the estimated speed (ramped above engagement)."""
        g0 = (self.rest_gap_m or self.g_ref_final) + 0.001
        if not math.isfinite(self.engage_speed_m_s):
            return g0
        frac = (abs(speed_m_s) - self.engage_speed_m_s) / self.ramp_m_s
        frac = min(max(frac, 0.0), 1.0)
        s = frac * frac * (3.0 - 2.0 * frac)  # smoothstep: no rate step at either end
        return g0 + (self.g_ref_final - g0) * s

    def modal_stiffness(self, gap_m: float, speed_m_s: float) -> np.ndarray:
        """Net magnetic stiffness (N/m, N m/rad) of heave, pitch, roll at an even gap (negative: unstable)."""
        k = self.laws.heave_stiffness_n_m(gap_m, speed_m_s, gap_sum_m=self.gap_sum_m)
        return k * self.geom_sq

    # ---------------------------------------------------------------- one period

    def update(self, *, lev_gap_m: np.ndarray, speed_m_s: float) -> np.ndarray:
        """Active-force command per drive (N, up) for this period.

        ``lev_gap_m``: (n_seg,) gap sensor readings (m); ``speed_m_s``: estimated speed.
        Returns (n_drives,) forces; zeros while the loop is not engaged.
        """
        q_meas = self.M_pinv @ lev_gap_m
        v = abs(speed_m_s)
        if self.rest_gap_m is None or (not self.engaged and v < 0.5):
            # on the wheels at standstill: learn the rest gap
            g = float(q_meas[0])
            self.rest_gap_m = g if self.rest_gap_m is None else self.rest_gap_m + 0.01 * (g - self.rest_gap_m)
            if abs(self.rest_gap_m - self._speeds_for_gap) > 2e-5:  # re-solve only when the rest gap moved
                self._speeds_for_gap = self.rest_gap_m
                self.engage_speed_m_s = self._engage_speed(self.rest_gap_m, self.ENGAGE_FRACTION)
                self.attitude_speed_m_s = min(self._engage_speed(self.rest_gap_m, self.ATTITUDE_FRACTION),
                                              self.engage_speed_m_s)
        lifting = float(np.max(lev_gap_m)) > self.rest_gap_m + self.LIFT_DETECT_M
        if not self.engaged and (v >= self.engage_speed_m_s or (lifting and v >= self.attitude_speed_m_s)):
            self.engaged = True
            self.integral[0] = 0.0
            self.observers[0].reset(float(q_meas[0]))
        elif self.engaged and v < self.engage_speed_m_s - self.RELEASE_MARGIN_M_S:
            self.engaged = False
        attitude = v >= self.attitude_speed_m_s
        if attitude and not self.attitude_active:
            self.integral[1:] = 0.0
            for i in (1, 2):
                self.observers[i].reset(float(q_meas[i]))
        self.attitude_active = attitude

        m = self.modal_mass
        # observers: predicted modal acceleration from the last modal command and the stiffness model
        k_modal = self.modal_stiffness(self.g_ref_m, v)
        q_ref = np.array([self.g_ref_m, 0.0, 0.0])
        for i, ob in enumerate(self.observers):
            acc = (self._last_modal_cmd[i] - k_modal[i] * (ob.x - q_ref[i])) / m[i] if self.engaged else 0.0
            ob.update(float(q_meas[i]), acc)
        active = self.controlled & np.array([self.engaged, self.attitude_active, self.attitude_active])
        if not active.any():
            self.preset_n = 0.0
            self.modal_force[:] = 0.0
            self._last_modal_cmd[:] = 0.0
            return np.zeros(self.n_drives)

        self.g_ref_m = g_ref = self.gap_reference_m(v)
        q_ref[0] = g_ref
        self.preset_n = self.weight_n - self.passive_lift_n(g_ref, v) if self.engaged else 0.0
        out = np.zeros(3)
        for i in range(3):
            if not active[i]:
                continue
            ob = self.observers[i]
            e = q_ref[i] - ob.x
            self.integral[i] += e * self.dt
            kp = m[i] * self.kp_c - k_modal[i]  # k_modal < 0 adds the unstable stiffness back
            out[i] = kp * e - m[i] * self.kd_c * ob.v + m[i] * self.ki_c * self.integral[i]
        self.modal_force[:] = out
        self._last_modal_cmd[:] = out
        modal = out[self.controlled]
        drive_f = self.alloc @ modal
        # preset: shared over the drives in proportion to their segments
        seg_count = self.B.sum(axis=0)
        drive_f += self.preset_n * seg_count / self.n_seg
        return drive_f


# --------------------------------------------------------------------------- current


class CurrentLoop:
    """d and q PI current control of one drive, in the estimated rotor frame.

    ``v = R_hat i* + j w L_hat i + j w psi_hat + L_hat wc (i* - i) + R_hat wc Int(i* - i)``:
    the PI zero cancels the winding pole (``kp = L wc``, ``ki = R wc``) so each axis
    follows its command at bandwidth ``wc``; the cross-coupling ``j w L i`` and the back-EMF
    ``j w psi`` are fed forward. The voltage is limited to ``v_max`` (the inverter's linear
    range) by shortening it at its angle; the integrator then holds (conditional
    integration), so it does not wind up.

    Args:
        resistance_ohm, inductance_h: the drive's winding R and L (design values).
        bandwidth_hz: current-loop bandwidth.
        period_s: control period.
    """

    def __init__(self, *, resistance_ohm: float, inductance_h: float, bandwidth_hz: float, period_s: float):
        wc = TWO_PI * bandwidth_hz
        self.r, self.l = resistance_ohm, inductance_h
        self.kp = inductance_h * wc
        self.ki = resistance_ohm * wc
        self.dt = period_s
        self.integral = 0j  # V
        self.saturated = False

    def update(self, *, i_cmd: complex, i_meas: complex, omega_e: float, psi_wb: float, v_max: float) -> complex:
        """Winding voltage vector command (dq, V) for this period."""
        err = i_cmd - i_meas
        ff = 1j * omega_e * (self.l * i_meas + psi_wb)
        v_int = self.integral + self.ki * err * self.dt
        v = ff + self.kp * err + v_int
        mag = abs(v)
        if mag > v_max:
            self.saturated = True
            v *= v_max / mag
        else:
            self.saturated = False
            self.integral = v_int
        return v


def limit_currents(id_pu: float, iq_pu: float, limit_pu: float) -> tuple[float, float]:
    """Limit the current vector to ``limit_pu`` with d-axis priority (vertical stability first)."""
    if id_pu > limit_pu:
        id_pu = limit_pu
    elif id_pu < -limit_pu:
        id_pu = -limit_pu
    q_max = math.sqrt(max(limit_pu * limit_pu - id_pu * id_pu, 0.0))
    if iq_pu > q_max:
        iq_pu = q_max
    elif iq_pu < -q_max:
        iq_pu = -q_max
    return id_pu, iq_pu


def electrical_speed(speed_m_s: float) -> float:
    """omega_e = k v (rad/s)."""
    return WAVENUMBER_PER_M * speed_m_s
