"""Wheel layouts: H against SPEC, power balance, motion patterns, allocation, bad layouts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given

from conftest import vectors
from wmrsim import ConfigError, Robot, simulate
from wmrsim.physics.wheels import (
    PRESETS,
    Wheel,
    WheelLayout,
    differential,
    layout_from,
    mecanum_4,
    omni_3,
    preset,
    skid_steer_4,
)
from wmrsim.sim.drives import WheelDrive

LAYOUTS = {name: preset(name) for name in PRESETS}


def test_mecanum_spin_matrix_is_the_spec_matrix():
    l, w, r = 0.3, 0.2, 0.05  # noqa: E741 - the half wheelbase of SPEC
    layout = mecanum_4(half_wheelbase=l, half_track=w, wheel_radius=r)
    expected = np.array([[1, -1, -(l + w)], [1, 1, l + w], [1, -1, l + w], [1, 1, -(l + w)]]) / r
    np.testing.assert_allclose(layout.spin_matrix, expected, atol=1e-12)
    assert layout.holonomic and layout.rank == 3


def test_differential_drive_is_the_spec_kinematics():
    b, r = 0.25, 0.08
    layout = differential(half_track=b, wheel_radius=r)
    u, yaw = 0.7, 0.4
    np.testing.assert_allclose(layout.spin_rates([u, 0.0, yaw]), [(u - b * yaw) / r,
                                                                  (u + b * yaw) / r])
    tau_left, tau_right = 1.5, 2.5
    np.testing.assert_allclose(layout.wrench([tau_left, tau_right]),
                               [(tau_right + tau_left) / r, 0.0, b * (tau_right - tau_left) / r])
    assert not layout.holonomic and layout.rank == 2


@pytest.mark.parametrize("name", ["differential", "skid-steer-4", "mecanum-4"])
def test_pure_forward_motion_spins_every_wheel_forward(name):
    spins = LAYOUTS[name].spin_rates([1.0, 0.0, 0.0])
    assert np.all(spins > 0)


def test_omni_3_spins_every_wheel_forward_for_a_positive_yaw_rate():
    layout = omni_3(radius=0.2, wheel_radius=0.05)
    np.testing.assert_allclose(layout.spin_rates([0, 0, 1.5]), 0.2 * 1.5 / 0.05)
    assert layout.holonomic


@pytest.mark.parametrize("name", PRESETS)
@given(zeta=vectors, torques=vectors)
def test_power_balance_sum_tau_w_phidot_equals_tau_dot_zeta(name, zeta, torques):
    layout = LAYOUTS[name]
    tau_w = np.resize(torques, len(layout))
    np.testing.assert_allclose(tau_w @ layout.spin_rates(zeta), layout.wrench(tau_w) @ zeta,
                               atol=1e-9 * (1 + np.abs(tau_w).max() * np.abs(zeta).max()) * 100)


def test_traction_forces_map_through_e():
    layout = LAYOUTS["mecanum-4"]
    forces = np.array([1.0, -2.0, 0.5, 3.0])
    np.testing.assert_allclose(layout.force_matrix @ forces, layout.wrench(forces * layout.radii))


@pytest.mark.parametrize(
    ("pattern", "motion"),
    [([1, 1, 1, 1], [1, 0, 0]), ([-1, 1, -1, 1], [0, 1, 0]), ([-1, 1, 1, -1], [0, 0, 1])],
)
def test_mecanum_torque_patterns_give_pure_motions(pattern, motion):
    """Equal torques: pure +x; the sideways pattern: pure +y; the rotation pattern: pure yaw."""
    layout = mecanum_4()
    tau = layout.wrench(pattern)
    nonzero = np.flatnonzero(motion)
    np.testing.assert_allclose(np.delete(tau, nonzero), 0.0, atol=1e-12)
    assert tau[nonzero[0]] > 0
    robot = Robot(mass=8.0, inertia=0.3)
    run = simulate(robot, wrench=WheelDrive(layout, np.array(pattern, dtype=float) * 0.1),
                   duration=2.0, dt=0.01, method="rk4")
    moved = np.delete(run.zeta[-1], nonzero)
    np.testing.assert_allclose(moved, 0.0, atol=1e-12)
    assert run.zeta[-1, nonzero[0]] > 0
    spins = np.column_stack([run.extra[f"phidot_{i}"] for i in range(1, 5)])
    np.testing.assert_allclose(layout.odometry(spins), run.zeta, atol=1e-12)  # odometry
    np.testing.assert_allclose(run.extra["tau_w_1"], 0.1 * pattern[0])


def test_omni_3_patterns_and_odometry():
    layout = omni_3()
    for zeta in ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.3, -0.2, 0.5]):
        np.testing.assert_allclose(layout.odometry(layout.spin_rates(zeta)), zeta, atol=1e-12)
    forward = layout.allocate([2.0, 0.0, 0.0]).torques
    np.testing.assert_allclose(layout.wrench(forward), [2.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("name", ["mecanum-4", "omni-3"])
@given(tau=vectors)
def test_allocation_delivers_the_wrench_within_limits(name, tau):
    layout = LAYOUTS[name]
    allocation = layout.allocate(tau)
    np.testing.assert_allclose(layout.force_matrix @ (allocation.torques / layout.radii), tau,
                               atol=1e-9)
    assert not allocation.saturated and np.abs(allocation.shortfall).max() < 1e-9


def test_saturation_scales_the_allocation_and_reports_the_shortfall():
    layout = mecanum_4(torque_limit=0.2)
    allocation = layout.allocate([20.0, 5.0, 1.0])
    assert allocation.saturated
    assert np.abs(allocation.torques).max() == pytest.approx(0.2)
    direction = allocation.delivered / np.linalg.norm(allocation.delivered)
    np.testing.assert_allclose(direction, np.array([20.0, 5.0, 1.0]) / np.linalg.norm(
        [20.0, 5.0, 1.0]), atol=1e-12)
    np.testing.assert_allclose(allocation.delivered + allocation.shortfall, [20.0, 5.0, 1.0])


def test_a_differential_drive_cannot_push_sideways():
    layout = differential()
    with pytest.raises(ConfigError, match="F_y is out of reach"):
        layout.allocate([1.0, 0.5, 0.0], exact=True)
    best = layout.allocate([1.0, 0.5, 0.0])
    np.testing.assert_allclose(best.delivered, [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(best.shortfall, [0.0, 0.5, 0.0], atol=1e-12)
    with pytest.raises(ConfigError, match="omni or mecanum"):
        WheelDrive(layout, [1.0, 1.0])


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: Wheel((0, 0), gamma=math.pi / 2, kind="mecanum"), "90 deg"),
        (lambda: Wheel((0, 0), gamma=-math.pi / 2, kind="mecanum"), "90 deg"),
        (lambda: Wheel((0, 0), radius=0.0), "radius"),
        (lambda: Wheel((0, 0), kind="track"), "kind"),
        (lambda: Wheel((0, 0), gamma=0.3, kind="omni"), "gamma"),
        (lambda: WheelLayout((Wheel((0, 0)),)), "from 2 to 32 wheels"),
        (lambda: preset("tricycle"), "layout"),
        (lambda: preset("differential", wheelbase=1.0), "dimensions"),
        (lambda: layout_from([{"position": [0, 0]}, {"position": [0, 1], "radius": -1}]),
         r"wheels\[1\].radius"),
        (lambda: mecanum_4().wrench([1.0, 2.0]), "4 torques"),
        (lambda: WheelDrive(mecanum_4(), [1.0, 2.0, 3.0]), "wheel_torques"),
    ],
)
def test_bad_layouts_are_clear_errors(build, match):
    with pytest.raises(ConfigError, match=match):
        build()


def test_skid_steer_kinematics_rank_and_numbering():
    layout = skid_steer_4(half_wheelbase=0.3, half_track=0.2, wheel_radius=0.1)
    np.testing.assert_allclose(layout.spin_rates([0.0, 0.0, 1.0]), [-2.0, 2.0, 2.0, -2.0])
    assert layout.rank == 2 and not layout.holonomic


def test_wheel_forces_add_up_to_the_body_force():
    layout = mecanum_4()
    run = simulate(Robot(mass=8.0, inertia=0.3), wrench=WheelDrive(layout, [0.1, -0.2, 0.3, 0.05]),
                   duration=1.0, dt=0.01, method="rk4")
    forces = layout.wheel_forces(run.extra)
    np.testing.assert_allclose(forces.sum(axis=1), run.tau[:, :2], atol=1e-12)
    positions = np.array([w.position for w in layout.wheels])
    moments = (positions[None, :, 0] * forces[:, :, 1] - positions[None, :, 1] * forces[:, :, 0])
    np.testing.assert_allclose(moments.sum(axis=1), run.tau[:, 2], atol=1e-12)
    assert layout.wheel_forces({}) is None


def brute_force_fraction(layout, tau, limit, points=801):
    """The largest alpha with H^T x = alpha tau, |x_i| <= limit, by a grid over the box.

    H^T x parallel to tau is two linear equations: x_1 .. x_{n-2} on a grid, the last
    two solved for; kept when inside the box. Independent of the LP and of pinv."""
    h_t = layout.spin_matrix.T
    tau = np.asarray(tau, dtype=float)
    across = np.linalg.svd(tau[None, :])[2][1:]  # 2 x 3, orthonormal, perpendicular to tau
    free, solved = across @ h_t[:, :-2], across @ h_t[:, -2:]
    grid = np.linspace(-limit, limit, points)
    axes = np.meshgrid(*[grid] * (len(layout) - 2), indexing="ij")
    x_free = np.stack([a.ravel() for a in axes])
    x_last = np.linalg.solve(solved, -free @ x_free)
    x = np.vstack([x_free, x_last])
    inside = np.all(np.abs(x_last) <= limit, axis=0)
    alpha = tau @ (h_t @ x) / (tau @ tau)
    keep = inside & (alpha >= 0)
    best = int(np.argmax(np.where(keep, alpha, -np.inf)))
    return float(min(alpha[best], 1.0)), x[:, best]


@pytest.mark.parametrize("tau", [[20.0, 5.0, 1.0], [5.0, -8.0, 2.0], [0.5, 0.2, 9.0],
                                 [-30.0, 30.0, -3.0]])
@pytest.mark.parametrize("name", ["mecanum-4", "omni-3"])
def test_saturated_allocation_delivers_the_most_the_limits_allow(name, tau):
    limit = 0.2
    layout = preset(name, torque_limit=limit)
    allocation = layout.allocate(tau)
    best, _ = brute_force_fraction(layout, tau, limit, points=801 if name == "mecanum-4"
                                   else 200001)
    uniform = 1.0 / np.max(np.abs(np.linalg.pinv(layout.spin_matrix.T) @ tau) / limit)
    assert allocation.saturated == (best < 1.0)
    assert allocation.fraction >= best - 1e-9  # at least as good as any grid point
    assert allocation.fraction <= best + 2e-3 * best  # and the grid comes within its spacing
    assert allocation.fraction >= uniform - 1e-12
    np.testing.assert_allclose(allocation.delivered, allocation.fraction * np.array(tau),
                               atol=1e-9)
    assert np.abs(allocation.torques).max() <= limit * (1 + 1e-12)


def test_the_best_allocation_takes_the_least_norm_among_the_optimal_torques():
    """mecanum-4: one redundant wheel. Along the null-space direction the optimal torques
    form an interval; the chosen ones are its point of least norm (checked on a fine
    scan of that interval)."""
    from scipy.linalg import null_space

    layout = mecanum_4(torque_limit=0.2)
    tau = np.array([20.0, 5.0, 1.0])
    allocation = layout.allocate(tau)
    assert allocation.fraction > 0.63  # the uniform scaling gives 0.588
    column = null_space(layout.spin_matrix.T)[:, 0]
    scan = allocation.torques[:, None] + np.linspace(-0.5, 0.5, 100001)[None, :] * column[:, None]
    feasible = np.all(np.abs(scan) <= 0.2 + 1e-12, axis=0)
    norms = np.linalg.norm(scan[:, feasible], axis=0)
    assert np.linalg.norm(allocation.torques) <= norms.min() + 1e-12


def test_a_layout_without_limits_or_within_them_keeps_the_least_norm_torques():
    layout = mecanum_4()
    allocation = layout.allocate([20.0, 5.0, 1.0])
    assert allocation.fraction == 1.0 and not allocation.saturated
    np.testing.assert_allclose(allocation.torques,
                               np.linalg.pinv(layout.spin_matrix.T) @ [20.0, 5.0, 1.0])
