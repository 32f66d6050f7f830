"""The Gymnasium tasks: lazy registration by ``import maglev_mj``, the hold and residual tasks, the vector
form and reproducible seeds.

The registered hold tasks fly 8 s of the baseline with the built-in controller in every reset
(about 1 s compiled); the tests of their mechanics use the same env with a 0.2 s hand-over.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import maglev_mj.env as menv  # noqa: E402
from maglev_mj.engine.record import COL  # noqa: E402
from maglev_mj.gym_registry import TASKS  # noqa: E402
from maglev_mj.sim import Simulation  # noqa: E402

QUICK = dict(handover_s=0.2, episode_steps=40)  # a hold task's mechanics at standstill, 0.28 s in all


def test_import_registers_lazily_and_works_without_gymnasium():
    """One fresh interpreter: with gymnasium hidden, ``import maglev_mj`` works and ``maglev_mj.env`` names
    the wheel's extra; with it visible, ``import maglev_mj`` does not import it, its import registers."""
    code = r'''
import sys
sys.modules["gymnasium"] = None  # hidden: an import raises ImportError, find_spec finds nothing
import maglev_mj
assert not any(type(f).__name__ == "_RegisterAfterImport" for f in sys.meta_path)
try:
    import maglev_mj.env
except ImportError as exc:
    print("HINT", exc)
del sys.modules["gymnasium"]
maglev_mj.gym_registry.install_hook()  # what import maglev_mj does with gymnasium installed
print("IMPORTED", "gymnasium" in sys.modules)
import gymnasium
print("IDS", sorted(k for k in gymnasium.registry if k.startswith("maglev_mj/")))
'''
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = dict(line.split(" ", 1) for line in out.stdout.splitlines())
    assert 'pip install "maglev_mj[rl]"' in lines["HINT"]
    assert lines["IMPORTED"] == "False"
    assert eval(lines["IDS"]) == sorted(TASKS)


def test_the_tasks_are_registered_with_their_settings():
    assert all(env_id in gym.registry for env_id in TASKS)  # this process imported gymnasium first
    spec = gym.spec(menv.HOLD_ID)
    assert spec.max_episode_steps == 1500 < 2000
    env = gym.make(menv.HOLD_ID)
    inner = env.unwrapped
    cfg = inner.config
    assert cfg.handover_s == 8.0 and cfg.action == "current"
    # the hold ends within the baseline's cruise (7.75 s to 11.95 s at 10 m/s)
    assert inner.params.sim.duration_s == pytest.approx(8.0 + 1500 * 10 * inner.params.pwm_period_s, abs=1e-3)
    assert inner.params.sim.duration_s < 11.95
    res = gym.make(menv.RESIDUAL_ID).unwrapped
    assert res.config.action == "residual" and res.action_scale_a == pytest.approx(0.1 * res.i_max_a)


@pytest.fixture(scope="module")
def hold():
    """The registered hold task after one reset: the built-in controller has flown it to 8 s."""
    env = gym.make(menv.HOLD_ID)
    obs, info = env.reset(seed=0)
    return env, obs, info


def test_the_hold_task_starts_levitated_at_cruise(hold):
    env, obs, info = hold
    inner = env.unwrapped
    row = inner.sim._rows[inner.sim._n_rec - 1]
    assert info["time_s"] == pytest.approx(8.0, abs=0.002)
    assert row[COL.speed_m_s] == pytest.approx(10.0, abs=0.05)  # the profile's cruise
    assert row[COL.lev_gap_mean_m] == pytest.approx(inner.params.lev_gap_ref_m, abs=0.001)  # flying, at the gap
    assert env.observation_space.contains(obs)


def test_the_hold_rewards_are_of_order_one(hold):
    """Zero current at cruise: with nothing holding it the vehicle leaves the flying gap, each step earns
    in [0, 1] (the penalty capped at 1), and it earns less than a perfect step."""
    env, _, _ = hold
    rewards = []
    for _ in range(100):
        _, r, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
        rewards.append(r)
        assert not (terminated or truncated)
    rewards = np.array(rewards)
    assert np.all((rewards >= 0.0) & (rewards <= 1.0))
    assert rewards[-1] < 0.9 and rewards[0] > rewards[-1]


