"""Flexible elevated girders: the bending modes of every span, integrated with the vehicle.

The guideway of ``[guideway] model = "flexible"`` is a row of identical Euler-Bernoulli girders
(:class:`~maglev_mj.params.GuidewayParams`) end to end along the station, from
``start_station_m``: each *unit* is one simply supported span (``support = "simple"``, unit
length L) or two spans continuous over a middle pier (``"continuous2"``, unit length 2L, pinned
at its three supports). A unit's deflection, vertical (along the guideway's up axis u, positive
up) and lateral (along n, positive left), is a sum over its bending modes,
``w(x, t) = sum_i q_i(t) phi_i(x)``, with the same mode shapes in both directions (same supports,
same mass) and the frequencies of each direction's EI:

* simple span: ``phi_n = sin(n pi x / L)``, ``omega_n = (n pi / L)^2 sqrt(EI / m)``;
* two-span continuous: antisymmetric modes ``sin(n pi x / L)`` over both spans (each span a
  simple span, the middle support a node: the simple span's frequencies) and symmetric modes,
  each span a pinned-clamped beam, ``phi = sin(b xi) - (sin bL / sinh bL) sinh(b xi)`` with
  ``xi`` the distance from the unit's nearer end and ``tan bL = tanh bL`` (bL = 3.9266, 7.0686,
  10.2102, ...), ``omega = b^2 sqrt(EI / m)``; the unit's modes are the first
  ``2 modes_per_span`` of both families by frequency.

Each modal coordinate obeys ``M_i (q'' + 2 zeta omega_i q' + omega_i^2 q) = Q_i`` with the modal
mass ``M_i = m int phi_i^2 dx`` and the modal force ``Q_i = sum_k F_k phi_i(x_k)`` of the point
loads F_k the vehicle puts on the girder (minus the forces the guideway puts on the vehicle,
:func:`spans_step`). It is integrated exactly over each physics step with the modal force held
over the step (the zero-order-hold discretisation of the damped oscillator, ``expm`` of its 2 x 2
system matrix): no stability limit, no numerical damping.

Self-weight is taken out by camber: the girder is built straight under its own weight, so only
the vehicle's loads deflect it (the modal coordinates start from the static deflection under the
vehicle's first loads, :func:`spans_step`, so a run does not begin with the girder ringing).
Torsion, shear deformation, rotary inertia, the piers and bearings, and the girder's axial
(longitudinal) response to thrust and drag are left out; both sides' loads act on one beam.

Kernel flow per physics step (:mod:`maglev_mj.plant`): :func:`spans_locate` and
:func:`spans_offset` per projected point inside ``plant_sense`` (the girder's deflection and its
rate seen by the moving point move its gaps, like an irregularity), ``plant_forces`` writes the
point loads, :func:`spans_step` advances every unit. The recorder reads :func:`girder_record`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba.types import float64, int64  # noqa: F401  (the bundle's field types)

from ..bundles import bundle, inlined
from ..channels import GIRDER_SCALAR
from ..params import GuidewayParams, ScenarioError, add_model_check

__all__ = ["SpanKernel", "Spans", "GIRDER_SCALARS", "N_GIRDER_SCALARS", "spans_locate", "spans_offset", "spans_step",
           "girder_record", "spans_drive", "symmetric_roots", "GRID_PER_SPAN"]

#: the recorder's girder scalars, in column order (:data:`maglev_mj.channels.GIRDER_SCALAR`)
GIRDER_SCALARS = tuple(GIRDER_SCALAR)
N_GIRDER_SCALARS = len(GIRDER_SCALARS)
#: evaluation points per span of the recorded maxima (span / GRID_PER_SPAN apart, midspan included)
GRID_PER_SPAN = 10
#: units either side of the one under the vehicle's centre whose grid the recorded maxima cover
RECORD_UNITS = 2
KIND_SINE, KIND_SYMMETRIC = 0, 1


class SpanKernel(NamedTuple):
    """The girders' modal state and constants for the compiled kernels (build with :class:`Spans`).

    ``n_units`` girder units of ``unit_m`` (m) from ``start_m``, spans of ``span_m``; ``nm`` modes
    per unit and direction (0 = vertical, 1 = lateral). Per mode: ``kind`` (0 sine, 1 symmetric),
    ``harmonic`` (n of a sine mode ``sin(n pi x / L)``, else 0), ``beta`` (1/m), ``ratio`` (sin bL / sinh bL), ``inv_mass`` (1/kg, modal mass m int phi^2);
    per direction and mode: ``omega`` (rad/s), ``inv_stiff`` (m/N, one over the modal stiffness),
    ``disc`` (2, nm, 6) the exact step ``q' = a11 q + a12 v + b1 f``, ``v' = a21 q + a22 v + b2 f`` (f = Q / M, m/s^2) over
    ``dt_s``. State (n_units, 2, nm): ``q`` (m), ``qd`` (m/s), ``force`` (N, the last step's modal
    forces). Per projected point: ``pt_unit`` (-1: off the girders), ``pt_phi``, ``pt_dphi`` (n_pts,
    nm) the shapes and slopes there, ``pt_w`` (n_pts, 2) the deflection there (m, up, left).
    ``grid_phi`` (nm, n_grid) the shapes at the recorded grid of a unit, ``mid_phi``
    (spans per unit, nm) at each span's midspan; ``started`` (1,): 0 until the first step; ``live``
    (4,): the lowest and highest unit ever loaded (only they can move: the rest are exactly at rest,
    so :func:`spans_step` skips them), then the range of units loaded at the last step.
    """

    n_units: int64
    nm: int64
    unit_m: float64
    span_m: float64
    start_m: float64
    dt_s: float64
    zeta: float64
    kind: int64[:]
    harmonic: int64[:]
    beta: float64[:]
    ratio: float64[:]
    inv_mass: float64[:]
    omega: float64[:, :]
    inv_stiff: float64[:, :]
    disc: float64[:, :, :]
    q: float64[:, :, :]
    qd: float64[:, :, :]
    force: float64[:, :, :]
    pt_unit: int64[:]
    pt_phi: float64[:, :]
    pt_dphi: float64[:, :]
    pt_w: float64[:, :]
    grid_phi: float64[:, :]
    mid_phi: float64[:, :]
    started: int64[:]
    live: int64[:]


# --------------------------------------------------------------------------- compiled kernels


@inlined
def _shape(gw, i, x):
    """(phi, dphi/dx) of mode ``i`` at ``x`` (m) from the unit's start."""
    b = gw.beta[i]
    if gw.kind[i] == KIND_SINE:
        return math.sin(b * x), b * math.cos(b * x)
    xi, sgn = (x, 1.0) if x <= gw.span_m else (gw.unit_m - x, -1.0)
    r = gw.ratio[i]
    return math.sin(b * xi) - r * math.sinh(b * xi), sgn * b * (math.cos(b * xi) - r * math.cosh(b * xi))


