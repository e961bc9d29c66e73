"""Scenario files with a wheels block and wheel-torque inputs, end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import assert_config_error, build, invoke, run_file
from wmrsim import ConfigError, Robot, WmrsimWarning
from wmrsim.io.scenario import build_run


def test_mecanum_with_a_piecewise_torque_pattern_moves_sideways_then_stops(tmp_path):
    data = {"name": "mecanum-sideways", "robot": {"mass": 8.0, "inertia": 0.3},
            "friction": {"viscous": 0.5},
            "wheels": {"layout": "mecanum-4", "wheel_radius": 0.05},
            "input": {"wheel_torques": {"type": "piecewise", "times": [0, 4],
                                        "values": [[-0.1, 0.1, -0.1, 0.1], [0, 0, 0, 0]]}},
            "simulation": {"duration": 8.0, "dt": 0.01, "method": "rk4"}}
    out = run_file(data, tmp_path)
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[13:] == ["phidot_1", "phidot_2", "phidot_3", "phidot_4", "tau_w_1", "tau_w_2",
                           "tau_w_3", "tau_w_4"]
    np.testing.assert_allclose(table[:, [1, 3]], 0.0, atol=1e-12)  # no x, no turn
    assert table[-1, 2] > 0.1  # moved left
    # F_y = 4 * 0.1 / 0.05 = 8 N on 8 kg with b = 0.5: v(4) = 16 (1 - exp(-0.25))
    v4 = table[np.argmin(np.abs(table[:, 0] - 4.0)), 5]
    np.testing.assert_allclose(v4, 16 * (1 - np.exp(-0.5 * 4 / 8)), rtol=1e-6)


def test_a_differential_drive_scenario_runs_the_no_slip_model(tmp_path):
    data = {"name": "diff", "robot": {"mass": 10.0, "inertia": 0.2, "com": [0.1, 0.0]},
            "friction": {"viscous": [0.5, 0.5, 0.3]},
            "wheels": {"layout": "differential", "half_track": 0.2, "wheel_radius": 0.1,
                       "mu": 0.5, "model": "multiplier"},
            "input": {"wheel_torques": {"type": "sine", "offset": [0.2, 0.3],
                                        "amplitude": [0.05, 0.0], "omega": [1.0, 0.0],
                                        "phase": [0.0, 0.0]}},
            "simulation": {"duration": 5.0, "dt": 0.01, "method": "rk4"}}
    spec = build(data)
    run = spec.simulate()
    assert "multiplier" in run.message and run.extra["drift"].max() < 1e-12
    np.testing.assert_allclose(run.zeta[:, 1], 0.0, atol=1e-12)
    assert {"F_lat", "phidot_1", "phidot_2"} <= set(run.extra)


def test_skid_steer_and_omni_table_scenarios(tmp_path):
    skid = build({"wheels": {"layout": "skid-steer-4", "mu": 0.4},
                  "robot": {"mass": 20.0, "inertia": 0.8}, "friction": {"viscous": 2.0},
                  "input": {"wheel_torques": [0.2, 0.2, 0.2, 0.2]},
                  "simulation": {"duration": 2.0, "dt": 0.002, "method": "rk4"}}).simulate()
    assert skid.zeta[-1, 0] > 0 and abs(skid.zeta[-1, 2]) < 1e-12
    (tmp_path / "omni.csv").write_text("t,tau_w_1,tau_w_2,tau_w_3\n0,0,0,0\n2,0.1,0.1,0.1\n")
    omni = build({"wheels": {"layout": "omni-3"}, "robot": {"mass": 5.0, "inertia": 0.1},
                  "input": {"wheel_torques": {"type": "table", "file": "omni.csv"}},
                  "simulation": {"duration": 2.0, "dt": 0.01, "method": "rk4"}},
                 base=tmp_path).simulate()
    np.testing.assert_allclose(omni.zeta[:, :2], 0.0, atol=1e-12)  # equal torques: pure yaw
    assert omni.zeta[-1, 2] > 0


def test_a_controller_on_mecanum_wheels_tracks_through_allocation(tmp_path):
    data = {"name": "mecanum-circle", "robot": {"mass": 8.0, "inertia": 0.3},
            "wheels": {"layout": "mecanum-4", "torque_limit": 5.0},
            "reference": {"type": "circle", "radius": 1.5, "rate": 0.4, "heading": "hold",
                          "hold": 0.0},
            "controller": {"type": "computed-torque", "kp": 4.0, "kd": 4.0},
            "simulation": {"duration": 10.0, "dt": 0.01, "method": "rk4"}}
    out = run_file(data, tmp_path)
    record = json.loads((out / "run.json").read_text())
    assert max(record["summary"]["tracking"]["max"]) < 1e-6  # exact model, within the limits


@pytest.mark.parametrize(
    ("data", "path", "words"),
    [
        ({"input": {"wheel_torques": [1, 1]}}, "input.wheel_torques", "wheels block"),
        ({"wheels": {"layout": "mecanum-4"}, "input": {"wheel_torques": [1, 1]}},
         "input.wheel_torques", "4 finite numbers (N m, one per wheel), not 2"),
        ({"wheels": {"layout": "differential"}, "input": {"wrench": [1, 0, 0]}},
         "input.wrench", "wheel_torques instead"),
        ({"wheels": {"layout": "omni-3", "half_track": 0.3}}, "wheels.half_track", "only radius"),
        ({"wheels": {"layout": "tricycle"}}, "wheels.layout", "differential"),
        ({"wheels": {"layout": "custom"}}, "wheels.wheels", "a list of wheels"),
        ({"wheels": {"layout": "custom", "wheels": [{"position": [0, 0], "kind": "mecanum",
                                                     "gamma": "90 deg"}, {"position": [1, 0]}]}},
         "wheels.wheels[0].gamma", "90 deg"),
        ({"wheels": {"layout": "differential", "half_track": -0.2}}, "wheels.half_track",
         "from 0.0001 to 1000"),
        ({"wheels": {"layout": "differential", "wheel_radius": 1e308}}, "wheels.wheel_radius",
         "from 0.0001 to 1000"),
        ({"wheels": {"layout": "custom", "wheels": [{"position": [0, 1e300]},
                                                    {"position": [0, -1]}]}},
         "wheels.wheels[0].position", "within 1000 m"),
        ({"wheels": {"layout": "differential"}, "initial": {"velocity": [1, 0.5, 0]}},
         "initial.velocity[1]", "do not slide"),
        ({"wheels": {"layout": "skid-steer-4"}, "reference": {"type": "circle"},
          "controller": {"type": "computed-torque"}}, "controller", "omni or mecanum"),
    ],
)
def test_bad_wheel_blocks_name_the_key(data, path, words):
    assert_config_error(data, path, words)


EXAMPLES = sorted((__import__("pathlib").Path(__file__).resolve().parents[1] / "examples")
                  .glob("*.yaml"))


@pytest.mark.parametrize("example", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_scenario_validates_and_runs(example):
    from wmrsim.io.scenario import read_scenario_file, with_overrides

    scenario, base = read_scenario_file(example)
    run = build_run(with_overrides(scenario, duration=2.0), base).simulate()
    assert run.success and run.t[-1] == 2.0 and np.all(np.isfinite(run.eta))


def test_the_mecanum_square_closes_and_never_turns():
    from wmrsim.io.scenario import read_scenario_file

    example = next(p for p in EXAMPLES if p.stem == "mecanum-square")
    run = build_run(*read_scenario_file(example)).simulate()
    np.testing.assert_allclose(run.eta[:, 2], 0.0, atol=1e-12)
    # each push moves it F T / b in the end; at t = 12 the last push's tail,
    # (F / b) (m / b) exp(-4 s / 0.5 s) = 0.5 * 0.5 * 3.4e-4 m, is still to come
    np.testing.assert_allclose(run.eta[-1, :2], [0.0, 0.0], atol=0.5 * 0.5 * np.exp(-8) * 1.1)
    assert np.ptp(run.eta[:, 0]) > 0.9 and np.ptp(run.eta[:, 1]) > 0.9


def test_inverse_allocates_the_required_wrench_to_the_wheels(tmp_path):
    data = {"name": "mecanum-inverse", "robot": {"mass": 8.0, "inertia": 0.3},
            "friction": {"viscous": 0.5},
            "wheels": {"layout": "mecanum-4", "wheel_radius": 0.05},
            "reference": {"type": "circle", "radius": 1.0, "rate": 0.5, "heading": "hold",
                          "hold": 0.0},
            "simulation": {"duration": 4.0, "dt": 0.01, "output_dt": 0.1}}
    path = tmp_path / "inverse.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    result = invoke("inverse", str(path), "--out", str(out), "--quiet")
    assert result.exit_code == 0, result.output
    wheels = np.loadtxt(out / "wheel_torques.csv", delimiter=",", skiprows=1)
    need = np.loadtxt(out / "required_wrench.csv", delimiter=",", skiprows=1)
    from wmrsim.physics.wheels import mecanum_4

    layout = mecanum_4(wheel_radius=0.05)
    np.testing.assert_allclose(layout.wrench(wheels[:, 1:5]), need[:, 4:7], atol=1e-10)
    np.testing.assert_allclose(wheels[:, 5:8], 0.0, atol=1e-10)  # holonomic: no shortfall
    record = json.loads((out / "inverse.json").read_text())
    assert record["wheels"]["layout"] == "mecanum-4" and "wheel_torques.csv" in record["outputs"]


def test_wheel_inertia_in_a_scenario_is_the_drive_train_of_the_model():
    """The coasting mecanum case of the SPEC from a scenario file: r stays, the velocity
    turns at m r0 / (m + 4 J / r_w^2); a custom layout takes each wheel's inertia."""
    m, j, r_w, u0, r0 = 10.0, 0.004, 0.05, 0.5, 0.8
    run = build({"robot": {"mass": m, "inertia": 0.2},
                 "wheels": {"layout": "mecanum-4", "wheel_radius": r_w, "wheel_inertia": j},
                 "initial": {"velocity": [u0, 0.0, r0]},
                 "simulation": {"duration": 2.0, "dt": 0.001, "method": "rk4"}}).simulate()
    turn = m * r0 / (m + 4 * j / r_w**2)
    np.testing.assert_allclose(run.zeta[:, 0], u0 * np.cos(turn * run.t), atol=1e-10)
    wheels = [{"position": [0.25 * sx, 0.2 * sy], "kind": "mecanum", "gamma": g,
               "radius": r_w, "inertia": j}
              for (sx, sy), g in zip([(1, 1), (1, -1), (-1, -1), (-1, 1)],
                                     ["-45 deg", "45 deg", "-45 deg", "45 deg"], strict=True)]
    custom = build({"robot": {"mass": m, "inertia": 0.2},
                    "wheels": {"layout": "custom", "wheels": wheels},
                    "initial": {"velocity": [u0, 0.0, r0]},
                    "simulation": {"duration": 2.0, "dt": 0.001, "method": "rk4"}}).simulate()
    np.testing.assert_allclose(custom.zeta, run.zeta, atol=1e-12)


