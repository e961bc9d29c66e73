"""A hostile user's battery: bad files, options, folders and API calls, each with its exit code.

Every case runs in this process (the command line through typer's runner, the
API directly). A bad input must end with exit code 2 and a short message that
names the key, option or file; nothing may end in a traceback, a runaway in
time or memory, or silent acceptance. Cases that are fine (an empty file, a
BOM, ``1e-3``) are here too: refusing them is a defect as well.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import invoke
from wmrsim import (
    Circle,
    ConfigError,
    DCMotor,
    DifferentialDrive,
    Line,
    MotorDrive,
    PiecewiseWrench,
    Reference,
    Robot,
    RobotBatch,
    SimulationOptions,
    SineWrench,
    SkidFriction,
    SlidingDifferential,
    SpeedLoop,
    TableWrench,
    WheelLayout,
    body_speed_setpoints,
    body_to_inertial,
    forward_dynamics,
    kinetic_energy,
    mass_matrix,
    required_wrench,
    rotation,
    simulate,
    simulate_batch,
    simulate_differential,
    simulate_scenario,
    steady_state,
    tracking_error,
    with_drive_train,
)
from wmrsim.control.inverse import skid_steer_inverse
from wmrsim.control.references import Path as PathOfB
from wmrsim.control.references import waypoints
from wmrsim.io.builtin import BUILTIN
from wmrsim.physics.wheels import differential, mecanum_4, omni_3, skid_steer_4
from wmrsim.viz.animation import AnimationOptions

EXAMPLES = Path(__file__).parents[1] / "examples"

GOOD = BUILTIN["push"]
#: A controller block, for scenarios with a reference.
CTRL = "controller: {type: computed-torque}\n"


def scenario(**sections):
    """The push scenario with ``sections`` merged in (a section set to None is removed)."""
    data = json.loads(json.dumps(GOOD))
    for key, value in sections.items():
        if value is None:
            data.pop(key, None)
        elif isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    return yaml.safe_dump(data)


class _WrongPath(PathOfB):
    """A user's path whose derivatives come back in the wrong shapes."""

    def derivatives(self, t):
        return np.zeros((len(t), 3)), np.zeros(len(t))


class _RaisingPath(PathOfB):
    def derivatives(self, t):
        return t[99]


class _BarePath(PathOfB):
    """A user's path that forgot derivatives()."""


def nested(depth: int) -> str:
    return "robot: " + "[" * depth + "]" * depth + "\n"


def alias_bomb(levels: int = 9, inside: str = "") -> str:
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n" + inside


WHEELS = {"layout": "differential", "half_track": 0.2, "wheel_radius": 0.1}
TRACK = {"type": "circle", "radius": 1.0, "rate": 0.3}

