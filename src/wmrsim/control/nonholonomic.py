"""Tracking control of a differential drive: Kanayama's law (or a point-offset law) outside,
computed torque inside.

A differential drive cannot move sideways (``v = 0`` at the axle midpoint B), so
it follows a reference only through its forward speed ``u`` and yaw rate ``r``.

**Outer loop** (Kanayama, Kimura, Miyazaki and Noguchi, 1990): the pose error
in the robot's axes,

    e_x = cos(psi) (x_r - x) + sin(psi) (y_r - y),
    e_y = -sin(psi) (x_r - x) + cos(psi) (y_r - y),   e_psi = psi_r - psi (wrapped)

gives the commanded velocities

    u_c = v_r cos(e_psi) + k_x e_x,   r_c = w_r + v_r (k_y e_y + k_psi sin(e_psi))

with ``v_r``, ``w_r`` the reference's speed and yaw rate. With ``u = u_c``,
``r = r_c`` the error obeys, to first order about zero,

    d/dt [e_x, e_y, e_psi] = [[-k_x, w_r, 0], [-w_r, 0, v_r], [0, -v_r k_y, -v_r k_psi]] e

(:func:`error_dynamics`): for ``w_r = 0`` the poles are ``-k_x`` and the roots of
``s^2 + v_r k_psi s + v_r^2 k_y``. The defaults ``k_y = 4 /m^2``, ``k_psi = 4 /m``
make that a double pole at ``-2 v_r``.

**Inner loop** (computed torque on the reduced dynamics
``M nu_dot + S^T (n(S nu) + B S nu - c(S nu)) = S^T H^T tau_w``, ``nu = (u, r)``):

    nu_dot* = nu_dot_c + k_v (nu_c - nu),   tau_w = (S^T H^T)^-1 (M nu_dot* + S^T (n + B S nu - c))

with the commands' exact rates ``nu_dot_c`` (the error's derivative through the
law), so with an exact model the velocities follow the commands with
``e^(-k_v t)`` and the pose error then as above. The model inside may be wrong
(a nominal robot); the torques are clipped to the wheels' limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.control.references import Reference
from wmrsim.errors import ConfigError, Text
from wmrsim.physics.differential import ALLOWED_VELOCITIES, check_differential_layout
from wmrsim.physics.drivetrain import with_drive_train
from wmrsim.physics.dynamics import coriolis_vector, friction_wrench, mass_matrix
from wmrsim.physics.kinematics import wrap_angle
from wmrsim.physics.robot import Robot
from wmrsim.physics.wheels import WheelLayout, as_layout, preset
from wmrsim.validation import finite_vector, positive_number

#: The gains' defaults: k_x (1/s), k_y (1/m^2), k_psi (1/m), k_v (1/s).
KANAYAMA_GAINS = {"k_x": 2.0, "k_y": 4.0, "k_psi": 4.0, "k_v": 10.0}
#: The largest sideways speed of a reference, relative to its speed (or 1 m/s), that a
#: robot without sideways motion can follow.
FEASIBLE_SLIP = 1e-6


def heading_velocity(eta: ArrayLike, eta_dot: ArrayLike) -> tuple[Any, Any]:
    """A pose's velocity along its own heading and sideways to it (m/s), of one pose or a
    stack: ``(cos psi x_dot + sin psi y_dot, -sin psi x_dot + cos psi y_dot)``."""
    eta, eta_dot = np.asarray(eta, dtype=float), np.asarray(eta_dot, dtype=float)
    c, s = np.cos(eta[..., 2]), np.sin(eta[..., 2])
    return (c * eta_dot[..., 0] + s * eta_dot[..., 1], -s * eta_dot[..., 0] + c * eta_dot[..., 1])


def feasible(along: Any, sideways: Any) -> Any:
    """Whether a robot that cannot move sideways can follow these velocities (m/s): the
    sideways one within :data:`FEASIBLE_SLIP` of the speed (or of 1 m/s)."""
    return np.abs(sideways) <= FEASIBLE_SLIP * np.maximum(1.0, np.abs(along))


@dataclass(frozen=True)
class UnicycleReference:
    """A reference at one time as a differential drive follows it: the pose (m, m, rad),
    the speed ``v`` (m/s) and yaw rate ``w`` (rad/s) along it, and their rates."""

    pose: np.ndarray
    v: float
    w: float
    v_dot: float
    w_dot: float


def unicycle_reference(reference: Reference, t: float) -> UnicycleReference:
    """``reference`` at ``t`` (s) as speed and yaw rate along its heading.

    Raises
    ------
    ConfigError
        When the reference moves sideways to its own heading at ``t`` (a heading that
        departs from the path's tangent): a differential drive cannot follow it.
    """
    eta, eta_dot, eta_ddot = (values[0] for values in reference.sample([t]))
    v, sideways = (float(value) for value in heading_velocity(eta, eta_dot))
    if not feasible(v, sideways):
        raise ConfigError("reference", Text(f"a reference that moves sideways to its heading "
                                            f"at t = {t:g} s ({sideways:.3g} m/s)"),
                          "a feasible reference for a differential drive: heading: tangent "
                          "(the path's own direction)")
    # d/dt (p_dot . t_hat) = p_ddot . t_hat + p_dot . t_hat_dot, and p_dot is along t_hat
    v_dot = float(heading_velocity(eta, eta_ddot)[0]) + eta_dot[2] * sideways
    return UnicycleReference(eta, float(v), float(eta_dot[2]), float(v_dot), float(eta_ddot[2]))


def robot_frame_error(reference_pose: ArrayLike, eta: ArrayLike) -> np.ndarray:
    """``(e_x, e_y, e_psi)``: the reference's position in the robot's axes (m) and the
    heading error, wrapped (rad)."""
    reference_pose = np.asarray(reference_pose, dtype=float)
    eta = np.asarray(eta, dtype=float)
    c, s = math.cos(eta[2]), math.sin(eta[2])
    dx, dy = reference_pose[0] - eta[0], reference_pose[1] - eta[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy,
                     float(wrap_angle(reference_pose[2] - eta[2]))])


def kanayama_command(error: np.ndarray, v_r: float, w_r: float, k_x: float, k_y: float,
                     k_psi: float) -> np.ndarray:
    """Kanayama's commanded ``(u_c, r_c)`` (m/s, rad/s) for the error ``(e_x, e_y, e_psi)``."""
    e_x, e_y, e_psi = error
    return np.array([v_r * math.cos(e_psi) + k_x * e_x,
                     w_r + v_r * (k_y * e_y + k_psi * math.sin(e_psi))])


def kanayama_command_rate(error: np.ndarray, reference: UnicycleReference, u: float, r: float,
                          k_x: float, k_y: float, k_psi: float) -> np.ndarray:
    """The commands' rates ``(u_c_dot, r_c_dot)`` (m/s^2, rad/s^2) at the robot's velocity
    ``(u, r)``, through the error's kinematics ``e_x_dot = r e_y - u + v_r cos e_psi``,
    ``e_y_dot = -r e_x + v_r sin e_psi``, ``e_psi_dot = w_r - r``."""
    e_x, e_y, e_psi = error
    v_r, v_dot = reference.v, reference.v_dot
    rate_x = r * e_y - u + v_r * math.cos(e_psi)
    rate_y = -r * e_x + v_r * math.sin(e_psi)
    rate_psi = reference.w - r
    return np.array([
        v_dot * math.cos(e_psi) - v_r * math.sin(e_psi) * rate_psi + k_x * rate_x,
        reference.w_dot + v_dot * (k_y * e_y + k_psi * math.sin(e_psi))
        + v_r * (k_y * rate_y + k_psi * math.cos(e_psi) * rate_psi),
    ])


def error_dynamics(v_r: float, w_r: float, k_x: float, k_y: float, k_psi: float) -> np.ndarray:
    """The closed loop's linearisation about zero error, ``e_dot = A e`` (1/s), at a
    constant reference speed ``v_r`` (m/s) and yaw rate ``w_r`` (rad/s)."""
    return np.array([[-k_x, w_r, 0.0], [-w_r, 0.0, v_r], [0.0, -v_r * k_y, -v_r * k_psi]])


class ReducedTorqueLoop:
    """The inner loop both laws share: computed torque on a differential drive's reduced
    ``(u, r)`` dynamics, ``tau_w = (S^T H^T)^-1 (M (nu_dot_c + k_v (nu_c - nu)) + S^T (n + B S
    nu - c))``, clipped to the wheels' limits. A subclass gives the outer loop,
    :meth:`outer`: the commanded ``nu_c`` and its exact rate.

    Parameters
    ----------
    robot : Robot
        The controller's (nominal) model: mass, inertia, centre of mass, friction.
    layout : WheelLayout or str
        The differential drive's wheels (their spin inertia joins the model).
    reference : Reference
        A feasible reference (tangent heading).
    k_v : float
        The inner velocity loop's rate, 1/s.
    limits : float or (float, float), optional
        Wheel torque limits, N m; default the layout's (none: unlimited).
    """

    def __init__(self, robot: Robot, layout: WheelLayout | str, reference: Reference,
                 k_v: float, limits: float | ArrayLike | None) -> None:
        if not isinstance(robot, Robot):
            raise ConfigError("robot", type(robot).__name__, "a wmrsim.Robot (the controller's "
                              "model)")
        if not isinstance(reference, Reference):
            raise ConfigError("reference", type(reference).__name__, "a wmrsim Reference")
        layout = check_differential_layout(as_layout(preset(layout) if isinstance(layout, str)
                                                     else layout))
        self.layout, self.reference = layout, reference
        self.k_v = positive_number("k_v", k_v, "1/s")
        self.model = with_drive_train(robot, layout)
        select = ALLOWED_VELOCITIES
        self._mass = select.T @ mass_matrix(self.model) @ select
        self._allocation = np.linalg.inv(select.T @ layout.spin_matrix.T)  # (S^T H^T)^-1
        if limits is None:
            self.limits = layout.torque_limits
        else:
            bound = np.broadcast_to(np.asarray(limits, dtype=float), (2,)) \
                if np.ndim(limits) == 0 else limits
            self.limits = finite_vector("limits", bound, 2, "two wheel torque limits (N m)")
            if np.any(self.limits <= 0):
                raise ConfigError("limits", self.limits.tolist(), "positive limits (N m)")

    def check(self, duration: float, samples: int = 2001) -> None:
        """Refuse a reference that moves sideways to its heading anywhere in ``[0,
        duration]`` (s), naming the first such time (of ``samples`` evenly spread)."""
        t = np.linspace(0.0, duration, samples)
        eta, eta_dot, _ = self.reference.sample(t)
        bad = np.flatnonzero(~feasible(*heading_velocity(eta, eta_dot)))
        if bad.size:
            unicycle_reference(self.reference, float(t[bad[0]]))  # raises, naming the time

    def outer(self, t: float, eta: np.ndarray, u: float, r: float
              ) -> tuple[np.ndarray, np.ndarray]:
        """``(nu_c, nu_dot_c)``: the commanded ``(u, r)`` (m/s, rad/s) and its rate at the
        robot's velocity ``(u, r)``."""
        raise NotImplementedError  # pragma: no cover - the laws below give it

    def command(self, t: float, eta: ArrayLike) -> np.ndarray:
        """The outer loop's ``(u_c, r_c)`` (m/s, rad/s) at time ``t`` and pose ``eta``: what
        a run should start from to skip the inner loop's transient."""
        return self.outer(t, np.asarray(eta, dtype=float), 0.0, 0.0)[0]

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        u, r = float(zeta[0]), float(zeta[2])
        wanted, rate = self.outer(t, eta, u, r)
        accel = rate + self.k_v * (wanted - np.array([u, r]))
        body = np.array([u, 0.0, r])
        bias = coriolis_vector(self.model, body) - friction_wrench(self.model, body)
        torques = self._allocation @ (self._mass @ accel + ALLOWED_VELOCITIES.T @ bias)
        return np.clip(torques, -self.limits, self.limits)


class Kanayama(ReducedTorqueLoop):
    """Wheel torques ``tau_w = controller(t, eta, zeta)`` that make a differential drive
    track ``reference``: Kanayama's law outside (the module's docstring),
    :class:`ReducedTorqueLoop` inside.

    Parameters
    ----------
    robot, layout, reference, k_v, limits
        As in :class:`ReducedTorqueLoop`.
    k_x : float
        1/s. ``k_y`` (1/m^2) and ``k_psi`` (1/m) shape the lateral and heading error.
    """

    def __init__(self, robot: Robot, layout: WheelLayout | str, reference: Reference, *,
                 k_x: float = KANAYAMA_GAINS["k_x"], k_y: float = KANAYAMA_GAINS["k_y"],
                 k_psi: float = KANAYAMA_GAINS["k_psi"], k_v: float = KANAYAMA_GAINS["k_v"],
                 limits: float | ArrayLike | None = None) -> None:
        super().__init__(robot, layout, reference, k_v, limits)
        self.gains = tuple(positive_number(name, value, unit) for name, value, unit in (
            ("k_x", k_x, "1/s"), ("k_y", k_y, "1/m^2"), ("k_psi", k_psi, "1/m")))

    def outer(self, t: float, eta: np.ndarray, u: float, r: float
              ) -> tuple[np.ndarray, np.ndarray]:
        k_x, k_y, k_psi = self.gains
        target = unicycle_reference(self.reference, t)
        error = robot_frame_error(target.pose, eta)
        return (kanayama_command(error, target.v, target.w, k_x, k_y, k_psi),
                kanayama_command_rate(error, target, u, r, k_x, k_y, k_psi))


class PointOffset(ReducedTorqueLoop):
    """Feedback linearisation of a point ``P`` a distance ``d`` ahead of B on the body x
    axis: ``p_P_dot = T(psi) (u, r)`` with ``T = [[cos, -d sin], [sin, d cos]]`` (invertible
    for ``d != 0``), so the command ``nu_c = T^-1 (p_Pr_dot + k (p_Pr - p_P))`` makes P's
    error obey ``e_dot = -k e`` exactly, ``p_Pr`` being the reference's own point ``d``
    ahead along its heading; :class:`ReducedTorqueLoop` inside. The heading follows
    (P leads, B trails), not tracked by itself.

    Parameters
    ----------
    robot, layout, reference, k_v, limits
        As in :class:`ReducedTorqueLoop`.
    offset : float
        ``d``, m (> 0: ahead of B).
    k : float
        The position loop's rate, 1/s.
    """

    def __init__(self, robot: Robot, layout: WheelLayout | str, reference: Reference, *,
                 offset: float = 0.2, k: float = 1.0, k_v: float = KANAYAMA_GAINS["k_v"],
                 limits: float | ArrayLike | None = None) -> None:
        super().__init__(robot, layout, reference, k_v, limits)
        self.offset = positive_number("offset", offset, "m")
        self.k = positive_number("k", k, "1/s")

    def point(self, eta: ArrayLike) -> np.ndarray:
        """P's position (m) at the pose ``eta``."""
        eta = np.asarray(eta, dtype=float)
        return eta[..., :2] + self.offset * np.stack([np.cos(eta[..., 2]),
                                                      np.sin(eta[..., 2])], -1)

    def outer(self, t: float, eta: np.ndarray, u: float, r: float
              ) -> tuple[np.ndarray, np.ndarray]:
        d, k = self.offset, self.k
        pose, rate, accel = (values[0] for values in self.reference.sample([t]))
        c_r, s_r = math.cos(pose[2]), math.sin(pose[2])
        along, normal = np.array([c_r, s_r]), np.array([-s_r, c_r])
        target = pose[:2] + d * along                                   # the reference's P
        target_rate = rate[:2] + d * rate[2] * normal
        target_accel = accel[:2] + d * accel[2] * normal - d * rate[2] ** 2 * along
        c, s = math.cos(eta[2]), math.sin(eta[2])
        inverse = np.array([[c, s], [-s / d, c / d]])                   # T^-1
        here = self.point(eta)
        moving = np.array([c * u - d * s * r, s * u + d * c * r])       # T nu
        wish = target_rate + k * (target - here)
        inverse_rate = r * np.array([[-s, c], [-c / d, -s / d]])        # d(T^-1)/dt
        return inverse @ wish, inverse_rate @ wish + inverse @ (
            target_accel + k * (target_rate - moving))
