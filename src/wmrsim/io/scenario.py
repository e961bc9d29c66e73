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
      coulomb: 0.0                 # N: a number or [c_u N, c_v N, c_r N m], -c tanh(zeta/eps)
      smoothing: 0.01              # eps, m/s (rad/s for r): the width of the smooth sign
    initial:
      pose: [0.0, 0.0, 0.0]        # x m, y m, psi rad (or "45 deg")
      velocity: [0.0, 0.0, 0.0]    # u m/s, v m/s, r rad/s (or "10 deg/s")
    input:
      wrench: [0.0, 0.0, 0.0]      # constant [F_x N, F_y N, M_z N m] at B, body axes
      # or {type: piecewise, times: [...], values: [[...], ...]}
      # or {type: sine, offset: [..3], amplitude: [..3], omega: [..3], phase: [..3]}
      # or {type: table, file: inputs.csv}   (columns t,Fx,Fy,Mz; path relative to the file)
      wheel_torques: ...           # with a wheels block: the same forms, one channel per wheel
      # or wheel_voltages (V), wheel_duty ([-1, 1]), wheel_speeds (rad/s) or
      # cmd_vel ([v_x m/s, omega rad/s]; [v_x, v_y, omega] for omni/mecanum): with wheels.motor
    wheels: ...                    # a wheel layout, its inertia and motors (docs/wheels.md)
    reference: ...                 # a desired trajectory, controller: ... (docs/tracking.md)
    sensors: ...                   # encoders, IMU, noise: measured columns (docs/scenario-files.md)
    simulation:
      duration: 10.0               # s
      dt: 0.1                      # s
      method: semi-implicit-euler
      output_dt: null              # s, a multiple of dt (null: every step)
      frame: body                  # body | inertial
      implicit_damping: false
      rtol: 1.0e-8                 # adaptive methods only
      atol: 1.0e-10

Unknown keys are errors, and every error names its key path. :func:`build_run`
turns a validated :class:`Scenario` into a :class:`Run`: a model of
:mod:`wmrsim.sim.models`, its initial state and its
:class:`~wmrsim.sim.models.SimulationOptions`, each value followed from the
file to the integrator by name.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    StrictBool,
    Tag,
    ValidationError,
)

from wmrsim.control.references import Reference
from wmrsim.errors import MISSING, ConfigError, ConfigErrors, Text, WmrsimWarning, quote
from wmrsim.io.formats import existing_file, read_document, read_input_table
from wmrsim.io.scenario_blocks import (
    WHEEL_CONTROLLERS,
    ControllerSpec,
    ReferenceSpec,
    build_controller,
    build_reference,
    build_wheel_controller,
)
from wmrsim.io.scenario_types import (
    Angle,
    Angles,
    AngularRates,
    Com,
    Coulomb,
    Footprint,
    Noise,
    Number,
    Numbers,
    Pair,
    PerWheel,
    Pose,
    Rows,
    Velocity,
    Viscous,
)
from wmrsim.physics.drivetrain import DCMotor, motors_for
from wmrsim.physics.robot import (
    COULOMB_SMOOTHING,
    LECTURE_FOOTPRINT,
    LECTURE_INERTIA,
    LECTURE_MASS,
    Robot,
)
from wmrsim.physics.skid_steer import SkidFriction, check_skid_steer_layout
from wmrsim.physics.wheels import MAX_WHEELS, WheelLayout, layout_from, preset, wheel_columns
from wmrsim.sim.drives import Torques, TorqueSource
from wmrsim.sim.inputs import WRENCH_CHANNELS, WRENCH_UNITS, Schedule, ScheduledWrench
from wmrsim.sim.models import (
    DifferentialDrive,
    HolonomicDrive,
    Model,
    RigidBody,
    SimulationOptions,
    SkidSteer,
    SlidingDifferential,
)
from wmrsim.sim.motors import MotorDrive, SpeedLoop, body_speed_setpoints
from wmrsim.sim.sensors import Sensors
from wmrsim.sim.trajectory import Trajectory

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
#: Longest scenario name (it names a folder).
MAX_NAME = 100


def valid_name(text: str) -> bool:
    """Whether ``text`` can name a scenario and its output folder: letters, digits, ``.``,
    ``_``, ``-`` (starting with a letter or digit), at most :data:`MAX_NAME` characters."""
    return isinstance(text, str) and len(text) <= MAX_NAME and _NAME.fullmatch(text) is not None
#: Units of a wheel-torque input's channels.
WHEEL_TORQUE_UNITS = "N m, one per wheel"


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, defer_build=True)


class RobotSection(_Section):
    mass: Number = LECTURE_MASS
    inertia: Number = LECTURE_INERTIA
    com: Com = [0.0, 0.0]
    footprint: Footprint = list(LECTURE_FOOTPRINT)


class FrictionSection(_Section):
    viscous: Viscous = 0.0
    coulomb: Coulomb = 0.0
    smoothing: Number = COULOMB_SMOOTHING


class InitialSection(_Section):
    pose: Pose = (0.0, 0.0, 0.0)
    velocity: Velocity = (0.0, 0.0, 0.0)


