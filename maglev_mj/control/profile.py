"""Jerk-limited rest-to-rest motion profile (paper Sec 3.5.1).

A 7-segment S-curve: jerk ``+J, 0, -J`` (accelerate), ``0`` (cruise), ``-J, 0, +J``
(decelerate). It is planned to cover the distance ``D`` exactly ("the velocity profile
used allowed full use of the track and was blended by limiting the jerk"): when ``D``
is too short to reach ``v_max`` the peak speed is lowered, and with it, below
``a_max**2 / J``, the peak acceleration, so the vehicle still stops at rest at
``s0 + D``. The peak speed is found in closed form.

Accelerating from rest to a peak speed ``V`` with jerk ``J`` takes

* ``V >= A**2/J`` (``A = a_max`` reached): jerk time ``A/J``, constant-acceleration time
  ``V/A - A/J``, total ``V/A + A/J``;
* ``V < A**2/J``: jerk time ``sqrt(V/J)``, no constant-acceleration part, peak
  acceleration ``sqrt(V*J)``, total ``2*sqrt(V/J)``,

and covers ``V * T_acc / 2`` (the speed curve is point-symmetric about its midpoint).
Deceleration mirrors it, so without cruise the trip covers ``d(V) = V * T_acc(V)``,
increasing in ``V``; ``d(V) = D`` is a quadratic (``V**2 + (A**2/J) V - A D = 0``) or
``V = (D sqrt(J) / 2)**(2/3)``.

Times in s, stations in m along the guideway (see :mod:`maglev_mj.track`).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Profile"]

# Mismatch tolerated between the integrated end of the last segment and s0 + D, relative
# to max(1, D): the segment states are integrated in floating point (error ~1e-14).
_END_TOL = 1e-9


def _check(name: str, value: float, *, positive: bool) -> float:
    value = float(value)
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        raise ValueError(f"{name} = {value!r}: must be finite and {'> 0' if positive else '>= 0'}")
    return value


@dataclass(frozen=True)
class Profile:
    """A planned S-curve; build it with :meth:`plan` or :meth:`from_params`.

    The fields are the plan inputs and the segment durations; the segment start states
    are derived from them on construction.
    """

    distance_m: float
    v_max_m_s: float
    a_max_m_s2: float
    jerk_m_s3: float
    start_time_s: float
    start_station_m: float
    peak_speed_m_s: float
    peak_accel_m_s2: float
    jerk_time_s: float          # each of the four jerk segments (1, 3, 5, 7)
    const_accel_time_s: float   # segments 2 and 6 (0 when a_max is not reached)
    cruise_time_s: float        # segment 4 (0 when v_max is not reached)

    # Derived tables (segment k starts at _times[k] in state _states[k] with jerk _jerks[k]).
    _times: tuple = field(init=False, repr=False, compare=False)
    _states: tuple = field(init=False, repr=False, compare=False)
    _jerks: tuple = field(init=False, repr=False, compare=False)
    _end_time: float = field(init=False, repr=False, compare=False)
    _end_station: float = field(init=False, repr=False, compare=False)

    # ------------------------------------------------------------------ planning

    @classmethod
    def plan(cls, *, distance_m: float, v_max_m_s: float, a_max_m_s2: float, jerk_m_s3: float,
             start_time_s: float = 0.0, start_station_m: float = 0.0) -> "Profile":
        """Plan the fastest jerk-limited rest-to-rest move over exactly ``distance_m``."""
        d = _check("distance_m", distance_m, positive=False)
        v_max = _check("v_max_m_s", v_max_m_s, positive=True)
        a = _check("a_max_m_s2", a_max_m_s2, positive=True)
        j = _check("jerk_m_s3", jerk_m_s3, positive=True)
        t0 = float(start_time_s)
        s0 = float(start_station_m)
        if not (math.isfinite(t0) and math.isfinite(s0)):
            raise ValueError(f"start_time_s = {start_time_s!r}, start_station_m = {start_station_m!r}: must be finite")

        v_a = a * a / j                         # peak speed at which a_max is just reached
        if d >= cls._trip_distance(v_max, a, j):
            v = v_max
        elif d > 2.0 * a ** 3 / (j * j) and v_max > v_a:
            # a_max reached: V**2 + v_a V - a d = 0, written without cancellation
            v = 2.0 * a * d / (v_a + math.sqrt(v_a * v_a + 4.0 * a * d))
        else:
            v = (0.5 * d * math.sqrt(j)) ** (2.0 / 3.0)
        v = min(v, v_max)

        if v >= v_a:
            tj, ta, a_peak = a / j, max(0.0, v / a - a / j), a
        else:
            tj = math.sqrt(v / j)
            ta, a_peak = 0.0, j * tj
        if v == v_max:
            tv = max(0.0, (d - v * (2.0 * tj + ta)) / v)
        else:
            tv = 0.0
        return cls(distance_m=d, v_max_m_s=v_max, a_max_m_s2=a, jerk_m_s3=j, start_time_s=t0,
                   start_station_m=s0, peak_speed_m_s=v, peak_accel_m_s2=a_peak, jerk_time_s=tj,
                   const_accel_time_s=ta, cruise_time_s=tv)

    @classmethod
    def from_params(cls, params):
        """The motion of a scenario (:class:`maglev_mj.params.Params`): start station to the stop
        margin. With a planned ``[route]`` (stops, speed limits), the
        :class:`~maglev_mj.control.trip.Trip` through it (same ``table`` format); else this S-curve.
        With an emergency brake triggered (``[brake]``), that motion cut by the brake to rest
        (:class:`~maglev_mj.control.emergency.EmergencyStop`, same interface)."""
        from .emergency import with_emergency

        if params.route.planned:
            from .trip import Trip

            return with_emergency(params, Trip.from_params(params))
        pr = params.profile
        return with_emergency(params, cls.plan(
            distance_m=params.track.length_m - pr.start_station_m - pr.stop_margin_m,
            v_max_m_s=pr.v_max_m_s, a_max_m_s2=pr.a_max_m_s2, jerk_m_s3=pr.jerk_m_s3,
            start_time_s=pr.start_delay_s, start_station_m=pr.start_station_m))

    @staticmethod
    def _trip_distance(v: float, a: float, j: float) -> float:
        """Distance of a rest-to-rest trip peaking at ``v`` with no cruise."""
        if v >= a * a / j:
            return v * (v / a + a / j)
        return 2.0 * v * math.sqrt(v / j)

    def __post_init__(self) -> None:
        j = self.jerk_m_s3
        durs = self.segment_durations_s
        if any(not math.isfinite(x) or x < 0 for x in durs):
            raise ValueError(f"segment durations {durs}: must be finite and >= 0")
        jerks = (j, 0.0, -j, 0.0, -j, 0.0, j)
        times = [self.start_time_s]
        states = []
        s, v, acc = self.start_station_m, 0.0, 0.0
        for dt, jk in zip(durs, jerks):
            states.append((s, v, acc))
            s += dt * (v + dt * (0.5 * acc + dt * jk / 6.0))
            v += dt * (acc + 0.5 * dt * jk)
            acc += dt * jk
            times.append(times[-1] + dt)
        end_station = self.start_station_m + self.distance_m
        tol = _END_TOL * max(1.0, self.distance_m)
        if abs(s - end_station) > tol or abs(v) > tol or abs(acc) > tol:
            raise ValueError(
                f"segments end at station {s!r} m, speed {v!r} m/s, acceleration {acc!r} m/s^2, "
                f"not at rest at {end_station!r} m: inconsistent durations")
        object.__setattr__(self, "_times", tuple(times))
        object.__setattr__(self, "_states", tuple(states))
        object.__setattr__(self, "_jerks", jerks)
        object.__setattr__(self, "_end_time", times[-1])
        object.__setattr__(self, "_end_station", end_station)

    # ------------------------------------------------------------------ derived

    @property
    def segment_durations_s(self) -> tuple[float, ...]:
        """Durations of the 7 segments (jerk +J, 0, -J, 0, -J, 0, +J)."""
        tj, ta, tv = self.jerk_time_s, self.const_accel_time_s, self.cruise_time_s
        return (tj, ta, tj, tv, tj, ta, tj)

    @property
    def segment_times_s(self) -> tuple[float, ...]:
        """The 8 segment boundary times, start_time_s to end_time_s."""
        return self._times

    @property
    def segment_jerks_m_s3(self) -> tuple[float, ...]:
        return self._jerks

    @property
    def accel_time_s(self) -> float:
        """Duration of the acceleration (and of the deceleration) phase."""
        return 2.0 * self.jerk_time_s + self.const_accel_time_s

    @property
    def duration_s(self) -> float:
        """Motion time, start to stop."""
        return self._end_time - self.start_time_s

    @property
    def end_time_s(self) -> float:
        return self._end_time

    @property
    def end_station_m(self) -> float:
        return self._end_station

    # ------------------------------------------------------------------ sampling

    def sample(self, t: float) -> tuple[float, float, float, float]:
        """``(station_m, speed_m_s, accel_m_s2, jerk_m_s3)`` at time ``t`` (s), Python floats.

        At rest at the start station before ``start_time_s``, at rest at the end station
        from ``end_time_s`` on; inside, the jerk is that of the segment starting at or
        before ``t`` (right-continuous).
        """
        if t >= self._end_time:
            return self._end_station, 0.0, 0.0, 0.0
        times = self._times
        if t >= times[0]:
            k = bisect_right(times, t) - 1
            s, v, a = self._states[k]
            jk = self._jerks[k]
            dt = t - times[k]
            return (s + dt * (v + dt * (0.5 * a + dt * jk / 6.0)),
                    v + dt * (a + 0.5 * dt * jk),
                    a + dt * jk,
                    jk)
        if t < times[0]:
            return self.start_station_m, 0.0, 0.0, 0.0
        raise ValueError(f"t = {t!r}: not a time")

    @property
    def table(self) -> np.ndarray:
        """(8, 5) rows ``(start_time, station, speed, accel, jerk)`` of the seven segments and
        the end (at rest), the input of the compiled :func:`~maglev_mj.control.motion_table.sample_profile`."""
        rows = [(t, *st, j) for t, st, j in zip(self._times, self._states, self._jerks)]
        rows.append((self._end_time, self._end_station, 0.0, 0.0, 0.0))
        return np.array(rows, float)

    def sample_array(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`sample`: four float arrays shaped like ``t`` (NaN in, NaN out)."""
        t = np.asarray(t, dtype=float)
        times = np.asarray(self._times)
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, 6)
        st = np.asarray(self._states)
        s, v, a = st[k, 0], st[k, 1], st[k, 2]
        jk = np.asarray(self._jerks)[k]
        dt = t - times[k]
        pos = s + dt * (v + dt * (0.5 * a + dt * jk / 6.0))
        vel = v + dt * (a + 0.5 * dt * jk)
        acc = a + dt * jk
        before = t < times[0]
        after = t >= self._end_time
        rest = before | after
        pos = np.where(before, self.start_station_m, np.where(after, self._end_station, pos))
        vel = np.where(rest, 0.0, vel)
        acc = np.where(rest, 0.0, acc)
        jk = np.where(rest, 0.0, jk)
        nan = np.isnan(t)
        if nan.any():
            for arr in (pos, vel, acc, jk):
                arr[nan] = np.nan
        return pos, vel, acc, jk
