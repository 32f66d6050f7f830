"""Trip planner: jerk-limited motion through every stop and under every speed limit (issue 15).

A trip is a sequence of legs, each rest to rest: from the start station through each stop
(dwelling there) to the end of the trip. Along a leg the speed limit is piecewise constant in
station: *sections*, each with the lowest limit covering it, capped at ``v_max``.

Speed changes. A change from speed ``u`` to ``w`` that starts and ends at zero acceleration
takes, with ``D = |w - u|``, acceleration limit ``A`` and jerk ``J``: jerk ``+-J`` for ``t_j``,
constant acceleration for ``t_a``, ``-+J`` for ``t_j``, where ``t_j = A/J, t_a = D/A - A/J``
if ``D >= A**2/J``, else ``t_j = sqrt(D/J), t_a = 0``. Its speed curve is point-symmetric
about its midpoint, so it covers ``(u + w)/2 * (2 t_j + t_a)``.

The plan of a leg, under a set of *binding* limits (the others are kept without planning
around them):

* boundary speeds: where a binding limit starts or ends, the vehicle passes at the lower of
  the two limits with zero acceleration (it has finished braking when it enters a slower
  section and starts accelerating when it leaves one), lowered where a section is too short
  to change speed over it: one backward and one forward pass with the reach of a speed change
  (the highest speed reachable from ``u`` within the section), as in a forward-backward
  speed planner;
* in each section: a change from the entry speed up to a peak, a cruise at the peak and a
  change down to the exit speed. The peak is the section's limit if the section is long
  enough, else the highest peak whose two changes fit the section (bisection).

The leg is planned first under ``v_max`` alone; each limit it breaks (the most broken first)
joins the binding set and the leg is planned again, until it keeps every limit (checked
exactly: the speed is monotone within each constant-jerk row).

Optimality: a leg without a binding limit is the 7-segment S-curve of
:class:`~maglev_mj.control.profile.Profile`, the time optimum. A binding limit that is reached
is held with zero acceleration, as in the time optimum. Only a binding limit that is not
reached (a section too short for it) costs time against the true optimum, which could keep
accelerating across its ends. The tests compare the trip time with ruckig's time-optimal
trajectories through the same boundary states, built independently.

Derived curve limits (:func:`curve_speed_limit_m_s`): the uncompensated lateral acceleration
in a curve of radius ``R`` and cant ``phi`` is ``a_nc = v**2/R - g sin(phi)`` (the form of
issue 15 item 7; the exact acceleration in the car's floor, ``v**2 cos(phi)/R - g sin(phi)``, is
smaller by ``v**2 (1 - cos phi)/R``, so this form is conservative), giving
``v <= sqrt(R (a_nc_max + g sin(phi)))``. Over the entry transition of length ``L`` the
curvature (and the cant with it) rises linearly, so the lateral jerk is ``v a_nc / L``
(``v**3/(R L)`` without cant, Shortt's transition criterion); ``v a_nc(v) <= j_max L`` gives a
second limit. Without a transition the vehicle itself spreads the step in curvature over its
wheelbase (its yaw rate builds from the front guidance wheels entering to the rear ones), so
``L`` is at least the wheelbase. The limit holds over the whole curve, from the front of the
vehicle entering it to its rear leaving it.

Times in s, stations in m along the guideway (:mod:`maglev_mj.track`), speeds m/s.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from ..params import STANDARD_GRAVITY_M_S2
from ..track import Alignment
from .motion_table import MotionRows

__all__ = ["Curve", "Leg", "Trip", "curves_from_alignment", "curve_speed_limit_m_s", "plan_trip",
           "route_limits"]

_BISECT_IT = 200


# --------------------------------------------------------------------------- curves


@dataclass(frozen=True)
class Curve:
    """A curve of the alignment: stations (m), tightest radius (m), cant (rad) and entry
    transition length (m)."""

    from_m: float
    to_m: float
    radius_m: float
    cant_rad: float = 0.0
    entry_clothoid_m: float = 0.0


def curves_from_alignment(alignment: Alignment) -> list[Curve]:
    """The curves of ``alignment`` (:meth:`~maglev_mj.track.Alignment.curves`): each maximal run
    of elements with curvature, its tightest radius, the cant there (the largest guideway roll
    of that element: an arc's cant, or a clothoid's ramped end), its leading clothoid's length."""
    return [Curve(*c[:5]) for c in alignment.curves()]


