"""What each drive reports of itself to the controller: its status word, per drive.

A traction drive's own electronics know two things of the drive that no sensor of the vehicle measures: what its
terminals did (whether its inverter switched the command, or had every gate off, or its protection shorted the
windings, or its output contactor is open), and how near its thermal protection is to tripping. Drives report both
in their status words (the state machine's state and the fault bits; the inverter's I^2 t load in per cent of its
trip, e.g. a Siemens drive's ``r0036``), and a vehicle controller that redistributes thrust away from a failed or
hot drive reads them.

Per drive ``j``, sampled with the sensors at ``t_k``:

* ``drive_terminals[j]``: the :data:`~maglev_mj.drive.faults.TERMINALS` state of the period just ended,
  ``[t_k - T, t_k]`` (0 switching, 1 the diodes: gates off by a fault, a power loss, the undervoltage protection or
  a thermal trip; 2 shorted: a short-circuit fault or ``inverter.safe_state = "short_circuit"``; 3 its contactor
  open). Before the first period: switching.
* ``drive_thermal_utilisation[j]``: the larger of its thermal replicas' utilisations now
  (:mod:`~maglev_mj.drive.thermal`), each its filtered square of the current over the square of its limit,
  ``(x / L)^2``: 1.0 at the trip level (whether or not ``inverter.thermal_trip`` acts on it), 0 from cold. (The
  summary's ``drive_thermal.utilisation``, :func:`maglev_mj.metrics.drive_thermal`, is the run's largest of it.)

Why the drive's cause of a dead period is not told apart (fault, power loss, undervoltage block or thermal trip):
its terminals are what the controller must plan around, ``gates_blocked`` tells the undervoltage block, and a
utilisation at 1 with its terminals on the diodes is the trip. The built-in controller reads neither (it finds a
drive not following its command from its currents, so its results are those of before this reading existed); a
controller of one's own may (``Readings.drive_terminals``, ``Readings.drive_thermal_utilisation``; compiled: the
readings' tail, :data:`~maglev_mj.control.compiled.UR_DRIVES`). With stator sections the drives are the wayside
inverters (one per section of a set), and their status is theirs.

:func:`status_into` writes both into a reading vector; every engine calls it (the reference loop and the Python
readings its ``py_func``), so the readings agree bit for bit.
"""

from __future__ import annotations

import numpy as np

from ..bundles import inlined
from .thermal import TH

__all__ = ["thermal_utilisation", "status_into", "status_arrays"]


@inlined
def thermal_utilisation(db, j):
    """Drive ``j``'s thermal utilisation in ``db`` (:class:`~maglev_mj.drive.bank.DriveBank`): the larger of its
    junction and heatsink replicas over their limits, both squared (``(x / L)^2``: 1.0 trips)."""
    th, limits = db.thermal, db.thermal_limit_pu2
    junction = th[TH.junction_pu2, j] / limits[0]
    heatsink = th[TH.heatsink_pu2, j] / limits[1]
    return junction if junction > heatsink else heatsink


@inlined
def status_into(db, out, offset):
    """Every drive's status of ``db`` into ``out`` from ``offset``: ``n`` terminal states (as floats), then ``n``
    thermal utilisations, ``n = db.terminals.shape[0]`` (module docstring)."""
    n = db.terminals.shape[0]
    for j in range(n):
        out[offset + j] = float(db.terminals[j])
        out[offset + n + j] = thermal_utilisation(db, j)


def status_arrays(status: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`status_into`'s ``(2 n,)`` layout split into fresh arrays: the ``n`` terminal states (int64) and the ``n``
    thermal utilisations (float64), as :class:`~maglev_mj.control.protocol.Readings` holds them."""
    n = status.shape[0] // 2
    return status[:n].astype(np.int64), status[n:].copy()