@numba.njit(cache=True)
def _symmetric_shapes(gw, k, x):
    """The symmetric modes' shapes and slopes at point ``k``, ``x`` (m) into its unit (a call of its own:
    inlined, the hyperbolic functions slowed the sine modes' loop of every point threefold)."""
    for i in range(gw.nm):
        if gw.harmonic[i] == 0:
            gw.pt_phi[k, i], gw.pt_dphi[k, i] = _shape(gw, i, x)


@inlined
def spans_locate(gw, k, station_m):
    """Find point ``k``'s unit at ``station_m`` (m) and its mode shapes there (``pt_unit``, ``pt_phi``, ``pt_dphi``)."""
    x = station_m - gw.start_m
    u = int(math.floor(x / gw.unit_m)) if x >= 0.0 else -1
    if u >= gw.n_units:
        u = -1
    gw.pt_unit[k] = u
    if u < 0:
        return
    x -= u * gw.unit_m
    # the sine modes sin(n theta), theta = pi x / L, by the angle-addition recurrence: one sin and one cos a point
    th = math.pi / gw.span_m
    s1, c1 = math.sin(th * x), math.cos(th * x)
    sn, cn = 0.0, 1.0
    n = 0
    for i in range(gw.nm):  # harmonics ascending: each sine mode a step or two of the recurrence
        h = gw.harmonic[i]
        while n < h:
            sn, cn = sn * c1 + cn * s1, cn * c1 - sn * s1
            n += 1
        gw.pt_phi[k, i] = sn
        gw.pt_dphi[k, i] = h * th * cn
    if gw.mid_phi.shape[0] > 1:  # two-span units: their symmetric modes (harmonic 0), out of line
        _symmetric_shapes(gw, k, x)


