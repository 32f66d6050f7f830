"""Fault catalogue (``maglev faults``): each fault of ``[faults]`` where it hurts most in a trip.

:mod:`.catalogue` defines the cases, their places and their limits; :mod:`.study` runs them on
the process pool and writes ``faults.parquet``/``faults.csv`` and the figures (:mod:`.plots`).
Every number of a row is :func:`maglev_mj.metrics.fault_outcome`'s (a train's:
:func:`maglev_mj.metrics.train_fault_outcome`'s).
"""

from .catalogue import CASES, TRAIN_CASES, FaultCase, Limit, catalogue_for, check_limits, fault_places, plan, run_case
from .study import run_catalogue, write_catalogue, write_table

__all__ = ["CASES", "TRAIN_CASES", "catalogue_for", "FaultCase", "Limit", "check_limits", "fault_places", "plan",
           "run_case", "run_catalogue", "write_catalogue", "write_table"]
