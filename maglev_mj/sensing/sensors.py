"""What the controller sees: quantised position, gap sensors, phase currents, DC link.

The controller never reads MuJoCo's state; it gets a :class:`~maglev_mj.control.protocol.Readings`
each PWM period.

* Forward position: an incremental pulse count of ``position_step_m`` (18 mm) marks,
  reset to the absolute position at every ``position_reset_m`` (432 mm, one motor
  wavelength) mark. The counter is absolute at power-up (the vehicle starts at a known
  station); then each mark crossed adds (forward) or takes (backward) one step, and a reset
  mark sets the count to its own absolute value. Without faults the reading is the last
  mark passed (floor), so between marks the true position lies in ``[reading, reading +
  step)``. Faults: marks lost (``marks_lost_s`` for ``marks_lost_duration_s``: no mark is
  counted, reset marks included) leave the count short by the marks missed until the first
  reset mark crossed after the loss; the paper's Fig 6 case, every
  ``missing_pulse_period_s`` the reading short by ``missing_pulse_error_m`` for
  ``missing_pulse_duration_s``, is laid over the count as the paper states it (20 mm for 50
  ms: about one missed 18 mm pulse until the next reset, up to 43 ms at 10 m/s).
* Gap sensors (laser, paper Sec 3.4): levitation gap and lateral displacement of each
  magnet segment, with white noise and a latency of whole PWM periods. Fault: from
  ``gap_sensor_fault_s`` the levitation gap sensor of segment ``gap_sensor_index`` holds its
  last reading (``stuck``) or reads 0 (``dead``, out of range).
* Current sensors: the three line currents at the inverter terminals, each with white noise;
  delivered as the measured line-current space vector (complex, A).
* DC-link voltage with white noise.

Noise is drawn per run from one seeded generator, so a run is deterministic under its seed, in
blocks of :data:`NOISE_BLOCK_PERIODS` periods: the first by numpy's ``standard_normal``, the later
ones (runs longer than 26 s) from the same generator's raw words by the compiled ziggurat of
:mod:`maglev_mj.sensing.ziggurat` (the same distribution, other numbers, a quarter of the time).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba.types import complex128, float64, int64  # noqa: F401  (the bundle's field types)

from ..bundles import bundle, inlined
from ..control.protocol import Readings
from ..drive.status import status_arrays
from ..params import Params
from .ziggurat import standard_normal_into

_SQRT_2_3 = math.sqrt(2.0 / 3.0)


class SensorKernel(NamedTuple):
    """The sensors' arrays and constants for the compiled kernels (build with :func:`~maglev_mj.bundles.bundle`).

    ``delay_periods``: gap-sensor latency; ``gap_buffer_m``, ``lateral_buffer_m``
    (delay + 1, n_seg) its ring buffers; pre-drawn noise per period: ``gap_noise_m``
    (n, 2 n_seg: gap then lateral), ``current_noise_a`` (n, n_drives) complex,
    ``dc_link_noise_v`` (n,); the position counter: ``position_mark_m``, ``position_origin_m``,
    ``reset_marks`` (marks per absolute reset), ``counter`` (3,) state (initialised 0/1, cell of the
    last reading, counted cell), the lost-marks window ``[marks_lost_s, marks_lost_end_s)`` (s;
    start 0: none) and the missing-pulse fault (period, error, duration; period 0: none); the gap
    sensor fault: time (0: none), segment, dead (1) or stuck (0), ``gap_held_m`` (2,) state
    (held value, 0/1 held).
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
    reset_marks: int64
    counter: float64[:]
    marks_lost_s: float64
    marks_lost_end_s: float64
    gap_fault_s: float64
    gap_fault_index: int64
    gap_fault_dead: int64
    gap_held_m: float64[:]


#: Noise is pre-drawn for at most this many periods at a time (26 s at 5 kHz): a run up to that
#: long draws it once; a longer one draws the next block when it has used one (``noise_base``),
#: so a trip of minutes holds 26 s of noise (50 MB with 12 segments), not all of it.
NOISE_BLOCK_PERIODS = 2 ** 17