@inlined
def spans_offset(gw, k, speed_m_s):
    """The girder's surface at point ``k`` (after :func:`spans_locate`): ``(up_m, left_m, up_rate_m_s,
    left_rate_m_s)``, the deflection and its rate seen by the point moving at ``speed_m_s`` along
    the station (``dw/dt + dw/dx v``); all 0 off the girders. Stores the deflection in ``pt_w[k]``."""
    u = gw.pt_unit[k]
    if u < 0:
        gw.pt_w[k, 0] = 0.0
        gw.pt_w[k, 1] = 0.0
        return 0.0, 0.0, 0.0, 0.0
    wv = wl = rv = rl = 0.0
    q, qd = gw.q, gw.qd
    for i in range(gw.nm):
        ph, dph = gw.pt_phi[k, i], gw.pt_dphi[k, i]
        wv += q[u, 0, i] * ph
        wl += q[u, 1, i] * ph
        rv += qd[u, 0, i] * ph + q[u, 0, i] * dph * speed_m_s
        rl += qd[u, 1, i] * ph + q[u, 1, i] * dph * speed_m_s
    gw.pt_w[k, 0] = wv
    gw.pt_w[k, 1] = wl
    return wv, wl, rv, rl


@numba.njit(cache=True)
def spans_step(gw, load_n):
    """Advance every unit over ``dt_s`` under the point loads of this step.

    ``load_n`` (n_pts, 2): the force the guideway puts on the vehicle at each projected point
    (N, along u and n); the girder carries its opposite. The modal forces are held over the step
    (``force``); the first call sets every mode to its static response instead (camber: no
    ringing from the vehicle appearing on the girder at t = 0).
    """
    nm, f, live = gw.nm, gw.force, gw.live
    for u in range(live[2], live[3] + 1):  # last step's loaded units: their forces are gone
        for d in range(2):
            for i in range(nm):
                f[u, d, i] = 0.0
    lo, hi = gw.n_units, -1
    for k in range(gw.pt_unit.shape[0]):
        u = gw.pt_unit[k]
        if u >= 0:
            lo, hi = min(lo, u), max(hi, u)
    for u in range(lo, hi + 1):
        for d in range(2):
            for i in range(nm):
                f[u, d, i] = 0.0
    live[2], live[3] = lo, hi
    if hi >= 0:
        live[0], live[1] = min(live[0], lo), max(live[1], hi)
    for k in range(gw.pt_unit.shape[0]):
        u = gw.pt_unit[k]
        if u < 0:
            continue
        fu, fn = -load_n[k, 0], -load_n[k, 1]
        for i in range(nm):
            f[u, 0, i] += fu * gw.pt_phi[k, i]
            f[u, 1, i] += fn * gw.pt_phi[k, i]
    q, qd, c = gw.q, gw.qd, gw.disc
    if gw.started[0] == 0:
        gw.started[0] = 1
        for u in range(gw.n_units):
            for d in range(2):
                for i in range(nm):
                    q[u, d, i] = f[u, d, i] * gw.inv_stiff[d, i]
                    qd[u, d, i] = 0.0
        return
    for u in range(live[0], live[1] + 1):  # the units never loaded are exactly at rest
        for d in range(2):
            for i in range(nm):
                a = f[u, d, i] * gw.inv_mass[i]
                q0, v0 = q[u, d, i], qd[u, d, i]
                q[u, d, i] = c[d, i, 0] * q0 + c[d, i, 1] * v0 + c[d, i, 4] * a
                qd[u, d, i] = c[d, i, 2] * q0 + c[d, i, 3] * v0 + c[d, i, 5] * a


