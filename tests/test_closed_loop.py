"""The closed loop on the baseline trip (9000 kg, 5 mm shim): rest to rest on the 120 m track.

One full run is shared by the module's tests (about a minute of simulation); each test
states one thing the issue asks for, with the number it measured in its message.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from maglev_mj.control.profile import Profile
from maglev_mj.params import STANDARD_GRAVITY_M_S2, load_scenario
from maglev_mj.sim import Simulation
from maglev_mj.validate import passive_liftoff_speed_m_s  # the laws alone: EDS + Lp = weight

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.xdist_group("baseline")


@pytest.fixture(scope="module")
def run():
    params = load_scenario(ROOT / "scenarios" / "baseline.toml")
    sim = Simulation(params)
    channels, completed, reason = sim.run()
    return sim, channels, completed, reason


def _flight(ch):
    """Index range [i0, i1) of the longest levitated interval (the flight; a lift-off may
    bounce once on the rear wheels before it)."""
    lev = (ch["levitated"] > 0.5).astype(int)
    lev[:10] = 0  # the first samples, before the wheels take the load
    edges = np.flatnonzero(np.diff(np.concatenate([[0], lev, [0]])))
    starts, ends = edges[::2], edges[1::2]
    assert starts.size, "never levitated"
    k = np.argmax(ends - starts)
    return starts[k], ends[k]


def test_completes(run):
    _, ch, completed, reason = run
    assert completed, reason
    assert all(np.all(np.isfinite(v)) for v in ch.values())


def test_lifts_off_near_the_passive_prediction(run):
    sim, ch, _, _ = run
    i0, _ = _flight(ch)
    v_lift = ch["speed_m_s"][i0]
    v_pred = passive_liftoff_speed_m_s(sim.params)
    # measured 5.05 m/s against 5.29 (first unloading at 4.94 m/s, one 20 ms bounce on the rear
    # wheels): the thrust's pitch moment unloads the front wheels first, the front segments
    # rise, and the heave loop (on at 99 % of the weight, or as soon as a segment lifts
    # 1.5 mm) completes the lift-off actively
    assert -0.5 < v_lift - v_pred < 0.1, f"lift-off at {v_lift:.2f} m/s, laws predict {v_pred:.2f} m/s"


def test_follows_the_velocity_profile(run):
    _, ch, _, _ = run
    err_v = np.abs(ch["speed_m_s"] - ch["speed_ref_m_s"]).max()
    err_x = np.abs(ch["station_m"] - ch["pos_ref_m"]).max()
    assert err_v < 0.1, f"speed error {err_v:.3f} m/s"
    assert err_x < 0.05, f"position error {err_x * 1e3:.1f} mm"
    assert ch["speed_m_s"].max() == pytest.approx(10.0, abs=0.1)


def test_passes_the_drag_peak_on_the_wheels_with_the_current_peak_there(run):
    _, ch, _, _ = run
    i0, _ = _flight(ch)
    accel = slice(0, i0)
    k = np.argmax(ch["drag_n"][accel])
    v_drag_peak = ch["speed_m_s"][k]
    assert 3.0 < v_drag_peak < 4.5, f"drag peaks at {v_drag_peak:.2f} m/s"
    assert ch["speed_m_s"][i0] > v_drag_peak + 0.5
    # the thrust current rises with the drag to its peak and falls after lift-off
    k_i = np.argmax(ch["current_pu"][:i0 + 2500])
    assert 2.5 < ch["speed_m_s"][k_i] < 5.5, f"current peaks at {ch['speed_m_s'][k_i]:.2f} m/s"
    i_cruise = np.median(ch["iq_a"][ch["speed_m_s"] > 9.9])
    assert i_cruise < 0.6 * ch["iq_a"][k_i], "q current does not fall after the drag peak"


def test_stays_levitated_without_touching_the_vertical_limit_wheels(run):
    sim, ch, _, _ = run
    i0, i1 = _flight(ch)
    limit = np.column_stack([v for k, v in ch.items() if k.startswith("wheel_force_n/vertical_limit")])
    assert limit.max() == 0.0, f"vertical limit wheels loaded up to {limit.max():.0f} N"
    lev = ch["levitated"][i0:i1]
    assert lev.min() == 1.0, "touched down in mid-trip"
    gaps = np.column_stack([v for k, v in ch.items() if k.startswith("lev_gap_m/")])[i0:i1]
    top = sim.params.magnets.lev_gap_rest_m + sim.params.wheels.vertical_travel_m
    assert gaps.max() < top - 0.004, f"largest gap {gaps.max() * 1e3:.1f} mm"
    cruise = ch["speed_m_s"] > 9.9
    g_cruise = ch["lev_gap_mean_m"][cruise]
    ref = sim.params.lev_gap_ref_m
    assert np.abs(g_cruise - ref).max() < 0.0005, f"cruise gap off its reference by {np.abs(g_cruise - ref).max() * 1e3:.2f} mm"


def test_vertical_forces_sum_to_the_weight_while_levitated(run):
    sim, ch, _, _ = run
    w = sim.params.vehicle.mass_kg * STANDARD_GRAVITY_M_S2
    cruise = ch["speed_m_s"] > 9.9
    total = ch["lift_total_n"][cruise]
    assert np.mean(total) == pytest.approx(w, rel=0.005)
    parts = (ch["lift_eds_n"] + ch["lift_lsm_passive_n"] + ch["lift_lsm_active_n"])[cruise]
    assert np.mean(parts) == pytest.approx(w, rel=0.005), "wheels carry load in cruise"


def test_lands_and_stops_inside_the_track(run):
    sim, ch, _, _ = run
    _, i1 = _flight(ch)
    assert ch["levitated"][-1] == 0.0
    v_land = ch["speed_m_s"][i1]
    assert 3.0 < v_land < 6.5, f"touch-down at {v_land:.2f} m/s"
    profile = Profile.from_params(sim.params)
    assert ch["station_m"][-1] == pytest.approx(profile.end_station_m, abs=0.02)
    assert abs(ch["speed_m_s"][-1]) < 0.01
    half = sim.params.vehicle.length_m / 2
    assert ch["station_m"].max() < sim.params.track.length_m - half


def test_drive_energy_balance_closes(run):
    sim, ch, _, _ = run
    e = sim.energy
    stored = sum(lsm.stored_energy_j() for lsm in sim.lsm)
    assert e["energy_in_j"] == pytest.approx(e["copper_loss_j"] + e["airgap_j"] + stored, rel=1e-9, abs=1e-6)
    dt = np.diff(ch["time_s"]).mean()
    mech = float(np.sum(ch["thrust_n"] * ch["speed_m_s"]) * dt)
    # air-gap power 1.5 w psi iq is the thrust law times speed, to the period's sampling
    assert e["airgap_j"] == pytest.approx(mech, rel=0.01)


def test_current_stays_within_the_limit_and_the_inverter_within_its_range(run):
    sim, ch, _, _ = run
    assert ch["current_pu"].max() < sim.params.controller.current_limit_pu + 0.05
    v_max = sim.params.inverter.dc_link_v / math.sqrt(3)
    volts = np.column_stack([v for k, v in ch.items() if k.startswith("drive_voltage_v/")])
    share = 1.0 / volts.shape[1]
    assert volts.max() <= v_max * share * 1.001


def test_controller_sees_only_sensors():
    import maglev_mj.control.controller as c
    import maglev_mj.control.loops as lo
    import maglev_mj.control.protocol as pr
    import maglev_mj.sensing.estimator as e
    import maglev_mj.vehicle_design as vd

    for mod in (c, lo, pr, e, vd):
        src = Path(mod.__file__).read_text()
        assert "import mujoco" not in src and "MjData" not in src, mod.__name__


def test_no_ringing_after_the_curve_and_a_quiet_q_current_in_it(run):
    """Issue #16 item 3: after station 90 m no guidance wheel touches, from 95 m every segment stays within
    5 mm of the centre line, and in cruise through the curve (8.3-11.8 s) the q-current command's r.m.s.
    ripple is at most 5 % of its mean (before the fixes: strikes to 92 m, 14 mm, 13.5 %)."""
    from maglev_mj import metrics as mx

    _, ch, _, _ = run
    last = mx.last_contact_station_m(ch, "guidance")
    assert last is None or last < 90.0, f"last guidance-wheel contact at {last} m"
    lat = mx.max_lateral_after_m(ch, 95.0)
    assert lat < 0.005, f"{lat * 1e3:.2f} mm after 95 m"
    ripple = mx.ripple_ratio(ch, "iq_cmd_a", t0_s=8.3, t1_s=11.8)
    assert ripple <= 0.05, f"iq ripple {ripple:.3f} of the mean"
