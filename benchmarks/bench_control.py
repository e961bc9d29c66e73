"""Tracking controllers for a differential drive, compared (issue 16).

    python benchmarks/bench_control.py [--dt 0.005] [--controllers kanayama backstepping ...]

The controllers (:mod:`wmrsim.control.nonholonomic`, default gains): Kanayama's
law with computed torque inside, Fierro and Lewis's backstepping, Oriolo, De
Luca and Vendittelli's dynamic feedback linearisation of B, and the
point-offset law (a point 0.2 m ahead; its errors here are B's, which trails).
Each controller tracks each reference under each condition; the table gives
the RMS and largest position error (m) and heading error (rad) after the first
fifth of the run (the approach from the offset start), the control effort
(RMS wheel torque, N m), the time in saturation (s) and the peak lateral-force
demand as a fraction of ``mu m g`` (the slip margin, mu = 0.8).

References (tangent heading): a circle (R = 1.5 m at 0.4 rad/s), Gerono's
figure-eight (a = 2 m, 0.4 rad/s), Bernoulli's lemniscate (through waypoints,
a = 2 m) and an S-curve (waypoints). Conditions: the exact model; a
controller whose mass and inertia are 20 % low; position noise of 5 mm and
heading noise of 0.01 rad on what the controller sees (white, per 10 ms); wheel
torques limited to 0.6 N m. The robot starts 0.2 m to the side of the
reference and 0.2 rad off its heading.

Writes benchmarks/results/control.json and prints the table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import wmrsim
from wmrsim.control.nonholonomic import (
    Backstepping,
    FeedbackLinearisation,
    Kanayama,
    PointOffset,
)
from wmrsim.physics.robot import GRAVITY

ROBOT = wmrsim.Robot(mass=10.0, inertia=0.3, com=(0.08, 0.0), viscous=(0.5, 0.0, 0.1))
MU = 0.8
LIGHT = wmrsim.Robot(mass=8.0, inertia=0.24, com=(0.08, 0.0), viscous=(0.5, 0.0, 0.1))
NOISE = (0.005, 0.005, 0.01)  # m, m, rad
LIMIT = 0.6  # N m
CONTROLLERS = {"kanayama": Kanayama, "backstepping": Backstepping,
               "feedback-linearisation": FeedbackLinearisation, "point-offset": PointOffset}


def references() -> dict[str, tuple[wmrsim.Reference, float]]:
    """Each reference and its duration (s)."""
    s = np.linspace(0.0, 2.0 * np.pi, 41)[:-1]
    a = 2.0
    bernoulli = np.column_stack([a * np.cos(s) / (1 + np.sin(s) ** 2),
                                 a * np.sin(s) * np.cos(s) / (1 + np.sin(s) ** 2)])
    bernoulli = np.vstack([bernoulli, bernoulli[:1]])
    s_curve = np.array([[0.0, 0.0], [1.5, 0.5], [3.0, 0.0], [4.5, -0.5], [6.0, 0.0],
                        [7.5, 0.5]])
    return {
        "circle": (wmrsim.Reference(wmrsim.Circle(radius=1.5, rate=0.4)), 2 * np.pi / 0.4),
        "figure-eight": (wmrsim.Reference(wmrsim.FigureEight(size=2.0, rate=0.4)),
                         2 * np.pi / 0.4),
        "lemniscate": _waypoints(bernoulli),
        "s-curve": _waypoints(s_curve),
    }


def _waypoints(points: np.ndarray) -> tuple[wmrsim.Reference, float]:
    """A spline through ``points`` at 0.6 m/s, and its duration (at rest at both ends)."""
    reference = wmrsim.Reference(wmrsim.Waypoints(points, speed=0.6))
    return reference, float(reference.duration)


def noisy(controller, dt: float, seed: int):
    """The controller seeing the pose with white noise, one draw per 10 ms (the same draw
    for every stage of a step, keyed by time, so a run is reproducible)."""
    def control(t, eta, zeta):
        draw = np.random.default_rng((seed, int(round(t / 0.01)))).normal(size=3)
        return controller(t, eta + draw * NOISE, zeta)
    return control


def run_case(law_name, reference, duration, condition, dt):
    model = LIGHT if condition == "20 % light model" else ROBOT
    limits = LIMIT if condition == "saturation 0.6 N m" else None
    layout = wmrsim.differential(half_track=0.2, wheel_radius=0.1, wheel_inertia=0.002)
    controller = CONTROLLERS[law_name](model, layout, reference, limits=limits)
    law = noisy(controller, dt, 7) if condition == "pose noise" else controller
    eta_d0 = reference.sample([0.0])[0][0]
    start = eta_d0 + np.append(wmrsim.body_to_inertial(eta_d0[2], [0.0, 0.2, 0.0])[:2], 0.2)
    run = wmrsim.simulate_differential(ROBOT, layout, law, eta0=start, duration=duration,
                                       dt=dt, method="rk4", output_dt=10 * dt)
    error = wmrsim.tracking_error(reference, run.t, run.eta)
    late = run.t >= 0.2 * duration
    position = np.hypot(error[late, 0], error[late, 1])
    torques = np.column_stack([run.extra["tau_w_1"], run.extra["tau_w_2"]])
    bound = np.inf if limits is None else limits
    saturated = np.any(np.abs(torques) >= bound - 1e-9, axis=1)
    step = float(run.t[1] - run.t[0])
    return {
        "rms_position_m": float(np.sqrt(np.mean(position ** 2))),
        "max_position_m": float(position.max()),
        "rms_heading_rad": float(np.sqrt(np.mean(error[late, 2] ** 2))),
        "max_heading_rad": float(np.abs(error[late, 2]).max()),
        "effort_rms_Nm": float(np.sqrt(np.mean(torques ** 2))),
        "saturated_s": float(saturated.sum() * step),
        "lateral_demand": float(np.abs(run.extra["F_lat"]).max() / (MU * ROBOT.mass * GRAVITY)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dt", type=float, default=0.005)
    parser.add_argument("--controllers", nargs="+", default=list(CONTROLLERS),
                        choices=list(CONTROLLERS))
    args = parser.parse_args()
    conditions = ("exact model", "20 % light model", "pose noise", "saturation 0.6 N m")
    results = {}
    start = time.perf_counter()
    for law in args.controllers:
        for name, (reference, duration) in references().items():
            for condition in conditions:
                results[f"{law} / {name} / {condition}"] = run_case(law, reference, duration,
                                                                    condition, args.dt)
    folder = Path(__file__).resolve().parent / "results"
    folder.mkdir(exist_ok=True)
    (folder / "control.json").write_text(json.dumps(results, indent=2) + "\n")
    print(f"{'controller / reference / condition':62s} {'rms e_p':>8s} {'max e_p':>8s} "
          f"{'rms e_psi':>9s} {'max e_psi':>9s} {'effort':>7s} {'sat s':>6s} {'F_lat/mu m g':>12s}")
    for case, row in results.items():
        print(f"{case:62s} {row['rms_position_m']:8.2g} {row['max_position_m']:8.2g} "
              f"{row['rms_heading_rad']:9.2g} {row['max_heading_rad']:9.2g} "
              f"{row['effort_rms_Nm']:7.3f} {row['saturated_s']:6.2f} "
              f"{row['lateral_demand']:12.3f}")
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
