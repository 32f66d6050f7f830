"""Long-stator sections fixed in the guideway: their map, block switching, overlaps, feeders, losses.

Geometry (``lsm.stator = "sections"``; stations along the guideway centreline, m). Each side
(0 left, 1 right) has its own stator, cut into sections of length ``Ls``; section ``n`` of
side ``s`` spans ``[n Ls + o_s, (n + 1) Ls + o_s)`` with ``o_left = 0`` and ``o_right = 0``
(``lsm.switching = "leapfrog"``) or ``Ls / 2`` (``"alternate"``: the boundaries of the two
sides staggered by half a section, so that a magnet crosses a boundary on one side at a time).
Each side has ``N`` wayside inverters; section ``n`` is wired to inverter ``s N + (n mod N)``:
consecutive sections on different inverters, which take turns along the line (the leapfrog,
"Bocksprung", arrangement of long-stator block switching, generalised from two to N
inverters; docs/guide/sections.md gives the sources).

Coupling. Magnet segment ``i`` (side ``s_i``, station ``x_i``, length ``2 h``) and the section
of inverter ``j`` overlap by the fraction ``w_ji = |[x_i - h, x_i + h] & section_j| / 2h``.
The section's back-EMF constant is the sum over the magnets over it, ``psi_j = sum_i w_ji psi_i``
(``psi_i`` from segment i's thrust law, EQ4); the current a segment sees is
``sum_j w_ji i_j`` (the force on a segment is the sum over the sections under it, weighted by
overlap). The two are the same matrix, so the air-gap power ``1.5 w sum_j psi_j iq_j`` equals the
thrust power ``sum_i Th_i v``.

Switching (the wayside's switchgear, from the vehicle's position reading ``x_r`` and the
design offsets of its segments): on each side every section touching the stretch
``[x_r + x_min - h - lead, x_r + x_max + h + lead]`` is connected to its inverter
(``lsm.switch_lead_m``: switched on before the first magnet arrives, off after the last has
left). An inverter stays on its last section until the next section of its own comes up. The
switchover period: the gates are blocked (no voltage) and the old section's remaining
current is dropped (its stored energy ``0.75 L |i|^2`` is booked as switching loss).

Section electrical data: the vehicle-following drive's R and L (``lsm.resistance_ohm``,
``lsm.inductance_h``: the stator under all arrays) per metre of stator times ``Ls``, plus the
feeder ``wayside.feeder_ohm_per_km`` times its length from the substation (every
``wayside.substation_spacing_m``, the line divided evenly: :func:`substation_spacing_m`; each at the
middle of its stretch) to the section's centre.

Losses per inverter and period (:func:`wayside_losses`): section copper ``1.5 R_s Int |i|^2``,
feeder copper ``1.5 R_f Int |i|^2`` (the split of the LSM step's exact copper loss by R), and
the inverter, ``T (1.5 r_on I^2 + (6 / pi) V_th I)`` with ``I`` the r.m.s. of the current
amplitude over the period (conduction as an on-resistance; threshold and switching loss as a
voltage times the phases' mean absolute current ``(2 / pi) I``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba.types import boolean, float64, int64  # noqa: F401  (the bundle's field types)

from ..bundles import bundle, inlined
from ..model import Layout
from ..params import Params
from .substations import SubstationRelay, feeding_index, substation_out, substation_relay

__all__ = ["StatorMap", "StatorSections", "stator_map", "section_span_m", "switch_sections", "overlap_weights",
           "feeder_ohm", "wayside_losses", "section_length_m", "inverters_per_side", "substation_spacing_m",
           "substation_outage", "feeding_substation", "initial_sections", "placeholder_map",
           "boundary_crossings_m", "section_dead", "NO_SECTION", "NOT_HELD"]

_SIX_OVER_PI = 6.0 / math.pi
#: ``StatorMap.fault_section`` of no faulty section
NO_SECTION = -(2 ** 62)


class StatorMap(NamedTuple):
    """The section map and wayside data (build with :func:`stator_map`; ``enabled`` False: the
    vehicle-following drives, every other field a placeholder).

    ``section_length_m`` Ls; ``offset_m`` (2,) boundary offset per side; ``n_inverters`` N per
    side; ``span_lo_m``, ``span_hi_m``: the switched-on stretch relative to the position
    reading (lead included); ``segment_half_m`` h; ``segment_side`` (n_seg,) 0 left / 1 right;
    ``segment_x_m`` (n_seg,) design body x of each segment; per section ``r_section_ohm``,
    ``l_section_h``; ``feeder_ohm_per_m``, ``substation_spacing_m``; each inverter's
    ``dc_link_v``; the inverter loss model ``inverter_on_ohm``, ``inverter_threshold_v``;
    ``receptive`` (braking into the supply, else into a resistor); the wayside faults
    (``[faults]``): the left-side ``fault_section`` they hit (:data:`NO_SECTION`: none), its feeder
    open from ``feeder_fault_s`` (0: never), its switching ``switch_late_m`` of travel late (0: on time).
    ``held_m`` (2,): the stations ``[lo, hi)`` where another train holds the wayside (:mod:`maglev_mj.train.line`):
    a section whose centre lies there is not energised for this vehicle (:data:`NOT_HELD`, an empty interval: none).
    The substations (:mod:`maglev_mj.guideway.substations`): ``out_from_s``, ``out_to_s`` (n_sub,) when each is
    out, ``[from, to)`` (inf, inf: never; a scheduled trip, ``[faults] substation_trip_*``, written at the build, the
    overload protection's trips as the run goes): every section whose centre lies in its stretch is dead then,
    unless ``backfeed`` (``faults.substation_trip_backfeed``): the nearer live neighbour feeds it through the tie
    switches, over a feeder that much longer (:func:`feeder_ohm`); ``relay`` their overload protection
    (:class:`~maglev_mj.guideway.substations.SubstationRelay`).
    """

    enabled: boolean
    section_length_m: float64
    offset_m: float64[:]
    n_inverters: int64
    span_lo_m: float64
    span_hi_m: float64
    segment_half_m: float64
    segment_side: int64[:]
    segment_x_m: float64[:]
    r_section_ohm: float64
    l_section_h: float64
    feeder_ohm_per_m: float64
    substation_spacing_m: float64
    dc_link_v: float64
    inverter_on_ohm: float64
    inverter_threshold_v: float64
    receptive: boolean
    fault_section: int64
    feeder_fault_s: float64
    switch_late_m: float64
    held_m: float64[:]
    out_from_s: float64[:]
    out_to_s: float64[:]
    backfeed: boolean
    relay: SubstationRelay


#: ``StatorMap.held_m`` of a vehicle alone on the line: an empty interval (no section held by another train)
NOT_HELD = (math.inf, math.inf)


def section_length_m(params: Params) -> float:
    """``lsm.section_length_m``, or 0.6 of one array (a module's) when 0."""
    return params.lsm.section_length_m or 0.6 * params.magnets.array_length_m


def _segment_geometry(params: Params) -> tuple[np.ndarray, np.ndarray, float]:
    """(segment side (n_seg,), design body x (n_seg,), half a segment's length)."""
    lay = Layout.from_params(params)  # the segments in plant order: module by module, left side first, front first
    sides = [(s, xm + x) for xm in lay.module_x_m for s in (0, 1) for x in lay.segment_x_m]
    return np.array([s for s, _ in sides], np.int64), np.array([x for _, x in sides], float), \
        0.5 * params.magnets.array_length_m / params.magnets.segments_per_side


def substation_spacing_m(params: Params) -> float:
    """The substations' actual spacing (m): the line's length over the nearest whole number (at least one)
    of ``wayside.substation_spacing_m`` stretches, each substation at the middle of its stretch (a test
    track shorter than the spacing has one, at its middle)."""
    return params.track.length_m / params.n_substations


def feeding_substation(sm: StatorMap, station_m: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """:func:`~maglev_mj.guideway.substations.feeding_index` of ``sm`` at each of ``station_m``, ``time_s`` (both (n,),
    broadcast): (n,) int64, -1 where none feeds."""
    x, t = np.broadcast_arrays(np.asarray(station_m, float), np.asarray(time_s, float))
    return np.array([feeding_index(sm, float(a), float(b)) for a, b in zip(x.ravel(), t.ravel())],
                    np.int64).reshape(x.shape)


def substation_outage(params: Params) -> tuple[tuple[float, float], tuple[float, float]]:
    """``([lo, hi) m, [from, to) s)``: the stretch of the substation ``[faults] substation_trip_*`` takes out,
    and when (:data:`NOT_HELD` twice: none). The stretches are :func:`substation_spacing_m` long from station 0."""
    f = params.faults
    if not f.substation_trip_s > 0.0:
        return NOT_HELD, NOT_HELD
    spacing = substation_spacing_m(params)
    i = math.floor(f.substation_trip_station_m / spacing)
    until = f.substation_trip_s + f.substation_trip_duration_s if f.substation_trip_duration_s > 0 else math.inf
    return (i * spacing, (i + 1) * spacing), (f.substation_trip_s, until)


def inverters_per_side(params: Params) -> int:
    """``lsm.inverters_per_side``, or the fewest that never need one inverter on two sections at once:
    ``ceil(S / Ls) + 1`` for the switched-on stretch S (the arrays' span plus the lead at each end)."""
    if params.lsm.inverters_per_side:
        return int(params.lsm.inverters_per_side)
    _, x, h = _segment_geometry(params)
    span = float(x.max() - x.min()) + 2 * h + 2 * params.lsm.switch_lead_m
    return int(math.ceil(span / section_length_m(params) - 1e-9)) + 1


def stator_map(params: Params, *, enabled: bool | None = None) -> StatorMap:
    """The :class:`StatorMap` of ``params`` (a placeholder with ``enabled`` False for ``lsm.stator =
    "vehicle"``, or when ``enabled`` is False)."""
    lsm, w, f = params.lsm, params.wayside, params.faults
    side, x, h = _segment_geometry(params)
    if not (lsm.stator == "sections" if enabled is None else enabled):
        return placeholder_map(side, x, h)
    ls = section_length_m(params)
    stator_m = 2.0 * params.magnets.array_length_m * params.vehicle.modules  # under all arrays, both sides
    spacing = substation_spacing_m(params)
    feeder = w.feeder_ohm_per_km / 1e3
    if w.dc_link_v > 0:
        vdc = w.dc_link_v
    else:  # the vehicle's link per metre of stator, plus the farthest feeder's drop at the current limit
        i_max = params.controller.current_limit_pu * lsm.i_ref_a
        vdc = params.inverter.dc_link_v * ls / stator_m + math.sqrt(3.0) * feeder * 0.5 * (spacing + ls) * i_max
    offset = np.array([0.0, 0.5 * ls if lsm.switching == "alternate" else 0.0])
    n_sub = params.n_substations
    out_from, out_to = np.full(n_sub, math.inf), np.full(n_sub, math.inf)
    (lo, _), (t0, t1) = substation_outage(params)
    if math.isfinite(lo):
        out_from[int(round(lo / spacing))], out_to[int(round(lo / spacing))] = t0, t1
    relay = substation_relay(n_sub, trip=bool(w.substation_overload_trip),
                             limit_w=w.substation_overload_pu * w.substation_rating_w, window_s=w.substation_overload_s,
                             instant_limit_w=w.substation_instantaneous_pu * w.substation_rating_w
                             if w.substation_instantaneous_pu > 0 else math.inf,
                             instant_tau_s=w.substation_instantaneous_s, period_s=params.pwm_period_s,
                             breaker_s=w.substation_breaker_s)
    return bundle(StatorMap, enabled=True, section_length_m=ls, offset_m=offset,
                  n_inverters=inverters_per_side(params), span_lo_m=float(x.min()) - h - lsm.switch_lead_m,
                  span_hi_m=float(x.max()) + h + lsm.switch_lead_m, segment_half_m=h, segment_side=side,
                  segment_x_m=x, r_section_ohm=lsm.resistance_ohm * ls / stator_m,
                  l_section_h=lsm.inductance_h * ls / stator_m, feeder_ohm_per_m=feeder,
                  substation_spacing_m=spacing, dc_link_v=vdc, inverter_on_ohm=w.inverter_on_ohm,
                  inverter_threshold_v=w.inverter_threshold_v, receptive=bool(w.receptive),
                  fault_section=int(math.floor(f.wayside_fault_station_m / ls)) if f.wayside_fault_station_m > 0
                  else NO_SECTION, feeder_fault_s=f.feeder_fault_s, switch_late_m=f.switch_late_m,
                  held_m=np.array(NOT_HELD), out_from_s=out_from, out_to_s=out_to,
                  backfeed=bool(f.substation_trip_backfeed), relay=relay)


def placeholder_map(segment_side: np.ndarray, segment_x_m: np.ndarray, segment_half_m: float) -> StatorMap:
    """A disabled :class:`StatorMap` (the vehicle-following drives) of segments on ``segment_side`` (n_seg,) at
    ``segment_x_m`` (n_seg,), each ``2 segment_half_m`` long: one substation, never out, its relay idle."""
    return bundle(StatorMap, enabled=False, section_length_m=1.0, offset_m=np.zeros(2), n_inverters=0,
                  span_lo_m=0.0, span_hi_m=0.0, segment_half_m=float(segment_half_m),
                  segment_side=np.asarray(segment_side, np.int64), segment_x_m=np.asarray(segment_x_m, float),
                  r_section_ohm=0.0, l_section_h=0.0, feeder_ohm_per_m=0.0, substation_spacing_m=1.0,
                  dc_link_v=0.0, inverter_on_ohm=0.0, inverter_threshold_v=0.0, receptive=True,
                  fault_section=NO_SECTION, feeder_fault_s=0.0, switch_late_m=0.0,
                  held_m=np.array(NOT_HELD), out_from_s=np.full(1, math.inf), out_to_s=np.full(1, math.inf),
                  backfeed=False, relay=substation_relay(1))


@inlined
def section_span_m(sm, side, n):
    """Start and end station (m) of section ``n`` of ``side``."""
    a = n * sm.section_length_m + sm.offset_m[side]
    return a, a + sm.section_length_m


@numba.njit(cache=True)
def switch_sections(sm, position_m, section, changed):
    """Block switching at the position reading ``position_m``: every section touching the
    switched-on stretch is connected to its inverter. ``section`` (2N,) int64 each inverter's
    connected section, updated in place; ``changed`` (2N,) set True where it changed. Returns
    how many changed."""
    nv = sm.n_inverters
    ls = sm.section_length_m
    count = 0
    for j in range(section.shape[0]):
        changed[j] = False
    for side in range(2):
        off = sm.offset_m[side]
        n0 = int(math.floor((position_m + sm.span_lo_m - off) / ls))
        n1 = int(math.floor((position_m + sm.span_hi_m - off) / ls))
        for n in range(n0, min(n1, n0 + nv - 1) + 1):  # never more than one section per inverter
            j = side * nv + n % nv
            if section[j] != n:
                section[j] = n
                changed[j] = True
                count += 1
    return count


@numba.njit(cache=True)
def initial_sections(sm, position_m, section):
    """Every inverter on the section of its own in the window of N that ends at the front of the
    switched-on stretch at ``position_m``: those the stretch touches, and behind them the rest (so that
    each is connected somewhere from the start, and the next section ahead switches on when reached)."""
    nv = sm.n_inverters
    for side in range(2):
        n1 = int(math.floor((position_m + sm.span_hi_m - sm.offset_m[side]) / sm.section_length_m))
        for r in range(nv):
            section[side * nv + r] = n1 - (n1 - r) % nv


@numba.njit(cache=True)
def overlap_weights(sm, segment_station_m, section, weights):
    """``weights`` (2N, n_seg): the fraction of segment i (at its ``segment_station_m``) over the
    section of inverter j (0 on the other side)."""
    h = sm.segment_half_m
    nv = sm.n_inverters
    inv_len = 1.0 / (2.0 * h)
    for j in range(weights.shape[0]):
        side = j // nv
        a = section[j] * sm.section_length_m + sm.offset_m[side]  # section_span_m, written out: the reference
        b = a + sm.section_length_m  # loop runs this kernel as Python (py_func), with no compiled call inside
        for i in range(weights.shape[1]):
            if sm.segment_side[i] != side:
                weights[j, i] = 0.0
                continue
            lo = max(a, segment_station_m[i] - h)
            hi = min(b, segment_station_m[i] + h)
            weights[j, i] = (hi - lo) * inv_len if hi > lo else 0.0


@numba.njit(cache=True)
def feeder_ohm(sm, side, n, time_s):
    """Feeder resistance (ohm per phase) of section ``n`` of ``side`` in the period starting at ``time_s``: from
    the substation of its stretch (at the middle of it) to the section's centre; while that substation is out and
    a neighbour back-feeds the stretch (``sm.backfeed``: :func:`~maglev_mj.guideway.substations.feeding_index`),
    from that one."""
    a = n * sm.section_length_m + sm.offset_m[side]  # section_span_m, written out (as in overlap_weights)
    c = 0.5 * (a + (a + sm.section_length_m))
    d = sm.substation_spacing_m
    k = math.floor(c / d)
    own = min(max(k, 0), sm.out_from_s.shape[0] - 1)
    if substation_out(sm, own, time_s):
        f = feeding_index(sm, c, time_s)
        if f >= 0:
            return sm.feeder_ohm_per_m * abs(c - (f + 0.5) * d)
    return sm.feeder_ohm_per_m * abs(c - (k + 0.5) * d)


@numba.njit(cache=True)
def section_dead(sm, side, n, position_m, time_s):
    """Whether section ``n`` of ``side`` carries no current in the period starting at ``time_s`` (position
    reading ``position_m``): the faulty left section with its feeder open, or not yet switched on by a late
    switch (its switch-on, due when the switched-on stretch reaches its start, comes ``switch_late_m`` later); or
    held by another train (its centre in ``sm.held_m``: the interlock does not switch it to this vehicle's inverter);
    or fed by no substation (its own out, and not back-fed by a live neighbour:
    :func:`~maglev_mj.guideway.substations.feeding_index`)."""
    centre = (n + 0.5) * sm.section_length_m + sm.offset_m[side]
    if sm.held_m[0] <= centre < sm.held_m[1]:
        return True
    if feeding_index(sm, centre, time_s) < 0:
        return True  # its substation is out, and no neighbour feeds it
    if side != 0 or n != sm.fault_section:
        return False
    if sm.feeder_fault_s > 0.0 and time_s >= sm.feeder_fault_s:
        return True
    if sm.switch_late_m > 0.0:
        start = n * sm.section_length_m + sm.offset_m[0]
        return position_m + sm.span_hi_m < start + sm.switch_late_m
    return False


@numba.njit(cache=True)
def wayside_losses(sm, r_total_ohm, copper_j, period_s):
    """``(section copper, feeder copper, inverter loss)`` (J) of one inverter over a period whose
    LSM step lost ``copper_j`` in its section and feeder (``r_total_ohm`` together)."""
    sec = copper_j * (sm.r_section_ohm / r_total_ohm)
    i_sq = copper_j / (1.5 * r_total_ohm * period_s)  # mean square of the current amplitude, A^2
    inv = period_s * (1.5 * sm.inverter_on_ohm * i_sq + _SIX_OVER_PI * sm.inverter_threshold_v * math.sqrt(i_sq))
    return sec, copper_j - sec, inv


class StatorSections:
    """The section map of a scenario and its switching state (wraps the kernels above).

    ``section`` (2N,) the section each inverter is connected to; :meth:`switch` at a position
    reading, :meth:`weights` at the segments' stations.
    """

    def __init__(self, params: Params, *, position_m: float):
        self.map = stator_map(params)
        self.n_inverters = int(self.map.n_inverters)
        self.section = np.zeros(2 * self.n_inverters, np.int64)
        self.changed = np.zeros(2 * self.n_inverters, np.bool_)
        if self.map.enabled:
            initial_sections(self.map, float(position_m), self.section)

    def switch(self, position_m: float) -> np.ndarray:
        """Switch at ``position_m``; returns the (2N,) flags of the inverters whose section changed."""
        switch_sections(self.map, float(position_m), self.section, self.changed)
        return self.changed

    def weights(self, segment_station_m: np.ndarray) -> np.ndarray:
        """(2N, n_seg) overlap fractions at the segments' stations."""
        w = np.zeros((2 * self.n_inverters, len(self.map.segment_side)))
        overlap_weights(self.map, np.asarray(segment_station_m, float), self.section, w)
        return w


def boundary_crossings_m(params: Params, station_from_m: float, station_to_m: float) -> np.ndarray:
    """Sorted vehicle-centre stations (m) in ``[station_from_m, station_to_m]`` at which an end of a magnet
    segment crosses a section boundary, either side (where the thrust may dip or jump)."""
    sm = stator_map(params, enabled=True)
    ls = float(sm.section_length_m)
    ends = np.concatenate([sm.segment_x_m - sm.segment_half_m, sm.segment_x_m + sm.segment_half_m])
    sides = np.concatenate([sm.segment_side, sm.segment_side])
    out = []
    for e, side in zip(ends, sides):
        off = float(sm.offset_m[side])
        n0 = math.ceil((station_from_m + e - off) / ls)
        n1 = math.floor((station_to_m + e - off) / ls)
        out.extend(n * ls + off - e for n in range(n0, n1 + 1))
    return np.unique(np.round(np.array(out, float), 9))