@pytest.mark.parametrize(("wheels", "path", "words"), [
    ({"layout": "mecanum-4", "wheel_inertia": [0.1, 0.1]}, "wheels.wheel_inertia", "4 of them"),
    ({"layout": "mecanum-4", "wheel_inertia": -1}, "wheels.wheel_inertia", "from 0 to 1e+06"),
    ({"layout": "mecanum-4", "wheel_inertia": 1e300}, "wheels.wheel_inertia", "from 0 to 1e+06"),
    ({"layout": "differential", "wheel_radius": 1e-4, "wheel_inertia": 1e5},
     "wheels.wheel_inertia", "within 1e+12"),
    ({"layout": "mecanum-4", "wheel_inertia": "heavy"}, "wheels.wheel_inertia", "number"),
    ({"layout": "custom", "wheel_inertia": 0.1,
      "wheels": [{"position": [0, 0.2], "kind": "omni"}] * 3}, "wheels.wheel_inertia",
     "its own radius, torque_limit and inertia"),
    ({"layout": "custom", "wheels": [{"position": [0.2, 0.0], "kind": "omni", "inertia": -2},
                                     {"position": [0, 0.2], "kind": "omni", "beta": 1.6},
                                     {"position": [-0.2, 0], "kind": "omni", "beta": 3.1}]},
     "wheels.wheels[0].inertia", ">= 0"),
])
def test_bad_wheel_inertia_names_the_key(wheels, path, words):
    assert_config_error({"wheels": wheels}, path, words)


