"""The controller seam without traps: a returned Command is the caller's, and the current-level base class.

Core install only (no gymnasium). Short runs in the Python reference loop (the loop any user
controller runs in): 0.7 s and 0.25 s, the example's 1.2 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from maglev_mj.control import Command, CurrentController, VectorController
from maglev_mj.control.controller import OUT
from maglev_mj.control.loading import load_controller
from maglev_mj.drive.bank import APPLIED
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "scenarios" / "baseline.toml"


class Scaled(VectorController):
    """The issue's wrapper, verbatim, keeping what it saw for the test."""

    def reset(self, params):
        super().reset(params)
        self.seen = []  # (the kernel's output row after step, the returned command, the command object)

    def step(self, r):
        cmd = super().step(r)
        inner = self.out[OUT.v_mag_v].copy()
        cmd.v_mag_v = cmd.v_mag_v * 0.95
        self.seen.append((inner, cmd.v_mag_v.copy(), cmd))
        return cmd


@pytest.fixture(scope="module")
def params():
    return load_scenario(BASELINE, {"sim.duration_s": 0.7})


def test_the_scaling_wrapper_scales_each_period_and_nothing_else(params):
    """Each period the inverter applies 0.95 x what the controller computed that period; a command kept
    from an earlier period keeps its values; and with the motion starting at 0.5 s the vehicle moves."""
    sim = Simulation(params, controller=Scaled(params), engine="python")
    ctrl = sim.controller
    for k in range(300):
        sim.advance(1)
        inner, returned, _ = ctrl.seen[-1]
        # exact: the command's own arrays are what the simulation copies into the inverter's
        np.testing.assert_array_equal(sim._drives.applied[APPLIED.v_mag_v], returned)
        np.testing.assert_array_equal(returned, 0.95 * inner)
        np.testing.assert_array_equal(ctrl.out[OUT.v_mag_v], inner)  # the controller's buffer untouched
    assert np.max(ctrl.seen[-1][0]) > 1.0, "the controller must be commanding volts by now (current loops)"
    kept = [(c, ret) for _, ret, c in ctrl.seen[100:110]]
    assert len({id(c) for c, _ in kept}) == len(kept), "a fresh Command each period"
    for c, ret in kept:
        np.testing.assert_array_equal(c.v_mag_v, ret)  # unchanged by the later periods
    _, completed, reason = sim.run()
    assert completed, reason
    ch = sim.channels()
    # 0.2 s of motion at the jerk limit (1.6 m/s^3) reaches 3.2 cm/s: moving, though 5 % short of volts
    assert ch["speed_m_s"][-1] > 0.5 * ch["speed_ref_m_s"][-1] > 0.01


def test_the_builtin_step_returns_a_fresh_command_of_its_outputs(params):
    ctrl = VectorController(params)
    sim = Simulation(params, controller=ctrl, engine="python")
    sim.advance(3)
    r = sim.readings
    a, b = ctrl.step(r), ctrl.step(r)
    assert a is not b and a.v_mag_v is not b.v_mag_v
    assert not np.shares_memory(a.v_mag_v, ctrl.out) and not np.shares_memory(a.angle_rad, ctrl.out)
    a.v_mag_v[:] = -1.0  # the caller's to change
    assert np.all(ctrl.out[OUT.v_mag_v] >= 0.0)
    c = Command.fresh(ctrl.out[OUT.v_mag_v], ctrl.out[OUT.angle_rad])
    np.testing.assert_array_equal(c.v_mag_v, ctrl.out[OUT.v_mag_v])
    assert not np.shares_memory(c.v_mag_v, ctrl.out)


class Thrust(CurrentController):
    """A constant iq of 0.3 pu per drive from 0.05 s, nothing before; a test double of a user's subclass."""

    def currents(self, r):
        iq = 0.3 * self.i_ref_a if r.time_s >= 0.05 else 0.0
        return np.full(self.n_drives, 1j * iq)


def test_a_current_level_subclass_gets_its_currents(params):
    """The measured q current follows the subclass's 0.3 pu (the built-in 400 Hz loops settle in ~3 ms),
    d stays at 0, and the observers' speed follows the thrust it gives (0.25 s)."""
    p = params.replace({"sim.duration_s": 0.25})
    sim = Simulation(p, controller=Thrust(p), engine="python")
    _, completed, reason = sim.run()
    assert completed, reason
    ch = sim.channels()
    t = ch["time_s"]
    late = t > 0.1
    i_ref = params.lsm.i_ref_a
    for d in sim.drive_names:  # the period-mean winding current of every drive, true frame (the estimate's
        # angle error and the current noise of 2 A r.m.s.: within 3 % of the 288 A commanded)
        np.testing.assert_allclose(ch[f"drive_iq_a/{d}"][late], 0.3 * i_ref, rtol=0.03)
        np.testing.assert_allclose(ch[f"drive_id_a/{d}"][late], 0.0, atol=0.03 * 0.3 * i_ref)
    assert np.all(np.abs(ch["iq_a"][t < 0.05]) < 0.01 * i_ref)
    assert ch["speed_m_s"][-1] > 0.02  # 0.3 pu: about 10 kN on 9000 kg for 0.2 s, less the wheels' drag
    assert sim.controller.v_hat_m_s == pytest.approx(ch["speed_m_s"][-1], abs=0.05)


class WrongShape(CurrentController):
    def currents(self, r):
        return np.zeros(self.n_drives + 1, complex)


def test_a_wrong_current_shape_stops_the_run_naming_it(params):
    sim = Simulation(params, controller=WrongShape(params), engine="python")
    _, completed, reason = sim.run()
    assert not completed
    assert "WrongShape.currents returned shape" in reason and "period 0" in reason


def test_the_current_level_example_levitates_a_short_run():
    """The example at current level on the shipped light vehicle (6000 kg: the passive lift at rest
    exceeds 90 % of the weight, so its gap loop engages at standstill): 1.2 s in the Python loop,
    completed, off the wheels, the mean gap within 0.5 mm of the reference it ramps (noise 0.1 mm, the
    loop's 6 Hz transient), the speed on the profile within 2 cm/s."""
    p = load_scenario(ROOT / "scenarios" / "mass_6000.toml", {"sim.duration_s": 1.2})
    spec = f"{ROOT / 'examples' / 'pd_gap_current_controller.py'}:PDGapCurrentController"
    ctrl = load_controller(spec, p)
    assert isinstance(ctrl, CurrentController)
    sim = Simulation(p, controller=ctrl, engine="python")
    _, completed, reason = sim.run()
    assert completed, reason
    ch = sim.channels()
    assert ctrl.engaged and ctrl.v_engage == 0.0
    late = ch["time_s"] > 0.8
    rest = p.magnets.lev_gap_rest_m + p.wheels.shim_m
    # levitated: the reference starts 1 mm above the gap at engagement and ramps with the speed
    assert np.min(ch["lev_gap_mean_m"][late]) > rest + 0.001, "levitated: above the rest gap"
    speed = np.abs(ch["speed_m_s"][-1])
    ramp = min(speed / ctrl.RAMP_M_S, 1.0)
    g_ref = ctrl.g_start + (ctrl.g_fly - ctrl.g_start) * ramp
    assert abs(ch["lev_gap_mean_m"][-1] - g_ref) < 0.0005
    np.testing.assert_allclose(ch["speed_m_s"][late], ch["speed_ref_m_s"][late], atol=0.02)
