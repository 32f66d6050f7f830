"""The wayside inverters over one PWM period, each feeding the guideway-fixed stator section it is switched to.

The compiled loop's drive step for ``lsm.stator = "sections"`` (the section map, the switching
and the losses: :mod:`maglev_mj.guideway.stator`). Per period, in this order:

1. the switchgear connects every section touching the switched-on stretch at the position
   reading to its inverter; an inverter moved to a new section starts it at zero current with its
   gates blocked for the period (the old section's stored energy is the switching loss);
2. each inverter's section R (its length's share of the stator, plus its feeder) and L, and its
   back-EMF constant, the overlap-weighted sum of the segments' (EQ4) over it;
3. the inverter and the exact dq step (:func:`~maglev_mj.drive.lsm.lsm_step`) as for a
   vehicle-following drive, with the inverter's own DC link;
4. the losses (section copper, feeder, inverter) and the DC-link power: the inverters of the
   vehicle share their substation's DC bus, so the period's net is drawn from the supply, or,
   when negative (braking), returned to it (``wayside.receptive``) or burnt in the braking resistor;
   the draw is the bus's load, under which its voltage falls the next period (:func:`bus_now_v`), and the
   substation's, which its overload protection measures (:func:`~maglev_mj.guideway.substations.relay_period`);
5. the per-unit currents each segment sees, ``sum_j w_ji i_j / i_ref``.

A section a wayside fault leaves dead (:func:`~maglev_mj.guideway.stator.section_dead`: its feeder
open, or its switch late) carries no current: its inverter's current is dropped (booked as
switching loss) and it does no work. Its inverter's status word says so (its terminals ``open``,
:mod:`~maglev_mj.drive.status`), which the built-in controller does not read.

The Python reference loop (:mod:`maglev_mj.engine.reference`) does the same from the component
classes; the two agree bit for bit (tests/test_sections.py).
"""

from __future__ import annotations

import numba

from ..bundles import inlined
from ..guideway.stator import feeder_ohm, overlap_weights, section_dead, switch_sections, wayside_losses
from ..guideway.substations import relay_period
from ..magnetics import WAVENUMBER_PER_M
from .bank import APPLIED
from .faults import TERMINALS
from .period import drive_period
from .thermal import thermal_update

__all__ = ["section_drives_period", "supply_split", "bus_now_v", "bus_add", "BUS_FLOOR_PU"]


#: a collapsed bus's link, per unit of its nominal: no voltage to speak of, but above 0, where the inverter model
#: (its levels fractions of the link) is not defined
BUS_FLOOR_PU = 1e-3


@inlined
def bus_now_v(db, vdc):
    """The DC link (V) of the inverters of ``db`` (:class:`~maglev_mj.drive.bank.DriveBank`) this period: ``vdc``
    (the no-load value, after any supply sag) less the substation's internal drop under the current it gave over
    the previous period (``db.bus_w[0]``, per unit of the nominal link; :data:`BUS_FLOOR_PU` of it at the least).

    The substation is a source behind a resistance ``R = regulation V_n^2 / rating`` (its inherent regulation at the
    rated current ``rating / V_n``), so the drop is ``R I = regulation / rating * V_n * P / V`` for a draw ``P`` at the
    link ``V``: it grows faster than the load, and a draw beyond ``rating / (4 regulation)`` collapses the bus. The
    previous period's current, not this one's: the bus's capacitors hold its voltage over a period, and the draw
    depends on the voltage given (no algebraic loop)."""
    if db.bus_droop_per_w > 0.0:
        return max(BUS_FLOOR_PU * db.dc_link_v, vdc - db.dc_link_v * db.bus_w[0])
    return vdc


@inlined
def bus_add(db, substation_power_w, vdc):
    """Add the current this period's draw of the inverters of ``db`` (W, at their link ``vdc``) took from their bus,
    as ``P V_n / V`` (W at the nominal link); the bank that closes the period (``bus_roll``: the lone vehicle's, a
    train's last car's) turns the sum into the next period's drop, ``regulation / rating * max(sum, 0)`` (pu): braking
    energy is taken at the no-load voltage (a receptive substation's inverting converter holds its bus there, and
    without one the braking chopper does, ``wayside.receptive``), and on a train one car's braking feeds another's
    draw first."""
    if db.bus_droop_per_w > 0.0:
        if vdc > BUS_FLOOR_PU * db.dc_link_v:  # a collapsed bus gives no current it could keep up (it recovers)
            db.bus_w[1] += substation_power_w * (db.dc_link_v / vdc)
        if db.bus_roll:
            db.bus_w[0] = db.bus_droop_per_w * max(0.0, db.bus_w[1])
            db.bus_w[1] = 0.0


