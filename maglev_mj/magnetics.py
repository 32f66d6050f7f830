"""Fitted magnetic force laws EQ1-EQ8 of the GA Urban Maglev (physics.md Sec 2).

This is the only module that knows the paper's fit units (kN, mm). Every public function
takes and returns SI: gaps and lateral displacement in m, speed in m/s, forces in N,
stiffnesses and gradients in N/m. Currents enter per unit (``id_pu = Id / I_ref``).

Each law is a VEHICLE TOTAL (all arrays). A model that splits the arrays into N segments
applies ``F_total(local gaps) / N`` at each segment.

Sign conventions (the package's single definition for forces and currents)
--------------------------------------------------------------------------
* ``lev_gap_m`` g1: levitation array to ladder track; ``lsm_gap_m`` g3: propulsion array
  to LSM iron. Rising by dz grows g1 and shrinks g3 by dz.
* ``lateral_m`` d: displacement of an array from its centred position, positive to the
  left of travel (the guideway frame of :mod:`maglev_mj.track`).
* Lift (EDS, passive LSM, active LSM) is positive UP. Guidance is positive LEFT (along +d),
  so a restoring force has the opposite sign to d. Thrust is positive FORWARD (along
  the track tangent). EDS drag is returned as a magnitude >= 0 that opposes the velocity.
* Motor angle alpha is the angle of the current vector from the d-axis (magnet flux):
  ``id = i cos(alpha)``, ``iq = i sin(alpha)``; thrust is largest at 90 deg. Positive
  ``id`` pushes the vehicle DOWN (La < 0 since ca0 < 0) and weakens the passive guidance.

Forms and coefficients live in :class:`ForceLawCoefficients` and the ``_law_*`` kernels
below: replace them there, and nothing else changes. EQ1-EQ2 are reconstructed
(Inductrack 2D form with an end-effect offset), EQ4-EQ8 take their structure from the paper
with the current scaling reconstructed (see physics.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numba
import numpy as np

from .bundles import inlined

__all__ = [
    "ForceLawCoefficients",
    "PAPER",
    "ForceLaws",
    "SegmentForces",
    "WAVELENGTH_M",
    "REFERENCE_ARRAY_LENGTH_M",
    "WAVENUMBER_PER_M",
]

WAVELENGTH_M = 0.432  #: Halbach (and LSM) wavelength lambda, paper Table 1
#: array length per side the fits are totals of: the test vehicle's 9 wavelengths (paper Table 1)
REFERENCE_ARRAY_LENGTH_M = 3.888
WAVENUMBER_PER_M = 2.0 * math.pi / WAVELENGTH_M  #: k = 2 pi / lambda = 14.544 1/m

_KN = 1.0e3  # N per kN
_MM = 1.0e3  # mm per m


@dataclass(frozen=True)
class ForceLawCoefficients:
    """Fit coefficients in the paper's units (kN, m/s, mm). Defaults: the paper's tables."""

    # EQ1-EQ2 EDS lift and drag (g1 in m)
    k_per_m: float = WAVENUMBER_PER_M
    a1_kn: float = 114.328
    a2_kn: float = 7.335
    a3_m_s: float = 3.717
    b1_sqrt_kn: float = -10.889
    b2_sqrt_kn: float = -2.740
    b3_m_s: float = 3.719
    # EQ4 thrust per unit iq (g3, d in mm)
    a0_kn: float = 61.1509
    a2d_kn_mm2: float = -0.0032
    ag_per_mm: float = -0.0152
    # EQ8 passive lift (PM-iron attraction)
    cp0_kn: float = 200.1756
    cp2_kn_mm2: float = -0.0747
    cpg_per_mm: float = -0.0425
    # EQ5 active lift per unit id
    ca0_kn: float = -66.9098
    ca2_kn_mm2: float = 0.0088
    cag_per_mm: float = -0.0138
    # EQ6 passive guidance
    bp1_kn_mm: float = -4.9915
    bp3_kn_mm3: float = 0.0022
    bpg_per_mm: float = -0.0636
    # EQ7 active guidance per unit id
    ba1_kn_mm: float = 0.9485
    ba3_kn_mm3: float = -0.0003
    bag_per_mm: float = -0.0321

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


PAPER = ForceLawCoefficients()


class SegmentForces(NamedTuple):
    """All force components for one segment (or the vehicle), N, signs as in the module doc."""

    lift_eds_n: float
    drag_eds_n: float
    thrust_n: float
    lift_lsm_passive_n: float
    lift_lsm_active_n: float
    guidance_passive_n: float
    guidance_active_n: float


N_CONSTANTS = 22  #: length of :attr:`ForceLaws.constants`


@inlined
def segment_forces(c, lev_gap_m, lsm_gap_m, lateral_m, speed_m_s, id_pu, iq_pu):
    """EQ1-EQ8 at one set of gaps: the compiled kernel of :meth:`ForceLaws.segment`.

    ``c``: :attr:`ForceLaws.constants` (SI, scale applied). Returns ``(lift_eds, drag_eds,
    thrust, lift_lsm_passive, lift_lsm_active, guidance_passive, guidance_active)`` in N.
    """
    d2 = lateral_m * lateral_m
    return segment_forces_at(c, lev_gap_m, lsm_gap_m, lateral_m, speed_m_s, id_pu, iq_pu,
                             (c[7] + c[8] * d2) * math.exp(c[9] * lsm_gap_m))


@inlined
def segment_forces_at(c, lev_gap_m, lsm_gap_m, lateral_m, speed_m_s, id_pu, iq_pu, thrust_per_pu_n):
    """:func:`segment_forces` with its EQ4 thrust per unit iq given, ``thrust_per_pu_n`` =
    ``lsm_per_unit(c, lsm_gap_m, lateral_m)[0]`` (N): the plant has it from the sensing, the
    same bits, one exponential fewer."""
    lift, drag = eds_forces(c, lev_gap_m, speed_m_s)
    return (lift, drag) + lsm_forces_at(c, lsm_gap_m, lateral_m, id_pu, iq_pu, thrust_per_pu_n)


@inlined
def eds_forces(c, lev_gap_m, speed_m_s):
    """``(lift_eds, drag_eds)`` (N) of :func:`segment_forces`: EQ1-EQ2 at every instant."""
    v2 = speed_m_s * speed_m_s
    e2 = math.exp(-c[0] * lev_gap_m)
    lift_amp = c[1] * e2 - c[2]
    drag_amp = c[4] * e2 - c[5]
    b3 = c[6]
    return ((lift_amp if lift_amp > 0.0 else 0.0) * v2 / (v2 + c[3]),
            (drag_amp if drag_amp > 0.0 else 0.0) * b3 * abs(speed_m_s) / (v2 + b3 * b3))


@inlined
def lsm_forces_at(c, lsm_gap_m, lateral_m, id_pu, iq_pu, thrust_per_pu_n):
    """``(thrust, lift_lsm_passive, lift_lsm_active, guidance_passive, guidance_active)`` (N) of
    :func:`segment_forces_at`: EQ4-EQ8 with the thrust per unit iq given (a plant whose EDS forces come
    from the ladder track's circuits needs only these)."""
    d2 = lateral_m * lateral_m
    return (thrust_per_pu_n * iq_pu,
            (c[10] + c[11] * d2) * math.exp(c[12] * lsm_gap_m),
            (c[13] + c[14] * d2) * math.exp(c[15] * lsm_gap_m) * id_pu,
            (c[16] + c[17] * d2) * lateral_m * math.exp(c[18] * lsm_gap_m),
            (c[19] + c[20] * d2) * lateral_m * math.exp(c[21] * lsm_gap_m) * id_pu)


@inlined
def lsm_per_unit(c, lsm_gap_m, lateral_m):
    """``(thrust, active lift)`` per unit iq and id (N) at (g3, d): EQ4 and EQ5 of :func:`segment_forces`."""
    d2 = lateral_m * lateral_m
    return ((c[7] + c[8] * d2) * math.exp(c[9] * lsm_gap_m), (c[13] + c[14] * d2) * math.exp(c[15] * lsm_gap_m))


@numba.njit(cache=True)
def passive_lift_and_stiffness(c, lev_gap_m, lsm_gap_m, speed_m_s):
    """EDS lift + Lp (N) at d = 0 and the net heave stiffness -d(EDS + Lp)/dz (N/m) with
    g3 = gap_sum - g1: ``ks`` of EQ3 where the lift is not clamped, plus ``dLp/dg3``."""
    e = c[1] * math.exp(-c[0] * lev_gap_m)
    v2 = speed_m_s * speed_m_s
    vf = v2 / (v2 + c[3])
    lift = (e - c[2] if e > c[2] else 0.0) * vf
    ks = (c[0] * e if e > c[2] else 0.0) * vf
    lp = c[10] * math.exp(c[12] * lsm_gap_m)
    return lift + lp, ks + c[12] * lp


def _is_scalar(x) -> bool:
    return isinstance(x, (float, int))


class ForceLaws:
    """EQ1-EQ8 in SI, for scalars (fast ``math`` path) or numpy arrays (broadcast).

    Every law is a vehicle total; ``scale`` (e.g. 1/N for N segments) multiplies all forces.
    """

    def __init__(self, coefficients: ForceLawCoefficients = PAPER, *, scale: float = 1.0):
        c = self.coefficients = coefficients
        self.scale = scale
        s = _KN * scale
        # Pre-multiplied constants: forces in N, gaps in m (converted to mm inside the exps).
        self._k2 = 2.0 * c.k_per_m
        self._k = c.k_per_m
        self._a1, self._a2, self._a3sq = c.a1_kn * s, c.a2_kn * s, c.a3_m_s ** 2
        self._b1sq, self._b2sq, self._b3 = c.b1_sqrt_kn ** 2 * s, c.b2_sqrt_kn ** 2 * s, c.b3_m_s
        self._th0, self._th2, self._thg = c.a0_kn * s, c.a2d_kn_mm2 * s * _MM ** 2, c.ag_per_mm * _MM
        self._lp0, self._lp2, self._lpg = c.cp0_kn * s, c.cp2_kn_mm2 * s * _MM ** 2, c.cpg_per_mm * _MM
        self._la0, self._la2, self._lag = c.ca0_kn * s, c.ca2_kn_mm2 * s * _MM ** 2, c.cag_per_mm * _MM
        self._gp1, self._gp3, self._gpg = c.bp1_kn_mm * s * _MM, c.bp3_kn_mm3 * s * _MM ** 3, c.bpg_per_mm * _MM
        self._ga1, self._ga3, self._gag = c.ba1_kn_mm * s * _MM, c.ba3_kn_mm3 * s * _MM ** 3, c.bag_per_mm * _MM

    def scaled(self, scale: float) -> "ForceLaws":
        """The same laws with every force multiplied by ``scale`` (per-segment share)."""
        return ForceLaws(self.coefficients, scale=self.scale * scale)

    # ------------------------------------------------------------------ EDS (EQ1-EQ3)

    def eds_lift_n(self, lev_gap_m, speed_m_s):
        """EQ1 EDS lift (N, up) at levitation gap g1 (m) and speed v (m/s); 0 beyond ~94 mm."""
        if _is_scalar(lev_gap_m) and _is_scalar(speed_m_s):
            amp = self._a1 * math.exp(-self._k2 * lev_gap_m) - self._a2
            v2 = speed_m_s * speed_m_s
            return max(amp, 0.0) * v2 / (v2 + self._a3sq)
        g, v = np.asarray(lev_gap_m, float), np.asarray(speed_m_s, float)
        amp = np.maximum(self._a1 * np.exp(-self._k2 * g) - self._a2, 0.0)
        return amp * v * v / (v * v + self._a3sq)

    def eds_drag_n(self, lev_gap_m, speed_m_s):
        """EQ2 EDS drag magnitude (N, >= 0, opposing the velocity)."""
        if _is_scalar(lev_gap_m) and _is_scalar(speed_m_s):
            amp = self._b1sq * math.exp(-self._k2 * lev_gap_m) - self._b2sq
            av = abs(speed_m_s)
            return max(amp, 0.0) * self._b3 * av / (av * av + self._b3 * self._b3)
        g, v = np.asarray(lev_gap_m, float), np.abs(np.asarray(speed_m_s, float))
        amp = np.maximum(self._b1sq * np.exp(-self._k2 * g) - self._b2sq, 0.0)
        return amp * self._b3 * v / (v * v + self._b3 * self._b3)

    def eds_stiffness_n_m(self, lev_gap_m, speed_m_s):
        """EQ3 ks = -dFL/dg1 (N/m); positive: lift falls as the gap opens. 0 where FL is clamped."""
        if _is_scalar(lev_gap_m) and _is_scalar(speed_m_s):
            e = self._a1 * math.exp(-self._k2 * lev_gap_m)
            v2 = speed_m_s * speed_m_s
            return (self._k2 * e if e > self._a2 else 0.0) * v2 / (v2 + self._a3sq)
        g, v = np.asarray(lev_gap_m, float), np.asarray(speed_m_s, float)
        e = self._a1 * np.exp(-self._k2 * g)
        return np.where(e > self._a2, self._k2 * e, 0.0) * v * v / (v * v + self._a3sq)

    def eds_drag_gap_gradient_n_m(self, lev_gap_m, speed_m_s):
        """dFD/dg1 (N/m); negative: drag falls as the gap opens."""
        g, v = np.asarray(lev_gap_m, float), np.abs(np.asarray(speed_m_s, float))
        e = self._b1sq * np.exp(-self._k2 * g)
        out = np.where(e > self._b2sq, -self._k2 * e, 0.0) * self._b3 * v / (v * v + self._b3 * self._b3)
        return float(out) if out.ndim == 0 else out

    # ------------------------------------------------------------------ LSM (EQ4-EQ8)

    def thrust_per_pu_n(self, lsm_gap_m, lateral_m=0.0):
        """EQ4 thrust (N, forward) per unit iq at LSM gap g3 (m), lateral displacement d (m)."""
        return self._even(self._th0, self._th2, self._thg, lsm_gap_m, lateral_m)

    def lift_lsm_passive_n(self, lsm_gap_m, lateral_m=0.0):
        """EQ8 passive lift Lp (N, up): PM attraction to the LSM iron."""
        return self._even(self._lp0, self._lp2, self._lpg, lsm_gap_m, lateral_m)

    def lift_lsm_active_per_pu_n(self, lsm_gap_m, lateral_m=0.0):
        """EQ5 active lift La per unit id (N, up; negative: +id pushes down)."""
        return self._even(self._la0, self._la2, self._lag, lsm_gap_m, lateral_m)

    def guidance_passive_n(self, lsm_gap_m, lateral_m):
        """EQ6 passive guidance Gp (N, along +d); restoring, odd in d."""
        return self._odd(self._gp1, self._gp3, self._gpg, lsm_gap_m, lateral_m)

    def guidance_active_per_pu_n(self, lsm_gap_m, lateral_m):
        """EQ7 active guidance Ga per unit id (N, along +d); odd in d."""
        return self._odd(self._ga1, self._ga3, self._gag, lsm_gap_m, lateral_m)

    def _even(self, c0, c2, cg, g3, d):
        if _is_scalar(g3) and _is_scalar(d):
            return (c0 + c2 * d * d) * math.exp(cg * g3)
        g3, d = np.asarray(g3, float), np.asarray(d, float)
        return (c0 + c2 * d * d) * np.exp(cg * g3)

    def _odd(self, c1, c3, cg, g3, d):
        if _is_scalar(g3) and _is_scalar(d):
            return (c1 + c3 * d * d) * d * math.exp(cg * g3)
        g3, d = np.asarray(g3, float), np.asarray(d, float)
        return (c1 + c3 * d * d) * d * np.exp(cg * g3)

    # gradients for linearisation (analytic; exact for the exponential-in-gap forms)

    def lsm_gap_gradients_n_m(self, lsm_gap_m, lateral_m=0.0):
        """d/dg3 (N/m) of (thrust/pu, Lp, La/pu, Gp, Ga/pu) at (g3, d)."""
        return (self._thg * self.thrust_per_pu_n(lsm_gap_m, lateral_m),
                self._lpg * self.lift_lsm_passive_n(lsm_gap_m, lateral_m),
                self._lag * self.lift_lsm_active_per_pu_n(lsm_gap_m, lateral_m),
                self._gpg * self.guidance_passive_n(lsm_gap_m, lateral_m),
                self._gag * self.guidance_active_per_pu_n(lsm_gap_m, lateral_m))

    def lateral_gradients_n_m(self, lsm_gap_m, lateral_m=0.0):
        """d/dd (N/m) of (thrust/pu, Lp, La/pu, Gp, Ga/pu) at (g3, d)."""
        g3, d = np.asarray(lsm_gap_m, float), np.asarray(lateral_m, float)

        def even(c2, cg):
            return 2.0 * c2 * d * np.exp(cg * g3)

        def odd(c1, c3, cg):
            return (c1 + 3.0 * c3 * d * d) * np.exp(cg * g3)

        out = (even(self._th2, self._thg), even(self._lp2, self._lpg), even(self._la2, self._lag),
               odd(self._gp1, self._gp3, self._gpg), odd(self._ga1, self._ga3, self._gag))
        return tuple(float(x) if x.ndim == 0 else x for x in out)

    # ------------------------------------------------------------------ all at once

    def segment(self, lev_gap_m: float, lsm_gap_m: float, lateral_m: float, speed_m_s: float,
                id_pu: float, iq_pu: float) -> SegmentForces:
        """Every force component at one set of gaps (Python floats; the per-step hot path)."""
        return SegmentForces(*segment_forces(self.constants, lev_gap_m, lsm_gap_m, lateral_m, speed_m_s,
                                             id_pu, iq_pu))

    @property
    def constants(self) -> np.ndarray:
        """The pre-multiplied SI constants :func:`segment_forces` takes, shape (N_CONSTANTS,)."""
        return np.array([self._k2, self._a1, self._a2, self._a3sq, self._b1sq, self._b2sq, self._b3,
                         self._th0, self._th2, self._thg, self._lp0, self._lp2, self._lpg,
                         self._la0, self._la2, self._lag, self._gp1, self._gp3, self._gpg,
                         self._ga1, self._ga3, self._gag])

    def heave_stiffness_n_m(self, lev_gap_m, speed_m_s, *, gap_sum_m, id_pu=0.0, lateral_m=0.0):
        """Net vertical stiffness -d(total lift)/dz (N/m) with g1 = z, g3 = gap_sum - z.

        Positive = statically stable. The passive LSM attraction makes it negative near the
        levitated gaps (physics.md): that is why the LSM must stabilise heave through id.
        """
        g3 = gap_sum_m - np.asarray(lev_gap_m, float)
        _, dlp, dla, _, _ = self.lsm_gap_gradients_n_m(g3, lateral_m)
        # d/dz = d/dg1 - d/dg3 ; stiffness = -(d lift / dz)
        out = self.eds_stiffness_n_m(lev_gap_m, speed_m_s) + dlp + dla * id_pu
        return float(out) if np.ndim(out) == 0 else out