@numba.njit(cache=True)
def girder_record(gw, centre_station_m, n_modules, pts_per_module, out):
    """The girder channels now into ``out`` (:data:`N_GIRDER_SCALARS` + n_modules,), sags positive down.

    ``out``: :data:`GIRDER_SCALARS` -- midspan sag and lateral deflection (left) of the span under
    ``centre_station_m`` (0 off the girders), the largest sag on the grid of the units near the
    vehicle (:data:`RECORD_UNITS` either side of the one under its centre: the loaded ones and
    those it just left, where a girder's largest response is, below the critical speed 2 f1 L
    and up to well above it), the largest quasi-static sag (every mode's static response
    ``Q_i / K_i`` to the loads of the last step, same grid), the largest |vertical acceleration| on the grid (``Q/M - 2 zeta omega q' - omega^2 q``);
    then the mean sag under each magnet module's levitation points (``pts_per_module`` points each,
    module by module from point 0).
    """
    nm, q, qd, f = gw.nm, gw.q, gw.qd, gw.force
    x = centre_station_m - gw.start_m
    u = int(math.floor(x / gw.unit_m)) if x >= 0.0 else -1
    mid_v = mid_l = 0.0
    if 0 <= u < gw.n_units:
        j = min(int((x - u * gw.unit_m) / gw.span_m), gw.mid_phi.shape[0] - 1)
        for i in range(nm):
            mid_v += q[u, 0, i] * gw.mid_phi[j, i]
            mid_l += q[u, 1, i] * gw.mid_phi[j, i]
    sag_max = static_max = acc_max = 0.0
    n_grid = gw.grid_phi.shape[1]
    two_zeta = 2.0 * gw.zeta
    uc = min(max(u, 0), gw.n_units - 1) if x >= 0.0 else 0
    for u in range(max(uc - RECORD_UNITS, 0), min(uc + RECORD_UNITS + 1, gw.n_units)):
        for g in range(n_grid):
            w = ws = acc = 0.0
            for i in range(nm):
                ph = gw.grid_phi[i, g]
                w += q[u, 0, i] * ph
                ws += f[u, 0, i] * gw.inv_stiff[0, i] * ph
                om = gw.omega[0, i]
                acc += (f[u, 0, i] * gw.inv_mass[i] - two_zeta * om * qd[u, 0, i] - om * om * q[u, 0, i]) * ph
            sag_max = max(sag_max, -w)
            static_max = max(static_max, -ws)
            acc_max = max(acc_max, abs(acc))
    out[0], out[1], out[2], out[3], out[4] = -mid_v, mid_l, sag_max, static_max, acc_max
    for m in range(n_modules):
        s = 0.0
        for k in range(m * pts_per_module, (m + 1) * pts_per_module):
            s += gw.pt_w[k, 0]
        out[N_GIRDER_SCALARS + m] = -s / pts_per_module


@numba.njit(cache=True)
def spans_drive(gw, stations_m, loads_n, midspan_sag_m):
    """The girders alone under prescribed point loads: ``n_steps`` physics steps of
    :func:`spans_locate` + :func:`spans_step` (the moving-load problem, without a vehicle).

    ``stations_m`` (n_steps, n_pts) each point's station and ``loads_n`` (n_steps, n_pts, 2) the
    force on the vehicle there (so a weight W standing on the girder is ``+W`` along u) at each step;
    ``midspan_sag_m`` (n_steps,) receives the sag at the midspan of the first span after each step.
    """
    for t in range(stations_m.shape[0]):
        for k in range(stations_m.shape[1]):
            spans_locate(gw, k, stations_m[t, k])
        spans_step(gw, loads_n[t])
        w = 0.0
        for i in range(gw.nm):
            w += gw.q[0, 0, i] * gw.mid_phi[0, i]
        midspan_sag_m[t] = -w


# --------------------------------------------------------------------------- the modes


