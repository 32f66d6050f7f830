"""Parameter sweeps: many runs of one scenario over a grid or a Latin-hypercube sample.

``maglev sweep SCENARIO.toml --grid section.key=VALUES ...`` and :func:`sweep` run one case
per parameter combination and write a sweep directory::

    cases.parquet     one row per case: case index, key, the swept parameters (resolved
                      values), status, reused, then every scalar of the case's summary
    cases.csv         the same table as CSV
    sweep.json        what was swept: scenario, overrides, grid, sample/seed, the cases
    plots/<metric>.png  heat maps (2 swept parameters), line plots (1), scatter plots
                      (a sample, or more than 2 parameters) of PLOT_METRICS
    cases/<key>/      each case's results directory (summary.json, channels.parquet,
                      scenario.toml, plots), or only summary.json with ``summaries_only``

The package, along its seams:

    grid.py         the design: ``--grid`` VALUES, the full factorial or Latin hypercube
    engine.py       running the cases: keys and resume, warm workers, failure capture
    tables.py       the table (Parquet, CSV);  plots.py: the figures;  progress.py: stderr
    outcomes.py     CaseOutcome, SweepCounts, SweepResult, SweepInterrupted
    orchestrate.py  :func:`sweep`, which runs them in that order

**Trains.** A case with ``train.cars > 1`` runs the train (:func:`maglev_mj.train.run_train`, as
``maglev run``); its row has the train's columns (:mod:`maglev_mj.sweep.tables`). Lines
(``line.trains > 1``) are refused.

**Engines.** By default a local process pool (:class:`maglev_mj.pool.Pool`: forkserver
processes that preload the simulator, one per core); ``scheduler="tcp://host:port"`` (or a
:class:`distributed.Client`) runs the same cases on a Dask cluster, whose workers need no
shared filesystem (the client writes the files they return).

**Robust.** A case that raises is recorded (status ``failed``, ``completed`` false, the
error as ``reason``) and the sweep goes on; a worker process that dies is replaced and its
cases retried one at a time (a case that kills a worker twice is recorded as failed).
Ctrl-C (KeyboardInterrupt) stops the workers, writes the table of the finished cases and
raises :class:`SweepInterrupted`, which carries the partial :class:`SweepResult`. Every
file is written atomically (temporary file or directory, then ``os.replace``).
"""

from .engine import Case, case_key
from .grid import Axis, make_cases, parse_grid, parse_values
from .orchestrate import sweep
from .outcomes import CaseOutcome, SweepCounts, SweepInterrupted, SweepResult, describe_result
from .plots import PLOT_METRICS, plot_metric, sweep_figures
from .progress import SweepProgress

__all__ = [
    "PLOT_METRICS",
    "Axis",
    "Case",
    "CaseOutcome",
    "SweepCounts",
    "SweepInterrupted",
    "SweepProgress",
    "SweepResult",
    "case_key",
    "describe_result",
    "make_cases",
    "parse_grid",
    "parse_values",
    "plot_metric",
    "sweep",
    "sweep_figures",
]