MOTOR = {"torque_constant": 0.02, "back_emf_constant": 0.02, "resistance": 1.0,
         "gear_ratio": 50.0, "efficiency": 0.9, "rotor_inertia": 1e-6, "supply_voltage": 12.0}
DIFFERENTIAL = {"layout": "differential", "half_track": 0.2, "wheel_radius": 0.05,
                "wheel_inertia": 1e-3}


def test_motor_inputs_in_a_scenario_are_the_motor_drive_of_the_api():
    from wmrsim.physics.drivetrain import DCMotor
    from wmrsim.physics.wheels import differential
    from wmrsim.sim.models import DifferentialDrive, SimulationOptions
    from wmrsim.sim.motors import MotorDrive

    robot = {"mass": 10.0, "inertia": 0.3}
    simulation = {"duration": 1.0, "dt": 1e-3, "method": "rk4"}
    by_file = build({"robot": robot, "wheels": {**DIFFERENTIAL, "motor": MOTOR},
                     "input": {"wheel_duty": [0.5, 0.25]}, "simulation": simulation}).simulate()
    layout = differential(half_track=0.2, wheel_radius=0.05, wheel_inertia=1e-3)
    model = DifferentialDrive(Robot(mass=10.0, inertia=0.3), layout,
                              MotorDrive(layout, DCMotor(**MOTOR), voltages=[6.0, 3.0]))
    by_api = model.simulate(options=SimulationOptions(**simulation))
    np.testing.assert_allclose(by_file.zeta, by_api.zeta, rtol=0, atol=1e-14)
    per_wheel = build({"robot": robot, "wheels": {**DIFFERENTIAL, "motor": [MOTOR, MOTOR]},
                       "input": {"wheel_voltages": [6.0, 3.0]},
                       "simulation": simulation}).simulate()
    np.testing.assert_allclose(per_wheel.zeta, by_api.zeta, rtol=0, atol=1e-14)
    tracked = build({"robot": robot, "friction": {"viscous": [0.5, 0.5, 0.1]},
                     "wheels": {**DIFFERENTIAL, "motor": MOTOR, "speed_loop": {"kp": 2, "ki": 20}},
                     "input": {"cmd_vel": [0.4, 0.5]},
                     "simulation": {**simulation, "duration": 6.0}}).simulate()
    np.testing.assert_allclose(tracked.zeta[-1], [0.4, 0.0, 0.5], atol=1e-6)
    assert "phidot_d_1" in tracked.extra


