"""Sensors (quantisation, latency, faults) and the position observer against truth."""

import math

import numpy as np
import pytest

from maglev_mj.control.profile import Profile
from maglev_mj.params import Params
from maglev_mj.sensing.estimator import PositionEstimator, observer_gains
from maglev_mj.sensing.sensors import Sensors


def make_sensors(overrides=None, n_seg=4):
    p = Params().replace(overrides or {})
    return p, Sensors(p, n_segments=n_seg, n_drives=1, n_periods=1000)


def test_position_is_quantised_to_the_last_mark():
    p, s = make_sensors()
    for x in np.linspace(0.0, 2.0, 777):
        r = s.position_reading(float(x), 0.0)
        assert r <= x + 1e-12 < r + p.sensors.position_step_m + 1e-12
        assert abs(r / p.sensors.position_step_m - round(r / p.sensors.position_step_m)) < 1e-9


def test_missing_pulse_fault_offsets_the_reading_for_its_duration():
    p, s = make_sensors({"faults.missing_pulse_period_s": 2.0})
    x = 10.0
    clean = s.position_reading(x, 1.0)
    assert s.position_reading(x, 2.01) == pytest.approx(clean - 0.02)
    assert s.position_reading(x, 2.049) == pytest.approx(clean - 0.02)
    assert s.position_reading(x, 2.051) == pytest.approx(clean)
    assert s.position_reading(x, 4.02) == pytest.approx(clean - 0.02)


def test_gap_sensor_latency_and_noise():
    p, s = make_sensors({"sensors.gap_delay_s": 0.0006, "sensors.gap_noise_m": 1e-4, "sim.seed": 3})
    delay = 3  # 0.6 ms at 5 kHz
    outs = []
    for k in range(600):
        g = np.full(4, 0.02 + 1e-3 * k)
        outs.append(s.read(time_s=k * 2e-4, station_m=3.0, lev_gap_m=g, lateral_m=np.zeros(4),
                           line_current_a=[0j], dc_link_v=1200.0).lev_gap_m)
    outs = np.array(outs)
    err = outs[delay:, 0] - (0.02 + 1e-3 * np.arange(600 - delay))
    assert abs(err.mean()) < 3 * 1e-4 / math.sqrt(len(err))
    assert err.std() == pytest.approx(1e-4, rel=0.1)
    # same seed, same noise
    _, s2 = make_sensors({"sensors.gap_delay_s": 0.0006, "sensors.gap_noise_m": 1e-4, "sim.seed": 3})
    r2 = s2.read(time_s=0.0, station_m=3.0, lev_gap_m=np.full(4, 0.02), lateral_m=np.zeros(4),
                 line_current_a=[0j], dc_link_v=1200.0)
    assert r2.lev_gap_m[0] == outs[0, 0]


def test_observer_gains_reach_deadbeat_for_rare_marks():
    l1, l2 = observer_gains(2 * math.pi * 8, 0.8, 10.0)
    assert l1 == pytest.approx(1.0) and l2 * 10.0 == pytest.approx(1.0, abs=1e-6)
    l1, l2 = observer_gains(2 * math.pi * 8, 0.8, 2e-4)
    assert 0 < l1 < 0.02


def test_estimator_tracks_the_baseline_profile_within_a_mark():
    """Lag and error of the observer against truth over the jerk-limited run."""
    p = Params()
    prof = Profile.from_params(p)
    dt = p.pwm_period_s
    _, sens = make_sensors()
    est = PositionEstimator(period_s=dt, bandwidth_hz=p.controller.estimator_bandwidth_hz,
                            initial_position_m=p.profile.start_station_m)
    errs, verrs = [], []
    for k in range(int(prof.end_time_s / dt) + 2000):
        t = k * dt
        x, v, a, _ = prof.sample(t)
        # the model acceleration is imperfect: 10% gain error, as a thrust/mass estimate would be
        est.update(sens.position_reading(x, t), p.sensors.position_step_m, 0.9 * a)
        errs.append(est.x - x)
        verrs.append(est.v - v)
    errs, verrs = np.array(errs), np.array(verrs)
    # the paper: stable operation needs the position within 18 mm; the observer keeps it
    # within a third of that (measured here: 2.4 mm max, 0.6 mm rms, 0.04 m/s)
    assert np.max(np.abs(errs)) < p.sensors.position_step_m / 3
    moving = slice(int(2.0 / dt), int((prof.end_time_s - 1.0) / dt))
    assert np.sqrt(np.mean(errs[moving] ** 2)) < 0.0015
    assert np.max(np.abs(verrs[moving])) < 0.1
    assert abs(errs[-1]) < p.sensors.position_step_m and abs(verrs[-1]) < 0.02


