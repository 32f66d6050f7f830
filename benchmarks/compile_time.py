"""numba's compile time of each loop, as a clean clone pays it: CPU seconds of the first short run, measured.

Each case runs in a fresh subprocess whose numba cache (``MAGLEV_CACHE_DIR``, which
``maglev_mj/__init__.py`` turns into numba's ``CACHE_DIR``) starts either empty or holding only what the
compiled baseline loop compiles (``--base warm``, the default: every test run compiles the baseline
first, so what a loop costs the suite is what it adds to that). A case's figure is the CPU time (user +
system, ``resource.getrusage``) of its first short run, import excluded; the tiny runs simulate a few
hundredths of a second, so nearly all of it is compilation. Prints JSON::

    {"base": {...}, "cases": {"python": {"cpu_s": ..., "wall_s": ..., "import_cpu_s": ...}, ...}}

``compiled``: the functions numba compiled in that run, the slowest ``--top``, each as ``[own CPU s,
signatures]`` (own: without the functions compiled inside it; a cache hit is not a compilation).
``base`` is the compiled baseline from an empty cache (the cost every loop shares). Cases:

  * ``compiled``   -- ``Simulation(params).run()`` (``sim.run_periods``), from the base cache: ~0 if cached;
  * ``python``     -- ``engine="python"`` (``engine.period.run_python_periods`` and the built-in controller's
                      compiled generator ``control.controller.controller_steps``);
  * ``reference``  -- ``engine="reference"`` (the Python oracle; the plant's kernels one by one);
  * ``user_pd``    -- the compiled PD example (``examples/pd_gap_compiled.py``, ``engine.period.run_user_periods``);
  * ``train2``, ``train3`` -- 2- and 3-car trains (``train.loop.run_train_periods``: one signature per length);
  * ``train2_then_3`` -- both in one process: what a second length adds (its own compile);
  * ``env``        -- the Gymnasium environment (``maglev_mj.env.MaglevEnv``: reset and ten steps);
  * ``sections``   -- the guideway-fixed stator sections (``lsm.stator = "sections"``), compiled engine.

    python benchmarks/compile_time.py [--base warm|empty] [--cases python,train2 ...]

Serial: one process at a time (the host is shared); a full run takes some minutes of one core.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "scenarios" / "baseline.toml"
PD_COMPILED = f"{ROOT / 'examples' / 'pd_gap_compiled.py'}:PDGapCompiled"
SHORT_S = 0.05  # simulated seconds of every case: 25 periods, far under a second of running once compiled

# each case: the statements of its first run, given `p` the baseline at SHORT_S
CASES = {
    "compiled": "from maglev_mj.sim import Simulation\nSimulation(p).run()",
    "python": "from maglev_mj.sim import Simulation\nSimulation(p, engine='python').run()",
    "reference": "from maglev_mj.sim import Simulation\nSimulation(p, engine='reference').run()",
    "user_pd": ("from maglev_mj.sim import Simulation\nfrom maglev_mj.control.loading import load_controller\n"
                f"Simulation(p, controller=load_controller({PD_COMPILED!r}, p)).run()"),
    "train2": ("from maglev_mj.train import TrainSimulation\n"
               "TrainSimulation(p.replace({'train.cars': 2, 'profile.start_station_m': 14.0})).run()"),
    "train3": ("from maglev_mj.train import TrainSimulation\n"
               "TrainSimulation(p.replace({'train.cars': 3, 'profile.start_station_m': 14.0})).run()"),
    "train2_then_3": ("from maglev_mj.train import TrainSimulation\n"
                      "for n in (2, 3):\n"
                      "    TrainSimulation(p.replace({'train.cars': n, 'profile.start_station_m': 14.0})).run()"),
    "env": ("import numpy as np\nimport maglev_mj.env as menv\n"
            "env = menv.MaglevEnv(overrides={'sim.duration_s': 0.3})\nenv.reset(seed=0)\n"
            "a = np.zeros(env.action_space.shape, np.float32)\nfor _ in range(10):\n    env.step(a)"),
    "sections": "from maglev_mj.sim import Simulation\nSimulation(p.replace({'lsm.stator': 'sections'})).run()",
}

_CHILD = """
import json, resource, sys, time
def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
sys.path.insert(0, {root!r})
import numba.core.event as ev
class Exclusive(ev.Listener):  # each dispatcher's compile CPU without its callees' (compiled inside it)
    def __init__(self):
        self.stack, self.own, self.count = [], {{}}, {{}}
    def _name(self, e):
        f = e.data["dispatcher"].py_func
        return f.__module__.removeprefix("maglev_mj.") + "." + f.__qualname__
    def on_start(self, e):
        self.stack.append([self._name(e), cpu(), 0.0])
    def on_end(self, e):
        name, c0, inner = self.stack.pop()
        took = cpu() - c0
        self.own[name] = self.own.get(name, 0.0) + took - inner
        self.count[name] = self.count.get(name, 0) + 1
        if self.stack:
            self.stack[-1][2] += took
rec = Exclusive()
ev.register("numba:compile", rec)
from maglev_mj.params import load_scenario
p = load_scenario({baseline!r}, {{"sim.duration_s": {short}}})
c0, w0 = cpu(), time.perf_counter()
{body}
top = sorted(rec.own.items(), key=lambda kv: -kv[1])[:{top}]
print(json.dumps({{"cpu_s": cpu() - c0, "wall_s": time.perf_counter() - w0, "import_cpu_s": c0,
                  "compiled": {{n: [round(t, 1), rec.count[n]] for n, t in top if t >= 0.5}}}}))
"""


def run_case(body: str, cache_dir: Path, top: int = 8) -> dict:
    """One fresh process running ``body`` with numba's cache at ``cache_dir``: its JSON line."""
    env = {**os.environ, "MAGLEV_CACHE_DIR": str(cache_dir), "PYTHONPATH": str(ROOT)}
    env.pop("NUMBA_CACHE_DIR", None)  # maglev_mj sets numba's CACHE_DIR itself, from MAGLEV_CACHE_DIR
    code = _CHILD.format(root=str(ROOT), baseline=str(BASELINE), short=SHORT_S, body=body, top=top)
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    if r.returncode:
        return {"error": r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}"}
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", choices=("warm", "empty"), default="warm",
                    help="each case's cache: the compiled baseline's (warm) or empty")
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated, of: " + ", ".join(CASES))
    ap.add_argument("--top", type=int, default=8, help="functions listed per case (by own compile CPU)")
    args = ap.parse_args(argv)
    names = [c for c in args.cases.split(",") if c]
    bad = [c for c in names if c not in CASES]
    if bad:
        print(f"compile_time.py: --cases: unknown case {bad[0]!r} (known: {', '.join(CASES)})", file=sys.stderr)
        raise SystemExit(2)
    out = {"short_s": SHORT_S, "base_cache": args.base, "cases": {}}
    with tempfile.TemporaryDirectory(prefix="maglev_compile_") as tmp:
        base = Path(tmp) / "base"
        t0 = time.perf_counter()
        if args.base == "warm":
            out["base"] = run_case(CASES["compiled"], base, args.top)  # the compiled baseline from an empty cache
            print(f"base: {out['base']}", file=sys.stderr)
        for name in names:
            cache = Path(tmp) / name
            if args.base == "warm":
                shutil.copytree(base, cache)
            out["cases"][name] = run_case(CASES[name], cache, args.top)
            print(f"{name}: {out['cases'][name]}", file=sys.stderr)
        out["total_wall_s"] = time.perf_counter() - t0
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
