"""The vector controller over guideway-fixed stator sections: allocation and current loops per wayside inverter.

With ``lsm.stator = "sections"`` the velocity and vertical loops and the yaw damper run as for one
drive per magnet segment (their per-segment current wishes ``d_i = id_i + j iq_i``, pu); this
module turns those into the currents of the wayside inverters and closes their current loops. It
sees what a wayside controller would: the position reading (the switchgear's decision,
:func:`~maglev_mj.guideway.stator.switch_sections`, repeated here from the same reading), the
estimated position (where the segments are over the sections), the gap readings and the
inverters' line currents.

Allocation: the current segment i sees is ``sum_j w_ji i_j`` (:mod:`maglev_mj.guideway.stator`);
the inverters' currents are the regularised least-squares fit

    i = argmin  sum_i (sum_j w_ji i_j - d_i)^2 + lam sum_j (i_j - p_j)^2,    lam = :data:`ALLOC_LAMBDA`

with the prior ``p_j`` the overlap-weighted mean wish of the segments over section j, or, for a
section switched on ahead of the magnets (no overlap yet), the wish of the nearest segment on its
side (its current is up before the magnet arrives), and zero for one left behind (its current
is ramped down before the switch opens). Where two or more sections lie under a side with
different shares of its front and rear segments, the fit meets every segment's wish exactly (up
to ``lam``): pitch and roll keep their authority; where one section spans both, only the mean.
"""

from __future__ import annotations

import cmath
import math

from typing import NamedTuple

import numba
import numpy as np
from numba.types import boolean, complex128, float64, int64  # noqa: F401  (the bundle's field types)

from ..bundles import bundle
from ..drive.lsm import WAVENUMBER_PER_M
from ..guideway.stator import StatorMap, initial_sections, overlap_weights, section_span_m, switch_sections
from ..magnetics import lsm_per_unit
from .foldback import foldback_limit, foldback_replica_step
from .loops import current_update, limit_currents

__all__ = ["ALLOC_LAMBDA", "SectionControl", "SectionInputs", "SectionOutputs", "section_control", "section_currents"]

#: weight of the prior in the allocation (pu^2): a section over a tenth of a segment (w^2 = 0.01) is
#: set halfway between the fit and the prior, one over half a segment (0.25) by the fit
ALLOC_LAMBDA = 0.01
_SQRT3 = math.sqrt(3.0)


class SectionControl(NamedTuple):
    """The controller's view of the sections (build with :func:`section_control`): the ``stator``
    map; its own copy of the switching state ``section``, ``changed`` (2N,); work arrays: ``weights``
    (2N, n_seg), per segment ``segment_lift_n`` (the vertical loop's), ``segment_wish_pu`` complex,
    ``segment_thrust_pu_n``, ``segment_station_m``; the allocation's ``normal_matrix`` (2N, 2N) and
    ``rhs`` (2N,) complex (the solution after the call). Unused (size 0 or 1) with the stator off."""

    stator: StatorMap
    section: int64[:]
    changed: boolean[:]
    weights: float64[:, :]
    segment_lift_n: float64[:]
    segment_wish_pu: complex128[:]
    segment_thrust_pu_n: float64[:]
    segment_station_m: float64[:]
    normal_matrix: float64[:, :]
    rhs: complex128[:]


class SectionInputs(NamedTuple):
    """What the controller's loops hand the allocation in one period (built positionally in the compiled
    :func:`~maglev_mj.control.controller.controller_step`): the position reading ``position_m`` and the
    motion observer's ``x_hat_m``, ``v_hat_m_s``; the velocity loop's ``iq_pu`` and the yaw damper's
    ``yaw_moment_n_m``; the angle observer's electrical speed ``omega_rad_s``; the ``dc_link_v`` reading;
    ``to_rotor`` (line current -> winding, rotor frame) and ``to_pole`` (winding voltage -> pole voltage,
    at the period's mean rotor angle ahead); the design constants ``gap_sum_m``, ``i_ref_a``, ``period_s``,
    the current limit ``limit_pu`` and ``following_periods`` (``controller.current_following_s`` in periods); the
    thermal foldback's ``foldback_from_pu`` (0: none), ``foldback_to_pu`` and its replica's step ``foldback_gain``
    (:mod:`~maglev_mj.control.foldback`, each wayside inverter's replica in ``vk.thermal_pu2``)."""

    position_m: float64
    x_hat_m: float64
    v_hat_m_s: float64
    iq_pu: float64
    yaw_moment_n_m: float64
    omega_rad_s: float64
    dc_link_v: float64
    to_rotor: complex128
    to_pole: complex128
    gap_sum_m: float64
    i_ref_a: float64
    period_s: float64
    limit_pu: float64
    following_periods: float64
    foldback_from_pu: float64
    foldback_to_pu: float64
    foldback_gain: float64


