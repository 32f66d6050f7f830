"""The MuJoCo model of the vehicle on its guideway, built for a parameter set via MjSpec.

``models/scene.xml`` includes ``models/vehicle.xml`` and holds the structure, classes and
materials; this module writes every scenario-dependent value (masses, inertias, suspension
springs, magnet-segment and wheel sites, the start pose, the guideway geometry along the
alignment) through :class:`mujoco.MjSpec`.

Vertical layout in the guideway frame (heights above the ladder track surface, the datum)::

    LSM stator face        gap_sum + stack        (faces down)
      g3
    propulsion array top   g1 + stack
    levitation array       g1 .. g1 + lev height
      g1
    ladder track surface   0
    start-off running face RUNNING_FACE_M (shim raises the wheel by shim_m)

Every geom is visual; forces come from :mod:`maglev_mj.plant`.

The kinematic tree. ``vehicle.modules = 1`` (the test vehicle)::

    primary (free joint; arrays, wheels)
      secondary (susp_vertical, susp_lateral, susp_roll, susp_pitch)

``vehicle.modules = N > 1`` (the full-size vehicle: N magnet modules under one car body)::

    primary = module 0, the front one (free joint; its arrays and wheels, sites ``m0_*``)
      secondary, the car body (susp_vertical, susp_lateral, susp_roll, susp_pitch, susp_yaw:
                  the car on module 0)
        module_<i>, i = 1 .. N-1 (module_<i>_vertical, _lateral, _roll, _pitch, _yaw: module i
                  under the car; its arrays and wheels, sites ``m<i>_*``; the modules between
                  the end ones have their lateral joint, a slide, last)

Every module is thus free to heave, sway, roll, pitch and yaw against the car body (module 0
through the car body's own joints, the others through theirs), each through one N-th of the
secondary suspension in bounce and roll; in sway the two end modules carry the car body, and
the modules between them hang on a soft slide (:func:`inner_module_lateral_constants`), so
that in a curve they follow the guideway outside the car's chord. Longitudinally they are
rigid with the car (the traction rods). With N = 1 the tree, the names and every number are
the test vehicle's, unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from .params import STANDARD_GRAVITY_M_S2, Params
from .resources import scene_xml
from .track import Alignment

LEV_ARRAY_HEIGHT_M = 0.05  # one row of 50 mm square NdFeB magnets (paper Table 1)
LSM_ARRAY_HEIGHT_M = 0.05  # propulsion Halbach array, same 50 mm magnets
ARRAY_WIDTH_M = 0.10  # two magnets wide
RUNNING_FACE_M = -0.10  # start-off wheels run on the beam's shoulders 100 mm below the ladder track
BEAM_HALF_WIDTH_M = 0.50  # guideway beam: the guidance wheels roll on its side faces
BEAM_DEPTH_M = 0.9  # beam depth below the datum (visual)
WHEEL_LATERAL_M = 0.65  # start-off / vertical limiting wheels, between beam face and arrays
STATOR_HEIGHT_M = 0.12  # LSM stator iron + coils (visual)

SIDES = ("left", "right")
ENDS = ("front", "rear")
MODULE_JOINTS = ("vertical", "lateral", "roll", "pitch", "yaw")  # a module's joints under the car (N > 1)
#: an inner module's (0 < i < N-1): the slide last, below the springs, so the car body's support stays under it
INNER_MODULE_JOINTS = ("vertical", "roll", "pitch", "yaw", "lateral")


def module_prefix(i: int, n_modules: int) -> str:
    """Site and name prefix of module ``i``: none for the one-module test vehicle, else ``m<i>_``."""
    return "" if n_modules == 1 else f"m{i}_"


def module_body(i: int) -> str:
    """MuJoCo body name of module ``i``: ``primary`` for module 0, ``module_<i>`` for the others."""
    return "primary" if i == 0 else f"module_{i}"


def module_x_m(params: Params) -> tuple[float, ...]:
    """Module centres along the car body's x (m), front first; ``(0.0,)`` for one module."""
    v = params.vehicle
    n = v.modules
    if n == 1:
        return (0.0,)
    return tuple((n - 1) / 2 * v.module_spacing_m - i * v.module_spacing_m for i in range(n))


def chassis_length_m(params: Params) -> float:
    """Length of one module's chassis box (m): the vehicle's for one module."""
    v = params.vehicle
    return v.length_m if v.modules == 1 else v.module_length_m


