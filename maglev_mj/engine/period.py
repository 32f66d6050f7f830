"""One PWM period of the compiled loop in two halves around the controller, and the loops built on them.

A period ``k`` at ``t_k`` reads (:mod:`maglev_mj.sim`)::

    period_sense     mj_step1 -> plant_sense -> sensors       the readings at t_k   (before the controller)
    <controller>     readings -> the command for the next period
    period_act       inverters and LSMs (the previous command) -> forces -> mj_step2 (x substeps)
                     -> failure check -> record                                      (after the controller)

Both halves are inlined kernels, so the loops built on them compile to the same code:

* :func:`maglev_mj.sim.run_periods` -- the built-in controller's kernel between them (the speed path);
* :func:`run_python_periods` -- the Python engine (``engine="python"``): a Python controller's ``step``
  called back between them through a ``ctypes`` callback's address, once a period; the bundles are
  unboxed once a call (a noise block of periods), not once a period, and one cached compilation serves
  every Python controller;
* :func:`run_user_periods` -- a user's compiled step (:mod:`maglev_mj.control.compiled`, a
  ``numba.cfunc`` of :data:`~maglev_mj.control.compiled.STEP_SIGNATURE`) called through its address
  between them: one cached compilation serves every user controller.

The readings a controller gets are :data:`UR` (scalars) with the gap, lateral and line-current
readings of :class:`~maglev_mj.engine.loop_state.LoopScratch`.
"""

from __future__ import annotations

import math

import numba

from ..control.compiled import UR, UR_DRIVES, USER_READINGS
from ..control.controller import CS, RD
from ..control.motion_table import sample_profile
from ..drive.bank import APPLIED
from ..drive.faults import dc_link_now_v, failed_level_now
from ..drive.period import drive_period
from ..drive.protection import gates_blocked, undervoltage_update
from ..drive.status import status_into
from ..drive.sections import bus_now_v, section_drives_period
from ..eddy_brake import eddy_brake_update
from ..magnetics import WAVENUMBER_PER_M
from ..plant import (FAIL_NONE, SEG, TOT, plant_failure, plant_field, plant_forces, plant_guideway_step, plant_sense,
                     plant_wind)
from ..sensing.sensors import position_reading, sample_sensors
from .failure import FAIL_COMMAND, FAIL_POWER
from .loop_state import LS
from .mujoco_api import mj_step1, mj_step2
from .record import PeriodSample, record_row, secondary_accel
from ..bundles import inlined

__all__ = ["period_sense", "period_act", "run_python_periods", "run_user_periods"]

assert tuple(USER_READINGS[:len(RD)]) == tuple(RD._fields)  # the sensors' scalars first, in RD's order


# Compiled once (and cached), inlined by LLVM into every loop that closes a period (run_periods,
# run_python_periods, run_user_periods): see maglev_mj.bundles.inlined. Called instead, every period passed its
# bundles flattened to some two thousand machine words, copied twice a period (a sixth of the loop's time,
# measured with perf); numba-inlined, each loop typed its own copy of the whole period (minutes apiece).
@inlined
def period_sense(mj, pk, sk, db, sc, k, noise_base, t):
    """The first half of period ``k`` at ``t``: ``mj_step1``, the plant's sensed geometry, the sensors.

    Writes the readings into ``sc`` (:class:`~maglev_mj.engine.loop_state.LoopScratch`: ``readings``
    in :data:`~maglev_mj.control.controller.RD` order, the gap, lateral and line-current readings) and
    returns what the second half needs: ``(x_c, v_c, theta, omega, vdc, failed, reading)`` -- the true
    centre station (m) and speed (m/s), electrical angle (rad) and speed (rad/s), the DC link now (V),
    the failed inverter level (-1: none), the position reading (m).
    """
    mj_step1(mj.model_ptr, mj.data_ptr)
    plant_field(pk, t)  # a demagnetised array's field now (none: nothing)
    plant_sense(pk, mj.site_xpos, mj.cvel, mj.subtree_com)
    plant_wind(pk, t)
    x_c, v_c = pk.tot[TOT.centre_station_m], pk.tot[TOT.centre_speed_m_s]
    theta = WAVENUMBER_PER_M * x_c
    omega = WAVENUMBER_PER_M * v_c
    rot = complex(math.cos(theta), math.sin(theta))
    df = db.faults
    vdc = bus_now_v(db, dc_link_now_v(df, db.dc_link_v, t))
    undervoltage_update(db, vdc, mj.timestep_s * mj.substeps)
    failed = failed_level_now(df, t)
    lines, i_dq = sc.line_current_a, db.i_dq_a
    for j in range(i_dq.shape[0]):
        lines[j] = i_dq[j] * rot * db.current_factor
    reading = position_reading(sk, x_c, t)
    rd = sc.readings
    dc = sample_sensors(sk, k - noise_base, k, t, pk.seg[SEG.lev_gap_m], pk.seg[SEG.lateral_m], lines, vdc,
                        sc.gap_reading_m, sc.lateral_reading_m, sc.line_current_reading_a)
    rd[RD.time_s], rd[RD.position_m], rd[RD.position_mark_m], rd[RD.dc_link_v] = t, reading, sk.position_mark_m, dc
    rd[RD.gates_blocked] = 1.0 if gates_blocked(db) else 0.0  # the inverters' status word: pulses blocked
    status_into(db, sc.drive_status, 0)  # and each drive's: its terminals over the period just ended, its heat
    return x_c, v_c, theta, omega, vdc, failed, reading


