"""Vehicle-guideway interaction: gaps per magnet segment, magnetic and wheel forces.

Every physics step (between ``mj_step1`` and ``mj_step2``) :meth:`Plant.apply` projects the
magnet-segment and wheel sites onto the analytic alignment (:mod:`maglev_mj.track`), takes
each point's velocity from its body's, evaluates the force laws
(:mod:`maglev_mj.magnetics`, scaled with the vehicle's array length by
:func:`~maglev_mj.vehicle_design.vehicle_force_laws`) per segment from the gaps that segment
really sees, adds the wheel contact forces, and writes the resulting wrench about each body's
centre of mass into ``data.xfrc_applied``: the primary's, or with ``vehicle.modules > 1``
each module's (every segment and wheel knows its module), and the aerodynamic drag
``1/2 rho Cd A v^2`` on the car body (zero unless ``vehicle.drag_coefficient`` is given). Currents come in as per-unit inputs: this module knows nothing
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
from typing import NamedTuple

import mujoco
import numba
import numpy as np
from numba.types import boolean, float64, int64  # noqa: F401  (the bundle's field types)

from .bundles import bundle, index_map, inlined
from .demagnetisation import FC, FIELD, field_constants, field_now, field_rows
from .eddy_brake import EBS, eddy_brake_constants, eddy_brake_force_n, eddy_brake_state, eddy_brake_update
from .guideway.ladder_track import LadderTrack, ladder_track_forces
from .guideway.spans import SpanKernel, Spans, spans_locate, spans_offset, spans_step
from .irregularity import guideway_offset, plant_table
from .magnetics import WAVENUMBER_PER_M, ForceLaws, eds_forces, lsm_forces_at, lsm_per_unit
from .model import BEAM_HALF_WIDTH_M, ENDS, SIDES, Layout, module_body, module_prefix
from .params import Params
from .track import Alignment, project_axes_near
from .vehicle_design import vehicle_force_laws
from .wind import (WD, WP, relative_wind, turbulence_table, wind_constants, wind_forces, wind_path_step,
                   wind_speed_at)

WHEEL_KINDS = ("start_off", "vertical_limit", "guidance")
WHEEL_NAMES = tuple(f"{kind}_{side}_{end}" for kind in WHEEL_KINDS for side in SIDES for end in ENDS)


def wheel_names(n_modules: int) -> tuple[str, ...]:
    """Every wheel, 12 per module, module by module: :data:`WHEEL_NAMES`, prefixed ``m<i>_`` with modules."""
    return tuple(f"{module_prefix(m, n_modules)}{w}" for m in range(n_modules) for w in WHEEL_NAMES)


# --------------------------------------------------------------------------- compiled kernels
#
# Point order of the geometry scratch ``geo`` (n_pts, GEO_COLS): the levitation sites (one per
# segment, module by module), the start-off wheel sites (four per module), the guidance wheel
# sites (four per module). Columns:
# s, lat, vert, t (3), n (3), u (3), v_t, v_n, v_u (guideway-frame velocity of the point),
# the alignment row the point was found in (warm start of the next projection; -1: none), and the
# station's change since the projection before (m): the next projection's Newton starts at the
# station extrapolated from the last two (one evaluation of the row where Newton finishes).
# ``seg`` (len(SEGMENT_ROWS), n_seg): rows named by SEG. ``tot``: totals named by TOT.
# ``wheel`` (12 n_modules,): wheel_names order.

TOTALS = ("thrust_n", "drag_n", "lift_eds_n", "lift_lsm_passive_n", "lift_lsm_active_n", "guidance_n",
          "thrust_per_pu_n", "aero_drag_n", "wind_side_force_n", "wind_lift_n", "eddy_brake_n", "centre_station_m",
          "centre_speed_m_s", "wind_speed_m_s")
# thrust_law_per_pu_n: EQ4's thrust per unit iq at the sensed gaps (lsm_per_unit), for the drives' back-EMF
# constant and the forces; thrust_per_pu_n: the thrust applied over iq (recorded)
SEGMENT_ROWS = ("lev_gap_m", "lsm_gap_m", "lateral_m", "speed_m_s", "station_m", "thrust_per_pu_n",
                "thrust_law_per_pu_n")
TOT = index_map("PlantTotals", TOTALS)  #: total name -> index in ``PlantKernel.tot``
SEG = index_map("SegmentRows", SEGMENT_ROWS)  #: per-segment quantity -> row of ``PlantKernel.seg``
WHEEL_CONSTANTS = ("k_start_n_m", "c_start_n_s_m", "k_guide_n_m", "c_guide_n_s_m", "running_face_m", "upstop_m",
                   "guide_face_m")
WC = index_map("WheelConstants", WHEEL_CONSTANTS)  #: wheel constant -> index in ``PlantKernel.wheel_c``
GEO_COLS = 17


class PlantKernel(NamedTuple):
    """The plant's arrays and constants for the compiled kernels (build with :func:`~maglev_mj.bundles.bundle`).

    Site ids (MuJoCo) of the projected points, the levitation and propulsion arrays, the
    start-off and guidance wheels; the alignment's row tables (:attr:`maglev_mj.track.Alignment.tables`:
    plan rows, geometry, Newton rows, and the per-row grade and cant polynomials); ``gap_sum_m``
    (g1 + g3); ``array_y_m`` (n_seg,) the arrays' body y; ``laws_c``
    per-segment force-law constants; ``wheel_c`` (:data:`WHEEL_CONSTANTS`); scratch and
    results ``geo``, ``seg`` (:data:`SEG` rows), ``tot`` (:data:`TOT`), ``wheel_force_n``
    (12 n_modules,), ``wrench`` (n_body, 6) per MuJoCo body (force N, torque N m about its CoM,
    world frame); the failure limits. ``point_body`` (n_pts,) the MuJoCo body of each projected
    point, ``bodies`` the bodies the plant pushes (modules, car body), ``root_body`` the vehicle's
    root; ``aero_n_s2_m2`` 1/2 rho Cd A (N s^2/m^2) on ``aero_body`` (the car body), and the crosswind's
    constants ``wind_c`` (:data:`maglev_mj.wind.WD`), turbulence ``wind_table`` and the car's path through it
    ``wind_path`` (:data:`maglev_mj.wind.WP`; its wind now in ``tot``, from :func:`plant_wind`); the guideway
    irregularities ``irr_table`` (4, n) every ``irr_spacing_m``
    (:func:`maglev_mj.irregularity.plant_table`; n = 0: a perfect guideway). ``eds_circuit``:
    ``magnets.eds_model == "circuit"``, the EDS lift and drag from the ladder track's circuit state
    ``ladder`` (n_seg, 2) with constants ``ladder_c`` (:mod:`maglev_mj.guideway.ladder_track`),
    advanced one physics step by each :func:`plant_forces`. ``gw`` the flexible girders
    (:class:`~maglev_mj.guideway.spans.SpanKernel`; no units: a rigid guideway) and
    ``point_load_n`` (n_pts, 2) the force on the vehicle at each projected point along u and n
    (N; :func:`plant_forces` writes it, :func:`plant_guideway_step` puts its opposite on the girders).
    ``eddy_c`` and ``eddy_s``: the eddy-current brake's constants and state (:data:`maglev_mj.eddy_brake.EB`,
    :data:`~maglev_mj.eddy_brake.EBS`; :func:`~maglev_mj.eddy_brake.eddy_brake_update` steps it once a period).
    ``field_c`` and ``field``: a demagnetisation's constants and each segment's arrays' field scales
    (:data:`maglev_mj.demagnetisation.FC`, :data:`~maglev_mj.demagnetisation.FIELD`; :func:`plant_field` steps them).
    """

    proj_sites: int64[:]
    lev_sites: int64[:]
    lsm_sites: int64[:]
    wheel_sites: int64[:]
    guide_sites: int64[:]
    track_rows: float64[:, :]
    track_geom: float64[:, :]
    track_newton: boolean[:]
    track_prof: float64[:, :]
    track_ser: float64[:, :]
    gap_sum_m: float64
    array_y_m: float64[:]
    laws_c: float64[:]
    wheel_c: float64[:]
    geo: float64[:, :]
    seg: float64[:, :]
    tot: float64[:]
    wheel_force_n: float64[:]
    wrench: float64[:, :]
    point_body: int64[:]
    bodies: int64[:]
    root_body: int64
    aero_n_s2_m2: float64
    aero_body: int64
    wind_c: float64[:]
    wind_table: float64[:]
    wind_path: float64[:]
    lateral_limit_m: float64
    station_min_m: float64
    station_max_m: float64
    irr_table: float64[:, :]
    irr_spacing_m: float64
    eds_circuit: boolean
    ladder_c: float64[:]
    ladder: float64[:, :]
    gw: SpanKernel
    point_load_n: float64[:, :]
    eddy_c: float64[:]
    eddy_s: float64[:]
    field_c: float64[:]
    field: float64[:, :]


@inlined
def plant_sense(pk, site_xpos, cvel, subtree_com):
    """Gaps, offsets and velocities of the projected points (truth) into ``pk.geo``, ``pk.seg``, ``pk.tot``.

    ``pk``: :class:`PlantKernel`; MuJoCo's ``site_xpos`` (n_site, 3), ``cvel`` (n_body, 6) and
    ``subtree_com`` (n_body, 3) after ``mj_step1``. A point's velocity is its body's spatial
    velocity (``cvel``: angular, then linear at the subtree centre of mass of the vehicle's root
    body, world frame) at the point: one formula for the free primary and the modules under the car.
    """
    geo, seg, tot = pk.geo, pk.seg, pk.tot
    n_seg = seg.shape[1]
    r0 = pk.root_body
    ox, oy, oz = subtree_com[r0, 0], subtree_com[r0, 1], subtree_com[r0, 2]
    s_sum = 0.0
    v_sum = 0.0
    for k in range(pk.proj_sites.shape[0]):
        p = site_xpos[pk.proj_sites[k]]
        row0, s_prev = int(geo[k, 15]), geo[k, 0]
        s_guess = s_prev + geo[k, 16] if row0 >= 0 else math.nan
        sk, lat, vert, row, tx, ty, tz, nx, ny, nz, ux, uy, uz = project_axes_near(
            pk.track_rows, pk.track_geom, pk.track_newton, pk.track_prof, pk.track_ser, p[0], p[1], p[2], row0,
            s_guess)
        geo[k, 15] = row
        geo[k, 16] = sk - s_prev if row0 >= 0 else 0.0
        b = pk.point_body[k]
        wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
        rx, ry, rz = p[0] - ox, p[1] - oy, p[2] - oz
        vx = cvel[b, 3] + wy * rz - wz * ry
        vy = cvel[b, 4] + wz * rx - wx * rz
        vz = cvel[b, 5] + wx * ry - wy * rx
        g = geo[k]
        g[0], g[1], g[2] = sk, lat, vert
        g[3], g[4], g[5], g[6], g[7], g[8], g[9], g[10], g[11] = tx, ty, tz, nx, ny, nz, ux, uy, uz
        g[12] = vx * tx + vy * ty + vz * tz
        g[13] = vx * nx + vy * ny + vz * nz
        g[14] = vx * ux + vy * uy + vz * uz
        if pk.irr_table.shape[1] > 0:
            # guideway irregularity: this side's surface (ladder track and stator together) moved by
            # (dv up, dl left) at this station; offsets and velocities relative to the moved surface
            dv, dl, dv_ds, dl_ds = guideway_offset(pk.irr_table, pk.irr_spacing_m, sk, lat >= 0.0)
            vert -= dv
            lat -= dl
            g[1], g[2] = lat, vert
            g[13] -= dl_ds * g[12]
            g[14] -= dv_ds * g[12]
        if pk.gw.n_units > 0:
            # flexible girders: the surface deflected by (wv up, wl left), moving at (rv, rl) as the point sees it
            spans_locate(pk.gw, k, sk)
            wv, wl, rv, rl = spans_offset(pk.gw, k, g[12])
            vert -= wv
            lat -= wl
            g[1], g[2] = lat, vert
            g[13] -= rl
            g[14] -= rv
        if k < n_seg:
            seg[SEG.lev_gap_m, k] = vert
            seg[SEG.lsm_gap_m, k] = pk.gap_sum_m - vert
            seg[SEG.lateral_m, k] = lat - pk.array_y_m[k]
            seg[SEG.speed_m_s, k] = g[12]
            seg[SEG.station_m, k] = sk
            th_law = lsm_per_unit(pk.laws_c, seg[SEG.lsm_gap_m, k], seg[SEG.lateral_m, k])[0]
            seg[SEG.thrust_law_per_pu_n, k] = th_law * pk.field[FIELD.propulsion, k]  # its array's field (1: healthy)
            s_sum += sk
            v_sum += g[12]
    tot[TOT.centre_station_m] = s_sum / n_seg
    tot[TOT.centre_speed_m_s] = v_sum / n_seg


@inlined
def _add_force(wrench, b, rx, ry, rz, fx, fy, fz):
    """Add force (fx, fy, fz) (N) acting at offset (rx, ry, rz) (m) from body ``b``'s CoM to ``wrench[b]`` (6,)."""
    wrench[b, 0] += fx
    wrench[b, 1] += fy
    wrench[b, 2] += fz
    wrench[b, 3] += ry * fz - rz * fy
    wrench[b, 4] += rz * fx - rx * fz
    wrench[b, 5] += rx * fy - ry * fx


