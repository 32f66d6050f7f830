"""Several environments in one process, batched: :class:`MaglevVectorEnv` (gymnasium's ``VectorEnv``).

``gym.make_vec(id, num_envs=n, vectorization_mode="vector_entry_point")`` builds it for every
registered task (``"sync"`` gives gymnasium's generic ``SyncVectorEnv`` of the same envs). The
envs are stepped in turn in this thread, as ``SyncVectorEnv`` does, but into preallocated batch
arrays and with a small ``info`` (``time_s`` per env, ``reason`` where an episode ended): the
generic one merges every env's ``info`` dict (the reward's terms included) key by key each step,
which cost about 40 % of the step (``benchmarks/env_steps.py --num-envs``). Autoreset: gymnasium's
``NEXT_STEP`` mode (the step after an episode's last one resets that env, reward 0), the same as
``SyncVectorEnv``'s default, so the two give identical batches (tested).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from .maglev_env import MaglevEnv

__all__ = ["MaglevVectorEnv"]


class MaglevVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` :class:`MaglevEnv` of the same settings (``**kwargs``), stepped in turn; seeds ``s + i``."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, **kwargs):
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs must be an int >= 1, not {num_envs!r}")
        kwargs.pop("render_mode", None)  # the env renders nothing
        kwargs.pop("max_episode_steps", None)  # gym.make_vec passes the spec's: the env's episode_steps is it
        self.envs = [MaglevEnv(**kwargs) for _ in range(num_envs)]
        self.num_envs = num_envs
        first = self.envs[0]
        self.single_observation_space, self.single_action_space = first.observation_space, first.action_space
        self.observation_space = batch_space(first.observation_space, num_envs)
        self.action_space = batch_space(first.action_space, num_envs)
        self.render_mode = None
        self._obs = np.zeros((num_envs,) + first.observation_space.shape, np.float32)
        self._rewards = np.zeros(num_envs)
        self._terminated = np.zeros(num_envs, np.bool_)
        self._truncated = np.zeros(num_envs, np.bool_)
        self._time_s = np.zeros(num_envs)
        self._autoreset = np.zeros(num_envs, np.bool_)

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        seeds = [None if seed is None else seed + i for i in range(self.num_envs)] if not isinstance(
            seed, (list, tuple)) else list(seed)
        for i, env in enumerate(self.envs):
            self._obs[i], info = env.reset(seed=seeds[i], options=options)
            self._time_s[i] = info["time_s"]
        self._autoreset[:] = False
        return self._obs.copy(), {"time_s": self._time_s.copy()}

    def step(self, actions):
        reasons = {}
        for i, env in enumerate(self.envs):
            if self._autoreset[i]:
                self._obs[i], info = env.reset()
                self._rewards[i], self._terminated[i], self._truncated[i] = 0.0, False, False
            else:
                self._obs[i], self._rewards[i], self._terminated[i], self._truncated[i], info = env.step(actions[i])
                if info["reason"] is not None:
                    reasons[i] = info["reason"]
            self._time_s[i] = info["time_s"]
        self._autoreset = self._terminated | self._truncated
        info = {"time_s": self._time_s.copy()}
        if reasons:
            info["reason"] = reasons
        return self._obs.copy(), self._rewards.copy(), self._terminated.copy(), self._truncated.copy(), info

    def close_extras(self, **kwargs):
        for env in self.envs:
            env.close()
