"""Guideway alignment: plan geometry, vertical profile, cant, guideway frame and projection.

Sign conventions (the whole package refers to these)
----------------------------------------------------
World frame: x east, y north, z up (right-handed); lengths in m, angles in rad.

Station ``s`` (m): distance along the centreline measured in plan (its horizontal
projection), 0 at the start of the first element. The centreline starts at the world
origin heading +x, at height 0. Element lengths and curvatures are plan quantities.
Before ``s = 0`` and after the end the centreline continues straight along the end
tangents (same grade, same cant).

Heading ``psi(s)``: direction of travel in plan, measured from +x, counter-clockwise
positive, not wrapped. Curvature ``kappa(s) = dpsi/ds`` (1/m): > 0 turns left, < 0 right.

Vertical profile ``z(s)`` (m): piecewise quadratic in the plan station; the grade
``g(s) = dz/ds`` (rise over run) is continuous. Tangent grades meet at points of vertical
intersection (:class:`VerticalCurve`, station ``s_i``, grade ``g_i`` after it) and are joined
there by a parabolic vertical curve of radius ``R_i`` (m), ``d2z/ds2 = (g_i - g_{i-1}) / L_i``
over ``L_i = R_i |g_i - g_{i-1}|`` centred on ``s_i``. A crest has ``g_i < g_{i-1}``.

Cant (superelevation) ``cant_rad`` >= 0 of a curve: positive raises the OUTER rail, the one
away from the centre of curvature, so the guideway floor tilts down towards the centre:
on a left turn (kappa > 0) the right side is raised, on a right turn the left side. As a
signed roll of the guideway frame about its tangent (right-hand rule about t, so positive
roll raises the LEFT side): ``roll = -sign(kappa) * cant_rad``. On a clothoid the roll
ramps linearly in ``s`` between its ends' values (an S-curve passes through zero roll);
:class:`Clothoid` holds the signed rolls of its ends, :class:`Arc` its cant.

Guideway frame at station ``s`` (orthonormal, right-handed), origin ``c(s)`` on the
centreline, with ``w = sqrt(1 + g**2)``, ``g = g(s)``, ``phi = roll(s)``:

* ``t(s) = (cos psi, sin psi, g) / w``: tangent, direction of travel, includes the grade;
* ``n0 = z_up x t_horizontal = (-sin psi, cos psi, 0)``, ``u0 = t x n0 = (-g cos psi, -g sin psi, 1) / w``:
  the frame before roll (n0 horizontal, to the LEFT; u0 up);
* ``n(s) = cos phi n0 + sin phi u0``: lateral, to the left (horizontal on an uncanted track);
* ``u(s) = -sin phi n0 + cos phi u0``: up (world +z on a flat uncanted track).

The roll turns n and u within the normal plane, so it does not change the station a
point projects to. Guideway coordinates of a world point ``p`` are ``(s, lat, vert)`` with
``p = c(s) + lat * n(s) + vert * u(s)``: ``s`` is the station whose normal plane
(spanned by n and u) contains ``p``, ``lat`` > 0 left of the centreline, ``vert`` > 0
above it. Rotation matrices ``R = [t n u]`` (columns) map guideway to world axes.
"""

from __future__ import annotations

import math
from typing import Sequence

import numba
import numpy as np

from .bundles import inlined
from .params import TrackParams, add_model_check
from .track_elements import (STEP_TOL, Arc, Clothoid, CurveSpan, Element, Straight, VerticalCurve,
                             check_length, elements_from_params)

__all__ = ["Straight", "Arc", "Clothoid", "Element", "VerticalCurve", "CurveSpan", "Alignment",
           "project_point", "project_point_near", "project_axes_near", "heading_axes"]

# Anchor curvatures below this (1/m) are located as lines: the circle formula's lateral,
# (1 - |.|)/k, would lose ~2e-16/k m. Such rows (radius > 100 km) are finished by Newton.
_K_MIN = 1e-5
# Newton stops after a station step below _NEWTON_LAST_M (m): the error left, ~kappa*step^2
# with kappa <~ 0.1 1/m, is below 1e-13 m; the offsets are then carried to first order.
_NEWTON_LAST_M = 1e-6
_NEWTON_MAX_IT = 30
_JOINT_EPS_M = 1e-9        # overshoot past a row end tolerated before moving on (m)
# Weight of the station distance outside a row against |lat| when picking the row; large,
# so that rounding in lat cannot pick a neighbouring row for a point just past its end.
_OUT_WEIGHT = 1e4
# Rows are element pieces over which |curvature| * length <= _PIECE_RAD. On such a piece the
# 8-node Gauss-Legendre rule integrates exp(i*heading) to rounding (error term ~1e-23 * L).
_PIECE_RAD = 1.0
_GL_NODES = 8
_gl_x, _gl_w = np.polynomial.legendre.leggauss(_GL_NODES)
_GL_T = 0.5 * (_gl_x + 1.0)             # nodes on [0, 1]
_GL_W = 0.5 * _gl_w                     # weights on [0, 1], sum 1
# Columns of the profile table (one row per alignment row, local station u from the row start):
# z = z0 + u (g0 + q u / 2), grade g0 + q u, roll r0 + dr u; flat = 1.0 where g0 == q == 0
# (the normal plane is vertical: the plan projection is the projection); plain = 1.0 on flat
# rows without roll that the locating circles give exactly (not finished by Newton); exact =
# 1.0 where the row's locating circle is the row itself (a straight or an arc): a point that
# projects inside its station range projects there, whatever its neighbours are.
PROF_Z0, PROF_G0, PROF_Q, PROF_R0, PROF_DR, PROF_FLAT, PROF_PLAIN, PROF_EXACT = range(8)
#: The approximate rows' station ranges are padded for points this close to the track, m; a
#: warm-started projection trusts its guessed row only this close to it.
_PAD_LAT_M = 10.0
# Columns of the plan-series table (one row per alignment row): cos and sin of the row's start
# heading psi0; for clothoid rows (c != 0) the power series of the plan curve about the row's
# mid-station um, in the row's start frame (:func:`_series_table`): the number of terms n, um (m),
# F(um) = x + iy (m), then n (even) complex coefficients (re, im) of exp(i theta(um + v)) in v and n
# of its integral from um, F(um + v) - F(um), divided by v. Straight and arc rows: n = 0.
SER_COS0, SER_SIN0, SER_N, SER_UM, SER_FX, SER_FY = range(6)
SER_COEF = 6
# The series keep terms until the rest is below 2**-56 of the row's half length (rounding) out to
# _SERIES_REACH half lengths from the mid-station: past each row end by half its length, beyond
# where Newton's final evaluation lies (in the row); at most _SERIES_MAX_TERMS terms.
_SERIES_REACH = 1.5
_SERIES_MAX_TERMS = 40
# --------------------------------------------------------------------------- local curves