@inlined  # see period_sense
def period_act(mj, pk, db, rec, sc, state, signals, cmd_v_mag, cmd_angle, k, t, sensed, n_rec):
    """The second half of period ``k`` (after the controller): the drives apply the previous command and take
    over ``cmd_v_mag``, ``cmd_angle`` (n_drives,) for the next period; the forces; ``mj_step2`` and the
    extra physics substeps; the failure check; the record row (``signals``:
    :class:`~maglev_mj.engine.record.ControllerSignals`). ``sensed``: :func:`period_sense`'s tuple.

    Returns ``(n_rec, code, segment, t_next)``: rows recorded so far, the failure code
    (:data:`~maglev_mj.plant.FAIL_NONE`: none) and its segment, the time reached.
    """
    x_c, v_c, theta, omega, vdc, failed, reading = sensed
    n_seg = pk.seg.shape[1]
    applied, dos = db.applied, db.drive_of_segment
    nd = applied.shape[1]
    nsub = mj.substeps
    T = mj.timestep_s * nsub
    i_ref = db.i_ref_a
    i_mean, v_mean, id_seg, iq_seg, psi_d = sc.i_mean_a, sc.v_mean_v, sc.id_seg_pu, sc.iq_seg_pu, sc.psi_wb
    power = 0.0
    loss = 0.0
    feeder_w = inverter_w = 0.0
    if db.stator.enabled:  # guideway-fixed sections: the wayside inverters (drive.sections)
        e_in, e_sec, e_gap, e_feed, e_inv, e_sw, e_sup, e_reg, e_res, sub_w = section_drives_period(
            db, sc, pk.seg[SEG.station_m], pk.seg[SEG.thrust_law_per_pu_n], reading, theta, omega, vdc, failed, t,
            T, cmd_v_mag, cmd_angle)
        _add_section_energy(state, e_in, e_sec, e_gap, e_feed, e_inv, e_sw, e_sup, e_reg, e_res)
        power, loss, feeder_w, inverter_w, res_w = e_in / T, e_sec / T, e_feed / T, e_inv / T, e_res / T
        nd_vehicle = 0  # the vehicle-following drives below: none
    else:
        nd_vehicle = nd
    for j in range(nd_vehicle):
        psi_d[j] = 0.0
    for i in range(n_seg if nd_vehicle else 0):  # back-EMF constant of each drive from the thrust law at its gaps
        psi_d[dos[i]] += pk.seg[SEG.thrust_law_per_pu_n, i]  # lsm_per_unit at the sensed gaps (plant_sense)
    for j in range(nd_vehicle):
        psi = psi_d[j] / (1.5 * WAVENUMBER_PER_M * i_ref)
        e_in, e_loss, e_gap = drive_period(db, sc, j, db.resistance_ohm[j], db.inductance_h[j], psi, theta, omega,
                                           vdc * db.drive_share[j], failed, t, T)
        power += e_in
        loss += e_loss
        state[LS.energy_in_j] += e_in
        state[LS.copper_loss_j] += e_loss
        state[LS.airgap_j] += e_gap
        applied[APPLIED.v_mag_v, j] = cmd_v_mag[j]
        applied[APPLIED.angle_rad, j] = cmd_angle[j]
    if nd_vehicle:
        power /= T
        loss /= T
        sub_w, res_w = power, 0.0
        for i in range(n_seg):
            id_seg[i] = i_mean[dos[i]].real / i_ref
            iq_seg[i] = i_mean[dos[i]].imag / i_ref
    eddy_brake_update(pk.eddy_c, pk.eddy_s, db.terminals, t)  # from this period's terminals (maglev_mj.eddy_brake)
    _forces_and_step(mj, pk, id_seg, iq_seg)
    for _ in range(nsub - 1):
        mj_step1(mj.model_ptr, mj.data_ptr)
        plant_sense(pk, mj.site_xpos, mj.cvel, mj.subtree_com)
        _forces_and_step(mj, pk, id_seg, iq_seg)
    code, idx = plant_failure(pk, mj.qpos, mj.qvel)
    if code == FAIL_NONE and not math.isfinite(power):
        code, idx = FAIL_POWER, -1
    ax, ay, az = secondary_accel(mj.site_xpos[mj.secondary_site], rec.secondary_history_m, T)
    if k % rec.every_periods == 0 or code != FAIL_NONE:
        record_row(rec, n_rec, mj, pk, db, signals, PeriodSample(
            time_s=t, station_m=x_c, speed_m_s=v_c, theta_e_rad=theta, position_reading_m=reading,
            gap_reading_m=sc.gap_reading_m, i_mean_a=i_mean, v_mean_v=v_mean, power_w=power, copper_loss_w=loss,
            feeder_loss_w=feeder_w, inverter_loss_w=inverter_w, substation_power_w=sub_w, braking_resistor_w=res_w,
            dc_link_v=vdc,
            accel_x_m_s2=ax, accel_y_m_s2=ay, accel_z_m_s2=az))
        n_rec += 1
    for _ in range(nsub):
        t += mj.timestep_s  # as MuJoCo advances data.time
    state[LS.time_s] = t
    return n_rec, code, idx, t


