"""Identification accuracy and interval coverage (docs/identification.md).

    python benchmarks/bench_identify.py [--logs 200]

For a robot with its centre of mass off both axes, driven by a smooth
excitation and logged at 200 Hz (wmrsim, rk4 at 1 ms):

- noise-free logs: the largest relative error of any parameter, per method;
- white noise on the measured wrench (the covariance's assumption): how often
  each parameter's 95 % covariance and bootstrap intervals cover the truth;
- white noise on the logged velocities (errors in variables): the same, per
  method, and the bias it leaves.

Writes benchmarks/results/identify.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import wmrsim
from wmrsim.sim.inputs import SineWrench
from wmrsim.studies.identify import identify, log_from_columns

ROBOT = wmrsim.Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.6, 0.9, 0.15))
TRUE = {"mass": [12.0], "inertia": [0.35], "com": [0.08, -0.05], "viscous": [0.6, 0.9, 0.15]}
EXCITATION = SineWrench([1.0, 0.3, 0.05], [6.0, 5.0, 1.2], [0.9, 1.7, 1.3], [0.0, 0.5, 1.1])
WRENCH_NOISE = (0.3, 0.3, 0.05)          # N, N, N m
VELOCITY_NOISE = (0.01, 0.01, 0.005)     # m/s, m/s, rad/s


def base_log(duration: float = 20.0) -> dict[str, np.ndarray]:
    run = wmrsim.simulate(ROBOT, wrench=EXCITATION, duration=duration, dt=1e-3,
                          method="rk4", output_dt=5e-3)
    return {"t": run.t, "u": run.zeta[:, 0], "v": run.zeta[:, 1], "r": run.zeta[:, 2],
            "Fx": run.tau[:, 0], "Fy": run.tau[:, 1], "Mz": run.tau[:, 2]}


def flat(estimates: dict, field: str) -> dict[str, object]:
    out = {}
    for key, true in TRUE.items():
        entry = estimates[key]
        values = entry[field] if isinstance(entry["value"], list) else [entry[field]]
        for j in range(len(true)):
            out[f"{key}[{j}]" if len(true) > 1 else key] = values[j]
    return out


def truth() -> dict[str, float]:
    return {(f"{k}[{j}]" if len(v) > 1 else k): x for k, v in TRUE.items()
            for j, x in enumerate(v)}


def coverage(base: dict, noisy: tuple[str, ...], sigma: tuple[float, ...], method: str,
             logs: int, seed: int) -> dict[str, object]:
    rng = np.random.default_rng(seed)
    true = truth()
    hits = {key: [] for key in true}
    boot = {key: [] for key in true}
    errors = {key: [] for key in true}
    started = time.perf_counter()
    for _ in range(logs):
        columns = dict(base)
        for key, s in zip(noisy, sigma, strict=True):
            columns[key] = base[key] + rng.normal(0.0, s, len(base[key]))
        estimates = identify(log_from_columns(columns), method=method, bootstrap=100,
                             seed=int(rng.integers(1 << 31))).estimates
        values, cis, bcis = (flat(estimates, f) for f in ("value", "ci95", "ci95_bootstrap"))
        for key, value in true.items():
            hits[key].append(cis[key][0] <= value <= cis[key][1])
            boot[key].append(bcis[key][0] <= value <= bcis[key][1])
            errors[key].append(values[key] / value - 1.0)
    return {"covariance": {k: float(np.mean(v)) for k, v in hits.items()},
            "bootstrap": {k: float(np.mean(v)) for k, v in boot.items()},
            "bias": {k: float(np.mean(v)) for k, v in errors.items()},
            "spread": {k: float(np.std(v)) for k, v in errors.items()},
            "seconds_per_log": (time.perf_counter() - started) / logs}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--logs", type=int, default=200)
    args = parser.parse_args()
    base = base_log()
    true = truth()
    results: dict[str, object] = {"logs": args.logs, "rate_hz": 200, "duration_s": 20.0,
                                  "wrench_noise": WRENCH_NOISE,
                                  "velocity_noise": VELOCITY_NOISE, "noise_free": {}}
    for method in ("savgol", "butterworth", "integral"):
        values = flat(identify(log_from_columns(base), method=method, bootstrap=0).estimates,
                      "value")
        results["noise_free"][method] = max(abs(values[k] / v - 1) for k, v in true.items())
    results["wrench_noise_coverage"] = {
        method: coverage(base, ("Fx", "Fy", "Mz"), WRENCH_NOISE, method, args.logs, 1)
        for method in ("savgol", "integral")}
    results["velocity_noise_coverage"] = {
        method: coverage(base, ("u", "v", "r"), VELOCITY_NOISE, method, args.logs, 2)
        for method in ("savgol", "integral")}
    out = Path(__file__).parent / "results" / "identify.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print("noise-free, largest relative error:",
          {k: f"{v:.1e}" for k, v in results["noise_free"].items()})
    for title in ("wrench_noise_coverage", "velocity_noise_coverage"):
        for method, found in results[title].items():
            print(f"{title} [{method}] covariance", {k: f"{v:.2f}" for k, v in
                                                     found["covariance"].items()})
            print(f"{title} [{method}] bootstrap ", {k: f"{v:.2f}" for k, v in
                                                     found["bootstrap"].items()})
            print(f"{title} [{method}] bias      ", {k: f"{v:+.1e}" for k, v in
                                                     found["bias"].items()})
            print(f"  {found['seconds_per_log']:.3f} s per log")


if __name__ == "__main__":
    main()