#: (id, file text or bytes, extra arguments, exit code, words the output must contain)
CHECK_CASES = [
    # the file itself
    ("empty-file", "", [], 0, ["ok: scenario"]),
    ("only-comments", "# nothing here\n# at all\n", [], 0, ["ok: scenario"]),
    ("utf8-bom", b"\xef\xbb\xbf" + scenario().encode(), [], 0, ["ok: push"]),
    ("binary-garbage", bytes(range(256)) * 4, [], 2, ["UTF-8", "s.yaml"]),
    ("utf16", scenario().encode("utf-16"), [], 2, ["UTF-8"]),
    ("latin1", "name: caf\xe9\n".encode("latin-1"), [], 2, ["UTF-8"]),
    ("top-level-list", "- 1\n- 2\n", [], 2, ["mapping"]),
    ("top-level-scalar", "42\n", [], 2, ["mapping"]),
    ("top-level-string", "hello\n", [], 2, ["mapping"]),
    ("invalid-yaml", "robot: [unclosed\n", [], 2, ["valid YAML"]),
    ("bad-indentation", "robot:\n  mass: 1\n mass2: 2\n", [], 2, ["valid YAML"]),
    ("tab-indentation", "robot:\n\tmass: 1\n", [], 2, ["valid YAML"]),
    ("over-one-megabyte", "name: big\n" + "# padding\n" * 110_000, [], 2, ["bytes"]),
    ("duplicate-top-key", "name: a\nname: b\n", [], 2, ["name", "twice", "lines 1 and 2"]),
    ("duplicate-nested-key", "robot:\n  mass: 10.0\n  mass: -5\n", [], 2,
     ["robot.mass", "twice", "lines 2 and 3"]),
    ("duplicate-in-a-list", "wheels:\n  layout: custom\n  wheels:\n    - position: [0, 0.2]\n"
     "      position: [0, 0.3]\n", [], 2, ["wheels.wheels[0].position", "twice"]),
    ("alias-bomb", alias_bomb(), [], 2, ["alias"]),
    ("alias-bomb-in-mass", alias_bomb(9, "robot:\n  mass: *a8\n"), [], 2, ["alias"]),
    ("recursive-alias", "a: &a [*a]\n", [], 2, ["contains itself"]),
    ("deep-flow-nesting", nested(5000), [], 2, ["s.yaml"]),
    ("deep-block-nesting", "robot:\n" + "".join("  " * i + "- \n" for i in range(1, 200)),
     [], 2, ["deeper than"]),
    ("json-duplicate", None, ["json:dup"], 2, ["robot.mass", "twice"]),
    ("json-valid", None, ["json:ok"], 0, ["ok: j"]),
    ("json-invalid", None, ["json:bad"], 2, ["valid JSON", "line 1, column 11"]),
    ("json-trailing-comma", None, ["json:comma"], 2, ["valid JSON", "line 1, column 38",
                                                      "remove the comma"]),
    ("json-nan", None, ["json:nan"], 2, ["valid JSON", "NaN"]),
    ("json-comment", None, ["json:comment"], 2, ["valid JSON", "line 1, column 1"]),
    ("json-tab-indented", None, ["json:tabs"], 0, ["ok: tabs"]),
    ("json-comment-line", None, ["json:comment2"], 2, ["valid JSON", "JSON has no comments"]),
    ("json-beyond-float", None, ["json:huge"], 2, ["valid JSON", "1e999", "beyond"]),
    ("json-deep", None, ["json:deep"], 2, ["s.json"]),
    # numbers
    ("exponent-without-dot", scenario(robot={"mass": "1e1"}).replace("'1e1'", "1e1"), [], 0,
     ["ok"]),
    ("exponent-in-dt", "simulation:\n  dt: 1e-2\n  duration: 1\n", [], 0, ["dt = 0.01 s"]),
    ("exponent-in-angle", "initial:\n  pose: [0, 0, 1e-1]\n", [], 0, ["ok"]),
    ("degrees", "initial:\n  pose: [0, 0, 45 deg]\n", [], 0, ["ok"]),
    ("grads", "initial:\n  pose: [0, 0, 45 grad]\n", [], 2, ["initial.pose[2]", "45 deg"]),
    ("degrees-on-x", "initial:\n  pose: [45 deg, 0, 0]\n", [], 2, ["initial.pose[0]"]),
    ("rate-with-angle-unit", "initial:\n  velocity: [0, 0, 10 deg]\n", [], 2,
     ["initial.velocity[2]", "deg/s"]),
    ("mass-boolean", "robot:\n  mass: true\n", [], 2, ["robot.mass", "boolean"]),
    ("mass-string", "robot:\n  mass: heavy\n", [], 2, ["robot.mass", "number"]),
    ("mass-null", "robot:\n  mass: null\n", [], 2, ["robot.mass"]),
    ("mass-nan", "robot:\n  mass: .nan\n", [], 2, ["robot.mass", "finite number"]),
    ("mass-inf", "robot:\n  mass: .inf\n", [], 2, ["robot.mass", "finite number"]),
    ("viscous-1e308", "friction: {viscous: 1.0e308}\n", [], 2,
     ["friction.viscous", "0 to 1e+12"]),
    ("coulomb-1e300", "friction: {coulomb: [0, 1.0e300, 0]}\n", [], 2,
     ["friction.coulomb[1]", "0 to 1e+12"]),
    ("sine-omega-1e308", "input: {wrench: {type: sine, omega: [1.0e308, 0, 0], "
     "amplitude: [1, 0, 0]}}\n", [], 2, ["input.wrench.omega", "1e+09", "finite"]),
    ("piecewise-far-time", "input: {wrench: {type: piecewise, times: [0, 1.0e308], "
     "values: [[1, 0, 0], [0, 0, 0]]}}\n", [], 0, ["ok"]),
    ("mass-negative", "robot:\n  mass: -1\n", [], 2, ["robot.mass", "positive"]),
    ("mass-zero", "robot:\n  mass: 0\n", [], 2, ["robot.mass", "positive"]),
    ("mass-list", "robot:\n  mass: [1, 2]\n", [], 2, ["robot.mass"]),
    ("mass-subnormal", "robot:\n  mass: 1.0e-320\n", [], 2, ["robot.mass"]),
    ("inertia-negative", "robot:\n  inertia: -0.1\n", [], 2, ["robot.inertia"]),
    ("com-absurd", "robot:\n  com: [1.0e200, 0]\n", [], 2, ["robot.com", "finite"]),
    ("com-short", "robot:\n  com: [0.1]\n", [], 2, ["robot.com", "not 1"]),
    ("com-string-item", "robot:\n  com: [0.1, x]\n", [], 2, ["robot.com[1]"]),
    ("com-mapping", "robot:\n  com: {x: 1}\n", [], 2, ["robot.com"]),
    ("footprint-zero", "robot:\n  footprint: [0.6, 0]\n", [], 2, ["robot.footprint"]),
    ("viscous-negative", "friction:\n  viscous: -0.5\n", [], 2, ["friction.viscous"]),
    ("viscous-two", "friction:\n  viscous: [1, 2]\n", [], 2, ["friction.viscous", "3"]),
    ("viscous-negative-item", "friction:\n  viscous: [1, -2, 3]\n", [], 2,
     ["friction.viscous[1]"]),
    ("viscous-string", "friction:\n  viscous: sticky\n", [], 2, ["friction.viscous"]),
    ("pose-short", "initial:\n  pose: [0, 0]\n", [], 2, ["initial.pose", "not 2"]),
    ("velocity-long", "initial:\n  velocity: [0, 0, 0, 0]\n", [], 2, ["initial.velocity"]),
    ("pose-string", "initial:\n  pose: here\n", [], 2, ["initial.pose"]),
    # unknown keys
    ("unknown-top-key", "robots: {}\n", [], 2, ["robots", "no such key"]),
    ("unknown-robot-key", "robot:\n  colour: red\n", [], 2, ["robot.colour", "no such key"]),
    ("unknown-simulation-key", "simulation:\n  engine: gpu\n", [], 2, ["simulation.engine"]),
    ("name-path", "name: ../escape\n", [], 2, ["name", "folder name"]),
    ("name-markup", "name: '[bold]x'\n", [], 2, ["[bold]x"]),
    ("description-markup", "description: ':x: [red]alarm'\n", [], 0, ["ok"]),
    # inputs
    ("wrench-short", "input:\n  wrench: [1, 2]\n", [], 2, ["input.wrench", "not 2"]),
    ("wrench-string", "input:\n  wrench: push\n", [], 2, ["input.wrench"]),
    ("wrench-item", "input:\n  wrench: [1, x, 0]\n", [], 2, ["input.wrench[1]"]),
    ("wrench-unknown-type", "input:\n  wrench: {type: ramp}\n", [], 2, ["input.wrench"]),
    ("piecewise-rows", "input:\n  wrench: {type: piecewise, times: [0, 1], values: [[1,0,0]]}\n",
     [], 2, ["input.wrench.values", "2 rows"]),
    ("piecewise-decreasing", "input:\n  wrench: {type: piecewise, times: [1, 0], "
     "values: [[1,0,0],[0,0,0]]}\n", [], 2, ["input.wrench.times", "increasing"]),
    ("piecewise-no-values", "input:\n  wrench: {type: piecewise, times: [0]}\n", [], 2,
     ["input.wrench.values"]),
    ("sine-short", "input:\n  wrench: {type: sine, offset: [1, 0]}\n", [], 2,
     ["input.wrench.offset"]),
    ("sine-extra-key", "input:\n  wrench: {type: sine, period: 3}\n", [], 2,
     ["input.wrench.period"]),
    ("table-missing", "input:\n  wrench: {type: table, file: nowhere.csv}\n", [], 2,
     ["nowhere.csv"]),
    ("table-binary", "input:\n  wrench: {type: table, file: t.csv}\n", ["table:binary"], 2,
     ["t.csv", "UTF-8"]),
    ("table-ragged", "input:\n  wrench: {type: table, file: t.csv}\n", ["table:ragged"], 2,
     ["t.csv", "data row 2"]),
    ("table-header", "input:\n  wrench: {type: table, file: t.csv}\n", ["table:header"], 2,
     ["t.csv", "header"]),
    ("table-backwards", "input:\n  wrench: {type: table, file: t.csv}\n", ["table:backwards"],
     2, ["t.csv", "increasing"]),
    ("table-nan", "input:\n  wrench: {type: table, file: t.csv}\n", ["table:nan"], 2,
     ["t.csv"]),
    ("table-bom", "input:\n  wrench: {type: table, file: t.csv}\n", ["table:bom"], 0, ["ok"]),
    ("wheel-torques-without-wheels", "input:\n  wheel_torques: [1, 1]\n", [], 2,
     ["input.wheel_torques", "wheels block"]),
    # wheels
    ("wheels-unknown-layout", "wheels: {layout: tricycle}\n", [], 2, ["wheels.layout"]),
    ("wheels-wrench-input", yaml.safe_dump({"wheels": WHEELS, "input": {"wrench": [1, 0, 0]}}),
     [], 2, ["input.wrench", "wheel_torques"]),
    ("wheels-torque-count", yaml.safe_dump({"wheels": WHEELS, "input": {"wheel_torques": [1]}}),
     [], 2, ["input.wheel_torques", "2 finite numbers"]),
    ("wheels-half-wheelbase-on-differential",
     yaml.safe_dump({"wheels": {**WHEELS, "half_wheelbase": 0.3}}), [], 2,
     ["wheels.half_wheelbase"]),
    ("wheels-radius-on-mecanum", yaml.safe_dump({"wheels": {"layout": "mecanum-4",
                                                            "radius": 0.2}}), [], 2,
     ["wheels.radius"]),
    ("wheels-mu-on-mecanum", yaml.safe_dump({"wheels": {"layout": "mecanum-4", "mu": 0.5}}), [],
     2, ["wheels.mu", "holonomic"]),
    ("wheels-rolling-on-differential", yaml.safe_dump({"wheels": {**WHEELS, "rolling": 0.1}}),
     [], 2, ["wheels.rolling"]),
    ("wheels-model-on-skid-steer", yaml.safe_dump({"wheels": {"layout": "skid-steer-4",
                                                              "model": "multiplier"}}), [], 2,
     ["wheels.model"]),
    ("wheels-mu-negative", yaml.safe_dump({"wheels": {**WHEELS, "mu": -0.5}}), [], 2,
     ["wheels.mu", "positive"]),
    ("wheels-mu-zero-skid", yaml.safe_dump({"wheels": {"layout": "skid-steer-4", "mu": 0}}),
     [], 2, ["wheels.mu"]),
    ("wheels-rolling-bad", yaml.safe_dump({"wheels": {"layout": "skid-steer-4",
                                                      "rolling": 1.5}}), [], 2,
     ["wheels.rolling"]),
    ("wheels-half-track-negative", yaml.safe_dump({"wheels": {**WHEELS, "half_track": -0.2}}),
     [], 2, ["wheels.half_track"]),
    ("wheels-list-on-preset", yaml.safe_dump({"wheels": {**WHEELS, "wheels": [
        {"position": [0, 0.2]}]}}), [], 2, ["wheels.wheels"]),
    ("wheels-custom-empty", "wheels: {layout: custom}\n", [], 2, ["wheels.wheels", "missing"]),
    ("wheels-custom-with-dimension", "wheels: {layout: custom, wheel_radius: 0.1, wheels: "
     "[{position: [0, 0.2]}, {position: [0, -0.2]}]}\n", [], 2, ["wheels.wheel_radius"]),
    ("wheels-custom-gamma-90", "wheels: {layout: custom, wheels: [{position: [0, 0.2], "
     "kind: mecanum, gamma: 90 deg}, {position: [0, -0.2]}]}\n", [], 2,
     ["wheels.wheels[0].gamma"]),
    ("wheels-custom-kind", "wheels: {layout: custom, wheels: [{position: [0, 0.2], "
     "kind: caster}, {position: [0, -0.2]}]}\n", [], 2, ["wheels.wheels[0].kind"]),
    ("wheels-custom-radius", "wheels: {layout: custom, wheels: [{position: [0, 0.2], "
     "radius: -1}, {position: [0, -0.2]}]}\n", [], 2, ["wheels.wheels[0].radius"]),
    ("wheels-custom-one-wheel", "wheels: {layout: custom, wheels: [{position: [0, 0.2]}]}\n",
     [], 2, ["wheels"]),
    ("wheels-differential-sideways", yaml.safe_dump({"wheels": WHEELS, "initial": {
        "velocity": [1, 0.5, 0]}}), [], 2, ["initial.velocity[1]"]),
    ("wheels-differential-inertial", yaml.safe_dump({"wheels": WHEELS, "simulation": {
        "frame": "inertial"}}), [], 2, ["simulation.frame", "differential drive"]),
    ("wheels-controller-on-differential", yaml.safe_dump({"wheels": WHEELS, "reference": TRACK,
                                                          "controller": {
                                                              "type": "computed-torque"}}),
     [], 2, ["controller", "omni or mecanum"]),
    ("wheels-skid-com-outside", yaml.safe_dump({"wheels": {"layout": "skid-steer-4"},
                                                "robot": {"com": [1.0, 0]}}), [], 2,
     ["com", "wheel rectangle"]),
    # references and controllers
    ("reference-unknown-type", "reference: {type: spiral}\n", [], 2,
     ["reference", "type one of line, circle"]),
    ("reference-quintic-missing", "reference: {type: quintic, start: [0, 0], duration: 3}\n",
     [], 2, ["reference.end", "required"]),
    ("reference-hold-missing", "reference: {type: line, heading: hold}\n", [], 2,
     ["reference.hold", "missing"]),
    ("reference-hold-with-tangent", "reference: {type: line, hold: 0.3}\n", [], 2,
     ["reference.hold"]),
    ("reference-bad-heading", "reference: {type: line, heading: sideways}\n", [], 2,
     ["reference.heading"]),
    ("reference-profile-missing", "reference: {type: line, heading: {type: profile, "
     "start: 0}}\n", [], 2, ["reference.heading"]),
    ("reference-radius-negative", "reference: {type: circle, radius: -1}\n", [], 2,
     ["reference.radius"]),
    ("reference-rate-zero", "reference: {type: circle, rate: 0}\n", [], 2, ["reference.rate"]),
    ("reference-line-distance-only", "reference: {type: line, distance: 2}\n", [], 2,
     ["reference.distance"]),
    ("reference-waypoints-both", "reference: {type: waypoints, points: [[0,0],[1,1]], "
     "times: [0, 1], speed: 1}\n", [], 2, ["reference.times"]),
    ("reference-waypoints-one", "reference: {type: waypoints, points: [[0,0]], speed: 1}\n", [],
     2, ["reference.points"]),
    ("reference-extra-key", "reference: {type: circle, size: 3}\n", [], 2, ["reference.size"]),
    ("controller-without-reference", "controller: {type: computed-torque}\n", [], 2,
     ["reference", "missing"]),
    ("controller-with-wrench", yaml.safe_dump({"reference": TRACK, "controller": {
        "type": "body-pd"}, "input": {"wrench": [1, 0, 0]}}), [], 2, ["input.wrench"]),
    ("controller-feedforward-on-computed-torque", yaml.safe_dump({
        "reference": TRACK, "controller": {"type": "computed-torque", "feedforward": True}}), [],
     2, ["controller.feedforward"]),
    ("controller-kp-negative", yaml.safe_dump({"reference": TRACK, "controller": {
        "type": "computed-torque", "kp": -1}}), [], 2, ["controller.kp", "positive definite"]),
    ("controller-kp-shape", yaml.safe_dump({"reference": TRACK, "controller": {
        "type": "computed-torque", "kp": [1, 2]}}), [], 2, ["controller.kp"]),
    ("controller-kp-string", yaml.safe_dump({"reference": TRACK, "controller": {
        "type": "computed-torque", "kp": "stiff"}}), [], 2, ["controller.kp"]),
    ("controller-limits-negative", yaml.safe_dump({"reference": TRACK, "controller": {
        "type": "body-pd", "limits": [1, -1, 1]}}), [], 2, ["controller.limits"]),
    ("controller-model-mass", yaml.safe_dump({"reference": TRACK, "controller": {
        "type": "computed-torque", "model": {"mass": -3}}}), [], 2, ["controller.model.mass"]),
    ("controller-unknown-type", yaml.safe_dump({"reference": TRACK, "controller": {
        "type": "lqr"}}), [], 2, ["controller"]),
    # simulation options
    ("method-unknown", "simulation: {method: rk5}\n", [], 2, ["simulation.method", "one of"]),
    ("frame-unknown", "simulation: {frame: world}\n", [], 2, ["simulation.frame"]),
    ("implicit-with-rk4", "simulation: {method: rk4, implicit_damping: true}\n", [], 2,
     ["simulation.implicit_damping"]),
    ("implicit-inertial", "simulation: {frame: inertial, implicit_damping: true}\n", [], 2,
     ["simulation.implicit_damping"]),
    ("implicit-string", "simulation: {implicit_damping: maybe}\n", [], 2,
     ["simulation.implicit_damping"]),
    ("output-dt-not-multiple", "simulation: {dt: 0.1, output_dt: 0.15}\n", [], 2,
     ["simulation.output_dt", "multiple"]),
    ("duration-below-dt", "simulation: {dt: 0.1, duration: 0.05}\n", [], 2,
     ["simulation.duration"]),
    ("dt-zero", "simulation: {dt: 0}\n", [], 2, ["simulation.dt", "positive"]),
    ("dt-nan", "simulation: {dt: .nan}\n", [], 2, ["simulation.dt"]),
    ("rtol-negative", "simulation: {method: dop853, rtol: -1}\n", [], 2, ["simulation.rtol"]),
    ("storage-too-large", "simulation: {duration: 1.0e4, dt: 1.0e-5}\n", [], 2,
     ["simulation.output_dt", "GiB"]),
    ("steps-beyond-limit", "simulation: {duration: 1.0e9, dt: 1.0e-3, output_dt: 1.0e8}\n", [],
     2, ["simulation.duration", "1e+12 steps", "larger dt"]),
    ("storage-fits-with-output-dt", "simulation: {duration: 1.0e5, dt: 1.0, output_dt: 1.0e4}\n",
     [], 0, ["ok"]),
    # numbers that overflow the numerics, caught before the run
    ("reference-rate-overflows", "reference: {type: circle, radius: 1, rate: 1.0e300}\n" + CTRL,
     [], 2, ["reference", "overflows"]),
    ("reference-speed-overflows", "reference: {type: line, speed: 1.0e300}\n" + CTRL, [], 2,
     ["reference", "velocity", "1e+10"]),
    ("reference-size-overflows", "reference: {type: figure-eight, size: 1.0e300, rate: 1}\n"
     + CTRL, [], 2, ["reference", "pose"]),
    ("reference-waypoint-overflows",
     "reference: {type: waypoints, points: [[0, 0], [1.0e300, 0]], speed: 1}\n" + CTRL, [], 2,
     ["reference", "waypoints"]),
    ("reference-quintic-overflows",
     "reference: {type: quintic, start: [0, 0], end: [1.0e300, 0], duration: 1}\n" + CTRL, [],
     2, ["reference", "pose"]),
    ("initial-pose-beyond-limit", "initial: {pose: [1.0e11, 0, 0]}\n", [], 2,
     ["initial.pose[0]", "1e+10"]),
    ("initial-rate-beyond-limit", "initial: {velocity: [0, 0, 1.0e11]}\n", [], 2,
     ["initial.velocity[2]"]),
    ("huge-integer", "robot: {mass: " + "9" * 400 + "}\n", [], 2, ["robot.mass", "number"]),
    # YAML 1.2 scalars and strict booleans
    ("yaml12-leading-zero-is-decimal", "robot: {mass: 010}\nsimulation: {duration: 010}\n", [],
     0, ["duration = 10"]),
    ("yaml11-sexagesimal-is-text", "simulation: {duration: 1:30}\n", [], 2,
     ["simulation.duration", "number"]),
    ("yaml11-binary-is-text", "robot: {mass: 0b101}\n", [], 2, ["robot.mass"]),
    ("bool-yes", "simulation: {implicit_damping: yes}\n", [], 2,
     ["simulation.implicit_damping", "true or false"]),
    ("bool-one", "simulation: {implicit_damping: 1}\n", [], 2, ["simulation.implicit_damping"]),
    ("bool-string", "simulation: {implicit_damping: 'true'}\n", [], 2,
     ["simulation.implicit_damping"]),
    ("feedforward-no", "reference: {type: circle, radius: 1, rate: 1}\n"
     "controller: {type: body-pd, feedforward: no}\n", [], 2, ["controller.feedforward"]),
    ("merge-key-twice", "a: &a {mass: 1}\nb: &b {mass: 2}\nrobot:\n  <<: *a\n  <<: *b\n", [], 2,
     ["robot.<<", "lines 4 and 5", "<<: [*a, *b]"]),
    # one error per mistake, short, in the file's words
    ("flood-of-bad-values", "input:\n  wrench: {type: piecewise, times: ["
     + ", ".join(["x"] * 50000) + "], values: [[1, 2, 3]]}\n", [], 2, ["input.wrench.times[0]"]),
    ("key-of-900k-characters", "robot:\n  ? " + "k" * 900_000 + "\n  : 1\n", [], 2,
     ["robot.kkk", "...", "no such key"]),
    ("initial-a-number", "initial: 5\n", [], 2, ["initial", "a mapping of keys"]),
    ("reference-without-type", "reference: {radius: 1}\n", [], 2, ["reference", "type key"]),
    ("number-as-key", "robot: {1: 2}\n", [], 2, ["robot.?", "not text", "line 1", "'1'"]),
    ("heading-profile-bad-duration", "reference: {type: circle, radius: 1, rate: 1, heading: "
     "{type: profile, start: 0, end: 1, duration: -1}}\n" + CTRL, [], 2,
     ["reference.heading.duration"]),
    ("preset-wheel-radius", "wheels: {layout: differential, wheel_radius: -1}\n"
     "input: {wheel_torques: [1, 1]}\n", [], 2, ["wheels.wheel_radius", "0.0001 to 1000"]),
    ("preset-wheel-radius-huge", "wheels: {layout: differential, wheel_radius: 1.0e308}\n"
     "input: {wheel_torques: [1, 1]}\n", [], 2, ["wheels.wheel_radius", "0.0001 to 1000"]),
    ("wheels-thousands", "wheels:\n  layout: custom\n  wheels:\n"
     + "    - {position: [0.1, 0.1], kind: omni}\n" * 6000, [], 2,
     ["wheels.wheels", "from 2 to 32 wheels, not 6000"]),
    ("wheels-empty-list", "wheels: {layout: custom, wheels: []}\n", [], 2,
     ["wheels.wheels", "0 wheels"]),
    ("omni-wheels-all-in-one-place", "wheels:\n  layout: custom\n  wheels:\n"
     + "    - {position: [0, 0], kind: omni}\n" * 3, [], 2, ["wheels.wheels", "rank 1"]),
    ("controller-and-wheel-torques", "reference: {type: circle, radius: 1, rate: 1}\n" + CTRL
     + "wheels: {layout: mecanum-4}\ninput: {wheel_torques: [1, 1, 1, 1]}\n", [], 2,
     ["input.wheel_torques", "controller"]),
    ("differential-starting-on-a-circle", "reference: {type: circle, radius: 1, rate: 1, "
     "phase: 0.7}\nwheels: {layout: differential}\ninput: {wheel_torques: [1, 1]}\n", [], 0,
     ["ok"]),
    ("rtol-below-floor", "simulation: {method: rk45, rtol: 1.0e-20}\n", [], 2,
     ["simulation.rtol", "1e-13"]),
    # second hostile pass, the rest
    ("stop-on-slip-without-mu", "wheels: {layout: differential, stop_on_slip: true}\n"
     "input: {wheel_torques: [1, 1]}\n", [], 2, ["wheels.stop_on_slip", "mu"]),
    ("skid-steer-com-outside", "robot: {com: [0.5, 0]}\nwheels: {layout: skid-steer-4}\n"
     "input: {wheel_torques: [1, 1, 1, 1]}\n", [], 2, ["robot.com", "wheel rectangle"]),
    ("differential-reference-sideways", "reference: {type: circle, radius: 1, rate: 1, "
     "heading: hold, hold: 0}\nwheels: {layout: differential}\ninput: {wheel_torques: [1, 1]}\n",
     [], 2, ["reference:", "initial.velocity[1]", "heading: tangent"]),
    ("key-with-control-characters", '"a\\nb\\u001b[31m": 1\n', [], 2,
     ["a\\nb\\x1b[31m", "no such key"]),
    ("key-a-list", "? [a, b]\n: 1\n", [], 2, ["not text", "line 1"]),
    ("key-true", "robot: {true: 1}\n", [], 2, ["robot.?", "not text"]),
    ("duplicate-key-not-wrapped", "robot: {mass: 1, mass: 2}\n", [], 2,
     ["robot.mass", "twice"]),
    ("stiff-motor-explicit-adaptive", "wheels: {layout: differential, motor: "
     "{torque_constant: 0.03, back_emf_constant: 0.03, resistance: 1.2, inductance: 1.0e-9}}\n"
     "input: {wheel_voltages: [6, 6]}\nsimulation: {method: rk45, duration: 2}\n", [], 2,
     ["simulation.method", "radau or bdf"]),
    ("motor-huge-cmd-vel", "wheels: {layout: differential, motor: {torque_constant: 0.03, "
     "back_emf_constant: 0.03, resistance: 1.2}}\ninput: {cmd_vel: [1.0e+300, 0.5]}\n", [], 2,
     ["input.cmd_vel", "1e+06"]),
    ("motor-sine-overflow", "wheels: {layout: differential, motor: {torque_constant: 0.03, "
     "back_emf_constant: 0.03, resistance: 1.2}}\ninput: {wheel_voltages: {type: sine, "
     "offset: [1.0e+308, 1.0e+308], amplitude: [1.0e+308, 1.0e+308], omega: [1, 1], "
     "phase: [0, 0]}}\n", [], 2, ["input.wheel_voltages", "reaching inf"]),
    ("motor-gear-ratio-overflow", "wheels: {layout: differential, motor: {torque_constant: "
     "0.03, back_emf_constant: 0.03, resistance: 1.2, gear_ratio: 1.0e+160}}\n"
     "input: {wheel_voltages: [6, 6]}\n", [], 2, ["wheels.motor.gear_ratio"]),
    ("torque-mode-supply", "wheels: {layout: differential, motor: {torque_constant: 0.03, "
     "back_emf_constant: 0.03, resistance: 1.2, supply_voltage: 12}}\n"
     "input: {wheel_torques: [0.1, 0.1]}\n", [], 2, ["wheels.motor.supply_voltage",
                                                     "torque mode"]),
    ("reverse-and-back", "reference: {type: waypoints, points: [[0, 0], [1, 0], [0, 0]], "
     "speed: 0.5}\n" + CTRL + "wheels: {layout: mecanum-4}\nsimulation: {duration: 6}\n", [], 0,
     ["ok"]),
]


