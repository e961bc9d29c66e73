"""N robots under one learning task, stepped together: the engine under :mod:`wmrsim.gym`.

A :class:`Fleet` holds N copies of a wheeled robot (or of a free body), each
with its own randomised parameters, state, target and episode count, and moves
them all through one control period in one compiled call,
:func:`wmrsim.gym.kernel.step_blocks`: the robots stay in the blocks of the
SIMD batch kernel that :func:`wmrsim.simulate_batch` runs
(:mod:`wmrsim.sim.kernels`), stepped by its rk4 block stepper, and their
observations, rewards and episode ends are written in the same pass. A
skid-steer's tyres, and a fleet of fewer than :data:`SCALAR_BELOW` robots (a
block computes all its 128 lanes), are integrated by the per-robot batch
kernel first and observed there. The
single environment is a fleet of one; the vector environment a fleet of N.
No Gymnasium here: a fleet is plain NumPy and numba.

The model of each layout (SPEC, "Wheels"):

- ``"free"``: the rigid body, the action its wrench ``(F_x, F_y, M_z)`` over
  :data:`FREE_LIMITS`;
- ``"omni-3"``, ``"mecanum-4"`` (or a holonomic :class:`WheelLayout`): the body
  with its wheels' spin inertia, ``tau = H^T tau_w``;
- ``"differential"``: the reduced no-slip model (``v = 0``), ``D^-1`` replaced
  by ``S (S^T D S)^-1 S^T``
  (:func:`~wmrsim.physics.differential.constrained_inverse`);
- ``"skid-steer-4"``: the body with the tyres' friction
  (:func:`~wmrsim.physics.equations.tyre_wrench`), loads from the centre of mass.

Every random number of an episode is a pure function of the robot's seed, the
episode's number and the quantity (:func:`episode_uniforms`), so robot ``i`` of
a fleet seeded ``s`` lives exactly the episodes of a fleet of one seeded
``s + i`` (Gymnasium's ``SyncVectorEnv`` convention), whatever N and whenever
the others reset.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.control.nonholonomic import check_feasible
from wmrsim.control.references import Circle, FigureEight, Reference
from wmrsim.errors import ConfigError, Text
from wmrsim.gym import kernel as task_kernel
from wmrsim.physics import equations
from wmrsim.physics.differential import check_differential_layout
from wmrsim.physics.drivetrain import drive_inertia
from wmrsim.physics.dynamics import parameter_rows
from wmrsim.physics.kinematics import inertial_to_body
from wmrsim.physics.robot import Robot, check_mass_matrix
from wmrsim.physics.skid_steer import (
    SkidFriction,
    check_skid_steer_layout,
    corner_loads,
    tyre_coefficients,
)
from wmrsim.physics.wheels import PRESETS, WheelLayout, preset
from wmrsim.sim import kernels
from wmrsim.sim.inputs import CONSTANT
from wmrsim.sim.integrators import SCHEME_CODES
from wmrsim.sim.stepping import TimeGrid, check_memory
from wmrsim.validation import finite_number, ndim, nonnegative_number, positive_number

#: The models a fleet runs, by layout.
FREE, HOLONOMIC, DIFFERENTIAL, SKID = "free", "holonomic", "differential", "skid-steer"
#: The tasks.
TASKS = ("reach", "track")
#: The robot of a fleet given none: 10 kg, 0.3 kg m^2, centre of mass 5 cm ahead of B.
DEFAULT_ROBOT = Robot(mass=10.0, inertia=0.3, com=(0.05, 0.0), footprint=(0.5, 0.4),
                      viscous=(0.5, 0.5, 0.1))
#: Each preset's wheel torque limit (N m) and spin inertia (kg m^2) when a fleet builds it.
PRESET_DRIVES = {"differential": (2.0, 0.002), "skid-steer-4": (2.0, 0.002),
                 "omni-3": (1.0, 0.0005), "mecanum-4": (1.0, 0.0005)}
#: The free body's wrench limits (N, N, N m): its action times these is its wrench.
FREE_LIMITS = (20.0, 20.0, 2.0)
#: The references a fleet knows by name (tangent heading).
REFERENCES = {"figure-eight": lambda: Reference(FigureEight(size=2.0, rate=0.4)),
              "circle": lambda: Reference(Circle(radius=1.0, rate=0.5))}
#: What ``randomize`` may vary, each uniformly over ``[low, high]``, with its unit.
RANDOMIZE = {"mass": "kg", "inertia": "kg m^2", "com_x": "m", "com_y": "m",
             "viscous": "a factor on the robot's viscous coefficients (-)",
             "mu": "the tyres' friction coefficient (-), skid-steer only"}
#: Fleets smaller than this integrate robot by robot (simulate_batch's per-robot kernel):
#: a block of the SIMD kernel computes all its 128 lanes, whatever the fleet's size.
SCALAR_BELOW = 16
#: The most robots of one fleet, and the longest episode in control steps.
MAX_ROBOTS = 1 << 24
MAX_EPISODE_STEPS = 10_000_000
#: The largest goal distance, start error, lost distance and reference position (m): ten
#: times below the divergence limit of the positions.
MAX_DISTANCE = 1e5
#: The largest reward weight, bonus or penalty.
MAX_WEIGHT = 1e6
#: Random numbers an episode draws: the six of RANDOMIZE, then four for its start and target.
N_DRAWS = 10
_TASK_DRAWS = len(RANDOMIZE)
#: Bytes a fleet keeps per robot (states, parameters, buffers), for the memory check.
BYTES_PER_ROBOT = 200 * 8
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def _mix(z: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser (Steele, Lea and Flood 2014) on uint64 arrays: a bijection
    whose output bits each depend on every input bit."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def episode_uniforms(seeds: ArrayLike, episodes: ArrayLike, count: int) -> np.ndarray:
    """Uniform numbers in (0, 1), shape (len(seeds), count): draw ``j`` of episode
    ``episodes[i]`` of the robot seeded ``seeds[i]``, a pure function of the three
    (counter-based, as Philox is: no generator state, so no order of draws)."""
    seeds = np.asarray(seeds, dtype=np.uint64)
    episodes = np.asarray(episodes, dtype=np.uint64)
    with np.errstate(over="ignore"):
        key = _mix(_mix(seeds * _GOLDEN + _GOLDEN) ^ (episodes * _GOLDEN))
        z = _mix(key[:, None] + np.arange(1, count + 1, dtype=np.uint64) * _GOLDEN)
    return ((z >> np.uint64(11)).astype(float) + 0.5) * 2.0**-53


def fleet_parameters(kind: str, mass: np.ndarray, inertia: np.ndarray, com: np.ndarray,
                     viscous: np.ndarray, drive: np.ndarray) -> np.ndarray:
    """The kernels' parameter rows (N, 15) of N robots of one model, from arrays: mass (kg),
    inertia (kg m^2), com (N, 2; m), viscous (N, 3; SI) and the drive train's ``H^T diag(J)
    H`` (3 x 3), the reduced model's ``S (S^T D S)^-1 S^T`` in the place of ``D^-1`` for a
    differential drive."""
    rows = equations.mass_matrix_rows(mass, inertia, com[:, 0], com[:, 1])
    d = np.moveaxis(np.array(rows, dtype=float), -1, 0) + drive
    if kind == DIFFERENTIAL:  # (u, r) only: rows and columns 0 and 2
        inverse = np.zeros_like(d)
        inverse[:, ::2, ::2] = np.linalg.inv(d[:, ::2, ::2])
    else:
        inverse = np.linalg.inv(d)
    return parameter_rows(mass, com, viscous, inverse)


def _range(path: str, value: Any, unit: str) -> tuple[float, float]:
    """``value`` as ``(low, high)``: two finite numbers (``unit``), low <= high; errors name
    ``path``."""
    expected = f"[low, high]: two finite numbers, low <= high ({unit})"
    if isinstance(value, str | bytes | Mapping) or ndim(value) != 1 or len(value) != 2:
        raise ConfigError(path, value, expected)
    low, high = (finite_number(path, number, expected) for number in value)
    if low > high:
        raise ConfigError(path, [low, high], expected)
    return low, high


@dataclass(frozen=True)
class FleetConfig:
    """What every robot of a fleet shares: the model, the task and its settings.

    Parameters
    ----------
    layout : str or WheelLayout
        ``"free"`` (the body, driven by its wrench), a preset (``"differential"``,
        ``"skid-steer-4"``, ``"omni-3"``, ``"mecanum-4"``, built with
        :data:`PRESET_DRIVES`) or a layout whose wheels all have torque limits.
    task : {"reach", "track"}
        Drive to a goal pose, or follow ``reference``.
    robot : Robot
        The nominal body (no Coulomb friction): mass, inertia, centre of mass, viscous friction.
    randomize : mapping
        Per-episode ranges ``{key: [low, high]}`` of :data:`RANDOMIZE`, uniform; a key left
        out keeps the robot's value.
    control_period : float
        s: the action is held for this long, one environment step.
    substeps : int
        rk4 steps per control period (``dt = control_period / substeps``).
    time_limit : float
        s: an episode is truncated after this long.
    goal_distance : (float, float)
        m: a reach goal lies this far from the start, in a direction drawn uniformly.
    tolerance : (float, float)
        A goal is reached within this distance (m) and heading error (rad; pi: any heading).
    reference : Reference or str
        The track task's reference (:data:`REFERENCES` by name); a differential or
        skid-steer robot needs a feasible one (tangent heading).
    start_window : float
        s: a track episode starts at a time drawn uniformly in ``[0, start_window)``
        along the reference (on the control period's grid).
    start_error : (float, float)
        The track start's offset from the reference: up to this far along each axis (m)
        and in heading (rad), uniform.
    heading_weight, effort_weight, reach_bonus, divergence_penalty, lost_distance
        The reward's ``w_h`` (m), ``w_a`` (-), bonus, penalty and ``d_lost`` (m)
        (:mod:`wmrsim.gym.kernel`).
    friction : SkidFriction, optional
        The tyres of a skid-steer.
    """

    layout: str | WheelLayout = "differential"
    task: str = "reach"
    robot: Robot = DEFAULT_ROBOT
    randomize: Mapping[str, Any] = field(default_factory=dict)
    control_period: float = 0.01
    substeps: int = 10
    time_limit: float = 10.0
    goal_distance: tuple[float, float] = (0.5, 2.0)
    tolerance: tuple[float, float] = (0.1, 0.5)
    reference: Reference | str = "figure-eight"
    start_window: float = 10.0
    start_error: tuple[float, float] = (0.2, 0.3)
    heading_weight: float = 0.5
    effort_weight: float = 0.1
    reach_bonus: float = 1.0
    divergence_penalty: float = 10.0
    lost_distance: float = 1.0
    friction: SkidFriction | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.task, str) or self.task not in TASKS:
            raise ConfigError("task", self.task, "'reach' (a goal pose) or 'track' (a reference)")
        if not isinstance(self.robot, Robot):
            raise ConfigError("robot", type(self.robot).__name__, "a wmrsim.Robot")
        if self.robot.has_coulomb:
            raise ConfigError("robot.coulomb", list(self.robot.coulomb), "no Coulomb friction "
                              "(the batch kernels hold viscous friction only)")
        for key, unit, low, high in (("control_period", "s", 1e-5, 10.0),
                                     ("time_limit", "s", 0.0, math.inf),
                                     ("start_window", "s", 0.0, math.inf),
                                     ("lost_distance", "m", 1e-6, MAX_DISTANCE)):
            value = positive_number(key, getattr(self, key), unit)
            if not low <= value <= high:
                raise ConfigError(key, value, f"a number from {low:g} to {high:g} {unit}")
            object.__setattr__(self, key, value)
        for key in ("heading_weight", "effort_weight", "reach_bonus", "divergence_penalty"):
            value = nonnegative_number(key, getattr(self, key), "-")
            if value > MAX_WEIGHT:
                raise ConfigError(key, value, f"a weight from 0 to {MAX_WEIGHT:g}")
            object.__setattr__(self, key, value)
        substeps = self.substeps
        if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer) \
                or not 1 <= substeps <= 10_000:
            raise ConfigError("substeps", substeps, "a whole number of rk4 steps from 1 to "
                              "10000 per control period")
        object.__setattr__(self, "substeps", int(substeps))
        for key in ("time_limit", "start_window"):
            if getattr(self, key) / self.control_period > MAX_EPISODE_STEPS:
                raise ConfigError(key, getattr(self, key), f"at most {MAX_EPISODE_STEPS:,} "
                                  f"control periods of {self.control_period:g} s")
        low, high = _range("goal_distance", self.goal_distance, "m")  # reuses the checks
        if not 0 < low <= high <= MAX_DISTANCE:
            raise ConfigError("goal_distance", [low, high],
                              f"[low, high] in m, 0 < low <= high <= {MAX_DISTANCE:g}")
        object.__setattr__(self, "goal_distance", (low, high))
        for key, units in (("tolerance", ("m", "rad")), ("start_error", ("m", "rad"))):
            value = getattr(self, key)
            expected = (f"two numbers >= 0: a distance up to {MAX_DISTANCE:g} {units[0]} and "
                        f"an angle up to pi {units[1]}")
            if isinstance(value, str | bytes | Mapping) or ndim(value) != 1 or len(value) != 2:
                raise ConfigError(key, value, expected)
            pair = tuple(nonnegative_number(key, number, expected) for number in value)
            if pair[0] > MAX_DISTANCE or pair[1] > math.pi:
                raise ConfigError(key, list(pair), expected)
            object.__setattr__(self, key, pair)
        if self.tolerance[0] <= 0:
            raise ConfigError("tolerance", list(self.tolerance), "a distance > 0 (m) and an "
                              "angle >= 0 (rad)")
        farthest = math.hypot(self.start_error[0], self.start_error[0])
        if self.task == "track" and self.lost_distance <= farthest:
            raise ConfigError("lost_distance", self.lost_distance, f"more than the farthest "
                              f"start, {farthest:.4g} m from the reference (start_error "
                              f"{self.start_error[0]:g} m along each axis): an episode could "
                              "start lost; raise lost_distance or lower start_error")
        if self.friction is not None and not isinstance(self.friction, SkidFriction):
            raise ConfigError("friction", type(self.friction).__name__,
                              "a wmrsim.physics.skid_steer.SkidFriction or None")
        if not isinstance(self.randomize, Mapping):
            raise ConfigError("randomize", self.randomize, f"a mapping of ranges: keys among "
                              f"{', '.join(RANDOMIZE)}")
        ranges = {}
        for key, value in self.randomize.items():
            if key not in RANDOMIZE:
                raise ConfigError(f"randomize.{key}", value,
                                  f"keys among {', '.join(RANDOMIZE)}")
            ranges[key] = _range(f"randomize.{key}", value, RANDOMIZE[key])
        for key in ("mass", "inertia"):
            if key in ranges and ranges[key][0] <= 0:
                raise ConfigError(f"randomize.{key}", list(ranges[key]),
                                  f"[low, high] with 0 < low ({RANDOMIZE[key]})")
        for key in ("viscous", "mu"):
            if key in ranges and ranges[key][0] < 0:
                raise ConfigError(f"randomize.{key}", list(ranges[key]),
                                  f"[low, high] with 0 <= low ({RANDOMIZE[key]})")
        object.__setattr__(self, "randomize", ranges)

    @property
    def dt(self) -> float:
        """The rk4 step, s."""
        return self.control_period / self.substeps

    @property
    def max_steps(self) -> int:
        """The time limit in control periods: the first step at or after it."""
        return max(1, math.ceil(self.time_limit / self.control_period * (1.0 - 1e-12)))


def _layout_of(config: FleetConfig) -> tuple[str, WheelLayout | None]:
    """The fleet's model and its wheels (None for the free body), checked."""
    layout = config.layout
    if isinstance(layout, str):
        if layout == FREE:
            return FREE, None
        if layout not in PRESETS:
            raise ConfigError("layout", layout, f"'free' or a preset: {', '.join(PRESETS)}, "
                              "or a wmrsim WheelLayout")
        limit, inertia = PRESET_DRIVES[layout]
        layout = preset(layout, torque_limit=limit, wheel_inertia=inertia)
    if not isinstance(layout, WheelLayout):
        raise ConfigError("layout", type(layout).__name__, "'free', a preset name or a "
                          "wmrsim WheelLayout")
    if not np.all(np.isfinite(layout.torque_limits)):
        raise ConfigError("layout", layout.name, "wheels that all have a torque_limit (N m): "
                          "the action is each torque over its limit")
    for kind, check in ((DIFFERENTIAL, check_differential_layout),
                        (SKID, check_skid_steer_layout)):
        try:
            return kind, check(layout)
        except ConfigError:
            pass
    if layout.rank < 3:
        raise ConfigError("layout", layout.name, "a differential, a skid-steer or a holonomic "
                          "layout (H of rank 3: omni, mecanum)")
    return HOLONOMIC, layout


def reference_table(reference: Reference, rows: int, period: float, nonholonomic: bool
                    ) -> np.ndarray:
    """The reference every ``period`` s from 0: rows of ``(x, y, psi, u, v, r, cos psi,
    sin psi)``, the pose (m, m, rad) and the body velocity in its own axes (m/s, m/s,
    rad/s); a reference that
    moves sideways to its heading is refused for a ``nonholonomic`` robot, naming the first
    time."""
    times = np.arange(rows) * period
    eta, eta_dot, _ = reference.checked_sample(times)
    body = inertial_to_body(eta[:, 2], eta_dot)
    speeds = np.array(task_kernel.STATE_LIMITS[3:]) / 2
    far = np.flatnonzero((np.abs(eta[:, :2]) > MAX_DISTANCE).any(axis=1)
                         | (np.abs(body) > speeds).any(axis=1))
    if far.size:
        i = int(far[0])
        raise ConfigError("reference", Text(f"a reference at ({eta[i, 0]:.3g}, {eta[i, 1]:.3g}) "
                                            f"m moving at (u, v, r) = ({body[i, 0]:.3g}, "
                                            f"{body[i, 1]:.3g}, {body[i, 2]:.3g}) at t = "
                                            f"{times[i]:g} s"),
                          f"a reference within {MAX_DISTANCE:g} m of the origin, moving at up "
                          f"to {speeds[0]:g} m/s and {speeds[2]:g} rad/s (half the limits "
                          "beyond which a robot has diverged)")
    if nonholonomic:
        check_feasible(reference, times, eta, eta_dot)
    return np.column_stack([eta, body, np.cos(eta[:, 2]), np.sin(eta[:, 2])])


def actions_of(actions: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    """``actions`` as a native float array of ``shape`` (float32 stays float32), or an error
    naming ``action`` (with the index of a NaN or infinite entry)."""
    if type(actions) is np.ndarray and actions.shape == shape \
            and actions.dtype in (np.float32, np.float64) and actions.dtype.isnative \
            and np.isfinite(actions).all():
        return actions  # the common case, checked in a few microseconds
    if ndim(actions) < 0:
        raise ConfigError("action", actions, what)
    array = np.asarray(actions)
    if array.shape != shape or array.dtype.kind not in "fiu":
        raise ConfigError("action", Text(f"an array of shape {array.shape} ({array.dtype})"),
                          what)
    if array.dtype not in (np.float32, np.float64) or not array.dtype.isnative:
        array = array.astype(np.float64)
    bad = np.argwhere(~np.isfinite(array))
    if bad.size:
        where = bad[0]
        raise ConfigError(f"action[{', '.join(map(str, where))}]", float(array[tuple(where)]),
                          "finite numbers in [-1, 1] (NaN and infinity are no torque)")
    return array


class Fleet:
    """N robots under one :class:`FleetConfig`, stepped together.

    After :meth:`reset` or :meth:`step`, the arrays ``obs`` (N, 10; float32),
    ``reward`` (N,), ``terminated``, ``truncated``, ``reached`` and ``diverged``
    (N,; bool) hold the outcome, overwritten by the next call; ``state`` is the
    robots' ``(x, y, psi, u, v, r)`` (6, N) and ``steps`` their control steps.

    Parameters
    ----------
    config : FleetConfig
    n : int
        Robots, 1 to :data:`MAX_ROBOTS`.
    """

    def __init__(self, config: FleetConfig, n: int) -> None:
        if not isinstance(config, FleetConfig):
            raise ConfigError("config", type(config).__name__, "a FleetConfig")
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 1 <= n <= MAX_ROBOTS:
            raise ConfigError("num_envs", n, f"a whole number of environments from 1 to "
                              f"{MAX_ROBOTS:,}")
        n = int(n)
        check_memory(n * BYTES_PER_ROBOT, "num_envs", f"{n:,} environments",
                     "fewer environments")
        self.config, self.n = config, n
        self.kind, self.layout = _layout_of(config)
        robot = config.robot
        if self.kind == FREE:
            self.allocation = np.diag(FREE_LIMITS)          # action -> wrench, (3, 3)
            self.drive = np.zeros((3, 3))
        else:
            # tau = H^T tau_w with tau_w = a * limits: wrench = a @ (diag(limits) H)
            self.allocation = self.layout.torque_limits[:, None] * self.layout.spin_matrix
            self.drive = drive_inertia(self.layout)
        if config.friction is not None and self.kind != SKID:
            raise ConfigError("friction", config.friction, "no tyre friction: only a "
                              "skid-steer's tyres have it (layout skid-steer-4)")
        if "mu" in config.randomize and self.kind != SKID:
            raise ConfigError("randomize.mu", list(config.randomize["mu"]),
                              "no mu range: only a skid-steer has tyre friction")
        self.friction = config.friction or SkidFriction()
        self.n_actions = self.allocation.shape[0]
        self._nominal = {"mass": robot.mass, "inertia": robot.inertia, "com_x": robot.x_bc,
                         "com_y": robot.y_bc, "viscous": 1.0, "mu": self.friction.mu}
        self._check_extremes()
        self.table = np.zeros((1, 8))
        self._start_steps = 1
        if config.task == "track":
            reference = config.reference
            if isinstance(reference, str):
                if reference not in REFERENCES:
                    raise ConfigError("reference", reference,
                                      f"one of {', '.join(REFERENCES)} or a wmrsim Reference")
                reference = REFERENCES[reference]()
            if not isinstance(reference, Reference):
                raise ConfigError("reference", type(reference).__name__,
                                  "a wmrsim Reference or a name among "
                                  f"{', '.join(REFERENCES)}")
            self.reference = reference
            self._start_steps = max(1, round(config.start_window / config.control_period))
            rows = self._start_steps + config.max_steps + 1
            check_memory(rows * 32 * 8.0, "time_limit", f"a reference table of {rows:,} rows",
                         "a shorter time_limit or start_window")
            self.table = reference_table(reference, rows, config.control_period,
                                         self.kind in (DIFFERENTIAL, SKID))
        self.grid = TimeGrid.build(config.control_period, config.dt, None)
        self._grid_args = (*kernels.kernel_grid(self.grid), self.grid.stride)
        self._limits = np.array(task_kernel.STATE_LIMITS)
        self._weights = np.array([config.heading_weight, config.effort_weight,
                                  config.reach_bonus, config.divergence_penalty,
                                  config.lost_distance, config.control_period])
        self._tolerance = np.array([config.tolerance[0], math.cos(config.tolerance[1])])
        self._task = task_kernel.REACH if config.task == "reach" else task_kernel.TRACK
        self.seeds = np.zeros(n, dtype=np.uint64)
        self.episodes = np.zeros(n, dtype=np.uint64)
        self.mass = np.full(n, robot.mass)
        self.inertia = np.full(n, robot.inertia)
        self.com = np.tile(np.asarray(robot.com, dtype=float), (n, 1))
        self.viscous = np.tile(np.asarray(robot.viscous, dtype=float), (n, 1))
        self.mu = np.full(n, self.friction.mu)
        self.params = fleet_parameters(self.kind, self.mass, self.inertia, self.com,
                                       self.viscous, self.drive)
        self.tyres = self._tyres(self.mass, self.com, self.mu) if self.kind == SKID else None
        b = kernels.BLOCK
        #: The robots in the SIMD kernel's blocks (n_blocks, BLOCK_ROWS * BLOCK): state,
        #: cos psi, sin psi, flag, parameters, wrench (:mod:`wmrsim.gym.kernel`).
        self.blocks = np.zeros(((n + b - 1) // b, kernels.BLOCK_ROWS * b))
        self._write(np.arange(n), kernels.BLOCK_PARAMS, self.params)
        self._write(np.arange(n), kernels.BLOCK_COS, np.ones((n, 1)))
        self.steps = np.zeros(n, dtype=np.int64)
        self.goal = np.zeros((n, 5))  # x, y, psi, cos psi, sin psi
        self.offset = np.zeros(n, dtype=np.int64)
        self.potential = np.zeros(n)
        self.effort = np.zeros(n)
        self.obs = np.zeros((n, task_kernel.OBSERVATION_SIZE), dtype=np.float32)
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.reached = np.zeros(n, dtype=bool)
        self.diverged = np.zeros(n, dtype=bool)
        self._wrench = np.zeros((n, 3))
        self._cancel = np.zeros(1, dtype=np.int64)
        self._h = self.grid.dt
        #: Integrated by the per-robot kernel (then observed in the blocks): a skid-steer's
        #: tyres, and a fleet smaller than SCALAR_BELOW (a block's 128 lanes cost more)
        self.per_robot = self.kind == SKID or n < SCALAR_BELOW
        self._outside = (np.zeros((n, 6)), np.ones(n, dtype=bool)) if self.per_robot \
            else (np.zeros((0, 6)), np.zeros(0, dtype=bool))
        self._scalar_args = self._scalar_buffers() if self.per_robot else None

    # ---- the blocks -----------------------------------------------------------------------

    @property
    def _rows(self) -> np.ndarray:
        """``blocks`` as (n_blocks, BLOCK_ROWS, BLOCK): a view, made anew so that a copied
        fleet's points at its own blocks."""
        return self.blocks.reshape(len(self.blocks), kernels.BLOCK_ROWS, kernels.BLOCK)

    def _write(self, index: np.ndarray, row: int, values: np.ndarray) -> None:
        """Rows ``row, row + 1, ...`` of the robots ``index`` from ``values`` (len(index), k)."""
        b = kernels.BLOCK
        rows = row + np.arange(values.shape[1])
        self._rows[(index // b)[:, None], rows[None, :], (index % b)[:, None]] = values

    def _read(self, row: int, count: int) -> np.ndarray:
        """Rows ``row`` to ``row + count - 1`` of every robot, (count, N)."""
        rows = self._rows[:, row:row + count, :]
        return np.moveaxis(rows, 1, 0).reshape(count, -1)[:, :self.n]

    @property
    def state(self) -> np.ndarray:
        """The robots' ``(x, y, psi, u, v, r)`` (6, N; m, m, rad, m/s, m/s, rad/s), a copy."""
        return self._read(0, 6)

    # ---- episodes -------------------------------------------------------------------------

    def _check_extremes(self) -> None:
        """Build the robots at every corner of the randomised ranges (the nominal robot
        when nothing is randomised): one that cannot be (a mass matrix that cannot be
        inverted in floating point, a wheel that lifts off) is refused before any episode,
        naming the range or the robot."""
        ranges = self.config.randomize
        keys = ("mass", "inertia", "com_x", "com_y", "mu")
        levels = [ranges.get(key, (self._nominal[key],)) for key in keys]
        corners = np.array(np.meshgrid(*levels, indexing="ij")).reshape(len(keys), -1)
        mass, inertia, com_x, com_y, mu = corners
        varied = [f"randomize.{key}" for key in keys if key in ranges]
        where = " and ".join(varied) if varied else "robot"
        try:
            for m, i_cz, x_bc, y_bc in zip(mass, inertia, com_x, com_y, strict=True):
                check_mass_matrix(float(m), float(i_cz), float(x_bc), float(y_bc))
            with np.errstate(all="ignore"):
                rows = fleet_parameters(self.kind, mass, inertia, np.column_stack([com_x, com_y]),
                                        np.zeros((mass.size, 3)), self.drive)
            if not np.isfinite(rows).all():
                raise np.linalg.LinAlgError
            if self.kind == SKID:
                if np.any(corner_loads(mass, np.column_stack([com_x, com_y]),
                                       self._positions()) <= 0):
                    raise ConfigError("com", [float(com_x.max()), float(com_y.max())],
                                      "a centre of mass inside the wheel rectangle (a wheel "
                                      "would lift off)")
                for value in mu:
                    SkidFriction(float(value), self.friction.rolling, self.friction.smoothing)
        except np.linalg.LinAlgError:
            raise ConfigError(where, [list(ranges[k]) for k in keys if k in ranges] or
                              self.config.robot.mass,
                              "a robot whose mass matrix, with the wheels' spin inertia, can "
                              "be inverted in floating point (SI values of a robot's size)"
                              ) from None
        except ConfigError as error:
            raise ConfigError(where, [list(ranges[k]) for k in keys if k in ranges]
                              or error.value, f"values the robot accepts ({error})") from None

    def _positions(self) -> np.ndarray:
        return np.array([wheel.position for wheel in self.layout.wheels])

    def _tyres(self, mass: np.ndarray, com: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """:func:`~wmrsim.physics.equations.tyre_wrench`'s rows (len(mass), 17) of robots
        with these masses (kg), centres of mass (m) and tyre friction coefficients."""
        positions = self._positions()
        loads = corner_loads(mass, com, positions)
        friction = SkidFriction(1.0, self.friction.rolling, self.friction.smoothing)
        k_long, k_lat = tyre_coefficients(loads, friction)
        rows = np.zeros((mass.size, 1 + 4 * equations.TYRE_SLOTS))
        rows[:, 0] = 1.0 / self.friction.smoothing
        for w, (x_w, y_w) in enumerate(positions):
            rows[:, 1 + 4 * w:5 + 4 * w] = np.column_stack([
                np.full(mass.size, x_w), np.full(mass.size, y_w), k_long[:, w],
                mu * k_lat[:, w]])
        return rows

    def seed(self, seeds: ArrayLike, index: ArrayLike | None = None) -> None:
        """Give the robots ``index`` (default all) the seeds ``seeds`` (whole numbers in
        [0, 2^64), one each) and start their episodes from the first again."""
        index = np.arange(self.n) if index is None else np.asarray(index, dtype=np.int64)
        array = np.asarray(seeds)
        if array.shape != index.shape or array.dtype.kind not in "iu" \
                or (array.dtype.kind == "i" and np.any(array < 0)):
            raise ConfigError("seed", seeds, f"{index.size} whole numbers >= 0, one per "
                              "environment")
        self.seeds[index] = array.astype(np.uint64)
        self.episodes[index] = 0

    def reset(self, index: ArrayLike | None = None) -> None:
        """Start a new episode for the robots ``index`` (default all): draw their
        parameters, start and target; their observations go to ``obs`` and their
        ``reward``, ``terminated``, ... are cleared."""
        index = np.arange(self.n) if index is None else np.asarray(index, dtype=np.int64)
        if index.size == 0:
            return
        draws = episode_uniforms(self.seeds[index], self.episodes[index], N_DRAWS)
        self.episodes[index] += np.uint64(1)
        ranges = self.config.randomize
        values = {}
        for slot, key in enumerate(RANDOMIZE):
            if key in ranges:
                low, high = ranges[key]
                values[key] = low + (high - low) * draws[:, slot]
            else:
                values[key] = np.full(index.size, self._nominal[key])
        robot = self.config.robot
        com = np.column_stack([values["com_x"], values["com_y"]])
        viscous = values["viscous"][:, None] * np.asarray(robot.viscous)
        with np.errstate(all="ignore"):  # the corners were checked: the inside is finite
            params = fleet_parameters(self.kind, values["mass"], values["inertia"], com,
                                      viscous, self.drive)
        self.mass[index], self.inertia[index] = values["mass"], values["inertia"]
        self.com[index], self.viscous[index], self.mu[index] = com, viscous, values["mu"]
        self.params[index] = params
        self._write(index, kernels.BLOCK_PARAMS, params)
        if self.tyres is not None:
            self.tyres[index] = self._tyres(values["mass"], com, values["mu"])
        task = draws[:, _TASK_DRAWS:]
        start = np.zeros((index.size, 6))
        if self._task == task_kernel.REACH:
            start[:, 2] = np.pi * (2.0 * task[:, 0] - 1.0)
            low, high = self.config.goal_distance
            distance = low + (high - low) * task[:, 1]
            bearing = 2.0 * np.pi * task[:, 2]
            heading = np.pi * (2.0 * task[:, 3] - 1.0)
            self.goal[index] = np.column_stack([distance * np.cos(bearing),
                                                distance * np.sin(bearing), heading,
                                                np.cos(heading), np.sin(heading)])
        else:
            offset = np.minimum((task[:, 0] * self._start_steps).astype(np.int64),
                                self._start_steps - 1)
            self.offset[index] = offset
            along, turn = self.config.start_error
            start[:, :] = self.table[offset, :6]
            start[:, 0] += along * (2.0 * task[:, 1] - 1.0)
            start[:, 1] += along * (2.0 * task[:, 2] - 1.0)
            start[:, 2] += turn * (2.0 * task[:, 3] - 1.0)
        if self.kind == DIFFERENTIAL:
            start[:, 4] = 0.0  # no sideways speed: the constraint holds from the start
        self._write(index, 0, np.column_stack([start, np.cos(start[:, 2]),
                                               np.sin(start[:, 2])]))
        self.steps[index] = 0
        for array in (self.reward, self.terminated, self.truncated, self.reached,
                      self.diverged):
            array[index] = 0
        threads = kernels.thread_count(index.size * task_kernel.OBSERVE_SECONDS, index.size)
        kernels.run_threaded(task_kernel.observe, task_kernel.observe_serial, threads,
                             self.blocks, index, self._task, self.steps, self.goal, self.table,
                             self.offset, self._weights, self.obs, self.potential)

    # ---- steps ----------------------------------------------------------------------------

    def step(self, actions: ArrayLike) -> None:
        """Hold ``actions`` (N, n_actions; each in [-1, 1], clipped there: the wheel torques
        over their limits, or the free body's wrench over :data:`FREE_LIMITS`) for one
        control period; the outcome goes to ``obs``, ``reward``, ..."""
        actions = actions_of(actions, (self.n, self.n_actions),
                             f"numbers of shape {(self.n, self.n_actions)}: {self.n_actions} "
                             "per environment, each in [-1, 1]")
        n = self.n
        kernels.run_threaded(task_kernel.prepare, task_kernel.prepare_serial,
                             kernels.thread_count(n * task_kernel.PREPARE_SECONDS, n),
                             actions, self.allocation, self._wrench, self.effort)
        final, fine = self._outside
        if self.per_robot:
            self._scalar()
        # threads that follow the work (one: the serial copy, no thread pool for a single
        # environment or a small fleet; kernels.run_threaded)
        threads = task_kernel.threads_for(n, 0 if self.per_robot else self.config.substeps)
        kernels.run_threaded(
            task_kernel.step_blocks, task_kernel.step_blocks_serial, threads, self.blocks, n,
            self._wrench, self.effort, self.config.substeps, self._h, self.per_robot, final,
            fine, self._task, self._limits, self.steps, self.goal, self.table, self.offset,
            self.potential, self._weights, self._tolerance, self.config.max_steps, self.obs,
            self.reward, self.terminated, self.truncated, self.reached, self.diverged)

    def _scalar(self) -> None:
        """The per-robot batch kernel (with a skid-steer's tyres): ``_outside``'s states."""
        (params, zeros, kinds, times, counts, values, tyres, x0, channels, states, drive,
         work, final, low, high, bad_steps, bad_indices) = self._scalar_args
        values[:, 0, :] = self._wrench
        if self.n <= kernels.BLOCK:  # one block: its state rows, without gathering
            np.copyto(x0, self._rows[0, :6, :self.n].T)
        else:
            np.copyto(x0, self.state.T)
        kernels.integrate_batch(
            SCHEME_CODES["rk4"], False, params, zeros, zeros, zeros, kinds, times, counts,
            values, tyres, None, False, x0, *self._grid_args, False, channels, states, drive,
            work, final, low, high, bad_steps, bad_indices, self._cancel)
        np.less(bad_steps, 0, out=self._outside[1])

    def _scalar_buffers(self) -> tuple[Any, ...]:
        """The per-robot kernel's arrays; the parameters and tyres are the fleet's own (a
        reset updates them in place)."""
        n = self.n
        return (self.params, np.zeros((n, 3, 3)), np.full(n, CONSTANT, dtype=np.int64),
                np.zeros((n, 1)), np.ones(n, dtype=np.int64), np.zeros((n, 1, 3)), self.tyres,
                np.zeros((n, 6)), np.zeros(0, dtype=np.int64), np.empty((n, 1, 6)),
                np.empty((n, 1, 8)), np.empty((n, 1, 6)), self._outside[0], np.empty((n, 0)),
                np.empty((n, 0)), np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64))

    # ---- views ----------------------------------------------------------------------------

    def robot(self, i: int) -> Robot:
        """Robot ``i``'s body in its current episode (its randomised parameters)."""
        return Robot(float(self.mass[i]), float(self.inertia[i]), tuple(self.com[i].tolist()),
                     self.config.robot.footprint, tuple(self.viscous[i].tolist()))
