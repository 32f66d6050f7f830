"""The crosswind (maglev_mj/wind.py) and its study, the characteristic wind curve (maglev_mj/wind_study.py).

The law is checked on its own (the gust's shape, the yaw's coefficients, the side force at rest); in the closed
loop, a steady wind on the vehicle at rest is balanced by its guidance (wheels and LSM) to the newton; the engines
agree bit for bit in a gust (tests/test_engines.py's fault sets); and the study's bisection brackets the gust at
which a guidance wheel first touches.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from maglev_mj import metrics as mx
from maglev_mj.params import ScenarioError, load_scenario
from maglev_mj.sim import Simulation
from maglev_mj.wind import WD, side_area_m2, wind_constants, wind_forces, wind_speed_at

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "scenarios" / "baseline.toml"


def _c(**wind):
    return wind_constants(load_scenario(BASELINE, {f"wind.{k}": v for k, v in wind.items()}))


def test_the_gust_rises_holds_and_falls_along_its_1_cos_flanks():
    c = _c(speed_m_s=5.0, gust_peak_m_s=25.0, gust_start_s=2.0, gust_rise_s=1.0, gust_hold_s=0.5)

    def w(c, t):
        return wind_speed_at.py_func(c, np.zeros(1), t, 0.0)

    assert w(c, 0.0) == w(c, 2.0) == 5.0 and w(c, 4.6) == 5.0  # the mean before and after (2 + 1 + 0.5 + 1 = 4.5)
    assert w(c, 2.5) == pytest.approx(15.0, abs=1e-12)  # half way up the flank: the mean + half the gust
    assert w(c, 3.0) == w(c, 3.5) == 25.0  # the hold
    for s in (0.1, 0.3, 0.7, 0.9):  # the fall mirrors the rise
        assert w(c, 2.0 + s) == pytest.approx(w(c, 4.5 - s), abs=1e-12)
    assert w(c, 2.0 + 0.25) == pytest.approx(5.0 + 20.0 * 0.5 * (1 - math.cos(math.pi / 4)), abs=1e-12)
    steady = _c(speed_m_s=-12.0)
    assert steady[WD.on] == 1.0 and w(steady, 3.0) == -12.0
    assert _c()[WD.on] == 0.0  # calm: the plant's branch is off


def test_the_forces_follow_the_relative_winds_yaw():
    p = load_scenario(BASELINE, {"wind.speed_m_s": 10.0})
    c = wind_constants(p)
    q = 0.5 * p.vehicle.air_density_kg_m3 * side_area_m2(p)
    assert side_area_m2(p) == 4.0 * 3.0
    f = wind_forces.py_func
    # at rest the yaw is 90 deg: the full coefficients on w^2
    assert f(c, 0.0, 20.0) == pytest.approx((q * 400 * 1.0, q * 400 * 0.2), rel=1e-12)
    assert f(c, 0.0, -20.0)[0] == pytest.approx(-q * 400, rel=1e-12)  # the side force takes the wind's side
    assert f(c, 0.0, -20.0)[1] > 0  # the lift does not
    # below the saturation (40 deg) linear in the yaw; travelling either way alike
    v, w = 30.0, 10.0
    beta = math.atan2(w, v)
    assert f(c, v, w)[0] == pytest.approx(q * (v * v + w * w) * beta / math.radians(40), rel=1e-12)
    assert f(c, -v, w) == f(c, v, w)
    assert f(c, 10.0, 0.0) == (0.0, 0.0)
    # at a given gust the side force grows with speed (what makes the characteristic wind curve fall)
    assert f(c, 10.0, 10.0)[0] < f(c, 30.0, 10.0)[0] < f(c, 60.0, 10.0)[0]


def test_an_oblique_wind_adds_its_along_track_part_to_the_cars_speed_through_the_air():
    """The relative wind at the wind's angle a: along the track |w| cos a - v, across w sin a. Across the track it is
    the crosswind's to the bit; along it (0, 180 deg) there is no side force; in between the closed form."""
    from maglev_mj.wind import relative_wind

    f, rel = wind_forces.py_func, relative_wind.py_func
    across = _c(speed_m_s=10.0)
    p = load_scenario(BASELINE, {"wind.speed_m_s": 10.0})
    q = 0.5 * p.vehicle.air_density_kg_m3 * side_area_m2(p)
    for v, w in ((0.0, 20.0), (30.0, 10.0), (-30.0, 10.0), (12.0, -7.0)):  # the law before the angle, literally
        beta = math.atan2(abs(w), abs(v))
        side = q * (v * v + w * w) * min(beta / math.radians(40), 1.0)
        assert f(across, v, w) == ((side if w > 0 else -side), side * 0.2)
    assert rel(across, 10.0, 7.0) == (-10.0, 7.0)
    head, tail = _c(speed_m_s=10.0, angle_deg=180.0), _c(speed_m_s=10.0, angle_deg=0.0)
    assert rel(head, 10.0, 10.0) == pytest.approx((-20.0, 0.0), abs=1e-12) and f(head, 10.0, 10.0)[0] == 0.0
    assert rel(tail, 10.0, 10.0) == pytest.approx((0.0, 0.0), abs=1e-12)  # the car runs with the air
    oblique = _c(speed_m_s=10.0, angle_deg=120.0)
    v, w = 20.0, -8.0  # toward -n, from ahead: along -8 cos 60 - 20 = -24, across -8 sin 60
    a_t, a_n = -20.0 - 8.0 * 0.5, -8.0 * math.sin(math.radians(60))
    assert rel(oblique, v, w) == pytest.approx((a_t, a_n), rel=1e-12)
    beta = math.atan2(abs(a_n), abs(a_t))
    assert f(oblique, v, w)[0] == pytest.approx(-q * (a_t ** 2 + a_n ** 2) * beta / math.radians(40), rel=1e-12)