class PiecewiseInput(_Section):
    type: Literal["piecewise"]
    times: Numbers
    values: Rows


class SineInput(_Section):
    """Per-channel sine; a list left out is zero on every channel."""

    type: Literal["sine"]
    offset: Numbers | None = None
    amplitude: Numbers | None = None
    omega: AngularRates | None = None
    phase: Angles | None = None


class TableInput(_Section):
    type: Literal["table"]
    file: str


def _input_kind(value: Any) -> str | None:
    """Tag of an input spec: raw mappings when validating, models when serialising."""
    if isinstance(value, dict):
        return value.get("type")
    if isinstance(value, BaseModel):
        return getattr(value, "type", None)
    return "constant" if isinstance(value, list | tuple) else None


#: An input of any number of channels: a list of constants, or a piecewise, sine or table
#: mapping. The schema checks the structure; :class:`~wmrsim.sim.inputs.Schedule` checks the
#: values (how many, finite), in the same words as the Python API.
InputSpec = Annotated[
    Annotated[Numbers, Tag("constant")]
    | Annotated[PiecewiseInput, Tag("piecewise")]
    | Annotated[SineInput, Tag("sine")]
    | Annotated[TableInput, Tag("table")],
    Discriminator(_input_kind, custom_error_type="input_kind",
                  custom_error_message="expected a list of numbers or a mapping with type: "
                                       "piecewise, sine or table"),
]
#: Tags of the schema's tagged unions: they appear in pydantic's locations, not in the file.
_TAGS = {"constant", "piecewise", "sine", "table", "line", "circle", "figure-eight", "quintic",
         "waypoints", "rule", "profile", "motor block", "motor list"}


class InputSection(_Section):
    wrench: InputSpec = [0.0, 0.0, 0.0]
    wheel_torques: InputSpec | None = None
    wheel_voltages: InputSpec | None = None
    wheel_duty: InputSpec | None = None
    wheel_speeds: InputSpec | None = None
    cmd_vel: InputSpec | None = None


#: The inputs that drive a wheels block, one at a time; all but the first need a motor.
WHEEL_INPUTS = ("wheel_torques", "wheel_voltages", "wheel_duty", "wheel_speeds", "cmd_vel")


class MotorSpec(_Section):
    """A DC motor and its gearbox (:class:`~wmrsim.physics.drivetrain.DCMotor`), SI units."""

    torque_constant: Number
    back_emf_constant: Number
    resistance: Number
    inductance: Number = 0.0
    gear_ratio: Number = 1.0
    efficiency: Number = 1.0
    rotor_inertia: Number = 0.0
    current_limit: Number | None = None
    voltage_limit: Number | None = None
    supply_voltage: Number | None = None


#: One motor block for every wheel, or a list of one per wheel.
MotorBlock = Annotated[
    Annotated[MotorSpec, Tag("motor block")] | Annotated[list[MotorSpec], Tag("motor list")],
    Discriminator(lambda value: "motor list" if isinstance(value, list) else "motor block",
                  custom_error_type="motor_block",
                  custom_error_message="expected a motor mapping or a list of them"),
]


class SpeedLoopSpec(_Section):
    """The per-wheel PI speed loop of ``wheel_speeds`` and ``cmd_vel`` inputs."""

    kp: Number = 2.0
    ki: Number = 20.0
    feedforward: StrictBool = True


class WheelSpec(_Section):
    position: Pair
    beta: Angle = 0.0
    gamma: Angle = 0.0
    radius: Number = 0.1
    kind: Literal["standard", "omni", "mecanum"] = "standard"
    torque_limit: Number | None = None
    inertia: Number = 0.0


def wheel_count(value: Any) -> Any:
    """A custom layout's wheel list is checked for its length before its wheels."""
    if isinstance(value, list) and len(value) > MAX_WHEELS:
        raise ValueError(f"expected from 2 to {MAX_WHEELS} wheels, not {len(value)}")
    return value


class WheelsSection(_Section):
    """A wheel layout: a preset with its dimensions (m), or custom wheels."""

    layout: Literal["differential", "skid-steer-4", "omni-3", "mecanum-4", "custom"]
    half_track: Number | None = None
    half_wheelbase: Number | None = None
    radius: Number | None = None
    wheel_radius: Number | None = None
    torque_limit: Number | None = None
    wheel_inertia: PerWheel = None
    wheels: Annotated[list[WheelSpec], BeforeValidator(wheel_count)] | None = None
    # the model's own keys: None means "not given" (each model's default applies), so a
    # record of the scenario (resolved()) holds only the keys its model takes
    model: Literal["reduced", "multiplier"] | None = None
    mu: Number | None = None
    rolling: Number | None = None
    smoothing: Number | None = None
    stop_on_slip: StrictBool | None = None
    contact: Literal["no-slip", "friction"] | None = None
    motor: MotorBlock | None = None
    speed_loop: SpeedLoopSpec | None = None


class EncoderSpec(_Section):
    resolution: int
    radius_error: Number = 0.0


