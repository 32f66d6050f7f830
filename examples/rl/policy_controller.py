"""A trained Stable-Baselines3 policy as a maglev_mj controller (``--controller`` spec).

    maglev run baseline --controller examples/rl/policy_controller.py:LevitationHoldPPO

:class:`PolicyController` is the built-in :class:`~maglev_mj.control.VectorController` with the
policy's action written into it exactly as the environment of its task does
(:mod:`maglev_mj.gym_registry`): every ``periods_per_step`` PWM periods within the task's window
(``handover_s`` to ``handover_s + episode_steps`` steps) the observation of the env
(:mod:`maglev_mj.env.observation`, from the previous period's readings and the controller's
status) goes through the policy, its action into ``current_command_a`` (current task) or
``current_offset_a`` (residual task); outside the window the built-in controller flies alone (the
policy never learnt the start, the braking or the stop), its vertical loop's integrators cleared
at the hand-back (they ran on while replaced). The built-in's velocity loop then recovers whatever
position lag the policy left (position form: no bumpless transfer). Needs ``maglev_mj[rl-train]``
(stable-baselines3, torch).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO

from maglev_mj.control import Readings, VectorController
from maglev_mj.control.loops import vertical_slots
from maglev_mj.env.observation import Observer
from maglev_mj.gym_registry import TASKS
from maglev_mj.params import Params, ScenarioError
from maglev_mj.vehicle_design import DriveLayout

HERE = Path(__file__).resolve().parent


class PolicyController(VectorController):
    """The built-in controller, commanded by a saved policy over its task's window (subclass: set the two)."""

    POLICY: Path = HERE / "levitation_hold_ppo.zip"
    TASK: dict = TASKS["maglev_mj/LevitationHold-v0"]  #: the env settings the policy was trained with

    def __init__(self, params: Params):
        # one intra-op thread: GNU OpenMP's thread team does not survive a fork, and the bench loads every
        # controller once in its parent (the spec check) before it forks its workers: with torch's default two
        # threads every forked case hung in gomp_team_barrier_wait_end at its own PPO.load (seen on maglev bench;
        # with one thread none does). A 64 x 64 MLP at batch 1 has nothing to share between threads anyway.
        torch.set_num_threads(1)
        self.policy = PPO.load(self.POLICY, device="cpu")
        super().__init__(params)

    def reset(self, params: Params) -> None:
        super().reset(params)
        task = self.TASK
        self.n_per_step = N = task.get("periods_per_step", 10)
        T = params.pwm_period_s
        self.k0 = 1 + N * int(round(task.get("handover_s", 0.0) / (N * T)))  # the env's first agent period
        steps = task.get("episode_steps", 0)
        self.k_end = self.k0 + steps * N if steps else math.inf
        self.residual = task.get("action") == "residual"
        self.scale_a = params.controller.current_limit_pu * params.lsm.i_ref_a * (
            task.get("residual_scale", 0.1) if self.residual else 1.0)
        # the observation as the task's env normalises it: its duration (the hand-over and the episode)
        env_params = params.replace({"sim.duration_s": self.k_end * T}) if steps else params
        self.observer = Observer(env_params, DriveLayout.from_params(params), i_fac=self.i_fac)
        trained = tuple(self.policy.observation_space.shape)
        if trained != (self.observer.size,):  # another vehicle: refused here, not at the hand-over
            raise ScenarioError(f"{type(self).__name__}: the policy {self.POLICY.name} observes {trained[0]} values "
                                f"(the vehicle it was trained on); {params.name}'s vehicle with {self.n_drives} drives "
                                f"gives {self.observer.size}")
        self.k, self.last = 0, None
        first = vertical_slots(params.vehicle.modules)["int"]
        self.int_slots = slice(first, first + 3 * params.vehicle.modules)  # the vertical loop's integrators

    def step(self, r: Readings):
        k = self.k
        if self.k0 <= k < self.k_end and (k - self.k0) % self.n_per_step == 0:
            obs = self.observer(self.last, self.status)  # what the env observed after its last step
            action, _ = self.policy.predict(obs, deterministic=True)
            a = np.clip(np.asarray(action, float), -1.0, 1.0) * self.scale_a
            nd = self.n_drives
            target = self.current_offset_a if self.residual else self.current_command_a
            target.real, target.imag = a[:nd], a[nd:]
        elif k == self.k_end:  # the window is over: the built-in controller alone, its gap integrators
            self.current_command_a[:] = np.nan  # cleared (they integrated the policy's gap errors while
            self.current_offset_a[:] = np.nan  # replaced: wound up, they held id at the limit)
            if not self.residual:
                self.vertical.state[self.int_slots] = 0.0
        self.k, self.last = k + 1, r
        return super().step(r)


class LevitationHoldPPO(PolicyController):
    """PPO on ``maglev_mj/LevitationHold-v0`` (examples/rl/train_ppo.py), flying 8 s to 11 s of the baseline."""


class LevitationHoldResidualPPO(PolicyController):
    """PPO on ``maglev_mj/LevitationHoldResidual-v0``: added to the built-in controller's currents, 8 s to 11 s."""

    POLICY = HERE / "levitation_hold_residual_ppo.zip"
    TASK = TASKS["maglev_mj/LevitationHoldResidual-v0"]
