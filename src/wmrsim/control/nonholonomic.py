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
from wmrsim.physics import equations
from wmrsim.physics.differential import ALLOWED_VELOCITIES, check_differential_layout
from wmrsim.physics.drivetrain import with_drive_train
from wmrsim.physics.dynamics import coriolis_vector, friction_wrench, mass_matrix
from wmrsim.physics.kinematics import wrap_angle
from wmrsim.physics.robot import Robot
from wmrsim.physics.skid_steer import (
    SkidFriction,
    check_skid_steer_layout,
    kernel_tyres,
    wheel_loads,
)
from wmrsim.physics.wheels import WheelLayout, as_layout, preset
from wmrsim.validation import finite_vector, floats, positive_number

#: The gains' defaults: k_x (1/s), k_y (1/m^2), k_psi (1/m), k_v (1/s).
KANAYAMA_GAINS = {"k_x": 2.0, "k_y": 4.0, "k_psi": 4.0, "k_v": 10.0}
#: The largest gain any law takes (in its own unit): beyond it the torques overflow.
MAX_GAIN = 1e6
#: The largest point offset (m) and least speed (m/s) of the point-offset and linearising laws.
MAX_OFFSET, MAX_MIN_SPEED = 10.0, 10.0


def gain(name: str, value: float, unit: str, high: float = MAX_GAIN) -> float:
    """A positive gain up to ``high``, or an error naming it."""
    number = positive_number(name, value, unit)
    if number > high:
        raise ConfigError(name, number, f"a positive number up to {high:g} {unit}")
    return number


#: The point-offset law's defaults: offset d (m), k (1/s), k_v (1/s).
POINT_OFFSET_GAINS = {"offset": 0.2, "k": 1.0, "k_v": 10.0}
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


def check_feasible(reference: Reference, times: np.ndarray, eta: np.ndarray | None = None,
                   eta_dot: np.ndarray | None = None) -> None:
    """Refuse a reference that moves sideways to its heading at any of ``times`` (s),
    naming the first such time; ``eta``, ``eta_dot`` its samples there when at hand."""
    if eta is None or eta_dot is None:
        eta, eta_dot, _ = reference.sample(times)
    bad = np.flatnonzero(~feasible(*heading_velocity(eta, eta_dot)))
    if bad.size:
        unicycle_reference(reference, float(times[bad[0]]))  # raises, naming the time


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
                          "a feasible reference for a robot that cannot move sideways at will "
                          "(a differential drive, a skid-steer): heading: tangent "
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


def _drive_layout(layout: WheelLayout | str) -> tuple[WheelLayout, bool]:
    """The layout and whether it is a skid-steer's; else an error naming ``layout``."""
    layout = as_layout(preset(layout) if isinstance(layout, str) else layout)
    try:
        return check_differential_layout(layout), False
    except ConfigError:
        pass
    try:
        return check_skid_steer_layout(layout), True
    except ConfigError:
        raise ConfigError("layout", layout.name, "a differential layout (two wheels on an "
                          "axle through B) or a skid-steer one (four wheels at the corners): "
                          "the robots that cannot move sideways at will") from None


