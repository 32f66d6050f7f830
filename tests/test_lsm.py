"""LSM electrical model: exact interval solution against numerical integration, energy, transforms."""

import cmath
import math
import random

import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp

from maglev_mj.drive import (
    LSM,
    WAVENUMBER_PER_M,
    Inverter,
    clarke,
    flux_linkage_wb,
    inverse_clarke,
    line_current,
    thrust_n,
    winding_voltage,
)
from maglev_mj.params import InverterParams, LSMParams

K = WAVENUMBER_PER_M
PARAMS = LSMParams()
R, L = PARAMS.resistance_ohm, PARAMS.inductance_h
T_PWM = 1.0 / 5000.0
VDC = 1200.0
PSI = flux_linkage_wb(35.3e3, PARAMS.i_ref_a)  # thrust law at iq = 1 pu, g3 = 36.1 mm: 2.70 Wb
SPEED = 10.0
W = K * SPEED


def reference_step(i0, intervals, theta_s, w, psi, r=R, ell=L, rtol=1e-10):
    """solve_ivp (DOP853, rtol 1e-10) of the dq ODE with the integrals as extra states.

    Returns (i_end, Int i dt, energy in, copper, airgap); one solve per constant-voltage piece.
    """
    y = np.array([i0.real, i0.imag, 0.0, 0.0, 0.0, 0.0, 0.0])
    t0 = 0.0
    for dur, v in intervals:
        def rhs(t, s, v=v):
            i = complex(s[0], s[1])
            vdq = v * cmath.exp(-1j * (theta_s + w * t))
            di = (vdq - complex(r, w * ell) * i - 1j * w * psi) / ell
            return [di.real, di.imag, i.real, i.imag, 1.5 * (vdq * i.conjugate()).real,
                    1.5 * r * (i.real ** 2 + i.imag ** 2), 1.5 * w * psi * i.imag]
        sol = solve_ivp(rhs, (t0, t0 + dur), y, method="DOP853", rtol=rtol, atol=1e-12)
        assert sol.success
        y = sol.y[:, -1]
        t0 += dur
    return complex(y[0], y[1]), complex(y[2], y[3]), y[4], y[5], y[6]


def steady_voltage_dq(i_target, w, psi):
    """dq voltage that holds i_target at constant w (steady-state dq equations)."""
    return complex(R, w * L) * i_target + 1j * w * psi


def held_command(v_dq, theta_s, w, period):
    """Stationary vector to hold over a period so its period-mean dq voltage is v_dq.

    Holding V0 gives mean v_dq = V0 exp(-j theta_s) exp(-j w T/2) sinc(w T/2): hold at the
    mid-period angle and divide by the (real) sinc.
    """
    half = 0.5 * w * period
    sinc = math.sin(half) / half if half else 1.0
    return v_dq * cmath.exp(1j * (theta_s + half)) / sinc


def rotating_run(n_periods, model, *, levels=5, i0=0j, speed=SPEED, seed=1):
    """Voltage commands of a drive accelerating the current towards ~(-100 + 650j) A."""
    rng = random.Random(seed)
    inv = Inverter(InverterParams(model=model, levels=levels))
    w = K * speed
    theta = 0.4
    plan = []
    for n in range(n_periods):
        target = complex(-100.0, 650.0) * min(1.0, 0.2 + n / 30) + complex(rng.uniform(-20, 20), rng.uniform(-20, 20))
        v = held_command(steady_voltage_dq(target, w, PSI), theta, w, T_PWM) * 1.15
        pieces = inv.period(abs(v), cmath.phase(v), dc_link_v=VDC, period_s=T_PWM)
        plan.append((theta, pieces))
        theta += w * T_PWM
    return plan, w


# --------------------------------------------------------------------------- exact solution


