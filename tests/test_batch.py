"""Batch simulation: robot i of a batch is simulate() of robot i, to 1e-12."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from conftest import INPUTS, OFFSET_ROBOT, assert_same, assert_same_with_signals
from wmrsim import (
    ConfigError,
    DCMotor,
    DifferentialDrive,
    HolonomicDrive,
    MotorDrive,
    Robot,
    SimulationOptions,
    SineWrench,
    SkidFriction,
    SkidSteer,
    SpeedLoop,
    WmrsimWarning,
    differential,
    mecanum_4,
    simulate,
    skid_steer_4,
)
from wmrsim.sim.batch import RobotBatch, simulate_batch
from wmrsim.sim.inputs import Schedule
from wmrsim.sim.models import RigidBody, SlidingDifferential

ROBOTS = [
    OFFSET_ROBOT,
    Robot(mass=5.0, inertia=0.05, com=(-0.1, 0.12), viscous=(0.1, 0.2, 0.05)),
    Robot(mass=20.0, inertia=1.5, com=(0.0, 0.0), viscous=0.0),
    Robot(mass=8.0, inertia=0.2, com=(0.3, -0.2), viscous=(2.0, 0.5, 1.0)),
]
ETA0 = np.array([[0, 0, 0], [1, -1, 0.5], [-2, 3, -2.0], [0.1, 0.2, 3.0]])
ZETA0 = np.array([[0, 0, 0], [0.3, -0.1, 0.8], [1.0, 0.0, -0.4], [-0.2, 0.4, 2.0]])


def reference(i, wrench, method, **options):
    return simulate(ROBOTS[i], ETA0[i], ZETA0[i], wrench, engine="python", method=method,
                    **options)


def random_fleet(n, rng):
    """N robots with random mass, inertia, centre of mass (both axes) and friction."""
    return RobotBatch.from_arrays(n, mass=rng.uniform(1, 20, n), inertia=rng.uniform(0.05, 1, n),
                                  com=rng.uniform(-0.2, 0.2, (n, 2)),
                                  viscous=rng.uniform(0, 1, (n, 3)))


@pytest.mark.slow
@pytest.mark.parametrize("method", ["semi-implicit-euler", "euler", "rk4"])
def test_each_robot_of_a_mixed_batch_equals_its_single_run(method):
    wrenches = [INPUTS[kind] for kind in ("constant", "piecewise", "sine", "table")]
    result = simulate_batch(ROBOTS, ETA0, ZETA0, wrenches, duration=3.0, dt=0.01,
                            method=method, output_dt=0.05)
    for i in range(len(ROBOTS)):
        assert_same(result.trajectory(i), reference(i, wrenches[i], method, duration=3.0,
                                                    dt=0.01, output_dt=0.05))


@pytest.mark.slow
def test_shared_schedule_per_robot_constants_and_a_single_robot():
    shared = simulate_batch(ROBOTS, ETA0, ZETA0, INPUTS["piecewise"], duration=3.0, dt=0.01,
                            method="rk4")
    constants = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
    per_robot = simulate_batch(ROBOTS, ETA0, ZETA0, constants, duration=3.0, dt=0.01,
                               method="rk4")
    single = simulate_batch(ROBOTS[3], ETA0[3], ZETA0[3], [0.5, -0.5, 0.2], duration=3.0,
                            dt=0.01, method="rk4", implicit_damping=False)
    for i in range(4):
        assert_same(shared.trajectory(i), reference(i, INPUTS["piecewise"], "rk4",
                                                    duration=3.0, dt=0.01))
        assert_same(per_robot.trajectory(i), reference(i, constants[i], "rk4", duration=3.0,
                                                       dt=0.01))
    assert single.states.shape == (1, 301, 6)
    assert_same(single.trajectory(0), reference(3, [0.5, -0.5, 0.2], "rk4", duration=3.0,
                                                dt=0.01))


def test_implicit_damping_in_a_batch_with_a_short_last_step():
    result = simulate_batch(ROBOTS, ETA0, ZETA0, INPUTS["sine"], duration=2.05, dt=0.1,
                            method="semi-implicit-euler", implicit_damping=True)
    for i in range(4):
        assert_same(result.trajectory(i), reference(i, INPUTS["sine"], "semi-implicit-euler",
                                                    duration=2.05, dt=0.1,
                                                    implicit_damping=True))


def test_final_only_and_running_reductions_agree_with_the_stored_states():
    every = simulate_batch(ROBOTS, ETA0, ZETA0, INPUTS["sine"], duration=4.0, dt=0.01,
                           method="rk4", reduce=["x", "u", "r"])
    final = simulate_batch(ROBOTS, ETA0, ZETA0, INPUTS["sine"], duration=4.0, dt=0.01,
                           method="rk4", save="final", reduce=["x", "u", "r"])
    assert final.states is None and final.t.tolist() == [4.0]
    np.testing.assert_array_equal(final.final, every.states[:, -1])
    for name, column in (("x", 0), ("u", 3), ("r", 5)):
        np.testing.assert_array_equal(final.reductions[name]["min"],
                                      every.states[:, :, column].min(axis=1))
        np.testing.assert_array_equal(final.reductions[name]["max"],
                                      every.states[:, :, column].max(axis=1))


def test_results_do_not_depend_on_the_thread_count():
    n = 64
    rng = np.random.default_rng(3)
    batch = random_fleet(n, rng)
    wrench = SineWrench(offset=[1, 0.2, 0.1], amplitude=[0.3, 0.3, 0.1], omega=[1, 2, 3],
                        phase=[0, 0, 0])
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = simulate_batch(batch, wrench=wrench, duration=2.0, dt=0.01, method="rk4")
    finally:
        numba.set_num_threads(before)
    many = simulate_batch(batch, wrench=wrench, duration=2.0, dt=0.01, method="rk4")
    np.testing.assert_array_equal(one.states, many.states)
    again = simulate_batch(batch, wrench=wrench, duration=2.0, dt=0.01, method="rk4")
    np.testing.assert_array_equal(again.states, many.states)


def test_a_robot_that_blows_up_stops_alone():
    robots = [Robot(mass=10.0, inertia=0.1), Robot(mass=10.0, inertia=0.1, viscous=0.5)]
    with pytest.warns(WmrsimWarning, match=r"1 of 2 robots blew up \(robots 0\)"):
        result = simulate_batch(robots, zeta0=[[1.0, 0.0, 10.0], [1.0, 0.0, 0.0]],
                                duration=100.0, dt=1.0, method="euler")
    assert result.failed.tolist() == [True, False]
    assert np.isnan(result.states[0, -1]).all() and np.isfinite(result.states[1]).all()
    step = int(result.failed_step[0])
    assert np.isfinite(result.states[0, step - 1]).all() and np.isnan(result.states[0, step]).all()
    assert np.isnan(result.final[0]).all() and np.isfinite(result.final[1]).all()
    assert result.trajectory(0).status == "failed"


def test_output_that_would_not_fit_is_refused_with_the_figure_and_the_fix():
    with pytest.raises(ConfigError) as caught:
        simulate_batch(Robot(), n=100_000, duration=100.0, dt=0.001, max_memory=1e9)
    message = str(caught.value)
    assert "GiB" in message and "save='final'" in message and "100000 robots" in message
    fine = simulate_batch(Robot(), n=100_000, duration=0.01, dt=0.001, save="final",
                          max_memory=1e9)
    assert fine.final.shape == (100_000, 6)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: simulate_batch(ROBOTS, method="dop853"), "fixed-step"),
        (lambda: simulate_batch(ROBOTS, save="some"), "save"),
        (lambda: simulate_batch(ROBOTS, reduce=["speed"]), "reduce"),
        (lambda: simulate_batch(ROBOTS, eta0=np.zeros((3, 3))), "eta0"),
        (lambda: simulate_batch(ROBOTS, wrench=np.zeros((5, 3))), "wrench"),
        (lambda: simulate_batch(ROBOTS, wrench=lambda t, e, z: [0, 0, 0]), "built-in"),
        (lambda: simulate_batch(ROBOTS, wrench=[INPUTS["sine"]] * 3), "one input per robot"),
        (lambda: RobotBatch.from_arrays(3, mass=[1.0, -1.0, 2.0]), r"mass\[1\]"),
        (lambda: RobotBatch.from_arrays(0), "robots"),
    ],
)
def test_bad_batch_input_names_the_field(call, match):
    with pytest.raises(ConfigError, match=match):
        call()


def test_blocks_partial_blocks_and_fast_spinners_match_single_runs():
    """300 robots: two full SIMD blocks and a partial one; robot 7 turns 2 rad a step."""
    n = 300
    rng = np.random.default_rng(11)
    batch = random_fleet(n, rng)
    zeta0 = rng.uniform(-1, 1, (n, 3))
    zeta0[7, 2] = 20.0  # r dt = 2 rad: stable for rk4, past the polynomial: the scalar redo
    result = simulate_batch(batch, rng.uniform(-5, 5, (n, 3)), zeta0, INPUTS["table"],
                            duration=3.0, dt=0.1, method="rk4")
    for i in (0, 7, 127, 128, 255, 256, 299):
        single = simulate(batch.robot(i), result.states[i, 0, :3], zeta0[i], INPUTS["table"],
                          duration=3.0, dt=0.1, method="rk4", engine="python")
        assert_same(result.trajectory(i), single)


def test_spinners_take_the_wide_rotation_and_only_blow_ups_reach_the_scalar_kernel(monkeypatch):
    """Three tiers: increments up to 0.125 rad the short series, up to 4 rad the wide
    polynomial (still vectorised), anything else (here a blow-up) the scalar kernel."""
    from wmrsim.sim import kernels

    scalar_robots = []
    scalar = kernels.integrate_batch

    def spy(*args):
        scalar_robots.append(len(args[2]))  # params of the robots handed over
        return scalar(*args)

    monkeypatch.setattr(kernels, "integrate_batch", spy)
    n = 40
    rng = np.random.default_rng(5)
    batch = random_fleet(n, rng)
    zeta0 = rng.uniform(-0.5, 0.5, (n, 3))
    zeta0[3, 2] = 12.0  # r dt = 1.2 rad a step: the wide rotation
    zeta0[9, :] = [1e9, 1e9, 0.0]  # passes 1e10 within a few steps: the scalar kernel
    with pytest.warns(WmrsimWarning, match="1 of 40 robots blew up"):
        result = simulate_batch(batch, zeta0=zeta0, wrench=INPUTS["piecewise"], duration=2.0,
                                dt=0.1, method="rk4")
    assert scalar_robots == [1]
    assert result.failed.tolist() == [i == 9 for i in range(n)]
    for i in (0, 3, 39):
        single = simulate(batch.robot(i), zeta0=zeta0[i], wrench=INPUTS["piecewise"],
                          duration=2.0, dt=0.1, method="rk4", engine="python")
        assert_same(result.trajectory(i), single)


@pytest.mark.parametrize("method", ["rk4", "semi-implicit-euler"])
def test_a_small_batch_sharing_an_input_runs_robot_by_robot_with_the_simd_numbers(
        monkeypatch, method):
    """Fewer than SCALAR_BELOW robots sharing an input take the per-robot kernel; the same
    robots inside a batch large enough for the SIMD block kernel (independent code) give
    the same trajectories to 1e-12, and so does simulate()."""
    from wmrsim.sim import batch as batch_module
    from wmrsim.sim import kernels

    calls = []

    def spy(name):
        kernel = getattr(kernels, name)

        def called(*args):
            calls.append(name)
            return kernel(*args)
        return called

    for name in ("integrate_batch", "integrate_batch_vector"):
        monkeypatch.setattr(kernels, name, spy(name))
    small = batch_module.SCALAR_BELOW - 1
    rng = np.random.default_rng(8)
    n = batch_module.SCALAR_BELOW + 5  # the small batch's robots first, then others
    batch = random_fleet(n, rng)
    eta0, zeta0 = rng.uniform(-2, 2, (n, 3)), rng.uniform(-1, 1, (n, 3))
    settings = {"duration": 2.0, "dt": 0.01, "method": method, "output_dt": 0.05}
    few = simulate_batch(RobotBatch.from_robots([batch.robot(i) for i in range(small)]),
                         eta0[:small], zeta0[:small], INPUTS["piecewise"], **settings)
    assert calls == ["integrate_batch"]
    many = simulate_batch(batch, eta0, zeta0, INPUTS["piecewise"], **settings)
    assert calls == ["integrate_batch", "integrate_batch_vector"]
    for i in range(small):
        assert_same(few.trajectory(i), many.trajectory(i))
        assert_same(few.trajectory(i), simulate(batch.robot(i), eta0[i], zeta0[i],
                                                INPUTS["piecewise"], engine="python",
                                                **settings))


def test_a_fleet_of_differential_drives_sharing_a_schedule_runs_vectorised(monkeypatch):
    """300 reduced differential drives, each its own robot, one torque schedule: the SIMD
    kernel (the scalar one never called), each robot its reference run to 1e-12."""
    from wmrsim.sim import kernels

    monkeypatch.setattr(kernels, "integrate_batch", None)  # would fail if called
    rng = np.random.default_rng(3)
    schedule = Schedule.piecewise([0.0, 0.5, 1.2], [[0.4, 0.4], [0.6, 0.2], [0.1, 0.5]], 2,
                                  "wheel torques, N m")
    layout = differential(0.25, 0.05, wheel_inertia=0.001)
    fleet = [DifferentialDrive(Robot(mass=rng.uniform(5, 15), inertia=rng.uniform(0.1, 0.5),
                                     com=tuple(rng.uniform(-0.05, 0.05, 2)),
                                     viscous=tuple(rng.uniform(0.1, 1, 3))), layout, schedule)
             for _ in range(300)]
    result = simulate_batch(fleet, zeta0=[0.2, 0.0, 0.3], duration=2.0, dt=0.01, method="rk4")
    assert result.models is not None and len(result.final) == 300
    for i in (0, 128, 299):
        reference = fleet[i].simulate(zeta0=[0.2, 0.0, 0.3], options=SimulationOptions(
            duration=2.0, dt=0.01, method="rk4", engine="python"))
        assert_same_with_signals(result.trajectory(i), reference)


@pytest.mark.parametrize("method", ["rk4", "semi-implicit-euler"])
def test_a_mixed_fleet_of_wheel_models_equals_each_model_s_reference_run(method):
    """Skid-steer and sliding differential (tyre friction), mecanum, rigid body and
    differential in one batch: the scalar kernel with each robot's own input and tyres."""

    friction = SkidFriction(mu=0.6, rolling=0.02, smoothing=0.05)
    fleet = [SkidSteer(ROBOTS[1], skid_steer_4(), [0.3, 0.5, 0.5, 0.3], friction),
             SlidingDifferential(ROBOTS[0], differential(0.25, 0.05), [0.2, 0.4], friction),
             HolonomicDrive(ROBOTS[3], mecanum_4(wheel_inertia=0.002), [0.1, 0.2, 0.1, 0.0]),
             RigidBody(ROBOTS[2], INPUTS["table"]),
             DifferentialDrive(ROBOTS[0], differential(), [0.2, 0.3])]
    result = simulate_batch(fleet, zeta0=[0.2, 0.0, 0.3], duration=1.0, dt=0.001,
                            method=method)
    for i, model in enumerate(fleet):
        reference = model.simulate(zeta0=[0.2, 0.0, 0.3], options=SimulationOptions(
            duration=1.0, dt=0.001, method=method, engine="python"))
        assert_same_with_signals(result.trajectory(i), reference)


