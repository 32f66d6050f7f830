"""Guideway-fixed stator sections (issue 23): the map, the switching, both engines, the energy split.

The closed-loop cases run the baseline vehicle for short stretches only (a fraction of a second
at rest and starting off, about 0.2 s of suite time each in the compiled engine); the full trips
and their numbers are in docs/guide/sections.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from maglev_mj import metrics as mx
from maglev_mj.guideway.stator import (StatorSections, boundary_crossings_m, feeder_ohm, inverters_per_side,
                                       section_length_m, stator_map, wayside_losses)
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation
from maglev_mj.vehicle_design import DriveLayout

BASELINE = "scenarios/baseline.toml"


def _params(**overrides):
    base = {"lsm.stator": "sections"}
    base.update(overrides)
    return load_scenario(BASELINE).replace(base)


# --------------------------------------------------------------------------- the map


def test_section_length_and_inverter_count_follow_the_vehicle():
    p = _params()
    # 0.6 of the 3.888 m arrays; the switched-on stretch is the arrays plus 0.2 m each end: 4.288 m over
    # 2.3328 m sections touches at most ceil(1.84) + 1 = 3 sections, so three inverters never clash
    assert section_length_m(p) == pytest.approx(0.6 * 3.888)
    assert inverters_per_side(p) == 3
    lay = DriveLayout.from_params(p)
    assert lay.n_drives == 6 and lay.drive_names[0] == "left_inv_0" and lay.drive_names[-1] == "right_inv_2"
    assert inverters_per_side(_params(**{"lsm.inverters_per_side": 5})) == 5


def test_overlap_weights_cover_every_segment_once():
    """Every segment lies inside the switched-on stretch, so its overlaps with the energised sections
    sum to 1 (to rounding) wherever the vehicle stands, and a section feeds one side only."""
    p = _params()
    for switching in ("leapfrog", "alternate"):
        q = p.replace({"lsm.switching": switching})
        for x in np.linspace(3.0, 9.0, 13):
            s = StatorSections(q, position_m=x)
            s.switch(x)
            w = s.weights(x + s.map.segment_x_m)
            np.testing.assert_allclose(w.sum(axis=0), 1.0, atol=1e-12)
            side = s.map.segment_side
            assert np.all(w[:3][:, side == 1] == 0) and np.all(w[3:][:, side == 0] == 0)
            # at least two sections carry a real share of each side (0.6 of the arrays: pitch authority)
            for rows in (w[:3], w[3:]):
                assert np.sum(rows.sum(axis=1) > 0.2) >= 2


def test_switching_moves_one_inverter_at_a_time_and_alternate_staggers_the_sides():
    p = _params()
    s = StatorSections(p, position_m=3.0)
    ls = s.map.section_length_m
    first = s.section.copy()
    changed = s.switch(3.0 + ls)  # a whole section on: every inverter's section advanced by its turn
    assert changed.sum() == 2  # one new section per side
    assert np.count_nonzero(s.section != first) == 2
    alt = stator_map(p.replace({"lsm.switching": "alternate"}))
    assert alt.offset_m[1] == pytest.approx(0.5 * ls) and alt.offset_m[0] == 0.0
    # leapfrog: every boundary crossing is on both sides at once; alternate: twice as many stations
    n_leap = len(boundary_crossings_m(p, 3.0, 20.0))
    n_alt = len(boundary_crossings_m(p.replace({"lsm.switching": "alternate"}), 3.0, 20.0))
    assert n_alt == pytest.approx(2 * n_leap, abs=2)


def test_feeder_and_loss_model():
    p = _params(**{"wayside.substation_spacing_m": 1000.0, "wayside.feeder_ohm_per_km": 0.1})
    sm = stator_map(p)
    assert sm.substation_spacing_m == p.track.length_m  # a 120 m test track: one substation, at its middle
    urban = stator_map(load_scenario("scenarios/urban_line.toml").replace({"lsm.stator": "sections"}))
    assert urban.substation_spacing_m == pytest.approx(4500.0 / 4)  # 4.5 km in four stretches of 1.125 km
    ls, mid = sm.section_length_m, 0.5 * p.track.length_m
    n = int(mid // ls)  # the section around the substation
    c = (n + 0.5) * ls
    assert feeder_ohm(sm, 0, n, 0.0) == pytest.approx(1e-4 * abs(c - mid))
    assert feeder_ohm(sm, 0, 0, 0.0) == pytest.approx(1e-4 * (mid - 0.5 * ls))
    r_tot = sm.r_section_ohm + 0.04
    sec, feed, inv = wayside_losses(sm, r_tot, 10.0, 2e-4)
    assert sec + feed == pytest.approx(10.0, rel=1e-15) and sec / feed == pytest.approx(sm.r_section_ohm / 0.04)
    i = math.sqrt(10.0 / (1.5 * r_tot * 2e-4))  # the current amplitude that loses 10 J in a period
    assert inv == pytest.approx(2e-4 * (1.5 * 0.002 * i * i + 6 / math.pi * 2.5 * i))


# --------------------------------------------------------------------------- the closed loop


def _switching_start(p):
    """A start station on a position mark (the reading exact) whose switched-on stretch ends less than one
    18 mm mark short of a section boundary: the first mark the vehicle counts switches a section on
    (at 0.41 s with the profile's 1.6 m/s^3 jerk from rest)."""
    sm = stator_map(p)
    ls, mark = sm.section_length_m, p.sensors.position_step_m
    n = math.ceil((3.0 + sm.span_hi_m) / ls)
    return math.floor((n * ls - sm.span_hi_m - 0.002) / mark) * mark


@pytest.fixture(scope="module")
def switching_params():
    p = _params(**{"sim.duration_s": 0.5, "profile.start_delay_s": 0.0})
    return p.replace({"profile.start_station_m": _switching_start(p)})


@pytest.fixture(scope="module")
def compiled_run(switching_params):
    sim = Simulation(switching_params, engine="compiled")
    ch, ok, reason = sim.run()
    return sim, ch, ok, reason


def test_engines_agree_bit_for_bit_across_a_switchover(switching_params, compiled_run):
    sim_c, ch_c, ok, reason = compiled_run
    assert ok, reason
    sim_p = Simulation(switching_params, engine="reference")  # the component loop: the oracle
    ch_p, ok_p, _ = sim_p.run()
    assert ok_p
    assert sim_p._drives.section.tolist() == sim_c._drives.section.tolist()
    start = StatorSections(switching_params, position_m=switching_params.profile.start_station_m).section
    assert sim_c._drives.section.tolist() != start.tolist(), "the run must switch a section on"
    for name in ch_c:
        np.testing.assert_array_equal(ch_c[name], ch_p[name], err_msg=name)
    assert sim_c.energy == sim_p.energy


def test_energy_bookkeeping_closes(compiled_run):
    """The DC-link net input equals the section copper, feeder, inverter and switching losses, the air-gap
    work and the stored energy change: an identity of the loop's exact totals (the stored energy at the
    end, 0.75 L |i|^2 per inverter, is the only term not in the totals)."""
    sim, _, _, _ = compiled_run
    from maglev_mj.metrics import section_energy_kwh

    e = section_energy_kwh(sim.energy)
    stored_kwh = sum(0.75 * lsm.params.inductance_h * abs(complex(i)) ** 2
                     for lsm, i in zip(sim.lsm, sim._drives.i_dq_a)) / 3.6e6
    assert e["supply"] > 0 and e["inverter"] > 0 and e["feeder"] > 0
    assert e["electrical_residual"] == pytest.approx(stored_kwh, rel=1e-6, abs=1e-12)


def test_vehicle_following_default_has_no_wayside_losses():
    """With the default stator the new channels add nothing: no feeder or inverter loss, the supply
    power the drives' power (the idealisation the sections are compared against)."""
    p = load_scenario(BASELINE).replace({"sim.duration_s": 0.02})
    sim = Simulation(p, engine="python")
    ch, ok, _ = sim.run()
    assert ok and not sim.stator.enabled
    assert np.all(ch["feeder_loss_w"] == 0) and np.all(ch["inverter_loss_w"] == 0)
    np.testing.assert_array_equal(ch["substation_power_w"], ch["power_w"])
    assert set(sim.energy) == {"energy_in_j", "copper_loss_j", "airgap_j"}


def test_wayside_faults_kill_one_left_section():
    from maglev_mj.guideway.stator import section_dead

    p = _params(**{"faults.wayside_fault_station_m": 30.0, "faults.feeder_fault_s": 2.0})
    sm = stator_map(p)
    n = int(30.0 // sm.section_length_m)
    assert section_dead(sm, 0, n, 25.0, 2.0) and not section_dead(sm, 0, n, 25.0, 1.9)
    assert not section_dead(sm, 1, n, 25.0, 3.0) and not section_dead(sm, 0, n + 1, 25.0, 3.0)
    late = stator_map(_params(**{"faults.wayside_fault_station_m": 30.0, "faults.switch_late_m": 0.5}))
    start = n * late.section_length_m
    # due when the switched-on stretch reaches the section's start; 0.5 m of travel later it is on
    assert section_dead(late, 0, n, start - late.span_hi_m + 0.49, 0.0)
    assert not section_dead(late, 0, n, start - late.span_hi_m + 0.51, 0.0)


def test_a_substation_trip_kills_every_section_of_its_stretch_while_it_is_out():
    from maglev_mj.guideway.stator import section_dead, substation_outage

    # three substations of 40 m on the 120 m track; the middle one out from 2 s for 0.5 s
    p = _params(**{"wayside.substation_spacing_m": 40.0, "faults.substation_trip_s": 2.0,
                   "faults.substation_trip_station_m": 55.0, "faults.substation_trip_duration_s": 0.5})
    assert substation_outage(p) == ((40.0, 80.0), (2.0, 2.5))
    sm = stator_map(p)
    ls = sm.section_length_m
    for side in (0, 1):
        for n in range(int(120.0 // ls)):
            centre = (n + 0.5) * ls + sm.offset_m[side]
            inside = 40.0 <= centre < 80.0
            assert section_dead(sm, side, n, 0.0, 2.0) == inside, (side, n)
            assert section_dead(sm, side, n, 0.0, 2.49) == inside
            assert not section_dead(sm, side, n, 0.0, 1.99) and not section_dead(sm, side, n, 0.0, 2.5)
    # no duration: out to the end; no trip time: nothing out
    assert substation_outage(_params(**{"faults.substation_trip_s": 2.0}))[1] == (2.0, math.inf)
    assert substation_outage(_params()) == ((math.inf, math.inf), (math.inf, math.inf))


def test_neighbours_back_feed_a_tripped_stretch_over_their_longer_feeders():
    """With ``substation_trip_backfeed`` no section of the tripped stretch is dead; while it is out each is fed
    from the nearer neighbouring substation (the middle of its own stretch), its feeder that far long; before,
    after and outside it, the feeders are the usual ones. The first substation has one neighbour."""
    from maglev_mj.guideway.stator import feeder_ohm, feeding_substation, section_dead

    over = {"wayside.substation_spacing_m": 40.0, "faults.substation_trip_s": 2.0,
            "faults.substation_trip_duration_s": 0.5, "faults.substation_trip_backfeed": True}
    p = _params(**over, **{"faults.substation_trip_station_m": 55.0})
    sm = stator_map(p)
    np.testing.assert_array_equal(feeding_substation(sm, [45.0, 60.0, 75.0], 2.1), [0, 0, 2])  # the lower on the tie
    first = stator_map(_params(**over, **{"faults.substation_trip_station_m": 10.0}))
    np.testing.assert_array_equal(feeding_substation(first, [5.0, 30.0], 2.1), [1, 1])  # its one neighbour
    per_m, ls = sm.feeder_ohm_per_m, sm.section_length_m
    for side in (0, 1):
        for n in range(int(120.0 // ls)):
            c = (n + 0.5) * ls + sm.offset_m[side]
            own = per_m * abs(c - (math.floor(c / 40.0) + 0.5) * 40.0)
            assert not section_dead(sm, side, n, 0.0, 2.1)
            assert feeder_ohm(sm, side, n, 1.99) == pytest.approx(own, rel=1e-12)
            assert feeder_ohm(sm, side, n, 2.5) == pytest.approx(own, rel=1e-12)
            fed = per_m * min(abs(c - 20.0), abs(c - 100.0)) if 40.0 <= c < 80.0 else own
            assert feeder_ohm(sm, side, n, 2.1) == pytest.approx(fed, rel=1e-12), (side, n)


def test_a_back_fed_trip_keeps_the_thrust_and_costs_feeder_loss():
    """The first of three 40 m substations trips under the accelerating vehicle (station ~7 m, its own substation at
    20 m): back-fed from the second (60 m), the thrust holds (within 1 % of the untripped run's: the current loops
    make up the longer feeder's drop; measured 0.1 %) and the feeder loss grows as the feeder, (60 - x) / (20 - x)
    times; nothing differs before the trip."""
    base = {"sim.duration_s": 3.4, "wayside.substation_spacing_m": 40.0}
    trip = {"faults.substation_trip_s": 3.0, "faults.substation_trip_station_m": 10.0,
            "faults.substation_trip_backfeed": True}
    ch, ok, reason = Simulation(_params(**base, **trip)).run()
    assert ok, reason
    nominal, ok, reason = Simulation(_params(**base)).run()
    assert ok, reason
    t = ch["time_s"]
    before, out = t < 3.0, t >= 3.0 + 2e-4
    np.testing.assert_array_equal(ch["thrust_n"][before], nominal["thrust_n"][before])
    x = float(np.mean(ch["station_m"][out]))
    assert 4.0 < x < 15.0  # in the first stretch, its substation at 20 m
    thrust, thrust0 = np.mean(ch["thrust_n"][out]), np.mean(nominal["thrust_n"][out])
    assert thrust > 0 and thrust == pytest.approx(thrust0, rel=0.01)
    ratio = np.mean(ch["feeder_loss_w"][out]) / np.mean(nominal["feeder_loss_w"][out])
    # the sections under the 4 m vehicle span x +- 2.7 m, their feeders linear in station: the mean lengths' ratio (the
    # currents' spread between sections aside: 5 %; measured 0.7 %)
    assert ratio == pytest.approx((60.0 - x) / (20.0 - x), rel=0.05)


def test_a_substation_trip_needs_sections_and_a_station_on_the_track():
    from maglev_mj.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"faults\.substation_trip_s\W+2\.0: needs lsm\.stator"):
        load_scenario(BASELINE, {"faults.substation_trip_s": 2.0})
    with pytest.raises(ScenarioError, match=r"faults\.substation_trip_station_m\W+120\.0: must be on the track"):
        load_scenario(BASELINE, {"lsm.stator": "sections", "faults.substation_trip_station_m": 120.0})
    # a back-feed needs a neighbour (the test track has one substation), and one vehicle or train on the line
    with pytest.raises(ScenarioError, match=r"faults\.substation_trip_backfeed\W+true: needs a neighbouring"):
        load_scenario(BASELINE, {"lsm.stator": "sections", "faults.substation_trip_s": 2.0,
                                 "faults.substation_trip_backfeed": True})
    with pytest.raises(ScenarioError, match=r"faults\.substation_trip_backfeed\W+true: is for one vehicle"):
        load_scenario(BASELINE, {"lsm.stator": "sections", "faults.substation_trip_s": 2.0, "line.trains": 2,
                                 "wayside.substation_spacing_m": 40.0, "faults.substation_trip_backfeed": True})


def test_a_substation_trip_under_the_vehicle_takes_its_thrust_and_a_reclose_gives_it_back():
    # the test track has one substation: out from 3.0 s for 0.2 s while the vehicle accelerates on it
    over = {"sim.duration_s": 3.6, "faults.substation_trip_s": 3.0, "faults.substation_trip_duration_s": 0.2}
    ch, ok, reason = Simulation(_params(**over)).run()
    assert ok, reason
    nominal, ok, reason = Simulation(_params(**{"sim.duration_s": 3.6})).run()
    assert ok, reason
    t, th = ch["time_s"], ch["thrust_n"]
    before = t < 3.0
    np.testing.assert_array_equal(th[before], nominal["thrust_n"][before])  # nothing changes before the trip
    out = (t >= 3.0 + 2e-4) & (t < 3.2)  # from the period after the trip (the recorded row is its start)
    assert np.all(th[out] == 0.0) and np.all(ch["copper_loss_w"][out] == 0.0)
    back = t >= 3.3
    assert np.min(th[back]) > 0.5 * np.min(nominal["thrust_n"][back])  # reclosed: the trip's thrust again


def test_sections_study_lengths_and_bad_input():
    import subprocess
    import sys

    from maglev_mj.params import ScenarioError
    from maglev_mj.sections_study import parse_lengths

    assert parse_lengths("1.0:2.0:0.5") == [1.0, 1.5, 2.0]
    for bad in ("1:2", "2:1:0.5", "1:2:0", "a:b:c"):
        with pytest.raises(ScenarioError):
            parse_lengths(bad)
    r = subprocess.run([sys.executable, "-m", "maglev_mj", "sections", BASELINE, "--lengths", "x", "--out", "/tmp/no"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--lengths x" in r.stderr and "Traceback" not in r.stderr


# --------------------------------------------------------------------------- the study's damping and its output


def test_decay_fit_recovers_a_damped_cosine():
    """The matrix pencil gives back the damping ratio and frequency of a damped (or growing) cosine sampled at
    1 kHz, as the ringdowns are, to 2e-3 (exact data, resampled at 200 Hz by linear interpolation: 1e-4 of a
    1-4 Hz cycle), also with a faster, better damped mode laid over it whose first 0.25 s are skipped (as the
    ringdowns do; what is left of it, 3 % of the slow mode, is no dominant motion)."""
    from maglev_mj.modes.ringdown import decay_fit

    t = np.arange(0.0, 2.5, 1e-3)
    for zeta, f_hz in ((0.05, 2.0), (-0.02, 1.1)):
        w = 2 * math.pi * f_hz / math.sqrt(1 - zeta ** 2)
        y = 1e-3 * np.exp(-zeta * w * t) * np.cos(w * math.sqrt(1 - zeta ** 2) * t + 0.3)
        fit = decay_fit(t, y)
        assert fit.damping_ratio == pytest.approx(zeta, abs=2e-3)
        assert fit.frequency_hz == pytest.approx(f_hz, rel=2e-3)
        fast = 3e-3 * np.exp(-0.7 * 2 * math.pi * 4.3 * t) * np.cos(2 * math.pi * 3.1 * t)  # e^-4.7 by 0.25 s
        fit = decay_fit(t, y + fast, skip_s=0.25)
        assert fit.damping_ratio == pytest.approx(zeta, abs=0.01)  # the rest of the fast mode: 1 % of the slow one
        assert fit.frequency_hz == pytest.approx(f_hz, rel=0.01)


@pytest.fixture(scope="module")
def tiny_study():
    """Two section lengths of the baseline, each a 0.3 s trip run and a pitch ringdown of 0.8 s (0.2 s settled,
    0.6 s ringing): the study's whole path, cheap (the numbers are not the study's; docs/guide/sections.md has
    those)."""
    from maglev_mj.sections_study import run_study

    p = load_scenario(BASELINE).replace({"sim.duration_s": 0.3})
    seen = []
    rows = run_study(p, [2.0, 3.0], progress=seen.append, ringdown_s=(0.2, 0.6), kicks=("pitch",))
    return rows, seen


def test_sections_study_writes_its_table_plot_and_marker_atomically(tiny_study, tmp_path, monkeypatch):
    import pandas as pd

    from maglev_mj import sections_study as st
    from maglev_mj.atomic import MARKER_FILE, OutputRefused, results_kind

    rows, seen = tiny_study
    assert seen == rows and [r["section_length_m"] for r in rows] == [2.0, 3.0]
    assert [r["inverters_per_side"] for r in rows] == [4, 3]  # ceil(4.288 / Ls) + 1
    for r in rows:  # every row a real run: it moved, and the ringdowns fitted the 0.35 s they rang after the skip
        assert r["completed"] and r["ringdown_error"] == "" and r["supply_kwh"] > 0
        assert r["least_damped_kick"] == "pitch" and r["least_damping_ratio"] == r["least_damping_ratio"]
    out = tmp_path / "study"
    st.write_study(rows, out)
    assert results_kind(out) == "sections" and (out / MARKER_FILE).is_file()
    table, csv = pd.read_parquet(out / st.TABLE_FILE), pd.read_csv(out / st.CSV_FILE)
    assert len(table) == len(csv) == 2
    for col in ("least_damping_ratio", "pitch_damping_ratio", "boundary_ripple_rms_n", "inverter_rating_kva"):
        assert col in table.columns and col in csv.columns
    np.testing.assert_allclose(csv["section_length_m"], table["section_length_m"])
    assert (out / st.PLOT_FILE).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(OutputRefused):  # our own study: replaced only with force
        st.write_study(rows, out)
    before = sorted(p.name for p in tmp_path.iterdir())

    def broken(rows_, path):
        raise RuntimeError("figure failed")

    monkeypatch.setattr(st, "_figure", broken)
    with pytest.raises(RuntimeError, match="figure failed"):
        st.write_study(rows[:1], out, force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no temporary directory left behind
    assert len(pd.read_csv(out / st.CSV_FILE)) == 2  # the old study untouched


def test_wayside_power_plot_and_its_peak(tmp_path):
    """A run over sections draws its wayside power profile (station and time) and reports the supply's peak:
    the largest ``substation_power_w`` sample, positive once the vehicle draws power."""
    from maglev_mj.sim import run_scenario
    from maglev_mj.trip_plots import wayside

    res = run_scenario(_params(**{"sim.duration_s": 0.6, "profile.start_delay_s": 0.0}))
    peak = res.summary["sections"]["substation_power_peak_w"]
    assert peak == pytest.approx(float(np.nanmax(res.channels["substation_power_w"]))) and peak > 0
    # the test track's one substation carries it all: its load is the run's |P|, unrated (no verdict) by default
    load = res.summary["sections"]["substations"]
    ch = res.channels
    assert len(load["peak_w"]) == 1 and load["within_rating"] is None
    assert load["peak_w"][0] == pytest.approx(float(np.nanmax(np.abs(ch["substation_power_w"]))), rel=1e-12)
    assert load["energy_per_train_kwh"][0] == pytest.approx(
        mx.integral(ch["time_s"], np.abs(ch["substation_power_w"])) / 3.6e6, rel=1e-9)
    # rated just above and just below its short-time load (the 0.6 s record is shorter than the minute: its mean)
    from maglev_mj.guideway.report import substation_loads

    power = mx.line_power([ch], substation_spacing_m=1e9)
    for factor, ok in ((1.001, True), (0.999, False)):
        rated = res.params.replace({"wayside.substation_rating_w": load["short_time_w"][0] / 3.0 * factor})
        assert substation_loads(rated, power)["within_rating"] is ok
    res.summary["sections"]["substations"] = substation_loads(rated, power)  # rated: the minute means drawn too
    assert wayside(res, tmp_path / "rated.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    path = wayside(res, tmp_path / "wayside.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_wayside_fault_cases_hit_the_section_the_vehicle_reaches_next():
    """The catalogue's wayside cases run over sections and put their faulty left section just ahead of the
    switched-on stretch at the place (its switch-on still due), within a section length of it."""
    from maglev_mj.faults.catalogue import catalogue_for, plan, section_ahead_m

    p = load_scenario(BASELINE)
    places = {"top_speed": (7.75, 39.27)}
    wayside = [c for c in catalogue_for(p) if "lsm.stator" in dict(c.overrides)]  # the test track's: no N-1 case
    assert {c.name for c in wayside} == {"wayside_inverter_trip_top_speed", "wayside_inverter_short_top_speed",
                                          "switch_late_top_speed", "feeder_fault_top_speed",
                                          "substation_trip_top_speed"}
    jobs = {case.name: q for case, q, _, _ in plan(p, places, settle_s=2.0, cases=wayside)}
    sm = stator_map(jobs["feeder_fault_top_speed"])
    front = 39.27 + sm.span_hi_m
    for name in ("switch_late_top_speed", "feeder_fault_top_speed"):
        q = jobs[name]
        assert q.lsm.stator == "sections" and q.faults.wayside_fault_station_m == section_ahead_m(q, 39.27)
        start = math.floor(q.faults.wayside_fault_station_m / sm.section_length_m) * sm.section_length_m
        assert front < start <= front + sm.section_length_m
    assert jobs["switch_late_top_speed"].faults.switch_late_m == pytest.approx(0.1 * p.profile.v_max_m_s)
    assert jobs["feeder_fault_top_speed"].faults.feeder_fault_s == 7.75
    assert jobs["wayside_inverter_trip_top_speed"].faults.drive_off_s == 7.75
    short = jobs["wayside_inverter_short_top_speed"].faults
    assert short.short_circuit_s == 7.75 and short.short_circuit_index == 0
    # the substation that trips is the one feeding the section ahead: on the test track the only one
    trip = jobs["substation_trip_top_speed"].faults
    assert trip.substation_trip_s == 7.75 and trip.substation_trip_station_m == section_ahead_m(q, 39.27)
    from maglev_mj.guideway.stator import substation_outage
    assert substation_outage(jobs["substation_trip_top_speed"]) == ((0.0, 120.0), (7.75, math.inf))


def test_a_dead_wayside_inverter_does_not_wind_up_the_vertical_loop():
    """Wayside inverter 0 tripped at 7.75 s, 9.9 m/s (the catalogue's case): every third left section is dead as
    the arrays pass it. Its current loop sits at the voltage limit (not following), and the allocation reports the
    d current it does not deliver, per segment in its overlap's share, to the vertical loop's anti-windup, as a
    vehicle-following drive does. Before, the integrators integrated on: the lift command wound up to -382 kN,
    4.3 weights, by 11.9 s, and pulled the vehicle down onto its start-off wheels at 9.7 m/s, where it ran from
    12 s to the stop (up to 68 kN on them). Now the command stays within the weight (at most 88 kN) and the vehicle
    flies between the dead sections (on its start-off wheels 41 % of 12-15 s, at most 22 kN)."""
    from maglev_mj import run_scenario

    weight = 9000.0 * 9.80665
    res = run_scenario(BASELINE, {"lsm.stator": "sections", "faults.drive_off_s": 7.75, "faults.drive_off_index": 0,
                                  "sim.duration_s": 15.0})
    ch = res.channels
    assert np.max(np.abs(ch["lift_active_cmd_n"])) < 1.2 * weight  # 88.3 kN; 382 kN wound up
    late = (ch["time_s"] >= 12.0) & (ch["time_s"] < 15.0)
    start_off = sum(ch[k] for k in ch if k.startswith("wheel_force_n/start_off"))
    assert np.mean(start_off[late] > 0.0) < 0.7  # 0.41; 1.0 wound up (on its wheels throughout)
    assert np.max(start_off[late]) < 35e3  # 22 kN; 51 kN wound up
    vertical_limit = sum(ch[k] for k in ch if k.startswith("wheel_force_n/vertical_limit"))
    assert np.max(vertical_limit[ch["time_s"] > 8.0]) > 5e3  # the dead sections' corner does go up onto them


def test_ringdown_gives_the_eigenvalue_of_the_least_damped_mode():
    """On the vehicle-following drives, where ``maglev modes`` has eigenvalues, the roll kick's ringdown at
    10 m/s finds the least damped mode, the secondary's sway (docs/guide/modes.md: 0.9127 Hz, damping ratio
    0.1875; measured 0.923 Hz, 0.186): within 2 % in frequency and 0.01 in damping ratio (the ringdown runs
    the quantised 18 mm position marks the linearisation replaces by the continuous station)."""
    from maglev_mj.modes.ringdown import ringdown

    r = ringdown(load_scenario(BASELINE), speed_m_s=10.0, kicks=("roll",), settle_s=3.0, ring_s=3.0)
    zeta, f_hz, kick, module = r["least"]
    assert kick == "roll" and module == 0
    assert f_hz == pytest.approx(0.9127, rel=0.02)
    assert zeta == pytest.approx(0.1875, abs=0.01)


def test_a_back_fed_stretchs_power_is_booked_to_the_substation_feeding_it():
    """While the tripped first substation's neighbour back-feeds its stretch, the vehicle's power there is the
    second substation's load, not the dead one's (guideway.substations.feeding_index); before, its own's. Without
    the back-feed none feeds it (-1: nothing is drawn there)."""
    from maglev_mj.guideway.stator import feeding_substation

    p = _params(**{"wayside.substation_spacing_m": 40.0, "faults.substation_trip_s": 3.0,
                   "faults.substation_trip_station_m": 10.0, "faults.substation_trip_backfeed": True})
    x, t = np.array([7.0, 7.0, 7.0, 45.0, 100.0]), np.array([2.9, 3.0, 9.0, 3.5, 3.5])
    assert feeding_substation(stator_map(p), x, t).tolist() == [0, 1, 1, 1, 2]
    no_feed = stator_map(p.replace({"faults.substation_trip_backfeed": False}))
    assert feeding_substation(no_feed, x, t).tolist() == [0, -1, -1, 1, 2]
    # the loop books the run's power as it fed it: the recorded channel, and the summary's loads from it
    from maglev_mj.guideway.report import run_substation_power

    ch = {"time_s": t[:3], "station_m": x[:3], "substation_power_w": np.array([1.0, 2.0, 4.0]),
          "feeding_substation": feeding_substation(stator_map(p), x[:3], t[:3]).astype(float)}
    per = run_substation_power(p, ch)["per_substation_w"]
    np.testing.assert_array_equal(per[:, np.argsort(t[:3])], [[1.0, 0.0, 0.0], [0.0, 2.0, 4.0]])
