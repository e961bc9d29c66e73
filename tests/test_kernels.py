"""The compiled kernels against the reference Python path: same numbers to 1e-12."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import INPUTS, OFFSET_ROBOT, assert_same, both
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


def test_storing_every_kth_step_leaves_the_compiled_integration_unchanged():
    """The kernel's stored-row bookkeeping must not touch the state it integrates."""
    every = simulate(OFFSET_ROBOT, wrench=INPUTS["sine"], duration=5.0, dt=0.01, method="rk4",
                     engine="compiled")
    thinned = simulate(OFFSET_ROBOT, wrench=INPUTS["sine"], duration=5.0, dt=0.01, method="rk4",
                       engine="compiled", output_dt=0.07)
    rows = np.append(np.arange(0, 501, 7), 500)
    np.testing.assert_array_equal(thinned.t, every.t[rows])
    np.testing.assert_array_equal(thinned.eta, every.eta[rows])
    np.testing.assert_array_equal(thinned.zeta, every.zeta[rows])
    assert_same(thinned, simulate(OFFSET_ROBOT, wrench=INPUTS["sine"], duration=5.0, dt=0.01,
                                  method="rk4", engine="python", output_dt=0.07))


@pytest.mark.parametrize("method", sorted(SCHEME_CODES))
def test_the_four_input_kinds_of_one_constant_wrench_compile_to_the_same_run(method):
    """Each kind is a separately compiled copy of the kernel: they must agree on a constant."""
    c = [0.8, -0.3, 0.25]
    same = [ConstantWrench(c), PiecewiseWrench([0.0], [c]), TableWrench([0.0, 4.0], [c, c]),
            SineWrench(offset=c, amplitude=[0, 0, 0], omega=[1, 2, 3], phase=[0, 0, 0])]
    runs = [simulate(OFFSET_ROBOT, [0.1, 0.2, 0.3], [0.5, 0.0, 1.0], wrench, duration=4.0,
                     dt=0.01, method=method, engine="compiled") for wrench in same]
    for run in runs[1:]:
        assert_same(run, runs[0], tolerance=1e-14)


def test_engine_choice_is_validated():
    with pytest.raises(ConfigError, match="engine"):
        simulate(OFFSET_ROBOT, engine="gpu")
    with pytest.raises(ConfigError, match="built-in input"):
        simulate(OFFSET_ROBOT, wrench=lambda t, eta, zeta: [1, 0, 0], engine="compiled")
    with pytest.raises(ConfigError, match="fixed-step"):
        simulate(OFFSET_ROBOT, method="dop853", engine="compiled")
    auto = simulate(OFFSET_ROBOT, wrench=lambda t, eta, zeta: [1, 0, 0], duration=1.0)
    assert "compiled" not in auto.message


def test_the_short_rotation_series_is_the_library_sine_and_cosine_to_round_off():
    """Taylor series to degree 9 / 10 over |a| <= 0.125 rad against math.sin / math.cos,
    and the three tiers of rotate_by (series, degree 13 / 14, library) agree."""
    import math

    from wmrsim.physics.equations import SERIES_ANGLE, increment_series, rotate_by

    for angle in np.linspace(-SERIES_ANGLE, SERIES_ANGLE, 2001):
        sin_a, cos_a = increment_series(angle)
        assert abs(sin_a - math.sin(angle)) <= 2e-17 + 1e-16 * abs(angle)
        assert abs(cos_a - math.cos(angle)) <= 1.2e-16
    c, s = math.cos(0.7), math.sin(0.7)
    for angle in (0.1, -0.12, 0.2, -0.45, 0.8, -3.0):
        assert np.allclose(rotate_by(c, s, angle), (math.cos(0.7 + angle), math.sin(0.7 + angle)),
                           rtol=0, atol=3e-16)


def test_the_vector_width_follows_the_cpu_and_the_opt_out(tmp_path):
    """512-bit vectors only where the CPU has AVX-512, and never with WMRSIM_VECTOR_WIDTH=256
    or a user's own NUMBA_CPU_FEATURES."""
    import os
    import subprocess
    import sys

    import llvmlite.binding as llvm

    has_avx512 = bool(llvm.get_host_cpu_features().get("avx512f", False))
    probe = "from wmrsim.sim import kernels; print(kernels.WIDE_VECTORS)"
    base = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_CPU", "WMRSIM_"))}
    base["NUMBA_CACHE_DIR"] = str(tmp_path)

    def wide(**env):
        out = subprocess.run([sys.executable, "-c", probe], env={**base, **env}, check=True,
                             capture_output=True, text=True).stdout.strip()
        return out == "True"

    assert wide() == has_avx512
    assert not wide(WMRSIM_VECTOR_WIDTH="256")
    assert not wide(NUMBA_CPU_NAME="generic")


def test_refusals_of_the_compiled_path_say_what_it_cannot_run():
    from wmrsim import DCMotor, DifferentialDrive, HolonomicDrive, MotorDrive, SimulationOptions
    from wmrsim.physics.wheels import differential, mecanum_4
    from wmrsim.sim.inputs import Schedule

    options = SimulationOptions(duration=0.1, dt=0.01, method="rk4", engine="compiled")
    sine = Schedule.sine([0.1] * 4, [0.1] * 4, [1.0] * 4, [0.0] * 4, 4, "N m")
    limited = mecanum_4(torque_limit=0.05)
    motor = DCMotor(torque_constant=0.02, back_emf_constant=0.02, resistance=1.0,
                    gear_ratio=50.0)
    cases = [(HolonomicDrive(OFFSET_ROBOT, mecanum_4(), sine), "sine torque schedule"),
             (HolonomicDrive(OFFSET_ROBOT, limited, [0.1, 0.0, 0.0, 0.0]),
              "0.1 N m at wheel 1, beyond its limit 0.05"),
             (DifferentialDrive(OFFSET_ROBOT, differential(), MotorDrive(
                 differential(), motor, voltages=lambda t, eta, zeta: [1.0, 1.0])),
              "motor command given as a callable"),
             (DifferentialDrive(OFFSET_ROBOT, differential(), [0.1, 0.1], form="multiplier"),
              "multiplier form")]
    for model, reason in cases:
        with pytest.raises(ConfigError, match=reason):
            model.simulate(options=options)
    with pytest.raises(ConfigError, match="wheel_torques.*2 channels"):
        DifferentialDrive(OFFSET_ROBOT, differential(), Schedule.constant([0.1] * 3, 3, "N m"))


def test_an_unknown_vector_width_is_ignored_with_a_warning(tmp_path):
    import os
    import subprocess
    import sys

    env = {**os.environ, "WMRSIM_VECTOR_WIDTH": "128", "NUMBA_CACHE_DIR": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", "import wmrsim.sim.kernels"], env=env,
                          capture_output=True, text=True, check=True)
    assert "WMRSIM_VECTOR_WIDTH='128' is neither 256 nor 512" in done.stderr
