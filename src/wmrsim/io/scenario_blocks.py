"""The ``reference:`` and ``controller:`` blocks of a scenario: their schema and builders.

::

    reference:
      type: figure-eight        # line | circle | figure-eight | quintic | waypoints
      size: 3.0                 # the path's own keys (see below), SI units
      rate: 0.35
      heading: tangent          # tangent | hold | {type: profile, start, end, duration}
      hold: 0.0                 # rad, the heading for "hold"
    controller:
      type: computed-torque     # computed-torque | body-pd | kanayama | backstepping |
                                # feedback-linearisation | point-offset
      kp: 4.0                   # a number, [3] diagonal or 3x3; positive definite
      kd: 4.0
      limits: [20, 20, 5]       # optional saturation, N, N, N m
      feedforward: true         # body-pd: add the reference's required wrench
      model: {mass: 12.0}       # the controller's nominal robot (default: the simulated one)

The wheel controllers (a differential drive's or a skid-steer's wheels block;
:mod:`wmrsim.control.nonholonomic`), each key with a default, the wheels'
torque limits clipping them: ``kanayama`` and ``backstepping``: ``k_x`` (1/s),
``k_y`` (1/m^2), ``k_psi`` (1/m) of Kanayama's law and ``k_v`` (1/s) of the
inner computed-torque loop; ``feedback-linearisation``: ``k_p`` (1/s^2), ``k_d``
(1/s), ``k_v`` (1/s) and ``min_speed`` (m/s); ``point-offset``: ``offset`` (m),
``k`` (1/s), ``k_v`` (1/s).

Path keys: ``line``: start [m, m], direction (rad), speed (m/s), optional
distance (m) with acceleration (m/s^2) for a trapezoidal profile; ``circle``:
centre, radius (m), rate (rad/s), phase (rad); ``figure-eight``: centre, size
(m), rate (rad/s); ``quintic``: start, end, duration (s), start_velocity,
end_velocity, start_acceleration, end_acceleration; ``waypoints``: points
(list of [x, y]), and times (s) or speed (m/s).
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    StrictBool,
    Tag,
    model_validator,
)

from wmrsim.control.controllers import Controller, body_pd, computed_torque, saturate
from wmrsim.control.inverse import FeedforwardWrench
from wmrsim.control.nonholonomic import (
    KANAYAMA_GAINS,
    LINEARISATION_GAINS,
    POINT_OFFSET_GAINS,
    Backstepping,
    FeedbackLinearisation,
    Kanayama,
    PointOffset,
)
from wmrsim.control.references import (
    Circle,
    FigureEight,
    HeadingProfile,
    Line,
    Quintic,
    Reference,
    Waypoints,
    numerical_reason,
)
from wmrsim.errors import MISSING, ConfigError, Text, WmrsimWarning
from wmrsim.io.scenario_types import (
    Angle,
    AngularRate,
    Com,
    Gain,
    Limits,
    Number,
    Numbers,
    Pair,
    Points,
    Viscous,
)
from wmrsim.physics.robot import Robot
from wmrsim.physics.skid_steer import SkidFriction


class _Block(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, defer_build=True)


class ProfileSpec(_Block):
    type: Literal["profile"]
    start: Angle
    end: Angle
    duration: Number


def _heading_kind(value: Any) -> str:
    """A heading is a rule by name, or a mapping (a profile)."""
    return "profile" if isinstance(value, dict | ProfileSpec) else "rule"


Heading = Annotated[
    Annotated[Literal["tangent", "hold"], Tag("rule")] | Annotated[ProfileSpec, Tag("profile")],
    Discriminator(_heading_kind),
]


class _ReferenceBase(_Block):
    heading: Heading = "tangent"
    hold: Angle | None = None


class LineSpec(_ReferenceBase):
    type: Literal["line"]
    start: Pair = [0.0, 0.0]
    direction: Angle = 0.0
    speed: Number = 1.0
    distance: Number | None = None
    acceleration: Number | None = None

    def path(self) -> Line:
        return Line(tuple(self.start), self.direction, self.speed, self.distance,
                    self.acceleration)


class CircleSpec(_ReferenceBase):
    type: Literal["circle"]
    centre: Pair = [0.0, 0.0]
    radius: Number = 1.0
    rate: AngularRate = 0.5
    phase: Angle = 0.0

    def path(self) -> Circle:
        return Circle(tuple(self.centre), self.radius, self.rate, self.phase)


class FigureEightSpec(_ReferenceBase):
    type: Literal["figure-eight"]
    centre: Pair = [0.0, 0.0]
    size: Number = 2.0
    rate: AngularRate = 0.3

    def path(self) -> FigureEight:
        return FigureEight(tuple(self.centre), self.size, self.rate)


class QuinticSpec(_ReferenceBase):
    type: Literal["quintic"]
    start: Pair
    end: Pair
    duration: Number
    start_velocity: Pair = [0.0, 0.0]
    end_velocity: Pair = [0.0, 0.0]
    start_acceleration: Pair = [0.0, 0.0]
    end_acceleration: Pair = [0.0, 0.0]

    def path(self) -> Quintic:
        return Quintic(tuple(self.start), tuple(self.end), self.duration,
                       tuple(self.start_velocity), tuple(self.end_velocity),
                       tuple(self.start_acceleration), tuple(self.end_acceleration))


class WaypointsSpec(_ReferenceBase):
    type: Literal["waypoints"]
    points: Points
    times: Numbers | None = None
    speed: Number | None = None

    def path(self) -> Waypoints:
        return Waypoints(np.array(self.points, dtype=float).reshape(-1, 2),
                         None if self.times is None else np.array(self.times), self.speed)


ReferenceSpec = Annotated[
    LineSpec | CircleSpec | FigureEightSpec | QuinticSpec | WaypointsSpec,
    Field(discriminator="type"),
]


class ModelSpec(_Block):
    """The controller's nominal robot; omitted keys take the simulated robot's values."""

    mass: Number | None = None
    inertia: Number | None = None
    com: Com | None = None
    viscous: Viscous = None


class ControllerSpec(_Block):
    type: Literal["computed-torque", "body-pd", "kanayama", "backstepping",
                  "feedback-linearisation", "point-offset"]
    kp: Gain = None  # computed-torque and body-pd; default 4.0 (filled in below)
    kd: Gain = None
    limits: Limits = None
    feedforward: StrictBool | None = None  # body-pd only; default true
    model: ModelSpec = ModelSpec()
    k_x: Number | None = None  # kanayama and backstepping (1/s)
    k_y: Number | None = None  # 1/m^2
    k_psi: Number | None = None  # 1/m
    k_v: Number | None = None  # 1/s, the inner loop of every wheel controller
    k_p: Number | None = None  # feedback-linearisation (1/s^2)
    k_d: Number | None = None  # 1/s
    min_speed: Number | None = None  # m/s
    offset: Number | None = None  # point-offset (m)
    k: Number | None = None  # 1/s


    @model_validator(mode="after")
    def _defaults(self) -> ControllerSpec:
        """Fill in the defaults of the type's own keys (and only those: a record read back
        names no key its type does not take)."""
        for key, value in CONTROLLER_DEFAULTS[self.type].items():
            if getattr(self, key) is None:
                self.__dict__[key] = value
        return self


#: The keys of each controller type (besides ``type`` and ``model``).
CONTROLLER_KEYS = {"computed-torque": {"kp", "kd", "limits"},
                   "body-pd": {"kp", "kd", "limits", "feedforward"},
                   "kanayama": {"k_x", "k_y", "k_psi", "k_v"},
                   "backstepping": {"k_x", "k_y", "k_psi", "k_v"},
                   "feedback-linearisation": {"k_p", "k_d", "k_v", "min_speed"},
                   "point-offset": {"offset", "k", "k_v"}}
#: The defaults of each controller type's keys.
CONTROLLER_DEFAULTS = {"computed-torque": {"kp": 4.0, "kd": 4.0},
                       "body-pd": {"kp": 4.0, "kd": 4.0},
                       "kanayama": dict(KANAYAMA_GAINS),
                       "backstepping": dict(KANAYAMA_GAINS),
                       "feedback-linearisation": dict(LINEARISATION_GAINS),
                       "point-offset": dict(POINT_OFFSET_GAINS)}
#: The controllers that drive a differential drive's or a skid-steer's wheels, by type (the
#: others ask for a wrench).
WHEEL_LAWS = {"kanayama": Kanayama, "backstepping": Backstepping,
              "feedback-linearisation": FeedbackLinearisation, "point-offset": PointOffset}
WHEEL_CONTROLLERS = tuple(WHEEL_LAWS)


def build_reference(spec: Any) -> Reference:
    """A :class:`~wmrsim.control.references.Reference` from its block.

    Errors name ``reference.KEY``.
    """
    if spec.heading == "hold" and spec.hold is None:
        raise ConfigError("reference.hold", MISSING, "the heading to hold (rad, or '90 deg') "
                          "for heading: hold")
    if spec.heading != "hold" and spec.hold is not None:
        raise ConfigError("reference.hold", spec.hold, "no hold angle: it applies only to "
                          "heading: hold")
    heading = spec.heading
    if isinstance(heading, ProfileSpec):
        try:
            heading = HeadingProfile(heading.start, heading.end, heading.duration)
        except ConfigError as error:
            raise error.under("reference.heading") from None
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            return Reference(spec.path(), heading, 0.0 if spec.hold is None else spec.hold)
    except ConfigError as error:
        raise error.under("reference") from None
    except (ValueError, ArithmeticError) as error:  # e.g. a spline through points at 1e300 m
        raise ConfigError("reference", Text(f"a {spec.type} reference its numbers cannot "
                                            f"describe ({numerical_reason(error)})"),
                          "smaller values (SI units)") from None


def nominal_robot(spec: ControllerSpec, robot: Robot) -> Robot:
    """The controller's model: ``robot`` with the ``controller.model`` block's values."""
    model = spec.model
    try:
        nominal = replace(
            robot,
            **{key: value if key != "com" else tuple(value)
               for key, value in (("mass", model.mass), ("inertia", model.inertia),
                                  ("com", model.com), ("viscous", model.viscous))
               if value is not None},
        )
    except ConfigError as error:
        raise error.under("controller.model") from None
    return nominal


def check_controller_keys(spec: ControllerSpec) -> None:
    """Refuse a key that the controller's type does not take, naming it."""
    for key in sorted(spec.model_fields_set - {"type", "model"} - CONTROLLER_KEYS[spec.type]):
        takers = [name for name, keys in CONTROLLER_KEYS.items() if key in keys]
        raise ConfigError(f"controller.{key}", getattr(spec, key), f"no {key} key for type: "
                          f"{spec.type} ({key} applies to {' and '.join(takers)})")


