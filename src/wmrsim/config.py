"""Scenario files: the schema, loading from YAML or JSON, and turning a scenario into a run.

The schema (every key optional; defaults are the lecture's)::

    name: viscous-diagonal
    description: ""                # free text
    robot:
      mass: 10.0                   # kg
      inertia: 0.1                 # kg m^2, yaw inertia about the centre of mass
      com: [0.0, 0.0]              # m, (x_bc, y_bc) in body axes
      footprint: [0.6, 0.4]        # m, length and width (drawing only)
    friction:
      viscous: 0.0                 # N s/m: a number or [b_u, b_v, b_r]
    initial:
      pose: [0.0, 0.0, 0.0]        # x m, y m, psi rad (or "45 deg")
      velocity: [0.0, 0.0, 0.0]    # u m/s, v m/s, r rad/s (or "10 deg/s")
    input:
      wrench: [0.0, 0.0, 0.0]      # constant [F_x N, F_y N, M_z N m] at B, body axes
      # or {type: piecewise, times: [...], values: [[...], ...]}
      # or {type: sine, offset: [..3], amplitude: [..3], omega: [..3], phase: [..3]}
      # or {type: table, file: inputs.csv}   (columns t,Fx,Fy,Mz; path relative to the file)
    simulation:
      duration: 10.0               # s
      dt: 0.1                      # s
      method: semi-implicit-euler
      output_dt: null              # s, a multiple of dt (null: every step)
      frame: body                  # body | inertial
      implicit_damping: false
      rtol: 1.0e-8                 # adaptive methods only
      atol: 1.0e-10

Unknown keys are errors, and every error names its key path.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Tag,
    ValidationError,
)

from wmrsim.differential import check_layout as check_differential
from wmrsim.differential import simulate_differential
from wmrsim.errors import ConfigError, ConfigErrors
from wmrsim.inputs import (
    ConstantWrench,
    PiecewiseWrench,
    SineWrench,
    TableWrench,
    Wrench,
    schedule_from,
)
from wmrsim.integrators import check_method
from wmrsim.references import Reference
from wmrsim.robot import LECTURE_FOOTPRINT, LECTURE_INERTIA, LECTURE_MASS, Robot
from wmrsim.schema_types import Angle, AngularRate, Number, Pose, Vec2, Vec3, Velocity, Viscous
from wmrsim.simulate import TimeGrid, simulate
from wmrsim.skid_steer import SkidFriction, skid_steer_input
from wmrsim.tracking import (
    ControllerSpec,
    ReferenceSpec,
    build_controller,
    build_reference,
)
from wmrsim.trajectory import Trajectory
from wmrsim.validation import positive_number
from wmrsim.wheels import WheelDrive, WheelLayout, layout_from, preset

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RobotSection(_Section):
    mass: Number = LECTURE_MASS
    inertia: Number = LECTURE_INERTIA
    com: Vec2 = [0.0, 0.0]
    footprint: Vec2 = list(LECTURE_FOOTPRINT)


class FrictionSection(_Section):
    viscous: Viscous = 0.0


class InitialSection(_Section):
    pose: Pose = (0.0, 0.0, 0.0)
    velocity: Velocity = (0.0, 0.0, 0.0)


class PiecewiseInput(_Section):
    type: Literal["piecewise"]
    times: list[Number]
    values: list[Vec3]


class SineInput(_Section):
    type: Literal["sine"]
    offset: Vec3 = [0.0, 0.0, 0.0]
    amplitude: Vec3 = [0.0, 0.0, 0.0]
    omega: tuple[AngularRate, AngularRate, AngularRate] = (0.0, 0.0, 0.0)
    phase: tuple[Angle, Angle, Angle] = (0.0, 0.0, 0.0)


class TableInput(_Section):
    type: Literal["table"]
    file: str


def _wrench_kind(value: Any) -> str | None:
    """Tag of a wrench spec: raw mappings when validating, models when serialising."""
    if isinstance(value, dict):
        return value.get("type")
    if isinstance(value, BaseModel):
        return getattr(value, "type", None)
    return "constant"


def _scheduled(constant: Any, piecewise: type, sine: type, kind: str, message: str) -> Any:
    """The union of a constant form and the piecewise/sine/table mappings, tagged by ``type``."""
    return Annotated[
        Annotated[constant, Tag("constant")]
        | Annotated[piecewise, Tag("piecewise")]
        | Annotated[sine, Tag("sine")]
        | Annotated[TableInput, Tag("table")],
        Discriminator(_wrench_kind, custom_error_type=kind, custom_error_message=message),
    ]


WrenchSpec = _scheduled(Vec3, PiecewiseInput, SineInput, "wrench_kind",
                        "expected [F_x, F_y, M_z] or a mapping with type: piecewise, sine or table")
_TAGS = {"constant", "piecewise", "sine", "table", "line", "circle", "figure-eight", "quintic",
         "waypoints"}


class WheelPiecewise(_Section):
    type: Literal["piecewise"]
    times: list[Number]
    values: list[list[Number]]


class WheelSine(_Section):
    type: Literal["sine"]
    offset: list[Number]
    amplitude: list[Number]
    omega: list[AngularRate]
    phase: list[Angle]


WheelTorqueSpec = _scheduled(list[Number], WheelPiecewise, WheelSine, "wheel_torque_kind",
                             "expected one torque per wheel (N m) or a mapping with "
                             "type: piecewise, sine or table")


class InputSection(_Section):
    wrench: WrenchSpec = [0.0, 0.0, 0.0]
    wheel_torques: WheelTorqueSpec | None = None


class WheelSpec(_Section):
    position: Vec2
    beta: Angle = 0.0
    gamma: Angle = 0.0
    radius: Number = 0.1
    kind: Literal["standard", "omni", "mecanum"] = "standard"
    torque_limit: Number | None = None


class WheelsSection(_Section):
    """A wheel layout: a preset with its dimensions (m), or custom wheels."""

    layout: Literal["differential", "skid-steer-4", "omni-3", "mecanum-4", "custom"]
    half_track: Number | None = None
    half_wheelbase: Number | None = None
    radius: Number | None = None
    wheel_radius: Number | None = None
    torque_limit: Number | None = None
    wheels: list[WheelSpec] | None = None
    model: Literal["reduced", "multiplier"] = "reduced"
    mu: Number | None = None
    rolling: Number = 0.02
    smoothing: Number = 0.01
    stop_on_slip: bool = False


class SimulationSection(_Section):
    duration: Number = 10.0
    dt: Number = 0.1
    method: str = "semi-implicit-euler"
    output_dt: Number | None = None
    frame: Literal["body", "inertial"] = "body"
    implicit_damping: bool = False
    rtol: Number = 1e-8
    atol: Number = 1e-10


class Scenario(_Section):
    """A validated scenario file; see the module docstring for the schema."""

    name: str = "scenario"
    description: str = ""
    robot: RobotSection = RobotSection()
    friction: FrictionSection = FrictionSection()
    initial: InitialSection = InitialSection()
    input: InputSection = InputSection()
    simulation: SimulationSection = SimulationSection()
    reference: ReferenceSpec | None = None
    controller: ControllerSpec | None = None
    wheels: WheelsSection | None = None


def _key_path(location: tuple[Any, ...]) -> str:
    parts: list[str] = []
    for item in location:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif item not in _TAGS:
            parts.append(("." if parts else "") + str(item))
    return "".join(parts) or "scenario"


def _expected(item: dict[str, Any]) -> str:
    """Rephrase one pydantic error as what would be accepted."""
    kind, context = item["type"], item.get("ctx", {})
    if kind == "extra_forbidden":
        return "no such key here (check its spelling; docs/scenario-files.md lists every key)"
    if kind in ("too_short", "too_long"):
        count = context.get("min_length") if kind == "too_short" else context.get("max_length")
        return f"{count} values, not {context.get('actual_length')}"
    if kind == "missing":
        return "this key, which is required here"
    message = item["msg"].removeprefix("Value error, ").removeprefix("Input should be ")
    message = message.removeprefix("expected ")
    return message[:1].lower() + message[1:]


def _config_errors(error: ValidationError) -> ConfigErrors:
    return ConfigErrors(
        [ConfigError(_key_path(item["loc"]), item.get("input"), _expected(item))
         for item in error.errors()]
    )


def parse_scenario(data: Any, *, source: str = "scenario") -> Scenario:
    """Validate a mapping (as read from YAML or JSON) against the schema.

    Raises
    ------
    ConfigErrors
        Listing every problem with its key path, the value and what is expected.
    """
    if not isinstance(data, dict):
        raise ConfigError(source, type(data).__name__, "a mapping of scenario keys")
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as error:
        raise _config_errors(error) from None
    if not _NAME.match(scenario.name):
        raise ConfigError("name", scenario.name, "letters, digits, '.', '_' or '-' (a folder name)")
    return scenario


def read_scenario_file(path: str | Path) -> tuple[Scenario, Path]:
    """Read and validate a YAML or JSON scenario file; return it and its folder."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(
            "scenario", str(path), "an existing .yaml/.yml/.json file or a built-in name"
        )
    text = path.read_text()
    try:
        data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as error:
        raise ConfigError("scenario", str(path), f"valid YAML or JSON ({error})") from None
    return parse_scenario(data, source=str(path)), path.parent.resolve()


