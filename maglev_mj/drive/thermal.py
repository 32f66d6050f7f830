"""The drives' thermal protection: a replica of each drive's heating by its current, and its trip.

A drive's current limit (``controller.current_limit_pu``) bounds what it may carry at any instant; what it may
carry for how long is a thermal matter. A drive knows its heating from its own current, as an I^2 t replica: the
square of its current (pu of ``lsm.i_ref_a``, the drive's rating) through a first-order lag, whose steady value
is the square of a constant current and whose time constant is that of the part it stands for. Two replicas, the
usual pair of a drive's protection (a motor protection relay's thermal image, IEC 60255-149, applied to the
converter):

* the **junction** replica (``inverter.junction_time_constant_s``, about 1 s): the semiconductors above their
  heatsink, the part that a current far above the rating heats within a second; its limit
  ``inverter.junction_limit_pu`` (2 pu: an IGBT module's repetitive peak current);
* the **heatsink** replica (``inverter.heatsink_time_constant_s``, minutes): the heatsink and its cooling, which a
  trip's mean load heats; its limit ``inverter.heatsink_limit_pu`` (1.1 pu: the continuous rating and the
  protection's margin).

The replica's state is the filtered square, ``theta`` (pu^2); its equivalent current ``sqrt(theta)`` is what is
recorded (``drive_junction_pu/<drive>``, ``drive_heatsink_pu/<drive>``) and compared with the limit. Over a
period ``T`` of the period-mean winding current ``i`` (the rotor-frame current, amplitude-invariant: ``|i|`` is
the phase current's peak, so ``|i| / i_ref`` is its r.m.s. over the rated r.m.s.) the step is exact for a current
constant over the period, ``theta += (1 - exp(-T / tau)) (|i|^2 / i_ref^2 - theta)``; the PWM ripple within a period
is not in it (a few per cent of the current, its square's mean a tenth of a per cent more). From cold, a constant
current ``x`` pu reaches a limit ``L`` after ``tau ln(x^2 / (x^2 - L^2))`` (:func:`trip_time_s`).

With ``inverter.thermal_trip`` a drive whose replica reaches either limit trips: every switch off, its currents
through the diodes (:func:`~maglev_mj.drive.faults.terminal_state`), whatever ``inverter.safe_state``: the active
short circuit is a state of the switches, and would carry the very current that heated them. The trip is latched to
the end of the run, or, with ``inverter.thermal_reset_utilisation`` ``r`` > 0, reset by the protection itself once
both replicas have cooled to ``r`` of their limits' squares (a drive's automatic fault reset): from a replica at its
limit, with the current gone, after ``tau ln(1 / r)`` (0.22 s for the junction's 1 s at 0.8). The drive then switches
the controller's command again from the next period, and trips again if it heats again. Without it the replicas are
recorded and reported (:func:`maglev_mj.metrics.drive_thermal`: whether the run stays within its drives' thermal
rating) and change nothing. Not modelled: the cooling's own dynamics beyond one lag each, the temperature dependence
of the losses, and the switching losses' share (the replica is of the current alone, as a drive's I^2 t protection
is). A derating of the current limit before the trip, a drive's thermal foldback, is the controller's
(:mod:`maglev_mj.control.foldback`).

The state is ``DriveBank.thermal`` (:data:`TH` rows, one column per drive), advanced by :func:`thermal_update` from
every drive's period-mean current at the end of its period, in both engines (the reference loop calls its
``py_func``), so they agree bit for bit.
"""

from __future__ import annotations

import math

from ..bundles import index_map, inlined

__all__ = ["TH", "thermal_update", "thermal_tripped", "replica_gains", "replica_step", "trip_time_s"]

#: rows of ``DriveBank.thermal``: the junction and heatsink replicas' filtered square of the current (pu^2), 1.0
#: while the drive's thermal protection holds it tripped (else 0.0), and its trips so far
TH = index_map("ThermalState", ("junction_pu2", "heatsink_pu2", "tripped", "trips"))


def replica_gains(inverter, period_s: float) -> tuple[float, float]:
    """The junction's and heatsink's step gains ``1 - exp(-T / tau)`` over a period ``period_s`` (s) of
    ``inverter`` (:class:`~maglev_mj.params.InverterParams`)."""
    return (-math.expm1(-period_s / inverter.junction_time_constant_s),
            -math.expm1(-period_s / inverter.heatsink_time_constant_s))


def trip_time_s(current_pu: float, limit_pu: float, tau_s: float, start_pu: float = 0.0) -> float:
    """The time (s) a constant current ``current_pu`` takes to bring a replica of time constant ``tau_s`` from the
    equivalent current ``start_pu`` to ``limit_pu``: ``tau ln((x^2 - x0^2) / (x^2 - L^2))``; ``inf`` if it never
    does (``current_pu <= limit_pu``), 0 if it starts there."""
    x2, l2, s2 = current_pu * current_pu, limit_pu * limit_pu, start_pu * start_pu
    if s2 >= l2:
        return 0.0
    if x2 <= l2:
        return math.inf
    return tau_s * math.log((x2 - s2) / (x2 - l2))


@inlined
def replica_step(theta_pu2, gain, x2_pu2):
    """A replica ``theta_pu2`` (pu^2) one period of a current squared ``x2_pu2`` (pu^2) on, through the lag of step
    gain ``gain`` (``1 - exp(-T / tau)``, :func:`replica_gains`): exact for a current constant over the period."""
    return theta_pu2 + gain * (x2_pu2 - theta_pu2)


@inlined
def thermal_update(db, j, i_mean_a):
    """Advance drive ``j``'s replicas in ``db`` (:class:`~maglev_mj.drive.bank.DriveBank`) by a period of mean
    winding current ``i_mean_a`` (A, complex), and trip it when one reaches its limit with ``db.thermal_trip``
    (module docstring), or reset a tripped one that has cooled to ``db.thermal_reset``."""
    th = db.thermal
    x2 = (i_mean_a.real * i_mean_a.real + i_mean_a.imag * i_mean_a.imag) * db.thermal_per_a2
    gains, limits = db.thermal_gain, db.thermal_limit_pu2
    th[TH.junction_pu2, j] = replica_step(th[TH.junction_pu2, j], gains[0], x2)
    th[TH.heatsink_pu2, j] = replica_step(th[TH.heatsink_pu2, j], gains[1], x2)
    if th[TH.tripped, j] != 0.0:
        reset = db.thermal_reset
        if reset > 0.0 and th[TH.junction_pu2, j] <= reset * limits[0] and th[TH.heatsink_pu2, j] <= reset * limits[1]:
            th[TH.tripped, j] = 0.0  # cooled to the reset level: it switches again from the next period
    elif db.thermal_trip and (th[TH.junction_pu2, j] >= limits[0] or th[TH.heatsink_pu2, j] >= limits[1]):
        th[TH.tripped, j] = 1.0
        th[TH.trips, j] += 1.0


@inlined
def thermal_tripped(db, j):
    """Whether drive ``j``'s thermal protection holds it tripped (its gates off: to the end of the run, or to its
    reset)."""
    return db.thermal[TH.tripped, j] != 0.0