def test_torque_inputs_with_a_motor_block_count_the_rotor_inertia():
    """Torque mode: a current-controlled driver delivers the torques, the rotors still spin."""
    plain = build({"wheels": DIFFERENTIAL, "input": {"wheel_torques": [0.2, 0.2]}})
    torque_mode = {key: value for key, value in MOTOR.items() if key != "supply_voltage"}
    geared = build({"wheels": {**DIFFERENTIAL, "motor": torque_mode},
                    "input": {"wheel_torques": [0.2, 0.2]}})
    extra = 2 * 50.0**2 * 1e-6 / 0.05**2  # 2 N^2 I_rotor / r_w^2, kg
    assert geared.model.robot.drive_inertia[0][0] == pytest.approx(
        plain.model.robot.drive_inertia[0][0] + extra)
    limited = build({"wheels": {**DIFFERENTIAL, "motor": {**torque_mode, "current_limit": 0.1}},
                     "input": {"wheel_torques": [0.2, 0.2]},
                     "simulation": {"duration": 0.5}}).simulate()
    np.testing.assert_allclose(limited.extra["tau_w_1"], 0.9 * 50 * 0.02 * 0.1)  # eta N k_t i
    with pytest.raises(ConfigError, match=r"wheels.motor.supply_voltage: .*torque mode"):
        build({"wheels": {**DIFFERENTIAL, "motor": MOTOR}, "input": {"wheel_torques": [0, 0]}})


def test_a_motor_warning_at_load_time_reaches_the_run_notes():
    mismatched = {**MOTOR, "back_emf_constant": 0.3}
    with pytest.warns(WmrsimWarning, match="k_t = k_e"):
        run = build({"wheels": {**DIFFERENTIAL, "motor": mismatched},
                     "input": {"wheel_voltages": [1, 1]}})
    assert any("wheels.motor" in note and "k_t = k_e" in note for note in run.notes)


