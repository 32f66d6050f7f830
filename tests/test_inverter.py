"""N-level inverter: volt-second balance, levels, timing, linear-range limit, ripple on the LSM."""

import cmath
import math

import numpy as np
import pytest

from maglev_mj.drive import LSM, WAVENUMBER_PER_M, Inverter, clarke, flux_linkage_wb
from maglev_mj.params import InverterParams, LSMParams

VDC = 1200.0
T = 2e-4


def commands(n=400, seed=0):
    """Random commands, a fifth of them beyond the linear range."""
    rng = np.random.default_rng(seed)
    vmax = VDC / math.sqrt(3)
    mags = rng.uniform(0.0, 1.25 * vmax, n)
    angles = rng.uniform(-2 * math.pi, 2 * math.pi, n)
    extra = [(0.0, 0.3), (vmax, math.pi / 2), (vmax, 0.0), (vmax * (1 - 1e-15), 1.0), (1e-3, -2.0)]
    return list(zip(mags, angles)) + extra


def period_average(pieces):
    return sum(d * v for d, v in pieces) / sum(d for d, _ in pieces)


@pytest.mark.parametrize("levels", [2, 3, 5, 9])
def test_switched_period_average_equals_average_model(levels):
    avg = Inverter(InverterParams(model="average", levels=levels))
    sw = Inverter(InverterParams(model="switched", levels=levels))
    for mag, ang in commands():
        (d, v_avg), = avg.period(mag, ang, dc_link_v=VDC, period_s=T)
        assert d == T
        pieces = sw.period(mag, ang, dc_link_v=VDC, period_s=T)
        assert sw.saturated == avg.saturated
        assert abs(period_average(pieces) - v_avg) <= 1e-9 * max(abs(v_avg), 1e-3 * VDC)


@pytest.mark.parametrize("levels", [2, 5, 7])
def test_pole_voltages_take_only_the_levels(levels):
    inv = Inverter(InverterParams(model="switched", levels=levels))
    lv = inv.level_voltages(VDC)
    assert len(lv) == levels and lv[0] == -VDC / 2 and lv[-1] == VDC / 2
    assert np.allclose(np.diff(lv), VDC / (levels - 1))
    for mag, ang in commands(200, seed=1):
        pieces = inv.period(mag, ang, dc_link_v=VDC, period_s=T)
        assert len(inv.pole_levels) == len(pieces)
        for (d, v), nl in zip(pieces, inv.pole_levels):
            assert all(isinstance(n, int) and 0 <= n < levels for n in nl)
            # the returned vector is the space vector of these pole voltages (any common mode)
            assert abs(clarke(*(lv[n] for n in nl)) - v) < 1e-9 * VDC
        # each leg moves between two adjacent levels, up once and down once, symmetrically
        legs = np.array(inv.pole_levels)
        for k in range(3):
            col = legs[:, k]
            assert col.max() - col.min() <= 1
            assert np.count_nonzero(np.diff(col)) <= 2
        durs = [d for d, _ in pieces]
        assert durs == pytest.approx(durs[::-1], rel=1e-12, abs=1e-18)


@pytest.mark.parametrize("model", ["average", "switched"])
def test_durations_sum_to_period(model):
    inv = Inverter(InverterParams(model=model))
    for period in (T, 1e-3, 3.3e-5):
        for mag, ang in commands(100, seed=2):
            pieces = inv.period(mag, ang, dc_link_v=VDC, period_s=period)
            assert 1 <= len(pieces) <= 7
            assert all(d > 0 for d, _ in pieces)
            assert sum(d for d, _ in pieces) == pytest.approx(period, rel=1e-14)


def test_limit_saturates_at_vdc_over_sqrt3():
    inv = Inverter(InverterParams(model="average"))
    vmax = VDC / math.sqrt(3)
    assert inv.max_phase_voltage(VDC) == pytest.approx(vmax, rel=1e-15)
    (_, v), = inv.period(0.99 * vmax, 0.7, dc_link_v=VDC, period_s=T)
    assert not inv.saturated and v == pytest.approx(0.99 * vmax * cmath.exp(0.7j), rel=1e-14)
    (_, v), = inv.period(2.0 * vmax, 0.7, dc_link_v=VDC, period_s=T)
    assert inv.saturated and abs(v) == pytest.approx(vmax, rel=1e-14)
    assert cmath.phase(v) == pytest.approx(0.7, abs=1e-14)
    (_, v), = inv.period(2.0 * vmax, 0.7, dc_link_v=0.5 * VDC, period_s=T)
    assert abs(v) == pytest.approx(0.5 * vmax, rel=1e-14)


