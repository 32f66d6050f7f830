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
vertical force, the passive forces unchanged. The built-in controller finds out from its
sensors; the drive's status word (:mod:`~maglev_mj.drive.status`) tells a controller that reads it.

DC-link sag (``faults.dc_sag_s``, ``dc_sag_fraction``, ``dc_sag_duration_s``): every inverter and the
DC-link sensor see ``Vdc (1 - fraction)`` from the sag on, to its end (a supply dip the link capacitors
cannot ride through; duration 0: to the end of the run): the controller's voltage limit follows its
DC-link reading.

A failed level (``faults.inverter_level_fault_s``, ``inverter_failed_level``): passed to
:func:`~maglev_mj.drive.inverter.inverter_period` of every drive from then on.

A short circuit (``faults.short_circuit_s``, ``short_circuit_index``, -1 every drive; and, for a drive whose gates
are off, ``inverter.safe_state = "short_circuit"``, above ``inverter.short_circuit_above_m_s``): the three terminals
tied together, so the pole-voltage vector is zero, and the winding's in either connection. The back-EMF alone drives
the winding current, ``L di/dt = -(R + j w L) i - j w psi``, integrated exactly like any period
(:func:`short_circuit_period`). It tends to :func:`short_circuit_current`, ``C = -j w psi / (R + j w L)``:

* at speed (``w L >> R``) nearly all d-axis, ``-psi / L``, the characteristic current (3.4 pu on the test vehicle
  and the full-size car at their cruise gaps); it weakens the magnets' field, and id < 0 lifts by EQ5;
* its q-axis part ``-w R psi / (R^2 + w^2 L^2)`` brakes, and steady the braking power is the copper loss; it peaks
  at ``w = R / L`` (2.3 m/s on both vehicles) and falls as ``1/v`` above;
* a sudden short overshoots: from no current, about ``|C| (1 + exp(-pi R / (w L)))`` just before half an
  electrical period (1.5 of it at 10 m/s on the test vehicle, towards 2 as ``w L / R`` grows), decaying with
  ``L / R`` (30 ms).

