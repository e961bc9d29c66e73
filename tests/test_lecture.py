"""The lecture's six runs, built in by name, against what the lecture shows and closed forms."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from wmrsim.io.builtin import BUILTIN, DEFAULT_SCENARIO
from wmrsim.io.scenario import build_run, load_scenario
from wmrsim.physics.dynamics import steady_state
from wmrsim.physics.kinematics import rotation


def run_builtin(name: str):
    scenario, base = load_scenario(name)
    spec = build_run(scenario, base)
    return spec, spec.simulate()


def test_the_six_lecture_runs_are_built_in_and_the_default_is_viscous_diagonal():
    assert set(BUILTIN) == {"push", "push-diagonal", "push-diagonal-45", "viscous",
                            "viscous-diagonal", "circle"}
    assert DEFAULT_SCENARIO == "viscous-diagonal"


def test_push_u_grows_a_tenth_per_second_along_a_straight_line():
    """Semi-implicit Euler: u_n = a t_n and x_n = a dt^2 n (n + 1) / 2 exactly, a = 0.1 m/s^2."""
    _, run = run_builtin("push")
    n = np.arange(len(run))
    np.testing.assert_allclose(run.zeta[:, 0], 0.1 * run.t, atol=1e-14)
    np.testing.assert_allclose(run.eta[:, 0], 0.1 * 0.01 * n * (n + 1) / 2, rtol=1e-12)
    assert np.all(run.eta[:, 1:] == 0) and np.all(run.zeta[:, 1:] == 0)
    np.testing.assert_allclose(run.eta[-1, 0], 0.5 * 0.1 * 10.0**2, rtol=0.011)  # O(dt)


def test_push_diagonal_is_an_inclined_straight_line_along_the_force():
    _, run = run_builtin("push-diagonal")
    np.testing.assert_allclose(run.eta[1:, 1] / run.eta[1:, 0], 0.5, rtol=1e-12)
    np.testing.assert_allclose(run.zeta[-1, :2], [1.0, 0.5], rtol=1e-12)  # F t / m at 10 s


def test_push_diagonal_45_is_the_same_motion_rotated_by_45_degrees():
    _, straight = run_builtin("push-diagonal")
    _, rotated = run_builtin("push-diagonal-45")
    np.testing.assert_allclose(rotated.eta[:, 2], np.pi / 4, atol=1e-15)
    expected = straight.eta[:, :2] @ rotation(np.pi / 4)[:2, :2].T
    np.testing.assert_allclose(rotated.eta[:, :2], expected, atol=1e-12)
    np.testing.assert_allclose(rotated.zeta, straight.zeta, atol=1e-15)


def test_viscous_u_saturates_towards_one_over_b():
    _, run = run_builtin("viscous")
    u_continuous = (1 / 0.3) * (1 - np.exp(-0.3 * run.t / 10.0))
    np.testing.assert_allclose(run.zeta[:, 0], u_continuous, atol=0.01)  # O(dt) scheme error
    assert np.all(np.diff(run.zeta[:, 0]) > 0) and run.zeta[-1, 0] < 1 / 0.3


def test_viscous_diagonal_ends_near_u_2_and_v_1_as_the_lecture_shows():
    _, run = run_builtin("viscous-diagonal")
    allowance = np.exp(-5.0)  # 100 s is five time constants m / b = 20 s
    u, v, r = run.zeta[-1]
    assert 0 < 2.0 - u <= 2.0 * allowance * 1.05
    assert 0 < 1.0 - v <= 1.0 * allowance * 1.05
    assert r == 0.0


def test_circle_tends_to_r_0_2_and_the_balance_of_n_and_friction():
    spec, run = run_builtin("circle")
    np.testing.assert_allclose(run.zeta[-1, 2], 0.1 / 0.5, rtol=1e-12)
    b, m, r = 0.5, 10.0, 0.2
    u_ss, v_ss = np.linalg.solve([[b, -m * r], [m * r, b]], [1.0, 0.5])
    np.testing.assert_allclose(steady_state(spec.robot, [1.0, 0.5, 0.1]), [u_ss, v_ss, r])
    # (u, v) relax as e^{-b t / m} while rotating at r: five time constants at 100 s
    distance = np.hypot(run.zeta[-1, 0] - u_ss, run.zeta[-1, 1] - v_ss)
    assert distance <= 1.25 * np.exp(-5.0) * np.hypot(u_ss, v_ss)
    # the path closes into a circle: its instantaneous centre of rotation, at
    # |(u, v)| / r to the left of the velocity, barely moves over the last 10 s
    late = run.t >= 90.0
    u, v, r_late = run.zeta[late].T
    heading = np.arctan2(v, u) + run.eta[late, 2]
    radius = np.hypot(u, v) / r_late
    centre = run.eta[late, :2] + radius[:, None] * np.column_stack([-np.sin(heading),
                                                                    np.cos(heading)])
    np.testing.assert_allclose(radius, np.hypot(u_ss, v_ss) / r, rtol=1.25 * np.exp(-4.5))
    assert np.ptp(centre, axis=0).max() < 0.03 * radius[-1]


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_rk4_on_the_lecture_runs_agrees_with_the_lecture_scheme_to_first_order(name):
    spec, lecture = run_builtin(name)
    options = replace(spec.options, method="rk4", dt=0.01)
    accurate = spec.model.simulate(spec.eta0, spec.zeta0, options, name=spec.name)
    scale = 1 + np.abs(accurate.eta[:, :2]).max()
    np.testing.assert_allclose(accurate.t, lecture.t, rtol=1e-12)
    assert np.abs(lecture.eta[:, :2] - accurate.eta[:, :2]).max() <= 0.05 * scale
