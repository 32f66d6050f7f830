"""Gymnasium environments of the Urban Maglev (extra ``[rl]``: ``pip install "maglev_mj[rl]"``).

``import maglev_mj`` (gymnasium installed) and ``import maglev_mj.env`` register the tasks of
:mod:`maglev_mj.gym_registry`: ``maglev_mj/UrbanMaglev-v0``, ``maglev_mj/LevitationHold-v0``,
``maglev_mj/LevitationHoldResidual-v0``::

    import gymnasium as gym, maglev_mj
    env = gym.make("maglev_mj/LevitationHold-v0")
    envs = gym.make_vec("maglev_mj/LevitationHold-v0", num_envs=4, vectorization_mode="vector_entry_point")

* :class:`MaglevEnv` -- the environment (:mod:`.maglev_env`: spaces, episode, info);
* :class:`EnvConfig` -- step length, engine and the reward's weights (:mod:`.config`);
* :mod:`.observation` -- every observation element, its unit and normalisation;
* :class:`MaglevVectorEnv` -- several envs in one process, batched (:mod:`.vector`);
* :class:`CurrentCommandController` -- the current loops under an outside (id, iq) command:
  :class:`maglev_mj.control.CurrentController` (:mod:`.current_control`).
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - depends on the installation
    raise ImportError('maglev_mj.env needs gymnasium >= 1.0: pip install "maglev_mj[rl]" '
                      '(from a source checkout: pip install -e ".[rl]")') from exc

from .config import EnvConfig
from .current_control import CurrentCommandController
from .maglev_env import DEFAULT_SCENARIO, MaglevEnv
from .observation import ObservationElement, observation_elements
from .vector import MaglevVectorEnv

from ..gym_registry import TASKS, register_envs

__all__ = ["ENV_ID", "HOLD_ID", "RESIDUAL_ID", "TASKS", "EnvConfig", "CurrentCommandController", "MaglevEnv", "DEFAULT_SCENARIO",
           "ObservationElement", "observation_elements",
           "MaglevVectorEnv"]

ENV_ID = "maglev_mj/UrbanMaglev-v0"
HOLD_ID = "maglev_mj/LevitationHold-v0"
RESIDUAL_ID = "maglev_mj/LevitationHoldResidual-v0"

register_envs()
