"""Physics checks of the trip report (issue 15 item 7) on scenarios/grade.toml: the test vehicle
cruises up a 7 % grade at 10 m/s, runs through a canted 50 m curve and stops (about 4 s).

* On the constant grade the thrust equals m g sin(theta) + EDS drag + m a within 1 %.
* Energy closes within 0.5 %: the net electrical energy into the windings equals the copper
  loss plus the EDS drag work, the aerodynamic work and the kinetic and potential energy
  change (rest to rest); what is left -- the suspension and wheel dampers, the work of the
  vertical and lateral magnetic forces, the sampling at 1 kHz -- is bounded by it.
* In the arc the lateral acceleration the car body feels (1 s mean) equals v^2/R - g sin(cant).
* The trip time equals an independent integration of the planned jerk profile within 1 %.

And the report's metrics on constructed records, where the answer is known exactly.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from maglev_mj import metrics as mx
from maglev_mj.control.trip import Trip, plan_trip
from maglev_mj.params import STANDARD_GRAVITY_M_S2 as G, load_scenario
from maglev_mj.sim import run_scenario
from maglev_mj.track import Alignment, CurveSpan

ROOT = Path(__file__).resolve().parent.parent
GRADE = 0.07


@pytest.fixture(scope="module")
def grade_run():
    return run_scenario(ROOT / "scenarios" / "grade.toml")


def _on(ch, lo, hi):
    x = ch["station_m"]
    return (x >= lo) & (x <= hi)


def test_the_grade_run_completes_its_trip(grade_run):
    s = grade_run.summary
    assert s["trip_completed"] is True, s["trip_reason"]
    # the 1 Hz speed loop on its 3 Hz filtered estimate lets the grade's end and the canted curve
    # push the speed about 2 % over the limit
    assert s["max_speed_m_s"] == pytest.approx(10.0, abs=0.3)


def test_thrust_on_the_grade_is_gravity_plus_drag_plus_inertia(grade_run):
    p, ch = grade_run.params, grade_run.channels
    al = Alignment.from_params(p.track)
    half = 0.5 * p.vehicle.length_m
    sel = _on(ch, 62.0 + half, 113.0 - half) & (ch["levitated"] > 0.5)   # the whole vehicle on the 7 % grade
    assert np.allclose(al.grade_at(ch["station_m"][sel]), GRADE)
    t, v = ch["time_s"][sel], ch["speed_m_s"][sel]
    assert t[-1] - t[0] > 3.0
    m = p.vehicle.mass_kg
    accel = (v[-1] - v[0]) / (t[-1] - t[0])                 # mean acceleration over the window
    gravity = m * G * GRADE / math.hypot(1.0, GRADE)       # m g sin(theta), tan(theta) = grade
    drag = float(np.mean(ch["drag_n"][sel])) + float(np.mean(ch.get("aero_drag_n", np.zeros_like(t))))
    thrust = float(np.mean(ch["thrust_n"][sel]))
    assert gravity > 0.25 * thrust                          # the grade is a real part of the load
    assert thrust == pytest.approx(gravity + drag + m * accel, rel=0.01)


def test_energy_closes(grade_run):
    p, ch, s = grade_run.params, grade_run.channels, grade_run.summary
    e = mx.trip_energy_j(ch)
    mech = mx.mechanical_energy_change_j(p, ch)
    assert abs(ch["speed_m_s"][-1]) < 0.01 and mech["potential"] > 0.35e6   # rest to rest, 4.55 m up
    out = e["copper"] + e["eds_drag"] + e["aero"] + mech["kinetic"] + mech["potential"]
    assert e["net"] == pytest.approx(out, rel=0.005)
    # the summary's kWh are these, and the sampled energy in is the simulation's exact one
    assert s["energy_kwh"] == pytest.approx(e["net"] / 3.6e6, rel=1e-12)
    assert e["net"] == pytest.approx(s["energy"]["energy_in_j"], rel=0.001)
    assert s["energy_kwh_per_km"] == pytest.approx(s["energy_kwh"] / 0.229, rel=1e-12)
    assert s["energy_kwh_per_pax_km"] is None                                 # no passengers


def test_lateral_acceleration_in_the_curve(grade_run):
    p, ch, s = grade_run.params, grade_run.channels, grade_run.summary
    fs = s["sample_rate_hz"]
    accel, _ = mx.quasi_static_lateral(ch, fs)
    radius, cant = 50.0, 0.05236
    # the whole car body in the arc (150-180 m) for the whole 1 s window of the mean
    margin = 0.5 * p.vehicle.length_m + 0.5 * mx.LATERAL_WINDOW_S * 10.0
    sel = _on(ch, 150.0 + margin, 180.0 - margin)
    assert sel.sum() > 0.5 * fs
    felt = float(np.mean(accel[sel]))
    expected = float(np.mean(ch["speed_m_s"][sel] ** 2)) / radius - G * math.sin(cant)
    assert felt == pytest.approx(expected, rel=0.02)
    assert s["lateral_accel_max_m_s2"] >= 0.98 * abs(felt)
    # the summary's curving report of the arc says the same: the test vehicle's car body rolls on a
    # hinge at its own centre of mass (no lever arm), so it feels what its one primary feels
    (c,) = s["lateral_per_curve"]
    assert (c["from_m"], c["to_m"], c["radius_m"]) == (150.0, 180.0, radius)
    assert c["running_gear_m_s2"] == pytest.approx(c["uncompensated_m_s2"], rel=0.02)
    assert c["car_body_m_s2"] == pytest.approx(c["uncompensated_m_s2"], rel=0.02)
    assert c["car_body_m_s2"] == pytest.approx(abs(felt), rel=0.02)
    assert abs(c["flexibility_coefficient"]) < 0.01


def test_trip_time_against_an_independent_integration_of_the_plan(grade_run):
    p, s = grade_run.params, grade_run.summary
    trip = Trip.from_params(p)
    # integrate the planned jerk (piecewise constant, sampled at each step's midpoint) with a fixed
    # 0.1 ms step, constant jerk over each step: cumulative sums, no closed form of the plan's segments
    dt = 1e-4
    t = np.arange(trip.start_time_s, trip.end_time_s + 1.0, dt)
    mid = t + 0.5 * dt
    k = np.clip(np.searchsorted(trip.rows[:, 0], mid, side="right") - 1, 0, len(trip.rows) - 1)
    jerk = np.where(mid < trip.end_time_s, trip.rows[k, 4], 0.0)
    acc = np.concatenate([[0.0], np.cumsum(jerk * dt)])                       # at the step starts
    vel = np.concatenate([[0.0], np.cumsum(acc[:-1] * dt + jerk * dt ** 2 / 2)])
    x = trip.start_station_m + np.concatenate(
        [[0.0], np.cumsum(vel[:-1] * dt + acc[:-1] * dt ** 2 / 2 + jerk * dt ** 3 / 6)])
    t = np.append(t, t[-1] + dt)
    assert x[-1] == pytest.approx(trip.end_station_m, abs=0.01)
    dep = t[np.argmax(x > trip.start_station_m + mx.STATION_MOVE_M)]
    arr = t[np.argmax((x >= trip.end_station_m - mx.ARRIVE_DISTANCE_M) & (np.abs(vel) < mx.ARRIVE_SPEED_M_S))]
    assert s["trip_time_s"] == pytest.approx(arr - dep, rel=0.01)
    assert s["legs"][0]["time_s"] == s["trip_time_s"]


def test_guidance_wheels_through_the_curve_are_reported(grade_run):
    (curve,) = grade_run.summary["guidance_per_curve"]
    assert (curve["from_m"], curve["to_m"], curve["radius_m"]) == (140.0, 190.0, 50.0)
    forces = mx.family(grade_run.channels, "wheel_force_n", "guidance_")
    assert curve["peak_force_n"] == pytest.approx(float(forces.max()), rel=1e-12)   # the trip's only curve
    assert curve["peak_force_n"] > 1e3 and curve["statement"]


# --------------------------------------------------------------------------- constructed records


def _planned_record(trip: Trip, fs: float = 1000.0):
    t = np.arange(0.0, trip.end_time_s + 1.0, 1.0 / fs)
    x, v, a, _ = trip.sample_array(t)
    return {"time_s": t, "station_m": x, "speed_m_s": v}


def test_leg_times_follow_the_plan_through_the_stops():
    trip = plan_trip(start_station_m=3.0, end_station_m=200.0, stops=[(60.0, 5.0), (120.0, 2.0)], v_max_m_s=10.0,
                     a_max_m_s2=1.6, jerk_m_s3=1.6, start_time_s=0.5)
    ch = _planned_record(trip)
    times = mx.leg_times_s(ch, [3.0, 60.0, 120.0, 200.0])
    cut = (6.0 * mx.STATION_MOVE_M / 1.6) ** (1.0 / 3.0)     # the jerk-limited start covers 1 mm in this time
    # the jerk-limited stop ends v = J tau^2 / 2: below the arrival speed tau before the end, when
    # the distance to go, J tau^3 / 6 = 12 mm, is already inside the arrival distance
    tau = math.sqrt(2.0 * mx.ARRIVE_SPEED_M_S / 1.6)
    assert 1.6 * tau ** 3 / 6.0 < mx.ARRIVE_DISTANCE_M
    for (dep, arr), leg in zip(times, trip.legs):
        assert dep == pytest.approx(leg.start_time_s + cut, abs=2e-3)
        assert arr == pytest.approx(leg.end_time_s - tau, abs=2e-3)
    stalled = {k: v[ch["station_m"] < 100.0] for k, v in ch.items()}          # never reaches 120 m
    assert mx.leg_times_s(stalled, [3.0, 60.0, 120.0, 200.0])[1:] == [(times[1][0], None), (None, None)]


def test_energy_in_and_recovered_split_by_the_sign_of_the_power():
    t = np.arange(1, 2001) * 1e-3
    power = np.where(t <= 1.0, 3.6e6, -1.8e6)           # 1 s motoring at 3.6 MW, 1 s braking at 1.8 MW
    e = mx.trip_energy_j({"time_s": t, "power_w": power, "speed_m_s": np.ones_like(t),
                          "copper_loss_w": np.full_like(t, 1e3), "drag_n": np.full_like(t, 2e3)})
    assert e["in"] == pytest.approx(3.6e6) and e["recovered"] == pytest.approx(1.8e6)
    assert e["net"] == pytest.approx(1.8e6) and e["copper"] == pytest.approx(2e3)
    assert e["eds_drag"] == pytest.approx(4e3) and e["aero"] == 0.0


def test_quasi_static_lateral_of_a_clothoid_entry():
    fs = 500.0
    t = np.arange(0.0, 10.0, 1.0 / fs)
    a = np.clip((t - 3.0) / 2.0, 0.0, 1.0) * 1.2 + 0.3 * np.sin(2 * np.pi * 8.0 * t)   # 0.6 m/s^3 ramp + vibration
    one = np.ones_like(t)
    ch = {"secondary_accel_y_m_s2": a, "secondary_qw": one, "secondary_qx": 0 * t, "secondary_qy": 0 * t,
          "secondary_qz": 0 * t}
    accel, jerk = mx.quasi_static_lateral(ch, fs)
    assert np.nanmax(np.abs(accel)) == pytest.approx(1.2, abs=0.01)      # the 8 Hz vibration averages out
    assert np.nanmax(np.abs(jerk)) == pytest.approx(0.6, abs=0.01)
    tilted = dict(ch, secondary_qw=one * math.cos(0.025), secondary_qx=one * math.sin(0.025))  # rolled 0.05 rad
    assert mx.felt_lateral_accel_m_s2(tilted)[0] == pytest.approx(G * math.sin(0.05), rel=1e-9)


def _circle_pose(prefix, t, radius, omega, turn, roll, inward_m=0.0):
    """World pose channels of a body on a circle (centre on the ``turn`` side: +1 left, -1 right),
    ``inward_m`` inside the track's radius, heading along it, rolled ``roll`` (rad, left side up > 0)."""
    r = radius - inward_m
    psi = turn * omega * t
    x, y = r * np.sin(omega * t), turn * (radius - r * np.cos(omega * t))
    one = np.ones_like(t)
    cp, sp, cr, sr = np.cos(psi / 2), np.sin(psi / 2), math.cos(roll / 2), math.sin(roll / 2)
    return {prefix + "x_m": x, prefix + "y_m": y, prefix + "z_m": 0 * t, prefix + "qw": cp * cr,
            prefix + "qx": cp * sr, prefix + "qy": sp * sr, prefix + "qz": sp * cr * one}