class ImuSpec(_Section):
    yaw_rate_noise: Number | None = None
    yaw_rate_bias: Number = 0.0
    acceleration_noise: Number | None = None


class SensorsSection(_Section):
    """Sensor models whose measured columns a run writes beside the true ones
    (:mod:`wmrsim.sim.sensors`): noise as standard deviations, SI units."""

    seed: int = 0
    encoder: EncoderSpec | None = None
    imu: ImuSpec | None = None
    torque_noise: Number | None = None
    wrench_noise: Noise = None
    current_noise: Number | None = None
    velocity_noise: Noise = None
    pose_noise: Noise = None

    def sensors(self) -> Sensors:
        def triple(value: Any) -> tuple[float, float, float] | None:
            if value is None:
                return None
            return (float(value),) * 3 if isinstance(value, int | float) else \
                tuple(float(v) for v in value)

        encoder, imu = self.encoder, self.imu
        return Sensors(self.seed, None if encoder is None else encoder.resolution,
                       0.0 if encoder is None else encoder.radius_error,
                       None if imu is None else imu.yaw_rate_noise,
                       0.0 if imu is None else imu.yaw_rate_bias,
                       None if imu is None else imu.acceleration_noise, self.torque_noise,
                       triple(self.wrench_noise), self.current_noise,
                       triple(self.velocity_noise), triple(self.pose_noise))


class SimulationSection(_Section):
    duration: Number = 10.0
    dt: Number = 0.1
    method: str = "semi-implicit-euler"
    output_dt: Number | None = None
    frame: Literal["body", "inertial"] = "body"
    implicit_damping: StrictBool = False
    rtol: Number = 1e-8
    atol: Number = 1e-10

    def options(self) -> SimulationOptions:
        """The :class:`~wmrsim.sim.models.SimulationOptions` of this section, key by key."""
        return SimulationOptions(duration=self.duration, dt=self.dt, method=self.method,
                                 output_dt=self.output_dt, frame=self.frame,
                                 implicit_damping=self.implicit_damping, rtol=self.rtol,
                                 atol=self.atol)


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
    sensors: SensorsSection | None = None

    def resolved(self) -> dict[str, Any]:
        """Every key with its value, defaults filled in, as a scenario file holds them.

        What a run record stores: :func:`parse_scenario` reads it back to the
        same scenario (keys without a value are left out).
        """
        return self.model_dump(mode="json", exclude_none=True)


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
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return "a mapping of keys (key: value lines, or {key: value})"
    if kind in ("list_type", "tuple_type"):
        return "a list ([a, b, ...])"
    if kind == "bool_type":
        return "true or false"
    if kind == "union_tag_not_found":
        return f"a {context.get('discriminator', 'type')!s} key naming its kind".replace(
            "'", "")
    if kind == "union_tag_invalid":
        return f"{context.get('discriminator', 'type')!s} one of {context.get('expected_tags')}" \
            .replace("'", "")
    if kind == "string_type":
        return "text"
    if kind == "invalid_key":
        return "keys that are names (text), not numbers or lists"
    if kind == "literal_error":
        return f"one of {context.get('expected', '')}"
    message = item["msg"].removeprefix("Value error, ").removeprefix("Input should be ")
    message = message.removeprefix("expected ")
    return message[:1].lower() + message[1:]


def config_errors(error: ValidationError, prefix: str = "") -> ConfigErrors:
    errors = [ConfigError(_key_path(item["loc"]),
                          MISSING if item["type"] == "missing" else item.get("input"),
                          _expected(item))
              for item in error.errors()]
    return ConfigErrors([e.under(prefix) if prefix else e for e in errors])


def parse_scenario(data: Any, *, source: str = "scenario") -> Scenario:
    """Validate a mapping (as read from YAML or JSON) against the schema.

    Raises
    ------
    ConfigErrors
        Listing every problem with its key path, the value and what is expected.
    """
    if not isinstance(data, dict):
        raise ConfigError(source, type(data).__name__, "a mapping of scenario keys")
    if isinstance(data.get("scenario"), dict) and "wmrsim_version" in data:
        raise ConfigError(source, Text("a run record (run.json) written by 'wmrsim run'"),
                          "a scenario file: the record's scenario is its 'scenario' key, e.g. "
                          "python -c \"import json, yaml; print(yaml.safe_dump(json.load(open("
                          "'run.json'))['scenario']))\" > rerun.yaml")
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as error:
        raise config_errors(error) from None
    if not valid_name(scenario.name):
        raise ConfigError("name", scenario.name, f"letters, digits, '.', '_' or '-', starting "
                          f"with a letter or digit, at most {MAX_NAME} characters (a folder name)")
    return scenario


def read_scenario_file(path: str | Path) -> tuple[Scenario, Path]:
    """Read and validate a YAML or JSON scenario file; return it and its folder.

    The file is read by :func:`wmrsim.io.formats.read_document` (at most 1 MB,
    UTF-8, no key twice, no alias bombs); an empty file, or one of comments
    only, is the all-defaults scenario.
    """
    path = existing_file(path, ".yaml/.yml/.json file or a built-in name", "scenario")
    data = read_document(path, "scenario file")
    return parse_scenario({} if data is None else data, source=str(path)), path.parent.resolve()


