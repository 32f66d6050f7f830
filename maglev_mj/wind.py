"""Crosswind on the car body: the wind at the vehicle over time and its quasi-steady aerodynamic forces.

The approach is EN 14067-6's (railway crosswind assessment), reduced to what the parameters can defend:

* **The wind** (:func:`wind_speed_at`): a steady mean wind ``wind.speed_m_s`` at ``wind.angle_deg`` to the track
  (90: across it; :func:`relative_wind`) and a gust
  on it that rises along a 1-cos flank over ``gust_rise_s`` from ``gust_start_s``, holds its peak
  ``gust_peak_m_s`` for ``gust_hold_s`` and falls back along the mirrored flank. (EN 14067-6 prescribes a
  "Chinese hat" gust built from a spectrum; a 1-cos gust of the same peak and rise is the usual deterministic
  stand-in.) In the track's frame a positive wind blows toward +n (the left of increasing station), and at an
  angle below 90 deg also along increasing station, above it against it. It is the same along the car (one
  quasi-steady load, no spatial gust).
  With ``turbulence_intensity`` the mean carries a turbulence of that standard deviation over the mean wind, of the
  von Karman spectrum with the integral length ``turbulence_length_m``, seeded (:func:`turbulence`). The car meets
  it as it moves through the field (:func:`wind_path_step`): the turbulence is frozen (Taylor's hypothesis) and
  carried by the mean wind at its angle, so the car's path through it, in the field's frame, runs at
  ``sqrt((v - |U| cos a)^2 + (U sin a)^2)`` (across the track ``sqrt(v^2 + U^2)``); the record is read at the
  distance along that path. At rest that is ``U t``, the fixed
  point's record; at 30 m/s in a 10 m/s wind the eddies pass 3.2 times as fast. The correlation along the path is
  taken as the along-wind one at the same distance, whatever the path's direction (the across-wind one, which a
  fast car's path is nearer, holds more of the variance at short distances: Cooper 1984).
* **The relative wind** at the car travelling at ``v`` along the track (:func:`relative_wind`): along the track
  ``|w| cos a - v``, across it ``w sin a``; ``V^2`` their squares' sum and the yaw angle ``beta = atan(|across| /
  |along|)``. Across the track ``V^2 = v^2 + w^2`` and ``beta = atan(|w| / |v|)``, 90 deg at rest. The car body's
  aerodynamic drag (:func:`maglev_mj.plant.plant_forces`) takes the along-track part: ``1/2 rho Cd A u |u|`` at
  ``u = v - |w| cos a``.
* **The forces** (:func:`wind_forces`): ``F = 1/2 rho A V^2 C(beta)`` with ``A`` the side area (vehicle length x
  height) and each coefficient linear in ``beta`` up to ``saturation_yaw_deg``, constant beyond: the side force
  ``C_y`` along the wind's side of n, the lift ``C_z`` along u. At a given wind the side force therefore grows
  with speed (``V^2 beta`` ~ ``|v| |w|`` at small yaw), as a train's does: the characteristic wind curve falls
  with speed (:mod:`maglev_mj.wind_study`).
* **Where they act**: at the centre of pressure, ``pressure_centre_height_m`` above the ladder track and
  ``pressure_centre_ahead_m`` ahead of the car body's centre of mass in the direction of travel, so the side
  force rolls the car about its centre of mass by its height above it and yaws it by its lead. Along the
  mean of the segments' track axes, on the car body (the drag's body), from the period's wind
  (the wind is held over a PWM period's physics substeps: it changes over seconds).

Recorded: ``wind_speed_m_s``, ``wind_side_force_n``, ``wind_lift_n`` (:mod:`maglev_mj.channels`). Not modelled:
the drag coefficient's change with the yaw, the aerodynamic moments of the
body's own shape beyond the centre of pressure, unsteady aerodynamics, the turbulence's variation along the car
(one wind for the whole body), and the shielding of a train's middle cars (each car reads the record at its own
path, so a train's cars meet nearly the same wind at once).
"""

from __future__ import annotations

import math

import numpy as np

from .bundles import index_map, inlined, named_vector
from .params import Params

__all__ = ["WIND_CONSTANTS", "WD", "TURBULENCE_DT_S", "WP", "wind_constants", "wind_speed_at", "wind_path_step",
           "wind_forces", "relative_wind", "wind_angle_cos_sin", "side_area_m2", "pressure_centre_height_m",
           "von_karman_psd", "turbulence", "turbulence_table", "turbulence_band_fraction", "turbulence_path_m"]

