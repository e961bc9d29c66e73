"""Inverse dynamics along a desired trajectory, and its allocation to the wheels.

Inverse dynamics (SPEC): for a reference ``eta_d(t)`` with its derivatives,

    tau_eta = D_eta(psi_d) eta_ddot_d + n_eta(eta_d, eta_dot_d) - J tau_friction,
    tau = J(psi_d)^T tau_eta,

the wrench that makes the model follow ``eta_d`` exactly (including the part
that cancels the model's friction). :func:`allocate_to_wheels` turns it into
wheel torques for a layout.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.control.references import Reference
from wmrsim.errors import ConfigError
from wmrsim.physics.dynamics import body_wrench, inertial_inverse_dynamics, power
from wmrsim.physics.kinematics import inertial_to_body
from wmrsim.physics.robot import Robot
from wmrsim.physics.wheels import WheelLayout, wheel_columns
from wmrsim.sim.inputs import Wrench
from wmrsim.sim.summary import peak_and_rms
from wmrsim.validation import strictly_increasing_times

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
        return peak_and_rms(self.tau)[0]

    @property
    def rms(self) -> np.ndarray:
        """Root mean square of each body-frame component over the samples."""
        return peak_and_rms(self.tau)[1]

    def summary(self) -> dict[str, Any]:
        """Peak and RMS of the wrench in both frames (N, N, N m) and the peak power (W)."""
        (body_peak, body_rms), (inertial_peak, inertial_rms) = (
            peak_and_rms(self.tau), peak_and_rms(self.tau_eta))
        return {"peak": {"body": body_peak.tolist(), "inertial": inertial_peak.tolist()},
                "rms": {"body": body_rms.tolist(), "inertial": inertial_rms.tolist()},
                "peak_power_W": float(peak_and_rms(self.power)[0])}

    def table(self) -> np.ndarray:
        """Columns :data:`REQUIRED_COLUMNS`."""
        return np.column_stack([self.t, self.eta_d, self.tau, self.tau_eta, self.power])

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`table` with a header line (SI units), via io.formats."""
        from wmrsim.io.formats import write_table  # convenience: the format lives in io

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
    return _required(robot, t, *reference.checked_sample(t), approximate=False)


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


@dataclass(frozen=True, eq=False)
class WheelTorques:
    """The required wrench allocated to the wheels of a layout, sample by sample (SI units).

    Attributes
    ----------
    layout : WheelLayout
    t : ndarray (N,)
        s.
    torques : ndarray (N, n)
        Wheel torques within the limits, N m.
    shortfall : ndarray (N, 3)
        The part of the wrench the wheels cannot give (N, N, N m): for wheels
        that cannot slide sideways, the lateral force the ground supplies as
        long as the tyres grip; with torque limits, what the limits cut.
    saturated : ndarray (N,) of bool
        Where a torque limit scaled the allocation down.
    """

    layout: WheelLayout
    t: np.ndarray
    torques: np.ndarray
    shortfall: np.ndarray
    saturated: np.ndarray

    @property
    def columns(self) -> tuple[str, ...]:
        """Header of ``wheel_torques.csv``: ``t, tau_w_1 .. tau_w_n, short_Fx, short_Fy,
        short_Mz, saturated``."""
        return ("t", *wheel_columns("tau_w", len(self.layout)), "short_Fx", "short_Fy",
                "short_Mz", "saturated")

    def table(self) -> np.ndarray:
        """The rows of :attr:`columns`."""
        return np.column_stack([self.t, self.torques, self.shortfall, self.saturated])

    def summary(self) -> dict[str, Any]:
        """Peak torque of each wheel (N m), peak shortfall and the saturated fraction of samples."""
        return {"layout": self.layout.name,
                "peak_torque_Nm": peak_and_rms(self.torques)[0].tolist(),
                "peak_shortfall": peak_and_rms(self.shortfall)[0].tolist(),
                "saturated_fraction": float(np.mean(self.saturated))}


def allocate_to_wheels(layout: WheelLayout, need: RequiredWrench) -> WheelTorques:
    """Allocate the required wrench to the wheels at each sample (:meth:`WheelLayout.allocate`)."""
    allocations = [layout.allocate(tau) for tau in need.tau]
    return WheelTorques(layout, need.t, np.array([a.torques for a in allocations]),
                        np.array([a.shortfall for a in allocations]),
                        np.array([a.saturated for a in allocations], dtype=bool))
