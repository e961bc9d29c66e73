"""Scenario files: the documented schema, defaults, units, and errors that name the key."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import BAD_SCENARIOS, assert_config_error, build
from wmrsim import ConfigError, PiecewiseWrench, SineWrench, TableWrench
from wmrsim.io.builtin import BUILTIN
from wmrsim.io.scenario import (
    build_run,
    load_scenario,
    parse_scenario,
    prepare_run,
    read_scenario_file,
    with_overrides,
)
from wmrsim.physics.robot import Robot

ISSUE_EXAMPLE = """\
name: viscous-diagonal
robot:
  mass: 10.0                  # kg
  inertia: 0.1                # kg m^2, yaw inertia about the centre of mass
  com: [0.0, 0.0]             # m, (x_bc, y_bc) in body axes
  footprint: [0.6, 0.4]       # m, length and width (drawing only)
friction:
  viscous: 0.5                # N s/m: a number or [b_u, b_v, b_r]
initial:
  pose: [0.0, 0.0, 0.7853981633974483]   # x m, y m, psi rad
  velocity: [0.0, 0.0, 0.0]              # u m/s, v m/s, r rad/s
input:
  wrench: [1.0, 0.5, 0.0]     # constant [F_x N, F_y N, M_z N m] at B, body axes
simulation:
  duration: 100.0             # s
  dt: 0.1                     # s, integration step (adaptive methods: first step)
  method: semi-implicit-euler
  output_dt: 0.1              # s, spacing of stored rows (a multiple of dt)
  frame: body                 # body | inertial