def test_batches_of_models_refuse_what_they_cannot_run_by_name():

    layout = differential()
    plain = DifferentialDrive(OFFSET_ROBOT, layout, [0.2, 0.3])
    motors = DifferentialDrive(OFFSET_ROBOT, layout, MotorDrive(
        layout, DCMotor(torque_constant=0.02, back_emf_constant=0.02, resistance=1.0,
                        gear_ratio=50.0), voltages=[6.0, 6.0]))
    cases = [
        (lambda: simulate_batch([plain, OFFSET_ROBOT]), r"robots\[1\].*a Robot among Models"),
        (lambda: simulate_batch([plain], wrench=[1.0, 0.0, 0.0]), "wrench.*each model"),
        (lambda: simulate_batch([plain, motors], method="rk4"),
         r"robots\[1\].*all with DC motors or all without"),
        (lambda: simulate_batch([DifferentialDrive(OFFSET_ROBOT, layout, [0.2, 0.3],
                                                   form="multiplier")]), r"robots\[0\]"),
        (lambda: simulate_batch([plain, plain], zeta0=[[0, 0, 0], [0.1, 0.2, 0.0]]),
         r"zeta0\[1\]\[1\].*do not slide sideways"),
    ]
    for call, match in cases:
        with pytest.raises(ConfigError, match=match):
            call()