WIND_CONSTANTS = ("on", "mean_m_s", "gust_m_s", "start_s", "rise_s", "hold_s", "q_area_m2", "cy", "cz",
                  "yaw_sat_rad", "cp_above_cg_m", "cp_ahead_m", "turbulence_ds_m", "cos_angle", "sin_angle")
#: wind constant -> index in :func:`wind_constants`' vector: ``on`` 1.0 when a wind blows; the mean and the gust
#: above it (m/s); the gust's start, rise and hold (s); ``q_area_m2`` 1/2 rho A (kg/m, times V^2: N); the two
#: coefficients at saturation; the saturation yaw (rad); the centre of pressure above the car body's centre of
#: mass and ahead of it (m); the turbulence table's sample interval along the wind's path (m: ``|U|`` times
#: :data:`TURBULENCE_DT_S`; 0: no turbulence); the cosine and sine of the wind's angle to the track
#: (:func:`wind_angle_cos_sin`: exactly 0 and 1 across it)
WD = index_map("WindConstants", WIND_CONSTANTS)
#: entries of the plant's ``wind_path`` state (:func:`wind_path_step`): the distance along the car's path through
#: the frozen field (m), the station and time it was last advanced at, whether it has started (1.0)
WP = index_map("WindPath", ("path_m", "station_m", "time_s", "started"))
TURBULENCE_DT_S = 0.01  #: the turbulence's interval at a fixed point (s): 50 Hz Nyquist, beyond the car's 0.5-20 Hz modes
#: the most samples a turbulence record holds (32 MiB); a longer path reads it again from its start (the record is
#: periodic: a sum of cosines over its length)
TURBULENCE_MAX_SAMPLES = 1 << 22
#: the turbulence's record is generated at least this many integral time scales long (L / U), so the low
#: frequencies are resolved: the band then holds all but about 2 % of the variance (:func:`turbulence_band_fraction`)
TURBULENCE_MIN_SCALES = 40.0
NO_TURBULENCE = np.zeros(1)  #: the plant's table without turbulence (never read)


def side_area_m2(params: Params) -> float:
    """The reference area of the wind's forces (m^2): the car's side, ``vehicle.length_m x vehicle.height_m``."""
    return params.vehicle.length_m * params.vehicle.height_m


def pressure_centre_height_m(params: Params) -> float:
    """The centre of pressure above the ladder track (m): ``wind.pressure_centre_height_m``, 0 = half the vehicle
    height."""
    return params.wind.pressure_centre_height_m or params.vehicle.height_m / 2


def wind_angle_cos_sin(angle_deg: float) -> tuple[float, float]:
    """``(cos, sin)`` of the wind's angle to the direction of increasing station (``wind.angle_deg``), exactly
    ``(0, 1)`` at 90 deg, so a wind across the track gives the same bits as before the angle was a parameter, and
    exactly ``(1, 0)`` and ``(-1, 0)`` along the track (no side force at all)."""
    exact = {90.0: (0.0, 1.0), 0.0: (1.0, 0.0), 180.0: (-1.0, 0.0)}
    if angle_deg in exact:
        return exact[angle_deg]
    a = math.radians(angle_deg)
    return math.cos(a), math.sin(a)


def wind_constants(params: Params) -> np.ndarray:
    """The :data:`WD` vector of ``params`` (all zero but the shape constants when calm)."""
    w, v = params.wind, params.vehicle
    cos_a, sin_a = wind_angle_cos_sin(w.angle_deg)
    return named_vector(
        WD, on=1.0 if w.active else 0.0, mean_m_s=w.speed_m_s, gust_m_s=w.gust_peak_m_s - w.speed_m_s
        if w.gust_peak_m_s != 0.0 else 0.0, start_s=w.gust_start_s, rise_s=w.gust_rise_s, hold_s=w.gust_hold_s,
        q_area_m2=0.5 * v.air_density_kg_m3 * side_area_m2(params), cy=w.side_force_coefficient,
        cz=w.lift_coefficient, yaw_sat_rad=math.radians(w.saturation_yaw_deg),
        cp_above_cg_m=pressure_centre_height_m(params) - v.secondary_cg_height_m, cp_ahead_m=w.pressure_centre_ahead_m,
        turbulence_ds_m=abs(w.speed_m_s) * TURBULENCE_DT_S if w.turbulence_intensity > 0 else 0.0, cos_angle=cos_a,
        sin_angle=sin_a)


