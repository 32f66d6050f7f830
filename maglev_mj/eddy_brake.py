"""The eddy-current brake: a fail-safe brake that acts while the vehicle flies.

Why: an EDS vehicle that loses its propulsion keeps flying on its passive lift. Nothing brakes it but its own EDS
and aerodynamic drag and, with ``inverter.safe_state = "short_circuit"``, its drives' short (bounded by their
thermal rating, :mod:`maglev_mj.drive.thermal`): the full-size car without power takes 1.5 km to stop from 44 m/s
(docs/guide/faults.md). A wheel brake cannot help: the car does not rest on its wheels above a few m/s. A brake
that needs no contact and no supply is an eddy-current brake with permanent magnets.

**What is modelled** (``[brake]`` ``eddy_*``; not fitted unless ``brake.eddy_peak_decel_m_s2`` > 0). Permanent-magnet
pole pairs on the vehicle straddle a conducting reaction fin along the guideway (an assumption: the paper's guideway
has none; the roller-coaster fin brake, or Transrapid's eddy-current brake on its guidance rail). Held clear in
service, they are swung onto the fin by springs when the brake is applied. Each segment's pole pair brakes with
the force of a conducting sheet moving past a magnet (the thin-sheet model, Reitz 1970):

    F(v) = F_peak 2 (v / v_c) / (1 + (v / v_c)^2)      against the motion, along the track

peaking at the critical speed ``v_c = 2 / (mu0 sigma d)`` (``brake.eddy_critical_speed_m_s``; 10 m/s: a 5 mm
aluminium fin, sigma = 3.2e7 S/m), falling as ``1/v`` above it and vanishing at rest: an eddy-current brake holds
nothing still (Chen et al. 2019 analyse the peak force and the critical speed of a high-speed maglev's brake with the
plate's skin effect; its shape is this one's). ``F_peak`` is ``brake.eddy_peak_decel_m_s2`` times the vehicle's mass,
shared equally by its segments, each at its levitation array's site, at its own speed. The fin sits between the
poles, so their attractions cancel: no normal force. The fin's heating is a number derived from the record
(:func:`maglev_mj.metrics.eddy_fin_temperature_rise_k`: a fin takes per metre the force that passed over it); it does
not act back (the conductivity's fall as the fin warms is not modelled), nor do the skin effect of a thick plate above
the critical speed and the end effect at a fin's joints.

**When it applies** (latched to the end of the run):

* on the emergency brake's trigger, if ``brake.eddy_on_emergency`` (off by default:
  :func:`~maglev_mj.control.emergency.emergency_trigger_s`; the drives follow the emergency's rate as a reference,
  so they motor against a fin that brakes harder);
* on a loss of propulsion (``brake.eddy_on_power_loss``): every drive of the vehicle without switching (gates off
  by a fault or a power loss, blocked by the undervoltage protection, tripped by the thermal protection, shorted,
  open: ``DriveBank.terminals``) for ``brake.eddy_detect_s`` in a row. What the vehicle's safety system knows of its
  drives is their state, not the plant's.

From the trigger its force builds linearly over ``brake.eddy_rise_s`` (the springs' travel), stepped once a PWM
period: the fraction of the force applied is constant over a period (``eddy_brake_deployed``). Recorded:
``eddy_brake_n`` (the total braking force, against the motion, N) and ``eddy_brake_deployed``; summarised by
:func:`maglev_mj.metrics.eddy_brake`.

Both engines and the reference loop step the same kernels (:func:`eddy_brake_update`, the plant's
:func:`eddy_brake_force_n`), the reference its ``py_func``, so they agree bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from .bundles import index_map, inlined

__all__ = ["EB", "EBS", "eddy_brake_constants", "eddy_brake_state", "eddy_brake_update", "eddy_brake_force_n",
           "eddy_force_closed_form_n", "eddy_stop_distance_m"]

#: ``PlantKernel.eddy_c``: the brake's constants. ``peak_force_n`` per segment (N; 0: not fitted),
#: ``critical_speed_m_s``, ``detect_s``, ``rise_s`` (s), ``on_power_loss`` (1.0 / 0.0), ``emergency_s`` (the
#: emergency brake's trigger, s; inf: none, or not acted on)
EB = index_map("EddyBrakeConstants", ("peak_force_n", "critical_speed_m_s", "detect_s", "rise_s", "on_power_loss",
                                      "emergency_s"))
#: ``PlantKernel.eddy_s``: its state. ``lost_since_s`` (the start of the present loss of propulsion; NaN: none),
#: ``applied_s`` (the trigger; NaN: not applied), ``deployed`` (the fraction of the force applied this period, 0-1)
EBS = index_map("EddyBrakeState", ("lost_since_s", "applied_s", "deployed"))


def eddy_brake_constants(params, n_seg: int, emergency_s: float | None = None) -> np.ndarray:
    """:data:`EB` of ``params``' brake for a vehicle of ``n_seg`` segments (the peak force shared equally), with
    the emergency brake's trigger ``emergency_s`` (s; None: none)."""
    b = params.brake
    peak = b.eddy_peak_decel_m_s2 * params.vehicle.mass_kg / n_seg
    em = math.inf if (emergency_s is None or not b.eddy_on_emergency) else float(emergency_s)
    return np.array([peak, b.eddy_critical_speed_m_s, b.eddy_detect_s, b.eddy_rise_s,
                     1.0 if b.eddy_on_power_loss else 0.0, em])


