"""Guideway alignment: plan geometry, vertical profile, guideway frame and projection.

Sign conventions (the whole package refers to these)
----------------------------------------------------
World frame: x east, y north, z up (right-handed); lengths in m, angles in rad.

Station ``s`` (m): distance along the centreline measured in plan (its horizontal
projection), 0 at the start of the first element. The centreline starts at the world
origin heading +x. The vertical profile is ``z(s) = grade * s``, so ``grade`` is rise
over run and the 3-D length of the centreline up to ``s`` is ``s * sqrt(1 + grade**2)``.
Element lengths and curvatures are plan quantities. Before ``s = 0`` and after the end
the centreline continues straight along the end tangents (same grade).

Heading ``psi(s)``: direction of travel in plan, measured from +x, counter-clockwise
positive, not wrapped. Curvature ``kappa(s) = dpsi/ds`` (1/m): > 0 turns left, < 0 right.

Guideway frame at station ``s`` (orthonormal, right-handed), origin ``c(s)`` on the
centreline, with ``w = sqrt(1 + grade**2)``:

* ``t(s) = (cos psi, sin psi, grade) / w``: tangent, direction of travel, includes grade;
* ``n(s) = z_up x t_horizontal = (-sin psi, cos psi, 0)``: lateral, horizontal, to the LEFT;
* ``u(s) = t x n = (-grade cos psi, -grade sin psi, 1) / w``: up (world +z on a flat track).

Guideway coordinates of a world point ``p`` are ``(s, lat, vert)`` with
``p = c(s) + lat * n(s) + vert * u(s)``: ``s`` is the station whose normal plane
(spanned by n and u) contains ``p``, ``lat`` > 0 left of the centreline, ``vert`` > 0
above it. Rotation matrices ``R = [t n u]`` (columns) map guideway to world axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Union

import numba
import numpy as np
from .params import TrackParams

__all__ = ["Straight", "Arc", "Clothoid", "Element", "Alignment"]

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
_GL_T_NB = np.ascontiguousarray(_GL_T)   # module-level arrays are compile-time constants in numba
_GL_W_NB = np.ascontiguousarray(_GL_W)
_GL_T1 = np.append(_GL_T, 1.0)          # ... plus the end node, for the end heading
_GL_W1 = np.append(_GL_W, 0.0)
_GL_PHASE = np.array([_GL_T1, _GL_T1 ** 2])     # [k0 u, c u^2 / 2] @ this = heading


def _check(name: str, value: float, *, positive: bool = False) -> None:
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        raise ValueError(f"{name} = {value!r}: must be finite and {'> 0' if positive else '>= 0'}")


@dataclass(frozen=True)
class Straight:
    """Straight of plan length ``length_m`` (m); curvature 0."""

    length_m: float

    def __post_init__(self) -> None:
        _check("length_m", self.length_m)

    @property
    def kappa_start(self) -> float:
        """Curvature at the element start (1/m)."""
        return 0.0

    @property
    def kappa_end(self) -> float:
        """Curvature at the element end (1/m)."""
        return 0.0


@dataclass(frozen=True)
class Arc:
    """Circular arc of plan length ``length_m`` (m) and radius ``radius_m`` (m).

    ``turn`` = +1 turns left (curvature +1/R), -1 turns right (curvature -1/R).
    """

    length_m: float
    radius_m: float
    turn: int = 1

    def __post_init__(self) -> None:
        _check("length_m", self.length_m)
        _check("radius_m", self.radius_m, positive=True)
        if self.turn not in (1, -1):
            raise ValueError(f"turn = {self.turn!r}: must be +1 (left) or -1 (right)")

    @property
    def kappa_start(self) -> float:
        """Curvature at the element start (1/m)."""
        return self.turn / self.radius_m

    @property
    def kappa_end(self) -> float:
        """Curvature at the element end (1/m)."""
        return self.turn / self.radius_m


@dataclass(frozen=True)
class Clothoid:
    """Transition of plan length ``length_m`` (m), curvature linear in s (1/m) from
    ``kappa_start`` to ``kappa_end``."""

    length_m: float
    kappa_start: float
    kappa_end: float

    def __post_init__(self) -> None:
        _check("length_m", self.length_m)
        if not (math.isfinite(self.kappa_start) and math.isfinite(self.kappa_end)):
            raise ValueError("clothoid curvatures must be finite")


Element = Union[Straight, Arc, Clothoid]


# --------------------------------------------------------------------------- local curves


def _local_xy(u: np.ndarray, k0: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Plan position (complex x + iy, m) at local station ``u`` (m) of a curve that starts
    at the origin heading +x with curvature ``k0 + c*u`` (k0 in 1/m, c in 1/m^2): the
    integral of exp(i*(k0*t + c*t^2/2)) over t in [0, u], by Gauss-Legendre (exact to
    rounding on rows, see ``_PIECE_RAD``). Arguments of shape (n,); returns shape (n,).
    """
    t = u[:, None] * _GL_T
    return (np.exp(1j * (t * (k0[:, None] + 0.5 * c[:, None] * t))) @ _GL_W) * u


