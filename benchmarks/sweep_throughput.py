"""Sweep throughput against the number of workers, as a ratio to one worker, in one run.

Runs the same sweep (``--cases`` vehicle masses from 6000 to 11500 kg over a shortened
scenario) twice on the local process pool, with 1 and with N workers (default: every core),
each into a fresh directory so that no case is reused, and prints one JSON object::

    {"cases": 8, "sim_duration_s": 10.0, "cpu_count": 2, "maglev_mj": "0.1.0",
     "runs": [{"workers": 1, "wall_s": ..., "first_case_s": ..., "cases_per_s": ...,
               "steady_cases_per_s": ..., "case_wall_s_mean": ..., "failed": 0},
              {"workers": 2, ...}],
     "speedup": 1.3, "efficiency": 0.65, "steady_speedup": 1.9}

A one-case sweep runs first, unmeasured (``warmup_s``): after a code change the simulator's
JIT kernels are compiled and cached on disk by the first process that runs them, and the
measured runs should not differ by who paid for that. ``wall_s`` is the whole sweep as a
user sees it: worker start-up (each worker loads the JIT kernels and
compiles the uncacheable one, which ``first_case_s`` mostly is), the cases, the table (and
with ``--full`` the plots). ``cases_per_s`` = cases / ``wall_s``; ``steady_cases_per_s``
counts only the cases after each worker's first (between the N-th and the last completion),
the rate once the workers are warm. ``case_wall_s_mean`` is the mean wall time of one
simulation inside its worker. ``speedup`` = ``cases_per_s`` with N workers over 1 worker,
``efficiency`` = speedup / N, ``steady_speedup`` the same ratio of the steady rates.
``cpu_idle_before`` is the idle fraction of the machine's CPUs just before (Linux): with
other work running, the N-worker run has fewer than N free cores and the ratio says so.

    python benchmarks/sweep_throughput.py [--cases 8] [--duration 10] [--workers N] [--full]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def measure(scenario: str, masses: list[float], duration_s: float, workers: int, *, full: bool) -> dict:
    from maglev_mj.sweep import sweep

    finished: list[float] = []
    with tempfile.TemporaryDirectory(prefix="maglev-sweep-bench-") as tmp:
        t0 = time.perf_counter()
        res = sweep(scenario, {"vehicle.mass_kg": masses}, overrides={"sim.duration_s": duration_s},
                    out=Path(tmp) / "sweep", workers=workers, summaries_only=not full, case_plots=full,
                    plots=full, progress=lambda outcome, counts: finished.append(time.perf_counter() - t0))
        wall = time.perf_counter() - t0
    case_walls = [r["wall_time_s"] for r in res.rows if r.get("wall_time_s") is not None]
    # steady state: after each worker's first case (start-up, JIT compilation), cases per second
    # between the workers-th and the last completion
    w = min(workers, len(finished))
    steady = (len(finished) - w) / (finished[-1] - finished[w - 1]) if len(finished) > w and \
        finished[-1] > finished[w - 1] else None
    return {
        "workers": workers,
        "wall_s": round(wall, 3),
        "first_case_s": round(finished[0], 3) if finished else None,
        "cases_per_s": round(res.n_done / wall, 4),
        "steady_cases_per_s": round(steady, 4) if steady else None,
        "case_wall_s_mean": round(sum(case_walls) / len(case_walls), 3) if case_walls else None,
        "completed": res.n_completed,
        "failed": res.n_failed,
    }


def idle_fraction(seconds: float = 1.0) -> float | None:
    """Fraction of all CPUs idle over ``seconds`` before the runs (Linux), to read the ratio by:
    on a machine other work keeps busy the N-worker run has fewer than N cores to use."""
    def sample():
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
        return v[3] + v[4], sum(v[:8])  # idle + iowait, total

    try:
        i0, t0 = sample()
        time.sleep(seconds)
        i1, t1 = sample()
    except (OSError, ValueError, IndexError):
        return None
    return round((i1 - i0) / (t1 - t0), 3) if t1 > t0 else None


def main(argv: list[str] | None = None) -> int:
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "baseline.toml"))
    ap.add_argument("--cases", type=int, default=8, help="cases in the sweep (default 8)")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time per case, s (default 10)")
    ap.add_argument("--workers", type=int, default=cores, help=f"workers of the second run (default {cores})")
    ap.add_argument("--full", action="store_true", help="keep full results and case plots (default: summaries)")
    args = ap.parse_args(argv)
    if args.cases < 1 or args.workers < 1 or args.duration <= 0:
        ap.error("--cases and --workers must be >= 1, --duration > 0")

    from maglev_mj import __version__

    n = args.cases
    masses = [round(6000.0 + (11500.0 - 6000.0) * i / max(n - 1, 1), 3) for i in range(n)]
    # not measured: one case first, so that the JIT caches the simulator writes on disk after a
    # code change are in place and both measured runs start from the same state
    idle = idle_fraction()
    warmup = measure(args.scenario, masses[:1], args.duration, 1, full=args.full)["wall_s"]
    runs = [measure(args.scenario, masses, args.duration, w, full=args.full) for w in (1, args.workers)]
    speedup = runs[1]["cases_per_s"] / runs[0]["cases_per_s"] if runs[0]["cases_per_s"] else None
    a, b = runs[0]["steady_cases_per_s"], runs[1]["steady_cases_per_s"]
    steady_speedup = b / a if a and b else None
    print(json.dumps({
        "scenario": args.scenario,
        "cases": n,
        "sim_duration_s": args.duration,
        "full_results": args.full,
        "cpu_count": cores,
        "maglev_mj": __version__,
        "cpu_idle_before": idle,
        "warmup_s": warmup,
        "runs": runs,
        "speedup": round(speedup, 3) if speedup else None,
        "efficiency": round(speedup / args.workers, 3) if speedup else None,
        "steady_speedup": round(steady_speedup, 3) if steady_speedup else None,
    }, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
