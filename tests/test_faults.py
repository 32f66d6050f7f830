"""The fault catalogue: each case where it hurts most in the baseline trip, held to its stated limits.

One module fixture runs the nominal trip and every case on the process pool, each faulted run
stopped ``SETTLE_S`` after its fault (the numbers here are of that window).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from maglev_mj.cli import main
from maglev_mj.faults import CASES, catalogue_for, run_catalogue, write_catalogue
from maglev_mj.faults.catalogue import broken_limits
from maglev_mj.faults.study import CSV_FILE, TABLE_FILE
from maglev_mj.metrics import landing_speed_m_s
from maglev_mj.params import load_scenario

BASELINE = Path(__file__).resolve().parent.parent / "scenarios" / "baseline.toml"

SETTLE_S = 2.0  # long enough to land and settle on the wheels (the landing impacts ring out in 0.1 s)


@pytest.fixture(scope="module")
def catalogue():
    p = load_scenario(BASELINE)
    rows, plots = run_catalogue(p, settle_s=SETTLE_S, workers=2)
    return p, {r["case"]: r for r in rows}, plots


BASELINE_CASES = catalogue_for(load_scenario(BASELINE))  # the test track's: no back-feed (one substation)


@pytest.mark.parametrize("case", BASELINE_CASES, ids=[c.name for c in BASELINE_CASES])
def test_case_breaks_exactly_the_limits_catalogued(catalogue, case):
    _, rows, _ = catalogue
    row = rows[case.name]
    broken = {lim.key: lim for lim in broken_limits(case, row)}
    known = dict(case.known_broken)
    assert set(broken) == set(known), f"{case.name}: broken {row['limits_broken'] or 'none'}; catalogued {known}"
    assert row["as_catalogued"] and row["stop_reason"] is None


def test_places_are_where_the_catalogue_says(catalogue):
    p, rows, _ = catalogue
    v_max = p.profile.v_max_m_s
    drag = rows["power_off_drag_peak"]
    assert 2.5 <= drag["speed_at_fault_m_s"] <= 4.5  # the EDS drag peak of the reconstructed laws: 3-4 m/s
    assert rows["power_off_cruise"]["speed_at_fault_m_s"] >= 0.99 * v_max
    assert rows["drive_off_curve"]["fault_station_m"] >= p.track.straight_in_m + p.track.transition_m - 1.0


def test_the_thermal_protection_ends_the_active_short_circuit(catalogue):
    """The row's thermal utilisation (metrics.drive_thermal): a nominal trip well inside its drives' rating; the
    active short circuit far beyond it (its 4.5 pu through the 1 s junction replica: (3.1 / 2)^2 = 2.4); with the
    thermal protection on, the drives trip at their limit (utilisation 1 to within a period's step) and their
    diodes take over (the short's 5 m to rest becomes 25 m over the whole trip: docs/guide/faults.md)."""
    _, rows, plots = catalogue
    nominal, held, cut = (rows[k] for k in ("nominal", "power_off_short_circuit_cruise",
                                             "power_off_short_circuit_thermal_cruise"))
    assert 0.1 < nominal["thermal_utilisation"] < 0.5
    assert held["thermal_utilisation"] > 2.0
    assert 1.0 <= cut["thermal_utilisation"] < 1.01
    ch = plots["power_off_short_circuit_thermal_cruise"]
    assert np.all(ch["current_pu"][ch["time_s"] > cut["fault_time_s"] + 0.3] == 0.0)
    # the short brakes it to rest within the 2 s recorded; after the trip the diodes brake more gently: still moving
    assert held["distance_to_rest_m"] < 6.0 and cut["distance_to_rest_m"] is None
    assert cut["peak_decel_along_g"] < 0.75 * held["peak_decel_along_g"]


def test_power_loss_at_cruise_lands_on_the_wheels_at_speed(catalogue):
    _, rows, plots = catalogue
    r, ch = rows["power_off_cruise"], plots["power_off_cruise"]
    after = ch["time_s"] > r["fault_time_s"] + 0.3
    # the gates off: the currents fall to zero through the diodes within a few ms and stay there
    assert np.max(ch["current_pu"][after]) == 0.0
    assert r["landing_speed_m_s"] is not None and r["landing_speed_m_s"] <= r["speed_at_fault_m_s"]
    # it keeps its wheels: the start-off wheels of one side and the limiting wheels of the other carry it
    assert r["peak_start_off_wheel_n"] > 0 and r["peak_vertical_limit_wheel_n"] > 0
    speed = ch["speed_m_s"][ch["time_s"] >= r["fault_time_s"]]
    # no thrust: it only slows down, by the EDS drag (at 10 m/s about 1 m/s^2) and the wheels
    assert np.max(speed) <= speed[0] + 0.01
    assert speed[-1] < speed[0] - 1.0 * (SETTLE_S - 0.5)


def test_landing_speed_rule():
    t = np.arange(10) * 0.01
    lev = np.array([1, 1, 1, 0, 1, 1, 0, 0, 0, 0], float)  # a 10 ms graze at 0.03, then a landing at 0.06
    speed = np.linspace(10, 9, 10)
    ch = {"time_s": t, "levitated": lev, "speed_m_s": speed}
    assert landing_speed_m_s(ch, 0.0) == pytest.approx(speed[6])
    assert landing_speed_m_s(ch, 0.065) is None  # on its wheels at the fault: no landing


def test_a_case_figure_has_each_wheel_kind_of_every_module():
    # the figure's wheel panel: the largest wheel of each kind, the single vehicle's names and a
    # multi-module car's (wheel_force_n/m<i>_...) alike
    from maglev_mj.faults.catalogue import _plot_channels

    t = np.arange(3) * 0.1
    ch = {"time_s": t, "wheel_force_n/start_off_left_front": np.array([1.0, 0.0, 0.0]),
          "wheel_force_n/m0_vertical_limit_left_rear": np.array([0.0, 2.0, 0.0]),
          "wheel_force_n/m2_vertical_limit_right_front": np.array([0.0, 0.0, 5.0]),
          "wheel_force_n/m1_guidance_left_front": np.array([3.0, 0.0, 0.0])}
    out = _plot_channels(ch)
    np.testing.assert_array_equal(out["wheel_start_off_n"], [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(out["wheel_vertical_limit_n"], [0.0, 2.0, 5.0])
    np.testing.assert_array_equal(out["wheel_guidance_n"], [3.0, 0.0, 0.0])


def test_outputs_are_written(catalogue, tmp_path):
    import pyarrow.parquet as pq

    _, rows, plots = catalogue
    some = [rows[n] for n in ("nominal", "power_off_cruise", "gap_sensor_dead_curve")]  # three figures: quick
    out = write_catalogue(some, plots, tmp_path / "cat")
    table = pq.read_table(out / TABLE_FILE).to_pylist()
    assert [r["case"] for r in table] == [r["case"] for r in some]
    assert (out / CSV_FILE).read_text().count("\n") == len(some) + 1
    assert (out / "summary.png").stat().st_size > 10_000
    assert sorted(p.stem for p in (out / "cases").glob("*.png")) == sorted(r["case"] for r in some)
    for r in rows.values():
        assert math.isfinite(r["least_lev_gap_m"]) and r["least_lev_gap_m"] > 0


def test_cli_refuses_bad_input(tmp_path, capsys):
    assert main(["faults", "scenarios/baseline.toml", "--out", str(tmp_path / "x"), "--cases", "nope"]) == 2
    assert "--cases nope" in capsys.readouterr().err
    assert main(["faults", "scenarios/baseline.toml", "--out", str(tmp_path / "x"), "--settle", "-1"]) == 2


def test_the_back_fed_trip_is_a_case_where_there_are_neighbours_and_is_ridden_through():
    """The N-1 case is in the catalogue of a scenario with two substations or more, not in the test track's (one);
    run on the test track cut into three 40 m stretches, the trip of the substation ahead at top speed is ridden
    through by the back-feed: no landing, every common limit, exactly as catalogued."""
    (case,) = [c for c in CASES if c.name == "substation_trip_back_fed_top_speed"]
    assert case not in catalogue_for(load_scenario(BASELINE))
    p = load_scenario(BASELINE, {"wayside.substation_spacing_m": 40.0})
    assert case in catalogue_for(p)
    nominal = next(c for c in CASES if c.nominal)
    rows, _ = run_catalogue(p, settle_s=SETTLE_S, workers=1, cases=(nominal, case))
    row = {r["case"]: r for r in rows}[case.name]
    assert row["stop_reason"] is None and row["limits_hold"] and row["as_catalogued"], row["limits_broken"]
    assert row["landing_speed_m_s"] is None


def test_over_the_whole_trip_the_shorted_wayside_inverter_breaks_what_its_case_says():
    """The shorted wayside inverter's whole trip breaks, beyond its 2 s run's two limits, the deceleration: 0.55 g at
    3.2 m/s in the service braking, on its wheels over a shorted section, the EDS drag near its peak. The case lists
    it among the breaks of the trip only (``known_broken_trip``), so the whole trip is as catalogued, and so is the
    2 s run without it (above); a break catalogued for neither is not."""
    from dataclasses import replace

    from maglev_mj.faults.catalogue import as_catalogued

    (case,) = [c for c in CASES if c.name == "wayside_inverter_short_top_speed"]
    nominal = next(c for c in CASES if c.nominal)
    rows, _ = run_catalogue(load_scenario(BASELINE), workers=1, cases=(nominal, case))
    row = {r["case"]: r for r in rows}[case.name]
    broken = {lim.key for lim in broken_limits(case, row)}
    assert broken == {k for k, _ in case.known_broken} | {k for k, _ in case.known_broken_trip}, row["limits_broken"]
    assert row["as_catalogued"] and 0.45 < row["peak_decel_along_g"] < 0.7  # 0.55
    assert not as_catalogued(replace(case, known_broken_trip=()), row)
    assert not as_catalogued(replace(case, known_broken=case.known_broken[:1]), row)  # one known break uncatalogued


def test_a_scenario_other_than_the_catalogues_is_told_whose_findings_the_marks_compare_with(tmp_path, capsys):
    """The known breaks are the baseline's (a train's: three cars of it). On another scenario -- the full-size car,
    another track, a shorter run -- maglev faults says once, before the marks, that they compare with those findings;
    on the baseline itself it says nothing."""
    from maglev_mj.faults.catalogue import catalogued_on

    assert catalogued_on(load_scenario(BASELINE)) is None
    assert catalogued_on(load_scenario(BASELINE, {"train.cars": 3, "profile.start_station_m": 14.0})) is None
    assert catalogued_on(load_scenario("full_size")) == "vehicle"
    assert catalogued_on(load_scenario("grade")) == "track"
    assert catalogued_on(load_scenario(BASELINE, {"train.cars": 3})) == "profile"
    args = ["faults", "baseline", "--cases", "marks_lost_cruise", "--settle", "0.05", "--workers", "0"]
    assert main([*args, "--set", "vehicle.mass_kg=9500", "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("note: the catalogue's known breaks were measured on baseline; this scenario's "
                             "[vehicle] differs")
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    assert not any(line.startswith("note:") for line in capsys.readouterr().out.splitlines())
