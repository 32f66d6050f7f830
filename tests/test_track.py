"""Tests of maglev_mj.track: closed-form geometry, projection, continuity, grade."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import fresnel

from maglev_mj.params import TrackParams
from maglev_mj.track import Alignment, Arc, Clothoid, Straight, VerticalCurve

R_DEFAULT = 50.0


def _mixed() -> Alignment:
    """Every element type, reverse and compound curves, a 2.5 rad arc, a falling grade."""
    return Alignment([
        Straight(10.0), Clothoid(15.0, 0.0, 1 / 30), Arc(20.0, 30.0), Clothoid(25.0, 1 / 30, -1 / 40),
        Arc(30.0, 40.0, -1), Clothoid(10.0, -1 / 40, 0.0), Straight(5.0), Clothoid(20.0, 0.0, 1 / 60),
        Arc(150.0, 60.0), Clothoid(12.0, 1 / 60, 0.0), Straight(10.0)], grade=-0.05)


def _canted_vertical() -> Alignment:
    """Canted arcs (left and right) with clothoid cant ramps, a crest and a sag vertical curve."""
    return Alignment([
        Straight(15.0), Clothoid(12.0, 0.0, 1 / 40, 0.0, -0.06), Arc(25.0, 40.0, 1, 0.06),
        Clothoid(20.0, 1 / 40, -1 / 30, -0.06, 0.08), Arc(20.0, 30.0, -1, 0.08),
        Clothoid(10.0, -1 / 30, 0.0, 0.08, 0.0), Straight(20.0)], grade=0.01,
        vertical=[VerticalCurve(30.0, 0.06, 400.0), VerticalCurve(70.0, -0.04, 300.0),
                  VerticalCurve(110.0, 0.0, 500.0)])


TRACKS = {
    "canted_vertical": _canted_vertical,
    "default": lambda: Alignment.from_params(TrackParams()),
    "right_transitions": lambda: Alignment.from_params(TrackParams(turn="right", transition_m=10.0)),
    "graded_transitions": lambda: Alignment.from_params(TrackParams(transition_m=8.0, grade=0.07)),
    "mixed": _mixed,
    "arc_first_steep": lambda: Alignment([Arc(100.0, 25.0, -1), Straight(10.0)], grade=0.15),
}


@pytest.fixture(params=sorted(TRACKS))
def track(request) -> Alignment:
    return TRACKS[request.param]()


def _offset_points(al: Alignment, s, lat, vert):
    origin, rot = al.frame(s)
    return origin + lat[:, None] * rot[:, :, 1] + vert[:, None] * rot[:, :, 2]


def _test_stations(al: Alignment, rng, n=400):
    """Random stations over the track and beyond its ends, plus stations at and near joints."""
    near = [j + d for j in np.r_[0.0, al.joints_m, al.length_m]
            for d in (0.0, -1e-9, 1e-9, -1e-6, 1e-6, -1e-3, 1e-3, -0.3, 0.3)]
    return np.r_[rng.uniform(-5.0, al.length_m + 5.0, n), near]


# --------------------------------------------------------------------------- closed forms


def test_default_track_matches_closed_form():
    al = Alignment.from_params(TrackParams())
    assert al.elements == (Straight(40.0), Arc(40.0, 50.0, 1), Straight(40.0))
    assert al.length_m == 120.0
    np.testing.assert_array_equal(al.joints_m, [40.0, 80.0])
    phi = 40.0 / R_DEFAULT
    centre = np.array([40.0, R_DEFAULT, 0.0])
    arc_end = centre + R_DEFAULT * np.array([math.sin(phi), -math.cos(phi), 0.0])
    end = arc_end + 40.0 * np.array([math.cos(phi), math.sin(phi), 0.0])
    np.testing.assert_allclose(al.position(40.0), [40.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(al.position(80.0), arc_end, atol=1e-12)
    np.testing.assert_allclose(al.position(120.0), end, atol=1e-12)
    assert al.heading(120.0) == pytest.approx(phi, abs=1e-14)
    s = np.linspace(40.0, 80.0, 41)
    np.testing.assert_allclose(np.linalg.norm(al.position(s) - centre, axis=1), R_DEFAULT, atol=1e-12)
    np.testing.assert_allclose(al.heading(s), (s - 40.0) / R_DEFAULT, atol=1e-14)
    np.testing.assert_allclose(al.curvature(s[:-1]), 1 / R_DEFAULT)
    # right turn: the mirror image in y
    right = Alignment.from_params(TrackParams(turn="right"))
    np.testing.assert_allclose(right.position(120.0), end * [1, -1, 1], atol=1e-12)
    assert right.curvature(60.0) == -1 / R_DEFAULT


@pytest.mark.parametrize("length, radius, turn", [(40.0, 50.0, 1), (30.0, 12.0, -1), (300.0, 60.0, 1)])
def test_heading_change_over_arc_is_length_over_radius(length, radius, turn):
    al = Alignment([Straight(3.0), Arc(length, radius, turn), Straight(2.0)])
    assert al.heading(3.0 + length) - al.heading(3.0) == pytest.approx(turn * length / radius, abs=1e-13)
    # chord from the closed form of the circle
    phi = length / radius
    chord = al.position(3.0 + length) - al.position(3.0)
    assert np.linalg.norm(chord) == pytest.approx(2 * radius * math.sin(phi / 2), abs=1e-11)


@pytest.mark.parametrize("length, k0, k1", [(10.0, 0.0, 0.02), (25.0, 1 / 30, -1 / 40), (100.0, 0.0, 0.1),
                                            (20.0, 0.05, 0.0500001)])
def test_clothoid_heading_curvature_and_position(length, k0, k1):
    al = Alignment([Clothoid(length, k0, k1)])
    assert al.heading(length) == pytest.approx(length * (k0 + k1) / 2, abs=1e-13)
    s = np.linspace(0.0, length, 17)
    np.testing.assert_allclose(al.curvature(s[:-1]), k0 + (k1 - k0) * s[:-1] / length, atol=1e-15)
    c = (k1 - k0) / length

    def theta(t):
        return k0 * t + 0.5 * c * t * t

    for si, p in zip(s, al.position(s)):
        x = quad(lambda t: math.cos(theta(t)), 0.0, si, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
        y = quad(lambda t: math.sin(theta(t)), 0.0, si, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
        np.testing.assert_allclose(p, [x, y, 0.0], atol=1e-11)


def test_clothoid_from_zero_matches_fresnel():
    length, k1 = 60.0, 0.04                    # heading change 1.2 rad: cut into several rows
    c = k1 / length
    al = Alignment([Clothoid(length, 0.0, k1)])
    s = np.linspace(0.0, length, 31)
    fs, fc = fresnel(s * math.sqrt(c / math.pi))
    expected = math.sqrt(math.pi / c) * np.stack([fc, fs], axis=1)
    np.testing.assert_allclose(al.position(s)[:, :2], expected, atol=1e-12)


def test_from_params_with_transitions():
    tp = TrackParams(transition_m=10.0, turn="right")
    al = Alignment.from_params(tp)
    k = -1 / tp.arc_radius_m
    assert al.elements == (Straight(40.0), Clothoid(10.0, 0.0, k), Arc(20.0, 50.0, -1),
                           Clothoid(10.0, k, 0.0), Straight(40.0))
    assert al.length_m == tp.length_m
    np.testing.assert_allclose(al.joints_m, [40.0, 50.0, 70.0, 80.0])
    # heading change: two half-curvature transitions plus the shortened arc
    assert al.heading(al.length_m) == pytest.approx(k * (tp.arc_length_m - tp.transition_m), abs=1e-13)
    with pytest.raises(ValueError):
        Alignment.from_params(TrackParams(transition_m=25.0))


def test_invalid_input_is_refused():
    with pytest.raises(ValueError):
        Straight(-1.0)
    with pytest.raises(ValueError):
        Arc(10.0, 0.0)
    with pytest.raises(ValueError):
        Arc(10.0, 50.0, turn=0)
    with pytest.raises(ValueError):
        Alignment([Straight(0.0)])
    with pytest.raises(ValueError):
        Alignment([Straight(1.0)], grade=math.nan)
    with pytest.raises(ValueError):
        Alignment.from_params(TrackParams()).project(np.zeros((4, 2)))


# --------------------------------------------------------------------------- frame and continuity


def test_frame_is_right_handed_with_lateral_to_the_left(track):
    s = np.linspace(-3.0, track.length_m + 3.0, 301)
    origin, rot = track.frame(s)
    np.testing.assert_allclose(origin, track.position(s), atol=1e-12)
    np.testing.assert_allclose(rot[:, :, 0], track.tangent(s), atol=1e-15)
    np.testing.assert_allclose(rot[:, :, 1], track.lateral(s), atol=1e-15)
    np.testing.assert_allclose(np.einsum("nji,njk->nik", rot, rot), np.broadcast_to(np.eye(3), rot.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-14)
    assert np.all(rot[:, 2, 2] > 0.98)                  # u up
    # unrolled, n is horizontal, n = z_up x t: 90 degrees counter-clockwise of the plan heading
    roll = track.roll(s)[:, None]
    n0 = np.cos(roll) * rot[:, :, 1] - np.sin(roll) * rot[:, :, 2]
    psi = track.heading(s)
    np.testing.assert_allclose(n0, np.stack([-np.sin(psi), np.cos(psi), 0 * psi], axis=1), atol=1e-15)
    # the roll raises the left side by sin(roll): n's height
    np.testing.assert_allclose(rot[:, 2, 1], np.sin(roll[:, 0]) / np.hypot(1.0, track.grade_at(s)), atol=1e-15)


def test_centreline_derivatives_match_frame(track):
    """Finite differences everywhere (also across the internal rows of long elements)."""
    h = 1e-4
    s = np.linspace(-2.0, track.length_m + 2.0, 4001)
    s = s[np.min(np.abs(s[:, None] - track.joints_m), axis=1, initial=np.inf) > 2 * h]
    w = np.hypot(1.0, track.grade_at(s))[:, None]
    dc = (track.position(s + h) - track.position(s - h)) / (2 * h)
    np.testing.assert_allclose(dc, track.tangent(s) * w, atol=1e-8)
    dz = (track.position(s + h)[:, 2] - track.position(s - h)[:, 2]) / (2 * h)
    np.testing.assert_allclose(dz, track.grade_at(s), atol=1e-9)
    dpsi = (track.heading(s + h) - track.heading(s - h)) / (2 * h)
    np.testing.assert_allclose(dpsi, track.curvature(s), atol=1e-9)


def test_continuity_at_joints(track):
    eps = 1e-7
    for j in np.r_[0.0, track.joints_m, track.length_m]:
        before, after = track.position(j - eps), track.position(j + eps)
        w = math.hypot(1.0, track.grade_at(j))
        np.testing.assert_allclose(after - before, 2 * eps * w * track.tangent(j), atol=1e-13)
        np.testing.assert_allclose(track.tangent(j + eps), track.tangent(j - eps), atol=1e-8)
        assert track.heading(j + eps) == pytest.approx(track.heading(j - eps), abs=1e-8)


def test_curvature_jumps_only_without_transitions():
    eps = 1e-9
    plain = Alignment.from_params(TrackParams())
    jumps = [plain.curvature(j + eps) - plain.curvature(j - eps) for j in plain.joints_m]
    np.testing.assert_allclose(jumps, [1 / R_DEFAULT, -1 / R_DEFAULT], atol=1e-15)
    smooth = Alignment.from_params(TrackParams(transition_m=10.0))
    for j in smooth.joints_m:
        assert abs(smooth.curvature(j + eps) - smooth.curvature(j - eps)) < 1e-9
    assert smooth.curvature(60.0) == 1 / R_DEFAULT
    assert smooth.curvature(45.0) == pytest.approx(0.5 / R_DEFAULT, abs=1e-15)


def test_grade_profile_and_tangent():
    g = 0.07
    al = Alignment.from_params(TrackParams(grade=g, transition_m=5.0))
    s = np.linspace(-4.0, al.length_m + 4.0, 257)
    np.testing.assert_allclose(al.position(s)[:, 2], g * s, atol=1e-13)
    t = al.tangent(s)
    psi = al.heading(s)
    w = math.hypot(1.0, g)
    np.testing.assert_allclose(t, np.stack([np.cos(psi), np.sin(psi), np.full_like(psi, g)], axis=1) / w,
                               atol=1e-15)
    # the plan geometry is that of the flat track
    flat = Alignment.from_params(TrackParams(transition_m=5.0))
    np.testing.assert_allclose(al.position(s)[:, :2], flat.position(s)[:, :2], atol=1e-13)


def test_grade_projection_on_straight_closed_form():
    """On a straight rising along +x the normal plane is tilted: s = (x + g z) / (1 + g^2)."""
    g = 0.1
    al = Alignment([Straight(100.0)], grade=g)
    x, y, z = 30.0, 0.4, 5.0
    s, lat, vert = al.project(np.array([x, y, z]))
    assert s == pytest.approx((x + g * z) / (1 + g * g), abs=1e-12)
    assert lat == pytest.approx(y, abs=1e-12)
    assert vert == pytest.approx((z - g * x) / math.hypot(1.0, g), abs=1e-12)


# --------------------------------------------------------------------------- projection


def test_projection_round_trip(track):
    rng = np.random.default_rng(1)
    s = _test_stations(track, rng)
    lat = rng.uniform(-3.0, 3.0, s.size)
    vert = rng.uniform(-1.0, 1.0, s.size)
    ps, plat, pvert = track.project(_offset_points(track, s, lat, vert))
    np.testing.assert_allclose(ps, s, rtol=0, atol=1e-8)
    np.testing.assert_allclose(plat, lat, rtol=0, atol=1e-8)
    np.testing.assert_allclose(pvert, vert, rtol=0, atol=1e-8)


def test_projection_round_trip_at_the_tube_edge(track):
    """|lat| up to 5 m, every 0.05 m of station: still the exact answer."""
    s = np.arange(-3.0, track.length_m + 3.0, 0.05)
    for lat0 in (-5.0, 5.0):
        lat = np.full(s.size, lat0)
        vert = np.full(s.size, 0.5)
        ps, plat, pvert = track.project(_offset_points(track, s, lat, vert))
        assert np.max(np.abs(ps - s)) < 1e-8
        assert np.max(np.abs(plat - lat)) < 1e-8
        assert np.max(np.abs(pvert - vert)) < 1e-8


def test_projection_exact_on_flat_straights_and_arcs():
    al = Alignment.from_params(TrackParams())
    rng = np.random.default_rng(2)
    s = _test_stations(al, rng)
    lat, vert = rng.uniform(-3, 3, s.size), rng.uniform(-1, 1, s.size)
    ps, plat, pvert = al.project(_offset_points(al, s, lat, vert))
    assert np.max(np.abs(ps - s)) < 1e-12
    assert np.max(np.abs(plat - lat)) < 1e-12
    assert np.max(np.abs(pvert - vert)) < 1e-12


def test_wheel_swept_at_constant_offset_projects_to_constant_lateral(track):
    s = np.r_[np.arange(-2.0, track.length_m + 2.0, 0.01), track.joints_m]
    for lat0, vert0 in ((0.85, 0.2), (-0.85, 0.2), (3.0, -0.4), (-3.0, -0.4)):
        lat, vert = np.full(s.size, lat0), np.full(s.size, vert0)
        ps, plat, pvert = track.project(_offset_points(track, s, lat, vert))
        assert np.max(np.abs(plat - lat0)) < 1e-9
        assert np.max(np.abs(pvert - vert0)) < 1e-9
        assert np.max(np.abs(ps - s)) < 1e-9


def test_projection_of_a_point_moving_across_joints_is_continuous():
    """A world point moved in tiny steps across each joint: s moves smoothly, lat steadily."""
    al = Alignment.from_params(TrackParams(transition_m=10.0))
    for j in al.joints_m:
        s = j + np.linspace(-1e-3, 1e-3, 2001)
        ps, plat, _ = al.project(_offset_points(al, s, np.full(s.size, 2.0), np.zeros(s.size)))
        assert np.all(np.diff(ps) > 0)
        assert np.max(np.abs(np.diff(ps) - np.diff(s))) < 1e-11


def test_extension_crossing_the_track_does_not_capture_it():
    """The end tangent of a 270-degree loop crosses the first straight at x = 35 m; points
    on that straight still project onto it (the extensions are a last resort)."""
    radius = 15.0
    al = Alignment([Straight(50.0), Arc(1.5 * math.pi * radius, radius), Straight(5.0)])
    end, rot = al.frame(al.length_m)
    np.testing.assert_allclose(end[:2] + 10.0 * rot[:2, 0], [35.0, 0.0], atol=1e-12)
    x = np.linspace(30.0, 40.0, 101)
    for y in (-2.0, 0.0, 2.0):
        s, lat, _ = al.project(np.stack([x, np.full_like(x, y), np.zeros_like(x)], axis=1))
        np.testing.assert_allclose(s, x, atol=1e-12)
        np.testing.assert_allclose(lat, y, atol=1e-12)
    s, lat, _ = al.project(end + 3.0 * rot[:, 0])                   # but beyond the end: extension
    assert (s, lat) == pytest.approx((al.length_m + 3.0, 0.0), abs=1e-12)


def test_lateral_sign_and_extrapolation():
    al = Alignment.from_params(TrackParams())
    s, lat, vert = al.project(np.array([10.0, 1.0, 0.3]))       # left of a +x straight
    assert (s, lat, vert) == pytest.approx((10.0, 1.0, 0.3), abs=1e-14)
    s, lat, vert = al.project(np.array([40.0, 49.0, 0.0]))      # 1 m from the curve centre
    assert lat == pytest.approx(R_DEFAULT - 1.0, abs=1e-12)     # far out, inside the turn: left
    s, lat, _ = al.project(np.array([-3.0, -0.5, 0.0]))          # before the start
    assert (s, lat) == pytest.approx((-3.0, -0.5), abs=1e-14)
    end, rot = al.frame(al.length_m)
    s, lat, _ = al.project(end + 7.0 * rot[:, 0] + 0.5 * rot[:, 1])
    assert (s, lat) == pytest.approx((al.length_m + 7.0, 0.5), abs=1e-12)


def test_scalar_projection_agrees_with_vectorised(track):
    rng = np.random.default_rng(3)
    s = _test_stations(track, rng, n=200)
    pts = _offset_points(track, s, rng.uniform(-4.0, 4.0, s.size), rng.uniform(-1.0, 1.0, s.size))
    vec = np.stack(track.project(pts), axis=1)
    one = np.array([track.project_scalar(*p) for p in pts])
    assert all(type(v) is float for v in track.project_scalar(*pts[0]))
    np.testing.assert_allclose(one, vec, rtol=0, atol=1e-11)


# --------------------------------------------------------------------------- shapes, polyline


def test_scalar_and_array_shapes():
    al = Alignment.from_params(TrackParams(transition_m=5.0))
    assert al.position(3.0).shape == (3,)
    assert al.tangent(3.0).shape == al.lateral(3.0).shape == (3,)
    assert isinstance(al.heading(3.0), float) and isinstance(al.curvature(3.0), float)
    origin, rot = al.frame(np.zeros((2, 4)))
    assert origin.shape == (2, 4, 3) and rot.shape == (2, 4, 3, 3)
    assert al.heading(np.zeros((2, 4))).shape == (2, 4)
    s, lat, vert = al.project(np.zeros((0, 3)))
    assert s.shape == lat.shape == vert.shape == (0,)
    s, lat, vert = al.project([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    assert s.shape == (2,)
    assert isinstance(al.project([1.0, 0.0, 0.0])[0], float)


def test_polyline_offsets():
    al = Alignment.from_params(TrackParams(transition_m=10.0, grade=0.03))
    pts = al.polyline(spacing_m=0.25, lateral_m=-0.85, vertical_m=0.1)
    assert pts.shape[1] == 3
    s, lat, vert = al.project(pts)
    assert s[0] == pytest.approx(0.0, abs=1e-9) and s[-1] == pytest.approx(al.length_m, abs=1e-9)
    assert np.max(np.diff(s)) <= 0.25 + 1e-9
    np.testing.assert_allclose(lat, -0.85, atol=1e-9)
    np.testing.assert_allclose(vert, 0.1, atol=1e-9)
    centre = al.polyline(spacing_m=1.0)
    np.testing.assert_allclose(centre, al.position(np.linspace(0.0, al.length_m, len(centre))), atol=1e-12)


def test_warm_started_projection_equals_the_full_scan():
    """project_point_near with any row guess gives the full scan's answer (it only skips work)."""
    from maglev_mj.params import TrackParams
    from maglev_mj.track import project_point, project_point_near

    al = Alignment.from_params(TrackParams())
    tables = al.tables
    rng = np.random.default_rng(7)
    s = rng.uniform(-2.0, al.length_m + 2.0, 400)
    origin, rot = al.frame(s)
    pts = origin + rng.uniform(-1.5, 1.5, (400, 1)) * rot[:, :, 1] + rng.uniform(-0.5, 0.5, (400, 1)) * rot[:, :, 2]
    for p in pts:
        full = project_point(*tables, *p)
        for guess in range(-1, len(tables[0])):
            near = project_point_near(*tables, *p, guess)
            assert np.allclose(near[:3], full, atol=1e-9), (p, guess, near, full)


