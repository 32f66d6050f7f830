"""Three-phase N-level voltage-source inverter (paper: five-level), one PWM period at a time.

Each leg (pole) connects its terminal to one of ``N`` levels evenly spaced between
``-Vdc/2`` and ``+Vdc/2`` (``levels`` in :class:`~maglev_mj.params.InverterParams`).
The command, held over the period, is the paper's: the magnitude ``|V|`` (phase peak, V)
and the angle (rad, stationary frame) of the pole-voltage space vector
``V = |V| exp(j angle)`` (conventions in :mod:`maglev_mj.drive.lsm`). For a delta-connected
LSM the winding voltage is ``sqrt(3) exp(j pi/6)`` times this vector
(:func:`maglev_mj.drive.lsm.winding_voltage`): the controller accounts for that.

The pole voltages' common mode does not enter the space vector (Y: floating neutral;
delta: line-to-line windings), so min-max (third-harmonic-equivalent) common-mode
injection extends the linear range to ``|V| <= Vdc / sqrt(3)``
(:meth:`Inverter.max_phase_voltage`). A longer command is shortened to that limit at its
angle, and :attr:`Inverter.saturated` records it for the last call.

Models (``InverterParams.model``)
---------------------------------
``"average"``
    One interval: the limited reference held over the period.
``"switched"``
    Level-shifted (phase-disposition) carrier PWM, regularly sampled: the reference of
    each leg (phase reference plus min-max common mode) is held over the period and
    compared with ``N - 1`` stacked, in-phase symmetric triangular carriers (valley at
    mid-period). It lies in one band between adjacent levels ``n`` and ``n + 1``, at a
    fraction ``f`` of the band, so the leg sits at level ``n + 1`` for the centred
    fraction ``f`` of the period, ``[T (1 - f)/2, T (1 + f)/2]``, and at level ``n``
    otherwise. Sorting the six instants gives at most seven intervals of constant
    pole-voltage vector. Each leg's period average is its reference exactly, so the
    period-average vector equals the average model's (volt-second balance).

A failed level (``failed_level``, fault ``faults.inverter_failed_level``): the modulator uses
the remaining ones. A leg whose reference lies in a band next to the failed level switches
between the two available levels around it (a band two steps wide: the period average is
kept, the ripple doubles); a failed end level (0 or N-1) takes its step off the range, so the
linear range shrinks to ``(Vdc (N-2)/(N-1)) / sqrt(3)`` and the common mode centres in what
is left.
"""

from __future__ import annotations

import math
from math import cos, sin

import numpy as np

from ..params import InverterParams
from ..bundles import inlined

__all__ = ["Inverter"]

_SQRT3 = math.sqrt(3.0)
_INV_SQRT3 = 1.0 / _SQRT3
# (2/3) a^k, the space-vector weight of leg k = a, b, c
_LEG_WEIGHT = np.array([2.0 / 3.0 + 0j, complex(-1.0 / 3.0, _INV_SQRT3), complex(-1.0 / 3.0, -_INV_SQRT3)])


class Inverter:
    """N-level inverter; :meth:`period` turns one voltage command into voltage intervals.

    Attributes set by each :meth:`period` call: :attr:`saturated` (the command exceeded
    the linear range and was shortened), :attr:`v_ab` (the limited reference vector, V) and,
    for the switched model, :attr:`pole_levels`: per returned interval the level indices
    ``(n_a, n_b, n_c)`` (0 .. N-1; pole voltage ``-Vdc/2 + n Vdc/(N-1)``).
    """

    __slots__ = ("params", "levels", "model", "saturated", "v_ab", "pole_levels", "_dts", "_vs", "_poles")

    def __init__(self, params: InverterParams):
        if params.model not in ("average", "switched"):
            raise ValueError(f"model must be 'average' or 'switched', not {params.model!r}")
        if int(params.levels) < 2:
            raise ValueError(f"levels must be at least 2, not {params.levels!r}")
        self.params = params
        self.levels = int(params.levels)
        self.model = params.model
        self.saturated = False
        self.v_ab = 0j
        self.pole_levels: list[tuple[int, int, int]] = []
        self._dts = np.zeros(7)  # interval buffers of the compiled kernel
        self._vs = np.zeros(7, complex)
        self._poles = np.zeros((7, 3), np.int64)

    @staticmethod
    def max_phase_voltage(dc_link_v: float) -> float:
        """Largest phase-peak voltage vector in the linear range, ``Vdc / sqrt(3)``."""
        return dc_link_v * _INV_SQRT3

    def level_voltages(self, dc_link_v: float) -> tuple[float, ...]:
        """The N pole-voltage levels, ``-Vdc/2`` to ``+Vdc/2``."""
        n = self.levels - 1
        return tuple(dc_link_v * (k / n - 0.5) for k in range(n + 1))

    def period(self, v_mag: float, angle: float, *, dc_link_v: float,
               period_s: float, failed_level: int = -1) -> list[tuple[float, complex]]:
        """Pole-voltage space vector over one period: ``[(duration_s, v_ab), ...]``.

        The durations sum to ``period_s``; zero-length intervals are left out.
        ``failed_level``: the index of an unavailable level (-1: none).
        """
        if not dc_link_v > 0.0:
            raise ValueError(f"dc_link_v must be > 0, got {dc_link_v!r}")
        if not period_s > 0.0:
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        n, sat, v = inverter_period(self.model == "switched", self.levels, v_mag, angle, dc_link_v, period_s,
                                    self._dts, self._vs, self._poles, failed_level)
        self.saturated = bool(sat)
        self.v_ab = complex(v)
        self.pole_levels = [tuple(int(x) for x in self._poles[k]) for k in range(n)] if self.model == "switched" else []
        return [(float(self._dts[k]), complex(self._vs[k])) for k in range(n)]