@inlined
def _add_section_energy(state, e_in, e_sec, e_gap, e_feed, e_inv, e_sw, e_sup, e_reg, e_res):
    """A period's wayside energies (J, :func:`~maglev_mj.drive.sections.section_drives_period`) into the totals."""
    state[LS.energy_in_j] += e_in
    state[LS.copper_loss_j] += e_sec
    state[LS.airgap_j] += e_gap
    state[LS.feeder_loss_j] += e_feed
    state[LS.inverter_loss_j] += e_inv
    state[LS.switching_loss_j] += e_sw
    state[LS.supply_j] += e_sup
    state[LS.regenerated_j] += e_reg
    state[LS.braking_resistor_j] += e_res


@inlined
def _forces_and_step(mj, pk, id_seg, iq_seg):
    """The plant's forces at the sensed geometry into ``xfrc_applied``, then ``mj_step2`` (and the girders' step)."""
    plant_forces(pk, mj.site_xpos, mj.xipos, id_seg, iq_seg)
    plant_guideway_step(pk)
    for b in pk.bodies:
        for q in range(6):
            mj.xfrc_applied[b, q] = pk.wrench[b, q]
    mj_step2(mj.model_ptr, mj.data_ptr)


@inlined
def _user_readings(ur, sc, profile_table, start_station_m, signals, foreign):
    """The controller's readings vector: the scalars :data:`UR` (the sensors', ``sc.readings``, and the
    profile's reference at their time), then from :data:`UR_DRIVES` the drives' status words sampled with
    them (``sc.drive_status``); a foreign controller's recorded reference (``foreign``) is the profile's too."""
    rd = sc.readings
    x_ref, v_ref, a_ref, _ = sample_profile(profile_table, start_station_m, rd[RD.time_s])
    for q in range(rd.shape[0]):
        ur[q] = rd[q]
    ur[UR.pos_ref_m], ur[UR.speed_ref_m_s], ur[UR.accel_ref_m_s2] = x_ref, v_ref, a_ref
    ds = sc.drive_status
    for q in range(ds.shape[0]):
        ur[UR_DRIVES + q] = ds[q]
    if foreign:
        cs = signals.status
        cs[CS.x_ref_m], cs[CS.v_ref_m_s], cs[CS.a_ref_m_s2] = x_ref, v_ref, a_ref


