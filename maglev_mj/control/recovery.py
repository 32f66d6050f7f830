"""The ATO's service recovery: a vehicle that has fallen behind its schedule is not chased back onto it.

The built-in controller follows a schedule, the trip's motion table in time
(:mod:`~maglev_mj.control.motion_table`). A vehicle that loses speed it cannot make up on the schedule -- its drives'
gates blocked through a voltage dip, a dead stretch of stator coasted on its wheels -- is then behind it in speed and
position, and the position loop would chase it back at up to the line's speed and beyond (a 300 ms dip at cruise: the
test vehicle catches up at 11.1 m/s on a 10 m/s line and runs out of track to stop in). A train's ATO instead
re-plans: from where the train is, at the pace it can run, back to the schedule's speed at its place, and from there on
the schedule, later by the time lost.

With ``controller.recovery_speed_error_m_s`` > 0 (0, the default, is off and changes no bit), per period:

1. *Fallen behind.* If the speed estimate is more than ``recovery_speed_error_m_s`` below the reference (the
   vehicle not ahead of it), or the position estimate more than ``recovery_position_error_m`` behind it, the
   reference starts again from the vehicle's estimated state with zero acceleration (its *anchor*): at ``x_hat``
   and the low-passed speed the velocity loop acts on, so that the loop's command goes on from there without a
   step. The trigger reads the observer's speed itself, not that 3 Hz low-pass, which lags a vehicle braked by its
   wheels by half a m/s. A recovery in progress whose reference the vehicle cannot follow (the drives still
   blocked) is anchored again in the same way, so the reference stays within those errors of a coasting vehicle.
2. *Recovering.* The reference accelerates from its anchor, its acceleration rising at the profile's jerk limit to
   ``recovery_accel_m_s2`` (0: the profile's ``a_max_m_s2``): ``a += J T`` (at most ``A``), ``v += a T``,
   ``x += (v_before + v) T / 2``. As its speed nears the schedule's speed ``v_s`` at its station -- the schedule's
   state at ``t_s``, the first time the schedule passes that station (:func:`schedule_time_at`) -- the acceleration
   eases at ``J`` onto the schedule's there, ``a_s`` (0 where the schedule brakes): from the period in which
   ``v + (a^2 - a_s^2) / (2 J) >= v_s``, ``a -= J T`` (to ``a_s`` at the least).
3. *Rejoined.* Once its speed has reached ``v_s``, the reference is the schedule again, sampled ``t - t_s`` later
   than planned from then on (the controller's ``profile_delay_s``; only the dwell-time regulation below shortens
   it). The ease makes the rejoin smooth: the reference's acceleration meets the schedule's within a few ``J T``
   instead of stepping from ``A`` (a step of the thrust's feed-forward by ``m A``).
4. *Braking.* If the schedule is braking where the reference is, and is slower there (a vehicle that coasted, its
   drives dead, into the approach of a stop or a lower limit faster than the schedule would be there), rejoining it
   would leave the vehicle above its braking curve, to overrun the stop. The reference brakes instead, to the
   braking's end (:func:`braking_end`: the stop, or the lower limit's start) at its speed ``v_e``, jerk-limited as
   the schedule's own brakes are: its acceleration ramps at ``J`` to the rate :func:`braking_rate` gives from where
   it is (the rate whose ramp from the present acceleration, hold and release at ``J`` end there at ``v_e``;
   re-planned every period), holds it, and once ``v - v_e <= a^2 / (2 J)`` releases at ``J``, and the reference
   rejoins at the braking's end. It begins to brake as soon as that rate reaches the schedule's own (so a reference
   still below the schedule's braking curve, still accelerating, brakes in time rather than on meeting the curve),
   or on meeting the curve, whichever is first. Once recovering, the reference is the vehicle's own plan, so it is
   started again from the vehicle whenever the vehicle leaves it by either trigger, ahead as well as behind: a vehicle
   that cannot brake as hard (faster than the brake's reference) is anchored with the brake's deceleration kept, and
   gets a harder plan from where it is (anchored at zero acceleration, the brake would be released at every anchor).

The schedule's speed at a station is the speed limit there (or less, on a braking curve into a stop), so a recovery
never runs faster than the trip planner allowed at any place. Trips run forward (stations increasing), so each
station is passed once; at a dwell the schedule is at rest and any vehicle behind it rejoins at its arrival.

A recovery is counted when the reference leaves the schedule; a vehicle held more than ``recovery_position_error_m``
behind it but at its speed is anchored and rejoined in the same period, period after period (the schedule waits for
it, as with the supply limit), and that run of periods counts as one.

*A train* has one ATO, the lead car's controller: it alone runs the triggers and the re-planning above, on its own
estimates, and every car behind it follows its reference, that car's offset behind (:func:`follow_lead`: the cars
share the lead's state vector, which the lead updates first in each period), so the train re-plans as one and its
cars stay at their places in it; on the schedule each car follows its own, as late as the lead's (so the supply
limit's waits and the dwell regulation are the lead's too: one schedule for the train, with or without the
recovery).

*Dwell-time regulation* (``controller.dwell_fraction`` < 1, with or without the recovery): a late vehicle makes
up its delay at its stops, keeping at least that fraction of each planned dwell, as an ATO shortens a late train's
dwell down to the passengers' exchange (:func:`dwell_regulation`). So a delay only grows while moving and falls
only at rest at a stop.

Recorded as ``schedule_delay_s`` and ``recoveries`` (:mod:`maglev_mj.channels`), summarised by
:func:`maglev_mj.metrics.schedule` (the delay at the end, the recoveries); the trip verdict
(:func:`maglev_mj.metrics.trip_verdict`) then judges the vehicle against the reference it followed, re-planned.
Every engine runs the built-in controller's one compiled kernel, so they agree bit for bit.
"""