def build_controller(spec: ControllerSpec, robot: Robot, reference: Reference | None) -> Controller:
    """The controller of the ``controller:`` block for ``robot`` tracking ``reference`` (a
    wrench law; :func:`build_wheel_controller` builds the wheel controllers)."""
    if reference is None:
        raise ConfigError("reference", MISSING, "a reference block for the controller to track")
    if spec.type == "computed-torque" and spec.feedforward is not None:
        raise ConfigError("controller.feedforward", spec.feedforward, "no feedforward key: "
                          "computed-torque control already includes the model (body-pd only)")
    check_controller_keys(spec)
    if spec.type in WHEEL_CONTROLLERS:
        raise ConfigError("controller", spec.type, f"a wheels block with a differential or "
                          f"skid-steer layout: {spec.type} sets the wheel torques of a robot "
                          "that cannot move sideways at will")
    nominal = nominal_robot(spec, robot)
    try:
        if spec.type == "computed-torque":
            law = computed_torque(nominal, reference, spec.kp, spec.kd)
        else:
            wanted = True if spec.feedforward is None else spec.feedforward
            feedforward = FeedforwardWrench(nominal, reference) if wanted else None
            law = body_pd(reference, spec.kp, spec.kd, feedforward)
        return law if spec.limits is None else saturate(law, spec.limits)
    except ConfigError as error:
        raise error.under("controller") from None