def curve_speed_limit_m_s(curve: Curve, *, lateral_accel_max_m_s2: float, lateral_jerk_max_m_s3: float,
                          min_transition_m: float = 0.0) -> float:
    """Highest speed (m/s) through ``curve`` within the uncompensated lateral acceleration
    and the lateral jerk limits over its entry transition (at least ``min_transition_m``)."""
    r = curve.radius_m
    g_cant = STANDARD_GRAVITY_M_S2 * math.sin(curve.cant_rad)
    v_acc = math.sqrt(r * max(0.0, lateral_accel_max_m_s2 + g_cant))
    balanced = math.sqrt(r * max(0.0, g_cant))        # a_nc = 0: no lateral jerk at any transition
    length = max(curve.entry_clothoid_m, min_transition_m)
    if length <= 0.0:
        return min(v_acc, balanced)
    jl = lateral_jerk_max_m_s3 * length

    def excess(v):          # v a_nc(v) - j L, increasing above the balanced speed
        return v * (v * v / r - g_cant) - jl

    hi = max(1.0, 2.0 * balanced)
    while excess(hi) <= 0.0:
        hi *= 2.0
    return min(v_acc, _bisect(excess, balanced, hi))


def route_limits(params) -> list[tuple[float, float, float]]:
    """Speed-limit sections ``(from_m, to_m, v_max_m_s)`` of the vehicle centre for a scenario
    (:class:`maglev_mj.params.Params`): the given ones and, with ``route.curve_limits``, the
    derived curve limits, each widened by half the vehicle length at both ends."""
    route, half = params.route, 0.5 * params.vehicle.length_m
    limits = [(lim.from_m, lim.to_m, lim.v_max_m_s) for lim in route.speed_limits]
    if route.curve_limits:
        for c in curves_from_alignment(Alignment.from_params(params.track)):
            v = curve_speed_limit_m_s(c, lateral_accel_max_m_s2=route.lateral_accel_max_m_s2,
                                      lateral_jerk_max_m_s3=route.lateral_jerk_max_m_s3,
                                      min_transition_m=params.wheels.wheelbase_m)
            limits.append((c.from_m, c.to_m, v))
    return [(a - half, b + half, v) for a, b, v in limits]


# --------------------------------------------------------------------------- the trip


@dataclass(frozen=True)
class Leg:
    """One leg, rest to rest: start (departure) and end (arrival) time (s) and station (m),
    the dwell (s) at its end, and the ``(from_m, to_m, v_max_m_s)`` limits that bind on it
    (the others it keeps without planning around them)."""

    start_time_s: float
    start_station_m: float
    end_time_s: float
    end_station_m: float
    dwell_s: float
    binding_limits: tuple[tuple[float, float, float], ...] = ()   # the limits it is planned around

    @property
    def duration_s(self) -> float:
        return self.end_time_s - self.start_time_s


@dataclass(frozen=True, eq=False)
class Trip(MotionRows):
    """A planned trip; build it with :func:`plan_trip` or :meth:`from_params`. Its motion table
    (:class:`~maglev_mj.control.motion_table.MotionRows`: ``table``, ``sample``, the end).

    ``rows``: (n, 5) ``(start_time_s, station_m, speed_m_s, accel_m_s2, jerk_m_s3)`` of each
    constant-jerk segment, the last row the end at rest (the format of
    :attr:`Profile.table <maglev_mj.control.profile.Profile.table>`). ``legs``: in travel
    order. ``speed_limits``: the ``(from_m, to_m, v_max_m_s)`` sections it was planned under.
    """

    rows: np.ndarray
    legs: tuple[Leg, ...]
    speed_limits: tuple[tuple[float, float, float], ...]
    start_station_m: float
    v_max_m_s: float

    @classmethod
    def from_params(cls, params) -> "Trip":
        """The trip of a scenario (:class:`maglev_mj.params.Params`) with a ``[route]``: from
        ``profile.start_station_m`` through ``route.stops`` to the stop margin before the track end."""
        pr = params.profile
        return plan_trip(start_station_m=pr.start_station_m, end_station_m=params.track.length_m - pr.stop_margin_m,
                         stops=[(s.station_m, s.dwell_s) for s in params.route.stops],
                         speed_limits=route_limits(params), v_max_m_s=pr.v_max_m_s, a_max_m_s2=pr.a_max_m_s2,
                         jerk_m_s3=pr.jerk_m_s3, start_time_s=pr.start_delay_s)

    def limit_m_s(self, station_m) -> np.ndarray:
        """Speed limit (m/s) at each station (m) of ``station_m``: the lowest covering section, or v_max."""
        s = np.asarray(station_m, dtype=float)
        lim = np.full(s.shape, self.v_max_m_s)
        for a, b, v in self.speed_limits:
            lim = np.where((s >= a) & (s <= b), np.minimum(lim, v), lim)
        return lim


