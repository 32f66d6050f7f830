"""The Gymnasium environment: registration, the checker, determinism, the action path's physics, episode ends."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import maglev_mj.env as menv  # noqa: E402
from maglev_mj.control.controller import CS  # noqa: E402
from maglev_mj.engine.record import COL  # noqa: E402
from maglev_mj.magnetics import ForceLaws, lsm_per_unit  # noqa: E402

ENGINE = "compiled"  # the default; the Python path is held to it by the agreement test
SHORT = {"sim.duration_s": 0.3}


def _env(**kw):
    kw.setdefault("engine", ENGINE)
    return menv.MaglevEnv(overrides=kw.pop("overrides", SHORT), **kw)


def _row(env):
    sim = env.sim
    return sim._rows[sim._n_rec - 1]


def _const_action(env, id_=0.0, iq=0.0):
    nd = env.layout.n_drives
    return np.array([id_] * nd + [iq] * nd, np.float32)


def test_registered_and_spaces():
    env = gym.make(menv.ENV_ID, engine=ENGINE, overrides=SHORT)
    inner = env.unwrapped
    assert isinstance(inner, menv.MaglevEnv)
    ns, nd = inner.layout.n_segments, inner.layout.n_drives
    assert env.observation_space.shape == (8 + 2 * ns + 2 * nd,) == (len(inner.observation_names),)
    assert env.action_space.shape == (2 * nd,)
    assert inner.config.periods_per_step == 10
    env.close()


def test_any_scenario_with_overrides():
    """The paper's single inverter: one drive, so two action elements; the overrides reach the simulation."""
    path = menv.DEFAULT_SCENARIO.parent / "single_drive.toml"
    env = menv.MaglevEnv(path, overrides={"sim.duration_s": 0.1, "vehicle.mass_kg": 6000.0}, engine=ENGINE)
    assert env.layout.n_drives == 1 and env.action_space.shape == (2,)
    assert env.observation_space.shape == (8 + 2 * env.layout.n_segments + 2,)
    assert env.params.vehicle.mass_kg == 6000.0 and env.sim.n_periods == 500
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_a_routed_trip_by_name():
    """A shipped scenario by name, with stops: the reference is the planned trip's."""
    env = menv.MaglevEnv("stops", overrides={"sim.duration_s": 0.1}, engine=ENGINE)
    obs, _ = env.reset(seed=0)
    assert env.params.route.planned and env.observation_space.contains(obs)
    e = dict(zip(env.observation_names, menv.observation_elements(env.params, env.layout)))["pos_ref_m"]
    assert e.offset == env.params.profile.start_station_m
    assert e.offset + e.scale == env.params.track.length_m - env.params.profile.stop_margin_m


def test_passes_the_env_checker_with_finite_bounds():
    env = gym.make(menv.ENV_ID, engine=ENGINE, overrides=SHORT)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert not [str(w.message) for w in caught], "no warning at all (an infinite bound was one)"
    space = env.observation_space
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    names = env.unwrapped.observation_names
    gap = names.index(next(n for n in names if n.startswith("lev_gap_m/")))
    assert space.high[gap] == 5.0 and space.high[names.index("time_s")] == 2.0


def test_observations_are_clipped_to_the_bounds():
    """A vehicle pushed hard forward and lifted for 0.3 s stays in the space, and a reading beyond a
    bound (here: the DC link faked at 3x nominal) is clipped to it, not passed through."""
    env = _env()
    env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(_const_action(env, id_=-1.0, iq=1.0))
        assert env.observation_space.contains(obs)
    r = env.sim.readings
    r.dc_link_v = 3.0 * env.params.inverter.dc_link_v
    obs = env.unwrapped._observer(r, env.controller.status)
    assert obs[env.observation_names.index("dc_link_v")] == 2.0


