"""Environment steps per second: the native vector environment against SyncVectorEnv (issue 16).

    python benchmarks/bench_gym.py [--sizes 1 64 1024 16384 65536] [--seconds 2]

Each environment step is one 10 ms control period of 10 rk4 steps at dt = 1 ms
(the defaults), a differential drive on the reach task with random actions in
[-1, 1] drawn before the clock starts; autoreset is on (NextStep), so episodes
end and restart inside the measurement. For each N, in the same run:

* the native vector environment, ``gymnasium.make_vec(..., vectorization_mode=
  "vector_entry_point")``, one compiled call for all N;
* Gymnasium's ``SyncVectorEnv`` of N single environments (``vectorization_mode="sync"``),
  each of them the same compiled code on one robot, up to N = 1024 (above it the
  Python loop would take minutes for a few steps);
* the single environment alone, ``gymnasium.make(...)`` stepped in a loop (a fleet under
  16 robots integrates robot by robot, with simulate_batch's per-robot kernel).

Reported: the best of three timed runs of about ``--seconds`` each (other
tenants only slow a run down), in env-steps/s, and the native / sync ratio.
Writes ``benchmarks/results/gym.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium
import numpy as np

import wmrsim.gym

RESULTS = Path(__file__).with_name("results")
SYNC_UP_TO = 1024


def rate(env: gymnasium.vector.VectorEnv | gymnasium.Env, n: int, seconds: float,
         vector: bool) -> float:
    """Best env-steps/s of three runs of ``env`` stepped for about ``seconds``."""
    rng = np.random.default_rng(0)
    shape = env.action_space.shape
    actions = rng.uniform(-1.0, 1.0, (64, *shape)).astype(np.float32)
    env.reset(seed=0)
    env.step(actions[0])  # warm-up: compiled code loaded
    start = time.perf_counter()
    steps = 0
    while time.perf_counter() - start < 0.2 * seconds:  # how many steps fill the time
        env.step(actions[steps % 64])
        steps += 1
    per_run = max(1, int(steps / (0.2 * seconds) * seconds))
    best = 0.0
    for _ in range(3):
        start = time.perf_counter()
        for k in range(per_run):
            if vector:
                env.step(actions[k % 64])
            else:
                _, _, terminated, truncated, _ = env.step(actions[k % 64])
                if terminated or truncated:
                    env.reset()
        best = max(best, n * per_run / (time.perf_counter() - start))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 16384, 65536])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--layout", default="differential")
    parser.add_argument("--task", default="reach")
    args = parser.parse_args()
    settings = {"layout": args.layout, "task": args.task}
    single = gymnasium.make(wmrsim.gym.ENV_ID, **settings)
    results = {"single env-steps/s": rate(single, 1, args.seconds, False), "sizes": {}}
    print(f"single environment: {results['single env-steps/s']:.3g} env-steps/s")
    print(f"{'N':>6}  {'native':>12}  {'SyncVectorEnv':>14}  {'ratio':>7}")
    for n in args.sizes:
        native = gymnasium.make_vec(wmrsim.gym.ENV_ID, num_envs=n,
                                    vectorization_mode="vector_entry_point", **settings)
        row = {"native env-steps/s": rate(native, n, args.seconds, True)}
        native.close()
        if n <= SYNC_UP_TO:
            sync = gymnasium.make_vec(wmrsim.gym.ENV_ID, num_envs=n, vectorization_mode="sync",
                                      **settings)
            row["sync env-steps/s"] = rate(sync, n, args.seconds, True)
            row["ratio"] = row["native env-steps/s"] / row["sync env-steps/s"]
            sync.close()
        results["sizes"][n] = row
        sync_text = f"{row['sync env-steps/s']:14.3g}" if "ratio" in row else f"{'-':>14}"
        ratio_text = f"{row['ratio']:7.0f}" if "ratio" in row else f"{'-':>7}"
        print(f"{n:>6}  {row['native env-steps/s']:12.3g}  {sync_text}  {ratio_text}")
    results["settings"] = dict(settings, control_period=0.01, substeps=10, method="rk4")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "gym.json").write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