@dataclass(frozen=True)
class Layout:
    """Where things are on the primary body (body frame, m), derived from the parameters.

    Sites are named ``lev_<side>_<i>`` (levitation array bottom of segment i, i = 0 at the
    front), ``lsm_<side>_<i>`` (propulsion array top), ``wheel_<side>_<end>`` (start-off
    wheel contact point; the vertical limiting wheel bears at the same plan position) and
    ``guide_<side>_<end>`` (guidance wheel contact point on the beam face).
    """

    segment_x_m: tuple[float, ...]  # segment centres along x, front first
    array_y_m: float  # |y| of the arrays
    lev_site_z_m: float  # body z of the levitation array bottom
    lsm_site_z_m: float  # body z of the propulsion array top
    wheel_x_m: float  # |x| of front/rear wheels
    wheel_site_z_m: float  # body z of the start-off wheel contact point
    guide_site_y_m: float  # |y| of the guidance wheel contact points
    guide_site_z_m: float
    lsm_face_height_m: float  # LSM stator face above the datum
    running_face_m: float  # start-off running face above the datum (without shim)
    upstop_face_m: float  # underside the vertical limiting wheels bear on, relative to the wheel site at rest
    primary_rest_height_m: float  # primary CoM above the datum at rest on unshimmed wheels
    module_x_m: tuple[float, ...] = (0.0,)  # module centres along the car body, front first

    @staticmethod
    def from_params(params: Params) -> "Layout":
        v, mg, w = params.vehicle, params.magnets, params.wheels
        n = mg.segments_per_side
        seg_len = mg.array_length_m / n
        xs = tuple(mg.array_length_m / 2 - seg_len * (i + 0.5) for i in range(n))
        h = v.primary_cg_height_m
        return Layout(
            segment_x_m=xs,
            array_y_m=mg.array_lateral_offset_m,
            lev_site_z_m=mg.lev_gap_rest_m - h,
            lsm_site_z_m=mg.lev_gap_rest_m + LEV_ARRAY_HEIGHT_M + LSM_ARRAY_HEIGHT_M - h,
            wheel_x_m=w.wheelbase_m / 2,
            wheel_site_z_m=RUNNING_FACE_M - h,
            guide_site_y_m=BEAM_HALF_WIDTH_M + w.guidance_travel_m,
            guide_site_z_m=-0.25 - h + mg.lev_gap_rest_m,
            lsm_face_height_m=mg.gap_sum_m + LEV_ARRAY_HEIGHT_M + LSM_ARRAY_HEIGHT_M,
            running_face_m=RUNNING_FACE_M,
            upstop_face_m=RUNNING_FACE_M + w.vertical_travel_m,
            primary_rest_height_m=h,
            module_x_m=module_x_m(params),
        )


def box_inertia(mass_kg: float, size_m: tuple[float, float, float]) -> list[float]:
    """Principal moments (kg m^2) of a uniform box of full side lengths ``size_m``."""
    a, b, c = size_m
    return [mass_kg * (b * b + c * c) / 12, mass_kg * (a * a + c * c) / 12, mass_kg * (a * a + b * b) / 12]


def secondary_size_m(params: Params) -> tuple[float, float, float]:
    v = params.vehicle
    return (v.length_m, v.width_m, v.height_m - v.primary_height_m)


