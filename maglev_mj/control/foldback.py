"""The drives' thermal foldback: each drive's own I^2 t estimate lowers its current limit before its protection trips.

A drive's thermal protection (:mod:`maglev_mj.drive.thermal`) trips it when its heatsink replica reaches
``inverter.heatsink_limit_pu``. A drive that knows its heating derates its current first, as traction and industrial
drives do (a thermal current limit): the controller keeps, per drive, its own replica of the heatsink's heating from
the drive's *measured* current (the phase-current sensors: what the drive itself knows, never the plant's state),
the same first-order lag of the current squared with the same time constant (``inverter.heatsink_time_constant_s``).

From ``controller.thermal_foldback_pu`` (the replica's equivalent current, pu; 0: no foldback) the drive's current
limit falls linearly from ``controller.current_limit_pu``, reaching the foldback level itself where the replica
would reach ``inverter.heatsink_limit_pu``. A drive held at its limit then settles where its current equals that
limit, between the two levels: below its trip, whatever it is asked. The drive gives what it may and the vehicle's
other drives, or its speed, take the rest (the velocity loop asks the drives for more; each is limited on its own).

The junction replica needs no foldback: its limit (2 pu) is above the current limit (1.6 pu), so no commanded
current reaches it; only a current the controller does not command (the short of a fault or of the safe state)
does. The estimate reads the current sampled at the period's start, noise and all; its mean square is the true
one's plus the noise's (2 A r.m.s. on 600 A: 1e-5 pu^2).
"""

from __future__ import annotations

import math

from ..bundles import inlined
from ..drive.thermal import replica_step

__all__ = ["foldback_limit", "foldback_replica_step"]


@inlined
def foldback_limit(limit_pu, from_pu, to_pu, theta_pu2):
    """The current limit (pu) of a drive whose heatsink replica is at ``theta_pu2`` (pu^2): ``limit_pu`` up to
    ``from_pu`` (the replica's equivalent current), falling linearly to ``from_pu`` at ``to_pu`` and held there
    beyond; ``from_pu`` 0: ``limit_pu``."""
    if from_pu <= 0.0 or theta_pu2 <= from_pu * from_pu:
        return limit_pu
    f = (math.sqrt(theta_pu2) - from_pu) / (to_pu - from_pu)
    if f > 1.0:
        f = 1.0
    return limit_pu - (limit_pu - from_pu) * f


@inlined
def foldback_replica_step(theta_pu2, gain, i_w, i_ref_a):
    """The replica ``theta_pu2`` (pu^2) one period on: the winding current measured ``i_w`` (A, complex) through the
    lag of step gain ``gain`` (``1 - exp(-T / tau)``), per unit of ``i_ref_a``: the drive's own replica, stepped as
    the protection's is (:func:`~maglev_mj.drive.thermal.replica_step`)."""
    return replica_step(theta_pu2, gain, (i_w.real * i_w.real + i_w.imag * i_w.imag) / (i_ref_a * i_ref_a))
