"""Inverse dynamics along a desired trajectory, and tracking controllers.

Inverse dynamics (SPEC): for a reference ``eta_d(t)`` with its derivatives,

    tau_eta = D_eta(psi_d) eta_ddot_d + n_eta(eta_d, eta_dot_d) - J tau_friction,
    tau = J(psi_d)^T tau_eta,

the wrench that makes the model follow ``eta_d`` exactly (including the part
that cancels the model's friction). Controllers are plain callables
``tau = controller(t, eta, zeta)`` (N, N, N m at B, body axes), built by
factories, and go straight into :func:`wmrsim.simulate` as its ``wrench``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.dynamics import body_wrench, inertial_inverse_dynamics, power
from wmrsim.errors import ConfigError
from wmrsim.inputs import Wrench
from wmrsim.kinematics import body_to_inertial, inertial_to_body, wrap_angle
from wmrsim.references import Reference
from wmrsim.robot import Robot
from wmrsim.trajectory import write_table
from wmrsim.validation import finite_vector, strictly_increasing_times

Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]

#: Columns of the required-wrench table (``wmrsim inverse``).
REQUIRED_COLUMNS = ("t", "x_d", "y_d", "psi_d", "Fx", "Fy", "Mz", "Fx_I", "Fy_I", "Mz_I",
                    "power")


@dataclass(frozen=True, eq=False)
class RequiredWrench:
    """The wrench that produces a desired trajectory, in both frames (SI units).

    Attributes
    ----------
    t : ndarray (N,)
    eta_d, eta_dot_d, eta_ddot_d : ndarray (N, 3)
        The desired pose and its derivatives.
    tau : ndarray (N, 3)
        Body-frame wrench at B (N, N, N m).
    tau_eta : ndarray (N, 3)
        The same wrench in inertial axes.
    power : ndarray (N,)
        ``tau . zeta_d`` (W).
    approximate : bool
        True when the derivatives were estimated from samples.
    """

    t: np.ndarray
    eta_d: np.ndarray
    eta_dot_d: np.ndarray
    eta_ddot_d: np.ndarray
    tau: np.ndarray
    tau_eta: np.ndarray
    power: np.ndarray
    approximate: bool = False

    @property
    def peak(self) -> np.ndarray:
        """Largest magnitude of each body-frame component ``[F_x, F_y, M_z]``."""
        return np.abs(self.tau).max(axis=0)

    @property
    def rms(self) -> np.ndarray:
        """Root mean square of each body-frame component over the samples."""
        return np.sqrt(np.mean(self.tau**2, axis=0))

    def table(self) -> np.ndarray:
        """Columns :data:`REQUIRED_COLUMNS`."""
        return np.column_stack([self.t, self.eta_d, self.tau, self.tau_eta, self.power])

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`table` with a header line (SI units)."""
        return write_table(path, self.table(), REQUIRED_COLUMNS)


def _required(robot: Robot, t: np.ndarray, eta: np.ndarray, eta_dot: np.ndarray,
              eta_ddot: np.ndarray, approximate: bool) -> RequiredWrench:
    tau_eta = inertial_inverse_dynamics(robot, eta, eta_dot, eta_ddot)
    tau = body_wrench(eta[:, 2], tau_eta)
    zeta = inertial_to_body(eta[:, 2], eta_dot)
    return RequiredWrench(t, eta, eta_dot, eta_ddot, tau, tau_eta, power(tau, zeta), approximate)


def required_wrench(robot: Robot, reference: Reference, times: ArrayLike) -> RequiredWrench:
    """Inverse dynamics along ``reference`` at ``times`` (s), from exact derivatives."""
    if not isinstance(reference, Reference):
        raise ConfigError("reference", type(reference).__name__, "a wmrsim Reference")
    t = strictly_increasing_times("times", times, minimum=1)
    return _required(robot, t, *reference.sample(t), approximate=False)


def required_wrench_from_samples(
    robot: Robot, times: ArrayLike, poses: ArrayLike, smoothing: float | None = None
) -> RequiredWrench:
    """Inverse dynamics of a sampled pose path (approximate).

    Each of ``x``, ``y`` and the unwrapped ``psi`` is fitted with a smoothing
    spline (:func:`scipy.interpolate.make_smoothing_spline`; ``smoothing`` is
    its ``lam``, chosen by generalised cross-validation when None) whose first
    and second derivatives stand in for the exact ones. Noise and the
    smoothing both bias the result, which is flagged ``approximate``.

    Parameters
    ----------
    times : array (N,)
        Strictly increasing sample times, s; N >= 5.
    poses : array (N, 3)
        Sampled ``[x, y, psi]`` (m, m, rad).
    """
    from scipy.interpolate import make_smoothing_spline

    t = strictly_increasing_times("times", times, minimum=5)
    poses = np.asarray(poses, dtype=float)
    if poses.shape != (t.size, 3) or not np.all(np.isfinite(poses)):
        raise ConfigError("poses", f"array of shape {poses.shape}",
                          f"shape ({t.size}, 3): x m, y m, psi rad per sample")
    unwrapped = poses.copy()
    unwrapped[:, 2] = np.unwrap(poses[:, 2])
    splines = [make_smoothing_spline(t, unwrapped[:, j], lam=smoothing) for j in range(3)]
    eta = np.column_stack([s(t) for s in splines])
    eta_dot = np.column_stack([s.derivative(1)(t) for s in splines])
    eta_ddot = np.column_stack([s.derivative(2)(t) for s in splines])
    return _required(robot, t, eta, eta_dot, eta_ddot, approximate=True)


class FeedforwardWrench(Wrench):
    """The required wrench of a reference as an input: ``tau(t)`` from exact inverse dynamics.

    Ignores the state (open loop). From the reference's initial state, forward
    dynamics with this input reproduces the reference to integration accuracy.
    """

    def __init__(self, robot: Robot, reference: Reference) -> None:
        self.robot = robot
        self.reference = reference

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        return required_wrench(self.robot, self.reference, [t]).tau[0]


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


def tracking_error(reference: Reference, t: float, eta: np.ndarray, zeta: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``e = eta_d - eta`` (heading wrapped to the shortest angle), ``e_dot`` and ``eta_ddot_d``."""
    eta_d, eta_dot_d, eta_ddot_d = reference(t)
    error = eta_d - np.asarray(eta, dtype=float)
    error[2] = wrap_angle(error[2])
    eta_dot = body_to_inertial(eta[2], zeta)
    return error, eta_dot_d - eta_dot, eta_ddot_d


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
        error, error_dot, eta_ddot_d = tracking_error(reference, t, eta, zeta)
        command = eta_ddot_d + k_d @ error_dot + k_p @ error
        eta_dot = body_to_inertial(eta[2], zeta)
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
        eta_d, eta_dot_d, _ = reference(t)
        error = eta_d - np.asarray(eta, dtype=float)
        error[2] = wrap_angle(error[2])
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