@pytest.mark.parametrize("model", ["average", "switched"])
def test_one_period_matches_solve_ivp(model):
    plan, w = rotating_run(1, model)
    theta, pieces = plan[0]
    assert len(pieces) == (1 if model == "average" else 7)
    i0 = complex(120.0, 480.0)
    m = LSM(PARAMS, i_dq=i0)
    res = m.step(pieces, theta_e_start=theta, omega_e=w, psi_wb=PSI)
    i_end, i_int, e_in, cu, ag = reference_step(i0, pieces, theta, w, PSI)
    assert abs(res.i_dq_end - i_end) < 1e-6
    assert m.i_dq == res.i_dq_end
    assert abs(res.i_dq_mean - i_int / T_PWM) < 1e-6
    assert res.duration_s == pytest.approx(T_PWM, rel=1e-14)
    for got, want in ((res.energy_in_j, e_in), (res.copper_loss_j, cu), (res.airgap_j, ag)):
        assert got == pytest.approx(want, rel=1e-8, abs=1e-9)


@pytest.mark.parametrize("model", ["average", "switched"])
def test_many_periods_match_solve_ivp(model):
    plan, w = rotating_run(40, model)
    m = LSM(PARAMS)
    i_ref = 0j
    worst = 0.0
    for theta, pieces in plan:
        res = m.step(pieces, theta_e_start=theta, omega_e=w, psi_wb=PSI)
        i_ref, i_int, *_ = reference_step(i_ref, pieces, theta, w, PSI)
        worst = max(worst, abs(res.i_dq_end - i_ref), abs(res.i_dq_mean - i_int / T_PWM))
    assert abs(m.i_dq) > 300.0  # the current did build up
    assert worst < 1e-6


@pytest.mark.parametrize("duration", [1e-8, 2e-4, 5e-3, 0.08])
@pytest.mark.parametrize("w", [0.0, 1e-7, K * 10.0, 4000.0, -900.0])
def test_exact_over_argument_ranges(duration, w):
    """Series and closed-form branches (R T/L, w T small and large, w = 0, w < 0).

    The 80 ms pieces span up to 300 rad at kA currents: the reference needs rtol 1e-12 there
    (at 1e-10 its own error is ~5e-6 A)."""
    i0 = complex(-300.0, 200.0)
    pieces = [(duration * 0.3, complex(300.0, -250.0)), (duration * 0.7, complex(-150.0, 400.0))]
    m = LSM(PARAMS, i_dq=i0)
    res = m.step(pieces, theta_e_start=1.1, omega_e=w, psi_wb=PSI)
    i_end, i_int, e_in, cu, ag = reference_step(i0, pieces, 1.1, w, PSI, rtol=1e-12)
    assert abs(res.i_dq_end - i_end) < 1e-6
    assert abs(res.i_dq_mean - i_int / duration) < 1e-6
    scale = abs(e_in) + cu + abs(ag) + 1e-12
    for got, want in ((res.energy_in_j, e_in), (res.copper_loss_j, cu), (res.airgap_j, ag)):
        assert abs(got - want) < 1e-8 * scale


@pytest.mark.parametrize("x_edge, y_edge", [(0.02, 0.1), (0.5, 0.2), (0.01, 0.5), (0.3, 0.5)])
def test_continuous_across_series_branches(x_edge, y_edge):
    """Series (below) and closed forms (above) of phi at R T/L = 0.02, 0.5 and w T = 0.5 agree.

    A truncated series is worst at its edge. The two sides differ in duration by 2 parts in
    1e13, which moves the results by about that much; the tolerance is 50 times that."""
    out = []
    for f in (1.0 - 1e-13, 1.0 + 1e-13):
        duration = x_edge * L / R * f
        w = y_edge / duration * f
        assert ((R / L) * duration < x_edge) == (f < 1.0)
        assert (w * duration < y_edge) == (f < 1.0)
        res = LSM(PARAMS, i_dq=complex(-300.0, 200.0)).step(
            [(duration, complex(300.0, -250.0))], theta_e_start=1.1, omega_e=w, psi_wb=PSI)
        out.append(res)
    a, b = out
    assert abs(a.i_dq_end - b.i_dq_end) < 1e-11 * abs(a.i_dq_end)
    assert abs(a.i_dq_mean - b.i_dq_mean) < 1e-11 * abs(a.i_dq_mean)
    for f in ("energy_in_j", "copper_loss_j", "airgap_j"):
        assert getattr(a, f) == pytest.approx(getattr(b, f), rel=1e-11)


