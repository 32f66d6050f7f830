"""The ladder track's circuits: EDS lift and drag with the currents' first-order dynamics.

EQ1/EQ2 (physics.md) are the steady state of the ladder track's circuits under a Halbach array
moving at constant speed and gap. Here each magnet segment carries the complex envelope of its
circuits' flux linkage and the forces follow from the induced current, so a change of gap or
speed reaches the forces through the circuits' time constant (docs/guide/ladder_track.md has the
derivation and its sources: Post and Ryutov's Inductrack theory; Paudel and Bird 2013 for the
EDS damping it brings).

State of segment ``k`` (the array's frame, normalised by the flux at zero gap)::

    l = (L I + Phi0(g)) / Phi_ref        complex flux-linkage envelope (dimensionless)
    phi = exp(-k g)                      the array's flux into the circuits at gap g
    dl/dt = (j u - 1) l / tau + phi / tau    u = k v tau = v / a3,  tau = L / R = 1 / (k a3)
    c = l - phi                          the normalised induced current

    lift = (a1 - a2 exp(2 k g)) phi (-Re c)                      (N, up; steady state = EQ1)
    drag = (b1^2 - b2^2 exp(2 k g)) phi (Im c) r(v),  r(v) = b3 (v^2 + a3^2) / (a3 (v^2 + b3^2))
                                                      (N, along the velocity's sign; steady = EQ2)

Both brackets are clamped at zero beyond the gap where EQ1/EQ2 clamp (~94 mm). The state is
integrated exactly over each physics step with ``phi`` and ``u`` held::

    l+ = l_inf + exp((j u - 1) dt / tau) (l - l_inf),   l_inf = phi / (1 - j u)

so the steady state (``l = l_inf``, ``c = phi j u / (1 - j u)``) is a fixed point to rounding. An
uninitialised segment (NaN state) starts in the steady state at its first gaps and speed.
"""

from __future__ import annotations

import math

import numpy as np

from ..bundles import index_map, inlined
from ..magnetics import ForceLaws

__all__ = ["LadderTrack", "LC", "ladder_track_forces", "EDS_MODELS"]

#: ``magnets.eds_model`` choices: the circuit dynamics (default) or the static laws EQ1/EQ2
EDS_MODELS = ("circuit", "static")
#: the kernel's constants: the fits' transition speeds a3, b3 (m/s), tau (s), dt / tau, exp(-dt / tau)
LC = index_map("LadderConstants", ("a3_m_s", "b3_m_s", "tau_s", "step_over_tau", "step_decay"))


@inlined
def ladder_track_forces(c, lc, state, k, lev_gap_m, speed_m_s):
    """``(lift_n, drag_n)`` of segment ``k`` from its circuit state, then the state advanced one step.

    ``c``: :attr:`maglev_mj.magnetics.ForceLaws.constants` (per segment, SI); ``lc``: :data:`LC`
    constants; ``state`` (n_seg, 2): Re, Im of each segment's ``l`` (NaN: not yet started, set to
    the steady state here). ``lift_n`` is up; ``drag_n`` acts against +t times the sign of the
    circuits' phase (in the steady state the sign of ``speed_m_s``): the force along the track
    tangent is ``-drag_n``.
    """
    phi = math.exp(-0.5 * c[0] * lev_gap_m)
    a3, b3 = lc[LC.a3_m_s], lc[LC.b3_m_s]
    u = speed_m_s / a3
    l_inf = phi / complex(1.0, -u)
    if math.isnan(state[k, 0]):
        state[k, 0], state[k, 1] = l_inf.real, l_inf.imag
    l = complex(state[k, 0], state[k, 1])
    cur = l - phi
    e2 = phi * phi
    lift_amp = c[1] * e2 - c[2]
    drag_amp = c[4] * e2 - c[5]
    v2 = speed_m_s * speed_m_s
    lift = lift_amp / phi * -cur.real if lift_amp > 0.0 else 0.0
    drag = drag_amp / phi * cur.imag * (b3 * (v2 + a3 * a3) / (a3 * (v2 + b3 * b3))) if drag_amp > 0.0 else 0.0
    x = lc[LC.step_over_tau]
    e = lc[LC.step_decay] * complex(math.cos(u * x), math.sin(u * x))
    l = l_inf + e * (l - l_inf)
    state[k, 0], state[k, 1] = l.real, l.imag
    return lift, drag


class LadderTrack:
    """The circuits under ``n_seg`` magnet segments, stepped every ``timestep_s`` (the physics step).

    Args:
        laws: the per-segment force laws (:meth:`maglev_mj.magnetics.ForceLaws.scaled`).
        n_seg: segments.
        timestep_s: the step the state is advanced by per :meth:`forces` call (s).

    ``tau_s`` = 1 / (k a3): the circuits' L/R, from the lift fit's transition speed (18.5 ms).
    ``state`` (n_seg, 2): Re, Im of each segment's normalised flux linkage (NaN until started).
    """

    def __init__(self, laws: ForceLaws, *, n_seg: int, timestep_s: float):
        co = laws.coefficients
        self.laws_c = laws.constants
        self.tau_s = 1.0 / (co.k_per_m * co.a3_m_s)
        x = timestep_s / self.tau_s
        self.constants = np.array([co.a3_m_s, co.b3_m_s, self.tau_s, x, math.exp(-x)])
        self.state = np.full((n_seg, 2), np.nan)

    def reset(self) -> None:
        """Every segment back to 'not started' (its steady state at its next gaps and speed)."""
        self.state[:] = np.nan

    def set_steady(self, lev_gap_m, speed_m_s) -> None:
        """Each segment's state the steady state at ``lev_gap_m``, ``speed_m_s`` (scalars or (n_seg,))."""
        phi = np.exp(-self.laws_c[0] * 0.5 * np.broadcast_to(np.asarray(lev_gap_m, float), self.state.shape[:1]))
        l_inf = phi / (1.0 - 1j * np.asarray(speed_m_s, float) / self.constants[LC.a3_m_s])
        self.state[:, 0], self.state[:, 1] = l_inf.real, l_inf.imag

    def current(self, lev_gap_m) -> np.ndarray:
        """(n_seg,) complex normalised induced current ``c = l - phi`` at the gaps ``lev_gap_m``."""
        return self.state[:, 0] + 1j * self.state[:, 1] - np.exp(-self.laws_c[0] * 0.5 * np.asarray(lev_gap_m, float))

    def forces(self, k: int, lev_gap_m: float, speed_m_s: float) -> tuple[float, float]:
        """``(lift_n, drag_n)`` of segment ``k`` now (:func:`ladder_track_forces`); advances its state one step."""
        return ladder_track_forces(self.laws_c, self.constants, self.state, k, float(lev_gap_m), float(speed_m_s))