@pytest.mark.parametrize("turn", [1, -1])
def test_curve_lateral_of_a_car_body_rolled_outward_on_a_circle(turn):
    """Constructed: the module on the 100 m circle banked at the 4 deg cant, the car body 0.2 m
    inside it and rolled 0.01 rad outward from the track. Each number is the closed form."""
    p = load_scenario(ROOT / "scenarios" / "grade.toml")
    fs, radius, v, cant, out, inward = 200.0, 100.0, 12.0, 0.0698, 0.01, 0.2
    t = np.arange(0.0, 20.0, 1.0 / fs)
    omega = v / radius
    ch = {"time_s": t, "station_m": v * t, "speed_m_s": np.full_like(t, v)}
    ch.update(_circle_pose("primary_", t, radius, omega, turn, -turn * cant))
    phi_b = cant - out                                       # the car body's bank toward the centre
    ch.update(_circle_pose("secondary_", t, radius, omega, turn, -turn * phi_b, inward))
    a_b = omega ** 2 * (radius - inward)                     # toward the centre, horizontal
    ch["secondary_accel_y_m_s2"] = np.full_like(t, turn * a_b * math.cos(phi_b))   # along its left axis
    curve = CurveSpan(0.0, 240.0, radius, cant, 0.0, 20.0, 220.0)
    c = mx.curve_lateral(p, ch, curve, fs)
    unc = v * v * math.cos(cant) / radius - G * math.sin(cant)
    body = a_b * math.cos(phi_b) - G * math.sin(phi_b)
    assert c["uncompensated_m_s2"] == pytest.approx(unc, rel=1e-12)
    assert c["modules_m_s2"] == [pytest.approx(unc, rel=1e-6)]
    assert c["car_body_m_s2"] == pytest.approx(body, rel=1e-6)
    assert c["car_body_circle_m_s2"] == pytest.approx(body, rel=1e-6)
    assert c["car_body_roll_rad"] == pytest.approx(out, rel=1e-6)
    assert c["flexibility_coefficient"] == pytest.approx(G * out / unc, rel=1e-6)
    # the whole 4 m vehicle and its 1 s window in the arc: 20 + 2 + 6 m to 220 - 8 m
    assert c["samples"] == pytest.approx((212.0 - 28.0) / v * fs, abs=2)