class SectionOutputs(NamedTuple):
    """The controller's output rows the allocation writes, per inverter (2N,): pole-voltage magnitude
    ``v_mag_v`` and angle ``angle_rad``, the id and iq commands ``id_cmd_a``, ``iq_cmd_a`` (A), the
    active-force share ``lift_cmd_n`` (N) (views of :attr:`VectorKernel.out`'s rows)."""

    v_mag_v: float64[:]
    angle_rad: float64[:]
    id_cmd_a: float64[:]
    iq_cmd_a: float64[:]
    lift_cmd_n: float64[:]


def section_control(stator: StatorMap, *, position_m: float) -> SectionControl:
    """A fresh :class:`SectionControl` for ``stator``, switched as at ``position_m``."""
    nd = 2 * int(stator.n_inverters)
    n_seg = len(stator.segment_side)
    section = np.zeros(nd, np.int64)
    if stator.enabled:
        initial_sections(stator, float(position_m), section)
    return bundle(SectionControl, stator=stator, section=section, changed=np.zeros(nd, np.bool_),
                  weights=np.zeros((nd, n_seg)), segment_lift_n=np.zeros(n_seg),
                  segment_wish_pu=np.zeros(n_seg, complex), segment_thrust_pu_n=np.zeros(n_seg),
                  segment_station_m=np.zeros(n_seg), normal_matrix=np.zeros((nd, nd)), rhs=np.zeros(nd, complex))


@numba.njit(cache=True)
def _solve_spd(a, b, n):
    """Solve ``a x = b`` in place (``a`` (n, n) symmetric positive definite, ``b`` (n,) complex; x in ``b``)."""
    for k in range(n):  # Gaussian elimination without pivoting: a is diagonally weighted by lam > 0
        piv = a[k, k]
        for r in range(k + 1, n):
            f = a[r, k] / piv
            if f != 0.0:
                for c in range(k, n):
                    a[r, c] -= f * a[k, c]
                b[r] -= f * b[k]
    for k in range(n - 1, -1, -1):
        acc = b[k]
        for c in range(k + 1, n):
            acc -= a[k, c] * b[c]
        b[k] = acc / a[k, k]


