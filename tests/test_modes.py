"""Modes against speed (maglev_mj.modes): the linearisation checked by hand and in the time domain.

One trim at 10 m/s on a straight (about 3 s of simulated settling in the Python reference loop)
serves every test of the module.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import curve_fit

from maglev_mj.cli import main
from maglev_mj.magnetics import ForceLaws, lsm_per_unit, passive_lift_and_stiffness
from maglev_mj.model import suspension_constants
from maglev_mj.modes import linearise, mode_rows, trim
from maglev_mj.modes.label import MIN_ABS_Z, NEUTRAL_Z
from maglev_mj.modes.linearise import continuous_poles
from maglev_mj.modes.report import critical_speeds, least_damped
from maglev_mj.modes.state import restore
from maglev_mj.resources import resolve_scenario

SPEED_M_S = 10.0


@pytest.fixture(scope="module")
def trimmed():
    return trim(resolve_scenario("baseline"), speed_m_s=SPEED_M_S)


@pytest.fixture(scope="module")
def closed(trimmed):
    return linearise(trimmed)


@pytest.fixture(scope="module")
def opened(trimmed):
    return linearise(trimmed, open_loop=True)


def test_trim_is_steady_levitated_motion(trimmed):
    assert trimmed.levitated
    assert trimmed.residual_m_s < 1e-4
    assert np.all(np.abs(trimmed.lev_gap_m - trimmed.lev_gap_m.mean()) < 1e-4)  # level within 0.1 mm
    assert abs(trimmed.sim.data.qvel[0] - SPEED_M_S) < 1e-3


def _hand_heave_growth_1_s(tr) -> float:
    """Two-mass heave: primary on the force laws' net stiffness at the trim gap, secondary on its suspension."""
    p = tr.sim.params
    c = ForceLaws().constants  # vehicle totals
    g1 = float(tr.lev_gap_m.mean())
    g3 = p.magnets.gap_sum_m - g1
    _, k_passive = passive_lift_and_stiffness(c, g1, g3, SPEED_M_S)
    h = 1e-7  # the active law La(g3) id: its slope by a central difference of EQ8 itself
    dla_dg3 = (lsm_per_unit(c, g3 + h, 0.0)[1] - lsm_per_unit(c, g3 - h, 0.0)[1]) / (2 * h)
    k = k_passive + dla_dg3 * float(tr.id_seg_pu.mean())  # rising: g1 up, g3 down
    m1, m2 = p.vehicle.primary_mass_kg, p.vehicle.secondary_mass_kg
    ks, cs = suspension_constants(p)["susp_vertical"]
    a = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [-(k + ks) / m1, ks / m1, -cs / m1, cs / m1],
                  [ks / m2, -ks / m2, cs / m2, -cs / m2]])
    return float(continuous_poles(a)[0].real)


def test_open_loop_heave_growth_matches_hand_calculation(trimmed, opened):
    rows = pd.DataFrame(mode_rows(opened, trimmed.sim.model, speed_m_s=SPEED_M_S))
    heave = rows[rows["label"] == "heave"]["real_1_s"].max()
    hand = _hand_heave_growth_1_s(trimmed)
    assert hand > 5.0  # the laws' net stiffness at the trim gap is negative: heave diverges in a fraction of a second
    # 3 %: the hand model omits the heave-pitch coupling of the unequal front and rear currents (0.27 and
    # 0.34 pu of id) and MuJoCo's time stepping (0.2 ms against a 77 ms time constant); measured: 13.09 1/s
    # against 12.85 1/s by hand, 1.9 %
    assert heave == pytest.approx(hand, rel=0.03)


def test_open_loop_heave_pitch_roll_unstable_closed_loop_not(trimmed, opened, closed):
    model = trimmed.sim.model
    for lin, unstable in ((opened, True), (closed, False)):
        rows = pd.DataFrame(mode_rows(lin, model, speed_m_s=SPEED_M_S))
        for label in ("heave", "pitch", "roll"):
            worst = rows[rows["label"] == label]["real_1_s"].max() if (rows["label"] == label).any() else -np.inf
            assert (worst > 1.0) == unstable, (label, worst)


def test_step_size_does_not_matter(trimmed, closed):
    """Ten times the steps: the slow modes' continuous-time poles move by less than 1e-3 1/s + 1e-4 |s|
    (the yaw mode's growth rate, 0.04 1/s, to 3 %)."""
    coarse = linearise(trimmed, step_factor=10.0)
    slow = [s for s in closed.s if abs(s) < 100.0 and abs(np.exp(s * closed.period_s) - 1) > NEUTRAL_Z]
    for s in slow:
        assert np.min(np.abs(coarse.s - s)) < 1e-3 + 1e-4 * abs(s), s


def _least_damped(lin, rank: int = 0) -> int:
    """Index of the ``rank``-th least-damped mode (0: the least) among the eigenvalues that are modes."""
    s = lin.s
    ok = (np.abs(lin.z) > MIN_ABS_Z) & (np.abs(lin.z - 1) > NEUTRAL_Z) & (lin.z.imag > 0)
    with np.errstate(invalid="ignore"):  # s = -inf + nan j where z = 0
        zeta = np.where(ok, -s.real / np.abs(s), np.inf)
    return int(np.argsort(zeta)[rank])