def symmetric_roots(n: int) -> np.ndarray:
    """The first ``n`` positive roots bL of ``tan bL = tanh bL`` (pinned-clamped beam), by bisection
    of ``sin cosh - cos sinh`` in each interval (k pi, k pi + pi/2), k = 1 .. n."""
    roots = []
    for k in range(1, n + 1):
        lo, hi = k * math.pi + 1e-9, k * math.pi + math.pi / 2 - 1e-9

        def g(z):
            return math.sin(z) * math.cosh(z) - math.cos(z) * math.sinh(z)

        glo = g(lo)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            gm = g(mid)
            if (gm > 0) == (glo > 0):
                lo, glo = mid, gm
            else:
                hi = mid
        roots.append(0.5 * (lo + hi))
    return np.array(roots)


def _zoh(omega: float, zeta: float, dt: float) -> np.ndarray:
    """(a11, a12, a21, a22, b1, b2): the exact step of ``q'' + 2 zeta omega q' + omega^2 q = f``, f held."""
    from scipy.linalg import expm

    a = np.array([[0.0, 1.0, 0.0], [-omega * omega, -2.0 * zeta * omega, 1.0], [0.0, 0.0, 0.0]])
    e = expm(a * dt)
    return np.array([e[0, 0], e[0, 1], e[1, 0], e[1, 1], e[0, 2], e[1, 2]])