@numba.njit(cache=True)
def _local_xy_scalar(u, k0, c):
    """Compiled :func:`_local_xy` for one station: (x, y) in m."""
    x = y = 0.0
    for j in range(_GL_T_NB.shape[0]):
        t = u * _GL_T_NB[j]
        th = t * (k0 + 0.5 * c * t)
        x += _GL_W_NB[j] * math.cos(th)
        y += _GL_W_NB[j] * math.sin(th)
    return x * u, y * u


@numba.njit(cache=True)
def project_point(rows, geom, newton, grade, x, y, z):
    """Compiled :meth:`Alignment.project` of one world point (m): ``(s, lat, vert)`` (m).

    ``rows``, ``geom``, ``newton``: :attr:`Alignment.tables` (locating circles, row
    geometry, rows Newton must finish). Same method as :meth:`Alignment.project`.
    """
    s, lat, vert, _ = project_point_near(rows, geom, newton, grade, x, y, z, -1)
    return s, lat, vert


@numba.njit(cache=True, inline="always")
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


@numba.njit(cache=True, inline="always")
def project_point_near(rows, geom, newton, grade, x, y, z, r_guess):
    """:func:`project_point` warm-started at row ``r_guess`` (-1: none); also returns the row.

    On a level track a straight or circular row is exact in closed form: if the point
    projects inside the guessed row's station range, that is the projection (it is unique
    within the tube), and the scan over all rows is skipped. A point moving along the
    track stays in its row for many steps, so this is the usual case.
    """
    if r_guess >= 0 and grade == 0.0 and not newton[r_guess]:
        uj, lj = _on_circle(rows[r_guess], x, y)
        if rows[r_guess, 6] <= uj <= rows[r_guess, 7]:
            return rows[r_guess, 5] + uj, lj, z, r_guess
    best, r, s, lat = math.inf, 0, 0.0, 0.0
    for j in range(rows.shape[0]):
        uj, lj = _on_circle(rows[j], x, y)
        loa, hia, weight, s_a = rows[j, 6], rows[j, 7], rows[j, 8], rows[j, 5]
        score = math.hypot(lj, weight * (min(max(uj, loa), hia) - uj))
        if score < best:
            best, r, s, lat = score, j, s_a + uj, lj
    if grade == 0.0 and not newton[r]:
        return s, lat, z, r
    # Newton on the exact geometry, moving to the next row when the station leaves a row
    w = math.hypot(1.0, grade)
    u = s - geom[r, 0]
    n_rows = geom.shape[0]
    s0 = a = b = dz = 0.0
    for attempt in range(n_rows):
        s0, lo, hi, x0, y0, psi0, k0, c = geom[r]
        c0, sn0 = math.cos(psi0), math.sin(psi0)
        qx = (x - x0) * c0 + (y - y0) * sn0
        qy = (y - y0) * c0 - (x - x0) * sn0
        for _ in range(_NEWTON_MAX_IT):
            lx, ly = _local_xy_scalar(u, k0, c)
            th = u * (k0 + 0.5 * c * u)
            ct, st = math.cos(th), math.sin(th)
            a = (qx - lx) * ct + (qy - ly) * st
            b = (qy - ly) * ct - (qx - lx) * st
            dz = z - grade * (s0 + u)
            kappa = k0 + c * u
            step = (a + grade * dz) / (1.0 + grade * grade - kappa * b)
            u += step
            if abs(step) < _NEWTON_LAST_M:
                a, b, dz = a - step * (1.0 - kappa * b), b - step * kappa * a, dz - grade * step
                break
        move = int(u > hi + _JOINT_EPS_M) - int(u < lo - _JOINT_EPS_M)
        if move == 0 or attempt == n_rows - 1:
            break
        r += move
        u += s0 - geom[r, 0]
    return s0 + u, b, (dz - grade * a) / w, r