def test_at_speed_the_worst_wind_angle_has_a_head_component():
    """Below the saturation yaw the side force is q V^2 beta / beta_s, about q w sin a (v - w cos a) / beta_s at small
    yaw: largest where v cos a = w cos 2a, at a = 90 deg + asin(w / v) to first order: 99.2 deg for a 7 m/s wind on the
    full-size car at 44 m/s (the whole law: 98.2), 1.2 % above the side force across the track (``maglev wind
    --angles`` finds the curve's worst angle there, docs/guide/wind.md)."""
    from maglev_mj.wind import wind_angle_cos_sin

    p = load_scenario(ROOT / "scenarios" / "full_size.toml", {"wind.speed_m_s": 7.0})
    c = wind_constants(p)
    assert np.array_equal(wind_constants(p.replace({"wind.angle_deg": 120.0}))[[WD.cos_angle, WD.sin_angle]],
                          wind_angle_cos_sin(120.0))
    angles = np.arange(60.0, 150.0, 0.05)
    side = []
    for a in angles:  # the constants at each angle: only its cosine and sine change
        c[WD.cos_angle], c[WD.sin_angle] = wind_angle_cos_sin(float(a))
        side.append(wind_forces.py_func(c, 44.0, 7.0)[0])
    side = np.array(side)
    worst = angles[np.argmax(side)]
    assert worst == pytest.approx(90.0 + math.degrees(math.asin(7.0 / 44.0)), abs=1.5)
    assert 95.0 < worst < 100.0
    across = wind_forces.py_func(wind_constants(p), 44.0, 7.0)[0]  # the scenario's: 90 deg
    assert side.max() / across == pytest.approx(1.012, abs=0.003)


def test_the_drag_takes_the_winds_along_track_part():
    """At 6 m/s in a 10 m/s head wind the car body's drag is 1/2 rho Cd A (6 + 10)^2; in a tail wind faster than the
    car it pushes the car on (the drag against the travel below 0); across the track the calm drag."""
    from conftest import make_harness

    for angle, u in ((180.0, 16.0), (0.0, -4.0), (90.0, 6.0), (120.0, 11.0)):
        h = make_harness({"profile.start_station_m": 20.0, "wind.speed_m_s": 10.0, "wind.angle_deg": angle})
        h.set_speed(6.0)
        mujoco.mj_forward(h.model, h.data)
        h.plant.set_time(0.0)
        st = h.plant.apply(h.data, 0.0, 0.0)
        k = h.plant.aero_n_s2_m2
        assert st.centre_speed_m_s == pytest.approx(6.0, rel=1e-9)
        assert st.aero_drag_n == pytest.approx(k * u * abs(u), rel=1e-9), angle
        body = h.plant.wrench[h.plant.secondary_id]  # on the car body, against +x (the track's +t here) if u > 0
        assert body[0] == pytest.approx(-k * u * abs(u), rel=1e-6) if angle in (0.0, 180.0) else True