def test_a_stalled_vehicles_estimate_comes_back_into_its_cell_after_half_a_second():
    """The vehicle has stopped (its reading fixed) while the estimate says 2 m/s and the model accelerates at 1 m/s^2
    (the drives' gates blocked, the command not): the gated observer coasts on the model (a fixed reading at speed
    is a missed mark, not a stop) until no mark has been crossed for 0.5 s; then it believes the reading: the
    estimate on the cell's edge, the speed within a mark over the time since the last crossing, and from then on
    held there. The observer that follows every reading was pulled into the cell all along
    (overshooting it by 17 mm, back within 0.2 s), and a 0.1 s loss of marks at 10 m/s is no stall (the estimate
    coasts on through it)."""
    dt, mark = 2e-4, 0.018
    gated = PositionEstimator(period_s=dt, bandwidth_hz=8.0, initial_position_m=1.0, gate_fraction=0.25)
    follow = PositionEstimator(period_s=dt, bandwidth_hz=8.0, initial_position_m=1.0)
    reading = 0.990  # the cell [0.990, 1.008)
    for est in (gated, follow):
        est.update(reading, mark, 0.0)
        est.state[1] = 2.0
    xs, vs, fx = [], [], []
    for _ in range(int(1.0 / dt)):
        gated.update(reading, mark, 1.0)
        follow.update(reading, mark, 1.0)
        xs.append(gated.x)
        vs.append(gated.v)
        fx.append(follow.x)
    xs, vs = np.array(xs), np.array(vs)
    k_stall = 1000 + int(np.argmax(xs[1000:] <= reading + mark))  # the period at which 0.5 s have passed since the last mark
    assert abs(k_stall - (round(0.5 / dt) - 1)) <= 1
    assert xs[k_stall - 1] > reading + 1.1 and vs[k_stall - 1] > 2.49  # coasting: 1.13 m ahead at 2.5 m/s
    assert xs[k_stall] == pytest.approx(reading + mark) and vs[k_stall] == pytest.approx(mark / 0.5, rel=1e-3)
    # from then on held at the cell (within a millimetre) and below the reversal speed, the model's push notwithstanding
    assert np.all(np.abs(xs[k_stall:] - (reading + mark)) < 1e-3) and np.all(np.abs(vs[k_stall:]) < 0.2)
    assert max(fx) < reading + 0.04 and max(fx[1000:]) < reading + mark + 1e-3  # pulled back into the cell at once
    # at 10 m/s, marks lost for 0.1 s: the estimate coasts on (no stall), 1 m on, as the vehicle does
    moving = PositionEstimator(period_s=dt, bandwidth_hz=8.0, initial_position_m=0.0, gate_fraction=0.25)
    x = 0.0
    moving.state[1] = 10.0
    for k in range(int(0.5 / dt)):
        x += 10.0 * dt
        lost = 0.2 <= k * dt < 0.3
        r = math.floor((0.2 * 10.0 if lost else x) / mark) * mark
        moving.update(r, mark, 0.0)
        if lost:
            assert moving.v == pytest.approx(10.0)
    assert moving.x == pytest.approx(x, abs=mark)


def _count(s, stations, times):
    return [s.position_reading(float(x), float(t)) for x, t in zip(stations, times)]


def test_lost_marks_offset_the_count_until_the_next_432mm_reset():
    """Marks lost for 0.1 s at 1 m/s (5.6 marks): the count is short by the marks missed until the
    vehicle crosses the next reset mark (every 432 mm, 24 marks), then it is right again."""
    step = 0.018
    p, s = make_sensors({"faults.marks_lost_s": 1.0, "faults.marks_lost_duration_s": 0.1})
    t = np.arange(0.0, 2.0, 2e-4)
    x = 10.0 + 1.0 * t  # 1 m/s from 10 m: resets at multiples of 0.432 m (10.368, 10.8, 11.232, ...)
    r = np.array(_count(s, x, t))
    true = np.floor(x / step) * step
    err = true - r
    assert np.max(np.abs(err[t < 1.0])) < 1e-9  # counted exactly before the loss
    missed = np.floor(11.1 / step) - np.floor(11.0 / step)  # 11.0 to 11.1 m: 5 marks not counted
    after = (t > 1.1) & (x < 11.232)
    assert np.allclose(err[after], missed * step, atol=1e-9)
    assert np.max(np.abs(err[x > 11.232 + 1e-6])) < 1e-9  # the reset at 11.232 m restores it


