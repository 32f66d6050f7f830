"""Score the four baseline controllers on the bench suite (docs/guide/bench.md, "Baselines" and "Measured").

    python examples/bench_baselines.py --out runs/bench-baselines [--tasks baseline,heavy] [--workers 2]

The same as ``maglev bench`` with the built-in vector controller (compiled), the PD example, the LQR
example and the learned residual policy (examples/rl/, the saved PPO policy added to the built-in
controller's currents; needs ``maglev_mj[rl-train]``, left out with a note without it) as ``--controller``
specs; the three in Python run in the Python engine (the plant compiled, their step in Python). Any other
option is passed on. It writes the bench directory of ``maglev bench`` (``--out``: bench.parquet,
bench.csv, bench.json, bench.png, cases/); the rows measured with it are in docs/guide/bench.md and,
with every metric, the versions and the tasks' digests, examples/bench_baselines_v1.json.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from maglev_mj.cli import main

HERE = Path(__file__).resolve().parent
BASELINES = ("builtin", f"pd={HERE / 'pd_gap_controller.py'}:PDGapController",
             f"lqr={HERE / 'lqr_controller.py'}:LQRController")
#: the learned policy (Stable-Baselines3 PPO): the residual one, the saved policy that completes a trip
POLICY = f"residual_ppo={HERE / 'rl' / 'policy_controller.py'}:LevitationHoldResidualPPO"

if __name__ == "__main__":
    args = ["bench"]
    specs = list(BASELINES)
    if importlib.util.find_spec("stable_baselines3") is not None:
        specs.append(POLICY)
    else:
        print("bench_baselines: stable-baselines3 not installed (pip install 'maglev_mj[rl-train]'): "
              "the learned policy is left out", file=sys.stderr)
    for spec in specs:
        args += ["--controller", spec]
    sys.exit(main(args + sys.argv[1:]))
