"""Electrical model of the long-stator PM linear synchronous motor, integrated exactly.

Conventions (the package's single definition for the drive)
------------------------------------------------------------
* Space vectors are Python ``complex`` numbers, from the amplitude-invariant Clarke
  transform ``x_ab = (2/3) (x_a + a x_b + a^2 x_c)``, ``a = exp(j 2 pi/3)``: ``|x_ab|``
  is the phase peak value, instantaneous power is ``p = 1.5 Re(v conj(i))``, and the
  zero-sequence (common-mode) part of ``x_a, x_b, x_c`` does not enter ``x_ab``.
* Rotor (magnet) frame: ``x_dq = x_ab exp(-j theta_e)``, the d axis along the magnet
  flux, ``theta_e = k x`` the electrical angle of the vehicle position ``x`` and
  ``k = 2 pi / 0.432 m`` (:data:`WAVENUMBER_PER_M`); ``omega_e = k * speed`` in rad/s.
* Currents ``id = Re(i_dq)``, ``iq = Im(i_dq)`` in A; per unit is ``I / i_ref_a``. The
  motor angle alpha is the angle of the current vector from d:
  ``id = |i| cos(alpha)``, ``iq = |i| sin(alpha)``.
* Non-salient machine (``Ld = Lq = L``), per winding phase::

      L di/dt = v_dq - (R + j omega_e L) i - j omega_e psi

  with ``psi`` (Wb) the PM flux linkage, given per PWM period by the caller
  (:func:`flux_linkage_wb`). Power balance: thrust ``Th * speed = 1.5 omega_e psi iq``,
  i.e. ``Th = 1.5 k psi iq`` (:func:`thrust_n`); stored magnetic energy ``0.75 L |i|^2``.
* Connection. The inverter delivers pole voltages ``p_a, p_b, p_c``; their space vector
  ``v_pole`` is what :mod:`maglev_mj.drive.inverter` returns.

  - ``"y"`` (floating neutral): the winding voltage vector is ``v_pole`` and the line
    current is the winding current.
  - ``"delta"``: winding ``a`` lies between terminals a and b (``v_wa = p_a - p_b``, ...),
    so ``v_w = (1 - a^2) v_pole = sqrt(3) exp(+j pi/6) v_pole``; the terminal current
    ``i_la = i_wa - i_wc`` gives ``i_line = (1 - a) i_w = sqrt(3) exp(-j pi/6) i_w``.
    Terminal power ``1.5 Re(v_pole conj(i_line))`` equals winding power
    ``1.5 Re(v_w conj(i_w))``. A zero-sequence current circulating in the delta is not
    modelled (it is not excited by a non-salient, sinusoidal-EMF machine).

  :class:`LSM` state and results are WINDING quantities; :func:`winding_voltage` and
  :func:`line_current` convert at the inverter terminals.

Exact solution over one interval
--------------------------------
Over an interval ``[0, T]`` with constant stationary voltage ``V0`` and constant
``omega_e = w``, ``psi``: ``theta(t) = theta_s + w t``, ``v_dq(t) = V1 exp(-j w t)`` with
``V1 = V0 exp(-j theta_s)``. With ``a = (R + j w L) / L = s + j w`` (``s = R/L``) and
``C = -j w psi / (R + j w L)`` (the current the back-EMF alone would drive),

    i(t) = C + B exp(-j w t) + exp(-a t) (i0 - C - B),     B = V1 / R,

which is evaluated in the equivalent, well-conditioned form (no ``1/R``)

    i(t) = C + (i0 - C) exp(-a t) + (V1 t / L) exp(-j w t) phi1(s t).

``phi_k`` are the exponential-integrator functions ``phi1(z) = (1 - e^-z)/z``,
``phi2(z) = (z - 1 + e^-z)/z^2``, ``phi3 = (1/2 - phi2)/z``, evaluated by series near 0 (so
``w -> 0`` and short intervals lose no digits). The interval mean of ``i`` and the integrals
``1.5 Int Re(v conj i)``, ``1.5 R Int |i|^2``, ``1.5 w psi Int iq`` are closed forms of the
same functions (derived in the comments of :func:`lsm_step` and ``_interval_terms``);
stored energy changes by exactly ``energy_in - copper_loss - airgap`` (to rounding).

Cost: the step is a numba-compiled kernel (:func:`lsm_step`), the same code the compiled
simulation loop calls; :class:`LSM` holds the state and wraps it.
"""