@pytest.mark.parametrize(("data", "path", "words"), [
    ({"wheels": DIFFERENTIAL, "input": {"wheel_voltages": [1, 1]}}, "wheels.motor",
     "a motor block for input.wheel_voltages"),
    ({"wheels": {**DIFFERENTIAL, "motor": MOTOR},
      "input": {"wheel_voltages": [1, 1], "wheel_torques": [1, 1]}}, "input.wheel_voltages",
     "one wheel input"),
    ({"wheels": {**DIFFERENTIAL, "motor": [MOTOR]}, "input": {"wheel_voltages": [1, 1]}},
     "wheels.motor", "a list of 2"),
    ({"wheels": {**DIFFERENTIAL, "motor": {**MOTOR, "resistance": -1}},
      "input": {"wheel_voltages": [1, 1]}}, "wheels.motor.resistance", "from 1e-06 to 1e+06"),
    ({"wheels": {**DIFFERENTIAL, "motor": {**MOTOR, "gear_ratio": 1e160}},
      "input": {"wheel_voltages": [1, 1]}}, "wheels.motor.gear_ratio", "from 0.001 to 100000"),
    ({"wheels": {**DIFFERENTIAL, "motor": {**MOTOR, "inductance": 1e-30}},
      "input": {"wheel_voltages": [1, 1]}}, "wheels.motor.inductance", "or 0"),
    ({"wheels": {**DIFFERENTIAL, "motor": MOTOR}, "input": {"cmd_vel": [1e300, 0.5]}},
     "input.cmd_vel", "within 1e+06"),
    ({"wheels": {**DIFFERENTIAL, "motor": MOTOR}, "input": {"wheel_voltages": {
        "type": "sine", "offset": [1e308, 1e308], "amplitude": [1e308, 1e308],
        "omega": [1, 1], "phase": [0, 0]}}}, "input.wheel_voltages", "within 1e+06"),
    ({"wheels": {**DIFFERENTIAL, "motor": [MOTOR, {**MOTOR, "efficiency": 2}]},
      "input": {"wheel_voltages": [1, 1]}}, "wheels.motor[1].efficiency", "a fraction"),
    ({"wheels": {**DIFFERENTIAL, "motor": {**MOTOR, "colour": "red"}},
      "input": {"wheel_voltages": [1, 1]}}, "wheels.motor.colour", "no such key"),
    ({"wheels": {**DIFFERENTIAL, "motor": {"resistance": 1}},
      "input": {"wheel_voltages": [1, 1]}}, "wheels.motor.torque_constant", "missing"),
    ({"wheels": {**DIFFERENTIAL, "motor": MOTOR}, "input": {"wheel_duty": [1.5, 0]}},
     "input.wheel_duty", "[-1, 1]"),
    ({"wheels": {**DIFFERENTIAL, "motor": MOTOR},
      "input": {"wheel_duty": {"type": "sine", "offset": [0.5, 0.5], "amplitude": [0.8, 0],
                               "omega": [1, 1], "phase": [0, 0]}}}, "input.wheel_duty", "1.3"),
    ({"wheels": {**DIFFERENTIAL, "motor": {**MOTOR, "supply_voltage": None}},
      "input": {"wheel_duty": [0.5, 0.5]}}, "wheels.motor.supply_voltage", "supply"),
    ({"wheels": {**DIFFERENTIAL, "motor": MOTOR, "speed_loop": {"kp": 1}},
      "input": {"wheel_voltages": [1, 1]}}, "wheels.speed_loop", "no speed loop"),
    ({"wheels": {**DIFFERENTIAL, "motor": MOTOR, "speed_loop": {"kp": -1}},
      "input": {"cmd_vel": [1, 0]}}, "wheels.speed_loop.kp", "gain"),
    ({"wheels": {**DIFFERENTIAL, "motor": MOTOR}, "input": {"cmd_vel": [1, 0, 0]}},
     "input.cmd_vel", "2 finite numbers (m/s, rad/s: v_x, omega)"),
    ({"wheels": {**DIFFERENTIAL, "motor": MOTOR}, "input": {"wheel_speeds": [1, 2, 3]}},
     "input.wheel_speeds", "2 finite numbers (rad/s"),
    ({"input": {"wheel_voltages": [1, 1]}}, "input.wheel_voltages", "a wheels block"),
    ({"wheels": {"layout": "mecanum-4", "motor": MOTOR}, "reference": {"type": "circle",
      "radius": 1, "rate": 0.5}, "controller": {"type": "computed-torque"},
      "input": {"wheel_voltages": [1, 1, 1, 1]}}, "input.wheel_voltages", "controller"),
])
def test_bad_motor_blocks_name_the_key(data, path, words):
    assert_config_error(data, path, words)