def load_scenario(source: str | Path) -> tuple[Scenario, Path]:
    """A scenario by built-in name or file path, with the folder its relative paths use."""
    from wmrsim.io.builtin import BUILTIN

    if isinstance(source, str) and source in BUILTIN:
        return parse_scenario(BUILTIN[source]), Path.cwd()
    if not isinstance(source, str | os.PathLike):
        raise ConfigError("scenario", source, "a built-in name, a .yaml/.json file path or a "
                          "mapping of scenario keys")
    return read_scenario_file(source)


def with_overrides(scenario: Scenario, **simulation: Any) -> Scenario:
    """Return ``scenario`` with the ``simulation`` keys given replaced (``None`` values ignored).

    The new values are validated as the file's would be: an unknown key or a
    bad value is an error naming ``simulation.KEY``.
    """
    changes = {key: value for key, value in simulation.items() if value is not None}
    if not changes:
        return scenario
    section = {**scenario.simulation.model_dump(exclude_unset=True), **changes}
    try:
        updated = SimulationSection.model_validate(section)
    except ValidationError as error:
        raise config_errors(error, "simulation") from None
    return scenario.model_copy(update={"simulation": updated})


@dataclass(frozen=True, eq=False)
class Run:
    """One run, described once for every model: what :func:`build_run` makes of a scenario.

    Attributes
    ----------
    model : Model
        The robot model and its input (:mod:`wmrsim.sim.models`).
    eta0, zeta0 : ndarray (3,)
        Initial pose (m, m, rad) and body velocity (m/s, m/s, rad/s).
    options : SimulationOptions
        How it is integrated.
    name : str
        The scenario's name.
    reference : Reference or None
        The desired trajectory of a tracking run.
    notes : tuple of str
        What was adjusted on the way from the file (see :func:`prepare_run`) and what the
        reference's checks found (:meth:`~wmrsim.control.references.Reference.check`).
    """

    model: Model
    eta0: np.ndarray
    zeta0: np.ndarray
    options: SimulationOptions
    name: str = ""
    reference: Reference | None = None
    notes: tuple[str, ...] = ()
    sensors: Sensors | None = None

    @property
    def robot(self) -> Robot:
        return self.model.robot

    @property
    def layout(self) -> WheelLayout | None:
        return self.model.layout

    def simulate(self) -> Trajectory:
        """Run the model, with the sensors' measured columns among its extras; raises
        :class:`~wmrsim.errors.SimulationError` on divergence."""
        trajectory = self.model.simulate(self.eta0, self.zeta0, self.options, name=self.name)
        return self.measured(trajectory)

    def measured(self, trajectory: Trajectory) -> Trajectory:
        """``trajectory`` with the sensors' measured columns added (itself without
        sensors)."""
        if self.sensors is None:
            return trajectory
        try:
            columns = self.sensors.columns(trajectory.t, trajectory.eta, trajectory.zeta,
                                           trajectory.zeta_dot, trajectory.tau,
                                           trajectory.extra, self.layout)
        except ConfigError as error:
            raise error if error.path.startswith("sensors") else error.under("sensors") \
                from None
        return replace(trajectory, extra={**trajectory.extra, **columns})


#: Python argument names and the scenario keys they come from.
#: Keys of the ``robot:`` block a wheel model may find wrong (a skid-steer's centre of mass).
ROBOT_KEYS = ("mass", "inertia", "com", "footprint")
_SCENARIO_KEYS = {"eta0": "initial.pose", "zeta0": "initial.velocity",
                  **{f.name: f"simulation.{f.name}" for f in fields(SimulationOptions)}}


def _as_scenario_key(error: ConfigError) -> ConfigError:
    """The same error with a Python argument name (``zeta0[1]``) replaced by its scenario key."""
    head, bracket, rest = error.path.partition("[")
    if head not in _SCENARIO_KEYS:
        return error
    return ConfigError(_SCENARIO_KEYS[head] + bracket + rest, error.value, error.expected)


def schedule_from(spec: Any, width: int, base: Path, what: str,
                  channels: tuple[str, ...]) -> Schedule:
    """The :class:`~wmrsim.sim.inputs.Schedule` of an input spec of ``width`` channels.

    ``spec`` is a list of ``width`` numbers or a piecewise/sine/table mapping;
    a table file (relative paths from ``base``) has the header ``t`` and then
    ``channels``. Errors name keys relative to the input.
    """
    kind = getattr(spec, "type", "constant")
    if kind == "constant":
        return Schedule.constant(spec, width, what)
    if kind == "piecewise":
        return Schedule.piecewise(spec.times, spec.values, width, what)
    if kind == "sine":
        zeros = [0.0] * width
        return Schedule.sine(*(zeros if value is None else value for value in
                               (spec.offset, spec.amplitude, spec.omega, spec.phase)),
                             width, what)
    path = Path(spec.file)
    return read_input_table(path if path.is_absolute() else base / path, channels, what)


