"""Frequency response guideway irregularity -> secondary acceleration (maglev_mj.modes.frequency_response).

One trim of the baseline at 10 m/s serves the module. Checked against the rigid-following limit at
long wavelengths and against time simulations of the nonlinear loop on a sinusoidal guideway.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from maglev_mj.modes import linearise, trim
from maglev_mj.modes.frequency_response import input_groups, irregularity_response, plot_irregularity_response
from maglev_mj.modes.state import restore
from maglev_mj.resources import resolve_scenario

SPEED_M_S = 10.0


@pytest.fixture(scope="module")
def trimmed():
    tr = trim(resolve_scenario("irregular"), speed_m_s=SPEED_M_S)  # the trim: on a perfect straight
    assert tr.sim.plant.irr_table.shape == (4, 0)
    return tr


@pytest.fixture(scope="module")
def closed(trimmed):
    return linearise(trimmed)


def response(trimmed, closed, direction, wavelengths_m):
    return irregularity_response(None, speed_m_s=SPEED_M_S, wavelengths_m=wavelengths_m, direction=direction,
                                 trimmed=trimmed, linearised=closed)


def test_inputs_are_one_per_side_and_station(trimmed):
    g = input_groups(trimmed)
    # per side: the two segments' levitation sites (+-0.972 m) and the two wheel ends (+-1.6 m, start-off and
    # guidance wheel of one end together)
    assert len(g.station_m) == 8 and g.left.sum() == 4
    rel = np.sort(g.station_m[g.left] - g.centre_station_m)
    assert rel == pytest.approx([-1.6, -0.972, 0.972, 1.6], abs=1e-3)
    assert sorted(len(m) for m in g.members) == [1, 1, 1, 1, 2, 2, 2, 2]


@pytest.mark.parametrize("direction", ["vertical", "lateral"])
def test_long_wavelengths_follow_the_guideway_rigidly(trimmed, closed, direction):
    # at 100-500 m (0.1-0.02 Hz, far below the 1-1.2 Hz suspension and the 6 Hz gap loop) the secondary rides
    # the guideway: |a| = (2 pi v / lambda)^2 per m of amplitude; measured 1.0002-1.013
    r = response(trimmed, closed, direction, [100.0, 200.0, 500.0])
    ratio = r.gain / r.rigid_m_s2_per_m
    assert ratio == pytest.approx(np.ones(3), abs=0.02)
    assert abs(ratio[2] - 1.0) < abs(ratio[0] - 1.0)  # closer the longer the wavelength
    # and short wavelengths are filtered: at 0.5 m (20 Hz) under 5 % of rigid following
    short = response(trimmed, closed, direction, [0.5])
    assert short.gain[0] < 0.05 * short.rigid_m_s2_per_m[0]


def _time_domain_gain(tr, direction, wavelength_m, amplitude_m, *, settle_s=2.5, fit_s=2.0):
    """|acceleration| per m (t, n, u) of the secondary site in the nonlinear loop on a sinusoidal guideway."""
    sim = tr.sim
    site = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, "secondary_accel")
    restore(sim, tr.base)
    kernel = sim.plant.kernel
    dx = 0.01
    s = np.arange(int(sim.alignment.length_m / dx) + 2) * dx
    table = np.zeros((4, len(s)))
    rows = (0, 1) if direction == "vertical" else (2, 3)
    table[list(rows)] = amplitude_m * np.cos(2 * math.pi * s / wavelength_m)  # both sides in phase
    sim.plant.kernel = kernel._replace(irr_table=table, irr_spacing_m=dx)
    try:
        _, reason = sim.advance(int(round(settle_s / sim.period_s)))
        assert reason is None, reason
        ts, ps = [], []
        for _ in range(int(round(fit_s / sim.period_s / 5))):
            _, reason = sim.advance(5)
            assert reason is None, reason
            ts.append(sim.time_s)
            ps.append(tr.frame_rot.T @ sim.data.site_xpos[site])
    finally:
        sim.plant.kernel = kernel
        restore(sim, tr.base)
    ts, ps = np.array(ts), np.array(ps)
    w = 2 * math.pi * SPEED_M_S / wavelength_m
    basis = np.column_stack([np.cos(w * ts), np.sin(w * ts), np.ones_like(ts), ts])  # the sinusoid on a drift
    coef = np.linalg.lstsq(basis, ps, rcond=None)[0]
    return np.hypot(coef[0], coef[1]) * w * w / amplitude_m


@pytest.mark.parametrize("direction, wavelength_m", [("vertical", 5.0), ("lateral", 2.0)])
def test_linear_response_matches_a_time_simulation(trimmed, closed, direction, wavelength_m):
    # 0.5 mm amplitude at 2 Hz (vertical) and 5 Hz (lateral), well into the filtered band (30 % and 2 % of
    # rigid following): the fitted amplitude of the nonlinear loop against the linear transfer, within 5 %
    # (the fit window, the 0.5 mm amplitude's nonlinearity); measured 0.1 % and 0.3 %
    lin = response(trimmed, closed, direction, [wavelength_m])
    sim_gain = _time_domain_gain(trimmed, direction, wavelength_m, 5e-4)
    axis = 2 if direction == "vertical" else 1
    assert sim_gain[axis] == pytest.approx(lin.gain[0], rel=0.05)
    assert lin.gain[0] < 0.5 * lin.rigid_m_s2_per_m[0]
    if direction == "vertical":  # the surge the vertical irregularity drives (pitch and the thrust's gap law)
        assert sim_gain[0] == pytest.approx(abs(lin.accel_m_s2_per_m[0, 0]), rel=0.05)


def test_plot_writes_both_directions(trimmed, closed, tmp_path):
    rs = [response(trimmed, closed, d, [1.0, 10.0, 100.0]) for d in ("vertical", "lateral")]
    path = plot_irregularity_response(rs, tmp_path / "fresp.png")
    assert path.stat().st_size > 10_000


@pytest.mark.parametrize("argv", [["--speeds", "0,10", "--fresp"], ["--speeds", "10", "--fresp", "--open-loop"],
                                  ["--speeds", "10", "--fresp", "--radius", "50"]])
def test_cli_fresp_refuses_what_it_cannot_do_exit_2(argv, tmp_path, capsys):
    from maglev_mj.cli import main

    assert main(["modes", "baseline", "--out", str(tmp_path / "m"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "--fresp" in err and len(err.splitlines()) == 1