def test_motor_constants_that_differ_warn_with_the_key():
    with pytest.warns(WmrsimWarning, match=r"wheels.motor: .*k_t = k_e"):
        build({"wheels": {**DIFFERENTIAL, "motor": {**MOTOR, "back_emf_constant": 0.2}},
               "input": {"wheel_voltages": [1, 1]}})


@pytest.mark.parametrize("example", sorted((Path(__file__).parents[1] / "examples")
                                           .glob("*.yaml")), ids=lambda p: p.stem)
def test_every_example_closes_its_energy_balance(example):
    """Works integrated with the run: the residual is the integrator's, not a quadrature's."""
    from wmrsim.io.scenario import prepare_run
    from wmrsim.sim.summary import run_summary

    energy = run_summary(prepare_run(example)[1].simulate())["energy"]
    scale = max(abs(value) for key, value in energy.items()
                if key.startswith(("work", "kinetic", "electrical_in")))
    assert energy["integrated"]
    assert abs(energy["residual"]) < 1e-6 * scale, energy
    if "electrical_residual" in energy:
        assert abs(energy["electrical_residual"]) < 1e-6 * scale, energy


def test_the_steady_state_of_a_wheel_driven_run_comes_from_its_wheel_inputs():
    """differential-circle: the reduced balance b_u u - m x_bc r^2 = (tau_L + tau_R)/r_w and
    b_r r + m x_bc u r = b (tau_R - tau_L)/r_w, solved here by SciPy (8.0 m/s, a 332 m
    circle); a motor drive under equal voltages: u = F_V / c; varying inputs: none."""
    from scipy.optimize import fsolve

    from wmrsim.io.scenario import prepare_run

    _, run = prepare_run(str(Path(__file__).parents[1] / "examples" / "differential-circle.yaml"))
    zeta, reason = run.model.steady_state(np.zeros(3))
    m, x_bc, b_u, b_r, r_w, b = 10.0, 0.1, 0.5, 0.3, 0.1, 0.2
    tau_l, tau_r = 0.15, 0.25
    u, r = fsolve(lambda z: [b_u * z[0] - m * x_bc * z[1]**2 - (tau_l + tau_r) / r_w,
                             b_r * z[1] + m * x_bc * z[0] * z[1] - b * (tau_r - tau_l) / r_w],
                  [1.0, 0.1], xtol=1e-14)
    assert reason == ""
    np.testing.assert_allclose(zeta, [u, 0.0, r], rtol=1e-9)
    assert abs(u - 8.0) < 0.01 and abs(u / r - 332.1) < 0.5
    volts = build({"robot": {"mass": 10.0, "inertia": 0.3}, "friction": {"viscous": 0.5},
                   "wheels": {**DIFFERENTIAL, "motor": MOTOR},
                   "input": {"wheel_voltages": [6.0, 6.0]}})
    force = 2 * 0.9 * 50 * 0.02 * 6.0 / (1.0 * 0.05)
    damping = 0.5 + 2 * 0.9 * 50**2 * 0.02**2 / (1.0 * 0.05**2)
    np.testing.assert_allclose(volts.model.steady_state(np.zeros(3))[0], [force / damping, 0, 0],
                               rtol=1e-9, atol=1e-12)
    varying = build({"wheels": DIFFERENTIAL, "input": {"wheel_torques": {
        "type": "piecewise", "times": [0, 1], "values": [[1, 1], [0, 0]]}}})
    assert varying.model.steady_state(np.zeros(3)) == (None, "none: the input varies")


@pytest.mark.slow
def test_a_skid_steer_run_settles_on_the_steady_state_its_summary_names():
    from wmrsim.io.scenario import prepare_run

    example = str(Path(__file__).parents[1] / "examples" / "skid-steer-turn.yaml")
    _, run = prepare_run(example)  # 12 s: close to, not at, the steady state
    near = run.simulate().zeta[-1]
    zeta, reason = run.model.steady_state(near)
    assert reason == "" and np.abs(near - zeta).max() > 1e-5
    _, longer = prepare_run(example, duration=40.0)
    np.testing.assert_allclose(longer.simulate().zeta[-1], zeta, atol=1e-6)


