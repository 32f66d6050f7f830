"""The environment's configuration: step length, engine and the reward's weights (SI units)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

ENV_ENGINES = ("compiled", "python")
ACTION_MODES = ("current", "residual")


@dataclass(frozen=True)
class EnvConfig:
    """How :class:`~maglev_mj.env.MaglevEnv` steps and what it rewards.

    The reward of one step (dimensionless, per step) is ``alive_bonus - clip(penalty, 0, penalty_cap)``::

        penalty = min(speed_weight_s2_m2 * (v - v_ref)^2, cap_speed)             speed tracking, truth vs profile
                + min(gap_weight_per_m2  * mean_i (g1_i - g_ref)^2, cap_gap)     levitation gap error over the segments
                + min(accel_weight_s4_m2 * |a_secondary|^2, cap_accel)           ride: the cabin's acceleration
                + min(power_weight_per_w * P, cap_power)                         electrical power into the windings

    (``term_caps = (cap_speed, cap_gap, cap_accel, cap_power)``, default no cap: each term may then
    take the whole step; capped, a term that is lost still leaves the others' credit to earn, which
    gives a learner a gradient before it masters the hardest term)

    so with the defaults (``alive_bonus = penalty_cap = 1``) a step earns between 0 (an error of
    the size below, or worse) and 1 (perfect) while flying, and at most 0 on the step that ends the
    episode early (the alive bonus is lost): rewards of order one, and ending early never pays.

    ``v``, ``g1_i`` and ``a_secondary`` are the simulator's truth at the step's last PWM
    period (the secondary's acceleration the second difference of its position over the
    last two periods, gravity excluded); ``v_ref`` the profile speed; ``g_ref`` the scenario's
    flying gap (:attr:`~maglev_mj.params.Params.lev_gap_ref_m`); ``P`` the mean electrical
    power over the step (W, signed: regeneration earns back what it returns). With the
    defaults a 1 m/s speed error, a 10 mm gap error, a 3 m/s^2 cabin acceleration and 100 kW
    each cost about 1.

    Fields:
        periods_per_step: PWM periods per env step (N; 10 = 2 ms at 5 kHz).
        engine: ``"compiled"`` (the built-in controller compiled, its loops' current commands
            replaced through ``VectorController.current_command_a``; the speed path) or ``"python"``
            (the Python engine, :mod:`maglev_mj.engine.python_loop`, with the building-block
            :class:`~maglev_mj.control.current.CurrentController`, or with a hand-over or the residual
            action the built-in controller's ``step``; about 10x slower).
        speed_weight_s2_m2: weight of the squared speed error, per (m/s)^2.
        gap_weight_per_m2: weight of the mean squared levitation-gap error, per m^2.
        accel_weight_s4_m2: weight of the squared secondary acceleration, per (m/s^2)^2.
        power_weight_per_w: weight of the mean electrical power, per W.
        alive_bonus: reward per step not terminated (so that ending early never pays).
        penalty_cap: the largest penalty a step can cost (the sum above is clipped to [0, cap]);
            ``math.inf``: no cap (the sum as is, regeneration may then earn a bonus).
        term_caps: the cap of each term (speed, gap, accel, power), dimensionless.
        handover_s: simulated time (s) the built-in controller flies before the agent takes over;
            ``reset`` runs it (compiled) from t = 0 to there: the hold tasks start at cruise, levitated.
            0: the agent from the first period.
        episode_steps: env steps after the hand-over before the episode is truncated; 0: until
            ``sim.duration_s`` (the scenario's duration is set to fit otherwise).
        action: ``"current"`` (the action is the id, iq commands, times ``i_max``) or ``"residual"``
            (the action times ``residual_scale * i_max`` is ADDED to the built-in controller's id,
            iq commands: zero action = the built-in controller).
        residual_scale: the residual action's full scale as a fraction of ``i_max``.
    """

    periods_per_step: int = 10
    engine: str = "compiled"
    speed_weight_s2_m2: float = 1.0
    gap_weight_per_m2: float = 1.0e4
    accel_weight_s4_m2: float = 0.1
    power_weight_per_w: float = 1.0e-5
    alive_bonus: float = 1.0
    penalty_cap: float = 1.0
    term_caps: tuple = (math.inf, math.inf, math.inf, math.inf)
    handover_s: float = 0.0
    episode_steps: int = 0
    action: str = "current"
    residual_scale: float = 0.1

    def __post_init__(self):
        if not (isinstance(self.periods_per_step, int) and self.periods_per_step >= 1):
            raise ValueError(f"EnvConfig.periods_per_step must be an int >= 1, not {self.periods_per_step!r}")
        if self.engine not in ENV_ENGINES:
            raise ValueError(f"EnvConfig.engine must be one of {ENV_ENGINES}, not {self.engine!r}")
        if self.action not in ACTION_MODES:
            raise ValueError(f"EnvConfig.action must be one of {ACTION_MODES}, not {self.action!r}")
        if not (isinstance(self.episode_steps, int) and self.episode_steps >= 0):
            raise ValueError(f"EnvConfig.episode_steps must be an int >= 0, not {self.episode_steps!r}")
        caps = tuple(self.term_caps)
        if len(caps) != 4 or not all(isinstance(c, (int, float)) and c >= 0.0 for c in caps):
            raise ValueError(f"EnvConfig.term_caps must be 4 numbers >= 0 (speed, gap, accel, power), not {caps!r}")
        object.__setattr__(self, "term_caps", caps)
        for name in ("penalty_cap", "handover_s", "residual_scale"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value >= 0.0):
                raise ValueError(f"EnvConfig.{name} must be a number >= 0, not {value!r}")
        for f in fields(self):
            if f.name.endswith(("_weight_s2_m2", "_weight_per_m2", "_weight_s4_m2", "_weight_per_w")):
                value = getattr(self, f.name)
                if not (isinstance(value, (int, float)) and value >= 0.0):
                    raise ValueError(f"EnvConfig.{f.name} must be a number >= 0, not {value!r}")