def load_scenario(source: str | Path) -> tuple[Scenario, Path]:
    """A scenario by built-in name or file path, with the folder its relative paths use."""
    from wmrsim.scenarios import BUILTIN

    if isinstance(source, str) and source in BUILTIN:
        return parse_scenario(BUILTIN[source]), Path.cwd()
    return read_scenario_file(source)


def with_overrides(scenario: Scenario, **simulation: Any) -> Scenario:
    """Return ``scenario`` with ``simulation`` keys replaced (``None`` values are ignored)."""
    changes = {key: value for key, value in simulation.items() if value is not None}
    data = scenario.model_dump(exclude_unset=True)  # keys left out stay left out
    data.setdefault("simulation", {}).update(changes)
    return parse_scenario(data)


@dataclass(frozen=True)
class RunSpec:
    """What :func:`wmrsim.simulate` needs, built from a scenario."""

    robot: Robot
    eta0: np.ndarray
    zeta0: np.ndarray
    wrench: Wrench | Callable[[float, np.ndarray, np.ndarray], np.ndarray]
    options: dict[str, Any]
    reference: Reference | None = None
    runner: Callable[[], Trajectory] | None = None  # a model other than the plain 3-DOF body
    layout: WheelLayout | None = None

    def run(self) -> Trajectory:
        """Simulate; raises :class:`~wmrsim.errors.SimulationError` on divergence."""
        if self.runner is not None:
            return self.runner()
        return simulate(self.robot, self.eta0, self.zeta0, self.wrench, **self.options)