def suspension_constants(params: Params) -> dict[str, tuple[float, float]]:
    """Joint name -> (stiffness, damping) of the secondary suspension, SI (N/m or N m/rad).

    One module: the car body's bounce, sway, roll and pitch frequencies on the one suspension.
    N modules: each module's suspension is one N-th of it in bounce and roll (the car body
    keeps those frequencies on all N); in sway the two end modules carry it, a half each (the
    modules between them are on a soft slide, :func:`inner_module_lateral_constants`); a
    module's pitch is held by its vertical springs over its wheels (``k_vertical
    (wheelbase/2)^2``: the car body's pitch comes from the modules' bounce springs at their
    spacing), its yaw by ``suspension.module_yaw_n_m_rad``. The same constants serve the car
    body's joints on module 0 (``susp_*``) and module i's joints under the car body
    (``module_<i>_*``), but for the inner modules' lateral joints.
    """
    s = params.suspension
    n = params.vehicle.modules
    m = params.vehicle.secondary_mass_kg
    ixx, iyy, izz = box_inertia(m, secondary_size_m(params))
    out = {}
    if n == 1:
        z = s.damping_ratio
        for joint, inertia, hz, zeta in (("susp_vertical", m, s.vertical_hz, z),
                                         ("susp_lateral", m, s.lateral_hz, s.lateral_damping_ratio),
                                         ("susp_roll", ixx, s.roll_hz, s.roll_damping_ratio),
                                         ("susp_pitch", iyy, s.pitch_hz, z),
                                         ("susp_yaw", izz, s.yaw_hz, s.yaw_damping_ratio)):
            k = inertia * (2 * math.pi * hz) ** 2
            out[joint] = (k, 2 * zeta * math.sqrt(k * inertia))
        return out
    mi = module_inertia(params)
    arm2 = (params.wheels.wheelbase_m / 2) ** 2
    kv = m / n * (2 * math.pi * s.vertical_hz) ** 2
    n_end = min(n, 2)  # the modules at the car's ends, which carry its sway
    kl = m / n_end * (2 * math.pi * s.lateral_hz) ** 2
    kr = ixx / n * (2 * math.pi * s.roll_hz) ** 2
    z = s.damping_ratio
    for joint, k, inertia, zeta in (("susp_vertical", kv, m / n, z),
                                    ("susp_lateral", kl, m / n_end, s.lateral_damping_ratio),
                                    ("susp_roll", kr, ixx / n, s.roll_damping_ratio),
                                    ("susp_pitch", kv * arm2, mi[1], z),
                                    ("susp_yaw", s.module_yaw_n_m_rad, mi[2], s.yaw_damping_ratio)):
        out[joint] = (k, 2 * zeta * math.sqrt(k * inertia))
    return out


def is_inner_module(i: int, n_modules: int) -> bool:
    """Whether module ``i`` of ``n_modules`` is between the car's end modules (0 and N-1)."""
    return 0 < i < n_modules - 1


def inner_module_lateral_constants(params: Params) -> tuple[float, float]:
    """(stiffness N/m, damping N s/m) of the lateral joint of a module between the car's end
    modules (``module_<i>_lateral``, 0 < i < N-1): a slide table under the car body.

    On a curve of radius R the straight car body is a chord between its end modules; a module
    at distance a from the chord's middle rides (s^2 - a^2)/(2R) outside it, where s is half the
    end modules' spacing (0.32 m for the middle one at s = 4 m, R = 25 m). On the car body's
    share of the sway spring it would be pulled that far off its guidance; the slide lets it
    follow the guideway on its own magnetic guidance, the end modules setting the car's
    lateral position (``suspension.inner_module_lateral_n_m``, ``_damping_n_s_m``). The slide is
    the module's last joint (:data:`INNER_MODULE_JOINTS`): the springs and hinges stay under the car
    body and the module slides beneath them, as a slide table under a bolster's air springs. (With
    the slide first the roll hinge would travel 0.29 m outward with the module, its share of the
    car's weight rolling the car 0.004 rad inward of what the end modules' curves give: the car body's
    flexibility coefficient 0.048 in the 25 m curve against 0.081 in the 150 m one; with it last 0.085
    and 0.083.)
    """
    s = params.suspension
    return s.inner_module_lateral_n_m, s.inner_module_lateral_damping_n_s_m


def start_pose(params: Params, alignment: Alignment) -> tuple[np.ndarray, np.ndarray]:
    """World position of the primary CoM (module 0's) and its quaternion at rest on the (shimmed) wheels."""
    s0 = params.profile.start_station_m if params.scenario.mode == "run" else min(
        params.profile.start_station_m, alignment.length_m / 2)
    if params.vehicle.modules > 1:
        s0 = s0 + module_x_m(params)[0]
    return module_pose(params, alignment, s0)


def module_pose(params: Params, alignment: Alignment, station_m: float) -> tuple[np.ndarray, np.ndarray]:
    """World position of a module's CoM (the primary's with one module) at rest on its (shimmed) wheels at
    ``station_m`` (m), and its quaternion: the guideway frame there, the CoM shifted inward off the centreline
    by :func:`chord_inward_m`."""
    origin, rot = alignment.frame(np.array([station_m]))
    origin, rot = origin[0], rot[0]
    height = params.vehicle.primary_cg_height_m + params.wheels.shim_m
    inward = chord_inward_m(params, float(alignment.curvature(np.array([station_m]))[0]))
    pos = origin + height * rot[:, 2] + inward * rot[:, 1]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot).ravel())
    return pos, quat


