"""A user controller compiled against the built-in one, on the baseline, in one run.

Prints JSON: microseconds per PWM period and real-time factors of

  * ``builtin``      -- the built-in vector controller, compiled engine (``run_periods``),
  * ``pd_compiled``  -- ``examples/pd_gap_compiled.py:PDGapCompiled`` (a ``numba.cfunc`` step) in the
                        compiled engine (``run_user_periods``),
  * ``pd_python``    -- its Python twin ``examples/pd_gap_controller.py:PDGapController`` in the Python
                        engine (``engine="python"``), on the first ``--python-s`` seconds,

interleaved, best of ``--repeat``; ``pd_compiled_speed_vs_builtin`` (target >= 0.5: issue #25) and
``pd_compiled_over_python``; and ``load_s_fresh_process``: the time a fresh process takes to make its
first ``Simulation`` with the compiled PD (numba's cache warm: the loop is compiled once per machine for
every user controller, not once per controller or process).

    python benchmarks/compiled_controller.py [--scenario scenarios/baseline.toml] [--repeat 3] [--python-s 3]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from maglev_mj.control.loading import load_controller  # noqa: E402
from maglev_mj.params import load_scenario  # noqa: E402
from maglev_mj.sim import Simulation  # noqa: E402

PD_COMPILED = str(ROOT / "examples" / "pd_gap_compiled.py") + ":PDGapCompiled"
PD_PYTHON = str(ROOT / "examples" / "pd_gap_controller.py") + ":PDGapController"

_FRESH = """
import sys, time
sys.path.insert(0, {root!r})
t0 = time.perf_counter()
from maglev_mj.control.loading import load_controller
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation
p = load_scenario({scenario!r}, {{"sim.duration_s": 0.01}})
sim = Simulation(p, controller=load_controller({spec!r}, p))
assert sim.engine == "compiled"
sim.run()
print(time.perf_counter() - t0)
"""


def _timed(params, controller=None, engine="compiled", model=None):
    sim = Simulation(params, controller=controller, engine=engine, model=model)
    _, completed, reason = sim.run()
    if not completed:
        raise SystemExit(f"{type(sim.controller).__name__} ({engine}) did not complete: {reason}")
    return sim, sim.wall_time_s / sim.periods_run * 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "baseline.toml"))
    ap.add_argument("--repeat", type=int, default=3, help="best of N interleaved timings of each")
    ap.add_argument("--python-s", type=float, default=3.0, help="simulated seconds of the Python-engine timing")
    args = ap.parse_args(argv)
    params = load_scenario(args.scenario)
    short = params.replace({"sim.duration_s": 0.01})
    py_params = params.replace({"sim.duration_s": min(args.python_s, params.sim.duration_s)})
    for ctrl in (None, load_controller(PD_COMPILED, short), load_controller(PD_PYTHON, short)):  # compile first
        Simulation(short, controller=ctrl).run()
    times = {"builtin": [], "pd_compiled": [], "pd_python": []}
    model = None
    for _ in range(args.repeat):
        sim, us = _timed(params, model=model)
        model = sim.model
        times["builtin"].append(us)
        sim, us = _timed(params, load_controller(PD_COMPILED, params), model=model)
        assert sim.engine == "compiled"
        times["pd_compiled"].append(us)
        sim, us = _timed(py_params, load_controller(PD_PYTHON, py_params), engine="python", model=model)
        times["pd_python"].append(us)
    fresh = subprocess.run([sys.executable, "-c", _FRESH.format(root=str(ROOT), scenario=args.scenario,
                                                                 spec=PD_COMPILED)],
                           capture_output=True, text=True, check=True)
    best = {k: min(v) for k, v in times.items()}
    period_us = params.pwm_period_s * 1e6
    out = {
        "scenario": params.name,
        **{f"{k}_us_per_period": round(v, 2) for k, v in best.items()},
        **{f"{k}_real_time_factor": round(period_us / v, 2) for k, v in best.items()},
        "pd_compiled_speed_vs_builtin": round(best["builtin"] / best["pd_compiled"], 3),
        "pd_compiled_over_python": round(best["pd_python"] / best["pd_compiled"], 1),
        "load_s_fresh_process": round(float(fresh.stdout.strip().splitlines()[-1]), 2),
        "targets": {"pd_compiled_speed_vs_builtin": 0.5},
    }
    out["meets_targets"] = out["pd_compiled_speed_vs_builtin"] >= out["targets"]["pd_compiled_speed_vs_builtin"]
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
