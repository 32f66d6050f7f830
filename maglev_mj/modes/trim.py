"""Trim: the vehicle in steady motion at one speed, on a straight or an arc, ready to linearise.

The scenario's vehicle, drives, sensors and controller run on a guideway replaced by one
perfect straight (or one arc of radius R, turning left; irregularities off) long enough for the settling. The trip profile is
overridden by a constant-speed reference from t = 0 (``x_ref = s0 + v t``), the vehicle starts at
that speed on its wheels (the observers told the speed; on an arc, several magnet modules each on the
arc at its station, the car body their chord: :func:`module_stations_m`), the vertical loop lifts it, and the
Python reference loop runs until the motion has settled (no velocity varying over the last 0.5 s). Below the vertical loop's engagement speed the vehicle rolls on its start-off
wheels; :attr:`Trim.levitated` says which.

Two assumptions make the period a smooth, deterministic map (documented in the README):

* every sensor noise is zero;
* the position reading is the continuous station instead of the last 18 mm mark passed. Fed a
  reading that changes every period, each position observer corrects at every period with the
  gains placed for one period, a linear observer of the same bandwidth; the quantisation
  itself (a sawtooth error of up to one mark, with the gains switching at each crossing) has no
  derivative and is left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ..control.controller import CS
from ..model import INNER_MODULE_JOINTS, MODULE_JOINTS, chord_inward_m, is_inner_module, module_body, module_pose, \
    module_x_m
from ..params import Params, load_scenario
from ..plant import WHEEL_NAMES
from ..sim import Simulation
from .state import Snapshot, snapshot

__all__ = ["Trim", "TrimError", "trim", "trim_params", "trim_overrides"]

SETTLED_M_S = 1e-4  #: trimmed when no velocity varies by more than this over the last 0.5 s (m/s or rad/s)
_CHUNK_S = 0.25
_SAMPLES = 5  # velocity samples per chunk


class TrimError(RuntimeError):
    """The vehicle did not reach steady motion (the message says why)."""


@dataclass
class Trim:
    """A settled operating point. ``sim`` (Python engine) stands in the state ``base``.

    ``frame_rot`` (3, 3): the guideway frame's t, n, u at the trim station; ``primary_frame_rot``: at the
    primary's (module 0's: on a curve not the middle's with several modules; the state's frame); ``id_seg_pu``,
    ``iq_seg_pu`` (n_seg,): the period-mean segment currents of the last period (pu); ``levitated``:
    no start-off wheel carries load; ``guidance_contact``: a guidance wheel bears on the beam;
    ``residual_m_s``: the largest velocity variation left over the last 0.5 s; ``settle_s``: time run.
    """

    sim: Simulation
    base: Snapshot
    speed_m_s: float
    radius_m: float | None
    station_m: float
    frame_rot: np.ndarray
    primary_frame_rot: np.ndarray
    lev_gap_m: np.ndarray
    id_seg_pu: np.ndarray
    iq_seg_pu: np.ndarray
    levitated: bool
    guidance_contact: bool
    residual_m_s: float
    settle_s: float


def trim_params(scenario: str | Path, *, speed_m_s: float, radius_m: float | None = None,
                max_settle_s: float = 15.0, overrides: dict | None = None) -> Params:
    """The scenario on a straight (or a left arc of ``radius_m``) with noise-free sensors, no faults, and a
    perfect guideway (``track.irregularity`` off: steady motion needs one)."""
    o = dict(overrides or {})
    o.update(trim_overrides(load_scenario(scenario, o), speed_m_s=speed_m_s, radius_m=radius_m,
                            max_settle_s=max_settle_s))
    return load_scenario(scenario, o)


def trim_overrides(probe: Params, *, speed_m_s: float, radius_m: float | None = None,
                   max_settle_s: float = 15.0) -> dict:
    """The overrides :func:`trim_params` lays over the scenario ``probe`` (the straight or arc, the noise off)."""
    length = probe.profile.start_station_m + speed_m_s * (max_settle_s + 2.0) + probe.profile.stop_margin_m + 20.0
    element = {"type": "straight", "length_m": length} if radius_m is None else \
        {"type": "arc", "length_m": length, "radius_m": float(radius_m), "turn": "left"}
    return {"track.elements": [element], "track.allow_curvature_step": True, "track.vertical": [],
            "track.grade": 0.0, "sensors.gap_noise_m": 0.0, "sensors.current_noise_a": 0.0,
            "sensors.dc_link_noise_v": 0.0, "faults.missing_pulse_period_s": 0.0,
            "track.irregularity.enabled": False,
            # the route's stops and speed limits lie on the scenario's line, not on this straight (the urban
            # line's first stop at 900 m, its straight 640 m: refused), and the trim holds a constant speed
            "route.stops": [], "route.speed_limits": [],
            "sim.duration_s": max_settle_s + 1.0}


def module_stations_m(params: Params, centre_station_m: float, kappa_1_m: float) -> np.ndarray:
    """(n_modules,) stations (m) of the magnet modules' centres with the car body's middle at
    ``centre_station_m`` on a curve of constant ``kappa_1_m`` (1/m, > 0 left): the car body is a chord of the
    circle the modules' centres run on (the centreline's, :func:`~maglev_mj.model.chord_inward_m` inside it) and
    each module sits where the perpendicular to the chord at its car-body position ``x_i`` meets that circle,
    ``s_i = s_c + R asin(x_i / R_c)``: the end modules on the chord's ends, the inner ones off it on their slides.
    On a straight ``s_c + x_i``."""
    x = np.asarray(module_x_m(params), float)
    if kappa_1_m == 0.0:
        return centre_station_m + x
    r = 1.0 / abs(kappa_1_m)
    r_c = r - abs(chord_inward_m(params, kappa_1_m))
    return centre_station_m + r * np.arcsin(x / r_c)


def _place_on_arc(sim: Simulation, kappa_1_m: float) -> float:
    """Several magnet modules on a curve: each module in its own pose on the guideway at its station
    (:func:`module_stations_m`), the car body on module 0 turned to the chord from the rear end module to the
    front one, each other module's joints solved for its pose under the car body (an inner module's slide
    takes its offset from the chord). The model's start pose holds the vehicle rigid, straight along module
    0's tangent: on a 25 m arc module 2, 8 m behind, starts 1.45 m off the beam. Returns the station whose
    tangent the primary (module 0) lies along: its own; on a straight, or with one module, nothing is moved
    and the car body's middle's."""
    p, m, d = sim.params, sim.model, sim.data
    s_c = sim.controller.profile.start_station_m
    if p.vehicle.modules == 1 or kappa_1_m == 0.0:
        return s_c  # the start pose's tangent (on a straight every station's)
    stations = module_stations_m(p, s_c, kappa_1_m)
    poses = [module_pose(p, sim.alignment, float(st)) for st in stations]
    free = int(m.jnt_qposadr[0])  # the primary's free joint
    d.qpos[free:free + 3], d.qpos[free + 3:free + 7] = poses[0]
    mujoco.mj_kinematics(m, d)
    chord = poses[0][0] - poses[-1][0]
    local = d.xmat[m.body(module_body(0)).id].reshape(3, 3).T @ chord
    d.qpos[m.joint("susp_yaw").qposadr[0]] = math.atan2(local[1], local[0])
    for i in range(1, p.vehicle.modules):
        kinds = INNER_MODULE_JOINTS if is_inner_module(i, p.vehicle.modules) else MODULE_JOINTS
        adr = np.array([m.joint(f"module_{i}_{k}").qposadr[0] for k in kinds])
        _solve_pose(m, d, m.body(module_body(i)).id, adr, *poses[i])
    mujoco.mj_forward(m, d)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "secondary_accel")
    sim._recorder.secondary_history_m[:] = d.site_xpos[site]  # no step in the car body's recorded acceleration
    return float(stations[0])


def _solve_pose(m, d, body: int, adr: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> None:
    """Set the joints ``adr`` (qpos addresses, hinges and slides) so that ``body`` is at ``pos``, ``quat``:
    Gauss-Newton on MuJoCo's kinematics (least squares where the joints cannot reach it, along the car)."""

    def residual() -> np.ndarray:
        mujoco.mj_kinematics(m, d)
        r = np.empty(6)
        r[:3] = d.xpos[body] - pos
        mujoco.mju_subQuat(r[3:], d.xquat[body], quat)
        return r

    h = 1e-7
    for _ in range(20):
        r = residual()
        if np.abs(r).max() < 1e-12:
            break
        jac = np.empty((6, len(adr)))
        for j, a in enumerate(adr):
            d.qpos[a] += h
            jac[:, j] = (residual() - r) / h
            d.qpos[a] -= h
        d.qpos[adr] -= np.linalg.lstsq(jac, r, rcond=None)[0]
    mujoco.mj_kinematics(m, d)


