"""The stepping layer: the time grid, blow-ups reported with time, step and component."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import LECTURE_ROBOT, OFFSET_ROBOT
from wmrsim import ConfigError, SimulationError, simulate
from wmrsim.sim.integrators import OdeProblem
from wmrsim.sim.stepping import DIVERGENCE_LIMIT, Divergence, TimeGrid, integrate_problem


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


def test_the_grid_has_whole_steps_a_short_last_one_and_aligned_switches():
    grid = TimeGrid.build(1.05, 0.1, 0.2, breakpoints=(0.3 + 1e-12,))
    assert grid.n_steps == 11 and grid.stride == 2
    times = grid.step_times()
    assert times[-1] == 1.05 and times[3] == 0.3 + 1e-12  # moved onto the switch
    np.testing.assert_array_equal(grid.stored_steps(), [0, 2, 4, 6, 8, 10, 11])
    assert TimeGrid.build(1.0, 0.1, None).stored_steps().size == 11


@pytest.mark.parametrize(("duration", "dt", "output_dt", "path"), [
    (1.0, 0.0, None, "dt"), (0.05, 0.1, None, "duration"), (1.0, 0.1, 0.15, "output_dt"),
    (1.0, 0.1, 0.05, "output_dt"), (float("nan"), 0.1, None, "duration"),
])
def test_bad_grids_name_the_option(duration, dt, output_dt, path):
    with pytest.raises(ConfigError) as caught:
        TimeGrid.build(duration, dt, output_dt)
    assert caught.value.path == path


@pytest.mark.parametrize("method", ["euler", "rk4", "rk45"])
def test_a_problem_of_its_own_integrates_to_its_closed_form(method):
    """x' = -2 x: x(t) = exp(-2 t); the stepping layer needs no robot."""
    problem = OdeProblem(lambda t, x: -2.0 * x, 1, lambda x: np.zeros(1))
    run = integrate_problem(problem, method, np.array([1.0, 3.0]), TimeGrid.build(1.0, 1e-3, 0.1),
                            rtol=1e-10, atol=1e-12)
    tolerance = {"euler": 3e-3, "rk4": 1e-12, "rk45": 1e-8}[method]
    np.testing.assert_allclose(run.states[:, 1], 3.0 * np.exp(-2.0 * run.times), rtol=tolerance)
    assert run.failure is None and method in run.message


def test_a_blow_up_is_named_by_the_problem_s_own_states():
    grow = OdeProblem(lambda t, x: np.array([0.0, 50.0 * x[1]]), 1, lambda x: np.zeros(1),
                      state_names=("height (m)", "speed (m/s)"))
    run = integrate_problem(grow, "euler", np.array([0.0, 1.0]), TimeGrid.build(10.0, 0.1, None))
    assert isinstance(run.failure, Divergence) and run.failure.component == "speed (m/s)"
    # explicit Euler multiplies the speed by 1 + 50 dt = 6 a step: 6^12 < 1e10 < 6^13
    assert abs(run.failure.value) > DIVERGENCE_LIMIT and run.failure.step == 13
    assert "speed (m/s) became" in run.failure.message()
    unnamed = OdeProblem(grow.rhs, 1, grow.position_rate)
    failure = integrate_problem(unnamed, "euler", np.array([0.0, 1.0]),
                                TimeGrid.build(10.0, 0.1, None)).failure
    assert failure.component == "x[1]"
    error = failure.error()
    assert isinstance(error, SimulationError) and error.step == 13


def test_a_long_run_that_stores_few_rows_runs_in_bounded_memory():
    """Step times are computed from their index: an array of them would take 8 bytes a step."""
    import tracemalloc

    robot, engine, steps = OFFSET_ROBOT, "compiled", 10_000_000
    simulate(robot, wrench=[1.0, 0.5, 0.1], duration=1.0, dt=1e-3, method="rk4", engine=engine)
    tracemalloc.start()
    try:
        run = simulate(robot, wrench=[1.0, 0.5, 0.1], duration=steps * 1e-3, dt=1e-3,
                       output_dt=steps * 1e-4, method="rk4", engine=engine)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(run) == 11 and run.t[-1] == pytest.approx(steps * 1e-3)
    assert peak < 0.1 * 8 * steps, f"{peak / 1e6:.1f} MB for {steps} steps"


def test_a_run_that_would_not_fit_is_refused_before_anything_is_allocated():
    with pytest.raises(ConfigError) as caught:
        simulate(LECTURE_ROBOT, duration=1e4, dt=1e-5)  # 1e9 rows of 12 numbers: ~90 GiB
    message = str(caught.value)
    assert caught.value.path == "output_dt" and "GiB" in message and "shorter duration" in message
    with pytest.raises(ConfigError) as caught:  # 1e12 steps: refused whatever is stored
        simulate(LECTURE_ROBOT, duration=1e6, dt=1e-6, output_dt=1e5)
    assert caught.value.path == "duration" and "1e+12 steps" in str(caught.value)


def test_an_adaptive_run_stops_when_its_evaluation_budget_is_spent(monkeypatch):
    """A tolerance too tight for the duration ends as a failed run naming the budget, at the
    time the solver had reached, instead of running for hours."""
    import wmrsim
    from wmrsim.sim import stepping

    monkeypatch.setattr(stepping, "MAX_EVALUATIONS", 3000)
    with pytest.raises(wmrsim.SimulationError, match="more than 3e\\+03 right-hand-side") as info:
        wmrsim.simulate(wmrsim.Robot(), wrench=[1, 0, 0.1], duration=1e4, dt=1.0, method="rk45",
                        rtol=1e-12, atol=1e-14, output_dt=1e3)
    assert 0 < info.value.time < 1e4
    assert info.value.trajectory.status == "failed"


def test_a_run_of_more_than_the_step_limit_is_refused_before_it_starts():
    from wmrsim.sim.stepping import MAX_STEPS

    with pytest.raises(ConfigError, match="duration.*1e\\+12 steps.*a larger dt"):
        TimeGrid.build(1e9, 1e-3, None)
    assert TimeGrid.build(MAX_STEPS * 1e-3, 1e-3, 1.0).n_steps == MAX_STEPS