from __future__ import annotations

import cmath
import math
from math import cos, expm1, sin
from typing import Iterable, NamedTuple

import numba
import numpy as np

from ..magnetics import WAVENUMBER_PER_M
from ..params import LSMParams
from ..bundles import inlined

__all__ = [
    "LSM",
    "MEMO_LEN",
    "StepResult",
    "WAVENUMBER_PER_M",
    "interval_memo",
    "clarke",
    "inverse_clarke",
    "flux_linkage_wb",
    "thrust_n",
    "winding_voltage",
    "line_current",
    "DELTA_VOLTAGE_FACTOR",
    "DELTA_CURRENT_FACTOR",
]

A_OP = complex(-0.5, math.sqrt(3.0) / 2.0)  #: a = exp(j 2 pi / 3)
A_OP2 = A_OP.conjugate()  #: a^2 = exp(-j 2 pi / 3)
DELTA_VOLTAGE_FACTOR = 1.0 - A_OP2  #: sqrt(3) exp(+j pi/6): winding voltage / pole voltage
DELTA_CURRENT_FACTOR = 1.0 - A_OP  #: sqrt(3) exp(-j pi/6): line current / winding current


# --------------------------------------------------------------------------- transforms


def clarke(xa: float, xb: float, xc: float) -> complex:
    """Amplitude-invariant space vector ``(2/3)(xa + a xb + a^2 xc)``."""
    return (2.0 / 3.0) * (xa + A_OP * xb + A_OP2 * xc)


def inverse_clarke(x_ab: complex) -> tuple[float, float, float]:
    """Phase values with zero common mode whose space vector is ``x_ab``."""
    return (x_ab.real, (x_ab * A_OP2).real, (x_ab * A_OP).real)


def winding_voltage(v_pole_ab: complex, connection: str = "y") -> complex:
    """Winding voltage space vector from the inverter pole-voltage space vector."""
    if connection == "y":
        return v_pole_ab
    if connection == "delta":
        return DELTA_VOLTAGE_FACTOR * v_pole_ab
    raise ValueError(f"connection must be 'y' or 'delta', not {connection!r}")


def line_current(i_winding_ab: complex, connection: str = "y") -> complex:
    """Current space vector at the inverter terminals from the winding current vector."""
    if connection == "y":
        return i_winding_ab
    if connection == "delta":
        return DELTA_CURRENT_FACTOR * i_winding_ab
    raise ValueError(f"connection must be 'y' or 'delta', not {connection!r}")


def flux_linkage_wb(thrust_per_unit_n: float, i_ref_a: float) -> float:
    """PM flux linkage psi from the thrust law by power balance: ``Th_pu / (1.5 k i_ref)``."""
    return thrust_per_unit_n / (1.5 * WAVENUMBER_PER_M * i_ref_a)


def thrust_n(psi_wb: float, iq_a: float) -> float:
    """Thrust of a non-salient machine, ``1.5 k psi iq`` (power balance with ``w = k v``)."""
    return 1.5 * WAVENUMBER_PER_M * psi_wb * iq_a


# --------------------------------------------------------------------------- phi functions


def _series(n_terms: int, coef) -> tuple[float, ...]:
    """Coefficients, highest power first, of sum_n coef(n) (-x)^n (for Horner in -x)."""
    return tuple(coef(n) for n in reversed(range(n_terms)))


def _coef_p2(n: int) -> float:  # phi2(x)
    return 1.0 / math.factorial(n + 2)


def _coef_k(n: int) -> float:  # K(x) = 2 phi2(2x) - phi2(x)
    return (2.0 ** (n + 1) - 1.0) / math.factorial(n + 2)


def _coef_h(n: int) -> float:  # H(x) = 2 (2 phi3(2x) - phi3(x))
    return 2.0 * (2.0 ** (n + 1) - 1.0) / math.factorial(n + 3)


# x < 0.02: 8 terms leave < 1e-17 relative; x < 0.5: 19 terms leave < 1e-19
# (terms, 3) Horner coefficients of phi2, K, H: short series below x = 0.02, long below 0.5
_SHORT = np.array(list(zip(_series(8, _coef_p2), _series(8, _coef_k), _series(8, _coef_h))))
_LONG = np.array(list(zip(_series(19, _coef_p2), _series(19, _coef_k), _series(19, _coef_h))))


