"""Differential drive: two standard wheels that cannot slide sideways (SPEC, "No lateral slip").

With the axle midpoint at B the constraint is ``v = 0``. Two equivalent
models, which the tests hold to agree:

- ``reduced`` (default): the state is ``(u, r)``; projecting D and n onto the
  allowed velocities ``zeta = S nu``, ``S = [[1, 0], [0, 0], [0, 1]]``::

      S^T D S nu_dot + S^T n(S nu) = S^T (tau + tau_friction)

  which for ``y_bc = 0`` is SPEC's pair
  ``m u_dot - m x_bc r^2 = F_x`` and ``(I_cz + m x_bc^2) r_dot + m x_bc u r = M_z``.
- ``multiplier``: the full 3-DOF equations with the ground's lateral force as a
  Lagrange multiplier, ``D zeta_dot + n = tau + tau_f + A^T lambda``,
  ``A = [0, 1, 0]``, solved as a saddle-point system each evaluation with
  Baumgarte stabilisation ``A zeta_dot = -alpha A zeta``; the drift ``|v|`` is
  reported.

Both report the lateral ground force at B, ``F_lat = (D zeta_dot + n - tau - tau_f)_v``
(``= m (u r + x_bc r_dot - y_bc r^2)`` on the constraint); when ``|F_lat|``
exceeds ``mu m g`` the wheels would skid and the no-slip model no longer holds.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.dynamics import coriolis_vector, friction_wrench, mass_matrix
from wmrsim.errors import ConfigError, SimulationError, WmrsimWarning
from wmrsim.integrators import OdeProblem, check_method
from wmrsim.kinematics import body_to_inertial
from wmrsim.robot import Robot
from wmrsim.simulate import TimeGrid, divergence_error, integrate_problem
from wmrsim.trajectory import Trajectory
from wmrsim.validation import finite_vector, positive_number
from wmrsim.wheels import WheelLayout, torque_law

GRAVITY = 9.81  # m/s^2
FORMS = ("reduced", "multiplier")
_S = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])  # zeta = S (u, r)
_A = np.array([0.0, 1.0, 0.0])  # the no-sideslip constraint A zeta = v = 0

TorqueLaw = Callable[[float, np.ndarray, np.ndarray], ArrayLike]


def check_layout(layout: WheelLayout) -> WheelLayout:
    """Accept two standard wheels driving along body x on an axle through B."""
    wheels = layout.wheels
    if not (len(wheels) == 2 and all(w.kind == "standard" and w.beta == 0.0 and
                                     w.position[0] == 0.0 for w in wheels)
            and wheels[0].position[1] > 0 > wheels[1].position[1]):
        raise ConfigError("layout", layout.name, "a differential drive: two standard wheels "
                          "on an axle through B (x = 0), left (y > 0) first, driving along x")
    return layout


def reduced_acceleration(robot: Robot, u: float, r: float, f_x: float, m_z: float
                         ) -> np.ndarray:
    """``(u_dot, r_dot)`` of the reduced model: ``S^T D S nu_dot = S^T (tau + tau_f - n)``."""
    zeta = np.array([u, 0.0, r])
    rhs = np.array([f_x, 0.0, m_z]) + friction_wrench(robot, zeta) - coriolis_vector(robot, zeta)
    d = mass_matrix(robot)
    return np.linalg.solve(_S.T @ d @ _S, _S.T @ rhs)


def lateral_force(robot: Robot, zeta: ArrayLike, zeta_dot: ArrayLike, tau: ArrayLike
                  ) -> np.ndarray:
    """Lateral ground force at B that keeps ``v = 0`` (N): ``(D zeta_dot + n - tau - tau_f)_v``."""
    zeta = np.asarray(zeta, dtype=float)
    balance = (np.asarray(zeta_dot, dtype=float) @ mass_matrix(robot).T
               + coriolis_vector(robot, zeta) - np.asarray(tau, dtype=float)
               - friction_wrench(robot, zeta))
    return balance[..., 1]


def constrained_acceleration(robot: Robot, zeta: np.ndarray, tau: np.ndarray, alpha: float
                             ) -> tuple[np.ndarray, float]:
    """``zeta_dot`` and the multiplier from the saddle-point system with Baumgarte term."""
    d = mass_matrix(robot)
    kkt = np.zeros((4, 4))
    kkt[:3, :3] = d
    kkt[:3, 3] = -_A
    kkt[3, :3] = _A
    rhs = np.concatenate([tau + friction_wrench(robot, zeta) - coriolis_vector(robot, zeta),
                          [-alpha * (_A @ zeta)]])
    solution = np.linalg.solve(kkt, rhs)
    return solution[:3], float(solution[3])


def simulate_differential(
    robot: Robot,
    layout: WheelLayout,
    torques: ArrayLike | TorqueLaw,
    eta0: ArrayLike = (0.0, 0.0, 0.0),
    velocity0: ArrayLike = (0.0, 0.0),
    *,
    duration: float = 10.0,
    dt: float = 0.01,
    method: str = "rk4",
    output_dt: float | None = None,
    form: str = "reduced",
    mu: float | None = None,
    stop_on_slip: bool = False,
    stabilisation: float = 20.0,
    name: str = "",
) -> Trajectory:
    """Simulate a differential drive from its wheel torques, without lateral slip.

    Parameters
    ----------
    robot : Robot
        Body parameters (any centre-of-mass offset); ``viscous`` acts on u and r.
    layout : WheelLayout
        A differential layout (:func:`wmrsim.wheels.differential`): wheel 1 left.
    torques : array (2,) or callable
        Wheel torques ``[tau_L, tau_R]`` (N m), constant or ``torques(t, eta, zeta)``.
    eta0 : array (3,)
        Initial pose (m, m, rad).
    velocity0 : array (2,)
        Initial ``(u, r)`` (m/s, rad/s); ``v`` starts, and stays, at zero.
    form : {"reduced", "multiplier"}
    mu : float, optional
        Friction coefficient of the tyres; with it, ``|F_lat| > mu m g`` warns
        (or raises :class:`SimulationError` with ``stop_on_slip``).
    stabilisation : float
        Baumgarte rate ``alpha`` of the multiplier form, 1/s.

    Returns
    -------
    Trajectory
        With extras ``F_lat`` (N), ``phidot_L``, ``phidot_R`` (rad/s),
        ``tau_L``, ``tau_R`` (N m), and ``drift`` (``|v|``, m/s) for the
        multiplier form.
    """
    layout = check_layout(layout)
    if form not in FORMS:
        raise ConfigError("form", form, "'reduced' or 'multiplier'")
    method = check_method(method)
    grid = TimeGrid.build(duration, dt, output_dt)
    eta0 = finite_vector("eta0", eta0, 3, "[x m, y m, psi rad]")
    u0, r0 = finite_vector("velocity0", velocity0, 2, "(u m/s, r rad/s)")
    alpha = positive_number("stabilisation", stabilisation, "1/s")
    if mu is not None:
        mu = positive_number("mu", mu, "a friction coefficient")
    h_t = layout.spin_matrix.T
    wheel_torques = torque_law(layout, torques)

    if form == "reduced":
        def rhs(t: float, x: np.ndarray) -> np.ndarray:
            zeta = np.array([x[3], 0.0, x[4]])
            tau = h_t @ wheel_torques(t, x[:3], zeta)
            nu_dot = reduced_acceleration(robot, x[3], x[4], tau[0], tau[2])
            return np.concatenate([body_to_inertial(x[2], zeta), nu_dot])

        problem = OdeProblem(rhs, 3, lambda x: body_to_inertial(x[2], [x[3], 0.0, x[4]]))
        x0 = np.concatenate([eta0, [u0, r0]])
    else:
        def rhs(t: float, x: np.ndarray) -> np.ndarray:
            tau = h_t @ wheel_torques(t, x[:3], x[3:])
            zeta_dot, _ = constrained_acceleration(robot, x[3:], tau, alpha)
            return np.concatenate([body_to_inertial(x[2], x[3:]), zeta_dot])

        problem = OdeProblem(rhs, 3, lambda x: body_to_inertial(x[2], x[3:]))
        x0 = np.concatenate([eta0, [u0, 0.0, r0]])
    times, states, failure, message = integrate_problem(problem, method, x0, grid, False,
                                                        1e-10, 1e-12)
    trajectory = _assemble(robot, layout, wheel_torques, form, times, states, alpha,
                           method=method, name=name, message=f"{form} model, {message}")
    if failure is not None:
        raise divergence_error(failure, "reduced" if form == "reduced" else "body", trajectory)
    if mu is not None:
        note = _check_slip(trajectory, robot, mu, stop_on_slip)
        if note is not None:
            trajectory = replace(trajectory, warnings=(*trajectory.warnings, note))
    return trajectory


def _assemble(robot: Robot, layout: WheelLayout, wheel_torques: Callable, form: str,
              times: np.ndarray, states: np.ndarray, alpha: float, **meta: object) -> Trajectory:
    """Body velocities, wrenches, accelerations and wheel signals at the stored states."""
    eta = states[:, :3]
    if form == "reduced":
        zeta = np.column_stack([states[:, 3], np.zeros(len(times)), states[:, 4]])
    else:
        zeta = states[:, 3:]
    tau_w = np.array([wheel_torques(t, e, z) for t, e, z in zip(times, eta, zeta, strict=True)])
    tau_w = tau_w.reshape(len(times), 2)
    tau = layout.wrench(tau_w)
    if form == "reduced":
        nu_dot = np.array([reduced_acceleration(robot, z[0], z[2], f[0], f[2])
                           for z, f in zip(zeta, tau, strict=True)]).reshape(len(times), 2)
        zeta_dot = nu_dot @ _S.T
    else:
        zeta_dot = np.array([constrained_acceleration(robot, z, f, alpha)[0]
                             for z, f in zip(zeta, tau, strict=True)]).reshape(len(times), 3)
    spins = layout.spin_rates(zeta)
    extra = {"F_lat": lateral_force(robot, zeta, zeta_dot, tau), "phidot_L": spins[:, 0],
             "phidot_R": spins[:, 1], "tau_L": tau_w[:, 0], "tau_R": tau_w[:, 1]}
    if form == "multiplier":
        extra["drift"] = np.abs(zeta[:, 1])
    return Trajectory(times, eta, zeta, zeta_dot, tau, robot=robot, extra=extra, **meta)


def _check_slip(trajectory: Trajectory, robot: Robot, mu: float, stop: bool) -> str | None:
    """Warn (and return the text) or raise when ``|F_lat| > mu m g``; None when it holds."""
    grip = mu * robot.mass * GRAVITY
    over = np.flatnonzero(np.abs(trajectory.extra["F_lat"]) > grip)
    if over.size == 0:
        return None
    first = over[0]
    text = (f"no-slip assumption broken at t = {trajectory.t[first]:.4g} s: the lateral force "
            f"{trajectory.extra['F_lat'][first]:.4g} N exceeds mu m g = {grip:.4g} N; the wheels "
            "would skid (slow down, turn wider, or model skidding)")
    if stop:
        raise SimulationError(text, time=float(trajectory.t[first]), step=int(first),
                              component="F_lat", trajectory=trajectory)
    warnings.warn(text, WmrsimWarning, stacklevel=3)
    return text
