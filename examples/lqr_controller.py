"""An LQR vertical loop designed from ``maglev modes``' linearisation, on the sensed gaps only.

    maglev run scenarios/baseline.toml --controller examples/lqr_controller.py:LQRController
    maglev bench --controller builtin --controller lqr=examples/lqr_controller.py:LQRController --out runs/bench

The design (once per vehicle and process, at construction; :func:`design`: 1-3 min, mostly the trim in the
Python loop):

1. **Trim** the scenario's vehicle in steady flight on a straight at ``DESIGN_SPEED_FRACTION`` of its
   top speed (:func:`maglev_mj.modes.trim.trim`: the built-in controller flies it there; faults off).
2. **Linearise** one PWM period of the plant with the trim's segment currents held
   (:func:`maglev_mj.modes.linearise.held_current_map`, central differences): ``A``; and by the same
   differences the response to each modal force of the vertical loop's allocation (heave N, pitch and
   roll N m per magnet module, spread over the drives as the built-in does): ``B``; and the sensed gaps'
   derivative by the positions: ``C``.
3. **Reduce** to the vertical plane: the primary's heave, roll and pitch and every suspension or module
   joint that moves vertically, rolls or pitches (the surge, lateral and yaw couplings dropped; on a
   straight they vanish by symmetry). The discrete period map becomes a continuous model
   ``A_c = (A - I) / T``, ``B_c = B / T`` (an error of order ``|s| T``, 1 % at the 60 Hz observer).
4. **LQR** (python-control ``lqr``) on that model plus an integrator of each modal gap error (the
   offsets of the speed-dependent passive lift), weights by Bryson's rule (:data:`BRYSON`).
5. **Observer**: a Kalman filter (python-control ``lqe``) on the modal gaps fitted to the gap readings
   (the built-in's rigid-plane fit), the sensors' noise as measurement noise, a white modal force as
   process noise; run at the PWM rate by forward Euler.

The controller is the built-in :class:`~maglev_mj.control.VectorController` with its vertical loop's
command replaced once the heave loop engages (its engagement, gap reference ramp and weight preset are
kept, as are the velocity loop, the yaw damper and the current loops, through ``current_command_a``).
It sees the readings only: the linearisation is design data, computed from the parameters, like the
built-in's force laws.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tempfile
from pathlib import Path

import numpy as np

from maglev_mj.control import Command, Readings
from maglev_mj.control.controller import CS, VectorController
from maglev_mj.control.loops import VS_ENGAGED, VS_GREF, VS_PRESET, vertical_slots
from maglev_mj.magnetics import lsm_per_unit
from maglev_mj.params import Params
from maglev_mj.vehicle_design import DriveLayout

#: the design speed, a fraction of the profile's top speed (in flight, clear of the engagement speed)
DESIGN_SPEED_FRACTION = 0.8
#: Bryson's rule: the largest acceptable modal gap error (m for heave, rad for pitch and roll), modal rate,
#: integral, and modal force (N, N m) -- per magnet module
BRYSON = {"heave_m": 0.001, "angle_rad": 0.0003, "rate": 0.02, "integral": 1e-4, "force_n": 3000.0,
          "moment_n_m": 3000.0}
# the integral's 0.1 mm s puts the integrators' poles at -12 to -14 1/s, about the built-in's w/4: the thrust's
# pitch moment and a curve's roll moment are steps to take up within the transition (at 1 mm s: -1 1/s); the
# angles' 0.3 mrad (0.3 mm at the arrays' ends) triples the roll stiffness of a 1 mrad design (4e6 N m/rad),
# with which the baseline rolled 10 mm into the curve, onto the limiting wheels
#: the observer's process noise, modal force (N or N m) r.m.s. density: about the irregular guideway's
PROCESS_FORCE_N = 2000.0

_DESIGNS: dict[str, "Design"] = {}


@dataclasses.dataclass(frozen=True)
class Design:
    """The LQR design: ``k`` (nm, 2 ns + nm) state feedback on [x (2 ns), modal-error integrals (nm)];
    ``l`` (2 ns, nm) observer gain; ``a`` (2 ns, 2 ns), ``b`` (2 ns, nm), ``c`` (nm, 2 ns) the continuous
    reduced model (x: the selected positions then velocities, m or rad; u: modal forces N, N m; y: modal
    gaps m, rad); ``speed_m_s`` the trim's; ``poles`` the closed loop's (1/s)."""

    k: np.ndarray
    l: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    speed_m_s: float
    poles: np.ndarray


def _design_key(params: Params) -> str:
    d = params.to_dict()
    keep = ("vehicle", "magnets", "lsm", "inverter", "suspension", "wheels", "sensors", "controller")
    return json.dumps({k: d.get(k) for k in keep}, sort_keys=True, default=str)


def _without_faults(params: Params) -> Params:
    """``params`` with every timed fault off (the trim must fly undisturbed)."""
    f = params.faults
    off = {f"faults.{fl.name}": 0.0 for fl in dataclasses.fields(f)
           if fl.name.endswith("_s") and isinstance(getattr(f, fl.name), float) and getattr(f, fl.name) > 0}
    return params.replace(off, source=f"{params.source} (faults off for the LQR design)") if off else params


def _vertical_dofs(model) -> list[int]:
    """The dofs of the vertical plane: the free joint's heave, roll, pitch (2, 3, 4), and every joint named
    for a vertical, roll or pitch motion."""
    import mujoco

    dofs = [2, 3, 4]
    for j in range(1, model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or ""
        if any(w in name for w in ("vertical", "roll", "pitch")):
            dofs.append(int(model.jnt_dofadr[j]))
    return dofs


@dataclasses.dataclass(frozen=True)
class LinearModel:
    """The vertical plane's continuous model at the trim: ``a`` (2 ns, 2 ns), ``b`` (2 ns, nm), ``c``
    (nm, 2 ns) (module docstring), the sensors' modal fit ``m_pinv`` (nm, n_seg), ``speed_m_s``."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    m_pinv: np.ndarray
    speed_m_s: float


