"""Drive-train cost: what wheel inertia, motors, the tyre inverse and the LP allocation take.

Run with ``python benchmarks/bench_drivetrain.py``. All of these run on the
reference (Python) path; the figures are medians of repeats on this machine,
each beside the plain model it extends, measured in the same run. Prints a
table and writes ``benchmarks/results/drivetrain.json``. Timings are reported,
never asserted.
"""

from __future__ import annotations

import json
import platform
import sys
from pathlib import Path

import numpy as np
from timing import median_seconds

import wmrsim
from wmrsim import (
    DCMotor,
    DifferentialDrive,
    HolonomicDrive,
    MotorDrive,
    Robot,
    SimulationOptions,
    SkidFriction,
    differential,
    mecanum_4,
    skid_steer_4,
)
from wmrsim.control.inverse import skid_steer_inverse
from wmrsim.control.references import FigureEight, Reference

RESULTS = Path(__file__).with_name("results")
ROBOT = Robot(mass=10.0, inertia=0.3, com=(0.05, 0.0), viscous=(0.5, 0.5, 0.1))
STEPS = 5000
OPTIONS = SimulationOptions(duration=STEPS * 1e-3, dt=1e-3, method="rk4")


def steps_per_second(model) -> float:
    return STEPS / median_seconds(lambda: model.simulate(options=OPTIONS), repeats=3)


def main() -> dict[str, float]:
    motor = DCMotor(torque_constant=0.02, back_emf_constant=0.02, resistance=1.0,
                    gear_ratio=50.0, efficiency=0.9, rotor_inertia=1e-6)
    inductive = DCMotor(torque_constant=0.02, back_emf_constant=0.02, resistance=1.0,
                        inductance=1e-3, gear_ratio=50.0, efficiency=0.9, rotor_inertia=1e-6)
    plain_layout, heavy_layout = differential(), differential(wheel_inertia=1e-3)
    figures = {
        "differential, torques, steps/s": steps_per_second(
            DifferentialDrive(ROBOT, plain_layout, [0.2, 0.3])),
        "differential, torques + wheel inertia, steps/s": steps_per_second(
            DifferentialDrive(ROBOT, heavy_layout, [0.2, 0.3])),
        "differential, quasi-static motors (voltages), steps/s": steps_per_second(
            DifferentialDrive(ROBOT, heavy_layout,
                              MotorDrive(heavy_layout, motor, voltages=[6.0, 7.0]))),
        "differential, motors with inductance, steps/s": steps_per_second(
            DifferentialDrive(ROBOT, heavy_layout,
                              MotorDrive(heavy_layout, inductive, voltages=[6.0, 7.0]))),
        "differential, motors + PI speed loop, steps/s": steps_per_second(
            DifferentialDrive(ROBOT, heavy_layout,
                              MotorDrive(heavy_layout, motor, speeds=[8.0, 10.0]))),
        "mecanum, torques, steps/s": steps_per_second(
            HolonomicDrive(ROBOT, mecanum_4(), [0.1, 0.2, 0.1, 0.0])),
        "mecanum, torques + wheel inertia, steps/s": steps_per_second(
            HolonomicDrive(ROBOT, mecanum_4(wheel_inertia=1e-3), [0.1, 0.2, 0.1, 0.0])),
    }
    limited = mecanum_4(torque_limit=0.2)
    rng = np.random.default_rng(0)
    requests = rng.normal(0.0, 20.0, (200, 3))
    figures["allocation within limits, us per call"] = 1e6 * median_seconds(
        lambda: [mecanum_4().allocate(tau) for tau in requests]) / len(requests)
    figures["allocation beyond limits (LP), us per call"] = 1e6 * median_seconds(
        lambda: [limited.allocate(tau) for tau in requests]) / len(requests)
    figures["saturated share of those requests"] = float(np.mean(
        [limited.allocate(tau).saturated for tau in requests]))
    figures["skid-steer inverse, figure-eight 10 s, 501 samples, s"] = median_seconds(
        lambda: skid_steer_inverse(Robot(mass=20.0, inertia=0.8, viscous=0.5),
                                   skid_steer_4(half_wheelbase=0.2, half_track=0.25),
                                   SkidFriction(smoothing=0.05),
                                   Reference(FigureEight((0.0, 0.0), 2.0, 0.3)),
                                   np.linspace(0.0, 10.0, 501)), repeats=3)
    return figures


if __name__ == "__main__":
    results = main()
    width = max(map(len, results))
    print(f"{'measure':<{width}}  value")
    for name, value in results.items():
        print(f"{name:<{width}}  {value:.3g}")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "drivetrain.json").write_text(json.dumps({
        "wmrsim_version": wmrsim.__version__, "python": sys.version.split()[0],
        "machine": platform.platform(), "results": results}, indent=2) + "\n")
    print(f"written to {RESULTS / 'drivetrain.json'}")