from __future__ import annotations

import numba
import numpy as np

from ..bundles import index_map
from .motion_table import sample_profile

__all__ = ["REC_CONFIG", "RC", "REC_STATE", "RS", "schedule_time_at", "braking_end", "braking_rate",
           "recovery_reference", "follow_lead", "dwell_regulation"]

#: the recovery's configuration vector: the triggers (m/s, m; speed 0 = off), the recovery acceleration and jerk
#: (m/s^2, m/s^3), the control period (s), the least fraction of a planned dwell kept to make up a delay (1: none);
#: in a train, 1.0 for a car behind the lead (else 0.0) and how far behind the lead its schedule runs (m): such a
#: car's reference is the lead's, the train's one ATO (:func:`follow_lead`)
REC_CONFIG = ("speed_error_m_s", "position_error_m", "accel_m_s2", "jerk_m_s3", "period_s", "dwell_fraction",
              "follows_lead", "lead_offset_m")
RC = index_map("RecoveryConfig", REC_CONFIG)
#: its state: 1.0 while the reference is the recovery's (else 0.0), the recovery reference's station (m), speed
#: (m/s) and the acceleration (m/s^2) planned for its next period, the recoveries begun so far, 1.0 if the last period
#: anchored (else 0.0), 1.0 while the recovery's brake builds up or holds, 2.0 while it releases (else 0.0); and the
#: reference given this period (station m, speed m/s, acceleration m/s^2) with the delay (s), which a train's other
#: cars follow
REC_STATE = ("recovering", "x_m", "v_m_s", "a_m_s2", "count", "anchored", "braking", "x_out_m", "v_out_m_s",
             "a_out_m_s2", "delay_out_s")
RS = index_map("RecoveryState", REC_STATE)

_BISECT_IT = 60  # halvings of one table row's duration: below a nanosecond on a row of an hour


