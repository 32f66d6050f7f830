"""The closed loop over one PWM period as a map x_k -> x_{k+1}, its Jacobian, its eigenvalues.

:func:`period_map` runs exactly one period of the Python reference loop
(:meth:`maglev_mj.engine.reference.ReferenceLoop.period`: sensors, controller, inverter, LSM,
plant, MuJoCo) from the trim state displaced by ``x`` (:class:`~maglev_mj.modes.state.StateMap`);
the open loop (:func:`held_current_map`) bypasses controller, inverter and LSM and applies the trim's
period-mean segment currents. :func:`jacobian` differentiates either by central differences.

Step sizes (:meth:`StateMap.scales`): about 1e-6 of each state's natural scale -- 1 um and 1 urad
against the force laws' ~5 mm decay length and the 1-3 m lever arms, 1e-5 m/s, 1 mA against
600 A per unit. For a smooth map the central difference's truncation error is ``h^2 f'''/6``,
(h/L)^2 ~ 4e-8 relative here, and its rounding error ``eps |f| / h``: positions are carried to
~1e-14 m at a 30 m station, 1e-8 of the 1 um step. Both are far below the 1e-3 the eigenvalues
are used to; :func:`jacobian` with ``step_factor=10`` checks it (tests/test_modes.py). The steps
stay clear of every branch of the loop: the observer gate (4.5 mm), the current and voltage limits,
the wheel contacts (mm away at trim).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from .state import StateMap, restore
from .trim import Trim

__all__ = ["Linearisation", "linearise", "jacobian", "period_map", "held_current_map", "continuous_poles"]


def period_map(trim: Trim, smap: StateMap) -> Callable[[np.ndarray], np.ndarray]:
    """x_k -> x_{k+1} of the closed loop: one period of the reference loop from the trim displaced by x."""
    sim, base = trim.sim, trim.base

    def step(x: np.ndarray) -> np.ndarray:
        smap.write(sim, base, x)
        reason = sim._loop.period(sim, base.sim_k)
        if reason is not None:
            raise RuntimeError(f"linearisation at {trim.speed_m_s:g} m/s: {reason}")
        return smap.read(sim, base)
    return step


def held_current_period(sim, id_seg_pu: np.ndarray, iq_seg_pu: np.ndarray) -> None:
    """One PWM period of the plant alone with the segment currents (pu) held: the loop's physics substeps."""
    m, d, plant = sim.model, sim.data, sim.plant
    for _ in range(sim.params.sim.physics_substeps):
        mujoco.mj_step1(m, d)
        plant.sense(d)
        plant.apply_forces(d, id_seg_pu, iq_seg_pu)
        mujoco.mj_step2(m, d)


def held_current_map(trim: Trim, smap: StateMap) -> Callable[[np.ndarray], np.ndarray]:
    """x_k -> x_{k+1} of the open loop: the mechanics with the trim currents held (controller bypassed)."""
    sim, base = trim.sim, trim.base

    def step(x: np.ndarray) -> np.ndarray:
        smap.write(sim, base, x)
        held_current_period(sim, trim.id_seg_pu, trim.iq_seg_pu)
        return smap.read(sim, base)
    return step


def jacobian(step: Callable[[np.ndarray], np.ndarray], x0: np.ndarray, h: np.ndarray, *,
             difference: Callable[[np.ndarray, np.ndarray], np.ndarray] = np.subtract,
             step_factor: float = 1.0) -> np.ndarray:
    """(n, n) central-difference Jacobian of ``step`` at ``x0`` with steps ``h * step_factor`` (n,)."""
    n = len(x0)
    a = np.empty((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h[i] * step_factor
        a[:, i] = difference(step(x0 + e), step(x0 - e)) / (2.0 * e[i])
    return a


@dataclass
class Linearisation:
    """``a`` (n, n) the period map's Jacobian; ``z`` (n,) its eigenvalues, ``right`` (n, n) and
    ``left`` (n, n) eigenvectors (columns; ``left[:, k] @ right[:, k] = 1``); ``period_s``."""

    a: np.ndarray
    z: np.ndarray
    right: np.ndarray
    left: np.ndarray
    smap: StateMap
    period_s: float
    open_loop: bool

    @property
    def s(self) -> np.ndarray:
        """(n,) continuous-time equivalents log(z) / T (1/s); -inf where z = 0."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.log(self.z.astype(complex)) / self.period_s


def linearise(trim: Trim, *, open_loop: bool = False, step_factor: float = 1.0) -> Linearisation:
    """The Jacobian of the closed (or, ``open_loop``, held-current) period map at ``trim`` and its eigen-decomposition.

    Leaves ``trim.sim`` back in the trim state.
    """
    smap = StateMap(trim.sim, frame_rot=trim.primary_frame_rot, mechanical_only=open_loop)
    step = (held_current_map if open_loop else period_map)(trim, smap)
    restore(trim.sim, trim.base)
    x0 = smap.read(trim.sim, trim.base)
    a = jacobian(step, x0, smap.scales(), difference=smap.difference, step_factor=step_factor)
    restore(trim.sim, trim.base)
    z, right = np.linalg.eig(a)
    left = np.linalg.inv(right).T
    return Linearisation(a=a, z=z, right=right, left=left, smap=smap, period_s=trim.sim.period_s,
                         open_loop=open_loop)


def continuous_poles(a: np.ndarray) -> np.ndarray:
    """Poles of the continuous-time state matrix ``a`` (python-control), sorted by real part, largest first."""
    import control

    poles = control.ss(a, np.zeros((a.shape[0], 1)), np.zeros((1, a.shape[0])), 0.0).poles()
    return poles[np.argsort(-poles.real)]
