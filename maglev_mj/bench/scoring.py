"""The bench's scores: pure functions of a run's summary (``summary.json``), never of its channels.

Every metric is a summary key (:func:`maglev_mj.results.summarize`, each defined in
:mod:`maglev_mj.metrics`); the bench only maps it to a sub-score in [0, 1] and weighs them.

**Sub-score.** A metric ``x`` whose smaller values are better scores ``1 / (1 + (x / half)**2)``, one
whose larger values are better ``1 / (1 + (half / x)**2)``: 1 at the ideal (0, resp. infinitely large),
0.5 at ``half``, strictly monotone for ``x > 0``; the square keeps small differences near the ideal
small and sends a bad value quickly towards 0. A metric that is missing (None, not finite: e.g. no
flight, no arrival) scores 0, the worst. A negative value of a smaller-is-better metric (energy
recovered beyond what was drawn) counts as 0.

**Quality** ``Q`` is the weighted sum of the sub-scores (:data:`METRICS`; the weights sum to 1).

**Task score** (0-100): a completed trip (``trip_completed``) scores ``50 + 50 Q``; a failed one
``49 Q p``, ``p`` the fraction of the simulated time it ran (``sim_time_s / sim.duration_s``: a run that
stopped at once has drawn little energy and touched few wheels, so its quality counts only for how long
it flew). So any failed trip (at most 49) scores below any completed one (at least 50): finishing the
trip comes first, the quality ranks controllers that all finish.

**Overall score**: the mean of the task scores, every task weighed alike (:func:`overall_score`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

__all__ = ["METRICS", "Metric", "COMPLETED_FLOOR", "FAILED_CEILING", "metric_score", "metric_scores", "quality",
           "task_score", "overall_score"]

#: a completed trip's score is at least this; a failed trip's at most :data:`FAILED_CEILING`
COMPLETED_FLOOR = 50.0
FAILED_CEILING = 49.0


@dataclass(frozen=True)
class Metric:
    """A scored summary key: its ``weight`` in the quality, the value scoring one half (``half``, in the
    key's unit), whether larger values are better, and why (the reason of the weight and the half)."""

    key: str
    weight: float
    half: float
    larger_is_better: bool
    why: str


#: the scored metrics (weights sum to 1)
METRICS: tuple[Metric, ...] = (
    Metric("lev_gap_rms_error_m", 0.20, 0.002, False,
           "holding the flying gap is the levitation controller's task; 2 mm r.m.s. is 8 % of the 25 mm gap"),
    Metric("min_lev_gap_m", 0.10, 0.015, True,
           "the margin the arrays kept in flight; below 15 mm they have used 40 % of the 25 mm gap"),
    Metric("vertical_limit_contact_time_s", 0.10, 0.5, False,
           "the vertical limiting wheels are a safety stop: every contact is a failure of the gap loop"),
    Metric("guidance_wheel_contact_time_s", 0.10, 5.0, False,
           "guidance wheels wear and make noise, but some contact in a tight curve is expected: the built-in "
           "controller bears on them for 4.2 s through the test track's 50 m curve at 10 m/s"),
    Metric("ride_sperling_wz_z", 0.10, 2.5, False,
           "passengers' vertical ride; Sperling's Wz 2.5 is the railways' limit of a good ride"),
    Metric("ride_sperling_wz_y", 0.10, 2.5, False, "passengers' lateral ride, the same limit"),
    Metric("peak_current_pu", 0.15, 1.5, False,
           "the inverter and the winding are sized for the peak current; 1.5 pu is a short-time rating"),
    Metric("energy_kwh_per_km", 0.15, 10.0, False,
           "the operating cost (net energy over the trip's length); 10 kWh/km is about twice what the "
           "built-in controller draws on the test track (5.8 kWh/km)"),
)


def _number(value: Any) -> float | None:
    if value is None or isinstance(value, bool):
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def metric_score(metric: Metric, value: Any) -> float:
    """The sub-score in [0, 1] of ``value`` for ``metric`` (module docstring); 0 when ``value`` is missing."""
    x = _number(value)
    if x is None:
        return 0.0
    if metric.larger_is_better:
        return 0.0 if x <= 0.0 else 1.0 / (1.0 + (metric.half / x) ** 2)
    return 1.0 / (1.0 + (max(x, 0.0) / metric.half) ** 2)


def metric_scores(summary: Mapping[str, Any], metrics: Sequence[Metric] = METRICS) -> dict[str, float]:
    """``key -> sub-score`` for every metric of ``metrics`` from ``summary``."""
    return {m.key: metric_score(m, summary.get(m.key)) for m in metrics}


def quality(summary: Mapping[str, Any], metrics: Sequence[Metric] = METRICS) -> float:
    """``Q`` in [0, 1]: the weighted sum of the sub-scores (the weights of ``metrics`` sum to 1)."""
    scores = metric_scores(summary, metrics)
    return sum(m.weight * scores[m.key] for m in metrics)


def _progress(summary: Mapping[str, Any]) -> float:
    """The fraction of the planned simulated time that ran, in [0, 1]."""
    ran = _number(summary.get("sim_time_s"))
    planned = _number(((summary.get("params") or {}).get("sim") or {}).get("duration_s"))
    if ran is None or planned is None or planned <= 0:
        return 0.0
    return min(max(ran / planned, 0.0), 1.0)


def task_score(summary: Mapping[str, Any], metrics: Sequence[Metric] = METRICS) -> float:
    """The task score, 0-100 (module docstring): ``50 + 50 Q`` for a completed trip, ``49 Q p`` else."""
    q = quality(summary, metrics)
    if summary.get("trip_completed") is True:
        return COMPLETED_FLOOR + (100.0 - COMPLETED_FLOOR) * q
    return FAILED_CEILING * q * _progress(summary)


def overall_score(task_scores: Sequence[float]) -> float | None:
    """The mean of ``task_scores`` (every task weighed alike); None for none."""
    scores = list(task_scores)
    return sum(scores) / len(scores) if scores else None
