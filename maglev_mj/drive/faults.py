"""Drive and supply faults over one PWM period: a drive's gates off, a DC-link sag, a failed level.

Both engines call these kernels with the same arguments, so they agree bit for bit.

Gates off (``faults.power_off_s``: every drive; ``faults.drive_off_s``: drive
``faults.drive_off_index``). With no gate pulses the inverter legs are its freewheeling
diodes: a leg whose line current flows into the motor (``i_k > 0``) conducts through its
lower diode, so its terminal sits at ``-Vdc/2``, and at ``+Vdc/2`` for ``i_k < 0``. The
pole-voltage vector is then the six-step vector opposing the current, ``(2/3) sum p_k a^k``
with ``|.| = 2 Vdc / 3``, and the winding current falls against the DC link, returning the
stored energy ``0.75 L |i|^2`` (less the copper loss) to it. At 1 pu (600 A) and 10 m/s
(back-EMF about 400 V against 800 V) that takes about 2 ms, ten PWM periods: this is why
the model integrates the fall rather than cutting the current at once. The vector is held
over the period from the signs of the phase currents at its start (a sign change inside the
period is late by at most a period, 200 us). When a period would drive the current through
zero the diodes block and the current is zero from its end; it stays zero while the
back-EMF's line-to-line peak ``sqrt(3) w psi`` is below the DC link (no diode can be
forward-biased), i.e. below about 25 m/s here. Above that the diodes rectify and the same
clamped vector keeps conducting (the model continues to apply it). A drive off on a
segment-drive vehicle leaves that segment's LSM with no current: no thrust, no active
vertical force, the passive forces unchanged. The controller is not told: it finds out
from its sensors.

DC-link sag (``faults.dc_sag_s``, ``dc_sag_fraction``, ``dc_sag_duration_s``): every inverter and the
DC-link sensor see ``Vdc (1 - fraction)`` from the sag on, to its end (a supply dip the link capacitors
cannot ride through; duration 0: to the end of the run): the controller's voltage limit follows its
DC-link reading.

A failed level (``faults.inverter_level_fault_s``, ``inverter_failed_level``): passed to
:func:`~maglev_mj.drive.inverter.inverter_period` of every drive from then on.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
from numba.types import float64, int64  # noqa: F401  (the bundle's field types)

from ..bundles import bundle, inlined
from ..params import FaultParams
from .inverter import _LEG_WEIGHT
from .lsm import lsm_step

__all__ = ["DriveFaults", "drive_faults", "drive_is_off", "dc_link_now_v", "failed_level_now", "freewheel_period"]

_SQRT3 = math.sqrt(3.0)
_A_CONJ = complex(-0.5, -0.5 * _SQRT3)  # exp(-j 2 pi/3)


class DriveFaults(NamedTuple):
    """The drive faults for the compiled kernels (build with :func:`drive_faults`); times in s (0: never)."""

    power_off_s: float64
    drive_off_s: float64
    drive_off_index: int64
    dc_sag_s: float64
    dc_sag_fraction: float64
    dc_sag_duration_s: float64
    level_fault_s: float64
    failed_level: int64


def drive_faults(f: FaultParams) -> DriveFaults:
    """The :class:`DriveFaults` bundle of ``[faults]``."""
    return bundle(DriveFaults, power_off_s=f.power_off_s, drive_off_s=f.drive_off_s, drive_off_index=f.drive_off_index,
                  dc_sag_s=f.dc_sag_s, dc_sag_fraction=f.dc_sag_fraction, dc_sag_duration_s=f.dc_sag_duration_s,
                  level_fault_s=f.inverter_level_fault_s,
                  failed_level=f.inverter_failed_level)


@inlined
def drive_is_off(df, j, time_s):
    """Whether drive ``j``'s gates are off in the period starting at ``time_s``."""
    if df.power_off_s > 0.0 and time_s >= df.power_off_s:
        return True
    return df.drive_off_s > 0.0 and time_s >= df.drive_off_s and j == df.drive_off_index


@inlined
def dc_link_now_v(df, dc_link_v, time_s):
    """The DC-link voltage (V) in the period starting at ``time_s`` (``dc_link_v`` nominal)."""
    if df.dc_sag_s > 0.0 and time_s >= df.dc_sag_s and (df.dc_sag_duration_s <= 0.0
                                                          or time_s < df.dc_sag_s + df.dc_sag_duration_s):
        return dc_link_v * (1.0 - df.dc_sag_fraction)
    return dc_link_v


@inlined
def failed_level_now(df, time_s):
    """The inverter level unavailable in the period starting at ``time_s`` (-1: none)."""
    if df.level_fault_s > 0.0 and time_s >= df.level_fault_s:
        return df.failed_level
    return -1


@inlined
def _sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@inlined
def freewheel_period(r, l, vfac, ifac, i0, theta_e, omega_e, psi_wb, dc_link_v, period_s, dts, vs, memo):
    """One period of a drive with its gates off (model: module docstring).

    ``r``, ``l``: winding R (ohm), L (H); ``vfac``, ``ifac``: winding/pole voltage and
    line/winding current factors of the connection; ``i0``: winding current (rotor frame, A)
    at the start; ``psi_wb``: flux linkage; ``dc_link_v``: this drive's link. Writes the
    pole-voltage interval into ``dts[0]``, ``vs[0]`` (the back-EMF's pole equivalent while
    the diodes block) and returns ``(i_end, i_mean, energy_in_j, copper_loss_j, airgap_j, n)``
    like :func:`~maglev_mj.drive.lsm.lsm_step` (``memo``: its interval memo).
    """
    rot = complex(math.cos(theta_e), math.sin(theta_e))
    dts[0] = period_s
    emf_ll = _SQRT3 * abs(omega_e * psi_wb)
    if i0 == 0j and emf_ll < dc_link_v:
        vs[0] = 1j * omega_e * psi_wb * rot / vfac  # the terminals follow the back-EMF, no current
        return 0j, 0j, 0.0, 0.0, 0.0, 1
    i_line = i0 * rot * ifac
    half = 0.5 * dc_link_v
    i_a = i_line.real
    i_b = (i_line * _A_CONJ).real
    i_c = (i_line * _A_CONJ.conjugate()).real
    # pole vector (2/3) sum p_k a^k = sum p_k _LEG_WEIGHT[k], p_k = -sign(i_k) Vdc/2 (0: the leg floats)
    v = -half * (_sign(i_a) * _LEG_WEIGHT[0] + _sign(i_b) * _LEG_WEIGHT[1] + _sign(i_c) * _LEG_WEIGHT[2])
    vs[0] = v
    i_end, i_mean, e_in, e_loss, e_gap, _ = lsm_step(r, l, vfac, i0, theta_e, omega_e, psi_wb, dts, vs, 1, memo)
    if (i_end * i0.conjugate()).real <= 0.0 and emf_ll < dc_link_v:
        i_end = 0j  # the current reached zero within the period: the diodes block
    return i_end, i_mean, e_in, e_loss, e_gap, 1