@numba.njit(cache=True, inline="always")
def project_heading_near(rows, geom, newton, grade, x, y, z, r_guess):
    """:func:`project_point_near` plus the plan heading there: ``(s, lat, vert, row, cos psi, sin psi)``.

    On straight and circular rows of a level track the heading comes from the projection
    itself (the centre-to-point direction), with no trigonometry and no row search; on the
    rows Newton finishes, from the row's heading polynomial.
    """
    s, lat, vert, r = project_point_near(rows, geom, newton, grade, x, y, z, r_guess)
    if grade == 0.0 and not newton[r]:
        xa, ya, ca, sa, ka = rows[r, 0], rows[r, 1], rows[r, 2], rows[r, 3], rows[r, 4]
        if ka == 0.0:
            return s, lat, vert, r, ca, sa
        dx, dy = x - xa, y - ya
        vr, vi = 1.0 - ka * (dy * ca - dx * sa), ka * (dx * ca + dy * sa)
        h = math.sqrt(vr * vr + vi * vi)  # (vr, vi) / h = (cos, sin) of the turn since the anchor
        cf, sf = vr / h, vi / h
        return s, lat, vert, r, ca * cf - sa * sf, sa * cf + ca * sf
    u = s - geom[r, 0]
    psi = geom[r, 5] + u * (geom[r, 6] + 0.5 * geom[r, 7] * u)
    return s, lat, vert, r, math.cos(psi), math.sin(psi)


@numba.njit(cache=True, inline="always")
def heading_axes(cs, sn, grade, inv_w):
    """Guideway axes ``(tx, ty, tz, nx, ny, nz, ux, uy, uz)`` from the plan heading's
    ``cs = cos psi``, ``sn = sin psi`` and ``inv_w = 1 / sqrt(1 + grade**2)``: columns
    t, n, u of :meth:`Alignment.frame` (the origin is not needed by the plant)."""
    return (cs * inv_w, sn * inv_w, grade * inv_w, -sn, cs, 0.0, -grade * cs * inv_w, -grade * sn * inv_w,
            inv_w)


def _pieces(element: Element) -> list[tuple[float, float, float]]:
    """(length m, start curvature 1/m, curvature rate 1/m^2) of the rows of one element."""
    length, k0, k1 = element.length_m, element.kappa_start, element.kappa_end
    count = max(1, math.ceil(length * max(abs(k0), abs(k1)) / _PIECE_RAD))
    c = (k1 - k0) / length
    step = length / count
    return [(step, k0 + c * step * j, c) for j in range(count)]


# --------------------------------------------------------------------------- alignment


