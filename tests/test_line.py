"""Two trains on one line over the long stator's sections (issue 24 item 4): the block rule, the supervision's
holds, the shortest headway, the interlock in the drive kernel, and a short two-train run.

The closed-loop cases run the test vehicle on a 40 m line at 4 m/s (17 s of trip each); the urban
line's numbers are in docs/guide/trains.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from maglev_mj import metrics as mx
from maglev_mj.errors import ScenarioError
from maglev_mj.guideway.stator import NOT_HELD, section_dead, stator_map
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation, run_scenario
from maglev_mj.train.line import Blocks, LineSimulation, plan_line, shortest_headway_s, train_params
from synthetic import recorded_since_goldens

BASELINE = "scenarios/baseline.toml"
URBAN = "scenarios/urban_line_two_trains.toml"
BREAKER_S = 0.05  # wayside.substation_breaker_s's default

# a short line for the closed loop: 40 m, rest to rest at up to 4 m/s with one stop at 20 m (1 s dwell)
SHORT = {"lsm.stator": "sections", "line.trains": 2, "line.inverter_sets": 2, "line.margin_m": 1.0,
         "line.terminal_clear_s": 1.0, "track.elements": [{"type": "straight", "length_m": 40.0}], "profile.v_max_m_s": 4.0,
         "profile.start_station_m": 3.0, "profile.stop_margin_m": 3.0,
         "route.stops": [{"station_m": 20.0, "dwell_s": 1.0}], "sim.duration_s": 18.0}


def _short(**extra):
    p = load_scenario(BASELINE)
    return p.replace({**SHORT, **extra})


# --------------------------------------------------------------------------- the rule and the plan


def test_block_rule_per_substation_and_per_section():
    p = load_scenario(URBAN)
    b = Blocks(p)
    assert b.per_stretch and b.spacing_m == pytest.approx(1125.0)
    # a train at 1000 m (switched stretch 994.7-1005.3 m) holds the whole first substation's stretch
    assert b.held_m(1000.0) == pytest.approx((0.0, 1125.0))
    # one straddling the border holds both stretches
    assert b.held_m(1124.0) == pytest.approx((0.0, 2250.0))
    s = Blocks(p.replace({"line.inverter_sets": 2}))
    lo, hi = s.held_m(1000.0)  # its sections, padded by one section each way
    assert lo == pytest.approx(1000.0 + s.span_lo_m - s.section_length_m)
    assert hi == pytest.approx(1000.0 + s.span_hi_m + s.section_length_m)
    # the jerk-limited stopping distance: from 44.4 m/s at 1.6 m/s^2 and 2.5 m/s^3, v^2/2a + v a/2j
    assert s.stopping_m(44.4) == pytest.approx(44.4 ** 2 / 3.2 + 44.4 * 1.6 / 5.0)
    assert s.stopping_m(0.0) == 0.0


def test_supervision_holds_a_follower_exactly_as_long_as_the_rule_needs():
    """On the urban line with one inverter set per substation the leader holds the last stretch (3375-4500 m) from
    its approach to C until it leaves D; at 120 s the follower must wait at B. Its hold is the least that keeps the
    rule over its next leg: 0.1 s less and the rule is broken on the plan."""
    from maglev_mj.train.line import _plan, _violation

    p = load_scenario(URBAN)
    lead, follow = plan_line(p)
    assert lead.holds_s == (0.0, 0.0, 0.0) and follow.offset_s == 120.0
    hold = follow.holds_s[1]
    assert follow.holds_s[0] == 0.0 and 1.0 < hold < 60.0 and follow.holds_s[2] == 0.0
    b = Blocks(p)
    assert _violation(b, lead, follow, 1) is None
    shorter = _plan(p, 1, 120.0, [0.0, hold - 0.1, 0.0])
    assert _violation(b, lead, shorter, 1) is not None
    # without the supervision nothing is held
    assert plan_line(p, supervision=False)[1].holds_s == (0.0, 0.0, 0.0)


def test_shortest_headway_is_where_holds_begin():
    p = load_scenario(URBAN)
    for sets in (1, 2):
        q = p.replace({"line.inverter_sets": sets})
        h = shortest_headway_s(q)
        # at the shortest headway nothing is held; a second shorter, the follower is
        assert not any(plan_line(q, headway_s=h["headway_s"])[1].holds_s)
        assert any(plan_line(q, headway_s=h["headway_s"] - 1.0)[1].holds_s)
        # what binds: the follower at speed, a stopping distance (plus block and margin) short of the leader's block
        assert h["behind_speed_m_s"] > 40.0 and h["stopping_m"] > 600.0
        b = Blocks(q)
        reach = h["behind_station_m"] + b.span_hi_m + h["stopping_m"] + q.line.margin_m
        # its reach has just entered the ahead's block (padded by a section); 3 m: a plan step (0.05 s) at 44 m/s
        assert -3.0 < h["block_start_m"] - reach < b.section_length_m + 1e-9


def test_a_follower_on_its_own_route_is_planned_on_it():
    """An express follower (no stops: ``[[line.follower_stops]]`` given, here a single stop at C) on the urban line
    with two inverter sets: its trip is planned on its own route, and 60 s behind a train that stops at B and C
    it catches up, so the supervision holds it at A: as long as it must and no longer."""
    from maglev_mj.train.line import _plan, _violation

    p = load_scenario(URBAN).replace({"line.inverter_sets": 2, "line.headway_s": 60.0,
                                      "line.follower_stops": [{"station_m": 3500.0, "dwell_s": 20.0}]})
    lead, follow = plan_line(p)
    assert [x.station_m for x in follow.params.route.stops] == [3500.0]
    assert len(follow.holds_s) == 2 and follow.holds_s[0] > 0.0
    assert follow.trip.end_time_s < lead.trip.end_time_s  # no stop at B: a shorter trip
    assert _violation(Blocks(p), lead, _plan(p, 1, 60.0, [follow.holds_s[0] - 0.1, 0.0]), 0) is not None


def test_bad_line_is_one_line_error():
    p = load_scenario(BASELINE)
    with pytest.raises(ScenarioError, match="lsm.stator"):
        LineSimulation(p.replace({"line.trains": 2, "route.curve_limits": True}))
    with pytest.raises(ScenarioError, match="line.inverter_sets"):
        LineSimulation(_short(**{"line.trains": 3}))
    with pytest.raises(ScenarioError, match="run_line"):
        run_scenario(_short())


# --------------------------------------------------------------------------- the interlock in the kernel


def test_held_sections_are_dead_and_nothing_else():
    p = _short()
    sm = stator_map(p)
    assert tuple(sm.held_m) == NOT_HELD
    ls = float(sm.section_length_m)
    sm.held_m[:] = (2 * ls, 4 * ls)  # the sections whose centres lie in [2 Ls, 4 Ls): 2 and 3, both sides
    dead = [section_dead(sm, side, n, 0.0, 0.0) for side in (0, 1) for n in range(6)]
    assert dead == [False, False, True, True, False, False] * 2


def test_one_vehicle_over_sections_is_the_vehicle_before_lines():
    """One vehicle over sections (nothing held) is the simulator before the line's interlock: the baseline over
    sections, 1.2 s (rest, then starting off), every channel every 40th period, as recorded by the code before
    this change (its reference engine, which the compiled engine matches bit for bit: tests/test_engines.py;
    tests/data/sections_before_line.npz). 1e-12 of each channel's scale allows only another CPU's rounding."""
    from pathlib import Path

    ref = np.load(Path(__file__).parent / "data" / "sections_before_line.npz")
    p = load_scenario(BASELINE).replace({"lsm.stator": "sections", "sim.duration_s": 1.2, "sim.record_every": 10})
    sim = Simulation(p)
    ch, completed, reason = sim.run()
    assert completed, reason
    names = {k.replace("|", "/") for k in ref.files}
    assert set(ch) - names == recorded_since_goldens(sim.drive_names) and names <= set(ch)  # recorded since, no other
    for key in ref.files:
        name = key.replace("|", "/")
        scale = float(np.nanmax(np.abs(ref[key]))) or 1.0
        np.testing.assert_allclose(ch[name][::4], ref[key], rtol=0, atol=1e-12 * scale, err_msg=name)


# --------------------------------------------------------------------------- two trains on a short line


@pytest.fixture(scope="module")
def short_line():
    p = _short(**{"line.headway_s": 4.0})
    line = LineSimulation(p)
    done, reason = line.run()
    return p, line, done, reason


def test_two_trains_complete_and_keep_apart(short_line):
    from maglev_mj.train.line_report import line_summary

    p, line, done, reason = short_line
    assert done, reason
    per_train = [s.channels() for s in line.sims]
    s = line_summary(line, per_train, completed=done, reason=reason, shortest=shortest_headway_s(p))
    assert s["trip_completed"], s["trip_reason"]
    ln = s["line"]
    f = ln["per_train"][1]
    assert f["trip_completed"] and f["interlock_denied_s"] == 0.0
    # the follower at 4 s is held (at the first station: its whole first leg must keep clear of the leader, which
    # dwells 1 s at the stop ahead)
    assert sum(f["holds_s"]) > 0.0 and f["unchanged"] is False
    # the rule kept: never closer than the two blocks (a section each way) and the margin, nose to tail
    b = line.blocks
    rule_m = 2 * b.section_length_m + p.line.margin_m + (b.span_hi_m - b.span_lo_m) - p.vehicle.length_m
    # 0.25 m: the supervision's plan step (0.05 s, 0.2 m at 4 m/s) and the trains' tracking of their plans (mm)
    assert f["closest_gap_m"] >= rule_m - 0.25
    assert 0.0 < f["closest_time_gap_s"] < 10.0
    # both on the wayside at once: the line's peak is at least either train's and at most their sum
    peaks = ln["train_power_peaks_w"]
    assert max(peaks) <= ln["line_power_peak_w"] <= sum(peaks) * (1 + 1e-12)
    # the test track's one substation carries both trains: its load per train is half the line's |P| integral
    # (metrics.integral's weights on the line's clock), unrated by default; rated so that the continuous rating
    # carries a train just more or just less often than the 4 s headway, the verdict follows
    from maglev_mj.guideway.report import substation_loads

    power = mx.line_power([{"time_s": ch["time_s"] + line.offset_s(i), "station_m": ch["station_m"],
                            "substation_power_w": ch["substation_power_w"]} for i, ch in enumerate(per_train)],
                          substation_spacing_m=line.blocks.spacing_m)
    load = ln["substations"]
    total_j = mx.integral(power["time_s"], np.abs(power["substation_power_w"]))
    assert len(load["peak_w"]) == 1 and load["within_rating"] is None
    assert load["energy_per_train_kwh"][0] * 3.6e6 == pytest.approx(total_j / 2, rel=1e-9)
    assert load["peak_w"][0] == pytest.approx(np.max(np.abs(power["substation_power_w"])), rel=1e-12)
    for factor, ok in ((1.01, True), (0.99, False)):
        rating = total_j / 2 / p.line.headway_s * factor  # the mean load a 4 s service puts on it, x factor
        rated = p.replace({"wayside.substation_rating_w": rating, "wayside.substation_overload_pu": 100.0})
        got = substation_loads(rated, power, trains=2, headway_s=p.line.headway_s)
        assert got["continuous_within_rating"] is ok and got["short_time_within_rating"] is True


def test_follower_runs_its_own_single_trip_bit_for_bit(short_line):
    """The interlock held sections against the follower all along (the leader's block) but never one it needed:
    its run is its own scenario's single-vehicle run to the last bit. (The leader is never held against: its run
    is the scenario's by construction; test_one_vehicle_over_sections_is_the_vehicle_before_lines.)"""
    p, line, _, _ = short_line
    assert line.plans[1].holds_s[0] > 0.0  # its own scenario starts later on the line's clock, the same on its own
    _alone_is_in_line(Simulation, p, line)


def _alone_is_in_line(simulation, p, line):
    """Train 1 of ``line`` run alone (``simulation`` of its own scenario) has the channels it had on the line, bit
    for bit."""
    alone = simulation(train_params(p, line.plans[1], 1))
    alone.run()
    a, b = alone.channels(), line.sims[1].channels()
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_without_supervision_the_interlock_bites():
    """No supervision and a 1 s headway: the follower runs into the leader's block, where its drives are not
    energised (counted), and its trip is no longer its single trip. The Python engine (compiled plant, the
    controller from Python) runs the same interlock: every channel of both trains bit for bit."""
    p = _short(**{"line.headway_s": 1.0, "line.supervision": "none", "sim.duration_s": 2.0})
    line = LineSimulation(p)
    line.run()
    assert line.denied_s[1] > 0.0 and line.first_denied_s[1] is not None
    single = Simulation(train_params(p, line.plans[1], 1))
    single.run()
    ours = line.sims[1].channels()["thrust_n"]
    theirs = single.channels()["thrust_n"]
    n = min(len(ours), len(theirs))
    assert not np.array_equal(ours[:n], theirs[:n])
    other = LineSimulation(p, engine="python")
    other.run()
    assert other.engine == "python" and other.denied_s == line.denied_s
    for a, b in zip(line.sims, other.sims):
        ca, cb = a.channels(), b.channels()
        for name in ca:
            np.testing.assert_array_equal(ca[name], cb[name], err_msg=name)


def test_closest_approach_metric():
    t = np.arange(0.0, 10.0, 0.5)
    ahead = {"time_s": t, "station_m": 10.0 + 2.0 * t}
    behind = {"time_s": t, "station_m": 2.0 * np.maximum(t - 2.0, 0.0)}  # the same motion 2 s later, 10 m behind
    out = mx.closest_approach(ahead, behind, length_m=4.0)
    # before it moves the follower is 10 + 2 t - 0 - 4 away: least at t = 0 (6 m). In time: the follower's nose
    # reaches x at (x - 2) / 2 + 2 s, the leader's tail passed it at (x + 2 - 10) / 2 s: 5 s apart everywhere
    # (2 s + the 6 m clear gap at 2 m/s), to the 0.5 s sampling
    assert out["closest_gap_m"] == pytest.approx(6.0)
    assert out["closest_time_gap_s"] == pytest.approx(5.0, abs=0.5)
    assert math.isfinite(out["closest_time_gap_station_m"])


# --------------------------------------------------------------------------- consists over sections, and on a line

# two test-vehicle cars on a 3.7 m coupler bar (pitch 7.1 m): their 4.288 m switched stretches are 2.812 m apart,
# more than the 2.33 m sections, so a section is never under two cars (at the 4.6 m pitch of the 1.2 m bar they
# would be, at 86 % of positions). The longer bar rather than 0.3 m sections: 3 inverters a side, not 16 (test time)
CONSIST = {"train.cars": 2, "coupler.length_m": 3.7, "profile.start_station_m": 10.0}


def test_consist_over_sections_needs_each_car_its_own_sections():
    from maglev_mj.train.consist import check_consist, section_clearance_m

    p = load_scenario(BASELINE).replace({"lsm.stator": "sections", "train.cars": 3, "profile.start_station_m": 12.0})
    gap, ls = section_clearance_m(p)
    assert gap == pytest.approx(4.6 - 4.288) and ls > gap
    with pytest.raises(ScenarioError, match="lsm.section_length_m"):
        check_consist(p)
    check_consist(p.replace({"lsm.section_length_m": 0.3}))
    check_consist(p.replace({"coupler.length_m": 3.7, "profile.start_station_m": 20.0}))
    # a train's block reaches from its first car's front to its last car's tail
    b = Blocks(_short(**CONSIST, **{"line.inverter_sets": 2}))
    lo, hi = b.held_m(20.0)
    assert b.tail_m == pytest.approx(7.1)
    assert lo == pytest.approx(20.0 - 7.1 + b.span_lo_m - b.section_length_m)
    assert hi == pytest.approx(20.0 + b.span_hi_m + b.section_length_m)


@pytest.fixture(scope="module")
def consist_line():
    # 34 m, rest to rest with one stop at 13 m (0.2 s): 12.6 s of trip each; the follower held 8.94 s at the origin
    # departs while the leader is still on its way to the end (31 m)
    p = _short(**CONSIST, **{"line.headway_s": 1.0, "track.elements": [{"type": "straight", "length_m": 34.0}],
                             "route.stops": [{"station_m": 13.0, "dwell_s": 0.2}], "line.terminal_clear_s": 0.3,
                             "sim.duration_s": 12.9})
    line = LineSimulation(p)
    done, reason = line.run()
    return p, line, done, reason


def test_two_consists_over_sections_complete_and_keep_apart(consist_line):
    """Two 2-car trains, each car its own inverter set: both trips complete, the follower held at the origin until
    its first car can stop short of the leader's block (which spans the leader's two cars), never denied, never
    closer than that rule allows from its nose to the leader's last car's tail."""
    from maglev_mj.train.line_report import line_summary
    from maglev_mj.train.simulation import TrainSimulation

    p, line, done, reason = consist_line
    assert done, reason
    assert all(isinstance(s, TrainSimulation) and len(s.cars) == 2 for s in line.sims)
    per_train = [s.channels() for s in line.sims]
    s = line_summary(line, per_train, completed=done, reason=reason, shortest=shortest_headway_s(p))
    assert s["trip_completed"], s["trip_reason"]
    ln = s["line"]
    f = ln["per_train"][1]
    assert f["interlock_denied_s"] == 0.0 and f["holds_s"][0] > 0.0
    b = line.blocks
    # nose to the tail ahead: the two blocks' paddings, the margin, and the first car's stretch beyond its nose and
    # the last car's behind its tail; 0.25 m: the plan step (0.2 m at 4 m/s) and the cars' tracking (mm)
    rule_m = 2 * b.section_length_m + p.line.margin_m + (b.span_hi_m - b.span_lo_m) - p.vehicle.length_m
    assert f["closest_gap_m"] >= rule_m - 0.25
    # each train's power is its two cars' (each its own inverters): the sum of the cars' series
    for row, tr in zip(ln["per_train"], per_train):
        assert len(row["cars"]) == 2 and row["coupler_within_rating"] is True
        both = tr["substation_power_w"] + tr["car1/substation_power_w"]
        assert row["substation_power_peak_w"] == pytest.approx(np.nanmax(both), rel=1e-12)
        assert row["energy_supply_kwh"] == pytest.approx(sum(c["energy_supply_kwh"] for c in row["cars"]), rel=1e-12)
    peaks = ln["train_power_peaks_w"]
    assert max(peaks) <= ln["line_power_peak_w"] <= sum(peaks) * (1 + 1e-12)


def test_consist_cars_never_share_a_section(consist_line):
    """On every recorded row of both trains (the cars' actual centres: the couplers' slack and stroke included), the
    sections the first car's switched stretch touches and those the second's touches are disjoint, as
    section_clearance_m's rule (2.812 m between the stretches at rest, 2.33 m sections) promises."""
    _, line, _, _ = consist_line
    sm = line.sims[0].cars[0]._drives.stator
    ls = sm.section_length_m
    for sim in line.sims:
        ch = sim.channels()
        x0, x1 = (np.asarray(ch[k], float) for k in ("station_m", "car1/station_m"))
        ok = np.isfinite(x0) & np.isfinite(x1)
        assert ok.sum() > 100
        for side in (0, 1):
            off = sm.offset_m[side]
            rear_of_first = np.floor((x0[ok] + sm.span_lo_m - off) / ls)
            front_of_second = np.floor((x1[ok] + sm.span_hi_m - off) / ls)
            assert np.all(front_of_second < rear_of_first)


def test_follower_consist_runs_its_own_train_bit_for_bit(consist_line):
    """The follower's two cars had the leader's block held against them all along but never needed a section of it:
    its run is its own scenario's consist run (each car's own sections, nothing held) to the last bit."""
    from maglev_mj.train.simulation import TrainSimulation

    p, line, _, _ = consist_line
    _alone_is_in_line(TrainSimulation, p, line)


def _line_power(line, per_train):
    """:func:`~maglev_mj.metrics.line_power` of a line's trains' records (``per_train``), on the line's clock."""
    return mx.line_power([{"time_s": ch["time_s"] + line.offset_s(i), "station_m": ch["station_m"],
                           "substation_power_w": ch["substation_power_w"]} for i, ch in enumerate(per_train)],
                         substation_spacing_m=line.blocks.spacing_m)


def test_a_lines_substation_protection_trips_on_both_trains_load(short_line):
    """The short line's one substation, rated so that one train alone stays within its short-time limit (2 pu of
    100 kW for 4 s: the leader's most is 137 kW) but the two together do not (272 kW): the line's protection, summing
    the trains' relays, trips it where the line's record's trailing mean crosses the limit (to the lockstep's 0.1 s
    and the record's sampling), for both trains: neither has thrust after it, and the line's trip is not done."""
    p, line, _, _ = short_line
    per_train = [s.channels() for s in line.sims]
    power = _line_power(line, per_train)
    limit = 2 * 1e5
    mean = mx.trailing_mean(power["time_s"], np.abs(power["per_substation_w"][0]), 4.0)
    alone = mx.trailing_mean(per_train[0]["time_s"], np.abs(per_train[0]["substation_power_w"]), 4.0)
    assert np.nanmax(alone) < limit < np.nanmax(mean)
    crossing = float(power["time_s"][np.argmax(np.nan_to_num(mean) > limit)])
    rated = p.replace({"wayside.substation_rating_w": 1e5, "wayside.substation_overload_pu": 2.0,
                       "wayside.substation_overload_s": 4.0, "wayside.substation_overload_trip": True})
    protected = LineSimulation(rated)
    done, reason = protected.run()
    assert done, reason
    t_trip = float(protected.trip_s[0])
    assert crossing - 2.5e-3 <= t_trip <= crossing + 0.1 + 2.5e-3
    for i, sim in enumerate(protected.sims):
        ch = sim.channels()
        t = ch["time_s"] + protected.offset_s(i)
        # the same till the breaker opens (wayside.substation_breaker_s after the trip), no thrust from then
        before, after = t < t_trip - 0.1 + BREAKER_S, t > t_trip + BREAKER_S + 2e-4
        np.testing.assert_array_equal(ch["thrust_n"][before], per_train[i]["thrust_n"][before])
        assert np.all(ch["thrust_n"][after] == 0.0) and np.all(ch["substations_out"][after] == 1)
    from maglev_mj.train.line_report import line_summary

    s = line_summary(protected, [sim.channels() for sim in protected.sims], completed=done, reason=reason,
                     shortest=shortest_headway_s(rated))
    assert s["line"]["protection"]["tripped"] == [{"substation": 0, "time_s": t_trip, "element": "overload",
                                                   "open_s": t_trip + BREAKER_S}]


def test_a_lines_instantaneous_element_trips_on_both_trains_filtered_load(short_line):
    """Each train alone draws at most 2.2 pu of a 100 kW substation through the release's 20 ms filter; the two
    together reach 4.3 pu as the follower starts under the leader's braking. At 3.5 pu (the 3 pu overload for the
    default minute far off: the line is 36 s long) the line's protection trips the substation on their sum, at the first lockstep step (0.1 s) where the record's
    filtered sum is past it (to 5 % of the limit: the record holds one period of five), and both trains lose their
    thrust once the breaker has opened."""
    p, line, _, _ = short_line
    per_train = [s.channels() for s in line.sims]
    power = _line_power(line, per_train)
    limit = 3.5 * 1e5
    for ch in per_train:
        assert np.max(mx.release_filtered(ch["time_s"], np.abs(ch["substation_power_w"]), 0.02)) < 0.8 * limit
    t_line = power["time_s"]
    both = mx.release_filtered(t_line, np.abs(power["per_substation_w"][0]), 0.02)
    steps = np.isclose(np.round(t_line / 0.1) * 0.1, t_line, atol=1e-6)  # the lockstep's steps on the line's clock
    earliest = float(t_line[steps & (both > 0.95 * limit)][0])
    latest = float(t_line[steps & (both > 1.05 * limit)][0])
    rated = p.replace({"wayside.substation_rating_w": 1e5, "wayside.substation_overload_trip": True,
                       "wayside.substation_instantaneous_pu": 3.5})
    protected = LineSimulation(rated)
    protected.run()
    t_trip = float(protected.trip_s[0])
    assert earliest - 1e-6 <= t_trip <= latest + 1e-6, (earliest, t_trip, latest)
    for i, sim in enumerate(protected.sims):
        ch = sim.channels()
        t = ch["time_s"] + protected.offset_s(i)
        assert np.all(ch["thrust_n"][t > t_trip + BREAKER_S + 2e-4] == 0.0)
    from maglev_mj.train.line_report import line_summary

    s = line_summary(protected, [sim.channels() for sim in protected.sims], completed=False, reason=None,
                     shortest=shortest_headway_s(rated))
    assert [t["element"] for t in s["line"]["protection"]["tripped"]] == ["instantaneous"]
    assert s["trip_completed"] is False and s["line"]["substations"]["short_time_within_rating"] is False
