"""Compile (or load) the simulation's numba loops once, before the test workers start.

Run by ``tests/conftest.py`` in pytest's main process as two subprocesses side by side, one per
core: ``python tests/warm_loops.py A`` (the compiled loop, then the train's) and ``... B`` (the
Python engine's plant periods, then the compiled user loop). Without it, on a clean clone both
test workers compile the same loops at once (numba's cache has no lock: each compiles what the
other is compiling), and the suite pays the compilation twice over. With warm caches each part
only loads (a few seconds). An optimisation only: a failure here is ignored, the tests compile
what they need themselves, as they would without it.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _short(p):
    return p.replace({"sim.duration_s": 3 * p.pwm_period_s})


def part_a() -> None:
    from maglev_mj.params import Params, load_scenario
    from maglev_mj.sim import Simulation
    from maglev_mj.train.simulation import TrainSimulation

    Simulation(_short(Params())).run()
    TrainSimulation(load_scenario(ROOT / "scenarios" / "baseline.toml", {"train.cars": 2, "profile.start_station_m": 14.0, "sim.duration_s": 0.002})).run()


def part_b() -> None:
    import importlib.util

    from maglev_mj.params import Params
    from maglev_mj.sim import Simulation

    Simulation(_short(Params()), engine="python").run()
    spec = importlib.util.spec_from_file_location("pd_gap_compiled", ROOT / "examples" / "pd_gap_compiled.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    Simulation(_short(Params()), controller=mod.PDGapCompiled()).run()


if __name__ == "__main__":
    {"A": part_a, "B": part_b}[sys.argv[1]]()