def _local_xy(u: np.ndarray, k0: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Plan position (complex x + iy, m) at local station ``u`` (m) of a curve that starts
    at the origin heading +x with curvature ``k0 + c*u`` (k0 in 1/m, c in 1/m^2): the
    integral of exp(i*(k0*t + c*t^2/2)) over t in [0, u], by Gauss-Legendre (exact to
    rounding on rows, see ``_PIECE_RAD``). Arguments of shape (n,); returns shape (n,).
    """
    t = u[:, None] * _GL_T
    return (np.exp(1j * (t * (k0[:, None] + 0.5 * c[:, None] * t))) @ _GL_W) * u


def _series_table(length: np.ndarray, k0: np.ndarray, c: np.ndarray, psi0: np.ndarray) -> np.ndarray:
    """The plan-series table (rows, ``SER_COEF + 4 n_max``), columns :data:`SER_COS0` ...: per row
    cos and sin of the start heading ``psi0`` (rad), and on clothoid rows (``c != 0``) the Taylor
    series of the plan curve in the row's start frame about its mid-station ``um = length / 2``.

    With ``theta(u) = k0 u + c u^2 / 2``, ``E(u) = exp(i theta(u))`` and ``F(u)`` its integral from
    0 (:func:`_local_xy`): ``E(um + v) = sum_j e_j v^j`` with ``e_0 = E(um)``, ``e_1 = i km e_0``
    (``km = k0 + c um``), ``(j + 1) e_{j+1} = i (km e_j + c e_{j-1})`` (from ``E' = i (k0 + c u) E``),
    and ``F(um + v) = F(um) + v sum_j e_j v^j / (j + 1)``. An entire function: the terms fall
    like ``(|km| r + |c| r^2 / 2)^j / j!`` at distance r; on a row (``|kappa| L <= _PIECE_RAD``)
    about 17 terms reach rounding at 1.5 half lengths. ``F(um)`` is the 8-node Gauss-Legendre
    integral, exact to rounding on a row."""
    n_rows = length.size
    cols = [[math.cos(p), math.sin(p)] for p in psi0]     # math: the same libm as the kernels
    series: list[tuple[int, float, complex, np.ndarray, np.ndarray]] = []
    for i in range(n_rows):
        if c[i] == 0.0 or not np.isfinite(length[i]):
            series.append((0, 0.0, 0j, np.zeros(0, complex), np.zeros(0, complex)))
            continue
        um = 0.5 * float(length[i])
        km, ci = float(k0[i] + c[i] * um), float(c[i])
        e = [complex(np.exp(1j * um * (k0[i] + 0.5 * ci * um))), 0j]
        e[1] = 1j * km * e[0]
        reach = _SERIES_REACH * um
        tol = 2.0 ** -56 * um
        while True:
            j = len(e) - 1
            e.append(1j * (km * e[j] + ci * e[j - 1]) / (j + 1))
            # the rest after term n: bounded by the next few terms (they fall faster than geometrically)
            n = len(e) - 3
            rest = sum(abs(e[m]) * reach ** (m + 1) / (m + 1) for m in range(n, len(e)))
            if rest < tol and n >= 2:
                break
            if len(e) > _SERIES_MAX_TERMS + 2:
                raise ValueError(f"row {i}: the plan series needs more than {_SERIES_MAX_TERMS} terms")
        n += n % 2                                         # even: the kernel sums even and odd terms apart
        coef = np.array(e[:n])
        fm = complex(_local_xy(np.array([um]), k0[i:i + 1], c[i:i + 1])[0])
        series.append((n, um, fm, coef, coef / np.arange(1, n + 1)))
    n_max = max(s[0] for s in series)
    out = np.zeros((n_rows, SER_COEF + 4 * n_max))
    for i, (n, um, fm, coef, integ) in enumerate(series):
        out[i, :SER_COEF] = cols[i][0], cols[i][1], n, um, fm.real, fm.imag
        out[i, SER_COEF:SER_COEF + 2 * n:2], out[i, SER_COEF + 1:SER_COEF + 2 * n:2] = coef.real, coef.imag
        g0 = SER_COEF + 2 * n_max
        out[i, g0:g0 + 2 * n:2], out[i, g0 + 1:g0 + 2 * n:2] = integ.real, integ.imag
    return np.ascontiguousarray(out)


@inlined
def _series_xy(ser, r, u):
    """Plan position ``(x, y)`` (m) and heading ``(cos theta, sin theta)`` at local station ``u`` (m)
    of clothoid row ``r`` in its start frame, from its series (:func:`_series_table`): Horner sums
    in ``v^2`` of the even and the odd terms (eight independent chains of half the length), no
    trigonometry."""
    v = u - ser[r, SER_UM]
    w = v * v
    e0 = SER_COEF
    f0 = SER_COEF + (ser.shape[1] - SER_COEF) // 2
    er0 = ei0 = er1 = ei1 = fr0 = fi0 = fr1 = fi1 = 0.0
    for m in range(int(ser[r, SER_N]) // 2 - 1, -1, -1):
        j = 4 * m
        er0, ei0 = er0 * w + ser[r, e0 + j], ei0 * w + ser[r, e0 + j + 1]
        er1, ei1 = er1 * w + ser[r, e0 + j + 2], ei1 * w + ser[r, e0 + j + 3]
        fr0, fi0 = fr0 * w + ser[r, f0 + j], fi0 * w + ser[r, f0 + j + 1]
        fr1, fi1 = fr1 * w + ser[r, f0 + j + 2], fi1 * w + ser[r, f0 + j + 3]
    return (ser[r, SER_FX] + (fr0 + v * fr1) * v, ser[r, SER_FY] + (fi0 + v * fi1) * v,
            er0 + v * er1, ei0 + v * ei1)


# --------------------------------------------------------------------------- compiled projection


@numba.njit(cache=True)
def project_point(rows, geom, newton, prof, ser, x, y, z):
    """Compiled :meth:`Alignment.project` of one world point (m): ``(s, lat, vert)`` (m).

    ``rows``, ``geom``, ``newton``, ``prof``, ``ser``: :attr:`Alignment.tables` (locating circles,
    row geometry, rows Newton must finish, vertical profile and roll per row, plan series).
    """
    s, lat, vert, _ = project_point_near(rows, geom, newton, prof, ser, x, y, z, -1)
    return s, lat, vert


@numba.njit(cache=True)
def _project_many(rows, geom, newton, prof, ser, pts, out):
    """:func:`project_point_near` of each point of ``pts`` (n, 3) into ``out`` (n, 3), each
    warm-started at the previous point's row."""
    r = -1
    for i in range(pts.shape[0]):
        s, lat, vert, r = project_point_near(rows, geom, newton, prof, ser, pts[i, 0], pts[i, 1], pts[i, 2], r)
        out[i, 0], out[i, 1], out[i, 2] = s, lat, vert


@inlined
def _on_circle(row, x, y):
    """(station from the anchor, lateral offset) (m) of plan point (x, y) on a row's locating
    circle (or line): exact in closed form, atan2 about the centre."""
    xa, ya, ca, sa, ka = row[0], row[1], row[2], row[3], row[4]
    dx, dy = x - xa, y - ya
    a, b = dx * ca + dy * sa, dy * ca - dx * sa
    if ka == 0.0:
        return a, b
    vr, vi = 1.0 - ka * b, ka * a
    return math.atan2(vi, vr) / ka, (1.0 - math.sqrt(vi * vi + vr * vr)) / ka  # |v| ~ 1: no overflow to guard


@inlined
def _project_unrolled(rows, geom, newton, prof, ser, x, y, z, r_guess, s_guess):
    """``(s, lat0, vert0, row)``: station and offsets along n0, u0 (the frame before roll).

    ``s_guess`` (m; NaN: none): a station near the answer, e.g. a moving point's station
    extrapolated from its last two. Where Newton finishes (grades, clothoids and their
    neighbours) and ``s_guess`` lies in row ``r_guess``, Newton starts there instead of at the
    locating circle's estimate: a guess within ``_NEWTON_LAST_M`` takes one evaluation of the
    row instead of two. The answer is the same to Newton's tolerance (a different start, not a
    different solution: the row moves are the same).

    On a row of zero grade (``prof`` flat) a straight or circular row (``PROF_EXACT``, also
    beside a clothoid) is exact in closed form: if the point projects inside the guessed row's
    station range, that is the projection (it is unique within the tube), and the scan over
    all rows is skipped. A
    point moving along the track stays in its row for many steps, so this is the usual case.
    """
    if r_guess >= 0 and prof[r_guess, PROF_FLAT] != 0.0 and prof[r_guess, PROF_EXACT] != 0.0:
        uj, lj = _on_circle(rows[r_guess], x, y)
        if rows[r_guess, 6] <= uj <= rows[r_guess, 7]:
            return rows[r_guess, 5] + uj, lj, z - prof[r_guess, PROF_Z0], r_guess
    r = -1
    u = s = lat = 0.0
    if r_guess >= 0 and (newton[r_guess] or prof[r_guess, PROF_FLAT] == 0.0):
        ug = s_guess - geom[r_guess, 0]
        if geom[r_guess, 1] <= ug <= geom[r_guess, 2]:  # False for NaN
            r, u = r_guess, ug
    if r < 0 and r_guess >= 0:
        uj, lj = _on_circle(rows[r_guess], x, y)
        # inside the guessed row's (padded) station range and its tube: Newton starts there, no scan
        if rows[r_guess, 6] <= uj <= rows[r_guess, 7] and abs(lj) <= _PAD_LAT_M:
            r, s, lat = r_guess, rows[r_guess, 5] + uj, lj
            u = s - geom[r, 0]
    if r < 0:
        best, r, s, lat = math.inf, 0, 0.0, 0.0
        for j in range(rows.shape[0]):
            uj, lj = _on_circle(rows[j], x, y)
            loa, hia, weight, s_a = rows[j, 6], rows[j, 7], rows[j, 8], rows[j, 5]
            score = math.hypot(lj, weight * (min(max(uj, loa), hia) - uj))
            if score < best:
                best, r, s, lat = score, j, s_a + uj, lj
        if prof[r, PROF_FLAT] != 0.0 and not newton[r]:
            return s, lat, z - prof[r, PROF_Z0], r
        u = s - geom[r, 0]
    # Newton on f(u) = (p - c).t w = a + g dz (a along the plan tangent, dz above c), moving
    # to the next row when the station leaves a row; f' = -(1 + g^2 - kappa b - q dz)
    n_rows = geom.shape[0]
    s0 = a = b = dz = g = 0.0
    last_move = 0
    for attempt in range(n_rows):
        s0, lo, hi, x0, y0 = geom[r, 0], geom[r, 1], geom[r, 2], geom[r, 3], geom[r, 4]
        k0, c = geom[r, 6], geom[r, 7]
        z0, g0, q = prof[r, PROF_Z0], prof[r, PROF_G0], prof[r, PROF_Q]
        c0, sn0 = ser[r, SER_COS0], ser[r, SER_SIN0]
        qx = (x - x0) * c0 + (y - y0) * sn0
        qy = (y - y0) * c0 - (x - x0) * sn0
        for _ in range(_NEWTON_MAX_IT):
            a, b, g, dz = _row_offsets(ser, r, qx, qy, z, u, k0, c, z0, g0, q)
            kappa = k0 + c * u
            step = (a + g * dz) / (1.0 + g * g - kappa * b - q * dz)
            u += step
            if abs(step) < _NEWTON_LAST_M:
                a, b, dz = a - step * (1.0 - kappa * b), b - step * kappa * a, dz - g * step
                g += q * step
                break
        move = int(u > hi + _JOINT_EPS_M) - int(u < lo - _JOINT_EPS_M)
        if move == 0 or attempt == n_rows - 1:
            break
        if move == -last_move:
            # sent back to the row it came from: the point lies in the sliver at the joint that
            # both rows' normals miss (a curvature change): its foot is the joint itself
            u = min(max(u, lo), hi)
            a, b, g, dz = _row_offsets(ser, r, qx, qy, z, u, k0, c, z0, g0, q)
            break
        r += move
        u += s0 - geom[r, 0]
        last_move = move
    return s0 + u, b, (dz - g * a) / math.sqrt(1.0 + g * g), r


@inlined
def _row_offsets(ser, r, qx, qy, z, u, k0, c, z0, g0, q):
    """``(a, b, g, dz)`` of a point at ``(qx, qy)`` in row ``r``'s start frame and height ``z`` against
    the row's point at local station ``u``: along and across its plan tangent, the grade there and
    the height above it (plan curvature ``k0 + c u``, profile ``z0 + u (g0 + q u / 2)``; a
    clothoid's plan curve from its series in ``ser``, :func:`_series_xy`)."""
    if c == 0.0:  # a straight or an arc in plan: closed form, no quadrature
        if k0 == 0.0:
            a, b = qx - u, qy
        else:
            th = u * k0
            ct, st = math.cos(th), math.sin(th)
            lx, ly = st / k0, st * st / (k0 * (1.0 + ct))  # (1 - cos) = sin^2 / (1 + cos): no cancellation
            a = (qx - lx) * ct + (qy - ly) * st
            b = (qy - ly) * ct - (qx - lx) * st
    else:
        lx, ly, ct, st = _series_xy(ser, r, u)
        a = (qx - lx) * ct + (qy - ly) * st
        b = (qy - ly) * ct - (qx - lx) * st
    return a, b, g0 + q * u, z - (z0 + u * (g0 + 0.5 * q * u))


@inlined
def _roll_cs(prof, r, u):
    """(cos, sin) of the roll at local station ``u`` (m) of row ``r``; no trigonometry uncanted."""
    roll = prof[r, PROF_R0] + prof[r, PROF_DR] * u
    if roll == 0.0:
        return 1.0, 0.0
    return math.cos(roll), math.sin(roll)


@inlined
def project_point_near(rows, geom, newton, prof, ser, x, y, z, r_guess):
    """:func:`project_point` warm-started at row ``r_guess`` (-1: none); also returns the row:
    ``(s, lat, vert, row)`` (m, m, m, -)."""
    s, lat0, vert0, r = _project_unrolled(rows, geom, newton, prof, ser, x, y, z, r_guess, math.nan)
    cr, sr = _roll_cs(prof, r, s - geom[r, 0])
    return s, cr * lat0 + sr * vert0, cr * vert0 - sr * lat0, r


@inlined
def project_axes_near(rows, geom, newton, prof, ser, x, y, z, r_guess, s_guess):
    """:func:`project_point_near` plus the guideway axes there (the columns of
    :meth:`Alignment.frame`): ``(s, lat, vert, row, tx, ty, tz, nx, ny, nz, ux, uy, uz)``;
    ``s_guess`` (m; NaN: none) a station near the answer (:func:`_project_unrolled`).

    On the plain rows (straight or circular, zero grade, no roll) the heading comes from the
    projection itself (the centre-to-point direction), with no trigonometry and no row
    search; elsewhere from the row's heading, grade and roll polynomials (:func:`heading_axes`).
    """
    s, lat0, vert0, r = _project_unrolled(rows, geom, newton, prof, ser, x, y, z, r_guess, s_guess)
    if prof[r, PROF_PLAIN] != 0.0:
        xa, ya, ca, sa, ka = rows[r, 0], rows[r, 1], rows[r, 2], rows[r, 3], rows[r, 4]
        if ka != 0.0:
            dx, dy = x - xa, y - ya
            vr, vi = 1.0 - ka * (dy * ca - dx * sa), ka * (dx * ca + dy * sa)
            h = math.sqrt(vr * vr + vi * vi)  # (vr, vi) / h = (cos, sin) of the turn since the anchor
            cf, sf = vr / h, vi / h
            ca, sa = ca * cf - sa * sf, sa * cf + ca * sf
        return s, lat0, vert0, r, ca, sa, 0.0, -sa, ca, 0.0, 0.0, 0.0, 1.0
    u = s - geom[r, 0]
    cr, sr = _roll_cs(prof, r, u)
    if geom[r, 6] == 0.0 and geom[r, 7] == 0.0:  # a straight: the start heading's (the same bits)
        cs, sn = ser[r, SER_COS0], ser[r, SER_SIN0]
    else:
        psi = geom[r, 5] + u * (geom[r, 6] + 0.5 * geom[r, 7] * u)
        cs, sn = math.cos(psi), math.sin(psi)
    tx, ty, tz, nx, ny, nz, ux, uy, uz = heading_axes(cs, sn, prof[r, PROF_G0] + prof[r, PROF_Q] * u, cr, sr)
    return s, cr * lat0 + sr * vert0, cr * vert0 - sr * lat0, r, tx, ty, tz, nx, ny, nz, ux, uy, uz


@inlined
def heading_axes(cs, sn, g, cr, sr):
    """Guideway axes ``(tx, ty, tz, nx, ny, nz, ux, uy, uz)``: columns t, n, u of
    :meth:`Alignment.frame`, from the plan heading's ``cs = cos psi``, ``sn = sin psi``, the
    grade ``g`` and the roll's ``cr = cos roll``, ``sr = sin roll`` (the origin is not needed
    by the plant)."""
    inv_w = 1.0 / np.sqrt(1.0 + g * g)  # np.sqrt: also for the arrays of Alignment.frame
    tx, ty, tz = cs * inv_w, sn * inv_w, g * inv_w
    ux0, uy0 = -g * cs * inv_w, -g * sn * inv_w        # u0 = (ux0, uy0, inv_w); n0 = (-sn, cs, 0)
    return (tx, ty, tz, -cr * sn + sr * ux0, cr * cs + sr * uy0, sr * inv_w,
            sr * sn + cr * ux0, -sr * cs + cr * uy0, cr * inv_w)


def _pieces(element: Element) -> list[tuple[float, float, float]]:
    """(length m, start curvature 1/m, curvature rate 1/m^2) of the rows of one element."""
    length, k0, k1 = element.length_m, element.kappa_start, element.kappa_end
    count = max(1, math.ceil(length * max(abs(k0), abs(k1)) / _PIECE_RAD))
    c = (k1 - k0) / length
    step = length / count
    return [(step, k0 + c * step * j, c) for j in range(count)]


def _cut(pieces: list[tuple[float, float, float]], start_m: float, cuts: np.ndarray):
    """``pieces`` (of an element starting at station ``start_m``) cut at the stations ``cuts``
    (m) inside them; each piece as (length m, start curvature 1/m, rate 1/m^2)."""
    out, s = [], start_m
    for length, k0, c in pieces:
        inner = cuts[(cuts > s + _JOINT_EPS_M) & (cuts < s + length - _JOINT_EPS_M)]
        edges = np.r_[s, inner, s + length]
        for a, b in zip(edges[:-1], edges[1:]):
            out.append((b - a, k0 + c * (a - s), c))
        s += length
    return out


# --------------------------------------------------------------------------- vertical profile


def _profile_pieces(grade: float, vertical: Sequence[VerticalCurve], length_m: float):
    """Pieces of z(s): ``(starts, refs, z, g, q)``, arrays of shape (pieces,): piece i holds
    from ``starts[i]`` (m; -inf for the first) on, ``z(s) = z_i + d (g_i + q_i d / 2)`` with
    ``d = s - refs[i]`` (m), z in m, g rise over run, q in 1/m. z(0) = 0.

    Raises ValueError naming ``vertical[i]`` for unordered or overlapping vertical curves,
    curves outside the track, and grade steps without a curve.
    """
    refs, zs, gs, qs = [0.0], [0.0], [float(grade)], [0.0]
    g_prev, last_end, last_station = float(grade), 0.0, -math.inf
    for i, vc in enumerate(vertical):
        where = f"vertical[{i}]"
        if vc.station_m <= last_station:
            raise ValueError(f"{where}.station_m = {vc.station_m!r}: stations must increase")
        last_station = vc.station_m
        dg = vc.grade - g_prev
        if abs(dg) <= STEP_TOL:
            g_prev = vc.grade
            continue
        if vc.radius_m == 0.0:
            raise ValueError(f"{where}.vertical_curve_radius_m = 0.0: the grade steps from {g_prev:g} to "
                             f"{vc.grade:g} at station {vc.station_m:g} m; join them by a vertical curve")
        half = 0.5 * vc.radius_m * abs(dg)
        a, b = vc.station_m - half, vc.station_m + half
        if a < last_end - _JOINT_EPS_M or b > length_m + _JOINT_EPS_M:
            raise ValueError(f"{where}.vertical_curve_radius_m = {vc.radius_m!r}: its vertical curve "
                             f"({a:g} to {b:g} m) overlaps the previous one or leaves the track (0 to {length_m:g} m)")
        for s_new, q_new in ((a, dg / (b - a)), (b, 0.0)):
            d = s_new - refs[-1]
            zs.append(zs[-1] + d * (gs[-1] + 0.5 * qs[-1] * d))
            gs.append(gs[-1] + qs[-1] * d)
            qs.append(q_new)
            refs.append(s_new)
        gs[-1] = float(vc.grade)                 # exactly the given tangent grade
        g_prev, last_end = vc.grade, b
    starts = np.r_[-math.inf, refs[1:]]
    return starts, np.array(refs), np.array(zs), np.array(gs), np.array(qs)


# --------------------------------------------------------------------------- alignment


class Alignment:
    """A guideway centreline: plan elements in sequence, a vertical profile and cant.

    Parameters
    ----------
    elements : sequence of :class:`Straight`, :class:`Arc`, :class:`Clothoid`, in travel
        order from the origin (heading +x). Zero-length elements are dropped.
    grade : rise over run at the start (constant without ``vertical``).
    vertical : :class:`VerticalCurve` points, stations increasing: the grade changes.

    Internally the centreline is a table of rows: the straight extension before s = 0,
    the elements cut into pieces turning at most ``_PIECE_RAD`` (and at the ends of
    vertical curves), and the straight extension after the end. A row has a start
    station, start pose, curvature k0 + c*u, and height, grade and roll polynomials over
    its local station u.
    """

    def __init__(self, elements: Sequence[Element], *, grade: float = 0.0,
                 vertical: Sequence[VerticalCurve] = ()) -> None:
        if not math.isfinite(grade):
            raise ValueError(f"grade = {grade!r}: must be finite")
        self._elements = tuple(e for e in elements if e.length_m > 0)
        if not self._elements:
            raise ValueError("an alignment needs at least one element of positive length")
        self._grade = float(grade)
        self._vertical = tuple(vertical)
        self._build_rows()

    @classmethod
    def from_params(cls, track: TrackParams) -> "Alignment":
        """The alignment of ``track``: its ``elements`` (see :func:`elements_from_params`) if
        given, else the three-piece test track: straight in, [clothoid 0 -> k], arc,
        [clothoid k -> 0], straight out, where k = +-1/arc_radius_m (+ for ``turn ==
        "left"``) and the clothoids of length ``transition_m`` are taken out of
        ``arc_length_m``. Raises ValueError naming the ``track.`` key at fault."""
        vertical = [VerticalCurve(v.station_m, v.grade, v.vertical_curve_radius_m) for v in track.vertical]
        if track.elements:
            elements = elements_from_params(track)
        else:
            turn = 1 if track.turn == "left" else -1
            k = turn / track.arc_radius_m
            tr = track.transition_m
            if 2 * tr > track.arc_length_m:
                raise ValueError(f"transition_m = {tr}: two transitions must fit in arc_length_m")
            elements = [Straight(track.straight_in_m)]
            if tr > 0:
                elements.append(Clothoid(tr, 0.0, k))
            elements.append(Arc(track.arc_length_m - 2 * tr, track.arc_radius_m, turn))
            if tr > 0:
                elements.append(Clothoid(tr, k, 0.0))
            elements.append(Straight(track.straight_out_m))
        try:
            return cls(elements, grade=track.grade, vertical=vertical)
        except ValueError as exc:
            raise ValueError(f"track.{exc}") from None

    def _build_rows(self) -> None:
        length_m = float(sum(e.length_m for e in self._elements))
        profile = _profile_pieces(self._grade, self._vertical, length_m)
        cuts = profile[0][1:]
        pieces, roll0, droll, s = [(0.0, 0.0, 0.0)], [self._elements[0].roll_start_rad], [0.0], 0.0
        for e in self._elements:
            mine = _cut(_pieces(e), s, cuts)
            rate = (e.roll_end_rad - e.roll_start_rad) / e.length_m
            u = 0.0
            for piece in mine:
                pieces.append(piece)
                roll0.append(e.roll_start_rad + rate * u)
                droll.append(rate)
                u += piece[0]
            s += e.length_m
        pieces.append((0.0, 0.0, 0.0))
        roll0.append(self._elements[-1].roll_end_rad)
        droll.append(0.0)
        length, k0, c = (np.array(v) for v in zip(*pieces))
        n = len(pieces)
        s0, z0, psi0 = np.zeros(n), np.zeros(n, complex), np.zeros(n)
        for i in range(1, n - 1):                    # chain start poses; row 0 starts at the origin
            end = _local_xy(length[i:i + 1], k0[i:i + 1], c[i:i + 1])[0]
            s0[i + 1] = s0[i] + length[i]
            z0[i + 1] = z0[i] + np.exp(1j * psi0[i]) * end
            psi0[i + 1] = psi0[i] + length[i] * (k0[i] + 0.5 * c[i] * length[i])
        self._length = float(s0[-1])
        self._joints = np.cumsum([e.length_m for e in self._elements])[:-1]
        lo, hi = np.zeros(n), length.copy()
        lo[0], hi[-1] = -np.inf, np.inf
        self._s0, self._lo, self._hi, self._k0, self._c = s0, lo, hi, k0, c
        self._z0, self._psi0, self._e0 = z0, psi0, np.exp(1j * psi0)
        self._bounds = s0[1:]                        # row of s = searchsorted(bounds, s, "right")
        # Locating circles: each row is replaced by its osculating circle (or line) at an
        # anchor, its mid-station (extensions: their start); exact for straights and arcs.
        ua = np.where(np.isfinite(hi), 0.5 * length, 0.0)
        za, psia, ka = self._plan_eval(np.arange(n), ua)
        line = np.abs(ka) < _K_MIN
        # rows the circles only approximate (clothoids, near-lines): they and their
        # neighbours (which may be picked instead) are finished by Newton
        approx = (c != 0) | (line & (ka != 0))
        newton = approx.copy()
        newton[:-1] |= approx[1:]
        newton[1:] |= approx[:-1]
        # Station ranges for picking a row. Approximate rows are padded by a bound on the
        # station error of their circle for |lat| <= 10 m (heading error over half the row
        # times 10 m plus the half length). The extensions count as points (the track
        # ends) with weight 1, so the track itself wins where an extension passes near it.
        dpsi = np.abs(c) * length ** 2 / 8 + np.where(line, np.abs(ka) * length / 2, 0.0)
        pad = np.where(approx, dpsi * (_PAD_LAT_M + length / 2) + 1e-3, 0.0)
        ext = ~(np.isfinite(lo) & np.isfinite(hi))
        lo_s = np.where(ext, s0, s0 + lo - pad)
        hi_s = np.where(ext, s0, s0 + hi + pad)
        weight = np.where(ext, 1.0, _OUT_WEIGHT)
        ka = np.where(line, 0.0, ka)
        sa_ = s0 + ua
        self._rows_nb = np.ascontiguousarray(np.column_stack(
            [za.real, za.imag, np.cos(psia), np.sin(psia), ka, sa_, lo_s - sa_, hi_s - sa_, weight]), dtype=float)
        self._geom_nb = np.ascontiguousarray(np.column_stack(
            [s0, lo, hi, z0.real, z0.imag, psi0, k0, c]), dtype=float)
        self._newton_nb = np.ascontiguousarray(newton, dtype=np.bool_)
        self._ser_nb = _series_table(length, k0, c, psi0)
        self._prof = self._profile_table(s0, profile, np.array(roll0), np.array(droll), newton, ~approx)

    @staticmethod
    def _profile_table(s0: np.ndarray, profile, roll0: np.ndarray, droll: np.ndarray,
                       newton: np.ndarray, exact: np.ndarray) -> np.ndarray:
        """The profile table (rows, 8), :data:`PROF_Z0` ... columns, from the pieces of z(s)
        (:func:`_profile_pieces`) at each row start ``s0`` (m), each row's roll polynomial,
        the rows Newton finishes ``newton`` and the rows their locating circles are ``exact``.
        The extension before s = 0 keeps the start grade (the first piece)."""
        starts, refs, zs, gs, qs = profile
        piece = np.searchsorted(starts, s0, side="right") - 1
        piece[0] = 0
        d = s0 - refs[piece]
        q = qs[piece]
        z = zs[piece] + d * (gs[piece] + 0.5 * q * d)
        g = gs[piece] + q * d
        flat = (g == 0.0) & (q == 0.0)
        plain = flat & (roll0 == 0.0) & (droll == 0.0) & ~newton
        return np.ascontiguousarray(np.column_stack([z, g, q, roll0, droll, flat, plain, exact]), dtype=float)

    # ----------------------------------------------------------------- properties

    @property
    def elements(self) -> tuple[Element, ...]:
        """The elements, in travel order (zero-length ones dropped)."""
        return self._elements

    @property
    def vertical(self) -> tuple[VerticalCurve, ...]:
        """The points of vertical intersection, in station order."""
        return self._vertical

    @property
    def grade(self) -> float:
        """Grade at the start, rise over run (the constant grade without vertical curves)."""
        return self._grade

    @property
    def length_m(self) -> float:
        """Plan length of the alignment (m): station of its end."""
        return self._length

    @property
    def joints_m(self) -> np.ndarray:
        """Stations (m) of the joints between consecutive elements, shape (n_elements - 1,)."""
        return self._joints.copy()

    @property
    def breaks_m(self) -> np.ndarray:
        """Stations (m) where the polynomials change (row starts: element joints, the cuts of
        long elements, the ends of vertical curves) in (0, length), plus 0 and the length."""
        return np.r_[0.0, self._s0[2:-1], self._length]

    def __repr__(self) -> str:
        return f"Alignment({list(self._elements)!r}, grade={self._grade!r}, vertical={list(self._vertical)!r})"

    def curves(self) -> list[CurveSpan]:
        """The curves, for the trip planner's curve limits: each maximal run of elements with
        curvature (a reverse curve through zero curvature inside a clothoid is one run), its
        tightest radius, the cant of its tightest element, its leading clothoid's length and the
        tightest element's extent."""
        out: list[CurveSpan] = []
        run: dict | None = None
        s = 0.0
        for e in self._elements:
            k = max(abs(e.kappa_start), abs(e.kappa_end))
            cant = max(abs(e.roll_start_rad), abs(e.roll_end_rad))
            if k == 0.0:
                run = None
            elif run is None:
                run = dict(from_m=s, to_m=s + e.length_m, radius_m=1.0 / k, cant_rad=cant,
                           entry_clothoid_m=e.length_m if isinstance(e, Clothoid) else 0.0,
                           arc_from_m=s, arc_to_m=s + e.length_m)
                tightest_is_arc = not isinstance(e, Clothoid)
                out.append(run)
            else:
                run["to_m"] = s + e.length_m
                # the tightest element; of equals, the arc (the clothoid leading into it reaches its curvature)
                if 1.0 / k < run["radius_m"] or (1.0 / k == run["radius_m"] and not tightest_is_arc
                                                 and not isinstance(e, Clothoid)):
                    run.update(radius_m=1.0 / k, cant_rad=cant, arc_from_m=s, arc_to_m=s + e.length_m)
                    tightest_is_arc = not isinstance(e, Clothoid)
            s += e.length_m
        return [CurveSpan(**r) for r in out]

    # ----------------------------------------------------------------- centreline

    def _plan_eval(self, r: np.ndarray, u: np.ndarray):
        """Plan position (complex, m), heading (rad) and curvature (1/m) at local station
        ``u`` (m) of rows ``r``; arrays of shape (n,)."""
        k0, c = self._k0[r], self._c[r]
        xy = self._z0[r] + self._e0[r] * _local_xy(u, k0, c)
        return xy, self._psi0[r] + u * (k0 + 0.5 * c * u), k0 + c * u

    def _at(self, s):
        """Stations ``s`` as an array, and there: plan position (complex), heading, curvature,
        height z (m), grade and roll (rad), each of ``s.shape``."""
        s = np.asarray(s, dtype=float)
        flat = s.reshape(-1)
        r = np.searchsorted(self._bounds, flat, side="right")
        u = flat - self._s0[r]
        xy, psi, kappa = self._plan_eval(r, u)
        pr = self._prof[r]
        z = pr[:, PROF_Z0] + u * (pr[:, PROF_G0] + 0.5 * pr[:, PROF_Q] * u)
        g = pr[:, PROF_G0] + pr[:, PROF_Q] * u
        roll = pr[:, PROF_R0] + pr[:, PROF_DR] * u
        return (s, *(v.reshape(s.shape) for v in (xy, psi, kappa, z, g, roll)))

    def position(self, s) -> np.ndarray:
        """Centreline point c(s) (m), shape ``s.shape + (3,)``, at stations ``s`` (m)."""
        _, xy, _, _, z, _, _ = self._at(s)
        return np.stack([xy.real, xy.imag, z], axis=-1)

    def tangent(self, s) -> np.ndarray:
        """Unit tangent t(s), shape ``s.shape + (3,)``, at stations ``s`` (m); includes the grade."""
        return self.frame(s)[1][..., 0]

    def lateral(self, s) -> np.ndarray:
        """Unit lateral n(s) to the left of travel, shape ``s.shape + (3,)`` (horizontal where uncanted)."""
        return self.frame(s)[1][..., 1]

    def heading(self, s):
        """Plan heading psi(s) (rad, from +x, counter-clockwise, unwrapped), shape ``s.shape``."""
        psi = self._at(s)[2]
        return psi if psi.ndim else float(psi)

    def curvature(self, s):
        """Plan curvature kappa(s) (1/m, > 0 turning left), shape ``s.shape``; the value
        of the element starting at a joint, 0 beyond the ends."""
        kappa = self._at(s)[3]
        return kappa if kappa.ndim else float(kappa)

    def grade_at(self, s):
        """Grade g(s) = dz/ds (rise over run), shape ``s.shape``."""
        g = self._at(s)[5]
        return g if g.ndim else float(g)

    def roll(self, s):
        """Roll of the guideway frame about t (rad, + raises the left side; on a curve
        ``-sign(kappa) * cant``), shape ``s.shape``."""
        roll = self._at(s)[6]
        return roll if roll.ndim else float(roll)

    def frame(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Guideway frame at stations ``s`` (m): origin c(s), shape ``s.shape + (3,)`` (m),
        and rotation R, shape ``s.shape + (3, 3)``, whose columns are t, n, u."""
        _, xy, psi, _, z, g, roll = self._at(s)
        axes = heading_axes.py_func(np.cos(psi), np.sin(psi), g, np.cos(roll), np.sin(roll))
        t, n, u = (np.stack(axes[3 * i:3 * i + 3], axis=-1) for i in range(3))
        origin = np.stack([xy.real, xy.imag, z], axis=-1)
        return origin, np.stack([t, n, u], axis=-1)

    def polyline(self, *, spacing_m: float = 0.25, lateral_m: float = 0.0,
                 vertical_m: float = 0.0) -> np.ndarray:
        """Points (m), shape (n, 3), of the curve offset ``lateral_m`` (m) along n and
        ``vertical_m`` (m) along u from the centreline, from s = 0 to the end, at equally
        spaced stations at most ``spacing_m`` (m) apart."""
        check_length("spacing_m", spacing_m, positive=True)
        s = np.linspace(0.0, self._length, max(2, math.ceil(self._length / spacing_m) + 1))
        origin, rot = self.frame(s)
        return origin + lateral_m * rot[:, :, 1] + vertical_m * rot[:, :, 2]

    # ----------------------------------------------------------------- projection

    def project(self, points):
        """Guideway coordinates of world points.

        ``points``: shape (n, 3) or (3,) (m). Returns ``(s, lat, vert)`` (m), each of shape
        (n,) (floats for one point): the station whose normal plane contains the point and
        the offsets along n (left +) and u (up +): ``p = c(s) + lat * n(s) + vert * u(s)``.
        Unique and continuous for points nearer the centreline than its smallest radius
        of curvature (and than any other part of the track); beyond the ends the straight
        extensions are used.

        Method (the compiled :func:`project_point_near`, each point warm-started at the
        previous one's row): each row is replaced by its osculating circle at mid-station
        (exact for straights and arcs) and the point projected on all of them in closed
        form (atan2 about the centre). The row minimising hypot(lat, 1e4 * station distance
        outside the row) is kept; that score bounds the distance to the row's nearest end
        from above, so within the tube the true row wins. On a grade, or next to clothoids,
        Newton on the exact geometry finishes, moving to the next row when the station
        leaves a row. The roll then turns (lat, vert) within the normal plane.
        """
        p = np.asarray(points, dtype=float)
        if p.shape[-1:] != (3,) or p.ndim > 2:
            raise ValueError(f"points must have shape (n, 3) or (3,), not {p.shape}")
        single = p.ndim == 1
        p = np.ascontiguousarray(p.reshape(-1, 3))
        out = np.empty_like(p)
        _project_many(*self.tables, p, out)
        if single:
            return float(out[0, 0]), float(out[0, 1]), float(out[0, 2])
        return out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy()

    def project_scalar(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """:meth:`project` of one point (x, y, z) (m) by the compiled kernel
        :func:`project_point`; returns ``(s, lat, vert)`` (m) as floats."""
        s, lat, vert = project_point(*self.tables, float(x), float(y), float(z))
        return float(s), float(lat), float(vert)

    @property
    def tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Row tables of the compiled kernels: locating circles (n, 9), geometry (n, 8)
        ``(s0, lo, hi, x0, y0, psi0, k0, c)``, the rows Newton finishes (n,) bool, the
        profile (n, 8): ``z0`` (m), ``g0``, ``q`` (1/m), roll ``r0`` (rad), ``dr`` (rad/m),
        ``flat`` (1.0: zero grade over the row), ``plain`` (1.0: flat, no roll, exact circle),
        ``exact`` (1.0: the locating circle is the row), columns :data:`PROF_Z0` ...
        :data:`PROF_EXACT`, and the plan series (n, 6 + 4 terms): cos and sin of the start
        heading and the clothoid rows' power series, columns :data:`SER_COS0` ...
        (:func:`_series_table`)."""
        return self._rows_nb, self._geom_nb, self._newton_nb, self._prof, self._ser_nb


def check_alignment(params, source: str) -> None:
    """The scenario check of :mod:`maglev_mj.params` for an alignment from elements or with a vertical
    profile: it must build (continuity, element tables); one line naming the element."""
    from .params import ScenarioError

    t = params.track
    if not (t.elements or t.vertical):
        return
    try:
        Alignment.from_params(t)
    except ValueError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


add_model_check(check_alignment)