#: Keys of a wheels block that belong to one model only; the layout's dimensions are
#: those of its preset (:func:`wmrsim.physics.wheels.preset_dimensions`).
MODEL_KEYS = {"differential": ("model", "mu", "stop_on_slip", "contact", "rolling",
                              "smoothing"),
              "skid-steer": ("mu", "rolling", "smoothing"), "holonomic": ()}
_LAYOUT_KEYS = ("half_track", "half_wheelbase", "radius", "wheel_radius", "torque_limit",
                "wheel_inertia")


def _layout(section: WheelsSection) -> WheelLayout:
    given = {key for key in _LAYOUT_KEYS if key in section.model_fields_set}
    if section.layout == "custom":
        if given:
            key = sorted(given)[0]
            raise ConfigError(f"wheels.{key}", getattr(section, key), "no such key for layout: "
                              "custom (each wheel of wheels: [...] has its own radius, "
                              "torque_limit and inertia)")
        if section.wheels is None:
            raise ConfigError("wheels.wheels", MISSING, "a list of wheels for layout: custom")
        try:
            return layout_from([wheel.model_dump() for wheel in section.wheels])
        except ConfigError as error:
            raise error.under("wheels") from None
    if section.wheels is not None:
        raise ConfigError("wheels.wheels", Text(f"a list of {len(section.wheels)} wheels"),
                          f"no wheels list for layout: {section.layout} (use layout: custom to "
                          "give each wheel, or the preset's dimensions)")
    try:
        return preset(section.layout, **{key: getattr(section, key) for key in given})
    except ConfigError as error:
        raise error.under("wheels") from None


def _model_kind(layout: WheelLayout) -> str:
    """Which model drives a layout: holonomic, skid-steer, or the no-slip differential drive."""
    if layout.holonomic:
        return "holonomic"
    if all(wheel.kind != "standard" for wheel in layout.wheels):
        raise ConfigError("wheels.wheels", Text(f"{len(layout)} {layout.wheels[0].kind} wheels "
                                                f"whose spin matrix H has rank {layout.rank}"),
                          "omni or mecanum wheels placed and turned so that together they "
                          "drive every body velocity (rank 3): wheels at distinct places, "
                          "not all rolling the same way")
    try:
        check_skid_steer_layout(layout)
    except ConfigError:
        return "differential"
    return "skid-steer"


def _wheeled_model(scenario: Scenario, base: Path, robot: Robot, law: Any) -> Model:
    """The model of a scenario with a wheels block: wheel torques, or a controller allocated."""
    section = scenario.wheels
    layout = _layout(section)
    kind = _model_kind(layout)
    for key in sorted(set(WheelsSection.model_fields) - {"layout", "wheels", "motor",
                                                          "speed_loop", *_LAYOUT_KEYS}):
        if getattr(section, key) is not None and key not in MODEL_KEYS[kind]:
            takers = [name for name, keys in MODEL_KEYS.items() if key in keys]
            raise ConfigError(f"wheels.{key}", getattr(section, key),
                              f"no {key} key for layout: {section.layout}, a {kind} drive "
                              f"({key} applies to the {' and '.join(takers)} models)")
    motors = _motors(section, layout)
    torques: Any = _wheel_input(scenario, layout, base, motors)
    if scenario.controller is not None and scenario.controller.type in WHEEL_CONTROLLERS:
        name = scenario.controller.type
        if kind == "holonomic" or section.contact == "friction":
            raise ConfigError("controller", name, f"a differential layout without sliding or "
                              f"a skid-steer one ({name} drives the wheels of a robot that "
                              "cannot move sideways at will; an omni or mecanum robot takes "
                              "computed-torque or body-pd)")
        if motors is not None:
            raise ConfigError("wheels.motor", Text("a motor block"), f"no motors: {name} sets "
                              "the wheel torques")
        try:
            tyres = _tyres(section) if kind == "skid-steer" else None
        except ConfigError as error:
            raise error.under("wheels") from None
        torques = Torques(layout, law(layout, tyres), motors)
    elif scenario.controller is not None:
        if kind != "holonomic":
            raise ConfigError("controller", scenario.controller.type,
                              "an omni or mecanum wheels layout, whose wheels can deliver any "
                              "wrench the controller asks (through allocation), or a wheel "
                              f"controller ({', '.join(WHEEL_CONTROLLERS)}) for a "
                              "differential drive or a skid-steer")
        controller = law
        allocated = lambda t, eta, zeta: layout.allocate(controller(t, eta, zeta)).torques  # noqa: E731
        torques = Torques(layout, allocated, motors)
    try:
        if kind == "holonomic":
            return HolonomicDrive(robot, layout, torques)
        if kind == "skid-steer":
            return SkidSteer(robot, layout, torques, _tyres(section))
        if section.contact == "friction":
            for key in ("model", "stop_on_slip"):
                if getattr(section, key) is not None:
                    raise ConfigError(key, getattr(section, key),
                                      f"no {key} with contact: friction (it applies to the "
                                      "no-slip model; the friction model lets the wheels slide)")
            return SlidingDifferential(robot, layout, torques, _tyres(section))
        for key in ("rolling", "smoothing"):
            if getattr(section, key) is not None:
                raise ConfigError(key, getattr(section, key),
                                  f"no {key} for the no-slip differential drive (it applies "
                                  "with contact: friction)")
        return DifferentialDrive(robot, layout, torques, form=section.model or "reduced",
                                 mu=section.mu, stop_on_slip=bool(section.stop_on_slip))
    except ConfigError as error:  # the robot's own parameters (com) keep their block
        raise error.under("robot" if error.path in ROBOT_KEYS else "wheels") from None


