"""The Python reference loop: one PWM period glued from the component classes, any controller.

The same period as the compiled :func:`maglev_mj.sim.run_periods`, in plain Python over
:class:`~maglev_mj.plant.Plant`, :class:`~maglev_mj.sensing.sensors.Sensors`,
:class:`~maglev_mj.drive.inverter.Inverter`, :class:`~maglev_mj.drive.lsm.LSM` and the
controller's ``step`` (:mod:`maglev_mj.control.protocol`), writing its rows with the same
record kernel. It is the oracle the compiled path and the Python engine are tested against
(``engine="reference"``; the Python engine, :mod:`maglev_mj.engine.python_loop`, runs the plant
compiled and only the controller in Python).

A controller that raises, or returns a command of the wrong shape or not finite, stops the
run: the reason names the controller's class, the period and the time.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..control.controller import CS, OUTPUTS, STATUS, VectorController
from ..control.profile import Profile
from ..control.protocol import CommandError, Readings, check_command
from ..drive.bank import APPLIED
from ..drive.faults import TERMINALS, dc_link_now_v, failed_level_now, off_period, terminal_state
from ..drive.protection import gates_blocked, undervoltage_update
from ..drive.status import status_into
from ..drive.thermal import thermal_tripped, thermal_update
from ..drive.lsm import interval_memo, lsm_step
from ..drive import sections as _sections
from ..guideway import stator as _stator
from ..guideway import substations as _substations
from ..magnetics import WAVENUMBER_PER_M
from ..plant import FAIL_NONE, SEG
from .failure import FAIL_POWER, failure_reason
from .loop_state import LS
from .record import ControllerSignals, PeriodSample, record_row, secondary_accel

__all__ = ["ReferenceLoop", "ControllerFailed", "controller_command"]


class ControllerFailed(Exception):
    """The controller's step raised or returned a bad command; the message is the run's reason."""


def controller_command(ctrl, readings: Readings, n_drives: int, k: int, t: float) -> tuple[np.ndarray, np.ndarray]:
    """``ctrl.step(readings)`` of period ``k`` at ``t`` as ``(v_mag_v, angle_rad)`` (n_drives,) arrays;
    :class:`ControllerFailed` naming the controller, the period and the time if it raises or its command is bad."""
    name = type(ctrl).__name__
    try:
        return check_command(ctrl.step(readings), n_drives)
    except CommandError as exc:
        raise ControllerFailed(f"controller {name}: {exc} at period {k} (t = {t:.4f} s)") from None
    except Exception as exc:  # noqa: BLE001 -- any error of a user's controller stops the run, named
        first = (str(exc).strip().splitlines() or [""])[0]  # the reason is one line
        raise ControllerFailed(f"controller {name}: step raised {type(exc).__name__}: {first} "
                               f"at period {k} (t = {t:.4f} s)") from None


class ReferenceLoop:
    """The periods of one :class:`~maglev_mj.sim.Simulation` in Python (its state lives in the
    simulation, which is passed in: no reference back, so a finished simulation is freed at once)."""

    def __init__(self, sim):
        p = sim.params
        self.profile = Profile.from_params(p)
        self.readings: Readings | None = None
        ctrl = sim.controller
        nd = sim.n_drives
        if isinstance(ctrl, VectorController):  # its internal signals are recorded as the compiled loop does
            self._signals = ControllerSignals(status=ctrl.status, out=ctrl.out, out_vdq_v=ctrl.v_dq)
        else:  # a foreign controller: its internal channels are unknown (NaN); the reference is the loop's
            self._signals = ControllerSignals(status=np.full(len(STATUS), np.nan),
                                              out=np.full((len(OUTPUTS), nd), np.nan),
                                              out_vdq_v=np.full(nd, complex(np.nan, np.nan)))
        self._i_mean = np.zeros(nd, complex)
        self._v_mean = np.zeros(nd, complex)
        self._id_seg = np.zeros(sim.n_seg)
        self._iq_seg = np.zeros(sim.n_seg)
        self._i_ref = p.lsm.i_ref_a
        self._vdc_nominal = float(sim._drives.dc_link_v)  # the wayside inverters' own with stator sections
        self._wayside_w = (0.0, 0.0, 0.0, 0.0)  # feeder, inverter loss, substation, braking resistor (W)
        self._vdc = self._vdc_nominal  # this period's DC link (a sag lowers it)
        self._fw_dts = np.zeros(1)  # the freewheel kernel's interval
        self._fw_vs = np.zeros(1, complex)
        self._fw_memo = interval_memo()

    def periods(self, sim, k0: int, k1: int) -> tuple[int, str | None]:
        """Periods ``k0 .. k1 - 1`` of ``sim``; returns ``(k_next, failure_reason_or_None)``."""
        for k in range(k0, k1):
            try:
                reason = self.period(sim, k)
            except ControllerFailed as exc:  # period k not done
                return k, str(exc)
            if reason is not None:
                return k + 1, reason
        return k1, None

    def period(self, sim, k: int) -> str | None:
        """One PWM period ``k`` of ``sim``; the failure reason, or None."""
        p, m, d = sim.params, sim.model, sim.data
        plant, sens, ctrl = sim.plant, sim.sensors, sim.controller
        state = sim._state
        nsub = p.sim.physics_substeps
        T = m.opt.timestep * nsub
        t = float(state[LS.time_s])
        faults = sim._drives.faults
        self._vdc = _sections.bus_now_v.py_func(sim._drives, dc_link_now_v(faults, self._vdc_nominal, t))
        undervoltage_update.py_func(sim._drives, self._vdc, T)
        self._failed_level = failed_level_now(faults, t)
        self._t = t
        mujoco.mj_step1(m, d)
        plant.set_field_time(t)  # a demagnetised array's field now
        st = plant.sense(d)
        plant.set_time(t)  # the period's crosswind
        x_c, v_c = st.centre_station_m, st.centre_speed_m_s
        theta = WAVENUMBER_PER_M * x_c
        omega = WAVENUMBER_PER_M * v_c
        lines = [lsm.line_current_ab(theta) for lsm in sim.lsm]
        x_ref, v_ref, a_ref, _ = self.profile.sample(t)
        status = np.zeros(2 * sim.n_drives)
        status_into.py_func(sim._drives, status, 0)  # each drive's status word: the period just ended, its heat
        r = sens.read(time_s=t, station_m=x_c, lev_gap_m=st.lev_gap_m, lateral_m=st.lateral_m,
                      line_current_a=lines, dc_link_v=self._vdc, reference=(x_ref, v_ref, a_ref),
                      gates_blocked=bool(gates_blocked.py_func(sim._drives)), drive_status=status,
                      layout=sim.layout)
        self.readings = r
        v_mag, angle = controller_command(ctrl, r, sim.n_drives, k, t)
        if sim.stator.enabled:
            power, loss = self._section_drives(sim, r.position_m, theta, omega, T)
        else:
            power, loss = self._drives(sim, theta, omega, T)
        applied = sim._drives.applied
        applied[APPLIED.v_mag_v] = v_mag  # over the next period
        applied[APPLIED.angle_rad] = angle
        plant.update_eddy_brake(sim._drives.terminals, t)
        plant.apply_forces(d, self._id_seg, self._iq_seg)
        plant.step_guideway()
        mujoco.mj_step2(m, d)
        for _ in range(nsub - 1):
            mujoco.mj_step1(m, d)
            plant.sense(d)
            plant.apply_forces(d, self._id_seg, self._iq_seg)
            plant.step_guideway()
            mujoco.mj_step2(m, d)
        code, segment = plant.failure_code(d)
        if code == FAIL_NONE and not math.isfinite(power):
            code = FAIL_POWER
        reason = failure_reason(plant, code, segment, d.time)
        ax, ay, az = secondary_accel(d.site_xpos[sim._mj.secondary_site], sim._recorder.secondary_history_m, T)
        if k % p.record_every_periods == 0 or reason is not None:
            if not isinstance(ctrl, VectorController):
                status = self._signals.status
                status[CS.x_ref_m], status[CS.v_ref_m_s], status[CS.a_ref_m_s2] = x_ref, v_ref, a_ref
            record_row(sim._recorder, sim._n_rec, sim._mj, plant.kernel, sim._drives, self._signals, PeriodSample(
                time_s=t, station_m=x_c, speed_m_s=v_c, theta_e_rad=theta, position_reading_m=r.position_m,
                gap_reading_m=r.lev_gap_m, i_mean_a=self._i_mean, v_mean_v=self._v_mean, power_w=power,
                copper_loss_w=loss, feeder_loss_w=self._wayside_w[0], inverter_loss_w=self._wayside_w[1],
                substation_power_w=self._wayside_w[2], braking_resistor_w=self._wayside_w[3], dc_link_v=self._vdc,
                accel_x_m_s2=ax, accel_y_m_s2=ay, accel_z_m_s2=az))
            sim._n_rec += 1
        for _ in range(nsub):
            t += m.opt.timestep  # as MuJoCo advances data.time
        state[LS.time_s] = t
        return reason

    def _terminals(self, db, j: int, omega: float) -> int:
        """Drive ``j``'s :data:`~maglev_mj.drive.faults.TERMINALS` state this period (electrical speed ``omega``)."""
        return terminal_state(db.faults, db.safe_short, db.safe_short_min_omega, omega, gates_blocked.py_func(db),
                              thermal_tripped.py_func(db, j), j, self._t)

    def _off_period(self, terminals: int, r_ohm: float, l_h: float, db, i0: complex, theta: float, omega: float,
                    psi: float, vdc: float, T: float) -> tuple:
        """A period of a drive not switching (the diodes, shorted, or its contactor open), the pole-voltage
        interval into ``_fw_dts[0]``, ``_fw_vs[0]``; ``(i_end, i_mean, e_in, e_loss, e_gap)``."""
        return off_period(terminals, r_ohm, l_h, db.voltage_factor, db.current_factor, i0, theta, omega, psi, vdc, T,
                          self._fw_dts, self._fw_vs, self._fw_memo)[:5]

    def _drives(self, sim, theta: float, omega: float, T: float) -> tuple[float, float]:
        """Every inverter and LSM over the period (the previous command); per-segment currents
        into ``_id_seg``, ``_iq_seg``; returns (power, copper loss) in W."""
        plant, state = sim.plant, sim._state
        dos = sim.drive_of_segment
        psi_d = [0.0] * sim.n_drives
        seg = plant.seg
        for i in range(sim.n_seg):  # back-EMF constant of each drive from the thrust law at its segments' gaps
            psi_d[dos[i]] += seg[SEG.thrust_law_per_pu_n, i]  # lsm_per_unit at the sensed gaps (plant_sense)
        power = loss = 0.0
        db = sim._drives
        applied = db.applied
        for j, (inv, lsm) in enumerate(zip(sim.inverters, sim.lsm)):
            psi = psi_d[j] / (1.5 * WAVENUMBER_PER_M * self._i_ref)
            terminals = self._terminals(db, j, omega)
            if terminals != TERMINALS.switching:  # gates off (the diodes), shorted or open
                i_end, i_avg, e_in, e_loss, e_gap = self._off_period(
                    terminals, lsm.params.resistance_ohm, lsm.params.inductance_h, db, lsm.i_dq, theta, omega, psi,
                    self._vdc * sim.share[j], T)
                lsm.i_dq = complex(i_end)
                intervals = [(float(self._fw_dts[0]), complex(self._fw_vs[0]))]
            else:
                intervals = inv.period(float(applied[APPLIED.v_mag_v, j]), float(applied[APPLIED.angle_rad, j]),
                                       dc_link_v=self._vdc * sim.share[j], period_s=T,
                                       failed_level=self._failed_level)
                res = lsm.step(intervals, theta_e_start=theta, omega_e=omega, psi_wb=psi)
                i_avg, e_in, e_loss, e_gap = res.i_dq_mean, res.energy_in_j, res.copper_loss_j, res.airgap_j
            self._i_mean[j] = i_avg
            db.terminals[j] = terminals
            thermal_update.py_func(db, j, i_avg)
            acc = 0j
            for dt, v in intervals:
                acc += dt * v
            self._v_mean[j] = acc / T
            power += e_in
            loss += e_loss
            state[LS.energy_in_j] += e_in
            state[LS.copper_loss_j] += e_loss
            state[LS.airgap_j] += e_gap
        power /= T
        loss /= T
        i_ref = self._i_ref
        for i in range(sim.n_seg):
            self._id_seg[i] = self._i_mean[dos[i]].real / i_ref
            self._iq_seg[i] = self._i_mean[dos[i]].imag / i_ref
        self._wayside_w = (0.0, 0.0, power, 0.0)  # no feeder, no inverter loss, the supply takes what the drives do
        return power, loss

    def _section_drives(self, sim, position_m: float, theta: float, omega: float, T: float) -> tuple[float, float]:
        """Every wayside inverter and its section over the period (guideway-fixed stator sections,
        :mod:`maglev_mj.drive.sections` in the component classes): switching, the sections' R, L and
        back-EMF, the steps, the losses and the supply; per-segment currents into ``_id_seg``,
        ``_iq_seg``; the wayside powers into ``_wayside_w``; returns (power, section copper loss) in W."""
        db, state, seg = sim._drives, sim._state, sim.plant.seg
        sm = db.stator
        # the guideway kernels as plain Python (their py_func): the same arithmetic, evaluated apart from the compiled loop
        switch_sections, overlap_weights = _stator.switch_sections.py_func, _stator.overlap_weights.py_func
        feeder_ohm, wayside_losses = _stator.feeder_ohm.py_func, _stator.wayside_losses.py_func
        section_dead = _stator.section_dead.py_func
        supply_split = _sections.supply_split.py_func
        nv = int(sm.n_inverters)
        switch_sections(sm, position_m, db.section, db.changed)
        w = db.weights
        overlap_weights(sm, seg[SEG.station_m], db.section, w)
        n_seg = sim.n_seg
        l_sec = float(sm.l_section_h)
        power = loss = gap = feeder = inverter = dc = switching = 0.0
        applied = db.applied
        for j, (inv, lsm) in enumerate(zip(sim.inverters, sim.lsm)):
            if db.changed[j]:  # the switchover: the old section's current dropped, the gates blocked this period
                ij = lsm.i_dq
                switching += 0.75 * l_sec * (ij.real * ij.real + ij.imag * ij.imag)
                lsm.i_dq = 0j
                applied[APPLIED.v_mag_v, j] = 0.0
            if section_dead(sm, j // nv, int(db.section[j]), position_m, self._t):  # a wayside fault: circuit open
                ij = lsm.i_dq
                switching += 0.75 * l_sec * (ij.real * ij.real + ij.imag * ij.imag)
                lsm.i_dq = 0j
                self._i_mean[j] = 0j
                self._v_mean[j] = 0j
                db.terminals[j] = TERMINALS.open
                thermal_update.py_func(db, j, 0j)
                continue
            r_ohm = sm.r_section_ohm + feeder_ohm(sm, j // nv, int(db.section[j]), self._t)
            psi = 0.0
            for i in range(n_seg):
                psi += w[j, i] * seg[SEG.thrust_law_per_pu_n, i]
            psi = psi / (1.5 * WAVENUMBER_PER_M * self._i_ref)
            terminals = self._terminals(db, j, omega)
            if terminals != TERMINALS.switching:
                i_end, i_avg, e_in, e_loss, e_gap = self._off_period(terminals, r_ohm, l_sec, db, lsm.i_dq, theta,
                                                                     omega, psi, self._vdc, T)
                intervals = [(float(self._fw_dts[0]), complex(self._fw_vs[0]))]
            else:
                intervals = inv.period(float(applied[APPLIED.v_mag_v, j]), float(applied[APPLIED.angle_rad, j]),
                                       dc_link_v=self._vdc, period_s=T, failed_level=self._failed_level)
                dts = np.array([dt for dt, _ in intervals] or [0.0])
                vs = np.array([v for _, v in intervals] or [0j], complex)
                i_end, i_avg, e_in, e_loss, e_gap, _ = lsm_step(r_ohm, l_sec, lsm._vfac, lsm.i_dq, theta, omega, psi,
                                                                dts, vs, len(intervals), self._fw_memo)
            lsm.i_dq = complex(i_end)
            self._i_mean[j] = i_avg
            db.terminals[j] = terminals
            thermal_update.py_func(db, j, i_avg)
            acc = 0j
            for dt, v in intervals:
                acc += dt * v
            self._v_mean[j] = acc / T
            e_sec, e_feed, e_inv = wayside_losses(sm, r_ohm, e_loss, T)
            power += e_in
            loss += e_sec
            gap += e_gap
            feeder += e_feed
            inverter += e_inv
            dc += e_in + e_inv
        e_sup, e_reg, e_res, sub_w = supply_split(sm.receptive, dc, T)
        _sections.bus_add.py_func(db, sub_w, self._vdc)
        _substations.relay_period.py_func(sm, db.bus_roll, position_m, sub_w, self._t, T)
        for name, e in (("energy_in_j", power), ("copper_loss_j", loss), ("airgap_j", gap), ("feeder_loss_j", feeder),
                        ("inverter_loss_j", inverter), ("switching_loss_j", switching), ("supply_j", e_sup),
                        ("regenerated_j", e_reg), ("braking_resistor_j", e_res)):
            state[getattr(LS, name)] += e
        i_ref = self._i_ref
        for i in range(n_seg):
            d = q = 0.0
            for j in range(len(sim.lsm)):
                d += w[j, i] * self._i_mean[j].real
                q += w[j, i] * self._i_mean[j].imag
            self._id_seg[i] = d / i_ref
            self._iq_seg[i] = q / i_ref
        self._wayside_w = (feeder / T, inverter / T, sub_w, e_res / T)
        return power / T, loss / T
