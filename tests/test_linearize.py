"""Linearisation: the analytic A, B against central finite differences of each model's own
right-hand side, the eigenvalues a closed form gives, and an LQR loop that works."""

from __future__ import annotations

import numpy as np
import pytest

import wmrsim
from wmrsim.control.linearize import linearize, linearize_along
from wmrsim.errors import ConfigError
from wmrsim.physics.differential import reduced_acceleration
from wmrsim.physics.drivetrain import with_drive_train
from wmrsim.physics.dynamics import forward_dynamics

ROBOT = wmrsim.Robot(mass=9.0, inertia=0.4, com=(0.06, -0.04), viscous=(0.7, 2.0, 0.3),
                     coulomb=(0.4, 0.9, 0.05), smoothing=0.2)


def body_rate(robot, x, tau):
    """``f`` of the body from the model's forward dynamics (another code path)."""
    return np.concatenate([wmrsim.body_to_inertial(x[2], x[3:]),
                           forward_dynamics(robot, x[3:], tau)])


def reduced_rate(robot, layout, x, torques):
    tau = layout.wrench(torques)
    u, r = x[3], x[4]
    return np.concatenate([wmrsim.body_to_inertial(x[2], [u, 0.0, r]),
                           reduced_acceleration(robot, u, r, tau[0], tau[2])])


def central(f, x0, u0, h=1e-6):
    a = np.column_stack([(f(x0 + h * e, u0) - f(x0 - h * e, u0)) / (2 * h)
                         for e in np.eye(x0.size)])
    b = np.column_stack([(f(x0, u0 + h * e) - f(x0, u0 - h * e)) / (2 * h)
                         for e in np.eye(u0.size)])
    return a, b


@pytest.mark.parametrize("seed", range(4))
def test_the_body_s_jacobians_are_its_finite_differences(seed):
    rng = np.random.default_rng(seed)
    x0, u0 = rng.normal(size=6), rng.normal(size=3)
    lin = linearize(ROBOT, x0, u0)
    a, b = central(lambda x, u: body_rate(ROBOT, x, u), x0, u0)
    np.testing.assert_allclose(lin.A, a, atol=1e-7)
    np.testing.assert_allclose(lin.B, b, atol=1e-7)
    np.testing.assert_allclose(lin.f0, body_rate(ROBOT, x0, u0), atol=1e-12)
    assert lin.states == ("x", "y", "psi", "u", "v", "r") and lin.model == "body"


@pytest.mark.parametrize("name", ["mecanum-4", "omni-3"])
def test_holonomic_wheels_map_their_torques_through_h_transposed(name):
    layout = wmrsim.preset(name, wheel_inertia=0.003)
    driven = with_drive_train(ROBOT, layout)
    rng = np.random.default_rng(5)
    x0, u0 = rng.normal(size=6), rng.normal(size=len(layout))
    lin = linearize(ROBOT, x0, u0, layout=layout)
    a, b = central(lambda x, u: body_rate(driven, x, layout.wrench(u)), x0, u0)
    np.testing.assert_allclose(lin.A, a, atol=1e-7)
    np.testing.assert_allclose(lin.B, b, atol=1e-7)
    assert lin.inputs == tuple(f"tau_w_{i + 1}" for i in range(len(layout)))


def test_the_differential_drive_s_reduced_model_is_its_finite_differences():
    layout = wmrsim.differential(half_track=0.25, wheel_radius=0.08, wheel_inertia=0.002)
    robot = wmrsim.Robot(mass=9.0, inertia=0.4, com=(0.06, 0.0), viscous=(0.7, 0.0, 0.3))
    driven = with_drive_train(robot, layout)
    x0, u0 = np.array([0.3, -0.2, 0.7, 0.8, 0.5]), np.array([0.2, 0.35])
    lin = linearize(robot, x0, u0, layout=layout)
    a, b = central(lambda x, u: reduced_rate(driven, layout, x, u), x0, u0)
    np.testing.assert_allclose(lin.A, a, atol=1e-7)
    np.testing.assert_allclose(lin.B, b, atol=1e-7)
    assert lin.states == ("x", "y", "psi", "u", "r") and lin.model == "differential"


def test_at_rest_the_velocity_poles_are_the_friction_time_constants():
    """At rest n(zeta) has no slope: the poles are the eigenvalues of -D^-1 B."""
    robot = wmrsim.Robot(mass=10.0, inertia=0.1, com=(0.1, 0.0), viscous=(0.5, 0.8, 0.2))
    lin = linearize(robot, np.zeros(6), np.zeros(3))
    expected = np.linalg.eigvals(-np.linalg.solve(wmrsim.mass_matrix(robot),
                                                  robot.damping_matrix))
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(lin.A[3:, 3:]).real),
                               np.sort(expected.real), rtol=1e-12)
    assert np.allclose(lin.A[:3, :3], 0.0)


