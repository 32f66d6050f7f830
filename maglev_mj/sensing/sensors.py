"""What the controller sees: quantised position, gap sensors, phase currents, DC link.

The controller never reads MuJoCo's state; it gets a :class:`~maglev_mj.control.protocol.Readings`
each PWM period.

* Forward position: an incremental pulse count of ``position_step_m`` (18 mm) marks,
  reset to the absolute position every ``position_reset_m`` (432 mm, one motor
  wavelength). The reading is the last mark passed (floor), so between marks the true
  position lies in ``[reading, reading + step)``. Fault (paper Fig 6): every
  ``missing_pulse_period_s`` a location pulse goes missing and the reading is short by
  ``missing_pulse_error_m`` for ``missing_pulse_duration_s`` (then the absolute reset
  restores the count).
* Gap sensors (laser, paper Sec 3.4): levitation gap and lateral displacement of each
  magnet segment, with white noise and a latency of whole PWM periods.
* Current sensors: the three line currents at the inverter terminals, each with white noise;
  delivered as the measured line-current space vector (complex, A).
* DC-link voltage with white noise.

Noise is drawn per run from one seeded generator, so a run is deterministic under its seed.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba.types import complex128, float64, int64  # noqa: F401  (the bundle's field types)

from ..bundles import bundle
from ..control.protocol import Readings
from ..params import Params

_SQRT_2_3 = math.sqrt(2.0 / 3.0)


class SensorKernel(NamedTuple):
    """The sensors' arrays and constants for the compiled kernels (build with :func:`~maglev_mj.bundles.bundle`).

    ``delay_periods``: gap-sensor latency; ``gap_buffer_m``, ``lateral_buffer_m``
    (delay + 1, n_seg) its ring buffers; pre-drawn noise per period: ``gap_noise_m``
    (n, 2 n_seg: gap then lateral), ``current_noise_a`` (n, n_drives) complex,
    ``dc_link_noise_v`` (n,); the position counter: ``position_mark_m``, ``position_origin_m``
    and the missing-pulse fault (period, error, duration; period 0: none).
    """

    delay_periods: int64
    gap_buffer_m: float64[:, :]
    lateral_buffer_m: float64[:, :]
    gap_noise_m: float64[:, :]
    current_noise_a: complex128[:, :]
    dc_link_noise_v: float64[:]
    position_mark_m: float64
    position_origin_m: float64
    missing_pulse_period_s: float64
    missing_pulse_error_m: float64
    missing_pulse_duration_s: float64


class Sensors:
    """Sensor models with noise, quantisation, latency and faults.

    Args:
        params: scenario parameters.
        n_segments: number of magnet segments with gap sensors.
        n_drives: number of drives whose line currents are measured.
        n_periods: periods to pre-draw noise for (the run length); more are drawn as needed.
    """

    def __init__(self, params: Params, *, n_segments: int, n_drives: int, n_periods: int):
        self.p = params.sensors
        self.f = params.faults
        self.n_seg, self.n_drives = n_segments, n_drives
        self.rng = np.random.default_rng(params.sim.seed)
        self.delay = int(round(self.p.gap_delay_s * params.inverter.pwm_hz))
        self._gap_buf = np.zeros((self.delay + 1, n_segments))
        self._lat_buf = np.zeros((self.delay + 1, n_segments))
        self._k = 0
        self._n_periods = max(int(n_periods), 1)
        self._origin_m = 0.0
        self._draw()

    @property
    def latency_lines_m(self) -> tuple[np.ndarray, np.ndarray]:
        """The gap and the lateral readings' latency ring buffers, (delay + 1, n_seg) each, m (live views)."""
        return self._gap_buf, self._lat_buf

    @property
    def origin_m(self) -> float:
        """Absolute position of the counter's zero (m); the marks lie at ``origin + n * step``."""
        return self._origin_m

    @origin_m.setter
    def origin_m(self, value: float) -> None:
        self._origin_m = float(value)
        self.kernel = self.kernel._replace(position_origin_m=self._origin_m)

    def _draw(self) -> None:
        n = self._n_periods
        self._gap_noise = self.rng.standard_normal((n, 2 * self.n_seg)) * self.p.gap_noise_m
        # three independent phase noises -> amplitude-invariant space vector: sigma*sqrt(2/3) per axis
        sig = self.p.current_noise_a * _SQRT_2_3
        z = self.rng.standard_normal((n, 2 * self.n_drives)) * sig
        self._cur_noise = z[:, : self.n_drives] + 1j * z[:, self.n_drives:]
        self._dc_noise = self.rng.standard_normal(n) * self.p.dc_link_noise_v
        self._i = 0
        f = self.f
        self.kernel = bundle(
            SensorKernel, delay_periods=self.delay, gap_buffer_m=self._gap_buf, lateral_buffer_m=self._lat_buf,
            gap_noise_m=self._gap_noise, current_noise_a=self._cur_noise, dc_link_noise_v=self._dc_noise,
            position_mark_m=self.p.position_step_m, position_origin_m=self._origin_m,
            missing_pulse_period_s=f.missing_pulse_period_s, missing_pulse_error_m=f.missing_pulse_error_m,
            missing_pulse_duration_s=f.missing_pulse_duration_s)

    def position_reading(self, station_m: float, time_s: float) -> float:
        """Quantised position the pulse counter reports for the true ``station_m``."""
        return float(position_reading(self.kernel, station_m, time_s))

    def read(self, *, time_s: float, station_m: float, lev_gap_m: np.ndarray, lateral_m: np.ndarray,
             line_current_a, dc_link_v: float, reference: tuple[float, float, float] = (math.nan,) * 3,
             layout=None) -> Readings:
        """Sample every sensor for the true quantities of this period.

        ``reference`` (position m, speed m/s, acceleration m/s^2 of the profile) and
        ``layout`` are passed through into the :class:`Readings` (the sensors know neither).
        """
        if self._i >= self._n_periods:
            self._draw()
        gap, lat = np.empty(self.n_seg), np.empty(self.n_seg)
        cur = np.empty(self.n_drives, complex)
        dc = sample_sensors(self.kernel, self._i, self._k, np.asarray(lev_gap_m, float),
                            np.asarray(lateral_m, float), np.asarray(line_current_a, complex), dc_link_v,
                            gap, lat, cur)
        self._i += 1
        self._k += 1
        return Readings(time_s=time_s, position_m=self.position_reading(station_m, time_s),
                        position_mark_m=self.p.position_step_m, lev_gap_m=gap, lateral_m=lat,
                        line_current_a=cur, dc_link_v=float(dc), pos_ref_m=reference[0],
                        speed_ref_m_s=reference[1], accel_ref_m_s2=reference[2], layout=layout)