@numba.njit(cache=True)
def _real_terms(x):
    """Functions of the real argument x = R T / L > 0 of one interval.

    Returns ``(exp(-x) - 1, exp(-x), phi1(x), phi1(2x), phi2(x), K(x), H(x))`` with
    ``K = (phi1(x) - phi1(2x))/x = 2 phi2(2x) - phi2(x)`` (``(1/T^2) Int_0^T (e^-st - e^-2st)/s``)
    and ``H = (1/T^3) Int_0^T ((1 - e^-st)/s)^2 dt = 2 (2 phi3(2x) - phi3(x))``.
    """
    em1 = expm1(-x)
    em2 = expm1(-2.0 * x)
    p1 = -em1 / x
    p1_2 = -em2 / (2.0 * x)
    if x < 0.5:
        mx = -x
        p2 = k = h = 0.0
        coef = _SHORT if x < 0.02 else _LONG
        for j in range(coef.shape[0]):
            p2 = p2 * mx + coef[j, 0]
            k = k * mx + coef[j, 1]
            h = h * mx + coef[j, 2]
    else:
        x2 = x * x
        p2 = (x + em1) / x2
        k = 2.0 * (2.0 * x + em2) / (4.0 * x2) - p2
        p3 = (0.5 * x2 - x - em1) / (x2 * x)
        p3_2 = (2.0 * x2 - 2.0 * x - em2) / (8.0 * x2 * x)
        h = 2.0 * (2.0 * p3_2 - p3)
    return em1, 1.0 + em1, p1, p1_2, p2, k, h


@numba.njit(cache=True)
def _interval_terms(x, y):
    """Everything of one interval that depends only on x = R T / L > 0 and y = w T.

    Returns ``(exp(-aT), exp(-jy) phi1(x), phi1(aT), D, phi1(jy), phi1(x), phi2(x),
    phi1(2x), K(x), H(x), exp(-jy))`` with ``aT = x + jy`` and
    ``D = (phi1(jy) - phi1(aT))/x = (z (phi1(z) - phi2(z)) + x e^{-z} phi2(x)) / (z + x)``,
    ``z = jy``; the second form has no cancellation (``z`` imaginary, ``x`` real).
    """
    em1x, ex, p1x, p1_2x, p2x, kx, hx = _real_terms(x)
    # functions of z = j y: phi1(z) = sinc(y) - j (1 - cos y)/y,
    # phi2(z) = (1 - cos y)/y^2 - j q with q = (y - sin y)/y^2; zp = z (phi1(z) - phi2(z))
    if y == 0.0:
        sy = 0.0
        cy = 1.0
        omc = 0.0  # 1 - cos y
        p1z = 1.0 + 0j
        zp = 0j
    else:
        sy = sin(y)
        cy = cos(y)
        h2 = sin(0.5 * y) / y
        omc_y2 = 2.0 * h2 * h2  # (1 - cos y)/y^2, without cancellation
        omc_y = omc_y2 * y
        omc = omc_y * y
        sinc = sy / y
        if -0.5 < y < 0.5:  # series of q to y^15: < 1e-19 relative
            y2 = y * y
            q = y * (1.0 / 6 - y2 * (1.0 / 120 - y2 * (1.0 / 5040 - y2 * (
                1.0 / 362880 - y2 * (1.0 / 39916800 - y2 * (1.0 / 6227020800 - y2 * (
                    1.0 / 1307674368000 - y2 / 355687428096000)))))))
        else:
            q = (y - sy) / (y * y)
        p1z = complex(sinc, -omc_y)
        zp = complex(y * (omc_y - q), y * (sinc - omc_y2))
    ez = complex(cy, -sy)  # exp(-j y)
    at = complex(x, y)
    # phi1(aT) = -(exp(-aT) - 1)/(aT), the numerator formed without cancellation
    p1a = -complex(em1x * cy - omc, -ex * sy) / at
    dd = (zp + (x * p2x) * ez) / at
    return ex * ez, ez * p1x, p1a, dd, p1z, p1x, p2x, p1_2x, kx, hx, ez


#: length of an :func:`interval_memo`: the key (x, y), then the terms of ``_interval_terms``
#: (six complex as real/imaginary pairs, five real)
MEMO_LEN = 19