def linear_model(params: Params) -> LinearModel:
    """Trim ``params``' vehicle, linearise the held-current period map and reduce it (module docstring)."""
    from maglev_mj.modes.linearise import held_current_map, held_current_period, jacobian
    from maglev_mj.modes.state import StateMap, restore
    from maglev_mj.modes.trim import trim
    from maglev_mj.results import write_scenario_toml

    speed = DESIGN_SPEED_FRACTION * params.profile.v_max_m_s
    with tempfile.TemporaryDirectory() as tmp:
        path = write_scenario_toml(_without_faults(params), Path(tmp) / "design.toml")
        tr = trim(path, speed_m_s=speed)
    sim, T = tr.sim, tr.sim.period_s
    smap = StateMap(sim, frame_rot=tr.primary_frame_rot, mechanical_only=True)
    restore(sim, tr.base)
    x0 = smap.read(sim, tr.base)
    h = smap.scales()
    a_full = jacobian(held_current_map(tr, smap), x0, h, difference=smap.difference)
    ctl = sim.controller  # the built-in's modal fit and allocation (design data)
    m_pinv, alloc = ctl.vertical.m_pinv, ctl.vertical.alloc
    lay = DriveLayout.from_params(params)
    share, dos = lay.drive_share, lay.drive_of_segment
    gaps0 = sim.plant.state.lev_gap_m.copy()
    g3 = params.magnets.gap_sum_m - np.array([gaps0[dos == k].mean() for k in range(lay.n_drives)])
    la_pu = np.array([lsm_per_unit(ctl.laws_c, g, 0.0)[1] for g in g3]) * share  # drive lift per pu id, N
    nm = m_pinv.shape[0]
    pos, vel = smap.blocks["mech_pos"], smap.blocks["mech_vel"]

    def held(x, id_seg):
        smap.write(sim, tr.base, x)
        held_current_period(sim, id_seg, tr.iq_seg_pu)
        return smap.read(sim, tr.base)

    step_n = 100.0  # modal force step, N or N m: 1e-3 of the weight, linear to 1e-6
    b_full = np.empty((smap.n, nm))
    for j in range(nm):
        d_id = (alloc[:, j] / la_pu)[dos] * step_n
        b_full[:, j] = smap.difference(held(x0, tr.id_seg_pu + d_id), held(x0, tr.id_seg_pu - d_id)) / (2 * step_n)
    c_gap = np.zeros((len(gaps0), sim.model.nv))
    for i in range(sim.model.nv):
        out = []
        for sign in (1.0, -1.0):
            x = x0.copy()
            x[pos.start + i] += sign * h[pos.start + i]
            smap.write(sim, tr.base, x)
            out.append(sim.plant.sense(sim.data).lev_gap_m.copy())
        c_gap[:, i] = (out[0] - out[1]) / (2 * h[pos.start + i])
    restore(sim, tr.base)
    dofs = _vertical_dofs(sim.model)
    sel = [pos.start + d for d in dofs] + [vel.start + d for d in dofs]
    ns = len(dofs)
    return LinearModel(a=(a_full[np.ix_(sel, sel)] - np.eye(2 * ns)) / T, b=b_full[sel] / T,
                       c=np.hstack([m_pinv @ c_gap[:, dofs], np.zeros((nm, ns))]), m_pinv=m_pinv, speed_m_s=speed)


