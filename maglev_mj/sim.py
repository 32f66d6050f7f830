"""The closed loop: MuJoCo physics, force laws, drive and controller, one PWM period at a time.

One period ``[t_k, t_k + T]`` reads like the physics::

    mj_step1                      positions and velocities at t_k
    plant.sense                   gaps, offsets, speeds per segment (truth)
    sensors.read                  what the controller may see at t_k
    controller.step               -> command for the NEXT period (one-period computation delay)
    inverter.period               the command computed last period, as voltage intervals
    lsm.step                      winding currents integrated exactly over the period
    plant.apply_forces            force laws at the period-mean currents -> xfrc_applied
    mj_step2                      integrate to t_k + T (physics_substeps steps per period)
    recorder                      one row every sim.record_every periods

Drive topology (``lsm.drives``): ``"single"`` is the paper's one inverter feeding every
segment (common id, iq); ``"segment"`` gives each magnet segment's stator section its own
inverter, each the single drive scaled by its share 1/N (R, L, psi and DC link), so that
id can hold pitch and roll as well as heave. With the vehicle level and centred the two
are identical.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Callable, Mapping

import mujoco
import numpy as np

from .channels import DRIVE_FAMILIES, SCALAR, SEGMENT_FAMILIES, WHEEL_FAMILY
from .control.controller import Controller
from .drive.inverter import Inverter
from .drive.lsm import DELTA_VOLTAGE_FACTOR, LSM
from .magnetics import WAVENUMBER_PER_M
from .model import Layout, box_inertia, build_model, secondary_size_m
from .params import STANDARD_GRAVITY_M_S2, Params, load_scenario
from .plant import WHEEL_NAMES, Plant
from .sensing.sensors import Sensors
from .track import Alignment

__all__ = ["Simulation", "run_scenario", "drive_assignment"]

ProgressFn = Callable[[float, float], None]


def drive_assignment(params: Params) -> np.ndarray:
    """(n_seg,) index of the drive feeding each segment, for ``lsm.drives``."""
    n_seg = 2 * params.magnets.segments_per_side
    if params.lsm.drives == "single":
        return np.zeros(n_seg, int)
    return np.arange(n_seg)


def _transmissibility(w: float, wn: float, zeta: float) -> float:
    """|force transmitted / force on a base-excited spring-damper| at frequency w."""
    r = w / wn
    num = complex(1.0, 2 * zeta * r)
    return abs(num / complex(1 - r * r, 2 * zeta * r))


def modal_design_mass(params: Params) -> tuple[float, float, float]:
    """Heave mass (kg), pitch and roll inertia (kg m^2) the vertical loop designs for.

    The primary's own, plus the secondary's scaled by the suspension's transmissibility at
    the gap-loop bandwidth (at 6 Hz over a 1.2 Hz suspension the cabin mostly floats).
    """
    v, s, c = params.vehicle, params.suspension, params.controller
    w = 2 * math.pi * c.gap_bandwidth_hz
    ms = v.secondary_mass_kg
    ip = box_inertia(v.primary_mass_kg, (v.length_m, v.width_m, v.primary_height_m))
    is_ = box_inertia(ms, secondary_size_m(params))
    z = s.damping_ratio
    heave = v.primary_mass_kg + ms * _transmissibility(w, 2 * math.pi * s.vertical_hz, z)
    pitch = ip[1] + is_[1] * _transmissibility(w, 2 * math.pi * s.pitch_hz, z)
    roll = ip[0] + is_[0] * _transmissibility(w, 2 * math.pi * s.roll_hz, z)
    return heave, pitch, roll


class Recorder:
    """Preallocated channel arrays, one row per recorded period."""

    def __init__(self, names: list[str], n_rows: int):
        self.names = names
        self.index = {n: i for i, n in enumerate(names)}
        self.data = np.full((n_rows, len(names)), np.nan)
        self.n = 0

    def row(self) -> np.ndarray:
        r = self.data[self.n]
        self.n += 1
        return r

    def channels(self) -> dict[str, np.ndarray]:
        return {name: self.data[: self.n, i].copy() for i, name in enumerate(self.names)}


class Simulation:
    """One scenario's closed loop, ready to run.

    Args:
        params: the scenario.
        model: a compiled model of it (default: :func:`maglev_mj.model.build_model`).
    """

    def __init__(self, params: Params, *, model: mujoco.MjModel | None = None):
        self.params = params
        self.alignment = Alignment.from_params(params.track)
        self.model = model if model is not None else build_model(params, alignment=self.alignment)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)
        self.plant = Plant(self.model, params, alignment=self.alignment)
        self.layout = lay = Layout.from_params(params)
        n = params.magnets.segments_per_side
        self.n_seg = 2 * n
        self.seg_xy = np.array([(x, y) for y in (lay.array_y_m, -lay.array_y_m) for x in lay.segment_x_m])
        self.drive_of_segment = drive_assignment(params)
        self.n_drives = int(self.drive_of_segment.max()) + 1
        self.share = np.bincount(self.drive_of_segment).astype(float) / self.n_seg
        self.drive_names = (["all"] if self.n_drives == 1 else self.plant.segment_names())
        lsm_p = params.lsm
        self.lsm = [LSM(dataclasses.replace(lsm_p, resistance_ohm=lsm_p.resistance_ohm * s,
                                            inductance_h=lsm_p.inductance_h * s)) for s in self.share]
        self.inverters = [Inverter(params.inverter) for _ in range(self.n_drives)]
        self.period_s = params.pwm_period_s
        self.n_periods = int(round(params.sim.duration_s / self.period_s))
        self.sensors = Sensors(params, n_segments=self.n_seg, n_drives=self.n_drives, n_periods=self.n_periods)
        self.plant.sense(self.data)
        self.controller = Controller(params, drive_of_segment=self.drive_of_segment, segment_xy_m=self.seg_xy,
                                     modal_mass=modal_design_mass(params),
                                     initial_position_m=self.plant.state.centre_station_m)
        self.sensors.origin_m = 0.0
        self.channel_names = self._channel_names()
        # (3, n_seg): (mean, d/dx, d/dy) of a per-segment quantity; gaps -> heave, pitch (nose up), roll (left up)
        self._plane_fit = np.linalg.pinv(np.column_stack([np.ones(self.n_seg), self.seg_xy]))
        self.energy = dict(energy_in_j=0.0, copper_loss_j=0.0, airgap_j=0.0)

    def _channel_names(self) -> list[str]:
        names = list(SCALAR)
        segs = self.plant.segment_names()
        for fam in SEGMENT_FAMILIES:
            names += [f"{fam}/{s}" for s in segs]
        for fam in DRIVE_FAMILIES:
            names += [f"{fam}/{d}" for d in self.drive_names]
        for fam in WHEEL_FAMILY:
            names += [f"{fam}/{w}" for w in WHEEL_NAMES]
        return names

    # ------------------------------------------------------------------ the loop

    def run(self, *, progress: ProgressFn | None = None) -> tuple[dict[str, np.ndarray], bool, str | None]:
        """Run to ``sim.duration_s``; returns (channels, completed, reason).

        A diverging state, a vehicle leaving the guideway or Ctrl-C stop the run early with
        ``completed = False`` and a reason naming what, where and when; what was simulated
        up to then is returned.
        """
        p = self.params
        m, d = self.model, self.data
        plant, ctrl, sensors = self.plant, self.controller, self.sensors
        st = plant.state
        T = self.period_s
        nsub = p.sim.physics_substeps
        every = p.sim.record_every
        nd, ns = self.n_drives, self.n_seg
        dos = self.drive_of_segment
        i_ref = p.lsm.i_ref_a
        vdc = p.inverter.dc_link_v
        share = self.share
        laws_seg = plant.laws
        k_w = WAVENUMBER_PER_M
        rec = Recorder(self.channel_names, self.n_periods // every + 1)
        ix = rec.index
        segs = plant.segment_names()
        ix_lev = [ix[f"lev_gap_m/{s}"] for s in segs]
        ix_lsm = [ix[f"lsm_gap_m/{s}"] for s in segs]
        ix_lat = [ix[f"lateral_m/{s}"] for s in segs]
        ix_sens = [ix[f"lev_gap_sensor_m/{s}"] for s in segs]
        ix_did = [ix[f"drive_id_a/{n}"] for n in self.drive_names]
        ix_diq = [ix[f"drive_iq_a/{n}"] for n in self.drive_names]
        ix_dv = [ix[f"drive_voltage_v/{n}"] for n in self.drive_names]
        ix_wheel = [ix[f"wheel_force_n/{w}"] for w in WHEEL_NAMES]
        weight_check = p.vehicle.mass_kg * STANDARD_GRAVITY_M_S2

        prim, sec = plant.body_id, plant.secondary_id
        sec_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "secondary_accel")
        vel6 = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sec_site, vel6, 0)
        sec_vel_prev = vel6[3:].copy()
        rest_gap = float(st.lev_gap_m.mean())
        sec_z0 = float(d.xpos[sec][2])

        v_mag_prev = np.zeros(nd)
        ang_prev = np.zeros(nd)
        i_mean = np.zeros(nd, complex)
        v_mean = np.zeros(nd, complex)
        id_seg = np.zeros(ns)
        iq_seg = np.zeros(ns)
        power = 0.0
        loss = 0.0
        reason = None
        wall0 = time.perf_counter()
        next_progress = 0.0
        k = 0
        try:
            for k in range(self.n_periods):
                mujoco.mj_step1(m, d)
                plant.sense(d)
                t = d.time
                x_c = st.centre_station_m
                v_c = st.centre_speed_m_s
                theta = k_w * x_c
                omega = k_w * v_c
                lines = [self.lsm[j].line_current_ab(theta) for j in range(nd)]
                r = sensors.read(time_s=t, station_m=x_c, lev_gap_m=st.lev_gap_m, lateral_m=st.lateral_m,
                                 line_current_a=lines, dc_link_v=vdc)
                cmd = ctrl.step(r)

                # the previous command is what the inverters apply over this period
                power = loss = 0.0
                for j in range(nd):
                    segs_j = dos == j
                    th_pu = float(laws_seg.thrust_per_pu_n(st.lsm_gap_m[segs_j], st.lateral_m[segs_j]).sum())
                    psi = th_pu / (1.5 * k_w * i_ref)
                    intervals = self.inverters[j].period(v_mag_prev[j], ang_prev[j], dc_link_v=vdc * share[j],
                                                         period_s=T)
                    res = self.lsm[j].step(intervals, theta_e_start=theta, omega_e=omega, psi_wb=psi)
                    i_mean[j] = res.i_dq_mean
                    v_mean[j] = sum(dt * v for dt, v in intervals) / T
                    power += res.energy_in_j
                    loss += res.copper_loss_j
                    self.energy["energy_in_j"] += res.energy_in_j
                    self.energy["copper_loss_j"] += res.copper_loss_j
                    self.energy["airgap_j"] += res.airgap_j
                power /= T
                loss /= T
                v_mag_prev[:] = cmd.v_mag_v
                ang_prev[:] = cmd.angle_rad
                id_seg[:] = i_mean.real[dos] / i_ref
                iq_seg[:] = i_mean.imag[dos] / i_ref
                plant.apply_forces(d, id_seg, iq_seg)
                mujoco.mj_step2(m, d)
                for _ in range(nsub - 1):
                    mujoco.mj_step1(m, d)
                    plant.sense(d)
                    plant.apply_forces(d, id_seg, iq_seg)
                    mujoco.mj_step2(m, d)

                reason = plant.check(d)
                if reason is None and not math.isfinite(power):
                    reason = f"drive: electrical power not finite at t = {t:.4f} s"
                mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, sec_site, vel6, 0)
                sec_acc_w = (vel6[3:] - sec_vel_prev) / T
                sec_vel_prev[:] = vel6[3:]

                if k % every == 0 or reason is not None:
                    row = rec.row()
                    self._record(row, ix, t, st, ctrl, r, i_mean, v_mean, power, loss, sec_acc_w,
                                 rest_gap, sec_z0, ix_lev, ix_lsm, ix_lat, ix_sens, ix_did, ix_diq, ix_dv,
                                 ix_wheel, weight_check)
                if reason is not None:
                    break
                if progress is not None and t >= next_progress:
                    progress(t, p.sim.duration_s)
                    next_progress = t + 0.1
        except KeyboardInterrupt:
            reason = f"interrupted at t = {d.time:.3f} s"
        self.wall_time_s = time.perf_counter() - wall0
        if progress is not None:
            progress(d.time, p.sim.duration_s)
        return rec.channels(), reason is None, reason

    def _record(self, row, ix, t, st, ctrl, r, i_mean, v_mean, power, loss, sec_acc_w, rest_gap, sec_z0,
                ix_lev, ix_lsm, ix_lat, ix_sens, ix_did, ix_diq, ix_dv, ix_wheel, weight):
        d = self.data
        cs = ctrl.state
        prim, sec = self.plant.body_id, self.plant.secondary_id
        row[ix["time_s"]] = t
        row[ix["station_m"]] = st.centre_station_m
        row[ix["speed_m_s"]] = st.centre_speed_m_s
        row[ix["lev_gap_mean_m"]] = st.lev_gap_m.mean()
        row[ix["lsm_gap_mean_m"]] = st.lsm_gap_m.mean()
        row[ix["secondary_gap_m"]] = rest_gap + (d.xpos[sec][2] - sec_z0)
        row[ix["lateral_mean_m"]] = st.lateral_m.mean()
        # attitude relative to the guideway: rigid-plane fits of the true gaps and offsets
        _, pitch, roll = self._plane_fit @ st.lev_gap_m
        row[ix["pitch_rad"]] = pitch
        row[ix["roll_rad"]] = roll
        row[ix["yaw_rad"]] = (self._plane_fit @ st.lateral_m)[1]
        wf = st.wheel_force_n
        row[ix["levitated"]] = 1.0 if wf[0:4].max() <= 0.0 else 0.0
        smat = d.xmat[sec].reshape(3, 3)
        a_body = smat.T @ sec_acc_w
        row[ix["secondary_accel_x_m_s2"]] = a_body[0]
        row[ix["secondary_accel_y_m_s2"]] = a_body[1]
        row[ix["secondary_accel_z_m_s2"]] = a_body[2]
        row[ix["thrust_n"]] = st.thrust_n
        row[ix["drag_n"]] = st.drag_n
        row[ix["lift_eds_n"]] = st.lift_eds_n
        row[ix["lift_lsm_passive_n"]] = st.lift_lsm_passive_n
        row[ix["lift_lsm_active_n"]] = st.lift_lsm_active_n
        row[ix["lift_total_n"]] = (st.lift_eds_n + st.lift_lsm_passive_n + st.lift_lsm_active_n
                                   + wf[0:4].sum() - wf[4:8].sum())
        row[ix["guidance_n"]] = st.guidance_n
        row[ix["id_a"]] = i_mean.real.mean()
        row[ix["iq_a"]] = i_mean.imag.mean()
        row[ix["current_pu"]] = np.abs(i_mean).max() / self.params.lsm.i_ref_a
        # winding voltage in the rotor frame (period mean, at the period's mid angle)
        fac = 1.0 if self.params.lsm.connection == "y" else abs(DELTA_VOLTAGE_FACTOR)
        v_dq = v_mean * fac
        row[ix["vd_v"]] = (ctrl.v_dq.real).mean()
        row[ix["vq_v"]] = (ctrl.v_dq.imag).mean()
        row[ix["voltage_v"]] = np.abs(v_dq).max()
        row[ix["power_w"]] = power
        row[ix["copper_loss_w"]] = loss
        row[ix["pos_reading_m"]] = r.position_m
        row[ix["pos_est_m"]] = cs.x_hat_m
        row[ix["speed_est_m_s"]] = cs.v_hat_m_s
        err = cs.theta_hat_rad - WAVENUMBER_PER_M * st.centre_station_m
        row[ix["angle_error_rad"]] = math.remainder(err, 2 * math.pi)
        row[ix["lev_gap_est_m"]] = r.lev_gap_m.mean()
        row[ix["pos_ref_m"]] = cs.x_ref_m
        row[ix["speed_ref_m_s"]] = cs.v_ref_m_s
        row[ix["accel_ref_m_s2"]] = cs.a_ref_m_s2
        row[ix["thrust_cmd_n"]] = cs.thrust_cmd_n
        row[ix["iq_cmd_a"]] = ctrl.iq_cmd_a.mean()
        row[ix["id_cmd_a"]] = ctrl.id_cmd_a.mean()
        row[ix["lift_active_cmd_n"]] = cs.lift_active_cmd_n
        for name, b in (("primary", prim), ("secondary", sec)):
            pos, q = d.xpos[b], d.xquat[b]
            row[ix[f"{name}_x_m"]], row[ix[f"{name}_y_m"]], row[ix[f"{name}_z_m"]] = pos
            row[ix[f"{name}_qw"]], row[ix[f"{name}_qx"]], row[ix[f"{name}_qy"]], row[ix[f"{name}_qz"]] = q
        row[ix_lev] = st.lev_gap_m
        row[ix_lsm] = st.lsm_gap_m
        row[ix_lat] = st.lateral_m
        row[ix_sens] = r.lev_gap_m
        row[ix_did] = i_mean.real
        row[ix_diq] = i_mean.imag
        row[ix_dv] = np.abs(v_dq)
        row[ix_wheel] = wf


def run_scenario(path_or_params: str | Path | Params, overrides: Mapping | None = None, *,
                 progress: ProgressFn | None = None):
    """Load (if a path), simulate and summarise a scenario; returns a :class:`~maglev_mj.results.Result`."""
    from .results import Result, summarize

    if isinstance(path_or_params, Params):
        params = path_or_params.replace(dict(overrides)) if overrides else path_or_params
    else:
        params = load_scenario(path_or_params, overrides)
    mode = params.scenario.mode
    if mode != "run":
        from .test_stand import run_test_stand

        return run_test_stand(params, progress=progress)
    sim = Simulation(params)
    channels, completed, reason = sim.run(progress=progress)
    summary = summarize(params, channels, completed=completed, reason=reason, wall_time_s=sim.wall_time_s,
                        extra={"energy": dict(sim.energy)})
    return Result(params=params, channels=channels, summary=summary)
