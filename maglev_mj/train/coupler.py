"""The couplers' force law: a bar pinned in each car body's end, a draft gear with slack, a centred swing.

Coupler ``i`` joins car ``i`` (ahead) to car ``i + 1``. Its bar runs from the front pivot B of the
car behind to the rear pivot A of the car ahead (the massless mounts of
:data:`maglev_mj.model.COUPLER_MOUNTS`); ``d = A - B``, ``r = |d|``, ``e = d / r`` (forward).

* **Draft gear** (along the bar): extension ``x = r - coupler.length_m``; within the slack
  (``|x| <= slack/2``) no force; beyond it the spring-damper ``F = k (x -+ slack/2) + c dr/dt``,
  unilateral (it pushes apart only in compression and pulls together only in tension, as a
  wheel leaves its rail). ``F > 0`` is **tension**: car i is pulled back by ``-F e`` at A, car i+1
  forward by ``+F e`` at B. This is the recorded ``coupler_force_n/<i>``.
* **Swing** (articulation): against each car body the bar swings horizontally by
  ``psi = atan2(e.y, e.x)`` and vertically by ``phi = atan2(e.z, e.x)`` (the car's axes).
  Horizontally a centring spring ``coupler.yaw_stiffness_n_m_rad``; both ways a stop of
  ``coupler.stop_stiffness_n_m_rad`` beyond ``yaw_limit_rad`` / ``pitch_limit_rad`` (vertically the
  bar is free within its limit). The bar is massless: the moments the two pivots put on it
  (their parts across the bar) are balanced by a pair of forces across it, ``f = d x M / r^2`` at
  A, and every force and moment goes back to the cars as its reaction, so the couplers conserve
  momentum and angular momentum exactly.

Timing: the force acting over a PWM period is computed once per period, after every car has
finished the one before, from the mounts' poses and velocities MuJoCo last computed (at the
start of the last physics step) extrapolated over that step to the period's start. It is held
over the period as the plant holds its forces over a physics step: with one physics step per
period (``sim.physics_substeps = 1``, the default), the coupler is evaluated at each step, as
every other force; the draft gear's period (about 3.8 Hz for two 18 t cars on 5 MN/m) is 1300
steps long.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba.types import float64, int64  # noqa: F401  (the bundles' field types)

from ..bundles import bundle, index_map, inlined
from ..params import Params

__all__ = ["CarLink", "CouplerKernel", "Couplers", "coupler_forces", "COUPLER_CONSTANTS", "CPC"]

COUPLER_CONSTANTS = ("stiffness_n_m", "damping_n_s_m", "half_slack_m", "length_m", "yaw_stiffness_n_m_rad",
                     "yaw_limit_rad", "pitch_limit_rad", "stop_stiffness_n_m_rad", "step_s")
CPC = index_map("CouplerConstants", COUPLER_CONSTANTS)  #: constant name -> index in ``CouplerKernel.c``


class CarLink(NamedTuple):
    """One car's MuJoCo arrays the couplers read and write (views of its ``mjData``), and the ids of its
    front and rear coupler mounts and of its root body (``cvel`` is about that root's subtree centre of mass)."""

    xpos: float64[:, :]
    xmat: float64[:, :]
    cvel: float64[:, :]
    subtree_com: float64[:, :]
    xfrc_applied: float64[:, :]
    front: int64
    rear: int64
    root: int64


class CouplerKernel(NamedTuple):
    """The couplers' constants ``c`` (:data:`CPC`), and per coupler (n_cars - 1,): ``force_n`` the draft gear's
    tension (N, > 0 pulling) and ``swing_rad`` the bar's larger horizontal swing against its two cars (rad,
    >= 0), both of the force now acting; ``rows`` (n_rows, 2 (n_cars - 1)) the recorded samples (the forces,
    then the swings)."""

    c: float64[:]
    force_n: float64[:]
    swing_rad: float64[:]
    rows: float64[:, :]


@inlined
def _pivot(link, body, dt):
    """World position (3 values) of a mount, extrapolated by ``dt`` (s), and its velocity (3 values)."""
    r = link.root
    w0, w1, w2 = link.cvel[body, 0], link.cvel[body, 1], link.cvel[body, 2]
    px, py, pz = link.xpos[body, 0], link.xpos[body, 1], link.xpos[body, 2]
    rx, ry, rz = px - link.subtree_com[r, 0], py - link.subtree_com[r, 1], pz - link.subtree_com[r, 2]
    vx = link.cvel[body, 3] + w1 * rz - w2 * ry
    vy = link.cvel[body, 4] + w2 * rx - w0 * rz
    vz = link.cvel[body, 5] + w0 * ry - w1 * rx
    return px + dt * vx, py + dt * vy, pz + dt * vz, vx, vy, vz


@inlined
def _swing_moment(link, body, ex, ey, ez, c):
    """The moment (3 values, world, N m) the pivot of ``body`` puts on the bar along ``e``, and the horizontal swing (rad)."""
    m = link.xmat[body]
    # the car's axes (columns of its rotation matrix): x forward, y left, z up
    dx = ex * m[0] + ey * m[3] + ez * m[6]
    dy = ex * m[1] + ey * m[4] + ez * m[7]
    dz = ex * m[2] + ey * m[5] + ez * m[8]
    psi = math.atan2(dy, dx)
    phi = math.atan2(dz, dx)
    lim_y, lim_p, k_stop = c[CPC.yaw_limit_rad], c[CPC.pitch_limit_rad], c[CPC.stop_stiffness_n_m_rad]
    m_yaw = c[CPC.yaw_stiffness_n_m_rad] * psi
    if abs(psi) > lim_y:
        m_yaw += k_stop * (psi - lim_y if psi > 0.0 else psi + lim_y)
    m_pitch = 0.0
    if abs(phi) > lim_p:
        m_pitch = k_stop * (phi - lim_p if phi > 0.0 else phi + lim_p)
    # restoring: -m_yaw about the car's z, +m_pitch about its y
    return (-m_yaw * m[2] + m_pitch * m[1], -m_yaw * m[5] + m_pitch * m[4], -m_yaw * m[8] + m_pitch * m[7],
            abs(psi))


@numba.njit(cache=True)
def coupler_forces(links, ck, dt):
    """Every coupler's force law into the mounts' ``xfrc_applied`` (module docstring), and ``ck.force_n``,
    ``ck.swing_rad``. ``links``: a tuple of :class:`CarLink`, lead first; ``dt``: the extrapolation (s)."""
    c = ck.c
    k, damp, s, length = c[CPC.stiffness_n_m], c[CPC.damping_n_s_m], c[CPC.half_slack_m], c[CPC.length_m]
    for i in range(len(links) - 1):
        a, b = links[i], links[i + 1]
        ax, ay, az, vax, vay, vaz = _pivot(a, a.rear, dt)
        bx, by, bz, vbx, vby, vbz = _pivot(b, b.front, dt)
        dx, dy, dz = ax - bx, ay - by, az - bz
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        ex, ey, ez = dx / r, dy / r, dz / r
        x = r - length
        rate = (vax - vbx) * ex + (vay - vby) * ey + (vaz - vbz) * ez
        f = 0.0
        if x > s:
            f = max(k * (x - s) + damp * rate, 0.0)
        elif x < -s:
            f = min(k * (x + s) + damp * rate, 0.0)
        ma0, ma1, ma2, swa = _swing_moment(a, a.rear, ex, ey, ez, c)
        mb0, mb1, mb2, swb = _swing_moment(b, b.front, ex, ey, ez, c)
        # the moments' parts across the bar (a pinned bar carries no torsion)
        pa = ma0 * ex + ma1 * ey + ma2 * ez
        ma0, ma1, ma2 = ma0 - pa * ex, ma1 - pa * ey, ma2 - pa * ez
        pb = mb0 * ex + mb1 * ey + mb2 * ez
        mb0, mb1, mb2 = mb0 - pb * ex, mb1 - pb * ey, mb2 - pb * ez
        t0, t1, t2 = ma0 + mb0, ma1 + mb1, ma2 + mb2
        r2 = r * r
        # the force on the bar at A balancing them (d x f = -M), -it at B
        fx, fy, fz = (dy * t2 - dz * t1) / r2, (dz * t0 - dx * t2) / r2, (dx * t1 - dy * t0) / r2
        wa, wb = a.xfrc_applied[a.rear], b.xfrc_applied[b.front]
        wa[0], wa[1], wa[2] = -f * ex - fx, -f * ey - fy, -f * ez - fz
        wa[3], wa[4], wa[5] = -ma0, -ma1, -ma2
        wb[0], wb[1], wb[2] = f * ex + fx, f * ey + fy, f * ez + fz
        wb[3], wb[4], wb[5] = -mb0, -mb1, -mb2
        ck.force_n[i] = f
        ck.swing_rad[i] = max(swa, swb)


@inlined
def coupler_record(ck, row):
    """The couplers' force and swing now into ``ck.rows[row]``."""
    n = ck.force_n.shape[0]
    for i in range(n):
        ck.rows[row, i] = ck.force_n[i]
        ck.rows[row, n + i] = ck.swing_rad[i]


class Couplers:
    """The couplers of a consist of ``n_cars`` cars: constants from ``params.coupler``, state and a recording of
    ``n_rows`` samples. ``kernel``: the :class:`CouplerKernel`."""

    def __init__(self, params: Params, *, n_cars: int, n_rows: int):
        cp = params.coupler
        consts = dict(stiffness_n_m=cp.stiffness_n_m, damping_n_s_m=cp.damping_n_s_m, half_slack_m=cp.slack_m / 2,
                      length_m=cp.length_m, yaw_stiffness_n_m_rad=cp.yaw_stiffness_n_m_rad,
                      yaw_limit_rad=cp.yaw_limit_rad, pitch_limit_rad=cp.pitch_limit_rad,
                      stop_stiffness_n_m_rad=cp.stop_stiffness_n_m_rad, step_s=params.timestep_s)
        self.n = n_cars - 1
        self.kernel = bundle(CouplerKernel, c=np.array([consts[k] for k in COUPLER_CONSTANTS]),
                             force_n=np.zeros(self.n), swing_rad=np.zeros(self.n),
                             rows=np.full((n_rows, 2 * self.n), np.nan))

    def channel_names(self) -> list[str]:
        """The recorded columns, in ``rows`` order: ``coupler_force_n/<i>``, then ``coupler_swing_rad/<i>``."""
        return [f"coupler_force_n/{i}" for i in range(self.n)] + [f"coupler_swing_rad/{i}" for i in range(self.n)]