def chord_inward_m(params: Params, curvature_1_m: float) -> float:
    """Lateral shift (m, along n: left +) of a module's centre off the centreline on a curve of
    ``curvature_1_m`` (1/m, > 0 left): the straight module is a chord of its wheelbase, shifted inward by half
    the wheelbase sagitta so that its middle and its ends clear the beam equally."""
    half_wb = params.wheels.wheelbase_m / 2
    return curvature_1_m * half_wb * half_wb / 4


def build_spec(params: Params, *, alignment: Alignment | None = None) -> mujoco.MjSpec:
    """The full scene (vehicle + guideway) as an editable MjSpec for ``params``."""
    alignment = alignment or Alignment.from_params(params.track)
    spec = mujoco.MjSpec.from_file(str(scene_xml()))
    spec.modelname = f"urban_maglev_{params.name}"
    spec.option.timestep = params.timestep_s
    lay = Layout.from_params(params)
    v = params.vehicle

    primary = spec.body("primary")
    if v.modules == 1:
        primary.mass = v.primary_mass_kg
        primary.inertia = box_inertia(v.primary_mass_kg, (v.length_m, v.width_m, v.primary_height_m))
    else:
        primary.mass = v.module_mass_kg
        primary.inertia = module_inertia(params)
    primary.ipos = [0, 0, 0]
    pos, quat = start_pose(params, alignment)
    primary.pos, primary.quat = pos.tolist(), quat.tolist()

    secondary = spec.body("secondary")
    secondary.mass = v.secondary_mass_kg
    secondary.inertia = box_inertia(v.secondary_mass_kg, secondary_size_m(params))
    dz = v.secondary_cg_height_m - v.primary_cg_height_m
    secondary.pos = [-lay.module_x_m[0], 0, dz]
    spec.geom("cabin").size = [v.length_m / 2, v.width_m / 2, (v.height_m - v.primary_height_m) / 2]
    for name, (k, c) in suspension_constants(params).items():
        joint = spec.joint(name)
        joint.stiffness = [k, 0, 0]
        joint.damping = [c, 0, 0]
    # the vertical spring carries the secondary's weight (its share of it) at zero deflection
    k_vert = suspension_constants(params)["susp_vertical"][0]
    spec.joint("susp_vertical").springref = v.secondary_mass_kg / v.modules * STANDARD_GRAVITY_M_S2 / k_vert
    if v.modules > 1:
        _add_modules(spec, params, lay, secondary, dz)
    if params.train.cars > 1:
        _add_coupler_mounts(spec, params, secondary)

    for i in range(v.modules):
        _add_vehicle_geometry(spec, params, lay, module=i)
    _add_guideway(spec, params, alignment, lay)
    return spec


def module_inertia(params: Params) -> list[float]:
    """Principal moments (kg m^2) of one module (modules > 1): a uniform chassis box."""
    v = params.vehicle
    return box_inertia(v.module_mass_kg, (v.module_length_m, v.width_m, v.primary_height_m))