def von_karman_psd(f_hz, sigma_m_s: float, length_m: float, mean_m_s: float) -> np.ndarray:
    """The von Karman spectrum of the along-wind turbulence, one-sided ((m/s)^2/Hz): ``4 sigma^2 (L / U) /
    (1 + 70.8 (f L / U)^2)^(5/6)``, its integral over f >= 0 ``sigma^2`` (EN 1991-1-4 Annex B's form of the same
    family). Along the crosswind is across the track: the component that loads the car."""
    n = np.asarray(f_hz, dtype=float) * length_m / abs(mean_m_s)
    return 4.0 * sigma_m_s ** 2 * (length_m / abs(mean_m_s)) / (1.0 + 70.8 * n * n) ** (5.0 / 6.0)


def turbulence_path_m(params: Params) -> float:
    """How far the car's path through the frozen field may run in the run (m): ``sim.duration_s`` at the car's
    fastest speed through the air, ``sqrt((v + |U cos a|)^2 + (U sin a)^2)`` with ``v`` the profile's ``v_max_m_s``
    and ``a`` the wind's angle (across the track: ``sqrt(v^2 + U^2)``; the record repeats beyond)."""
    w = params.wind
    cos_a, sin_a = wind_angle_cos_sin(w.angle_deg)
    if cos_a == 0.0:
        return params.sim.duration_s * math.hypot(params.profile.v_max_m_s, w.speed_m_s)
    return params.sim.duration_s * math.hypot(params.profile.v_max_m_s + abs(w.speed_m_s * cos_a), w.speed_m_s * sin_a)


def _turbulence_grid(params: Params, path_m: float) -> tuple[int, float]:
    """The record's samples (a power of two: at least the path and :data:`TURBULENCE_MIN_SCALES` integral lengths,
    at most :data:`TURBULENCE_MAX_SAMPLES`) and its frequency step at the fixed point (Hz)."""
    w = params.wind
    ds = abs(w.speed_m_s) * TURBULENCE_DT_S
    need = max(path_m / ds + 2.0, TURBULENCE_MIN_SCALES * w.turbulence_length_m / ds)
    n_gen = min(1 << max(1, math.ceil(math.log2(need))), TURBULENCE_MAX_SAMPLES)
    return n_gen, 1.0 / (n_gen * TURBULENCE_DT_S)


