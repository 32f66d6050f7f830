"""User controllers at compiled speed: a ``numba.cfunc`` step run inside the compiled loop (maglev_mj.control.compiled).

The compiled PD example must give its Python twin's result bit for bit: the same readings reach both at
the same instant, both commands act over the same period, and the arithmetic is the same operations
(any difference in any of these shows in the bits, so no tolerance is needed or given).
"""

from __future__ import annotations

from pathlib import Path

import numba
import numpy as np
import pytest

from maglev_mj.control.compiled import UR, CompiledController, compiled_step, is_compiled
from maglev_mj.control.loading import load_controller
from maglev_mj.engine.period import run_user_periods
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation, run_scenario

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "scenarios" / "baseline.toml"
PD_COMPILED = f"{ROOT / 'examples' / 'pd_gap_compiled.py'}:PDGapCompiled"
PD_PYTHON = f"{ROOT / 'examples' / 'pd_gap_controller.py'}:PDGapController"
# the PD's gap loop engages at 4.1 s of the baseline (90 % of the weight lifted passively): 4.4 s covers rest,
# rolling, the engagement and the first 0.3 s of the gap loop flying
THROUGH_ENGAGEMENT_S = 4.4


@pytest.fixture(scope="module")
def pd_runs():
    p = load_scenario(BASELINE, {"sim.duration_s": THROUGH_ENGAGEMENT_S})
    out = {}
    for name, spec, engine in (("compiled", PD_COMPILED, "compiled"), ("twin", PD_PYTHON, "python")):
        sim = Simulation(p, controller=load_controller(spec, p), engine=engine)
        ch, completed, reason = sim.run()
        assert completed, reason
        out[name] = (sim, ch)
    return out


def test_the_compiled_pd_runs_compiled_and_gives_its_python_twins_bits(pd_runs):
    (sim_c, a), (sim_p, b) = pd_runs["compiled"], pd_runs["twin"]
    assert sim_c.engine == "compiled" and is_compiled(sim_c.controller)
    assert sim_p.engine == "python" and not is_compiled(sim_p.controller)
    assert a["levitated"][-1] == 1.0, "the window must include the gap loop's engagement and flight"
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert sim_c.energy == sim_p.energy
    ra, rb = sim_c.readings, sim_p.readings
    assert (ra.time_s, ra.position_m, ra.pos_ref_m) == (rb.time_s, rb.position_m, rb.pos_ref_m)
    np.testing.assert_array_equal(ra.lev_gap_m, rb.lev_gap_m)


def test_the_compiled_pd_steps_from_python_too():
    """The same controller object in the Python engine (its kernel called from Python: the Gymnasium
    environment's route) runs the same loop as the compiled engine."""
    p = load_scenario(BASELINE, {"sim.duration_s": 0.3})
    runs = [Simulation(p, controller=load_controller(PD_COMPILED, p), engine=e).run()[0] for e in ("compiled", "python")]
    for name in runs[0]:
        np.testing.assert_array_equal(runs[0][name], runs[1][name], err_msg=name)


@compiled_step
def _nan_after_ten(rd, gaps, lateral, currents, state, command):
    """Zero volts; from the eleventh period a NaN angle on drive 2 (a broken user kernel)."""
    for k in range(command.shape[1]):
        command[0, k] = 0.0
        command[1, k] = 0.0
    state[0] += 1.0
    if state[0] > 11.0:
        command[1, 2] = np.nan
    state[1] = rd[UR.pos_ref_m]


class NanAfterTen(CompiledController):
    kernel = _nan_after_ten

    def initial_state(self, params):
        return np.zeros(2)


def test_a_compiled_command_not_finite_stops_the_run_named_and_the_loop_is_compiled_once():
    p = load_scenario(BASELINE, {"sim.duration_s": 0.1, "sim.record_every": 1})
    res = run_scenario(p, controller=NanAfterTen(p))
    s = res.summary
    assert s["engine"] == "compiled" and s["completed"] is False
    assert s["reason"].startswith("controller NanAfterTen: command angle_rad is not finite"), s["reason"]
    assert f"at period 11 (t = {11 * p.pwm_period_s:.4f} s)" in s["reason"], s["reason"]
    assert len(res.channels["time_s"]) == 11  # periods 0 .. 10 done, as the Python engine stops
    # two user controllers (this one and the PD above) through one specialisation of the loop: the step is a
    # first-class function (its address), not a type of its own
    assert len(run_user_periods.signatures) == 1
    assert isinstance(run_user_periods.signatures[0][0][0], numba.types.FunctionType)  # user = (step, state)


class Float32State:
    """A controller with a compiled step whose state is not float64 (it does not derive from the base class)."""

    compiled_step = _nan_after_ten

    def __init__(self, params):
        self.compiled_state = np.zeros(2, np.float32)

    def reset(self, params):
        pass

    def step(self, readings):  # pragma: no cover - never called: the compiled engine refuses it first
        raise AssertionError


def test_a_state_that_is_not_a_float_vector_is_refused():
    p = load_scenario(BASELINE, {"sim.duration_s": 0.01})
    assert is_compiled(Float32State(p))
    with pytest.raises(TypeError, match="compiled_state must be a C-contiguous float64 vector"):
        Simulation(p, controller=Float32State(p))