def _add_modules(spec: mujoco.MjSpec, params: Params, lay: Layout, secondary, dz: float) -> None:
    """Modules 1 .. N-1 as children of the car body, each on its five suspension joints, and the
    car body's yaw joint on module 0 (the tree in the module docstring)."""
    consts = suspension_constants(params)
    # The car body's hinges on module 0 sit over module 0's centre, as module i's over its own: each
    # module carries its share of the car at its own centre (no lever arm to the car's middle). They sit
    # at the height of the guidance wheels (the lateral links' height): the lateral load a curve puts
    # between car and module then meets the wheels' reaction without rolling the module.
    z_link = lay.guide_site_z_m
    anchor = [lay.module_x_m[0], 0, -dz + z_link]
    for name in ("susp_roll", "susp_pitch", "susp_yaw"):
        spec.joint(name).pos = anchor
    v = params.vehicle
    chassis = spec.find_default("chassis")
    half = v.module_length_m / 2
    for i in range(1, v.modules):
        body = secondary.add_body(name=module_body(i), pos=[lay.module_x_m[i], 0, -dz],
                                  mass=v.module_mass_kg, inertia=module_inertia(params), ipos=[0, 0, 0])
        inner = is_inner_module(i, v.modules)
        for kind in INNER_MODULE_JOINTS if inner else MODULE_JOINTS:
            k, c = consts[f"susp_{kind}"]
            if kind == "lateral" and inner:
                k, c = inner_module_lateral_constants(params)
            slide = kind in ("vertical", "lateral")
            axis = {"vertical": [0, 0, 1], "lateral": [0, 1, 0], "roll": [1, 0, 0], "pitch": [0, 1, 0],
                    "yaw": [0, 0, 1]}[kind]
            jt = body.add_joint(name=f"module_{i}_{kind}", axis=axis, stiffness=[k, 0, 0], damping=[c, 0, 0],
                                pos=[0, 0, z_link],
                                type=mujoco.mjtJoint.mjJNT_SLIDE if slide else mujoco.mjtJoint.mjJNT_HINGE,
                                limited=mujoco.mjtLimited.mjLIMITED_FALSE)
            if kind == "vertical":  # the module's spring carries its share of the car body at zero deflection
                jt.springref = -v.secondary_mass_kg / v.modules * STANDARD_GRAVITY_M_S2 / k
        for name, size, pos in (("chassis_left", [half, 0.18, 0.30], [0, 1.12, 0]),
                                ("chassis_right", [half, 0.18, 0.30], [0, -1.12, 0]),
                                ("chassis_deck", [half, 1.30, 0.06], [0, 0, 0.30])):
            body.add_geom(name=f"m{i}_{name}", default=chassis, size=size, pos=pos)


#: the massless bodies fixed in a car body at its coupler pivots (``train.cars > 1``), front first
COUPLER_MOUNTS = ("coupler_front", "coupler_rear")


def coupler_pivot_m(params: Params) -> tuple[float, float]:
    """(x, z) of the front coupler pivot in the car body's frame (m; the rear one at -x): ``coupler.pivot_inset_m``
    inside the body's end, ``coupler.height_m`` above the ladder track at rest."""
    v, c = params.vehicle, params.coupler
    return v.length_m / 2 - c.pivot_inset_m, c.height_m - v.secondary_cg_height_m


def _add_coupler_mounts(spec: mujoco.MjSpec, params: Params, secondary) -> None:
    """A car of a train: two massless bodies without joints, fixed in the car body at its coupler pivots
    (:data:`COUPLER_MOUNTS`), on which :mod:`maglev_mj.train.coupler` puts the coupler forces
    (``xfrc_applied``, which the plant does not write for them), each with half the bar as its visual."""
    x, z = coupler_pivot_m(params)
    half = params.coupler.length_m / 2
    chassis = spec.find_default("chassis")
    for name, sign in zip(COUPLER_MOUNTS, (1.0, -1.0)):
        body = secondary.add_body(name=name, pos=[sign * x, 0, z], mass=0.0, inertia=[0, 0, 0], ipos=[0, 0, 0],
                                  explicitinertial=True)
        body.add_geom(name=f"{name}_bar", default=chassis, size=[half / 2, 0.06, 0.06], pos=[sign * half / 2, 0, 0],
                      mass=0.0)


def build_model(params: Params, *, alignment: Alignment | None = None) -> mujoco.MjModel:
    """Compile the scene for ``params``."""
    return build_spec(params, alignment=alignment).compile()


#: parameters :func:`edit_model` changes in a compiled model; any other change needs a rebuild
EDITABLE = ("vehicle.mass_kg", "vehicle.primary_mass_kg", "suspension.vertical_hz", "suspension.lateral_hz",
            "suspension.roll_hz", "suspension.pitch_hz", "suspension.yaw_hz", "suspension.damping_ratio",
            "suspension.roll_damping_ratio", "suspension.lateral_damping_ratio", "suspension.yaw_damping_ratio",
            "suspension.inner_module_lateral_n_m", "suspension.inner_module_lateral_damping_n_s_m")


def structure_key(params: Params) -> str:
    """Everything of ``params`` but :data:`EDITABLE`, as text: models with equal keys differ
    only in what :func:`edit_model` sets (masses, inertias, suspension constants). The guideway
    irregularities are not in the scene (the plant applies them): every seed shares a model."""
    import json

    table = params.to_dict()
    for dotted in EDITABLE:
        section, key = dotted.split(".")
        table[section].pop(key)
    table.pop("scenario", None)
    table["track"].pop("irregularity", None)
    return json.dumps(table, sort_keys=True)


