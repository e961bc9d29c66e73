"""Many robots at once: :func:`simulate_batch` for Monte Carlo runs and design studies.

Each robot has its own parameters, initial state and input; all share the
time grid and the method. The robots run in parallel on all cores in the
compiled kernel :func:`wmrsim.sim.kernels.integrate_batch`, and robot ``i`` gets
the same numbers as :func:`wmrsim.simulate` of robot ``i``. Robots that share one
input run in SIMD blocks (:func:`wmrsim.sim.kernels.integrate_batch_vector`) when
there are :data:`SCALAR_BELOW` of them or more, with the same numbers to 1e-12.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError, Text, WmrsimWarning
from wmrsim.physics import equations
from wmrsim.physics.dynamics import forward_dynamics, parameter_rows
from wmrsim.physics.robot import (
    INERTIA_UNIT,
    LECTURE_FOOTPRINT,
    MASS_UNIT,
    VISCOUS_UNIT,
    Robot,
    check_mass_matrix,
)
from wmrsim.sim.inputs import CONSTANT, PIECEWISE, Wrench, as_wrench, input_at, wrench_at
from wmrsim.sim.integrators import SCHEME_CODES, check_method, implicit_inverse
from wmrsim.sim.stepping import TimeGrid, check_memory, check_start
from wmrsim.sim.trajectory import Trajectory
from wmrsim.validation import flag, floats, nonnegative_numbers, positive_number, positive_numbers

#: State components by name, in the order of the kernels' state ``[x, y, psi, u, v, r]``.
CHANNELS = ("x", "y", "psi", "u", "v", "r")
#: Memory one robot of a batch takes while it is built and run (its parameters, mass
#: matrices, kernel rows and results), bytes.
BYTES_PER_ROBOT = 64 * 8
SAVE_MODES = ("every", "final")
#: Batches of fewer robots that share one input run robot by robot on the per-robot kernel,
#: not on the SIMD block kernel, which computes all of a block's 128 lanes whatever the
#: batch's size: below 4 robots the lanes cost more than the robots' own steps (measured with
#: rk4 and semi-implicit Euler, constant and piecewise inputs; docs/development.md).
SCALAR_BELOW = 4


def _per_robot(path: str, value: ArrayLike, n: int, width: int | None, what: str) -> np.ndarray:
    """Broadcast a shared value or check a per-robot one: shape ``(n,)`` or ``(n, width)``."""
    shape = (n,) if width is None else (n, width)
    shared = "one number" if width is None else f"{width} numbers"
    expected = f"{shared} for all robots or shape {shape} ({what})"
    array = floats(path, value, expected)
    try:
        array = np.broadcast_to(array, shape)
    except ValueError:
        raise ConfigError(path, Text(f"an array of shape {array.shape}"), expected) from None
    if not np.all(np.isfinite(array)):
        raise ConfigError(path, "non-finite values", f"finite numbers ({what})")
    return np.ascontiguousarray(array)


@dataclass(frozen=True, eq=False)
class RobotBatch:
    """Parameters of N robots as arrays (the batch form of :class:`~wmrsim.physics.robot.Robot`).

    Attributes
    ----------
    mass : ndarray (N,)
        kg, > 0.
    inertia : ndarray (N,)
        Yaw inertia about the centre of mass, kg m^2, > 0.
    com : ndarray (N, 2)
        Centre-of-mass offsets ``(x_bc, y_bc)``, m.
    viscous : ndarray (N, 3)
        ``(b_u, b_v, b_r)`` >= 0 (N s/m, N s/m, N m s/rad); :meth:`from_arrays`
        also takes one number or one triple for all robots.
    footprint : (float, float)
        Drawing size shared by all robots, m.
    drive_inertia : ndarray (N, 3, 3) or None
        Each robot's drive-train share of the mass matrix, ``H^T diag(J) H``
        (:attr:`Robot.drive_inertia`); None for bodies alone.
    """

    mass: np.ndarray
    inertia: np.ndarray
    com: np.ndarray
    viscous: np.ndarray
    footprint: tuple[float, float] = field(default=LECTURE_FOOTPRINT)
    drive_inertia: np.ndarray | None = None

    def __post_init__(self) -> None:
        """Arrays of the documented shapes, checked as :meth:`check` does (a batch made
        directly, not only through :meth:`from_arrays`, is refused when a robot is bad)."""
        mass = floats("mass", self.mass, "masses in kg, one per robot")
        if mass.ndim != 1 or mass.size == 0:
            raise ConfigError("mass", Text(f"an array of shape {mass.shape}"),
                              "shape (N,): one mass per robot (kg)")
        n = mass.size
        for key, width, what in (("inertia", None, INERTIA_UNIT), ("com", 2, "m"),
                                 ("viscous", 3, VISCOUS_UNIT)):
            array = floats(key, getattr(self, key), what)
            shape = (n,) if width is None else (n, width)
            if array.shape != shape:
                raise ConfigError(key, Text(f"an array of shape {array.shape}"),
                                  f"shape {shape} ({what})")
            object.__setattr__(self, key, array)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "footprint", Robot(footprint=self.footprint).footprint)
        if self.drive_inertia is not None:
            drive = floats("drive_inertia", self.drive_inertia, "H^T diag(J) H of each robot")
            if drive.shape != (n, 3, 3):
                raise ConfigError("drive_inertia", Text(f"an array of shape {drive.shape}"),
                                  f"shape {(n, 3, 3)} (H^T diag(J) H of each robot) or None")
            for index, matrix in enumerate(drive):  # the checks of Robot, robot by robot
                try:
                    Robot(drive_inertia=matrix)
                except ConfigError as error:
                    raise ConfigError(f"drive_inertia[{index}]", error.value,
                                      error.expected) from None
            object.__setattr__(self, "drive_inertia", drive)
        self.check()

    @classmethod
    def from_arrays(
        cls, n: int, mass: ArrayLike = 10.0, inertia: ArrayLike = 0.1,
        com: ArrayLike = (0.0, 0.0), viscous: ArrayLike = 0.0,
        footprint: tuple[float, float] = LECTURE_FOOTPRINT,
    ) -> RobotBatch:
        """N robots from shared or per-robot values (scalars and short vectors broadcast)."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ConfigError("n", n, "a whole number of robots >= 1")
        n = int(n)
        check_memory(n * BYTES_PER_ROBOT, "n", f"{n:,} robots",
                     "fewer robots in one batch (run a large study in chunks)")
        mass = _per_robot("mass", mass, n, None, "kg")
        inertia = _per_robot("inertia", inertia, n, None, "kg m^2")
        viscous_array = floats("viscous", viscous, "a number or [b_u, b_v, b_r] (N s/m, N s/m, "
                               "N m s/rad), shared or per robot")
        if viscous_array.ndim == 0:  # one coefficient for all three components, as in Robot
            viscous_array = np.full(3, float(viscous_array))
        return cls(mass, inertia, _per_robot("com", com, n, 2, "m"),
                   _per_robot("viscous", viscous_array, n, 3, "N s/m"), footprint)

    @classmethod
    def from_robots(cls, robots: Sequence[Robot]) -> RobotBatch:
        """The batch of a list of :class:`~wmrsim.physics.robot.Robot` (already validated)."""
        robots = list(robots) if isinstance(robots, Iterable) else robots
        if not isinstance(robots, list) or len(robots) == 0 \
                or not all(isinstance(robot, Robot) for robot in robots):
            raise ConfigError("robots", type(robots).__name__, "a non-empty list of wmrsim.Robot")
        for index, robot in enumerate(robots):
            if robot.has_coulomb:
                raise ConfigError(f"robots[{index}].coulomb", list(robot.coulomb), "no Coulomb "
                                  "friction in a batch (the compiled kernels hold viscous "
                                  "friction only): simulate such robots one by one")
        drive = None
        if any(robot.drive_inertia is not None for robot in robots):
            drive = np.array([np.zeros((3, 3)) if robot.drive_inertia is None
                              else robot.drive_inertia for robot in robots])
        return cls(np.array([robot.mass for robot in robots]),
                   np.array([robot.inertia for robot in robots]),
                   np.array([robot.com for robot in robots]),
                   np.array([robot.viscous for robot in robots]), robots[0].footprint, drive)

    def check(self) -> None:
        """Raise a :class:`ConfigError` naming the first bad value (``mass[i]``, ``viscous[i, j]``).

        The same checks, in the same words, as :class:`~wmrsim.physics.robot.Robot`.
        """
        positive_numbers("mass", self.mass, MASS_UNIT)
        positive_numbers("inertia", self.inertia, INERTIA_UNIT)
        nonnegative_numbers("viscous", self.viscous, VISCOUS_UNIT)
        with np.errstate(all="ignore"):
            finite = (np.isfinite(self.mass_matrices()).all(axis=(1, 2))
                      & np.isfinite(self.inverse_mass_matrices()).all(axis=(1, 2)))
        if not finite.all():
            index = int(np.argmin(finite))
            try:
                check_mass_matrix(float(self.mass[index]), float(self.inertia[index]),
                                  *self.com[index].tolist())
            except ConfigError as error:
                raise ConfigError(f"{error.path}[{index}]", error.value, error.expected) from None

    def __len__(self) -> int:
        return self.mass.shape[0]

    def robot(self, index: int) -> Robot:
        """Robot ``index`` as a :class:`~wmrsim.physics.robot.Robot`."""
        count = len(self)
        if isinstance(index, bool) or not isinstance(index, int | np.integer) \
                or not -count <= index < count:
            raise ConfigError("index", index, f"a robot index from 0 to {count - 1}")
        return Robot(float(self.mass[index]), float(self.inertia[index]),
                     tuple(self.com[index].tolist()), self.footprint,
                     tuple(self.viscous[index].tolist()),
                     None if self.drive_inertia is None else self.drive_inertia[index])

    def mass_matrices(self) -> np.ndarray:
        """``D`` of every robot (with its drive train's ``H^T diag(J) H``), shape (N, 3, 3)."""
        rows = equations.mass_matrix_rows(self.mass, self.inertia, self.com[:, 0], self.com[:, 1])
        body = np.moveaxis(np.array(rows), -1, 0)
        return body if self.drive_inertia is None else body + self.drive_inertia

    def inverse_mass_matrices(self) -> np.ndarray:
        """``D^-1`` of every robot, shape (N, 3, 3): in closed form for bodies alone."""
        if self.drive_inertia is not None:
            return np.linalg.inv(self.mass_matrices())
        rows = equations.inverse_mass_matrix_rows(self.mass, self.inertia, self.com[:, 0],
                                                  self.com[:, 1])
        return np.moveaxis(np.array(rows), -1, 0)

    def parameter_rows(self) -> np.ndarray:
        """The kernels' parameter vectors of every robot (N, 15), as :func:`parameter_rows`."""
        return parameter_rows(self.mass, self.com, self.viscous, self.inverse_mass_matrices())

    def friction_blocks(self) -> np.ndarray:
        """``-D^-1 B`` of every robot (N, 3, 3), 1/s: the linear friction part of ``zeta_dot``."""
        return -self.inverse_mass_matrices() * self.viscous[:, None, :]