def _wrench(spec: Any, base: Path) -> Wrench:
    if isinstance(spec, PiecewiseInput):
        return PiecewiseWrench(spec.times, spec.values)
    if isinstance(spec, SineInput):
        return SineWrench(spec.offset, spec.amplitude, spec.omega, spec.phase)
    if isinstance(spec, TableInput):
        path = Path(spec.file)
        return TableWrench.from_csv(path if path.is_absolute() else base / path)
    return ConstantWrench(spec)


def build_run(scenario: Scenario, base: Path | None = None) -> RunSpec:
    """Check the scenario's values and build the run (robot, state, input, options).

    Raises
    ------
    ConfigError
        Naming the scenario key path, e.g. ``robot.mass`` or ``simulation.output_dt``.
    """
    base = Path.cwd() if base is None else base
    section = scenario.robot
    try:
        robot = Robot(section.mass, section.inertia, tuple(section.com), tuple(section.footprint),
                      scenario.friction.viscous)
    except ConfigError as error:
        raise error.under("friction" if error.path == "viscous" else "robot") from None
    try:
        wrench = _wrench(scenario.input.wrench, base)
    except ConfigError as error:
        raise error.under("input.wrench") from None
    sim = scenario.simulation
    try:
        check_method(sim.method, sim.implicit_damping)
        TimeGrid.build(sim.duration, sim.dt, sim.output_dt)
        positive_number("rtol", sim.rtol, "relative tolerance")
        positive_number("atol", sim.atol, "absolute tolerance")
    except ConfigError as error:
        raise error.under("simulation") from None
    options = {
        "duration": sim.duration, "dt": sim.dt, "method": sim.method, "output_dt": sim.output_dt,
        "frame": sim.frame, "implicit_damping": sim.implicit_damping, "rtol": sim.rtol,
        "atol": sim.atol, "name": scenario.name,
    }
    if sim.implicit_damping and sim.frame != "body":
        raise ConfigError("simulation.implicit_damping", True, "false with frame: inertial")
    eta0, zeta0 = np.array(scenario.initial.pose), np.array(scenario.initial.velocity)
    reference = None if scenario.reference is None else build_reference(scenario.reference)
    if reference is not None and "initial" not in scenario.model_fields_set:
        eta0, zeta0 = reference.initial_state()  # a tracking run starts on its reference
    law: Any = wrench
    if scenario.controller is not None:
        if not wrench.is_zero:
            raise ConfigError("input.wrench", scenario.input.model_dump()["wrench"],
                              "no input wrench when a controller drives the robot")
        law = build_controller(scenario.controller, robot, reference)
    if scenario.wheels is not None:
        return _wheeled_run(scenario, base, robot, eta0, zeta0, wrench, law, options, reference)
    if scenario.input.wheel_torques is not None:
        raise ConfigError("input.wheel_torques", "torques", "a wheels block for them to drive")
    return RunSpec(robot, eta0, zeta0, law, options, reference)


