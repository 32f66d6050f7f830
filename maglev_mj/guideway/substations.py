"""The long stator's substations: which one feeds a section, when one is out, and their overload protection.

The line is divided evenly into ``n`` stretches (:func:`~maglev_mj.guideway.stator.substation_spacing_m` ``d``
each, from station 0), substation ``k`` at the middle of stretch ``k``, feeding the sections whose centres lie in
it (:func:`feeding_index`). Substation ``k`` is *out* over the times ``[out_from_s[k], out_to_s[k])`` of the
:class:`~maglev_mj.guideway.stator.StatorMap` (inf, inf: never): a scheduled trip (``[faults] substation_trip_*``)
is written there when the map is built, and the overload protection below writes its trips there as the run goes.
While a substation is out its stretch is dead, unless the tie switches back-feed it
(``faults.substation_trip_backfeed``): then each of its sections is fed by the nearer of its live neighbours
``k - 1``, ``k + 1`` (the lower on a tie) over a feeder that much longer; with both neighbours out too, it is dead.

**The overload protection** (``wayside.substation_overload_trip``). A traction substation (its rectifier and the
wayside inverters it feeds) is rated for a short-time overload: IEC 60146-1-1 duty class VI, 3 pu for 1 min
(``wayside.substation_overload_pu`` of ``wayside.substation_rating_w`` for ``wayside.substation_overload_s``). Its
protection enforces the rating as a thermal overload relay would: it trips the substation's breaker once its load
``|P|`` averaged over the trailing ``overload_s`` exceeds ``overload_pu * rating``, and keeps it locked out (a
thermal trip waits for the operator: not within a run). The relay's measure, per substation (:func:`relay_period`):
each period's energy ``|sum of the cars' P T|`` booked to the substation feeding the vehicle at its position reading
(a train's cars each to their own; a braking car's return nets against another car's draw first, as on the bus),
into bins of ``overload_s / RELAY_BINS``; the trailing mean at the end of each period is the energy of the current
bin and the ``RELAY_BINS - 1`` before it, plus the part of the one before those still inside the window (taken as
spread evenly over its bin), over ``overload_s``; the load before the run's start counts zero (the substation was
idle). That is the record's verdict (:func:`~maglev_mj.metrics.substation_duty`'s ``short_time_w``) enforced: on a
record longer than the window the two differ only by how the load varied within the one bin at the window's start
and by the record's sampling; on a shorter one the verdict, which means over the record, is stricter.

**The instantaneous element** (``wayside.substation_instantaneous_pu``, 0 = none): the feeder breaker's
direct-acting overcurrent release. It trips the substation once its load ``|P|`` (each closed period's, as booked
above) through a first-order filter of ``wayside.substation_instantaneous_s`` exceeds ``instantaneous_pu *
rating``: the short-circuit and start-current element beside the thermal one. The quantity is power, not
current: the bus is near its nominal voltage while the substation carries its rating (the regulation's few per
cent), so one is the other times a constant, and the rating is the project's in watts.

**The breaker.** Either element's trip (``trip_s``: when the relay operated, the end of the period whose measure
passed its limit) opens the breaker ``wayside.substation_breaker_s`` later: the substation is out from then
(``out_from_s``), and until then its load flows and is booked as before. Each substation trips once (``cause``:
1 the overload, 2 the instantaneous element).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba.types import boolean, float64  # noqa: F401  (the bundle's field types)

from ..bundles import bundle, index_map, inlined

__all__ = ["SubstationRelay", "RELAY", "RELAY_BINS", "CAUSE_OVERLOAD", "CAUSE_INSTANTANEOUS",
           "substation_relay", "substation_out", "feeding_index",
           "relay_period", "relay_load_w", "substations_out", "window_energy_j"]

#: bins of the relay's trailing window: 600, a bin of 0.1 s for the duty class's 1 min window (its thermal time
#: resolution: the window is known to a bin)
RELAY_BINS = 600

#: entries of ``SubstationRelay.state``: the current bin's number (from t = 0), the trips so far, the end of the last
#: period booked (s; -inf: none yet)
RELAY = index_map("RelayState", ("bin", "trips", "booked_to_s"))

#: ``SubstationRelay.cause`` of a substation that tripped: its overload (the trailing window's mean), its
#: instantaneous element (the filtered load); 0: not tripped (named in the summary by
#: :data:`~maglev_mj.metrics.TRIP_ELEMENTS`, in this order)
CAUSE_OVERLOAD, CAUSE_INSTANTANEOUS = 1.0, 2.0


class SubstationRelay(NamedTuple):
    """Every substation's overload protection (build with :func:`substation_relay`; module docstring).

    ``trip`` whether it trips (else it only measures); ``limit_w`` ``overload_pu * rating`` (W); ``window_s`` the
    trailing window; ``bin_s`` a bin (``window_s / RELAY_BINS``); per substation (rows) ``bins_j`` (n_sub,
    RELAY_BINS + 1) the energy of each bin, a ring; ``sum_j`` (n_sub,) theirs together (the current bin
    included); ``load_w`` (n_sub,) the window's mean at the end of the last period; ``pending_j`` (n_sub,) this period's net energy so far (a train's cars each add theirs; the bank
    that closes the period books it); ``trip_s`` (n_sub,) when each tripped (its relay operated; inf: not);
    ``instant_limit_w`` the instantaneous element's limit (W; inf: none), ``instant_alpha`` its filter's gain per
    period (``1 - exp(-T / tau)``), ``instant_w`` (n_sub,) its filtered load (W); ``breaker_s`` the breakers'
    opening time; ``cause`` (n_sub,) why each tripped (:data:`CAUSE_OVERLOAD`, :data:`CAUSE_INSTANTANEOUS`; 0: not);
    ``state`` :data:`RELAY`. A train's cars share one (the substations are the line's)."""

    trip: boolean
    limit_w: float64
    window_s: float64
    bin_s: float64
    bins_j: float64[:, :]
    sum_j: float64[:]
    load_w: float64[:]
    pending_j: float64[:]
    trip_s: float64[:]
    instant_limit_w: float64
    instant_alpha: float64
    instant_w: float64[:]
    breaker_s: float64
    cause: float64[:]
    state: float64[:]


def substation_relay(n_substations: int, *, trip: bool = False, limit_w: float = 0.0, window_s: float = 60.0,
                     instant_limit_w: float = math.inf, instant_tau_s: float = 0.0, period_s: float = 1.0,
                     breaker_s: float = 0.0) -> SubstationRelay:
    """The relays of ``n_substations``, idle (nothing booked, none tripped): tripping over ``limit_w`` (W) averaged
    over ``window_s`` (s), or over ``instant_limit_w`` (W; inf: no such element) filtered with ``instant_tau_s``
    (s; 0: the period's own load) at the loop's ``period_s``, with ``trip``, else measuring only; each breaker
    opening ``breaker_s`` (s) after its trip."""
    n = max(int(n_substations), 1)
    alpha = 1.0 - math.exp(-float(period_s) / instant_tau_s) if instant_tau_s > 0 else 1.0
    state = np.zeros(len(RELAY))
    state[RELAY.booked_to_s] = -math.inf
    return bundle(SubstationRelay, trip=bool(trip), limit_w=float(limit_w), window_s=float(window_s),
                  bin_s=float(window_s) / RELAY_BINS, bins_j=np.zeros((n, RELAY_BINS + 1)), sum_j=np.zeros(n),
                  load_w=np.zeros(n), pending_j=np.zeros(n), trip_s=np.full(n, math.inf),
                  instant_limit_w=float(instant_limit_w), instant_alpha=alpha, instant_w=np.zeros(n),
                  breaker_s=float(breaker_s), cause=np.zeros(n), state=state)


@inlined
def substation_out(sm, k, time_s):
    """Whether substation ``k`` of ``sm`` (:class:`~maglev_mj.guideway.stator.StatorMap`) is out at ``time_s``."""
    return sm.out_from_s[k] <= time_s < sm.out_to_s[k]


@numba.njit(cache=True)
def feeding_index(sm, station_m, time_s):
    """The substation feeding the sections at ``station_m`` at ``time_s`` (module docstring): its stretch's (the
    first and last stretch reaching past the line's ends); while that one is out and back-fed, the nearer live
    neighbour (the lower on a tie); -1 while none feeds it (out, and no back-feed or no live neighbour)."""
    d = sm.substation_spacing_m
    n = sm.out_from_s.shape[0]
    k = min(max(int(math.floor(station_m / d)), 0), n - 1)
    if not substation_out(sm, k, time_s):
        return k
    if not sm.backfeed:
        return -1
    best = -1
    dist = math.inf
    for f in (k - 1, k + 1):
        if 0 <= f < n and not substation_out(sm, f, time_s):
            e = abs(station_m - (f + 0.5) * d)
            if e < dist:
                best = f
                dist = e
    return best


@inlined
def relay_load_w(sm, k):
    """Substation ``k``'s load as its relay measured it at the end of the last period: the trailing window's mean
    ``|P|`` (W)."""
    return sm.relay.load_w[k]


@inlined
def substations_out(sm, time_s):
    """How many substations are out at ``time_s``."""
    count = 0
    for k in range(sm.out_from_s.shape[0]):
        if substation_out(sm, k, time_s):
            count += 1
    return count


@numba.njit(cache=True)
def relay_period(sm, closes, position_m, substation_power_w, t, T):
    """Book one bank's period (starting at ``t``, ``T`` long) to the relays of ``sm``: ``substation_power_w`` (W,
    signed: its inverters' net draw from the bus) to the substation feeding the vehicle at ``position_m`` (its
    position reading: the switching's). ``closes``: this bank closes the period (the lone vehicle, a train's last
    car): the period's net energy per substation goes into its bin, the window rolls on, the instantaneous filter
    steps, and a substation whose window's mean now exceeds the limit, or whose filtered load exceeds the
    instantaneous limit, trips at ``t + T`` (with ``trip``; locked out), out once its breaker has opened. Nothing on
    a disabled map."""
    if not sm.enabled:
        return
    rl = sm.relay
    k = feeding_index(sm, position_m, t)
    if k >= 0:
        rl.pending_j[k] += substation_power_w * T
    if not closes:
        return
    n, nb = rl.bins_j.shape[0], rl.bins_j.shape[1]
    b = math.floor(t / rl.bin_s)
    last = int(rl.state[RELAY.bin])
    if b > last:  # new bins: empty their slots (the oldest bins'), the window's sum again from the ring (no drift)
        for bb in range(max(last + 1, b - nb + 1), b + 1):
            for i in range(n):
                rl.bins_j[i, bb % nb] = 0.0
        for i in range(n):
            s = 0.0
            for q in range(nb):
                s += rl.bins_j[i, q]
            rl.sum_j[i] = s
        rl.state[RELAY.bin] = b
    slot = int(b % nb)
    oldest = int((b + 1) % nb)  # bin b - RELAY_BINS: the part of it the window has left behind is phase of it
    phase = (t + T) / rl.bin_s - b
    end = t + T
    for i in range(n):
        e = abs(rl.pending_j[i])
        rl.pending_j[i] = 0.0
        rl.bins_j[i, slot] += e
        rl.sum_j[i] += e
        rl.load_w[i] = (rl.sum_j[i] - phase * rl.bins_j[i, oldest]) / rl.window_s
        rl.instant_w[i] += rl.instant_alpha * (e / T - rl.instant_w[i])
        if rl.trip and rl.trip_s[i] == math.inf and not substation_out(sm, i, end):
            cause = 0.0
            if rl.instant_w[i] > rl.instant_limit_w:
                cause = CAUSE_INSTANTANEOUS
            elif e > 0.0 and rl.load_w[i] > rl.limit_w:
                cause = CAUSE_OVERLOAD
            if cause > 0.0:
                opens = end + rl.breaker_s
                if end < sm.out_from_s[i] < opens:  # a scheduled outage would begin while the breaker opens
                    opens = sm.out_from_s[i]
                sm.out_from_s[i] = opens
                sm.out_to_s[i] = math.inf
                rl.trip_s[i] = end
                rl.cause[i] = cause
                rl.state[RELAY.trips] += 1.0
    rl.state[RELAY.booked_to_s] = end


def window_energy_j(relay: SubstationRelay, time_s: float) -> np.ndarray:
    """Each substation's energy (J, (n_sub,)) that ``relay`` booked over the window ending at ``time_s`` (its own
    clock), as :func:`relay_period` measures it (the oldest bin's part interpolated), also for a relay that stopped
    booking before ``time_s`` (a train that ended its trip: the bins it booked still in the window count, the
    time since nothing) or has booked nothing yet. What a line's protection sums over its trains
    (:class:`~maglev_mj.train.line.LineSimulation`)."""
    bins, nb = relay.bins_j, relay.bins_j.shape[1]
    if time_s <= 0.0:
        return np.zeros(bins.shape[0])
    b = math.floor(time_s / relay.bin_s)
    last = int(relay.state[RELAY.bin])
    phase = time_s / relay.bin_s - b
    total = np.zeros(bins.shape[0])
    for bb in range(max(b - nb + 1, 0), min(b, last) + 1):  # the ring holds bins last - nb + 1 .. last
        total += bins[:, bb % nb] * ((1.0 - phase) if bb == b - nb + 1 else 1.0)
    return total