def test_the_turbulence_has_its_spectrum_its_variance_and_its_seed():
    from scipy.signal import welch

    from maglev_mj.wind import TURBULENCE_DT_S, turbulence, turbulence_band_fraction, von_karman_psd

    p = load_scenario(BASELINE, {"wind.speed_m_s": 10.0, "wind.turbulence_intensity": 0.15, "sim.duration_s": 600.0})
    sigma = 0.15 * 10.0
    x = turbulence(p, 6000.0)  # 600 s at a fixed point: the field carried 6 km past it, a sample every 0.1 m
    assert len(x) == 65536 >= 6000.0 / (10.0 * TURBULENCE_DT_S)  # a power of two, periodic
    frac = turbulence_band_fraction(p, 6000.0)
    assert 0.97 < frac < 1.0  # the record's band holds all but the longest periods' share
    # the amplitudes are the spectrum's, only the phases random: the record's variance is the band's to a few %
    assert np.std(x) == pytest.approx(sigma * math.sqrt(frac), rel=0.03)
    f, s = welch(x, fs=1.0 / TURBULENCE_DT_S, nperseg=8192)
    band = (f > 0.02) & (f < 5.0)
    ratio = s[band] / von_karman_psd(f[band], sigma, 70.0, 10.0)
    assert math.exp(np.mean(np.log(ratio))) == pytest.approx(1.0, abs=0.1)  # Welch's estimate, averaged over the band
    assert np.array_equal(turbulence(p, 6000.0), x)  # the same seed, the same wind
    other = turbulence(p.replace({"wind.seed": 1}), 6000.0)
    assert not np.allclose(other, x) and np.std(other) == pytest.approx(np.std(x), rel=0.05)
    with pytest.raises(ScenarioError, match="wind.turbulence_intensity"):
        load_scenario(BASELINE, {"wind.turbulence_intensity": 0.1})  # a fraction of no mean wind


def test_a_moving_car_meets_the_frozen_turbulence_at_its_relative_speed():
    """At 30 m/s in a 10 m/s wind the car's path through the field runs at sqrt(30^2 + 10^2) = 31.6 m/s: the wind it
    meets has the von Karman spectrum of that speed (the eddies pass 3.2 times as fast as at a fixed point), with the
    same variance; at rest it is the fixed point's record."""
    from scipy.signal import welch

    from maglev_mj.wind import TURBULENCE_DT_S, WP, turbulence_table, von_karman_psd, wind_path_step

    p = load_scenario(BASELINE, {"wind.speed_m_s": 10.0, "wind.turbulence_intensity": 0.15, "sim.duration_s": 600.0})
    c, table = wind_constants(p), turbulence_table(p)
    step, speed_at = wind_path_step.py_func, wind_speed_at.py_func
    dt, n = 0.01, 60000
    seen = {}
    for v in (0.0, 30.0):
        path = np.zeros(len(WP))
        seen[v] = np.array([speed_at(c, table, k * dt, step(c, path, 5.0 + v * k * dt, k * dt)) for k in range(n)])
        assert path[WP.path_m] == pytest.approx(math.hypot(v, 10.0) * (n - 1) * dt, rel=1e-9)
    np.testing.assert_allclose(seen[0.0] - 10.0, table[:n], atol=1e-6)  # at rest: the record, sample by sample (the
    # path summed period by period: its rounding)
    sigma = 0.15 * 10.0
    f, s = welch(seen[30.0] - 10.0, fs=1.0 / dt, nperseg=8192)
    band = (f > 0.05) & (f < 10.0)
    ratio = s[band] / von_karman_psd(f[band], sigma, 70.0, math.hypot(30.0, 10.0))
    assert math.exp(np.mean(np.log(ratio))) == pytest.approx(1.0, abs=0.12)
    at_rest = s[band] / von_karman_psd(f[band], sigma, 70.0, 10.0)  # the fixed point's spectrum does not fit it
    assert math.exp(np.mean(np.log(at_rest))) > 1.5
    assert TURBULENCE_DT_S == dt