def test_reset_is_deterministic_under_its_seed():
    env = _env()
    rng = np.random.default_rng(5)
    actions = rng.uniform(-0.3, 0.3, (15, env.action_space.shape[0])).astype(np.float32)

    def rollout(seed):
        obs = [env.reset(seed=seed)[0]]
        obs += [env.step(a)[0] for a in actions]
        return np.array(obs)

    model = env.sim.model
    a, b, c = rollout(3), rollout(3), rollout(4)
    assert env.sim.model is model, "reset must not rebuild the model"
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], c[0]), "the seed must drive the sensor noise"
    # the noise is all that differs: the same trajectory to within a few noise levels
    gaps = [i for i, n in enumerate(env.observation_names) if n.startswith("lev_gap_m/")]
    assert np.max(np.abs(a[:, gaps] - c[:, gaps])) * 0.01 < 1e-3


def test_observation_is_the_quantised_sensor_reading():
    env = _env()
    obs, _ = env.reset(seed=0)
    el = dict(zip(env.observation_names, menv.observation_elements(env.params, env.layout)))
    e = el["position_reading_m"]
    x = obs[env.observation_names.index("position_reading_m")] * e.scale + e.offset
    step = env.params.sensors.position_step_m
    assert abs(x / step - round(x / step)) < 1e-3, "the pulse counter reports whole marks"
    assert obs[env.observation_names.index("time_s")] == 0.0


def test_iq_command_is_held_and_gives_the_thrust_law():
    """(0, 0.5) per drive: the measured iq follows 0.5 i_max, the thrust is the law's at the LSM gap, forward."""
    env = _env()
    env.reset(seed=0)
    for _ in range(50):  # 0.1 s: the current loops (400 Hz) have long settled
        obs, *_ = env.step(_const_action(env, iq=0.5))
    names = env.observation_names
    iq = obs[[i for i, n in enumerate(names) if n.startswith("iq_meas_a/")]]
    id_ = obs[[i for i, n in enumerate(names) if n.startswith("id_meas_a/")]]
    np.testing.assert_allclose(iq, 0.5, atol=0.01)  # noise 2 A rms of i_max = 960 A
    np.testing.assert_allclose(id_, 0.0, atol=0.01)
    row = _row(env)
    iq_pu = 0.5 * env.i_max_a / env.params.lsm.i_ref_a
    law = lsm_per_unit(ForceLaws().constants, row[COL.lsm_gap_mean_m], 0.0)[0] * iq_pu
    assert row[COL.thrust_n] == pytest.approx(law, rel=0.01)
    assert row[COL.speed_m_s] > 0.2  # about thrust / mass x 0.1 s, less the EDS drag


def test_negative_id_lifts():
    """id < 0 gives upward active force (La per unit id is negative): the vehicle rises off its wheels."""
    env = _env()
    env.reset(seed=0)
    gap0 = env.sim.plant.state.lev_gap_m.mean()
    for _ in range(50):
        env.step(_const_action(env, id_=-0.6))
    row = _row(env)
    assert row[COL.lift_lsm_active_n] > 0.1 * env.params.vehicle.mass_kg * 9.81
    assert row[COL.lev_gap_mean_m] > gap0 + 0.001


def test_current_vector_is_limited_with_d_priority():
    """(1, 1) asks for sqrt(2) i_max: id gets i_max, nothing is left for iq."""
    env = _env()
    env.reset(seed=0)
    for _ in range(50):
        obs, *_ = env.step(_const_action(env, id_=1.0, iq=1.0))
    row = _row(env)
    assert row[COL.id_a] == pytest.approx(env.i_max_a, rel=0.01)
    assert abs(row[COL.iq_a]) < 0.01 * env.i_max_a


def test_action_is_clipped_and_checked():
    env = _env()
    env.reset(seed=1)
    o1 = env.step(_const_action(env, iq=7.0))[0]
    env.reset(seed=1)
    o2 = env.step(_const_action(env, iq=1.0))[0]
    np.testing.assert_array_equal(o1, o2)
    with pytest.raises(ValueError, match="finite"):
        env.step(_const_action(env, iq=np.nan))
    with pytest.raises(ValueError):
        env.step(np.zeros(3, np.float32))