@numba.njit(cache=True)
def schedule_time_at(table, x):
    """The first time (s) at which the motion ``table`` (rows ``(t, station, speed, accel, jerk)``, stations
    non-decreasing: a forward trip) reaches station ``x`` (m): its start before the first station, its end past the
    last; within the row that reaches it, by bisection on the row's cubic (its speed is >= 0, so it is monotone)."""
    n = table.shape[0] - 1
    if x <= table[0, 1]:
        return table[0, 0]
    if x >= table[n, 1]:
        return table[n, 0]
    k = np.searchsorted(table[:n + 1, 1], x, side="left") - 1  # table[k, 1] < x <= table[k + 1, 1]
    s, v, a, jk = table[k, 1], table[k, 2], table[k, 3], table[k, 4]
    lo, hi = 0.0, table[k + 1, 0] - table[k, 0]
    for _ in range(_BISECT_IT):
        mid = 0.5 * (lo + hi)
        if s + mid * (v + mid * (0.5 * a + mid * jk / 6.0)) < x:
            lo = mid
        else:
            hi = mid
    return table[k, 0] + hi


@numba.njit(cache=True)
def braking_end(table, t):
    """``(station_m, speed_m_s, rate_m_s2)`` of the braking of the motion ``table`` under way at ``t``: where it ends
    (the start of its first later row at zero acceleration: a cruise under a lower limit, or rest at a stop or the
    end), the speed there, and its deceleration (> 0: the most its rows reach)."""
    n = table.shape[0] - 1
    k = max(np.searchsorted(table[:n, 0], t, side="right") - 1, 0)
    rate = 0.0
    for j in range(k + 1, n + 1):
        if abs(table[j, 3]) < 1e-9:
            return table[j, 1], table[j, 2], rate
        rate = max(rate, -table[j, 3])
    return table[n, 1], table[n, 2], rate


@numba.njit(cache=True)
def _brake_path(b, v, a, v_e, jerk):
    """``(distance_m, speed_margin_m_s)`` of a brake from speed ``v`` and acceleration ``a`` to ``v_e`` at rate ``b``:
    the acceleration ramped at ``jerk`` to ``-b``, held, and released at ``jerk`` to zero as the speed reaches ``v_e``;
    the margin is the speed at the end of the ramp less the speed the release begins at (< 0: no hold fits)."""
    j1 = -jerk if a > -b else jerk
    t1 = abs(a + b) / jerk
    v1 = v + t1 * (a + 0.5 * j1 * t1)
    d1 = t1 * (v + t1 * (0.5 * a + t1 * j1 / 6.0))
    v_r = v_e + 0.5 * b * b / jerk
    return d1 + (v1 * v1 - v_r * v_r) / (2.0 * b) + v_e * b / jerk + b * b * b / (6.0 * jerk * jerk), v1 - v_r


@numba.njit(cache=True)
def braking_rate(v, a, v_e, gap_m, jerk):
    """The deceleration ``b`` (m/s^2, > 0) of the jerk-limited brake from speed ``v`` and acceleration ``a`` that ends
    ``gap_m`` on at speed ``v_e`` < ``v`` with zero acceleration: ``a`` ramped at ``jerk`` to ``-b``, held, and
    released at ``jerk`` (the release from ``-b`` begins at ``v_e + b^2 / (2 J)`` and covers ``v_e b / J + b^3 /
    (6 J^2)``). By bisection, first for the largest rate whose ramp leaves a hold, then for the rate whose path is the
    gap (the path shortens as the rate grows). A gap too short for any of them gives the constant rate
    ``(v^2 - v_e^2) / (2 gap_m)``, with no ramps."""
    lo, hi = 0.0, 1.0
    while _brake_path(hi, v, a, v_e, jerk)[1] > 0.0 and hi < 1e3:
        hi *= 2.0
    for _ in range(_BISECT_IT):  # the largest rate whose ramp leaves a hold
        mid = 0.5 * (lo + hi)
        if _brake_path(mid, v, a, v_e, jerk)[1] > 0.0:
            lo = mid
        else:
            hi = mid
    b_hi = lo
    if b_hi <= 0.0 or _brake_path(b_hi, v, a, v_e, jerk)[0] > gap_m:
        return (v * v - v_e * v_e) / (2.0 * gap_m)
    lo, hi = 0.0, b_hi
    for _ in range(_BISECT_IT):
        mid = 0.5 * (lo + hi)
        if _brake_path(mid, v, a, v_e, jerk)[0] > gap_m:
            lo = mid
        else:
            hi = mid
    return hi


