"""Guideway-fixed stator sections (issue 23): the map, the switching, both engines, the energy split.

The closed-loop cases run the baseline vehicle for short stretches only (a fraction of a second
at rest and starting off, about 0.2 s of suite time each in the compiled engine); the full trips
and their numbers are in docs/guide/sections.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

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
    assert feeder_ohm(sm, 0, n) == pytest.approx(1e-4 * abs(c - mid))
    assert feeder_ohm(sm, 0, 0) == pytest.approx(1e-4 * (mid - 0.5 * ls))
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