def edit_model(model: mujoco.MjModel, params: Params) -> mujoco.MjModel:
    """Set the masses, inertias and secondary-suspension constants of ``params`` in a model
    built for the same :func:`structure_key`, then recompute MuJoCo's derived constants
    (``mj_setConst``). Equal, array for array, to :func:`build_model` of ``params``. A vehicle of
    several magnet modules (whose joints share the suspension per module) is rebuilt instead."""
    v = params.vehicle
    if v.modules != 1:
        return build_model(params)

    def bid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    def jid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    for body, mass, inertia in (
            ("primary", v.primary_mass_kg, box_inertia(v.primary_mass_kg, (v.length_m, v.width_m, v.primary_height_m))),
            ("secondary", v.secondary_mass_kg, box_inertia(v.secondary_mass_kg, secondary_size_m(params)))):
        model.body_mass[bid(body)] = mass
        model.body_inertia[bid(body)] = inertia
    for name, (k, c) in suspension_constants(params).items():
        j = jid(name)
        model.jnt_stiffness[j] = k
        model.dof_damping[model.jnt_dofadr[j]] = c
    j = jid("susp_vertical")
    model.qpos_spring[model.jnt_qposadr[j]] = v.secondary_mass_kg * STANDARD_GRAVITY_M_S2 / suspension_constants(
        params)["susp_vertical"][0]
    mujoco.mj_setConst(model, mujoco.MjData(model))
    return model


def _add_vehicle_geometry(spec: mujoco.MjSpec, params: Params, lay: Layout, *, module: int = 0) -> None:
    """Magnet-segment, wheel and guidance-wheel sites and their geoms on module ``module``'s body."""
    primary = spec.body(module_body(module))
    pre = module_prefix(module, params.vehicle.modules)
    seg_len = params.magnets.array_length_m / params.magnets.segments_per_side
    for side, sign in zip(SIDES, (1.0, -1.0)):
        y = sign * lay.array_y_m
        for i, x in enumerate(lay.segment_x_m):
            primary.add_site(name=f"{pre}lev_{side}_{i}", pos=[x, y, lay.lev_site_z_m])
            primary.add_site(name=f"{pre}lsm_{side}_{i}", pos=[x, y, lay.lsm_site_z_m])
            primary.add_geom(name=f"{pre}lev_array_{side}_{i}", default=spec.find_default("magnet"),
                             size=[seg_len / 2 * 0.98, ARRAY_WIDTH_M / 2, LEV_ARRAY_HEIGHT_M / 2],
                             pos=[x, y, lay.lev_site_z_m + LEV_ARRAY_HEIGHT_M / 2])
            primary.add_geom(name=f"{pre}lsm_array_{side}_{i}", default=spec.find_default("magnet"),
                             size=[seg_len / 2 * 0.98, ARRAY_WIDTH_M / 2, LSM_ARRAY_HEIGHT_M / 2],
                             pos=[x, y, lay.lsm_site_z_m - LSM_ARRAY_HEIGHT_M / 2],
                             rgba=[0.15, 0.15, 0.55, 1])
        # bracket joining the arrays to the chassis side member
        primary.add_geom(name=f"{pre}bracket_{side}", default=spec.find_default("chassis"),
                         size=[params.magnets.array_length_m / 2, 0.03, 0.2],
                         pos=[0, sign * (lay.array_y_m + 0.08), lay.lev_site_z_m + 0.15])
        r = params.wheels.radius_m
        for end, xsign in zip(ENDS, (1.0, -1.0)):
            x = xsign * lay.wheel_x_m
            primary.add_site(name=f"{pre}wheel_{side}_{end}", pos=[x, sign * WHEEL_LATERAL_M, lay.wheel_site_z_m])
            primary.add_geom(name=f"{pre}start_off_wheel_{side}_{end}", default=spec.find_default("wheel"),
                             size=[r, 0.04, 0], pos=[x, sign * WHEEL_LATERAL_M, lay.wheel_site_z_m + r])
            primary.add_site(name=f"{pre}guide_{side}_{end}", pos=[x, sign * lay.guide_site_y_m, lay.guide_site_z_m])
            primary.add_geom(name=f"{pre}guide_wheel_{side}_{end}", default=spec.find_default("guide_wheel"),
                             size=[0.1, 0.04, 0],
                             pos=[x, sign * (lay.guide_site_y_m + 0.1), lay.guide_site_z_m])