"""


def test_the_documented_example_reproduces_the_built_in_run(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text(ISSUE_EXAMPLE)
    from_file = build_run(*read_scenario_file(path)).simulate()
    built_in = build_run(*load_scenario("viscous-diagonal")).simulate()
    np.testing.assert_array_equal(from_file.eta, built_in.eta)
    np.testing.assert_array_equal(from_file.zeta, built_in.zeta)


def test_json_is_accepted(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"name": "j", "input": {"wrench": [1, 0, 0]}}))
    scenario, _ = read_scenario_file(path)
    assert scenario.input.wrench == [1.0, 0.0, 0.0]


def test_omitted_keys_take_the_lecture_defaults():
    spec = build({})
    assert spec.robot == Robot(mass=10.0, inertia=0.1, com=(0, 0), footprint=(0.6, 0.4))
    assert spec.options.method == "semi-implicit-euler"
    assert spec.options.dt == 0.1 and spec.options.duration == 10.0
    np.testing.assert_array_equal(spec.eta0, 0.0)


def test_angles_may_be_written_in_degrees():
    spec = build({"initial": {"pose": [0, 0, "45 deg"], "velocity": [0, 0, "90 deg/s"]},
                  "input": {"wrench": {"type": "sine", "omega": ["180 deg/s", 1, 1],
                                       "phase": ["30 deg", "0.5 rad", 0]}}})
    assert spec.eta0[2] == pytest.approx(math.pi / 4)
    assert spec.zeta0[2] == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(spec.model.wrench.omega, [math.pi, 1, 1])
    np.testing.assert_allclose(spec.model.wrench.phase, [math.pi / 6, 0.5, 0])


def test_every_input_kind_is_built(tmp_path):
    (tmp_path / "in.csv").write_text("t,Fx,Fy,Mz\n0,1,0,0\n5,0,0,1\n")
    piecewise = build({"input": {"wrench": {"type": "piecewise", "times": [0, 10],
                                            "values": [[1, 0, 0], [0, 0, 0.5]]}}})
    sine = build({"input": {"wrench": {"type": "sine", "offset": [1, 0, 0],
                                       "amplitude": [0, 1, 0], "omega": [0, 2, 0],
                                       "phase": [0, 0, 0]}}})
    table = build({"input": {"wrench": {"type": "table", "file": "in.csv"}}}, base=tmp_path)
    assert isinstance(piecewise.model.wrench, PiecewiseWrench)
    assert isinstance(sine.model.wrench, SineWrench)
    assert isinstance(table.model.wrench, TableWrench)
    np.testing.assert_allclose(table.model.wrench(2.5, None, None), [0.5, 0, 0.5])


def test_anisotropic_friction_and_overrides():
    spec = build({"friction": {"viscous": [0.1, 2.0, 0.3]}})
    assert spec.robot.viscous == (0.1, 2.0, 0.3)
    changed = with_overrides(parse_scenario({}), method="rk4", dt=0.01, duration=None)
    assert changed.simulation.method == "rk4" and changed.simulation.dt == 0.01
    assert changed.simulation.duration == 10.0


@pytest.mark.parametrize(("data", "path", "words"), BAD_SCENARIOS)
def test_bad_values_are_errors_that_name_the_key_the_value_and_the_fix(data, path, words):
    assert_config_error(data, path, words)


def test_all_structural_errors_are_reported_at_once():
    with pytest.raises(ConfigError) as caught:
        parse_scenario({"robot": {"mass": "x", "inertia": "y"}, "extra": 1})
    paths = [error.path for error in caught.value.errors]
    assert paths == ["robot.mass", "robot.inertia", "extra"]


def test_unreadable_files_are_named(tmp_path):
    with pytest.raises(ConfigError, match="no-such.yaml"):
        read_scenario_file(tmp_path / "no-such.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("robot: [unclosed\n")
    with pytest.raises(ConfigError, match="valid YAML"):
        read_scenario_file(broken)
    listed = tmp_path / "list.yaml"
    listed.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        read_scenario_file(listed)


def test_a_tracking_scenario_starts_on_its_reference_and_builds_the_controller():
    spec = build({"reference": {"type": "circle", "radius": 2.0, "rate": "20 deg/s",
                                "phase": "90 deg"},
                  "controller": {"type": "body-pd", "kp": [40, 40, 10], "kd": [20, 20, 5],
                                 "limits": 10.0}})
    np.testing.assert_allclose(spec.eta0, [0.0, 2.0, math.pi], atol=1e-12)
    np.testing.assert_allclose(spec.zeta0, [2.0 * math.radians(20), 0.0, math.radians(20)],
                               atol=1e-12)
    assert callable(spec.model.wrench) and spec.reference is not None
    given = build({"reference": {"type": "circle"}, "initial": {"pose": [1, 1, 0]}})
    np.testing.assert_array_equal(given.eta0, [1, 1, 0])


@pytest.mark.parametrize(
    ("data", "path", "words"),
    [
        ({"reference": {"type": "spiral"}}, "reference", "type one of line, circle"),
        ({"reference": {"type": "circle", "radius": -1}}, "reference.radius", "positive"),
        ({"reference": {"type": "waypoints", "points": [[0, 0]], "speed": 1}},
         "reference.points", "K >= 2"),
        ({"reference": {"type": "waypoints", "points": [[0, 0], [1, 0]], "times": [1, 0]}},
         "reference.times", "strictly increasing"),
        ({"reference": {"type": "line", "speed": -2}}, "reference.speed", "positive"),
        ({"controller": {"type": "computed-torque"}}, "reference", "reference block"),
        ({"reference": {"type": "circle"}, "controller": {"type": "computed-torque", "kp": 0}},
         "controller.kp", "positive definite"),
        ({"reference": {"type": "circle"}, "controller": {"type": "computed-torque"},
          "input": {"wrench": [1, 0, 0]}}, "input.wrench", "no input wrench"),
        ({"reference": {"type": "circle"},
          "controller": {"type": "body-pd", "model": {"mass": -3}}},
         "controller.model.mass", "positive"),
        ({"reference": {"type": "circle"}, "controller": {"type": "pid"}}, "controller.type",
         "computed-torque"),
    ],
)
def test_bad_reference_and_controller_blocks_name_the_key(data, path, words):
    assert_config_error(data, path, words)


EXAMPLES = sorted(str(p) for p in (Path(__file__).parents[1] / "examples").glob("*.yaml"))


@pytest.mark.parametrize("name", sorted(BUILTIN) + EXAMPLES)
def test_a_resolved_scenario_reads_back_to_the_same_scenario(name):
    """What a run record stores passes the scenario checks and means the same scenario."""
    scenario, base = load_scenario(name)
    again = parse_scenario(scenario.resolved())
    assert again == scenario
    assert again.resolved() == scenario.resolved()
    recorded, first = prepare_run(name)  # what run.json holds, and it builds the same run
    rebuilt = build_run(parse_scenario(recorded.resolved()), base)
    assert type(rebuilt.model) is type(first.model)
    np.testing.assert_array_equal(rebuilt.eta0, first.eta0)
    np.testing.assert_array_equal(rebuilt.zeta0, first.zeta0)


def test_a_recorded_tracking_run_reruns_from_the_same_start():
    """A tracking run without ``initial`` starts on its reference; its record says where."""
    scenario, run = prepare_run(str(Path(EXAMPLES[0]).with_name("figure-eight-tracking.yaml")),
                                duration=1.0)
    assert np.abs(run.eta0).max() > 0
    rerun = prepare_run(scenario.resolved(), duration=1.0)[1]
    np.testing.assert_array_equal(rerun.eta0, run.eta0)
    np.testing.assert_array_equal(rerun.zeta0, run.zeta0)
    first, again = run.simulate(), rerun.simulate()
    np.testing.assert_allclose(again.eta, first.eta, rtol=0, atol=1e-12)