#: ``k_v dt`` beyond which the explicit schemes cannot follow the inner loop (Euler's bound;
#: rk4's is 2.785).
INNER_LOOP_STEP = 2.0


def build_wheel_controller(spec: ControllerSpec, robot: Robot, layout: Any,
                           reference: Reference | None, duration: float,
                           friction: SkidFriction | None = None,
                           dt: float | None = None) -> Any:
    """The wheel-torque controller of a wheel controller's block (:data:`WHEEL_LAWS`) for the
    differential or skid-steer ``layout`` (with its tyres, ``friction``), its reference
    checked feasible over the run's ``duration`` (s); an inner loop too fast for the run's
    step ``dt`` (s) is warned about."""
    if reference is None:
        raise ConfigError("reference", MISSING, "a reference block for the controller to track")
    check_controller_keys(spec)
    gains = {key: getattr(spec, key) for key in CONTROLLER_KEYS[spec.type]
             if getattr(spec, key) is not None}
    nominal = nominal_robot(spec, robot)
    try:
        controller = WHEEL_LAWS[spec.type](nominal, layout, reference, friction=friction,
                                           **gains)
        controller.check(duration)
    except ConfigError as error:
        if error.path == "reference":
            raise
        if error.path == "layout":
            raise error.under("wheels") from None
        if error.path in ("mass", "inertia", "com", "viscous"):  # the controller's robot
            given = getattr(spec.model, error.path) is not None
            raise error.under("controller.model" if given else "robot") from None
        raise error.under("controller") from None
    if dt is not None and controller.k_v * dt > INNER_LOOP_STEP:
        warnings.warn(f"controller.k_v x dt = {controller.k_v:g} /s x {dt:g} s = "
                      f"{controller.k_v * dt:.3g}: the explicit schemes cannot follow an inner "
                      f"loop that fast (stable up to 2 with euler, 2.785 with rk4) and the "
                      "torques chatter or blow up; a smaller k_v or dt", WmrsimWarning,
                      stacklevel=2)
    return controller