def test_omega_to_zero_is_continuous():
    pieces = [(T_PWM, complex(400.0, 100.0))]
    out = []
    for w in (0.0, 1e-12, 1e-6):
        res = LSM(PARAMS, i_dq=100j).step(pieces, theta_e_start=0.2, omega_e=w, psi_wb=PSI)
        out.append(res)
    for res in out[1:]:
        assert abs(res.i_dq_end - out[0].i_dq_end) < 1e-6
        assert abs(res.i_dq_mean - out[0].i_dq_mean) < 1e-6
        assert res.energy_in_j == pytest.approx(out[0].energy_in_j, rel=1e-7)


def test_empty_and_zero_length_intervals():
    m = LSM(PARAMS, i_dq=50j)
    res = m.step([], theta_e_start=0.0, omega_e=W, psi_wb=PSI)
    assert res.i_dq_end == 50j and res.i_dq_mean == 50j and res.energy_in_j == 0.0
    a = LSM(PARAMS, i_dq=50j).step([(T_PWM, 300j)], theta_e_start=0.3, omega_e=W, psi_wb=PSI)
    b = LSM(PARAMS, i_dq=50j).step([(0.0, 999.0), (T_PWM, 300j), (0.0, -5j)],
                                   theta_e_start=0.3, omega_e=W, psi_wb=PSI)
    assert a == b
    with pytest.raises(ValueError):
        m.step([(-1e-6, 1.0)], theta_e_start=0.0, omega_e=W, psi_wb=PSI)


def test_splitting_an_interval_changes_nothing():
    """The solution is exact, so one piece equals the same piece cut in 50."""
    v = complex(350.0, -200.0)
    a = LSM(PARAMS, i_dq=10j).step([(T_PWM, v)], theta_e_start=0.7, omega_e=W, psi_wb=PSI)
    b = LSM(PARAMS, i_dq=10j).step([(T_PWM / 50, v)] * 50, theta_e_start=0.7, omega_e=W, psi_wb=PSI)
    assert abs(a.i_dq_end - b.i_dq_end) < 1e-9
    assert abs(a.i_dq_mean - b.i_dq_mean) < 1e-9
    for f in ("energy_in_j", "copper_loss_j", "airgap_j"):
        assert getattr(a, f) == pytest.approx(getattr(b, f), rel=1e-11)


# --------------------------------------------------------------------------- steady state


@pytest.mark.parametrize("target", [complex(0.0, 600.0), complex(-150.0, 420.0), complex(200.0, -300.0)])
def test_steady_state_reaches_target(target):
    """Held voltage from the steady-state dq equations: the period-mean current -> target."""
    m = LSM(PARAMS)
    v_dq = steady_voltage_dq(target, W, PSI)
    theta = 0.0
    n = int(1.0 / T_PWM)  # 1 s = 33 L/R time constants
    for _ in range(n):
        v0 = held_command(v_dq, theta, W, T_PWM)
        res = m.step([(T_PWM, v0)], theta_e_start=theta, omega_e=W, psi_wb=PSI)
        theta += W * T_PWM
    assert abs(res.i_dq_mean - target) < 1e-6
    # the held voltage leaves a small ripple about the target; the end value is within it
    assert abs(res.i_dq_end - target) < 2.0
    # power balance: air-gap power = thrust * speed, thrust = 1.5 k psi iq
    assert res.airgap_j / T_PWM == pytest.approx(thrust_n(PSI, res.i_dq_mean.imag) * SPEED, rel=1e-12)


def test_steady_state_locked_rotor_dc():
    target = complex(300.0, 400.0)  # w = 0: v = R i
    m = LSM(PARAMS)
    theta = 0.9
    for _ in range(5000):
        res = m.step([(T_PWM, R * target * cmath.exp(1j * theta))], theta_e_start=theta, omega_e=0.0, psi_wb=PSI)
    assert abs(m.i_dq - target) < 1e-6
    assert res.airgap_j == 0.0
    assert res.copper_loss_j == pytest.approx(1.5 * R * abs(target) ** 2 * T_PWM, rel=1e-9)