def write_case(tmp_path, text, extras):
    """Write the scenario (and any table it needs); return its path."""
    path = tmp_path / "s.yaml"
    for extra in extras:
        kind, _, which = extra.partition(":")
        if kind == "json":
            path = tmp_path / "s.json"
            path.write_text({"dup": '{"robot": {"mass": 1, "mass": 2}}',
                             "ok": '{"name": "j", "robot": {"mass": 1e-3}}',
                             "bad": '{"robot": ', "deep": "[" * 5000 + "]" * 5000,
                             "comma": '{"name": "j", "robot": {"mass": 1e-3,},}',
                             "nan": '{"robot": {"mass": NaN}}', "comment": "// mine\n{}",
                             "tabs": '{\n\t"name": "tabs",\n\t"robot": {"mass": 12}\n}\n',
                             "comment2": '{\n// mine\n"name": "x"}',
                             "huge": '{"robot": {"mass": 1e999}}',
                             }[which])
        elif kind == "table":
            table = tmp_path / "t.csv"
            contents = {"binary": bytes(range(256)), "ragged": b"t,Fx,Fy,Mz\n0,0,0,0\n1,0,0\n",
                        "header": b"time,Fx,Fy,Mz\n0,0,0,0\n1,0,0,0\n",
                        "backwards": b"t,Fx,Fy,Mz\n1,0,0,0\n0,0,0,0\n",
                        "nan": b"t,Fx,Fy,Mz\n0,0,0,0\n1,nan,0,0\n",
                        "bom": b"\xef\xbb\xbft,Fx,Fy,Mz\n0,0,0,0\n1,1,0,0\n"}
            table.write_bytes(contents[which])
    if text is not None:
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def assert_clean(result, code, words):
    output = result.stdout + result.stderr
    assert result.exit_code == code, output
    assert "Traceback" not in output, output
    for word in words:
        assert word in output, (word, output)
    assert len(output) < 4000 and max(map(len, output.splitlines() or [""])) < 700, output


