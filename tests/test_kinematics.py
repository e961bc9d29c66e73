"""Kinematics: J(psi), its derivative, and forward/inverse differential kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from conftest import vectors
from wmrsim import (
    ConfigError,
    body_to_inertial,
    body_velocity_from_path,
    inertial_to_body,
    rotation,
    rotation_rate,
    simulate_kinematics,
)
from wmrsim.physics.kinematics import transport_rate, wrap_angle


@given(vectors)
def test_rotation_is_orthonormal_with_unit_determinant(v):
    j = rotation(v[0])
    np.testing.assert_allclose(j.T @ j, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(j), 1.0, rtol=1e-15)
    np.testing.assert_allclose(body_to_inertial(v[0], v), j @ v, atol=1e-14)
    np.testing.assert_allclose(inertial_to_body(v[0], j @ v), v, atol=1e-14)


def test_rep103_axes_body_x_forward_yaw_counter_clockwise():
    """Heading pi/2 points body x along inertial y; body y (left) along inertial -x."""
    np.testing.assert_allclose(body_to_inertial(np.pi / 2, [1.0, 0.0, 0.0]), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(body_to_inertial(np.pi / 2, [0.0, 1.0, 0.0]), [-1, 0, 0], atol=1e-15)


@given(vectors)
def test_rotation_rate_is_the_time_derivative_of_rotation(v):
    psi, r = v[0], v[1]
    h = 1e-6
    numeric = (rotation(psi + r * h) - rotation(psi - r * h)) / (2 * h)
    np.testing.assert_allclose(rotation_rate(psi, r), numeric, atol=1e-8)
    np.testing.assert_allclose(rotation(psi).T @ rotation_rate(psi, v[2]) @ v,
                               transport_rate(v), atol=1e-13)


def test_batched_shapes_match_single_states():
    psi = np.array([0.1, -2.0, 3.0])
    zeta = np.array([[1.0, 2.0, 3.0], [-1.0, 0.5, 0.0], [0.2, 0.2, -0.7]])
    batched = body_to_inertial(psi, zeta)
    for k in range(3):
        np.testing.assert_allclose(batched[k], rotation(psi[k]) @ zeta[k], atol=1e-15)
    assert rotation(psi).shape == (3, 3, 3)
    assert rotation_rate(psi, zeta[:, 2]).shape == (3, 3, 3)


def test_wrap_angle_maps_to_half_open_interval():
    np.testing.assert_allclose(wrap_angle([3 * np.pi / 2, -3 * np.pi / 2, 0.1]),
                               [-np.pi / 2, np.pi / 2, 0.1], atol=1e-15)


@pytest.mark.parametrize("method", ["rk4", "dop853"])
def test_constant_body_velocity_traces_the_closed_form_circle(method):
    """u, r constant: B moves on a circle of radius u/r about the centre of curvature."""
    u, v, r, psi0 = 0.8, 0.0, 0.4, 0.3
    path = simulate_kinematics([1.0, -2.0, psi0], [u, v, r], duration=12.0, dt=0.01, method=method)
    psi = psi0 + r * path.t
    x = 1.0 + (u / r) * (np.sin(psi) - np.sin(psi0))
    y = -2.0 - (u / r) * (np.cos(psi) - np.cos(psi0))
    np.testing.assert_allclose(path.eta[:, 0], x, atol=1e-8)
    np.testing.assert_allclose(path.eta[:, 1], y, atol=1e-8)
    np.testing.assert_allclose(path.eta[:, 2], psi, atol=1e-10)


def test_inverse_differential_kinematics_recovers_the_body_velocity_of_a_circle():
    t = np.linspace(0.0, 20.0, 2001)
    u, r = 1.5, -0.25
    psi = 0.5 + r * t
    wrapped = np.angle(np.exp(1j * psi))  # the heading as a sensor reports it, in (-pi, pi]
    eta = np.column_stack([(u / r) * np.sin(psi), -(u / r) * np.cos(psi), wrapped])
    zeta = body_velocity_from_path(t, eta)
    np.testing.assert_allclose(zeta, np.tile([u, 0.0, r], (t.size, 1)), atol=2e-4)


def test_forward_then_inverse_kinematics_round_trip_with_time_varying_velocity():
    def zeta(t):
        return [1.0 + 0.3 * np.sin(t), 0.2 * np.cos(0.5 * t), 0.4 * np.sin(0.7 * t)]

    path = simulate_kinematics([0, 0, 0], zeta, duration=10.0, dt=0.005)
    recovered = body_velocity_from_path(path.t, path.eta)
    np.testing.assert_allclose(recovered, path.zeta, atol=1e-4)


def test_kinematics_rejects_bad_input():
    with pytest.raises(ConfigError, match="velocity"):
        simulate_kinematics([0, 0, 0], [1.0, 0.0])
    with pytest.raises(ConfigError, match="method"):
        simulate_kinematics([0, 0, 0], [1.0, 0.0, 0.0], method="semi-implicit-euler")
    with pytest.raises(ConfigError, match="times"):
        body_velocity_from_path([0.0, 1.0, 1.0], np.zeros((3, 3)))
    with pytest.raises(ConfigError, match="eta"):
        body_velocity_from_path([0.0, 1.0, 2.0], np.zeros((3, 2)))
