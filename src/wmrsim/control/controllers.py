"""Tracking controllers: plain callables ``tau = controller(t, eta, zeta)``.

Each returns the wrench at B in body axes (N, N, N m) and goes straight into
:func:`wmrsim.simulate` as its ``wrench`` (or, allocated to the wheels, into a
wheel drive). Built by factories: :func:`computed_torque`, :func:`body_pd`,
and :func:`saturate` around either.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.control.references import Reference
from wmrsim.control.tracking import pose_error
from wmrsim.errors import ConfigError
from wmrsim.physics.dynamics import body_wrench, inertial_inverse_dynamics
from wmrsim.physics.kinematics import body_to_inertial, inertial_to_body
from wmrsim.physics.robot import Robot
from wmrsim.validation import finite_vector, three_vectors

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def gain_matrix(name: str, gain: ArrayLike) -> np.ndarray:
    """A 3 x 3 gain from a scalar, a diagonal of 3, or a matrix; must be positive definite.

    Raises
    ------
    ConfigError
        When the gain is not finite or its symmetric part is not positive definite.
    """
    try:
        value = np.asarray(gain, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(name, gain, "a positive number, 3 positive numbers or a 3x3 "
                          "positive definite matrix") from None
    if value.ndim == 0:
        matrix = value * np.eye(3)
    elif value.shape == (3,):
        matrix = np.diag(value)
    elif value.shape == (3, 3):
        matrix = value
    else:
        raise ConfigError(name, np.shape(value), "a scalar, 3 numbers or a 3x3 matrix")
    if not np.all(np.isfinite(matrix)) or np.any(np.linalg.eigvalsh(0.5 * (matrix + matrix.T))
                                                 <= 0):
        raise ConfigError(name, matrix.tolist(), "a positive definite gain (every eigenvalue of "
                          "its symmetric part > 0)")
    return matrix


_POSE = "the pose [x m, y m, psi rad]"


def computed_torque(robot: Robot, reference: Reference, kp: ArrayLike = 4.0,
                    kd: ArrayLike = 4.0) -> Controller:
    """Computed-torque control in the inertial frame.

    ``tau_eta = D_eta (eta_ddot_d + K_d e_dot + K_p e) + n_eta - J tau_friction`` and
    ``tau = J^T tau_eta``, with the model of ``robot`` (which may differ from
    the simulated robot, to study mismatch). With exact parameters the error
    obeys ``e_ddot + K_d e_dot + K_p e = 0``.

    Parameters
    ----------
    robot : Robot
        The controller's (nominal) model.
    reference : Reference
    kp, kd : gains
        Scalars, diagonals or 3x3 matrices, positive definite (1/s^2, 1/s).
    """
    k_p, k_d = gain_matrix("kp", kp), gain_matrix("kd", kd)

    def control(t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        eta = three_vectors("eta", eta, _POSE)
        eta_d, eta_dot_d, eta_ddot_d = reference(t)
        eta_dot = body_to_inertial(eta[2], zeta)
        command = eta_ddot_d + k_d @ (eta_dot_d - eta_dot) + k_p @ pose_error(eta_d, eta)
        tau_eta = inertial_inverse_dynamics(robot, eta, eta_dot, command)
        return body_wrench(eta[2], tau_eta)

    return control


def body_pd(reference: Reference, kp: ArrayLike = 10.0, kd: ArrayLike = 5.0,
            feedforward: Controller | None = None) -> Controller:
    """PD on the tracking error expressed in body axes, plus an optional feedforward.

    ``tau = K_p J^T e + K_d (J^T eta_dot_d - zeta) (+ feedforward(t, eta, zeta))``
    with ``e`` the inertial error, heading wrapped. Gains in N/m, N s/m
    (translation) and N m/rad, N m s/rad (yaw).
    """
    k_p, k_d = gain_matrix("kp", kp), gain_matrix("kd", kd)

    def control(t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        eta = three_vectors("eta", eta, _POSE)
        eta_d, eta_dot_d, _ = reference(t)
        error = pose_error(eta_d, eta)
        tau = k_p @ inertial_to_body(eta[2], error) + k_d @ (
            inertial_to_body(eta[2], eta_dot_d) - zeta)
        return tau if feedforward is None else tau + feedforward(t, eta, zeta)

    return control


def saturate(controller: Controller, limits: ArrayLike) -> Controller:
    """Clip each component of ``controller``'s wrench to ``[-limit, limit]`` (N, N, N m)."""
    try:
        bound = np.broadcast_to(np.asarray(limits, dtype=float), (3,))
    except (TypeError, ValueError):
        raise ConfigError("limits", limits, "one limit or [F_x N, F_y N, M_z N m]") from None
    bound = finite_vector("limits", bound, 3, "[F_x N, F_y N, M_z N m] limits > 0")
    if np.any(bound <= 0):
        raise ConfigError("limits", bound.tolist(), "positive limits")

    def control(t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        return np.clip(controller(t, eta, zeta), -bound, bound)

    return control
