"""Environment steps per second of a maglev_mj task under a random policy, on one core.

Prints JSON: env steps per second (best of ``--repeat`` timings of ``--steps`` steps each,
resetting whenever an episode ends), the microseconds per PWM period that makes (Python
overhead included), the share of the time spent inside ``Simulation.advance``, the target
(5000 steps/s at N = 10 periods per step) and the ratio to it; the same per second of the
thread's CPU time (what a loaded machine's wall clock hides). The process is pinned to one
core (the loop is single-threaded either way).

    python benchmarks/env_steps.py [--steps 3000] [--repeat 3] [--periods-per-step 10] [--engine compiled]
    python benchmarks/env_steps.py --env maglev_mj/LevitationHold-v0 --num-envs 4

``--env`` another registered task (default the trip, ``maglev_mj/UrbanMaglev-v0``); ``--num-envs N``
> 1 steps N of them in one process through ``gym.make_vec`` (``--vector vector_entry_point``: the
native :class:`~maglev_mj.env.vector.MaglevVectorEnv`, default; ``sync``: gymnasium's ``SyncVectorEnv``;
autoreset: the hold tasks' resets, 0.5 s of the built-in controller's flight each, are counted) and
reports the total env steps per second over the N envs.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import gymnasium as gym  # noqa: E402

import maglev_mj.env as menv  # noqa: E402

TARGET_STEPS_PER_S = 5000.0  # at N = 10: 20 us per PWM period, Python included


def timed_steps(env, actions: np.ndarray) -> tuple[float, float, float, int]:
    """(wall s, CPU s, wall s inside Simulation.advance, episodes ended) for one step per action row."""
    sim = env.sim
    advance = sim.advance
    in_sim = 0.0

    def timed_advance(n):
        nonlocal in_sim
        t = time.perf_counter()
        out = advance(n)
        in_sim += time.perf_counter() - t
        return out

    sim.advance = timed_advance
    ended = 0
    try:
        t0, c0 = time.perf_counter(), time.thread_time()
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                ended += 1
                env.reset()
        wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
    finally:
        del sim.advance
    return wall, cpu, in_sim, ended


def vector_steps_per_s(env_id: str, num_envs: int, steps: int, seed: int, mode: str, **kwargs) -> dict:
    """Total env steps per second (wall and CPU) of ``num_envs`` envs in one vector env, random actions."""
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode, **kwargs)
    envs.action_space.seed(seed)
    envs.reset(seed=seed)
    for _ in range(20):  # warm up
        envs.step(envs.action_space.sample())
    actions = [envs.action_space.sample() for _ in range(steps)]
    t0, c0 = time.perf_counter(), time.thread_time()
    for a in actions:
        envs.step(a)
    wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
    envs.close()
    return {"env": env_id, "num_envs": num_envs, "vector": type(envs).__name__, "steps_per_env": steps,
            "env_steps_per_s": round(num_envs * steps / wall, 1), "env_steps_per_cpu_s": round(num_envs * steps / cpu, 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(menv.DEFAULT_SCENARIO))
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--periods-per-step", type=int, default=10)
    ap.add_argument("--engine", default="compiled", choices=menv.config.ENV_ENGINES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--env", default=menv.ENV_ID, choices=sorted(menv.TASKS))
    ap.add_argument("--num-envs", type=int, default=1)
    ap.add_argument("--vector", default="vector_entry_point", choices=("vector_entry_point", "sync"),
                    help="with --num-envs > 1: the native MaglevVectorEnv, or gymnasium's SyncVectorEnv")
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
    if args.num_envs > 1:
        print(json.dumps(vector_steps_per_s(args.env, args.num_envs, args.steps, args.seed, args.vector,
                                            periods_per_step=args.periods_per_step, engine=args.engine), indent=2))
        return 0
    task = dict(menv.TASKS[args.env], periods_per_step=args.periods_per_step, engine=args.engine)
    task.setdefault("scenario", args.scenario)
    env = menv.MaglevEnv(**task)
    env.action_space.seed(args.seed)
    env.reset(seed=args.seed)
    timed_steps(env, np.array([env.action_space.sample() for _ in range(20)]))  # warm up (compiled once)
    best = None
    for r in range(args.repeat):
        env.reset(seed=args.seed + r)
        actions = np.array([env.action_space.sample() for _ in range(args.steps)])
        res = timed_steps(env, actions)
        best = res if best is None or res[0] < best[0] else best  # least disturbed wall time
    wall, cpu, in_sim, ended = best
    steps_per_s = args.steps / wall
    out = {
        "env": args.env,
        "scenario": str(task["scenario"]),
        "engine": env.sim.engine,
        "periods_per_step": args.periods_per_step,
        "steps": args.steps,
        "episodes_ended": ended,
        "env_steps_per_s": round(steps_per_s, 1),
        "us_per_pwm_period": round(wall / (args.steps * args.periods_per_step) * 1e6, 2),
        "env_steps_per_cpu_s": round(args.steps / cpu, 1),
        "share_in_simulation": round(in_sim / wall, 3),
        "target_env_steps_per_s": TARGET_STEPS_PER_S,
        "ratio_to_target": round(steps_per_s / TARGET_STEPS_PER_S, 3),
        "ratio_to_target_cpu_time": round(args.steps / cpu / TARGET_STEPS_PER_S, 3),
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