@dataclass(frozen=True)
class _Inputs:
    """Per-robot inputs for the scalar kernel, and the shared form the vector kernel takes."""

    kinds: np.ndarray  # (N,)
    times: np.ndarray  # (N, K)
    counts: np.ndarray  # (N,)
    values: np.ndarray  # (N, K, 3)
    breakpoints: tuple[float, ...]
    shared: tuple[int, np.ndarray, np.ndarray] | None  # one input for every robot ...
    base: np.ndarray | None  # ... plus a per-robot constant (3, N)


def _pack_inputs(wrench: Any, n: int) -> _Inputs:
    listed = isinstance(wrench, Sequence) and len(wrench) > 0 and isinstance(wrench[0], Wrench)
    if listed and not all(isinstance(w, Wrench) for w in wrench):
        raise ConfigError("wrench", Text("a list mixing inputs and other values"),
                          "one built-in input per robot (all Wrench objects), or an (N, 3) "
                          "array of constant wrenches")
    array = None if listed or isinstance(wrench, Wrench) or callable(wrench) else floats(
        "wrench", wrench if wrench is not None else np.zeros(3),
        "[F_x N, F_y N, M_z N m], one per robot (N, 3), a built-in input or a list of them")
    if array is not None and array.ndim == 2:
        values = _per_robot("wrench", array, n, 3, "[F_x N, F_y N, M_z N m] per robot")
        nothing = (CONSTANT, np.zeros(1), np.zeros((1, 3)))
        return _Inputs(np.full(n, CONSTANT), np.zeros((n, 1)), np.ones(n, dtype=np.int64),
                       values[:, None, :], (), nothing, np.ascontiguousarray(values.T))
    if listed:
        wrenches = list(wrench)
        if len(wrenches) != n:
            raise ConfigError("wrench", f"{len(wrenches)} inputs", f"one input per robot ({n})")
    else:
        wrenches = [as_wrench(wrench)]  # one input for every robot: no list of N
    distinct = {id(w): w for w in wrenches}
    forms = {key: w.kernel_form() for key, w in distinct.items()}
    if any(form is None for form in forms.values()):
        raise ConfigError("wrench", "a callable", "a built-in input (constant, piecewise, sine, "
                          "table) or per-robot constants: batches run compiled")
    breakpoints = tuple(sorted({b for w in distinct.values() for b in w.breakpoints}))
    return _inputs_of([forms[id(w)] for w in wrenches], n, breakpoints)