@numba.njit(cache=True)
def supply_split(receptive, dc_net_j, period_s):
    """``(supply_j, regenerated_j, braking_resistor_j, substation_power_w)`` of a period whose inverters
    together drew ``dc_net_j`` from their DC bus (negative: they returned it)."""
    if dc_net_j >= 0.0:
        return dc_net_j, 0.0, 0.0, dc_net_j / period_s
    if receptive:
        return 0.0, -dc_net_j, 0.0, dc_net_j / period_s
    return 0.0, 0.0, -dc_net_j, 0.0


@numba.njit(cache=True)
def section_drives_period(db, sc, seg_station_m, seg_thrust_law_per_pu_n, position_m, theta, omega, vdc, failed, t,
                          T, out_vmag, out_angle):
    """One period of every wayside inverter (module docstring), compiled.

    ``db``: :class:`~maglev_mj.drive.bank.DriveBank` (its ``stator``, ``section``, ``changed``,
    ``weights``; currents and applied commands advanced in place); ``sc``: the loop's
    :class:`~maglev_mj.engine.loop_state.LoopScratch` (read by field name: the work arrays
    ``interval_s``, ``interval_v``, ``interval_levels``, ``interval_memo``; written, the outputs
    ``i_mean_a``, ``v_mean_v`` per inverter and ``id_seg_pu``, ``iq_seg_pu`` per segment, pu); the
    segments' stations and thrust laws per unit (n_seg,: the plant's sensed rows); ``position_m`` the
    position reading; ``theta``, ``omega`` the true electrical angle and speed; ``vdc`` each inverter's DC
    link now; ``failed`` an unavailable inverter level (-1: none); the controller's next commands
    ``out_vmag``, ``out_angle`` (taken over for the next period). Returns the period's energies (J)
    ``(into the windings, section copper, air gap, feeder, inverter loss, switching loss, from the supply,
    regenerated, braking resistor)`` and the substation's mean power (W).
    """
    i_mean, v_mean, id_seg, iq_seg = sc.i_mean_a, sc.v_mean_v, sc.id_seg_pu, sc.iq_seg_pu
    sm = db.stator
    i_dq, applied, w, section, changed = db.i_dq_a, db.applied, db.weights, db.section, db.changed
    i_ref = db.i_ref_a
    nd, n_seg = w.shape[0], w.shape[1]
    nv = sm.n_inverters
    switch_sections(sm, position_m, section, changed)
    overlap_weights(sm, seg_station_m, section, w)
    power = loss = gap = feeder = inverter = dc = switching = 0.0
    l_sec = sm.l_section_h
    for j in range(nd):
        if changed[j]:  # the switchover: the old section's current dropped, the gates blocked this period
            ij = i_dq[j]
            switching += 0.75 * l_sec * (ij.real * ij.real + ij.imag * ij.imag)
            i_dq[j] = 0j
            applied[APPLIED.v_mag_v, j] = 0.0
        if section_dead(sm, j // nv, section[j], position_m, t):  # a wayside fault: the section's circuit is open
            ij = i_dq[j]
            switching += 0.75 * l_sec * (ij.real * ij.real + ij.imag * ij.imag)
            i_dq[j] = 0j
            i_mean[j] = 0j
            v_mean[j] = 0j
            db.terminals[j] = TERMINALS.open
            thermal_update(db, j, 0j)
            applied[APPLIED.v_mag_v, j] = out_vmag[j]
            applied[APPLIED.angle_rad, j] = out_angle[j]
            continue
        r = sm.r_section_ohm + feeder_ohm(sm, j // nv, section[j], t)
        psi = 0.0
        for i in range(n_seg):
            psi += w[j, i] * seg_thrust_law_per_pu_n[i]
        psi = psi / (1.5 * WAVENUMBER_PER_M * i_ref)
        e_in, e_loss, e_gap = drive_period(db, sc, j, r, l_sec, psi, theta, omega, vdc, failed, t, T)
        e_sec, e_feed, e_inv = wayside_losses(sm, r, e_loss, T)
        power += e_in
        loss += e_sec
        feeder += e_feed
        inverter += e_inv
        dc += e_in + e_inv
        gap += e_gap
        applied[APPLIED.v_mag_v, j] = out_vmag[j]
        applied[APPLIED.angle_rad, j] = out_angle[j]
    e_supply, e_regen, e_res, p_sub = supply_split(sm.receptive, dc, T)
    bus_add(db, p_sub, vdc)
    relay_period(sm, db.bus_roll, position_m, p_sub, t, T)  # the substations' overload protection
    for i in range(n_seg):
        d = 0.0
        q = 0.0
        for j in range(nd):
            d += w[j, i] * i_mean[j].real
            q += w[j, i] * i_mean[j].imag
        id_seg[i] = d / i_ref
        iq_seg[i] = q / i_ref
    return power, loss, gap, feeder, inverter, switching, e_supply, e_regen, e_res, p_sub