def plan_trip(*, start_station_m: float, end_station_m: float, stops: Iterable[tuple[float, float]] = (),
              speed_limits: Iterable[tuple[float, float, float]] = (), v_max_m_s: float, a_max_m_s2: float,
              jerk_m_s3: float, start_time_s: float = 0.0) -> Trip:
    """Plan the trip from rest at ``start_station_m`` (at ``start_time_s``) through each stop
    ``(station_m, dwell_s)`` to rest at ``end_station_m``, under the ``(from_m, to_m, v_max_m_s)``
    sections and within ``v_max_m_s``, ``a_max_m_s2`` and ``jerk_m_s3``. A stop at the end
    station ends the trip there."""
    limits = tuple((float(a), float(b), float(v)) for a, b, v in speed_limits)
    a, j, v_max = float(a_max_m_s2), float(jerk_m_s3), float(v_max_m_s)
    for name, x in (("v_max_m_s", v_max), ("a_max_m_s2", a), ("jerk_m_s3", j)):
        if not (math.isfinite(x) and x > 0):
            raise ValueError(f"{name} = {x!r}: must be finite and > 0")
    if any(not (v > 0 and lo < hi) for lo, hi, v in limits):
        raise ValueError(f"speed_limits = {limits!r}: each needs from_m < to_m and v_max_m_s > 0")
    targets = [(float(s), float(d)) for s, d in stops]
    if not targets or targets[-1][0] != end_station_m:
        targets.append((float(end_station_m), 0.0))
    rows: list[tuple[float, float, float, float, float]] = []
    legs: list[Leg] = []
    t, x = float(start_time_s), float(start_station_m)
    for station, dwell in targets:
        if not (station > x and dwell >= 0):
            raise ValueError(f"stop at {station!r} m (dwell {dwell!r} s): stations must increase from "
                             f"{start_station_m!r} m and dwells be >= 0")
        leg_rows, t_end, binding = _plan_leg(t, x, station, limits, v_max, a, j)
        rows += leg_rows
        legs.append(Leg(t, x, t_end, station, dwell, binding))
        if t_end + dwell > t_end or station == targets[-1][0]:
            rows.append((t_end, station, 0.0, 0.0, 0.0))    # at rest: the dwell, or the end
        t, x = t_end + dwell, station
    return Trip(rows=np.array(rows, dtype=np.float64), legs=tuple(legs), speed_limits=limits,
                start_station_m=float(start_station_m), v_max_m_s=v_max)


# --------------------------------------------------------------------------- a leg


def _sections(x0: float, x1: float, limits, v_max: float) -> list[tuple[float, float, float]]:
    """``(from_m, to_m, v_limit)`` pieces of [x0, x1] with a constant limit, neighbours differing."""
    cuts = sorted({x0, x1} | {c for lo, hi, _ in limits for c in (lo, hi) if x0 < c < x1})
    out: list[tuple[float, float, float]] = []
    for lo, hi in zip(cuts, cuts[1:]):
        mid = 0.5 * (lo + hi)
        v = min([v_max] + [vl for a, b, vl in limits if a <= mid <= b])
        if out and out[-1][2] == v:
            out[-1] = (out[-1][0], hi, v)
        else:
            out.append((lo, hi, v))
    return out


def _change_times(u: float, w: float, a: float, j: float) -> tuple[float, float]:
    """``(t_j, t_a)`` (s) of the speed change u -> w (m/s) with zero acceleration at both ends."""
    d = abs(w - u)
    if d >= a * a / j:
        return a / j, d / a - a / j
    return math.sqrt(d / j), 0.0


def _change_distance(u: float, w: float, a: float, j: float) -> float:
    """Distance (m) covered by the speed change u -> w."""
    tj, ta = _change_times(u, w, a, j)
    return 0.5 * (u + w) * (2.0 * tj + ta)


def _bisect(f, lo: float, hi: float) -> float:
    """The root of increasing ``f`` in [lo, hi] (``f(lo) <= 0 < f(hi)``), from the feasible side."""
    for _ in range(_BISECT_IT):
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:
            break
        if f(mid) <= 0.0:
            lo = mid
        else:
            hi = mid
    return lo