def turbulence_band_fraction(params: Params, path_m: float) -> float:
    """The share of the turbulence's variance the record generated for ``path_m`` holds: the spectrum over its
    band, the frequency step to the Nyquist frequency, over ``sigma^2``."""
    w = params.wind
    n_gen, df = _turbulence_grid(params, path_m)
    f = np.arange(1, n_gen // 2 + 1) * df
    sigma = w.turbulence_intensity * abs(w.speed_m_s)
    return float(np.sum(von_karman_psd(f, sigma, w.turbulence_length_m, w.speed_m_s)) * df / sigma ** 2)


def turbulence(params: Params, path_m: float) -> np.ndarray:
    """The across-track turbulence (m/s, mean zero) along a path of at least ``path_m`` through the frozen field,
    every ``|U|`` :data:`TURBULENCE_DT_S` (at a fixed point: every :data:`TURBULENCE_DT_S` s): a sum of cosines at
    the record's frequencies, amplitudes from :func:`von_karman_psd` (sigma = ``turbulence_intensity x
    |speed_m_s|``), phases from ``numpy.random.default_rng(wind.seed)``. Periodic over its length (a power of two
    samples, :func:`_turbulence_grid`). Deterministic: the same parameters give the same wind."""
    w = params.wind
    n_gen, df = _turbulence_grid(params, path_m)
    k = np.arange(n_gen // 2 + 1)
    amp = np.zeros(len(k))
    sigma = w.turbulence_intensity * abs(w.speed_m_s)
    amp[1:] = np.sqrt(2.0 * von_karman_psd(k[1:] * df, sigma, w.turbulence_length_m, w.speed_m_s) * df)
    phase = np.random.default_rng(w.seed).uniform(0.0, 2.0 * math.pi, size=len(k))
    return np.fft.irfft(0.5 * n_gen * amp * np.exp(1j * phase), n=n_gen)


def turbulence_table(params: Params) -> np.ndarray:
    """The plant's turbulence table for the run's path (:func:`turbulence`, :func:`turbulence_path_m`), or
    :data:`NO_TURBULENCE`."""
    if params.wind.turbulence_intensity <= 0:
        return NO_TURBULENCE
    return np.ascontiguousarray(turbulence(params, turbulence_path_m(params)))


@inlined
def wind_path_step(c, path, station_m, t):
    """Advance the car's path through the frozen field (``path``: :data:`WP` entries) to station ``station_m`` (m)
    at time ``t`` (s): the field moves with the mean wind ``U`` at its angle ``a`` to the track, so the step is
    ``sqrt((dx - |U| cos a dt)^2 + (U sin a dt)^2)`` (across the track: ``sqrt(dx^2 + (U dt)^2)``), its polyline
    period by period. Returns the path (m)."""
    if path[WP.started] != 0.0:
        dt = t - path[WP.time_s]
        dx = station_m - path[WP.station_m] - abs(c[WD.mean_m_s]) * c[WD.cos_angle] * dt
        dy = c[WD.mean_m_s] * c[WD.sin_angle] * dt
        path[WP.path_m] += math.sqrt(dx * dx + dy * dy)
    else:
        path[WP.started] = 1.0
        path[WP.path_m] = abs(c[WD.mean_m_s]) * t
    path[WP.station_m] = station_m
    path[WP.time_s] = t
    return path[WP.path_m]


@inlined
def wind_speed_at(c, table, t, path_m):
    """The crosswind at time ``t`` (s) from the :data:`WD` constants ``c``: the mean, its turbulence at the distance
    ``path_m`` (m) along the car's path through the field (``table``, :func:`turbulence_table`, linear between its
    samples, periodic over its length) and the 1-cos gust in time (m/s, + toward the track's +n)."""
    w = c[WD.mean_m_s]
    ds = c[WD.turbulence_ds_m]
    if ds > 0.0:
        n = table.shape[0]
        x = path_m / ds
        x -= n * math.floor(x / n)
        i = int(x)
        if i >= n:  # x rounded up to n
            i = n - 1
        j = i + 1 if i + 1 < n else 0
        w += table[i] + (x - i) * (table[j] - table[i])
    g = c[WD.gust_m_s]
    if g != 0.0:
        s = t - c[WD.start_s]
        rise, hold = c[WD.rise_s], c[WD.hold_s]
        if 0.0 < s < 2.0 * rise + hold:
            if s < rise:
                w += g * 0.5 * (1.0 - math.cos(math.pi * s / rise))
            elif s <= rise + hold:
                w += g
            else:
                w += g * 0.5 * (1.0 - math.cos(math.pi * (2.0 * rise + hold - s) / rise))
    return w


@inlined
def relative_wind(c, v, w):
    """The air's velocity relative to a car at speed ``v`` (m/s, along the track) in the wind ``w`` (m/s, at the
    wind's angle ``a``; its sign the side it blows toward): ``(along, across)`` = ``(|w| cos a - v, w sin a)``
    (m/s; across the track: ``(-v, w)``)."""
    return abs(w) * c[WD.cos_angle] - v, w * c[WD.sin_angle]


@inlined
def wind_forces(c, v, w):
    """The quasi-steady side force along n and lift along u (N) on a car at speed ``v`` (m/s, along the track)
    in the wind ``w`` (m/s) at its angle to the track: ``1/2 rho A V^2 C(beta)`` with the relative wind
    (:func:`relative_wind`) ``V^2 = along^2 + across^2`` at the yaw ``beta = atan(|across| / |along|)``, each
    coefficient linear in it to the saturation yaw; the side force takes the across component's sign. Across the
    track ``V^2 = v^2 + w^2`` and ``beta = atan(|w| / |v|)``."""
    along, across = relative_wind(c, v, w)
    if across == 0.0:
        return 0.0, 0.0
    beta = math.atan2(abs(across), abs(along))
    share = beta / c[WD.yaw_sat_rad]
    if share > 1.0:
        share = 1.0
    q = c[WD.q_area_m2] * (along * along + across * across) * share
    f_n = q * c[WD.cy]
    return (f_n if across > 0.0 else -f_n), q * c[WD.cz]
