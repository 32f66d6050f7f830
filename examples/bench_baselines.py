"""Score the three baseline controllers on the bench suite (docs/guide/bench.md).

    python examples/bench_baselines.py --out runs/bench-baselines [--tasks baseline,heavy] [--workers 2]

The same as ``maglev bench`` with the built-in vector controller (compiled), the PD example and the
LQR example (both Python: the Python reference loop, slower; the urban line's 255 s trip takes them
longest) as ``--controller`` specs; any other option is passed on.
"""

from __future__ import annotations

import sys
from pathlib import Path

from maglev_mj.cli import main

HERE = Path(__file__).resolve().parent
BASELINES = ("builtin", f"pd={HERE / 'pd_gap_controller.py'}:PDGapController",
             f"lqr={HERE / 'lqr_controller.py'}:LQRController")

if __name__ == "__main__":
    args = ["bench"]
    for spec in BASELINES:
        args += ["--controller", spec]
    sys.exit(main(args + sys.argv[1:]))
