"""Equations of motion of a planar rigid body with an offset centre of mass.

Body frame (SPEC, lecture eq. 2)::

    D zeta_dot + n(zeta) = tau + tau_friction

    D = [[ m,       0,       -m y_bc                   ],
         [ 0,       m,        m x_bc                   ],
         [-m y_bc,  m x_bc,   I_cz + m (x_bc^2 + y_bc^2)]]
    n(zeta) = [-m r (v + x_bc r), m r (u - y_bc r), m r (x_bc u + y_bc v)]
    tau_friction = -B zeta - c tanh(zeta / eps),  B = diag(b_u, b_v, b_r)

(the Coulomb levels ``c = (c_u, c_v, c_r)`` in N, N, N m with a smooth sign of
width ``eps``; zero unless the robot has them).

Inertial frame, with ``zeta = J^T eta_dot``::

    D_eta(psi) eta_ddot + n_eta(eta, eta_dot) = tau_eta
    D_eta = J D J^T,   n_eta = J (n(zeta) - D J^T J_dot zeta),   tau_eta = J tau

Units: zeta = [u, v, r] in m/s, m/s, rad/s; tau = [F_x, F_y, M_z] in N, N,
N m at B in body axes. All functions are pure and accept one state (shape
``(3,)``) or a stack (shape ``(N, 3)``) unless stated otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError, Text
from wmrsim.physics import equations
from wmrsim.physics.kinematics import body_to_inertial, inertial_to_body, rotation, transport_rate
from wmrsim.physics.robot import Robot
from wmrsim.validation import finite_vector, three_vectors


def _robot(robot: Robot) -> Robot:
    if not isinstance(robot, Robot):
        raise ConfigError("robot", robot, "a wmrsim.Robot")
    return robot


def mass_matrix(robot: Robot) -> np.ndarray:
    """Return the constant, symmetric positive definite mass matrix ``D`` (3, 3).

    ``det D = m^2 I_cz`` for the body alone; a robot with a drive train adds
    its spinning wheels' ``H^T diag(J) H`` (``robot.drive_inertia``). Units: kg in
    the translational block, kg m in the coupling terms, kg m^2 in the yaw entry.
    The array is read-only.
    """
    return _mass_matrix(_robot(robot))


@lru_cache(maxsize=256)
def _mass_matrix(robot: Robot) -> np.ndarray:
    d = np.array(equations.mass_matrix_rows(robot.mass, robot.inertia, robot.x_bc, robot.y_bc))
    if robot.drive_inertia is not None:  # the spinning wheels and rotors: H^T diag(J) H
        d = d + np.array(robot.drive_inertia)
    d.setflags(write=False)
    return d


@lru_cache(maxsize=256)
def inverse_mass_matrix(robot: Robot) -> np.ndarray:
    """Return ``D^-1`` (read-only), computed once per robot.

    In closed form for the body alone; with a drive train
    (``robot.drive_inertia``) the inverse of ``D + H^T diag(J) H``.
    """
    if robot.drive_inertia is not None:
        d_inv = np.linalg.inv(_mass_matrix(robot))
    else:
        d_inv = np.array(equations.inverse_mass_matrix_rows(robot.mass, robot.inertia,
                                                            robot.x_bc, robot.y_bc))
    d_inv.setflags(write=False)
    return d_inv


def parameter_vector(robot: Robot) -> np.ndarray:
    """``p = [m, x_bc, y_bc, b_u, b_v, b_r, D^-1 (row-major)]``, read-only.

    The layout :mod:`wmrsim.physics.equations` and the compiled kernels expect.
    """
    return _parameter_vector(_robot(robot))


@lru_cache(maxsize=256)
def _parameter_vector(robot: Robot) -> np.ndarray:
    p = parameter_rows(np.array([robot.mass]), np.array([robot.com]),
                       np.array([robot.viscous]), inverse_mass_matrix(robot)[None])[0]
    p.setflags(write=False)
    return p


def parameter_rows(mass: np.ndarray, com: np.ndarray, viscous: np.ndarray,
                   inverse_mass: np.ndarray) -> np.ndarray:
    """Parameter vectors of N robots (N, 15), the layout of :func:`parameter_vector`.

    ``mass`` (N,) kg, ``com`` (N, 2) m, ``viscous`` (N, 3), ``inverse_mass``
    (N, 3, 3) the ``D^-1`` of each robot.
    """
    return np.column_stack([mass, com, viscous, inverse_mass.reshape(len(mass), 9)])


def _components(path: str, vectors: ArrayLike, what: str
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    vectors = three_vectors(path, vectors, what)
    return vectors[..., 0], vectors[..., 1], vectors[..., 2]


_ETA = "poses [x m, y m, psi rad]"
_ZETA = "body velocities [u m/s, v m/s, r rad/s]"
_TAU = "wrenches [F_x N, F_y N, M_z N m]"


def coriolis_vector(robot: Robot, zeta: ArrayLike) -> np.ndarray:
    """Coriolis and centripetal vector ``n(zeta)`` (N, N, N m).

    ``n = [-m r (v + x_bc r), m r (u - y_bc r), m r (x_bc u + y_bc v)]``;
    it does no work: ``zeta . n(zeta) = 0``.
    """
    robot = _robot(robot)
    return np.stack(equations.coriolis(robot.mass, robot.x_bc, robot.y_bc,
                                       *_components("zeta", zeta, _ZETA)), -1)


def friction_wrench(robot: Robot, zeta: ArrayLike) -> np.ndarray:
    """Friction at B, body axes (N, N, N m): viscous ``-B zeta`` plus the smooth Coulomb
    term ``-c tanh(zeta / eps)`` (:func:`coulomb_wrench`)."""
    robot = _robot(robot)
    zeta = three_vectors("zeta", zeta, _ZETA)
    viscous = -zeta * np.asarray(robot.viscous)
    return viscous + coulomb_wrench(robot, zeta) if robot.has_coulomb else viscous


def coulomb_wrench(robot: Robot, zeta: ArrayLike) -> np.ndarray:
    """Smooth Coulomb friction ``-c tanh(zeta / eps)`` at B (N, N, N m), ``c`` the robot's
    ``coulomb`` levels and ``eps`` its ``smoothing`` (m/s; rad/s for r)."""
    robot = _robot(robot)
    c = robot.coulomb
    return np.stack(equations.coulomb_friction(c[0], c[1], c[2], 1.0 / robot.smoothing,
                                               *_components("zeta", zeta, _ZETA)), -1)


def coulomb_jacobian(robot: Robot, zeta: ArrayLike) -> np.ndarray:
    """``d(c tanh(zeta / eps))/d zeta = diag(c / eps / cosh^2(zeta / eps))`` (3 x 3): the
    Coulomb term's share of the friction's derivative (minus the Jacobian of
    :func:`coulomb_wrench`)."""
    robot = _robot(robot)
    zeta = finite_vector("zeta", zeta, 3, _ZETA)
    return np.diag(np.asarray(robot.coulomb) / robot.smoothing
                   / np.cosh(np.minimum(np.abs(zeta) / robot.smoothing, 350.0)) ** 2)


def forward_dynamics(robot: Robot, zeta: ArrayLike, tau: ArrayLike) -> np.ndarray:
    """Body acceleration ``zeta_dot = D^-1 (tau - n(zeta) - B zeta)``.

    Parameters
    ----------
    robot : Robot
    zeta : array (3,) or (N, 3)
        Body velocity ``[u, v, r]`` (m/s, m/s, rad/s).
    tau : array (3,) or (N, 3)
        Applied wrench ``[F_x, F_y, M_z]`` at B, body axes (N, N, N m).

    Returns
    -------
    ndarray
        ``[u_dot, v_dot, r_dot]`` (m/s^2, m/s^2, rad/s^2).
    """
    u, v, r = _components("zeta", zeta, _ZETA)
    f_x, f_y, m_z = _components("tau", tau, _TAU)
    if np.shape(u) != np.shape(f_x) and np.ndim(u) and np.ndim(f_x):
        raise ConfigError("tau", Text(f"{np.size(f_x)} wrenches"),
                          f"one wrench, or one per velocity ({np.size(u)})")
    p = parameter_vector(robot)
    if _robot(robot).has_coulomb:  # (the parameter vector holds the viscous terms only)
        c_u, c_v, c_r = coulomb_wrench(robot, np.stack(np.broadcast_arrays(u, v, r), -1)).T
        f_x, f_y, m_z = f_x + c_u, f_y + c_v, m_z + c_r
    return np.stack(equations.body_acceleration(p, u, v, r, f_x, f_y, m_z), -1)


def inverse_dynamics(robot: Robot, zeta: ArrayLike, zeta_dot: ArrayLike) -> np.ndarray:
    """Wrench that produces ``zeta_dot`` at ``zeta``: ``tau = D zeta_dot + n(zeta) + B zeta``.

    The friction term is added with the sign that cancels the model's
    friction. Units as in :func:`forward_dynamics`.
    """
    zeta_dot = three_vectors("zeta_dot", zeta_dot, "body accelerations (m/s^2, m/s^2, rad/s^2)")
    return (
        zeta_dot @ mass_matrix(robot).T
        + coriolis_vector(robot, zeta)
        - friction_wrench(robot, zeta)
    )


def inertial_wrench(psi: ArrayLike, tau: ArrayLike) -> np.ndarray:
    """Body wrench to inertial axes: ``tau_eta = J(psi) tau`` (N, N, N m)."""
    return body_to_inertial(psi, tau)


def body_wrench(psi: ArrayLike, tau_eta: ArrayLike) -> np.ndarray:
    """Inertial wrench to body axes: ``tau = J(psi)^T tau_eta`` (N, N, N m)."""
    return inertial_to_body(psi, tau_eta)


def inertial_mass_matrix(robot: Robot, psi: ArrayLike) -> np.ndarray:
    """``D_eta(psi) = J D J^T``, symmetric positive definite, (3, 3) or (N, 3, 3)."""
    j = rotation(psi)
    return j @ mass_matrix(robot) @ np.swapaxes(j, -1, -2)


def inertial_bias(robot: Robot, eta: ArrayLike, eta_dot: ArrayLike) -> np.ndarray:
    """``n_eta = J (n(zeta) - D J^T J_dot zeta)`` with ``zeta = J^T eta_dot`` (N, N, N m)."""
    psi = three_vectors("eta", eta, _ETA)[..., 2]
    zeta = inertial_to_body(psi, eta_dot)
    body = coriolis_vector(robot, zeta) - transport_rate(zeta) @ mass_matrix(robot).T
    return body_to_inertial(psi, body)


def inertial_forward_dynamics(
    robot: Robot, eta: ArrayLike, eta_dot: ArrayLike, tau_eta: ArrayLike
) -> np.ndarray:
    """Inertial acceleration from ``D_eta eta_ddot = tau_eta - n_eta + J tau_friction``.

    Solves the inertial-frame equations directly (an independent path from
    :func:`forward_dynamics`). Returns ``[x_ddot, y_ddot, psi_ddot]``
    (m/s^2, m/s^2, rad/s^2).
    """
    psi = three_vectors("eta", eta, _ETA)[..., 2]
    friction = inertial_wrench(psi, friction_wrench(robot, inertial_to_body(psi, eta_dot)))
    rhs = three_vectors("tau_eta", tau_eta, _TAU) - inertial_bias(robot, eta, eta_dot) + friction
    return np.linalg.solve(inertial_mass_matrix(robot, psi), rhs[..., None])[..., 0]


def inertial_inverse_dynamics(
    robot: Robot, eta: ArrayLike, eta_dot: ArrayLike, eta_ddot: ArrayLike
) -> np.ndarray:
    """Inertial wrench ``tau_eta = D_eta eta_ddot + n_eta - J tau_friction`` (N, N, N m)."""
    psi = three_vectors("eta", eta, _ETA)[..., 2]
    friction = inertial_wrench(psi, friction_wrench(robot, inertial_to_body(psi, eta_dot)))
    d_eta = inertial_mass_matrix(robot, psi)
    eta_ddot = three_vectors("eta_ddot", eta_ddot, "inertial accelerations")
    return (
        (d_eta @ eta_ddot[..., None])[..., 0]
        + inertial_bias(robot, eta, eta_dot)
        - friction
    )


def kinetic_energy(robot: Robot, zeta: ArrayLike) -> np.ndarray:
    """Kinetic energy ``T = 1/2 zeta^T D zeta`` in J (with a drive train, ``D`` includes
    ``H^T diag(J) H``: the wheels' and rotors' spin energy ``1/2 sum J_i phidot_i^2``)."""
    zeta = three_vectors("zeta", zeta, _ZETA)
    # (zeta D) . zeta by columns: a matrix product, several times faster than an einsum
    # over a long run's rows
    a = zeta @ mass_matrix(robot)
    return 0.5 * (a[..., 0] * zeta[..., 0] + a[..., 1] * zeta[..., 1] + a[..., 2] * zeta[..., 2])


def power(tau: ArrayLike, zeta: ArrayLike) -> np.ndarray:
    """Mechanical power ``tau . zeta`` in W (equal to ``tau_eta . eta_dot``)."""
    tau, zeta = three_vectors("tau", tau, _TAU), three_vectors("zeta", zeta, _ZETA)
    if tau.shape != zeta.shape and tau.ndim == zeta.ndim == 2:
        raise ConfigError("zeta", Text(f"an array of shape {zeta.shape}"),
                          f"one velocity per wrench, shape {tau.shape}")
    return np.einsum("...i,...i->...", tau, zeta)


def coriolis_jacobian(robot: Robot, zeta: ArrayLike) -> np.ndarray:
    """``d n / d zeta`` at one state (3, 3): the Coriolis vector's derivative.

    Rows ``n_u, n_v, n_r``; columns ``u, v, r``::

        [[0,          -m r,        -m (v + 2 x_bc r)],
         [m r,         0,           m (u - 2 y_bc r)],
         [m r x_bc,    m r y_bc,    m (x_bc u + y_bc v)]]
    """
    u, v, r = np.asarray(zeta, dtype=float)
    m, x, y = robot.mass, robot.x_bc, robot.y_bc
    return np.array([
        [0.0, -m * r, -m * (v + 2.0 * x * r)],
        [m * r, 0.0, m * (u - 2.0 * y * r)],
        [m * r * x, m * r * y, m * (x * u + y * v)],
    ])


def steady_state(robot: Robot, tau: ArrayLike, guess: ArrayLike | None = None) -> np.ndarray | None:
    """Body velocity at which a constant wrench is balanced: ``tau = n(zeta) - tau_friction``.

    Newton's method with the exact Jacobian ``dn/dzeta + B`` (plus the Coulomb term's)
    (:func:`coriolis_jacobian`) from ``guess`` (default ``B^-1 tau``); a
    3 x 3 system converges in a few iterations, and this avoids importing
    :mod:`scipy.optimize` (half a second) for every command-line run.
    Returns ``None`` when the robot has a friction-free component (no balance
    exists in general) or the iteration does not converge.
    """
    if not isinstance(robot, Robot):
        raise ConfigError("robot", type(robot).__name__, "a wmrsim.Robot")
    tau = finite_vector("tau", tau, 3, "[F_x N, F_y N, M_z N m]")
    viscous = np.asarray(robot.viscous)
    if np.any(viscous <= 0):
        return None
    zeta = tau / viscous if guess is None else finite_vector(
        "guess", guess, 3, "[u m/s, v m/s, r rad/s]").copy()
    return balance_velocity(
        lambda z: coriolis_vector(robot, z) - friction_wrench(robot, z) - tau, zeta,
        1.0 + float(np.abs(tau).max()),
        jacobian=lambda z: coriolis_jacobian(robot, z) + robot.damping_matrix
        + coulomb_jacobian(robot, z), tolerance=1e-13)


def balance_velocity(residual: Callable[[np.ndarray], np.ndarray], guess: ArrayLike,
                     scale: float = 1.0, *,
                     jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
                     tolerance: float = 1e-11) -> np.ndarray | None:
    """A velocity where ``residual(zeta) = 0`` (a wrench balance), by Newton's method.

    With ``jacobian`` its exact derivative (:func:`steady_state`); without, by
    central differences, for models whose input depends on the velocity (wheel
    torques of motors, tyre forces). Converged when ``|residual| <= tolerance
    scale`` (``scale`` in N). Returns None when the iteration does not converge.
    """
    zeta = np.array(guess, dtype=float)
    value = residual(zeta)
    for _ in range(100):
        if not np.all(np.isfinite(value)):
            return None
        size = float(np.abs(value).max())
        if size <= tolerance * scale:
            return zeta
        if jacobian is not None:
            slope = jacobian(zeta)
        else:
            steps = 1e-7 * (1.0 + np.abs(zeta))
            slope = np.column_stack([
                (residual(zeta + step * e) - residual(zeta - step * e)) / (2.0 * step)
                for step, e in zip(steps, np.eye(zeta.size), strict=True)])
        try:
            step = np.linalg.solve(slope, value)
        except np.linalg.LinAlgError:
            return None
        # halve the step until the residual shrinks: a steep smooth sign (Coulomb friction,
        # tyres) sends a full Newton step far past the balance
        for _ in range(40):
            trial = zeta - step
            trial_value = residual(trial)
            if np.all(np.isfinite(trial_value)) and np.abs(trial_value).max() < size:
                break
            step = 0.5 * step
        zeta, value = trial, trial_value
        if not np.all(np.isfinite(zeta)):
            return None
    return None
