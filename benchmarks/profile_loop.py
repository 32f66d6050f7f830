"""Where the closed loop's time goes: the baseline run sampled by py-spy, native frames included.

    pip install -e ".[bench]"
    python benchmarks/profile_loop.py [--scenario scenarios/baseline.toml] [--rate 200] [--raw FILE]

Compiles the engine first if needed (in a process of its own: py-spy's native unwinding
through LLVM would take many minutes), then runs the scenario once under
``py-spy record --native`` and prints, as JSON, the share of the samples taken inside
``Simulation.run`` by where the CPU was:

* ``mujoco``   -- libmujoco (mj_step1/mj_step2 and all they call): the floor,
* ``compiled`` -- the numba-compiled loop: force laws, sensors, estimators, controller,
                  inverter, LSM, checks, recording (JIT code has no symbols: py-spy shows
                  bare addresses, counted here),
* ``libm``     -- exp, sin, cos, atan2, ... called from the compiled loop (and a little
                  from MuJoCo),
* ``python``   -- the interpreter and numba's dispatcher between 0.1 s chunks,
* ``clock``    -- clock reads (MuJoCo's timer hook; near zero since the loop clears it),

and the ten busiest native functions. ``--raw`` keeps py-spy's collapsed stacks (a
flamegraph input). For line-level detail of the compiled code use Linux ``perf`` on a
running process (``perf record -p PID``): it names numba's runtime helpers, which is how
the reference-counting cost (NRT_incref/NRT_decref) was found.
"""

from __future__ import annotations

import argparse
import collections
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_RUN = """
import sys
sys.path.insert(0, {root!r})
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation
Simulation(load_scenario({scenario!r}, {{"sim.duration_s": 0.01}})).run()  # load the engine


def timed_run():  # the samples counted: this frame, then Simulation.run
    sim = Simulation(load_scenario({scenario!r}))
    sim.run()
    return sim.wall_time_s / sim.periods_run * 1e6


print(timed_run())
"""


_WARM = """
import sys
sys.path.insert(0, {root!r})
from maglev_mj.params import load_scenario
from maglev_mj.sim import Simulation
Simulation(load_scenario({scenario!r}, {{"sim.duration_s": 0.01}})).run()
"""


def _category(frames: list[str]) -> str:
    leaf = frames[-1]
    if "libmujoco" in leaf:
        return "mujoco"
    if "libm.so" in leaf or "libm-" in leaf:
        return "libm"
    if "clock_gettime" in leaf or "vdso" in leaf:
        return "clock"
    if leaf.startswith("0x") and "(?)" in leaf:  # an address in no mapped library: JIT code
        return "compiled"
    return "python"


def summarize(raw_lines, *, top: int = 10) -> dict:
    """Shares of the samples under ``Simulation.run`` from py-spy's collapsed-stack lines."""
    counts, leaves = collections.Counter(), collections.Counter()
    total = 0
    for line in raw_lines:
        stack, _, n = line.rstrip("\n").rpartition(" ")
        if not stack or not n.isdigit():
            continue
        frames = stack.split(";")
        if not any(f.startswith("timed_run ") for f in frames) or not any(
                f.startswith("Simulation.run ") for f in frames):
            continue
        n = int(n)
        total += n
        counts[_category(frames)] += n
        if not frames[-1].startswith("0x"):
            leaves[frames[-1].split(" (")[0]] += n
    if total == 0:
        raise SystemExit("profile_loop: no samples inside Simulation.run (did py-spy attach?)")
    return {
        "samples": total,
        "share": {k: round(v / total, 3) for k, v in counts.most_common()},
        "top_native": {k: round(v / total, 3) for k, v in leaves.most_common(top)},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "baseline.toml"))
    ap.add_argument("--rate", type=int, default=200,
                    help="py-spy samples per second (native unwinding stalls the run: ~1 ms per sample)")
    ap.add_argument("--raw", help="also keep py-spy's collapsed stacks in this file")
    args = ap.parse_args(argv)
    pyspy = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    if not Path(pyspy).exists():
        print("profile_loop: py-spy is not installed; pip install -e \".[bench]\"", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(args.raw) if args.raw else Path(tmp) / "stacks.txt"
        script = Path(tmp) / "run.py"
        script.write_text(_RUN.format(root=str(ROOT), scenario=args.scenario))
        subprocess.run([sys.executable, "-c", _WARM.format(root=str(ROOT), scenario=args.scenario)], check=True)
        proc = subprocess.run([pyspy, "record", "--native", "--rate", str(args.rate), "--format", "raw",
                               "--output", str(raw), "--", sys.executable, str(script)],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            print(f"profile_loop: py-spy failed: {proc.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
            return 1
        out = summarize(raw.read_text().splitlines())
        ours = [ln for ln in proc.stdout.splitlines() if ln.strip() and not ln.startswith("py-spy>")]
        out["us_per_period_while_sampled"] = round(float(ours[-1]), 3)
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