def interval_memo() -> np.ndarray:
    """A fresh memo for :func:`lsm_step` (its key NaN: nothing remembered)."""
    return np.full(MEMO_LEN, np.nan)


@inlined
def _interval_terms_memo(x, y, memo):
    """``_interval_terms(x, y)``, from ``memo`` when its key is exactly (x, y), else computed and
    remembered there: the same bits either way."""
    if memo[0] == x and memo[1] == y:
        return (complex(memo[2], memo[3]), complex(memo[4], memo[5]), complex(memo[6], memo[7]),
                complex(memo[8], memo[9]), complex(memo[10], memo[11]), memo[12], memo[13], memo[14],
                memo[15], memo[16], complex(memo[17], memo[18]))
    e_at, ez_p1x, p1a, dd, p1z, p1x, p2x, p1_2x, kx, hx, ez = _interval_terms(x, y)
    memo[0], memo[1] = x, y
    memo[2], memo[3], memo[4], memo[5] = e_at.real, e_at.imag, ez_p1x.real, ez_p1x.imag
    memo[6], memo[7], memo[8], memo[9] = p1a.real, p1a.imag, dd.real, dd.imag
    memo[10], memo[11], memo[12], memo[13], memo[14] = p1z.real, p1z.imag, p1x, p2x, p1_2x
    memo[15], memo[16], memo[17], memo[18] = kx, hx, ez.real, ez.imag
    return e_at, ez_p1x, p1a, dd, p1z, p1x, p2x, p1_2x, kx, hx, ez


# --------------------------------------------------------------------------- model


class StepResult(NamedTuple):
    """What one :meth:`LSM.step` returns (winding quantities, SI)."""

    i_dq_end: complex  #: current at the end of the step, A
    i_dq_mean: complex  #: exact time average of i_dq over the step, A
    energy_in_j: float  #: 1.5 Int Re(v conj i) dt, electrical energy into the windings
    copper_loss_j: float  #: 1.5 R Int |i|^2 dt
    airgap_j: float  #: 1.5 w psi Int iq dt, converted to mechanical work (thrust * distance)
    duration_s: float  #: total length of the intervals


_new_result = tuple.__new__  # builds a StepResult without NamedTuple's argument parsing


class LSM:
    """dq electrical state of the energised LSM block, advanced one PWM period at a time.

    ``i_dq`` (complex, A) is the winding current in the rotor frame; assign it to reset.
    """

    __slots__ = ("params", "i_dq", "_r", "_l", "_s", "_inv_l", "_vfac", "_connection", "_dts", "_vs", "_memo")

    def __init__(self, params: LSMParams, *, i_dq: complex = 0j):
        if params.connection not in ("y", "delta"):
            raise ValueError(f"connection must be 'y' or 'delta', not {params.connection!r}")
        self.params = params
        self.i_dq = complex(i_dq)
        self._r = float(params.resistance_ohm)
        self._l = float(params.inductance_h)
        self._s = self._r / self._l
        self._inv_l = 1.0 / self._l
        self._connection = params.connection
        self._vfac = 1.0 + 0j if params.connection == "y" else DELTA_VOLTAGE_FACTOR
        self._dts = np.zeros(8)  # interval buffers for the compiled step
        self._vs = np.zeros(8, complex)
        self._memo = interval_memo()

    # ------------------------------------------------------------------ helpers

    def stored_energy_j(self, i_dq: complex | None = None) -> float:
        """Magnetic energy of the winding current, ``0.75 L |i|^2``."""
        i = self.i_dq if i_dq is None else i_dq
        return 0.75 * self._l * (i.real * i.real + i.imag * i.imag)

    def winding_current_ab(self, theta_e: float) -> complex:
        """Winding current space vector in the stationary frame."""
        return self.i_dq * cmath.exp(1j * theta_e)

    def line_current_ab(self, theta_e: float) -> complex:
        """Current space vector at the inverter terminals (what the phase sensors see)."""
        return line_current(self.i_dq * cmath.exp(1j * theta_e), self._connection)

    # ------------------------------------------------------------------ integration

    def step(self, intervals: Iterable[tuple[float, complex]], *, theta_e_start: float,
             omega_e: float, psi_wb: float) -> StepResult:
        """Advance exactly over consecutive intervals of constant pole-voltage vector.

        ``intervals``: ``(duration_s, v_pole_ab)`` pieces as returned by
        :meth:`maglev_mj.drive.inverter.Inverter.period`; ``theta_e_start`` the electrical
        angle at the start of the first piece; ``omega_e`` (rad/s) and ``psi_wb`` are held
        over all pieces. Updates :attr:`i_dq` and returns a :class:`StepResult`.
        """
        n = 0
        dts, vs = self._dts, self._vs
        for t, v in intervals:
            if t < 0.0:
                raise ValueError(f"interval duration {t!r} s is negative")
            if n == len(dts):
                self._dts = dts = np.concatenate([dts, np.zeros(len(dts))])
                self._vs = vs = np.concatenate([vs, np.zeros(len(vs), complex)])
            dts[n], vs[n] = t, v
            n += 1
        i, i_mean, e_in, loss, airgap, t_tot = lsm_step(self._r, self._l, self._vfac, self.i_dq, theta_e_start,
                                                        omega_e, psi_wb, dts, vs, n, self._memo)
        self.i_dq = i
        return _new_result(StepResult, (i, i_mean, e_in, loss, airgap, t_tot))