@inlined
def plant_forces(pk, site_xpos, xipos, id_seg, iq_seg):
    """Magnetic, wheel and aerodynamic forces from the sensed geometry; each body's wrench about
    its CoM into ``pk.wrench[body]`` (6,).

    ``pk``: :class:`PlantKernel` after :func:`plant_sense`; ``xipos`` (n_body, 3) MuJoCo's
    body CoMs; ``id_seg``, ``iq_seg``: (n_seg,) per-unit currents of each segment's drive.
    """
    geo, seg, wheel, wrench, laws_c, wc = pk.geo, pk.seg, pk.wheel_force_n, pk.wrench, pk.laws_c, pk.wheel_c
    field = pk.field  # each array's field scale (1: healthy); the thrust law has the propulsion array's already
    load = pk.point_load_n
    pb = pk.point_body
    n_seg = seg.shape[1]
    for b in pk.bodies:
        for q in range(6):
            wrench[b, q] = 0.0
    th_sum = dr_sum = fl_sum = lp_sum = la_sum = gd_sum = thpu_sum = 0.0
    for k in range(n_seg):
        g = geo[k]
        b = pb[k]
        cx, cy, cz = xipos[b, 0], xipos[b, 1], xipos[b, 2]
        g1, g3, d, v = seg[SEG.lev_gap_m, k], seg[SEG.lsm_gap_m, k], seg[SEG.lateral_m, k], seg[SEG.speed_m_s, k]
        law = seg[SEG.thrust_law_per_pu_n, k]
        th, lp, la, gp, ga = lsm_forces_at(laws_c, g3, d, id_seg[k], iq_seg[k], law)
        fb, fb2 = field[FIELD.propulsion, k], field[FIELD.propulsion_sq, k]
        lp, gp, la, ga = lp * fb2, gp * fb2, la * fb, ga * fb  # the PM-iron attraction as the field squared
        thpu = th / iq_seg[k] if iq_seg[k] != 0.0 else law  # law * 1.0: segment_forces at iq = 1, as before
        seg[SEG.thrust_per_pu_n, k] = thpu
        # levitation array: EDS lift along u, drag against the motion along t
        if pk.eds_circuit:  # the ladder track's currents (their state advanced one step here)
            fl, f_drag = ladder_track_forces(laws_c, pk.ladder_c, pk.ladder, k, g1, v)
            fb2 = field[FIELD.levitation_sq, k]  # the induced currents go as the field: the forces as its square
            fl, f_drag = fl * fb2, f_drag * fb2
            f_t, f_u = -f_drag, fl
            dr = f_drag if v >= 0.0 else -f_drag  # the drag against the motion (recorded)
        else:  # EQ1-EQ2 at every instant (segment_forces_at's EDS half)
            fl, dr = eds_forces(laws_c, g1, v)
            fb2 = field[FIELD.levitation_sq, k]
            fl, dr = fl * fb2, dr * fb2
            sgn = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
            f_t, f_u = -sgn * dr, fl
        px, py, pz = site_xpos[pk.lev_sites[k]]
        ax = f_t * g[3] + f_u * g[9]
        ay = f_t * g[4] + f_u * g[10]
        az = f_t * g[5] + f_u * g[11]
        _add_force(wrench, b, px - cx, py - cy, pz - cz, ax, ay, az)
        # propulsion array: thrust along t, Lp + La along u, guidance along n
        f_n = gp + ga
        f_u = lp + la
        px, py, pz = site_xpos[pk.lsm_sites[k]]
        ax = th * g[3] + f_u * g[9] + f_n * g[6]
        ay = th * g[4] + f_u * g[10] + f_n * g[7]
        az = th * g[5] + f_u * g[11] + f_n * g[8]
        _add_force(wrench, b, px - cx, py - cy, pz - cz, ax, ay, az)
        load[k, 0], load[k, 1] = fl + f_u, f_n  # EDS and LSM lift along u, guidance along n: on the girder too
        th_sum += th; dr_sum += dr; fl_sum += fl; lp_sum += lp; la_sum += la; gd_sum += f_n; thpu_sum += thpu
    k_start, c_start, k_guide, c_guide = wc[WC.k_start_n_m], wc[WC.c_start_n_s_m], wc[WC.k_guide_n_m], \
        wc[WC.c_guide_n_s_m]
    face, upstop, guide_face = wc[WC.running_face_m], wc[WC.upstop_m], wc[WC.guide_face_m]
    n_w = pk.wheel_sites.shape[0]  # four per module
    for jw in range(n_w):
        m, j = jw // 4, jw % 4
        w0 = 12 * m
        # start-off (up) and vertical limit (down) wheels at the wheel sites
        g = geo[n_seg + jw]
        b = pb[n_seg + jw]
        cx, cy, cz = xipos[b, 0], xipos[b, 1], xipos[b, 2]
        vert, v_u = g[2], g[14]
        pen = face - vert
        f_start = max(k_start * pen - c_start * v_u, 0.0) if pen > 0.0 else 0.0
        pen = vert - upstop
        f_up = max(k_guide * pen + c_guide * v_u, 0.0) if pen > 0.0 else 0.0
        wheel[w0 + j], wheel[w0 + 4 + j] = f_start, f_up
        f = f_start - f_up
        load[n_seg + jw, 0], load[n_seg + jw, 1] = f, 0.0
        px, py, pz = site_xpos[pk.wheel_sites[jw]]
        ax, ay, az = f * g[9], f * g[10], f * g[11]
        _add_force(wrench, b, px - cx, py - cy, pz - cz, ax, ay, az)
        # guidance wheels: left ones (j < 2) bear when the vehicle moves right, and vice versa
        g = geo[n_seg + n_w + jw]
        side = 1.0 if j < 2 else -1.0
        pen = guide_face - g[1] * side
        f_gd = max(k_guide * pen - c_guide * g[13] * side, 0.0) if pen > 0.0 else 0.0
        wheel[w0 + 8 + j] = f_gd
        f = f_gd * side
        load[n_seg + n_w + jw, 0], load[n_seg + n_w + jw, 1] = 0.0, f
        px, py, pz = site_xpos[pk.guide_sites[jw]]
        ax, ay, az = f * g[6], f * g[7], f * g[8]
        _add_force(wrench, b, px - cx, py - cy, pz - cz, ax, ay, az)
    tot = pk.tot
    tot[TOT.eddy_brake_n] = _eddy_brake_wrench(pk, site_xpos, xipos) if pk.eddy_s[EBS.deployed] > 0.0 else 0.0
    # aerodynamic drag on the car body, at its CoM, along the mean segment tangent: against the car's speed through
    # the air along the track, its own less the wind's along-track component (maglev_mj.wind.relative_wind)
    aero = 0.0
    wdc = pk.wind_c
    if pk.aero_n_s2_m2 > 0.0:
        tx = ty = tz = 0.0
        for k in range(n_seg):
            tx += geo[k, 3]
            ty += geo[k, 4]
            tz += geo[k, 5]
        norm = math.sqrt(tx * tx + ty * ty + tz * tz)
        v = tot[TOT.centre_speed_m_s]
        u = -relative_wind(wdc, v, tot[TOT.wind_speed_m_s])[0] if wdc[WD.on] != 0.0 else v
        f_t = -pk.aero_n_s2_m2 * u * abs(u)  # along +t
        aero = -f_t if v >= 0.0 else f_t  # against the travel (recorded): below 0 a tail wind pushes the car on
        f = f_t / norm
        wrench[pk.aero_body, 0] += f * tx
        wrench[pk.aero_body, 1] += f * ty
        wrench[pk.aero_body, 2] += f * tz
    if wdc[WD.on] != 0.0:  # the crosswind's side force and lift at the centre of pressure (maglev_mj.wind)
        _wind_wrench(pk, geo, n_seg, tot, wdc)
    tot[TOT.thrust_n], tot[TOT.drag_n], tot[TOT.lift_eds_n] = th_sum, dr_sum, fl_sum
    tot[TOT.lift_lsm_passive_n], tot[TOT.lift_lsm_active_n], tot[TOT.guidance_n] = lp_sum, la_sum, gd_sum
    tot[TOT.thrust_per_pu_n] = thpu_sum
    tot[TOT.aero_drag_n] = aero