def _layout(section: WheelsSection) -> WheelLayout:
    if section.layout == "custom":
        if not section.wheels:
            raise ConfigError("wheels.wheels", None, "a list of wheels for layout: custom")
        try:
            return layout_from([wheel.model_dump() for wheel in section.wheels])
        except ConfigError as error:
            raise error.under("wheels") from None
    given = {key: getattr(section, key) for key in
             ("half_track", "half_wheelbase", "radius", "wheel_radius", "torque_limit")
             if getattr(section, key) is not None}
    try:
        return preset(section.layout, **given)
    except ConfigError as error:
        raise error.under("wheels") from None


def _wheeled_run(scenario: Scenario, base: Path, robot: Robot, eta0: np.ndarray,
                 zeta0: np.ndarray, wrench: Wrench, law: Any, options: dict[str, Any],
                 reference: Reference | None) -> RunSpec:
    """A run driven by wheel torques (or a controller allocated to the wheels)."""
    section = scenario.wheels
    layout = _layout(section)
    if not wrench.is_zero:
        raise ConfigError("input.wrench", scenario.input.model_dump()["wrench"],
                          "input.wheel_torques instead: a wheels block drives the robot")
    spec = scenario.input.wheel_torques
    try:
        torques = (schedule_from(spec, len(layout), base, "N m, one per wheel")
                   if spec is not None else np.zeros(len(layout)))
    except ConfigError as error:
        raise error.under("input.wheel_torques") from None
    if scenario.controller is not None:
        if not layout.holonomic:
            raise ConfigError("controller", scenario.controller.type,
                              "an omni or mecanum wheels layout, whose wheels can deliver any "
                              "wrench the controller asks (through allocation)")
        controller = law
        torques = lambda t, eta, zeta: layout.allocate(controller(t, eta, zeta)).torques  # noqa: E731
    if layout.holonomic:
        return RunSpec(robot, eta0, zeta0, WheelDrive(layout, torques), options, reference,
                       layout=layout)
    fixed = {key: options[key] for key in ("duration", "dt", "method", "output_dt", "name")}
    if section.layout == "skid-steer-4":
        friction = SkidFriction(section.mu or 0.6, section.rolling, section.smoothing)
        try:
            drive = skid_steer_input(robot, layout, torques, friction)
        except ConfigError as error:
            raise error.under("wheels") from None
        return RunSpec(robot, eta0, zeta0, drive, options, reference, layout=layout)
    if zeta0[1] != 0.0:
        raise ConfigError("initial.velocity[1]", float(zeta0[1]),
                          "0: the wheels of a differential drive do not slide sideways")
    try:
        check_differential(layout)
    except ConfigError as error:
        raise error.under("wheels") from None

    def run_differential() -> Trajectory:
        return simulate_differential(robot, layout, torques, eta0, (zeta0[0], zeta0[2]),
                                     form=section.model, mu=section.mu,
                                     stop_on_slip=section.stop_on_slip, **fixed)

    return RunSpec(robot, eta0, zeta0, wrench, options, reference, run_differential, layout)


def simulate_scenario(source: str | Path | dict[str, Any], **simulation: Any) -> Trajectory:
    """Run a scenario given by built-in name, file path or mapping.

    Parameters
    ----------
    source : str, path or dict
        A built-in name (see :data:`wmrsim.scenarios.BUILTIN`), a YAML/JSON
        file, or a mapping in the scenario schema.
    **simulation
        Overrides of ``simulation`` keys, e.g. ``method="rk4", dt=0.01``.

    Examples
    --------
    >>> run = simulate_scenario("circle", method="rk4")
    >>> round(float(run.zeta[-1, 2]), 6)
    0.2
    """
    if isinstance(source, dict):
        scenario, base = parse_scenario(source), Path.cwd()
    else:
        scenario, base = load_scenario(source)
    return build_run(with_overrides(scenario, **simulation), base).run()