def _inputs_of(forms: list[tuple[int, np.ndarray, np.ndarray]], n: int,
               breakpoints: tuple[float, ...]) -> _Inputs:
    """Pack the kernels' input forms, one per robot or one for all (a shorter list); a
    single distinct form (equal by value) is shared: views, not N copies."""
    distinct = {(kind, t.tobytes(), v.tobytes(), v.shape): (kind, t, v) for kind, t, v in forms}
    if len(distinct) == 1:
        kind, t, v = next(iter(distinct.values()))
        return _Inputs(np.full(n, kind, dtype=np.int64), np.broadcast_to(t, (n, *t.shape)),
                       np.full(n, v.shape[0], dtype=np.int64), np.broadcast_to(v, (n, *v.shape)),
                       breakpoints, (kind, t, v), np.zeros((3, n)))
    width = max(max(form[1].shape[0], form[2].shape[0]) for form in forms)
    channels = max(form[2].shape[1] for form in forms)  # 3 for wrenches, 1 per motor
    kinds = np.empty(n, dtype=np.int64)
    counts = np.empty(n, dtype=np.int64)
    times = np.zeros((n, width))
    values = np.zeros((n, width, max(channels, 3)))
    for i, (kind, t, v) in enumerate(forms):
        kinds[i], counts[i] = kind, v.shape[0]
        times[i, : t.shape[0]] = t
        values[i, : v.shape[0], : v.shape[1]] = v
    return _Inputs(kinds, times, counts, values, breakpoints, None, None)