def test_inverse_of_a_skid_steer_goes_through_its_tyres_and_its_torques_run_it(tmp_path):
    """wmrsim inverse writes the torques that skid the robot along u(t), r(t); run with them
    as a table input, the forward model follows u and r (to the table's interpolation)."""
    data = {"name": "skid-inverse", "robot": {"mass": 20.0, "inertia": 0.8},
            "friction": {"viscous": 0.5},
            "wheels": {"layout": "skid-steer-4", "half_wheelbase": 0.2, "half_track": 0.25,
                       "mu": 0.6, "smoothing": 0.05},
            "reference": {"type": "figure-eight", "size": 2.0, "rate": 0.3},
            "simulation": {"duration": 6.0, "dt": 0.002, "method": "rk4", "output_dt": 0.01}}
    path = tmp_path / "skid.yaml"
    path.write_text(yaml.safe_dump(data))
    result = invoke("inverse", str(path), "--out", str(tmp_path / "inv"), "--quiet")
    assert result.exit_code == 0, result.output
    header = (tmp_path / "inv" / "wheel_torques.csv").read_text().splitlines()[0]
    assert header.endswith("saturated,v,e_x,e_y,e_psi")
    record = json.loads((tmp_path / "inv" / "inverse.json").read_text())
    assert record["wheels"]["skid_steer"]["peak_lateral_velocity"] > 0.05
    table = np.loadtxt(tmp_path / "inv" / "wheel_torques.csv", delimiter=",", skiprows=1)
    torques = tmp_path / "torques.csv"
    torques.write_text("t,tau_w_1,tau_w_2,tau_w_3,tau_w_4\n" + "\n".join(
        ",".join(f"{value:.17g}" for value in row[:5]) for row in table) + "\n")
    forward = {**data, "input": {"wheel_torques": {"type": "table", "file": str(torques)}}}
    run = build(forward, base=tmp_path).simulate()
    from wmrsim.physics.kinematics import inertial_to_body

    reference = build(forward, base=tmp_path).reference
    eta_d, eta_dot_d, _ = reference.sample(run.t)
    zeta_d = inertial_to_body(eta_d[:, 2], eta_dot_d)
    np.testing.assert_allclose(run.zeta[:, [0, 2]], zeta_d[:, [0, 2]], atol=2e-4)
    np.testing.assert_allclose(run.zeta[:, 1], table[:, 9], atol=2e-4)


def test_contact_friction_lets_a_differential_drive_slide_in_a_scenario(tmp_path):
    from wmrsim.sim.models import SlidingDifferential

    data = {"robot": {"mass": 10.0, "inertia": 0.2},
            "friction": {"viscous": [0.2, 0.2, 0.05]},
            "wheels": {"layout": "differential", "contact": "friction", "mu": 0.05,
                       "rolling": 0.0, "smoothing": 0.01},
            "initial": {"velocity": [2.0, 0.0, 0.0]},
            "input": {"wheel_torques": [0.2, 1.0]},
            "simulation": {"duration": 5.0, "dt": 0.002, "method": "rk4", "output_dt": 0.05}}
    run = build(data)
    assert isinstance(run.model, SlidingDifferential)
    trajectory = run.simulate()
    assert np.abs(trajectory.zeta[:, 1]).max() > 0.1
    assert "F_lat_1" in trajectory.extra and "W_tyres" in trajectory.work
    tracked = {**data, "initial": {}, "input": {},
               "wheels": {**data["wheels"], "mu": 0.8},
               "reference": {"type": "circle", "radius": 1.5, "rate": 0.4}}
    path = tmp_path / "sliding.yaml"
    path.write_text(yaml.safe_dump(tracked))
    result = invoke("inverse", str(path), "--out", str(tmp_path / "inv"), "--quiet")
    assert result.exit_code == 0, result.output
    header = (tmp_path / "inv" / "wheel_torques.csv").read_text().splitlines()[0]
    assert header == "t,tau_w_1,tau_w_2,short_Fx,short_Fy,short_Mz,saturated,v,e_x,e_y,e_psi"


@pytest.mark.parametrize(("wheels", "path", "words"), [
    ({"layout": "differential", "contact": "friction", "model": "multiplier"}, "wheels.model",
     "contact: friction"),
    ({"layout": "differential", "contact": "friction", "stop_on_slip": True},
     "wheels.stop_on_slip", "contact: friction"),
    ({"layout": "differential", "smoothing": 0.02}, "wheels.smoothing", "contact: friction"),
    ({"layout": "skid-steer-4", "contact": "friction"}, "wheels.contact", "differential"),
    ({"layout": "differential", "contact": "slippery"}, "wheels.contact", "no-slip"),
])
def test_bad_contact_keys_name_the_key(wheels, path, words):
    assert_config_error({"wheels": wheels}, path, words)
