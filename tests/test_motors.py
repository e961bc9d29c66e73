"""DC motors driven by voltage, duty cycle and speed set-points (SPEC, "Drive train").

Closed forms derived here: a differential robot on a straight line under equal
voltages obeys ``M u_dot = F_V - c u`` with ``M = m + 2 J / r_w^2``,
``F_V = 2 eta N k_t V / (R r_w)`` and ``c = b_u + 2 eta N^2 k_t k_e / (R r_w^2)``
(SPEC), so ``u(t) = (F_V / c)(1 - exp(-c t / M))``; with the terminals shorted
(V = 0) the motors are back-driven and brake with ``c' = b_u + 2 N^2 k_t k_e /
(eta R r_w^2)``: the efficiency sits on the other side.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.integrate import simpson

from wmrsim import ConfigError, Robot, SimulationError, WmrsimWarning
from wmrsim.physics.drivetrain import DCMotor
from wmrsim.physics.wheels import differential, mecanum_4
from wmrsim.sim.inputs import Schedule
from wmrsim.sim.models import DifferentialDrive, HolonomicDrive, SimulationOptions
from wmrsim.sim.motors import MotorDrive, SpeedLoop, body_speed_setpoints

M_BODY, B_U, R_W, HALF = 10.0, 0.5, 0.05, 0.2
K, R, N, ETA, ROTOR, WHEEL = 0.02, 1.0, 50.0, 0.9, 1e-6, 1e-3
MOTOR = DCMotor(torque_constant=K, back_emf_constant=K, resistance=R, gear_ratio=N,
                efficiency=ETA, rotor_inertia=ROTOR)
LAYOUT = differential(half_track=HALF, wheel_radius=R_W, wheel_inertia=WHEEL)
ROBOT = Robot(mass=M_BODY, inertia=0.3, viscous=(B_U, 0.0, 0.1))
J = WHEEL + N**2 * ROTOR
MASS = M_BODY + 2 * J / R_W**2


def run(drive, duration=3.0, dt=1e-3, zeta0=(0.0, 0.0, 0.0), robot=ROBOT, layout=LAYOUT):
    model = DifferentialDrive(robot, layout, drive)
    return model.simulate(zeta0=zeta0, options=SimulationOptions(duration=duration, dt=dt,
                                                                 method="rk4"))


def test_equal_voltages_reach_the_closed_form_speed_along_the_closed_form_curve():
    volts = 6.0
    trajectory = run(MotorDrive(LAYOUT, MOTOR, voltages=[volts, volts]))
    force = 2 * ETA * N * K * volts / (R * R_W)
    damping = B_U + 2 * ETA * N**2 * K * K / (R * R_W**2)
    expected = force / damping * (1 - np.exp(-damping * trajectory.t / MASS))
    np.testing.assert_allclose(trajectory.zeta[:, 0], expected, atol=1e-8)
    np.testing.assert_allclose(trajectory.zeta[:, 2], 0.0, atol=1e-12)
    current = (volts - K * N * trajectory.extra["phidot_1"]) / R  # quasi-static, L = 0
    np.testing.assert_allclose(trajectory.extra["current_1"], current, rtol=1e-12)


def test_a_frictionless_unloaded_wheel_runs_at_the_no_load_speed():
    """No friction and no load: the wheel settles where the back-EMF equals the voltage,
    phidot = V / (k_e N)."""
    volts = 3.0
    free = Robot(mass=M_BODY, inertia=0.3)
    trajectory = run(MotorDrive(LAYOUT, MOTOR, voltages=[volts, volts]), duration=2.0,
                     robot=free)
    np.testing.assert_allclose(trajectory.extra["phidot_1"][-1], volts / (K * N), rtol=1e-9)
    np.testing.assert_allclose(trajectory.extra["current_1"][-1], 0.0, atol=1e-8)


def test_shorted_terminals_brake_with_the_back_driven_efficiency():
    u0 = 0.4
    trajectory = run(MotorDrive(LAYOUT, MOTOR, voltages=[0.0, 0.0]), duration=0.5,
                     zeta0=(u0, 0.0, 0.0))
    braking = B_U + 2 * N**2 * K * K / (ETA * R * R_W**2)  # back-driven: 1 / eta
    np.testing.assert_allclose(trajectory.zeta[:, 0], u0 * np.exp(-braking * trajectory.t / MASS),
                               rtol=0, atol=1e-7)
    assert np.all(trajectory.extra["power_electrical"] <= 1e-12)  # shorted: no power drawn
    assert np.all(trajectory.extra["power_gearbox"] >= -1e-12)  # never an energy source


def electrical_balance(trajectory, robot, layout):
    """Both sides of integral power_electrical = integral (power_copper + power_gearbox)
    + Delta energy_magnetic
    + Delta T + integral zeta^T B zeta."""
    x = trajectory.t
    extra = trajectory.extra
    spins = np.column_stack([extra[f"phidot_{k}"] for k in range(1, len(layout) + 1)])
    torques = np.column_stack([extra[f"tau_w_{k}"] for k in range(1, len(layout) + 1)])
    mechanical = simpson(np.sum(torques * spins, axis=1), x=x)
    friction = simpson(np.einsum("ni,i,ni->n", trajectory.zeta, np.array(robot.viscous),
                                 trajectory.zeta), x=x)
    energy = trajectory.kinetic_energy
    supplied = simpson(extra["power_electrical"], x=x)
    lost = simpson(extra["power_copper"] + extra["power_gearbox"], x=x)
    magnetic = extra["energy_magnetic"][-1] - extra["energy_magnetic"][0]
    return supplied, lost + magnetic + mechanical, mechanical, energy[-1] - energy[0] + friction


@pytest.mark.slow
@pytest.mark.parametrize("inductance", [0.0, 2e-3])
def test_the_electrical_energy_balance_closes(inductance):
    motor = DCMotor(torque_constant=K, back_emf_constant=K, resistance=R, gear_ratio=N,
                    efficiency=0.85, rotor_inertia=ROTOR, inductance=inductance)
    voltages = Schedule.sine([2.0, 1.0], [4.0, 5.0], [3.0, 2.0], [0.0, 1.0], 2, "V")
    trajectory = run(MotorDrive(LAYOUT, motor, voltages=voltages), duration=2.0, dt=2e-4)
    supplied, accounted, mechanical, body = electrical_balance(trajectory, ROBOT, LAYOUT)
    assert supplied > 0.5
    np.testing.assert_allclose(accounted, supplied, rtol=1e-6)
    np.testing.assert_allclose(body, mechanical, rtol=1e-6, atol=1e-8)
    gearbox = trajectory.extra["power_gearbox"]
    assert gearbox.min() >= -1e-12 and gearbox.max() > 0.01  # both ways, never a source
    back_driven = trajectory.extra["current_1"] * trajectory.extra["phidot_1"] < 0
    assert back_driven.any() and (~back_driven).any()


@pytest.mark.parametrize("inductance", [0.0, 1e-3])
def test_the_integrated_works_close_both_balances_with_the_current_limit_held(inductance):
    """The run's own work channels, integrated with it: the current limit (the driver
    lowers the voltage to hold it) and shorted motors (back-driven) included."""
    motor = DCMotor(torque_constant=0.03, back_emf_constant=0.03, resistance=1.2,
                    inductance=inductance, gear_ratio=30.0, efficiency=0.85,
                    rotor_inertia=5e-6, current_limit=2.0, voltage_limit=12.0)
    voltages = Schedule.piecewise([0.0, 1.0, 2.0], [[9.0, 9.0], [3.0, 9.0], [0.0, 0.0]], 2, "V")
    model = DifferentialDrive(ROBOT, LAYOUT, MotorDrive(LAYOUT, motor, voltages=voltages))
    trajectory = model.simulate(options=SimulationOptions(duration=3.0, dt=1e-3,
                                                          method="radau", output_dt=0.05))
    work, extra = trajectory.work, trajectory.extra
    assert np.abs(extra["current_1"]).max() == pytest.approx(2.0)  # the limit was reached
    held = np.abs(extra["current_1"]) >= 2.0 - 1e-9
    np.testing.assert_array_less(extra["voltage_1"][held], 9.0)  # ... and the driver lowered V
    magnetic = extra["energy_magnetic"] - extra["energy_magnetic"][0]
    electrical = (work["W_electrical"] + work["W_copper"] + work["W_gearbox"] - magnetic
                  - work["W_input"])
    mechanical = trajectory.kinetic_energy - trajectory.kinetic_energy[0] - (
        work["W_input"] + work["W_viscous"])
    scale = work["W_electrical"][-1]
    assert np.abs(electrical).max() < 1e-7 * scale
    assert np.abs(mechanical).max() < 1e-7 * scale
    np.testing.assert_allclose(trajectory.energy_residual, mechanical, atol=1e-15)


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_an_inductive_current_approaches_its_limit_with_l_over_r_and_never_passes_it(method):
    """A stalled motor (a body of 1e6 kg: phidot ~ 0) under 12 V with a 3 A limit: the driver
    applies V = R i_max, so i(t) = i_max (1 - exp(-R t / L)) exactly, on both engines, and
    no step (explicit Euler at dt = L / (2 R) included) carries it past the limit."""
    coil = DCMotor(torque_constant=K, back_emf_constant=K, resistance=R, gear_ratio=N,
                   inductance=2e-3, current_limit=3.0, voltage_limit=12.0)
    stalled = Robot(mass=1e6, inertia=1e5)
    model = DifferentialDrive(stalled, LAYOUT, MotorDrive(LAYOUT, coil, voltages=[12.0, 12.0]))
    dt = 1e-5 if method == "rk4" else 1e-3
    for engine in ("compiled", "python"):
        run = model.simulate(options=SimulationOptions(duration=0.02, dt=dt, method=method,
                                                       engine=engine))
        current = run.extra["current_1"]
        assert current.max() <= 3.0
        if method == "rk4":
            np.testing.assert_allclose(current, 3.0 * (1 - np.exp(-R * run.t / 2e-3)),
                                       rtol=0, atol=1e-6)
            np.testing.assert_allclose(run.extra["voltage_1"][1:], R * 3.0, rtol=1e-4)


def test_a_small_inductance_approaches_the_quasi_static_motor():
    voltages = Schedule.sine([2.0, 1.0], [4.0, 5.0], [3.0, 2.0], [0.0, 1.0], 2, "V")
    base = run(MotorDrive(LAYOUT, MOTOR, voltages=voltages), duration=0.3, dt=1e-4)
    gaps = []
    for inductance in (1e-3, 1e-4):
        motor = DCMotor(torque_constant=K, back_emf_constant=K, resistance=R, gear_ratio=N,
                        efficiency=ETA, rotor_inertia=ROTOR, inductance=inductance)
        fast = run(MotorDrive(LAYOUT, motor, voltages=voltages), duration=0.3, dt=1e-4)
        gaps.append(np.abs(fast.zeta - base.zeta).max())
    assert 0.07 < gaps[1] / gaps[0] < 0.13  # first order in L / R


def test_a_duty_cycle_is_a_fraction_of_the_supply():
    motor = DCMotor(torque_constant=K, back_emf_constant=K, resistance=R, gear_ratio=N,
                    efficiency=ETA, rotor_inertia=ROTOR, supply_voltage=12.0)
    by_duty = run(MotorDrive(LAYOUT, motor, duty=[0.5, 0.25]), duration=1.0)
    by_volts = run(MotorDrive(LAYOUT, motor, voltages=[6.0, 3.0]), duration=1.0)
    np.testing.assert_allclose(by_duty.zeta, by_volts.zeta, rtol=0, atol=1e-14)
    np.testing.assert_allclose(by_duty.extra["voltage_1"], 6.0)


def test_the_speed_loop_settles_on_its_set_point_and_respects_the_voltage_limit():
    motor = DCMotor(torque_constant=K, back_emf_constant=K, resistance=R, gear_ratio=N,
                    efficiency=ETA, rotor_inertia=ROTOR, voltage_limit=12.0)
    command = body_speed_setpoints(LAYOUT, [0.5, 0.4])  # v_x m/s, omega rad/s
    drive = MotorDrive(LAYOUT, motor, speeds=command, loop=SpeedLoop(kp=2.0, ki=20.0))
    trajectory = run(drive, duration=6.0)
    np.testing.assert_allclose(trajectory.zeta[-1], [0.5, 0.0, 0.4], atol=1e-6)
    np.testing.assert_allclose(trajectory.extra["e_phidot_1"][-1], 0.0, atol=1e-5)
    np.testing.assert_allclose(trajectory.extra["phidot_d_1"], (0.5 - HALF * 0.4) / R_W)
    assert np.abs(trajectory.extra["voltage_1"]).max() <= 12.0 + 1e-12


def test_anti_windup_keeps_a_saturated_loop_from_overshooting():
    """A set-point beyond what the voltage limit allows saturates; when it drops to a
    reachable one, the conditional integrator lets the wheel settle without a long overshoot."""
    motor = DCMotor(torque_constant=K, back_emf_constant=K, resistance=R, gear_ratio=N,
                    efficiency=ETA, rotor_inertia=ROTOR, voltage_limit=6.0)
    reachable = 4.0 / (K * N) * 0.5  # rad/s, half the no-load speed at 4 V
    speeds = Schedule.piecewise([0.0, 2.0], [[20.0, 20.0], [reachable, reachable]], 2,
                                "wheel speeds")
    trajectory = run(MotorDrive(LAYOUT, motor, speeds=speeds), duration=5.0)
    after = trajectory.t > 2.0
    assert np.abs(trajectory.extra["voltage_1"][~after]).max() == pytest.approx(6.0)
    assert trajectory.extra["phidot_1"][after].max() < 1.2 * 6.0 / (K * N)
    np.testing.assert_allclose(trajectory.extra["phidot_1"][-1], reachable, rtol=1e-5)


def test_motors_on_a_holonomic_layout_add_their_rotor_inertia_and_back_emf():
    layout = mecanum_4(wheel_inertia=WHEEL)
    model = HolonomicDrive(ROBOT, layout, MotorDrive(layout, MOTOR, voltages=[3.0] * 4))
    from wmrsim.physics.drivetrain import drive_inertia

    np.testing.assert_allclose(np.array(model.robot.drive_inertia),
                               drive_inertia(layout, [MOTOR] * 4), rtol=1e-14)
    trajectory = model.simulate(options=SimulationOptions(duration=1.0, dt=2e-4, method="rk4"))
    supplied, accounted, mechanical, body = electrical_balance(trajectory, ROBOT, layout)
    np.testing.assert_allclose(accounted, supplied, rtol=1e-6)
    np.testing.assert_allclose(body, mechanical, rtol=1e-6)


def test_a_stiff_back_emf_is_reported_and_integrated_implicitly():
    """The back-EMF's damping joins the friction in the dt warning and the implicit step."""
    strong = DCMotor(torque_constant=0.05, back_emf_constant=0.05, resistance=0.2,
                     gear_ratio=100.0)
    layout = differential(half_track=HALF, wheel_radius=R_W)
    options = SimulationOptions(duration=2.0, dt=0.05, method="semi-implicit-euler")
    drive = MotorDrive(layout, strong, voltages=[1.0, 1.0])
    with pytest.warns(WmrsimWarning, match="large for the friction"), \
            pytest.raises(SimulationError, match="diverged"):
        DifferentialDrive(ROBOT, layout, drive).simulate(options=options)
    implicit = DifferentialDrive(ROBOT, layout, drive).simulate(
        options=SimulationOptions(duration=2.0, dt=0.05, implicit_damping=True))
    np.testing.assert_allclose(implicit.extra["phidot_1"][-1], 1.0 / (0.05 * 100.0), rtol=1e-3)


