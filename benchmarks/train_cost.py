"""A train's cost: the period per car of a consist against the single car's, measured in one run.

Runs the single car (``--scenario``, default ``scenarios/urban_line.toml``: the full-size car) and the
same scenario as a ``--cars``-car train (default 3; the lead started ``cars - 1`` car pitches further
on) for ``--seconds`` of simulated time each, alternating ``--repeat`` times (the host is shared and
noisy: the best of each), both compiled and loaded before any clock starts, and prints JSON:

  * ``single_period_cpu_us``: CPU time per PWM period of the single car (``Simulation.run``);
  * ``train_period_per_car_cpu_us``: CPU time per PWM period of the train, over its cars
    (``TrainSimulation.run``: every car's loop, the couplers, the recording);
  * ``ratio`` (train per car / single) against ``target`` (1.3, issue 24) and ``meets_target``.

    python benchmarks/train_cost.py [--scenario scenarios/urban_line.toml] [--cars 3] [--seconds 10]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from maglev_mj.params import load_scenario  # noqa: E402
from maglev_mj.sim import Simulation  # noqa: E402
from maglev_mj.train import TrainSimulation  # noqa: E402
from maglev_mj.train.consist import car_pitch_m  # noqa: E402

TARGET = 1.3


def cpu_per_period_us(make, n_cars: int) -> float:
    """CPU time (us) per PWM period and car of one run of the simulation ``make()`` builds."""
    sim = make()
    t0 = time.process_time()
    sim.run()
    cpu = time.process_time() - t0
    periods = sim.k if hasattr(sim, "cars") else sim.periods_run
    return cpu / max(periods, 1) / n_cars * 1e6


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "urban_line.toml"))
    ap.add_argument("--cars", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    single = load_scenario(args.scenario, {"sim.duration_s": args.seconds})
    pitch = car_pitch_m(single.replace({"train.cars": args.cars}))
    train = single.replace({"train.cars": args.cars,
                            "profile.start_station_m": single.profile.start_station_m + (args.cars - 1) * pitch})
    Simulation(single.replace({"sim.duration_s": 0.01})).run()  # compile or load both loops first
    TrainSimulation(train.replace({"sim.duration_s": 0.01})).run()
    one, per_car = [], []
    for _ in range(args.repeat):
        one.append(cpu_per_period_us(lambda: Simulation(single), 1))
        per_car.append(cpu_per_period_us(lambda: TrainSimulation(train), args.cars))
    out = {"scenario": single.name, "cars": args.cars, "sim_time_s": args.seconds,
           "single_period_cpu_us": min(one), "train_period_per_car_cpu_us": min(per_car),
           "single_runs_us": one, "train_runs_us": per_car, "target": TARGET}
    out["ratio"] = out["train_period_per_car_cpu_us"] / out["single_period_cpu_us"]
    out["meets_target"] = bool(out["ratio"] <= TARGET)
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
