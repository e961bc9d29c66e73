"""The equations of motion against independent derivations (lecture slides, a Lagrangian)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings

from conftest import OFFSET_ROBOT, robots, vectors
from wmrsim import (
    Robot,
    body_wrench,
    coriolis_vector,
    forward_dynamics,
    inertial_bias,
    inertial_forward_dynamics,
    inertial_inverse_dynamics,
    inertial_mass_matrix,
    inertial_wrench,
    inverse_dynamics,
    kinetic_energy,
    mass_matrix,
    power,
    rotation,
    rotation_rate,
    steady_state,
)


def newton_euler_wrench(robot: Robot, zeta, zeta_dot):
    """The lecture's Newton-Euler result, as written on its first slide."""
    m, iz = robot.mass, robot.inertia
    xbc, ybc = robot.com
    u, v, r = zeta
    ud, vd, rd = zeta_dot
    fx = m * (ud - v * r - xbc * r**2 - ybc * rd)
    fy = m * (vd + u * r - ybc * r**2 + xbc * rd)
    mz = iz * rd + m * (xbc * (vd + u * r) - ybc * (ud - v * r)) + m * rd * (xbc**2 + ybc**2)
    return np.array([fx, fy, mz])


def lagrangian_wrench(robot: Robot, eta, eta_dot, eta_ddot):
    """Inertial wrench from T = 1/2 m |v_C|^2 + 1/2 I_cz psi_dot^2 (derived here, by hand).

    v_C = [x_dot - psi_dot a, y_dot + psi_dot b], a = s x_bc + c y_bc, b = c x_bc - s y_bc,
    so T = 1/2 q_dot^T M(psi) q_dot and M q_ddot + dM/dpsi psi_dot q_dot - dT/dq = Q.
    """
    m, iz = robot.mass, robot.inertia
    xbc, ybc = robot.com
    c, s = np.cos(eta[2]), np.sin(eta[2])
    a, b = s * xbc + c * ybc, c * xbc - s * ybc
    big_m = np.array([[m, 0, -m * a], [0, m, m * b], [-m * a, m * b, iz + m * (xbc**2 + ybc**2)]])
    dm = np.array([[0, 0, -m * b], [0, 0, -m * a], [-m * b, -m * a, 0]])
    dt_dq = np.array([0.0, 0.0, 0.5 * eta_dot @ dm @ eta_dot])
    friction = inertial_wrench(eta[2], -np.asarray(robot.viscous) * (rotation(eta[2]).T @ eta_dot))
    return big_m @ eta_ddot + dm @ eta_dot * eta_dot[2] - dt_dq - friction


@settings(max_examples=200, deadline=None)
@given(robots)
def test_mass_matrix_is_symmetric_positive_definite_with_lecture_determinant(robot):
    d = mass_matrix(robot)
    np.testing.assert_array_equal(d, d.T)
    assert np.all(np.linalg.eigvalsh(d) > 0)
    np.testing.assert_allclose(np.linalg.det(d), robot.mass**2 * robot.inertia, rtol=1e-9)


@settings(max_examples=200, deadline=None)
@given(robots, vectors)
def test_coriolis_vector_does_no_work(robot, zeta):
    scale = robot.mass * (1 + np.abs(zeta).max()) ** 3
    assert abs(zeta @ coriolis_vector(robot, zeta)) <= 1e-12 * scale


@settings(max_examples=200, deadline=None)
@given(robots, vectors, vectors)
def test_body_frame_model_equals_the_lecture_newton_euler_slide(robot, zeta, zeta_dot):
    frictionless = Robot(robot.mass, robot.inertia, robot.com)
    expected = newton_euler_wrench(frictionless, zeta, zeta_dot)
    got = inverse_dynamics(frictionless, zeta, zeta_dot)
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10 * robot.mass * 30)


@settings(max_examples=200, deadline=None)
@given(robots, vectors, vectors)
def test_inverse_dynamics_undoes_forward_dynamics(robot, zeta, tau):
    zeta_dot = forward_dynamics(robot, zeta, tau)
    scale = np.abs(tau).max() + robot.mass * 30 + 1
    np.testing.assert_allclose(inverse_dynamics(robot, zeta, zeta_dot), tau, atol=1e-9 * scale)


@settings(max_examples=200, deadline=None)
@given(robots, vectors, vectors, vectors)
def test_inertial_frame_equals_an_independent_lagrangian(robot, eta, eta_dot, eta_ddot):
    expected = lagrangian_wrench(robot, eta, eta_dot, eta_ddot)
    got = inertial_inverse_dynamics(robot, eta, eta_dot, eta_ddot)
    np.testing.assert_allclose(got, expected, atol=1e-9 * (robot.mass * 100 + 1))


