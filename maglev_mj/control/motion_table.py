"""The motion table every planned motion hands the controller, and its compiled sampler.

A table has one row per piece of constant jerk: ``(t_s, station_m, speed_m_s, accel_m_s2,
jerk_m_s3)`` at the piece's start, the last row the state at the end (at rest).
:class:`~maglev_mj.control.profile.Profile` (one rest-to-rest S-curve) and
:class:`~maglev_mj.control.trip.Trip` (stops and speed limits) both produce it.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["sample_profile", "MotionRows"]


@numba.njit(cache=True)
def sample_profile(table, start_station_m, t):
    """Compiled :meth:`Profile.sample` on :attr:`Profile.table`: ``(station, speed, accel, jerk)``."""
    n = table.shape[0] - 1
    if t >= table[n, 0]:
        return table[n, 1], 0.0, 0.0, 0.0
    if t < table[0, 0]:
        return start_station_m, 0.0, 0.0, 0.0
    k = np.searchsorted(table[:n, 0], t, side="right") - 1
    s, v, a, jk = table[k, 1], table[k, 2], table[k, 3], table[k, 4]
    dt = t - table[k, 0]
    return (s + dt * (v + dt * (0.5 * a + dt * jk / 6.0)), v + dt * (a + 0.5 * dt * jk), a + dt * jk, jk)


class MotionRows:
    """The motion-table interface of a planned motion that holds its table as ``rows`` (n, 5) and its
    ``start_station_m`` (m): :attr:`table`, the start and the end, :meth:`sample`, :meth:`sample_array`
    (:class:`~maglev_mj.control.trip.Trip`, :class:`~maglev_mj.control.emergency.EmergencyStop`)."""

    rows: np.ndarray
    start_station_m: float

    @property
    def table(self) -> np.ndarray:
        """A fresh (n, 5) float64 copy of ``rows``, the input of the compiled :func:`sample_profile`."""
        return np.array(self.rows, dtype=np.float64, order="C")

    @property
    def start_time_s(self) -> float:
        return float(self.rows[0, 0])

    @property
    def end_time_s(self) -> float:
        """Arrival at rest at the end (s)."""
        return float(self.rows[-1, 0])

    @property
    def end_station_m(self) -> float:
        return float(self.rows[-1, 1])

    @property
    def duration_s(self) -> float:
        """Start to rest at the end, dwells included (s)."""
        return self.end_time_s - self.start_time_s

    def sample(self, t: float) -> tuple[float, float, float, float]:
        """``(station_m, speed_m_s, accel_m_s2, jerk_m_s3)`` at time ``t`` (s), at rest before
        the start and after the end."""
        if not math.isfinite(t):
            raise ValueError(f"t = {t!r}: not a time")
        return sample_profile(self.rows, self.start_station_m, float(t))

    def sample_array(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`sample`: four float arrays shaped like ``t`` (NaN in, NaN out)."""
        t = np.asarray(t, dtype=float)
        out = np.full((4,) + t.shape, np.nan)
        flat = out.reshape(4, -1)
        for i, ti in enumerate(t.ravel()):
            if not math.isnan(ti):
                flat[:, i] = sample_profile(self.rows, self.start_station_m, ti)
        return out[0], out[1], out[2], out[3]