def test_zero_residual_is_the_builtin_controller():
    """The residual task with zero action against the built-in controller alone, same seed: the same
    recorded rows to the bit (an offset of 0 A added to every command is no change)."""
    env = menv.MaglevEnv(action="residual", **QUICK)
    env.reset(seed=4)
    for _ in range(QUICK["episode_steps"]):
        *_, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, np.float32))
    assert truncated and not terminated
    a = env.sim.channels()
    sim = Simulation(env.sim.params)
    sim.advance(env.sim.k)
    b = sim.channels()
    assert len(a["time_s"]) == len(b["time_s"])
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_a_residual_adds_its_current():
    """A residual of +1 on iq adds 0.1 i_max (96 A) to every drive's q command: 40 ms later (the 400 Hz
    current loops settled, the 1 Hz velocity loop barely reacting) the measured iq is 96 A above the
    built-in's, within 15 %."""
    iq = {}
    for q in (0.0, 1.0):
        env = menv.MaglevEnv(action="residual", **QUICK)
        env.reset(seed=1)
        nd = env.layout.n_drives
        for _ in range(20):
            env.step(np.array([0.0] * nd + [q] * nd, np.float32))
        iq[q] = env.sim._rows[env.sim._n_rec - 1][COL.iq_a]
    assert iq[1.0] - iq[0.0] == pytest.approx(0.1 * env.i_max_a, rel=0.15)


def test_a_hold_task_passes_the_env_checker():
    env = gym.make(menv.HOLD_ID, **QUICK)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert not [str(w.message) for w in caught]


def test_seeds_make_runs_reproducible():
    """Same seed and actions: identical observations and rewards, in one env and across two; another
    seed: other sensor noise."""
    rng = np.random.default_rng(0)
    a, b = menv.MaglevEnv(**QUICK), menv.MaglevEnv(**QUICK)
    actions = rng.uniform(-0.3, 0.3, (15, a.action_space.shape[0])).astype(np.float32)

    def rollout(env, seed):
        out = [env.reset(seed=seed)[0]]
        rewards = []
        for act in actions:
            obs, r, *_ = env.step(act)
            out.append(obs)
            rewards.append(r)
        return np.array(out), np.array(rewards)

    (o1, r1), (o2, r2), (o3, r3) = rollout(a, 7), rollout(b, 7), rollout(a, 8)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    assert not np.array_equal(o1, o3)


def test_the_vector_forms_step_several_envs_reproducibly():
    """gym.make_vec: the native MaglevVectorEnv and gymnasium's SyncVectorEnv, two envs in one process
    seeded 5 and 6, through an autoreset (episodes of 3 steps, 5 steps run): the same batches, and env 1
    is a single env seeded 6."""
    kw = dict(handover_s=0.0, episode_steps=3)

    def batches(mode):
        envs = gym.make_vec(menv.HOLD_ID, num_envs=2, vectorization_mode=mode, **kw)
        out = [envs.reset(seed=5)[0]]
        acts = np.tile(np.linspace(-0.5, 0.5, envs.single_action_space.shape[0], dtype=np.float32), (2, 1))
        for _ in range(5):
            obs, rew, term, trunc, _ = envs.step(acts)
            out += [obs, rew[:, None], trunc[:, None]]
        envs.close()
        return envs, out, acts[0]

    native, a, act = batches("vector_entry_point")
    sync, b, _ = batches("sync")
    assert type(native).__name__ == "MaglevVectorEnv" and type(sync).__name__ == "SyncVectorEnv"
    assert a[0].shape == (2,) + native.single_observation_space.shape
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert a[9].all() and not a[12].any(), "truncated at step 3, step 4 the autoreset"
    single = menv.MaglevEnv(**kw)
    np.testing.assert_array_equal(a[0][1], single.reset(seed=6)[0])
    np.testing.assert_array_equal(a[1][1], single.step(act)[0])