@settings(max_examples=200, deadline=None)
@given(robots, vectors, vectors, vectors)
def test_inertial_acceleration_is_the_derivative_of_the_kinematics(robot, eta, zeta, tau):
    """eta_ddot = J zeta_dot + J_dot zeta: the two frames give the same motion."""
    psi = eta[2]
    eta_dot = rotation(psi) @ zeta
    zeta_dot = forward_dynamics(robot, zeta, tau)
    expected = rotation(psi) @ zeta_dot + rotation_rate(psi, zeta[2]) @ zeta
    got = inertial_forward_dynamics(robot, eta, eta_dot, inertial_wrench(psi, tau))
    np.testing.assert_allclose(got, expected, atol=1e-8 * (1 + np.abs(expected).max()))


@settings(max_examples=100, deadline=None)
@given(robots, vectors, vectors)
def test_power_is_the_same_in_both_frames(robot, eta, zeta):
    tau = np.array([0.3, -1.2, 0.7])
    eta_dot = rotation(eta[2]) @ zeta
    tau_eta = inertial_wrench(eta[2], tau)
    np.testing.assert_allclose(power(tau_eta, eta_dot), power(tau, zeta), atol=1e-12 * 30)
    np.testing.assert_allclose(body_wrench(eta[2], tau_eta), tau, atol=1e-14 * 10)


@settings(max_examples=100, deadline=None)
@given(robots, vectors)
def test_inertial_mass_matrix_is_symmetric_positive_definite_and_keeps_energy(robot, zeta):
    psi = 0.7
    d_eta = inertial_mass_matrix(robot, psi)
    np.testing.assert_allclose(d_eta, d_eta.T, atol=1e-12 * robot.mass * 10)
    assert np.all(np.linalg.eigvalsh(d_eta) > 0)
    eta_dot = rotation(psi) @ zeta
    np.testing.assert_allclose(0.5 * eta_dot @ d_eta @ eta_dot, kinetic_energy(robot, zeta),
                               rtol=1e-9, atol=1e-12)


def test_inertial_bias_reduces_to_the_body_vector_when_heading_is_zero():
    """At psi = 0, n_eta = n(zeta) - D J^T J_dot zeta = n - D r [-v, u, 0]."""
    robot = OFFSET_ROBOT
    zeta = np.array([0.4, -0.3, 1.1])
    u, v, r = zeta
    expected = coriolis_vector(robot, zeta) - mass_matrix(robot) @ (r * np.array([-v, u, 0.0]))
    np.testing.assert_allclose(inertial_bias(robot, [0, 0, 0], zeta), expected, rtol=1e-14)


def test_kinetic_energy_of_a_translating_and_spinning_body():
    """T = 1/2 m |v_C|^2 + 1/2 I_cz r^2 with v_C = v_B + r x c."""
    robot = OFFSET_ROBOT
    u, v, r = 0.5, -0.2, 0.9
    xbc, ybc = robot.com
    v_c = np.array([u - r * ybc, v + r * xbc])
    expected = 0.5 * robot.mass * v_c @ v_c + 0.5 * robot.inertia * r**2
    np.testing.assert_allclose(kinetic_energy(robot, [u, v, r]), expected, rtol=1e-14)


def test_steady_state_of_the_lecture_circle_solves_the_two_by_two_system():
    """r = M_z / b, then -m r v + b u = F_x and m r u + b v = F_y (SPEC)."""
    robot = Robot(mass=10.0, inertia=0.1, viscous=0.5)
    fx, fy, mz, b, m = 1.0, 0.5, 0.1, 0.5, 10.0
    r = mz / b
    u, v = np.linalg.solve([[b, -m * r], [m * r, b]], [fx, fy])
    np.testing.assert_allclose(steady_state(robot, [fx, fy, mz]), [u, v, r], rtol=1e-10)
    assert steady_state(Robot(), [1.0, 0.0, 0.0]) is None


@settings(max_examples=100, deadline=None)
@given(robots, vectors)
def test_coriolis_jacobian_matches_central_differences(robot, zeta):
    from wmrsim.physics.dynamics import coriolis_jacobian

    h = 1e-6
    numeric = np.column_stack([
        (coriolis_vector(robot, zeta + h * e) - coriolis_vector(robot, zeta - h * e)) / (2 * h)
        for e in np.eye(3)
    ])
    np.testing.assert_allclose(coriolis_jacobian(robot, zeta), numeric,
                               atol=1e-6 * robot.mass * (1 + np.abs(zeta).max()))


def test_steady_state_with_offsets_is_a_fixed_point_of_the_dynamics():
    robot = Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.4, 0.9, 0.15))
    tau = np.array([1.0, 0.3, 0.05])
    zeta = steady_state(robot, tau)
    np.testing.assert_allclose(forward_dynamics(robot, zeta, tau), 0.0, atol=1e-12)
