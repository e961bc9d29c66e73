"""Sweeps on Dask: overhead against one simulate_batch call, time to first result, memory.

Run with ``python benchmarks/bench_sweep.py [--samples 1000000]``. Measured in
one run on this machine, the local cluster with one worker per core:

* **overhead**: a sweep of ``--samples`` samples x 1000 rk4 steps (final-state
  metrics) against one ``simulate_batch`` call on the same samples in this
  process, in robot-steps/s, from the first task submitted to the last chunk
  collected (the cluster's start and the workers' first kernel load are
  reported apart);
* **per-chunk overhead**: a sweep of one-step, one-sample chunks, whose time
  is all scheduling, per chunk and worker;
* **first result and memory**: ``wmrsim sweep`` of a 10^7-sample study into
  Parquet, as a subprocess: the time from submission to the first chunk
  (from the manifest) and the driver's peak resident memory (psutil, sampled
  every 50 ms; the workers are separate processes).

Writes ``benchmarks/results/sweep.json``. Timings are reported, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil
import yaml

RESULTS = Path(__file__).with_name("results")
STEPS = 1000


def write_study(folder: Path, samples: int, chunk: int, duration: float, dt: float) -> Path:
    base = {"name": "bench", "robot": {"mass": 10.0, "inertia": 0.1},
            "friction": {"viscous": 0.5}, "initial": {"pose": [0.0, 0.0, 0.785]},
            "input": {"wrench": [1.0, 0.5, 0.1]},
            "simulation": {"duration": duration, "dt": dt, "method": "rk4"}}
    (folder / "bench.yaml").write_text(yaml.safe_dump(base))
    spec = {"base": "bench.yaml", "design": {"type": "random", "samples": samples, "seed": 1},
            "parameters": {"robot.mass": {"uniform": [5.0, 15.0]},
                           "robot.com[0]": {"uniform": [-0.05, 0.05]},
                           "input.wrench[2]": {"uniform": [0.05, 0.15]}},
            "metrics": ["final.x", "final.y", "final.u", "final.r"], "chunk": chunk}
    path = folder / f"study-{samples}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def overhead(folder: Path, samples: int, chunk: int) -> dict[str, float]:
    import wmrsim
    from wmrsim.studies.run import sweep
    from wmrsim.studies.spec import load_sweep

    path = write_study(folder, samples, chunk, STEPS * 0.01, 0.01)
    loaded = load_sweep(path)
    points = dict(zip(loaded.paths, loaded.points(0, samples).T, strict=True))
    batch = wmrsim.RobotBatch.from_arrays(samples, mass=points["robot.mass"], inertia=0.1,
                                          com=np.column_stack([points["robot.com[0]"],
                                                               np.zeros(samples)]),
                                          viscous=0.5)
    wrench = np.column_stack([np.ones(samples), np.full(samples, 0.5),
                              points["input.wrench[2]"]])
    run = dict(duration=STEPS * 0.01, dt=0.01, method="rk4", save="final")
    small = wmrsim.RobotBatch.from_arrays(1000, mass=10.0, inertia=0.1, viscous=0.5)
    wmrsim.simulate_batch(small, [0.0, 0.0, 0.785], wrench=wrench[:1000], **run)  # warm
    clock = time.perf_counter()
    reference = wmrsim.simulate_batch(batch, [0.0, 0.0, 0.785], wrench=wrench, **run)
    batch_s = time.perf_counter() - clock
    clock = time.perf_counter()
    manifest_dir = folder / "overhead"
    table = sweep(path, manifest_dir, scheduler="local", return_table=True)
    total_s = time.perf_counter() - clock
    timing = json.loads((manifest_dir / "manifest.json").read_text())["timing_s"]
    got, want = table[["final.x", "final.y", "final.u", "final.r"]].to_numpy(), \
        reference.final[:, [0, 1, 3, 5]]
    difference = float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1.0)))
    steps = samples * STEPS
    return {"samples": samples, "chunk": chunk, "steps per sample": STEPS,
            "simulate_batch robot-steps/s": steps / batch_s,
            "sweep robot-steps/s (submit to last chunk)": steps / timing["run"],
            "ratio": batch_s / timing["run"],
            "cluster start s": timing["cluster_start"],
            "worker warm-up s (first kernel load)": timing["worker_warm_up"],
            "sweep wall s (all included)": total_s,
            "largest relative difference from simulate_batch": difference}


def per_chunk(folder: Path, chunks: int) -> dict[str, float]:
    from wmrsim.studies.run import sweep

    path = write_study(folder, chunks, 1, 0.01, 0.01)
    out = folder / "tiny"
    sweep(path, out, scheduler="local", return_table=False)
    timing = json.loads((out / "manifest.json").read_text())["timing_s"]
    workers = os.cpu_count() or 1
    return {"chunks": chunks, "run s": timing["run"],
            "per-chunk overhead ms (x workers)": 1e3 * timing["run"] * workers / chunks}


def first_result_and_memory(folder: Path, samples: int, chunk: int) -> dict[str, float]:
    path = write_study(folder, samples, chunk, 0.5, 0.01)  # 50 steps per sample
    out = folder / "big"
    command = [sys.executable, "-m", "wmrsim", "sweep", str(path), "--out", str(out), "-q",
               "--no-plots"]
    clock = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    driver, peak = psutil.Process(process.pid), 0
    while process.poll() is None:
        try:
            peak = max(peak, driver.memory_info().rss)
        except psutil.NoSuchProcess:
            break
        time.sleep(0.05)
    wall = time.perf_counter() - clock
    if process.returncode != 0:
        raise SystemExit(process.stderr.read().decode())
    timing = json.loads((out / "manifest.json").read_text())["timing_s"]
    return {"samples": samples, "chunk": chunk, "steps per sample": 50,
            "first result s (after submission)": timing["first_result"],
            "cluster start s": timing["cluster_start"],
            "worker warm-up s": timing["worker_warm_up"],
            "driver peak RSS MB": peak / 2**20, "wall s": wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10**6)
    parser.add_argument("--big", type=int, default=10**7)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        figures = {"overhead": overhead(folder, args.samples, 50000),
                   "scheduling": per_chunk(folder, 2000),
                   "scale": first_result_and_memory(folder, args.big, 100000),
                   "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]}}
    print(json.dumps(figures, indent=1))
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "sweep.json").write_text(json.dumps(figures, indent=1) + "\n")


if __name__ == "__main__":
    main()