@inlined
def _eddy_brake_wrench(pk, site_xpos, xipos):
    """The eddy-current brake applied (:mod:`maglev_mj.eddy_brake`): each segment's pole pair on the fin, at its
    levitation array's site, along the track only (the poles' attractions on the fin cancel), at the segment's own
    speed; its forces into ``pk.wrench``. Returns the total against the motion (N)."""
    geo, seg, pb = pk.geo, pk.seg, pk.point_body
    total = 0.0
    for k in range(seg.shape[1]):
        g = geo[k]
        b = pb[k]
        v = seg[SEG.speed_m_s, k]
        f = eddy_brake_force_n(pk.eddy_c, pk.eddy_s, v)
        total += -f if v >= 0.0 else f
        px, py, pz = site_xpos[pk.lev_sites[k]]
        _add_force(pk.wrench, b, px - xipos[b, 0], py - xipos[b, 1], pz - xipos[b, 2], f * g[3], f * g[4], f * g[5])
    return total


@inlined
def _wind_wrench(pk, geo, n_seg, tot, wdc):
    """The crosswind's side force (along n) and lift (along u) on the car body at the centre of pressure, along
    the mean of the segments' track axes; recorded into ``tot``."""
    v = tot[TOT.centre_speed_m_s]
    f_n, f_u = wind_forces(wdc, v, tot[TOT.wind_speed_m_s])
    t0 = t1 = t2 = n0 = n1 = n2 = u0 = u1 = u2 = 0.0
    for k in range(n_seg):
        t0 += geo[k, 3]; t1 += geo[k, 4]; t2 += geo[k, 5]
        n0 += geo[k, 6]; n1 += geo[k, 7]; n2 += geo[k, 8]
        u0 += geo[k, 9]; u1 += geo[k, 10]; u2 += geo[k, 11]
    nt = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    nu = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    ahead = wdc[WD.cp_ahead_m] * (1.0 if v >= 0.0 else -1.0) / nt
    up = wdc[WD.cp_above_cg_m] / nu
    fn, fu = f_n / nn, f_u / nu
    _add_force(pk.wrench, pk.aero_body, ahead * t0 + up * u0, ahead * t1 + up * u1, ahead * t2 + up * u2,
               fn * n0 + fu * u0, fn * n1 + fu * u1, fn * n2 + fu * u2)
    tot[TOT.wind_side_force_n], tot[TOT.wind_lift_n] = f_n, f_u