# --------------------------------------------------------------------------- energy and mean


@pytest.mark.parametrize("connection", ["y", "delta"])
def test_energy_balance_switched_100_periods(connection):
    plan, w = rotating_run(100, "switched", seed=7)
    m = LSM(LSMParams(connection=connection))
    stored0 = m.stored_energy_j()
    tot_in = tot_cu = tot_ag = 0.0
    for theta, pieces in plan:
        before = m.stored_energy_j()
        res = m.step(pieces, theta_e_start=theta, omega_e=w, psi_wb=PSI)
        d_stored = m.stored_energy_j() - before
        scale = abs(res.energy_in_j) + res.copper_loss_j + abs(res.airgap_j) + abs(d_stored)
        assert abs(res.energy_in_j - res.copper_loss_j - res.airgap_j - d_stored) < 1e-9 * scale
        tot_in += res.energy_in_j
        tot_cu += res.copper_loss_j
        tot_ag += res.airgap_j
    d_stored = m.stored_energy_j() - stored0
    assert d_stored > 10.0 and tot_cu > 1.0 and tot_ag > 10.0  # every term matters
    assert abs(tot_in - tot_cu - tot_ag - d_stored) < 1e-9 * abs(tot_in)


def test_mean_equals_numerical_average_of_trajectory():
    """Simpson's rule over each constant-voltage piece, sampled at 129 points."""
    plan, w = rotating_run(12, "switched", seed=3)
    m = LSM(PARAMS, i_dq=complex(-50.0, 500.0))
    n_sub = 128
    for theta, pieces in plan:
        probe = LSM(PARAMS, i_dq=m.i_dq)
        integral = 0j
        th = theta
        for dur, v in pieces:
            samples = [probe.i_dq]
            for _ in range(n_sub):
                probe.step([(dur / n_sub, v)], theta_e_start=th, omega_e=w, psi_wb=PSI)
                th += w * dur / n_sub
                samples.append(probe.i_dq)
            integral += simpson(np.array(samples), dx=dur / n_sub)
        res = m.step(pieces, theta_e_start=theta, omega_e=w, psi_wb=PSI)
        assert abs(res.i_dq_mean - integral / T_PWM) < 1e-8
        assert abs(probe.i_dq - res.i_dq_end) < 1e-9


# --------------------------------------------------------------------------- transforms


def test_clarke_round_trip_and_amplitude():
    for ang in np.linspace(0, 2 * math.pi, 13):
        xa, xb, xc = (400 * math.cos(ang - k * 2 * math.pi / 3) for k in range(3))
        x = clarke(xa + 7.0, xb + 7.0, xc + 7.0)  # common mode drops out
        assert abs(x - 400 * cmath.exp(1j * ang)) < 1e-9
        assert np.allclose(inverse_clarke(x), (xa, xb, xc), atol=1e-9)


