"""Coulomb friction ``-c tanh(zeta / eps)``: closed forms, energy, the inverse round trip,
the steady state, and where it is refused (the compiled kernels and batches)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from wmrsim import Robot, differential, simulate, simulate_batch, simulate_differential
from wmrsim.errors import ConfigError
from wmrsim.io.scenario import parse_scenario, prepare_run
from wmrsim.physics.dynamics import (
    coulomb_jacobian,
    coulomb_wrench,
    forward_dynamics,
    friction_wrench,
    inverse_dynamics,
    steady_state,
)
from wmrsim.sim.trajectory import MECHANICAL_WORKS

ROBOT = Robot(mass=10.0, inertia=0.2, com=(0.05, -0.03), viscous=(0.5, 0.8, 0.1),
              coulomb=(2.0, 3.0, 0.4), smoothing=0.01)


def test_the_friction_is_viscous_plus_a_smooth_sign():
    zeta = np.array([[1.0, -0.005, 0.3], [0.0, 0.02, -1.0]])
    expected = -zeta * [0.5, 0.8, 0.1] - np.array([2.0, 3.0, 0.4]) * np.tanh(zeta / 0.01)
    assert friction_wrench(ROBOT, zeta) == pytest.approx(expected, rel=1e-15)
    assert coulomb_wrench(ROBOT, [1.0, -1.0, 0.0]) == pytest.approx(
        [-2.0 * math.tanh(100), 3.0 * math.tanh(100), 0.0], rel=1e-15)
    # its Jacobian against central differences
    point, h = np.array([0.004, -0.003, 0.002]), 1e-7
    numeric = np.column_stack([(coulomb_wrench(ROBOT, point + h * e)
                                - coulomb_wrench(ROBOT, point - h * e)) / (2 * h)
                               for e in np.eye(3)])
    assert -numeric == pytest.approx(coulomb_jacobian(ROBOT, point), rel=1e-6)
    assert Robot().has_friction is False and Robot(coulomb=1.0).has_friction
    assert Robot(coulomb=1.0).coulomb == (1.0, 1.0, 1.0)


def test_sliding_under_a_force_above_the_friction_level_follows_the_closed_form():
    """u >> eps all along: tanh = 1 to round-off, so m u' = F - c - b u exactly:
    u(t) = u_s + (u0 - u_s) exp(-b t / m), u_s = (F - c) / b."""
    robot = Robot(mass=10.0, inertia=0.1, viscous=0.5, coulomb=(2.0, 0.0, 0.0))
    run = simulate(robot, wrench=[3.0, 0.0, 0.0], zeta0=[1.0, 0.0, 0.0], duration=20.0,
                   dt=0.01, method="rk4")
    exact = 2.0 + (1.0 - 2.0) * np.exp(-0.5 * run.t / 10.0)
    assert np.abs(run.zeta[:, 0] - exact).max() < 1e-10
    assert np.abs(run.zeta[:, 1:]).max() == 0.0


def test_a_coasting_robot_stops_where_dry_friction_says():
    """No input, no viscous friction: u falls at c/m = 0.2 m/s^2 and stops after u0 m / c =
    5 s, 2.5 m on (then it is held within the smooth sign's eps)."""
    robot = Robot(mass=10.0, inertia=0.1, coulomb=(2.0, 2.0, 0.0), smoothing=1e-3)
    run = simulate(robot, zeta0=[1.0, 0.0, 0.0], duration=8.0, dt=1e-3, method="rk4")
    half = np.searchsorted(run.t, 2.5)
    assert run.zeta[half, 0] == pytest.approx(0.5, abs=1e-9)
    assert abs(run.zeta[-1, 0]) < 1e-3
    assert run.eta[-1, 0] == pytest.approx(2.5, abs=2e-3)


@pytest.mark.parametrize("frame", ["body", "inertial"])
def test_the_energy_balance_counts_the_coulomb_work(frame):
    wrench = {"type": "sine", "offset": [1.0, 0.5, 0.05], "amplitude": [4.0, 3.0, 0.6],
              "omega": [0.7, 1.1, 1.3], "phase": [0.0, 0.4, 1.0]}
    from wmrsim.sim.inputs import SineWrench

    sine = SineWrench(wrench["offset"], wrench["amplitude"], wrench["omega"], wrench["phase"])
    run = simulate(ROBOT, wrench=sine, duration=8.0, dt=2e-3, method="rk4", frame=frame)
    # the integrated friction work against the trapezoid of friction . zeta at every row
    friction = np.sum(friction_wrench(ROBOT, run.zeta) * run.zeta, axis=1)
    trapezoid = np.concatenate([[0.0], np.cumsum(0.5 * (friction[1:] + friction[:-1])
                                                 * np.diff(run.t))])
    assert run.work["W_viscous"] == pytest.approx(trapezoid, abs=2e-4 * np.abs(trapezoid).max())
    assert run.work["W_viscous"][-1] < 0
    assert np.abs(run.energy_residual).max() < 1e-8 * np.abs(run.work["W_input"]).max()
    assert set(MECHANICAL_WORKS) >= {"W_input", "W_viscous"}


def test_inverse_dynamics_cancels_the_coulomb_term():
    rng = np.random.default_rng(3)
    zeta, zeta_dot = rng.normal(size=(50, 3)) * 0.05, rng.normal(size=(50, 3))
    tau = inverse_dynamics(ROBOT, zeta, zeta_dot)
    assert forward_dynamics(ROBOT, zeta, tau) == pytest.approx(zeta_dot, rel=1e-10, abs=1e-12)


def test_the_steady_state_is_where_a_long_run_settles():
    zeta = steady_state(ROBOT, [5.0, 0.0, 0.3])
    assert zeta is not None
    run = simulate(ROBOT, wrench=[5.0, 0.0, 0.3], duration=400.0, dt=0.01, method="rk4",
                   output_dt=1.0)
    assert run.zeta[-1] == pytest.approx(zeta, rel=1e-6, abs=1e-8)


def test_a_differential_drive_with_dry_friction_balances_its_energy():
    robot = Robot(mass=8.0, inertia=0.15, com=(0.1, 0.0), viscous=(0.3, 0.3, 0.05),
                  coulomb=(1.5, 0.0, 0.2), smoothing=0.02)
    for form in ("reduced", "multiplier"):
        run = simulate_differential(robot, differential(0.15, 0.05), [0.3, 0.5], duration=4.0,
                                    dt=2e-3, form=form)
        assert np.abs(run.energy_residual).max() < 1e-7 * np.abs(run.work["W_input"]).max()
        assert run.work["W_viscous"][-1] < 0


@pytest.mark.slow
def test_a_differential_drive_pushed_straight_settles_at_the_dry_friction_balance():
    """A constant torque above the dry friction: the forward speed reaches the balance
    ``(tau_L + tau_R) / r_w = b_u u + c_u tanh(u / eps)`` with the wheels kept straight
    (time constant m / b_u = 4 s: 60 s is 15 of them)."""
    robot = Robot(mass=8.0, inertia=0.15, com=(0.1, 0.0), viscous=(2.0, 0.3, 0.05),
                  coulomb=(1.5, 0.0, 0.2), smoothing=0.02)
    straight = simulate_differential(robot, differential(0.15, 0.05), [0.1, 0.1],
                                     duration=60.0, dt=0.01, output_dt=1.0)
    u = straight.zeta[-1, 0]
    assert 4.0 == pytest.approx(2.0 * u + 1.5 * math.tanh(u / 0.02), rel=1e-6)
    assert np.abs(straight.zeta[:, 2]).max() == 0.0


def test_the_compiled_paths_refuse_coulomb_friction_and_say_why():
    with pytest.raises(ConfigError, match="Coulomb friction .the compiled kernels hold "
                                          "viscous friction only"):
        simulate(ROBOT, wrench=[1.0, 0.0, 0.0], duration=1.0, dt=0.01, method="rk4",
                 engine="compiled")
    with pytest.raises(ConfigError, match=r"robots\[1\]\.coulomb: got \[1.0, 1.0, 1.0\]; "
                                          "expected no Coulomb friction in a batch"):
        simulate_batch([Robot(), Robot(coulomb=1.0)], wrench=[1.0, 0.0, 0.0], duration=1.0)
    # the automatic engine runs it on the reference path, which matches radau
    auto = simulate(ROBOT, wrench=[2.0, 1.0, 0.1], duration=5.0, dt=1e-3, method="rk4")
    radau = simulate(ROBOT, wrench=[2.0, 1.0, 0.1], duration=5.0, method="radau", rtol=1e-10,
                     atol=1e-12)
    assert auto.zeta[-1] == pytest.approx(radau.zeta[-1], rel=1e-6, abs=1e-9)


def test_a_large_step_for_the_sign_slope_is_warned_about():
    with pytest.warns(Warning, match="Coulomb friction's slope at rest .* a larger "
                                     "friction.smoothing, or method radau"):
        simulate(ROBOT, wrench=[1.0, 0.0, 0.0], duration=1.0, dt=0.05)


def test_scenario_files_take_coulomb_and_smoothing(tmp_path):
    data = {"name": "dry", "robot": {"mass": 10.0, "inertia": 0.2},
            "friction": {"viscous": 0.5, "coulomb": [2.0, 3.0, 0.4], "smoothing": 0.02},
            "input": {"wrench": [3.0, 0.0, 0.0]},
            "simulation": {"duration": 1.0, "dt": 0.01, "method": "rk4"}}
    path = tmp_path / "dry.yaml"
    path.write_text(yaml.safe_dump(data))
    scenario, run = prepare_run(str(path))
    assert run.model.robot.coulomb == (2.0, 3.0, 0.4) and run.model.robot.smoothing == 0.02
    assert parse_scenario(scenario.resolved()).friction.coulomb == [2.0, 3.0, 0.4]
    for friction, expected in [({"coulomb": [1.0, -2.0, 0.0]}, "friction.coulomb[1]: got -2.0"),
                               ({"coulomb": [1.0, 2.0]}, "friction.coulomb"),
                               ({"coulomb": float("nan")}, "friction.coulomb"),
                               ({"smoothing": 0.0}, "friction.smoothing: got 0.0"),
                               ({"smoothing": "fast"}, "friction.smoothing")]:
        path.write_text(yaml.safe_dump({**data, "friction": friction}))
        with pytest.raises(ConfigError) as refused:
            prepare_run(str(path))
        assert expected in str(refused.value), (friction, str(refused.value))
