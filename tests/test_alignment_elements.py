"""Alignments from elements: [[track.elements]] and [[track.vertical]], cant and vertical curves,
continuity errors, the legacy track unchanged, the vehicle on a canted curve (issue 15 item 1)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import make_harness
from maglev_mj.params import ElementParams, ScenarioError, TrackParams, VerticalParams, load_scenario, \
    params_from_mapping
from maglev_mj.track import Alignment, Arc, Clothoid, CurveSpan, Straight, VerticalCurve, project_point

ROOT = Path(__file__).resolve().parent.parent
ELEMENTS_TOML = ROOT / "scenarios" / "elements.toml"
CANT_RAD = 0.05236          # the shipped scenario's 3 degrees


def _track(elements, vertical=(), **keys) -> TrackParams:
    """TrackParams from element and vertical tables, checked as a scenario would be."""
    table = dict(keys, elements=[dict(e) for e in elements], vertical=[dict(v) for v in vertical])
    return params_from_mapping({"track": table}, source="t.toml").track


def _straight(length_m):
    return {"type": "straight", "length_m": length_m}


def _arc(length_m, radius_m, turn="left", cant_rad=0.0):
    return {"type": "arc", "length_m": length_m, "radius_m": radius_m, "turn": turn, "cant_rad": cant_rad}


def _clothoid(length_m, **given):
    return {"type": "clothoid", "length_m": length_m, **given}


def _error(elements, vertical=(), **keys) -> str:
    with pytest.raises(ScenarioError) as info:
        _track(elements, vertical, **keys)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("t.toml: ")
    return msg


# --------------------------------------------------------------------------- the legacy track


def test_legacy_keys_build_the_previous_tables_bit_for_bit():
    """tests/data/legacy_track_tables.npz: the row tables and frames the code before elements
    built (commit e37e088) for the default track, right turn with transitions, graded."""
    ref = np.load(ROOT / "tests" / "data" / "legacy_track_tables.npz")
    cases = dict(default={}, transitions=dict(transition_m=10.0, turn="right"),
                 graded=dict(grade=0.03, transition_m=8.0))
    for name, keys in cases.items():
        al = Alignment.from_params(TrackParams(**keys))
        for table, got in zip(("rows", "geom", "newton"), al.tables):
            np.testing.assert_array_equal(got, ref[f"{name}_{table}"], err_msg=f"{name} {table}")
        origin, rot = al.frame(np.linspace(-3.0, al.length_m + 3.0, 97))
        np.testing.assert_allclose(origin, ref[f"{name}_origin"], rtol=0, atol=1e-14)
        np.testing.assert_allclose(rot, ref[f"{name}_rot"], rtol=0, atol=1e-15)


@pytest.mark.parametrize("grade", [0.0, 0.03, -0.07])
def test_constant_grade_track_from_elements_equals_the_legacy_track(grade):
    legacy = Alignment.from_params(TrackParams(transition_m=10.0, grade=grade))
    elements = Alignment.from_params(_track(
        [_straight(40.0), _clothoid(10.0), _arc(20.0, 50.0), _clothoid(10.0), _straight(40.0)], grade=grade))
    assert elements.elements == legacy.elements
    for a, b in zip(elements.tables, legacy.tables):
        np.testing.assert_array_equal(a, b)
    s = np.linspace(-2.0, 122.0, 301)
    for a, b in zip(elements.frame(s), legacy.frame(s)):
        np.testing.assert_array_equal(a, b)
    # a vertical profile with no change of grade is the constant grade
    flat_vc = Alignment.from_params(_track([_straight(40.0), _clothoid(10.0), _arc(20.0, 50.0), _clothoid(10.0),
                                            _straight(40.0)], [dict(station_m=50.0, grade=grade)], grade=grade))
    np.testing.assert_array_equal(flat_vc.tables[3], legacy.tables[3])


# --------------------------------------------------------------------------- geometry


def _shipped() -> Alignment:
    return Alignment.from_params(load_scenario(ELEMENTS_TOML).track)


def _s_curve() -> Alignment:
    """A reverse curve through one clothoid (the roll passes through zero inside it), a crest
    and a sag, starting on a grade."""
    return Alignment.from_params(_track(
        [_straight(10.0), _clothoid(15.0), _arc(25.0, 30.0, "left", 0.08), _clothoid(30.0),
         _arc(20.0, 40.0, "right", 0.05), _clothoid(12.0), _straight(15.0)],
        [dict(station_m=30.0, grade=0.07, vertical_curve_radius_m=300.0),
         dict(station_m=80.0, grade=-0.05, vertical_curve_radius_m=400.0),
         dict(station_m=115.0, grade=0.0, vertical_curve_radius_m=300.0)], grade=-0.02))


TRACKS = {"shipped": _shipped, "s_curve": _s_curve}


@pytest.fixture(params=sorted(TRACKS))
def track(request) -> Alignment:
    return TRACKS[request.param]()


def test_shipped_track_resolves_clothoids_cant_and_grades():
    al = _shipped()
    k = 1 / 50.0
    r = -CANT_RAD          # left curve: the roll lowers the left (inner) side
    assert al.elements == (Straight(40.0), Clothoid(10.0, 0.0, k, 0.0, r), Arc(20.0, 50.0, 1, CANT_RAD),
                           Clothoid(10.0, k, 0.0, r, 0.0), Straight(40.0))
    assert math.degrees(CANT_RAD) == pytest.approx(3.0, abs=1e-4)
    np.testing.assert_allclose(al.roll(np.array([40.0, 45.0, 50.0, 60.0, 75.0, 80.0])),
                               np.array([0.0, 0.5, 1.0, 1.0, 0.5, 0.0]) * r, atol=1e-15)
    # 2 % between the vertical curves (15-25 m, 90-100 m), level outside; z from the tangents
    s = np.array([0.0, 10.0, 15.0, 30.0, 60.0, 90.0, 100.0, 110.0])
    np.testing.assert_allclose(al.grade_at(s), [0, 0, 0, 0.02, 0.02, 0.02, 0, 0], atol=1e-15)
    np.testing.assert_allclose(al.position(s)[:, 2], [0, 0, 0, 0.2, 0.8, 1.4, 1.5, 1.5], atol=1e-13)
    assert al.curves() == [CurveSpan(40.0, 80.0, 50.0, CANT_RAD, 10.0, 50.0, 70.0)]


def test_vertical_curve_is_the_parabola_of_its_radius():
    """Crest of radius R between +4 % and -2 %: z'' = -1/R over L = R * 0.06, the middle
    ordinate (PVI height above the curve) L * dg / 8, tangent grades outside it."""
    radius, g1, g2, pvi = 500.0, 0.04, -0.02, 50.0
    al = Alignment([Straight(100.0)], grade=g1, vertical=[VerticalCurve(pvi, g2, radius)])
    length = radius * (g1 - g2)
    h = 1e-3
    s = np.linspace(pvi - length / 2 + 0.01, pvi + length / 2 - 0.01, 50)
    z = lambda x: al.position(x)[..., 2]  # noqa: E731
    np.testing.assert_allclose((z(s + h) - 2 * z(s) + z(s - h)) / h ** 2, -1.0 / radius, rtol=1e-6)
    assert g1 * pvi - z(pvi) == pytest.approx(length * (g1 - g2) / 8, abs=1e-13)
    assert al.grade_at(pvi - length / 2) == pytest.approx(g1, abs=1e-15)
    assert al.grade_at(pvi + length / 2) == pytest.approx(g2, abs=1e-15)
    assert z(90.0) == pytest.approx(g1 * pvi + g2 * (90.0 - pvi), abs=1e-12)


def test_positive_cant_raises_the_outer_rail():
    """Left and right curves with cant c: the outer side (right on a left turn) is higher by
    sin(c) per metre of lateral offset; the up axis leans towards the centre of the curve."""
    for turn, outer in (("left", -1.0), ("right", 1.0)):
        al = Alignment.from_params(_track([_arc(30.0, 40.0, turn, 0.1)]))
        origin, rot = al.frame(15.0)
        outer_pt, inner_pt = origin + outer * 0.75 * rot[:, 1], origin - outer * 0.75 * rot[:, 1]
        assert outer_pt[2] - inner_pt[2] == pytest.approx(1.5 * math.sin(0.1), abs=1e-14)
        psi = al.heading(15.0)
        centre_dir = np.sign(al.curvature(15.0)) * np.array([-math.sin(psi), math.cos(psi), 0.0])
        assert rot[:, 2] @ centre_dir == pytest.approx(math.sin(0.1), abs=1e-14)


def test_frame_is_orthonormal_and_continuous(track):
    s = np.linspace(-3.0, track.length_m + 3.0, 2001)
    _, rot = track.frame(s)
    np.testing.assert_allclose(np.einsum("nji,njk->nik", rot, rot), np.broadcast_to(np.eye(3), rot.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-14)
    eps = 1e-8
    for j in track.breaks_m:   # every joint and vertical-curve end: the frame does not jump
        _, before = track.frame(j - eps)
        _, after = track.frame(j + eps)
        np.testing.assert_allclose(after, before, atol=1e-8)


def test_projection_round_trip(track):
    """World point -> (s, lat, vert) -> world, to 1e-9 m, on arcs, clothoids with cant, vertical
    curves; the compiled scalar kernel agrees."""
    rng = np.random.default_rng(5)
    s = np.r_[rng.uniform(-3.0, track.length_m + 3.0, 1500), track.breaks_m, track.breaks_m + 1e-7]
    lat, vert = rng.uniform(-3.0, 3.0, s.size), rng.uniform(-1.0, 1.0, s.size)
    origin, rot = track.frame(s)
    pts = origin + lat[:, None] * rot[:, :, 1] + vert[:, None] * rot[:, :, 2]
    ps, plat, pvert = track.project(pts)
    np.testing.assert_allclose(ps, s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(plat, lat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(pvert, vert, rtol=0, atol=1e-9)
    o2, r2 = track.frame(ps)
    back = o2 + plat[:, None] * r2[:, :, 1] + pvert[:, None] * r2[:, :, 2]
    np.testing.assert_allclose(back, pts, rtol=0, atol=1e-9)
    for p, want in zip(pts[::50], np.stack([ps, plat, pvert], axis=1)[::50]):
        np.testing.assert_allclose(project_point(*track.tables, *p), want, rtol=0, atol=1e-12)


def test_curves_for_the_trip_planner():
    al = Alignment.from_params(_track(
        [_straight(20.0), _clothoid(8.0), _arc(30.0, 60.0, "left", 0.04), _clothoid(6.0),
         _arc(10.0, 25.0, "left", 0.1), _clothoid(12.0), _straight(10.0), _arc(15.0, 80.0, "right")],
        allow_curvature_step=True))
    assert al.curves() == [CurveSpan(20.0, 86.0, 25.0, pytest.approx(0.1, abs=1e-15), 8.0, 64.0, 74.0),
                           CurveSpan(96.0, 111.0, 80.0, 0.0, 0.0, 96.0, 111.0)]


# --------------------------------------------------------------------------- continuity errors


def test_curvature_step_is_an_error_unless_allowed():
    msg = _error([_straight(40.0), _arc(40.0, 50.0), _straight(40.0)])
    assert "track.elements[1].radius_m = 50.0: the curvature steps from 0 to 0.02 1/m at station 40 m" in msg
    assert "track.allow_curvature_step = true" in msg
    al = Alignment.from_params(_track([_straight(40.0), _arc(40.0, 50.0), _straight(40.0)], allow_curvature_step=True))
    assert al.elements == Alignment.from_params(TrackParams()).elements
    # given clothoid curvatures that do not meet their neighbours
    msg = _error([_straight(10.0), _clothoid(10.0, start_curvature_1_m=0.0, end_curvature_1_m=0.03),
                  _arc(10.0, 50.0)])
    assert "track.elements[2].radius_m = 50.0: the curvature steps from 0.03 to 0.02 1/m at station 20 m" in msg


def test_cant_step_is_an_error():
    msg = _error([_straight(10.0), _clothoid(10.0), _arc(20.0, 50.0, cant_rad=0.05), _arc(20.0, 50.0, cant_rad=0.02)])
    assert "track.elements[3].cant_rad = 0.02: the cant steps from 0.05 to 0.02 rad at station 40 m" in msg
    msg = _error([_straight(10.0), _arc(20.0, 50.0, cant_rad=0.05)], allow_curvature_step=True)
    assert "track.elements[1].cant_rad = 0.05: the cant steps from 0 to 0.05 rad at station 10 m" in msg
    assert "track.elements[0].cant_rad = 0.1: a straight has no outer rail" in _error(
        [{"type": "straight", "length_m": 10.0, "cant_rad": 0.1}])
    assert "track.elements[1].cant_rad = 0.1: a clothoid's cant ramps between its neighbours'" in _error(
        [_straight(10.0), _clothoid(5.0, cant_rad=0.1), _arc(5.0, 20.0)])


def test_grade_step_and_overlapping_vertical_curves_are_errors():
    els = [_straight(100.0)]
    msg = _error(els, [dict(station_m=40.0, grade=0.02)])
    assert "track.vertical[0].vertical_curve_radius_m = 0.0: the grade steps from 0 to 0.02 at station 40 m" in msg
    msg = _error(els, [dict(station_m=40.0, grade=0.04, vertical_curve_radius_m=500.0),
                       dict(station_m=45.0, grade=0.0, vertical_curve_radius_m=500.0)])
    assert "track.vertical[1].vertical_curve_radius_m = 500.0: its vertical curve (35 to 55 m) overlaps" in msg
    assert "track.vertical[0].vertical_curve_radius_m = 1000.0" in _error(
        els, [dict(station_m=95.0, grade=0.04, vertical_curve_radius_m=1000.0)])      # past the end
    assert "track.vertical[1].station_m = 30.0: stations must increase" in _error(
        els, [dict(station_m=40.0, grade=0.0), dict(station_m=30.0, grade=0.0)])


def test_bad_element_tables_are_one_line_errors():
    assert "track.elements[0].radius_m = 0.0: an arc needs radius_m > 0" in _error([{"type": "arc", "length_m": 5.0}])
    assert "track.elements[0].type: missing" in _error([{"length_m": 5.0}])
    assert "track.elements[0].type = 'spiral': must be one of straight, arc, clothoid" in _error(
        [{"type": "spiral", "length_m": 5.0}])
    assert "track.elements[0].start_curvature_1_m = 0.1: only a clothoid takes it" in _error(
        [{"type": "straight", "length_m": 5.0, "start_curvature_1_m": 0.1}])
    assert "track.elements[0].end_curvature_1_m: missing: between two clothoids" in _error(
        [_clothoid(5.0, start_curvature_1_m=0.0), _clothoid(5.0, end_curvature_1_m=0.0)])
    assert "track.arc_radius_m = 30.0: not used with [[track.elements]]" in _error([_straight(5.0)], arc_radius_m=30.0)
    assert "track.elements = 3: expected a list of tables" in str(pytest.raises(
        ScenarioError, params_from_mapping, {"track": {"elements": 3}}, source="t.toml").value)


def test_element_tables_round_trip_through_replace_and_describe():
    p = load_scenario(ELEMENTS_TOML)
    q = p.replace({"vehicle.mass_kg": 8000.0})
    assert q.track == p.track and q.track.length_m == 120.0
    for cls in (ElementParams, VerticalParams):
        for f in dataclasses.fields(cls):
            assert f.metadata.get("doc"), f"{cls.__name__}.{f.name} has no doc"
            assert f.name in ("type", "turn", "grade") or f.name.endswith(("_m", "_rad", "_1_m")), f.name


# --------------------------------------------------------------------------- the vehicle on it


def test_vehicle_at_rest_on_a_canted_curve_sits_level_in_the_guideway_frame():
    """On the shipped track's 3-degree canted arc (no grade: nothing holds the vehicle back on
    one), unpowered, the vehicle settles on its start-off wheels rolled with the guideway: its up
    axis is the guideway's u, and the left and right levitation gaps differ only by the tyres'
    differential deflection (the weight's component down the cant, acting high on the
    secondary, loads the inner wheels more), scaled from the wheels' to the arrays' lateral
    offset. A cant sign error between plant and model would make it ~0.18 m."""
    from maglev_mj.model import WHEEL_LATERAL_M

    tp = load_scenario(ELEMENTS_TOML).track
    h = make_harness({"track.elements": [dataclasses.asdict(e) for e in tp.elements], "wheels.shim_m": 0.005,
                      "profile.start_station_m": 60.0})
    h.run(2.5)                       # the secondary's lateral and roll modes (1 Hz, zeta 0.25) settle
    n = h.plant.n_seg // 2
    diff, loads, tilt = [], [], []
    body = h.plant.body_id
    for _ in range(2500):            # the mean over 0.5 s
        st = h.step()
        diff.append(st.lev_gap_m[:n].mean() - st.lev_gap_m[n:].mean())
        loads.append(st.wheel_force_n[:2].sum() - st.wheel_force_n[2:4].sum())   # left pair - right pair
        _, rot = h.plant.alignment.frame(st.centre_station_m)
        tilt.append(math.acos(min(1.0, h.data.xmat[body].reshape(3, 3)[:, 2] @ rot[:, 2])))
    p = h.params
    deflection_m = np.mean(loads) / 2 / p.wheels.start_off_stiffness_n_m      # per wheel, left more
    expected = -deflection_m * p.magnets.array_lateral_offset_m / WHEEL_LATERAL_M
    assert np.mean(loads) > 0                                         # the inner (left) wheels carry more
    assert np.mean(diff) == pytest.approx(expected, rel=0.2, abs=2e-5)
    assert abs(np.mean(diff)) < 5e-4
    assert math.degrees(max(tilt)) < 0.05
    assert math.degrees(math.asin(rot[2, 1])) == pytest.approx(-3.0, abs=1e-3)   # left side lowered by 3 deg


def test_short_closed_loop_run_through_cant_and_a_vertical_curve():
    """The closed loop on elements: from 36 m through the clothoid (40-50 m) and its cant
    ramp, a sag vertical curve (45-55 m) onto the canted arc; the run completes."""
    from maglev_mj.sim import run_scenario

    result = run_scenario(ELEMENTS_TOML, {
        "track.vertical": [dict(station_m=20.0, grade=0.02, vertical_curve_radius_m=500.0),
                           dict(station_m=50.0, grade=0.0, vertical_curve_radius_m=500.0)],
        "profile.start_station_m": 36.0, "sim.duration_s": 8.0})
    summary = result.summary
    assert summary["completed"], summary.get("reason")
    station = np.asarray(result.channels["station_m"], dtype=float)
    assert station[-1] > 56.0                         # it reached the canted arc
    lev = np.asarray(result.channels["lev_gap_m/left_0"], dtype=float)
    assert np.all(np.isfinite(lev)) and lev.min() > 0.0


def test_guideway_meshes_follow_the_canted_and_graded_alignment():
    """The swept ladder-track mesh of the compiled model: every vertex, in the world, projects
    onto its box corner's (lat, vert) in the rolled, pitched guideway frame (float32 vertices)."""
    import mujoco

    from maglev_mj.model import ARRAY_WIDTH_M, build_model

    params = load_scenario(ELEMENTS_TOML)
    model = build_model(params)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geom = model.geom("ladder_left")
    mesh = model.mesh(model.geom_dataid[geom.id])
    verts = model.mesh_vert[mesh.vertadr[0]:mesh.vertadr[0] + mesh.vertnum[0]].astype(float)
    world = data.geom_xpos[geom.id] + verts @ data.geom_xmat[geom.id].reshape(3, 3).T
    s, lat, vert = Alignment.from_params(params.track).project(world)
    assert s.min() == pytest.approx(0.0, abs=1e-4) and s.max() == pytest.approx(120.0, abs=1e-4)
    y, hw = params.magnets.array_lateral_offset_m, ARRAY_WIDTH_M * 0.75
    assert np.all(np.minimum(np.abs(lat - (y - hw)), np.abs(lat - (y + hw))) < 1e-4)
    assert np.all(np.minimum(np.abs(vert + 0.02), np.abs(vert)) < 1e-4)