@inlined
def plant_wind(pk, t):
    """The crosswind at the period's time ``t`` (s) into ``pk.tot`` (:func:`maglev_mj.wind.wind_speed_at`; calm:
    nothing), for the :func:`plant_forces` of that period's physics steps."""
    c = pk.wind_c
    if c[WD.on] != 0.0:
        path = 0.0
        if c[WD.turbulence_ds_m] > 0.0:  # the car's path through the frozen turbulence, to its station now
            path = wind_path_step(c, pk.wind_path, pk.tot[TOT.centre_station_m], t)
        pk.tot[TOT.wind_speed_m_s] = wind_speed_at(c, pk.wind_table, t, path)


@inlined
def plant_field(pk, t):
    """The arrays' field at the period's time ``t`` (s) into ``pk.field`` (:func:`maglev_mj.demagnetisation.field_now`),
    before that period's :func:`plant_sense`; no demagnetisation: nothing."""
    if pk.field_c[FC.start_s] > 0.0:
        field_now(pk.field_c, pk.field, t)


@inlined
def plant_guideway_step(pk):
    """Advance the flexible girders over one physics step under the loads of :func:`plant_forces` (rigid: nothing)."""
    if pk.gw.n_units > 0:
        spans_step(pk.gw, pk.point_load_n)


