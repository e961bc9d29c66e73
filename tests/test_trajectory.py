"""The Trajectory result: derived signals, saving and loading, blow-ups and warnings."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import LECTURE_ROBOT, OFFSET_ROBOT
from wmrsim import (
    ConfigError,
    Robot,
    SineWrench,
    Trajectory,
    WmrsimWarning,
    simulate,
)
from wmrsim.physics.kinematics import rotation
from wmrsim.sim.trajectory import CSV_COLUMNS


@pytest.fixture(scope="module")
def run():
    wrench = SineWrench(offset=[1.0, 0.2, 0.1], amplitude=[0.5, 0.5, 0.05], omega=[1, 2, 3],
                        phase=[0, 0, 0])
    return simulate(OFFSET_ROBOT, [1, 2, 0.5], [0.1, 0.0, 0.2], wrench, duration=5.0, dt=1e-3,
                    method="rk4", output_dt=1e-3, name="rich")


def test_inertial_signals_are_the_rotated_body_signals(run):
    k = 1234
    j = rotation(run.eta[k, 2])
    np.testing.assert_allclose(run.tau_eta[k], j @ run.tau[k], atol=1e-14)
    np.testing.assert_allclose(run.eta_dot[k], j @ run.zeta[k], atol=1e-14)
    # eta_dot from the trajectory matches the time derivative of eta
    numeric = np.gradient(run.eta, run.t, axis=0)
    np.testing.assert_allclose(run.eta_dot[1:-1], numeric[1:-1], atol=1e-5)


def test_energy_balance_with_friction_closes(run):
    """T(t) - T(0) = W_in + W_friction (trapezoidal works): residual at quadrature level."""
    assert np.abs(run.cumulative_work(run.friction_power)).max() > 0.1
    assert np.abs(run.energy_residual).max() < 1e-6



def test_to_dataframe_has_one_row_per_stored_step(run):
    frame = run.to_dataframe()
    assert list(frame.columns) == list(CSV_COLUMNS)
    assert len(frame) == len(run) == 5001
    np.testing.assert_array_equal(frame["r"].to_numpy(), run.zeta[:, 2])


def test_a_large_dt_for_the_friction_is_warned_about_and_recorded():
    robot = Robot(mass=1.0, inertia=0.1, viscous=(1.0, 1.0, 1.0))
    with pytest.warns(WmrsimWarning, match=r"dt \* lambda_max"):
        run = simulate(robot, wrench=[1, 0, 0], duration=10.0, dt=0.15)
    assert run.warnings and "implicit_damping" in run.warnings[0]


def test_bad_trajectory_arrays_and_paths_are_rejected(tmp_path):
    with pytest.raises(ConfigError, match="eta"):
        Trajectory(np.zeros(3), np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((3, 3)),
                   np.zeros((3, 3)))
    run = simulate(LECTURE_ROBOT, duration=0.2)
    with pytest.raises(ConfigError, match=".npz"):
        run.save(tmp_path / "run.pickle")
    with pytest.raises(ConfigError, match="existing"):
        Trajectory.load(tmp_path / "missing.npz")




def test_the_work_trapezoid_takes_the_left_limit_at_an_input_jump():
    """Power 1 W before t = 5 s and 3 W from it, rows every second: 20 J at t = 10 s exactly
    when the jump is known (the plain trapezoid makes 21 J), linear powers stay exact."""
    t = np.arange(11.0)
    zeros = np.zeros((11, 3))
    plain = Trajectory(t, zeros, zeros, zeros, zeros)
    jumping = Trajectory(t, zeros, zeros, zeros, zeros, jumps=(5.0, 7.5))  # 7.5: no row
    step = np.where(t < 5.0, 1.0, 3.0)
    assert plain.cumulative_work(step)[-1] == pytest.approx(21.0)
    assert jumping.cumulative_work(step)[-1] == pytest.approx(20.0)
    np.testing.assert_allclose(jumping.cumulative_work(2.0 * t), t**2)
