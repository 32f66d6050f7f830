"""A PD gap controller at current level: only id and iq per drive, the built-in current loops do the rest.

    maglev run scenarios/baseline.toml --controller examples/pd_gap_current_controller.py:PDGapCurrentController

:class:`maglev_mj.control.CurrentController` (core install) keeps the built-in position observers and
the dq current loops with back-EMF feed-forward; a subclass only says which currents it wants,
in :meth:`currents`, from the readings and the observers' ``x_hat_m``, ``v_hat_m_s``. Here:

* speed: PI in position form, ``F = m (a_ref + kv (v_ref - v_hat) + kx (x_ref - x_hat)) + drag_hat``
  at 1 Hz -> iq (the thrust law at the mean sensed LSM gap);
* gap, per drive: a PD with a slow integral on that drive's sensed gap (rate from a 40 Hz tracking
  filter), placed at 6 Hz for the drive's share of the heave mass, kp adding back the negative
  magnetic stiffness, plus the preset ``W - passive lift`` -> id. It engages where the passive lift
  at the rest gap reaches 90 % of the weight, the reference ramping to the flying gap over 1.5 m/s.

(``examples/pd_gap_controller.py`` is the same law written against the voltage-level protocol,
its own observer and current loops included.)
"""

from __future__ import annotations

import math

import numpy as np

from maglev_mj.control import CurrentController, Readings
from maglev_mj.magnetics import ForceLaws
from maglev_mj.params import STANDARD_GRAVITY_M_S2, Params
from maglev_mj.vehicle_design import modal_design_mass


class PDGapCurrentController(CurrentController):
    """PI speed + PD(+I) gap per drive, as id + j iq per drive; ``PDGapCurrentController(params)``."""

    SPEED_HZ, GAP_HZ, GAP_DAMPING, RATE_FILTER_HZ = 1.0, 6.0, 0.7, 40.0
    ENGAGE_FRACTION, RAMP_M_S, RELEASE_M_S = 0.9, 1.5, 0.3

    def reset(self, params: Params) -> None:
        super().reset(params)  # the observers, the current loops; self.layout, self.n_drives, ...
        self.laws = laws = ForceLaws()
        self.weight, self.g_fly = self.mass_kg * STANDARD_GRAVITY_M_S2, params.lev_gap_ref_m
        w = 2 * math.pi * self.SPEED_HZ
        self.kv, self.kx = 2 * w, w * w
        g_rest = params.magnets.lev_gap_rest_m + params.wheels.shim_m
        v = np.linspace(0.0, params.profile.v_max_m_s, 1001)
        lifts = self._passive_lift_n(g_rest, v) >= self.ENGAGE_FRACTION * self.weight
        self.v_engage = float(v[np.argmax(lifts)]) if lifts.any() else 0.8 * v[-1]
        m, w, z = modal_design_mass(params)[0], 2 * math.pi * self.GAP_HZ, self.GAP_DAMPING
        k_neg = max(-laws.heave_stiffness_n_m(self.g_fly, self.v_engage, gap_sum_m=self.gap_sum_m), 0.0)
        s = np.asarray(self.share)  # poles (s^2 + 2 z w s + w^2)(s + w/4) per drive's share of the mass
        self.kp, self.kd, self.ki = s * (m * w * w * (1 + z / 2) + k_neg), s * m * w * (2 * z + 0.25), s * m * w ** 3 / 4
        wf = 2 * math.pi * self.RATE_FILTER_HZ
        self.wf2, self.zwf = wf * wf, 1.6 * wf
        n = self.n_drives
        self.gap_f, self.rate_f, self.integral = np.full(n, g_rest), np.zeros(n), np.zeros(n)
        self.engaged, self.g_start = False, g_rest

    def _passive_lift_n(self, lev_gap_m, speed_m_s):
        """EDS lift + PM attraction to the LSM iron (vehicle total, N) at an even gap."""
        return self.laws.eds_lift_n(lev_gap_m, speed_m_s) + self.laws.lift_lsm_passive_n(self.gap_sum_m - lev_gap_m)

    def currents(self, r: Readings) -> np.ndarray:
        T, laws, x, v = self.period_s, self.laws, self.x_hat_m, self.v_hat_m_s
        gaps = np.asarray(r.lev_gap_m, float)
        g_mean, speed = float(gaps.mean()), abs(v)
        if not self.engaged and speed >= self.v_engage:
            self.engaged, self.g_start, self.integral[:] = True, g_mean + 0.001, 0.0
        elif self.engaged and speed < self.v_engage - self.RELEASE_M_S:
            self.engaged = False
        ramp = min(max((speed - self.v_engage) / self.RAMP_M_S, 0.0), 1.0)
        g_ref = self.g_start + (self.g_fly - self.g_start) * ramp
        drag = math.copysign(laws.eds_drag_n(g_mean, v), v)
        force = self.mass_kg * (r.accel_ref_m_s2 + self.kv * (r.speed_ref_m_s - v) + self.kx * (r.pos_ref_m - x)) + drag
        iq_a = force / laws.thrust_per_pu_n(self.gap_sum_m - g_mean) * self.i_ref_a
        gap = np.array([gaps[segs].mean() for segs in self.segments_of_drive])  # each drive's sensed gap
        self.rate_f += T * (self.wf2 * (gap - self.gap_f) - self.zwf * self.rate_f)  # tracking filter
        self.gap_f += T * self.rate_f
        if not self.engaged:
            return np.full(self.n_drives, complex(0.0, iq_a))
        self.integral += T * (g_ref - gap)
        preset = self.weight - self._passive_lift_n(g_ref, speed)
        lift_n = self.share * preset + self.kp * (g_ref - gap) + self.ki * self.integral - self.kd * self.rate_f
        la_pu = np.array([laws.lift_lsm_active_per_pu_n(self.gap_sum_m - g) for g in gap]) * self.share
        return (lift_n / la_pu) * self.i_ref_a + 1j * iq_a