def test_a_turbulent_wind_roughens_the_lateral_ride():
    """The full-size car's 900 m trip at 30 m/s (scenarios/crosswind.toml, its gust off) in a 10 m/s crosswind,
    steady and with 20 % turbulence: the turbulence's side force shakes the car body sideways, ISO 2631's lateral
    a_w up more than twofold (measured 0.015 -> 0.070 m/s^2); the steady wind alone loads it, it does not shake it."""
    from maglev_mj.sim import run_scenario
    from maglev_mj.wind import TURBULENCE_DT_S, turbulence_table

    out = {}
    for ti in (0.0, 0.2):
        p = load_scenario("crosswind", {"wind.gust_peak_m_s": 0.0, "wind.speed_m_s": 10.0,
                                        "wind.turbulence_intensity": ti})
        r = run_scenario(p)
        assert r.summary["trip_completed"], r.summary.get("trip_reason")
        t, w = np.asarray(r.channels["time_s"]), np.asarray(r.channels["wind_speed_m_s"])
        out[ti] = r.summary["ride_comfort_awy_m_s2"]
        # the wind the car met is the mean and the generated record at its path through the frozen field, the
        # polyline of (station, 10 m/s x time) (linear between the record's samples; the row's time and station are
        # its period's end, a period after the wind was taken: 6 mm of path at 31.6 m/s)
        table = turbulence_table(p) if ti else np.zeros(2)
        x = np.asarray(r.channels["station_m"])
        path = 10.0 * t[0] + np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), 10.0 * np.diff(t)))])
        want = 10.0 + (np.interp(path, np.arange(len(table)) * 10.0 * TURBULENCE_DT_S, table) if ti else 0.0)
        np.testing.assert_allclose(w, want, atol=0.02)
        assert (np.std(w) > 1.0) if ti else np.all(w == 10.0)
    assert out[0.2] > 2.0 * out[0.0], out


def test_a_wind_on_the_vehicle_at_rest_is_carried_by_its_guidance_and_rolls_it_to_the_lee():
    """On its start-off wheels at rest (the profile's start delay), a crosswind toward +n built up over 2 s (slowly
    against the ~1.5 Hz sway, whose magnetic guidance has no damping) and held: the LSM's guidance carries the side
    force 1/2 rho A w^2 C_y, the lift is in the vertical balance, and the car rolls onto its lee (left) wheels."""
    p = load_scenario(BASELINE, {"sim.duration_s": 4.0, "profile.start_delay_s": 8.0, "wind.gust_peak_m_s": 20.0,
                                 "wind.gust_rise_s": 2.0, "wind.gust_hold_s": 2.0})
    ch, ok, why = Simulation(p).run()
    assert ok, why
    side = 0.5 * 1.225 * 12.0 * 400.0
    hold = ch["time_s"] > 2.5
    assert np.allclose(ch["wind_side_force_n"][hold], side, rtol=1e-9)
    assert np.allclose(ch["wind_lift_n"][hold], 0.2 * side, rtol=1e-9)
    assert np.mean(ch["lateral_mean_m"][hold]) > 2e-3  # pushed toward +n, not onto the guidance wheels
    assert not any(np.any(ch[k] > 0) for k in ch if k.startswith("wheel_force_n/guidance_"))
    # the lateral balance along n: the wind and the LSM's guidance, to 2 % of the wind (the residual sway)
    assert -np.mean(ch["guidance_n"][hold]) == pytest.approx(side, rel=0.02)
    # the vertical balance: wheels, the LSM's lift and the wind's lift carry the weight, to 0.2 % of the lift
    start = [k for k in ch if k.startswith("wheel_force_n/start_off_")]
    up = (sum(ch[k][hold] for k in start) + ch["lift_lsm_passive_n"][hold] + ch["lift_lsm_active_n"][hold]
          + ch["lift_eds_n"][hold] + ch["wind_lift_n"][hold])
    assert np.mean(up) == pytest.approx(p.vehicle.weight_n, abs=0.2 * 0.2 * side)
    lee = sum(np.mean(ch[f"wheel_force_n/start_off_left_{e}"][hold]) for e in ("front", "rear"))
    windward = sum(np.mean(ch[f"wheel_force_n/start_off_right_{e}"][hold]) for e in ("front", "rear"))
    assert lee > 1.2 * windward


