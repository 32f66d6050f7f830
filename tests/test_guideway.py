"""The flexible elevated guideway (issue 22 item 3): the girders' modes against Euler-Bernoulli,
a moving force against Fryba's modal solution, and the girders coupled to the vehicle
(a stiff girder is the rigid guideway, both engines agree, a vehicle at rest sags them statically)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.optimize import brentq

from maglev_mj.guideway.spans import Spans, spans_drive
from maglev_mj.metrics import girder_f1_hz
from maglev_mj.params import GuidewayParams, ScenarioError, load_scenario
from maglev_mj.sim import Simulation

ROOT = Path(__file__).resolve().parent.parent
ELEVATED = ROOT / "scenarios" / "elevated.toml"
GW = GuidewayParams(model="flexible")  # the shipped section: 25 m, EI 2.5e10 N m^2, 1.3e4 kg/m


def _fe_frequencies_hz(L: float, n_spans: int, ei: float, m: float, n_el: int = 40) -> np.ndarray:
    """Independent oracle: Hermite-cubic beam elements, consistent mass, pinned at every support."""
    le = L / n_el
    k = ei / le ** 3 * np.array([[12, 6 * le, -12, 6 * le], [6 * le, 4 * le ** 2, -6 * le, 2 * le ** 2],
                                 [-12, -6 * le, 12, -6 * le], [6 * le, 2 * le ** 2, -6 * le, 4 * le ** 2]])
    mm = m * le / 420 * np.array([[156, 22 * le, 54, -13 * le], [22 * le, 4 * le ** 2, 13 * le, -3 * le ** 2],
                                  [54, 13 * le, 156, -22 * le], [-13 * le, -3 * le ** 2, -22 * le, 4 * le ** 2]])
    n_nodes = n_el * n_spans + 1
    K = np.zeros((2 * n_nodes, 2 * n_nodes))
    M = np.zeros_like(K)
    for e in range(n_el * n_spans):
        idx = slice(2 * e, 2 * e + 4)
        K[idx, idx] += k
        M[idx, idx] += mm
    free = [i for i in range(2 * n_nodes) if not (i % 2 == 0 and (i // 2) % n_el == 0)]  # w = 0 at supports
    w2 = eigh(K[np.ix_(free, free)], M[np.ix_(free, free)], eigvals_only=True)
    return np.sqrt(w2) / (2 * math.pi)


@pytest.mark.parametrize("support", ["simple", "continuous2"])
def test_frequencies_are_euler_bernoulli(support):
    gw = dataclasses.replace(GW, support=support)
    sp = Spans(gw, track_length_m=200.0, n_points=1, dt_s=1e-3)
    L, ei, m = gw.span_m, gw.bending_stiffness_n_m2, gw.mass_per_m_kg_m
    simple = np.array([(n * math.pi) ** 2 / (2 * math.pi * L ** 2) * math.sqrt(ei / m) for n in (1, 2, 3)])
    if support == "simple":
        closed = simple
    else:  # antisymmetric: the simple span's; symmetric: tan(bL) = tanh(bL), found here by brentq
        roots = [brentq(lambda z: math.tan(z) - math.tanh(z), k * math.pi + 0.1, k * math.pi + 1.5) for k in (1, 2, 3)]
        sym = np.array([r ** 2 / (2 * math.pi * L ** 2) * math.sqrt(ei / m) for r in roots])
        closed = np.sort(np.concatenate([simple, sym]))
    f = sp.frequencies_hz(0)
    fe = _fe_frequencies_hz(L, sp.spans_per_unit, ei, m)[: len(f)]
    # 0.5 %: the issue's tolerance; the FE oracle (40 elements a span) is converged to 1e-5 here
    np.testing.assert_allclose(f, closed, rtol=5e-3)
    np.testing.assert_allclose(f, fe, rtol=5e-3)
    # the shapes themselves solve the beam: their Rayleigh quotients give the same frequencies
    np.testing.assert_allclose(sp.rayleigh_frequencies_hz(0), closed, rtol=5e-3)
    lat = sp.frequencies_hz(1) / f  # lateral: the same shapes, scaled by sqrt(EI_lat / EI)
    np.testing.assert_allclose(lat, math.sqrt(gw.lateral_bending_stiffness_n_m2 / ei), rtol=1e-12)
    assert girder_f1_hz(gw) == pytest.approx(closed[0], rel=1e-12)
    assert 3.0 < f[0] < 6.0  # a 25 m concrete maglev girder: 3-6 Hz (docs/guide/guideway.md)


def _fryba_midspan(P, v, L, ei, m, t, n_modes=60):
    """Fryba's undamped modal solution for a constant force P crossing a simply supported span at v:
    forced while on the span (t <= L/v), free vibration after; midspan deflection (down) at times t."""
    w = np.zeros_like(t)
    tau = L / v
    for n in range(1, n_modes + 1):
        om = (n * math.pi / L) ** 2 * math.sqrt(ei / m)
        Om = n * math.pi * v / L
        a = 2 * P / (m * L) / (om ** 2 - Om ** 2)
        on = np.minimum(t, tau)
        q = a * (np.sin(Om * on) - Om / om * np.sin(om * on))
        qd = a * (Om * np.cos(Om * on) - Om * np.cos(om * on))
        after = t > tau
        dt = t - tau
        q = np.where(after, q * np.cos(om * dt) + qd / om * np.sin(om * dt), q)
        w += q * math.sin(n * math.pi / 2)
    return w


@pytest.mark.parametrize("alpha", [0.1, 0.5, 1.5])
def test_moving_force_matches_fryba(alpha):
    """A constant force at v = alpha v_cr (v_cr = 2 f1 L), alpha 1.5 above resonance, 3 modes."""
    gw = dataclasses.replace(GW, damping_ratio=0.0)
    L, ei, m = gw.span_m, gw.bending_stiffness_n_m2, gw.mass_per_m_kg_m
    sp = Spans(gw, track_length_m=3 * L, n_points=1, dt_s=2e-4)
    f1 = sp.frequencies_hz(0)[0]
    v = alpha * 2 * f1 * L
    P = 1.0e5
    dt = sp.kernel.dt_s
    n = int((L / v + 2.0 / f1) / dt)
    t0 = np.arange(n) * dt
    stations = (v * t0)[:, None]
    loads = np.zeros((n, 1, 2))
    loads[:, 0, 0] = np.where(v * t0 < L, P, 0.0)  # the force on the 'vehicle' is +P up: P down on the girder
    sag = np.zeros(n)
    spans_drive(sp.kernel, stations, loads, sag)
    exact = _fryba_midspan(P, v, L, ei, m, t0 + dt)
    static = P * L ** 3 / (48 * ei)
    # 3 %: the issue's tolerance; what is left out is modes 4+ (their static share under 1 %) and
    # the zero-order hold of the moving force (half a step of lag)
    err = np.max(np.abs(sag - exact)) / np.max(np.abs(exact))
    assert err < 0.03, f"alpha {alpha}: max error {err:.4f} of the peak"
    assert np.max(sag) == pytest.approx(np.max(exact), rel=0.03)
    # the dynamic amplification over the static P L^3 / (48 EI): above 1, and at the slow speed below
    # 1 / (1 - alpha) (Fryba's undamped bound for alpha << 1)
    assert np.max(sag) > static
    if alpha == 0.1:
        assert np.max(sag) < static / (1 - alpha)


def test_static_point_load_and_continuous_span():
    """A force held at midspan: the simple span's P L^3 / (48 EI); a two-span unit loaded in one span
    at midspan: 23 P L^3 / (1536 EI) (the propped-cantilever half of the continuous beam)."""
    P = 2.0e5
    for support, factor in (("simple", 1 / 48), ("continuous2", 23 / 1536)):
        gw = dataclasses.replace(GW, support=support)
        sp = Spans(gw, track_length_m=100.0, n_points=1, dt_s=1e-3)
        L = gw.span_m
        sag = np.zeros(1)
        spans_drive(sp.kernel, np.array([[L / 2]]), np.array([[[P, 0.0]]]), sag)  # first step: the static response
        # 1 %: three modes a span give 99.8 % of the simple span's static deflection
        assert sag[0] == pytest.approx(factor * P * L ** 3 / gw.bending_stiffness_n_m2, rel=0.01), support


def test_bad_guideway_input_is_one_line():
    with pytest.raises(ScenarioError, match="guideway.span_m"):
        load_scenario(ELEVATED, {"guideway.span_m": 5000.0 / 3})
    with pytest.raises(ScenarioError, match="guideway.support"):
        load_scenario(ELEVATED, {"guideway.support": "three"})


# --------------------------------------------------------------------------- coupled to the vehicle

#: the elevated scenario with the girders from station 0, so the car stands and starts on them;
#: 9 s: lift-off of the full-size car and a second of flight
THROUGH_LIFTOFF_S = 9.0
#: the at-rest case waits this long before the profile starts: the girder, struck by the car's drop
#: onto its wheels at t = 0, rings down (f1 3.5 Hz at 2 %: 1 / (zeta omega) = 2.3 s) to under 1 %
AT_REST_S = 10.0


def _elevated(duration_s, **more):
    return load_scenario(ELEVATED, {"sim.duration_s": duration_s, "guideway.start_station_m": 0.0,
                                    "guideway.length_m": 0.0, **more})


@pytest.fixture(scope="module")
def coupled():
    out = {}
    for name, dur, over in (
            ("rigid", THROUGH_LIFTOFF_S, {"guideway.model": "rigid"}),
            ("stiff", THROUGH_LIFTOFF_S, {"guideway.bending_stiffness_n_m2": 2.5e16,
                                          "guideway.lateral_bending_stiffness_n_m2": 6.0e16}),
            ("at_rest", AT_REST_S, {"profile.start_delay_s": AT_REST_S + 1.0})):
        sim = Simulation(_elevated(dur, **over))
        ch, ok, why = sim.run()
        assert ok, why
        out[name] = (sim, ch)
    return out


def test_stiff_girder_is_the_rigid_guideway(coupled):
    rigid, stiff = coupled["rigid"][1], coupled["stiff"][1]
    assert rigid["levitated"][-1000:].all(), "the window must include flight"
    for fam in ("lev_gap_m", "lsm_gap_m", "lateral_m"):
        for name in [k for k in rigid if k.startswith(fam + "/")]:
            # 1 % of the gap (of the guidance travel for the lateral offsets): the issue's tolerance; the
            # stiff girder sags 1e-6 of the real one's mm
            scale = 0.01 * (np.max(np.abs(rigid[name])) if fam != "lateral_m" else 0.02)
            np.testing.assert_allclose(stiff[name], rigid[name], rtol=0, atol=scale, err_msg=name)
    assert np.nanmax(stiff["girder_max_deflection_m"]) < 1e-8
    assert "girder_max_deflection_m" not in rigid


def test_vehicle_at_rest_sags_the_girder_statically(coupled):
    sim, ch = coupled["at_rest"]
    gw = sim.params.guideway
    L, ei = gw.span_m, gw.bending_stiffness_n_m2
    i = -1  # 10 s at rest on the wheels: the girder rung down
    sag = ch["girder_max_deflection_m"][i]
    static = ch["girder_quasi_static_deflection_m"][i]
    assert sag == pytest.approx(static, rel=0.01)  # at rest: the dynamic sag is the quasi-static one
    # closed form: Euler-Bernoulli point loads at the wheels' stations, each its recorded force
    # (at rest the start-off wheels carry the car; the LSM's passive attraction lifts the arrays
    # but pulls the stator down as much: a force internal to vehicle + girder, on the same points)
    weight = sim.params.vehicle.mass_kg * 9.80665
    n_lev = len(sim.plant.lev_sites)
    wheels = [k for k in ch if k.startswith("wheel_force_n/") and "start_off" in k]
    forces = np.array([ch[k][i] for k in wheels])
    lev = sim.plant.point_load_n[:n_lev, 0].sum()  # what the arrays' own forces put on the girder
    assert forces.sum() + lev == pytest.approx(weight, rel=0.01)
    # the loads on the girder: each projected point's (plant order), at its station
    pts = sim.plant.point_load_n[:, 0]
    x_pts = sim.plant.geo[:, 0]
    x = np.linspace(0, L, 501)
    closed = np.zeros_like(x)
    for a, P in zip(x_pts, pts):
        bb = L - a
        closed += np.where(x <= a, P * bb * x * (L ** 2 - bb ** 2 - x ** 2),
                           P * a * (L - x) * (2 * L * x - x ** 2 - a ** 2)) / (6 * L * ei)
    # 1 %: three modes give 99.8 % of a point load's static sag; the grid (L/10) and x (L/500) differ
    assert sag == pytest.approx(np.max(closed), rel=0.01)
    assert 0.5e-3 < sag < 3e-3  # 18 t near the end of a 25 m span of EI 2.5e10: about a millimetre


def test_engines_agree_on_the_flexible_guideway():
    p = _elevated(0.5)  # the car settling onto its wheels on a girder: every coupling term moves
    out = {}
    for engine in ("compiled", "reference"):  # the component loop: the oracle
        sim = Simulation(p, engine=engine)
        ch, ok, why = sim.run()
        assert ok, why
        out[engine] = ch
    a, b = out["compiled"], out["reference"]
    assert a.keys() == b.keys() and "girder_deflection_m/m1" in a
    for name in a:
        x, y = a[name], b[name]
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        scale = max(np.nanmax(np.abs(x)), 1e-30) if np.any(np.isfinite(x)) else 1.0
        # 1e-9 of each channel's peak: the bar of tests/test_engines.py (rounding, in practice 0)
        assert np.nanmax(np.abs(x - y)) <= 1e-9 * scale, name
    assert np.nanmax(a["girder_max_deflection_m"]) > 1e-4


# --------------------------------------------------------------------------- the study (maglev guideway)


def test_guideway_cli_bad_input_is_one_line_exit_2(tmp_path, capsys):
    from maglev_mj.cli import main

    occupied = tmp_path / "occupied"
    occupied.mkdir()
    (occupied / "notes.txt").write_text("mine")
    for args, match in ((["elevated", "--speeds", "0:10:5"], "--speeds"),
                        (["elevated", "--speeds", "abc"], "--speeds"),
                        (["baseline", "--speeds", "10"], "guideway.model"),
                        (["elevated", "--speeds", "10", "--set", "guideway.span_m=-1"], "guideway.span_m")):
        assert main(["guideway", *args, "--out", str(tmp_path / "x")]) == 2, args
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and match in err, (args, err)
    assert main(["guideway", "elevated", "--speeds", "10", "--out", str(occupied)]) == 2
    assert "not a directory maglev_mj wrote" in capsys.readouterr().err  # the shared --out rule


def test_guideway_study_writes_its_table_and_reuses_finished_speeds(tmp_path):
    from maglev_mj.guideway_study import COLUMNS, run_guideway_study, write_study

    # a short line (the study's machinery, not its physics): 3 girders from 60 m, 8 m/s
    p = load_scenario(ELEVATED, {"track.elements": [{"type": "straight", "length_m": 200.0}],
                                 "guideway.start_station_m": 60.0, "guideway.length_m": 75.0})
    rows = run_guideway_study(p, [8.0], tmp_path, workers=0)
    write_study(rows, p, tmp_path)
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "guideway.parquet").to_pylist()
    assert list(table[0])[: len(COLUMNS)] == list(COLUMNS)
    row = table[0]
    assert row["completed"] and row["rigid_completed"]
    assert row["speed_m_s"] == 8.0 and abs(row["crossing_speed_m_s"] - 8.0) < 0.1
    assert 1e-4 < row["max_deflection_m"] < 5e-3 and 0.8 < row["dynamic_amplification"] < 1.3
    assert (tmp_path / "guideway.csv").exists() and (tmp_path / "guideway.png").stat().st_size > 10_000
    case = tmp_path / "cases" / "v8.json"
    stamp = case.stat().st_mtime_ns
    again = run_guideway_study(p, [8.0], tmp_path, workers=0)  # the same study: reused, not rerun
    assert again == [json.loads(case.read_text())["row"]] and case.stat().st_mtime_ns == stamp
