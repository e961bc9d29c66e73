"""Core benchmark: integrator throughput, the default run's wall time, rendering speed, orders.

Run with ``make bench`` (or ``python benchmarks/bench_core.py``). Prints a
table and writes ``benchmarks/results/core.json``. Not part of the tests:
timings depend on the machine, so they are reported, never asserted.
"""

from __future__ import annotations

import json
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import wmrsim
from wmrsim.io.scenario import build_run, load_scenario
from wmrsim.sim.integrators import FIXED_STEP
from wmrsim.viz.animation import AnimationOptions, write_animation

sys.path.insert(0, str(Path(__file__).parent))
from timing import median_seconds  # noqa: E402

RESULTS = Path(__file__).with_name("results")


def rich_problem(method: str, dt: float, **options):
    """Offsets on both axes, anisotropic friction, a sine wrench, a spinning start."""
    robot = wmrsim.Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.4, 0.9, 0.15))
    wrench = wmrsim.SineWrench(offset=[1.0, 0.4, 0.3], amplitude=[0.5, -0.3, 0.2],
                               omega=[1.3, 0.7, 2.1], phase=[0.0, 0.5, 1.0])
    return wmrsim.simulate(robot, [0.5, -1.0, 2.5], [0.4, -0.3, 1.1], wrench, duration=3.0,
                           dt=dt, method=method, **options)


def convergence_orders() -> dict[str, list[float]]:
    """Observed order by halving dt, against DOP853 at rtol = 1e-12."""
    reference = rich_problem("dop853", 1e-3, rtol=1e-12, atol=1e-13)
    final = np.concatenate([reference.eta[-1], reference.zeta[-1]])
    orders = {}
    for method in FIXED_STEP:
        errors = []
        for dt in (0.02, 0.01, 0.005, 0.0025):
            run = rich_problem(method, dt)
            errors.append(np.abs(np.concatenate([run.eta[-1], run.zeta[-1]]) - final).max())
        orders[method] = np.log2(np.array(errors[:-1]) / np.array(errors[1:])).round(3).tolist()
    return orders


def throughput() -> dict[str, float]:
    """Steps per second of each fixed-step scheme on the reference (Python) path, 10 000 steps."""
    robot = wmrsim.Robot(mass=10.0, inertia=0.1, com=(0.05, -0.03), viscous=0.5)
    rates = {}
    for method in FIXED_STEP:
        seconds = median_seconds(lambda m=method: wmrsim.simulate(
            robot, wrench=[1.0, 0.5, 0.1], duration=100.0, dt=0.01, method=m, engine="python"),
            repeats=3)
        rates[method] = 10_000 / seconds
    return rates


def default_run() -> dict[str, float]:
    """The default scenario: simulation alone, the GIF alone, and the whole CLI command."""
    scenario, base = load_scenario("viscous-diagonal")
    spec = build_run(scenario, base)
    simulation = median_seconds(spec.simulate)
    trajectory = spec.simulate()
    with tempfile.TemporaryDirectory() as folder:
        options = AnimationOptions()
        frames = len(options.frame_times(float(trajectory.t[-1])))
        target = Path(folder) / "a.gif"
        gif = median_seconds(lambda: write_animation(trajectory, target, options), 3)
        command = [sys.executable, "-m", "wmrsim", "run", "--quiet", "--out", folder]
        cli_full = median_seconds(lambda: subprocess.run(command, check=True), 3)
        cli_static = median_seconds(lambda: subprocess.run([*command, "--no-animation"],
                                                        check=True), 3)
    return {
        "simulation_s": simulation,
        "animation_s": gif,
        "animation_frames": frames,
        "animation_fps": frames / gif,
        "cli_run_s": cli_full,
        "cli_run_no_animation_s": cli_static,
    }


def main() -> None:
    results = {
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "processor": platform.processor() or platform.machine(),
                    "numpy": np.__version__, "wmrsim": wmrsim.__version__},
        "steps_per_second": throughput(),
        "default_run": default_run(),
        "convergence_orders": convergence_orders(),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "core.json").write_text(json.dumps(results, indent=2))
    print(f"{'quantity':<46} value")
    for method, rate in results["steps_per_second"].items():
        print(f"{'reference path steps/s, ' + method:<46} {rate:,.0f}")
    for key, value in results["default_run"].items():
        print(f"{'default run, ' + key:<46} {value:.3g}")
    for method, orders in results["convergence_orders"].items():
        print(f"{'observed order, ' + method:<46} {', '.join(f'{o:.2f}' for o in orders)}")
    print(f"written to {RESULTS / 'core.json'}")


if __name__ == "__main__":
    main()
