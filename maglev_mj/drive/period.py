"""One drive over one PWM period: its inverter (or, gates off, its diodes) and the exact dq step of its winding.

The one drive period both the vehicle-following drives (:func:`maglev_mj.engine.period.period_act`) and
the wayside inverters (:func:`~maglev_mj.drive.sections.section_drives_period`) go through: the same
arithmetic in one place.
"""

from __future__ import annotations


from .bank import APPLIED
from .faults import TERMINALS, off_period, terminal_state
from .inverter import inverter_period
from .lsm import lsm_step
from .protection import gates_blocked
from .thermal import thermal_tripped, thermal_update
from ..bundles import inlined

__all__ = ["drive_period"]


@inlined
def drive_period(db, sc, j, r_ohm, l_h, psi, theta, omega, vdc, failed, t, T):
    """Drive ``j`` over one period: its inverter (the applied command; gates off by a fault or blocked by the
    undervoltage protection: the diodes, or the short of ``inverter.safe_state``; shorted, or its contactor open:
    :func:`~maglev_mj.drive.faults.terminal_state`; tripped by its thermal protection: the diodes) and the exact dq
    step of its winding (``r_ohm``, ``l_h``, back-EMF constant ``psi`` Wb, DC link ``vdc`` V); then its thermal
    replicas (:func:`~maglev_mj.drive.thermal.thermal_update`) and its ``db.terminals[j]``.

    ``sc``: the loop's :class:`~maglev_mj.engine.loop_state.LoopScratch` (its interval work arrays).
    Advances ``db.i_dq_a[j]``; writes the period-mean winding current ``sc.i_mean_a[j]`` and pole voltage
    ``sc.v_mean_v[j]``; returns the energies (J) ``(into the winding, copper loss, air gap)``.
    """
    i_dq, applied = db.i_dq_a, db.applied
    dts, vs, poles, memo, i_mean, v_mean = sc.interval_s, sc.interval_v, sc.interval_levels, sc.interval_memo, \
        sc.i_mean_a, sc.v_mean_v
    terminals = terminal_state(db.faults, db.safe_short, db.safe_short_min_omega, omega, gates_blocked(db),
                               thermal_tripped(db, j), j, t)
    if terminals == TERMINALS.switching:
        n_iv, _, _ = inverter_period(db.switched, db.levels, applied[APPLIED.v_mag_v, j],
                                     applied[APPLIED.angle_rad, j], vdc, T, dts, vs, poles, failed)
        i_end, i_avg, e_in, e_loss, e_gap, _ = lsm_step(r_ohm, l_h, db.voltage_factor, i_dq[j], theta, omega, psi,
                                                        dts, vs, n_iv, memo)
    else:
        i_end, i_avg, e_in, e_loss, e_gap, n_iv = off_period(terminals, r_ohm, l_h, db.voltage_factor, db.current_factor,
                                                             i_dq[j], theta, omega, psi, vdc, T, dts, vs, memo)
    i_dq[j] = i_end
    i_mean[j] = i_avg
    db.terminals[j] = terminals
    thermal_update(db, j, i_avg)
    acc = 0j
    for q in range(n_iv):
        acc += dts[q] * vs[q]
    v_mean[j] = acc / T
    return e_in, e_loss, e_gap