def test_a_fleet_driven_by_dc_motors_equals_each_model_s_reference_run():
    """Quasi-static motors (current limit, back-driven gearbox, supply clipping) on a
    differential, a mecanum and a skid-steer robot, commanded by volts and duty cycles."""

    motor = DCMotor(torque_constant=0.02, back_emf_constant=0.02, resistance=1.0,
                    gear_ratio=50.0, efficiency=0.8, rotor_inertia=1e-6, current_limit=3.0,
                    supply_voltage=12.0)
    pair, holonomic, skid = differential(0.2, 0.05, wheel_inertia=1e-3), mecanum_4(), \
        skid_steer_4()
    volts = Schedule.piecewise([0.0, 0.3, 0.6], [[6.0, 7.0], [-3.0, 8.0], [12.0, -12.0]], 2,
                               "V")
    fleet = [DifferentialDrive(ROBOTS[0], pair, MotorDrive(pair, motor, voltages=volts)),
             DifferentialDrive(ROBOTS[1], pair, MotorDrive(pair, motor, duty=[0.5, -0.3])),
             HolonomicDrive(ROBOTS[3], holonomic, MotorDrive(holonomic, motor,
                                                             voltages=[6, 5, 4, 3])),
             SkidSteer(ROBOTS[1], skid, MotorDrive(skid, motor, voltages=[6, 8, 8, 6]),
                       SkidFriction(0.6, 0.02, 0.05))]
    result = simulate_batch(fleet, zeta0=[0.2, 0.0, 0.3], duration=1.0, dt=1e-3, method="rk4")
    for i, model in enumerate(fleet):
        reference = model.simulate(zeta0=[0.2, 0.0, 0.3], options=SimulationOptions(
            duration=1.0, dt=1e-3, method="rk4", engine="python"))
        assert_same_with_signals(result.trajectory(i), reference)