@pytest.mark.parametrize(("text", "extras", "code", "words"),
                         [case[1:] for case in CHECK_CASES], ids=[c[0] for c in CHECK_CASES])
def test_check_refuses_every_bad_file_by_name_and_accepts_every_good_one(tmp_path, text, extras,
                                                                         code, words):
    path = write_case(tmp_path, text, extras)
    started = time.perf_counter()
    result = invoke("check", path)
    assert time.perf_counter() - started < 5, "took too long"
    assert_clean(result, code, words)


#: (id, arguments with {tmp} for the folder, exit code, words)
CLI_CASES = [
    ("dt-negative", ["run", "push", "--dt", "-1"], 2, ["--dt:"]),
    ("dt-zero", ["run", "push", "--dt", "0"], 2, ["--dt:"]),
    ("dt-nan", ["run", "push", "--dt", "nan"], 2, ["--dt:"]),
    ("dt-inf", ["run", "push", "--dt", "inf"], 2, ["--dt:"]),
    ("dt-alone-fits-output-dt", ["run", "push", "--dt", "0.2", "--no-figures",
                                 "--no-animation", "-q"], 0, ["output_dt 0.1 s"]),
    ("output-dt-not-multiple", ["run", "push", "--output-dt", "0.15"], 2,
     ["--output-dt:"]),
    ("duration-zero", ["run", "push", "--duration", "0"], 2, ["--duration:"]),
    ("duration-huge", ["run", "push", "--duration", "1e12", "--dt", "1e-3"], 2,
     ["--duration:", "steps"]),
    ("storage-huge", ["run", "push", "--duration", "1e5", "--dt", "1e-4", "--output-dt", "1e-4"],
     2, ["--output-dt:", "GiB"]),
    ("method-unknown", ["run", "push", "--method", "rk5"], 2, ["--method:"]),
    ("fps-zero", ["run", "push", "--fps", "0"], 2, ["--fps"]),
    ("fps-huge", ["run", "push", "--fps", "1e9"], 2, ["--fps", "120"]),
    ("max-frames-zero", ["run", "push", "--max-frames", "0"], 2, ["--max-frames"]),
    ("max-frames-huge", ["run", "push", "--max-frames", "10000000"], 2, ["--max-frames"]),
    ("max-frames-gif", ["run", "push", "--max-frames", "5000"], 2, ["--max-frames", "GIF"]),
    ("speed-negative", ["run", "push", "--speed", "-1"], 2, ["--speed"]),
    ("format-avi", ["run", "push", "--format", "avi"], 2, ["--format"]),
    ("figures-bmp", ["run", "push", "--figures", "bmp"], 2, ["--figures"]),
    ("out-is-a-file", ["run", "push", "--out", "{tmp}/file.txt"], 2, ["--out", "a file"]),
    ("out-holds-foreign-files", ["run", "push", "--out", "{tmp}/mine"], 2,
     ["--out", "thesis.tex"]),
    ("out-unwritable", ["run", "push", "--out", "/proc/wmrsim-test", "--no-animation"], 1,
     ["cannot write outputs"]),
    ("unknown-scenario", ["run", "no-such-scenario"], 2, ["no-such-scenario"]),
    ("check-missing-file", ["check", "{tmp}/missing.yaml"], 2, ["missing.yaml"]),
    ("export-unknown", ["scenarios", "--export", "nope"], 2, ["nope"]),
    ("inverse-without-reference", ["inverse", "push"], 2, ["reference", "missing"]),
    ("report-empty-folder", ["report", "{tmp}"], 2, ["run.json"]),
    ("report-garbage-record", ["report", "{tmp}/damaged-garbage"], 2, ["run.json"]),
    ("report-list-record", ["report", "{tmp}/damaged-list"], 2, ["run.json", "object"]),
    ("report-empty-record", ["report", "{tmp}/damaged-empty"], 2, ["run.json"]),
    ("report-keys-missing", ["report", "{tmp}/damaged-keys"], 2, ["run.json", "scenario"]),
    ("report-binary-trajectory", ["report", "{tmp}/damaged-binary"], 2,
     ["trajectory.csv", "UTF-8"]),
    ("report-ragged-trajectory", ["report", "{tmp}/damaged-ragged"], 2,
     ["trajectory.csv", "data row"]),
    ("report-nan-trajectory", ["report", "{tmp}/damaged-nan"], 0, ["report.html"]),
    ("compare-one-run", ["compare", "{tmp}/good"], 2, ["at least two"]),
    ("compare-passwd", ["compare", "{tmp}/good", "/etc/passwd"], 2, ["passwd"]),
    ("compare-missing", ["compare", "{tmp}/good", "{tmp}/missing"], 2, ["missing"]),
    ("compare-binary", ["compare", "{tmp}/good", "{tmp}/damaged-binary"], 2, ["UTF-8"]),
    ("compare-header-only", ["compare", "{tmp}/good", "{tmp}/header.csv"], 2,
     ["header.csv", "at least one data row"]),
    ("compare-backwards-times", ["compare", "{tmp}/good", "{tmp}/backwards.csv"], 2,
     ["backwards.csv", "increasing"]),
    ("compare-nan", ["compare", "{tmp}/good", "{tmp}/damaged-nan"], 2, ["not a number"]),
    ("compare-npz-random", ["compare", "{tmp}/good", "{tmp}/random.npz"], 2,
     ["random.npz", "not a zip"]),
    ("compare-npz-no-metadata", ["compare", "{tmp}/good", "{tmp}/no-metadata.npz"], 2,
     ["no-metadata.npz", "metadata"]),
    ("compare-npz-object-array", ["compare", "{tmp}/good", "{tmp}/object.npz"], 2,
     ["object.npz"]),
    ("compare-npz-bad-json", ["compare", "{tmp}/good", "{tmp}/bad-json.npz"], 2,
     ["bad-json.npz"]),
    ("compare-npz-unknown-key", ["compare", "{tmp}/good", "{tmp}/unknown-key.npz"], 2,
     ["unknown-key.npz", "metadata"]),
    ("compare-long-name", ["compare", "{tmp}/good", "{long}"], 2, ["run", "too long"]),
    ("compare-out-file", ["compare", "{tmp}/good", "{tmp}/good", "--out", "{tmp}/file.txt"], 2,
     ["--out", "a file"]),
    ("report-out-onto-run-data", ["report", "{tmp}/good", "--out",
                                  "{tmp}/good/trajectory.csv"], 2, ["--out", ".html"]),
    ("report-out-folder", ["report", "{tmp}/good", "--out", "{tmp}/good"], 2,
     ["--out", ".html"]),
    ("report-out-empty", ["report", "{tmp}/good", "--out", ""], 2, ["--out", "empty"]),
    ("report-long-name", ["report", "{long}"], 2, ["run", "too long"]),
    ("report-header-only", ["report", "{tmp}/damaged-header"], 2, ["at least one data row"]),
    ("report-footprint-nan", ["report", "{tmp}/damaged-footprint-nan"], 2,
     ["run.json", "scenario.robot.footprint"]),
    ("report-footprint-overflow", ["report", "{tmp}/damaged-footprint-inf"], 2,
     ["run.json", "scenario.robot.footprint"]),
    ("report-robot-list", ["report", "{tmp}/damaged-robot-list"], 2,
     ["run.json", "scenario.robot"]),
    ("report-mass-negative", ["report", "{tmp}/damaged-mass-negative"], 2,
     ["run.json", "scenario.robot.mass", "positive"]),
    ("figures-bad-but-unused", ["run", "circle", "--figures", "jpg", "--no-figures",
                                "--out", "{tmp}/jpg"], 2, ["--figures", "'jpg'"]),
    ("report-friction-number", ["report", "{tmp}/damaged-friction"], 2,
     ["run.json", "scenario.friction"]),
    ("report-tracking-one-column", ["report", "{tmp}/damaged-tracking"], 2,
     ["tracking.csv", "x_d"]),
    ("run-out-empty", ["run", "push", "--out", ""], 2, ["--out", "empty"]),
    ("run-out-long-name", ["run", "push", "--out", "{long}"], 2, ["--out", "200 bytes"]),
    ("run-long-scenario-name", ["run", "{long}.yaml"], 2, ["scenario", "too long"]),
    ("check-long-scenario-name", ["check", "{long}.yaml"], 2, ["scenario", "too long"]),
    ("run-out-without-record", ["run", "push", "--out", "{tmp}/no-record"], 2,
     ["--out", "trajectory.csv", "no readable run.json"]),
    ("run-out-folder-named-like-output", ["run", "push", "--out", "{tmp}/fake-report"], 2,
     ["--out", "report.html"]),
    ("run-out-symlink", ["run", "push", "--out", "{tmp}/link"], 2, ["--out", "symbolic link"]),
    ("run-out-dangling-symlink", ["run", "push", "--out", "{tmp}/dangling"], 2,
     ["--out", "symbolic link"]),
    ("inverse-onto-run-folder", ["inverse", "{tmp}/track.yaml", "--out", "{tmp}/good"], 2,
     ["--out", "inverse.json"]),
    ("fps-tiny", ["run", "push", "--fps", "0.001"], 2, ["--fps", "at least 0.1"]),
    ("fps-negative-without-animation", ["run", "push", "--fps", "-1", "--no-animation"], 2,
     ["--fps"]),
    *[(f"excite-{option[2:]}-{value}", ["excite", "--layout", "differential", "--half-track",
                                          "0.2", "--wheel-radius", "0.05", "--limits", "1",
                                          "--out", "{tmp}/excite", option, value], 2,
       [option, *words]) for option, value, words in [
        ("--duration", "1e308", ["100000"]), ("--rate", "1e308", ["10000"]),
        ("--speed-limit", "1e-300", ["0.001"]), ("--seed", "-1", ["whole number"]),
        ("--friction", "foo", ["viscous+coulomb"]), ("--limits", "1e308", ["1e+06"]),
        ("--base-frequency", "1e-300", ["Hz"]), ("--duration", "nan", ["0.5 to 100000"]),
        ("--evaluations", "10", ["20"]), ("--harmonics", "1000", ["50"]),
        ("--mass", "1e308", ["0.001 to 1e+06"]), ("--inertia", "1e-300", ["1e-06"])]],
    ("import-urdf-wheel-radius-huge", ["import-urdf", str(EXAMPLES / "robots" / "diffbot.urdf"),
                                       "--wheel-radius", "1e308"], 2,
     ["--wheel-radius", "1e+308", "0.0001 to 1000"]),
    ("run-piecewise-far-time", ["run", "{tmp}/far.yaml", "--out", "{tmp}/far", "-q",
                                "--no-animation", "--no-figures"], 0, []),
    ("run-dt-named-as-typed", ["run", "push", "--dt", "-0.1"], 2, ["--dt:", "positive"]),
    ("scenarios-export-named", ["scenarios", "--export", "nope"], 2, ["--export:"]),
    ("export-format-named", ["export", "{tmp}/good", "--format", "bag"], 2, ["--format:"]),
    ("identify-measured-without-sensors", ["identify", "{tmp}/good/trajectory.csv",
                                           "--measured", "--out", "{tmp}/id-measured"], 2,
     ["--measured", "sensors: block"]),
    ("identify-window-without-integral", ["identify", "{tmp}/good/trajectory.csv",
                                          "--window", "4", "--out", "{tmp}/id-window"], 2,
     ["--window", "--method integral"]),
    ("identify-cutoff-named", ["identify", "{tmp}/good/trajectory.csv", "--cutoff", "1e9",
                               "--out", "{tmp}/id-cutoff"], 2, ["--cutoff:"]),
    ("identify-mu-unit", ["identify", "{tmp}/good/trajectory.csv", "--mu", "-1",
                          "--out", "{tmp}/id-mu"], 2, ["--mu", "(a friction coefficient, -)"]),
    ("identify-mu-huge", ["identify", "{tmp}/good/trajectory.csv", "--mu", "1e308",
                          "--out", "{tmp}/id-mu2"], 2, ["--mu", "1e-06 to 10"]),
    ("identify-semicolons", ["identify", "{tmp}/semicolons.csv", "--out", "{tmp}/id-semi"], 2,
     ["semicolons.csv", "separates them with ';'"]),
    ("compare-beyond-divergence", ["compare", "{tmp}/good", "{tmp}/huge.csv"], 2,
     ["runs: got huge", "beyond 1e+10"]),
    ("wrench-beyond-any-picture", ["run", "{tmp}/enormous.yaml", "--out", "{tmp}/enormous",
                                   "--no-animation"], 3, ["not drawn", "diverged"]),
]


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """A good run folder and damaged copies of it."""
    tmp = tmp_path_factory.mktemp("folders")
    assert invoke("run", "circle", "--out", tmp / "good", "--duration", "5", "--no-figures",
                  "--no-animation", "-q").exit_code == 0
    good = tmp / "good"
    record, table = (good / "run.json").read_text(), (good / "trajectory.csv").read_text()
    rows = table.splitlines()
    cells = rows[11].split(",")
    cells[1] = "nan"  # x of one sample
    with_nan = "\n".join([*rows[:11], ",".join(cells), *rows[12:]]) + "\n"
    damage = {"garbage": ("{not json", table), "list": ("[1, 2]", table), "empty": ("", table),
              "keys": (json.dumps({"outputs": []}), table),
              "binary": (record, bytes(range(256))), "ragged": (record, table + "1,2,3\n"),
              "nan": (record, with_nan)}
    for name, (text, csv) in damage.items():
        folder = tmp / f"damaged-{name}"
        folder.mkdir()
        (folder / "run.json").write_text(text)
        (folder / "trajectory.csv").write_bytes(csv if isinstance(csv, bytes) else csv.encode())
    scenario = json.loads(record)["scenario"]
    robot_damage = {"footprint-nan": '{"footprint": [NaN, 0.4]}',
                    "footprint-inf": '{"footprint": [1e400, 0.4]}', "robot-list": "[1, 2]",
                    "mass-negative": '{"mass": -1}'}
    for name, robot in robot_damage.items():
        folder = tmp / f"damaged-{name}"
        folder.mkdir()
        text = json.dumps({**json.loads(record), "scenario": {**scenario, "robot": "ROBOT"}})
        (folder / "run.json").write_text(text.replace('"ROBOT"', robot))
        (folder / "trajectory.csv").write_text(table)
    for name, extra in {"friction": {"scenario": {**scenario, "friction": 3}},
                        "header": {}, "tracking": {}}.items():
        folder = tmp / f"damaged-{name}"
        folder.mkdir()
        (folder / "run.json").write_text(json.dumps({**json.loads(record), **extra}))
        (folder / "trajectory.csv").write_text(rows[0] + "\n" if name == "header" else table)
    (tmp / "damaged-tracking" / "tracking.csv").write_text("t\n0\n1\n")
    (tmp / "header.csv").write_text(rows[0] + "\n")
    (tmp / "backwards.csv").write_text("\n".join([rows[0], rows[2], rows[1]]) + "\n")
    (tmp / "random.npz").write_bytes(bytes(range(256)) * 4)
    arrays = {key: np.zeros((2, 3)) for key in ("eta", "zeta", "zeta_dot", "tau")}
    arrays["t"] = np.array([0.0, 1.0])
    np.savez(tmp / "no-metadata.npz", **arrays)
    np.savez(tmp / "object.npz", **arrays, metadata=np.array([{"a": 1}], dtype=object))
    np.savez(tmp / "bad-json.npz", **arrays, metadata=np.array("{not json"))
    np.savez(tmp / "unknown-key.npz", **arrays, metadata=np.array('{"colour": "red"}'))
    (tmp / "no-record").mkdir()
    (tmp / "no-record" / "trajectory.csv").write_text("hi")
    (tmp / "fake-report").mkdir()
    (tmp / "fake-report" / "run.json").write_text(record)
    (tmp / "fake-report" / "report.html").mkdir()
    (tmp / "link").symlink_to(good)
    (tmp / "dangling").symlink_to(tmp / "nowhere")
    (tmp / "track.yaml").write_text((EXAMPLES / "figure-eight-tracking.yaml").read_text())
    (tmp / "enormous.yaml").write_text("input: {wrench: [1.0e308, 0, 0]}\n"
                                       "simulation: {duration: 1.0}\n")
    (tmp / "file.txt").write_text("x")
    (tmp / "far.yaml").write_text("input: {wrench: {type: piecewise, times: [0, 1.0e308], "
                                  "values: [[1, 0, 0], [0, 0, 0]]}}\n")
    (tmp / "semicolons.csv").write_text("t;Fx;Fy;Mz\n0;1;0;0\n1;1;0;0\n")
    (tmp / "huge.csv").write_text(rows[0] + "\n" + "\n".join(
        ",".join([str(t), *([str(x)] * 2), *(["0"] * 10)]) for t, x in
        ((0, 0.0), (1, 1e308), (2, -1e308))) + "\n")
    (tmp / "mine").mkdir()
    (tmp / "mine" / "thesis.tex").write_text("precious")
    return tmp