def _model_batch(models: list[Any], zeta0: np.ndarray) -> tuple[
        np.ndarray, np.ndarray, _Inputs, np.ndarray | None, np.ndarray | None, bool]:
    """The kernels' view of a list of models: their parameter rows, friction blocks,
    inputs, tyres and motors (None when no model has any), and whether any motor has
    states of its own; a model the kernels cannot run, or a differential drive started
    sideways, is an error naming it."""
    from wmrsim.sim.kernels import NO_TYRES
    from wmrsim.sim.models import NO_SLIP_TOLERANCE, DifferentialDrive

    specs, known = [], {}
    for i, model in enumerate(models):
        spec = known.get(id(model)) or model.kernel_spec()  # a fleet often repeats a model
        known[id(model)] = spec
        if spec is None:
            raise ConfigError(f"robots[{i}]", Text(f"{type(model).__name__} with "
                                                   f"{model.kernel_refusal()}"),
                              "a model the compiled kernels run: a rigid body with a built-in "
                              "input, or a wheel drive with torques given as a constant, "
                              "piecewise or table schedule within the limits or DC motors "
                              "commanded by such a schedule (a differential drive in its "
                              "reduced form)")
        if getattr(model, "stop_on_slip", False):
            raise ConfigError(f"robots[{i}].stop_on_slip", True,
                              "False in a batch (a robot cannot stop alone at its first slip "
                              "there); result.trajectory(i) warns where |F_lat| > mu m g, or "
                              "run it alone with model.simulate")
        if isinstance(model, DifferentialDrive):
            if abs(zeta0[i, 1]) > NO_SLIP_TOLERANCE * (1.0 + abs(zeta0[i, 0])):
                raise ConfigError(f"zeta0[{i}][1]", float(zeta0[i, 1]),
                                  "0: the wheels of a differential drive do not slide sideways")
            zeta0[i, 1] = 0.0
        specs.append(spec)
    breakpoints = tuple(sorted({float(b) for spec in specs if spec.form[0] == PIECEWISE
                                for b in spec.form[1]}))
    inputs = _inputs_of([spec.form for spec in specs], len(models), breakpoints)
    tyres = (np.array([spec.tyres if spec.tyres is not None else NO_TYRES for spec in specs])
             if any(spec.tyres is not None for spec in specs) else None)
    motored = [spec.motors is not None for spec in specs]
    if any(motored) and not all(motored):
        first = motored.index(not motored[0])
        which = "with" if motored[first] else "without"
        raise ConfigError(f"robots[{first}]", Text(f"{type(models[first]).__name__} {which} "
                                                   "DC motors"),
                          "models all with DC motors or all without, like robots[0] (the "
                          "inputs of one batch are all motor commands or all wrenches)")
    motors = np.array([spec.motors for spec in specs]) if all(motored) else None
    return (np.array([spec.parameters for spec in specs]),
            np.array([spec.stiff for spec in specs]), inputs, tyres, motors,
            any(spec.drive_states for spec in specs))