def _tyres(section: WheelsSection) -> SkidFriction:
    """The tyre model of a wheels block, SkidFriction's defaults for keys not given."""
    given = {key: getattr(section, key) for key in ("mu", "rolling", "smoothing")
             if getattr(section, key) is not None}
    return SkidFriction(**given)


#: Units and table columns of each wheel input (``k`` = 1..n wheels).
_WHEEL_INPUT_UNITS = {"wheel_torques": (WHEEL_TORQUE_UNITS, "tau_w"),
                      "wheel_voltages": ("V, one per wheel", "voltage"),
                      "wheel_duty": ("duty cycles in [-1, 1], one per wheel", "duty"),
                      "wheel_speeds": ("rad/s, one per wheel", "phidot_d")}


def wheels_of(scenario: Scenario) -> tuple[WheelLayout, str, np.ndarray] | None:
    """A scenario's wheels: the layout, which model drives it (``holonomic``,
    ``skid-steer`` or ``differential``) and each wheel's spin inertia with its motor's
    rotor (``I_w + N^2 I_rotor``, kg m^2); None without a wheels block."""
    from wmrsim.physics.drivetrain import spin_inertias

    section = scenario.wheels
    if section is None:
        return None
    layout = _layout(section)
    return layout, _model_kind(layout), spin_inertias(layout, _motors(section, layout))


def _motors(section: WheelsSection, layout: WheelLayout) -> tuple[DCMotor, ...] | None:
    """The ``wheels.motor`` block (one motor for every wheel, or a list of one per wheel)."""
    spec = section.motor
    if spec is None:
        return None
    specs = spec if isinstance(spec, list) else [spec]
    if isinstance(spec, list) and len(spec) != len(layout):
        raise ConfigError("wheels.motor", Text(f"a list of {len(spec)} motors"),
                          f"one motor block for every wheel, or a list of {len(layout)} (one "
                          "per wheel)")
    built = []
    for index, item in enumerate(specs):
        where = "wheels.motor" + (f"[{index}]" if isinstance(spec, list) else "")
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", WmrsimWarning)
                built.append(DCMotor(**item.model_dump()))
        except ConfigError as error:
            raise error.under(where) from None
        for warning in caught:
            warnings.warn(f"{where}: {warning.message}", WmrsimWarning, stacklevel=4)
    return motors_for(layout, built if isinstance(spec, list) else built[0])


def _wheel_input(scenario: Scenario, layout: WheelLayout, base: Path,
                 motors: tuple[DCMotor, ...] | None) -> TorqueSource:
    """The torque source of a wheels block: wheel torques (torque mode, with or without
    motors), or motors driven by voltages, duty cycles, wheel speeds or a body velocity."""
    given = [key for key in WHEEL_INPUTS if getattr(scenario.input, key) is not None]
    section, n = scenario.wheels, len(layout)
    if len(given) > 1:
        raise ConfigError(f"input.{given[1]}", scenario.input.model_dump()[given[1]],
                          f"one wheel input, not both input.{given[0]} and input.{given[1]} "
                          f"(one of {', '.join(WHEEL_INPUTS)})")
    if given and given[0] != "wheel_torques" and scenario.controller is not None:
        raise ConfigError(f"input.{given[0]}", scenario.input.model_dump()[given[0]],
                          "no wheel input when a controller drives the robot")
    key = given[0] if given else "wheel_torques"
    if key != "wheel_torques" and motors is None:
        raise ConfigError("wheels.motor", MISSING, f"a motor block for input.{key} (its "
                          "torque_constant, back_emf_constant and resistance at least)")
    loop = key in ("wheel_speeds", "cmd_vel")
    if section.speed_loop is not None and not loop:
        raise ConfigError("wheels.speed_loop", section.speed_loop.model_dump(),
                          "no speed loop without input.wheel_speeds or input.cmd_vel")
    spec = getattr(scenario.input, key)
    try:
        if key == "cmd_vel":
            width = 3 if layout.holonomic else 2
            channels = ("v_x", "v_y", "omega") if width == 3 else ("v_x", "omega")
            unit = ("m/s, m/s, rad/s" if width == 3 else "m/s, rad/s") + ": " + \
                ", ".join(channels)
            command: Any = schedule_from(spec, width, base, unit, channels)
        elif spec is None:
            command = np.zeros(n)
        else:
            unit, column = _WHEEL_INPUT_UNITS[key]
            command = schedule_from(spec, n, base, unit, tuple(wheel_columns(column, n)))
    except ConfigError as error:
        raise error.under(f"input.{key}") from None
    if key == "wheel_torques" and motors is not None:  # torque mode: the driver's own loop
        for index, motor in enumerate(motors):
            for name in ("inductance", "voltage_limit", "supply_voltage"):
                if getattr(motor, name):
                    where = "" if not isinstance(section.motor, list) else f"[{index}]"
                    raise ConfigError(f"wheels.motor{where}.{name}", getattr(motor, name),
                                      f"no {name} with input.wheel_torques (torque mode: a "
                                      "current-controlled driver delivers the torques; give "
                                      "wheel_voltages, wheel_duty, wheel_speeds or cmd_vel "
                                      "to drive the motor by voltage)")
    try:
        if key == "wheel_torques":
            return Torques(layout, command, motors)
        if key == "wheel_voltages":
            return MotorDrive(layout, motors, voltages=command)
        if key == "wheel_duty":
            return MotorDrive(layout, motors, duty=command)
        gains = SpeedLoop(**(section.speed_loop or SpeedLoopSpec()).model_dump())
        speeds = body_speed_setpoints(layout, command) if key == "cmd_vel" else command
        return MotorDrive(layout, motors, speeds=speeds, loop=gains)
    except ConfigError as error:
        if error.path in ("voltages", "duty", "speeds", "cmd_vel"):
            raise ConfigError(f"input.{key}", error.value, error.expected) from None
        if error.path in ("kp", "ki", "feedforward"):
            raise error.under("wheels.speed_loop") from None
        raise error.under("wheels.motor") from None