def test_motor_constants_that_differ_warn():
    with pytest.warns(WmrsimWarning, match="k_t = k_e"):
        DCMotor(torque_constant=0.02, back_emf_constant=0.2, resistance=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        DCMotor(torque_constant=0.02, back_emf_constant=0.0201, resistance=1.0)


@pytest.mark.parametrize(("call", "path"), [
    (lambda: DCMotor(torque_constant=0, back_emf_constant=0.02, resistance=1), "torque_constant"),
    (lambda: DCMotor(0.02, 0.02, resistance=-1), "resistance"),
    (lambda: DCMotor(0.02, 0.02, 1.0, efficiency=1.2), "efficiency"),
    (lambda: DCMotor(0.02, 0.02, 1.0, inductance=-1e-3), "inductance"),
    (lambda: DCMotor(0.02, 0.02, 1.0, current_limit=0), "current_limit"),
    (lambda: MotorDrive(LAYOUT, MOTOR), "command"),
    (lambda: MotorDrive(LAYOUT, MOTOR, voltages=[1, 1], duty=[0, 0]), "command"),
    (lambda: MotorDrive(LAYOUT, MOTOR, duty=[0.5, 0.5]), "supply_voltage"),
    (lambda: MotorDrive(LAYOUT, DCMotor(0.02, 0.02, 1.0, supply_voltage=12), duty=[2, 0]),
     "duty"),
    (lambda: MotorDrive(LAYOUT, [MOTOR], voltages=[1, 1]), "motor"),
    (lambda: MotorDrive(LAYOUT, MOTOR, voltages=[1, 1, 1]), "voltages"),
    (lambda: MotorDrive(LAYOUT, MOTOR, voltages=[1, 1], loop=SpeedLoop()), "loop"),
    (lambda: MotorDrive(LAYOUT, [MOTOR, DCMotor(0.02, 0.02, 1.0, inductance=1e-3)],
                        voltages=[1, 1]), "inductance"),
    (lambda: SpeedLoop(kp=-1), "kp"),
    (lambda: body_speed_setpoints(LAYOUT, [1, 0, 0]), "cmd_vel"),
    (lambda: body_speed_setpoints(LAYOUT, [1, 0, 0, 0]), "cmd_vel"),
])
def test_bad_motor_values_name_the_field(call, path):
    with pytest.raises(ConfigError) as caught:
        call()
    assert caught.value.path == path


@pytest.mark.parametrize("loop", [None, SpeedLoop(kp=3.0, ki=0.0, feedforward=False)])
def test_the_damping_the_dt_check_takes_is_the_slope_of_the_motor_wrench(loop):
    """body_damping against central differences of -d(H^T tau_w)/d(zeta) while motoring:
    an independent path to eta N k_t (k_e N + kp) / R on each wheel."""
    layout = mecanum_4()
    command = {"speeds": [40.0, 30.0, 35.0, 45.0]} if loop else {"voltages": [6.0, 5.0, 7.0, 4.0]}
    drive = MotorDrive(layout, MOTOR, loop=loop, **command)
    zeta, h = np.array([0.02, 0.005, 0.03]), 1e-6  # slow: every motor drives its wheel
    currents = drive.signals(np.zeros(1), np.zeros((1, 3)), zeta[None], drive.initial()[None])
    spins = layout.spin_matrix @ zeta
    assert all(currents[f"current_{k + 1}"][0] * spins[k] > 0 for k in range(4))

    def wrench(z):
        return layout.spin_matrix.T @ drive(0.0, np.zeros(3), z, drive.initial())

    slope = np.column_stack([(wrench(zeta + h * e) - wrench(zeta - h * e)) / (2 * h)
                             for e in np.eye(3)])
    np.testing.assert_allclose(drive.body_damping(), -slope, rtol=1e-6, atol=1e-6)


LIMITED = DCMotor(torque_constant=K, back_emf_constant=K, resistance=R, gear_ratio=N,
                  efficiency=0.8, rotor_inertia=ROTOR, current_limit=3.0, supply_voltage=12.0)
COMMANDS = {
    "constant volts": {"voltages": [6.0, 7.0]},
    "piecewise volts": {"voltages": Schedule.piecewise([0.0, 0.4, 0.9], [[6.0, 7.0], [-3.0, 8.0],
                                                        [12.0, -12.0]], 2, "V")},
    "table volts": {"voltages": Schedule.table([0.0, 0.5, 1.0], [[0.0, 2.0], [9.0, -4.0],
                                                [3.0, 3.0]], 2, "V")},
    "sine volts": {"voltages": Schedule.sine([4.0, 5.0], [6.0, 2.0], [7.0, 3.0], [0.0, 1.0], 2,
                                             "V")},
    "duty": {"duty": [0.5, -0.3]},
}


@pytest.mark.parametrize(("method", "implicit"), [("rk4", False), ("semi-implicit-euler", False),
                                                  ("euler", True)])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_quasi_static_motors_on_the_compiled_kernels_equal_the_reference_path(command, method,
                                                                              implicit):
    """Current limit, back-driven gearbox (eta = 0.8), voltage clipping at the supply and
    every command kind: states, wrench, voltages, currents and powers to 1e-12."""
    from conftest import assert_same_with_signals

    model = DifferentialDrive(Robot(mass=10.0, inertia=0.3, com=(0.05, -0.02),
                                    viscous=(0.5, 0.5, 0.1)), LAYOUT,
                              MotorDrive(LAYOUT, LIMITED, **COMMANDS[command]))
    fast, reference = (model.simulate(zeta0=[0.2, 0.0, 0.3], options=SimulationOptions(
        duration=1.2, dt=1e-3, method=method, engine=engine, implicit_damping=implicit))
        for engine in ("compiled", "python"))
    assert "compiled" in fast.message and "compiled" not in reference.message
    assert sorted(fast.work) == sorted(reference.work)  # integrated by the kernels too
    assert_same_with_signals(fast, reference)


def test_motors_on_omni_and_skid_steer_layouts_run_compiled_too():
    from conftest import assert_same
    from wmrsim.physics.skid_steer import SkidFriction
    from wmrsim.physics.wheels import skid_steer_4
    from wmrsim.sim.models import SkidSteer

    robot = Robot(mass=10.0, inertia=0.3, com=(0.05, -0.02), viscous=(0.5, 0.5, 0.1))
    holonomic = mecanum_4(wheel_inertia=1e-3)
    skid = skid_steer_4()
    for model in (HolonomicDrive(robot, holonomic, MotorDrive(holonomic, LIMITED,
                                                              voltages=[6, 5, 4, 3])),
                  SkidSteer(robot, skid, MotorDrive(skid, LIMITED, voltages=[6, 8, 8, 6]),
                            SkidFriction(0.6, 0.02, 0.05))):
        fast, reference = (model.simulate(zeta0=[0.2, 0.0, 0.3], options=SimulationOptions(
            duration=1.0, dt=1e-3, method="rk4", engine=engine))
            for engine in ("compiled", "python"))
        assert_same(fast, reference)


INDUCTIVE = DCMotor(torque_constant=K, back_emf_constant=K, resistance=R, gear_ratio=N,
                    efficiency=0.8, rotor_inertia=ROTOR, current_limit=3.0, supply_voltage=12.0,
                    inductance=2e-3)
SET_POINTS = Schedule.piecewise([0.0, 0.4, 0.9], [[6.0, 8.0], [-4.0, 9.0], [11.0, -11.0]], 2,
                                "rad/s")  # the no-load speed at the 12 V supply: 12 rad/s
STATEFUL = {  # the drive's own states: currents (inductance), integrals (a speed loop), both
    "inductive volts": lambda: MotorDrive(LAYOUT, INDUCTIVE, **COMMANDS["piecewise volts"]),
    "quasi-static loop": lambda: MotorDrive(LAYOUT, LIMITED, speeds=SET_POINTS),
    "inductive loop": lambda: MotorDrive(LAYOUT, INDUCTIVE, speeds=SET_POINTS,
                                         loop=SpeedLoop(kp=0.5, ki=5.0)),
    "loop without feed-forward": lambda: MotorDrive(
        LAYOUT, INDUCTIVE, speeds=Schedule.table([0.0, 0.6, 1.2], [[8.0, 0.0], [11.0, 4.0],
                                                 [-2.0, 6.0]], 2, "rad/s"),
        loop=SpeedLoop(feedforward=False)),
}


@pytest.mark.parametrize(("method", "implicit"), [("rk4", False), ("semi-implicit-euler", False),
                                                  ("euler", True)])
@pytest.mark.parametrize("drive", sorted(STATEFUL))
def test_motors_with_states_on_the_compiled_kernels_equal_the_reference_path(drive, method,
                                                                             implicit):
    """Inductance currents (held at the current limit) and speed-loop integrals (stopped by
    the anti-windup at the supply voltage) carried through the kernels' stages, implicit
    in R / L with implicit damping: states, voltages, currents, powers, set-points to 1e-12."""
    from conftest import assert_same_with_signals

    model = DifferentialDrive(Robot(mass=10.0, inertia=0.3, com=(0.05, -0.02),
                                    viscous=(0.5, 0.5, 0.1)), LAYOUT, STATEFUL[drive]())
    fast, reference = (model.simulate(zeta0=[0.2, 0.0, 0.3], options=SimulationOptions(
        duration=1.2, dt=1e-3, method=method, engine=engine, implicit_damping=implicit))
        for engine in ("compiled", "python"))
    assert "compiled" in fast.message and "compiled" not in reference.message
    assert fast.work  # integrated by the kernels: their transients between rows included
    assert_same_with_signals(fast, reference)
    current = np.abs(reference.extra["current_1"])
    if "inductive" in drive:  # the current limit reached, never passed, and left
        assert 3.0 - 1e-6 <= current.max() <= 3.0 + 1e-12 and current.min() < 3.0
    if "loop" in drive:  # the loop saturated (at the supply or the current limit) and left it
        voltage = np.abs(reference.extra["voltage_1"])
        assert voltage.max() >= 12.0 - 1e-9 or current.max() >= 0.99 * 3.0
        assert np.mean(voltage < 11.0) > 0.2


def test_a_stateful_drive_on_omni_wheels_and_a_cmd_vel_schedule_run_compiled():
    """Four inductive motors behind mecanum wheels, speed-looped on a piecewise cmd_vel
    (mapped to the wheels' set-points row by row): compiled equals the reference path."""
    from conftest import assert_same_with_signals

    holonomic = mecanum_4(wheel_inertia=1e-3)
    command = Schedule.piecewise([0.0, 0.5], [[0.4, 0.1, 0.5], [-0.2, 0.3, -1.0]], 3,
                                 "m/s, m/s, rad/s")
    setpoints = body_speed_setpoints(holonomic, command)
    assert isinstance(setpoints, Schedule) and setpoints.width == 4
    np.testing.assert_allclose(setpoints(0.7), holonomic.spin_matrix @ [-0.2, 0.3, -1.0],
                               rtol=1e-15)
    model = HolonomicDrive(Robot(mass=10.0, inertia=0.3, com=(0.05, -0.02)), holonomic,
                           MotorDrive(holonomic, INDUCTIVE, speeds=setpoints))
    fast, reference = (model.simulate(zeta0=[0.2, 0.0, 0.3], options=SimulationOptions(
        duration=1.0, dt=1e-3, method="rk4", engine=engine)) for engine in ("compiled", "python"))
    assert "compiled" in fast.message
    assert_same_with_signals(fast, reference)


def test_a_blown_up_motor_current_is_named_like_the_reference_path():
    """Explicit Euler far beyond a current's R / L: both engines stop at the same step and
    name the same state, the current, with the same last good rows."""
    fast_coil = DCMotor(torque_constant=K, back_emf_constant=K, resistance=R, gear_ratio=N,
                        inductance=1e-5)
    model = DifferentialDrive(ROBOT, LAYOUT, MotorDrive(LAYOUT, fast_coil, voltages=[6.0, 5.0]))
    errors = []
    for engine in ("compiled", "python"):
        with pytest.warns(WmrsimWarning, match="fastest decay rate = 100"), \
                pytest.raises(SimulationError) as caught:
            model.simulate(options=SimulationOptions(duration=0.5, dt=1e-3, method="euler",
                                                     engine=engine))
        errors.append(caught.value)
    fast, reference = errors
    assert fast.component == reference.component == "current[0] (i_1)"
    assert fast.step == reference.step and fast.time == reference.time
    np.testing.assert_allclose(fast.trajectory.zeta, reference.trajectory.zeta, rtol=1e-12)
    holonomic = mecanum_4()  # a failed run keeps its wheel signals on both engines
    drive = MotorDrive(holonomic, fast_coil, voltages=[6.0, 5.0, 4.0, 3.0])
    extras = []
    for engine in ("compiled", "python"):
        with pytest.warns(WmrsimWarning, match="= 100 >= 1"), \
                pytest.raises(SimulationError) as caught:
            HolonomicDrive(ROBOT, holonomic, drive).simulate(options=SimulationOptions(
                duration=0.5, dt=1e-3, method="euler", engine=engine))
        extras.append(caught.value.trajectory.extra)
    assert sorted(extras[0]) == sorted(extras[1]) and "current_4" in extras[0]
    np.testing.assert_allclose(extras[0]["current_1"], extras[1]["current_1"], rtol=1e-12)


def test_a_callable_motor_command_stays_on_the_reference_path_by_name():
    options = SimulationOptions(duration=0.5, dt=1e-3, method="rk4", engine="compiled")
    sine = Schedule.sine([0.3, 0.0], [0.1, 0.4], [2.0, 3.0], [0.0, 0.0], 2, "m/s, rad/s")
    for drive, why in ((MotorDrive(LAYOUT, MOTOR, voltages=lambda t, eta, zeta: [6.0, 6.0]),
                        "callable"),
                       (MotorDrive(LAYOUT, MOTOR, speeds=body_speed_setpoints(LAYOUT, sine)),
                        "sine cmd_vel")):
        with pytest.raises(ConfigError, match=f"engine.*{why}"):
            DifferentialDrive(ROBOT, LAYOUT, drive).simulate(options=options)


def test_a_motor_wheel_drive_given_to_simulate_picks_its_engine_like_the_wheel_models():
    """simulate(robot, wrench=WheelDrive(layout, MotorDrive(...))): a short run stays on the
    reference path (integrated works) even with the kernels loaded; a compiled one agrees."""
    from conftest import assert_same
    from wmrsim import simulate
    from wmrsim.sim import kernels  # noqa: F401 - loaded, as after any earlier compiled run
    from wmrsim.sim.drives import WheelDrive

    layout = mecanum_4()
    drive = WheelDrive(layout, MotorDrive(layout, MOTOR, voltages=[1.0, 2.0, 3.0, 4.0]))
    robot = Robot(mass=10.0, inertia=0.2)
    short = simulate(robot, wrench=drive, duration=1.0, dt=1e-3, method="rk4")
    assert "compiled" not in short.message and short.work
    compiled = simulate(robot, wrench=drive, duration=1.0, dt=1e-3, method="rk4",
                        engine="compiled")
    assert "compiled" in compiled.message
    assert_same(compiled, short)