@pytest.mark.parametrize("levels", [2, 5])
def test_limit_is_the_linear_range_edge(levels):
    """At |V| = Vdc/sqrt(3) and 90 deg, phases b and c are 1.5 Vdc... apart: b sits at the top
    level and c at the bottom the whole period -- no room for a longer vector."""
    inv = Inverter(InverterParams(model="switched", levels=levels))
    pieces = inv.period(3.0 * VDC, math.pi / 2, dc_link_v=VDC, period_s=T)
    assert inv.saturated
    assert all(nl[1] == levels - 1 and nl[2] == 0 for nl in inv.pole_levels)
    assert abs(period_average(pieces)) == pytest.approx(VDC / math.sqrt(3), rel=1e-12)


def test_bad_model_rejected():
    with pytest.raises(ValueError):
        Inverter(InverterParams(model="spwm"))


def ripple(levels, n_settle=60, n_measure=10, n_sub=16):
    """Current ripple on the LSM at 10 m/s, iq = 1 pu, same command for either inverter.

    Returns (max |i(t) - period mean|, rms of i(t) - period mean, mean current), the first
    from the trajectory sampled inside every constant-voltage piece, the rms from the exact
    Int |i|^2 (copper loss).
    """
    lp = LSMParams()
    r, ell = lp.resistance_ohm, lp.inductance_h
    psi = flux_linkage_wb(35.3e3, lp.i_ref_a)
    w = WAVENUMBER_PER_M * 10.0
    target = complex(0.0, lp.i_ref_a)
    v_dq = complex(r, w * ell) * target + 1j * w * psi
    inv = Inverter(InverterParams(model="switched", levels=levels))
    m = LSM(lp, i_dq=target)
    theta = 0.0
    peak = rms = 0.0
    means = []
    for n in range(n_settle + n_measure):
        half = 0.5 * w * T
        v0 = v_dq * cmath.exp(1j * (theta + half)) / (math.sin(half) / half)
        pieces = inv.period(abs(v0), cmath.phase(v0), dc_link_v=VDC, period_s=T)
        if n >= n_settle:
            probe = LSM(lp, i_dq=m.i_dq)
            th = theta
            samples = [probe.i_dq]
            for d, v in pieces:
                for _ in range(n_sub):
                    probe.step([(d / n_sub, v)], theta_e_start=th, omega_e=w, psi_wb=psi)
                    th += w * d / n_sub
                    samples.append(probe.i_dq)
        res = m.step(pieces, theta_e_start=theta, omega_e=w, psi_wb=psi)
        theta += w * T
        if n >= n_settle:
            peak = max(peak, max(abs(s - res.i_dq_mean) for s in samples))
            mean_sq = res.copper_loss_j / (1.5 * r * T)
            rms = max(rms, math.sqrt(max(mean_sq - abs(res.i_dq_mean) ** 2, 0.0)))
            means.append(res.i_dq_mean)
    return peak, rms, sum(means) / len(means)


def test_five_level_has_lower_current_ripple_than_two_level():
    peak2, rms2, mean2 = ripple(2)
    peak5, rms5, mean5 = ripple(5)
    print(f"\nripple at 10 m/s, 1 pu iq: two-level peak {peak2:.2f} A rms {rms2:.2f} A; "
          f"five-level peak {peak5:.2f} A rms {rms5:.2f} A")
    assert abs(mean2 - mean5) < 1.0  # same average voltage, same mean current
    assert abs(mean5 - 600j) < 1.0
    assert peak2 > 2.0  # the two-level ripple is real, not rounding
    assert peak5 < 0.5 * peak2
    assert rms5 < 0.5 * rms2


@pytest.mark.parametrize("failed", [0, 1, 2, 3, 4])
def test_a_failed_level_is_never_used_and_the_average_is_kept(failed):
    """Five levels, one failed: no leg sits at it; the period average is the command's (an end
    level lost shrinks the linear range to 3/4 of Vdc over sqrt 3)."""
    levels = 5
    sw = Inverter(InverterParams(model="switched", levels=levels))
    avg = Inverter(InverterParams(model="average", levels=levels))
    lv = sw.level_voltages(VDC)
    span = VDC * (levels - 2) / (levels - 1) if failed in (0, levels - 1) else VDC
    for mag, ang in commands(300, seed=2):
        (_, v_avg), = avg.period(mag, ang, dc_link_v=VDC, period_s=T, failed_level=failed)
        assert avg.saturated == (mag > span / math.sqrt(3))
        pieces = sw.period(mag, ang, dc_link_v=VDC, period_s=T, failed_level=failed)
        assert sum(d for d, _ in pieces) == pytest.approx(T, rel=1e-12)
        assert abs(period_average(pieces) - v_avg) <= 1e-9 * max(abs(v_avg), 1e-3 * VDC)
        for (d, v), nl in zip(pieces, sw.pole_levels):
            assert failed not in nl
            assert abs(clarke(*(lv[n] for n in nl)) - v) < 1e-9 * VDC
        legs = np.array(sw.pole_levels)
        for k in range(3):  # a leg switches across the failed level: two steps, else one
            assert np.ptp(legs[:, k]) <= 2