def build_robot(scenario: Scenario) -> Robot:
    """The scenario's robot (``robot`` and ``friction`` blocks), its physics checked.

    Raises :class:`~wmrsim.errors.ConfigError` naming the key, e.g. ``robot.mass``.
    """
    section = scenario.robot
    try:
        friction = scenario.friction
        return Robot(section.mass, section.inertia, tuple(section.com), tuple(section.footprint),
                     friction.viscous, coulomb=friction.coulomb, smoothing=friction.smoothing)
    except ConfigError as error:
        key = error.path.split("[")[0]
        raise error.under("friction" if key in ("viscous", "coulomb", "smoothing") else "robot") \
            from None


def build_run(scenario: Scenario, base: Path | None = None) -> Run:
    """Check every value of the scenario and build its :class:`Run` (nothing is simulated).

    Raises
    ------
    ConfigError
        Naming the scenario key path, e.g. ``robot.mass`` or ``simulation.output_dt``.
    """
    base = Path.cwd() if base is None else base
    robot = build_robot(scenario)
    try:
        wrench = ScheduledWrench.of(schedule_from(scenario.input.wrench, 3, base, WRENCH_UNITS,
                                                  WRENCH_CHANNELS))
    except ConfigError as error:
        raise error.under("input.wrench") from None
    try:
        options = scenario.simulation.options()
    except ConfigError as error:
        raise error.under("simulation") from None
    eta0, zeta0 = np.array(scenario.initial.pose), np.array(scenario.initial.velocity)
    reference = None if scenario.reference is None else build_reference(scenario.reference)
    notes = () if reference is None else reference.check(options.duration)
    on_reference = reference is not None and "initial" not in scenario.model_fields_set
    if on_reference:
        eta0, zeta0 = reference.initial_state()  # a tracking run starts on its reference
    law: Any = wrench
    if scenario.controller is not None and scenario.input.wheel_torques is not None:
        raise ConfigError("input.wheel_torques", scenario.input.model_dump()["wheel_torques"],
                          "no wheel torques when a controller drives the robot (it sets them "
                          "through the wheels block)")
    if scenario.controller is not None:
        if not wrench.is_zero:
            raise ConfigError("input.wrench", scenario.input.model_dump()["wrench"],
                              "no input wrench when a controller drives the robot")
        spec = scenario.controller
        if spec.type in WHEEL_CONTROLLERS and scenario.wheels is not None:
            def law(layout: WheelLayout, friction: SkidFriction | None) -> Any:
                # built with the wheels (and the tyres) it drives
                return build_wheel_controller(spec, robot, layout, reference,
                                              options.duration, friction, options.dt)
        else:
            law = build_controller(spec, robot, reference)
    if scenario.wheels is not None:
        if not wrench.is_zero:
            raise ConfigError("input.wrench", scenario.input.model_dump()["wrench"],
                              "input.wheel_torques instead: a wheels block drives the robot")
        with warnings.catch_warnings(record=True) as caught:  # load-time warnings (a motor's
            warnings.simplefilter("always", WmrsimWarning)      # k_t != k_e) become notes
            model = _wheeled_model(scenario, base, robot, law)
        said = tuple(str(w.message) for w in caught if issubclass(w.category, WmrsimWarning))
        for note in said:
            warnings.warn(note, WmrsimWarning, stacklevel=2)
        notes = (*notes, *said)
    else:
        for key in WHEEL_INPUTS:
            if getattr(scenario.input, key) is not None:
                raise ConfigError(f"input.{key}", scenario.input.model_dump()[key],
                                  "a wheels block for it to drive (docs/wheels.md)")
        model = RigidBody(robot, law)
    try:
        eta0, zeta0 = model.check(eta0, zeta0, options)
    except ConfigError as error:
        if on_reference and error.path.split("[")[0] in ("eta0", "zeta0"):
            raise ConfigError("reference", Text(
                f"a start the robot cannot take ({_as_scenario_key(error).path} = "
                f"{quote(error.value)}, where the run starts on the reference)"),
                f"{error.expected}; a reference this robot can follow from its start (e.g. "
                "heading: tangent), or an initial: block to start elsewhere") from None
        raise _as_scenario_key(error) from None
    try:
        sensors = None if scenario.sensors is None else scenario.sensors.sensors()
    except ConfigError as error:
        raise error.under("sensors") from None
    if sensors is not None:
        _check_sensors(sensors, model)
    return Run(model, eta0, zeta0, options, scenario.name, reference, notes, sensors)