def _add_guideway(spec: mujoco.MjSpec, params: Params, alignment: Alignment, lay: Layout) -> None:
    """Visual guideway along the alignment: beam, ladder tracks, LSM stators, running faces."""
    body = spec.body("guideway")
    gclass = spec.find_default("guideway")
    # Pieces: one per straight, short ones on curves (their chords only have to look smooth).
    stations = _piece_stations(alignment)
    mats = {"concrete": [0.70, 0.70, 0.68, 1], "copper": [0.72, 0.45, 0.20, 1],
            "aluminium": [0.80, 0.82, 0.85, 1], "steel": [0.45, 0.47, 0.50, 1]}
    parts = [  # (name, lateral centre, vertical centre, half width, half height, material)
        ("beam", 0.0, -BEAM_DEPTH_M / 2 + RUNNING_FACE_M, BEAM_HALF_WIDTH_M, BEAM_DEPTH_M / 2, "concrete"),
        ("shoulder", 0.0, RUNNING_FACE_M - 0.02, WHEEL_LATERAL_M + 0.06, 0.02, "steel"),
    ]
    for side, sign in zip(SIDES, (1.0, -1.0)):
        y = sign * lay.array_y_m
        parts += [
            (f"ladder_{side}", y, -0.01, ARRAY_WIDTH_M * 0.75, 0.01, "aluminium"),
            (f"lsm_{side}", y, lay.lsm_face_height_m + STATOR_HEIGHT_M / 2, ARRAY_WIDTH_M * 0.75,
             STATOR_HEIGHT_M / 2, "copper"),
            (f"support_{side}", sign * (lay.array_y_m + 0.2), 0.05, 0.03, 0.25, "steel"),
            (f"flange_{side}", sign * (lay.array_y_m + 0.06), lay.lsm_face_height_m + STATOR_HEIGHT_M + 0.02,
             0.18, 0.02, "steel"),
        ]
    origin, rot = alignment.frame(stations)
    for name, lat, vert, hw, hh, mat in parts:
        verts, faces = _extrude_box(origin, rot, lat, vert, hw, hh)
        spec.add_mesh(name=f"mesh_{name}", uservert=verts.ravel().tolist(), userface=faces.ravel().tolist())
        body.add_geom(name=name, default=gclass, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"mesh_{name}",
                      rgba=mats[mat])


def _extrude_box(origin: np.ndarray, rot: np.ndarray, lat: float, vert: float, hw: float, hh: float):
    """A closed box-section mesh swept along the alignment: vertices (4k, 3), faces (8k-4, 3)."""
    corners = np.array([(lat - hw, vert - hh), (lat + hw, vert - hh), (lat + hw, vert + hh), (lat - hw, vert + hh)])
    k = len(origin)
    verts = (origin[:, None, :] + corners[None, :, 0, None] * rot[:, None, :, 1]
             + corners[None, :, 1, None] * rot[:, None, :, 2]).reshape(-1, 3)
    faces = []
    for i in range(k - 1):
        a, b = 4 * i, 4 * (i + 1)
        for c in range(4):
            c2 = (c + 1) % 4
            faces += [(a + c, b + c, b + c2), (a + c, b + c2, a + c2)]
    last = 4 * (k - 1)
    faces += [(0, 2, 1), (0, 3, 2), (last, last + 1, last + 2), (last, last + 2, last + 3)]
    return verts, np.array(faces)


def _piece_stations(alignment: Alignment, *, curved_piece_m: float = 0.5) -> np.ndarray:
    """Stations (m) of the swept guideway meshes: the ends of each stretch between the
    alignment's breaks (:attr:`~maglev_mj.track.Alignment.breaks_m`), and every ~0.5 m where
    it curves in plan, in the vertical profile or in roll (cant ramps)."""
    breaks = alignment.breaks_m
    out = [breaks[:1]]
    for a, b in zip(breaks[:-1], breaks[1:]):
        if b - a <= 0:
            continue
        probe = np.array([a, 0.5 * (a + b), b - 1e-9 * (b - a)])
        bends = (np.ptp(alignment.heading(probe)) > 1e-12 or np.ptp(alignment.grade_at(probe)) > 1e-12
                 or np.ptp(alignment.roll(probe)) > 1e-12)
        n = max(1, math.ceil((b - a) / curved_piece_m)) if bends else 1
        out.append(np.linspace(a, b, n + 1)[1:])
    return np.unique(np.concatenate(out))