No power flows into the DC link. This is the symmetrical three-phase short: a protection that turns one failed
switch into it is assumed (the asymmetric one-leg short, and the magnets' demagnetisation by the d-axis current,
are not modelled; a given loss of field is a fault of its own, ``faults.demagnetisation_*``,
:mod:`maglev_mj.demagnetisation`). After ``faults.short_circuit_duration_s`` the drive's output contactor opens
(:func:`open_period`): no current from then on, its stored energy ``0.75 L |i|^2`` booked as copper loss (the
contactor's arc), the terminals following the back-EMF.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
from numba.types import float64, int64  # noqa: F401  (the bundle's field types)

from ..bundles import bundle, index_map, inlined
from ..params import FaultParams
from .inverter import _LEG_WEIGHT
from .lsm import lsm_step

__all__ = ["DriveFaults", "drive_faults", "drive_is_off", "dc_link_now_v", "failed_level_now", "freewheel_period",
           "TERMINALS", "terminal_state", "short_circuit_period", "open_period", "off_period",
           "short_circuit_current"]

#: what a drive's terminals do over a period (:func:`terminal_state`): its inverter switches the controller's
#: command; its gates off, the diodes; shorted, all three tied; its output contactor open, no current
TERMINALS = index_map("Terminals", ("switching", "diodes", "shorted", "open"))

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
    short_s: float64
    short_index: int64
    short_open_s: float64


def drive_faults(f: FaultParams) -> DriveFaults:
    """The :class:`DriveFaults` bundle of ``[faults]``."""
    return bundle(DriveFaults, power_off_s=f.power_off_s, drive_off_s=f.drive_off_s, drive_off_index=f.drive_off_index,
                  dc_sag_s=f.dc_sag_s, dc_sag_fraction=f.dc_sag_fraction, dc_sag_duration_s=f.dc_sag_duration_s,
                  level_fault_s=f.inverter_level_fault_s,
                  failed_level=f.inverter_failed_level, short_s=f.short_circuit_s, short_index=f.short_circuit_index,
                  short_open_s=(f.short_circuit_s + f.short_circuit_duration_s
                                if f.short_circuit_s > 0 and f.short_circuit_duration_s > 0 else 0.0))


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


@inlined
def terminal_state(df, safe_short, safe_short_min_omega, omega_e, blocked, tripped, j, time_s):
    """What drive ``j``'s terminals do in the period starting at ``time_s`` (a :data:`TERMINALS` entry): shorted by
    ``faults.short_circuit_*`` (open once its contactor has opened); ``tripped`` by its thermal protection
    (:mod:`~maglev_mj.drive.thermal`): every switch off, the diodes; gates off by a fault or ``blocked`` by the
    undervoltage protection: the diodes, or shorted with ``safe_short`` (``inverter.safe_state = "short_circuit"``)
    at an electrical speed ``|omega_e|`` of ``safe_short_min_omega`` (rad/s) or more; else switching."""
    if df.short_s > 0.0 and time_s >= df.short_s and (df.short_index < 0 or j == df.short_index):
        if df.short_open_s > 0.0 and time_s >= df.short_open_s:
            return TERMINALS.open
        return TERMINALS.shorted
    if tripped:
        return TERMINALS.diodes
    if blocked or drive_is_off(df, j, time_s):
        return TERMINALS.shorted if safe_short and abs(omega_e) >= safe_short_min_omega else TERMINALS.diodes
    return TERMINALS.switching


@inlined
def short_circuit_period(r, l, vfac, i0, theta_e, omega_e, psi_wb, period_s, dts, vs, memo):
    """One period of a drive with its terminals shorted (model: module docstring): zero volts over the period, the
    exact step of :func:`~maglev_mj.drive.lsm.lsm_step`. Arguments and returns as :func:`freewheel_period`."""
    dts[0] = period_s
    vs[0] = 0j
    i_end, i_mean, e_in, e_loss, e_gap, _ = lsm_step(r, l, vfac, i0, theta_e, omega_e, psi_wb, dts, vs, 1, memo)
    return i_end, i_mean, e_in, e_loss, e_gap, 1


@inlined
def open_period(l, vfac, i0, theta_e, omega_e, psi_wb, period_s, dts, vs):
    """One period of a drive whose output contactor is open: no current; the stored energy ``0.75 L |i0|^2`` the
    opening found is spent (returned as copper loss: the arc), the terminals follow the back-EMF. Returns as
    :func:`freewheel_period`."""
    dts[0] = period_s
    vs[0] = 1j * omega_e * psi_wb * complex(math.cos(theta_e), math.sin(theta_e)) / vfac
    return 0j, 0j, 0.0, 0.75 * l * (i0.real * i0.real + i0.imag * i0.imag), 0.0, 1


@inlined
def off_period(terminals, r, l, vfac, ifac, i0, theta_e, omega_e, psi_wb, dc_link_v, period_s, dts, vs, memo):
    """One period of a drive that is not switching, by its :data:`TERMINALS` state: the diodes
    (:func:`freewheel_period`), shorted (:func:`short_circuit_period`) or its contactor open (:func:`open_period`).
    Arguments and returns as :func:`freewheel_period`."""
    if terminals == TERMINALS.diodes:
        return freewheel_period(r, l, vfac, ifac, i0, theta_e, omega_e, psi_wb, dc_link_v, period_s, dts, vs, memo)
    if terminals == TERMINALS.shorted:
        return short_circuit_period(r, l, vfac, i0, theta_e, omega_e, psi_wb, period_s, dts, vs, memo)
    return open_period(l, vfac, i0, theta_e, omega_e, psi_wb, period_s, dts, vs)


def short_circuit_current(r_ohm: float, l_h: float, psi_wb: float, omega_e: float) -> complex:
    """The steady current (A, rotor frame, ``id + j iq``) of a winding shorted at its terminals, at a constant
    electrical speed ``omega_e`` (rad/s): ``-j w psi / (R + j w L)`` (module docstring; its braking thrust is
    :func:`~maglev_mj.drive.lsm.thrust_n` of its imaginary part)."""
    return -1j * omega_e * psi_wb / complex(r_ohm, omega_e * l_h)