def _boundary_speeds(sections, a: float, j: float) -> list[float]:
    """Speeds (m/s) at the leg's section boundaries: 0 at both ends, the lower limit between,
    lowered by a backward and a forward pass to what a speed change over each section reaches."""
    n = len(sections)
    b = [0.0] + [min(sections[k - 1][2], sections[k][2]) for k in range(1, n)] + [0.0]

    def reach(u, length, cap):
        if _change_distance(u, cap, a, j) <= length:
            return cap
        return _bisect(lambda w: _change_distance(u, w, a, j) - length, u, cap)

    for k in range(n - 1, -1, -1):
        b[k] = min(b[k], reach(b[k + 1], sections[k][1] - sections[k][0], max(b[k], b[k + 1])))
    for k in range(n):
        b[k + 1] = min(b[k + 1], reach(b[k], sections[k][1] - sections[k][0], max(b[k], b[k + 1])))
    return b


def _section_segments(u: float, w: float, length: float, v_lim: float, a: float, j: float):
    """``(duration_s, jerk_m_s3)`` segments over a section: change u -> peak, cruise, peak -> w."""
    def both(p):
        return _change_distance(u, p, a, j) + _change_distance(p, w, a, j)

    peak = v_lim if both(v_lim) <= length else _bisect(lambda p: both(p) - length, max(u, w), v_lim)
    segs = _change_segments(u, peak, a, j)
    if peak > 0.0:
        segs.append((max(0.0, length - both(peak)) / peak, 0.0))
    return segs + _change_segments(peak, w, a, j)


def _change_segments(u: float, w: float, a: float, j: float) -> list[tuple[float, float]]:
    tj, ta = _change_times(u, w, a, j)
    sj = j if w >= u else -j
    return [(tj, sj), (ta, 0.0), (tj, -sj)]


def _plan_leg(t: float, x0: float, x1: float, limits, v_max: float, a: float, j: float):
    """One leg from rest at x0 (time t) to rest at x1: ``(rows, arrival time, binding limits)``.

    Planned first under v_max alone, then again with each limit it breaks added (the most
    broken first), until it keeps them all: the zero acceleration at a limit change is then
    imposed only where a limit binds.
    """
    binding: list[tuple[float, float, float]] = []
    while True:
        rows: list = []
        t_end = _leg_rows(rows, t, _sections(x0, x1, binding, v_max), a, j)
        over, worst = 0.0, None
        for lim in limits:
            lo, hi = max(lim[0], x0), min(lim[1], x1)
            if lim in binding or lo >= hi:
                continue
            excess = _max_speed(rows + [(t_end, x1, 0.0, 0.0, 0.0)], lo, hi) - lim[2]
            if excess > over:
                over, worst = excess, lim
        if worst is None:
            return rows, t_end, tuple(binding)
        binding.append(worst)


def _leg_rows(rows: list, t: float, sections: Sequence, a: float, j: float) -> float:
    """Append the rows of the leg over ``sections``; return the arrival time (s).

    Each section starts from its exact boundary state (station, boundary speed, zero
    acceleration), so rounding does not accumulate along the leg.
    """
    b = _boundary_speeds(sections, a, j)
    for k, (lo, hi, v_lim) in enumerate(sections):
        s, v, acc = lo, b[k], 0.0
        for dt, jk in _section_segments(b[k], b[k + 1], hi - lo, v_lim, a, j):
            if t + dt == t:
                continue
            rows.append((t, s, v, acc, jk))
            s += dt * (v + dt * (0.5 * acc + dt * jk / 6.0))
            v += dt * (acc + 0.5 * dt * jk)
            acc += dt * jk
            t += dt
    return t


def _max_speed(rows: Sequence, lo: float, hi: float) -> float:
    """Highest speed (m/s) over stations [lo, hi] of a leg's rows (the last: the end at rest).

    The acceleration keeps its sign within a row (it is zero at every row boundary where
    it changes sign), so the speed is monotone in each row: the maximum is at ``lo``, at
    ``hi`` or at a row start in between.
    """
    best = max(_speed_at(rows, lo), _speed_at(rows, hi))
    return max([best] + [r[2] for r in rows if lo <= r[1] <= hi])


def _speed_at(rows: Sequence, x: float) -> float:
    """Speed (m/s) of a leg's rows where the station first reaches ``x`` (m)."""
    k = bisect_right([r[1] for r in rows], x) - 1
    if k < 0 or k >= len(rows) - 1:
        return 0.0
    t0, s0, v0, a0, jk = rows[k]
    dt = _bisect(lambda d: s0 + d * (v0 + d * (0.5 * a0 + d * jk / 6.0)) - x, 0.0, rows[k + 1][0] - t0)
    return v0 + dt * (a0 + 0.5 * dt * jk)
