"""Sensor models: what a real robot's sensors would have logged of a run.

Applied to a run's stored rows (its output times), seeded, they add measured
columns beside the true ones (SI units):

- **wheel encoders** (``resolution`` counts per revolution): each wheel's angle
  ``angle_k_measured`` (rad, the trapezoid of its spin rate from 0, quantised
  down to a whole count) and spin rate ``phidot_k_measured`` (rad/s, counts
  differenced over the output interval, 0 on the first row); **wheel
  odometry** from them, ``zeta_odom = (1 + radius_error) pinv(H) phidot`` —
  ``radius_error`` the fraction by which the robot's belief of its wheel
  radius is off, the usual source of odometry drift — as ``u_odom, v_odom,
  r_odom`` and its pose ``x_odom, y_odom, psi_odom`` (midpoint rule from the
  true start);
- an **IMU** at B: the yaw rate ``r_imu = r + bias + noise`` (rad/s) and the
  body-axis accelerations ``ax_imu = u_dot - v r``, ``ay_imu = v_dot + u r``
  plus noise (m/s^2);
- white **measurement noise** (standard deviations) on the wheel torques
  (``tau_w_k_measured``, N m), the wrench (``Fx_measured`` ..., N, N, N m),
  the motor currents (``current_k_measured``, A), the body velocities
  (``u_measured`` ..., m/s, m/s, rad/s) and the pose (``x_measured`` ..., m, m,
  rad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmrsim.errors import ConfigError
from wmrsim.physics.wheels import WheelLayout, wheel_columns
from wmrsim.validation import (
    finite_number,
    finite_vector,
    nonnegative_number,
    nonnegative_numbers,
)


def wheel_angles(t: np.ndarray, phidot: np.ndarray) -> np.ndarray:
    """Each wheel's angle (rad) from 0: the cumulative trapezoid of its spin rate (rad/s)."""
    steps = 0.5 * (phidot[1:] + phidot[:-1]) * np.diff(t)[:, None]
    return np.vstack([np.zeros((1, phidot.shape[1])), np.cumsum(steps, axis=0)])


def quantised(angle: np.ndarray, resolution: int) -> np.ndarray:
    """Angles (rad) as an encoder of ``resolution`` counts per revolution reads them: the
    whole counts below, ``floor(angle N / 2 pi) 2 pi / N``."""
    step = 2.0 * math.pi / resolution
    return np.floor(angle / step) * step


def odometry_pose(t: np.ndarray, zeta: np.ndarray, eta0: np.ndarray) -> np.ndarray:
    """The pose (n, 3) integrated from body velocities by the midpoint rule:
    ``psi += r dt``, then ``(x, y) += J(psi_mid) (u, v) dt`` with the velocities averaged."""
    pose = np.empty((len(t), 3))
    pose[0] = eta0
    dt = np.diff(t)
    mean = 0.5 * (zeta[1:] + zeta[:-1])
    psi = eta0[2] + np.concatenate([[0.0], np.cumsum(mean[:, 2] * dt)])
    middle = 0.5 * (psi[1:] + psi[:-1])
    c, s = np.cos(middle), np.sin(middle)
    pose[1:, 0] = eta0[0] + np.cumsum((c * mean[:, 0] - s * mean[:, 1]) * dt)
    pose[1:, 1] = eta0[1] + np.cumsum((s * mean[:, 0] + c * mean[:, 1]) * dt)
    pose[:, 2] = psi
    return pose