def test_the_centre_of_pressure_ahead_yaws_the_car():
    """Ahead of the centre of mass, a crosswind toward +n at cruise turns the nose toward +n: the front guidance
    offset grows beyond the rear's."""
    out = {}
    for ahead in (0.0, 1.5):
        p = load_scenario(BASELINE, {"sim.duration_s": 7.5, "wind.speed_m_s": 8.0,
                                     "wind.pressure_centre_ahead_m": ahead})
        ch, ok, why = Simulation(p).run()
        assert ok, why
        late = ch["time_s"] > 7.0
        front = np.mean(ch["lateral_m/left_0"][late] + ch["lateral_m/right_0"][late]) / 2
        rear = np.mean(ch["lateral_m/left_1"][late] + ch["lateral_m/right_1"][late]) / 2
        out[ahead] = front - rear
    assert out[1.5] > out[0.0] + 2e-4  # the yaw moment (1.5 m x the side force) turns it


def test_wind_metrics_and_the_limit_against_the_calm_run(monkeypatch):
    from synthetic import synthetic_channels

    monkeypatch.setattr(mx, "WIND_SETTLE_S", 0.5)  # the window within the synthetic record's 2 s

    p = load_scenario(BASELINE, {"wind.gust_peak_m_s": 20.0, "wind.gust_start_s": 0.2, "wind.gust_rise_s": 0.25,
                                 "wind.gust_hold_s": 0.0})
    t0, t1 = mx.wind_gust_window_s(p)
    assert (t0, t1) == (0.2, pytest.approx(0.2 + 0.5 + mx.WIND_SETTLE_S))
    ch = synthetic_channels(p)
    t = np.asarray(ch["time_s"])
    assert t[-1] > t1 + 0.2  # the synthetic record outlasts the window
    calm = mx.wind_metrics(p, ch)
    w = "wheel_force_n/guidance_right_front"
    assert np.all(ch[w] == 0.0)

    def with_contact(lo, hi):
        out = dict(ch)
        out[w] = np.where((t > lo) & (t < hi), 500.0, 0.0)
        return mx.wind_metrics(p, out)

    m = with_contact(0.5, 0.6)
    assert m["wind_wheel_contact_s"]["guidance_right_front"] == pytest.approx(0.1, abs=2e-3)
    assert m["wind_max_guidance_wheel_force_n"] == 500.0 and m["wind_guidance_contact_s"] == pytest.approx(0.1, abs=2e-3)
    assert mx.wind_exceeds(calm, calm) is None
    assert "guidance_right_front" in mx.wind_exceeds(m, calm)
    assert mx.wind_exceeds(m, calm, wheel_force_limit_n=1000.0) is None  # below the load limit
    assert "500 N" in mx.wind_exceeds(m, calm, wheel_force_limit_n=400.0)
    assert mx.wind_exceeds(with_contact(t1 + 0.05, t1 + 0.15), calm) is None  # after the window: not the gust's
    assert mx.wind_exceeds(with_contact(0.5, 0.5 + 0.0015), calm) is None  # one sample's jitter is no contact
    assert mx.wind_metrics(load_scenario(BASELINE), ch) == {}  # calm scenario: no keys


def test_a_moving_car_meets_an_oblique_winds_frozen_turbulence_at_its_speed_through_the_air():
    """The field moves with the mean wind at its angle: a car at 30 m/s in a 10 m/s wind at 120 deg (a head
    component) runs through it at sqrt((30 + 10 cos 60)^2 + (10 sin 60)^2) = 36.1 m/s, at 60 deg at 26.5 m/s."""
    from maglev_mj.wind import WP, turbulence_path_m, wind_path_step

    for angle, expect in ((120.0, math.hypot(35.0, 10 * math.sin(math.radians(60)))),
                          (60.0, math.hypot(25.0, 10 * math.sin(math.radians(60))))):
        p = load_scenario(BASELINE, {"wind.speed_m_s": 10.0, "wind.turbulence_intensity": 0.15,
                                     "wind.angle_deg": angle, "sim.duration_s": 20.0})
        c, path = wind_constants(p), np.zeros(len(WP))
        for k in range(2001):
            wind_path_step.py_func(c, path, 5.0 + 30.0 * k * 0.01, k * 0.01)
        assert path[WP.path_m] == pytest.approx(expect * 20.0, rel=1e-9), angle
    # the record is long enough for the fastest of them, the head wind's: (10 + 10 cos 60) along, 10 sin 60 across
    assert turbulence_path_m(p.replace({"wind.angle_deg": 120.0})) == pytest.approx(
        20.0 * math.hypot(10.0 + 5.0, 10 * math.sin(math.radians(60))))