def _start_at_speed(sim: Simulation, speed_m_s: float, kappa_1_m: float, primary_station_m: float) -> None:
    """Constant-speed reference from t = 0; the vehicle and its observers moving at that speed (the vehicle
    turning as one body about the curve's centre: the primary along its tangent, no joint moving)."""
    c = sim.controller
    s0 = c.profile.start_station_m
    horizon_s = 1e6
    table = np.array([[0.0, s0, speed_m_s, 0.0, 0.0], [horizon_s, s0 + speed_m_s * horizon_s, 0.0, 0.0, 0.0]])
    c.profile_table = table
    c.kernel = c.kernel._replace(profile_table=table)
    for est in (c.angle_estimator, c.motion_estimator):
        est.state[1] = speed_m_s
    c.status[CS.v_filtered_m_s] = speed_m_s
    d = sim.data
    _, rot = sim.alignment.frame(np.array([primary_station_m]))
    d.qvel[:] = 0.0
    d.qvel[0:3] = speed_m_s * rot[0][:, 0]
    d.qvel[5] = speed_m_s * kappa_1_m  # body z: the turn rate on the arc
    sim.sensors.position_reading = lambda station_m, time_s: float(station_m)  # continuous (module docstring)


def _velocities(sim: Simulation) -> np.ndarray:
    """(nv,) the velocities with the primary's translation in the guideway frame at its station."""
    rot = sim.alignment.frame(np.array([float(sim.plant.state.centre_station_m)]))[1][0]
    qv = sim.data.qvel.copy()
    qv[0:3] = rot.T @ qv[0:3]
    return qv


