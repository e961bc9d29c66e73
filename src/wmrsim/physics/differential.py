"""Differential drive: two standard wheels that cannot slide sideways (SPEC, "No lateral slip").

With the axle midpoint at B the constraint is ``v = 0``. Two equivalent
forms of the equations, which the tests hold to agree:

- ``reduced`` (default): the state is ``nu = (u, r)``; projecting D and n onto
  the allowed velocities ``zeta = S nu``, ``S = [[1, 0], [0, 0], [0, 1]]``::

      S^T D S nu_dot + S^T n(S nu) = S^T (tau + tau_friction)

  which for ``y_bc = 0`` is SPEC's pair
  ``m u_dot - m x_bc r^2 = F_x`` and ``(I_cz + m x_bc^2) r_dot + m x_bc u r = M_z``.
- ``multiplier``: the full 3-DOF equations with the ground's lateral force as a
  Lagrange multiplier, ``D zeta_dot + n = tau + tau_f + A^T lambda``,
  ``A = [0, 1, 0]``, solved as a saddle-point system with Baumgarte
  stabilisation ``A zeta_dot = -alpha A zeta``.

Both give the lateral ground force at B, ``F_lat = (D zeta_dot + n - tau - tau_f)_v``
(``= m (u r + x_bc r_dot - y_bc r^2)`` on the constraint). Simulating them is
the job of :class:`wmrsim.sim.models.DifferentialDrive`.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError
from wmrsim.physics.dynamics import coriolis_vector, friction_wrench, mass_matrix, parameter_rows
from wmrsim.physics.robot import Robot
from wmrsim.physics.wheels import WheelLayout, as_layout

#: The two forms of the no-slip equations.
FORMS = ("reduced", "multiplier")
#: ``zeta = S nu`` with ``nu = (u, r)``.
ALLOWED_VELOCITIES = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
#: The no-sideslip constraint ``A zeta = v = 0``.
CONSTRAINT = np.array([0.0, 1.0, 0.0])
_S, _A = ALLOWED_VELOCITIES, CONSTRAINT


def check_differential_layout(layout: WheelLayout) -> WheelLayout:
    """Return ``layout`` if it is a differential drive; else raise naming ``layout``.

    A differential drive here is two standard wheels driving along body x on an
    axle through B (x = 0), wheel 1 on the left (y > 0).
    """
    wheels = as_layout(layout).wheels
    if not (len(wheels) == 2 and all(w.kind == "standard" and w.beta == 0.0 and
                                     w.position[0] == 0.0 for w in wheels)
            and wheels[0].position[1] > 0 > wheels[1].position[1]):
        raise ConfigError("layout", layout.name, "a differential drive: two standard wheels "
                          "on an axle through B (x = 0), left (y > 0) first, driving along x")
    return layout


@lru_cache(maxsize=256)
def reduced_mass_matrix(robot: Robot) -> np.ndarray:
    """``S^T D S`` (2 x 2, read-only): the mass matrix of the reduced velocities ``(u, r)``.

    Units kg (surge), kg m (coupling), kg m^2 (yaw).
    """
    reduced = _S.T @ mass_matrix(robot) @ _S
    reduced.setflags(write=False)
    return reduced


def reduced_acceleration(robot: Robot, u: float, r: float, f_x: float, m_z: float
                         ) -> np.ndarray:
    """``(u_dot, r_dot)`` of the reduced model: ``S^T D S nu_dot = S^T (tau + tau_f - n)``."""
    zeta = np.array([u, 0.0, r])
    rhs = np.array([f_x, 0.0, m_z]) + friction_wrench(robot, zeta) - coriolis_vector(robot, zeta)
    return np.linalg.solve(reduced_mass_matrix(robot), _S.T @ rhs)


@lru_cache(maxsize=256)
def constrained_inverse(robot: Robot) -> np.ndarray:
    """``S (S^T D S)^-1 S^T`` (3 x 3, read-only): ``D^-1`` with the no-slip constraint built in.

    ``zeta_dot = S (S^T D S)^-1 S^T (tau + tau_f - n(zeta))`` is the reduced
    model's ``(u_dot, 0, r_dot)``: put in the place of ``D^-1``, it makes the
    rigid body's equations (and their compiled kernels) the reduced model,
    with ``v`` kept at exactly 0 (its row and column are zero).
    """
    inverse = _S @ np.linalg.inv(reduced_mass_matrix(robot)) @ _S.T
    inverse.setflags(write=False)
    return inverse


@lru_cache(maxsize=256)
def reduced_parameter_vector(robot: Robot) -> np.ndarray:
    """The kernels' parameter vector (:func:`wmrsim.physics.dynamics.parameter_vector`) of
    the reduced model: :func:`constrained_inverse` in the place of ``D^-1`` (read-only)."""
    p = parameter_rows(np.array([robot.mass]), np.array([robot.com]), np.array([robot.viscous]),
                       constrained_inverse(robot)[None])[0]
    p.setflags(write=False)
    return p


def reduced_damping(robot: Robot, extra: np.ndarray | None = None) -> np.ndarray:
    """The linear friction part of the reduced model, ``-(S^T D S)^-1 S^T B S`` (1/s, 2 x 2).

    ``nu_dot = g(nu) + A nu`` with this ``A``: the part the implicit Euler
    variants take at the new step. ``extra`` (3 x 3, SI) joins ``B``: a drive's
    back-EMF damping.
    """
    damping = robot.damping_matrix if extra is None else robot.damping_matrix + extra
    return -np.linalg.solve(reduced_mass_matrix(robot), _S.T @ damping @ _S)


def lateral_force(robot: Robot, zeta: ArrayLike, zeta_dot: ArrayLike, tau: ArrayLike
                  ) -> np.ndarray:
    """Lateral ground force at B that keeps ``v = 0`` (N): ``(D zeta_dot + n - tau - tau_f)_v``."""
    zeta = np.asarray(zeta, dtype=float)
    balance = (np.asarray(zeta_dot, dtype=float) @ mass_matrix(robot).T
               + coriolis_vector(robot, zeta) - np.asarray(tau, dtype=float)
               - friction_wrench(robot, zeta))
    return balance[..., 1]


@lru_cache(maxsize=256)
def saddle_point_inverse(robot: Robot) -> np.ndarray:
    """Inverse of the saddle-point matrix ``[[D, -A^T], [A, 0]]`` (4 x 4, read-only)."""
    kkt = np.zeros((4, 4))
    kkt[:3, :3] = mass_matrix(robot)
    kkt[:3, 3] = -_A
    kkt[3, :3] = _A
    inverse = np.linalg.inv(kkt)
    inverse.setflags(write=False)
    return inverse


def constrained_acceleration(robot: Robot, alpha: float, zeta: np.ndarray, tau: np.ndarray
                             ) -> tuple[np.ndarray, float]:
    """``zeta_dot`` and the multiplier from the saddle-point system with Baumgarte term.

    ``D zeta_dot - A^T lambda = tau + tau_f - n(zeta)`` and
    ``A zeta_dot = -alpha A zeta`` (``alpha`` in 1/s).
    """
    rhs = np.concatenate([tau + friction_wrench(robot, zeta) - coriolis_vector(robot, zeta),
                          [-alpha * (_A @ zeta)]])
    solution = saddle_point_inverse(robot) @ rhs
    return solution[:3], float(solution[3])


def constrained_damping(robot: Robot, alpha: float, extra: np.ndarray | None = None
                        ) -> np.ndarray:
    """The linear part of ``zeta_dot`` in the multiplier form (1/s, 3 x 3).

    The saddle-point solution is linear in its right-hand side, so the friction
    ``-B zeta`` and the Baumgarte term ``-alpha A zeta`` enter ``zeta_dot`` as
    ``-(K_11 B + alpha K_12 A) zeta`` with ``K`` the inverse of the
    saddle-point matrix: the part the implicit Euler variants take at the new step.
    ``extra`` (3 x 3, SI) joins ``B``: a drive's back-EMF damping.
    """
    k = saddle_point_inverse(robot)
    damping = robot.damping_matrix if extra is None else robot.damping_matrix + extra
    return -(k[:3, :3] @ damping + alpha * np.outer(k[:3, 3], _A))