# _nrt=False, as run_periods. Not a generator: a compiled generator that stopped once a period for Python
# carried every bundle in its frame, and took numba some 41 CPU-s to compile (benchmarks/compile_time.py).
@numba.njit(cache=True, _nrt=False)
def run_python_periods(python, mj, pk, sk, db, rec, sc, state, signals, profile, io, k0, k1, n_rec, noise_base):
    """Periods ``k0 .. k1 - 1`` with the controller in Python: the Python engine's loop, compiled.

    ``python``: ``(step, foreign)``. ``step``: a first-class function ``int32()``
    (:class:`~maglev_mj.engine.python_loop.PythonStep`: a ``ctypes`` callback into Python, called through its address, so this loop is compiled once and cached
    for every Python controller), called once a period between :func:`period_sense` and :func:`period_act`
    when the readings of period ``k`` are ready (``ur``: :data:`UR`; the array readings in ``sc``); it
    writes its command into ``cmd`` (2, n_drives: |V| and angle, :mod:`maglev_mj.control.protocol`) and
    clears ``io``'s ``flag[0]``. A flag left set (the controller failed, or anything escaped the callback)
    stops the run before period ``k`` is done (code :data:`~maglev_mj.engine.failure.FAIL_COMMAND`; the
    caller names the reason). ``io``: ``(ur, cmd, flag)``; ``profile``: ``(table, start_station_m)`` of the
    reference motion (:class:`~maglev_mj.control.profile.Profile`); ``foreign``: the controller is not the
    built-in one (its reference recorded from the profile). Other arguments as
    :func:`maglev_mj.sim.run_periods`; returns as it does. The periods are the compiled loop's (the same
    inlined halves), so with the built-in controller it gives the compiled engine's result bit for bit.
    """
    step, foreign = python
    ur, cmd, flag = io
    profile_table, start_station_m = profile
    t = state[LS.time_s]
    for k in range(k0, k1):
        sensed = period_sense(mj, pk, sk, db, sc, k, noise_base, t)
        _user_readings(ur, sc, profile_table, start_station_m, signals, foreign)
        flag[0] = 1
        step()
        if flag[0] != 0:  # period k not done
            return k, n_rec, FAIL_COMMAND, -1
        n_rec, code, idx, t = period_act(mj, pk, db, rec, sc, state, signals, cmd[0], cmd[1], k, t, sensed, n_rec)
        if code != FAIL_NONE:
            return k + 1, n_rec, code, idx
    return k1, n_rec, FAIL_NONE, -1


# _nrt=False, as run_periods.
@numba.njit(cache=True, _nrt=False)
def run_user_periods(user, mj, pk, sk, db, rec, sc, state, signals, profile, io, k0, k1, n_rec, noise_base):
    """Periods ``k0 .. k1 - 1`` closed by a user's compiled step, all compiled.

    ``user``: ``(step, user_state)``. ``step``: a first-class function of
    :data:`~maglev_mj.control.compiled.STEP_SIGNATURE` (a ``numba.cfunc``: called through its address,
    so this loop is compiled once and cached for every user controller), called once a period as
    ``step(ur, gaps, lateral, line_currents, user_state, cmd)`` between :func:`period_sense` and
    :func:`period_act`, as :func:`run_python_periods` calls a Python controller; a command not finite
    stops the run before period ``k`` is done (code :data:`~maglev_mj.engine.failure.FAIL_COMMAND`).
    Other arguments as :func:`run_python_periods`; returns as :func:`maglev_mj.sim.run_periods`.
    """
    step, user_state = user
    ur, cmd = io
    profile_table, start_station_m = profile
    t = state[LS.time_s]
    for k in range(k0, k1):
        sensed = period_sense(mj, pk, sk, db, sc, k, noise_base, t)
        _user_readings(ur, sc, profile_table, start_station_m, signals, True)
        step(ur, sc.gap_reading_m, sc.lateral_reading_m, sc.line_current_reading_a, user_state, cmd)
        for j in range(cmd.shape[1]):
            if not (math.isfinite(cmd[0, j]) and math.isfinite(cmd[1, j])):  # period k not done, as in Python
                return k, n_rec, FAIL_COMMAND, -1
        n_rec, code, idx, t = period_act(mj, pk, db, rec, sc, state, signals, cmd[0], cmd[1], k, t, sensed, n_rec)
        if code != FAIL_NONE:
            return k + 1, n_rec, code, idx
    return k1, n_rec, FAIL_NONE, -1