@dataclass(frozen=True)
class Sensors:
    """The sensors of a run (see the module docstring); None for a sensor not fitted."""

    seed: int = 0
    encoder_resolution: int | None = None
    radius_error: float = 0.0
    yaw_rate_noise: float | None = None
    yaw_rate_bias: float = 0.0
    acceleration_noise: float | None = None
    torque_noise: float | None = None
    wrench_noise: tuple[float, float, float] | None = None
    current_noise: float | None = None
    velocity_noise: tuple[float, float, float] | None = None
    pose_noise: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed \
                < 2**63:
            raise ConfigError("seed", self.seed, "a whole number >= 0")
        resolution = self.encoder_resolution
        if resolution is not None and (isinstance(resolution, bool) or not isinstance(
                resolution, int) or not 1 <= resolution <= 10**9):
            raise ConfigError("encoder.resolution", resolution, "counts per revolution, a "
                              "whole number from 1 to 1e9")
        if not -0.5 < finite_number("encoder.radius_error", self.radius_error) < 0.5:
            raise ConfigError("encoder.radius_error", self.radius_error, "a fraction between "
                              "-0.5 and 0.5 (0.01: the wheels are believed 1 % larger)")
        finite_number("imu.yaw_rate_bias", self.yaw_rate_bias, "a bias in rad/s")
        for key, value, unit in (("imu.yaw_rate_noise", self.yaw_rate_noise, "rad/s"),
                                 ("imu.acceleration_noise", self.acceleration_noise, "m/s^2"),
                                 ("torque_noise", self.torque_noise, "N m"),
                                 ("current_noise", self.current_noise, "A")):
            if value is not None:
                nonnegative_number(key, value, unit)
        for key, value in (("wrench_noise", self.wrench_noise),
                           ("velocity_noise", self.velocity_noise),
                           ("pose_noise", self.pose_noise)):
            if value is not None:
                nonnegative_numbers(key, finite_vector(key, value, 3, "three standard "
                                                       "deviations (SI)"), "SI")

    def columns(self, t: np.ndarray, eta: np.ndarray, zeta: np.ndarray,
                zeta_dot: np.ndarray, tau: np.ndarray, extra: dict[str, np.ndarray],
                layout: WheelLayout | None) -> dict[str, np.ndarray]:
        """The measured columns of a run's rows, by name (the true ones are not changed)."""
        rng = np.random.default_rng(self.seed)
        out: dict[str, np.ndarray] = {}
        n = len(t)
        imu = self.yaw_rate_noise is not None or self.acceleration_noise is not None \
            or self.yaw_rate_bias != 0.0
        if self.encoder_resolution is not None:
            if layout is None:
                raise ConfigError("sensors.encoder", self.encoder_resolution, "a wheels block: "
                                  "encoders count wheel turns")
            k = len(layout)
            phidot = np.column_stack([extra[name] for name in wheel_columns("phidot", k)])
            angle = quantised(wheel_angles(t, phidot), self.encoder_resolution)
            rate = np.vstack([np.zeros((1, k)), np.diff(angle, axis=0)
                              / np.diff(t)[:, None]]) if n > 1 else np.zeros((n, k))
            for j in range(k):
                out[f"angle_{j + 1}_measured"] = angle[:, j]
                out[f"phidot_{j + 1}_measured"] = rate[:, j]
            odom = (1.0 + self.radius_error) * rate @ np.linalg.pinv(layout.spin_matrix).T
            pose = odometry_pose(t, odom, eta[0])
            for j, name in enumerate(("u", "v", "r")):
                out[f"{name}_odom"] = odom[:, j]
            for j, name in enumerate(("x", "y", "psi")):
                out[f"{name}_odom"] = pose[:, j]
        if imu:
            sigma = self.yaw_rate_noise or 0.0
            out["r_imu"] = zeta[:, 2] + self.yaw_rate_bias + rng.normal(0.0, 1.0, n) * sigma
            a = self.acceleration_noise or 0.0
            out["ax_imu"] = zeta_dot[:, 0] - zeta[:, 1] * zeta[:, 2] + rng.normal(0.0, 1.0, n) * a
            out["ay_imu"] = zeta_dot[:, 1] + zeta[:, 0] * zeta[:, 2] + rng.normal(0.0, 1.0, n) * a
        if self.torque_noise is not None:
            if layout is None:
                raise ConfigError("sensors.torque_noise", self.torque_noise, "a wheels block "
                                  "(wheel torques to measure); wrench_noise for the wrench")
            for name in wheel_columns("tau_w", len(layout)):
                out[f"{name}_measured"] = extra[name] + rng.normal(0.0, self.torque_noise, n)
        if self.wrench_noise is not None:
            for j, name in enumerate(("Fx", "Fy", "Mz")):
                out[f"{name}_measured"] = tau[:, j] + rng.normal(0.0, 1.0, n) \
                    * self.wrench_noise[j]
        if self.current_noise is not None:
            names = [key for key in extra if key.startswith("current_")]
            if not names:
                raise ConfigError("sensors.current_noise", self.current_noise, "DC motors "
                                  "(wheels.motor): currents to measure")
            for name in names:
                out[f"{name}_measured"] = extra[name] + rng.normal(0.0, self.current_noise, n)
        for values, noise, names in ((zeta, self.velocity_noise, ("u", "v", "r")),
                                     (eta, self.pose_noise, ("x", "y", "psi"))):
            if noise is not None:
                for j, name in enumerate(names):
                    out[f"{name}_measured"] = values[:, j] + rng.normal(0.0, 1.0, n) * noise[j]
        return out