FAIL_NONE, FAIL_NOT_FINITE, FAIL_LEV_GAP, FAIL_LSM_GAP, FAIL_LATERAL, FAIL_STATION = range(6)


@inlined
def plant_failure(pk, qpos, qvel):
    """(code, segment) of the first reason to stop, or (FAIL_NONE, -1): non-finite state, an
    array through the ladder track or the stator, the vehicle off the beam or the track."""
    seg = pk.seg
    for x in qpos:
        if not math.isfinite(x):
            return FAIL_NOT_FINITE, -1
    for x in qvel:
        if not math.isfinite(x):
            return FAIL_NOT_FINITE, -1
    n = seg.shape[1]
    i = np.argmin(seg[SEG.lev_gap_m])
    if seg[SEG.lev_gap_m, i] < 0.0:
        return FAIL_LEV_GAP, i
    i = np.argmin(seg[SEG.lsm_gap_m])
    if seg[SEG.lsm_gap_m, i] < 0.0:
        return FAIL_LSM_GAP, i
    worst, i = 0.0, 0
    for j in range(n):
        if abs(seg[SEG.lateral_m, j]) > worst:
            worst, i = abs(seg[SEG.lateral_m, j]), j
    if worst > pk.lateral_limit_m:
        return FAIL_LATERAL, i
    station = pk.tot[TOT.centre_station_m]
    if station < pk.station_min_m or station > pk.station_max_m:
        return FAIL_STATION, -1
    return FAIL_NONE, -1