@pytest.mark.parametrize("track", [dict(), dict(transition_m=10.0), dict(transition_m=10.0, grade=0.03), None],
                         ids=["arcs", "clothoids", "graded", "canted_vertical"])
def test_projection_heading_is_the_frame_at_the_projected_station(track):
    """The plant's axes (heading from the projection, no trig on lines and arcs) are the
    alignment's frame at the station the point projects to, to rounding."""
    from maglev_mj.params import TrackParams
    from maglev_mj.track import project_axes_near

    al = Alignment.from_params(TrackParams(**track)) if track is not None else _canted_vertical()
    tables = al.tables
    rng = np.random.default_rng(11)
    s = rng.uniform(0.0, al.length_m, 300)
    origin, rot = al.frame(s)
    pts = origin + rng.uniform(-1.5, 1.5, (300, 1)) * rot[:, :, 1] + rng.uniform(-0.5, 0.5, (300, 1)) * rot[:, :, 2]
    guesses = np.where(rng.uniform(size=300) < 0.5, np.nan, s + rng.uniform(-0.05, 0.05, 300))
    for p, guess, s_guess in zip(pts, rng.integers(-1, len(tables[0]), 300), guesses):
        sk, lat, vert, _, *axes = project_axes_near(*tables, *p, int(guess), s_guess)
        axes = np.array(axes).reshape(3, 3).T  # columns t, n, u
        np.testing.assert_allclose((lat, vert), al.project(p)[1:], rtol=0, atol=1e-12)
        _, want = al.frame(np.array([sk]))
        np.testing.assert_allclose(axes, want[0], atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(axes), 1.0, atol=1e-12)


