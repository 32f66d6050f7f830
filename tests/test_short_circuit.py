"""A drive's terminals shorted (``faults.short_circuit_*``, ``inverter.safe_state``): the winding's current against
its closed form, the braking it gives, the contactor that ends it, and what it does to the vehicle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from maglev_mj.drive.faults import (TERMINALS, drive_faults, open_period, short_circuit_current,
                                    short_circuit_period, terminal_state)
from maglev_mj.drive.lsm import WAVENUMBER_PER_M, interval_memo, thrust_n
from maglev_mj.metrics import family
from maglev_mj.params import FaultParams, Params, load_scenario
from maglev_mj.sim import run_scenario

R, L, T = 0.05, 1.5e-3, 2e-4  # the test vehicle's single drive (params.LSMParams)
PSI = 3.0  # Wb: the thrust law's back-EMF constant of the test vehicle at its cruise gaps (3.05; its 4 drives')


def _short(speed_m_s: float, i0: complex, n: int):
    """``n`` shorted periods at a constant speed from ``i0``: the currents at the period ends and the energies."""
    dts, vs, memo = np.zeros(1), np.zeros(1, complex), interval_memo()
    i, theta, omega = i0, 0.3, WAVENUMBER_PER_M * speed_m_s
    cur, e_in, e_loss, e_gap = [i], [], [], []
    for _ in range(n):
        i, _, a, b, c, _ = short_circuit_period(R, L, 1.0 + 0j, i, theta, omega, PSI, T, dts, vs, memo)
        assert dts[0] == T and vs[0] == 0j  # zero volts over the whole period
        theta += omega * T
        cur.append(i)
        e_in.append(a)
        e_loss.append(b)
        e_gap.append(c)
    return np.array(cur), np.array(e_in), np.array(e_loss), np.array(e_gap)


def test_a_shorted_winding_follows_the_closed_form_to_the_back_emfs_current():
    """From 1 pu of thrust current at 10 m/s: ``i(t) = C + (i0 - C) exp(-(R/L + j w) t)`` at every period end (the
    kernel is exact), to ``C = -j w psi / (R + j w L)``: 3.2 pu of d-axis current and 0.73 pu braking q-axis."""
    omega = WAVENUMBER_PER_M * 10.0
    i0 = 600j
    cur, e_in, e_loss, e_gap = _short(10.0, i0, 2500)  # 0.5 s: 17 time constants L/R
    c = short_circuit_current(R, L, PSI, omega)
    t = np.arange(len(cur)) * T
    closed = c + (i0 - c) * np.exp(-(R / L + 1j * omega) * t)
    np.testing.assert_allclose(cur, closed, rtol=0, atol=1e-9 * abs(c))
    assert abs(cur[-1] - c) < 1e-6 * abs(c)
    assert c.real == pytest.approx(-omega ** 2 * L * PSI / (R ** 2 + omega ** 2 * L ** 2))
    assert c.real / 600 == pytest.approx(-3.17, abs=0.01) and c.imag / 600 == pytest.approx(-0.73, abs=0.01)
    # nothing flows into the link; the stored energy's fall is the copper loss less the braking's work
    assert np.all(e_in == 0.0)
    stored = 0.75 * L * np.abs(cur) ** 2
    np.testing.assert_allclose(np.diff(stored), -(e_loss + e_gap), rtol=1e-9, atol=1e-9 * stored[0])


@pytest.mark.parametrize("speed_m_s", [1.0, 10.0, 44.0])
def test_in_the_steady_short_the_braking_power_is_the_copper_loss(speed_m_s):
    """Steady, the air gap's power (the thrust times the speed, negative: a brake) is exactly what the winding's
    resistance turns into heat, at any speed."""
    omega = WAVENUMBER_PER_M * speed_m_s
    c = short_circuit_current(R, L, PSI, omega)
    cur, _, e_loss, e_gap = _short(speed_m_s, c, 50)
    assert np.abs(cur - c).max() < 1e-9 * abs(c)  # it stays there
    assert e_gap.sum() == pytest.approx(-e_loss.sum(), rel=1e-9)
    assert e_loss.sum() / (50 * T) == pytest.approx(1.5 * R * abs(c) ** 2, rel=1e-9)
    assert thrust_n(PSI, c.imag) * speed_m_s == pytest.approx(e_gap.sum() / (50 * T), rel=1e-9)


def test_the_short_brakes_hardest_where_the_reactance_equals_the_resistance():
    """The steady braking ``1.5 k psi Im(C)`` peaks at ``w = R / L`` (2.3 m/s here) and falls as ``1/v`` above:
    at 44 m/s a nineteenth of the peak."""
    speeds = np.linspace(0.2, 20.0, 991)
    drag = np.array([-thrust_n(PSI, short_circuit_current(R, L, PSI, WAVENUMBER_PER_M * v).imag) for v in speeds])
    v_peak = R / (L * WAVENUMBER_PER_M)
    assert speeds[np.argmax(drag)] == pytest.approx(v_peak, abs=0.02)
    peak = 1.5 * WAVENUMBER_PER_M * PSI ** 2 / (2 * L)  # 1.5 k psi^2 / 2L
    assert drag.max() == pytest.approx(peak, rel=1e-4)
    high = -thrust_n(PSI, short_circuit_current(R, L, PSI, WAVENUMBER_PER_M * 44.0).imag)
    assert high / peak == pytest.approx(2 * v_peak * 44.0 / (v_peak ** 2 + 44.0 ** 2), rel=1e-9)


def test_a_sudden_short_overshoots_by_the_decay_over_half_an_electrical_period():
    """From no current at 10 m/s the current peaks a little before half an electrical period (22 ms) at about
    ``|C| (1 + exp(-pi R / (w L)))``: 1.51 of the steady value here (the bound, 2, as ``w L / R`` grows)."""
    omega = WAVENUMBER_PER_M * 10.0
    cur, *_ = _short(10.0, 0j, 1000)
    c = abs(short_circuit_current(R, L, PSI, omega))
    ratio = np.abs(cur).max() / c
    fine = np.linspace(0.0, 0.2, 200001)
    assert ratio == pytest.approx(np.abs(1.0 - np.exp(-(R / L + 1j * omega) * fine)).max(), rel=1e-3)  # the samples'
    assert ratio == pytest.approx(1.0 + math.exp(-math.pi * R / (omega * L)), rel=0.02)
    t_peak = fine[np.argmax(np.abs(1.0 - np.exp(-(R / L + 1j * omega) * fine)))]
    assert np.argmax(np.abs(cur)) * T == pytest.approx(t_peak, abs=T)  # 19 ms: the decay brings it before pi / w


def test_the_opened_contactor_leaves_no_current_and_spends_the_stored_energy():
    dts, vs = np.zeros(1), np.zeros(1, complex)
    i0, omega, theta = -1500 - 300j, WAVENUMBER_PER_M * 10.0, 0.7
    i, _, e_in, e_loss, e_gap, n = open_period(L, 1.0 + 0j, i0, theta, omega, PSI, T, dts, vs)
    assert i == 0j and n == 1 and e_in == 0.0 and e_gap == 0.0
    assert e_loss == pytest.approx(0.75 * L * abs(i0) ** 2)
    assert vs[0] == pytest.approx(1j * omega * PSI * complex(math.cos(theta), math.sin(theta)))  # the back-EMF


def test_the_terminals_state_in_time():
    one = drive_faults(FaultParams(short_circuit_s=1.0, short_circuit_index=2, short_circuit_duration_s=0.1,
                                   drive_off_s=0.5, drive_off_index=1))
    assert [terminal_state(one, False, 0.0, 10.0, False, False, 2, t) for t in (0.99, 1.0, 1.0999, 1.1, 9.0)] == [
        TERMINALS.switching, TERMINALS.shorted, TERMINALS.shorted, TERMINALS.open, TERMINALS.open]
    assert terminal_state(one, False, 0.0, 10.0, False, False, 0, 1.05) == TERMINALS.switching  # only drive 2
    assert terminal_state(one, False, 0.0, 10.0, False, False, 1, 0.6) == TERMINALS.diodes  # gates off: the diodes ...
    assert terminal_state(one, True, 0.0, 10.0, False, False, 1, 0.6) == TERMINALS.shorted  # ... or the safe state's short
    assert terminal_state(one, True, 20.0, -19.9, False, False, 1, 0.6) == TERMINALS.diodes  # below its speed: the diodes
    assert terminal_state(one, True, 20.0, -20.0, False, False, 1, 0.6) == TERMINALS.shorted  # either direction
    assert terminal_state(one, True, 0.0, 0.0, True, False, 0, 0.0) == TERMINALS.shorted  # blocked by the protection
    every = drive_faults(FaultParams(short_circuit_s=1.0, short_circuit_index=-1))
    held = {terminal_state(every, False, 0.0, 0.0, False, False, j, 50.0) for j in range(4)}
    assert held == {TERMINALS.shorted}  # every drive, and no end
    assert terminal_state(drive_faults(FaultParams()), True, 0.0, 0.0, False, False, 0, 1e9) == TERMINALS.switching


@pytest.mark.parametrize("key, value, words", [
    ("faults.short_circuit_index", 4, "must be below the number of drives (4), or -1 for every drive"),
    ("faults.short_circuit_index", -2, "must be >= -1"),
    ("faults.short_circuit_duration_s", -0.1, "must be >= 0"),
    ("inverter.safe_state", "open", "must be one of freewheel, short_circuit"),
    ("inverter.short_circuit_above_m_s", 5.0, 'needs inverter.safe_state = "short_circuit", not "freewheel"'),
])
def test_bad_values_name_key_and_value(key, value, words):
    with pytest.raises(Exception) as exc:
        Params().replace({key: value})
    msg = str(exc.value)
    assert key in msg and repr(value) in msg and words in msg and "\n" not in msg


CRUISE_S = 7.454  # the fault catalogue's cruise on the baseline (9.90 m/s)


@pytest.fixture(scope="module")
def shorted_at_cruise():
    """The baseline with drive 0 (left front) shorted at cruise for good, 2 s of it."""
    p = load_scenario("baseline", {"faults.short_circuit_s": CRUISE_S, "faults.short_circuit_index": 0,
                                   "sim.duration_s": CRUISE_S + 2.0})
    return p, run_scenario(p).channels


def test_the_shorted_drive_carries_the_back_emfs_current_at_the_speed(shorted_at_cruise):
    """Its d and q currents settle (L/R = 30 ms) in the closed form's ratio ``id / iq = w L / R`` at the recorded
    speed, whatever the back-EMF constant its gaps give (to 3 %: the gaps and the speed still move); the drives
    beside it carry on under control; its id lifts its corner (EQ5) and it brakes."""
    p, ch = shorted_at_cruise
    t = ch["time_s"]
    settled = (t > CRUISE_S + 0.15) & (t < CRUISE_S + 0.6)
    id_, iq = ch["drive_id_a/left_0"][settled], ch["drive_iq_a/left_0"][settled]
    r, l_h = p.lsm.resistance_ohm, p.lsm.inductance_h  # a segment drive: R, L (and psi) scaled alike
    omega = WAVENUMBER_PER_M * ch["speed_m_s"][settled]
    np.testing.assert_allclose(id_ / iq, omega * l_h / r, rtol=0.03)
    assert np.all(id_ < -3.0 * p.lsm.i_ref_a)  # beyond the 1.6 pu any command may ask: the back-EMF's current
    before = t < CRUISE_S
    assert np.max(ch["lev_gap_m/left_0"][settled]) > np.max(ch["lev_gap_m/left_0"][before]) + 0.01  # lifted
    assert np.max(np.abs(ch["drive_iq_a/right_1"][settled])) < 1.6 * p.lsm.i_ref_a  # its neighbours under control
    assert ch["speed_m_s"][settled][-1] < ch["speed_m_s"][before][-1] - 0.3  # braked


def test_with_the_active_short_as_safe_state_a_power_loss_brakes_the_vehicle_to_rest():
    """Every drive off at cruise: freewheeling (the default) the currents are gone in a period and the vehicle
    coasts on its wheels; shorted, the back-EMF currents brake it to rest within the 2 s and their d-axis part
    presses it up onto its vertical limiting wheels with more than half its weight (it lands on none of its
    start-off wheels)."""
    base = {"faults.power_off_s": CRUISE_S, "sim.duration_s": CRUISE_S + 2.0}
    free = run_scenario("baseline", base).channels
    short = run_scenario("baseline", {**base, "inverter.safe_state": "short_circuit"}).channels
    after = free["time_s"] > CRUISE_S + 0.01
    assert np.max(free["current_pu"][after]) == 0.0 and free["speed_m_s"][-1] > 6.0
    assert np.max(short["current_pu"][after]) > 3.0 and abs(short["speed_m_s"][-1]) < 0.05
    assert np.max(family(short, "wheel_force_n", "start_off")[:, after]) == 0.0
    pressed = (short["time_s"] > CRUISE_S + 0.05) & (short["time_s"] < CRUISE_S + 0.35)  # up on the limiting wheels
    up = family(short, "wheel_force_n", "vertical_limit")[:, pressed].max(axis=0)
    assert up.min() > 0.5 * load_scenario("baseline").vehicle.weight_n
