"""Anchored-vehicle tests: static lift (Fig 8) and locked rotor (Figs 9-10) through the model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from maglev_mj.magnetics import ForceLaws
from maglev_mj.params import load_scenario
from maglev_mj.test_stand import locked_rotor_table, static_lift_table

ROOT = Path(__file__).resolve().parent.parent
LAWS = ForceLaws()


def test_static_lift_follows_the_pm_iron_law_and_the_paper_value():
    params = load_scenario(ROOT / "scenarios" / "static_lift.toml")
    rows = static_lift_table(params)
    assert len(rows) == 27
    for r in rows:
        # the gaps the held vehicle really sees, and the law at them
        assert r["lev_gap_m"] + r["lsm_gap_m"] == pytest.approx(params.magnets.gap_sum_m, abs=1e-9)
        assert r["lift_n"] == pytest.approx(LAWS.lift_lsm_passive_n(r["lsm_gap_m"]), rel=1e-6)
    g = np.array([r["lev_gap_m"] for r in rows])
    lift = np.array([r["lift_n"] for r in rows])
    assert np.all(np.diff(lift) > 0), "attraction must grow as the LSM gap closes"
    # physics.md: Lp = 43.2 kN at g3 = 36.1 mm (g1 = 17.5 mm)
    assert np.interp(0.0175, g, lift) == pytest.approx(43.2e3, rel=0.01)


def test_locked_rotor_thrust_follows_sin_alpha_and_normal_force_cos_alpha():
    params = load_scenario(ROOT / "scenarios" / "locked_rotor.toml")
    rows, series = locked_rotor_table(params)
    assert len(rows) == 2 * 13
    for r in rows:
        g3 = params.magnets.gap_sum_m - r["lev_gap_m"]
        a = math.radians(r["angle_deg"])
        th1 = LAWS.thrust_per_pu_n(g3)
        la1 = LAWS.lift_lsm_active_per_pu_n(g3)
        # the current loop holds 1 pu to within noise and settling: 1 % of the peak
        assert r["current_pu"] == 1.0
        assert r["measured_current_pu"] == pytest.approx(1.0, abs=0.01)
        assert r["thrust_n"] == pytest.approx(th1 * math.sin(a), abs=0.01 * th1)
        assert r["lift_active_n"] == pytest.approx(la1 * math.cos(a), abs=0.01 * abs(la1))
    # thrust is larger at the larger levitation gap (smaller LSM gap): 27 mm vs 17 mm
    peak = {r["lev_gap_m"]: r["thrust_n"] for r in rows if r["angle_deg"] == 90.0}
    lo, hi = sorted(peak)
    assert peak[hi] > 1.1 * peak[lo]
    assert np.all(np.isfinite(series["thrust_n"]))