@dataclass(frozen=True, eq=False)
class BatchResult:
    """What :func:`simulate_batch` returns (SI units).

    Attributes
    ----------
    t : ndarray (rows,)
        Stored times, s (only the final time with ``save="final"``).
    states : ndarray (N, rows, 6) or None
        ``[x, y, psi, u, v, r]`` of every robot at the stored times
        (``save="every"``); rows after a robot's blow-up are NaN.
    final : ndarray (N, 6)
        Final state of every robot; NaN for a robot that blew up.
    reductions : dict
        ``{channel: {"min": (N,), "max": (N,)}}`` over every step.
    failed_step : ndarray (N,) of int
        Step at which a robot blew up, -1 where it did not.
    failed_component : ndarray (N,) of int
        The state component that went bad (0-5: ``x, y, psi, u, v, r``; 6-13: a
        motor's current, 6-9, or speed-loop integral, 10-13, by wheel slot), -1
        where none did.
    models : tuple of Model or None
        The models simulated, when :func:`simulate_batch` was given models.
    motor_states : ndarray (N, rows, 8) or None
        With ``save="every"`` and motors that have states of their own: each
        robot's motor currents (A, columns 0-3, one per wheel slot) and
        speed-loop integrals (rad, columns 4-7) at the stored times, zero
        where a motor has no such state (a quasi-static current, no loop) or
        a slot no wheel; NaN after a blow-up.
    work : ndarray (N, rows, 6) or None
        With ``save="every"`` and models with tyres or motors: the works
        integrated with each robot's motion (J), ``W_input``, ``W_viscous``,
        ``W_tyres``, ``W_electrical``, ``W_copper``, ``W_gearbox``
        (:data:`wmrsim.sim.kernels.KERNEL_WORKS`; zero where a model has no
        such flow), which :meth:`trajectory` hands on as the trajectory's
        ``work``; NaN after a blow-up.
    """

    t: np.ndarray
    states: np.ndarray | None
    final: np.ndarray
    reductions: dict[str, dict[str, np.ndarray]]
    failed_step: np.ndarray
    failed_component: np.ndarray
    robots: RobotBatch
    method: str
    wrenches: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    models: tuple[Any, ...] | None = None
    motor_states: np.ndarray | None = None
    work: np.ndarray | None = None

    @property
    def failed(self) -> np.ndarray:
        """Boolean mask of the robots whose run blew up."""
        return self.failed_step >= 0

    @property
    def final_eta(self) -> np.ndarray:
        """Final poses (N, 3): m, m, rad."""
        return self.final[:, :3]

    @property
    def final_zeta(self) -> np.ndarray:
        """Final body velocities (N, 3): m/s, m/s, rad/s."""
        return self.final[:, 3:]

    @staticmethod
    def _model_trajectory(model: Any, t: np.ndarray, states: np.ndarray,
                          drive: np.ndarray | None, work: np.ndarray | None, meta: dict
                          ) -> Trajectory:
        """A model's stored rows (with its motors' states ``drive`` and its works ``work``,
        if it has them) through its own equations and signals (and, for a differential
        drive with ``mu``, its slip check)."""
        from wmrsim.sim.kernels import KERNEL_WORKS

        spec = model.kernel_spec()
        kind, times, values = spec.form
        u, v, r = states[:, 3], states[:, 4], states[:, 5]
        inputs = np.array([input_at(kind, times, values, float(ti)) for ti in t]).reshape(-1, 4)
        if spec.motors is not None:  # the input is their commands: their wrench instead
            q = (0.0,) * equations.MOTOR_STATES if drive is None else tuple(drive.T)
            tau = np.column_stack(equations.motor_drive(spec.motors, *inputs.T, u, v, r, q)[:3])
        else:
            tau = inputs[:, :3]
        if spec.tyres is not None:
            tau = tau + np.column_stack(equations.tyre_wrench(spec.tyres, u, v, r))
        zeta_dot = np.column_stack(equations.body_acceleration(
            spec.parameters, u, v, r, tau[:, 0], tau[:, 1], tau[:, 2]))
        own = spec.own_states(drive) if spec.drive_states else None
        works = None if work is None else dict(zip(KERNEL_WORKS, work.T, strict=True))
        trajectory = model.compiled_trajectory(t, states, tau, zeta_dot, own,
                                               work=model._named_works(works), **meta)
        checked = getattr(model, "_checked_slip", None)
        return trajectory if checked is None else checked(trajectory)

    def trajectory(self, index: int) -> Trajectory:
        """Robot ``index`` as a :class:`~wmrsim.sim.trajectory.Trajectory`.

        Needs ``save="every"``.
        """
        if self.states is None:
            raise ConfigError("save", "final", "'every' to rebuild a robot's trajectory")
        count = self.final.shape[0]
        if isinstance(index, bool) or not isinstance(index, int | np.integer) \
                or not -count <= index < count:
            raise ConfigError("index", index, f"a robot index from 0 to {count - 1}")
        index = int(index) % count
        kinds, times, counts, values = self.wrenches
        count = counts[index]
        good = np.all(np.isfinite(self.states[index]), axis=1)
        states = self.states[index][good]
        t = self.t[good]
        status = "failed" if self.failed[index] else "success"
        meta = {"method": self.method, "status": status, "name": f"robot-{index}"}
        if self.models is not None:
            drive = None if self.motor_states is None else self.motor_states[index][good]
            work = None if self.work is None else self.work[index][good]
            return self._model_trajectory(self.models[index], t, states, drive, work, meta)
        tau = np.array([wrench_at(kinds[index], times[index, :count], values[index, :count],
                                  float(ti)) for ti in t]).reshape(-1, 3)
        robot = self.robots.robot(index)
        zeta_dot = forward_dynamics(robot, states[:, 3:], tau)
        return Trajectory(t, states[:, :3], states[:, 3:], zeta_dot, tau, robot=robot, **meta)


