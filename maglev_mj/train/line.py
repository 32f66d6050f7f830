"""Several trains on one line over the long stator's sections: the headway, the block and the shared wayside.

``line.trains = n`` (> 1) runs ``n`` vehicles on the scenario's line, each its own one-car
:class:`~maglev_mj.sim.Simulation` (own MuJoCo model, plant, sensors with the noise seed ``sim.seed + i``,
wayside inverters and built-in controller), train ``i`` departing ``i * line.headway_s`` after the first
(plus any hold the supervision gives it). The trains are stepped in lockstep on the line's clock, in
chunks of ``chunk_s``, the one ahead first.

**The wayside, shared** (``lsm.stator = "sections"``, :mod:`maglev_mj.guideway.stator`). A section's
winding is switched to one inverter at a time, so a section the train ahead holds cannot feed the
train behind. Which sections a train holds (its *block*, :class:`Blocks`) depends on how many
inverter sets a substation has (``line.inverter_sets``): with one (each substation has the 2N inverters
one vehicle's switched stretch needs, as the scenario's wayside is sized), a train holds the whole
stretch of every substation its switched stretch reaches (a propulsion block: a second train in that
stretch finds every inverter busy); with as many sets as trains, it holds only the sections it is over,
padded by one section each way. The interlock: during each chunk, every section whose centre lies in
the block of the train ahead (at the chunk's start) is not energised for the train behind
(``StatorMap.held_m``, :func:`~maglev_mj.guideway.stator.section_dead`), as a real block-switched long stator
would leave the follower's drive dead there: only the inverter's status word says so (its terminals ``open``,
:mod:`~maglev_mj.drive.status`), which the built-in controller does not read.

**The supervision** (``line.supervision = "moving_block"``, :func:`plan_line`). The system must keep the
trains apart so that the interlock never bites: a follower may only be where it can stop, at the
service braking rate, before the block of the train ahead. Its movement authority at line time t: its
switched stretch's front, plus its stopping distance from its speed (:meth:`Blocks.stopping_m`), plus
``line.margin_m``, must lie in blocks the train ahead does not hold. The supervision applies it to the
trips as planned (both are known before departure: the trip planner's motion tables): a follower is held
at its platform (at the first station: its departure delayed) until its whole next leg keeps that
separation from the train ahead's planned motion; the hold is added to its dwell there. This is how an
ATO with a departure interlock keeps an urban line's trains from stopping between stations. A train
that has ended its trip leaves the line ``line.terminal_clear_s`` after its arrival (to a turnback or
the depot, not simulated) and holds nothing afterwards. During the run the interlock watches the actual
positions: a follower whose switched stretch reaches a held section is counted (``interlock_denied_s``).

:func:`shortest_headway_s` finds, on the planned trips, the least headway at which no follower is held.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ..control.trip import Trip
from ..errors import ScenarioError
from ..guideway.stator import NOT_HELD, stator_map, substation_spacing_m
from ..guideway.substations import CAUSE_INSTANTANEOUS, CAUSE_OVERLOAD, RELAY, window_energy_j
from ..params import Params, StopParams
from ..plant import TOT
from .consist import car_offsets_m, check_consist
from .simulation import TrainSimulation

__all__ = ["Blocks", "TrainPlan", "LineSimulation", "plan_line", "shortest_headway_s", "check_line", "run_line",
           "train_params"]

#: the supervision's time step on the planned trips (s): 0.05 s is 2.2 m at 44.4 m/s, inside the margin
PLAN_STEP_S = 0.05
#: the resolution of a hold and of the shortest headway (s)
HOLD_RESOLUTION_S = 0.05


def check_line(params: Params) -> None:
    """A one-line :class:`~maglev_mj.errors.ScenarioError` where several trains cannot run on the line."""
    ln, src = params.line, params.source
    if ln.trains < 2:
        raise ScenarioError(f"{src}: line.trains = {ln.trains}: a line run needs at least two trains")
    if params.lsm.stator != "sections":
        raise ScenarioError(f"{src}: line.trains = {ln.trains} needs lsm.stator = \"sections\" (the shared wayside), "
                            f"not {params.lsm.stator!r}")
    if not params.route.planned:
        raise ScenarioError(f"{src}: line.trains = {ln.trains} needs a [route] (the trips the supervision plans)")
    if 1 < ln.inverter_sets < ln.trains:
        raise ScenarioError(f"{src}: line.inverter_sets = {ln.inverter_sets}: 1 (a substation's stretch is a block) "
                            f"or at least line.trains = {ln.trains} (a train holds only its sections)")
    if params.scenario.mode != "run":
        raise ScenarioError(f"{src}: line.trains = {ln.trains} runs trips (scenario.mode = \"run\")")
    if params.train.cars > 1:  # a line of consists: each its own inverter set per car (check_consist's rule)
        check_consist(params)


class Blocks:
    """The block rule of a line (module docstring): which stations a train holds, and the supervision's test.

    ``span_lo_m``, ``span_hi_m``: a car's switched stretch about its centre (the lead included); ``tail_m``: the
    last car's centre behind the first's (0 for a single car: a train's stretches reach from its first car's front
    to its last car's tail, ``station_m`` being the first car's centre); ``section_length_m``; ``spacing_m`` the substations' stretch; ``per_stretch`` (one inverter set per
    substation). All methods take stations (m) and speeds (m/s) as floats or arrays."""

    def __init__(self, params: Params):
        sm = stator_map(params, enabled=True)
        self.span_lo_m, self.span_hi_m = float(sm.span_lo_m), float(sm.span_hi_m)
        self.tail_m = float(car_offsets_m(params)[-1])
        self.section_length_m = float(sm.section_length_m)
        self.spacing_m = substation_spacing_m(params)
        self.per_stretch = params.line.inverter_sets == 1
        self.a_m_s2, self.jerk_m_s3 = params.profile.a_max_m_s2, params.profile.jerk_m_s3
        self.margin_m = params.line.margin_m

    def block(self, lo_m, hi_m):
        """``(start, end)`` of the stations held by a train whose sections reach from ``lo_m`` to ``hi_m``: every
        substation stretch a section there is fed from (``per_stretch``), or those sections, one more each way."""
        ls = self.section_length_m
        if self.per_stretch:
            d = self.spacing_m
            return np.floor((lo_m - ls) / d) * d, (np.floor((hi_m + ls) / d) + 1.0) * d
        return lo_m - ls, hi_m + ls

    def held_m(self, station_m):
        """The block of a train with its (first car's) centre at ``station_m``: its cars' switched stretches', from
        the first car's front to the last car's tail."""
        return self.block(station_m - self.tail_m + self.span_lo_m, station_m + self.span_hi_m)

    def stopping_m(self, speed_m_s):
        """Stopping distance (m) from ``speed_m_s`` at the service braking rate (``profile.a_max_m_s2``) with the
        jerk limit: ``v^2 / 2a + v a / 2j``, exact above ``a^2 / j`` and an upper bound below."""
        v = np.abs(speed_m_s)
        return v * v / (2.0 * self.a_m_s2) + v * self.a_m_s2 / (2.0 * self.jerk_m_s3)

    def clear(self, behind_m, behind_speed_m_s, ahead_m):
        """Whether a follower at ``behind_m`` (centre) and ``behind_speed_m_s`` keeps its movement authority against
        the train ahead at ``ahead_m``: the block it could stop in ends where the ahead's block begins, or before."""
        reach = behind_m + self.span_hi_m + self.stopping_m(behind_speed_m_s) + self.margin_m
        return self.block(behind_m + self.span_lo_m, reach)[1] <= self.held_m(ahead_m)[0]


@dataclass(frozen=True)
class TrainPlan:
    """One train of a line: its ``params`` (its route with the holds added to its dwells, its seed, its
    duration), ``offset_s`` (its time 0 on the line's clock), its planned ``trip`` (own clock), ``holds_s``
    (at the first station, then at each stop, beyond the planned dwell) and ``leaves_s`` (line clock: when it
    leaves the line, ``line.terminal_clear_s`` after its arrival)."""

    params: Params
    offset_s: float
    trip: Trip
    holds_s: tuple[float, ...]
    leaves_s: float


def _stops(params: Params, i: int) -> list[StopParams]:
    return list(params.route.stops) if i == 0 or not params.line.follower_stops else list(params.line.follower_stops)


def _plan(params: Params, i: int, offset_s: float, holds) -> TrainPlan:
    """Train ``i``'s plan with ``holds`` (origin, then per stop): its trip planned on its own clock (quick: the
    parameters copied without validation; :func:`train_params` builds the validated ones)."""
    stops = [dataclasses.replace(s, dwell_s=s.dwell_s + h) for s, h in zip(_stops(params, i), holds[1:])]
    p = dataclasses.replace(params, route=dataclasses.replace(params.route, stops=stops))
    trip = Trip.from_params(p)
    off = offset_s + holds[0]
    return TrainPlan(params=p, offset_s=off, trip=trip, holds_s=tuple(float(h) for h in holds),
                     leaves_s=off + trip.end_time_s + params.line.terminal_clear_s)


def _positions(plan: TrainPlan, t_line: np.ndarray):
    x, v, _, _ = plan.trip.sample_array(np.asarray(t_line, float) - plan.offset_s)
    return x, v


def _violation(blocks: Blocks, ahead: TrainPlan, behind: TrainPlan, leg: int):
    """The first line time in ``behind``'s leg ``leg`` (from its appearance for the first) at which it would not
    keep its movement authority against ``ahead`` (planned), or None."""
    legs = behind.trip.legs
    t0 = behind.offset_s if leg == 0 else behind.offset_s + legs[leg].start_time_s
    t1 = behind.offset_s + legs[leg].end_time_s
    t1 = min(t1, ahead.leaves_s)
    if t1 < t0:
        return None
    t = np.append(np.arange(t0, t1, PLAN_STEP_S), t1)
    xb, vb = _positions(behind, t)
    xa, _ = _positions(ahead, t)
    bad = ~blocks.clear(xb, vb, xa)
    return float(t[np.argmax(bad)]) if bad.any() else None


def _least_hold(ok) -> float:
    """The least hold h >= 0 (to :data:`HOLD_RESOLUTION_S`) with ``ok(h)``; ``ok`` is monotone (a later departure
    only finds the train ahead further on)."""
    if ok(0.0):
        return 0.0
    lo, hi = 0.0, 1.0
    while not ok(hi):
        lo, hi = hi, 2.0 * hi
        if hi > 3.6e4:
            raise ScenarioError("line: a follower is never cleared to depart (the train ahead never leaves its block)")
    while hi - lo > HOLD_RESOLUTION_S:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def plan_line(params: Params, *, headway_s: float | None = None, supervision: bool | None = None) -> list[TrainPlan]:
    """Every train's plan (:class:`TrainPlan`), the first's unchanged; with the supervision (default: as
    ``line.supervision``) each follower's holds, leg by leg, the least that keep its movement authority against
    the train ahead over the whole leg (module docstring). ``headway_s``: instead of ``line.headway_s``."""
    h = params.line.headway_s if headway_s is None else float(headway_s)
    sup = params.line.supervision == "moving_block" if supervision is None else supervision
    blocks = Blocks(params)
    plans = [_plan(params, 0, 0.0, [0.0] * (len(_stops(params, 0)) + 1))]
    for i in range(1, params.line.trains):
        holds = [0.0] * (len(_stops(params, i)) + 1)
        if sup:
            for leg in range(len(holds)):
                def ok(x, leg=leg):
                    trial = holds[:leg] + [x] + holds[leg + 1:]
                    return _violation(blocks, plans[-1], _plan(params, i, i * h, trial), leg) is None
                holds[leg] = _least_hold(ok)
        plans.append(_plan(params, i, i * h, holds))
    return plans


def shortest_headway_s(params: Params, *, upper_s: float = 600.0) -> dict:
    """The least headway (to :data:`HOLD_RESOLUTION_S`) at which no follower is held on the planned trips (both
    trips then run as planned: unchanged), and what binds just below it: ``headway_s``, ``binding_time_s`` (line
    clock, a follower's own time is that less its offset), ``binding_leg``, the follower's ``behind_station_m``
    and ``behind_speed_m_s``, the train ahead's ``ahead_station_m``, the follower's ``stopping_m``, and the
    ``block_start_m`` of the ahead's block it would have reached."""
    blocks = Blocks(params)

    def first_violation(h):
        plans = plan_line(params, headway_s=h, supervision=False)
        for i in range(1, len(plans)):
            for leg in range(len(plans[i].holds_s)):
                t = _violation(blocks, plans[i - 1], plans[i], leg)
                if t is not None:
                    return t, leg, plans[i - 1], plans[i]
        return None

    if first_violation(upper_s) is not None:
        raise ScenarioError(f"{params.source}: line: a follower is held even at a {upper_s:g} s headway")
    lo, hi = 0.0, upper_s
    while hi - lo > HOLD_RESOLUTION_S:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if first_violation(mid) is None else (mid, hi)
    out = {"headway_s": hi}
    found = first_violation(lo)
    if found is not None:
        t, leg, ahead, behind = found
        xb, vb = (float(a[0]) for a in _positions(behind, np.array([t])))
        xa = float(_positions(ahead, np.array([t]))[0][0])
        out.update(binding_time_s=t, binding_leg=leg, behind_station_m=xb, behind_speed_m_s=vb, ahead_station_m=xa,
                   stopping_m=float(blocks.stopping_m(vb)), block_start_m=float(blocks.held_m(xa)[0]))
    return out


def train_params(params: Params, plan: TrainPlan, i: int) -> Params:
    """Train ``i``'s own scenario: the first's is ``params`` itself (the single vehicle's run, bit for bit);
    a follower's has its route (``line.follower_stops`` or the scenario's stops) with its holds added to its dwells,
    ``sim.seed + i * train.cars`` (each car of each train its own noise), and the scenario's time after the trip's end (``sim.duration_s`` less the planned arrival)
    after its own arrival."""
    if i == 0:
        return params
    tail = params.sim.duration_s - Trip.from_params(params).end_time_s
    stops = [{"station_m": s.station_m, "dwell_s": s.dwell_s} for s in plan.params.route.stops]
    return params.replace({"route.stops": stops, "sim.seed": params.sim.seed + i * params.train.cars,
                           "sim.duration_s": plan.trip.end_time_s + tail}, source=params.source)


def _station_m(sim) -> float:
    """The (first car's) centre station of a train's simulation (a car's or a consist's)."""
    lead = sim.cars[0] if isinstance(sim, TrainSimulation) else sim
    return float(lead.plant.kernel.tot[TOT.centre_station_m])


def _stators(sim) -> list:
    """The section maps of a train's cars (one for a single car): the interlock holds the same block against each."""
    return [s._drives.stator for s in (sim.cars if isinstance(sim, TrainSimulation) else [sim])]


class LineSimulation:
    """The trains of a line (``line.trains > 1``) in lockstep on the line's clock (module docstring).

    ``plans``: :func:`plan_line`; ``sims``: each train's :class:`~maglev_mj.sim.Simulation` (a consist's, ``train.cars >
    1``: :class:`~maglev_mj.train.simulation.TrainSimulation`, each car its own inverter set); ``start_periods``:
    each one's first period on the line's clock (its offset, whole PWM periods). :meth:`run`."""

    def __init__(self, params: Params, *, engine: str = "compiled"):
        from ..sim import Simulation

        check_line(params)
        self.params = params
        self.blocks = Blocks(params)
        self.plans = plan_line(params)
        self.period_s = params.pwm_period_s
        self.start_periods = [int(round(p.offset_s / self.period_s)) for p in self.plans]
        # the substations' overload protection sees every train's load: the line's (each train's relays only measure)
        self.protected = bool(params.wayside.substation_overload_trip)
        quiet = {"wayside.substation_overload_trip": False, "wayside.substation_instantaneous_pu": 0.0}
        self.train_params = [train_params(params, p, i).replace(quiet, source=params.source) if self.protected
                             else train_params(params, p, i) for i, p in enumerate(self.plans)]
        #: when each substation's protection tripped (s, the line's clock; inf: not)
        self.trip_s = np.full(params.n_substations, math.inf)
        #: why each tripped (guideway.substations' CAUSE_OVERLOAD, CAUSE_INSTANTANEOUS; 0: not)
        self.cause = np.zeros(params.n_substations)
        train = TrainSimulation if params.train.cars > 1 else Simulation
        self.sims = [train(tp, engine=engine) for tp in self.train_params]
        self.engine = self.sims[0].engine
        n = len(self.sims)
        self.denied_s = [0.0] * n
        self.first_denied_s: list[float | None] = [None] * n
        self.k = 0  # periods of the line's clock done
        self.wall_time_s = 0.0

    def offset_s(self, i: int) -> float:
        """Train ``i``'s time 0 on the line's clock (s)."""
        return self.start_periods[i] * self.period_s

    def _held(self, i: int, k: int, xs) -> tuple[float, float]:
        """The stations held against train ``i`` in the chunk from line period ``k``: the block of the train ahead."""
        if i == 0 or xs[i - 1] is None or k * self.period_s >= self.plans[i - 1].leaves_s:
            return NOT_HELD
        lo, hi = self.blocks.held_m(xs[i - 1])
        return float(lo), float(hi)

    def _protect(self, k: int) -> None:
        """The substations' protection at line period ``k`` (a chunk's end): each substation's load, summed over the
        trains' relays (:func:`~maglev_mj.guideway.substations.window_energy_j` on each train's clock), against its
        overload limit, and the trains' filtered loads summed (the filter is linear: the sum's filter; a train
        whose relay booked nothing in the last period counts 0) against its instantaneous limit (each train's |P|,
        so one train's braking does not net against another's draw: conservative, as the window's sum is); one
        past either
        trips, its breaker opening ``wayside.substation_breaker_s`` later for every train (locked out)."""
        t = k * self.period_s
        w = self.params.wayside
        total = np.zeros(len(self.trip_s))
        instant = np.zeros(len(self.trip_s))
        for i, sim in enumerate(self.sims):
            relay, t_i = _stators(sim)[0].relay, t - self.offset_s(i)  # a train's cars share theirs
            total += window_energy_j(relay, t_i)
            if relay.state[RELAY.booked_to_s] >= t_i - 1.5 * self.period_s:
                instant += relay.instant_w
        over = total > w.substation_overload_pu * w.substation_rating_w * w.substation_overload_s
        fast = instant > w.substation_instantaneous_pu * w.substation_rating_w if w.substation_instantaneous_pu > 0 \
            else np.zeros(len(self.trip_s), bool)
        for j in np.flatnonzero((over | fast) & np.isinf(self.trip_s)):
            self.trip_s[j] = t
            self.cause[j] = CAUSE_INSTANTANEOUS if fast[j] else CAUSE_OVERLOAD
            for i, sim in enumerate(self.sims):
                for stator in _stators(sim):
                    stator.out_from_s[j] = t - self.offset_s(i) + w.substation_breaker_s
                    stator.out_to_s[j] = math.inf

    def run(self, *, progress=None, chunk_s: float = 0.1) -> tuple[bool, str | None]:
        """Every train to its end (``completed``, ``reason``: the first train's failure, naming it)."""
        chunk = max(1, int(round(chunk_s / self.period_s)))
        end = max(s + sim.n_periods for s, sim in zip(self.start_periods, self.sims))
        wall0 = time.perf_counter()
        reason = None
        try:
            while reason is None and self.k < end:
                k, k1 = self.k, min(self.k + chunk, end)
                xs = [_station_m(sim) if k >= s else None for s, sim in zip(self.start_periods, self.sims)]
                for i, (s0, sim) in enumerate(zip(self.start_periods, self.sims)):
                    if k1 <= s0 or sim.k >= sim.n_periods:
                        continue
                    lo, hi = self._held(i, k, xs)
                    for stator in _stators(sim):
                        stator.held_m[:] = (lo, hi)
                    if xs[i] is not None and lo < math.inf:
                        front = xs[i] + self.blocks.span_hi_m + self.blocks.section_length_m
                        if front >= lo:  # its switched stretch reaches a section the train ahead holds
                            self.denied_s[i] += (k1 - k) * self.period_s
                            if self.first_denied_s[i] is None:
                                self.first_denied_s[i] = k * self.period_s
                    _, why = sim.advance(k1 - max(k, s0))
                    if why is not None:
                        reason = f"train {i}: {why}"
                        break
                self.k = k1
                if self.protected and reason is None:
                    self._protect(k1)
                if progress is not None:
                    progress(self.k * self.period_s, end * self.period_s)
        except KeyboardInterrupt:
            reason = f"interrupted at line time {self.k * self.period_s:.3f} s"
        self.wall_time_s += time.perf_counter() - wall0
        return reason is None, reason


def run_line(params: Params, *, engine: str = "compiled", progress=None):
    """Simulate and summarise a line (``line.trains > 1``): a :class:`~maglev_mj.results.Result` whose channels are
    the first train's under their names and train i's as ``train<i>/<name>`` (each on its own clock, NaN-padded
    to the longest) and whose summary is :func:`maglev_mj.train.line_report.line_summary`."""
    from ..guards import check_run_resources
    from ..results import Result
    from .line_report import line_summary

    check_line(params)
    check_run_resources(params)
    line = LineSimulation(params, engine=engine)
    completed, reason = line.run(progress=progress)
    per_train = [sim.channels() for sim in line.sims]
    summary = line_summary(line, per_train, completed=completed, reason=reason, shortest=shortest_headway_s(params))
    return Result(params=params, channels=_line_channels(per_train), summary=summary)


def _line_channels(per_train: list[dict]) -> dict:
    from ..channels import train_channel

    n = max(len(ch["time_s"]) for ch in per_train)
    out = {}
    for i, ch in enumerate(per_train):
        for name, x in ch.items():
            col = np.full(n, np.nan)
            col[:len(x)] = x
            out[train_channel(i, name)] = col
    return out
