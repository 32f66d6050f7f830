"""The emergency brake: the planned motion cut at the brake's trigger and ended by a brake to rest.

From the trigger time ``t_e`` (``brake.emergency_at_s``, or the time the planned motion reaches
``brake.emergency_at_station_m``) the motion table every controller follows is no longer the trip's:
from the trip's state at ``t_e`` (station ``x0``, speed ``v0``, acceleration ``a0``) the reference

1. ramps its acceleration to ``-A`` at jerk ``-J`` (the brake's build-up), where
   ``A = max(brake.emergency_decel_m_s2, -a0)``: an emergency brake never brakes less than the
   service braking already in progress;
2. holds ``-A``;
3. ramps back to zero at ``+J`` (the release) so that speed and acceleration reach zero together,

``J = brake.emergency_jerk_m_s3``. If the speed is too low to reach ``A`` the peak deceleration is
the largest whose build-up and release fit (bisection); from rest (before the start or during a
dwell) the reference stays where it is. Each car's velocity loop follows that reference with its
drives (the LSM's regenerative braking, up to its current limit: what the train's drives can brake
with), as it follows the trip: nothing of the controller changes, only its motion table, so with no
trigger every result is what it was.

Planned stopping distance: ``v0^2 / (2 A)`` for a brake applied at once; the build-up and the release
add to it (:attr:`EmergencyStop.planned_stop_distance_m` is the rows' own). Times in s, stations in m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .motion_table import MotionRows, sample_profile

__all__ = ["EmergencyStop", "emergency_rows", "emergency_trigger_s", "with_emergency"]

_BISECT_IT = 200


def _advance(s: float, v: float, a: float, j: float, dt: float) -> tuple[float, float, float]:
    """State ``(station, speed, accel)`` after ``dt`` at constant jerk ``j`` (the trip planner's integration)."""
    return s + dt * (v + dt * (0.5 * a + dt * j / 6.0)), v + dt * (a + 0.5 * dt * j), a + dt * j


def _brake_segments(v0: float, a0: float, decel: float, jerk: float) -> list[tuple[float, float]]:
    """``(duration_s, jerk_m_s3)`` of the brake from speed ``v0`` > 0 and acceleration ``a0`` to rest."""
    big = max(decel, -a0)

    def build_up(peak):  # duration of the ramp a0 -> -peak, speed at its end
        t1 = (a0 + peak) / jerk
        return t1, v0 + a0 * t1 - 0.5 * jerk * t1 * t1

    def left(peak):  # speed left once the ramp to -peak and the release from it are done (decreasing in peak)
        return build_up(peak)[1] - 0.5 * peak * peak / jerk

    if a0 < 0 and v0 <= 0.5 * a0 * a0 / jerk:  # braking already, too slow to ramp off at J: ramp off harder
        return [(2.0 * v0 / -a0, 0.5 * a0 * a0 / v0)]
    peak = big
    if left(big) < 0.0:
        lo, hi = max(-a0, 0.0), big
        for _ in range(_BISECT_IT):
            mid = 0.5 * (lo + hi)
            if not lo < mid < hi:
                break
            lo, hi = (mid, hi) if left(mid) >= 0.0 else (lo, mid)
        peak = lo
    t1, v1 = build_up(peak)
    t2 = max(0.0, (v1 - 0.5 * peak * peak / jerk) / peak) if peak > 0 else 0.0
    return [(t1, -jerk), (t2, 0.0), (peak / jerk, jerk)]


def emergency_rows(table: np.ndarray, start_station_m: float, *, at_s: float, decel_m_s2: float,
                   jerk_m_s3: float) -> np.ndarray:
    """The motion table ``table`` (rows ``(t_s, station_m, speed_m_s, accel_m_s2, jerk_m_s3)``, the last at rest;
    :mod:`~maglev_mj.control.motion_table`) up to ``at_s``, then the emergency brake to rest (module docstring)."""
    x, v, a, _ = sample_profile(table, start_station_m, float(at_s))
    keep = [tuple(r) for r in table[:-1] if r[0] < at_s]
    rows = list(keep)
    t = float(at_s)
    if v > 0.0:
        for dt, jk in _brake_segments(v, a, decel_m_s2, jerk_m_s3):
            if t + dt == t:
                continue
            rows.append((t, x, v, a, jk))
            x, v, a = _advance(x, v, a, jk, dt)
            t += dt
    rows.append((t, x, 0.0, 0.0, 0.0))  # at rest where the brake ended (the state integrated: v, a ~ 1e-15)
    return np.array(rows, dtype=np.float64)


def emergency_trigger_s(params, plan) -> float | None:
    """The emergency brake's time (s) in ``plan`` (a :class:`~maglev_mj.control.profile.Profile` or
    :class:`~maglev_mj.control.trip.Trip` of ``params``), or None without a trigger: ``brake.emergency_at_s``,
    or the first time the plan's station reaches ``brake.emergency_at_station_m`` (its start, if it starts
    beyond it; never, if it never gets there)."""
    b = params.brake
    if b.emergency_at_s > 0:
        return float(b.emergency_at_s)
    if b.emergency_at_station_m <= 0:
        return None
    rows, target = plan.table, float(b.emergency_at_station_m)
    if target <= plan.start_station_m:
        return float(rows[0, 0])
    if target > rows[-1, 1]:
        return None
    lo, hi = float(rows[0, 0]), float(rows[-1, 0])  # the station is non-decreasing in time
    for _ in range(_BISECT_IT):
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:
            break
        if sample_profile(rows, plan.start_station_m, mid)[0] >= target:
            hi = mid
        else:
            lo = mid
    return hi


@dataclass(frozen=True, eq=False)
class EmergencyStop(MotionRows):
    """A planned motion ``plan`` with the emergency brake applied at ``trigger_time_s``: the motion-table
    interface a :class:`~maglev_mj.control.profile.Profile` gives the controllers and the loops
    (:class:`~maglev_mj.control.motion_table.MotionRows`: ``table``, ``start_station_m``, ``sample``, the end,
    here rest after the brake). ``rows``: :func:`emergency_rows`."""

    plan: object
    rows: np.ndarray
    start_station_m: float
    trigger_time_s: float
    decel_m_s2: float
    jerk_m_s3: float

    @property
    def trigger_state(self) -> tuple[float, float, float]:
        """The planned ``(station_m, speed_m_s, accel_m_s2)`` when the brake applies."""
        x, v, a, _ = sample_profile(self.rows, self.start_station_m, self.trigger_time_s)
        return float(x), float(v), float(a)

    @property
    def planned_stop_distance_m(self) -> float:
        """How far the reference runs from the trigger to rest (m)."""
        return self.end_station_m - self.trigger_state[0]


def with_emergency(params, plan):
    """``plan`` itself without an emergency trigger (or one the plan ends before), else its
    :class:`EmergencyStop` under ``params.brake``."""
    t_e = emergency_trigger_s(params, plan)
    if t_e is None or t_e >= plan.table[-1, 0]:
        return plan
    b = params.brake
    rows = emergency_rows(plan.table, plan.start_station_m, at_s=t_e, decel_m_s2=b.emergency_decel_m_s2,
                          jerk_m_s3=b.emergency_jerk_m_s3)
    return EmergencyStop(plan=plan, rows=rows, start_station_m=float(plan.start_station_m), trigger_time_s=t_e,
                         decel_m_s2=b.emergency_decel_m_s2, jerk_m_s3=b.emergency_jerk_m_s3)
