"""The shipped urban line end to end (issue 15 items 4, 5 and 7 on the full-size vehicle): one run
of scenarios/urban_line.toml (255 s simulated, about 15 s), its trip and its physics.

* The trip is done: it stops at every station within 0.1 m and dwells there.
* Quasi-static curving in each curve's arc (the 25 m and the 150 m radius):
  - every magnet module, levitated and guided in the canted track plane, feels the
    uncompensated lateral acceleration v^2 cos(cant)/R - g sin(cant) within 2 %;
  - the car body rolls outward on its suspension, so it feels more: exactly the same law at its
    own roll and on its own circle (within 2 %), and its roll per cant-deficiency angle (the
    flexibility coefficient s) is a property of the car, the same in both curves at 7 and 16 m/s.
* Energy closes within 0.5 % over the whole trip (EDS drag, aerodynamic drag, copper, and the
  potential energy of the climb and descent, rest to rest).
* The recording stays within its row cap.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from maglev_mj import metrics as mx
from maglev_mj.sim import run_scenario

ROOT = Path(__file__).resolve().parent.parent
CURVING_REL = 0.02      # issue 15 item 7


@pytest.fixture(scope="module")
def line():
    return run_scenario(ROOT / "scenarios" / "urban_line.toml")


def test_the_trip_is_done_with_a_stop_at_every_station(line):
    s, ch = line.summary, line.channels
    assert s["trip_completed"] is True, s["trip_reason"]
    assert len(s["legs"]) == 3 and all(leg["time_s"] is not None for leg in s["legs"])
    t = ch["time_s"]
    for leg in s["legs"]:                         # at rest at the station while it dwells (the last: to the end)
        hold = min(leg["dwell_s"] or t[-1] - leg["arrival_s"], 5.0)
        at = (t >= leg["arrival_s"]) & (t <= leg["arrival_s"] + hold)
        assert at.sum() > 10
        assert np.max(np.abs(ch["station_m"][at] - leg["to_m"])) <= mx.ARRIVE_DISTANCE_M
        assert np.max(np.abs(ch["speed_m_s"][at])) <= mx.ARRIVE_SPEED_M_S


def _curves(line):
    curves = line.summary["lateral_per_curve"]
    assert [round(c["radius_m"]) for c in curves] == [25, 150]     # both arcs, each with samples
    assert all(c["samples"] > 0.5 * line.summary["sample_rate_hz"] for c in curves)
    return curves


def test_every_module_feels_the_uncompensated_acceleration_in_each_curve(line):
    for c in _curves(line):
        assert 0.8 < c["uncompensated_m_s2"] < 1.05        # the planner's 1.0 m/s^2, at its limit
        for felt in c["modules_m_s2"]:
            assert felt == pytest.approx(c["uncompensated_m_s2"], rel=CURVING_REL), c


def test_the_car_body_feels_the_same_law_at_its_own_roll(line):
    for c in _curves(line):
        assert c["car_body_m_s2"] == pytest.approx(c["car_body_circle_m_s2"], rel=CURVING_REL), c
        # it rolls outward on its springs and so feels more than the modules (railway s > 0)
        assert c["car_body_roll_rad"] > 0.002
        assert c["car_body_m_s2"] > c["running_gear_m_s2"] * (1.0 + 0.5 * c["flexibility_coefficient"])


def test_the_flexibility_coefficient_is_the_cars_own(line):
    """Quasi-static roll is linear in the cant deficiency: the same s at 7 m/s on 25 m as at 16 m/s
    on 150 m (the two curves' uncompensated accelerations are alike, their speeds and radii not)."""
    a, b = _curves(line)
    assert 0.02 < a["flexibility_coefficient"] < 0.2           # an anti-rolled car (rail: 0.1-0.4)
    assert a["flexibility_coefficient"] == pytest.approx(b["flexibility_coefficient"], rel=0.05)


def test_energy_closes_over_the_trip(line):
    p, ch, s = line.params, line.channels, line.summary
    e = mx.trip_energy_j(ch)
    mech = mx.mechanical_energy_change_j(p, ch)
    assert e["aero"] > 0.15 * e["net"]               # 160 km/h: the aerodynamic drag is a real part
    out = e["copper"] + e["eds_drag"] + e["aero"] + mech["kinetic"] + mech["potential"]
    assert e["net"] == pytest.approx(out, rel=0.005)
    assert s["energy_kwh"] == pytest.approx(e["net"] / 3.6e6, rel=1e-12)


def test_the_recording_stays_within_its_row_cap(line):
    s = line.summary
    assert s["samples"] <= line.params.sim.max_record_rows
    assert s["samples"] > 0.8 * line.params.sim.max_record_rows        # and the cap chose the rate


def test_the_secondary_gap_is_a_height_above_the_guideway_not_a_world_height(line):
    """``secondary_gap_m`` (Figure 5's second line) measures the car body's height along the
    guideway's normal at its own station: on the 7 % climb (35 m up) it stays at the rest gap (it
    read 14-35 m as a world height), and over the whole trip within the vertical curves' spring
    travel (at 44 m/s on 4000 m, v^2/R = 0.49 m/s^2 on the 171 mm static deflection: 8 mm, then the
    1.2 Hz bounce where the curve ends) and the canted curve's chord geometry (the car body's middle
    sits 0.29 m inward, where the 6 degree surface is 30 mm lower)."""
    ch = line.channels
    x, g = ch["station_m"], ch["secondary_gap_m"]
    on_grade = (x > 2040.0) & (x < 2140.0)          # on the constant 7 % grade, the bounce rung out
    assert on_grade.sum() > 100
    assert np.max(np.abs(g[on_grade] - 0.025)) < 0.001
    assert np.nanmax(np.abs(g - 0.025)) < 0.03
