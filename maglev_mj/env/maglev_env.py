"""The Gymnasium environment: the Urban Maglev trip with the agent commanding the drive currents.

One env step is ``periods_per_step`` PWM periods of the closed loop
(:class:`~maglev_mj.sim.Simulation`). The agent's action sets, per drive, the d and q
winding-current commands the built-in current loops then hold for those periods (the
angle observer and the current loops with back-EMF feed-forward stay; the velocity and
vertical loops are the agent's job), or (``action="residual"``) adds to the built-in
controller's commands. The observation is the sensor readings and the reference
(:mod:`maglev_mj.env.observation`); the reward is in :class:`~maglev_mj.env.config.EnvConfig`.
With ``handover_s > 0`` the built-in controller flies the first ``handover_s`` of every episode
(the hold tasks of :mod:`maglev_mj.env.tasks` start levitated at cruise).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Mapping

import gymnasium as gym
import numba
import numpy as np

from ..control.controller import VectorController
from ..engine.record import COL, N_SCALAR, SEG_FAMILY
from ..params import Params, load_scenario
from ..resources import resolve_scenario, scenario_path
from ..sim import Simulation
from ..vehicle_design import DriveLayout
from .config import EnvConfig
from ..control.current import CurrentController
from .observation import Observer

__all__ = ["MaglevEnv", "DEFAULT_SCENARIO"]

DEFAULT_SCENARIO = scenario_path("baseline")  #: the shipped baseline (paper Fig 5)


class MaglevEnv(gym.Env):
    """The maglev vehicle's trip as a Gymnasium environment (``maglev_mj/UrbanMaglev-v0``).

    Args:
        scenario: a scenario file, a shipped scenario's name (``"mass_11500"``), or a
            :class:`~maglev_mj.params.Params`; default the shipped baseline.
        overrides: dotted-key overrides of the scenario (``{"vehicle.mass_kg": 6000}``).
        config: an :class:`EnvConfig`; any of its fields may also be given as keywords
            (``periods_per_step=20``), which override it.
        render_mode: only ``None`` (see ``maglev run --rerun`` for pictures).

    Spaces:
        observation: ``Box(-bound, bound, (8 + 2 n_segments + 2 n_drives,), float32)``, each
            element ``(raw - offset) / scale`` clipped to its bound (:attr:`observation_names`,
            the table in :mod:`maglev_mj.env.observation`).
        action: ``Box(-1, 1, (2 n_drives,), float32)``: the id commands of every drive, then
            the iq commands, each times ``i_max = controller.current_limit_pu * lsm.i_ref_a``
            (A, winding current, estimated rotor frame); with ``action="residual"`` times
            ``residual_scale * i_max`` and added to the built-in controller's commands. The current
            vector of a drive is then limited to magnitude ``i_max`` with d-axis priority, as the
            built-in controller does. An action outside [-1, 1] is clipped; a non-finite one is
            refused (ValueError).

    Episode: ``reset`` puts the vehicle at rest at the profile's start (t = 0, no model
    rebuild) and runs the first PWM period with zero voltage to take the first readings
    (with ``handover_s > 0``: the built-in controller flies to ``handover_s``, compiled);
    each step then runs ``periods_per_step`` periods. Terminated when the simulation stops
    on a guideway limit or divergence (``info["reason"]`` names what, where, when);
    truncated after ``episode_steps`` steps, or when the next step would run past
    ``sim.duration_s``. ``reset(seed=s)`` draws the sensor noise from ``s``: the same seed
    gives identical observations and, under the same actions, identical rewards.

    ``info``: ``time_s`` (simulated time reached), ``reason`` (None or the failure), and
    from ``step`` ``reward_terms`` (the reward's parts, see :class:`EnvConfig`), from
    ``reset`` ``sensor_seed`` (the ``sim.seed`` the noise was drawn with).
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario: str | Path | Params | None = None, *, overrides: Mapping[str, Any] | None = None,
                 config: EnvConfig | None = None, render_mode: str | None = None, **config_fields):
        if render_mode is not None:
            raise ValueError(f"MaglevEnv has no render mode {render_mode!r} (only None)")
        self.render_mode = None
        self.config = cfg = dataclasses.replace(config or EnvConfig(), **config_fields)
        if isinstance(scenario, Params):
            params = scenario.replace(dict(overrides)) if overrides else scenario
        else:
            params = load_scenario(DEFAULT_SCENARIO if scenario is None else resolve_scenario(scenario), overrides)
        if params.scenario.mode != "run":
            raise ValueError(f"{params.source}: scenario.mode = {params.scenario.mode!r}: the env runs trips ('run')")
        N = cfg.periods_per_step
        T = params.pwm_period_s
        # reset runs periods 0 .. k0 - 1 (the first readings; the built-in controller's hand-over flight), k0 - 1
        # a whole number of steps so that each step's last period is a recorded one (every N-th)
        self._k0 = 1 + N * int(round(cfg.handover_s / (N * T)))
        fit = {"sim.duration_s": (self._k0 + cfg.episode_steps * N) * T} if cfg.episode_steps else {}
        # one recorded row per step, at its last period (step s runs periods k0 + sN .. k0 + (s + 1)N - 1)
        self.params = params.replace({"sim.record_every": N, "sim.max_record_rows": 0, **fit})
        self.layout = DriveLayout.from_params(self.params)
        self._builtin = cfg.engine == "compiled" or cfg.handover_s > 0 or cfg.action == "residual"
        if self._builtin:  # the built-in controller (compiled; in the reference loop with engine "python")
            if self.params.lsm.stator == "sections":
                raise ValueError(f"{params.source}: lsm.stator = 'sections': the env's action drives vehicle-"
                                 f"following drives only")
            self.controller = VectorController(self.params)
        else:  # the building blocks in Python, through the reference loop
            self.controller = CurrentController(self.params)
        if self._k0 + N > round(self.params.sim.duration_s / T):
            raise ValueError(f"{params.source}: sim.duration_s = {self.params.sim.duration_s:g} s leaves no step after "
                             f"the hand-over at {cfg.handover_s:g} s")
        self.sim = Simulation(self.params, controller=self.controller, engine=cfg.engine)
        self._observer = Observer(self.params, self.layout, i_fac=self.controller.i_fac)
        nd = self.layout.n_drives
        self.i_max_a = self.params.controller.current_limit_pu * self.params.lsm.i_ref_a
        bound = self._observer.bound
        self.observation_space = gym.spaces.Box(-bound, bound, (self._observer.size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2 * nd,), np.float32)
        self.step_period_s = N * self.params.pwm_period_s
        #: A per unit of action: i_max, or residual_scale * i_max (the residual task)
        self.action_scale_a = self.i_max_a * (cfg.residual_scale if cfg.action == "residual" else 1.0)
        self._action = np.zeros(2 * nd)  # the clipped action times i_max (A)
        self._gap_cols = N_SCALAR + SEG_FAMILY.lev_gap_m * self.layout.n_segments + np.arange(self.layout.n_segments)
        self._gap_ref_m = self.params.lev_gap_ref_m
        self._ended = True

    @property
    def _target(self) -> np.ndarray:
        """Where the action goes (the controller's reset makes new arrays): the commands that replace
        the built-in loops' (``current_command_a``), or with ``action="residual"`` the offset added to them."""
        c = self.controller
        return c.current_offset_a if self.config.action == "residual" else c.current_command_a

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Name (with its unit) of each observation element, in order."""
        return self._observer.names

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        sensor_seed = int(self.np_random.integers(0, 2**31 - 1))
        p = self.params
        self.sim.params = dataclasses.replace(p, sim=dataclasses.replace(p.sim, seed=sensor_seed))
        self.sim.reset()
        if self._k0 > 1:  # the built-in controller flies to the hand-over
            _, reason = self.sim.advance(self._k0)
        else:
            self._target[:] = 0.0  # not NaN: from the first step on (the current mode: the built-in loops out)
            _, reason = self.sim.advance(1)  # period 0: zero volts, the first readings
        self._target[:] = 0.0
        self._steps = 0
        self._ended = reason is not None
        return self._observe(), {"time_s": self.sim.time_s, "reason": reason, "sensor_seed": sensor_seed}

    def step(self, action):
        if self._ended:
            raise RuntimeError("MaglevEnv.step after the episode ended: call reset()")
        a = np.asarray(action, dtype=float)
        if a.shape != self.action_space.shape or not np.isfinite(a).all():
            raise ValueError(f"action must be {self.action_space.shape} finite values in [-1, 1], got {action!r}")
        np.clip(a, -1.0, 1.0, out=self._action)
        self._action *= self.action_scale_a
        cmd = self._target  # id + j iq per drive
        nd = cmd.shape[0]
        cmd.real = self._action[:nd]
        cmd.imag = self._action[nd:]
        sim = self.sim
        e0 = sim.energy["energy_in_j"]
        n, reason = sim.advance(self.config.periods_per_step)
        power_w = (sim.energy["energy_in_j"] - e0) / (n * sim.period_s) if n else 0.0
        reward, terms = self._reward(power_w)
        terminated = reason is not None
        self._steps += 1
        truncated = not terminated and (sim.k + self.config.periods_per_step > sim.n_periods
                                        or self._steps == self.config.episode_steps)
        self._ended = terminated or truncated
        info = {"time_s": sim.time_s, "reason": reason, "reward_terms": terms}
        return self._observe(), reward, terminated, truncated, info

    def _observe(self) -> np.ndarray:
        return self._observer(self.sim.readings, self.controller.status)

    def _reward(self, power_w: float) -> tuple[float, dict[str, float]]:
        """The step's reward from the last recorded row (truth) and the mean power (see :class:`EnvConfig`)."""
        sim, c = self.sim, self.config
        row = sim._rows[sim._n_rec - 1]  # the step's last period (or the failing one)
        speed_sq, gap_sq, accel_sq = tracking_errors(row, self._gap_cols, self._gap_ref_m)
        terms = {"speed": -c.speed_weight_s2_m2 * speed_sq, "gap": -c.gap_weight_per_m2 * gap_sq,
                 "accel": -c.accel_weight_s4_m2 * accel_sq, "power": -c.power_weight_per_w * power_w,
                 "alive": c.alive_bonus if sim.failure is None else 0.0}
        cs, cg, ca, cp = c.term_caps
        penalty = min(-terms["speed"], cs) + min(-terms["gap"], cg) + min(-terms["accel"], ca) + min(-terms["power"], cp)
        return terms["alive"] - min(max(penalty, 0.0), c.penalty_cap), terms


@numba.njit(cache=True)
def tracking_errors(row, gap_cols, gap_ref_m):
    """From a recorded row (truth): squared speed error (m/s)^2, mean squared gap error over the
    segments ``gap_cols`` (m^2), squared secondary acceleration (m/s^2)^2."""
    e = row[COL.speed_m_s] - row[COL.speed_ref_m_s]
    g = 0.0
    for c in gap_cols:
        d = row[c] - gap_ref_m
        g += d * d
    ax, ay, az = row[COL.secondary_accel_x_m_s2], row[COL.secondary_accel_y_m_s2], row[COL.secondary_accel_z_m_s2]
    return e * e, g / gap_cols.shape[0], ax * ax + ay * ay + az * az