def test_the_count_follows_the_vehicle_both_ways():
    p, s = make_sensors()
    x = np.concatenate([np.linspace(5.0, 6.0, 3000), np.linspace(6.0, 4.9, 3000)])
    r = np.array(_count(s, x, np.zeros_like(x)))
    np.testing.assert_allclose(r, np.floor(x / 0.018) * 0.018, atol=1e-9)


@pytest.mark.parametrize("mode", ["stuck", "dead"])
def test_a_failed_gap_sensor_holds_or_reads_zero(mode):
    p, s = make_sensors({"faults.gap_sensor_fault_s": 0.01, "faults.gap_sensor_index": 2,
                         "faults.gap_sensor_mode": mode, "sensors.gap_noise_m": 0.0})
    seen = []
    for k in range(200):
        t = k * 2e-4
        gaps = np.full(4, 0.025 + 0.01 * t)  # rising
        r = s.read(time_s=t, station_m=0.0, lev_gap_m=gaps, lateral_m=np.zeros(4), line_current_a=[0j],
                   dc_link_v=1200.0)
        seen.append(r.lev_gap_m.copy())
    seen = np.array(seen)
    late = np.arange(200) * 2e-4 > 0.01
    assert np.all(np.diff(seen[late][:, 0]) > 0)  # the others go on reading
    if mode == "dead":
        assert np.all(seen[late][:, 2] == 0.0)
    else:
        held = seen[late][:, 2]
        assert np.all(held == held[0]) and held[0] == pytest.approx(0.025 + 0.01 * (0.01 - 2e-4), abs=1e-9)  # its last output, one period late


def test_noise_blocks_first_numpys_then_seeded_ziggurat():
    """The first noise block is numpy's standard_normal from sim.seed, as every run so far drew it
    (bit for bit); the later blocks (maglev_mj.sensing.ziggurat) are the same from the same seed,
    differ for another, and have each sensor's rms."""
    from maglev_mj.sensing.sensors import NOISE_BLOCK_PERIODS

    over = {"sensors.gap_noise_m": 1e-4, "sensors.current_noise_a": 2.0, "sensors.dc_link_noise_v": 1.0,
            "sim.seed": 9}
    p = Params().replace(over)
    n = NOISE_BLOCK_PERIODS

    def sensors(seed=9):
        return Sensors(p.replace({"sim.seed": seed}), n_segments=3, n_drives=2, n_periods=3 * n)

    s = sensors()
    rng = np.random.default_rng(9)
    gap, cur_z, dc = rng.standard_normal((n, 6)), rng.standard_normal((n, 4)), rng.standard_normal(n)
    np.testing.assert_array_equal(s.kernel.gap_noise_m, gap * 1e-4)
    sig = 2.0 * math.sqrt(2.0 / 3.0)
    np.testing.assert_array_equal(s.kernel.current_noise_a, cur_z[:, :2] * sig + 1j * (cur_z[:, 2:] * sig))
    np.testing.assert_array_equal(s.kernel.dc_link_noise_v, dc * 1.0)
    blocks = []
    for _ in range(2):
        s.next_noise_block()
        k = s.kernel
        blocks.append((k.gap_noise_m.copy(), k.current_noise_a.copy(), k.dc_link_noise_v.copy()))
        assert s.noise_base == len(blocks) * n
    again = sensors()
    for b in blocks:
        again.next_noise_block()
        for mine, theirs in zip(b, (again.kernel.gap_noise_m, again.kernel.current_noise_a,
                                    again.kernel.dc_link_noise_v)):
            np.testing.assert_array_equal(mine, theirs)
    other = sensors(10)
    other.next_noise_block()
    assert not np.any(other.kernel.gap_noise_m == blocks[0][0])
    assert not np.any(blocks[1][0] == blocks[0][0])
    for (g, c, d) in blocks:       # rms within 4 standard errors (sqrt(1 / (2 N)) relative)
        for x, rms in ((g, 1e-4), (c.real, sig), (c.imag, sig), (d, 1.0)):
            assert abs(x.std() / rms - 1.0) < 4.0 / math.sqrt(2 * x.size), (rms, x.std())
            assert abs(x.mean()) < 4.0 * rms / math.sqrt(x.size)
        assert abs(np.corrcoef(c.real[:, 0], c.imag[:, 0])[0, 1]) < 4.0 / math.sqrt(n)