@pytest.mark.parametrize(("method", "implicit"), [("rk4", False), ("euler", True)])
def test_a_fleet_with_motor_states_equals_each_model_s_reference_run(method, implicit):
    """Inductance currents and speed-loop integrals carried per robot (one fleet mixing
    them with quasi-static motors): trajectory(i) with its voltages and currents equals the
    reference path; the motors' states are kept in their kernel slots; a blow-up in a
    current is reported as that component."""

    limits = {"current_limit": 3.0, "supply_voltage": 12.0, "efficiency": 0.8,
              "rotor_inertia": 1e-6}
    coil = DCMotor(torque_constant=0.02, back_emf_constant=0.02, resistance=1.0,
                   gear_ratio=50.0, inductance=2e-3, **limits)
    plain = DCMotor(torque_constant=0.02, back_emf_constant=0.02, resistance=1.0,
                    gear_ratio=50.0, **limits)
    pair, holonomic = differential(0.2, 0.05, wheel_inertia=1e-3), mecanum_4()
    speeds = Schedule.piecewise([0.0, 0.4], [[6.0, 7.0], [11.0, -11.0]], 2, "rad/s")
    fleet = [DifferentialDrive(ROBOTS[0], pair, MotorDrive(pair, coil, voltages=[6.0, 7.0])),
             DifferentialDrive(ROBOTS[1], pair, MotorDrive(pair, plain, speeds=speeds)),
             DifferentialDrive(ROBOTS[2], pair, MotorDrive(pair, coil, speeds=speeds,
                                                           loop=SpeedLoop(kp=0.5, ki=5.0))),
             HolonomicDrive(ROBOTS[3], holonomic, MotorDrive(holonomic, coil,
                                                             voltages=[6, 5, 4, 3])),
             DifferentialDrive(ROBOTS[0], pair, MotorDrive(pair, plain, voltages=[6.0, 7.0]))]
    result = simulate_batch(fleet, zeta0=[0.2, 0.0, 0.3], duration=1.0, dt=1e-3, method=method,
                            implicit_damping=implicit)
    assert result.motor_states.shape == (5, len(result.t), 8)
    for i, model in enumerate(fleet):
        reference = model.simulate(zeta0=[0.2, 0.0, 0.3], options=SimulationOptions(
            duration=1.0, dt=1e-3, method=method, engine="python", implicit_damping=implicit))
        assert_same_with_signals(result.trajectory(i), reference)
        if i == 0:  # an inductive motor's current is its state: kept as computed
            np.testing.assert_allclose(result.motor_states[0, :, :2],
                                       np.column_stack([reference.extra["current_1"],
                                                        reference.extra["current_2"]]),
                                       rtol=0, atol=1e-12 * 3.0)
    assert not result.motor_states[1, :, :4].any() and result.motor_states[1, -1, 4:6].all()
    assert not result.motor_states[4].any()  # quasi-static, no loop: no states at all
    blown = DifferentialDrive(ROBOTS[0], pair, MotorDrive(pair, DCMotor(
        torque_constant=0.02, back_emf_constant=0.02, resistance=1.0, gear_ratio=50.0,
        inductance=1e-5), voltages=[6.0, 5.0]))
    with pytest.warns(WmrsimWarning):
        failed = simulate_batch([fleet[0], blown], duration=0.5, dt=1e-3, method="euler")
    assert failed.failed.tolist() == [False, True] and failed.failed_component[1] == 6
    assert np.isnan(failed.motor_states[1, -1]).all()