@numba.njit(cache=True)
def recovery_reference(table, start_station_m, rc, rs, t, delay_s, x_ref, v_ref, a_ref, x_hat, v_hat, v_est):
    """The reference of this period with the recovery on (module docstring): ``(x_ref, v_ref, a_ref, delay_s)``.

    ``table``/``start_station_m``: the schedule; ``rc`` (:data:`RC`), ``rs`` (:data:`RS`, updated); ``t`` the time
    (s); ``delay_s`` how much later than planned the schedule is sampled so far; ``x_ref``, ``v_ref``, ``a_ref`` the
    schedule's reference at ``t - delay_s``; ``x_hat`` (m) and ``v_hat`` (m/s) the controller's motion estimate,
    ``v_est`` (m/s) the low-passed speed its velocity loop uses. The returned delay is ``delay_s`` or, at a rejoin,
    larger.
    """
    T, J = rc[RC.period_s], rc[RC.jerk_m_s3]
    recovering = rs[RS.recovering] != 0.0
    if recovering:  # the recovery reference, one period on at the acceleration the last period planned for this one
        a = rs[RS.a_m_s2]
        v = max(rs[RS.v_m_s] + a * T, 0.0)
        x_ref, v_ref, a_ref = rs[RS.x_m] + 0.5 * (rs[RS.v_m_s] + v) * T, v, a
    behind_m = x_ref - x_hat
    if recovering:  # its own plan: started again from the vehicle whichever way the vehicle leaves it
        anchored = abs(v_ref - v_hat) > rc[RC.speed_error_m_s] or abs(behind_m) > rc[RC.position_error_m]
    else:  # the schedule: only a vehicle behind it
        anchored = (v_ref - v_hat > rc[RC.speed_error_m_s] and behind_m >= 0.0) or behind_m > rc[RC.position_error_m]
    if anchored:  # the reference starts again from the vehicle
        if not recovering and rs[RS.anchored] == 0.0:  # a new recovery (not the next period of one rejoined at once)
            rs[RS.count] += 1.0
        if recovering and rs[RS.braking] != 0.0 and v_hat > v_ref:  # a brake the vehicle cannot follow: harder from
            x_ref, v_ref, a_ref = x_hat, max(v_est, 0.0), min(a_ref, 0.0)  # where it is, its deceleration kept
        else:
            x_ref, v_ref, a_ref = x_hat, max(v_est, 0.0), 0.0
            rs[RS.braking] = 0.0
        recovering = True
    rs[RS.anchored] = 1.0 if anchored else 0.0
    if not recovering:
        return x_ref, v_ref, a_ref, delay_s
    t_s = schedule_time_at(table, x_ref)
    _, v_s, a_s, _ = sample_profile(table, start_station_m, t_s)
    braking = rs[RS.braking]
    rejoin = False
    x_e, v_e, b_s = 0.0, 0.0, 0.0
    if a_s < 0.0 or braking != 0.0:
        x_e, v_e, b_s = braking_end(table, t_s)
    if braking == 0.0:
        if a_s < 0.0:  # the schedule brakes here: brake to where its braking ends once reaching it asks its rate
            gap_m = x_e - x_ref
            if v_ref >= v_s or (v_ref > v_e and gap_m > v_ref * T and braking_rate(v_ref, a_ref, v_e, gap_m, J) >= b_s):
                braking = 1.0
        elif v_ref >= v_s:  # back at the schedule's speed at this station
            rejoin = True
    a_next = a_ref
    if braking != 0.0:
        gap_m = x_e - x_ref
        if gap_m <= v_ref * T or v_ref <= v_e:  # at the braking's end
            rejoin = True
        elif braking == 2.0 or (a_ref < 0.0 and v_ref - v_e <= 0.5 * a_ref * a_ref / J):  # the release
            braking = 2.0
            a_next = min(a_ref + J * T, 0.0)
        else:  # the ramp to, or the hold of, the rate whose ramps end there at its speed
            b = braking_rate(v_ref, a_ref, v_e, gap_m, J)
            a_next = max(a_ref - J * T, -b) if a_ref > -b else min(a_ref + J * T, -b)
    elif not rejoin:  # ramping: eased onto the schedule's acceleration here as the speed reaches the schedule's
        a_to = max(a_s, 0.0)
        if a_ref > a_to and v_ref + 0.5 * (a_ref * a_ref - a_to * a_to) / J >= v_s:
            a_next = max(a_ref - J * T, a_to)
        else:
            a_next = min(a_ref + J * T, rc[RC.accel_m_s2])
    if rejoin:  # on the schedule again, t - t_s later
        delay_s = max(delay_s, t - t_s)
        rs[RS.recovering], rs[RS.braking] = 0.0, 0.0
        x_ref, v_ref, a_ref, _ = sample_profile(table, start_station_m, t - delay_s)
        return x_ref, v_ref, a_ref, delay_s
    rs[RS.recovering], rs[RS.x_m], rs[RS.v_m_s], rs[RS.a_m_s2] = 1.0, x_ref, v_ref, a_next
    rs[RS.braking] = braking
    return x_ref, v_ref, a_ref, delay_s