def _bearing(wheel_force_n: np.ndarray, kind: str) -> bool:
    return any(f > 0.0 for name, f in zip(WHEEL_NAMES, wheel_force_n) if name.startswith(kind))


def trim(scenario: str | Path, *, speed_m_s: float, radius_m: float | None = None, min_settle_s: float = 2.0,
         max_settle_s: float = 15.0, overrides: dict | None = None) -> Trim:
    """Run the scenario's vehicle to steady motion at ``speed_m_s`` (m/s) and return the trim.

    Settled: after at least ``min_settle_s``, no velocity (the primary's in the guideway frame)
    varying by more than :data:`SETTLED_M_S` over the last 0.5 s. Raises :class:`TrimError` if the run fails or it has not settled by
    ``max_settle_s``.
    """
    params = trim_params(scenario, speed_m_s=speed_m_s, radius_m=radius_m, max_settle_s=max_settle_s,
                         overrides=overrides)
    sim = Simulation(params, engine="reference")  # the component loop: linearise perturbs it period by period
    kappa = 0.0 if radius_m is None else 1.0 / float(radius_m)
    _start_at_speed(sim, speed_m_s, kappa, _place_on_arc(sim, kappa))
    sub = int(round(_CHUNK_S / _SAMPLES / sim.period_s))
    window: list[np.ndarray] = []
    t, residual = 0.0, math.inf
    while t < max_settle_s - 1e-9:
        for _ in range(_SAMPLES):
            _, reason = sim.advance(sub)
            if reason is not None:
                raise TrimError(f"trim at {speed_m_s:g} m/s: {reason}")
            window = (window + [_velocities(sim)])[-2 * _SAMPLES:]  # the last two chunks
        t = sim.time_s
        residual = float(np.ptp(np.array(window), axis=0).max())
        if t >= min_settle_s and residual < SETTLED_M_S:
            break
    else:
        raise TrimError(f"trim at {speed_m_s:g} m/s: not settled after {max_settle_s:g} s "
                        f"(a velocity still varying by {residual:.2g} m/s or rad/s)")
    station = float(sim.plant.state.centre_station_m)
    rot = sim.alignment.frame(np.array([station]))[1][0]
    primary_rot = rot
    if kappa != 0.0 and sim.params.vehicle.modules > 1:  # module 0 is 4 m ahead of the middle, on its own tangent
        s_primary = sim.alignment.project(sim.data.xpos[sim.plant.body_id])[0]
        primary_rot = sim.alignment.frame(np.array([s_primary]))[1][0]
    st = sim.plant.state
    loop = sim._loop
    return Trim(sim=sim, base=snapshot(sim), speed_m_s=float(speed_m_s), radius_m=radius_m, station_m=station,
                frame_rot=rot, primary_frame_rot=primary_rot, lev_gap_m=st.lev_gap_m.copy(), id_seg_pu=loop._id_seg.copy(),
                iq_seg_pu=loop._iq_seg.copy(), levitated=not _bearing(st.wheel_force_n, "start"),
                guidance_contact=_bearing(st.wheel_force_n, "guid"),
                residual_m_s=residual, settle_s=t)