@pytest.mark.parametrize("track", [dict(), dict(transition_m=10.0), dict(transition_m=10.0, grade=0.03), None],
                         ids=["arcs", "clothoids", "graded", "canted_vertical"])
def test_projection_from_a_station_guess_equals_the_full_scan(track):
    """The plant's projection warm-started at a station guess (its last station extrapolated)
    gives the full scan's answer: the guess's row, a neighbour's, or far off (Newton moves row
    by row), and a guess outside the guessed row (ignored)."""
    from maglev_mj.track import project_axes_near, project_point

    al = Alignment.from_params(TrackParams(**track)) if track is not None else _canted_vertical()
    tables = al.tables
    rng = np.random.default_rng(13)
    s = rng.uniform(-2.0, al.length_m + 2.0, 300)
    origin, rot = al.frame(s)
    pts = origin + rng.uniform(-1.5, 1.5, (300, 1)) * rot[:, :, 1] + rng.uniform(-0.5, 0.5, (300, 1)) * rot[:, :, 2]
    bounds = tables[1][1:, 0]
    for p, si in zip(pts, s):
        full = project_point(*tables, *p)
        row = int(np.searchsorted(bounds, si, side="right"))
        others = [g for g in (row - 2, row - 1, row + 1, row + 2) if 0 <= g <= len(bounds)]
        mid = [tables[1][g, 0] + (0.5 * tables[1][g, 2] if np.isfinite(tables[1][g, 2]) else 0.0) - (
            1.0 if g == 0 else 0.0) for g in others]            # inside row g (the extensions: 1 m in)
        for guess, s_guess in [(row, si + 1e-8), (row, si + 0.01), (row, si - 3.0), (row, si + 1e3),
                               *((g, si) for g in others), *zip(others, mid)]:
            near = project_axes_near(*tables, *p, guess, s_guess)
            np.testing.assert_allclose(near[:3], full, rtol=0, atol=1e-12, err_msg=f"{p} {guess} {s_guess}")


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")  # quad's own roundoff note at 1e-15
@pytest.mark.parametrize("length, k0, k1", [(20.0, 0.0, 0.04), (40.0, 0.0, -1 / 150), (25.0, 1 / 30, -1 / 40),
                                            (10.0, 0.1, 0.0), (60.0, 0.0, 0.04), (5.0, -0.2, 0.0),
                                            (20.0, 0.05, 0.0500001)])