def test_a_fleet_sharing_one_motor_command_and_the_slip_check():
    """One model repeated (the same voltages for all): trajectory(i) of the shared command;
    a differential drive's mu is checked per trajectory, stop_on_slip refused by name."""

    layout = differential()
    motor = DCMotor(torque_constant=0.05, back_emf_constant=0.05, resistance=1.0,
                    gear_ratio=20.0)
    shared = DifferentialDrive(OFFSET_ROBOT, layout, MotorDrive(layout, motor,
                                                                voltages=[6.0, 8.0]))
    result = simulate_batch([shared, shared], duration=1.0, dt=0.01, method="rk4")
    reference = shared.simulate(options=SimulationOptions(duration=1.0, dt=0.01, method="rk4",
                                                          engine="python"))
    assert_same(result.trajectory(1), reference)
    slipping = DifferentialDrive(Robot(mass=10.0, inertia=0.3, com=(0.05, 0.0), viscous=0.5),
                                 layout, [-0.5, 0.9], mu=0.05)
    batch = simulate_batch([slipping], duration=3.0, dt=0.01, method="rk4")
    with pytest.warns(WmrsimWarning, match="no-slip assumption broken"):
        assert batch.trajectory(0).warnings
    stopping = DifferentialDrive(OFFSET_ROBOT, layout, [-0.5, 0.9], mu=0.05, stop_on_slip=True)
    with pytest.raises(ConfigError, match=r"robots\[0\].stop_on_slip"):
        simulate_batch([stopping], duration=1.0, dt=0.01)