class ReducedTorqueLoop:
    """The inner loop every law here shares: computed torque on the robot's ``(u, r)``
    dynamics, clipped to the wheels' limits. A subclass gives the outer loop,
    :meth:`outer`: the commanded ``nu_c`` and its exact rate.

    - A differential drive: the reduced dynamics, ``tau_w = (S^T H^T)^-1 (M nu_dot* + S^T
      (n + B S nu - c))`` with ``nu_dot* = nu_dot_c + k_v (nu_c - nu)``.
    - A skid-steer: the full 3-DOF dynamics with the tyres' friction ``f_t(zeta)``
      (:func:`~wmrsim.physics.equations.tyre_wrench`): its sideways acceleration is what
      the lateral equation leaves, ``v_dot = -(D_vu u_dot* + D_vr r_dot* + g_v) / D_vv``
      with ``g = n + B zeta - f_t``, and the least-norm torques ``pinv(H^T)`` give the
      wrench ``D zeta_dot + g`` (whose sideways part is then zero). The outer laws see
      only ``(u, r)``: the tyres' sideways slip is a disturbance to them.

    Parameters
    ----------
    robot : Robot
        The controller's (nominal) model: mass, inertia, centre of mass, friction.
    layout : WheelLayout or str
        A differential or skid-steer drive's wheels (their spin inertia joins the model).
    reference : Reference
        A feasible reference (tangent heading).
    k_v : float
        The inner velocity loop's rate, 1/s.
    limits : float or sequence, optional
        Wheel torque limits, N m, one for all or one per wheel; default the layout's
        (none: unlimited).
    friction : SkidFriction, optional
        A skid-steer's tyres as the controller models them (default ``SkidFriction()``).
    """

    def __init__(self, robot: Robot, layout: WheelLayout | str, reference: Reference,
                 k_v: float, limits: float | ArrayLike | None,
                 friction: SkidFriction | None = None) -> None:
        if not isinstance(robot, Robot):
            raise ConfigError("robot", type(robot).__name__, "a wmrsim.Robot (the controller's "
                              "model)")
        if not isinstance(reference, Reference):
            raise ConfigError("reference", type(reference).__name__, "a wmrsim Reference")
        layout, skid = _drive_layout(layout)
        if friction is not None and not isinstance(friction, SkidFriction):
            raise ConfigError("friction", type(friction).__name__, "a wmrsim.SkidFriction")
        if friction is not None and not skid:
            raise ConfigError("friction", friction, "no tyre friction: a differential drive "
                              "here rolls without sliding")
        self.layout, self.reference = layout, reference
        self.k_v = gain("k_v", k_v, "1/s")
        self.model = with_drive_train(robot, layout)
        self.friction = (SkidFriction() if friction is None else friction) if skid else None
        count = len(layout)
        if skid:
            self._tyres = kernel_tyres(layout, wheel_loads(robot, layout), self.friction)
            self._allocation = np.linalg.pinv(layout.spin_matrix.T)  # pinv(H^T)
        else:
            select = ALLOWED_VELOCITIES
            self._mass = select.T @ mass_matrix(self.model) @ select
            self._allocation = np.linalg.inv(select.T @ layout.spin_matrix.T)  # (S^T H^T)^-1
        expected = f"{count} wheel torque limits (N m), or one for all"
        if limits is None:
            self.limits = layout.torque_limits
        else:
            if isinstance(limits, bool | str | bytes) or (
                    np.ndim(limits) == 1 and any(isinstance(v, bool) for v in limits)):
                raise ConfigError("limits", limits, expected)
            array = floats("limits", limits, expected)
            bound = np.broadcast_to(array, (count,)) if array.ndim == 0 else array
            self.limits = finite_vector("limits", bound, count, "wheel torque limits (N m)")
            if np.any(self.limits <= 0):
                raise ConfigError("limits", self.limits.tolist(), "positive limits (N m)")

    def check(self, duration: float, samples: int = 2001) -> None:
        """Refuse a reference that moves sideways to its heading anywhere in ``[0,
        duration]`` (s), naming the first such time (of ``samples`` evenly spread)."""
        check_feasible(self.reference,
                       np.linspace(0.0, positive_number("duration", duration, "s"), samples))

    def outer(self, t: float, eta: np.ndarray, u: float, r: float, v: float = 0.0
              ) -> tuple[np.ndarray, np.ndarray]:
        """``(nu_c, nu_dot_c)``: the commanded ``(u, r)`` (m/s, rad/s) and its rate at the
        robot's velocity ``(u, v, r)`` (``v``, a skid-steer's sideways slip, m/s)."""
        raise NotImplementedError  # pragma: no cover - the laws below give it

    def command(self, t: float, eta: ArrayLike) -> np.ndarray:
        """The outer loop's ``(u_c, r_c)`` (m/s, rad/s) at time ``t`` and pose ``eta``: what
        a run should start from to skip the inner loop's transient."""
        return self.outer(t, np.asarray(eta, dtype=float), 0.0, 0.0)[0]

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        u, r = float(zeta[0]), float(zeta[2])
        wanted, rate = self.outer(t, eta, u, r, float(zeta[1]))
        accel = rate + self.k_v * (wanted - np.array([u, r]))
        return np.clip(self.torques(accel, zeta), -self.limits, self.limits)

    def torques(self, accel: np.ndarray, zeta: ArrayLike) -> np.ndarray:
        """The wheel torques (N m, unclipped) that give the accelerations ``accel = (u_dot,
        r_dot)`` (m/s^2, rad/s^2) at the body velocity ``zeta`` with the controller's model."""
        if self.friction is None:
            body = np.array([float(zeta[0]), 0.0, float(zeta[2])])
            bias = coriolis_vector(self.model, body) - friction_wrench(self.model, body)
            return self._allocation @ (self._mass @ accel + ALLOWED_VELOCITIES.T @ bias)
        body = np.asarray(zeta, dtype=float)
        bias = coriolis_vector(self.model, body) - friction_wrench(self.model, body) \
            - np.array(equations.tyre_wrench(self._tyres, *body))
        d = mass_matrix(self.model)
        v_dot = -(d[1, 0] * accel[0] + d[1, 2] * accel[1] + bias[1]) / d[1, 1]
        return self._allocation @ (d @ np.array([accel[0], v_dot, accel[1]]) + bias)


