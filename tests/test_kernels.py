"""The compiled kernels against the reference Python path: same numbers to 1e-12."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import OFFSET_ROBOT
from wmrsim import (
    ConfigError,
    ConstantWrench,
    PiecewiseWrench,
    Robot,
    SimulationError,
    SineWrench,
    TableWrench,
    simulate,
)
from wmrsim.sim.kernels import SCHEME_CODES

INPUTS = {
    "constant": ConstantWrench([1.0, -0.4, 0.3]),
    "piecewise": PiecewiseWrench(times=[0.5, 1.3, 2.2], values=[[1, 0, 0.2], [0, 0.5, -0.3],
                                                                [0.7, -0.2, 0.1]]),
    "sine": SineWrench(offset=[1.0, 0.4, 0.3], amplitude=[0.5, -0.3, 0.2],
                       omega=[1.3, 0.7, 2.1], phase=[0.0, 0.5, 1.0]),
    "table": TableWrench(times=[0.0, 0.7, 1.9, 3.0], values=[[0, 0, 0], [2, 1, 0.4],
                                                            [-1, 0.5, 0.2], [0.5, 0, -0.1]]),
}


def assert_same(fast, reference):
    for key in ("t", "eta", "zeta", "zeta_dot", "tau"):
        a, b = getattr(fast, key), getattr(reference, key)
        assert a.shape == b.shape, key
        scale = np.abs(b).max(axis=0) + 1e-300
        assert np.all(np.abs(a - b) <= 1e-12 * scale), (key, np.abs(a - b).max())


def both(*args, **kwargs):
    return (simulate(*args, engine="compiled", **kwargs),
            simulate(*args, engine="python", **kwargs))


@pytest.mark.parametrize("method", sorted(SCHEME_CODES))
@pytest.mark.parametrize("kind", sorted(INPUTS))
def test_every_scheme_and_input_kind_matches_the_reference_path(method, kind):
    fast, reference = both(OFFSET_ROBOT, [0.5, -1.0, 2.5], [0.4, -0.3, 1.1], INPUTS[kind],
                           duration=3.0, dt=0.01, method=method)
    assert "compiled" in fast.message and "compiled" not in reference.message
    assert_same(fast, reference)


@pytest.mark.parametrize("method", ["semi-implicit-euler", "euler"])
def test_implicit_damping_with_a_short_last_step_matches(method):
    robot = Robot(mass=3.0, inertia=0.05, com=(0.1, 0.07), viscous=(40.0, 80.0, 5.0))
    fast, reference = both(robot, [0, 0, 0.3], [1, 0.5, 2.0], INPUTS["sine"], duration=2.05,
                           dt=0.1, method=method, implicit_damping=True)
    assert fast.t[-1] == 2.05
    assert_same(fast, reference)


def test_output_stride_and_the_lecture_recipe_match():
    fast, reference = both(OFFSET_ROBOT, [0, 0, 0], [0, 0, 0], [1.0, 0.5, 0.1], duration=20.0,
                           dt=0.1, output_dt=0.7)
    assert len(fast) == len(reference) == 30  # 200 steps, every 7th, plus the last
    assert_same(fast, reference)


def test_large_heading_increments_take_the_library_trigonometry():
    """|r dt / 2| > 0.5 rad: the kernel's rotation falls back to sin and cos."""
    fast, reference = both(OFFSET_ROBOT, [0, 0, 0], [0.2, 0.0, 15.0], [0.0, 0.0, 0.5],
                           duration=2.0, dt=0.1, method="rk4")
    assert_same(fast, reference)


def test_a_blow_up_is_reported_identically():
    robot = Robot(mass=10.0, inertia=0.1)
    errors = []
    for engine in ("compiled", "python"):
        with pytest.raises(SimulationError) as caught:
            simulate(robot, zeta0=[1.0, 0.0, 10.0], duration=100.0, dt=1.0, method="euler",
                     output_dt=3.0, engine=engine)
        errors.append(caught.value)
    fast, reference = errors
    assert (fast.step, fast.time, fast.component) == (reference.step, reference.time,
                                                      reference.component)
    assert str(fast) == str(reference)
    assert_same(fast.trajectory, reference.trajectory)


def test_the_same_call_twice_gives_bit_identical_arrays():
    first = simulate(OFFSET_ROBOT, wrench=INPUTS["sine"], duration=5.0, dt=0.01, method="rk4")
    second = simulate(OFFSET_ROBOT, wrench=INPUTS["sine"], duration=5.0, dt=0.01, method="rk4")
    np.testing.assert_array_equal(first.eta, second.eta)
    np.testing.assert_array_equal(first.zeta_dot, second.zeta_dot)


def test_engine_choice_is_validated():
    with pytest.raises(ConfigError, match="engine"):
        simulate(OFFSET_ROBOT, engine="gpu")
    with pytest.raises(ConfigError, match="built-in input"):
        simulate(OFFSET_ROBOT, wrench=lambda t, eta, zeta: [1, 0, 0], engine="compiled")
    with pytest.raises(ConfigError, match="fixed-step"):
        simulate(OFFSET_ROBOT, method="dop853", engine="compiled")
    auto = simulate(OFFSET_ROBOT, wrench=lambda t, eta, zeta: [1, 0, 0], duration=1.0)
    assert "compiled" not in auto.message
