"""Guideway irregularity generator: PSD, determinism, span effects, independence."""

import dataclasses
from pathlib import Path
import math

import numpy as np
import pytest
from scipy import integrate, signal

from maglev_mj.params import IrregularityParams, load_scenario
from maglev_mj.irregularity import (
    SIDES,
    generate,
    psd_m2_per_cycle_m,
    psd_m2_per_rad_m,
    span_profile,
)

NO_SPANS = dict(camber_m=0.0, static_deflection_m=0.0, joint_step_m=0.0, lateral_joint_step_m=0.0)
SEEDS = range(8)


def random_only(**kw):
    return IrregularityParams(**{**NO_SPANS, **kw})


def welch_mean(ip, direction, length_m=4000.0):
    """Welch PSD (per cycle/m) averaged over SEEDS and both sides."""
    estimates = []
    for seed in SEEDS:
        g = generate(dataclasses.replace(ip, seed=seed), length_m)
        rows = g.random_vertical_m if direction == "vertical" else g.random_lateral_m
        for row in rows:
            n, psd = signal.welch(row, fs=1.0 / ip.sample_spacing_m, nperseg=2 ** 14)
            estimates.append(psd)
    return n, np.mean(estimates, axis=0)


CASES = [dict(spectrum="german_low"), dict(spectrum="german_high"), dict(spectrum="fra", fra_class=1),
         dict(spectrum="fra", fra_class=6), dict(spectrum="maglev_power"),
         dict(spectrum="maglev_power", power_exponent=3.0, wavelength_min_m=1.0, wavelength_max_m=30.0)]


@pytest.mark.parametrize("direction", ["vertical", "lateral"])
@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(str(v) for v in c.values()))
def test_welch_psd_matches_target_within_1p5_db_over_the_band(case, direction):
    # the band [wavelength_min, wavelength_max], less the Welch bin next to each sharp edge
    # (bin width 1/409.6 m): 1.02 wavelength_min to wavelength_max / 1.1
    ip = random_only(**case)
    n, psd = welch_mean(ip, direction)
    band = (n >= 1.1 / ip.wavelength_max_m) & (n <= 1.0 / (1.02 * ip.wavelength_min_m))
    assert band.sum() > 300
    err_db = 10.0 * np.log10(psd[band] / psd_m2_per_cycle_m(n[band], ip, direction=direction))
    assert np.max(np.abs(err_db)) < 1.5
    # and nothing outside it: 20 dB down at wavelengths 20 % shorter than the band
    out = n > 1.2 / ip.wavelength_min_m
    assert np.all(psd[out] < 0.01 * psd_m2_per_cycle_m(n[out], ip, direction=direction))


@pytest.mark.parametrize("spectrum", ["german_low", "fra", "maglev_power"])
def test_variance_is_the_integral_of_the_psd_over_the_band(spectrum):
    ip = random_only(spectrum=spectrum)
    lo, hi = 2 * math.pi / ip.wavelength_max_m, 2 * math.pi / ip.wavelength_min_m
    expected, _ = integrate.quad(lambda w: psd_m2_per_rad_m(w, ip, direction="vertical"), lo, hi, limit=200)
    var = np.mean([np.var(generate(dataclasses.replace(ip, seed=s), 4000.0).random_vertical_m)
                   for s in SEEDS])
    assert var == pytest.approx(expected, rel=0.05)


def test_psd_units_and_conversion():
    ip = random_only(spectrum="german_low")
    # by hand: A_v Omega_c^2 / ((1 + Omega_r^2)(1 + Omega_c^2)) at 1 rad/m, m^2/(rad/m)
    assert psd_m2_per_rad_m(1.0, ip, direction="vertical") == pytest.approx(1.63126e-7, rel=1e-5)
    ip6 = random_only(spectrum="fra", fra_class=6)
    # k A_v Omega_c^2 / (1 (1 + Omega_c^2)), A_v = 0.0339 cm^2 rad/m
    assert psd_m2_per_rad_m(1.0, ip6, direction="vertical") == pytest.approx(3.42976e-7, rel=1e-5)
    n = np.array([0.05, 0.3, 1.2])
    assert psd_m2_per_cycle_m(n, ip, direction="lateral") == pytest.approx(
        2 * math.pi * psd_m2_per_rad_m(2 * math.pi * n, ip, direction="lateral"))
    per_rad, _ = integrate.quad(lambda w: psd_m2_per_rad_m(w, ip, direction="vertical"), 0.2, 5.0)
    per_cycle, _ = integrate.quad(lambda f: psd_m2_per_cycle_m(f, ip, direction="vertical"),
                                  0.2 / (2 * math.pi), 5.0 / (2 * math.pi))
    assert per_cycle == pytest.approx(per_rad, rel=1e-9)  # the same variance either way
    maglev = random_only(spectrum="maglev_power", power_s0_vertical_m2_per_rad_m=2e-6)
    assert psd_m2_per_rad_m(0.5, maglev, direction="vertical") == pytest.approx(2e-6 / 0.25)
    assert np.all(psd_m2_per_rad_m(n, random_only(spectrum="none"), direction="vertical") == 0.0)


