"""Train PPO (Stable-Baselines3) on a maglev_mj task and record its learning curve.

    pip install "maglev_mj[rl-train]"          # gymnasium, stable-baselines3 (and torch)
    python examples/rl/train_ppo.py --env maglev_mj/LevitationHold-v0 --steps 200000 \
        --out examples/rl/levitation_hold_ppo.zip

Every ``--eval-every`` environment steps the deterministic policy is scored on ``--eval-episodes``
fixed seeds (1000, 1001, ...), beside the zero action on the same seeds (measured once, at the
start): ``<out>.curve.json`` lists (steps, wall s, mean return) and the zero-action return; the
policy scoring best so far is saved to ``--out``, the latest to ``<out>.latest.zip``. One process, ``--n-envs`` environments stepped in
turn (SB3's DummyVecEnv) and torch on one thread: the machine's other core stays free.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import maglev_mj  # noqa: F401  (registers the tasks)


def episode_return(env: gym.Env, seed: int, act) -> tuple[float, int]:
    """Return and length of one episode from ``reset(seed=seed)``, actions ``act(obs)``."""
    obs, _ = env.reset(seed=seed)
    total, n = 0.0, 0
    while True:
        obs, r, terminated, truncated, _ = env.step(act(obs))
        total, n = total + float(r), n + 1
        if terminated or truncated:
            return total, n


class Curve(BaseCallback):
    """Scores the deterministic policy every ``every`` steps on fixed seeds; writes the curve and the policy."""

    def __init__(self, env_id: str, every: int, episodes: int, out: Path, t0: float):
        super().__init__()
        self.env = gym.make(env_id)
        self.every, self.seeds, self.out, self.t0 = every, [1000 + i for i in range(episodes)], out, t0
        zero = np.zeros(self.env.action_space.shape, np.float32)
        self.zero = float(np.mean([episode_return(self.env, s, lambda o: zero)[0] for s in self.seeds]))
        self.points: list[dict] = []
        self.next_at = 0
        print(f"zero-action return {self.zero:.1f} over seeds {self.seeds}", flush=True)

    def evaluate(self) -> None:
        def act(obs):
            return self.model.predict(obs, deterministic=True)[0]

        returns = [episode_return(self.env, s, act)[0] for s in self.seeds]
        point = dict(steps=int(self.num_timesteps), wall_s=round(time.perf_counter() - self.t0, 1),
                     mean_return=round(float(np.mean(returns)), 2), returns=[round(r, 2) for r in returns])
        self.points.append(point)
        self.model.save(self.out.with_suffix(".latest.zip"))
        if point["mean_return"] >= max(p["mean_return"] for p in self.points):  # the best so far is --out
            self.model.save(self.out)
            point["saved"] = True
        self.out.with_suffix(".curve.json").write_text(json.dumps(
            dict(env=self.env.spec.id, zero_action_return=round(self.zero, 2), seeds=self.seeds,
                 points=self.points), indent=1))
        print(f"{point['steps']:>8} steps  {point['wall_s']:>7.1f} s  mean return {point['mean_return']:8.1f}"
              f"  (zero action {self.zero:.1f})", flush=True)

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_at:
            self.evaluate()
            self.next_at += self.every
        return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="maglev_mj/LevitationHold-v0")
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--n-envs", type=int, default=2)
    ap.add_argument("--eval-every", type=int, default=20_000)
    ap.add_argument("--eval-episodes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("levitation_hold_ppo.zip"))
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    venv = DummyVecEnv([lambda: Monitor(gym.make(args.env)) for _ in range(args.n_envs)])
    venv.seed(args.seed)  # env i from seed + i
    # small steps (2 ms) and 1500-step episodes: a long horizon (gamma 0.995: 200 steps, 0.4 s), rollouts of
    # 1024 steps per env, a small initial spread of the actions (log std -1: 0.37 of full scale)
    model = PPO("MlpPolicy", venv, n_steps=1024, batch_size=256, gamma=0.995, gae_lambda=0.95, learning_rate=3e-4,
                ent_coef=0.0, policy_kwargs=dict(net_arch=[64, 64], log_std_init=-1.0), seed=args.seed, verbose=0,
                device="cpu")
    curve = Curve(args.env, args.eval_every, args.eval_episodes, args.out, t0)
    model.learn(total_timesteps=args.steps, callback=curve)
    curve.evaluate()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