def test_lqr_on_the_linearisation_regulates_a_differential_drive_onto_a_line():
    """About a straight line at u0 along x: the lateral error y, the heading and the speed
    error obey the linearisation; an LQR gain from it brings an offset start onto the line."""
    from scipy.linalg import solve_continuous_are

    layout = wmrsim.differential(half_track=0.2, wheel_radius=0.1)
    robot = wmrsim.Robot(mass=10.0, inertia=0.3, viscous=(0.5, 0.0, 0.1))
    u_ref = 1.0
    cruise = np.full(2, 0.5 * 0.5 * u_ref * 0.1)  # b_u u / 2 wheels, times r_w
    lin = linearize(robot, [0.0, 0.0, 0.0, u_ref, 0.0], cruise, layout=layout)
    keep = [1, 2, 3, 4]  # y, psi, u, r: x only drifts along the line
    a, b = lin.A[np.ix_(keep, keep)], lin.B[keep]
    p = solve_continuous_are(a, b, np.diag([10.0, 5.0, 1.0, 1.0]), np.eye(2) * 0.1)
    gain = np.linalg.solve(np.eye(2) * 0.1, b.T @ p)
    assert np.all(np.linalg.eigvals(a - b @ gain).real < 0)

    def torques(t, eta, zeta):
        error = np.array([eta[1], eta[2], zeta[0] - u_ref, zeta[2]])
        return cruise - gain @ error

    run = wmrsim.simulate_differential(robot, layout, torques, eta0=(0.0, 0.5, 0.3),
                                       velocity0=(u_ref, 0.0), duration=20.0, dt=0.01)
    assert abs(run.eta[-1, 1]) < 1e-3 and abs(run.eta[-1, 2]) < 1e-3
    assert abs(run.zeta[-1, 0] - u_ref) < 1e-3


def test_along_a_run_each_sample_is_linearised_at_its_state():
    run = wmrsim.simulate(ROBOT, wrench=[1.0, 0.2, 0.05], duration=2.0, dt=0.01, method="rk4")
    points = linearize_along(ROBOT, run, [0.0, 1.0, 2.0])
    assert len(points) == 3
    np.testing.assert_allclose(points[1].x0, np.concatenate([run.eta[100], run.zeta[100]]))
    layout = wmrsim.differential()
    drive = wmrsim.simulate_differential(wmrsim.Robot(viscous=0.5), layout, [0.1, 0.2],
                                         duration=1.0, dt=0.01)
    along = linearize_along(wmrsim.Robot(viscous=0.5), drive, [0.5], layout=layout)[0]
    np.testing.assert_allclose(along.u0, [0.1, 0.2])
    with pytest.raises(ConfigError, match="times"):
        linearize_along(ROBOT, run, [5.0])
    with pytest.raises(ConfigError, match="trajectory"):
        linearize_along(ROBOT, run, [0.5], layout=layout)


def test_statespace_carries_the_names():
    control = pytest.importorskip("control")
    system = linearize(ROBOT, np.zeros(6), np.zeros(3)).to_statespace()
    assert isinstance(system, control.StateSpace)
    assert system.input_labels == ["F_x", "F_y", "M_z"] and system.nstates == 6


def test_bad_points_are_refused_by_name():
    with pytest.raises(ConfigError, match="state"):
        linearize(ROBOT, [0.0] * 5, [0.0] * 3)
    with pytest.raises(ConfigError, match="input"):
        linearize(ROBOT, [0.0] * 6, [np.nan, 0.0, 0.0])
    with pytest.raises(ConfigError, match="robot"):
        linearize("robot", [0.0] * 6, [0.0] * 3)
    ahead = wmrsim.WheelLayout(tuple(wmrsim.Wheel((0.3, y), 0.0, 0.0, 0.1, "standard")
                                     for y in (0.2, -0.2)))  # an axle ahead of B
    with pytest.raises(ConfigError, match="layout"):
        linearize(ROBOT, [0.0] * 5, [0.0] * 2, layout=ahead)
    with pytest.raises(ConfigError, match="input"):
        linearize(ROBOT, [0.0] * 5, [0.0] * 3, layout="differential")


def test_the_skid_steer_s_jacobians_are_its_tyre_models_finite_differences():
    """The tyre slope against central differences of the skid-steer's own contact forces
    (skid_steer.contact_forces, another code path) through the forward dynamics."""
    from wmrsim.physics.skid_steer import contact_forces, wheel_loads, wheel_wrench

    layout = wmrsim.skid_steer_4(wheel_inertia=0.002)
    friction = wmrsim.SkidFriction(mu=0.6, rolling=0.03, smoothing=0.2)
    robot = wmrsim.Robot(mass=20.0, inertia=1.1, com=(0.05, 0.03), viscous=(0.5, 0.6, 0.1))
    driven = with_drive_train(robot, layout)
    loads = wheel_loads(robot, layout)

    def rate(x, torques):
        wrench = wheel_wrench(layout, *contact_forces(layout, loads, friction, x[3:], torques))
        return body_rate(driven, x, wrench)

    x0, u0 = np.array([0.3, -0.2, 0.7, 0.6, 0.05, 0.4]), np.array([1.0, 1.5, 1.5, 1.0])
    lin = linearize(robot, x0, u0, layout=layout, friction=friction)
    a, b = central(rate, x0, u0)
    np.testing.assert_allclose(lin.A, a, atol=1e-7)
    np.testing.assert_allclose(lin.B, b, atol=1e-7)
    np.testing.assert_allclose(lin.f0, rate(x0, u0), atol=1e-12)
    assert lin.model == "skid-steer"
    with pytest.raises(ConfigError, match="friction"):
        linearize(robot, x0[:5], u0[:2], layout="differential", friction=friction)
