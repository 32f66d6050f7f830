"""The saved PPO policy as a controller (examples/rl/policy_controller.py): only with stable-baselines3.

CI installs ``.[test]`` without it: then skipped. The wrapper must reproduce the environment's
action path exactly: on a 20 ms hand-over (the registered task's 8 s would take the Python loop
minutes) the policy flying the env (compiled) and the wrapper flying the simulation (Python loop)
record the same rows (the two engines agree to the bit, tests/test_engines.py).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
gym = pytest.importorskip("gymnasium")

import maglev_mj.env as menv  # noqa: E402
from maglev_mj.sim import Simulation  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FILE = ROOT / "examples" / "rl" / "policy_controller.py"
QUICK = dict(menv.TASKS[menv.HOLD_ID], handover_s=0.02, episode_steps=30)


def _module():
    spec = importlib.util.spec_from_file_location("policy_controller_under_test", FILE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_wrapper_flies_as_the_env_does():
    mod = _module()
    assert mod.LevitationHoldPPO.POLICY.is_file(), "the saved policy is committed beside the wrapper"

    class Quick(mod.LevitationHoldPPO):
        TASK = QUICK

    env = menv.MaglevEnv(**QUICK)
    ctrl = Quick(env.params)
    obs, _ = env.reset(seed=3)
    actions = []
    for _ in range(QUICK["episode_steps"]):
        a, _ = ctrl.policy.predict(obs, deterministic=True)
        actions.append(a)
        obs, *_ = env.step(a)
    assert np.ptp(np.array(actions)) > 0.01, "the policy must act"
    sim = Simulation(env.sim.params, controller=ctrl, engine="python")
    sim.advance(env.sim.k)
    a, b = env.sim.channels(), sim.channels()
    for name in ("time_s", "speed_m_s", "lev_gap_mean_m", "iq_a", "id_a", "thrust_n"):
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_a_vehicle_the_policy_was_not_trained_on_is_refused_at_construction():
    # the urban line's full-size car has 12 drives (an observation of 56), the policy observes the test
    # vehicle's 4 (24): refused when built, not (as in the bench before) by SB3 at the hand-over at 8 s
    from maglev_mj.params import ScenarioError, load_scenario
    from maglev_mj.resources import resolve_scenario

    mod = _module()
    with pytest.raises(ScenarioError, match=r"observes 24 values .* 12 drives gives 56"):
        mod.LevitationHoldResidualPPO(load_scenario(resolve_scenario("urban_line")))