class Sensors:
    """Sensor models with noise, quantisation, latency and faults.

    Args:
        params: scenario parameters.
        n_segments: number of magnet segments with gap sensors.
        n_drives: number of drives whose line currents are measured.
        n_periods: periods to pre-draw noise for (the run length, at most
            :data:`NOISE_BLOCK_PERIODS`); the next block is drawn as needed.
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
        self._n_periods = min(max(int(n_periods), 1), NOISE_BLOCK_PERIODS)
        self.noise_base = -self._n_periods  # first period of the current noise block (0 after the first draw)
        self._origin_m = 0.0
        self._counter = np.zeros(3)
        self._gap_held = np.zeros(2)
        self._reset_marks = max(int(round(self.p.position_reset_m / self.p.position_step_m)), 1)
        self._draw()
        if n_periods > self._n_periods:  # later blocks to come: compile (or load) their ziggurat now, not mid-run
            standard_normal_into(np.random.PCG64(0), np.empty(1))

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
        self._counter[:] = 0.0  # the counter is absolute again at its next reading
        self.kernel = self.kernel._replace(position_origin_m=self._origin_m)

    def next_noise_block(self) -> None:
        """Draw the next block of noise (periods ``noise_base .. noise_base + block - 1`` after it)."""
        self._draw()

    @property
    def noise_block_periods(self) -> int:
        """Periods per pre-drawn noise block."""
        return self._n_periods

    def _draw(self) -> None:
        n = self._n_periods
        self.noise_base += n
        # three independent phase noises -> amplitude-invariant space vector: sigma*sqrt(2/3) per axis
        sig = self.p.current_noise_a * _SQRT_2_3
        if self.noise_base > 0:
            # the next block, into the same arrays (no new memory), from the same generator's words by
            # the compiled ziggurat (maglev_mj.sensing.ziggurat: the same distribution, scaled as drawn,
            # a quarter of numpy's time); the real and imaginary parts of the current noise interleaved
            bits = self.rng.bit_generator
            standard_normal_into(bits, self._gap_noise, self.p.gap_noise_m)
            standard_normal_into(bits, self._cur_noise.view(np.float64), sig)
            standard_normal_into(bits, self._dc_noise, self.p.dc_link_noise_v)
        else:  # the first block: numpy's standard_normal (the numbers every result so far was run with)
            self._gap_noise = self.rng.standard_normal((n, 2 * self.n_seg))
            cur_z = self.rng.standard_normal((n, 2 * self.n_drives))
            self._dc_noise = self.rng.standard_normal(n)
            self._cur_noise = np.empty((n, self.n_drives), complex)
            self._gap_noise *= self.p.gap_noise_m
            np.multiply(cur_z[:, : self.n_drives], sig, out=self._cur_noise.real)
            np.multiply(cur_z[:, self.n_drives:], sig, out=self._cur_noise.imag)
            self._dc_noise *= self.p.dc_link_noise_v
        self._i = 0
        f = self.f
        self.kernel = bundle(
            SensorKernel, delay_periods=self.delay, gap_buffer_m=self._gap_buf, lateral_buffer_m=self._lat_buf,
            gap_noise_m=self._gap_noise, current_noise_a=self._cur_noise, dc_link_noise_v=self._dc_noise,
            position_mark_m=self.p.position_step_m, position_origin_m=self._origin_m,
            missing_pulse_period_s=f.missing_pulse_period_s, missing_pulse_error_m=f.missing_pulse_error_m,
            missing_pulse_duration_s=f.missing_pulse_duration_s, reset_marks=self._reset_marks,
            counter=self._counter, marks_lost_s=f.marks_lost_s,
            marks_lost_end_s=f.marks_lost_s + f.marks_lost_duration_s, gap_fault_s=f.gap_sensor_fault_s,
            gap_fault_index=f.gap_sensor_index, gap_fault_dead=int(f.gap_sensor_mode == "dead"),
            gap_held_m=self._gap_held)

    def position_reading(self, station_m: float, time_s: float) -> float:
        """Quantised position the pulse counter reports for the true ``station_m``."""
        return float(position_reading(self.kernel, station_m, time_s))

    def read(self, *, time_s: float, station_m: float, lev_gap_m: np.ndarray, lateral_m: np.ndarray,
             line_current_a, dc_link_v: float, reference: tuple[float, float, float] = (math.nan,) * 3,
             gates_blocked: bool = False, drive_status=None, layout=None) -> Readings:
        """Sample every sensor for the true quantities of this period.

        ``reference`` (position m, speed m/s, acceleration m/s^2 of the profile), the inverters' status
        ``gates_blocked``, the drives' status words ``drive_status`` ((2 n_drives,): terminal states, then
        thermal loads, :func:`maglev_mj.drive.status.status_into`; None: left out) and ``layout`` are passed
        through into the :class:`Readings` (no sensor of this module measures them).
        """
        if self._i >= self._n_periods:
            self._draw()
        gap, lat = np.empty(self.n_seg), np.empty(self.n_seg)
        cur = np.empty(self.n_drives, complex)
        dc = sample_sensors(self.kernel, self._i, self._k, time_s, np.asarray(lev_gap_m, float),
                            np.asarray(lateral_m, float), np.asarray(line_current_a, complex), dc_link_v,
                            gap, lat, cur)
        self._i += 1
        self._k += 1
        terminals, utilisation = (None, None) if drive_status is None else status_arrays(np.asarray(drive_status))
        return Readings(time_s=time_s, position_m=self.position_reading(station_m, time_s),
                        position_mark_m=self.p.position_step_m, lev_gap_m=gap, lateral_m=lat,
                        line_current_a=cur, dc_link_v=float(dc), pos_ref_m=reference[0],
                        speed_ref_m_s=reference[1], accel_ref_m_s2=reference[2], gates_blocked=bool(gates_blocked),
                        drive_terminals=terminals, drive_thermal_utilisation=utilisation, layout=layout)


@inlined
def position_reading(sk, station_m, time_s):
    """The pulse counter's reading (m) for the true ``station_m`` at ``time_s`` (advances ``sk.counter``).

    ``sk``: :class:`SensorKernel`. The count changes by one step per mark crossed since the
    last reading (every mark crossed is counted, however far the jump), a reset mark sets it to
    its absolute value, and no mark is counted in the lost-marks window; the Fig 6 error is
    then subtracted while a pulse is missing."""
    fault_period_s = sk.missing_pulse_period_s
    step_m, origin_m, c = sk.position_mark_m, sk.position_origin_m, sk.counter
    cell = math.floor((station_m - origin_m) / step_m)
    if c[0] == 0.0:  # power-up: the counter starts absolute
        c[0], c[1], c[2] = 1.0, cell, cell
    elif cell != c[1]:
        lost = sk.marks_lost_s > 0.0 and sk.marks_lost_s <= time_s < sk.marks_lost_end_s
        if not lost:
            per = sk.reset_marks
            prev, count = int(c[1]), int(c[2])
            if cell > prev:
                for n in range(prev + 1, int(cell) + 1):  # mark n crossed forwards
                    count = n if n % per == 0 else count + 1
            else:
                for n in range(prev, int(cell), -1):  # mark n crossed backwards
                    count = n - 1 if n % per == 0 else count - 1
            c[2] = count
        c[1] = cell
    reading = c[2] * step_m + origin_m
    if fault_period_s > 0.0 and time_s >= fault_period_s:
        if time_s % fault_period_s < sk.missing_pulse_duration_s:
            reading -= sk.missing_pulse_error_m  # the count is short while the pulse is missing
    return reading


@inlined
def sample_sensors(sk, i, k, time_s, lev_gap_m, lateral_m, line_current_a, dc_link_v, out_gap, out_lat, out_cur):
    """Period ``i`` (at ``time_s``) of the gap, current and DC-link sensors (compiled).

    Gap and lateral readings pass through the ``sk.delay_periods``-period ring buffers
    (:class:`SensorKernel`) at slot ``k``; noise rows ``i`` of the pre-drawn arrays; the gap
    sensor fault replaces one reading. Writes ``out_gap``, ``out_lat`` (n_seg,), ``out_cur``
    (n_drives,) and returns the DC-link reading (V).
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
    if sk.gap_fault_s > 0.0 and time_s >= sk.gap_fault_s:
        j = sk.gap_fault_index
        held = sk.gap_held_m
        if sk.gap_fault_dead == 1:
            out_gap[j] = 0.0
        else:
            if held[1] == 0.0:
                held[0], held[1] = out_gap[j], 1.0
            out_gap[j] = held[0]
    for j in range(line_current_a.shape[0]):
        out_cur[j] = line_current_a[j] + sk.current_noise_a[i, j]
    return dc_link_v + sk.dc_link_noise_v[i]