def test_a_head_wind_costs_the_trip_its_drag_and_the_energy_still_closes():
    """The baseline in a 10 m/s head wind along the track (180 deg): no side force; the aerodynamic drag is the
    car's speed through the air's, and the trip's energy closes with it as well as calm."""
    runs = {}
    for name, more in (("calm", {}), ("head", {"wind.speed_m_s": 10.0, "wind.angle_deg": 180.0})):
        p = load_scenario(BASELINE, {"vehicle.drag_coefficient": 1.0, **more})
        sim = Simulation(p)
        ch, completed, reason = sim.run()
        assert completed, reason
        runs[name] = (p, ch)
    p, ch = runs["head"]
    k = 0.5 * p.vehicle.air_density_kg_m3 * p.vehicle.drag_coefficient * p.vehicle.aero_area_m2
    v = ch["speed_m_s"]
    # against the car's own motion, as drag_n: at rest (v a hair below 0) the head wind's push reads negative
    expected = k * (v + 10.0) * np.abs(v + 10.0) * np.where(v >= 0.0, 1.0, -1.0)
    np.testing.assert_allclose(ch["aero_drag_n"], expected, rtol=1e-6, atol=1e-6)
    assert np.all(ch["wind_side_force_n"] == 0.0)
    e_head, e_calm = mx.trip_energy_j(ch), mx.trip_energy_j(runs["calm"][1])
    assert e_head["aero"] > 1.5 * e_calm["aero"] > 0  # (v + 10)^2 against v^2 at up to 10 m/s
    for name, (q, c) in runs.items():
        assert abs(mx.energy_closure(q, c)["relative"]) < 1e-3, name


def test_the_study_brackets_the_gust_that_first_brings_a_wheel_on(tmp_path):
    from maglev_mj.wind_study import COLUMNS, run_wind_study, speed_params, write_study

    p = load_scenario(BASELINE)
    base = speed_params(p, 6.0)
    assert base.track.elements[0].type == "straight" and base.profile.v_max_m_s == 6.0
    rows = run_wind_study(p, [6.0], tmp_path, max_gust_m_s=40.0, tolerance_m_s=5.0, workers=0)
    write_study(rows, p, tmp_path)
    (row,) = rows
    assert row["criterion"] == "contact" and "guidance_right" in row["limit"], row
    lo, hi = row["cwc_gust_m_s"], row["exceeded_gust_m_s"]
    assert 0 < lo < hi <= lo + 5.0 and hi < 40.0
    assert row["yaw_deg"] == pytest.approx(math.degrees(math.atan2(lo, 6.0)))
    assert row["max_guidance_wheel_force_n"] == 0.0 and row["max_lateral_m"] > 5 * row["calm_max_lateral_m"]
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "wind.parquet").to_pylist()
    assert list(table[0])[: len(COLUMNS)] == list(COLUMNS)
    assert (tmp_path / "wind.png").stat().st_size > 10_000
    cases = sorted((tmp_path / "cases").glob("*.json"))
    assert len(cases) == row["runs"]
    stamps = [c.stat().st_mtime_ns for c in cases]
    assert run_wind_study(p, [6.0], tmp_path, max_gust_m_s=40.0, tolerance_m_s=5.0, workers=0) == rows  # reused
    assert [c.stat().st_mtime_ns for c in cases] == stamps
    assert json.loads(cases[0].read_text())["metrics"]["wind_wheel_contact_s"]
    # over wind angles: across the track the same row (its runs reused), at 150 deg (a head component) a row of its
    # own, and the worst of them at the speed
    from maglev_mj.wind_study import worst_angles

    both = run_wind_study(p, [6.0], tmp_path, max_gust_m_s=40.0, tolerance_m_s=5.0, angles_deg=[90.0, 150.0],
                          workers=0)
    assert [r["angle_deg"] for r in both] == [90.0, 150.0] and both[0] == row
    head = both[1]
    w = head["cwc_gust_m_s"]
    assert w > 0 and head["yaw_deg"] == pytest.approx(math.degrees(math.atan2(w * 0.5, w * math.cos(
        math.radians(30)) + 6.0)))  # the relative wind: across w sin 150, along -(w cos 30 + 6)
    assert worst_angles(both) == [min(both, key=lambda r: r["cwc_gust_m_s"])]
    write_study(both, p, tmp_path)
    assert (tmp_path / "wind.png").stat().st_size > 10_000
    assert [r["angle_deg"] for r in pq.read_table(tmp_path / "wind.parquet").to_pylist()] == [90.0, 150.0]


