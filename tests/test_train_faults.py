"""A train's fault catalogue (issue 24 item 3): a car's drives lost, a car's gap sensor lost, the train's power lost,
each with what the other cars do, held to the catalogue's limits.

One module fixture runs the catalogue of three test vehicles on the baseline trip (the lead 14 m in), each
faulted case stopped ``SETTLE_S`` after its fault.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from maglev_mj.faults import TRAIN_CASES, catalogue_for, run_catalogue
from maglev_mj.faults.catalogue import CASES, TRAIN_FAULT_CAR, broken_limits
from maglev_mj.metrics import TRAIN_FAULT_CAR_KEYS
from maglev_mj.params import load_scenario

BASELINE = Path(__file__).resolve().parent.parent / "scenarios" / "baseline.toml"
TRAIN = {"train.cars": 3, "profile.start_station_m": 14.0}
SETTLE_S = 1.5  # a dead car lands within a second (test_faults: power_off_cruise), the landing rings out in 0.1 s


@pytest.fixture(scope="module")
def catalogue():
    p = load_scenario(BASELINE, TRAIN)
    rows, plots = run_catalogue(p, settle_s=SETTLE_S, workers=2)
    return p, {r["case"]: r for r in rows}, plots


def test_a_train_scenario_gets_the_train_catalogue():
    assert catalogue_for(load_scenario(BASELINE, TRAIN)) == TRAIN_CASES
    # the single vehicle's, less the cases its one substation cannot have (the N-1 back-feed needs a neighbour)
    assert catalogue_for(load_scenario(BASELINE)) == tuple(c for c in CASES if c.min_substations == 1)
    assert len(catalogue_for(load_scenario(BASELINE, {"wayside.substation_spacing_m": 40.0}))) == len(CASES)


@pytest.mark.parametrize("case", TRAIN_CASES, ids=[c.name for c in TRAIN_CASES])
def test_train_case_breaks_exactly_the_limits_catalogued(catalogue, case):
    _, rows, _ = catalogue
    row = rows[case.name]
    broken = {lim.key for lim in broken_limits(case, row)}
    assert broken == {k for k, _ in case.known_broken}, f"{case.name}: broken {row['limits_broken'] or 'none'}"
    assert row["as_catalogued"] and row["stop_reason"] is None
    for i in range(3):  # every car's outcome is in the row
        assert all(f"car{i}_{k}" in row for k in TRAIN_FAULT_CAR_KEYS)


def test_a_dead_car_lands_and_the_others_pull_it_flying(catalogue):
    """Car 1's drives off at cruise: it lands at once (close to the fault's speed) while cars 0 and 2 keep flying,
    pulling and pushing it (coupler tension and compression both well above the fault-free train's)."""
    _, rows, _ = catalogue
    r, nominal = rows["car_drives_lost_cruise"], rows["train_nominal"]
    assert r[f"car{TRAIN_FAULT_CAR}_landing_speed_m_s"] >= 7.5
    assert r["others_landed"] == 0 and r["car0_landing_speed_m_s"] is None and r["car2_landing_speed_m_s"] is None
    assert r["coupler_max_tension_n"] > 2 * nominal["coupler_max_tension_n"]


def test_a_whole_train_power_loss_lands_every_car(catalogue):
    """... still rolling at the end of the settling time, no eddy-current brake fitted."""
    _, rows, _ = catalogue
    r = rows["train_power_off_cruise"]
    assert all(r[f"car{i}_landing_speed_m_s"] is not None and r[f"car{i}_landing_speed_m_s"] >= 7.5 for i in range(3))
    assert r["distance_to_rest_m"] is None and r["eddy_brake_applied_s"] is None
    assert r["eddy_fin_temperature_rise_k"] is None
