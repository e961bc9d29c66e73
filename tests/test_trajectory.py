"""The Trajectory result: derived signals, saving and loading, blow-ups and warnings."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import LECTURE_ROBOT, OFFSET_ROBOT
from wmrsim import (
    ConfigError,
    Robot,
    SimulationError,
    SineWrench,
    Trajectory,
    WmrsimWarning,
    simulate,
)
from wmrsim.io.formats import atomic_write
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


def test_npz_round_trip_is_lossless(run, tmp_path):
    loaded = Trajectory.load(run.save(tmp_path / "run.npz"))
    for key in ("t", "eta", "zeta", "zeta_dot", "tau"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(run, key))
    assert loaded.robot == run.robot and loaded.method == "rk4" and loaded.name == "rich"


def test_csv_has_the_documented_header_and_round_trips(run, tmp_path):
    path = run.to_csv(tmp_path / "trajectory.csv")
    assert path.read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    loaded = Trajectory.load(path)
    np.testing.assert_array_equal(loaded.eta, run.eta)
    np.testing.assert_array_equal(loaded.tau, run.tau)


def test_to_dataframe_has_one_row_per_stored_step(run):
    frame = run.to_dataframe()
    assert list(frame.columns) == list(CSV_COLUMNS)
    assert len(frame) == len(run) == 5001
    np.testing.assert_array_equal(frame["r"].to_numpy(), run.zeta[:, 2])


def test_a_blow_up_names_time_step_and_component_and_keeps_the_good_part():
    """Explicit Euler, no friction, fast spin: |(u, v)| grows by sqrt(1 + (r dt)^2) a step."""
    with pytest.raises(SimulationError) as caught:
        simulate(LECTURE_ROBOT, zeta0=[1.0, 0.0, 10.0], duration=100.0, dt=1.0, method="euler")
    error = caught.value
    growth = np.sqrt(1 + 10.0**2)  # |(u, v)| starts at 1 m/s and passes 1e10 after ~10 steps
    expected_step = int(np.ceil(np.log(1e10) / np.log(growth)))
    assert error.step in (expected_step - 1, expected_step, expected_step + 1)
    assert error.time == pytest.approx(float(error.step))
    assert error.component is not None and "(" in error.component
    partial = error.trajectory
    assert partial.status == "failed" and not partial.success
    assert len(partial) == error.step and np.all(np.isfinite(partial.eta))
    assert f"t = {error.time:.6g} s" in str(error) and "reduce dt" in str(error)


def test_adaptive_methods_stop_at_a_blow_up_too():
    def unstable(t, eta, zeta):
        return [100.0 * zeta[0], 0.0, 0.0]  # u grows as e^{10 t}

    with pytest.raises(SimulationError) as caught:
        simulate(LECTURE_ROBOT, zeta0=[1, 0, 0], wrench=unstable, duration=10.0, dt=0.01,
                 method="dop853", output_dt=0.01)
    error = caught.value
    assert error.time == pytest.approx(np.log(1e10) / 10.0, rel=1e-3)
    assert error.component == "zeta[0] (u)"
    assert error.trajectory.t[-1] <= error.time and np.all(np.abs(error.trajectory.zeta) < 1e10)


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


def test_a_failed_write_leaves_the_earlier_file_intact(tmp_path):
    path = tmp_path / "trajectory.csv"
    path.write_text("earlier results\n")
    with pytest.raises(RuntimeError):
        with atomic_write(path) as stream:
            stream.write("half of a new file")
            raise RuntimeError("disk full")
    assert path.read_text() == "earlier results\n"
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.csv"]