@numba.njit(cache=True)
def follow_lead(table, start_station_m, rc, rs, t):
    """The reference of this period of a train's car behind the lead (``rc[RC.follows_lead]``), whose ``rs`` is the
    lead's, updated by the lead's controller earlier in the same period: ``(x_ref, v_ref, a_ref, delay_s)``. One ATO
    drives the train: while the lead recovers, the car's reference is the lead's ``rc[RC.lead_offset_m]`` behind it;
    on the schedule, the car's own schedule (the lead's, that far behind) sampled as late as the lead's."""
    delay_s = rs[RS.delay_out_s]
    if rs[RS.recovering] != 0.0:
        return rs[RS.x_out_m] - rc[RC.lead_offset_m], rs[RS.v_out_m_s], rs[RS.a_out_m_s2], delay_s
    x_ref, v_ref, a_ref, _ = sample_profile(table, start_station_m, t - delay_s)
    return x_ref, v_ref, a_ref, delay_s


@numba.njit(cache=True)
def dwell_regulation(table, rc, t, delay_s):
    """The delay (s) after this period's share of the dwell-time regulation (module docstring): while the schedule
    sampled ``delay_s`` late (at ``t - delay_s``) is at rest inside the trip (a dwell), it runs ``1 / f`` times as
    fast as the clock, ``f`` = ``rc[RC.dwell_fraction]``, so each planned dwell is kept for at least ``f`` of it
    and the delay falls by ``(1 / f - 1)`` a second, to 0 at the least. ``delay_s`` itself with ``f`` = 1, on time,
    or moving."""
    f = rc[RC.dwell_fraction]
    if f >= 1.0 or delay_s <= 0.0:
        return delay_s
    tau = t - delay_s
    n = table.shape[0] - 1
    if not table[0, 0] < tau < table[n, 0]:
        return delay_s  # before the trip's start (its departure is the plan's) or after its end
    k = np.searchsorted(table[:n, 0], tau, side="right") - 1
    if table[k, 2] != 0.0 or table[k, 3] != 0.0 or table[k, 4] != 0.0:
        return delay_s  # moving
    return max(0.0, delay_s - rc[RC.period_s] * (1.0 / f - 1.0))
