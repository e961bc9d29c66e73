"""The equations of motion are linear in the parameters: ``tau = Y(zeta, zeta_dot) pi``.

With the body's inertial parameters ``(m, m x_bc, m y_bc, I_B)``,
``I_B = I_cz + m (x_bc^2 + y_bc^2)`` (SPEC, "Identification"), the friction
``(b_u, b_v, b_r)`` and optionally the Coulomb levels ``(c_u, c_v, c_r)``::

    [F_x]   [u_dot - v r,  -r^2,          -r_dot,           0    ]   [m     ]
    [F_y] = [v_dot + u r,   r_dot,        -r^2,             0    ] @ [m x_bc] + friction
    [M_z]   [0,             v_dot + u r,  -(u_dot - v r),   r_dot]   [m y_bc]
                                                                     [I_B   ]
    friction = B zeta + c tanh(zeta / eps)

which is ``D zeta_dot + n(zeta) - tau_friction`` written column by column.
Every column splits into a part linear in the acceleration, ``A(zeta_dot)``,
and a part of the velocity alone, ``V(zeta)``: ``Y = A(zeta_dot) + V(zeta)``.
The integral (momentum) form of identification integrates both sides over a
window, where ``A`` integrates exactly to ``A(zeta(t_b) - zeta(t_a))`` and no
acceleration is needed.

A wheel drive's spinning wheels add ``H^T diag(J) H zeta_dot`` to the left
side (SPEC, "Drive train"): with one spin inertia ``J`` for every wheel that is
one more column, ``J`` times :func:`spin_column` ``= H^T H zeta_dot``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.physics import equations
from wmrsim.physics.robot import Robot
from wmrsim.validation import three_vectors

#: The inertial parameters, in the order of the regressor's columns.
INERTIAL = ("m", "m_x_bc", "m_y_bc", "I_B")
#: Their units.
INERTIAL_UNITS = ("kg", "kg m", "kg m", "kg m^2")
#: The viscous and Coulomb friction parameters and their units.
VISCOUS = ("b_u", "b_v", "b_r")
VISCOUS_UNITS = ("N s/m", "N s/m", "N m s/rad")
COULOMB = ("c_u", "c_v", "c_r")
COULOMB_UNITS = ("N", "N", "N m")


def parameter_names(coulomb: bool = False) -> tuple[str, ...]:
    """The parameters of :func:`regressor`'s columns, in order."""
    return (*INERTIAL, *VISCOUS, *(COULOMB if coulomb else ()))


def acceleration_columns(zeta_dot: ArrayLike) -> np.ndarray:
    """``A(zeta_dot)`` (N, 3, 4): the inertial columns' part linear in the acceleration."""
    a = three_vectors("zeta_dot", zeta_dot, "body accelerations (m/s^2, m/s^2, rad/s^2)")
    a = np.atleast_2d(a)
    u_dot, v_dot, r_dot = a[:, 0], a[:, 1], a[:, 2]
    zero = np.zeros_like(u_dot)
    return np.stack([np.stack([u_dot, zero, -r_dot, zero], -1),
                     np.stack([v_dot, r_dot, zero, zero], -1),
                     np.stack([zero, v_dot, -u_dot, r_dot], -1)], 1)


def velocity_columns(zeta: ArrayLike, coulomb: bool = False,
                     smoothing: float = 0.01) -> np.ndarray:
    """``V(zeta)`` (N, 3, 7 or 10): the inertial columns' velocity part (Coriolis and
    centripetal terms), then the friction columns ``diag(zeta)`` and, with ``coulomb``,
    ``diag(tanh(zeta / eps))`` (``eps = smoothing``, m/s; rad/s for r)."""
    z = np.atleast_2d(three_vectors("zeta", zeta, "body velocities (m/s, m/s, rad/s)"))
    u, v, r = z[:, 0], z[:, 1], z[:, 2]
    zero = np.zeros_like(u)
    rows = [[-v * r, -r * r, zero, zero, u, zero, zero],
            [u * r, zero, -r * r, zero, zero, v, zero],
            [zero, u * r, v * r, zero, zero, zero, r]]
    if coulomb:
        # -coulomb_friction with unit levels: the smooth sign of each component
        s_u, s_v, s_r = equations.coulomb_friction(-1.0, -1.0, -1.0, 1.0 / smoothing, u, v, r)
        rows[0] += [s_u, zero, zero]
        rows[1] += [zero, s_v, zero]
        rows[2] += [zero, zero, s_r]
    return np.stack([np.stack(row, -1) for row in rows], 1)


def regressor(zeta: ArrayLike, zeta_dot: ArrayLike, coulomb: bool = False,
              smoothing: float = 0.01) -> np.ndarray:
    """``Y(zeta, zeta_dot)`` (N, 3, 7 or 10) with ``tau = Y pi`` for the parameters of
    :func:`parameter_names` (SI units; ``tau`` in N, N, N m)."""
    velocity = velocity_columns(zeta, coulomb, smoothing)
    velocity[:, :, :4] += acceleration_columns(zeta_dot)
    return velocity


def spin_column(spin_matrix: np.ndarray, zeta_dot: ArrayLike) -> np.ndarray:
    """``H^T H zeta_dot`` (N, 3): the column of a spin inertia ``J`` shared by every wheel
    (kg m^2 times rad/s^2 per m/s^2 gives N, N, N m)."""
    a = np.atleast_2d(three_vectors("zeta_dot", zeta_dot, "body accelerations"))
    h = np.asarray(spin_matrix, dtype=float)
    return a @ (h.T @ h).T


def parameters_of(robot: Robot, coulomb: bool = False) -> np.ndarray:
    """The parameter vector of :func:`parameter_names` for ``robot``: ``(m, m x_bc, m y_bc,
    I_B, b_u, b_v, b_r[, c_u, c_v, c_r])``."""
    m, (x, y) = robot.mass, robot.com
    inertial = [m, m * x, m * y, robot.inertia + m * (x * x + y * y)]
    return np.array([*inertial, *robot.viscous, *(robot.coulomb if coulomb else ())])


def body_of(inertial: ArrayLike) -> tuple[float, tuple[float, float], float]:
    """Mass (kg), centre of mass (m) and yaw inertia about it (kg m^2) of the inertial
    parameters ``(m, m x_bc, m y_bc, I_B)``: ``x_bc = (m x_bc) / m``,
    ``I_cz = I_B - ((m x_bc)^2 + (m y_bc)^2) / m``; a zero mass has no centre of mass
    (NaN)."""
    m, mx, my, i_b = (float(value) for value in np.asarray(inertial, dtype=float)[:4])
    if m == 0.0:
        return m, (math.nan, math.nan), math.nan
    return m, (mx / m, my / m), i_b - (mx * mx + my * my) / m


def robot_of(parameters: ArrayLike, coulomb: bool = False, smoothing: float = 0.01,
             **robot: object) -> Robot:
    """The :class:`Robot` of a parameter vector (the inverse of :func:`parameters_of`,
    through :func:`body_of`)."""
    p = np.asarray(parameters, dtype=float)
    m, com, inertia = body_of(p)
    return Robot(mass=m, inertia=inertia, com=com, viscous=tuple(p[4:7].tolist()),
                 coulomb=tuple(p[7:10].tolist()) if coulomb else (0.0, 0.0, 0.0),
                 smoothing=smoothing, **robot)