def test_clothoid_plan_series_against_quadrature(length, k0, k1):
    """The compiled projection's plan curve of a clothoid row (its power series about the row's
    mid-station, no trigonometry) against adaptive quadrature of exp(i theta) at 1e-15: position
    within 1e-14 m and heading (cos, sin) within 1e-15 over each row and a quarter row beyond its
    ends (where Newton may look before moving on); the 8-node Gauss-Legendre rule the kernel used
    before (still the tables' and Alignment.frame's) within 1e-13 m. Measured: series 3.6e-15 m
    and 2e-16, Gauss-Legendre 1.8e-14 m (the S-curve)."""
    from maglev_mj.track import _local_xy, _series_xy

    al = Alignment([Clothoid(length, k0, k1)])
    _, geom, _, _, ser = al.tables
    c = (k1 - k0) / length
    for r in range(1, len(geom) - 1):           # the clothoid's rows (row 0, -1: the extensions)
        s0, lo, hi, k0r = geom[r, 0], geom[r, 1], geom[r, 2], geom[r, 6]
        assert geom[r, 7] == c and ser[r, 2] > 0
        for u in np.linspace(lo - 0.25 * hi, 1.25 * hi, 41):
            def theta(t):
                return k0r * t + 0.5 * c * t * t

            x = quad(lambda t: math.cos(theta(t)), 0.0, u, epsabs=1e-15, epsrel=1e-15, limit=200)[0]
            y = quad(lambda t: math.sin(theta(t)), 0.0, u, epsabs=1e-15, epsrel=1e-15, limit=200)[0]
            sx, sy, ct, st = _series_xy(ser, r, u)
            assert abs(complex(sx, sy) - complex(x, y)) < 1e-14, (r, u, sx - x, sy - y)
            assert abs(complex(ct, st) - np.exp(1j * theta(u))) < 1e-15, (r, u)
            if lo <= u <= hi:
                gl = _local_xy(np.array([u]), np.array([k0r]), np.array([c]))[0]
                assert abs(gl - complex(x, y)) < 1e-13