class Alignment:
    """A guideway centreline: plan elements in sequence plus a constant grade.

    Parameters
    ----------
    elements : sequence of :class:`Straight`, :class:`Arc`, :class:`Clothoid`, in travel
        order from the origin (heading +x). Zero-length elements are dropped.
    grade : rise over run, z = grade * s (dimensionless).

    Internally the centreline is a table of rows: the straight extension before s = 0,
    the elements cut into pieces turning at most ``_PIECE_RAD``, and the straight
    extension after the end. A row has a start station, start pose and curvature
    k0 + c*u over its local station u.
    """

    def __init__(self, elements: Sequence[Element], *, grade: float = 0.0) -> None:
        if not math.isfinite(grade):
            raise ValueError(f"grade = {grade!r}: must be finite")
        self._elements = tuple(e for e in elements if e.length_m > 0)
        if not self._elements:
            raise ValueError("an alignment needs at least one element of positive length")
        self._grade = float(grade)
        self._w = math.hypot(1.0, grade)
        self._build_rows()

    @classmethod
    def from_params(cls, track: TrackParams) -> "Alignment":
        """Straight in, [clothoid 0 -> k], arc, [clothoid k -> 0], straight out, where
        k = +-1/arc_radius_m (+ for ``turn == "left"``) and the clothoids of length
        ``transition_m`` are taken out of ``arc_length_m``."""
        turn = 1 if track.turn == "left" else -1
        k = turn / track.arc_radius_m
        tr = track.transition_m
        if 2 * tr > track.arc_length_m:
            raise ValueError(f"transition_m = {tr}: two transitions must fit in arc_length_m")
        elements: list[Element] = [Straight(track.straight_in_m)]
        if tr > 0:
            elements.append(Clothoid(tr, 0.0, k))
        elements.append(Arc(track.arc_length_m - 2 * tr, track.arc_radius_m, turn))
        if tr > 0:
            elements.append(Clothoid(tr, k, 0.0))
        elements.append(Straight(track.straight_out_m))
        return cls(elements, grade=track.grade)

    def _build_rows(self) -> None:
        pieces = [(0.0, 0.0, 0.0)] + [p for e in self._elements for p in _pieces(e)] + [(0.0, 0.0, 0.0)]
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
        self._e0c = self._e0.conj()
        # rows evaluated in closed form by Newton: lines and arcs not too flat for
        # (e^{i k0 u} - 1) / (i k0), whose rounding is ~1e-16 / |k0| m
        self._closed = (c == 0) & ((k0 == 0) | (np.abs(k0) >= _K_MIN))
        self._is_line = (k0 == 0).astype(float)
        self._inv_ik0 = np.where(k0 == 0, 0, 1 / (1j * np.where(k0 == 0, 1, k0)))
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
        self._newton_rows = newton
        self._exact = self._grade == 0.0 and not newton.any()
        # Station ranges for picking a row. Approximate rows are padded by a bound on the
        # station error of their circle for |lat| <= 10 m (heading error over half the row
        # times 10 m plus the half length). The extensions count as points (the track
        # ends) with weight 1, so the track itself wins where an extension passes near it.
        dpsi = np.abs(c) * length ** 2 / 8 + np.where(line, np.abs(ka) * length / 2, 0.0)
        pad = np.where(approx, dpsi * (10.0 + length / 2) + 1e-3, 0.0)
        ext = ~(np.isfinite(lo) & np.isfinite(hi))
        lo_s = np.where(ext, s0, s0 + lo - pad)
        hi_s = np.where(ext, s0, s0 + hi + pad)
        weight = np.where(ext, 1.0, _OUT_WEIGHT)
        ka = np.where(line, 0.0, ka)
        # With (a, b) the point in the anchor frame (along, left) and k the anchor curvature,
        # one matrix product gives per row vi = k a, vr = 1 - k b (centre-to-point vector
        # over the radius, rotated), and the station and lateral parts of line rows.
        ca, sa = np.cos(psia), np.sin(psia)
        xa, ya = za.real, za.imag
        zero = np.zeros(n)
        a_m, a_c = np.array([ca, sa, zero]), -(xa * ca + ya * sa)      # a = a_m . p + a_c
        b_m, b_c = np.array([-sa, ca, zero]), xa * sa - ya * ca
        circle = ~line
        inv_k = np.where(circle, 1.0 / np.where(circle, ka, 1.0), 0.0)
        sa_ = s0 + ua
        # blocks: vi, vr, then the line part of the station plus the anchor station, and
        # the line part of the lateral plus 1/k (circles: lat = 1/k - |v|/k)
        blocks = [(ka * a_m, ka * a_c), (-ka * b_m, 1.0 - ka * b_c),
                  (line * a_m, line * a_c + sa_), (line * b_m, line * b_c + inv_k)]
        self._loc_m = np.concatenate([m.T for m, _ in blocks])            # (4 * rows, 3)
        self._loc_c = np.concatenate([o for _, o in blocks])              # (4 * rows,)
        self._loc_rows = (inv_k, -inv_k, lo_s, hi_s, weight)
        self._bcast: dict[int, tuple[np.ndarray, ...]] = {}
        self._rows_nb = np.ascontiguousarray(np.column_stack(
            [xa, ya, ca, sa, ka, sa_, lo_s - sa_, hi_s - sa_, weight]), dtype=float)
        self._geom_nb = np.ascontiguousarray(np.column_stack(
            [s0, lo, hi, z0.real, z0.imag, psi0, k0, c]), dtype=float)
        self._newton_nb = np.ascontiguousarray(newton, dtype=np.bool_)

    # ----------------------------------------------------------------- properties

    @property
    def elements(self) -> tuple[Element, ...]:
        """The elements, in travel order (zero-length ones dropped)."""
        return self._elements

    @property
    def grade(self) -> float:
        """Constant grade, rise over run."""
        return self._grade

    @property
    def length_m(self) -> float:
        """Plan length of the alignment (m): station of its end."""
        return self._length

    @property
    def joints_m(self) -> np.ndarray:
        """Stations (m) of the joints between consecutive elements, shape (n_elements - 1,)."""
        return self._joints.copy()

    def __repr__(self) -> str:
        return f"Alignment({list(self._elements)!r}, grade={self._grade!r})"

    # ----------------------------------------------------------------- centreline

    def _plan_eval(self, r: np.ndarray, u: np.ndarray):
        """Plan position (complex, m), heading (rad) and curvature (1/m) at local station
        ``u`` (m) of rows ``r``; arrays of shape (n,)."""
        k0, c = self._k0[r], self._c[r]
        xy = self._z0[r] + self._e0[r] * _local_xy(u, k0, c)
        return xy, self._psi0[r] + u * (k0 + 0.5 * c * u), k0 + c * u

    def _at(self, s):
        s = np.asarray(s, dtype=float)
        flat = s.reshape(-1)
        r = np.searchsorted(self._bounds, flat, side="right")
        xy, psi, kappa = self._plan_eval(r, flat - self._s0[r])
        return s, xy.reshape(s.shape), psi.reshape(s.shape), kappa.reshape(s.shape)

    def position(self, s) -> np.ndarray:
        """Centreline point c(s) (m), shape ``s.shape + (3,)``, at stations ``s`` (m)."""
        s, xy, _, _ = self._at(s)
        return np.stack([xy.real, xy.imag, self._grade * s], axis=-1)

    def tangent(self, s) -> np.ndarray:
        """Unit tangent t(s), shape ``s.shape + (3,)``, at stations ``s`` (m); includes the grade."""
        _, _, psi, _ = self._at(s)
        return np.stack([np.cos(psi), np.sin(psi), np.full_like(psi, self._grade)], axis=-1) / self._w

    def lateral(self, s) -> np.ndarray:
        """Unit horizontal lateral n(s) to the left of travel, shape ``s.shape + (3,)``."""
        _, _, psi, _ = self._at(s)
        return np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)], axis=-1)

    def heading(self, s):
        """Plan heading psi(s) (rad, from +x, counter-clockwise, unwrapped), shape ``s.shape``."""
        _, _, psi, _ = self._at(s)
        return psi if psi.ndim else float(psi)

    def curvature(self, s):
        """Plan curvature kappa(s) (1/m, > 0 turning left), shape ``s.shape``; the value
        of the element starting at a joint, 0 beyond the ends."""
        _, _, _, kappa = self._at(s)
        return kappa if kappa.ndim else float(kappa)

    def frame(self, s) -> tuple[np.ndarray, np.ndarray]:
        """Guideway frame at stations ``s`` (m): origin c(s), shape ``s.shape + (3,)`` (m),
        and rotation R, shape ``s.shape + (3, 3)``, whose columns are t, n, u."""
        s, xy, psi, _ = self._at(s)
        g, w = self._grade, self._w
        cs, sn = np.cos(psi), np.sin(psi)
        t = np.stack([cs / w, sn / w, np.full_like(psi, g / w)], axis=-1)
        n = np.stack([-sn, cs, np.zeros_like(psi)], axis=-1)
        u = np.stack([-g * cs / w, -g * sn / w, np.full_like(psi, 1.0 / w)], axis=-1)
        origin = np.stack([xy.real, xy.imag, g * s], axis=-1)
        return origin, np.stack([t, n, u], axis=-1)

    def polyline(self, *, spacing_m: float = 0.25, lateral_m: float = 0.0,
                 vertical_m: float = 0.0) -> np.ndarray:
        """Points (m), shape (n, 3), of the curve offset ``lateral_m`` (m) along n and
        ``vertical_m`` (m) along u from the centreline, from s = 0 to the end, at equally
        spaced stations at most ``spacing_m`` (m) apart."""
        _check("spacing_m", spacing_m, positive=True)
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

        Method: each row is replaced by its osculating circle at mid-station (exact for
        straights and arcs) and the point projected on all of them in closed form (atan2
        about the centre). The row minimising hypot(lat, 1e4 * station distance outside
        the row) is kept; that score bounds the distance to the row's nearest end from
        above, so within the tube the true row wins. With a grade, or next to clothoids,
        Newton on the exact geometry finishes, moving to the next row when the station
        leaves a row.
        """
        p = np.asarray(points, dtype=float)
        if p.shape[-1:] != (3,) or p.ndim > 2:
            raise ValueError(f"points must have shape (n, 3) or (3,), not {p.shape}")
        single = p.ndim == 1
        p = p.reshape(-1, 3)
        n = len(p)
        loc_c, inv_k, neg_inv_k, lo_s, hi_s, weight, cols = self._constants(n)
        loc = np.dot(self._loc_m, p.T)
        loc += loc_c
        vi, vr, s, lat = loc.reshape(4, len(self._s0), n)      # each (rows, n)
        u = np.arctan2(vi, vr)
        u *= inv_k
        s += u                                       # station on each row's circle or line
        u = np.hypot(vi, vr)
        u *= neg_inv_k
        lat += u                                     # lateral offset: (1 - |v|) / k, or b
        out = np.maximum(s, lo_s)
        np.minimum(out, hi_s, out=out)
        out -= s                                     # station distance outside the row
        out *= weight
        r = np.hypot(lat, out).argmin(axis=0)
        s, lat = s[r, cols], lat[r, cols]
        if self._exact or (self._grade == 0.0 and not self._newton_rows[r].any()):
            vert = p[:, 2].copy()
        else:
            s, lat, vert = self._newton(p, r, s - self._s0[r])
        if single:
            return float(s[0]), float(lat[0]), float(vert[0])
        return s, lat, vert

    def _constants(self, n: int) -> tuple[np.ndarray, ...]:
        """Row constants of :meth:`project` broadcast to (rows, n), cached per n (numpy
        operations on equal shapes are several times cheaper than broadcasting ones)."""
        got = self._bcast.get(n)
        if got is None:
            got = tuple(np.repeat(v[:, None], n, axis=1) for v in (self._loc_c, *self._loc_rows))
            got += (np.arange(n),)
            if len(self._bcast) < 64:
                self._bcast[n] = got
        return got

    def _newton(self, p: np.ndarray, r: np.ndarray, u: np.ndarray):
        """Solve f = (p - c(s)).t(s) = 0 by Newton from local stations ``u`` (m) of rows
        ``r``, moving between rows as needed; returns (s, lat, vert) (m), shape (n,).

        In plan offsets of p from c(s) -- a along the plan tangent, b along n, dz above --
        f * w = a + grade * dz and d(f * w)/ds = -(1 + grade^2 - kappa * b).
        """
        g, n = self._grade, len(u)
        zc = p[:, 0] + 1j * p[:, 1]
        lin = np.empty((n, 2))
        passes = len(self._s0)
        for attempt in range(passes):
            k0, c, s0 = self._k0[r], self._c[r], self._s0[r]
            q = (zc - self._z0[r]) * self._e0c[r]            # points in the row start frame
            dz0 = p[:, 2] - g * s0
            closed = self._closed[r].all()
            if closed:
                inv_ik0, line = self._inv_ik0[r], self._is_line[r]
            for _ in range(_NEWTON_MAX_IT):
                if closed:                           # lines and arcs: (e^{i k0 u} - 1) / (i k0)
                    rot = np.exp(1j * (k0 * u))
                    xy = (rot - 1.0) * inv_ik0 + u * line
                else:                                # exp(i heading) at the nodes of [0, u], u
                    np.multiply(k0, u, out=lin[:, 0])
                    np.multiply(0.5 * c * u, u, out=lin[:, 1])
                    e = np.exp(1j * (lin @ _GL_PHASE))
                    xy, rot = (e @ _GL_W1) * u, e[:, -1]
                d = (q - xy) * rot.conj()            # a + ib
                a, b, dz = d.real, d.imag, dz0 - g * u
                kappa = k0 + c * u
                step = (a + g * dz) / (1.0 + g * g - kappa * b)
                u = u + step
                if np.abs(step).max(initial=0.0) < _NEWTON_LAST_M:
                    a, b, dz = a - step * (1.0 - kappa * b), b - step * kappa * a, dz - g * step
                    break
            fwd = u > self._hi[r] + _JOINT_EPS_M
            back = u < self._lo[r] - _JOINT_EPS_M
            if not (fwd.any() or back.any()) or attempt == passes - 1:
                break
            s = s0 + u
            r = r + fwd - back.astype(int)
            u = s - self._s0[r]
        return s0 + u, b, (dz - g * a) / self._w

    def project_scalar(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """:meth:`project` of one point (x, y, z) (m) by the compiled kernel
        :func:`project_point`; returns ``(s, lat, vert)`` (m) as floats, equal to
        :meth:`project` to ~1e-12 m."""
        rows, geom, newton = self.tables
        s, lat, vert = project_point(rows, geom, newton, self._grade, float(x), float(y), float(z))
        return float(s), float(lat), float(vert)

    @property
    def tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row tables of the compiled kernels: locating circles (n, 9), geometry (n, 8)
        ``(s0, lo, hi, x0, y0, psi0, k0, c)``, and the rows Newton finishes (n,) bool."""
        return self._rows_nb, self._geom_nb, self._newton_nb

