"""The Gymnasium tasks: their ids, entry points and settings, registered without importing the simulator.

``import maglev_mj`` registers them when gymnasium is importable, lazily: if gymnasium is already
imported it registers at once, otherwise on gymnasium's own import (a post-import hook,
:func:`install_hook`), so ``import maglev_mj`` never pays gymnasium's import (~0.2 s) and gymnasium
stays an optional dependency (extra ``[rl]``). ``import maglev_mj.env`` registers them too.
Registering names an entry point string: the simulator is imported by ``gym.make`` only.

=====================================  =========================================================
id                                     task
=====================================  =========================================================
maglev_mj/UrbanMaglev-v0               the scenario's whole trip (baseline: 10 499 steps of 2 ms);
                                       the agent commands id, iq per drive from standstill
maglev_mj/LevitationHold-v0            hold the flying gap at cruise: the built-in controller flies
                                       the baseline to t = 8 s (10 m/s, levitated), the agent then
                                       commands id, iq per drive for 1500 steps (3 s, 30 m of cruise)
maglev_mj/LevitationHoldResidual-v0    the same episode, the action ADDED to the built-in controller's
                                       id, iq (scale 0.1 i_max): zero action = the built-in controller
=====================================  =========================================================

The hold tasks' reward (:class:`~maglev_mj.env.config.EnvConfig`): per step ``1 - penalty``, the
penalty the sum of four capped terms: ``0.7 min((e_gap / 3 mm)^2, 1)`` (r.m.s. over the segments),
``0.2 min((e_speed / 1 m/s)^2, 1)``, ``0.05 min((a_cabin / 10 m/s^2)^2, 1)`` (the curve's 2 m/s^2 of
centripetal acceleration costs 0.002) and ``0.05 min(P / 1 MW, 1)``: a step earns 0 to 1 (the
built-in controller about 0.9), an episode at most 1500.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys

__all__ = ["TASKS", "ENTRY_POINT", "VECTOR_ENTRY_POINT", "register_envs", "install_hook"]

ENTRY_POINT = "maglev_mj.env.maglev_env:MaglevEnv"
VECTOR_ENTRY_POINT = "maglev_mj.env.vector:MaglevVectorEnv"  #: gym.make_vec(..., vectorization_mode="vector_entry_point")

#: the hold tasks: cruise of the baseline (7.75 s to 11.95 s at 10 m/s), the agent from 8 s for 3 s; the
#: reward's terms capped at 0.7 (gap), 0.2 (speed), 0.05 (cabin acceleration), 0.05 (power), together 1
_HOLD = dict(scenario="baseline", handover_s=8.0, episode_steps=1500, periods_per_step=10,
             gap_weight_per_m2=0.7 / 0.003 ** 2, speed_weight_s2_m2=0.2 / 1.0 ** 2,
             accel_weight_s4_m2=0.05 / 10.0 ** 2, power_weight_per_w=0.05 / 1.0e6, term_caps=(0.2, 0.7, 0.05, 0.05))

#: id -> keyword arguments of :class:`~maglev_mj.env.MaglevEnv` (what ``gym.make(id)`` passes)
TASKS: dict[str, dict] = {
    "maglev_mj/UrbanMaglev-v0": {},
    "maglev_mj/LevitationHold-v0": dict(_HOLD),
    "maglev_mj/LevitationHoldResidual-v0": dict(_HOLD, action="residual", residual_scale=0.1),
}


def register_envs() -> None:
    """Register every task of :data:`TASKS` with gymnasium (those not registered yet)."""
    import gymnasium

    for env_id, kwargs in TASKS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                               kwargs=dict(kwargs),
                               max_episode_steps=kwargs.get("episode_steps") or None)


class _RegisterAfterImport(importlib.abc.MetaPathFinder):
    """Finds nothing itself: wraps gymnasium's loader so that :func:`register_envs` runs after it."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)  # once; and the lookup below must not find this finder again
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_register(module):
            exec_module(module)
            register_envs()

        spec.loader.exec_module = exec_then_register
        return spec


def install_hook() -> None:
    """Register now if gymnasium is imported; else once it is (nothing if it is not installed)."""
    if sys.modules.get("gymnasium") is not None:  # imported (None: an import was blocked)
        register_envs()
    elif importlib.util.find_spec("gymnasium") is not None:
        if not any(isinstance(f, _RegisterAfterImport) for f in sys.meta_path):
            sys.meta_path.insert(0, _RegisterAfterImport())
