"""The inverters' undervoltage protection: gates blocked while their DC link is too low, an automatic restart.

A traction inverter may not go on switching on a link that has fallen too far: its voltage limit no longer covers
the back-EMF, the currents run away from their commands, and a bus collapsing under the vehicle's own draw falls
further. Its protection blocks the gate pulses when the link falls below ``inverter.undervoltage_trip_pu`` of its
nominal (EN 50163 lets DC traction equipment trip below ``U_min1 = 2/3 U_n``, so 0.67 is the usual setting), and
the currents then freewheel through the diodes into the link (:func:`~maglev_mj.drive.faults.freewheel_period`,
as with gates switched off by a fault): no thrust, no active levitation or guidance, until the restart.

The restart is automatic, as traction converters restart after a supply interruption: once the link has stood at
or above ``inverter.undervoltage_restart_pu`` for ``inverter.undervoltage_restart_s`` (0: never, a latched trip)
the gates are released and the controller's commands apply again. The controller reads the block as
``gates_blocked`` (and each drive's terminals, the diodes or the safe state's short, :mod:`~maglev_mj.drive.status`),
and sees its
currents fall and its DC-link reading, as with any drive fault.

Per period, from the link of the period (:func:`~maglev_mj.drive.sections.bus_now_v`): a link below the trip level
blocks the gates for this period and restarts the count; while blocked, every period at or above the restart
level adds to it, any below resets it. Every inverter of a vehicle sees the same link (the full drive's with
vehicle-following drives, the substation's bus with stator sections), so one state serves them all
(``DriveBank.uv_state``, :data:`UV` rows). Recorded as ``gates_blocked`` and ``undervoltage_trips``; summarised by
:func:`maglev_mj.metrics.undervoltage`. Both engines call :func:`undervoltage_update` (the reference loop its
``py_func``), so they agree bit for bit.
"""

from __future__ import annotations

from ..bundles import index_map, inlined

__all__ = ["UV", "undervoltage_update", "gates_blocked"]

#: entries of ``DriveBank.uv_state``: 1.0 while the protection blocks the gates (else 0.0), the time the link has
#: stood at or above the restart level since (s), the trips so far
UV = index_map("UndervoltageState", ("blocked", "held_s", "trips"))


@inlined
def undervoltage_update(db, vdc, period_s):
    """Advance the undervoltage protection of ``db`` (:class:`~maglev_mj.drive.bank.DriveBank`) by the period that
    starts with the full link ``vdc`` (V; nominal ``db.dc_link_v``): trip, hold or release (module docstring). Off
    (``db.uv_trip_pu`` 0) it does nothing."""
    if db.uv_trip_pu > 0.0:
        uv = db.uv_state
        if vdc < db.uv_trip_pu * db.dc_link_v:
            if uv[UV.blocked] == 0.0:
                uv[UV.trips] += 1.0
            uv[UV.blocked] = 1.0
            uv[UV.held_s] = 0.0
        elif uv[UV.blocked] != 0.0 and db.uv_restart_s > 0.0:
            if vdc >= db.uv_restart_pu * db.dc_link_v:
                uv[UV.held_s] += period_s
                if uv[UV.held_s] >= db.uv_restart_s - 0.5 * period_s:  # whole periods: the nearest to the time
                    uv[UV.blocked] = 0.0
                    uv[UV.held_s] = 0.0
            else:
                uv[UV.held_s] = 0.0


@inlined
def gates_blocked(db):
    """Whether the undervoltage protection holds the gates of every inverter of ``db`` blocked this period."""
    return db.uv_state[UV.blocked] != 0.0
