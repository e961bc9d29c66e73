"""Inverse dynamics along references, the round trip, and tracking controllers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from wmrsim import ConfigError, Robot, simulate
from wmrsim.control import (
    FeedforwardWrench,
    body_pd,
    computed_torque,
    gain_matrix,
    required_wrench,
    required_wrench_from_samples,
    saturate,
    tracking_error,
)
from wmrsim.control.references import Circle, FigureEight, Line, Reference

ROBOT = Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.4, 0.9, 0.15))
EIGHT = Reference(FigureEight(size=3.0, rate=0.35))


def start_of(reference):
    return reference.initial_state()


def round_trip_error(method, dt, reference=EIGHT, duration=6.0):
    eta0, zeta0 = start_of(reference)
    run = simulate(ROBOT, eta0, zeta0, FeedforwardWrench(ROBOT, reference), duration=duration,
                   dt=dt, method=method)
    desired, _, _ = reference.sample(run.t)
    return np.abs(run.eta - desired).max()


@pytest.mark.parametrize(("method", "order"), [("rk4", 4), ("semi-implicit-euler", 1),
                                                ("euler", 1)])
def test_the_required_wrench_reproduces_the_reference_at_the_scheme_order(method, order):
    errors = [round_trip_error(method, dt) for dt in (0.04, 0.02, 0.01)]
    measured = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(measured, order, atol=0.2)
    assert errors[-1] < (1e-6 if order == 4 else 0.05)


def test_no_sideslip_figure_eight_needs_the_lateral_force_m_u_r_plus_x_bc_r_dot():
    robot = Robot(mass=12.0, inertia=0.35, com=(0.08, 0.0), viscous=(0.4, 0.9, 0.15))
    t = np.linspace(0, 20, 401)
    need = required_wrench(robot, EIGHT, t)
    psi = need.eta_d[:, 2]
    u = np.cos(psi) * need.eta_dot_d[:, 0] + np.sin(psi) * need.eta_dot_d[:, 1]
    v = -np.sin(psi) * need.eta_dot_d[:, 0] + np.cos(psi) * need.eta_dot_d[:, 1]
    r, r_dot = need.eta_dot_d[:, 2], need.eta_ddot_d[:, 2]
    np.testing.assert_allclose(v, 0.0, atol=1e-12)  # the tangent heading slides not
    np.testing.assert_allclose(need.tau[:, 1], 12.0 * (u * r + 0.08 * r_dot), atol=1e-10)
    np.testing.assert_allclose(need.power, np.einsum("ij,ij->i", need.tau,
                                                     np.column_stack([u, v, r])))
    assert need.peak.shape == (3,) and np.all(need.rms <= need.peak)


def test_required_wrench_in_both_frames_has_equal_power_and_cancels_friction():
    line = Reference(Line(heading=0.3, speed=1.5), "hold", hold=0.3)
    need = required_wrench(ROBOT, line, [0.0, 1.0, 5.0])
    np.testing.assert_allclose(need.tau, np.tile([0.4 * 1.5, 0.0, 0.0], (3, 1)), atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", need.tau_eta, need.eta_dot_d), need.power)


def test_required_wrench_from_samples_approximates_the_exact_one():
    t = np.linspace(0, 20, 801)
    exact = required_wrench(ROBOT, EIGHT, t)
    sampled = required_wrench_from_samples(ROBOT, t, exact.eta_d, smoothing=1e-9)
    inside = slice(40, -40)  # splines are least accurate at the ends
    assert sampled.approximate and not exact.approximate
    np.testing.assert_allclose(sampled.tau[inside], exact.tau[inside],
                               atol=0.01 * np.abs(exact.tau).max())


def test_computed_torque_error_follows_the_linear_closed_loop_ode():
    """Exact model: e'' + kd e' + kp e = 0, so e(t) = [1 0] expm(A t) [e0, e0_dot]."""
    kp, kd = 4.0, 2.5
    controller = computed_torque(ROBOT, EIGHT, kp=kp, kd=kd)
    eta_d0, zeta_d0 = start_of(EIGHT)
    offset = np.array([0.3, -0.2, 0.25])
    run = simulate(ROBOT, eta_d0 + offset, zeta_d0, controller, duration=6.0, dt=0.002,
                   method="rk4", output_dt=0.5)
    system = np.array([[0.0, 1.0], [-kp, -kd]])
    eta_d, eta_dot_d, _ = EIGHT.sample(run.t)
    error = eta_d - run.eta
    _, eta_dot0, _ = EIGHT(0.0)
    for k, t in enumerate(run.t):
        propagator = expm(system * t)
        for j in range(3):
            e0 = -offset[j]
            e0_dot = 0.0 if j == 2 else (eta_dot0[j] - run.eta_dot[0, j])
            expected = propagator[0] @ [e0, e0_dot]
            assert abs(error[k, j] - expected) < 1e-7, (t, j)
    assert np.abs(error[-1]).max() < 0.01