@numba.njit(cache=True, inline="always")
def position_reading(sk, station_m, time_s):
    """The pulse counter's reading (m): the last mark passed, short by the fault while a pulse is missing.

    ``sk``: :class:`SensorKernel` (mark spacing, origin, fault)."""
    step_m, origin_m, fault_period_s = sk.position_mark_m, sk.position_origin_m, sk.missing_pulse_period_s
    reading = math.floor((station_m - origin_m) / step_m) * step_m + origin_m
    if fault_period_s > 0.0 and time_s >= fault_period_s:
        if time_s % fault_period_s < sk.missing_pulse_duration_s:
            reading -= sk.missing_pulse_error_m  # the count is short while the pulse is missing
    return reading


@numba.njit(cache=True, inline="always")
def sample_sensors(sk, i, k, lev_gap_m, lateral_m, line_current_a, dc_link_v, out_gap, out_lat, out_cur):
    """Period ``i`` of the gap, current and DC-link sensors (compiled).

    Gap and lateral readings pass through the ``sk.delay_periods``-period ring buffers
    (:class:`SensorKernel`) at slot ``k``; noise rows ``i`` of the pre-drawn arrays. Writes
    ``out_gap``, ``out_lat`` (n_seg,), ``out_cur`` (n_drives,) and returns the DC-link reading (V).
    """
    delay, gap_buf, lat_buf, gap_noise = sk.delay_periods, sk.gap_buffer_m, sk.lateral_buffer_m, sk.gap_noise_m
    n_seg = lev_gap_m.shape[0]
    slot = k % (delay + 1)
    for j in range(n_seg):
        gap_buf[slot, j] = lev_gap_m[j] + gap_noise[i, j]
        lat_buf[slot, j] = lateral_m[j] + gap_noise[i, n_seg + j]
    old = (k + 1) % (delay + 1) if k + 1 > delay else 0
    for j in range(n_seg):
        out_gap[j] = gap_buf[old, j]
        out_lat[j] = lat_buf[old, j]
    for j in range(line_current_a.shape[0]):
        out_cur[j] = line_current_a[j] + sk.current_noise_a[i, j]
    return dc_link_v + sk.dc_link_noise_v[i]
