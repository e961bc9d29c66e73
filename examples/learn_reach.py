"""Learn to drive a differential drive to a goal with PPO (Stable-Baselines3).

    pip install -e ".[rl]"      # from a clone: Stable-Baselines3 and PyTorch (CPU build will do)
    python examples/learn_reach.py [--steps 300000] [--envs 64] [--save policy.zip]

The environment is wmrsim's ``reach`` task (docs/learning.md): a 10 kg
differential drive, its mass, centre of mass and friction drawn anew each
episode, starts at rest and must bring its axle's midpoint within 10 cm of a
goal 0.5-2 m away (any heading here: ``tolerance=(0.1, pi)``) within 10 s,
commanding its two wheel torques every 10 ms. ``--envs`` robots are stepped
together by the native vector environment behind SB3's ``VecEnv`` interface.

Before and after training the script drives 200 episodes with the policy (its
mean action, no exploration noise) and prints how many reached the goal and
how long they took.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from wmrsim.gym.sb3 import StableBaselinesVecEnv

SETTINGS = {"layout": "differential", "task": "reach", "tolerance": (0.1, math.pi),
            "randomize": {"mass": [8.0, 12.0], "com_x": [-0.05, 0.05], "viscous": [0.5, 1.5]}}


def evaluate(model, episodes: int = 200, seed: int = 10_000) -> tuple[float, float]:
    """Share of ``episodes`` that reach the goal and their mean time (s), from fresh seeds."""
    venv = StableBaselinesVecEnv(num_envs=episodes, **SETTINGS)
    venv.seed(seed)
    obs = venv.reset()
    reached = np.zeros(episodes, dtype=bool)
    finished = np.zeros(episodes, dtype=bool)
    times = np.zeros(episodes)
    steps = 0
    while not finished.all():
        action = (model.predict(obs, deterministic=True)[0] if model is not None
                  else np.zeros((episodes, 2), np.float32))
        obs, _, dones, infos = venv.step(action)
        steps += 1
        for i in np.flatnonzero(dones & ~finished):
            finished[i] = True
            reached[i] = infos[i]["reached"]
            times[i] = steps * venv.env.config.control_period
    return float(reached.mean()), float(times[reached].mean()) if reached.any() else math.nan


def main() -> None:
    from stable_baselines3 import PPO

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300_000)
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--save", default=None, help="write the trained policy here (.zip)")
    args = parser.parse_args()

    venv = StableBaselinesVecEnv(num_envs=args.envs, **SETTINGS)
    venv.seed(args.seed)
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=1024, learning_rate=1e-3,
                gamma=0.995, seed=args.seed, verbose=0)
    share, _ = evaluate(None)
    print(f"before training (zero torques): {share:.0%} of 200 episodes reach the goal")
    start = time.perf_counter()
    model.learn(args.steps)
    seconds = time.perf_counter() - start
    share, mean_time = evaluate(model)
    print(f"after {args.steps:,} steps ({seconds:.0f} s, {args.steps / seconds:,.0f} steps/s): "
          f"{share:.0%} of 200 episodes reach the goal, in {mean_time:.2f} s on average")
    if args.save:
        model.save(args.save)


if __name__ == "__main__":
    main()
