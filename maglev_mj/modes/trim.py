"""Trim: the vehicle in steady motion at one speed, on a straight or an arc, ready to linearise.

The scenario's vehicle, drives, sensors and controller run on a guideway replaced by one
perfect straight (or one arc of radius R, turning left; irregularities off) long enough for the settling. The trip profile is
overridden by a constant-speed reference from t = 0 (``x_ref = s0 + v t``), the vehicle starts at
that speed on its wheels (the observers told the speed), the vertical loop lifts it, and the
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

import numpy as np

from ..control.controller import CS
from ..params import Params, load_scenario
from ..plant import WHEEL_NAMES
from ..sim import Simulation
from .state import Snapshot, snapshot

__all__ = ["Trim", "TrimError", "trim", "trim_params"]

SETTLED_M_S = 1e-4  #: trimmed when no velocity varies by more than this over the last 0.5 s (m/s or rad/s)
_CHUNK_S = 0.25
_SAMPLES = 5  # velocity samples per chunk


class TrimError(RuntimeError):
    """The vehicle did not reach steady motion (the message says why)."""


@dataclass
class Trim:
    """A settled operating point. ``sim`` (Python engine) stands in the state ``base``.

    ``frame_rot`` (3, 3): the guideway frame's t, n, u at the trim station; ``id_seg_pu``,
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
    probe = load_scenario(scenario, o)
    length = probe.profile.start_station_m + speed_m_s * (max_settle_s + 2.0) + probe.profile.stop_margin_m + 20.0
    element = {"type": "straight", "length_m": length} if radius_m is None else \
        {"type": "arc", "length_m": length, "radius_m": float(radius_m), "turn": "left"}
    o.update({"track.elements": [element], "track.allow_curvature_step": True, "track.vertical": [],
              "track.grade": 0.0, "sensors.gap_noise_m": 0.0, "sensors.current_noise_a": 0.0,
              "sensors.dc_link_noise_v": 0.0, "faults.missing_pulse_period_s": 0.0,
              "track.irregularity.enabled": False,
              "sim.duration_s": max_settle_s + 1.0})
    return load_scenario(scenario, o)


def _start_at_speed(sim: Simulation, speed_m_s: float, kappa_1_m: float) -> None:
    """Constant-speed reference from t = 0; the vehicle and its observers moving at that speed."""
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
    _, rot = sim.alignment.frame(np.array([s0]))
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
    sim = Simulation(params, engine="python")
    kappa = 0.0 if radius_m is None else 1.0 / float(radius_m)
    _start_at_speed(sim, speed_m_s, kappa)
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
    st = sim.plant.state
    loop = sim._loop
    return Trim(sim=sim, base=snapshot(sim), speed_m_s=float(speed_m_s), radius_m=radius_m, station_m=station,
                frame_rot=rot, lev_gap_m=st.lev_gap_m.copy(), id_seg_pu=loop._id_seg.copy(),
                iq_seg_pu=loop._iq_seg.copy(), levitated=not _bearing(st.wheel_force_n, "start"),
                guidance_contact=_bearing(st.wheel_force_n, "guid"),
                residual_m_s=residual, settle_s=t)
