"""The running state and the work arrays of one PWM-period loop (both engines)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.types import complex128, float64, int64  # noqa: F401  (the bundle's field types)

from ..bundles import bundle, index_map
from ..control.controller import RD
from ..drive.lsm import interval_memo

__all__ = ["LS", "ENERGY_KEYS", "SECTION_ENERGY_KEYS", "LoopScratch", "loop_scratch"]

#: the loop's running totals (one float vector, advanced in place)
LS = index_map("LoopState", ("time_s", "energy_in_j", "copper_loss_j", "airgap_j", "feeder_loss_j", "inverter_loss_j",
                             "switching_loss_j", "supply_j", "regenerated_j", "braking_resistor_j"))
#: the totals :class:`~maglev_mj.sim.Simulation` reports as ``energy`` (the first three always; the rest with
#: guideway-fixed stator sections, where ``copper_loss_j`` is the whole energised sections' and
#: ``supply_j`` - ``regenerated_j`` is what the substations delivered)
ENERGY_KEYS = ("energy_in_j", "copper_loss_j", "airgap_j")
SECTION_ENERGY_KEYS = ("feeder_loss_j", "inverter_loss_j", "switching_loss_j", "supply_j", "regenerated_j",
                       "braking_resistor_j")


class LoopScratch(NamedTuple):
    """Work arrays of :func:`run_periods`, allocated once per run: the loop itself never allocates.

    The sensors' readings of the period (``readings``: the scalar ones in
    :data:`~maglev_mj.control.controller.RD` order; gaps, lateral offsets (n_seg,), line
    currents (n_drives,) complex), the true line currents, the period-mean winding current
    and voltage per drive, the per-unit currents per segment, the inverter's voltage
    intervals (up to 7: durations, vectors, leg levels), the LSM step's interval memo
    (:func:`~maglev_mj.drive.lsm.interval_memo`: the drives of one design share a period's
    terms), each drive's flux linkage, and the drives' status words sampled with the readings
    (``drive_status`` (2 n_drives,): :func:`~maglev_mj.drive.status.status_into`'s layout).
    """

    readings: float64[:]
    gap_reading_m: float64[:]
    lateral_reading_m: float64[:]
    line_current_reading_a: complex128[:]
    line_current_a: complex128[:]
    i_mean_a: complex128[:]
    v_mean_v: complex128[:]
    id_seg_pu: float64[:]
    iq_seg_pu: float64[:]
    interval_s: float64[:]
    interval_v: complex128[:]
    interval_levels: int64[:, :]
    interval_memo: float64[:]
    psi_wb: float64[:]
    drive_status: float64[:]


def loop_scratch(n_seg: int, n_drives: int) -> LoopScratch:
    """A fresh :class:`LoopScratch` for ``n_seg`` segments and ``n_drives`` drives."""
    nd = n_drives
    return bundle(LoopScratch, readings=np.zeros(len(RD)), gap_reading_m=np.zeros(n_seg),
                  lateral_reading_m=np.zeros(n_seg), line_current_reading_a=np.zeros(nd, complex),
                  line_current_a=np.zeros(nd, complex), i_mean_a=np.zeros(nd, complex),
                  v_mean_v=np.zeros(nd, complex), id_seg_pu=np.zeros(n_seg), iq_seg_pu=np.zeros(n_seg),
                  interval_s=np.zeros(7), interval_v=np.zeros(7, complex),
                  interval_levels=np.zeros((7, 3), np.int64), interval_memo=interval_memo(),
                  psi_wb=np.zeros(nd), drive_status=np.zeros(2 * nd))