def test_in_a_curve_the_gust_meets_the_vehicle_in_the_arc_and_the_wind_toward_its_outside_is_the_lower():
    """The test vehicle at 6 m/s in a 200 m left-hand curve (0.18 m/s^2 uncompensated, pushing it toward the curve's
    outside, -n): it is in the arc through the lead and the whole gust window, and a gust toward the outside adds to
    the curving, so its limit is lower than a gust toward the inside's, and the row's curve is that lower one. In the
    50 m curve the chassis' chord already puts its guidance wheels on the beam in calm: the contact criterion has
    nothing to judge and says so; the load criterion does judge."""
    from maglev_mj.control.profile import Profile
    from maglev_mj.track import Alignment
    from maglev_mj.wind_study import CURVE_LEAD_S, speed_case, speed_params

    p = load_scenario(BASELINE)
    base = speed_params(p, 6.0, radius_m=200.0, cant_rad=0.02)
    assert [e.type for e in base.track.elements] == ["straight", "clothoid", "arc", "clothoid", "straight"]
    arc = base.track.elements[2]
    assert (arc.radius_m, arc.turn, arc.cant_rad) == (200.0, "left", 0.02)
    prof = Profile.from_params(base)
    t0, t1 = base.wind.gust_start_s - CURVE_LEAD_S, base.sim.duration_s
    (curve,) = Alignment.from_params(base.track).curves()
    assert curve.radius_m == pytest.approx(200.0)
    half = base.vehicle.length_m / 2
    for t in np.linspace(t0, t1, 20):  # front and rear of the car inside the arc (not its clothoids)
        s = float(prof.sample(t)[0])
        assert curve.arc_from_m <= s - half and s + half <= curve.arc_to_m, t
    row = speed_case(p, 6.0, radius_m=200.0, max_gust_m_s=32.0, tolerance_m_s=8.0)
    out, inward = row["cwc_outward_gust_m_s"], row["cwc_inward_gust_m_s"]
    assert out < inward and row["cwc_gust_m_s"] == out and row["limit"].startswith("outward: "), row
    assert row["exceeded_outward_gust_m_s"] <= out + 8.0 and row["runs"] > 4
    tight = speed_case(p, 6.0, radius_m=50.0, max_gust_m_s=32.0, tolerance_m_s=16.0)
    assert tight["cwc_gust_m_s"] is None and "calm run already on guidance_left" in tight["limit"], tight
    assert tight["runs"] == 1
    loaded = speed_case(p, 6.0, radius_m=50.0, max_gust_m_s=32.0, tolerance_m_s=8.0, wheel_force_limit_n=2000.0)
    assert loaded["cwc_outward_gust_m_s"] < loaded["cwc_inward_gust_m_s"], loaded


def test_bad_wind_input_is_one_line_exit_2(tmp_path, capsys):
    from maglev_mj.cli import main

    for args, match in ((["baseline", "--speeds", "0"], "--speeds"),
                        (["baseline", "--speeds", "5", "--max-gust", "0"], "--max-gust"),
                        (["baseline", "--speeds", "5", "--tolerance", "-1"], "--tolerance"),
                        (["baseline", "--speeds", "5", "--wheel-force-limit", "-3"], "--wheel-force-limit"),
                        (["baseline", "--speeds", "5", "--set", "wind.speed_m_s=50"], "--max-gust"),
                        (["urban_line_train", "--speeds", "20"], "train.cars"),
                        (["urban_line", "--speeds", "20"], "route"),
                        (["baseline", "--speeds", "5", "--radius", "-5"], "--radius"),
                        (["baseline", "--speeds", "5", "--cant", "0.05"], "--cant"),
                        (["baseline", "--speeds", "5", "--set", "wind.pressure_centre_ahead_m=3"],
                         "wind.pressure_centre_ahead_m"),
                        (["baseline", "--speeds", "5", "--angles", "90,200"], "--angles"),
                        (["baseline", "--speeds", "5", "--angles", "90,x"], "--angles"),
                        (["baseline", "--speeds", "5", "--angles", "90,90"], "--angles"),
                        (["baseline", "--speeds", "5", "--set", "wind.angle_deg=190"], "wind.angle_deg")):
        assert main(["wind", *args, "--out", str(tmp_path / "x")]) == 2, args
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and match in err, (args, err)
    with pytest.raises(ScenarioError, match="wind.gust_rise_s"):
        load_scenario(BASELINE, {"wind.gust_rise_s": 0.0})