def _vector_passes(kernels: Any, scheme: int, params: np.ndarray, inputs: _Inputs,
                   x0: np.ndarray, grid: TimeGrid, save_every: bool, channels: np.ndarray,
                   outputs: tuple[np.ndarray, ...]) -> np.ndarray:
    """Run a shared input on the vectorised kernel; return which robots the scalar one must redo.

    The first pass rotates the heading by the short series (increments up to
    0.125 rad a stage); robots that spun faster, or blew up, are run again
    with the wide rotation (4 rad), and what still fails is left to the
    scalar kernel. ``outputs`` are ``(states, final, low, high)``, filled in place.
    """
    kind, shared_times, shared_values = inputs.shared
    times, values = np.ascontiguousarray(shared_times), np.ascontiguousarray(shared_values)

    def run(wide: bool, index: np.ndarray | None, into: tuple[np.ndarray, ...]) -> np.ndarray:
        pick = slice(None) if index is None else index
        ok = np.empty(len(into[1]), dtype=np.bool_)
        kernels.interruptible(
            kernels.integrate_batch_vector, scheme, wide, np.ascontiguousarray(params[pick].T),
            np.ascontiguousarray(inputs.base[:, pick]), kind, times, values,
            np.ascontiguousarray(x0[pick].T), *kernels.kernel_grid(grid), grid.stride,
            save_every, channels, *into, ok,
        )
        return ok

    index = np.flatnonzero(~run(False, None, outputs))  # in place: no copy of the states
    if index.size:
        part = tuple(array[index] for array in outputs)
        ok = run(True, index, part)
        for array, values_part in zip(outputs, part, strict=True):
            array[index[ok]] = values_part[ok]
        index = index[~ok]
    redo = np.zeros(len(x0), dtype=bool)
    redo[index] = True
    return redo


def _warn_stability(models: tuple[Any, ...], duration: float, dt: float, method: str,
                    implicit: bool) -> None:
    """Each distinct stability note of the models' single runs, once, with how many models
    it concerns (a fleet would otherwise repeat it N times)."""
    from wmrsim.sim.models import SimulationOptions

    options = SimulationOptions(duration=duration, dt=dt, method=method,
                                implicit_damping=implicit)
    concerned: dict[str, list[int]] = {}
    notes_of: dict[int, list[str]] = {}
    for i, model in enumerate(models):
        if id(model) not in notes_of:
            notes_of[id(model)] = model.stability_notes(options)
        for note in notes_of[id(model)]:
            concerned.setdefault(note, []).append(i)
    for note, which in concerned.items():
        warnings.warn(f"{len(which)} of {len(models)} models (first: robots[{which[0]}]): "
                      f"{note}", WmrsimWarning, stacklevel=3)