@numba.njit(cache=True)
def section_currents(vk, sx, lev_gap_m, line_current_a, inp, outs):
    """Allocate the per-segment wishes to the energised sections and run every inverter's current loop.

    ``vk``: :class:`~maglev_mj.control.controller.VectorKernel`; ``sx``: its
    :class:`SectionControl`; ``lev_gap_m`` (n_seg,) the gaps the loops use, ``line_current_a`` (2N,)
    complex the inverters' line currents; ``inp``: :class:`SectionInputs`. Writes ``outs``
    (:class:`SectionOutputs`), ``vk.out_vdq_v``, ``vk.out_saturated``, ``vk.saturated_periods``. Returns
    ``(iq_applied_pu, lift_total_n, iq_measured_pu, not_following_pu)``: the mean q current the segments see as
    commanded (for the observer's model) and the commanded active force, the same mean q current as the inverters'
    sensors measure it (the observer's model while the gates are blocked), and the measured less the commanded
    share of the inverters whose loops have been at their voltage limit for ``controller.current_following_s``
    (the observer's model takes their measured current).
    """
    position_m, x_hat_m, v_hat_m_s, iq_pu = inp.position_m, inp.x_hat_m, inp.v_hat_m_s, inp.iq_pu
    yaw_moment, omega, dc_link_v, to_rotor, to_pole = (inp.yaw_moment_n_m, inp.omega_rad_s, inp.dc_link_v,
                                                       inp.to_rotor, inp.to_pole)
    gap_sum, i_ref, limit_pu = inp.gap_sum_m, inp.i_ref_a, inp.limit_pu
    out_vmag, out_angle, out_id, out_iq, out_lift = outs.v_mag_v, outs.angle_rad, outs.id_cmd_a, outs.iq_cmd_a, \
        outs.lift_cmd_n
    sm, w, cur, cur_int = sx.stator, sx.weights, vk.current_gains, vk.current_integral_v
    T = inp.period_s
    lift = sx.segment_lift_n
    d, th, station = sx.segment_wish_pu, sx.segment_thrust_pu_n, sx.segment_station_m
    a, b = sx.normal_matrix, sx.rhs
    nd, n_seg = w.shape[0], w.shape[1]
    nv = sm.n_inverters
    switch_sections(sm, position_m, sx.section, sx.changed)
    for i in range(n_seg):
        station[i] = x_hat_m + sm.segment_x_m[i]
    overlap_weights(sm, station, sx.section, w)
    share = 1.0 / n_seg
    for i in range(n_seg):  # each segment's wish, as its own drive would have it
        th_pu, la_pu = lsm_per_unit(vk.laws_c, gap_sum - lev_gap_m[i], 0.0)
        th[i] = th_pu * share
        id_pu = lift[i] / (la_pu * share) if lift[i] != 0.0 else 0.0
        d[i] = complex(id_pu, iq_pu + yaw_moment * vk.yaw_alloc[i] / th[i])
    for j in range(nd):
        side = j // nv
        sw = 0.0
        acc = 0j
        for i in range(n_seg):
            sw += w[j, i]
            acc += w[j, i] * d[i]
        if sw > 0.0:
            prior = acc / sw
        else:
            lo, hi = section_span_m(sm, side, sx.section[j])
            centre = 0.5 * (lo + hi)
            ahead = (centre - x_hat_m) * (1.0 if v_hat_m_s >= 0.0 else -1.0) > 0.0
            prior = 0j
            if ahead:
                best = math.inf
                for i in range(n_seg):
                    if sm.segment_side[i] == side:
                        dist = abs(station[i] - centre)
                        if dist < best:
                            best = dist
                            prior = d[i]
        b[j] = acc + ALLOC_LAMBDA * prior
        for k in range(nd):
            s = 0.0
            for i in range(n_seg):
                s += w[j, i] * w[k, i]
            a[j, k] = s + (ALLOC_LAMBDA if j == k else 0.0)
    _solve_spd(a, b, nd)
    v_fac_abs = abs(vk.connection[0])
    v_max = dc_link_v / _SQRT3 * v_fac_abs
    lift_total = iq_measured = not_following = 0.0
    n_following = inp.following_periods
    excess = vk.vertical.lift_excess_n  # (n_seg,): the segments' d current not delivered, pu, then N (below)
    for i in range(n_seg):
        excess[i] = 0.0
    cut_any = False
    for j in range(nd):
        id_pu, iq_j = b[j].real, b[j].imag
        given = vk.current_command_a[j]
        if given.real == given.real:  # not NaN: the caller's current command replaces the allocation's
            id_pu, iq_j = given.real / i_ref, given.imag / i_ref
        limit_j = limit_pu
        if inp.foldback_from_pu > 0.0:  # the inverter's thermal foldback, from its own replica
            limit_j = foldback_limit(limit_pu, inp.foldback_from_pu, inp.foldback_to_pu, vk.thermal_pu2[j])
        id_wish = id_pu
        id_pu, iq_j = limit_currents(id_pu, iq_j, limit_j)
        b[j] = complex(id_pu, iq_j)
        i_cmd = b[j] * i_ref
        out_id[j], out_iq[j] = i_cmd.real, i_cmd.imag
        lj = 0.0
        psi = 0.0
        wj = 0.0
        for i in range(n_seg):
            lj += w[j, i] * lift[i]
            psi += w[j, i] * th[i]
            wj += w[j, i]
        out_lift[j] = lj
        lift_total += lj
        psi /= 1.5 * WAVENUMBER_PER_M * i_ref
        if sx.changed[j]:  # a new section: its loop starts afresh
            cur_int[j] = 0j
            vk.saturated_periods[j] = 0.0
        i_w = line_current_a[j] * to_rotor
        if inp.foldback_from_pu > 0.0:
            vk.thermal_pu2[j] = foldback_replica_step(vk.thermal_pu2[j], inp.foldback_gain, i_w, i_ref)
        iq_measured += wj * i_w.imag  # the segments' mean measured q current, summed by inverter (below)
        # the allocation's d current this inverter does not deliver (pu), for the vertical loop's anti-windup next
        # period, as the vehicle-following drives report theirs: what the current limit cut off it, or, from an
        # inverter not following its command, all it does not carry; none while a current command is given
        cut = id_wish - id_pu
        if vk.saturated_periods[j] >= n_following:  # at its voltage limit for a while: not following its command
            not_following += wj * (i_w.imag / i_ref - iq_j)
            cut = id_wish - i_w.real / i_ref
        if cut != 0.0 and given.real != given.real:
            cut_any = True
            for i in range(n_seg):  # the segments over its section lose it in their overlap's share
                excess[i] += w[j, i] * cut
        v_dq, cur_int[j], sat = current_update(cur[0, j], cur[1, j], cur[2, j], cur[3, j], T, cur[4, j], cur_int[j],
                                               vk.current_last_v[j], i_cmd, i_w, omega, psi, v_max)
        vk.current_last_v[j] = v_dq
        vk.out_vdq_v[j] = v_dq
        vk.out_saturated[j] = sat
        vk.saturated_periods[j] = vk.saturated_periods[j] + 1.0 if sat else 0.0
        v_pole = v_dq * to_pole
        out_vmag[j] = math.sqrt(v_pole.real * v_pole.real + v_pole.imag * v_pole.imag)
        out_angle[j] = cmath.phase(v_pole)
    if cut_any:  # each segment's lift not delivered (N, up), at its active-lift law (rare: no exponential else)
        for i in range(n_seg):
            if excess[i] != 0.0:
                excess[i] *= lsm_per_unit(vk.laws_c, gap_sum - lev_gap_m[i], 0.0)[1] * share
    iq_applied = 0.0
    for i in range(n_seg):
        q = 0.0
        for j in range(nd):
            q += w[j, i] * b[j].imag
        iq_applied += q * share
    return iq_applied, lift_total, iq_measured * share / i_ref, not_following * share