class Kanayama(ReducedTorqueLoop):
    """Wheel torques ``tau_w = controller(t, eta, zeta)`` that make a differential drive
    (or a skid-steer) track ``reference``: Kanayama's law outside (the module's
    docstring), :class:`ReducedTorqueLoop` inside.

    Parameters
    ----------
    robot, layout, reference, k_v, limits, friction
        As in :class:`ReducedTorqueLoop`.
    k_x : float
        1/s. ``k_y`` (1/m^2) and ``k_psi`` (1/m) shape the lateral and heading error.
    """

    def __init__(self, robot: Robot, layout: WheelLayout | str, reference: Reference, *,
                 k_x: float = KANAYAMA_GAINS["k_x"], k_y: float = KANAYAMA_GAINS["k_y"],
                 k_psi: float = KANAYAMA_GAINS["k_psi"], k_v: float = KANAYAMA_GAINS["k_v"],
                 limits: float | ArrayLike | None = None,
                 friction: SkidFriction | None = None) -> None:
        super().__init__(robot, layout, reference, k_v, limits, friction)
        self.gains = tuple(gain(name, value, unit) for name, value, unit in (
            ("k_x", k_x, "1/s"), ("k_y", k_y, "1/m^2"), ("k_psi", k_psi, "1/m")))

    def law(self, t: float, eta: np.ndarray, u: float, r: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(e, nu_c, nu_dot_c)``: the pose error in the robot's axes, Kanayama's command
        and its rate at the robot's velocity ``(u, r)``."""
        k_x, k_y, k_psi = self.gains
        target = unicycle_reference(self.reference, t)
        error = robot_frame_error(target.pose, eta)
        return (error, kanayama_command(error, target.v, target.w, k_x, k_y, k_psi),
                kanayama_command_rate(error, target, u, r, k_x, k_y, k_psi))

    def outer(self, t: float, eta: np.ndarray, u: float, r: float, v: float = 0.0
              ) -> tuple[np.ndarray, np.ndarray]:
        return self.law(t, eta, u, r)[1:]  # a skid-steer's slip v: a disturbance here


class Backstepping(Kanayama):
    """Kanayama's kinematic law backstepped into the dynamics (Fierro and Lewis, 1997).

    With the velocity error ``eps = nu_c - nu`` and Lyapunov's function
    ``V = (e_x^2 + e_y^2) / 2 + (1 - cos e_psi) / k_y + |eps|^2 / 2`` (:meth:`lyapunov`),
    the inner loop asks for ``nu_dot* = nu_dot_c + k_v eps + (e_x, sin(e_psi) / k_y)``:
    the last term cancels the cross terms ``e_x eps_u + sin(e_psi) eps_r / k_y`` that the
    velocity error leaves in the kinematic part's derivative, so with an exact model

        V_dot = -k_x e_x^2 - (v_r k_psi / k_y) sin^2 e_psi - k_v |eps|^2 <= 0

    for a reference moving forward (``v_r >= 0``): :meth:`lyapunov_rate`. Kanayama's
    cascade (:class:`Kanayama`) leaves those terms in; here the robot may start far
    from the commanded velocity. Parameters as :class:`Kanayama` (``k_v`` is Fierro and
    Lewis's ``K_4``).
    """

    def outer(self, t: float, eta: np.ndarray, u: float, r: float, v: float = 0.0
              ) -> tuple[np.ndarray, np.ndarray]:
        error, wanted, rate = self.law(t, eta, u, r)
        return wanted, rate + np.array([error[0], math.sin(error[2]) / self.gains[1]])

    def lyapunov(self, t: float, eta: ArrayLike, zeta: ArrayLike) -> float:
        """``V`` at time ``t`` (s) and state ``(eta, zeta)``: m^2 (with k_y in 1/m^2)."""
        eta, zeta = np.asarray(eta, dtype=float), np.asarray(zeta, dtype=float)
        error, wanted, _ = self.law(t, eta, float(zeta[0]), float(zeta[2]))
        slip = wanted - zeta[[0, 2]]
        return float(0.5 * (error[0] ** 2 + error[1] ** 2)
                     + (1.0 - math.cos(error[2])) / self.gains[1] + 0.5 * slip @ slip)

    def lyapunov_rate(self, t: float, eta: ArrayLike, zeta: ArrayLike) -> float:
        """``V_dot`` the analysis predicts with an exact, unsaturated model (m^2/s)."""
        eta, zeta = np.asarray(eta, dtype=float), np.asarray(zeta, dtype=float)
        error, wanted, _ = self.law(t, eta, float(zeta[0]), float(zeta[2]))
        k_x, k_y, k_psi = self.gains
        slip = wanted - zeta[[0, 2]]
        v_r = unicycle_reference(self.reference, t).v
        return float(-k_x * error[0] ** 2 - v_r * k_psi / k_y * math.sin(error[2]) ** 2
                     - self.k_v * slip @ slip)


class PointOffset(ReducedTorqueLoop):
    """Feedback linearisation of a point ``P`` a distance ``d`` ahead of B on the body x
    axis: ``p_P_dot = T(psi) (u, r)`` with ``T = [[cos, -d sin], [sin, d cos]]`` (invertible
    for ``d != 0``), so the command ``nu_c = T^-1 (p_Pr_dot + k (p_Pr - p_P))`` makes P's
    error obey ``e_dot = -k e`` exactly, ``p_Pr`` being the reference's own point ``d``
    ahead along its heading; :class:`ReducedTorqueLoop` inside. The heading follows
    (P leads, B trails), not tracked by itself. A skid-steer's measured sideways slip
    ``v`` moves P by ``v (-sin psi, cos psi)``; the command takes it out (its rate is
    taken as zero), so P still tracks where B, skidding, cannot.

    Parameters
    ----------
    robot, layout, reference, k_v, limits, friction
        As in :class:`ReducedTorqueLoop`.
    offset : float
        ``d``, m (> 0: ahead of B).
    k : float
        The position loop's rate, 1/s.
    """

    def __init__(self, robot: Robot, layout: WheelLayout | str, reference: Reference, *,
                 offset: float = POINT_OFFSET_GAINS["offset"], k: float = POINT_OFFSET_GAINS["k"],
                 k_v: float = POINT_OFFSET_GAINS["k_v"],
                 limits: float | ArrayLike | None = None,
                 friction: SkidFriction | None = None) -> None:
        super().__init__(robot, layout, reference, k_v, limits, friction)
        self.offset = gain("offset", offset, "m", MAX_OFFSET)
        self.k = gain("k", k, "1/s")

    def point(self, eta: ArrayLike) -> np.ndarray:
        """P's position (m) at the pose ``eta``."""
        eta = np.asarray(eta, dtype=float)
        return eta[..., :2] + self.offset * np.stack([np.cos(eta[..., 2]),
                                                      np.sin(eta[..., 2])], -1)

    def outer(self, t: float, eta: np.ndarray, u: float, r: float, v: float = 0.0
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
        side = v * np.array([-s, c])        # a skid-steer's slip moves P too: taken out
        moving = np.array([c * u - d * s * r, s * u + d * c * r]) + side  # p_P_dot
        wish = target_rate + k * (target - here) - side
        inverse_rate = r * np.array([[-s, c], [-c / d, -s / d]])        # d(T^-1)/dt
        return inverse @ wish, inverse_rate @ wish + inverse @ (
            target_accel + k * (target_rate - moving))


#: The feedback linearisation's defaults: k_p (1/s^2), k_d (1/s) (a double pole at -2 /s),
#: k_v (1/s), and the speed below which the yaw command stops dividing by u (m/s).
LINEARISATION_GAINS = {"k_p": 4.0, "k_d": 4.0, "k_v": 10.0, "min_speed": 0.05}


class FeedbackLinearisation(ReducedTorqueLoop):
    """Dynamic feedback linearisation of the axle's midpoint (Oriolo, De Luca and
    Vendittelli, 2002), with the robot's own forward speed as the compensator state.

    B's position ``p`` moves as ``p_dot = u (cos psi, sin psi)``, so
    ``p_ddot = R(psi) (u_dot, u r)``: with ``u_dot`` and ``r`` as inputs the map is
    invertible for ``u != 0``. The law asks for ``p_ddot = a`` with

        a = p_ddot_r + k_d (p_dot_r - p_dot) + k_p (p_r - p),
        u_dot_c = a . (cos psi, sin psi),   r_c = a . (-sin psi, cos psi) / u

    (the feedback is dynamic: ``u`` integrates ``u_dot_c``), and
    :class:`ReducedTorqueLoop` delivers ``u_dot_c`` exactly and drives ``r`` to ``r_c``
    (``r_dot* = r_dot_c + k_v (r_c - r)``, ``r_dot_c`` the exact rate through the
    reference's jerk). With an exact model and ``r = r_c`` at the start, each axis of
    the position error obeys ``e_ddot + k_d e_dot + k_p e = 0`` exactly; the heading
    follows the path. The law is singular at rest: below ``min_speed`` (m/s) the yaw
    command divides by ``min_speed`` instead. Only the reference's position is tracked.
    A skid-steer's measured sideways slip ``v`` enters B's velocity (``p_dot = u t +
    v n``, ``u_dot_c`` gains ``v r``); its rate is taken as zero.

    Parameters
    ----------
    robot, layout, reference, k_v, limits, friction
        As in :class:`ReducedTorqueLoop`.
    k_p : float
        1/s^2. ``k_d``: 1/s.
    min_speed : float
        m/s, > 0.
    """

    def __init__(self, robot: Robot, layout: WheelLayout | str, reference: Reference, *,
                 k_p: float = LINEARISATION_GAINS["k_p"], k_d: float = LINEARISATION_GAINS["k_d"],
                 k_v: float = LINEARISATION_GAINS["k_v"],
                 min_speed: float = LINEARISATION_GAINS["min_speed"],
                 limits: float | ArrayLike | None = None,
                 friction: SkidFriction | None = None) -> None:
        super().__init__(robot, layout, reference, k_v, limits, friction)
        self.k_p = gain("k_p", k_p, "1/s^2")
        self.k_d = gain("k_d", k_d, "1/s")
        self.min_speed = gain("min_speed", min_speed, "m/s", MAX_MIN_SPEED)

    def error_dynamics(self) -> np.ndarray:
        """Each axis' closed loop ``d/dt (e, e_dot) = A (e, e_dot)`` (1/s)."""
        return np.array([[0.0, 1.0], [-self.k_p, -self.k_d]])

    def command(self, t: float, eta: ArrayLike) -> np.ndarray:
        """A start's ``(u, r_c)``: the reference's speed (m/s) and the yaw rate (rad/s) the
        law then commands, so the run starts without the inner loop's transient."""
        eta = np.asarray(eta, dtype=float)
        speed = float(np.hypot(*self.reference.path.derivatives(np.array([float(t)]))[1][0]))
        return self.outer(t, eta, speed, 0.0)[0]

    def outer(self, t: float, eta: np.ndarray, u: float, r: float, v: float = 0.0
              ) -> tuple[np.ndarray, np.ndarray]:
        k_p, k_d = self.k_p, self.k_d
        p_r, v_r, a_r, j_r = (values[0] for values in self.reference.path.derivatives(
            np.array([float(t)])))
        c, s = math.cos(eta[2]), math.sin(eta[2])
        along, normal = np.array([c, s]), np.array([-s, c])
        p_dot = u * along + v * normal      # a skid-steer's slip v moves B too
        wish = a_r + k_d * (v_r - p_dot) + k_p * (p_r - eta[:2])           # a
        slow = abs(u) < self.min_speed
        speed = math.copysign(self.min_speed, u if u != 0.0 else 1.0) if slow else u
        u_dot = float(wish @ along) + v * r
        yaw = float(wish @ normal) / speed
        # the rates: u_dot = u_dot_c (exact model), psi_dot = r (the robot's own), v_dot 0
        p_ddot = (u_dot - v * r) * along + u * r * normal
        wish_dot = j_r + k_d * (a_r - p_ddot) + k_p * (v_r - p_dot)
        speed_dot = 0.0 if slow else u_dot
        yaw_dot = (float(wish_dot @ normal) - r * float(wish @ along)) / speed \
            - yaw * speed_dot / speed
        # u's command is u itself with rate u_dot_c: the inner loop then asks u_dot_c exactly
        return np.array([u, yaw]), np.array([u_dot, yaw_dot])