@inlined
def _leg(ref_v, step_v, top, half_t, failed):
    """One leg of the N-level carrier comparison: ``(lower level, levels up, t_on)``. ``ref_v``
    is the leg's pole-voltage reference above the lowest level; the leg sits at ``lower`` and
    steps up to ``lower + up`` from ``t_on`` to ``T - t_on`` (symmetric, centre-aligned).
    ``failed``: an unavailable level (-1: none), skipped (``up`` = 2 across it)."""
    m = ref_v / step_v  # reference in level units, 0 .. N-1
    lo = 1 if failed == 0 else 0
    hi = top - 1 if failed == top else top
    if m <= lo:
        return lo, 1, half_t
    if m >= hi:
        below = hi - 2 if failed == hi - 1 else hi - 1
        return below, hi - below, 0.0
    n_k = int(m)
    if n_k > hi - 1:
        n_k = hi - 1
    if n_k == failed:
        n_k -= 1  # the band below the failed level starts one level lower
    up = 2 if n_k + 1 == failed else 1
    return n_k, up, half_t * (1.0 - (m - n_k) / up)


@inlined
def inverter_period(switched, levels, v_mag, angle, dc_link_v, period_s, dts, vs, poles, failed_level):
    """Compiled :meth:`Inverter.period`: intervals into ``dts`` (7,), ``vs`` (7,) complex and
    the level indices into ``poles`` (7, 3); ``failed_level`` an unavailable level (-1: none);
    returns ``(n, saturated, v_limited)``."""
    v = complex(v_mag * cos(angle), v_mag * sin(angle))
    top = levels - 1
    # the levels left: an end level lost takes one step off the range
    lo = 1 if failed_level == 0 else 0
    hi = top - 1 if failed_level == top else top
    span = dc_link_v if (lo == 0 and hi == top) else dc_link_v * (hi - lo) / top
    vmax = span * _INV_SQRT3
    mag = abs(v_mag)
    saturated = mag > vmax
    if saturated:
        v *= vmax / mag
    if not switched:
        dts[0], vs[0] = period_s, v
        return 1, saturated, v
    step = dc_link_v / top
    # phase references with zero sum, then min-max common mode
    half_sqrt3_im = 0.5 * _SQRT3 * v.imag
    ra = v.real
    rb = -0.5 * ra + half_sqrt3_im
    rc = -0.5 * ra - half_sqrt3_im
    centre = 0.5 * dc_link_v if (lo == 0 and hi == top) else 0.5 * step * (lo + hi)
    offset = centre - 0.5 * (max(ra, rb, rc) + min(ra, rb, rc))
    half_t = 0.5 * period_s
    n_a, u_a, t_a = _leg(ra + offset, step, top, half_t, failed_level)
    n_b, u_b, t_b = _leg(rb + offset, step, top, half_t, failed_level)
    n_c, u_c, t_c = _leg(rc + offset, step, top, half_t, failed_level)
    lower = (n_a, n_b, n_c)
    up = (u_a, u_b, u_c)
    t_on = (t_a, t_b, t_c)
    base = n_a * _LEG_WEIGHT[0] + n_b * _LEG_WEIGHT[1] + n_c * _LEG_WEIGHT[2]
    # stable three-element sort of the legs by t_on (scalars, no allocation): ties keep order a, b, c
    k1, k2, k3 = 0, 1, 2
    if t_on[k2] < t_on[k1]:
        k1, k2 = k2, k1
    if t_on[k3] < t_on[k2]:
        k2, k3 = k3, k2
        if t_on[k2] < t_on[k1]:
            k1, k2 = k2, k1
    t1, t2, t3 = t_on[k1], t_on[k2], t_on[k3]
    s0 = step * base
    s1 = s0 + step * up[k1] * _LEG_WEIGHT[k1]
    s2 = s1 + step * up[k2] * _LEG_WEIGHT[k2]
    s3 = s2 + step * up[k3] * _LEG_WEIGHT[k3]
    durations = (t1, t2 - t1, t3 - t2, period_s - 2.0 * t3, t3 - t2, t2 - t1, t1)
    vectors = (s0, s1, s2, s3, s2, s1, s0)
    ups = (0, 1, 2, 3, 2, 1, 0)  # legs stepped up (in order k1, k2, k3) in each interval
    n = 0
    for j in range(7):
        if durations[j] > 0.0:
            dts[n], vs[n] = durations[j], vectors[j]
            for k in range(3):
                poles[n, k] = lower[k]
            if ups[j] >= 1:
                poles[n, k1] += up[k1]
            if ups[j] >= 2:
                poles[n, k2] += up[k2]
            if ups[j] >= 3:
                poles[n, k3] += up[k3]
            n += 1
    return n, saturated, v
