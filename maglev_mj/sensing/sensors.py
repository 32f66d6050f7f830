"""What the controller sees: quantised position, gap sensors, phase currents, DC link.

The controller never reads MuJoCo's state; it gets a :class:`Readings` each PWM period.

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
from dataclasses import dataclass

import numpy as np

from ..params import Params

_SQRT_2_3 = math.sqrt(2.0 / 3.0)


@dataclass
class Readings:
    """One PWM period of sensor data. Arrays are per magnet segment (plant order)."""

    time_s: float
    position_m: float  # last position mark passed (quantised), m
    position_mark_m: float  # resolution of the marks, m
    lev_gap_m: np.ndarray
    lateral_m: np.ndarray
    line_current_a: np.ndarray  # complex space vector per drive, A
    dc_link_v: float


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
        self._draw()
        self.origin_m = 0.0

    def _draw(self) -> None:
        n = self._n_periods
        self._gap_noise = self.rng.standard_normal((n, 2 * self.n_seg)) * self.p.gap_noise_m
        # three independent phase noises -> amplitude-invariant space vector: sigma*sqrt(2/3) per axis
        sig = self.p.current_noise_a * _SQRT_2_3
        z = self.rng.standard_normal((n, 2 * self.n_drives)) * sig
        self._cur_noise = z[:, : self.n_drives] + 1j * z[:, self.n_drives:]
        self._dc_noise = self.rng.standard_normal(n) * self.p.dc_link_noise_v
        self._i = 0

    def position_reading(self, station_m: float, time_s: float) -> float:
        """Quantised position the pulse counter reports for the true ``station_m``."""
        step = self.p.position_step_m
        reading = math.floor((station_m - self.origin_m) / step) * step + self.origin_m
        f = self.f
        if f.missing_pulse_period_s > 0 and time_s >= f.missing_pulse_period_s:
            if time_s % f.missing_pulse_period_s < f.missing_pulse_duration_s:
                reading -= f.missing_pulse_error_m  # the count is short while the pulse is missing
        return reading

    def read(self, *, time_s: float, station_m: float, lev_gap_m: np.ndarray, lateral_m: np.ndarray,
             line_current_a, dc_link_v: float) -> Readings:
        """Sample every sensor for the true quantities of this period."""
        if self._i >= self._n_periods:
            self._draw()
        i = self._i
        self._i += 1
        k = self._k % (self.delay + 1)
        self._gap_buf[k] = lev_gap_m + self._gap_noise[i, : self.n_seg]
        self._lat_buf[k] = lateral_m + self._gap_noise[i, self.n_seg:]
        self._k += 1
        old = (self._k) % (self.delay + 1) if self._k > self.delay else 0
        return Readings(
            time_s=time_s,
            position_m=self.position_reading(station_m, time_s),
            position_mark_m=self.p.position_step_m,
            lev_gap_m=self._gap_buf[old].copy(),
            lateral_m=self._lat_buf[old].copy(),
            line_current_a=np.asarray(line_current_a, complex) + self._cur_noise[i],
            dc_link_v=dc_link_v + float(self._dc_noise[i]),
        )