def _damped_cosine(t, amp, sigma, omega, phase, offset):
    return amp * np.exp(sigma * t) * np.cos(omega * t + phase) + offset


@pytest.mark.parametrize("rank", [0, 1, 2])
def test_ringdown_matches_the_three_least_damped_eigenvalues(trimmed, closed, rank):
    """A small displacement along each of the three least-damped modes, run in the nonlinear loop: the fitted
    frequency within 5 %, the damping ratio within 15 % of the eigenvalue's."""
    sim, smap, base = trimmed.sim, closed.smap, trimmed.base
    k = _least_damped(closed, rank)
    s = closed.s[k]
    f_eig, zeta_eig = s.imag / (2 * math.pi), -s.real / abs(s)
    mode = closed.right[:, k].real
    mech = smap.blocks["mech_pos"]
    dom = int(np.argmax(np.abs(mode[mech])))
    x0 = smap.read(sim, base)
    smap.write(sim, base, x0 + 1e-4 * mode / np.abs(mode[mech]).max())  # 0.1 mm or 0.1 mrad at most
    n = int(round(3.0 / sim.period_s))  # three cycles of a ~1 Hz mode
    y = np.empty(n)
    for i in range(n):
        done, reason = sim.advance(1)
        assert done == 1 and reason is None
        y[i] = smap.read(sim, base)[mech][dom]
    restore(sim, base)
    t = np.arange(1, n + 1) * sim.period_s
    yc = y - y.mean()
    ups = np.flatnonzero((yc[:-1] < 0) & (yc[1:] >= 0))
    omega0 = 2 * math.pi / np.mean(np.diff(t[ups]))  # from the zero crossings, not from the eigenvalue
    guess = (np.abs(yc).max(), -1.0, omega0, 0.0, y.mean())
    (amp, sigma, omega, _, _), _ = curve_fit(_damped_cosine, t, y, p0=guess, maxfev=20000)
    f_fit, zeta_fit = abs(omega) / (2 * math.pi), -sigma / math.hypot(sigma, omega)
    assert f_fit == pytest.approx(f_eig, rel=0.05)
    assert zeta_fit == pytest.approx(zeta_eig, rel=0.15)


def test_every_mechanical_mode_in_cruise_has_a_damping_ratio_of_at_least_0_1(trimmed, closed):
    """Issue #16 item 3 at 10 m/s on the straight: the yaw damper, the secondary's yaw joint and lateral
    dampers and the speed loop's filter (measured: least 0.19, the secondary sway)."""
    rows = pd.DataFrame(mode_rows(closed, trimmed.sim.model, speed_m_s=SPEED_M_S))
    mech = rows[~rows["label"].isin(["electrical", "observer"])]
    worst = mech.loc[mech["damping_ratio"].idxmin()]
    assert worst["damping_ratio"] >= 0.1, f"{worst['mode']}: {worst['damping_ratio']:.3f}"


def test_critical_speed_interpolates_the_zero_crossing():
    df = pd.DataFrame(dict(speed_m_s=[2.0, 4.0, 6.0, 2.0, 4.0, 6.0], mode=["yaw"] * 3 + ["heave"] * 3,
                           label=["yaw"] * 3 + ["heave"] * 3, damping_ratio=[0.03, 0.01, -0.01, 0.5, 0.4, 0.45],
                           frequency_hz=1.0, real_1_s=0.0))
    assert critical_speeds(df) == [("yaw", pytest.approx(5.0), "loses")]
    worst = least_damped(df)
    assert worst.iloc[0]["mode"] == "yaw" and worst.iloc[0]["speed_m_s"] == 6.0


def test_modes_command_writes_table_plots_report(tmp_path, capsys):
    out = tmp_path / "modes"
    assert main(["modes", "baseline", "--speeds", "10", "--out", str(out)]) == 0
    df = pd.read_parquet(out / "modes.parquet")
    assert list(pd.read_csv(out / "modes.csv").columns) == list(df.columns)
    assert {"speed_m_s", "mode", "label", "real_1_s", "frequency_hz", "damping_ratio"} <= set(df.columns)
    assert (df["speed_m_s"] == SPEED_M_S).all() and df["levitated"].all()
    assert {"heave", "lateral", "yaw", "secondary bounce", "electrical", "observer"} <= set(df["label"])
    assert (df.loc[df["label"] == "yaw", "damping_ratio"] > 0.1).all()
    report = (out / "report.md").read_text()
    assert "**unstable**" not in report and "No damping ratio crosses zero" in report
    assert "| current (per drive, d or q) |" in report and "| iq, left +1 / right -1 | 0 | -3" in report
    assert (out / "damping.png").stat().st_size > 0 and (out / "root_locus.png").stat().st_size > 0


@pytest.mark.parametrize("argv, needle", [
    (["--speeds", "2:x:1"], "--speeds"),
    (["--speeds=-1,2"], "--speeds -1,2"),
    (["--speeds", "2", "--radius", "-5"], "--radius -5.0"),
])
def test_modes_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, needle):
    assert main(["modes", "baseline", "--out", str(tmp_path / "m"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1
