"""Modes against speed (maglev_mj.modes): the linearisation checked by hand and in the time domain.

One trim at 10 m/s on a straight (about 3 s of simulated settling in the Python reference loop)
serves the test vehicle's tests; one of the full-size vehicle (three magnet modules, about 5 s) the
tests of the several-module state.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import curve_fit

from maglev_mj.cli import main
from maglev_mj.magnetics import PAPER, ForceLaws, lsm_per_unit, passive_lift_and_stiffness
from maglev_mj.model import suspension_constants
from maglev_mj.modes import linearise, mode_rows, trim
from maglev_mj.modes.label import MIN_ABS_Z, NEUTRAL_Z
from maglev_mj.modes.linearise import continuous_poles
from maglev_mj.modes.report import NOT_MECHANICAL, critical_speeds, least_damped
from maglev_mj.modes.state import StateMap, restore, snapshot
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
    """Two-mass heave: primary on the force laws' net stiffness at the trim gap, secondary on its suspension;
    with ``magnets.eds_model = "circuit"`` the EDS lift from the ladder track's circuit instead (one complex
    state for the four segments, which move together in heave), written out here from the physics note
    (docs/guide/ladder_track.md): lift = B(g) (phi - Re l), B = a1 phi - a2 / phi, phi = e^{-k g},
    dl/dt = ((j u - 1) l + phi) / tau, u = v / a3, tau = 1 / (k a3)."""
    p = tr.sim.params
    laws = ForceLaws()
    c = laws.constants  # vehicle totals
    g1 = float(tr.lev_gap_m.mean())
    g3 = p.magnets.gap_sum_m - g1
    _, k_passive = passive_lift_and_stiffness(c, g1, g3, SPEED_M_S)
    h = 1e-7  # the active law La(g3) id: its slope by a central difference of EQ8 itself
    dla_dg3 = (lsm_per_unit(c, g3 + h, 0.0)[1] - lsm_per_unit(c, g3 - h, 0.0)[1]) / (2 * h)
    k = k_passive + dla_dg3 * float(tr.id_seg_pu.mean())  # rising: g1 up, g3 down
    m1, m2 = p.vehicle.primary_mass_kg, p.vehicle.secondary_mass_kg
    ks, cs = suspension_constants(p)["susp_vertical"]
    if p.magnets.eds_model == "static":
        a = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                      [-(k + ks) / m1, ks / m1, -cs / m1, cs / m1],
                      [ks / m2, -ks / m2, cs / m2, -cs / m2]])
        return float(continuous_poles(a)[0].real)
    k_lsm = k - laws.eds_stiffness_n_m(g1, SPEED_M_S)  # the LSM's part of the net stiffness
    kw, a1, a2 = PAPER.k_per_m, laws._a1, laws._a2
    a3 = PAPER.a3_m_s
    tau, u, phi = 1.0 / (kw * a3), SPEED_M_S / a3, math.exp(-kw * g1)
    lr = phi / (1.0 + u * u)  # Re l in the steady state
    b, db = a1 * phi - a2 / phi, -kw * (a1 * phi + a2 / phi)
    dl_dg = db * (phi - lr) + b * (-kw * phi)  # lift's partials: gap at fixed flux linkage, and Re l
    dl_dlr = -b
    # x = (z1, z2, v1, v2, Re dl, Im dl); z1 = the gap's change
    a = np.array([[0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 0],
                  [(dl_dg - k_lsm - ks) / m1, ks / m1, -cs / m1, cs / m1, dl_dlr / m1, 0],
                  [ks / m2, -ks / m2, cs / m2, -cs / m2, 0, 0],
                  [-kw * phi / tau, 0, 0, 0, -1.0 / tau, -u / tau],
                  [0, 0, 0, 0, u / tau, -1.0 / tau]])
    return float(continuous_poles(a)[0].real)


def test_open_loop_heave_growth_matches_hand_calculation(trimmed, opened):
    rows = pd.DataFrame(mode_rows(opened, trimmed.sim.model, speed_m_s=SPEED_M_S))
    heave = rows[rows["label"] == "heave"]["real_1_s"].max()
    hand = _hand_heave_growth_1_s(trimmed)
    assert hand > 5.0  # the laws' net stiffness at the trim gap is negative: heave diverges in a fraction of a second
    # 3 %: the hand model omits the heave-pitch coupling of the unequal front and rear currents (0.27 and
    # 0.34 pu of id) and MuJoCo's time stepping (0.2 ms against a 77 ms time constant); measured with the
    # static laws: 13.09 1/s against 12.85 1/s by hand, 1.9 %; with the ladder track's circuits (the default):
    # 13.19 1/s against 12.95 1/s by hand, 1.8 % (the circuits' lag takes a little of the EDS stiffness)
    assert heave == pytest.approx(hand, rel=0.03)


def test_ladder_track_modes_are_the_circuits_poles(trimmed, closed):
    """The four segments' circuit states give four modes labelled ladder_track at the circuits' own poles
    s = -1/tau +- j k v (tau = 1/(k a3) = 18.5 ms; 23.15 Hz at 10 m/s: the array passing the circuits),
    within 2 %: the motion they couple to barely moves them (measured 0.9 % and 0.25 % at most)."""
    rows = pd.DataFrame(mode_rows(closed, trimmed.sim.model, speed_m_s=SPEED_M_S))
    lt = rows[rows["label"] == "ladder_track"]
    assert len(lt) == 2 * trimmed.sim.params.magnets.segments_per_side
    tau = 1.0 / (PAPER.k_per_m * PAPER.a3_m_s)
    np.testing.assert_allclose(lt["real_1_s"], -1.0 / tau, rtol=0.02)
    np.testing.assert_allclose(lt["frequency_hz"], PAPER.k_per_m * SPEED_M_S / (2 * math.pi), rtol=0.02)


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
    mech = rows[~rows["label"].isin(NOT_MECHANICAL)]  # electrical, observer, ladder_track
    worst = mech.loc[mech["damping_ratio"].idxmin()]
    assert worst["damping_ratio"] >= 0.1, f"{worst['mode']}: {worst['damping_ratio']:.3f}"


def test_critical_speed_interpolates_the_zero_crossing():
    df = pd.DataFrame(dict(speed_m_s=[2.0, 4.0, 6.0, 2.0, 4.0, 6.0], mode=["yaw"] * 3 + ["heave"] * 3,
                           label=["yaw"] * 3 + ["heave"] * 3, damping_ratio=[0.03, 0.01, -0.01, 0.5, 0.4, 0.45],
                           frequency_hz=1.0, real_1_s=0.0))
    assert critical_speeds(df) == [("yaw", pytest.approx(5.0), "loses")]
    worst = least_damped(df)
    assert worst.iloc[0]["mode"] == "yaw" and worst.iloc[0]["speed_m_s"] == 6.0


def test_damping_plot_is_small_multiples_with_legends_off_the_data(tmp_path, monkeypatch):
    import matplotlib.colors
    import matplotlib.pyplot as plt

    from maglev_mj.modes import report

    speeds = [2.0, 6.0, 10.0]
    rows = [dict(speed_m_s=v, mode=f"electrical {k}" if k > 1 else "electrical", label="electrical",
                 damping_ratio=0.4 + 0.01 * k, natural_hz=900.0) for k in range(1, 15) for v in speeds]
    rows += [dict(speed_m_s=v, mode=m, label=m.split(" ")[0], damping_ratio=0.2, natural_hz=1.0)
             for m in ("heave", "heave 2", "yaw") for v in speeds]
    figures = []
    monkeypatch.setattr(plt.Figure, "savefig", lambda fig, *a, **k: figures.append(fig))  # closed after, still drawable
    report.plot_damping(pd.DataFrame(rows), tmp_path / "damping.png", title="t")
    (fig,) = figures
    fig.canvas.draw()
    used = [ax for ax in fig.axes if ax.get_visible() and ax.axison]
    # a panel per group, slow first; 14 electrical modes in 14 distinct styles, the legend beside the panel
    assert [ax.get_title(loc="left") for ax in used] == ["heave", "yaw", "electrical (>= 20 Hz)"]
    for ax in used:
        assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1 - 1.0
        styles = {(tuple(np.round(matplotlib.colors.to_rgba(ln.get_color()), 3)), ln.get_marker())
                  for ln in ax.get_lines() if not ln.get_label().startswith("_")}
        assert len(styles) == len([ln for ln in ax.get_lines() if not ln.get_label().startswith("_")])
    assert len({ax.get_ylim() for ax in used}) == 1  # one damping scale


def test_modes_command_writes_table_plots_report(tmp_path, capsys):
    out = tmp_path / "modes"
    # --no-static: the comparison with the static EDS laws (the same study again) is tested on its own below
    assert main(["modes", "baseline", "--speeds", "10", "--out", str(out), "--no-static"]) == 0
    df = pd.read_parquet(out / "modes.parquet")
    assert list(pd.read_csv(out / "modes.csv").columns) == list(df.columns)
    assert {"speed_m_s", "mode", "label", "real_1_s", "frequency_hz", "damping_ratio"} <= set(df.columns)
    assert (df["speed_m_s"] == SPEED_M_S).all() and df["levitated"].all()
    assert {"heave", "lateral", "yaw", "secondary bounce", "electrical", "observer"} <= set(df["label"])
    assert (df.loc[df["label"] == "yaw", "damping_ratio"] > 0.1).all()
    report = (out / "report.md").read_text()
    assert "**unstable**" not in report and "No damping ratio crosses zero" in report
    assert "against the static laws" not in report and not (out / "modes_static.csv").exists()  # --no-static
    assert "| current (per drive, d or q) |" in report and "| iq, left +1 / right -1 | 0 | -3" in report
    assert (out / "damping.png").stat().st_size > 0 and (out / "root_locus.png").stat().st_size > 0


def test_eds_comparison_pairs_modes_by_their_poles():
    """The static-against-circuit table pairs each static mode with the nearest circuit pole, whatever the labels
    (here the circuit model's participations moved the label 'heave' to the other real pole)."""
    from maglev_mj.modes.report import format_eds_comparison

    def rows(labels, reals, freqs):
        return pd.DataFrame(dict(speed_m_s=10.0, mode=labels, label=[m.split(" ")[0] for m in labels],
                                 real_1_s=reals, frequency_hz=freqs,
                                 natural_hz=[math.hypot(r, 2 * math.pi * f) / (2 * math.pi) for r, f in zip(reals, freqs)],
                                 damping_ratio=[-r / math.hypot(r, 2 * math.pi * f) for r, f in zip(reals, freqs)]))

    static = rows(["heave", "pitch", "electrical"], [-9.0, -10.0, -500.0], [0.0, 5.0, 600.0])
    circuit = rows(["pitch", "heave", "ladder_track"], [-10.5, -9.2, -54.0], [5.0, 0.0, 23.15])
    md = format_eds_comparison(circuit, static)
    assert "| 10 | heave | 1.43, 1.000, -9.00 | 1.46, 1.000, -9.20 | +0.0000 |" in md
    pitch = [ln for ln in md.splitlines() if ln.startswith("| 10 | pitch")][0]
    assert "-10.50" in pitch and "(pitch)" not in pitch and pitch.endswith(f"| {(10.5 / math.hypot(10.5, 10 * math.pi)) - (10 / math.hypot(10, 10 * math.pi)):+.4f} |")
    assert "electrical" not in md.split("|---|")[-1]  # not a mechanical mode


@pytest.mark.parametrize("argv, needle", [
    (["--speeds", "2:x:1"], "--speeds"),
    (["--speeds=-1,2"], "--speeds -1,2"),
    (["--speeds", "2", "--radius", "-5"], "--radius -5.0"),
])
def test_modes_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, needle):
    assert main(["modes", "baseline", "--out", str(tmp_path / "m"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


# --------------------------------------------------------------------------- the state is the whole state

def _two_periods_through_the_state(tr, smap) -> tuple[float, float]:
    """From the trim displaced by 10 steps (random signs) in every state: the second period's state run on from
    the first's (truth) against run from the first's state vector written into the trim one period on (the
    map). Returns (max |truth - map| / step, max |truth - trim| / step): any state a period reads that ``x``
    misses (held at the trim by ``write``) shows in the first."""
    sim, b0 = tr.sim, tr.base
    h = smap.scales()
    restore(sim, b0)
    sim.advance(1)
    b1 = snapshot(sim)
    sim.advance(1)
    b2 = snapshot(sim)
    x_trim2 = smap.read(sim, b2)
    restore(sim, b0)
    d = np.random.default_rng(0).choice([-10.0, 10.0], smap.n) * h
    smap.write(sim, b0, smap.read(sim, b0) + d)
    sim.advance(1)
    x1 = smap.read(sim, b1)
    sim.advance(1)
    truth = smap.read(sim, b2)
    smap.write(sim, b1, x1)
    sim.advance(1)
    mapped = smap.read(sim, b2)
    restore(sim, b0)
    return (float(np.abs(smap.difference(truth, mapped) / h).max()),
            float(np.abs(smap.difference(truth, x_trim2) / h).max()))


def test_the_state_vector_holds_every_state_a_period_reads(trimmed, closed):
    """The period map is a map of ``x`` alone: two periods run on agree with one period, its state written into
    the trim one period on, then the next, to rounding (1e-6 of a step against a response of thousands)."""
    err, response = _two_periods_through_the_state(trimmed, closed.smap)
    assert response > 100.0
    assert err < 1e-6


FULL_SIZE = "full_size"
RINGDOWN_S = 3.0


@pytest.fixture(scope="module")
def full_trimmed():
    tr = trim(resolve_scenario(FULL_SIZE), speed_m_s=SPEED_M_S)
    assert tr.levitated and not tr.guidance_contact
    return tr


@pytest.fixture(scope="module")
def full_closed(full_trimmed):
    return linearise(full_trimmed)


@pytest.fixture(scope="module")
def full_rows(full_trimmed, full_closed):
    """The modes, each with ``k``, its eigenvalue's index in ``full_closed``."""
    rows = pd.DataFrame(mode_rows(full_closed, full_trimmed.sim.model, speed_m_s=SPEED_M_S))
    s = rows["real_1_s"].to_numpy() + 2j * math.pi * rows["frequency_hz"].to_numpy()
    rows["k"] = [int(np.argmin(np.abs(full_closed.s - si))) for si in s]
    return rows


@pytest.fixture(scope="module")
def full_reference(full_trimmed, full_closed):
    """The trim run on undisturbed for RINGDOWN_S, its state each period (the ringdowns' datum)."""
    return _run(full_trimmed, full_closed.smap, None, RINGDOWN_S)


def _run(tr, smap, x, duration_s: float) -> np.ndarray:
    """(n, smap.n) the state after each of the periods of ``duration_s`` in the nonlinear loop from the trim
    (``x`` None) or the state ``x``."""
    sim, base = tr.sim, tr.base
    restore(sim, base)
    if x is not None:
        smap.write(sim, base, x)
    n = int(round(duration_s / sim.period_s))
    out = np.empty((n, smap.n))
    for i in range(n):
        done, reason = sim.advance(1)
        assert done == 1 and reason is None
        out[i] = smap.read(sim, base)
    restore(sim, base)
    return out


def _module_vertical(label: str) -> bool:
    """A magnet module's heave, pitch or roll (module 0 the primary's free joint, module i its joints)."""
    return label in ("heave", "pitch", "roll") or (label.startswith("module ") and
                                                   label.split()[-1] in ("bounce", "pitch", "roll"))


_VERTICAL = ("secondary bounce", "secondary pitch", "secondary roll")


def test_full_size_state_vector_holds_every_state_a_period_reads(full_trimmed, full_closed):
    """Three magnet modules: the vertical loop's per-module observers, integrators and commands are in ``x``
    (with the one-module slots the map was 1.9e4 steps off, in the commands)."""
    err, response = _two_periods_through_the_state(full_trimmed, full_closed.smap)
    assert response > 100.0
    assert err < 1e-6


def test_full_size_in_cruise_has_no_unstable_mode(full_rows):
    """The time domain cruises at 10 m/s with the gaps' std a steady 0.046 mm: no mode grows (measured:
    least 0.12, the primary's lateral; the magnet modules' heave, pitch and roll 0.55 or more; with the
    vertical loop's state of module 0 alone, pitch -0.163 and heave -0.075)."""
    worst = full_rows.loc[full_rows["damping_ratio"].idxmin()]
    assert worst["damping_ratio"] > 0.0, f"{worst['mode']}: {worst['damping_ratio']:.3f}"
    modules = full_rows[full_rows["label"].map(_module_vertical) & (full_rows["frequency_hz"] > 0.0)]
    assert len(modules) >= 6 and modules["damping_ratio"].min() > 0.3


@pytest.fixture(scope="module")
def full_rows_44():
    """The full-size car's modes at its 44 m/s top speed (about 5 s of settling in the Python loop)."""
    tr = trim(resolve_scenario(FULL_SIZE), speed_m_s=44.0)
    assert tr.levitated and not tr.guidance_contact
    return pd.DataFrame(mode_rows(linearise(tr), tr.sim.model, speed_m_s=44.0))


@pytest.mark.parametrize("speed", [10, 44])
def test_full_size_every_mechanical_mode_has_a_damping_ratio_of_at_least_0_1(speed, full_rows, full_rows_44):
    """Issue 22 item 2: the end module's 2.27 Hz sway on its magnetic guidance (the ``lateral`` of module 0)
    was the least-damped, 0.059 at 10 and 0.060 at 44 m/s: the module sways by rolling the car body on its
    low hinges, and the roll dampers (``suspension.roll_damping_ratio`` 0.6 in the full-size scenarios) damp
    it: measured 0.121 at 10 and 0.125 at 44 m/s, the next the modules' yaw at 0.17."""
    rows = full_rows if speed == 10 else full_rows_44
    # the ladder track's circuits are not mechanical: their poles -1/tau +- j k v have zeta 0.084 at 44 m/s
    mech = rows[~rows["label"].isin(NOT_MECHANICAL)]
    worst = mech.loc[mech["damping_ratio"].idxmin()]
    assert worst["damping_ratio"] >= 0.1, f"{worst['mode']} at {speed} m/s: {worst['damping_ratio']:.3f}"


def _fit_damped_cosine(t, y, f_guess_hz):
    yc = y - y.mean()
    ups = np.flatnonzero((yc[:-1] < 0) & (yc[1:] >= 0))
    omega0 = 2 * math.pi / np.mean(np.diff(t[ups])) if len(ups) > 1 else 2 * math.pi * f_guess_hz
    guess = (np.abs(yc).max(), -1.0, omega0, 0.0, 0.0)
    (_, sigma, omega, _, _), _ = curve_fit(_damped_cosine, t, y, p0=guess, maxfev=20000)
    return abs(omega) / (2 * math.pi), -sigma / math.hypot(sigma, omega)


@pytest.mark.parametrize("rank", [0, 1])
def test_full_size_ringdown_matches_the_least_damped_vertical_modes(full_trimmed, full_closed, full_rows,
                                                                     full_reference, rank):
    """The car body's bounce and pitch on the three modules (the least-damped vertical modes at 10 m/s;
    measured 1.166 Hz, 0.221 and 1.003 Hz, 0.331; the fits the same to 4 digits): 0.1 mm along the mode
    in the nonlinear loop, the dominant coordinate's deviation from the undisturbed run fitted over 3 s;
    frequency within 1 %, damping ratio within 3 %."""
    vertical = full_rows[full_rows["label"].isin(_VERTICAL) & (full_rows["frequency_hz"] > 0.0)]
    row = vertical.sort_values("damping_ratio").iloc[rank]
    smap, k = full_closed.smap, int(row["k"])
    mode = full_closed.right[:, k].real
    mech = smap.blocks["mech_pos"]
    dom = int(np.argmax(np.abs(mode[mech])))
    x0 = smap.read(full_trimmed.sim, full_trimmed.base)
    y = _run(full_trimmed, smap, x0 + 1e-4 * mode / np.abs(mode[mech]).max(), RINGDOWN_S)
    dev = np.array([smap.difference(a, b) for a, b in zip(y, full_reference)])[:, mech][:, dom]
    t = np.arange(1, len(dev) + 1) * full_trimmed.sim.period_s
    f_fit, zeta_fit = _fit_damped_cosine(t, dev, row["frequency_hz"])
    assert f_fit == pytest.approx(row["frequency_hz"], rel=0.01)
    assert zeta_fit == pytest.approx(row["damping_ratio"], rel=0.03)


def test_full_size_magnet_modules_decay_at_their_eigenvalues(full_trimmed, full_closed, full_rows, full_reference):
    """The magnet modules' heave, pitch and roll (where the one-module state slots put pitch at 4.84 Hz,
    +5.0 1/s): 0.1 mm along each mode in the nonlinear loop, its modal coordinate (the left eigenvector on the
    deviation from the undisturbed run) decays as z^n: log|c| and arg c fitted against time give the
    eigenvalue within 1 % of |s| (measured 2e-4), the run over 7 time constants."""
    smap = full_closed.smap
    x0 = smap.read(full_trimmed.sim, full_trimmed.base)
    mech = smap.blocks["mech_pos"]
    period_s = full_trimmed.sim.period_s
    modules = full_rows[full_rows["label"].map(_module_vertical) & (full_rows["frequency_hz"] > 0.0)
                        & (full_rows["frequency_hz"] < 10.0)]
    assert len(modules) >= 4
    for _, row in modules.iterrows():
        k = int(row["k"])
        s = full_closed.s[k]
        mode = full_closed.right[:, k].real
        amp = 1e-4 / np.abs(mode[mech]).max()
        y = _run(full_trimmed, smap, x0 + amp * mode, 7.0 / abs(s.real))
        c = np.array([smap.difference(a, b) for a, b in zip(y, full_reference)]) @ full_closed.left[:, k] / (amp / 2)
        t = np.arange(1, len(c) + 1) * period_s
        fit = np.polyfit(t, np.log(np.abs(c)), 1)[0] + 1j * np.polyfit(t, np.unwrap(np.angle(c)), 1)[0]
        assert abs(fit - s) < 0.01 * abs(s), (row["mode"], s, fit)


def test_trim_of_a_routed_scenario_drops_the_routes_stops():
    # the urban line's stops (the first at 900 m) lie beyond the trim's 640 m straight: before, its trim
    # parameters were refused, and so was the LQR example's design for the urban line's bench task
    from maglev_mj.modes.trim import trim_params

    p = trim_params(resolve_scenario("urban_line"), speed_m_s=35.0)
    assert p.route.stops == [] and p.route.speed_limits == []
    assert [e.type for e in p.track.elements] == ["straight"] and p.track.grade == 0.0