def _check_sensors(sensors: Sensors, model: Model) -> None:
    """Refuse, before the run, a sensor the model has nothing for."""
    if model.layout is None:
        for key, value in (("encoder", sensors.encoder_resolution),
                           ("torque_noise", sensors.torque_noise)):
            if value is not None:
                raise ConfigError(f"sensors.{key}", value, "a wheels block: without wheels "
                                  "there are no wheel turns or torques to measure")
    from wmrsim.sim.motors import MotorDrive

    source = getattr(model, "wheel_torques", None) or getattr(
        getattr(model, "wrench", None), "wheel_torques", None)
    if sensors.current_noise is not None and not isinstance(source, MotorDrive):
        raise ConfigError("sensors.current_noise", sensors.current_noise, "DC motors "
                          "(wheels.motor): without them there are no currents to measure")


def fit_output_dt(section: SimulationSection, changes: dict[str, Any]
                  ) -> tuple[dict[str, Any], list[str]]:
    """When ``dt`` is changed alone, refit the file's ``output_dt`` to a whole multiple of it.

    ``output_dt`` becomes the nearest whole multiple of the new ``dt`` (at
    least one step); a given ``output_dt`` wins. Returns the changes and a
    note saying what was done (none when nothing needed fitting).
    """
    dt, output_dt = changes.get("dt"), section.output_dt
    if dt is None or changes.get("output_dt") is not None or output_dt is None:
        return changes, []
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        return changes, []
    if not (math.isfinite(dt) and dt > 0):
        return changes, []
    ratio = output_dt / dt
    steps = max(1, round(ratio))
    if steps == ratio or abs(ratio - steps) <= 1e-9 * ratio:
        return changes, []
    fitted = steps * dt
    note = (f"output_dt {output_dt:g} s is not a whole multiple of dt = {dt:g} s: rows are "
            f"stored every {steps} step{'s' if steps > 1 else ''}, output_dt = {fitted:g} s "
            "(set output_dt to choose)")
    return {**changes, "output_dt": fitted}, [note]


def prepare_run(source: str | Path | dict[str, Any], **simulation: Any) -> tuple[Scenario, Run]:
    """Load a scenario (built-in name, file or mapping), apply ``simulation`` overrides, build it.

    A ``dt`` given without ``output_dt`` refits the file's ``output_dt``
    (:func:`fit_output_dt`) and says so in the run's notes. Returns the
    resolved scenario (as it will be recorded) and its :class:`Run`; nothing
    is simulated. Raises :class:`~wmrsim.errors.ConfigError` naming the key.
    """
    if isinstance(source, dict):
        scenario, base = parse_scenario(source), Path.cwd()
    else:
        scenario, base = load_scenario(source)
    changes, notes = fit_output_dt(scenario.simulation,
                                   {k: v for k, v in simulation.items() if v is not None})
    scenario = with_overrides(scenario, **changes)
    run = build_run(scenario, base)
    if run.reference is not None and "initial" not in scenario.model_fields_set:
        # a tracking run starts on its reference: record that start so the record reruns it
        start = InitialSection(pose=tuple(map(float, run.eta0)),
                               velocity=tuple(map(float, run.zeta0)))
        scenario = scenario.model_copy(update={"initial": start})
    return scenario, replace(run, notes=(*run.notes, *notes))


def simulate_scenario(source: str | Path | dict[str, Any], **simulation: Any) -> Trajectory:
    """Run a scenario given by built-in name, file path or mapping.

    Parameters
    ----------
    source : str, path or dict
        A built-in name (see :data:`wmrsim.io.builtin.BUILTIN`), a YAML/JSON
        file, or a mapping in the scenario schema.
    **simulation
        Overrides of ``simulation`` keys, e.g. ``method="rk4", dt=0.01``.

    Examples
    --------
    >>> run = simulate_scenario("circle", method="rk4")
    >>> round(float(run.zeta[-1, 2]), 6)
    0.2
    """
    return prepare_run(source, **simulation)[1].simulate()
