"""``maglev bench``: a fixed, versioned suite of tasks that scores any controller (docs/guide/bench.md).

:mod:`.suite` the tasks, :mod:`.scoring` the scores (pure functions of a run summary), :mod:`.run`
running them on the process pool and writing the bench directory, :mod:`.plots` its figure.
"""

from .run import BUILTIN, BenchResult, ControllerSpec, parse_controllers, run_bench, write_bench
from .scoring import METRICS, overall_score, task_score
from .suite import SUITE_VERSION, TASKS, select_tasks

__all__ = ["BUILTIN", "BenchResult", "ControllerSpec", "METRICS", "SUITE_VERSION", "TASKS", "overall_score",
           "parse_controllers", "run_bench", "select_tasks", "task_score", "write_bench"]
