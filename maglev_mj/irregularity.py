"""Guideway irregularity profiles: random (from a PSD) plus periodic span effects, per side.

What moves
----------
Per side of the guideway (``left``, ``right``) one vertical and one lateral profile, as a
function of station ``s`` (m, along the alignment, :mod:`maglev_mj.track`):

* ``vertical_m`` (> 0 up): the side's ladder track AND its LSM stator move up together.
  They are mounted on the same side of the same beam, the LSM "directly above and in line
  with the levitation PM Halbach arrays and ladder track" and mechanically interlocked with
  the vehicle brackets (paper Sec 2.1), so a beam or bracket that rises lifts both: ``g1``
  shrinks and ``g3`` grows by the same amount and ``g1 + g3`` stays the constant of the
  geometry (physics.md Sec 1).
* ``lateral_m`` (> 0 to the LEFT, the track's ``n`` direction): the side's guidance
  surface (LSM iron and guidance-wheel rail) moves sideways.

Units of the PSD (stated once)
------------------------------
Every PSD here is ONE-SIDED in the angular spatial frequency ``Omega`` (rad/m):
``S(Omega)`` in m^2/(rad/m), with ``variance = integral_0^inf S(Omega) dOmega``. Per cycle/m,
``n = Omega / (2 pi)`` and ``S_n(n) = 2 pi S(2 pi n)`` in m^2/(1/m)
(:func:`psd_m2_per_cycle_m`, which Welch estimates on a profile sampled in m return).

Spectra (``spectrum``; vertical uses the ``v`` constants, lateral the alignment ``a`` ones)
------------------------------------------------------------------------------------------
* ``german_low`` / ``german_high``: the German (DB, ORE B176) low/high-disturbance track
  spectra, ``S = A Omega_c^2 / ((Omega^2 + Omega_r^2)(Omega^2 + Omega_c^2))``;
  ``Omega_c = 0.8246``, ``Omega_r = 0.0206`` rad/m; ``A_v = 4.032e-7`` / ``1.080e-6``,
  ``A_a = 2.119e-7`` / ``6.125e-7`` m rad (low / high).
* ``fra``: the US FRA track classes 1-6, ``S = k A Omega_c^2 / (Omega^2 (Omega^2 + Omega_c^2))``,
  ``k = 0.25``, ``Omega_c = 0.8245`` rad/m, ``A_v``/``A_a`` in cm^2 rad/m per class
  (:data:`FRA_CLASSES`; e.g. Garg & Dukkipati, *Dynamics of Railway Vehicle Systems*, 1984,
  and Hamid & Yang 1981), converted to m^2 here.
* ``maglev_power``: ``S = S0 (Omega / 1 rad/m)^-n``, the power law used for maglev
  guideway roughness since Snyder & Wormley (1977, ASME J. Dyn. Sys. 99) and Cai, Chen,
  Rote & Coffey (1994, J. Sound Vib. 175:625), where ``n = 2`` (``S = A / Omega^2``, a
  roughness coefficient ``A`` in m rad). The default ``S0 = 1e-6 m^2/(rad/m)`` is of the
  order of those studies' roughness coefficients, a choice of ours, not a measurement of
  the GA test track.
* ``none``: no random part (span effects only).

Generation
----------
A sum of cosines with random phases, evaluated by inverse FFT: lines at
``Omega_k = 2 pi k / L_gen`` (``L_gen`` the generation length, a power of two of samples and
at least ``max(length_m, 4 wavelength_max_m)``), each with the deterministic amplitude
``sqrt(2 S(Omega_k) dOmega)`` and a phase uniform in [0, 2 pi) from
``numpy.random.default_rng(seed)``, for ``2 pi / wavelength_max_m <= Omega_k <= 2 pi /
wavelength_min_m`` only (the stated band). Draw order, fixed: vertical then lateral, each
a "left" and a "second" set of phases; the right side is ``rho left + sqrt(1 - rho^2)
second`` with ``rho = side_correlation``, so each side keeps the target PSD and the sides
have correlation ``rho``. Vertical and lateral are independent. The profile is sampled
every ``sample_spacing_m`` (at most ``wavelength_min_m / 4``) and linearly interpolated
between samples, which lowers the shortest wavelength by at most
``(pi spacing / wavelength)^2 / 2`` (1.2 % at the default 20 samples per wavelength).

In the plant
------------
The parameters are ``[track.irregularity]`` (:class:`maglev_mj.params.IrregularityParams`, off by
default). :func:`plant_table` samples the total profile (random part plus span effects) of both
sides on the generation grid into a (4, n) table (vertical left, right, lateral left, right), and
:func:`guideway_offset` reads it, linearly, inside :func:`maglev_mj.plant.plant_sense` for every
projected point at its station, on the side its lateral position is on (``lat >= 0``: left).

Span effects (:func:`span_profile`, analytic, the same on both sides: one beam)
---------------------------------------------------------------------------------
Spans of ``span_length_m`` start at station 0. Within span ``k`` at ``xi = (s - k L) / L``
the vertical is ``(camber_m - static_deflection_m) sin(pi xi)`` (a sine half-wave: the
built-in camber up, the dead-load sag down) plus ``(-1)^k joint_step_m / 2``, so every
joint has a step of exactly ``joint_step_m``, alternately down and up; the lateral is
``(-1)^k lateral_joint_step_m / 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import IRREGULARITY_SPECTRA, IrregularityParams, Params, ScenarioError, add_model_check
from .bundles import inlined

__all__ = [
    "SIDES",
    "SPECTRA",
    "FRA_CLASSES",
    "GERMAN_SPECTRA",
    "GuidewayProfile",
    "psd_m2_per_rad_m",
    "psd_m2_per_cycle_m",
    "span_profile",
    "generate",
    "plant_table",
    "guideway_offset",
]

SIDES: tuple[str, str] = ("left", "right")
SPECTRA: tuple[str, ...] = IRREGULARITY_SPECTRA

#: German spectra: name -> (A_v, A_a) in m rad; Omega_c, Omega_r in rad/m below.
GERMAN_SPECTRA: dict[str, tuple[float, float]] = {
    "german_low": (4.032e-7, 2.119e-7),
    "german_high": (1.080e-6, 6.125e-7),
}
_GERMAN_OMEGA_C = 0.8246
_GERMAN_OMEGA_R = 0.0206

#: FRA track classes: class -> (A_v, A_a) in cm^2 rad/m; k = 0.25, Omega_c = 0.8245 rad/m.
FRA_CLASSES: dict[int, tuple[float, float]] = {
    1: (1.2107, 3.3634),
    2: (1.0181, 1.2107),
    3: (0.6816, 0.4128),
    4: (0.5376, 0.3027),
    5: (0.2095, 0.0762),
    6: (0.0339, 0.0339),
}
_FRA_K = 0.25
_FRA_OMEGA_C = 0.8245
_CM2 = 1e-4


def _check_params(ip: IrregularityParams) -> None:
    if ip.spectrum not in SPECTRA:
        raise ValueError(f"track.irregularity.spectrum = {ip.spectrum!r}: must be one of {SPECTRA}")
    if ip.fra_class not in FRA_CLASSES:
        raise ValueError(f"track.irregularity.fra_class = {ip.fra_class!r}: must be 1-6")
    if not 0.0 < ip.wavelength_min_m < ip.wavelength_max_m:
        raise ValueError(f"track.irregularity.wavelength_min_m = {ip.wavelength_min_m!r}: must be > 0 and "
                         f"below wavelength_max_m = {ip.wavelength_max_m!r}")
    if not 0.0 < ip.sample_spacing_m <= ip.wavelength_min_m / 4.0:
        raise ValueError(f"track.irregularity.sample_spacing_m = {ip.sample_spacing_m!r}: must be > 0 and at "
                         f"most wavelength_min_m / 4 = {ip.wavelength_min_m / 4.0:g}")
    if not (ip.span_length_m > 0.0 and 0.0 <= ip.side_correlation <= 1.0):
        raise ValueError(f"track.irregularity: span_length_m = {ip.span_length_m!r} must be > 0 and "
                         f"side_correlation = {ip.side_correlation!r} within [0, 1]")


def _check_direction(direction: str) -> int:
    try:
        return ("vertical", "lateral").index(direction)
    except ValueError:
        raise ValueError(f"direction must be 'vertical' or 'lateral', got {direction!r}") from None


def psd_m2_per_rad_m(omega_rad_m, params: IrregularityParams, *, direction: str) -> np.ndarray:
    """Target one-sided PSD ``S(Omega)``, m^2/(rad/m), of the random part (no band limit).

    ``omega_rad_m`` : array_like, any shape, rad/m (> 0). ``direction`` : ``"vertical"``
    or ``"lateral"``. Returns a float ndarray of the same shape; zeros for ``none``.
    """
    i = _check_direction(direction)
    om2 = np.asarray(omega_rad_m, dtype=float) ** 2
    spectrum = params.spectrum
    if spectrum in GERMAN_SPECTRA:
        a = GERMAN_SPECTRA[spectrum][i]
        wc2, wr2 = _GERMAN_OMEGA_C ** 2, _GERMAN_OMEGA_R ** 2
        return a * wc2 / ((om2 + wr2) * (om2 + wc2))
    if spectrum == "fra":
        a = FRA_CLASSES[params.fra_class][i] * _CM2
        wc2 = _FRA_OMEGA_C ** 2
        return _FRA_K * a * wc2 / (om2 * (om2 + wc2))
    if spectrum == "maglev_power":
        s0 = (params.power_s0_vertical_m2_per_rad_m, params.power_s0_lateral_m2_per_rad_m)[i]
        return s0 * om2 ** (-0.5 * params.power_exponent)
    if spectrum == "none":
        return np.zeros_like(om2)
    raise ValueError(f"track.irregularity.spectrum = {spectrum!r}: must be one of {SPECTRA}")


def psd_m2_per_cycle_m(n_per_m, params: IrregularityParams, *, direction: str) -> np.ndarray:
    """The same PSD per cycle/m: ``S_n(n) = 2 pi S(2 pi n)``, m^2/(1/m); ``n`` in 1/m."""
    n = np.asarray(n_per_m, dtype=float)
    return 2.0 * math.pi * psd_m2_per_rad_m(2.0 * math.pi * n, params, direction=direction)


def span_profile(station_m, params: IrregularityParams) -> tuple[np.ndarray, np.ndarray]:
    """Periodic span effects at ``station_m`` (array_like, any shape, m).

    Returns ``(vertical_m, lateral_m)``, each of the shape of ``station_m`` (the same on
    both sides); see the module docstring.
    """
    s = np.asarray(station_m, dtype=float)
    length = params.span_length_m
    k = np.floor(s / length)
    xi = s / length - k
    sign = np.where(np.mod(k, 2.0) == 0.0, 1.0, -1.0)
    vertical = (params.camber_m - params.static_deflection_m) * np.sin(math.pi * xi)
    vertical = vertical + sign * (0.5 * params.joint_step_m)
    return vertical, sign * (0.5 * params.lateral_joint_step_m)


@dataclass(frozen=True)
class GuidewayProfile:
    """A generated guideway: random parts on a station grid plus the analytic span effects.

    ``station_m`` : (n,), m, from 0 by ``params.sample_spacing_m``. ``random_vertical_m``,
    ``random_lateral_m`` : (2, n), m, rows in :data:`SIDES` order.
    """

    params: IrregularityParams
    station_m: np.ndarray
    random_vertical_m: np.ndarray
    random_lateral_m: np.ndarray

    def at(self, station_m) -> tuple[np.ndarray, np.ndarray]:
        """Total ``(vertical_m, lateral_m)`` at ``station_m`` (array_like, shape ``S``, m).

        Each is ``(2,) + S`` (rows left, right): the random part linearly interpolated
        (held at its end values outside the grid) plus :func:`span_profile`.
        """
        s = np.asarray(station_m, dtype=float)
        span_v, span_l = span_profile(s, self.params)
        rand_v = np.stack([np.interp(s, self.station_m, row) for row in self.random_vertical_m])
        rand_l = np.stack([np.interp(s, self.station_m, row) for row in self.random_lateral_m])
        return rand_v + span_v, rand_l + span_l

    def table(self) -> np.ndarray:
        """Total profiles on the station grid, (4, n), m: vertical left, right, lateral left, right."""
        v, lat = self.at(self.station_m)
        return np.ascontiguousarray(np.concatenate([v, lat]))


def _lines(params: IrregularityParams, n_gen: int, dx: float, direction: str) -> np.ndarray:
    """Cosine amplitudes, m, of the rfft bins 0..n_gen/2 (zero outside the band)."""
    k = np.arange(n_gen // 2 + 1)
    d_omega = 2.0 * math.pi / (n_gen * dx)
    omega = k * d_omega
    band = (omega >= 2.0 * math.pi / params.wavelength_max_m) & (omega <= 2.0 * math.pi / params.wavelength_min_m)
    amp = np.zeros(len(k))
    amp[band] = np.sqrt(2.0 * psd_m2_per_rad_m(omega[band], params, direction=direction) * d_omega)
    return amp


def _cosine_sum(amp: np.ndarray, rng: np.random.Generator, n_gen: int) -> np.ndarray:
    """``sum_k amp_k cos(Omega_k x_j + phi_k)`` on the n_gen grid, phases drawn from ``rng``."""
    phase = rng.uniform(0.0, 2.0 * math.pi, size=len(amp))
    return np.fft.irfft(0.5 * n_gen * amp * np.exp(1j * phase), n=n_gen)


def generate(params: IrregularityParams, length_m: float) -> GuidewayProfile:
    """Generate the guideway of ``params`` (its seed) from station 0 to ``length_m`` (m).

    Deterministic: the same params and length give the same profile. Raises ValueError
    with the offending ``track.irregularity`` key on inconsistent parameters.
    """
    _check_params(params)
    if not (math.isfinite(length_m) and length_m > 0.0):
        raise ValueError(f"length_m must be > 0, got {length_m!r}")
    dx = params.sample_spacing_m
    n_out = int(math.ceil(length_m / dx)) + 1
    n_gen = 1 << max(1, math.ceil(math.log2(max(n_out, 4.0 * params.wavelength_max_m / dx))))
    rng = np.random.default_rng(params.seed)
    rho = params.side_correlation
    out = []
    for direction in ("vertical", "lateral"):
        amp = _lines(params, n_gen, dx, direction)
        left, second = (_cosine_sum(amp, rng, n_gen)[:n_out] for _ in range(2))
        out.append(np.stack([left, rho * left + math.sqrt(1.0 - rho * rho) * second]))
    return GuidewayProfile(params, np.arange(n_out) * dx, out[0], out[1])


#: The plant's table with irregularities off: no columns, :func:`guideway_offset` is not called.
NO_TABLE = np.zeros((4, 0))


def plant_table(params: Params, length_m: float) -> tuple[np.ndarray, float]:
    """``(table, spacing_m)`` for :class:`maglev_mj.plant.PlantKernel`: the guideway of
    ``params.track.irregularity`` sampled every ``sample_spacing_m`` from station 0 to
    ``length_m`` (m), shape (4, n) (:meth:`GuidewayProfile.table`), or :data:`NO_TABLE`
    (4, 0) when it is off. A joint step spreads over one sample spacing.
    """
    ip = params.track.irregularity
    if not ip.enabled:
        return NO_TABLE, ip.sample_spacing_m
    return generate(ip, length_m).table(), ip.sample_spacing_m


@inlined
def guideway_offset(table, spacing_m, station_m, left):
    """Surface offsets of one side at ``station_m`` (m): ``(vertical_m, lateral_m, dvertical_ds,
    dlateral_ds)``, linear between the samples of ``table`` (4, n >= 2; :func:`plant_table`),
    held at the end values (slopes 0) outside the grid. ``left``: the left side (else right).
    """
    n = table.shape[1]
    x = station_m / spacing_m
    r = 0 if left else 1
    if x <= 0.0:
        return table[r, 0], table[2 + r, 0], 0.0, 0.0
    if x >= n - 1:
        return table[r, n - 1], table[2 + r, n - 1], 0.0, 0.0
    i = int(x)
    f = x - i
    v0, v1 = table[r, i], table[r, i + 1]
    l0, l1 = table[2 + r, i], table[2 + r, i + 1]
    return v0 + f * (v1 - v0), l0 + f * (l1 - l0), (v1 - v0) / spacing_m, (l1 - l0) / spacing_m


def _check_scenario(params: Params, source: str) -> None:
    """The cross-key rules of ``[track.irregularity]`` at scenario load (one line naming the key)."""
    try:
        _check_params(params.track.irregularity)
    except ValueError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


add_model_check(_check_scenario)