def test_reward_terms_at_rest():
    """At rest on the wheels with no current: the gap term is the rest gap's distance from the flying gap."""
    env = _env()
    env.reset(seed=0)
    _, reward, *_, info = env.step(_const_action(env))
    t = info["reward_terms"]
    assert reward == pytest.approx(sum(t.values()))  # a penalty under the cap (1): the terms' sum
    assert 0.0 < reward < 1.0
    gaps = env.sim.plant.state.lev_gap_m
    err_sq = np.mean((gaps - env.params.lev_gap_ref_m) ** 2)
    assert t["gap"] == pytest.approx(-env.config.gap_weight_per_m2 * err_sq, rel=0.02)
    assert 0.002 < env.params.lev_gap_ref_m - gaps.mean() < 0.005
    assert abs(t["speed"]) < 1e-6 and abs(t["power"]) < 1e-3 and t["alive"] == env.config.alive_bonus


def test_terminates_off_the_guideway_with_the_reason():
    """Full reverse thrust from the start station backs the vehicle off the track's start."""
    env = _env(overrides={"sim.duration_s": 3.0})
    env.reset(seed=0)
    for i in range(1000):
        _, reward, terminated, truncated, info = env.step(_const_action(env, iq=-1.0))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert "beyond the guideway" in info["reason"] and "t = " in info["reason"]
    assert info["reward_terms"]["alive"] == 0.0
    assert -env.config.penalty_cap <= reward <= 0.0, "the step that ends the episode earns nothing"
    with pytest.raises(RuntimeError, match="reset"):
        env.step(_const_action(env))


def test_truncates_at_the_duration():
    env = _env(overrides={"sim.duration_s": 0.05}, periods_per_step=7)
    env.reset(seed=0)
    n_periods = env.sim.n_periods
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(_const_action(env))
        steps += 1
        assert not terminated
        if truncated:
            break
    assert steps == (n_periods - 1) // 7
    assert info["time_s"] == pytest.approx((1 + 7 * steps) * env.params.pwm_period_s)


def test_config_is_checked():
    with pytest.raises(ValueError, match="periods_per_step"):
        menv.EnvConfig(periods_per_step=0)
    with pytest.raises(ValueError, match="engine"):
        menv.EnvConfig(engine="fast")
    with pytest.raises(ValueError, match="gap_weight_per_m2"):
        menv.EnvConfig(gap_weight_per_m2=-1.0)


def test_compiled_and_python_paths_agree():
    """The built-in controller compiled, its commands replaced, against the building blocks in Python.

    300 PWM periods (30 steps of 10) of random current commands that lift and push the
    vehicle: every recorded truth channel, the observers' estimates and the observations
    agree to 1e-9 of each channel's peak.
    """
    envs = {engine: menv.MaglevEnv(overrides=SHORT, engine=engine) for engine in ("compiled", "python")}
    nd = envs["python"].layout.n_drives
    rng = np.random.default_rng(11)  # random commands biased to lift (id < 0) and to thrust forward
    actions = np.hstack([rng.uniform(-1.0, 0.2, (30, nd)), rng.uniform(-0.2, 1.0, (30, nd))])
    out = {}
    for engine, env in envs.items():
        env.reset(seed=2)
        obs = [env.step(a)[0] for a in actions]
        out[engine] = (env, env.sim.channels(), np.array(obs, float))
    (env_c, a, obs_c), (env_p, b, obs_p) = out["compiled"], out["python"]
    assert env_c.sim.engine == "compiled" and env_p.sim.engine == "python"
    assert len(a["time_s"]) == len(b["time_s"]) == 31
    assert np.ptp(a["speed_m_s"]) > 0.05 and np.ptp(a["lev_gap_mean_m"]) > 1e-4, "the commands must move the vehicle"
    worst = {}
    for name, x in a.items():
        y = b[name]
        if np.all(np.isnan(y)):  # the Python controller's internal signals are not recorded
            continue
        scale = max(np.max(np.abs(x)), 1e-30)
        worst[name] = float(np.max(np.abs(x - y)) / scale)
    assert len(worst) > 50
    bad = {k: v for k, v in worst.items() if not v <= 1e-9}
    assert not bad, f"the paths differ (relative to each channel's peak): {bad}"
    np.testing.assert_allclose(obs_c, obs_p, rtol=0, atol=1e-6)  # float32 observations
    observers = [CS.accel_model_m_s2, CS.x_hat_m, CS.v_hat_m_s, CS.theta_hat_rad, CS.iq_applied_pu]
    np.testing.assert_allclose(env_c.controller.status[observers], env_p.controller.status[observers], rtol=1e-9)