@pytest.mark.parametrize(("arguments", "code", "words"), [case[1:] for case in CLI_CASES],
                         ids=[c[0] for c in CLI_CASES])
def test_every_bad_option_and_folder_is_refused_by_name(folders, arguments, code, words):
    before = {p.name: p.read_bytes() for p in (folders / "good").iterdir()}
    arguments = [a.replace("{tmp}", str(folders)).replace("{long}", "a" * 300)
                 for a in arguments]
    result = invoke(*arguments)
    assert_clean(result, code, words)
    assert (folders / "mine" / "thesis.tex").read_text() == "precious"
    if code != 0:  # a refused command touches nothing
        assert {p.name: p.read_bytes() for p in (folders / "good").iterdir()} == before
        assert (folders / "no-record" / "trajectory.csv").read_text() == "hi"
        assert not [p for p in folders.iterdir() if ".staging-" in p.name
                    or ".previous-" in p.name]


def test_a_run_whose_pictures_overflow_keeps_its_data_and_valid_json(folders):
    folder = folders / "enormous"
    record = json.loads((folder / "run.json").read_text())  # strict JSON: no NaN, no Infinity
    assert record["status"] == "failed" and any("not drawn" in n for n in record["notes"])
    assert sorted(p.name for p in folder.iterdir()) == sorted(record["outputs"])