def simulate_batch(
    robots: RobotBatch | Sequence[Robot] | Robot,
    eta0: ArrayLike = (0.0, 0.0, 0.0),
    zeta0: ArrayLike = (0.0, 0.0, 0.0),
    wrench: Any = None,
    *,
    n: int | None = None,
    duration: float = 10.0,
    dt: float = 0.1,
    method: str = "semi-implicit-euler",
    save: str = "every",
    output_dt: float | None = None,
    reduce: Sequence[str] = (),
    implicit_damping: bool = False,
    max_memory: float | None = None,
) -> BatchResult:
    """Simulate N robots at once on all cores.

    Parameters
    ----------
    robots : RobotBatch, list of Robot, Robot, list of Model, or Model
        The robots; one :class:`~wmrsim.physics.robot.Robot` with ``n`` copies it.
        Or models (:mod:`wmrsim.sim.models`), each with its own input
        (``wrench`` None): rigid bodies with built-in inputs, and omni,
        mecanum, reduced differential, skid-steer and sliding-differential
        drives with wheel torques given as a constant, piecewise or table
        schedule within the limits, or with DC motors commanded by a
        schedule, inductance and speed loops included (all the models of a
        batch or none); a robot's trajectory then carries its
        model's wheel signals, and models that share one input (equal by
        value) with neither tyres nor motors run on the vectorised kernel
        (a batch of :data:`SCALAR_BELOW` robots or more).
    eta0, zeta0 : array (3,) or (N, 3)
        Initial poses (m, m, rad) and body velocities (m/s, m/s, rad/s),
        shared or per robot.
    wrench : array (3,) or (N, 3), Wrench, or list of N Wrench
        A shared or per-robot constant wrench (N, N, N m at B, body axes), a
        shared built-in input, or one built-in input per robot.
    n : int, optional
        Number of robots when ``robots`` is a single Robot.
    duration, dt, output_dt, implicit_damping
        As in :func:`wmrsim.simulate`.
    method : {"semi-implicit-euler", "euler", "rk4"}
        A fixed-step scheme.
    save : {"every", "final"}
        Store the state every ``output_dt`` (default every step) or only the
        final state.
    reduce : sequence of str
        State components (``"x", "y", "psi", "u", "v", "r"``) whose running
        minimum and maximum over every step are returned.
    max_memory : float, optional
        Bytes the stored states may take; default half the memory available.

    Raises
    ------
    ConfigError
        For bad options, and when the stored states would not fit in memory
        (the message gives the figure and the option that fixes it).
    """
    from wmrsim.sim import kernels  # imports numba

    check_method(method, flag("implicit_damping", implicit_damping))
    if method not in SCHEME_CODES:
        raise ConfigError("method", method, f"a fixed-step method for batches: "
                          f"{', '.join(SCHEME_CODES)}")
    if save not in SAVE_MODES:
        raise ConfigError("save", save, "'every' or 'final'")
    if n is not None and (isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1):
        raise ConfigError("n", n, "a whole number of robots >= 1, or None")
    if max_memory is not None:
        max_memory = positive_number("max_memory", max_memory, "bytes")
    from wmrsim.sim.models import Model

    if isinstance(robots, Robot | Model):
        robots = [robots] * (1 if n is None else int(n))
    if not isinstance(robots, RobotBatch | list | tuple):
        raise ConfigError("robots", robots, "a Robot or Model (with n), a list of Robots or "
                          "Models, or a RobotBatch")
    models = None
    if not isinstance(robots, RobotBatch) and any(isinstance(m, Model) for m in robots):
        if not all(isinstance(m, Model) for m in robots):
            first = next(i for i, m in enumerate(robots) if not isinstance(m, Model))
            raise ConfigError(f"robots[{first}]",
                              Text(f"a {type(robots[first]).__name__} among Models"),
                              "all Robots (with wrench=...) or all Models (each with its input)")
        if wrench is not None:
            raise ConfigError("wrench", Text("a wrench beside Models"),
                              "None: each model carries its own input")
        models = tuple(robots)
        batch = RobotBatch.from_robots([m.robot for m in models])
    else:
        batch = robots if isinstance(robots, RobotBatch) else RobotBatch.from_robots(list(robots))
    count = len(batch)
    if n is not None and n != count:
        raise ConfigError("n", n, f"the number of robots given ({count}) or nothing")
    if isinstance(reduce, str) or not isinstance(reduce, Sequence):
        raise ConfigError("reduce", reduce, f"a list of state components among "
                          f"{', '.join(CHANNELS)}, e.g. ['x', 'y']")
    channels = []
    for name in reduce:
        if name not in CHANNELS:
            raise ConfigError("reduce", name, f"state components among {', '.join(CHANNELS)}")
        channels.append(CHANNELS.index(name))
    starts = {"eta0": _per_robot("eta0", eta0, count, 3, "[x m, y m, psi rad]"),
              "zeta0": _per_robot("zeta0", zeta0, count, 3, "[u m/s, v m/s, r rad/s]")}
    for name, start in starts.items():
        check_start(name, start)
    x0 = np.column_stack(list(starts.values()))
    if models is None:
        inputs, tyres, motors, stateful = _pack_inputs(wrench, count), None, None, False
        params = batch.parameter_rows()
    else:  # x0's velocities: a differential drive's v is set to exactly 0
        params, model_stiff, inputs, tyres, motors, stateful = _model_batch(list(models),
                                                                            x0[:, 3:])
        _warn_stability(models, duration, dt, method, implicit_damping)
    grid = TimeGrid.build(duration, dt, output_dt if save == "every" else None,
                          inputs.breakpoints)
    rows = grid.rows if save == "every" else 0
    tracked = tyres is not None or motors is not None  # works integrated with the motion
    width = (6 + (equations.MOTOR_STATES if stateful else 0)  # the body's, the motors' own,
             + (len(kernels.KERNEL_WORKS) if tracked else 0))  # the works

    check_memory(count * rows * width * 8.0, "save",
                 f"storing {count} robots x {rows} rows x {width} states",
                 "use save='final' with reduce=[...], a larger output_dt, fewer robots, or "
                 "max_memory", max_memory)
    stored = grid.stored_steps() if save == "every" else np.array([grid.n_steps])
    states = np.empty((count, max(rows, 1), 6))
    drive = np.empty((count, max(rows, 1) if stateful else 1, equations.MOTOR_STATES))
    work = np.empty((count, max(rows, 1) if tracked else 1, len(kernels.KERNEL_WORKS)))
    final = np.empty((count, 6))
    low = np.empty((count, len(channels)))
    high = np.empty((count, len(channels)))
    bad_steps = np.full(count, -1, dtype=np.int64)
    bad_indices = np.full(count, -1, dtype=np.int64)
    channel_codes = np.array(channels, dtype=np.int64)
    redo = np.ones(count, dtype=bool)
    if inputs.shared is not None and not implicit_damping and tyres is None and motors is None \
            and count >= SCALAR_BELOW:  # fewer robots: cheaper one by one
        redo = _vector_passes(kernels, SCHEME_CODES[method], params, inputs, x0, grid,
                              save == "every", channel_codes, (states, final, low, high))
    if redo.any():  # the scalar kernel: implicit damping, per-robot schedules, small batches,
        # blow-ups, fast spins
        index = np.flatnonzero(redo)
        last = kernels.last_step(grid)
        # the friction blocks: only the scalar kernel takes them
        stiff = (batch.friction_blocks() if models is None else model_stiff)[index]
        # the outputs in place when every robot runs here (a copy of the stored states would
        # double their memory), else those robots' rows, copied out and back
        rows_of = slice(None) if index.size == count else index
        sub = (states[rows_of], drive[rows_of], work[rows_of], final[rows_of], low[rows_of],
               high[rows_of], bad_steps[rows_of], bad_indices[rows_of])
        kernels.interruptible(
            kernels.integrate_batch, SCHEME_CODES[method], implicit_damping, params[index],
            implicit_inverse(stiff, grid.dt), implicit_inverse(stiff, last),
            stiff, inputs.kinds[index], inputs.times[index], inputs.counts[index],
            inputs.values[index], None if tyres is None else tyres[index],
            None if motors is None else motors[index], stateful, x0[index],
            *kernels.kernel_grid(grid), grid.stride,
            save == "every",
            channel_codes, *sub,
        )
        if index.size < count:
            states[index], drive[index], work[index] = sub[:3]
            final[index], low[index], high[index], bad_steps[index], bad_indices[index] = sub[3:]
    failed = np.flatnonzero(bad_steps >= 0)
    if failed.size:  # never silent: the count, the first robots, NaN where there is no result
        final[failed] = np.nan
        first = ", ".join(str(i) for i in failed[:5]) + (", ..." if failed.size > 5 else "")
        warnings.warn(f"{failed.size} of {count} robots blew up (robots {first}); their final "
                      "states are NaN, result.failed_step[i] gives the step and "
                      "result.failed_component[i] the state component", WmrsimWarning,
                      stacklevel=2)
    reductions = {name: {"min": low[:, k], "max": high[:, k]} for k, name in enumerate(reduce)}
    return BatchResult(
        t=grid.times_of(stored),
        states=states if save == "every" else None, final=final, reductions=reductions,
        failed_step=bad_steps, failed_component=bad_indices, robots=batch, method=method,
        wrenches=(inputs.kinds, inputs.times, inputs.counts, inputs.values), models=models,
        motor_states=drive if stateful and save == "every" else None,
        work=work if tracked and save == "every" else None,
    )