@dataclass
class PlantState:
    """What the plant computed in the last step (arrays owned by the plant, updated in place).

    Per segment (``n_seg = 2 * segments_per_side``, left side first, front first):
    ``lev_gap_m``, ``lsm_gap_m``, ``lateral_m`` (d, positive left), ``speed_m_s`` along the track,
    ``station_m``. Totals (N): ``thrust_n`` (forward), ``drag_n`` (EDS drag magnitude),
    ``lift_eds_n``, ``lift_lsm_passive_n``, ``lift_lsm_active_n`` (up), ``guidance_n``
    (lateral, positive left), ``thrust_per_pu_n`` (the thrust 1 pu iq would give now).
    ``wheel_force_n``: magnitude per wheel in :func:`wheel_names` order (>= 0).
    ``wrench``: the force (3) and torque about the CoM (3) applied to the primary (module 0), world frame.
    ``aero_drag_n``: the aerodynamic drag on the car body against the travel (N; below 0: a tail wind pushes it on).
    ``wind_side_force_n`` (along n, + toward the track's left), ``wind_lift_n`` (up): the crosswind's forces on
    the car body (:mod:`maglev_mj.wind`); ``wind_speed_m_s`` the crosswind of the period (+ toward n).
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
    aero_drag_n: float = 0.0
    eddy_brake_n: float = 0.0
    wind_side_force_n: float = 0.0
    wind_lift_n: float = 0.0
    centre_station_m: float = 0.0
    centre_speed_m_s: float = 0.0
    wind_speed_m_s: float = 0.0


class Plant:
    """Magnetic and wheel forces on the primary body (each module's body), from the gaps each
    segment sees, and the aerodynamic drag on the car body.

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
        n_mod = params.vehicle.modules
        self.n_modules = n_mod
        self.n_seg = 2 * n * n_mod
        self.laws_total = vehicle_force_laws(params)
        self.laws = self.laws_total.scaled(1.0 / self.n_seg)
        self.gap_sum_m = params.magnets.gap_sum_m

        def sid(name):
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)

        def bid(name):
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

        self.body_id = bid("primary")
        self.secondary_id = bid("secondary")
        self.module_ids = np.array([bid(module_body(m)) for m in range(n_mod)])
        pre = [module_prefix(m, n_mod) for m in range(n_mod)]
        self.lev_sites = np.array([sid(f"{p}lev_{s}_{i}") for p in pre for s in SIDES for i in range(n)])
        self.lsm_sites = np.array([sid(f"{p}lsm_{s}_{i}") for p in pre for s in SIDES for i in range(n)])
        self.wheel_sites = np.array([sid(f"{p}wheel_{s}_{e}") for p in pre for s in SIDES for e in ENDS])
        self.guide_sites = np.array([sid(f"{p}guide_{s}_{e}") for p in pre for s in SIDES for e in ENDS])
        self.proj_sites = np.concatenate([self.lev_sites, self.wheel_sites, self.guide_sites])
        if np.any(self.proj_sites < 0) or np.any(self.module_ids < 0):
            raise ValueError("model lacks magnet or wheel sites; build it with maglev_mj.model.build_model")
        self.point_body = np.ascontiguousarray(model.site_bodyid[self.proj_sites], dtype=np.int64)
        self.bodies = np.append(self.module_ids, self.secondary_id).astype(np.int64)
        self.array_y = np.array(([lay.array_y_m] * n + [-lay.array_y_m] * n) * n_mod)
        self.side_sign4 = np.array([1.0, 1.0, -1.0, -1.0])  # wheel order: left front, left rear, right ...
        v = params.vehicle
        self.aero_n_s2_m2 = 0.5 * v.air_density_kg_m3 * v.drag_coefficient * v.aero_area_m2
        self.wind_c = wind_constants(params)
        self.wind_table = turbulence_table(params)
        self.wind_path = np.zeros(len(WP))
        self._windy = bool(params.wind.active)

        w = params.wheels
        m_share = params.vehicle.mass_kg / (4 * n_mod)  # each wheel set of four carries a quarter of its module's load
        self.k_start, self.k_guide = w.start_off_stiffness_n_m, w.guidance_stiffness_n_m
        self.c_start = 2 * w.damping_ratio * math.sqrt(self.k_start * m_share)
        self.c_guide = 2 * w.damping_ratio * math.sqrt(self.k_guide * m_share)
        self.running_face_m = lay.running_face_m + w.shim_m
        self.upstop_m = lay.upstop_face_m
        self.guide_face_m = BEAM_HALF_WIDTH_M

        # compiled-kernel buffers; the state's per-segment arrays are views of ``seg``
        self.laws_c = self.laws.constants
        self.wheel_c = np.array([self.k_start, self.c_start, self.k_guide, self.c_guide, self.running_face_m,
                                 self.upstop_m, self.guide_face_m])
        self.geo = np.zeros((len(self.proj_sites), GEO_COLS))
        self.geo[:, 15] = -1.0  # no row known yet
        self.seg = np.zeros((len(SEGMENT_ROWS), self.n_seg))
        self.tot = np.zeros(len(TOTALS))
        self._id = np.zeros(self.n_seg)
        self._iq = np.zeros(self.n_seg)
        self.wrench = np.zeros((model.nbody, 6))
        self.wheel_names = wheel_names(n_mod)
        self.state = PlantState(
            lev_gap_m=self.seg[SEG.lev_gap_m], lsm_gap_m=self.seg[SEG.lsm_gap_m], lateral_m=self.seg[SEG.lateral_m],
            speed_m_s=self.seg[SEG.speed_m_s], station_m=self.seg[SEG.station_m],
            wheel_force_n=np.zeros(len(self.wheel_names)), wrench=self.wrench[self.body_id])
        rows, geom, newton, prof, ser = self.alignment.tables
        lateral_limit_m, station_min_m, station_max_m = self.check_limits()
        self.irr_table, irr_spacing_m = plant_table(params, self.alignment.length_m)
        self.ladder_track = LadderTrack(self.laws, n_seg=self.n_seg, timestep_s=model.opt.timestep)
        self.spans = Spans(params.guideway, track_length_m=self.alignment.length_m, n_points=len(self.proj_sites),
                           dt_s=float(model.opt.timestep))
        self.point_load_n = np.zeros((len(self.proj_sites), 2))
        self.eddy_c = eddy_brake_constants(params, self.n_seg)  # the emergency's trigger: set_emergency
        self.eddy_s = eddy_brake_state()
        self.field_c = field_constants(params)  # a demagnetisation (faults.demagnetisation_*): plant_field
        self.field = field_rows(self.n_seg)
        self._demagnetised = params.faults.demagnetisation_s > 0.0
        self.kernel = bundle(
            PlantKernel, proj_sites=self.proj_sites, lev_sites=self.lev_sites, lsm_sites=self.lsm_sites,
            wheel_sites=self.wheel_sites, guide_sites=self.guide_sites, track_rows=rows, track_geom=geom,
            track_newton=newton, track_prof=prof, track_ser=ser, gap_sum_m=self.gap_sum_m, array_y_m=self.array_y,
            laws_c=self.laws_c, wheel_c=self.wheel_c, geo=self.geo, seg=self.seg, tot=self.tot,
            wheel_force_n=self.state.wheel_force_n, wrench=self.wrench, point_body=self.point_body,
            bodies=self.bodies, root_body=int(model.body_rootid[self.body_id]), aero_n_s2_m2=self.aero_n_s2_m2,
            aero_body=self.secondary_id, wind_c=self.wind_c, wind_table=self.wind_table,
            wind_path=self.wind_path, lateral_limit_m=lateral_limit_m, station_min_m=station_min_m,
            station_max_m=station_max_m, irr_table=self.irr_table, irr_spacing_m=irr_spacing_m,
            eds_circuit=params.magnets.eds_model == "circuit", ladder_c=self.ladder_track.constants,
            ladder=self.ladder_track.state, gw=self.spans.kernel, point_load_n=self.point_load_n,
            eddy_c=self.eddy_c, eddy_s=self.eddy_s, field_c=self.field_c, field=self.field)

    # ------------------------------------------------------------------ one step

    def apply(self, data: mujoco.MjData, id_pu, iq_pu) -> PlantState:
        """Compute every force for the current state and write ``data.xfrc_applied``.

        Call after ``mj_step1`` (positions and velocities current) and before ``mj_step2``.
        ``id_pu``, ``iq_pu``: LSM winding currents per unit of ``lsm.i_ref_a``, held over the
        step; scalars (one drive) or (n_seg,) arrays (the current each segment's drive carries).
        """
        self.sense(data)
        return self.apply_forces(data, id_pu, iq_pu)

    def set_time(self, t: float) -> None:
        """The period's time ``t`` (s): the crosswind of the steps that follow (:func:`plant_wind`; calm: nothing,
        and no kernel call, which the Python reference loop would pay for every period)."""
        if self._windy:
            plant_wind(self.kernel, t)
            self.state.wind_speed_m_s = float(self.tot[TOT.wind_speed_m_s])

    def set_field_time(self, t: float) -> None:
        """The period's time ``t`` (s) for the arrays' field, before that period's :meth:`sense` (:func:`plant_field`;
        no demagnetisation: nothing, and no kernel call)."""
        if self._demagnetised:
            plant_field.py_func(self.kernel, t)

    def sense(self, data: mujoco.MjData) -> PlantState:
        """Update the geometry: gaps, lateral offsets, speeds and stations per segment (truth)."""
        plant_sense(self.kernel, data.site_xpos, data.cvel, data.subtree_com)
        st = self.state
        st.centre_station_m = float(self.tot[TOT.centre_station_m])
        st.centre_speed_m_s = float(self.tot[TOT.centre_speed_m_s])
        return st

    def apply_forces(self, data: mujoco.MjData, id_pu, iq_pu) -> PlantState:
        """Forces from the geometry of the last :meth:`sense`, written to ``data.xfrc_applied``.

        ``id_pu``, ``iq_pu``: scalars or (n_seg,) arrays of per-unit currents.
        """
        st = self.state
        self._id[:] = id_pu
        self._iq[:] = iq_pu
        plant_forces(self.kernel, data.site_xpos, data.xipos, self._id, self._iq)
        for b in self.bodies:
            data.xfrc_applied[b] = self.wrench[b]
        t = self.tot
        for name in TOTALS[:TOT.centre_station_m]:  # the force totals (the centre's station and speed: sense)
            setattr(st, name, float(t[getattr(TOT, name)]))
        return st

    def set_emergency(self, emergency_s: float | None) -> None:
        """The emergency brake's trigger (s; None: none) that applies the eddy-current brake
        (``brake.eddy_on_emergency``; :mod:`maglev_mj.eddy_brake`)."""
        self.eddy_c[:] = eddy_brake_constants(self.params, self.n_seg, emergency_s)

    def update_eddy_brake(self, terminals, time_s: float) -> None:
        """The eddy-current brake at the start of the period at ``time_s`` from the drives' ``terminals`` of that
        period (the reference loop's call of :func:`~maglev_mj.eddy_brake.eddy_brake_update`)."""
        eddy_brake_update.py_func(self.eddy_c, self.eddy_s, terminals, time_s)

    def step_guideway(self) -> None:
        """Advance the flexible girders over one physics step under the loads of the last
        :meth:`apply_forces` (call it with each ``mj_step2``; a rigid guideway: nothing, and no kernel call,
        which in the Python reference loop is a tenth of its period)."""
        if self.spans.n_units:
            plant_guideway_step(self.kernel)

    # ------------------------------------------------------------------ helpers

    def electrical_angle_rad(self) -> float:
        """True electrical angle theta_e = k x of the arrays, x the mean segment station (rad)."""
        return WAVENUMBER_PER_M * self.state.centre_station_m

    def flux_linkage_wb(self) -> float:
        """PM flux linkage psi (Wb) from the thrust law by power balance (physics.md)."""
        return self.state.thrust_per_pu_n / (1.5 * WAVENUMBER_PER_M * self.params.lsm.i_ref_a)

    def check(self, data: mujoco.MjData) -> str | None:
        """A reason to stop if the state has diverged or left the guideway, else None."""
        code, i = self.failure_code(data)
        return self.failure_reason(code, i, data.time)

    def failure_code(self, data: mujoco.MjData) -> tuple[int, int]:
        """``(code, segment)`` of :func:`plant_failure` for the state of the last :meth:`sense`."""
        code, i = plant_failure(self.kernel, data.qpos, data.qvel)
        return int(code), int(i)

    def check_limits(self) -> tuple[float, float, float]:
        """(lateral limit, lowest and highest centre station) of :func:`plant_failure` (m).

        The lateral limit is three guidance travels beyond the track centre, plus what the
        chassis geometry puts between a segment and its wheels in the alignment's tightest
        curve: a rigid module is a chord, so with its guidance wheels on the beam a segment at
        x sits ``kappa ((wheelbase/2)^2 - x^2) / 2`` inward of them (28 mm for a 2.6 m wheelbase
        in a 25 m curve) -- a module riding on its wheels there has not left the guideway.
        """
        half = self.params.vehicle.length_m / 2
        al = self.alignment
        n = max(2, int(al.length_m / 0.5) + 1)
        kappa = float(np.max(np.abs(al.curvature(np.linspace(0.0, al.length_m, n)))))
        wb2 = (self.params.wheels.wheelbase_m / 2) ** 2
        chord = kappa * max(max(wb2 - x * x, 0.0) for x in self.layout.segment_x_m) / 2
        return (3.0 * self.params.wheels.guidance_travel_m + chord, half - 1.0, al.length_m - half + 1.0)

    def failure_reason(self, code: int, i: int, time_s: float) -> str | None:
        """The one-line reason for a :func:`plant_failure` code (None for 0)."""
        st = self.state
        names = self.segment_names()
        t = time_s
        if code == FAIL_NONE:
            return None
        if code == FAIL_NOT_FINITE:
            return f"state is not finite at t = {t:.4f} s"
        if code == FAIL_LEV_GAP:
            return (f"segment {names[i]}: levitation gap {st.lev_gap_m[i] * 1e3:.1f} mm < 0 at t = {t:.4f} s "
                    "(array struck the ladder track)")
        if code == FAIL_LSM_GAP:
            return (f"segment {names[i]}: LSM gap {st.lsm_gap_m[i] * 1e3:.1f} mm < 0 at t = {t:.4f} s "
                    "(array struck the LSM stator)")
        if code == FAIL_LATERAL:
            limit = self.check_limits()[0]
            return (f"segment {names[i]}: lateral displacement {st.lateral_m[i] * 1e3:.1f} mm beyond "
                    f"{limit * 1e3:.0f} mm at t = {t:.4f} s (vehicle left the guideway)")
        if code == FAIL_STATION:
            return (f"primary: station {st.centre_station_m:.2f} m beyond the guideway "
                    f"(0 to {self.alignment.length_m:g} m) at t = {t:.4f} s")
        return f"unknown failure code {code} at t = {t:.4f} s"

    def segment_names(self) -> list[str]:
        n_mod, n = self.n_modules, self.params.magnets.segments_per_side
        return [f"{module_prefix(m, n_mod)}{s}_{i}" for m in range(n_mod) for s in SIDES for i in range(n)]