def gains(lin: LinearModel, params: Params) -> Design:
    """The LQR with integral action (Bryson's rule) and the Kalman observer of ``lin``."""
    import control

    a, b, c = lin.a, lin.b, lin.c
    nm, n = c.shape
    ns = n // 2
    is_heave = np.arange(nm) % 3 == 0
    q_y = np.where(is_heave, BRYSON["heave_m"], BRYSON["angle_rad"]) ** -2.0
    c_rate = np.hstack([np.zeros((nm, ns)), c[:, :ns]])  # modal rates from the velocities
    a_aug = np.block([[a, np.zeros((n, nm))], [c, np.zeros((nm, nm))]])
    b_aug = np.vstack([b, np.zeros((nm, nm))])
    q = np.zeros((n + nm, n + nm))
    q[:n, :n] = c.T @ np.diag(q_y) @ c + c_rate.T @ np.diag(np.full(nm, BRYSON["rate"] ** -2.0)) @ c_rate
    q[:n, :n] += 1e-6 * np.eye(n)  # the unmeasured suspension states: a little, for a unique solution
    q[n:, n:] = np.eye(nm) * BRYSON["integral"] ** -2.0
    q = 0.5 * (q + q.T)
    r = np.diag(np.where(is_heave, BRYSON["force_n"], BRYSON["moment_n_m"]) ** -2.0)
    k, _, poles = control.lqr(a_aug, b_aug, q, r)
    # Kalman filter: white modal forces in, the gap sensors' noise through the modal fit out
    noise = max(params.sensors.gap_noise_m, 1e-5) ** 2 * (lin.m_pinv @ lin.m_pinv.T)
    l, _, _ = control.lqe(a, b, c, np.eye(nm) * PROCESS_FORCE_N ** 2, 0.5 * (noise + noise.T))
    return Design(k=np.asarray(k), l=np.asarray(l), a=a, b=b, c=c, speed_m_s=lin.speed_m_s, poles=np.asarray(poles))


def design(params: Params) -> Design:
    """The LQR and observer for ``params``' vehicle (cached per vehicle in this process)."""
    key = _design_key(params)
    if key not in _DESIGNS:
        _DESIGNS[key] = gains(linear_model(params), params)
    return _DESIGNS[key]


