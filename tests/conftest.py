"""Shared robots and strategies.

Tests use centre-of-mass offsets on both axes on purpose: a helper that
silently assumes y_bc = 0 must fail here.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import strategies as st

from wmrsim import Robot

#: A robot with every term of the model switched on.
OFFSET_ROBOT = Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.4, 0.9, 0.15))
#: The lecture's robot without friction.
LECTURE_ROBOT = Robot(mass=10.0, inertia=0.1)


@pytest.fixture
def offset_robot() -> Robot:
    return OFFSET_ROBOT


def reference_loop(robot: Robot, eta0, zeta0, tau, dt: float, steps: int, b: float = 0.0):
    """The lecture's MATLAB script, transcribed line by line (deliberately naive)."""
    m, iz = robot.mass, robot.inertia
    xbc, ybc = robot.com
    eta = np.zeros((3, steps + 1))
    zeta = np.zeros((3, steps + 1))
    eta[:, 0], zeta[:, 0] = eta0, zeta0
    for i in range(steps):
        u, v, r = zeta[:, i]
        d = np.array([[m, 0, -ybc * m], [0, m, xbc * m],
                      [-ybc * m, xbc * m, iz + m * (xbc**2 + ybc**2)]])
        n_v = np.array([-m * r * (v + xbc * r), m * r * (u - ybc * r), m * r * (xbc * u + ybc * v)])
        psi = eta[2, i]
        j_eta = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
        zeta_dot = np.linalg.inv(d) @ (np.asarray(tau) - n_v - b * zeta[:, i])
        zeta[:, i + 1] = zeta[:, i] + dt * zeta_dot
        eta[:, i + 1] = eta[:, i] + dt * (j_eta @ (zeta[:, i] + dt * zeta_dot))
    return eta.T, zeta.T


finite = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False, allow_infinity=False)
vectors = st.tuples(finite, finite, finite).map(np.array)
robots = st.builds(
    Robot,
    mass=st.floats(min_value=0.1, max_value=100.0),
    inertia=st.floats(min_value=1e-3, max_value=10.0),
    com=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
    viscous=st.tuples(st.floats(0.0, 5.0), st.floats(0.0, 5.0), st.floats(0.0, 5.0)),
)
