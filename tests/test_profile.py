"""Jerk-limited rest-to-rest motion profile (maglev_mj.control.profile)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from maglev_mj.control.profile import Profile
from maglev_mj.params import Params

BASE = dict(distance_m=114.0, v_max_m_s=10.0, a_max_m_s2=1.6, jerk_m_s3=1.6,
            start_time_s=0.5, start_station_m=3.0)
# Floating-point slack on the limits: states are sums of O(10-100) terms (~1e-14 error).
LIMIT_TOL = 1e-12


def plan(**kw):
    return Profile.plan(**{**BASE, **kw})


def dense(prof, n=200_001, pad=1.0):
    # uniform grid plus the segment boundaries, where the triangular peaks are
    t = np.sort(np.concatenate([np.linspace(prof.start_time_s - pad, prof.end_time_s + pad, n),
                                prof.segment_times_s]))
    return (t, *prof.sample_array(t))


# ---------------------------------------------------------------- the paper's trip


def test_baseline_closed_form():
    # a_max reached after A/J = 1 s of jerk; 10/1.6 - 1 = 5.25 s at 1.6 m/s^2; accel phase
    # 7.25 s covering 10 * 7.25 / 2 = 36.25 m; twice that is 72.5 m, leaving 41.5 m of
    # cruise at 10 m/s = 4.15 s; total 2 * 7.25 + 4.15 = 18.65 s.
    p = plan()
    assert p.peak_speed_m_s == 10.0 and p.peak_accel_m_s2 == 1.6
    assert p.jerk_time_s == pytest.approx(1.0, abs=1e-12)
    assert p.const_accel_time_s == pytest.approx(5.25, abs=1e-12)
    assert p.cruise_time_s == pytest.approx(4.15, abs=1e-12)
    assert p.segment_durations_s == pytest.approx((1.0, 5.25, 1.0, 4.15, 1.0, 5.25, 1.0), abs=1e-12)
    assert p.duration_s == pytest.approx(18.65, abs=1e-12)
    assert p.end_time_s == pytest.approx(19.15, abs=1e-12)
    # states at hand-computed instants: end of first jerk (v = J/2, s = J/6), end of accel phase
    s, v, a, j = p.sample(0.5 + 1.0)
    assert (s, v, a) == pytest.approx((3.0 + 1.6 / 6, 0.8, 1.6), abs=1e-12)
    s, v, a, j = p.sample(0.5 + 7.25)
    assert (s, v, a, j) == pytest.approx((3.0 + 36.25, 10.0, 0.0, 0.0), abs=1e-12)


def test_from_params_is_the_baseline():
    p = Profile.from_params(Params())
    assert p == plan()
    assert p.distance_m == 114.0 and p.start_station_m == 3.0 and p.start_time_s == 0.5


def test_from_params_follows_the_scenario():
    pr = Params().replace({"profile.jerk_m_s3": 1.0, "profile.start_station_m": 4.0,
                           "track.straight_out_m": 30.0, "profile.start_delay_s": 1.0})
    p = Profile.from_params(pr)
    assert p.distance_m == 110.0 - 4.0 - 3.0 and p.jerk_m_s3 == 1.0
    assert p.sample(1.0)[0] == 4.0 and p.sample(1e3)[0] == 107.0


def test_baseline_ends_at_rest_at_the_end_station():
    p = plan()
    # the last segment's cubic (just before the end) and the rest state after it
    s, v, a, _ = p.sample(p.end_time_s - 1e-12)
    assert abs(s - 117.0) < 1e-9 and abs(v) < 1e-9 and abs(a) < 1e-9
    for t in (p.end_time_s, p.end_time_s + 1.0, 1e6):
        assert p.sample(t) == (117.0, 0.0, 0.0, 0.0)
    for t in (-1e6, 0.0, 0.5 - 1e-12):
        assert p.sample(t) == (3.0, 0.0, 0.0, 0.0)


def test_baseline_distance_by_integrating_speed():
    # independent of the cubic for position: quad of the speed over each segment
    p = plan()
    tb = p.segment_times_s
    covered = sum(quad(lambda t: p.sample(t)[1], a, b, epsabs=1e-13, epsrel=1e-13)[0]
                  for a, b in zip(tb[:-1], tb[1:]) if b > a)
    assert covered == pytest.approx(114.0, abs=1e-9)


@pytest.mark.parametrize("kw", [{}, {"distance_m": 10.0}, {"distance_m": 2.0}, {"v_max_m_s": 1.0},
                                {"jerk_m_s3": 1.0}, {"jerk_m_s3": 20.0}])
def test_never_exceeds_the_limits(kw):
    p = plan(**kw)
    t, s, v, a, j = dense(p)
    assert v.max() <= p.v_max_m_s + LIMIT_TOL and v.min() >= -LIMIT_TOL
    assert np.abs(a).max() <= p.a_max_m_s2 + LIMIT_TOL
    assert np.abs(j).max() <= p.jerk_m_s3
    assert np.all(np.diff(s) >= -LIMIT_TOL)              # never moves backwards
    assert s.min() >= p.start_station_m - LIMIT_TOL and s.max() <= p.end_station_m + LIMIT_TOL
    # and the grid reaches the peaks the plan reports
    assert v.max() == pytest.approx(p.peak_speed_m_s, abs=1e-9)
    assert np.abs(a).max() == pytest.approx(p.peak_accel_m_s2, abs=1e-9)


@pytest.mark.parametrize("kw", [{}, {"distance_m": 10.0}, {"distance_m": 2.0}, {"v_max_m_s": 1.0}])
def test_continuous_at_every_segment_boundary(kw):
    # Extrapolate each side's cubic (from sample() a little way off the boundary) to the
    # boundary: both polynomials must meet there in position, speed and acceleration.
    p = plan(**kw)
    h = 1e-3
    for tb in p.segment_times_s:
        s_l, v_l, a_l, j_l = p.sample(tb - h)
        s_r, v_r, a_r, j_r = p.sample(tb + h)
        left = (s_l + v_l * h + a_l * h * h / 2 + j_l * h ** 3 / 6, v_l + a_l * h + j_l * h * h / 2, a_l + j_l * h)
        right = (s_r - v_r * h + a_r * h * h / 2 - j_r * h ** 3 / 6, v_r - a_r * h + j_r * h * h / 2, a_r - j_r * h)
        for x, y in zip(left, right):
            assert abs(x - y) < 1e-9, (tb, left, right)


@pytest.mark.parametrize("kw", [{}, {"distance_m": 10.0}, {"v_max_m_s": 1.0}])
def test_derivatives_by_finite_differences(kw):
    p = plan(**kw)
    h = 1e-4
    t = np.linspace(p.start_time_s - 0.5, p.end_time_s + 0.5, 20_001)
    # central differences are exact to O(h^2 * jerk) inside a segment; skip points whose
    # stencil straddles a boundary (where the next derivative jumps)
    keep = np.all(np.abs(t[:, None] - np.asarray(p.segment_times_s)[None, :]) > 2 * h, axis=1)
    t = t[keep]
    s, v, a, j = p.sample_array(t)
    sp, vp, ap, _ = p.sample_array(t + h)
    sm, vm, am, _ = p.sample_array(t - h)
    assert np.abs((sp - sm) / (2 * h) - v).max() < 1e-7     # error J h^2/6 ~ 3e-9, rounding ~1e-10
    assert np.abs((vp - vm) / (2 * h) - a).max() < 1e-7
    assert np.abs((ap - am) / (2 * h) - j).max() < 1e-7


# ---------------------------------------------------------------- shortened trips


def test_short_distance_lowers_peak_speed():
    # 10 m > 2 A^3 / J^2 = 3.2 m: a_max still reached, V^2 + (A^2/J) V - A D = 0
    p = plan(distance_m=10.0)
    v_expect = (-1.6 + math.sqrt(1.6 ** 2 + 4 * 1.6 * 10.0)) / 2
    assert p.peak_speed_m_s == pytest.approx(v_expect, rel=1e-12) and p.peak_speed_m_s < 10.0
    assert p.peak_accel_m_s2 == 1.6 and p.cruise_time_s == 0.0
    s, v, a, _ = p.sample(p.end_time_s - 1e-12)
    assert abs(s - 13.0) < 1e-9 and abs(v) < 1e-9 and abs(a) < 1e-9
    assert p.sample(p.end_time_s) == (13.0, 0.0, 0.0, 0.0)
    # peak speed is reached at mid-trip
    assert p.sample(p.start_time_s + p.duration_s / 2)[1] == pytest.approx(p.peak_speed_m_s, abs=1e-12)


def test_very_short_distance_lowers_peak_acceleration_too():
    # 2 m < 3.2 m: neither limit reached, V = (D sqrt(J) / 2)^(2/3), a_peak = sqrt(V J)
    p = plan(distance_m=2.0)
    v_expect = (2.0 * math.sqrt(1.6) / 2) ** (2 / 3)
    assert p.peak_speed_m_s == pytest.approx(v_expect, rel=1e-12)
    assert p.peak_accel_m_s2 == pytest.approx(math.sqrt(v_expect * 1.6), rel=1e-12)
    assert p.peak_accel_m_s2 < 1.6
    assert p.const_accel_time_s == 0.0 and p.cruise_time_s == 0.0
    assert p.duration_s == pytest.approx(4 * math.sqrt(v_expect / 1.6), rel=1e-12)
    assert abs(p.sample(p.end_time_s - 1e-12)[0] - 5.0) < 1e-9


@pytest.mark.parametrize("d", [1e-6, 0.01, 0.5, 3.2 - 1e-9, 3.2, 3.2 + 1e-9, 5.0, 50.0,
                               72.5 - 1e-9, 72.5, 72.5 + 1e-9, 200.0, 1e4])
def test_any_distance_ends_exactly_there(d):
    # across both regime thresholds (3.2 m: a_max just reached; 72.5 m: v_max just reached)
    p = plan(distance_m=d)
    s, v, a, _ = p.sample(p.end_time_s - 1e-12)
    assert abs(s - (3.0 + d)) < 1e-9 and abs(v) < 1e-9 and abs(a) < 1e-9
    assert p.peak_speed_m_s <= 10.0 and p.peak_accel_m_s2 <= 1.6
    covered = p.peak_speed_m_s * (p.accel_time_s + p.cruise_time_s)
    assert covered == pytest.approx(d, rel=1e-12)
    assert (p.cruise_time_s > 0) == (d > 72.5) or d == 72.5


def test_peak_speed_grows_with_distance_and_is_continuous():
    ds = np.linspace(0.01, 120.0, 2000)
    v = np.array([plan(distance_m=d).peak_speed_m_s for d in ds])
    assert np.all(np.diff(v) >= 0) and v[-1] == 10.0
    assert np.abs(np.diff(v)).max() < 0.1


def test_zero_distance_stays_at_rest():
    p = plan(distance_m=0.0)
    assert p.duration_s == 0.0
    assert p.sample(0.5) == (3.0, 0.0, 0.0, 0.0)


# ---------------------------------------------------------------- limits


def test_small_v_max_never_reaches_a_max():
    # v_max = 1 < A^2/J = 1.6: triangular acceleration, peak sqrt(v J), jerk time sqrt(v / J)
    p = plan(v_max_m_s=1.0)
    assert p.peak_speed_m_s == 1.0
    assert p.peak_accel_m_s2 == pytest.approx(math.sqrt(1.6), rel=1e-12)
    assert p.peak_accel_m_s2 < 1.6
    assert p.const_accel_time_s == 0.0
    tj = math.sqrt(1.0 / 1.6)
    assert p.jerk_time_s == pytest.approx(tj, rel=1e-12)
    # accel phase covers 1 * 2 tj / 2 m; twice that, rest cruised at 1 m/s
    assert p.duration_s == pytest.approx(4 * tj + (114.0 - 2 * tj), rel=1e-12)
    t, s, v, a, j = dense(p)
    assert np.abs(a).max() < 1.6 - 0.3


def test_lower_jerk_takes_longer():
    p16, p10 = plan(jerk_m_s3=1.6), plan(jerk_m_s3=1.0)
    # J = 1: jerk 1.6 s, 4.65 s at a_max, accel phase 7.85 s / 39.25 m, cruise 3.55 s -> 19.25 s
    assert p10.duration_s == pytest.approx(19.25, abs=1e-12)
    assert p10.duration_s > p16.duration_s + 0.5
    assert p10.peak_speed_m_s == p16.peak_speed_m_s == 10.0


def test_bad_input_is_refused():
    for kw in ({"distance_m": -1.0}, {"v_max_m_s": 0.0}, {"a_max_m_s2": -1.0},
               {"jerk_m_s3": float("nan")}, {"start_time_s": float("inf")}):
        with pytest.raises(ValueError):
            plan(**kw)
    with pytest.raises(ValueError, match="inconsistent"):
        Profile(**{**BASE, "peak_speed_m_s": 10.0, "peak_accel_m_s2": 1.6, "jerk_time_s": 1.0,
                   "const_accel_time_s": 5.25, "cruise_time_s": 5.0})
    with pytest.raises(ValueError):
        plan().sample(float("nan"))


# ---------------------------------------------------------------- scalar vs array


@pytest.mark.parametrize("kw", [{}, {"distance_m": 2.0}, {"v_max_m_s": 1.0}])
def test_scalar_and_array_agree(kw):
    p = plan(**kw)
    rng = np.random.default_rng(0)
    t = np.concatenate([rng.uniform(p.start_time_s - 1, p.end_time_s + 1, 2000),
                        np.asarray(p.segment_times_s), [-1e9, 1e9]])
    arrays = p.sample_array(t)
    scalars = np.array([p.sample(float(x)) for x in t]).T
    for got, want in zip(arrays, scalars):
        assert np.array_equal(got, want)
    assert all(isinstance(x, float) for x in p.sample(3.0))
    # shape preserved, NaN propagated
    out = p.sample_array(np.array([[0.0, np.nan], [5.0, 30.0]]))
    assert all(o.shape == (2, 2) for o in out) and all(np.isnan(o[0, 1]) for o in out)