def test_a_module_held_between_both_faces_is_wedged():
    t = np.arange(1, 4001) * 1e-3
    x = 10.0 * t                                          # 0-40 m at 10 m/s, the curve 10-30 m
    inside = (x > 10.0) & (x < 30.0)
    ch = {"time_s": t, "station_m": x,
          "wheel_force_n/guidance_left_front": np.where(inside, 5e3, 0.0),
          "wheel_force_n/guidance_right_rear": np.where(inside & (x > 12.0), 3e3, 0.0),
          "wheel_force_n/guidance_left_rear": 0 * t, "wheel_force_n/guidance_right_front": 0 * t}
    g = mx.curve_guidance(ch, (10.0, 30.0, 25.0, 0.0), 2.0)
    assert g["wedged"] and g["wedged_modules"] == ["primary"]
    assert g["peak_force_n"] == 5e3 and g["peak_wheel"] == "guidance_left_front"
    assert g["both_sides_s"] == pytest.approx(1.8, abs=2e-3) and "wedged" in g["statement"]
    lean = dict(ch, **{"wheel_force_n/guidance_right_rear": 0 * t})
    g = mx.curve_guidance(lean, (10.0, 30.0, 25.0, 0.0), 2.0)
    assert not g["wedged"] and g["loaded_throughout"] == ["guidance_left_front"]
    assert g["wedged_modules"] == [] and "leans on guidance_left_front" in g["statement"]
    # two modules: each loaded on one side only is not a wedge, one held on both sides is
    two = {"time_s": t, "station_m": x}
    for m in ("m0", "m1"):
        for w in ("left_front", "left_rear", "right_front", "right_rear"):
            two[f"wheel_force_n/{m}_guidance_{w}"] = 0 * t
    two["wheel_force_n/m0_guidance_left_front"] = np.where(inside, 5e3, 0.0)
    two["wheel_force_n/m1_guidance_right_rear"] = np.where(inside, 4e3, 0.0)
    assert not mx.curve_guidance(two, (10.0, 30.0, 25.0, 0.0), 6.0)["wedged"]
    two["wheel_force_n/m1_guidance_left_front"] = np.where(inside, 2e3, 0.0)
    g = mx.curve_guidance(two, (10.0, 30.0, 25.0, 0.0), 6.0)
    assert g["wedged_modules"] == ["m1"] and g["peak_wheel"] == "m0_guidance_left_front"