class LQRController(VectorController):
    """The built-in controller with an LQR + Kalman observer vertical loop (module docstring)."""

    def __init__(self, params: Params):
        self.design = design(params)
        super().__init__(params)

    def reset(self, params: Params) -> None:
        super().reset(params)
        d = self.design
        self._n_states = d.a.shape[0]
        self._x = np.zeros(self._n_states)  # observer: deviation from the trim (the reference gap)
        self._integral = np.zeros(d.c.shape[0])
        self._active = False
        self._share = self.vertical.drive_share
        self._dos = self.drive_of_segment
        self._gap_sum = params.magnets.gap_sum_m
        self._nm = nm = d.c.shape[0]
        self._segs = [np.flatnonzero(self._dos == k) for k in range(len(self._share))]
        # the observer per period (forward Euler): x <- phi x + gamma u + ell y; u = -k_x x - k_i integral
        T, n = self.period_s, self._n_states
        self._phi = np.eye(n) + T * (d.a - d.l @ d.c)
        self._gamma, self._ell = T * d.b, T * d.l
        self._k_x, self._k_i = d.k[:, :n], d.k[:, n:]
        self._gaps_of_modes = np.linalg.pinv(self.vertical.m_pinv)  # (n_seg, nm): gaps from modal coordinates
        self._last_slot = vertical_slots(nm // 3)["last"]  # the built-in's last modal command in its state

    def step(self, r: Readings) -> Command:
        st = self.vertical.state
        if st[VS_ENGAGED] < 0.5:  # on the wheels or lifting: the built-in's own loops
            self._active = False
            self.current_command_a[:] = complex(math.nan, math.nan)
            return super().step(r)
        d, T = self.design, self.period_s
        gaps = np.asarray(r.lev_gap_m, float).copy()
        bad = ~((gaps > 0.0) & (gaps < self._gap_sum))  # a dead sensor: the observer's estimate of its gap
        if bad.any():
            gaps[bad] = (self._gaps_of_modes @ (d.c @ self._x + self._q_ref(st)))[bad]
        y = self.vertical.m_pinv @ gaps - self._q_ref(st)
        if not self._active:  # engaged now: the observer starts at the measurement, at rest, and the
            # integrals where the LQR's modal command equals the built-in's last one (a bumpless transfer:
            # its pitch and roll loops have been working since 80 % of the passive lift)
            self._x[:] = np.linalg.lstsq(d.c, y, rcond=None)[0]
            last = st[self._last_slot:self._last_slot + self._nm]
            self._integral[:] = np.linalg.solve(self._k_i, -(last + self._k_x @ self._x))
            self._active = True
        self._integral += T * y
        u = -(self._k_x @ self._x + self._k_i @ self._integral)
        self._x = self._phi @ self._x + self._gamma @ u + self._ell @ y
        lift = st[VS_PRESET] * self._share + self.vertical.alloc @ u  # per drive, N
        # thrust from the built-in's velocity loop and yaw damper (last period's commands), per drive
        g1_mean = float(np.mean(gaps))
        th_total = lsm_per_unit(self.laws_c, self._gap_sum - g1_mean, 0.0)[0]
        iq_pu = self.status[CS.thrust_cmd_n] / th_total
        yaw = self.status[CS.yaw_moment_cmd_n_m]
        for k in range(len(lift)):
            g3 = self._gap_sum - float(np.mean(gaps[self._segs[k]]))
            th_k, la_k = lsm_per_unit(self.laws_c, g3, 0.0)
            id_pu = lift[k] / (la_k * self._share[k])
            iq_k = iq_pu + yaw * self.yaw_alloc[k] / (th_k * self._share[k])
            self.current_command_a[k] = complex(id_pu, iq_k) * self.i_ref_a
        return super().step(r)

    def _q_ref(self, st: np.ndarray) -> np.ndarray:
        """The modal reference: heave at the gap reference, pitch and roll level, per module."""
        q = np.zeros(self._nm)
        q[0::3] = st[VS_GREF]
        return q
