"""The drives of a vehicle as one bundle for the compiled loop: inverters and LSM sections side by side.

One drive per entry (``lsm.drives``: one for all segments, or one per segment, each the
single drive scaled by its share of the segments). The state the loop advances -- each
drive's winding current and the command its inverter applies this period -- lives here.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np
from numba.types import boolean, complex128, float64, int64  # noqa: F401  (the bundle's field types)

from ..bundles import bundle, index_map
from ..guideway.stator import StatorMap, initial_sections, placeholder_map
from ..params import FaultParams, InverterParams
from .faults import DriveFaults, drive_faults
from .lsm import DELTA_CURRENT_FACTOR, LSM, WAVENUMBER_PER_M
from .protection import UV
from .thermal import TH, replica_gains

__all__ = ["DriveBank", "APPLIED", "drive_bank", "bus_droop_per_w"]

#: rows of ``DriveBank.applied``: the pole-voltage command the inverters hold over this period
APPLIED = index_map("AppliedCommand", ("v_mag_v", "angle_rad"))


class DriveBank(NamedTuple):
    """Every drive's constants and state (build with :func:`drive_bank`).

    ``drive_of_segment`` (n_seg,), ``drive_share`` (n_drives,); per drive the winding
    ``resistance_ohm``, ``inductance_h`` and the current ``i_dq_a`` (complex, rotor frame,
    advanced in place); ``applied`` (2, n_drives): :data:`APPLIED` rows; the inverter model
    (``switched``, ``levels``, full ``dc_link_v``); ``i_ref_a`` (1 pu); the connection
    factors ``voltage_factor`` (winding / pole voltage) and ``current_factor`` (line / winding current);
    ``faults`` the drive and supply faults (:mod:`maglev_mj.drive.faults`); with guideway-fixed
    sections the ``stator`` map (else a disabled placeholder), each inverter's connected ``section``
    and ``changed`` flag (2N,), and the segments' overlap ``weights`` (2N, n_seg).

    The substation's bus (``wayside.substation_regulation_pu``, :func:`~maglev_mj.drive.sections.bus_now_v`):
    ``bus_droop_per_w`` regulation over rating (1/W; 0: a stiff bus); ``bus_w`` (2,) this period's drop of the link
    (pu of ``dc_link_v``) and the sum so far of this period's current, as power at the nominal link (W; a train's
    cars share one array, each adding its own); ``bus_roll`` whether this bank closes the period's sum (the lone
    vehicle; a train's last car).

    The undervoltage protection (``inverter.undervoltage_*``, :mod:`maglev_mj.drive.protection`): its trip and
    restart levels (pu of ``dc_link_v``; trip 0: none), its restart time (s; 0: latched) and ``uv_state``
    (:data:`~maglev_mj.drive.protection.UV` entries, advanced in place). ``safe_short``: a drive whose gates are
    off shorts its terminals (``inverter.safe_state = "short_circuit"``) rather than freewheeling, at electrical speeds
    of ``safe_short_min_omega`` (rad/s) and above (``inverter.short_circuit_above_m_s``). ``terminals`` (n_drives,):
    what each drive's terminals did in the last period (a :data:`~maglev_mj.drive.faults.TERMINALS` entry).

    The thermal protection (``inverter.junction_*``, ``heatsink_*``, ``thermal_trip``; :mod:`maglev_mj.drive.thermal`):
    ``thermal`` (:data:`~maglev_mj.drive.thermal.TH` rows, n_drives columns, advanced in place), the replicas' step
    gains ``thermal_gain`` (junction, heatsink) and limits ``thermal_limit_pu2`` (pu^2), ``thermal_per_a2`` the
    rating's ``1 / i_ref_a^2`` (1/A^2), whether a replica at its limit trips the drive (``thermal_trip``), and the
    utilisation both must cool to for a tripped drive to restart (``thermal_reset``; 0: latched).
    """

    drive_of_segment: int64[:]
    drive_share: float64[:]
    resistance_ohm: float64[:]
    inductance_h: float64[:]
    i_dq_a: complex128[:]
    applied: float64[:, :]
    switched: boolean
    levels: int64
    dc_link_v: float64
    i_ref_a: float64
    voltage_factor: complex128
    current_factor: complex128
    faults: DriveFaults
    stator: StatorMap
    section: int64[:]
    changed: boolean[:]
    weights: float64[:, :]
    bus_droop_per_w: float64
    bus_w: float64[:]
    bus_roll: boolean
    uv_trip_pu: float64
    uv_restart_pu: float64
    uv_restart_s: float64
    uv_state: float64[:]
    safe_short: boolean
    safe_short_min_omega: float64
    terminals: int64[:]
    thermal: float64[:, :]
    thermal_gain: float64[:]
    thermal_limit_pu2: float64[:]
    thermal_per_a2: float64
    thermal_trip: boolean
    thermal_reset: float64


def drive_bank(lsms: Sequence[LSM], inverter: InverterParams, *, drive_of_segment: np.ndarray,
               drive_share: np.ndarray, i_ref_a: float, faults: FaultParams | None = None,
               stator: StatorMap | None = None, position_m: float = 0.0,
               bus_droop_per_w: float = 0.0, period_s: float | None = None) -> DriveBank:
    """The bundle of ``lsms`` (one :class:`~maglev_mj.drive.lsm.LSM` per drive, their current
    copied in) fed by inverters of ``inverter``; zero volts applied; ``faults`` (default none).

    ``stator``: guideway-fixed sections (:func:`~maglev_mj.guideway.stator.stator_map`; the
    drives are then its wayside inverters, on their own DC link, switched as at ``position_m``);
    default: the vehicle-following drives. ``bus_droop_per_w``: the substation bus's regulation over its
    rating (1/W; :func:`bus_droop_per_w`), on a bus of its own. ``period_s``: the control period the thermal
    replicas step by (s; default ``1 / inverter.pwm_hz``)."""
    delta = lsms[0].params.connection == "delta"
    n_seg = len(drive_of_segment)
    on = stator is not None and bool(stator.enabled)
    nd = len(lsms)
    section = np.zeros(nd if on else 0, np.int64)
    if on:
        initial_sections(stator, float(position_m), section)
    return bundle(
        DriveBank, drive_of_segment=np.asarray(drive_of_segment, np.int64),
        drive_share=np.asarray(drive_share, float),
        resistance_ohm=np.array([lsm.params.resistance_ohm for lsm in lsms], float),
        inductance_h=np.array([lsm.params.inductance_h for lsm in lsms], float),
        i_dq_a=np.array([lsm.i_dq for lsm in lsms], complex), applied=np.zeros((len(APPLIED), len(lsms))),
        switched=inverter.model == "switched", levels=int(inverter.levels),
        dc_link_v=float(stator.dc_link_v) if on else inverter.dc_link_v,
        i_ref_a=i_ref_a, voltage_factor=lsms[0]._vfac, current_factor=DELTA_CURRENT_FACTOR if delta else 1.0 + 0j,
        faults=drive_faults(faults if faults is not None else FaultParams()),
        stator=stator if stator is not None else _placeholder_map(n_seg), section=section,
        changed=np.zeros(len(section), np.bool_), weights=np.zeros((len(section), n_seg)),
        bus_droop_per_w=float(bus_droop_per_w) if on else 0.0, bus_w=np.zeros(2), bus_roll=True,
        uv_trip_pu=float(inverter.undervoltage_trip_pu), uv_restart_pu=float(inverter.undervoltage_restart_pu),
        uv_restart_s=float(inverter.undervoltage_restart_s), uv_state=np.zeros(len(UV)),
        safe_short=inverter.safe_state == "short_circuit",
        safe_short_min_omega=float(WAVENUMBER_PER_M * inverter.short_circuit_above_m_s),
        terminals=np.zeros(nd, np.int64), thermal=np.zeros((len(TH), nd)),
        thermal_gain=np.array(replica_gains(inverter, 1.0 / inverter.pwm_hz if period_s is None else period_s)),
        thermal_limit_pu2=np.array([inverter.junction_limit_pu ** 2, inverter.heatsink_limit_pu ** 2]),
        thermal_per_a2=1.0 / (i_ref_a * i_ref_a), thermal_trip=bool(inverter.thermal_trip),
        thermal_reset=float(inverter.thermal_reset_utilisation))


def bus_droop_per_w(params) -> float:
    """The substation bus's internal drop per unit of its nominal link per watt drawn at that link (1/W):
    ``wayside.substation_regulation_pu / wayside.substation_rating_w`` (0 without a regulation)."""
    w = params.wayside
    return w.substation_regulation_pu / w.substation_rating_w if w.substation_regulation_pu > 0 else 0.0


def _placeholder_map(n_seg: int) -> StatorMap:
    """A disabled :class:`~maglev_mj.guideway.stator.StatorMap` (the vehicle-following drives)."""
    return placeholder_map(np.zeros(n_seg, np.int64), np.zeros(n_seg), 1.0)