def test_a_report_of_a_run_with_nan_embeds_valid_json(folders):
    page = (folders / "damaged-nan" / "report.html").read_text()
    data = page.split('<script id="data" type="application/json">')[1].split("</script>")[0]
    payload = json.loads(data.replace("<\\/", "</"))
    lines = [trace for figure in ("path", "time") for trace in payload[figure]["data"]
             if isinstance(trace.get("y"), list)]
    assert any(None in trace["x"] + trace["y"] for trace in lines)  # the NaN, as null


#: (id, call, words of the ConfigError)
API_CASES = [
    ("robot-not-a-robot", lambda: simulate("robot"), ["robot"]),
    ("eta0-short", lambda: simulate(Robot(), eta0=[1, 2]), ["eta0", "not 2"]),
    ("zeta0-nan", lambda: simulate(Robot(), zeta0=[0, math.nan, 0]), ["zeta0"]),
    ("wrench-string", lambda: simulate(Robot(), wrench="push"), ["wrench"]),
    ("wrench-short", lambda: simulate(Robot(), wrench=[1, 2]), ["wrench", "not 2"]),
    ("wrench-callable-string", lambda: simulate(Robot(), wrench=lambda t, e, z: "abc"),
     ["wrench", "'abc'"]),
    ("wrench-callable-nan", lambda: simulate(Robot(), wrench=lambda t, e, z: [math.nan, 0, 0]),
     ["wrench"]),
    ("dt-string", lambda: simulate(Robot(), dt="small"), ["dt"]),
    ("duration-bool", lambda: simulate(Robot(), duration=True), ["duration"]),
    ("method-unknown", lambda: simulate(Robot(), method="leapfrog"), ["method"]),
    ("engine-unknown", lambda: simulate(Robot(), engine="gpu"), ["engine"]),
    ("engine-compiled-callable", lambda: simulate(Robot(), wrench=lambda t, e, z: [1, 0, 0],
                                                  engine="compiled"), ["engine"]),
    ("implicit-not-bool", lambda: simulate(Robot(), implicit_damping="yes"),
     ["implicit_damping"]),
    ("storage", lambda: simulate(Robot(), duration=1e4, dt=1e-5), ["output_dt", "GiB"]),
    ("steps", lambda: simulate(Robot(), duration=1e6, dt=1e-6, output_dt=1.0), ["duration",
                                                                              "steps"]),
    ("robot-mass-negative", lambda: Robot(mass=-1), ["mass"]),
    ("robot-com-short", lambda: Robot(com=[1]), ["com"]),
    ("robot-com-absurd", lambda: Robot(com=(1e200, 0)), ["com"]),
    ("robot-viscous-shape", lambda: Robot(viscous=[1, 2]), ["viscous"]),
    ("steady-state-short", lambda: steady_state(Robot(viscous=0.5), [1, 0]), ["tau", "not 2"]),
    ("steady-state-robot", lambda: steady_state("robot", [1, 0, 0]), ["robot"]),
    ("batch-zero", lambda: RobotBatch.from_arrays(0), ["n"]),
    ("batch-bool", lambda: RobotBatch.from_arrays(True), ["n"]),
    ("batch-huge", lambda: RobotBatch.from_arrays(10**12), ["n", "GiB"]),
    ("batch-mass-shape", lambda: RobotBatch.from_arrays(3, mass=[1, 2]), ["mass"]),
    ("batch-mass-negative", lambda: RobotBatch.from_arrays(3, mass=[1, -2, 3]),
     ["mass[1]", "positive"]),
    ("batch-com-absurd", lambda: RobotBatch.from_arrays(2, com=[[0, 0], [1e200, 0]]),
     ["com[1]"]),
    ("batch-adaptive", lambda: simulate_batch(Robot(), n=2, method="rk45"), ["method"]),
    ("batch-save", lambda: simulate_batch(Robot(), n=2, save="some"), ["save"]),
    ("batch-reduce", lambda: simulate_batch(Robot(), n=2, reduce=["speed"]), ["reduce"]),
    ("batch-callable", lambda: simulate_batch(Robot(), n=2, wrench=lambda t, e, z: [1, 0, 0]),
     ["wrench"]),
    ("differential-layout", lambda: simulate_differential(Robot(), mecanum_4(), [1, 1]),
     ["layout"]),
    ("differential-torques", lambda: simulate_differential(Robot(), differential(), [1, 1, 1]),
     ["wheel_torques"]),
    ("differential-velocity", lambda: simulate_differential(Robot(), differential(), [1, 1],
                                                            velocity0=[1, 2, 3]), ["velocity0"]),
    ("options-frame", lambda: SimulationOptions(frame="world"), ["frame"]),
    ("options-output-dt", lambda: SimulationOptions(dt=0.1, output_dt=0.25), ["output_dt"]),
    ("piecewise-rows", lambda: PiecewiseWrench([0, 1], [[1, 0, 0]]), ["values", "2 rows"]),
    ("sine-short", lambda: SineWrench([0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]), ["offset"]),
    ("batch-viscous-text", lambda: RobotBatch.from_arrays(3, viscous="abc"), ["viscous"]),
    ("batch-footprint-text", lambda: RobotBatch.from_arrays(3, footprint="x"), ["footprint"]),
    ("batch-n-text", lambda: simulate_batch(Robot(), n="abc", duration=1), ["n", "whole"]),
    ("batch-n-negative", lambda: simulate_batch(Robot(), n=-1, duration=1), ["n", "whole"]),
    ("batch-robots-int", lambda: simulate_batch(5, duration=1), ["robots"]),
    ("batch-robots-none", lambda: simulate_batch(None, duration=1), ["robots"]),
    ("batch-reduce-int", lambda: simulate_batch(Robot(), n=2, reduce=5, save="final",
                                                duration=1), ["reduce"]),
    ("batch-reduce-string", lambda: simulate_batch(Robot(), n=2, reduce="uv", save="final",
                                                   duration=1), ["reduce", "['x', 'y']"]),
    ("batch-wrench-text", lambda: simulate_batch(Robot(), n=2, wrench="abc", duration=1),
     ["wrench"]),
    ("batch-max-memory-text", lambda: simulate_batch(Robot(), n=2, duration=1, max_memory="a"),
     ["max_memory"]),
    ("batch-max-memory-negative", lambda: simulate_batch(Robot(), n=2, duration=1,
                                                         max_memory=-1), ["max_memory"]),
    ("batch-trajectory-index", lambda: simulate_batch(Robot(), n=2, duration=1).trajectory(5),
     ["index", "0 to 1"]),
    ("batch-implicit-no", lambda: simulate_batch(Robot(), n=2, duration=1,
                                                 implicit_damping="no"), ["implicit_damping"]),
    ("differential-layout-none", lambda: simulate_differential(Robot(), None, [1, 1]),
     ["layout", "WheelLayout"]),
    ("differential-stop-on-slip-no", lambda: simulate_differential(
        Robot(), differential(), [1, 1], stop_on_slip="no"), ["stop_on_slip"]),
    ("scenario-none", lambda: simulate_scenario(None), ["scenario"]),
    ("scenario-int", lambda: simulate_scenario(5), ["scenario"]),
    ("scenario-list", lambda: simulate_scenario([1]), ["scenario"]),
    ("table-wrench-none", lambda: TableWrench.from_csv(None), ["file"]),
    ("forward-dynamics-short", lambda: forward_dynamics(Robot(), [1, 2], [1, 2, 3]),
     ["zeta", "shape (2,)"]),
    ("body-to-inertial-short", lambda: body_to_inertial(0.0, [1, 2]), ["vector"]),
    ("body-to-inertial-text", lambda: body_to_inertial("a", [1, 2, 3]), ["psi"]),
    ("body-to-inertial-mismatch", lambda: body_to_inertial([0.0, 1.0], np.zeros((3, 3))),
     ["psi", "(3,)"]),
    ("mass-matrix-not-a-robot", lambda: mass_matrix("robot"), ["robot", "wmrsim.Robot"]),
    ("rotation-text", lambda: rotation("a"), ["psi"]),
    ("kinetic-energy-short", lambda: kinetic_energy(Robot(), [1, 2]), ["zeta"]),
    ("tracking-error-shapes", lambda: tracking_error(Reference(Circle((0, 0), 1.0, 1.0)),
                                                     [0, 1], [[1, 2, 3]]), ["eta", "(2, 3)"]),
    ("to-csv-a-folder", lambda: simulate(Robot(), duration=1).to_csv("/tmp"),
     ["path", "folder"]),
    ("wheel-layout-strings", lambda: WheelLayout(["a", "b"]), ["wheels", "Wheel objects"]),
    ("wrench-callable-raises", lambda: simulate(Robot(), wrench=lambda t, e, z: 1 / 0,
                                                duration=1), ["wrench", "ZeroDivisionError"]),
    ("wrench-callable-wrong-signature", lambda: simulate(Robot(), wrench=lambda t: [1, 0, 0],
                                                         duration=1), ["wrench", "TypeError"]),
    ("wheel-torques-callable-raises", lambda: simulate_differential(
        Robot(), differential(), lambda t, e, z: [][1], duration=1), ["wheel_torques",
                                                                      "IndexError"]),
    ("reference-overflows-inverse", lambda: required_wrench(
        Robot(), Reference(Line((0, 0), 0.0, 1e300)), [0, 1]), ["reference"]),
    ("rtol-below-floor", lambda: simulate(Robot(), method="rk45", rtol=1e-20), ["rtol"]),
    ("fps-tiny", lambda: AnimationOptions(fps=1e-3), ["fps"]),
    ("animation-size-text", lambda: AnimationOptions(size="big"), ["size"]),
    ("waypoints-text", lambda: waypoints([[0, 0], [1, "a"]], speed=1.0), ["points", "'a'"]),
    ("waypoints-ragged", lambda: waypoints([[0, 0], [1, 1, 1]], speed=1.0),
     ["points", "[1, 1, 1]"]),
    ("waypoints-one", lambda: waypoints([[1, 2]], speed=1.0), ["points", "[[1.0, 2.0]]"]),
    ("tangent-with-hold", lambda: Reference(Circle((0, 0), 1.0, 1.0), "tangent", hold=1.0),
     ["hold", "heading='hold'"]),
    ("stop-on-slip-without-mu", lambda: simulate_differential(
        Robot(), differential(), [1, 1], stop_on_slip=True), ["stop_on_slip", "mu"]),
    ("batch-start-beyond-limit", lambda: simulate_batch(Robot(), n=2, duration=1,
                                                        zeta0=[1e11, 0, 0]),
     ["zeta0[0][0]", "1e+10"]),
    ("batch-start-ragged", lambda: simulate_batch(Robot(), n=2, duration=1,
                                                  eta0=[[0, 0, 0], [1, 1]]), ["eta0", "(2, 3)"]),
    # third hostile pass: the drive train
    ("speed-loop-array", lambda: SpeedLoop(kp=np.array([1.0, 2.0])), ["kp"]),
    ("speed-loop-text", lambda: SpeedLoop(kp="2"), ["kp", "'2'"]),
    ("speed-loop-negative", lambda: SpeedLoop(ki=-1), ["ki", ">= 0"]),
    ("skid-friction-text", lambda: SkidFriction("0.6", 0.02, 0.01), ["mu", "'0.6'"]),
    ("wheel-inertia-text", lambda: mecanum_4(wheel_inertia="0.1"), ["wheel_inertia"]),
    ("wheel-inertia-bool", lambda: skid_steer_4(wheel_inertia=True), ["wheel_inertia"]),
    ("wheel-inertia-none", lambda: omni_3(wheel_inertia=None), ["wheel_inertia", "None"]),
    ("wheel-inertia-huge", lambda: mecanum_4(wheel_inertia=1e300), ["wheel_inertia", "1e+06"]),
    ("drive-inertia-huge", lambda: Robot(drive_inertia=[[1e308, 0, 0], [0, 1e308, 0],
                                                        [0, 0, 1e308]]), ["drive_inertia"]),
    ("drive-inertia-skew", lambda: Robot(drive_inertia=[[1, 2, 0], [0, 1, 0], [0, 0, 1]]),
     ["drive_inertia", "symmetric"]),
    ("motor-gear-huge", lambda: DCMotor(0.03, 0.03, 1.0, gear_ratio=1e200), ["gear_ratio"]),
    ("motor-inductance-tiny", lambda: DCMotor(0.03, 0.03, 1.0, inductance=1e-30),
     ["inductance"]),
    ("motor-efficiency-tiny", lambda: DCMotor(0.03, 0.03, 1.0, efficiency=1e-300),
     ["efficiency"]),
    ("motor-resistance-text", lambda: DCMotor(0.03, 0.03, "1"), ["resistance"]),
    ("motor-drive-no-command", lambda: MotorDrive(differential(), DCMotor(0.03, 0.03, 1.0)),
     ["command"]),
    ("motor-drive-huge-voltage", lambda: MotorDrive(differential(), DCMotor(0.03, 0.03, 1.0),
                                                    voltages=[1e300, 0]), ["voltages", "1e+06"]),
    ("motor-drive-wrong-motor", lambda: MotorDrive(differential(), "motor", voltages=[1, 1]),
     ["motor"]),
    ("cmd-vel-wide", lambda: body_speed_setpoints(differential(), [1, 0, 0]), ["cmd_vel"]),
    ("steady-state-none", lambda: DifferentialDrive(Robot(), differential(),
                                                    [1, 1]).steady_state(None), ["guess"]),
    ("sliding-robot-none", lambda: SlidingDifferential(None, differential(), [0.1, 0.1]),
     ["robot"]),
    ("sliding-friction-text", lambda: SlidingDifferential(Robot(), differential(), [0.1, 0.1],
                                                          "coulomb"), ["friction"]),
    ("skid-inverse-friction-none", lambda: skid_steer_inverse(
        Robot(), skid_steer_4(), None, Reference(Circle((0, 0), 1.0, 1.0)), [0, 1]),
     ["friction"]),
    ("skid-inverse-layout-none", lambda: skid_steer_inverse(
        Robot(), None, SkidFriction(), Reference(Circle((0, 0), 1.0, 1.0)), [0, 1]), ["layout"]),
    ("skid-friction-smoothing-tiny", lambda: SkidFriction(smoothing=1e-300), ["smoothing"]),
    ("skid-friction-mu-huge", lambda: SkidFriction(mu=1e6), ["mu", "up to 10"]),
    ("with-drive-train-overflow", lambda: with_drive_train(
        Robot(), differential(wheel_radius=1e-4, wheel_inertia=1e5)), ["wheel_inertia"]),
    ("path-wrong-shapes", lambda: Reference(_WrongPath()).sample([0.0, 1.0]),
     ["reference", "_WrongPath", "[(2, 3), (2,)]", "shape (N, 2)"]),
    ("path-that-raises", lambda: Reference(_RaisingPath()).sample([0.0, 1.0]),
     ["reference", "_RaisingPath", "IndexError", "shape (N, 2)"]),
    ("path-without-derivatives", lambda: Reference(_BarePath()).sample([0.0]),
     ["reference", "NotImplementedError"]),
    ("viscous-1e308", lambda: Robot(viscous=1e308), ["viscous", "0 to 1e+12"]),
    ("sine-omega-1e308", lambda: SineWrench([0, 0, 0], [1, 0, 0], [1e308, 0, 0], [0, 0, 0]),
     ["omega", "1e+09"]),
    ("wheel-radius-tiny", lambda: differential(wheel_radius=1e-200), ["wheel_radius",
                                                                       "0.0001"]),
]