def test_seeded_and_deterministic():
    ip = IrregularityParams(seed=3)
    a, b = generate(ip, 120.0), generate(ip, 120.0)
    assert np.array_equal(a.random_vertical_m, b.random_vertical_m)
    assert np.array_equal(a.random_lateral_m, b.random_lateral_m)
    c = generate(dataclasses.replace(ip, seed=4), 120.0)
    assert not np.allclose(a.random_vertical_m, c.random_vertical_m)
    assert a.station_m[0] == 0.0 and a.station_m[-1] >= 120.0
    assert a.random_vertical_m.shape == a.random_lateral_m.shape == (2, len(a.station_m))


def pooled_correlation(pairs):
    a = np.concatenate([x for x, _ in pairs])
    b = np.concatenate([y for _, y in pairs])
    return float(np.sum(a * b) / math.sqrt(np.sum(a * a) * np.sum(b * b)))


@pytest.mark.parametrize("rho", [0.0, 0.8])
def test_vertical_lateral_independent_and_side_correlation(rho):
    ip = random_only(side_correlation=rho)
    guideways = [generate(dataclasses.replace(ip, seed=s), 2000.0) for s in range(16)]
    for side in range(2):
        vl = [(g.random_vertical_m[side], g.random_lateral_m[side]) for g in guideways]
        assert abs(pooled_correlation(vl)) < 0.05
    for rows in ("random_vertical_m", "random_lateral_m"):
        lr = [(getattr(g, rows)[0], getattr(g, rows)[1]) for g in guideways]
        assert pooled_correlation(lr) == pytest.approx(rho, abs=0.05)


def test_span_camber_amplitude_and_period_exact():
    ip = IrregularityParams(spectrum="none", camber_m=0.003, static_deflection_m=0.001, joint_step_m=0.0,
                            lateral_joint_step_m=0.0, span_length_m=15.0)
    mid = (np.arange(8) + 0.5) * 15.0
    v, lat = span_profile(mid, ip)
    assert v == pytest.approx(np.full(8, 0.002), abs=1e-15)  # camber up less sag down
    s = np.linspace(0.0, 15.0, 3001)
    v1, _ = span_profile(s, ip)
    v2, _ = span_profile(s + 45.0, ip)
    assert np.max(v1) == pytest.approx(0.002, abs=1e-15) and np.max(np.abs(v1 - v2)) < 1e-15
    assert span_profile(np.array([0.0, 15.0, 30.0]), ip)[0] == pytest.approx(0.0, abs=1e-15)
    assert np.all(lat == 0.0)
    sag = dataclasses.replace(ip, camber_m=0.0)
    assert span_profile(7.5, sag)[0] == pytest.approx(-0.001)


def test_joint_steps_exact_and_alternating():
    ip = IrregularityParams(spectrum="none", camber_m=0.0, static_deflection_m=0.0, joint_step_m=0.0005,
                            lateral_joint_step_m=0.0003, span_length_m=15.0)
    joints = np.arange(1, 6) * 15.0
    before_v, before_l = span_profile(joints - 1e-9, ip)
    after_v, after_l = span_profile(joints + 1e-9, ip)
    step_v, step_l = after_v - before_v, after_l - before_l
    assert np.abs(step_v) == pytest.approx(np.full(5, 0.0005), abs=1e-15)
    assert np.abs(step_l) == pytest.approx(np.full(5, 0.0003), abs=1e-15)
    assert np.all(step_v[:-1] * step_v[1:] < 0)  # alternately down and up


def test_at_adds_span_to_interpolated_random_part_on_both_sides():
    ip = IrregularityParams(seed=1, camber_m=0.002, joint_step_m=0.0004)
    g = generate(ip, 120.0)
    v, lat = g.at(g.station_m[::7])
    span_v, span_l = span_profile(g.station_m[::7], ip)
    assert v.shape == lat.shape == (len(SIDES), len(g.station_m[::7]))
    assert v == pytest.approx(g.random_vertical_m[:, ::7] + span_v, abs=1e-15)
    assert lat == pytest.approx(g.random_lateral_m[:, ::7] + span_l, abs=1e-15)
    grid = np.array([[10.0, 10.5], [60.0, 61.0]])
    assert g.at(grid)[0].shape == (2, 2, 2)