def test_delta_transform_from_abc_quantities():
    rng = np.random.default_rng(5)
    for _ in range(20):
        pa, pb, pc = rng.uniform(-600, 600, 3)  # pole voltages, arbitrary common mode
        v_pole = clarke(pa, pb, pc)
        # winding a between terminals a and b
        v_w = clarke(pa - pb, pb - pc, pc - pa)
        assert abs(winding_voltage(v_pole, "delta") - v_w) < 1e-9
        assert abs(winding_voltage(v_pole, "delta") - math.sqrt(3) * cmath.exp(1j * math.pi / 6) * v_pole) < 1e-9
        iwa, iwb, iwc = rng.uniform(-500, 500, 3)  # winding currents, incl. a circulating part
        i_line = clarke(iwa - iwc, iwb - iwa, iwc - iwb)  # current into terminal a, b, c
        i_w = clarke(iwa, iwb, iwc)
        assert abs(line_current(i_w, "delta") - i_line) < 1e-9
        assert abs(line_current(i_w, "delta") - math.sqrt(3) * cmath.exp(-1j * math.pi / 6) * i_w) < 1e-9
        # terminal power = winding power (zero-sequence parts carry none here)
        cm = (iwa + iwb + iwc) / 3
        p_term = pa * (iwa - iwc) + pb * (iwb - iwa) + pc * (iwc - iwb)
        p_wind = (pa - pb) * (iwa - cm) + (pb - pc) * (iwb - cm) + (pc - pa) * (iwc - cm)
        assert p_term == pytest.approx(p_wind, rel=1e-12)
        assert p_term == pytest.approx(1.5 * (v_pole * line_current(i_w, "delta").conjugate()).real, rel=1e-9)
        assert p_wind == pytest.approx(1.5 * (v_w * i_w.conjugate()).real, rel=1e-9)
    assert winding_voltage(3 + 4j, "y") == 3 + 4j and line_current(3 + 4j, "y") == 3 + 4j
    with pytest.raises(ValueError):
        winding_voltage(1.0, "star")


def test_delta_lsm_sees_winding_voltage():
    pieces = Inverter(InverterParams(model="switched")).period(380.0, 0.8, dc_link_v=VDC, period_s=T_PWM)
    d = LSM(LSMParams(connection="delta"), i_dq=200j)
    y = LSM(LSMParams(connection="y"), i_dq=200j)
    rd = d.step(pieces, theta_e_start=0.3, omega_e=W, psi_wb=PSI)
    ry = y.step([(t, winding_voltage(v, "delta")) for t, v in pieces], theta_e_start=0.3, omega_e=W, psi_wb=PSI)
    assert abs(rd.i_dq_end - ry.i_dq_end) < 1e-12 and rd.energy_in_j == pytest.approx(ry.energy_in_j, rel=1e-13)
    assert abs(d.line_current_ab(0.5) - math.sqrt(3) * cmath.exp(-1j * math.pi / 6) * d.i_dq * cmath.exp(0.5j)) < 1e-9
    assert y.line_current_ab(0.5) == y.winding_current_ab(0.5)


def test_flux_linkage_and_thrust_consistent_with_thrust_law():
    assert PSI == pytest.approx(35.3e3 / (1.5 * K * 600.0), rel=1e-15)
    assert PSI == pytest.approx(2.70, abs=0.01)
    assert thrust_n(PSI, PARAMS.i_ref_a) == pytest.approx(35.3e3, rel=1e-14)


def test_the_interval_memo_gives_the_same_bits_and_misses_on_another_interval():
    """Drives of one design in one period share their interval terms through the memo: a step
    read from it equals a step computed afresh, bit for bit, and a different R T / L or w T
    (another design, another speed) is computed, not read."""
    from maglev_mj.drive.lsm import MEMO_LEN, interval_memo, lsm_step

    r, l, vfac, i0, theta, omega, psi = 0.05, 1.5e-3, 1.0 + 0j, 120.0 - 40.0j, 0.3, 180.0, 0.4
    dts, vs = np.array([2e-4]), np.array([300.0 + 50.0j])
    fresh = lsm_step(r, l, vfac, i0, theta, omega, psi, dts, vs, 1, interval_memo())
    memo = interval_memo()
    assert memo.shape == (MEMO_LEN,) and np.isnan(memo[0])
    lsm_step(r, l, vfac, 10.0 + 0j, 1.1, omega, 0.2, dts, 2.0 * vs, 1, memo)   # another drive, same design
    key = memo[:2].copy()
    assert lsm_step(r, l, vfac, i0, theta, omega, psi, dts, vs, 1, memo) == fresh   # read: the same bits
    assert np.array_equal(memo[:2], key)
    other = lsm_step(r, 2.0 * l, vfac, i0, theta, omega, psi, dts, vs, 1, memo)       # another design
    assert other == lsm_step(r, 2.0 * l, vfac, i0, theta, omega, psi, dts, vs, 1, interval_memo())
    assert other != fresh and not np.array_equal(memo[:2], key)