class Spans:
    """The girders of one run: modes, discretisation, state (:attr:`kernel`, a :class:`SpanKernel`).

    Args:
        gw: the ``[guideway]`` parameters; ``model = "rigid"`` gives no units (every kernel a no-op).
        track_length_m: the alignment's length (m); the girders end at it (whole units).
        n_points: projected points of the plant (the offsets' and loads' rows).
        dt_s: the physics step (s) each :func:`spans_step` advances.
    """

    def __init__(self, gw: GuidewayParams, *, track_length_m: float, n_points: int, dt_s: float):
        self.params = gw
        flexible = gw.model == "flexible"
        L = gw.span_m
        self.spans_per_unit = 2 if gw.support == "continuous2" else 1
        self.unit_m = L * self.spans_per_unit
        length = gw.length_m if gw.length_m > 0 else max(track_length_m - gw.start_station_m, 0.0)
        self.n_units = int(math.floor(length / self.unit_m + 1e-9)) if flexible else 0
        kind, beta = self.mode_table()
        self.kind, self.beta = kind, beta
        harmonic = np.where(kind == KIND_SINE, np.rint(beta * L / math.pi), 0).astype(np.int64)
        nm = len(beta)
        self.ratio = np.where(kind == KIND_SYMMETRIC, np.sin(beta * L) / np.sinh(beta * L), 0.0)
        m = gw.mass_per_m_kg_m
        self.modal_mass_kg = m * np.array([np.trapezoid(self.shape(i, self._xs())[0] ** 2, self._xs())
                                           for i in range(nm)])
        ei = np.array([gw.bending_stiffness_n_m2, gw.lateral_bending_stiffness_n_m2])
        self.omega = beta[None, :] ** 2 * np.sqrt(ei[:, None] / m)  # (2, nm)
        stiff = self.omega ** 2 * self.modal_mass_kg[None, :]
        disc = (np.array([[_zoh(w, gw.damping_ratio, dt_s) for w in row] for row in self.omega]) if flexible
                else np.zeros((2, nm, 6)))  # rigid: never stepped
        n_grid = GRID_PER_SPAN * self.spans_per_unit - 1
        xg = self.unit_m * np.arange(1, n_grid + 1) / (n_grid + 1)
        grid_phi = np.array([self.shape(i, xg)[0] for i in range(nm)])
        mids = L * (np.arange(self.spans_per_unit) + 0.5)
        mid_phi = np.array([[self.shape(i, np.array([x]))[0][0] for i in range(nm)] for x in mids])
        nu = self.n_units
        self.kernel = bundle(
            SpanKernel, n_units=nu, nm=nm, unit_m=self.unit_m, span_m=L, start_m=gw.start_station_m, dt_s=dt_s,
            zeta=gw.damping_ratio, kind=kind, harmonic=harmonic, beta=beta, ratio=self.ratio,
            inv_mass=1.0 / self.modal_mass_kg, omega=np.ascontiguousarray(self.omega),
            inv_stiff=np.ascontiguousarray(1.0 / stiff), disc=np.ascontiguousarray(disc),
            q=np.zeros((nu, 2, nm)), qd=np.zeros((nu, 2, nm)), force=np.zeros((nu, 2, nm)),
            pt_unit=np.full(n_points, -1, dtype=np.int64), pt_phi=np.zeros((n_points, nm)),
            pt_dphi=np.zeros((n_points, nm)), pt_w=np.zeros((n_points, 2)), grid_phi=grid_phi, mid_phi=mid_phi,
            started=np.zeros(1, dtype=np.int64), live=np.array([nu, -1, 0, -1], dtype=np.int64))

    @property
    def flexible(self) -> bool:
        """Whether there are girders to move (``model = "flexible"`` and at least one unit)."""
        return self.n_units > 0

    def _xs(self) -> np.ndarray:
        return np.linspace(0.0, self.unit_m, 20001)

    def mode_table(self) -> tuple[np.ndarray, np.ndarray]:
        """(kind (nm,) int64, beta (nm,) 1/m) of the unit's modes, lowest frequency first."""
        L, n = self.params.span_m, self.params.modes_per_span
        sines = [(KIND_SINE, j * math.pi / L) for j in range(1, n + 1)]
        if self.spans_per_unit == 1:
            modes = sines
        else:
            modes = sorted(sines + [(KIND_SYMMETRIC, r / L) for r in symmetric_roots(n)], key=lambda m: m[1])
        return np.array([m[0] for m in modes], dtype=np.int64), np.array([m[1] for m in modes])

    def shape(self, i: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(phi, dphi/dx) of mode ``i`` at ``x`` (m from the unit's start), arrays like ``x``."""
        x = np.asarray(x, dtype=float)
        b, L = self.beta[i], self.params.span_m
        if self.kind[i] == KIND_SINE:
            return np.sin(b * x), b * np.cos(b * x)
        near = x <= L
        xi = np.where(near, x, self.unit_m - x)
        sgn = np.where(near, 1.0, -1.0)
        r = self.ratio[i]
        return np.sin(b * xi) - r * np.sinh(b * xi), sgn * b * (np.cos(b * xi) - r * np.cosh(b * xi))

    def frequencies_hz(self, direction: int = 0) -> np.ndarray:
        """Natural frequencies (Hz) of the unit's modes, lowest first; direction 0 vertical, 1 lateral."""
        return self.omega[direction] / (2 * math.pi)

    def rayleigh_frequencies_hz(self, direction: int = 0) -> np.ndarray:
        """Each mode's Rayleigh quotient ``EI int phi''^2 / (m int phi^2)`` evaluated on its shape by
        quadrature (Hz): equals :meth:`frequencies_hz` only if the shapes solve the beam equation."""
        gw = self.params
        ei = gw.bending_stiffness_n_m2 if direction == 0 else gw.lateral_bending_stiffness_n_m2
        xs = self._xs()
        out = []
        for i in range(len(self.beta)):
            d1 = self.shape(i, xs)[1]
            d2 = np.gradient(d1, xs)
            phi = self.shape(i, xs)[0]
            out.append(math.sqrt(ei * np.trapezoid(d2 ** 2, xs) / (gw.mass_per_m_kg_m * np.trapezoid(phi ** 2, xs))))
        return np.array(out) / (2 * math.pi)


def _check_scenario(params, source: str) -> None:
    """A flexible guideway must hold at least one whole unit (one line naming the key)."""
    gw = params.guideway
    if gw.model != "flexible":
        return
    unit = gw.span_m * (2 if gw.support == "continuous2" else 1)
    length = gw.length_m if gw.length_m > 0 else params.track.length_m - gw.start_station_m
    if length < unit - 1e-9:
        raise ScenarioError(f"{source}: guideway.span_m = {gw.span_m!r}: no whole {gw.support} unit "
                            f"({unit:g} m) fits in the elevated section ({length:g} m)")
    if gw.start_station_m + length > params.track.length_m + 1e-9:
        raise ScenarioError(f"{source}: guideway.length_m = {gw.length_m!r}: the girders would run past the "
                            f"track's end ({params.track.length_m:g} m)")


add_model_check(_check_scenario)