def test_twenty_percent_mismatch_keeps_the_error_bounded():
    nominal = Robot(mass=12.0 * 1.2, inertia=0.35 * 0.8, com=ROBOT.com, viscous=ROBOT.viscous)
    controller = computed_torque(nominal, EIGHT, kp=9.0, kd=6.0)
    eta0, zeta0 = start_of(EIGHT)
    run = simulate(ROBOT, eta0, zeta0, controller, duration=40.0, dt=0.01, method="rk4")
    eta_d, _, _ = EIGHT.sample(run.t)
    error = np.abs(eta_d - run.eta)
    assert error[:, :2].max() < 0.05 and error[:, 2].max() < 0.05
    assert error[run.t > 20].max() <= 1.5 * error[run.t <= 20].max()  # not growing


def test_body_pd_tracks_a_circle_and_saturation_clips():
    circle = Reference(Circle(radius=2.0, rate=0.3))
    feedforward = FeedforwardWrench(ROBOT, circle)
    controller = saturate(body_pd(circle, kp=[40, 40, 10], kd=[20, 20, 5],
                                  feedforward=feedforward), [5.0, 5.0, 2.0])
    eta0, zeta0 = start_of(circle)
    run = simulate(ROBOT, eta0 + [0.2, -0.1, 0.1], zeta0, controller, duration=30.0, dt=0.01,
                   method="rk4")
    eta_d, _, _ = circle.sample(run.t)
    assert np.abs(eta_d - run.eta)[run.t > 20].max() < 0.01
    assert np.all(np.abs(run.tau) <= [5.0, 5.0, 2.0])


def test_heading_error_across_the_seam_is_the_short_way_round():
    hold = Reference(Line(speed=1.0), "hold", hold=np.pi - 0.01)
    error = tracking_error(hold, 0.0, np.array([0.0, 0.0, -np.pi + 0.01]))
    np.testing.assert_allclose(error[2], -0.02, atol=1e-12)
    along = tracking_error(hold, [0.0, 1.0], [[0.0, 0.0, -np.pi + 0.01], [1.0, 0.0, np.pi]])
    np.testing.assert_allclose(along[:, 2], [-0.02, -0.01], atol=1e-12)


@pytest.mark.parametrize(
    ("gain", "match"),
    [(-1.0, "positive definite"), ([1, 2, 0], "positive definite"),
     ([[1, 0, 0], [0, -1, 0], [0, 0, 1]], "positive definite"), ([1, 2], "3 numbers"),
     ("stiff", "positive number")],
)
def test_gains_must_be_positive_definite(gain, match):
    with pytest.raises(ConfigError, match=match):
        gain_matrix("kp", gain)


def test_bad_limits_and_samples_are_rejected():
    with pytest.raises(ConfigError, match="limits"):
        saturate(computed_torque(ROBOT, EIGHT), [1.0, -1.0, 1.0])
    with pytest.raises(ConfigError, match="poses"):
        required_wrench_from_samples(ROBOT, np.arange(10.0), np.zeros((10, 2)))
