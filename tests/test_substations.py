"""The long stator's substations (guideway/substations.py): which one feeds a section when some are out, and their
overload protection, the rating's short-time limit enforced as a trip.

The kernel cases drive the relay with made-up loads (no simulation); the closed-loop cases run the baseline vehicle
over sections for a few seconds of its start (about 1 s of suite time each, compiled).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from maglev_mj import metrics as mx
from maglev_mj.errors import ScenarioError
from maglev_mj.guideway.stator import feeder_ohm, feeding_substation, section_dead, stator_map
from maglev_mj.guideway.substations import CAUSE_INSTANTANEOUS, CAUSE_OVERLOAD, RELAY, feeding_index, relay_period
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation, run_scenario
from maglev_mj.train.simulation import run_train

BASELINE = "scenarios/baseline.toml"
PERIOD_S = 2e-4
BREAKER_S = 0.05  # wayside.substation_breaker_s's default


def _params(**overrides):
    return load_scenario(BASELINE).replace({"lsm.stator": "sections", **overrides})


# --------------------------------------------------------------------------- who feeds a section


def test_an_out_substations_stretch_is_fed_by_its_nearer_live_neighbour_or_is_dead():
    """Four 30 m stretches (substations at 15, 45, 75, 105 m). With substation 1 out, its stretch's first half is fed
    from 0 and its second from 2 (the lower on the tie at 45 m); with 0 out as well, all of it from 2, over the
    longer feeder, and stretch 0 (its one neighbour out) is dead; with 2 out too stretch 1 is dead; without the back-feed an out stretch is dead at once."""
    sm = stator_map(_params(**{"wayside.substation_spacing_m": 30.0, "faults.substation_trip_backfeed": True}))
    assert sm.out_from_s.shape == (4,) and np.all(np.isinf(sm.out_from_s))
    x = np.array([10.0, 35.0, 44.0, 45.0, 46.0, 59.0, 80.0])
    np.testing.assert_array_equal(feeding_substation(sm, x, 0.0), [0, 1, 1, 1, 1, 1, 2])
    sm.out_from_s[1], sm.out_to_s[1] = 1.0, 2.0
    np.testing.assert_array_equal(feeding_substation(sm, x, 0.5), [0, 1, 1, 1, 1, 1, 2])  # not yet out
    np.testing.assert_array_equal(feeding_substation(sm, x, 1.0), [0, 0, 0, 0, 2, 2, 2])
    np.testing.assert_array_equal(feeding_substation(sm, x, 2.0), [0, 1, 1, 1, 1, 1, 2])  # back at 2 s
    sm.out_from_s[0], sm.out_to_s[0] = 1.0, math.inf
    np.testing.assert_array_equal(feeding_substation(sm, x, 1.5), [-1, 2, 2, 2, 2, 2, 2])
    sm.out_from_s[2], sm.out_to_s[2] = 1.0, math.inf
    np.testing.assert_array_equal(feeding_substation(sm, x, 1.5), [-1, -1, -1, -1, -1, -1, 3])
    # the sections follow their centres, and a back-fed section's feeder runs from the substation that feeds it
    ls = sm.section_length_m
    n = int(50.0 // ls)  # a section in stretch 1, centred past 45 m
    c = (n + 0.5) * ls
    assert 45.0 < c < 60.0
    sm.out_to_s[2] = 1.2  # 2 back from 1.2 s: it feeds stretch 1 (0 still out)
    assert section_dead(sm, 0, n, 0.0, 1.1) and not section_dead(sm, 0, n, 0.0, 1.3)
    assert feeder_ohm(sm, 0, n, 1.3) == pytest.approx(sm.feeder_ohm_per_m * (75.0 - c), rel=1e-12)
    assert feeder_ohm(sm, 0, n, 0.5) == pytest.approx(sm.feeder_ohm_per_m * (c - 45.0), rel=1e-12)
    alone = stator_map(_params(**{"wayside.substation_spacing_m": 30.0}))
    alone.out_from_s[1], alone.out_to_s[1] = 1.0, math.inf
    np.testing.assert_array_equal(feeding_substation(alone, x, 1.0), [0, -1, -1, -1, -1, -1, 2])
    assert section_dead(alone, 0, n, 0.0, 1.0) and not section_dead(alone, 0, n, 0.0, 0.9)


# --------------------------------------------------------------------------- the relay, on made-up loads


def _relay_map(window_s=1.0, rating_w=1e5, trip=True, **more):
    return stator_map(_params(**{"wayside.substation_rating_w": rating_w, "wayside.substation_overload_s": window_s,
                                 "wayside.substation_overload_trip": trip, **more}))


def _drive(sm, load_w, until_s, *, station_m=5.0):
    """Book ``load_w(t)`` (W) period by period to the relay of ``sm`` until ``until_s``; the load it measured at the
    end of each period (n,)."""
    n = int(round(until_s / PERIOD_S))
    seen = np.empty(n)
    for k in range(n):
        t = k * PERIOD_S
        relay_period(sm, True, station_m, load_w(t), t, PERIOD_S)
        seen[k] = sm.relay.load_w[0]
    return seen


def test_the_relay_trips_once_the_windows_mean_passes_the_short_time_limit():
    """A constant 4 pu from rest (the substation idle before) passes the 3 pu limit of a 1 s window at 0.75 s, to a
    period; the trip is locked out. 2.9 pu for ever never trips; neither does 6 pu for 0.4 s (2.4 pu over any
    window); braking back into the supply loads it as drawing does."""
    sm = _relay_map()
    seen = _drive(sm, lambda t: 4e5, 2.0)
    assert sm.relay.trip_s[0] == pytest.approx(0.75, abs=1.5 * PERIOD_S)
    # out once the breaker has opened (wayside.substation_breaker_s after the trip), and for good
    assert sm.out_from_s[0] == sm.relay.trip_s[0] + BREAKER_S and sm.out_to_s[0] == math.inf
    assert sm.relay.cause[0] == CAUSE_OVERLOAD
    assert sm.relay.state[RELAY.trips] == 1
    k = int(round(0.5 / PERIOD_S))
    assert seen[k - 1] == pytest.approx(4e5 * 0.5, rel=1e-9)  # the mean over the window, the idle part counting 0
    for pu, until, load in ((2.9, 5.0, lambda t: 2.9e5), (6.0, 3.0, lambda t: 6e5 if t < 0.4 else 0.0),
                            (-4.0, 2.0, lambda t: -4e5)):
        sm = _relay_map()
        seen = _drive(sm, load, until)
        tripped = math.isfinite(sm.relay.trip_s[0])
        assert tripped == (pu == -4.0), pu
    sm = _relay_map()
    seen = _drive(sm, lambda t: 6e5 if t < 0.4 else 0.0, 3.0)
    assert seen.max() == pytest.approx(2.4e5, rel=1e-9) and seen[-1] == 0.0  # the burst has left the window


def test_the_window_forgets_what_it_has_left_behind():
    """3.5 pu for 0.5 s, 2 s idle, then 3.5 pu again: the second burst alone fills the window, which passes 3 pu
    3/3.5 s into it (at 3.357 s), not the 0.36 s in that a window holding the first burst too would give; a relay
    that only measures (``trip`` off) sees the same load and trips nothing."""
    def load(t):
        return 3.5e5 if t < 0.5 or t >= 2.5 else 0.0

    sm = _relay_map()
    _drive(sm, load, 4.0)
    assert sm.relay.trip_s[0] == pytest.approx(2.5 + 3.0 / 3.5, abs=1.5 * PERIOD_S)
    quiet = _relay_map(trip=False)
    seen = _drive(quiet, load, 4.0)
    assert np.all(np.isinf(quiet.out_from_s)) and quiet.relay.state[RELAY.trips] == 0
    assert seen.max() == pytest.approx(3.5e5, rel=1e-9)


def test_the_instantaneous_element_trips_on_the_filtered_load_and_the_breaker_opens_later():
    """At 4.5 pu with a 20 ms filter: a step to 6 pu at 1 s (idle before) passes it ``-0.02 ln(1 - 4.5/6)`` = 27.7 ms
    later, to a period, long before the window's mean could (0.5 pu at most there); a 6 pu burst of 20 ms (its
    filtered peak ``6 (1 - 1/e)`` = 3.79 pu) and 4 pu for ever never trip it (the second trips the overload, as
    without the element). Until the breaker opens, 50 ms on, the substation still feeds its stretch (its load
    flows and is booked); from then it is out."""
    inst = {"wayside.substation_instantaneous_pu": 4.5, "wayside.substation_instantaneous_s": 0.02}
    sm = _relay_map(**inst)
    _drive(sm, lambda t: 6e5 if t >= 1.0 else 0.0, 1.2)
    t_trip = sm.relay.trip_s[0]
    assert t_trip == pytest.approx(1.0 - 0.02 * math.log(0.25), abs=1.5 * PERIOD_S)
    assert sm.relay.cause[0] == CAUSE_INSTANTANEOUS and sm.relay.state[RELAY.trips] == 1
    assert sm.out_from_s[0] == pytest.approx(t_trip + BREAKER_S, abs=1e-12)
    assert feeding_index(sm, 5.0, t_trip + BREAKER_S - PERIOD_S) == 0 and feeding_index(sm, 5.0, t_trip + BREAKER_S) == -1
    sm = _relay_map(**inst)
    _drive(sm, lambda t: 6e5 if 1.0 <= t < 1.02 else 0.0, 1.5)
    assert math.isinf(sm.relay.trip_s[0])
    assert sm.relay.instant_w[0] < 1e5  # it has decayed again
    sm = _relay_map(**inst)
    _drive(sm, lambda t: 4e5, 1.0)
    assert sm.relay.trip_s[0] == pytest.approx(0.75, abs=1.5 * PERIOD_S) and sm.relay.cause[0] == CAUSE_OVERLOAD
    # without the element (the default) the step trips the overload only, once the window's mean passes 3 pu
    sm = _relay_map()
    _drive(sm, lambda t: 6e5 if t >= 1.0 else 0.0, 2.0)
    assert sm.relay.trip_s[0] == pytest.approx(1.5, abs=1.5 * PERIOD_S) and sm.relay.cause[0] == CAUSE_OVERLOAD


def test_the_relays_filter_is_the_summarys():
    """The relay's filtered load, period by period, on a random load of either sign, is the summary's
    (:func:`~maglev_mj.metrics.release_filtered` of the same samples, each the period ending at it), to rounding."""
    sm = _relay_map(trip=False)
    rng = np.random.default_rng(5)
    n = 4000
    load = rng.normal(0.0, 3e5, n)
    seen = np.empty(n)
    for k in range(n):
        relay_period(sm, True, 5.0, load[k], k * PERIOD_S, PERIOD_S)
        seen[k] = sm.relay.instant_w[0]
    np.testing.assert_allclose(seen, mx.release_filtered((np.arange(n) + 1) * PERIOD_S, np.abs(load), 0.02),
                               rtol=1e-9, atol=1e-6)


def test_a_breaker_that_opens_at_once_puts_the_substation_out_from_the_next_period():
    sm = _relay_map(**{"wayside.substation_breaker_s": 0.0})
    _drive(sm, lambda t: 4e5, 1.0)
    assert sm.out_from_s[0] == sm.relay.trip_s[0]


def test_a_trains_cars_net_their_power_before_the_relay_books_it():
    """Two cars on one substation, one drawing 5 pu and one braking 3 pu back: the relay sees 2 pu (the bus nets
    them, as the substation's rectifier does), so nothing trips; the cars' loads booked apart would (8 pu)."""
    sm = _relay_map()
    for k in range(int(round(2.0 / PERIOD_S))):
        t = k * PERIOD_S
        relay_period(sm, False, 5.0, 5e5, t, PERIOD_S)
        relay_period(sm, True, 9.0, -3e5, t, PERIOD_S)
    assert math.isinf(sm.relay.trip_s[0]) and sm.relay.load_w[0] == pytest.approx(2e5, rel=1e-9)


# --------------------------------------------------------------------------- in the loop


@pytest.fixture(scope="module")
def tripped_start():
    """The baseline's start over sections on one substation rated 50 kW (3 pu for 1 s): its draw passes the limit
    near 2.77 s; with the protection off, the same run as a verdict."""
    over = {"sim.duration_s": 4.0, "wayside.substation_rating_w": 5e4, "wayside.substation_overload_s": 1.0}
    on = run_scenario(BASELINE, {"lsm.stator": "sections", **over, "wayside.substation_overload_trip": True})
    off = run_scenario(BASELINE, {"lsm.stator": "sections", **over})
    return on, off


def test_an_overloaded_substation_trips_and_the_vehicle_loses_its_thrust(tripped_start):
    on, off = tripped_start
    a, b = on.channels, off.channels
    prot = on.summary["sections"]["protection"]
    assert prot["trips"] == 1 and prot["tripped"][0]["substation"] == 0
    t_trip = prot["first_trip_s"]
    assert 2.0 < t_trip < 3.5
    assert prot["tripped"][0]["element"] == "overload" and prot["tripped"][0]["open_s"] == t_trip + BREAKER_S
    t = a["time_s"]
    before = t < t_trip - PERIOD_S
    # nothing differs before the breaker opens: the trip alone changes nothing, the load flows on until then
    for name in ("thrust_n", "substation_power_w", "lev_gap_mean_m"):
        np.testing.assert_array_equal(a[name][t < t_trip + BREAKER_S - PERIOD_S], b[name][t < t_trip + BREAKER_S - PERIOD_S],
                                      err_msg=name)
    assert np.max(np.abs(a["thrust_n"][(t > t_trip + PERIOD_S) & (t < t_trip + BREAKER_S - PERIOD_S)])) > 0.0
    for name in ("thrust_n", "substation_power_w", "lev_gap_mean_m"):  # nothing differs before the trip
        np.testing.assert_array_equal(a[name][before], b[name][before], err_msg=name)
    # the relay's measure, recorded, is the record's trailing mean (the verdict's quantity) to the record's sampling
    # (a sample stands for the 1 ms before it; the load grows by 0.1 % of the limit in one)
    mean = mx.trailing_mean(b["time_s"], np.abs(b["substation_power_w"]), 1.0)
    ok = np.isfinite(mean) & before
    np.testing.assert_allclose(a["substation_load_w"][ok], mean[ok], rtol=0, atol=2e-3 * 1.5e5)
    # it trips where the load passes 3 pu: where its own measure does in the untripped run, to a period or so, and at
    # the record's crossing to 2.5 ms (the record's samples hold the period starting at them but stand for the
    # millisecond before, and hold one period of five: its mean runs a millisecond or two behind the relay's)
    limit = 3 * 5e4
    crossing = float(b["time_s"][np.argmax(np.nan_to_num(mean) > limit)]) if np.nanmax(mean) > limit else None
    untripped = b["substation_load_w"]
    assert np.max(untripped) > limit and t_trip == pytest.approx(b["time_s"][np.argmax(untripped > limit)], abs=1.2e-3)
    if crossing is not None:
        assert t_trip == pytest.approx(crossing, abs=2.5e-3)
    after = t > t_trip + BREAKER_S + PERIOD_S
    assert np.all(a["thrust_n"][after] == 0.0) and np.all(a["substation_power_w"][after] == 0.0)
    assert np.all(a["feeding_substation"][after] == -1) and np.all(a["substations_out"][after] == 1)
    assert a["substation_trips"][-1] == 1 and a["substation_trips"][before].max() == 0
    # the controller is not told, but its drives' current loops sit at their voltage limit from the opening on: after
    # controller.current_following_s (10 ms) the motion observer takes their measured current (none), and its speed
    # estimate follows the vehicle's coasting within 0.1 m/s (it had run on the commanded thrust, up to 1.03 m/s off,
    # reset at each mark); nothing before the opening differs
    late = t > t_trip + BREAKER_S + 0.02
    assert np.max(np.abs(a["speed_est_m_s"][late] - a["speed_m_s"][late])) < 0.1
    # the stretch dead: the EDS drag and the wheels stop the vehicle short of its trip, and the run says so
    assert a["speed_m_s"][-1] < 0.5 * b["speed_m_s"][-1]
    assert "protection" not in off.summary["sections"]
    assert on.summary["sections"]["substations"]["short_time_within_rating"] is False  # tripped: not within it
    assert off.summary["sections"]["substations"]["short_time_w"][0] > 0.99 * limit


def test_a_trains_cars_share_one_relay_and_one_outage():
    """A two-car train on one substation: the cars' draws together trip it (one trip, in both cars' records), and
    both cars lose their thrust from the same period."""
    over = {"lsm.stator": "sections", "train.cars": 2, "coupler.length_m": 3.7, "profile.start_station_m": 14.0,
            "sim.duration_s": 3.5, "wayside.substation_rating_w": 8e4,
            "wayside.substation_overload_s": 1.0, "wayside.substation_overload_trip": True}
    r = run_train(load_scenario(BASELINE, over))
    prot = r.summary["sections"]["protection"]
    assert prot["trips"] == 1, prot
    ch = r.channels
    t = ch["time_s"]
    after = t > prot["first_trip_s"] + BREAKER_S + PERIOD_S
    for prefix in ("", "car1/"):  # the lead's channels under their own names
        assert ch[f"{prefix}substation_trips"][-1] == 1
        assert np.all(ch[f"{prefix}thrust_n"][after] == 0.0)
        assert np.max(ch[f"{prefix}thrust_n"][~after]) > 0.0


def test_the_instantaneous_element_trips_the_start_before_the_overload_would(tripped_start):
    """The same start with the instantaneous element at 3.5 pu (20 ms filter): it trips first, where the untripped
    record's |P| through the same filter passes 3.5 pu (to 5 ms: the record holds one period of five, and the
    drive's power ripples from period to period), well before the overload's trip."""
    overload, off = tripped_start
    over = {"sim.duration_s": 3.0, "wayside.substation_rating_w": 5e4, "wayside.substation_overload_s": 1.0,
            "lsm.stator": "sections", "wayside.substation_overload_trip": True,
            "wayside.substation_instantaneous_pu": 3.5}
    on = run_scenario(BASELINE, over)
    prot = on.summary["sections"]["protection"]
    assert prot["trips"] == 1 and prot["tripped"][0]["element"] == "instantaneous", prot
    t = off.channels["time_s"]
    f = mx.release_filtered(t, np.abs(off.channels["substation_power_w"]), 0.02)  # the release's filter on the record
    crossing = float(t[np.argmax(f > 3.5 * 5e4)])
    assert prot["first_trip_s"] == pytest.approx(crossing, abs=5e-3)
    assert prot["first_trip_s"] < overload.summary["sections"]["protection"]["first_trip_s"] - 0.1
    # the recorded release (substation_release_w, the relay's own filtered load) passes the setting at the trip,
    # to the record's 1 ms; the summary's verdict on the untripped record says the same
    released = on.channels["substation_release_w"]
    assert on.channels["time_s"][np.argmax(released > 3.5 * 5e4)] == pytest.approx(prot["first_trip_s"], abs=1.2e-3)
    # the record's filter (the summary's, from one period in five) peaks within 2 % of the relay's own (1 % measured)
    assert np.max(off.channels["substation_release_w"]) == pytest.approx(np.max(f), rel=0.02)
    after = on.channels["time_s"] > prot["first_trip_s"] + BREAKER_S + PERIOD_S
    assert np.all(on.channels["thrust_n"][after] == 0.0)


def test_the_protection_needs_sections_and_a_rating():
    with pytest.raises(ScenarioError, match=r"wayside\.substation_overload_trip\W+true: needs lsm\.stator"):
        load_scenario(BASELINE, {"wayside.substation_overload_trip": True})
    with pytest.raises(ScenarioError, match=r"wayside\.substation_overload_trip\W+true: needs wayside\.substation_rat"):
        load_scenario(BASELINE, {"lsm.stator": "sections", "wayside.substation_overload_trip": True})
    # the back-feed of the protection's trips needs a neighbour, as the scheduled trip's does
    with pytest.raises(ScenarioError, match=r"faults\.substation_trip_backfeed\W+true: needs a neighbouring"):
        load_scenario(BASELINE, {"lsm.stator": "sections", "wayside.substation_overload_trip": True,
                                 "wayside.substation_rating_w": 1e5, "faults.substation_trip_backfeed": True})
    # the instantaneous element is part of the protection, and above the short-time overload
    with pytest.raises(ScenarioError, match=r"wayside\.substation_instantaneous_pu\W+4\.5: needs wayside\.substation_o"):
        load_scenario(BASELINE, {"lsm.stator": "sections", "wayside.substation_instantaneous_pu": 4.5})
    with pytest.raises(ScenarioError, match=r"wayside\.substation_instantaneous_pu\W+2\.5: must be above"):
        load_scenario(BASELINE, {"lsm.stator": "sections", "wayside.substation_overload_trip": True,
                                 "wayside.substation_rating_w": 1e5, "wayside.substation_instantaneous_pu": 2.5})


def test_vehicle_following_drives_record_no_substation():
    sim = Simulation(load_scenario(BASELINE, {"sim.duration_s": 0.05}))
    ch, ok, reason = sim.run()
    assert ok, reason
    for name in ("feeding_substation", "substation_load_w", "substation_release_w", "substation_trips",
                 "substations_out"):
        assert np.all(ch[name] == 0.0), name


def test_maglev_run_names_the_tripped_substation_by_its_stretch(tmp_path, capsys):
    """The run's output line: how many tripped, each by the stretch it feeds, when and (not the overload) by which
    element (the test track's one substation feeds 0-120 m; here its instantaneous element at 3.5 pu, 2.50 s); the
    trip not done, exit 1; the wayside plot marks the trip."""
    from maglev_mj.cli import main

    args = ["run", BASELINE, "--set", 'lsm.stator="sections"', "--set", "sim.duration_s=3.0", "--set",
            "wayside.substation_rating_w=5e4", "--set", "wayside.substation_overload_s=1.0", "--set",
            "wayside.substation_overload_trip=true", "--set", "wayside.substation_instantaneous_pu=3.5",
            "--out", str(tmp_path / "a")]
    assert main(args) == 1
    out = capsys.readouterr().out
    line = [x for x in out.splitlines() if x.startswith("substation_trips: ")]
    assert line == ["substation_trips: 1 (the 0-120 m one at 2.50 s, instantaneous)"], out
    assert "trip_completed: false" in out and "substations_within_rating: false" in out
    assert (tmp_path / "a" / "wayside.png").is_file()


def test_a_sweep_over_the_rating_with_the_protection_on(tmp_path):
    """``--set wayside.substation_overload_trip=true`` with the rating on the grid: the base alone (unrated) is
    refused, so the sweep takes the grid's first rating for its base, and each case runs with its own. The protection's
    outcome is a column (the summary's scalars): on the baseline's 3 s over sections (1 s window), 40 kW (a 120 kW
    limit) trips and 60 kW (180 kW) does not; a --set that no grid value makes valid is still its one line."""
    from maglev_mj.sweep import sweep

    over = {"lsm.stator": "sections", "sim.duration_s": 3.0, "wayside.substation_overload_s": 1.0,
            "wayside.substation_overload_trip": True}
    sweep(BASELINE, {"wayside.substation_rating_w": "4e4,6e4"}, overrides=over, out=tmp_path / "s", workers=1,
          progress=False, summaries_only=True)
    import pyarrow.parquet as pq

    rows = pq.read_table(tmp_path / "s" / "cases.parquet").to_pylist()
    assert [r["wayside.substation_rating_w"] for r in rows] == [4e4, 6e4]
    assert [r["sections.protection.trips"] for r in rows] == [1, 0]
    assert rows[0]["sections.protection.first_trip_s"] < 3.0 and rows[1]["sections.protection.first_trip_s"] is None
    with pytest.raises(ScenarioError, match=r"wayside\.substation_overload_trip\W+true: needs lsm\.stator"):
        sweep(BASELINE, {"wayside.substation_rating_w": "4e4"}, overrides={"wayside.substation_overload_trip": True},
              out=tmp_path / "t", workers=1, progress=False)