@pytest.mark.parametrize(("call", "words"), [case[1:] for case in API_CASES],
                         ids=[c[0] for c in API_CASES])
def test_api_misuse_is_a_config_error_naming_the_argument(call, words):
    with pytest.raises(ConfigError) as caught:
        call()
    message = str(caught.value)
    for word in words:
        assert word in message, (word, message)
    assert len(message) < 700


def test_the_battery_is_large_enough():
    assert len(CHECK_CASES) + len(CLI_CASES) + len(API_CASES) >= 120
    assert np.unique([c[0] for c in CHECK_CASES]).size == len(CHECK_CASES)


URDF = str(EXAMPLES / "robots" / "diffbot.urdf")
#: (id, arguments, the file in {tmp} of the user's that must survive, words): every command
#: that writes a file follows one rule (io.formats.owned_target)
USER_FILE_CASES = [
    ("import-urdf-txt", ["import-urdf", URDF, "--out", "{tmp}/notes.txt"], "notes.txt",
     ["--out", ".yaml"]),
    ("import-urdf-foreign-yaml", ["import-urdf", URDF, "--out", "{tmp}/notes.yaml"],
     "notes.yaml", ["--out", "someone else's"]),
    ("import-urdf-onto-the-urdf", ["import-urdf", "{tmp}/robot.urdf", "--out",
                                   "{tmp}/robot.urdf"], "robot.urdf", ["--out", ".yaml"]),
    ("import-urdf-into-a-run", ["import-urdf", URDF, "--out", "{tmp}/run/robot.yaml"],
     "run/run.json", ["--out", "run.json"]),
    ("export-txt", ["export", "{tmp}/run", "--out", "{tmp}/notes.txt"], "notes.txt",
     ["--out", ".mcap"]),
    ("export-foreign-mcap", ["export", "{tmp}/run", "--out", "{tmp}/notes.mcap"], "notes.mcap",
     ["--out", "someone else's"]),
    ("export-default-foreign", ["export", "{tmp}/run"], "run.mcap", ["--out", "someone else's"]),
    ("export-parquet-foreign", ["export", "{tmp}/run", "--format", "parquet", "--out",
                                "{tmp}/notes.parquet"], "notes.parquet", ["someone else's"]),
    ("export-parquet-txt", ["export", "{tmp}/run", "--format", "parquet", "--out",
                            "{tmp}/notes.txt"], "notes.txt", [".parquet"]),
    ("export-into-the-run", ["export", "{tmp}/run", "--out", "{tmp}/run/run.mcap"],
     "run/run.json", ["--out", "run.json"]),
    ("derive-foreign-md", ["derive", "--out", "{tmp}/notes.md"], "notes.md",
     ["--out", "someone else's"]),
    ("derive-txt", ["derive", "--out", "{tmp}/notes.txt"], "notes.txt", ["--out", ".md"]),
    ("report-foreign-html", ["report", "{tmp}/run", "--out", "{tmp}/notes.html"], "notes.html",
     ["--out", "someone else's"]),
    ("export-into-a-bag", ["export", "{tmp}/run", "--out", "{tmp}/bag/x.mcap"],
     "bag/metadata.yaml", ["--out", "metadata.yaml"]),
    ("report-into-a-bag", ["report", "{tmp}/run", "--out", "{tmp}/bag/r.html"],
     "bag/metadata.yaml", ["--out", "metadata.yaml"]),
    ("run-into-a-bag", ["run", "push", "--out", "{tmp}/bag/sub", "--no-animation", "-q"],
     "bag/metadata.yaml", ["--out", "metadata.yaml"]),
]


