"""Vehicle-guideway interaction: gaps per magnet segment, magnetic and wheel forces.

Every physics step (between ``mj_step1`` and ``mj_step2``) :meth:`Plant.apply` reads the
primary body's pose and velocity, projects the magnet-segment and wheel sites onto the
analytic alignment (:mod:`maglev_mj.track`), evaluates the force laws
(:mod:`maglev_mj.magnetics`) per segment from the gaps that segment really sees, adds the
wheel contact forces, and writes the resulting wrench about the primary's centre of mass
into ``data.xfrc_applied``. Currents come in as per-unit inputs: this module knows nothing
of the controller.

Each force acts along the guideway's local axes (t, n, u) at the segment's own station:
EDS lift and drag at the levitation array, LSM thrust, lift and guidance at the propulsion
array. The arrays are rigidly stacked, so ``lsm_gap = gap_sum - lev_gap`` per segment.

Wheels are compliant unilateral spring-dampers against the analytic guideway surfaces
("a high spring rate"), frictionless (rolling, no spurious drag):

* start-off wheels push UP when the wheel site is below the (shimmed) running face;
* vertical limiting wheels push DOWN once the vehicle has risen ``vertical_travel_m``
  above its unshimmed rest;
* guidance wheels push the vehicle back once the arrays have moved ``guidance_travel_m``
  sideways (the left wheels bear on the beam's left face when the vehicle moves right).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from .magnetics import WAVENUMBER_PER_M, ForceLaws
from .model import BEAM_HALF_WIDTH_M, ENDS, SIDES, Layout
from .params import Params
from .track import Alignment

WHEEL_KINDS = ("start_off", "vertical_limit", "guidance")
WHEEL_NAMES = tuple(f"{kind}_{side}_{end}" for kind in WHEEL_KINDS for side in SIDES for end in ENDS)


@dataclass
class PlantState:
    """What the plant computed in the last step (arrays owned by the plant, updated in place).

    Per segment (``n_seg = 2 * segments_per_side``, left side first, front first):
    ``lev_gap_m``, ``lsm_gap_m``, ``lateral_m`` (d, positive left), ``speed_m_s`` along the track,
    ``station_m``. Totals (N): ``thrust_n`` (forward), ``drag_n`` (EDS drag magnitude),
    ``lift_eds_n``, ``lift_lsm_passive_n``, ``lift_lsm_active_n`` (up), ``guidance_n``
    (lateral, positive left), ``thrust_per_pu_n`` (the thrust 1 pu iq would give now).
    ``wheel_force_n``: magnitude per wheel in :data:`WHEEL_NAMES` order (>= 0).
    ``wrench``: the force (3) and torque about the CoM (3) applied, world frame.
    """

    lev_gap_m: np.ndarray
    lsm_gap_m: np.ndarray
    lateral_m: np.ndarray
    speed_m_s: np.ndarray
    station_m: np.ndarray
    wheel_force_n: np.ndarray
    wrench: np.ndarray
    thrust_n: float = 0.0
    drag_n: float = 0.0
    lift_eds_n: float = 0.0
    lift_lsm_passive_n: float = 0.0
    lift_lsm_active_n: float = 0.0
    guidance_n: float = 0.0
    thrust_per_pu_n: float = 0.0
    centre_station_m: float = 0.0
    centre_speed_m_s: float = 0.0


class Plant:
    """Magnetic and wheel forces on the primary body, from the gaps each segment sees.

    Args:
        model: the compiled scene (:func:`maglev_mj.model.build_model`).
        params: the parameter set the model was built from.
        alignment: the guideway alignment (default: from ``params.track``).
    """

    def __init__(self, model: mujoco.MjModel, params: Params, *, alignment: Alignment | None = None):
        self.model = model
        self.params = params
        self.alignment = alignment or Alignment.from_params(params.track)
        self.layout = lay = Layout.from_params(params)
        n = params.magnets.segments_per_side
        self.n_seg = 2 * n
        self.laws_total = ForceLaws()
        self.laws = self.laws_total.scaled(1.0 / self.n_seg)
        self.gap_sum_m = params.magnets.gap_sum_m

        def sid(name):
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)

        self.body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "primary")
        self.secondary_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "secondary")
        self.lev_sites = np.array([sid(f"lev_{s}_{i}") for s in SIDES for i in range(n)])
        self.lsm_sites = np.array([sid(f"lsm_{s}_{i}") for s in SIDES for i in range(n)])
        self.wheel_sites = np.array([sid(f"wheel_{s}_{e}") for s in SIDES for e in ENDS])
        self.guide_sites = np.array([sid(f"guide_{s}_{e}") for s in SIDES for e in ENDS])
        self.proj_sites = np.concatenate([self.lev_sites, self.wheel_sites, self.guide_sites])
        if np.any(self.proj_sites < 0):
            raise ValueError("model lacks magnet or wheel sites; build it with maglev_mj.model.build_model")
        self.array_y = np.array([lay.array_y_m] * n + [-lay.array_y_m] * n)
        self.side_sign4 = np.array([1.0, 1.0, -1.0, -1.0])  # wheel order: left front, left rear, right ...

        w = params.wheels
        m_share = params.vehicle.mass_kg / 4  # each wheel set of four carries a quarter of the vehicle
        self.k_start, self.k_guide = w.start_off_stiffness_n_m, w.guidance_stiffness_n_m
        self.c_start = 2 * w.damping_ratio * math.sqrt(self.k_start * m_share)
        self.c_guide = 2 * w.damping_ratio * math.sqrt(self.k_guide * m_share)
        self.running_face_m = lay.running_face_m + w.shim_m
        self.upstop_m = lay.upstop_face_m
        self.guide_face_m = BEAM_HALF_WIDTH_M

        self.state = PlantState(
            lev_gap_m=np.zeros(self.n_seg), lsm_gap_m=np.zeros(self.n_seg), lateral_m=np.zeros(self.n_seg),
            speed_m_s=np.zeros(self.n_seg), station_m=np.zeros(self.n_seg),
            wheel_force_n=np.zeros(len(WHEEL_NAMES)), wrench=np.zeros(6))

    # ------------------------------------------------------------------ one step

    def apply(self, data: mujoco.MjData, id_pu, iq_pu) -> PlantState:
        """Compute every force for the current state and write ``data.xfrc_applied``.

        Call after ``mj_step1`` (positions and velocities current) and before ``mj_step2``.
        ``id_pu``, ``iq_pu``: LSM winding currents per unit of ``lsm.i_ref_a``, held over the
        step; scalars (one drive) or (n_seg,) arrays (the current each segment's drive carries).
        """
        self.sense(data)
        return self.apply_forces(data, id_pu, iq_pu)

    def sense(self, data: mujoco.MjData) -> PlantState:
        """Update the geometry: gaps, lateral offsets, speeds and stations per segment (truth)."""
        st = self.state
        b = self.body_id
        pts = data.site_xpos[self.proj_sites]
        s, lat, vert = self.alignment.project(pts)
        _, frames = self.alignment.frame(s)  # (k, 3, 3), columns t, n, u
        tang, norm, up = frames[:, :, 0], frames[:, :, 1], frames[:, :, 2]

        xmat = data.xmat[b].reshape(3, 3)
        omega = xmat @ data.qvel[3:6]  # free joint: angular velocity in the body frame
        vel = data.qvel[0:3] + np.cross(omega, pts - data.xpos[b])
        v_t = np.einsum("ij,ij->i", vel, tang)
        v_n = np.einsum("ij,ij->i", vel, norm)
        v_u = np.einsum("ij,ij->i", vel, up)

        ns = self.n_seg
        g1 = vert[:ns]
        st.lev_gap_m[:] = g1
        st.lsm_gap_m[:] = self.gap_sum_m - g1
        st.lateral_m[:] = lat[:ns] - self.array_y
        st.speed_m_s[:] = v_t[:ns]
        st.station_m[:] = s[:ns]
        st.centre_station_m = float(s[:ns].mean())
        st.centre_speed_m_s = float(v_t[:ns].mean())
        self._geom = (pts, lat, vert, tang, norm, up, v_n, v_u)
        return st

    def apply_forces(self, data: mujoco.MjData, id_pu, iq_pu) -> PlantState:
        """Forces from the geometry of the last :meth:`sense`, written to ``data.xfrc_applied``."""
        st = self.state
        b = self.body_id
        pts, lat, vert, tang, norm, up, v_n, v_u = self._geom
        com = data.xipos[b]
        ns = self.n_seg
        g1, g3, d, v = st.lev_gap_m, st.lsm_gap_m, st.lateral_m, st.speed_m_s

        laws = self.laws
        f_lift_eds = laws.eds_lift_n(g1, v)
        f_drag = laws.eds_drag_n(g1, v)
        th_pu = laws.thrust_per_pu_n(g3, d)
        f_thrust = th_pu * iq_pu
        f_lp = laws.lift_lsm_passive_n(g3, d)
        f_la = laws.lift_lsm_active_per_pu_n(g3, d) * id_pu
        f_guid = laws.guidance_passive_n(g3, d) + laws.guidance_active_per_pu_n(g3, d) * id_pu

        t_s, n_s, u_s = tang[:ns], norm[:ns], up[:ns]
        f_lev = (-np.sign(v) * f_drag)[:, None] * t_s + f_lift_eds[:, None] * u_s
        f_lsm = f_thrust[:, None] * t_s + (f_lp + f_la)[:, None] * u_s + f_guid[:, None] * n_s

        # wheels ------------------------------------------------------------
        wv = vert[ns:ns + 4]
        wvel = v_u[ns:ns + 4]
        pen_start = self.running_face_m - wv
        f_start = np.where(pen_start > 0, np.maximum(self.k_start * pen_start - self.c_start * wvel, 0.0), 0.0)
        pen_up = wv - self.upstop_m
        f_up = np.where(pen_up > 0, np.maximum(self.k_guide * pen_up + self.c_guide * wvel, 0.0), 0.0)
        glat = lat[ns + 4:] * self.side_sign4  # distance outward from the centreline
        gvel = v_n[ns + 4:] * self.side_sign4
        pen_guide = self.guide_face_m - glat
        f_gd = np.where(pen_guide > 0, np.maximum(self.k_guide * pen_guide - self.c_guide * gvel, 0.0), 0.0)
        st.wheel_force_n[0:4], st.wheel_force_n[4:8], st.wheel_force_n[8:12] = f_start, f_up, f_gd

        f_wheel_v = (f_start - f_up)[:, None] * up[ns:ns + 4]
        f_wheel_g = (f_gd * self.side_sign4)[:, None] * norm[ns + 4:]

        # wrench about the CoM --------------------------------------------
        lsm_pts = data.site_xpos[self.lsm_sites]
        forces = np.concatenate([f_lev, f_lsm, f_wheel_v, f_wheel_g])
        points = np.concatenate([pts[:ns], lsm_pts, pts[ns:]])
        force = forces.sum(axis=0)
        torque = np.cross(points - com, forces).sum(axis=0)
        st.wrench[:3], st.wrench[3:] = force, torque
        data.xfrc_applied[b, :3] = force
        data.xfrc_applied[b, 3:] = torque

        st.thrust_n = float(f_thrust.sum())
        st.drag_n = float(f_drag.sum())
        st.lift_eds_n = float(f_lift_eds.sum())
        st.lift_lsm_passive_n = float(f_lp.sum())
        st.lift_lsm_active_n = float(f_la.sum())
        st.guidance_n = float(f_guid.sum())
        st.thrust_per_pu_n = float(th_pu.sum())
        return st

    # ------------------------------------------------------------------ helpers

    def electrical_angle_rad(self) -> float:
        """True electrical angle theta_e = k x of the arrays, x the mean segment station (rad)."""
        return WAVENUMBER_PER_M * self.state.centre_station_m

    def flux_linkage_wb(self) -> float:
        """PM flux linkage psi (Wb) from the thrust law by power balance (physics.md)."""
        return self.state.thrust_per_pu_n / (1.5 * WAVENUMBER_PER_M * self.params.lsm.i_ref_a)

    def check(self, data: mujoco.MjData) -> str | None:
        """A reason to stop if the state has diverged or left the guideway, else None."""
        st = self.state
        t = data.time
        if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
            return f"state is not finite at t = {t:.4f} s"
        names = self.segment_names()
        i = int(np.argmin(st.lev_gap_m))
        if st.lev_gap_m[i] < 0.0:
            return (f"segment {names[i]}: levitation gap {st.lev_gap_m[i] * 1e3:.1f} mm < 0 at t = {t:.4f} s "
                    "(array struck the ladder track)")
        i = int(np.argmin(st.lsm_gap_m))
        if st.lsm_gap_m[i] < 0.0:
            return (f"segment {names[i]}: LSM gap {st.lsm_gap_m[i] * 1e3:.1f} mm < 0 at t = {t:.4f} s "
                    "(array struck the LSM stator)")
        i = int(np.argmax(np.abs(st.lateral_m)))
        limit = 3.0 * self.params.wheels.guidance_travel_m
        if abs(st.lateral_m[i]) > limit:
            return (f"segment {names[i]}: lateral displacement {st.lateral_m[i] * 1e3:.1f} mm beyond "
                    f"{limit * 1e3:.0f} mm at t = {t:.4f} s (vehicle left the guideway)")
        s = st.centre_station_m
        half = self.params.vehicle.length_m / 2
        if s < half - 1.0 or s > self.alignment.length_m - half + 1.0:
            return f"primary: station {s:.2f} m beyond the guideway (0 to {self.alignment.length_m:g} m) at t = {t:.4f} s"
        return None

    def segment_names(self) -> list[str]:
        return [f"{s}_{i}" for s in SIDES for i in range(self.params.magnets.segments_per_side)]