def test_ziggurat_is_the_standard_normal_distribution():
    """4 million numbers of the compiled ziggurat against N(0, 1) (seeded, so the test is
    deterministic): Kolmogorov-Smirnov against the normal CDF and, two-sample, against numpy's
    standard_normal; mean, variance, skewness and kurtosis within 4 standard errors; the mass
    beyond the base layer's edge r = 3.654 (the tail method) and beyond 2 and 4.5 within 4
    binomial standard deviations; lag-1 correlation within 4 standard errors; the scale applied."""
    from scipy import stats

    from maglev_mj.sensing.ziggurat import _R, standard_normal_into

    n = 4_000_000
    z = np.empty(n)
    standard_normal_into(np.random.PCG64(2024), z)
    assert stats.kstest(z, "norm").pvalue > 1e-3
    ref = np.random.default_rng(2025).standard_normal(n)
    assert stats.ks_2samp(z, ref).pvalue > 1e-3
    se = 1.0 / math.sqrt(n)
    assert abs(z.mean()) < 4 * se
    assert abs(z.var() - 1.0) < 4 * math.sqrt(2.0) * se
    assert abs(stats.skew(z)) < 4 * math.sqrt(6.0) * se
    assert abs(stats.kurtosis(z)) < 4 * math.sqrt(24.0) * se
    for edge in (2.0, _R, 4.5):
        p = 2.0 * stats.norm.sf(edge)
        assert abs(np.mean(np.abs(z) > edge) - p) < 4 * math.sqrt(p * (1 - p) / n), edge
    assert abs(np.mean(z > 0) - 0.5) < 4 * 0.5 * se
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 4 * se
    scaled = np.empty((1000, 3))
    standard_normal_into(np.random.PCG64(2024), scaled, 0.5)
    np.testing.assert_array_equal(scaled.reshape(-1), 0.5 * z[:3000])
    with pytest.raises(ValueError, match="C-contiguous float64"):
        standard_normal_into(np.random.PCG64(1), np.empty((4, 4))[:, 0])


def test_a_reacquired_estimate_takes_the_speed_the_marks_show_and_a_standing_one_its_cell():
    """The model is not the vehicle: here it says 3 m/s^2 more than the vehicle's 0.5 (a drive that cannot deliver
    its command, a grade it does not know: the 15 % grade's 1.5 m/s^2). Starting at 0.3 m/s the marks come 60 ms
    apart, the model runs the estimate past the 4.5 mm gate between them, the marks are rejected, and after 0.1 s
    the next crossing is believed: the estimate on the mark and its speed less its drift over the rejected time. So
    it stays with the vehicle over 3 s, within 10 cm and 1 m/s (keeping the model's speed, as before, it ran
    1 m ahead and 9 m/s fast). A vehicle come to rest just after a rejected crossing crosses no mark again: the reading's cell is
    believed 0.1 s on (the estimate had been stuck one cell behind for good)."""
    dt, mark = 2e-4, 0.018
    est = PositionEstimator(period_s=dt, bandwidth_hz=8.0, initial_position_m=10.0, gate_fraction=0.25)
    x, v = 10.0, 0.3
    est.update(math.floor(x / mark) * mark, mark, 0.0)
    est.state[1] = v
    xerr, verr = [], []
    for _ in range(int(3.0 / dt)):
        v += 0.5 * dt
        x += v * dt
        est.update(math.floor(x / mark + 1e-9) * mark, mark, 3.5)
        xerr.append(est.x - x)
        verr.append(est.v - v)
    # the model's 3 m/s^2 over the 0.1 s rejected and about as long again before the error passes the gate: 0.6 m/s
    assert np.max(np.abs(xerr)) < 0.1 and np.max(np.abs(verr)) < 1.0
    assert abs(xerr[-1]) < mark and abs(verr[-1]) < 0.2  # and with it at the end
    # at rest one cell ahead of a stuck estimate: its last crossing rejected (the estimate 40 mm behind)
    still = PositionEstimator(period_s=dt, bandwidth_hz=8.0, initial_position_m=5.0, gate_fraction=0.25)
    still.update(4.986, mark, 0.0)  # the cell [4.986, 5.004)
    still.state[0], still.state[1] = 4.99, 0.0
    still.update(5.004, mark, 0.0)  # one mark crossed, 14 mm past the estimate: beyond the 4.5 mm gate, rejected
    assert still.x < 5.0
    xs = []
    for _ in range(int(0.3 / dt)):
        still.update(5.004, mark, 0.0)
        xs.append(still.x)
    k = int(np.argmax(np.array(xs) >= 5.004))
    assert xs[k] == 5.004 and abs(k * dt - 0.1) <= 2 * dt and np.all(np.array(xs[k:]) >= 5.004)