def eddy_brake_state() -> np.ndarray:
    """:data:`EBS` at t = 0: no loss, not applied."""
    return np.array([math.nan, math.nan, 0.0])


@inlined
def eddy_brake_update(eb, ebs, terminals, t):
    """The brake at the start of the period at ``t`` (s): whether it applies (module docstring), and the fraction of
    its force it applies over the period into ``ebs[EBS.deployed]``. ``terminals`` (n_drives,) int: this period's
    terminal state of each drive (0: switching). Nothing without a brake fitted."""
    if eb[EB.peak_force_n] <= 0.0:
        return
    if ebs[EBS.applied_s] != ebs[EBS.applied_s]:  # not applied yet (NaN)
        lost = eb[EB.on_power_loss] != 0.0 and terminals.shape[0] > 0
        for j in range(terminals.shape[0]):
            if terminals[j] == 0:
                lost = False
        if not lost:
            ebs[EBS.lost_since_s] = math.nan
        elif ebs[EBS.lost_since_s] != ebs[EBS.lost_since_s]:
            ebs[EBS.lost_since_s] = t
        if lost and t - ebs[EBS.lost_since_s] >= eb[EB.detect_s]:
            ebs[EBS.applied_s] = t
        elif t >= eb[EB.emergency_s]:
            ebs[EBS.applied_s] = t
    if ebs[EBS.applied_s] == ebs[EBS.applied_s]:
        rise = eb[EB.rise_s]
        ebs[EBS.deployed] = 1.0 if rise <= 0.0 else min(1.0, (t - ebs[EBS.applied_s]) / rise)


@inlined
def eddy_brake_force_n(eb, ebs, v):
    """The brake's force (N) on one segment moving at ``v`` (m/s) along the track: odd in ``v``, against it."""
    x = v / eb[EB.critical_speed_m_s]
    return -ebs[EBS.deployed] * eb[EB.peak_force_n] * 2.0 * x / (1.0 + x * x)


def eddy_force_closed_form_n(peak_force_n: float, critical_speed_m_s: float, speed_m_s):
    """``F(v)`` of the module docstring (N, the magnitude against the motion), for tests and the guide."""
    x = np.asarray(speed_m_s, float) / critical_speed_m_s
    return peak_force_n * 2.0 * np.abs(x) / (1.0 + x * x)


def eddy_stop_distance_m(speed_m_s: float, peak_decel_m_s2: float, critical_speed_m_s: float) -> float:
    """The distance (m) the brake alone, fully applied, takes to bring a vehicle from ``speed_m_s`` to rest:
    ``integral of v dv / a(v)`` with ``a(v) = a_peak 2 v v_c / (v^2 + v_c^2)``, ``(v^3 / 3 + v_c^2 v) / (2 a_peak v_c)``
    (finite: the brake's force falls linearly to rest, as a viscous damper's, so the speed does not reach zero in a
    finite time but the distance converges)."""
    v, w = float(speed_m_s), float(critical_speed_m_s)
    return (v ** 3 / 3.0 + w * w * v) / (2.0 * peak_decel_m_s2 * w)
