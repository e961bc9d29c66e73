"""Input wrenches: schedule semantics, stage-time evaluation, tables and callables."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import LECTURE_ROBOT
from wmrsim import ConfigError, PiecewiseWrench, SineWrench, TableWrench, simulate
from wmrsim.sim.inputs import (
    CONSTANT,
    PIECEWISE,
    SINE,
    TABLE,
    Schedule,
    as_wrench,
    values_at,
    wrench_at,
)

STATE = (np.zeros(3), np.zeros(3))


def test_piecewise_holds_each_value_on_its_half_open_interval_and_is_zero_before():
    wrench = PiecewiseWrench(times=[1.0, 3.0], values=[[1, 0, 0], [0, 0, 0.5]])
    assert np.all(wrench(0.999, *STATE) == 0)
    np.testing.assert_array_equal(wrench(1.0, *STATE), [1, 0, 0])
    np.testing.assert_array_equal(wrench(2.999, *STATE), [1, 0, 0])
    np.testing.assert_array_equal(wrench(3.0, *STATE), [0, 0, 0.5])
    np.testing.assert_array_equal(wrench(1e6, *STATE), [0, 0, 0.5])


@pytest.mark.parametrize(("switch", "dt"), [(2.0, 0.01), (0.3, 0.1), (0.7, 0.1)])
@pytest.mark.parametrize("method", ["rk4", "euler", "semi-implicit-euler"])
def test_piecewise_push_gives_the_impulse_momentum_result(switch, dt, method):
    """F_x = 2 N on [0, T) then 0: u = 2 T / 10 m/s afterwards (no friction), exactly.

    0.3 and 0.7 are not multiples of 0.1 in binary: the step grid must still
    switch on the boundary, and rk4's last stage must see the value of its step.
    """
    wrench = PiecewiseWrench(times=[0.0, switch], values=[[2, 0, 0], [0, 0, 0]])
    run = simulate(LECTURE_ROBOT, wrench=wrench, duration=3.0, dt=dt, method=method)
    after = run.t >= switch
    np.testing.assert_allclose(run.zeta[after, 0], 0.2 * switch, rtol=1e-12)
    np.testing.assert_array_equal(run.tau[after, 0], 0.0)
    if method == "rk4":  # the position is a quadratic then a line: rk4 is exact
        x_end = 0.5 * 0.2 * switch**2 + 0.2 * switch * (3.0 - switch)
        np.testing.assert_allclose(run.eta[-1, 0], x_end, rtol=1e-12)


def test_sine_is_evaluated_at_the_stage_times():
    """u(t) = (A/omega)(1 - cos(omega t)) for F_x = A sin(omega t): rk4 error is O(dt^4)."""
    wrench = SineWrench(offset=[0, 0, 0], amplitude=[10.0, 0, 0], omega=[2.0, 1, 1],
                        phase=[0, 0, 0])
    run = simulate(LECTURE_ROBOT, wrench=wrench, duration=5.0, dt=0.05, method="rk4")
    np.testing.assert_allclose(run.zeta[:, 0], (1.0 / 2.0) * (1 - np.cos(2.0 * run.t)), atol=1e-7)
    np.testing.assert_allclose(run.tau[:, 0], 10.0 * np.sin(2.0 * run.t), atol=1e-12)


def test_table_interpolates_linearly_and_reads_csv(tmp_path):
    path = tmp_path / "inputs.csv"
    path.write_text("t,Fx,Fy,Mz\n0,0,0,0\n2,4,0,0\n4,4,-2,1\n")
    table = TableWrench.from_csv(path)
    np.testing.assert_allclose(table(3.0, *STATE), [4, -1, 0.5])
    np.testing.assert_allclose(table(10.0, *STATE), [4, -2, 1])
    # a ramp F_x = 2 t on a 10 kg body: u = t^2 / 10 (rk4 integrates the ramp exactly)
    run = simulate(LECTURE_ROBOT, wrench=table, duration=2.0, dt=0.1, method="rk4")
    np.testing.assert_allclose(run.zeta[:, 0], run.t**2 / 10.0, atol=1e-12)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("time,Fx,Fy,Mz\n0,0,0,0\n1,0,0,0\n", "header"),
        ("t,Fx,Fy,Mz\n0,0,0,0\n1,x,0,0\n", "data row 2"),
        ("t,Fx,Fy,Mz\n0,0,0,0\n1,0,0\n", "data row 2"),
        ("t,Fx,Fy,Mz\n1,0,0,0\n0,0,0,0\n", "strictly increasing"),
        ("t,Fx,Fy,Mz\n", "strictly increasing"),
    ],
)
def test_bad_tables_are_reported_with_file_row_and_fix(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        TableWrench.from_csv(path)


def test_missing_table_file_is_named():
    with pytest.raises(ConfigError, match="nowhere.csv"):
        TableWrench.from_csv("nowhere.csv")


def test_callable_inputs_receive_the_state_and_are_checked():
    seen = []

    def law(t, eta, zeta):
        seen.append(t)
        return [-2.0 * zeta[0], 0.0, 0.0]

    run = simulate(LECTURE_ROBOT, zeta0=[1.0, 0, 0], wrench=law, duration=1.0, dt=0.01,
                   method="rk4")
    np.testing.assert_allclose(run.zeta[:, 0], np.exp(-0.2 * run.t), rtol=1e-9)
    assert 0.005 in seen  # the rk4 mid-stage
    with pytest.raises(ConfigError, match="returning 3 finite numbers"):
        simulate(LECTURE_ROBOT, wrench=lambda t, eta, zeta: [1.0, 2.0])


def test_a_law_that_writes_into_its_state_does_not_change_the_run():
    def meddling(t, eta, zeta):
        eta[:], zeta[:] = 99.0, 99.0  # the integrator's state must not see this
        return [0.0, 0.0, 0.0]

    run = simulate(LECTURE_ROBOT, zeta0=[1.0, 0, 0], wrench=meddling, duration=1.0, dt=0.01,
                   method="rk4")
    free = simulate(LECTURE_ROBOT, zeta0=[1.0, 0, 0], duration=1.0, dt=0.01, method="rk4")
    np.testing.assert_allclose(run.eta, free.eta, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: PiecewiseWrench(times=[0, 1], values=[[1, 0, 0]]), "values"),
        (lambda: PiecewiseWrench(times=[1, 0], values=[[1, 0, 0], [0, 0, 0]]), "times"),
        (lambda: SineWrench(offset=[0, 0], amplitude=[0, 0, 0], omega=[0, 0, 0],
                            phase=[0, 0, 0]), "offset"),
        (lambda: as_wrench([1.0, np.nan, 0.0]), "wrench"),
        (lambda: as_wrench("push"), "wrench"),
    ],
)
def test_bad_inputs_name_the_field(factory, match):
    with pytest.raises(ConfigError, match=match):
        factory()


@pytest.mark.parametrize("kind", [CONSTANT, PIECEWISE, SINE, TABLE])
def test_values_at_is_wrench_at_for_three_channels(kind):
    rng = np.random.default_rng(kind)
    times = np.sort(rng.uniform(0, 10, 6))
    values = rng.normal(size=(6, 3))
    for t in np.linspace(-1, 11, 37):
        np.testing.assert_allclose(values_at(kind, times, values, t),
                                   wrench_at(kind, times, values, t), rtol=1e-15)


def test_a_table_schedule_interpolates_as_numpy_does_on_every_channel():
    """An independent path: np.interp per channel, first and last rows held outside."""
    rng = np.random.default_rng(7)
    times = np.sort(rng.uniform(0, 10, 9))
    values = rng.normal(size=(9, 5))
    schedule = Schedule.table(times, values, 5, "N m, one per wheel")
    for t in np.concatenate([np.linspace(-2, 12, 57), times]):
        expected = [np.interp(t, times, values[:, j]) for j in range(5)]
        np.testing.assert_allclose(schedule(t), expected, rtol=1e-14, atol=1e-14)


def test_wrenches_and_wheel_schedules_are_refused_in_the_same_words():
    with pytest.raises(ConfigError) as wrench:
        PiecewiseWrench(times=[0, 1], values=[[1, 0, 0]])
    with pytest.raises(ConfigError) as wheels:
        Schedule.piecewise([0, 1], [[1, 0, 0, 0]], 4, "N m, one per wheel")
    assert str(wrench.value) == ("values: got [[1, 0, 0]]; expected 2 rows of 3 finite numbers "
                                 "(F_x N, F_y N, M_z N m)")
    assert str(wheels.value) == ("values: got [[1, 0, 0, 0]]; expected 2 rows of 4 finite "
                                 "numbers (N m, one per wheel)")


def test_a_sine_schedule_is_zero_only_without_offset_and_amplitude():
    assert Schedule.sine([0, 0], [0, 0], [1, 2], [0, 1], 2, "N m").is_zero
    assert not Schedule.sine([0, 0], [0, 0.1], [1, 2], [0, 1], 2, "N m").is_zero
    piecewise = Schedule.piecewise([1.0, 2.5], [[1, 2], [0, 0]], 2, "N m")
    assert piecewise.breakpoints == (1.0, 2.5) and piecewise.width == 2


def test_a_schedule_sampled_at_many_times_equals_one_call_per_time():
    """Schedule.sample (the signals of long runs) against __call__, every kind, times before,
    on and between the switch times and past the end."""
    from wmrsim.sim.inputs import Schedule

    rng = np.random.default_rng(1)
    times = np.concatenate([rng.uniform(-1, 5, 300), [0.0, 1.0, 2.2, 3.0, -0.5, 10.0]])
    rows = [[0.4, 0.4], [0.6, -0.2], [0.1, 0.5]]
    for schedule in (Schedule.constant([1.0, 2.0], 2, "N m"),
                     Schedule.piecewise([0.0, 1.0, 2.2], rows, 2, "N m"),
                     Schedule.table([0.0, 1.0, 3.0], rows, 2, "N m"),
                     Schedule.sine([0.1, 0.2], [0.3, 0.1], [2.0, 3.0], [0.5, 0.0], 2, "N m")):
        one_by_one = np.array([schedule(float(t)) for t in times])
        np.testing.assert_allclose(schedule.sample(times), one_by_one, rtol=0, atol=1e-15)


def test_sampling_a_schedule_at_bad_times_names_times():
    from wmrsim.sim.inputs import Schedule

    schedule = Schedule.table([0.0, 1.0], [[0.0], [1.0]], 1, "N m")
    assert schedule.sample([0.5]).flags.writeable
    for bad in (None, "abc", [[0.1, 0.2]], [float("nan")], [1 + 2j]):
        with pytest.raises(ConfigError, match="times"):
            schedule.sample(bad)


def test_stepping_forward_through_a_schedule_finds_the_rows_a_binary_search_does():
    """segment_from (the kernels' forward scan over growing times) against segment (the
    binary search), piecewise and table, before, on and between the times and past the end."""
    from wmrsim.sim.inputs import PIECEWISE, TABLE, segment, segment_from

    times = np.array([0.5, 1.0, 1.0 + 1e-9, 2.0, 3.5])
    rng = np.random.default_rng(2)
    queries = np.sort(np.concatenate([rng.uniform(-1.0, 5.0, 400), times, [-1.0, 9.0]]))
    for kind in (PIECEWISE, TABLE):
        row = -1
        for t in queries:
            found = segment_from(kind, times, float(t), row)
            assert found == segment(kind, times, float(t)), (kind, t)
            row = found[0]