@pytest.fixture(scope="module")
def user_files(tmp_path_factory):
    """A run folder beside files of the user's that wmrsim did not write."""
    tmp = tmp_path_factory.mktemp("user-files")
    assert invoke("run", "push", "--out", tmp / "run", "--duration", "1", "--no-figures",
                  "--no-animation", "-q").exit_code == 0
    (tmp / "robot.urdf").write_text(Path(URDF).read_text())
    for name in ("notes.txt", "notes.yaml", "notes.md", "notes.html", "notes.parquet",
                 "run.mcap"):
        (tmp / name).write_bytes(b"precious: my own notes\n")
    (tmp / "notes.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(100))  # someone else's MCAP
    assert invoke("export", tmp / "run", "--format", "rosbag2", "--out", tmp / "bag"
                  ).exit_code == 0
    return tmp


@pytest.mark.parametrize(("arguments", "kept", "words"), [case[1:] for case in USER_FILE_CASES],
                         ids=[c[0] for c in USER_FILE_CASES])
def test_no_command_replaces_a_file_it_did_not_write(user_files, arguments, kept, words):
    before = {p: p.read_bytes() for p in user_files.rglob("*") if p.is_file()}
    result = invoke(*[a.replace("{tmp}", str(user_files)) for a in arguments])
    assert_clean(result, 2, words)
    assert (user_files / kept).read_bytes() == before[user_files / kept]
    assert {p: p.read_bytes() for p in user_files.rglob("*") if p.is_file()} == before


@pytest.mark.parametrize("arguments", [
    ["import-urdf", URDF, "--out", "{tmp}/robot.yaml"],
    ["export", "{tmp}/run", "--out", "{tmp}/run-export.mcap"],
    ["export", "{tmp}/run", "--format", "parquet", "--out", "{tmp}/run-export.parquet"],
    ["derive", "--out", "{tmp}/derivation.md"],
], ids=["import-urdf", "mcap", "parquet", "derive"])
def test_a_file_a_command_wrote_is_written_again(user_files, arguments):
    arguments = [a.replace("{tmp}", str(user_files)) for a in arguments]
    target = Path(arguments[arguments.index("--out") + 1])
    assert invoke(*arguments).exit_code == 0
    first = target.read_bytes()
    again = invoke(*arguments)
    assert again.exit_code == 0, again.output
    assert target.read_bytes()[:8] == first[:8] and target.stat().st_size > 0