@pytest.mark.parametrize("bad,key", [
    (dict(wavelength_min_m=60.0), "wavelength_min_m"),
    (dict(sample_spacing_m=0.2), "sample_spacing_m"),
    (dict(spectrum="pink"), "spectrum"),
    (dict(fra_class=7), "fra_class"),
    (dict(side_correlation=1.5), "side_correlation"),
])
def test_bad_parameters_name_the_key(bad, key):
    with pytest.raises(ValueError, match=key):
        generate(IrregularityParams(**bad), 100.0)


def test_every_field_documented_with_its_unit():
    for f in dataclasses.fields(IrregularityParams):
        assert f.metadata["doc"]
        if isinstance(f.default, float) and f.name not in ("power_exponent", "side_correlation"):
            assert f.name.endswith(("_m", "_m2_per_rad_m")), f.name


# --------------------------------------------------------------------------- the plant sees it

IRREGULAR = Path(__file__).resolve().parent.parent / "scenarios" / "irregular.toml"
BASELINE = IRREGULAR.with_name("baseline.toml")


def _sensed(params, speed_m_s=0.0):
    """A plant of ``params`` sensing the model's initial pose (vehicle at its start station) at a speed."""
    import mujoco

    from maglev_mj.model import build_model
    from maglev_mj.plant import Plant

    model = build_model(params)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    data.qvel[0] = speed_m_s  # along the straight (world x)
    plant = Plant(model, params)
    plant.sense(data)
    return plant


def test_plant_points_see_their_sides_surface_at_their_station():
    on = load_scenario(IRREGULAR, {"track.irregularity.joint_step_m": 0.0, "track.irregularity.camber_m": 0.004})
    off = load_scenario(IRREGULAR, {"track.irregularity.enabled": False})
    flat, rough = _sensed(off, 10.0), _sensed(on, 10.0)
    assert np.array_equal(flat.irr_table, np.zeros((4, 0)))  # off: no table, the perfect guideway
    profile = generate(on.track.irregularity, flat.alignment.length_m)
    s, left = flat.geo[:, 0], flat.geo[:, 1] >= 0.0
    assert np.array_equal(rough.geo[:, 0], s)  # stations untouched
    v, lat = profile.at(s)
    side = np.where(left, 0, 1)
    dv, dl = v[side, np.arange(len(s))], lat[side, np.arange(len(s))]
    assert np.all(np.abs(dv) > 1e-5) and np.ptp(dv) > 1e-4  # a real offset, different at every point
    # the surface moved up by dv: the point is dv lower above it (linear interpolation of the table
    # against the profile's own: the sine's curvature over 25 mm, < 1e-8 m)
    assert rough.geo[:, 2] == pytest.approx(flat.geo[:, 2] - dv, abs=1e-8)
    assert rough.geo[:, 1] == pytest.approx(flat.geo[:, 1] - dl, abs=1e-8)
    n = flat.n_seg
    st_f, st_r = flat.state, rough.state
    assert st_r.lev_gap_m == pytest.approx(st_f.lev_gap_m - dv[:n], abs=1e-8)  # g1 shrinks ...
    assert st_r.lsm_gap_m == pytest.approx(st_f.lsm_gap_m + dv[:n], abs=1e-8)  # ... g3 grows: track and stator
    assert st_r.lev_gap_m + st_r.lsm_gap_m == pytest.approx(np.full(n, on.magnets.gap_sum_m), abs=1e-12)
    assert st_r.lateral_m == pytest.approx(st_f.lateral_m - dl[:n], abs=1e-8)
    # velocities relative to the moving surface: - slope x speed along the track
    dx = on.track.irregularity.sample_spacing_m
    i = np.floor(s / dx)
    (v0, l0), (v1, l1) = profile.at(i * dx), profile.at((i + 1) * dx)
    slope_v = (v1 - v0)[side, np.arange(len(s))] / dx
    slope_l = (l1 - l0)[side, np.arange(len(s))] / dx
    assert rough.geo[:, 14] == pytest.approx(flat.geo[:, 14] - slope_v * flat.geo[:, 12], abs=1e-6)
    assert rough.geo[:, 13] == pytest.approx(flat.geo[:, 13] - slope_l * flat.geo[:, 12], abs=1e-6)