def test_the_trip_plot_is_drawn(grade_run, tmp_path):
    from maglev_mj.trip_plots import trip

    path = trip(grade_run, tmp_path / "trip.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000


def test_the_urban_line_is_the_line_the_issue_asks_for():
    p = load_scenario(ROOT / "scenarios" / "urban_line.toml")
    al = Alignment.from_params(p.track)
    assert p.track.length_m >= 4000.0
    stations = mx.trip_stations(p)
    assert len(stations) >= 3 and all(d > 0 for _, d in stations[1:-1])
    assert float(np.max(np.abs(al.grade_at(np.linspace(0.0, p.track.length_m, 20001))))) == pytest.approx(GRADE)
    tight = min(al.curves(), key=lambda c: c.radius_m)
    assert tight.radius_m == 25.0 and tight.entry_clothoid_m > 0 and tight.cant_rad > 0
    trip = Trip.from_params(p)
    assert [leg.end_station_m for leg in trip.legs] == [s for s, _ in stations[1:]]
    for leg in trip.legs:                                    # at rest at each station, for its dwell
        assert trip.sample(leg.end_time_s + 0.5 * leg.dwell_s)[:2] == pytest.approx((leg.end_station_m, 0.0),
                                                                                    abs=1e-6)
    t = np.linspace(trip.start_time_s, trip.end_time_s, 20001)
    _, v, a, j = trip.sample_array(t)
    assert float(v.max()) == pytest.approx(44.4, rel=1e-9)             # 160 km/h
    assert float(np.abs(a).max()) <= 1.6 + 1e-9 and float(np.abs(j).max()) <= 2.5 + 1e-9
    assert p.sim.duration_s >= trip.end_time_s
