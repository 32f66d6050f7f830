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
   ``x += (v_before + v) T / 2``.
3. *Rejoined.* Once its speed has reached the schedule's speed at its station -- the schedule's state at ``t_s``, the
   first time the schedule passes that station (:func:`schedule_time_at`) -- the reference is the schedule again,
   sampled ``t - t_s`` later than planned from then on (the controller's ``profile_delay_s``; only the dwell-time
   regulation below shortens it).
4. *Braking.* If the schedule is braking where the reference is, and is slower there (a vehicle that coasted, its
   drives dead, into the approach of a stop or a lower limit faster than the schedule would be there), rejoining it
   would leave the vehicle above its braking curve, to overrun the stop. The reference brakes instead, at the
   constant rate that ends at the braking's end (:func:`braking_end`: the stop, or the lower limit's start) at its
   speed, ``(v^2 - v_e^2) / (2 (x_e - x))``, and rejoins there. Once recovering, the reference is the vehicle's own
   plan, so it is started again from the vehicle whenever the vehicle leaves it by either trigger, ahead as well as
   behind (a vehicle that cannot brake as hard gets a harder plan from where it is).

The schedule's speed at a station is the speed limit there (or less, on a braking curve into a stop), so a recovery
never runs faster than the trip planner allowed at any place. Trips run forward (stations increasing), so each
station is passed once; at a dwell the schedule is at rest and any vehicle behind it rejoins at its arrival.

A recovery is counted when the reference leaves the schedule; a vehicle held more than ``recovery_position_error_m``
behind it but at its speed is anchored and rejoined in the same period, period after period (the schedule waits for
it, as with the supply limit), and that run of periods counts as one.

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

__all__ = ["REC_CONFIG", "RC", "REC_STATE", "RS", "schedule_time_at", "braking_end", "recovery_reference",
           "dwell_regulation"]

#: the recovery's configuration vector: the triggers (m/s, m; speed 0 = off), the recovery acceleration and jerk
#: (m/s^2, m/s^3), the control period (s), the least fraction of a planned dwell kept to make up a delay (1: none)
REC_CONFIG = ("speed_error_m_s", "position_error_m", "accel_m_s2", "jerk_m_s3", "period_s", "dwell_fraction")
RC = index_map("RecoveryConfig", REC_CONFIG)
#: its state: 1.0 while the reference is the recovery's (else 0.0), the recovery reference's station (m), speed
#: (m/s) and acceleration (m/s^2), the recoveries begun so far, 1.0 if the last period anchored (else 0.0), 1.0 while
#: the recovery brakes to the end of a braking of the schedule (else 0.0)
REC_STATE = ("recovering", "x_m", "v_m_s", "a_m_s2", "count", "anchored", "braking")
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
    """``(station_m, speed_m_s)`` where the braking of the motion ``table`` under way at ``t`` ends: the start of its
    first later row at zero acceleration (a cruise under a lower limit, or rest at a stop or the end)."""
    n = table.shape[0] - 1
    k = max(np.searchsorted(table[:n, 0], t, side="right") - 1, 0)
    for j in range(k + 1, n + 1):
        if abs(table[j, 3]) < 1e-9:
            return table[j, 1], table[j, 2]
    return table[n, 1], table[n, 2]


@numba.njit(cache=True)
def recovery_reference(table, start_station_m, rc, rs, t, delay_s, x_ref, v_ref, a_ref, x_hat, v_hat, v_est):
    """The reference of this period with the recovery on (module docstring): ``(x_ref, v_ref, a_ref, delay_s)``.

    ``table``/``start_station_m``: the schedule; ``rc`` (:data:`RC`), ``rs`` (:data:`RS`, updated); ``t`` the time
    (s); ``delay_s`` how much later than planned the schedule is sampled so far; ``x_ref``, ``v_ref``, ``a_ref`` the
    schedule's reference at ``t - delay_s``; ``x_hat`` (m) and ``v_hat`` (m/s) the controller's motion estimate,
    ``v_est`` (m/s) the low-passed speed its velocity loop uses. The returned delay is ``delay_s`` or, at a rejoin,
    larger.
    """
    T = rc[RC.period_s]
    recovering = rs[RS.recovering] != 0.0
    if recovering:  # the recovery reference, one period on: ramping up, or braking at its constant rate
        a = rs[RS.a_m_s2] if rs[RS.braking] != 0.0 else min(rs[RS.a_m_s2] + rc[RC.jerk_m_s3] * T, rc[RC.accel_m_s2])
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
        recovering = True
        x_ref, v_ref, a_ref = x_hat, max(v_est, 0.0), 0.0
        rs[RS.braking] = 0.0
    rs[RS.anchored] = 1.0 if anchored else 0.0
    if not recovering:
        return x_ref, v_ref, a_ref, delay_s
    t_s = schedule_time_at(table, x_ref)
    _, v_s, a_s, _ = sample_profile(table, start_station_m, t_s)
    braking = rs[RS.braking] != 0.0
    rejoin = False
    if not braking and v_ref >= v_s:
        if a_s < 0.0:  # the schedule brakes here, slower than the reference: brake to where its braking ends
            braking = True
        else:  # back at the schedule's speed at this station
            rejoin = True
    if braking:
        x_e, v_e = braking_end(table, t_s)
        gap_m = x_e - x_ref
        if gap_m <= v_ref * T or v_ref <= v_e:  # at the braking's end
            rejoin = True
        else:  # the constant deceleration that ends there at its speed
            a_ref = -(v_ref * v_ref - v_e * v_e) / (2.0 * gap_m)
    if rejoin:  # on the schedule again, t - t_s later
        delay_s = max(delay_s, t - t_s)
        rs[RS.recovering], rs[RS.braking] = 0.0, 0.0
        x_ref, v_ref, a_ref, _ = sample_profile(table, start_station_m, t - delay_s)
        return x_ref, v_ref, a_ref, delay_s
    rs[RS.recovering], rs[RS.x_m], rs[RS.v_m_s], rs[RS.a_m_s2] = 1.0, x_ref, v_ref, a_ref
    rs[RS.braking] = 1.0 if braking else 0.0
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