def test_engines_agree_on_an_irregular_guideway():
    from maglev_mj.sim import Simulation

    p = load_scenario(IRREGULAR, {"sim.duration_s": 1.5})
    out = {}
    for engine in ("compiled", "reference"):  # the component loop: the oracle
        ch, completed, reason = Simulation(p, engine=engine).run()
        assert completed, reason
        out[engine] = ch
    a, b = out["compiled"], out["reference"]
    assert a.keys() == b.keys()
    for name in a:
        assert np.array_equal(a[name], b[name], equal_nan=True), name


@pytest.fixture(scope="module")
def trips():
    from maglev_mj.sim import run_scenario

    return {name: run_scenario(path).summary for name, path in (("baseline", BASELINE), ("irregular", IRREGULAR))}


def test_irregular_scenario_completes_and_rides_worse(trips):
    base, rough = trips["baseline"], trips["irregular"]
    assert rough["completed"] and rough["trip_completed"], rough.get("reason")
    # the vertical ride: baseline a_wz 0.006 m/s^2, Wz_z 0.75 (the manoeuvre only); on the German
    # low-disturbance guideway 0.014 m/s^2 and 0.99 (seed 0)
    assert rough["ride_comfort_awz_m_s2"] > 1.5 * base["ride_comfort_awz_m_s2"]
    assert rough["ride_sperling_wz_z"] > base["ride_sperling_wz_z"] + 0.1
    assert rough["ride_en12299_nmv"] > base["ride_en12299_nmv"]
    assert rough["min_lev_gap_m"] < base["min_lev_gap_m"]


def test_monte_carlo_sweep_over_seeds_tabulates_and_plots_mean_and_95th_percentile(tmp_path):
    from maglev_mj.metrics import spread_over_seeds
    from maglev_mj.sweep import plot_metric, sweep

    # 3 s: rest, start-off and rolling on the wheels over each seed's guideway (the wheels ride the profile)
    res = sweep(IRREGULAR, ["track.irregularity.seed=0:2"], overrides={"sim.duration_s": 3.0}, out=tmp_path / "mc",
                workers=1, progress=False, case_plots=False, summaries_only=True)
    rows = res.rows
    assert [r["track.irregularity.seed"] for r in rows] == [0, 1, 2]
    assert all(r["status"] == "completed" for r in rows)
    wz = [r["ride_sperling_wz_z"] for r in rows]
    assert len(set(wz)) == 3  # one guideway per seed: each rides differently
    assert (tmp_path / "mc" / "plots" / "ride_sperling_wz_z.png").stat().st_size > 1000
    mean, p95 = spread_over_seeds(wz)
    assert mean == pytest.approx(np.mean(wz)) and min(wz) < mean < p95 <= max(wz)
    fig = plot_metric(rows, ["track.irregularity.seed"], "ride_sperling_wz_z")
    lines = {ln.get_label().split()[0]: ln for ln in fig.axes[0].get_lines()}
    assert lines["mean"].get_ydata()[0] == pytest.approx(mean)
    assert lines["95th"].get_ydata()[0] == pytest.approx(np.quantile(wz, 0.95))
    assert sorted(lines["per"].get_ydata()) == pytest.approx(sorted(wz))


def test_the_scene_is_the_same_for_every_guideway():
    # the irregularities live in the plant, not in the compiled scene: a Monte Carlo sweep's workers keep one model
    from maglev_mj.model import build_model, structure_key

    a = load_scenario(IRREGULAR)
    b = a.replace({"track.irregularity.seed": 5, "track.irregularity.spectrum": "fra"})
    assert structure_key(a) == structure_key(b) == structure_key(a.replace({"track.irregularity.enabled": False}))
    assert structure_key(a) != structure_key(a.replace({"wheels.shim_m": 0.0}))
    ma, mb = build_model(a), build_model(b)
    assert np.array_equal(ma.geom_pos, mb.geom_pos) and np.array_equal(ma.mesh_vert, mb.mesh_vert)


@pytest.mark.parametrize("key, words", [("track.irregularity.nokey", "unknown key 'nokey' in [track.irregularity]"),
                                        ("track.irregularity", "is a table"),
                                        ("track.nokey.seed", "unknown key 'nokey' in [track]")])
def test_grid_keys_of_the_sub_table_are_checked(key, words):
    from maglev_mj.params import ScenarioError
    from maglev_mj.sweep.grid import check_axes, parse_grid

    base = load_scenario(IRREGULAR)
    check_axes(base, [parse_grid("track.irregularity.seed=0:2")], None)  # the Monte Carlo axis is a key
    with pytest.raises(ScenarioError, match=words.replace("[", r"\[").replace("]", r"\]")):
        check_axes(base, [parse_grid(f"{key}=1")], None)
