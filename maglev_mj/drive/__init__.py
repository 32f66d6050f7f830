"""Drive: the N-level inverter and the LSM's electrical (dq) model, one PWM period at a time.

Conventions (space vectors, dq frame, connections) are defined in :mod:`maglev_mj.drive.lsm`.
"""

from .inverter import Inverter
from .lsm import (
    DELTA_CURRENT_FACTOR,
    DELTA_VOLTAGE_FACTOR,
    LSM,
    WAVENUMBER_PER_M,
    StepResult,
    clarke,
    flux_linkage_wb,
    inverse_clarke,
    line_current,
    thrust_n,
    winding_voltage,
)

__all__ = [
    "Inverter",
    "LSM",
    "StepResult",
    "WAVENUMBER_PER_M",
    "clarke",
    "inverse_clarke",
    "flux_linkage_wb",
    "thrust_n",
    "winding_voltage",
    "line_current",
    "DELTA_VOLTAGE_FACTOR",
    "DELTA_CURRENT_FACTOR",
]