@inlined
def lsm_step(r, l, vfac, i, theta_e_start, omega_e, psi_wb, dts, vs, n, memo):
    """Compiled core of :meth:`LSM.step` over the first ``n`` intervals ``(dts[k], vs[k])``.

    ``r``, ``l``: winding R (ohm), L (H); ``vfac``: winding/pole voltage factor of the
    connection; ``i``: current at the start (complex, A); ``memo``: an
    :func:`interval_memo` (float64 (MEMO_LEN,)), the last interval's terms, reused when the next
    interval has the same ``R T / L`` and ``w T`` (drives of one design in one period: the
    same numbers, computed once). Returns ``(i_end, i_mean, energy_in_j, copper_loss_j,
    airgap_j, duration_s)``.
    """
    w = omega_e
    psi = psi_wb
    s = r / l
    inv_l = 1.0 / l
    wl = w * l
    den = r * r + wl * wl
    wpsi = w * psi
    c = complex(-wpsi * wl / den, -wpsi * r / den)  # C = -j w psi / (R + j w L)
    cc = c.conjugate()
    c_sq = c.real * c.real + c.imag * c.imag
    rot = vfac * complex(cos(theta_e_start), -sin(theta_e_start))  # vfac exp(-j theta_s)
    t_tot = 0.0
    sum_mean = 0j
    e_in = 0.0
    i_sq = 0.0
    for k in range(n):
        t = dts[k]
        v = vs[k]
        if not t > 0.0:
            continue
        e_at, ez_p1x, p1a, dd, p1z, p1x, p2x, p1_2x, kx, hx, ez = _interval_terms_memo(s * t, w * t, memo)
        v1 = v * rot  # V1 = winding voltage in the rotor frame at the interval start
        wv = v1 * (t * inv_l)  # W = V1 T / L
        u0 = i - c
        # end value: i(T) = C + u0 e^{-aT} + W e^{-jwT} phi1(x)
        i = c + u0 * e_at + wv * ez_p1x
        # mean: C + u0 phi1(aT) + W D
        mean = c + u0 * p1a + wv * dd
        # (1/T) Int v conj(i) = V1 (conj(C) phi1(z) + conj(u0) phi1(x) + conj(W) phi2(x))
        e_in += t * (v1 * (cc * p1z + u0.conjugate() * p1x + wv.conjugate() * p2x)).real
        # (1/T) Int |i|^2 = |C|^2 + 2 Re(C conj(mean - C)) + |u0|^2 phi1(2x)
        #                   + |W|^2 H(x) + 2 Re(u0 conj(W)) K(x)
        i_sq += t * (2.0 * (c * mean.conjugate()).real - c_sq
                     + (u0.real * u0.real + u0.imag * u0.imag) * p1_2x
                     + (wv.real * wv.real + wv.imag * wv.imag) * hx
                     + 2.0 * kx * (u0 * wv.conjugate()).real)
        sum_mean += t * mean
        t_tot += t
        rot *= ez
    i_mean = sum_mean / t_tot if t_tot > 0.0 else i
    return i, i_mean, 1.5 * e_in, 1.5 * r * i_sq, 1.5 * wpsi * sum_mean.imag, t_tot
