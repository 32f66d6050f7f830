"""The controller seam: what a controller sees each PWM period, what it answers, and when.

A controller is any object with ``reset(params)`` and ``step(readings) -> command``
(:class:`Controller`, a runtime-checkable :class:`typing.Protocol`). The simulation calls

    controller.reset(params)                  once, before the first period (and on every Simulation.reset)
    command = controller.step(readings)       once per PWM period k, with the readings sampled at t_k

Timing (the one-period computation delay of a real drive): the command returned from the
readings sampled at ``t_k`` is applied by the inverters over the NEXT period,
``[t_k + T, t_k + 2T]`` (``T = 1 / inverter.pwm_hz``). Over the first period the inverters
apply zero volts. A controller that wants the mean rotor angle of the period its command
will act in must look 1.5 periods ahead of the sample.

Command convention (the package's one definition for the controller's output), per drive:
the inverter's POLE-voltage space vector, amplitude-invariant (``|v|`` is the phase peak
value, :mod:`maglev_mj.drive.lsm`), given by its magnitude ``v_mag_v`` (V, >= 0) and its
angle ``angle_rad`` in the STATIONARY frame (rad; 0 along phase a, counter-clockwise,
i.e. ``v_ab = v_mag_v * exp(j angle_rad)``), held over the period. The inverter shortens
a vector longer than its linear range ``Vdc_drive / sqrt(3)`` at its angle
(``Vdc_drive = inverter.dc_link_v * drive_share``). For a delta-connected LSM the winding
voltage is ``sqrt(3) exp(+j pi/6)`` times the pole voltage and the line current
``sqrt(3) exp(-j pi/6)`` times the winding current (:mod:`maglev_mj.drive.lsm`).

A command that is not two finite arrays of shape ``(n_drives,)``, or a ``step`` that
raises, stops the run with a reason naming the controller, the period and the time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from ..drive.faults import TERMINALS as DRIVE_TERMINALS
from ..params import Params
from ..vehicle_design import DriveLayout

__all__ = ["Command", "Controller", "DriveLayout", "DRIVE_TERMINALS", "Readings", "CommandError", "check_command"]


@dataclass(slots=True)
class Readings:
    """One PWM period of what the controller may know, sampled at ``time_s``.

    Sensors (noisy, quantised, delayed as :mod:`maglev_mj.sensing.sensors` models them):

    * ``time_s``: the sampling instant t_k (s).
    * ``position_m``: the pulse counter's reading, the last position mark passed (quantised
      to ``position_mark_m``, faults included), m.
    * ``position_mark_m``: the mark spacing (m).
    * ``lev_gap_m`` (n_segments,): gap sensor readings of the levitation gap per segment (m).
    * ``lateral_m`` (n_segments,): lateral displacement sensor readings per segment (m, left +).
    * ``line_current_a`` (n_drives,) complex: measured line-current space vector per drive
      at the inverter terminals, stationary frame (A).
    * ``dc_link_v``: measured DC-link voltage of the full drive (V; each drive has its share).
    * ``gates_blocked``: the inverters' status: True while their undervoltage protection holds every gate
      blocked over this period (``inverter.undervoltage_trip_pu``; no voltage reaches the windings, the
      currents freewheel through the diodes), so the command of the last period is not being applied.

    The drives' status words (what each drive's own electronics report, :mod:`maglev_mj.drive.status`):

    * ``drive_terminals`` (n_drives,) int64: what each drive's terminals did over the period just ended, a
      :data:`DRIVE_TERMINALS` entry (0 switching the command, 1 the diodes: its gates off, 2 shorted, 3 its
      output contactor open).
    * ``drive_thermal_utilisation`` (n_drives,): each drive's thermal utilisation (its replicas' ``(x / L)^2``), 1.0
      at its trip.

    Every engine fills both; a :class:`Readings` built by hand may leave them None.

    Reference (the trip profile at ``time_s``): ``pos_ref_m``, ``speed_ref_m_s``,
    ``accel_ref_m_s2``. Static layout: ``layout`` (:class:`~maglev_mj.vehicle_design.DriveLayout`:
    drive of each segment, shares, segment positions and names, the period).
    """

    time_s: float
    position_m: float
    position_mark_m: float
    lev_gap_m: np.ndarray
    lateral_m: np.ndarray
    line_current_a: np.ndarray
    dc_link_v: float
    pos_ref_m: float = math.nan
    speed_ref_m_s: float = math.nan
    accel_ref_m_s2: float = math.nan
    gates_blocked: bool = False
    drive_terminals: np.ndarray | None = None
    drive_thermal_utilisation: np.ndarray | None = None
    layout: DriveLayout | None = field(default=None, repr=False)

    @property
    def n_drives(self) -> int:
        return int(self.line_current_a.shape[0])

    @property
    def n_segments(self) -> int:
        return int(self.lev_gap_m.shape[0])


@dataclass(slots=True)
class Command:
    """Per drive, the pole-voltage space vector the inverter applies over the next period.

    ``v_mag_v`` (n_drives,): magnitude, phase peak (V); ``angle_rad`` (n_drives,): its angle
    in the stationary frame (rad). Convention: see the module docstring.

    Ownership: every controller the package ships returns a fresh ``Command`` with its own
    arrays each period (:meth:`fresh`), never a view of its buffers, so the caller owns it:
    ``cmd = super().step(r); cmd.v_mag_v = cmd.v_mag_v * 0.95; return cmd`` scales this period's
    command and nothing else, and a command kept from an earlier period keeps its values. (Copying
    two (n_drives,) arrays costs about 1.5 us a period, ~1 % of the Python loop's period.) The
    simulation copies what ``step`` returns before the next call, so a controller of one's own may
    reuse its ``Command``.
    """

    v_mag_v: np.ndarray
    angle_rad: np.ndarray

    @staticmethod
    def zeros(n_drives: int) -> "Command":
        return Command(np.zeros(n_drives), np.zeros(n_drives))

    @staticmethod
    def fresh(v_mag_v: np.ndarray, angle_rad: np.ndarray) -> "Command":
        """A new ``Command`` holding copies of the two (n_drives,) arrays (a controller's buffers stay its own)."""
        return Command(v_mag_v.copy(), angle_rad.copy())


@runtime_checkable
class Controller(Protocol):
    """Anything the simulation can close the loop with (see the module docstring for timing)."""

    def reset(self, params: Params) -> None:
        """Back to the initial state for a run of ``params`` (called before the first period)."""

    def step(self, readings: Readings) -> Command:
        """The command for the next period from the readings sampled now."""


class CommandError(ValueError):
    """A controller's step returned something the inverter cannot take."""


_FLOAT64 = np.dtype(np.float64)


def check_command(command, n_drives: int) -> tuple[np.ndarray, np.ndarray]:
    """``(v_mag_v, angle_rad)`` as float arrays of shape (n_drives,), or :class:`CommandError`."""
    v_mag, angle = getattr(command, "v_mag_v", None), getattr(command, "angle_rad", None)
    if (type(v_mag) is np.ndarray and type(angle) is np.ndarray and v_mag.dtype == _FLOAT64
            and angle.dtype == _FLOAT64 and v_mag.shape == (n_drives,) and angle.shape == (n_drives,)):
        # the common case, once a period in the Python engine: float64 (n_drives,) arrays, as np.asarray
        # below would return them. Their sum is finite when every entry is (a sum that overflows, an inf or
        # a NaN takes the full check below, which names the bad entries); a quarter of numpy's isfinite
        total = sum(v_mag.tolist()) + sum(angle.tolist())
        if total - total == 0.0:
            return v_mag, angle
    try:
        v_mag = np.asarray(command.v_mag_v, dtype=float)
        angle = np.asarray(command.angle_rad, dtype=float)
    except AttributeError:
        raise CommandError(f"returned {type(command).__name__}, not a Command (v_mag_v, angle_rad)") from None
    except (TypeError, ValueError) as exc:
        raise CommandError(f"command is not numeric ({exc})") from None
    for name, a in (("v_mag_v", v_mag), ("angle_rad", angle)):
        if a.shape != (n_drives,):
            raise CommandError(f"command {name} has shape {a.shape}, expected ({n_drives},)")
        if not np.all(np.isfinite(a)):
            raise CommandError(f"command {name} is not finite: {a.tolist()}")
    return v_mag, angle
