"""The models: each one object with one way to run it, ``model.simulate(eta0, zeta0, options)``.

- :class:`RigidBody`: the planar body driven by a wrench (SPEC, lecture eq. 2),
  in the body or the inertial frame, on the reference path or the compiled
  kernels;
- :class:`HolonomicDrive`: the same body driven by omni or mecanum wheels
  (``tau = H^T tau_w``);
- :class:`SkidSteer`: the same body with the tyre contact forces of a
  skid-steer robot;
- :class:`DifferentialDrive`: two wheels that cannot slide sideways, in its
  reduced or multiplier form (:mod:`wmrsim.physics.differential`).

:class:`SimulationOptions` holds how a run is integrated and is validated
once; every model honours every option or refuses it with a
:class:`~wmrsim.errors.ConfigError` naming the option and the model (a
differential drive integrates only in the body frame, on the reference path).
"""

from __future__ import annotations

import math
import sys
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError, SimulationError, WmrsimWarning
from wmrsim.physics import equations
from wmrsim.physics.differential import (
    ALLOWED_VELOCITIES,
    FORMS,
    check_differential_layout,
    constrained_acceleration,
    constrained_damping,
    lateral_force,
    reduced_acceleration,
    reduced_damping,
    reduced_mass_matrix,
    reduced_parameter_vector,
)
from wmrsim.physics.drivetrain import with_drive_train
from wmrsim.physics.dynamics import (
    balance_velocity,
    coriolis_vector,
    forward_dynamics,
    friction_wrench,
    inertial_forward_dynamics,
    inertial_wrench,
    inverse_mass_matrix,
    kinetic_energy,
    parameter_vector,
    steady_state,
)
from wmrsim.physics.equations import BODY_STATES
from wmrsim.physics.kinematics import body_to_inertial, inertial_to_body
from wmrsim.physics.robot import GRAVITY, Robot
from wmrsim.physics.skid_steer import SkidFriction, contact_damping
from wmrsim.physics.wheels import WheelLayout, wheel_columns
from wmrsim.sim.drives import (
    NO_STATE,
    SkidSteerDrive,
    TorqueLaw,
    TorqueSource,
    WheelDrive,
    kernel_refusal,
    schedule_wrench_form,
    torque_law,
)
from wmrsim.sim.inputs import ConstantWrench, Wrench, WrenchFunction, as_wrench
from wmrsim.sim.integrators import FIXED_STEP, SCHEME_CODES, OdeProblem, check_method
from wmrsim.sim.stepping import (
    MAX_EVALUATIONS,
    TimeGrid,
    check_memory,
    check_start,
    integrate_problem,
)
from wmrsim.sim.trajectory import Trajectory
from wmrsim.validation import finite_vector, flag, positive_number

FRAMES = ("body", "inertial")
#: ``auto`` uses the compiled kernels where they apply and pay; ``python`` forces the reference.
ENGINES = ("auto", "compiled", "python")
#: Below this many steps ``auto`` runs the reference path unless the kernel is already loaded:
#: loading compiled code from numba's cache (~0.5 s) costs more than such a run in Python.
COMPILED_MIN_STEPS = 20_000
#: Relative growth of kinetic energy, with no input and no friction, that is warned about.
ENERGY_GROWTH_WARNING = 0.01

#: Names of the integrated states, for blow-up reports (the body frame's: BODY_STATES).
INERTIAL_STATES = ("eta[0] (x)", "eta[1] (y)", "eta[2] (psi)", "eta_dot[0] (x_dot)",
                   "eta_dot[1] (y_dot)", "eta_dot[2] (psi_dot)")
REDUCED_STATES = ("eta[0] (x)", "eta[1] (y)", "eta[2] (psi)", "zeta[0] (u)", "zeta[2] (r)")


#: Smallest relative tolerance of the adaptive methods (SciPy raises anything below 2.2e-14).
MIN_RTOL = 1e-13


@dataclass(frozen=True)
class SimulationOptions:
    """How a run is integrated, validated on construction (errors name the option).

    Attributes
    ----------
    duration : float
        End time, s (runs start at t = 0).
    dt : float
        Step of the fixed-step schemes; first step of the adaptive ones (s).
    method : str
        One of :data:`wmrsim.sim.integrators.METHODS`; ``"semi-implicit-euler"``
        is the lecture's MATLAB recipe.
    output_dt : float or None
        Spacing of stored rows, a whole multiple of ``dt`` (s; None: every step).
    frame : {"body", "inertial"}
        Which form of the equations is integrated.
    implicit_damping : bool
        Integrate the viscous friction implicitly in the Euler schemes.
    rtol, atol : float
        Tolerances of the adaptive methods.
    engine : {"auto", "compiled", "python"}
        Where a fixed-step run executes (see :data:`ENGINES`).
    """

    duration: float = 10.0
    dt: float = 0.1
    method: str = "semi-implicit-euler"
    output_dt: float | None = None
    frame: str = "body"
    implicit_damping: bool = False
    rtol: float = 1e-8
    atol: float = 1e-10
    engine: str = "auto"

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise ConfigError("frame", self.frame, "'body' or 'inertial'")
        check_method(self.method, flag("implicit_damping", self.implicit_damping))
        if self.implicit_damping and self.frame != "body":
            raise ConfigError("implicit_damping", True, "False with frame 'inertial' (use 'body')")
        grid = TimeGrid.build(self.duration, self.dt, self.output_dt)
        set_ = object.__setattr__
        set_(self, "duration", grid.duration)
        set_(self, "dt", grid.dt)
        set_(self, "implicit_damping", bool(self.implicit_damping))
        if self.output_dt is not None:
            set_(self, "output_dt", float(self.output_dt))
        set_(self, "rtol", positive_number("rtol", self.rtol, "relative tolerance"))
        if self.rtol < MIN_RTOL:
            raise ConfigError("rtol", self.rtol, f"at least {MIN_RTOL:g} (SciPy's solvers cannot "
                              "resolve less than about 100 machine epsilons)")
        set_(self, "atol", positive_number("atol", self.atol, "absolute tolerance"))
        if self.engine not in ENGINES:
            raise ConfigError("engine", self.engine, "'auto', 'compiled' or 'python'")

    def grid(self, breakpoints: tuple[float, ...] = ()) -> TimeGrid:
        """The run's :class:`~wmrsim.sim.stepping.TimeGrid`, steps aligned to ``breakpoints``."""
        return TimeGrid.build(self.duration, self.dt, self.output_dt, breakpoints)


def _fastest_decay(stiff: np.ndarray) -> float:
    """Largest decay rate (1/s) of the linear damping ``x_dot = A x``: ``max Re eig(-A)``
    (infinite for a damping beyond floating point)."""
    if not np.all(np.isfinite(stiff)):
        return math.inf
    return float(np.max(np.linalg.eigvals(-stiff).real))


#: The Coulomb friction of a robot without it.
NO_COULOMB = (0.0, 0.0, 0.0)
#: Why the compiled kernels refuse a robot with Coulomb friction.
COULOMB_REFUSAL = "Coulomb friction (the compiled kernels hold viscous friction only)"


def coulomb_terms(robot: Robot) -> Callable[[float, float, float], tuple[float, float, float]]:
    """``(u, v, r) -> -c tanh(zeta / eps)`` (N, N, N m) for the scalar right-hand sides:
    :func:`~wmrsim.physics.equations.coulomb_friction` with the robot's levels, or zeros."""
    if not robot.has_coulomb:
        return lambda u, v, r: NO_COULOMB
    c_u, c_v, c_r = robot.coulomb
    inverse = 1.0 / robot.smoothing

    def coulomb(u: float, v: float, r: float) -> tuple[float, float, float]:
        f_u, f_v, f_r = equations.coulomb_friction(c_u, c_v, c_r, inverse, u, v, r)
        return float(f_u), float(f_v), float(f_r)

    return coulomb


def coulomb_notes(options: SimulationOptions, damping: np.ndarray, slope: np.ndarray
                  ) -> list[str]:
    """A note when ``dt`` is large for the Coulomb friction's slope at rest, ``slope``
    (``-D^-1 c / eps`` on the model's velocities, 1/s), which the implicit damping does not
    cover: alone with ``implicit_damping``, else with the linear ``damping``."""
    stiff = slope if options.implicit_damping else damping + slope
    return _stability_notes(options, stiff, "the decay rate with the Coulomb friction's slope "
                            "at rest (c / smoothing)", "a larger friction.smoothing, or method "
                            "radau")


def _stability_notes(options: SimulationOptions, stiff: np.ndarray | None, what: str,
                     remedy: str = "implicit_damping=True") -> list[str]:
    """A note when an explicit fixed-step scheme's dt is large for the model's damping
    ``stiff`` (``zeta_dot = stiff zeta + ...``, 1/s); ``remedy`` besides a smaller dt.

    An explicit adaptive method (rk45, rk23, dop853) on a problem so stiff that its
    stability alone would spend the evaluation budget is refused up front, naming
    ``method`` (it would run for minutes and then fail).
    """
    if stiff is None or not np.any(stiff):
        return []
    if options.method in EXPLICIT_ADAPTIVE:
        rate = _fastest_decay(stiff)
        needed = 6.0 * rate * options.duration / 3.0  # stages x steps at the stability limit
        if needed > MAX_EVALUATIONS:
            raise ConfigError("method", options.method, f"an implicit method (radau or bdf) "
                              f"for this stiff problem: {options.method} would need about "
                              f"{needed:.2g} right-hand-side evaluations (its fastest decay is "
                              f"{rate:.3g} 1/s over {options.duration:g} s; the limit is "
                              f"{MAX_EVALUATIONS:.0e})")
        return []
    if options.method not in FIXED_STEP \
            or (options.implicit_damping and remedy == "implicit_damping=True"):
        return []
    if remedy == "implicit_damping=True" and not FIXED_STEP[options.method].supports_implicit:
        remedy = "method radau (implicit, adaptive)"
    rate = _fastest_decay(stiff)
    stiffness, limit = options.dt * rate, FIXED_STEP[options.method].decay_limit
    if stiffness < limit:
        return []
    return [
        f"dt * {what} = {stiffness:.3g} >= {limit:g} ({options.method}'s limit): dt = "
        f"{options.dt} s is large for the friction and explicit friction may oscillate or "
        f"diverge; use dt < {limit / rate:.3g} s or {remedy}"
    ]


#: Explicit adaptive methods: their step is bounded by stability on a stiff problem.
EXPLICIT_ADAPTIVE = ("rk45", "rk23", "dop853")
#: A run whose energy balance misses by more than this fraction of its largest energy flow
#: is warned about: the integration, not the physics, made the difference (the lecture's
#: semi-implicit Euler at dt = 0.1 s misses by up to 1 %, first order in dt).
BALANCE_WARNING = 0.05


def _balance_notes(trajectory: Trajectory) -> list[str]:
    """A note when the works integrated with the run do not close the energy balance."""
    if not trajectory.work or len(trajectory) < 2:
        return []
    energy = trajectory.kinetic_energy
    scale = max([float(np.abs(values).max()) for values in trajectory.work.values()]
                + [float(np.abs(energy).max())])
    miss = float(np.abs(trajectory.energy_residual).max())
    if not np.isfinite(miss) or miss <= BALANCE_WARNING * scale + 1e-12:
        return []
    return [f"the energy balance misses by {miss:.3g} J, {100 * miss / scale:.3g} % of the "
            f"largest energy flow: the integration is inaccurate ({trajectory.method} at this "
            "dt); a smaller dt, or an implicit or adaptive method"]


def _warn(notes: list[str]) -> None:
    for note in notes:
        warnings.warn(note, WmrsimWarning, stacklevel=4)


#: Why a run under a speed loop names no steady state.
SPEED_LOOP_STEADY = ("none: a speed loop decides it (its set-point, where the voltage limit "
                     "allows it and ki > 0)")
#: Exceptions of the numerics that a run reports as a failed run, never as a traceback.
NUMERICAL_ERRORS = (np.linalg.LinAlgError, FloatingPointError, OverflowError, ZeroDivisionError)


def numerical_failure(error: Exception, robot: Robot, eta0: np.ndarray, zeta0: np.ndarray,
                      method: str) -> SimulationError:
    """A :class:`SimulationError` for a run whose arithmetic failed (a singular matrix, an
    overflow), keeping the initial state as its one-row trajectory."""
    text = (f"the numerics failed ({type(error).__name__}: {str(error)[:200]}): the values are "
            "beyond what floating point can carry; check the robot's parameters, the input "
            "and dt")
    start = Trajectory(np.zeros(1), eta0[None], zeta0[None], np.zeros((1, 3)), np.zeros((1, 3)),
                       robot=robot, method=method, status="failed", message=text)
    return SimulationError(text, time=0.0, step=0, component=None, trajectory=start)


def initial_state(eta0: ArrayLike, zeta0: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The start ``(eta0, zeta0)`` checked: finite, and within the blow-up limit."""
    eta0 = np.array(finite_vector("eta0", eta0, 3, "[x m, y m, psi rad]"))
    zeta0 = np.array(finite_vector("zeta0", zeta0, 3, "[u m/s, v m/s, r rad/s]"))
    check_start("eta0", eta0)
    check_start("zeta0", zeta0)
    return eta0, zeta0


@dataclass(frozen=True)
class KernelSpec:
    """What the compiled kernels take of a model (:mod:`wmrsim.sim.kernels`).

    Attributes
    ----------
    parameters : ndarray (15,)
        The parameter vector of :mod:`wmrsim.physics.equations` (its ``D^-1``
        entries the model's: a differential drive's carry the constraint).
    stiff : ndarray (3, 3)
        The linear friction part of ``zeta_dot`` (1/s), for implicit damping.
    form : tuple
        The input as ``(kind, times, values)``, read by
        :func:`wmrsim.sim.inputs.input_at` (up to four channels).
    tyres : tuple of float or None
        Tyre friction added to the input at every stage (17 numbers,
        :func:`wmrsim.physics.equations.tyre_wrench`), if any.
    motors : tuple of float or None
        DC motors (64 numbers, :func:`wmrsim.physics.equations.motor_drive`):
        then ``form`` is their commands (volts, duty cycles or wheel-speed
        set-points, one channel per wheel), not a wrench.
    drive_states : tuple of (int, str)
        The motors' own states (inductance currents, speed-loop integrals) in
        the reference path's order: each one's slot in the kernels' ``q``
        (:data:`~wmrsim.physics.equations.MOTOR_STATES`) and its name. Empty
        for motors without states (the kernels then carry none).
    """

    parameters: np.ndarray
    stiff: np.ndarray
    form: tuple[int, np.ndarray, np.ndarray]
    tyres: tuple[float, ...] | None = None
    motors: tuple[float, ...] | None = None
    drive_states: tuple[tuple[int, str], ...] = ()

    def own_states(self, drive: np.ndarray) -> np.ndarray:
        """The drive's own states as the reference path holds them, from the kernels' rows
        ``drive`` (..., MOTOR_STATES): shape (..., len(drive_states))."""
        return drive[..., [slot for slot, _ in self.drive_states]]

    def state_name(self, index: int) -> str:
        """The name of the kernels' state component ``index``: 0-5 the body's
        ``[x, y, psi, u, v, r]``, 6 + j the motors' ``q[j]``."""
        if index < 6:
            return BODY_STATES[index]
        return next(name for slot, name in self.drive_states if slot == index - 6)


class Model(ABC):
    """A robot model with one way to run it: :meth:`simulate`.

    Attributes
    ----------
    robot : Robot
        The body: mass, inertia, centre of mass, viscous friction.
    layout : WheelLayout or None
        The wheels that drive it, if any.
    label : str
        What the model is, in words, for messages ("the differential drive").
    """

    robot: Robot
    layout: WheelLayout | None = None
    label: str = "the model"

    @abstractmethod
    def check(self, eta0: ArrayLike, zeta0: ArrayLike, options: SimulationOptions
              ) -> tuple[np.ndarray, np.ndarray]:
        """Validate the initial state and refuse options this model does not honour.

        Returns the initial pose and body velocity as arrays. Raises
        :class:`~wmrsim.errors.ConfigError` naming ``eta0``, ``zeta0`` or the option.
        """

    def simulate(self, eta0: ArrayLike = (0.0, 0.0, 0.0), zeta0: ArrayLike = (0.0, 0.0, 0.0),
                 options: SimulationOptions | None = None, *, name: str = "") -> Trajectory:
        """Forward dynamics from ``(eta0, zeta0)`` (m, m, rad; m/s, m/s, rad/s).

        Raises
        ------
        ConfigError
            For a bad initial state or an option the model does not honour.
        SimulationError
            When the run blows up; its ``trajectory`` holds the run up to the
            last good step. A numerical exception left inside the run (a
            singular matrix, an overflow) is reported the same way.
        """
        options = SimulationOptions() if options is None else options
        if not isinstance(options, SimulationOptions):
            raise ConfigError("options", options, "a wmrsim.SimulationOptions, e.g. "
                              "SimulationOptions(duration=10.0, dt=0.01)")
        eta0, zeta0 = self.check(eta0, zeta0, options)
        try:
            with np.errstate(all="ignore"):  # a blow-up is reported, not warned about
                trajectory = self._simulate(eta0, zeta0, options, name)
        except NUMERICAL_ERRORS as error:
            raise numerical_failure(error, self.robot, eta0, zeta0, options.method) from None
        notes = _balance_notes(trajectory)
        _warn(notes)
        return replace(trajectory, warnings=(*trajectory.warnings, *notes)) if notes \
            else trajectory

    @abstractmethod
    def _simulate(self, eta0: np.ndarray, zeta0: np.ndarray, options: SimulationOptions,
                  name: str) -> Trajectory:
        """The run itself, from a checked initial state."""

    def constant_wrench(self) -> np.ndarray | None:
        """The body wrench when it is a known constant (N, N, N m), else None."""
        return None

    def steady_state(self, guess: ArrayLike) -> tuple[np.ndarray | None, str]:
        """The body velocity the run tends to under a constant input, and why when none.

        Returns ``(zeta, "")`` (m/s, m/s, rad/s) or ``(None, reason)``: the input
        varies, or no balance exists (a friction-free component).
        """
        return None, "none: the input varies"

    def _balance(self, residual: Callable[[np.ndarray], np.ndarray], guess: np.ndarray
                 ) -> tuple[np.ndarray | None, str]:
        if not np.all(np.asarray(self.robot.viscous) > 0) and self._frictionless_balance():
            return None, "none: no friction on every component, so no balance in general"
        zeta = balance_velocity(residual, guess, 1.0 + float(np.abs(residual(guess)).max()))
        return (zeta, "") if zeta is not None else (None, "none: no balance found")

    def _frictionless_balance(self) -> bool:
        """True when a missing viscous component leaves the balance undetermined."""
        return True

    def check_storage(self, options: SimulationOptions) -> None:
        """Refuse, before anything is allocated, a run whose stored rows would not fit.

        The estimate counts the trajectory's 13 columns, up to three signals per
        wheel, a motor drive's signals (four per wheel, four totals), its own
        states and the six works, and two more copies on the way to a file.
        """
        rows = options.grid().rows
        columns = 13 + (0 if self.layout is None else 3 * len(self.layout))
        source = _wheel_source(getattr(self, "wrench", None)) or getattr(self, "wheel_torques",
                                                                         None)
        if hasattr(source, "kernel_motors"):  # a motor drive
            columns += 4 * len(self.layout) + 4 + source.size + 6
        check_memory(3.0 * 8 * rows * columns, "output_dt",
                     f"storing {rows:,} rows of {columns} columns",
                     "store fewer rows: a larger output_dt (a multiple of dt) or a shorter "
                     "duration")

    def kernel_spec(self) -> KernelSpec | None:
        """The model as the compiled kernels run it, or None when they cannot (then only
        the reference path runs it, and batches refuse it: :meth:`kernel_refusal` says why)."""
        return None

    def kernel_refusal(self) -> str:
        """Why the compiled kernels cannot run this model, "" when they can."""
        return "" if self.kernel_spec() is not None else "a model without a compiled kernel"

    def compiled_trajectory(self, times: np.ndarray, states: np.ndarray, taus: np.ndarray,
                            accels: np.ndarray, own: np.ndarray | None = None,
                            work: dict[str, np.ndarray] | None = None, **meta: object
                            ) -> Trajectory:
        """A trajectory from the kernels' stored rows (``states`` (rows, 6), the wrench
        and ``zeta_dot`` at each, ``own``, the drive's own states as
        :meth:`KernelSpec.own_states` gives them, if it has any, and the works the
        kernels integrated, by name, if they kept them), with the model's own signals."""
        raise NotImplementedError  # pragma: no cover - models with a kernel_spec override it

    def _named_works(self, works: dict[str, np.ndarray] | None) -> dict[str, np.ndarray]:
        """The kernels' works (:data:`~wmrsim.sim.kernels.KERNEL_WORKS`) under this model's
        :meth:`work_names`; none when the kernels kept none (the trajectory then integrates
        its stored rows by the trapezoid rule)."""
        return {} if works is None else {name: works[name] for name in self.work_names()}

    def _refuse(self, option: str, value: object, expected: str) -> ConfigError:
        return ConfigError(option, value, f"{expected} for {self.label}")


class RigidBody(Model):
    """The planar rigid body driven by a wrench: ``D zeta_dot + n(zeta) = tau - B zeta``.

    Parameters
    ----------
    robot : Robot
    wrench : Wrench, callable, array (3,) or None
        The applied wrench at B in body axes (N, N, N m): a built-in input of
        :mod:`wmrsim.sim.inputs`, a wheel drive of :mod:`wmrsim.sim.drives`,
        three numbers, any callable ``tau(t, eta, zeta)``, or None (no input).
    """

    label = "the rigid body"

    def __init__(self, robot: Robot, wrench: Wrench | WrenchFunction | ArrayLike | None = None
                 ) -> None:
        if not isinstance(robot, Robot):
            raise ConfigError("robot", type(robot).__name__, "a wmrsim.Robot")
        self.robot = robot
        self.wrench = as_wrench(wrench)
        self.layout = getattr(self.wrench, "layout", None)

    # -- the equations as first-order problems

    def body_frame_problem(self) -> OdeProblem:
        """State ``x = [eta, zeta, s, W]``; ``x_dot = [J(psi) zeta, D^-1 (tau - n - B zeta),
        s_dot, P]``.

        ``s`` are the drive's own states (motor currents, speed-loop integrators;
        none for a plain wrench), ``W`` the work channels of :meth:`work_names`
        (J), integrated with the motion so the energy balance holds to the
        integrator's accuracy. The friction ``-D^-1 B zeta`` is the constant
        stiff part offered to the implicit Euler variants.
        """
        robot, source = self.robot, self.states()
        evaluate, _ = self._evaluator()
        p, b = parameter_vector(robot), robot.viscous
        coulomb = coulomb_terms(robot)
        k = 0 if source is None else source.size

        def position_rate(x: np.ndarray) -> np.ndarray:
            return body_to_inertial(x[2], x[3:6])

        if _wheel_source(self.wrench) is None:  # a plain wrench: one array of floats
            wrench = self.wrench

            def rhs(t: float, x: np.ndarray) -> np.ndarray:
                tau = wrench(t, x[:3], x[3:6])
                _, _, psi, u, v, r = x[:6].tolist()
                f_x, f_y, m_z = float(tau[0]), float(tau[1]), float(tau[2])
                c_u, c_v, c_r = coulomb(u, v, r)
                return np.array((*equations.body_rates(p, math.cos(psi), math.sin(psi), u, v, r,
                                                       f_x + c_u, f_y + c_v, m_z + c_r),
                                 f_x * u + f_y * v + m_z * r,
                                 c_u * u + c_v * v + c_r * r
                                 - (b[0] * u * u + b[1] * v * v + b[2] * r * r)))
        else:
            def rhs(t: float, x: np.ndarray) -> np.ndarray:
                eta, zeta, s = x[:3], x[3:6], x[6:6 + k]
                tau, powers = evaluate(t, eta, zeta, s)
                _, _, psi, u, v, r = x[:6].tolist()
                c_u, c_v, c_r = coulomb(u, v, r)
                body = equations.body_rates(p, math.cos(psi), math.sin(psi), u, v, r,
                                            float(tau[0]) + c_u, float(tau[1]) + c_v,
                                            float(tau[2]) + c_r)
                friction = c_u * u + c_v * v + c_r * r - (b[0] * u * u + b[1] * v * v
                                                          + b[2] * r * r)
                own = source.rate(t, eta, zeta, s) if k else NO_STATE
                return np.concatenate([body, own, powers[:1], [friction], powers[1:]])

        return OdeProblem(rhs, 3, position_rate, self._stiff(self.friction_block()),
                          self._state_names(BODY_STATES), len(self.work_names()))

    def states(self) -> TorqueSource | None:
        """The wheel-torque source behind the wrench when it has states of its own, else None."""
        source = _wheel_source(self.wrench)
        return source if source is not None and source.size else None

    def _evaluator(self) -> tuple[Callable[..., tuple[np.ndarray, np.ndarray]],
                                  tuple[str, ...]]:
        """``evaluate(t, eta, zeta, s) -> (tau, powers)`` and the powers' work names: a wheel
        drive's own, or for any other wrench its power ``tau . zeta``."""
        wrench = self.wrench
        if isinstance(wrench, WheelDrive | SkidSteerDrive):
            return wrench.evaluate, wrench.power_names

        def evaluate(t: float, eta: np.ndarray, zeta: np.ndarray, s: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
            tau = wrench(t, eta, zeta)
            return tau, np.array([tau[0] * zeta[0] + tau[1] * zeta[1] + tau[2] * zeta[2]])

        return evaluate, ("W_input",)

    def work_names(self) -> tuple[str, ...]:
        """The work channels a run integrates (J): ``W_input`` (the wrench's or the wheels'
        work), ``W_viscous`` (<= 0), then the drive's own (``W_tyres``; the motors'
        ``W_electrical``, ``W_copper``, ``W_gearbox``)."""
        names = self._evaluator()[1]
        return (names[0], "W_viscous", *names[1:])

    def _stiff(self, block: np.ndarray) -> np.ndarray:
        """The stiff matrix of ``[eta, velocities, s, W]``: ``block`` for the velocities, the
        source's own linear part for its states, none for the works."""
        source = self.states()
        k = 0 if source is None else source.size
        size = 6 + k + len(self.work_names())
        stiff = np.zeros((size, size))
        stiff[3:6, 3:6] = block
        if k:
            stiff[6:6 + k, 6:6 + k] = source.state_stiffness()
        return stiff

    def _state_names(self, names: tuple[str, ...]) -> tuple[str, ...]:
        source = self.states()
        own = () if source is None else source.state_names
        return (*names, *own, *(f"{name} (work, J)" for name in self.work_names()))

    def inertial_frame_problem(self) -> OdeProblem:
        """State ``[eta, eta_dot, s, W]``; ``x_dot = [eta_dot, D_eta^-1 (tau_eta - n_eta +
        J tau_f), s_dot, P]`` (``s`` and ``W`` as in :meth:`body_frame_problem`)."""
        robot, source = self.robot, self.states()
        evaluate, _ = self._evaluator()
        k = 0 if source is None else source.size

        def rhs(t: float, x: np.ndarray) -> np.ndarray:
            eta, eta_dot, s = x[:3], x[3:6], x[6:6 + k]
            zeta = inertial_to_body(eta[2], eta_dot)
            tau, powers = evaluate(t, eta, zeta, s)
            eta_ddot = inertial_forward_dynamics(robot, eta, eta_dot,
                                                 inertial_wrench(eta[2], tau))
            own = source.rate(t, eta, zeta, s) if k else NO_STATE
            return np.concatenate([eta_dot, eta_ddot, own, powers[:1],
                                   [friction_wrench(robot, zeta) @ zeta], powers[1:]])

        return OdeProblem(rhs, 3, lambda x: x[3:6], None, self._state_names(INERTIAL_STATES),
                          len(self.work_names()))

    def friction_block(self) -> np.ndarray:
        """``-D^-1 B`` (1/s): the linear friction part of ``zeta_dot`` (with motors, ``B``
        includes the back-EMF's ``H^T diag(eta N^2 k_t k_e / R) H``)."""
        source = _wheel_source(self.wrench)
        damping = self.robot.damping_matrix
        if source is not None:
            damping = damping + source.body_damping()
        return -inverse_mass_matrix(self.robot) @ damping

    def stability_notes(self, options: SimulationOptions) -> list[str]:
        """What a fixed-step run at ``options.dt`` should know about its damping (and its
        drive's own states: a motor's ``R / L``; the Coulomb friction's slope)."""
        return _stability_notes(options, self._stiff(self.friction_block())[3:, 3:],
                                "lambda_max(D^-1 B)") or self._coulomb_notes(options)

    def _coulomb_notes(self, options: SimulationOptions, extra: np.ndarray | None = None
                       ) -> list[str]:
        """:func:`coulomb_notes` for the body's velocities (``extra``: more linear damping,
        1/s, e.g. the tyres')."""
        if not self.robot.has_coulomb:
            return []
        damping = self.friction_block() if extra is None else self.friction_block() + extra
        return coulomb_notes(options, damping,
                             -inverse_mass_matrix(self.robot) @ self.robot.coulomb_slope)

    # -- running

    def _compiled_eligible(self, options: SimulationOptions) -> bool:
        return (options.method in SCHEME_CODES and options.frame == "body"
                and self.kernel_spec() is not None)

    def kernel_refusal(self) -> str:
        if self.kernel_spec() is not None:
            return ""
        if self.robot.has_coulomb:
            return COULOMB_REFUSAL
        source = _wheel_source(self.wrench)
        if source is not None:
            return kernel_refusal(source)
        return "an input given as a callable"

    def kernel_spec(self) -> KernelSpec | None:
        if self.robot.has_coulomb:
            return None
        motors = self.wrench.kernel_motors()
        if motors is None:
            form = self.wrench.kernel_form()
            return None if form is None else KernelSpec(
                parameter_vector(self.robot), self.friction_block(), form,
                self.wrench.kernel_tyres())
        form, values, drive_states = motors
        return KernelSpec(parameter_vector(self.robot), self.friction_block(), form,
                          self.wrench.kernel_tyres(), values, drive_states)

    def compiled_trajectory(self, times: np.ndarray, states: np.ndarray, taus: np.ndarray,
                            accels: np.ndarray, own: np.ndarray | None = None,
                            work: dict[str, np.ndarray] | None = None, **meta: object
                            ) -> Trajectory:
        trajectory = Trajectory(times, states[:, :3], states[:, 3:], accels, taus,
                                robot=self.robot, jumps=tuple(self.wrench.breakpoints),
                                work=work or {}, **meta)
        if hasattr(self.wrench, "signals"):  # wheel drives: spin rates, torques, tyre forces
            trajectory = replace(trajectory, extra=self.wrench.signals(
                trajectory.t, trajectory.eta, trajectory.zeta, own))
        return trajectory

    def check(self, eta0: ArrayLike, zeta0: ArrayLike, options: SimulationOptions
              ) -> tuple[np.ndarray, np.ndarray]:
        if options.engine == "compiled" and not self._compiled_eligible(options):
            why = self.kernel_refusal() or (
                f"method {options.method}" if options.method not in SCHEME_CODES
                else f"frame {options.frame}")
            raise self._refuse(
                "engine", options.engine,
                f"'auto' or 'python' here ({why}): the compiled path covers the fixed-step "
                "methods in the body frame with a built-in input (a wrench: constant, "
                "piecewise, sine or table; wheel torques: constant, piecewise or table within "
                "the limits; DC motors commanded by volts, duty cycles or wheel speeds given "
                "as such a schedule)",
            )
        self.check_storage(options)
        self.stability_notes(options)  # refuses an explicit adaptive method on a stiff problem
        return initial_state(eta0, zeta0)

    def _use_compiled(self, options: SimulationOptions, n_steps: int) -> bool:
        """Whether the compiled kernels run this simulation (see :data:`ENGINES`)."""
        if options.engine == "python" or not self._compiled_eligible(options):
            return False
        if options.engine == "compiled" or n_steps >= COMPILED_MIN_STEPS:
            return True
        if _wheel_source(self.wrench) is not None:  # short wheel-drive runs keep their works
            return False
        kernels = sys.modules.get("wmrsim.sim.kernels")  # loaded earlier in this process?
        spec = self.kernel_spec()
        return kernels is not None and kernels.is_loaded(spec.form[0], spec.tyres is not None)

    def _simulate(self, eta0: np.ndarray, zeta0: np.ndarray, options: SimulationOptions,
                  name: str) -> Trajectory:
        grid = options.grid(self.wrench.breakpoints)
        notes = self.stability_notes(options)
        _warn(notes)
        meta = {"method": options.method, "name": name, "frame": options.frame}
        compiled = self._use_compiled(options, grid.n_steps)
        if compiled:
            from wmrsim.sim import kernels  # imports numba: only runs that use the kernels pay

            times, states, taus, accels, own, works, failure = kernels.run_body(
                self.kernel_spec(), options.method, options.implicit_damping,
                np.concatenate([eta0, zeta0]), grid)
            message = f"{options.method} (compiled): {grid.n_steps} steps of dt = {grid.dt} s"

            def build(**more: object) -> Trajectory:
                return self.compiled_trajectory(times, states, taus, accels, own,
                                                work=self._named_works(works), **meta, **more)
        else:
            source = self.states()
            start = np.concatenate([NO_STATE if source is None else source.initial(),
                                    np.zeros(len(self.work_names()))])
            if options.frame == "body":
                problem, x0 = self.body_frame_problem(), np.concatenate([eta0, zeta0, start])
            else:
                problem = self.inertial_frame_problem()
                x0 = np.concatenate([eta0, body_to_inertial(eta0[2], zeta0), start])
            run = integrate_problem(problem, options.method, x0, grid,
                                    implicit=options.implicit_damping, rtol=options.rtol,
                                    atol=options.atol)
            failure, message = run.failure, run.message

            def build(**more: object) -> Trajectory:
                trajectory = self._trajectory(run.times, run.states, **meta, **more)
                if not hasattr(self.wrench, "signals"):
                    return trajectory
                source = self.states()  # wheel speeds, torques, ... (a failed run's too)
                own = None if source is None else run.states[:, 6:6 + source.size]
                return replace(trajectory, extra=self.wrench.signals(
                    trajectory.t, trajectory.eta, trajectory.zeta, own))
        if failure is not None:
            raise failure.error(build(warnings=tuple(notes)))
        trajectory = build(message=message)
        energy_notes = self._energy_notes(trajectory)
        _warn(energy_notes)
        notes += energy_notes
        return replace(trajectory, warnings=tuple(notes)) if notes else trajectory

    def _trajectory(self, times: np.ndarray, states: np.ndarray, frame: str, **meta: object
                    ) -> Trajectory:
        """Rebuild body velocities, wrenches and accelerations at the stored states."""
        source = self.states()
        k = 0 if source is None else source.size
        eta, velocity, own = states[:, :3], states[:, 3:6], states[:, 6:6 + k]
        works = dict(zip(self.work_names(), states[:, 6 + k:].T, strict=True))
        zeta = velocity if frame == "body" else inertial_to_body(eta[:, 2], velocity)
        if source is None:
            tau = np.array([self.wrench(t, e, z) for t, e, z in zip(times, eta, zeta,
                                                                    strict=True)])
        else:
            tau = np.array([self.wrench(t, e, z, s) for t, e, z, s in zip(times, eta, zeta, own,
                                                                          strict=True)])
        tau = tau.reshape(len(times), 3)
        zeta_dot = forward_dynamics(self.robot, zeta, tau)
        return Trajectory(times, eta, zeta, zeta_dot, tau, robot=self.robot, frame=frame,
                          work=works, **meta)

    def _energy_notes(self, trajectory: Trajectory) -> list[str]:
        if not self.wrench.is_zero or self.robot.has_friction or len(trajectory) < 2:
            return []
        energy = kinetic_energy(self.robot, trajectory.zeta)
        if energy[0] <= 0.0:
            return []
        growth = (np.max(energy) - energy[0]) / energy[0]
        if growth <= ENERGY_GROWTH_WARNING:
            return []
        return [
            f"kinetic energy grew by {100 * growth:.3g} % with no input and no friction: "
            f"method {trajectory.method!r} adds energy at this dt; use rk4 or a smaller dt"
        ]

    def constant_wrench(self) -> np.ndarray | None:
        wrench = self.wrench
        return np.array(wrench.value) if isinstance(wrench, ConstantWrench) else None

    def steady_state(self, guess: ArrayLike) -> tuple[np.ndarray | None, str]:
        """The balance ``tau(zeta) = n(zeta) + B zeta`` of a constant input: a constant
        wrench, or a wheel drive under a constant command (its wrench depends on the
        velocity: motors' back-EMF, tyre forces)."""
        guess = finite_vector("guess", guess, 3, "[u m/s, v m/s, r rad/s]")
        tau = self.constant_wrench()
        if tau is not None:
            zeta = steady_state(self.robot, tau, guess=guess)
            return (zeta, "") if zeta is not None else (
                None, "none: no friction on every component, so no balance in general")
        source = _wheel_source(self.wrench)
        reason = _no_steady_state(source)
        if reason:
            return None, reason
        robot, wrench = self.robot, self.wrench

        def residual(zeta: np.ndarray) -> np.ndarray:
            return (coriolis_vector(robot, zeta) - friction_wrench(robot, zeta)
                    - wrench.steady_wrench(zeta))

        return self._balance(residual, guess)

    def _frictionless_balance(self) -> bool:
        return not isinstance(self.wrench, SkidSteerDrive) and not np.any(
            _wheel_source(self.wrench).body_damping())  # tyres or back-EMF damp it


def _no_steady_state(source: TorqueSource | None) -> str:
    """Why a wheel-driven run has no steady state to name ("" when its balance decides it):
    an input that varies, or a speed loop (whose set-point is reached only where the voltage
    limit allows it and its integrator acts)."""
    if source is None or not source.is_constant:
        return "none: the input varies"
    return SPEED_LOOP_STEADY if getattr(source, "loop", None) is not None else ""


def _wheel_model_compiled(model: Model, options: SimulationOptions, n_steps: int) -> bool:
    """Whether a wheel model runs compiled: when asked, or eligible and long (>=
    COMPILED_MIN_STEPS steps); shorter runs stay on the reference path, whose integrated
    works close the energy balance exactly, whatever this process compiled before."""
    if options.engine == "python" or not model._compiled_eligible(options):
        return False
    return options.engine == "compiled" or n_steps >= COMPILED_MIN_STEPS


def _wheel_source(wrench: Wrench) -> TorqueSource | None:
    """The wheel-torque source of a wheel drive's wrench; None for other wrenches."""
    source = getattr(wrench, "wheel_torques", None)
    return source if isinstance(source, TorqueSource) else None


def _with_wheels(robot: Robot, layout: WheelLayout, law: TorqueLaw) -> Robot:
    """The body with its spinning wheels' (and motors' rotors') inertia in the mass matrix."""
    if not isinstance(robot, Robot):
        raise ConfigError("robot", type(robot).__name__, "a wmrsim.Robot")
    return with_drive_train(robot, layout, getattr(law, "motors", None))


class HolonomicDrive(RigidBody):
    """The rigid body driven by omni or mecanum wheels: ``tau = H^T tau_w`` (:class:`WheelDrive`).

    ``torques``: constant wheel torques (N m, one per wheel) or a callable /
    schedule ``(t, eta, zeta) -> (n,)``, clipped to the wheels' limits, or a
    :class:`~wmrsim.sim.motors.MotorDrive`. A constant, piecewise or table
    schedule within the limits, and motors commanded by a schedule, also run
    on the compiled kernels (``engine="compiled"``, or ``auto`` from 20 000
    steps).
    """

    label = "the holonomic wheel drive"

    def __init__(self, robot: Robot, layout: WheelLayout,
                 torques: ArrayLike | Callable[..., ArrayLike]) -> None:
        drive = WheelDrive(layout, torques)
        super().__init__(_with_wheels(robot, layout, drive.wheel_torques), drive)

    def _use_compiled(self, options: SimulationOptions, n_steps: int) -> bool:
        return _wheel_model_compiled(self, options, n_steps)


class SkidSteer(RigidBody):
    """The rigid body with the tyre contact forces of a skid-steer robot (:class:`SkidSteerDrive`).

    ``torques`` as for :class:`HolonomicDrive`; ``friction`` the tyre model.
    Torques given as a constant, piecewise or table schedule within the
    limits, and motors commanded by a schedule, also run on the compiled
    kernels (``engine="compiled"``, or ``auto`` from 20 000 steps), which add
    the tyres' friction (:func:`~wmrsim.physics.equations.tyre_wrench`) to
    ``H^T tau_w`` at every stage and integrate the works with the motion.
    """

    label = "the skid-steer drive"

    def __init__(self, robot: Robot, layout: WheelLayout,
                 torques: ArrayLike | Callable[..., ArrayLike],
                 friction: SkidFriction | None = None) -> None:
        drive = SkidSteerDrive(robot, layout, torques, friction)
        super().__init__(_with_wheels(robot, layout, drive.wheel_torques), drive)

    def _use_compiled(self, options: SimulationOptions, n_steps: int) -> bool:
        return _wheel_model_compiled(self, options, n_steps)

    def stability_notes(self, options: SimulationOptions) -> list[str]:
        """The tyres' damping at zero slip (:func:`contact_damping`) joins the body's."""
        drive = self.wrench
        tyres = inverse_mass_matrix(self.robot) @ contact_damping(drive.layout, drive.loads,
                                                                   drive.friction)
        return _stability_notes(options, self._stiff(self.friction_block() - tyres)[3:, 3:],
                                "the tyres' decay rate at zero slip (mu N / smoothing)",
                                "a larger wheels.smoothing, or method radau") \
            or self._coulomb_notes(options, -tyres)


class SlidingDifferential(SkidSteer):
    """A differential drive whose tyres may slide: the skid-steer's friction model on its
    two wheels (:class:`SkidSteerDrive`, loads from
    :func:`~wmrsim.physics.skid_steer.contact_loads`), in the full 3-DOF equations.

    The alternative to the no-slip :class:`DifferentialDrive` once its lateral
    force passes ``mu m g``; as the tyres' stiffness ``mu N / smoothing`` grows,
    a gentle run approaches the no-slip one.
    """

    label = "the differential drive on tyre friction"


#: A start's sideways speed within this fraction of (1 m/s + |u|) counts as none (round-off).
NO_SLIP_TOLERANCE = 1e-9


class DifferentialDrive(Model):
    """A differential drive whose wheels cannot slide sideways (SPEC, "No lateral slip").

    Parameters
    ----------
    robot : Robot
        Body parameters (any centre-of-mass offset); ``viscous`` acts on u and r.
    layout : WheelLayout
        A differential layout (:func:`wmrsim.physics.wheels.differential`): wheel 1 left.
    torques : array (2,) or callable
        Wheel torques ``[tau_1, tau_2]`` (left, right; N m), constant or
        ``torques(t, eta, zeta)`` (a schedule or a control law).
    form : {"reduced", "multiplier"}
        The state ``(eta, u, r)`` of the reduced model, or the full 3-DOF
        state with the lateral ground force as a Lagrange multiplier.
    mu : float, optional
        Friction coefficient of the tyres; with it, ``|F_lat| > mu m g`` warns
        (or raises :class:`SimulationError` with ``stop_on_slip``).
    stabilisation : float
        Baumgarte rate ``alpha`` of the multiplier form, 1/s.

    Runs carry the extras ``F_lat`` (N), ``phidot_1``, ``phidot_2`` (rad/s),
    ``tau_w_1``, ``tau_w_2`` (N m), and ``drift`` (``|v|``, m/s) for the
    multiplier form. Only the body frame exists for this model (``frame:
    inertial`` is refused). The reduced form with torques given as a constant,
    piecewise or table schedule within the wheels' limits, or with DC motors
    commanded by such a schedule, also runs on the compiled kernels
    (``engine="compiled"``, or ``auto`` from 20 000 steps): the rigid body's
    kernels with ``S (S^T D S)^-1 S^T`` in the place of ``D^-1``
    (:func:`~wmrsim.physics.differential.constrained_inverse`); the works of
    a motor run are integrated with it, those of a torque schedule are then
    the trapezoid integrals of the stored powers.
    """

    label = "the differential drive"

    def __init__(self, robot: Robot, layout: WheelLayout,
                 torques: ArrayLike | Callable[..., ArrayLike], *, form: str = "reduced",
                 mu: float | None = None, stop_on_slip: bool = False,
                 stabilisation: float = 20.0) -> None:
        if not isinstance(robot, Robot):
            raise ConfigError("robot", type(robot).__name__, "a wmrsim.Robot")
        self.layout = check_differential_layout(layout)
        if form not in FORMS:
            raise ConfigError("form", form, "'reduced' or 'multiplier'")
        self.form = form
        self.mu = None if mu is None else positive_number("mu", mu, "a friction coefficient")
        self.stop_on_slip = flag("stop_on_slip", stop_on_slip)
        if self.stop_on_slip and self.mu is None:
            raise ConfigError("stop_on_slip", True, "a friction coefficient mu to compare the "
                              "lateral force with (or stop_on_slip false)")
        self.alpha = positive_number("stabilisation", stabilisation, "1/s")
        self.wheel_torques: TorqueLaw = torque_law(layout, torques)
        self.robot = _with_wheels(robot, layout, self.wheel_torques)
        self._h_t = layout.spin_matrix.T

    def check(self, eta0: ArrayLike, zeta0: ArrayLike, options: SimulationOptions
              ) -> tuple[np.ndarray, np.ndarray]:
        if options.frame != "body":
            raise self._refuse("frame", options.frame, "'body': the no-slip constraint is "
                               "written in body axes")
        if options.engine == "compiled" and not self._compiled_eligible(options):
            why = self.kernel_refusal() or f"method {options.method}"
            raise self._refuse("engine", options.engine, f"'auto' or 'python' here ({why}): the "
                               "compiled path covers the reduced form with a fixed-step method "
                               "and wheel torques given as a constant, piecewise or table "
                               "schedule within the wheels' limits, or DC motors commanded by "
                               "such a schedule")
        self.check_storage(options)
        self.stability_notes(options)  # refuses an explicit adaptive method on a stiff problem
        eta0, zeta0 = initial_state(eta0, zeta0)
        if abs(zeta0[1]) > NO_SLIP_TOLERANCE * (1.0 + abs(zeta0[0])):
            raise ConfigError("zeta0[1]", float(zeta0[1]),
                              "0: the wheels of a differential drive do not slide sideways")
        zeta0[1] = 0.0  # round-off of a start taken from a reference (J^T eta_dot) is no slip
        return eta0, zeta0

    def _problem(self) -> OdeProblem:
        """``x = [eta, u, r, s]`` (reduced) or ``[eta, zeta, s]`` (multiplier), ``s`` the
        torque source's own states (motor currents, speed-loop integrators)."""
        robot, torques, h_t, alpha = self.robot, self.wheel_torques, self._h_t, self.alpha
        k, extra = torques.size, torques.body_damping()
        reduced = self.form == "reduced"
        width = 2 if reduced else 3
        works = self.work_names()

        def velocity(x: np.ndarray) -> np.ndarray:
            return np.array([x[3], 0.0, x[4]]) if reduced else x[3:6]

        def rhs(t: float, x: np.ndarray) -> np.ndarray:
            eta, zeta, s = x[:3], velocity(x), x[3 + width:3 + width + k]
            tau_w, electrical = torques.evaluate(t, eta, zeta, s)
            tau = h_t @ tau_w
            if reduced:
                accel = reduced_acceleration(robot, zeta[0], zeta[2], tau[0], tau[2])
            else:
                accel, _ = constrained_acceleration(robot, alpha, zeta, tau)
            own = torques.rate(t, eta, zeta, s) if k else NO_STATE
            return np.concatenate([body_to_inertial(x[2], zeta), accel, own,
                                   [tau_w @ (h_t.T @ zeta), friction_wrench(robot, zeta) @ zeta],
                                   electrical])

        size = 3 + width + k + len(works)
        stiff = np.zeros((size, size))
        stiff[3:3 + width, 3:3 + width] = (reduced_damping(robot, extra) if reduced
                                           else constrained_damping(robot, alpha, extra))
        if k:
            stiff[3 + width:3 + width + k, 3 + width:3 + width + k] = torques.state_stiffness()
        names = (*(REDUCED_STATES if reduced else BODY_STATES), *torques.state_names,
                 *(f"{name} (work, J)" for name in works))
        return OdeProblem(rhs, 3, lambda x: body_to_inertial(x[2], velocity(x)), stiff, names,
                          len(works))

    def steady_state(self, guess: ArrayLike) -> tuple[np.ndarray | None, str]:
        """The balance of the reduced model on ``v = 0`` under a constant command:
        ``S^T (n(S nu) + B S nu - H^T tau_w(S nu)) = 0`` for ``nu = (u, r)``."""
        source = self.wheel_torques
        reason = _no_steady_state(source)
        if reason:
            return None, reason
        robot, h_t = self.robot, self._h_t

        def residual(nu: np.ndarray) -> np.ndarray:
            zeta = ALLOWED_VELOCITIES @ nu
            balance = (coriolis_vector(robot, zeta) - friction_wrench(robot, zeta)
                       - h_t @ source.steady_torques(zeta))
            return ALLOWED_VELOCITIES.T @ balance

        guess = finite_vector("guess", guess, 3, "[u m/s, v m/s, r rad/s]")
        nu, reason = self._balance(residual, guess[[0, 2]])
        return (None, reason) if nu is None else (ALLOWED_VELOCITIES @ nu, "")

    def _frictionless_balance(self) -> bool:
        viscous = np.asarray(self.robot.viscous)[[0, 2]]
        return bool(np.any(viscous <= 0)) and not np.any(self.wheel_torques.body_damping())

    def stability_notes(self, options: SimulationOptions, problem: OdeProblem | None = None
                        ) -> list[str]:
        """What a fixed-step run at ``options.dt`` should know about the model's damping
        (friction, back-EMF, Baumgarte term, a motor's ``R / L``)."""
        problem = self._problem() if problem is None else problem
        notes = _stability_notes(options, problem.stiff_matrix[3:, 3:],
                                 "the model's fastest decay rate")
        if notes or not self.robot.has_coulomb:
            return notes
        width = 2 if self.form == "reduced" else 3
        slope = -np.linalg.solve(reduced_mass_matrix(self.robot), ALLOWED_VELOCITIES.T
                                 @ self.robot.coulomb_slope @ ALLOWED_VELOCITIES)
        if width == 3:
            slope = ALLOWED_VELOCITIES @ slope @ ALLOWED_VELOCITIES.T
        return coulomb_notes(options, problem.stiff_matrix[3:3 + width, 3:3 + width], slope)

    def work_names(self) -> tuple[str, ...]:
        """The work channels a run integrates (J): the wheels' work ``W_input``,
        ``W_viscous``, then the motors' (``W_electrical``, ``W_copper``, ``W_gearbox``)."""
        return ("W_input", "W_viscous", *self.wheel_torques.power_names)

    def _compiled_eligible(self, options: SimulationOptions) -> bool:
        return options.method in SCHEME_CODES and self.kernel_spec() is not None

    def kernel_refusal(self) -> str:
        if self.form != "reduced":
            return "the multiplier form (the kernels run the reduced form)"
        if self.robot.has_coulomb:
            return COULOMB_REFUSAL
        return kernel_refusal(self.wheel_torques)

    def kernel_spec(self) -> KernelSpec | None:
        """The reduced model as the rigid body's kernels run it: ``S (S^T D S)^-1 S^T`` in
        the place of ``D^-1``, torque schedules within the limits as ``H^T tau_w``."""
        source = self.wheel_torques
        motors = source.kernel_motors() if hasattr(source, "kernel_motors") else None
        form, values, drive_states = (schedule_wrench_form(source, self._h_t), None, ()) \
            if motors is None else motors
        if self.form != "reduced" or form is None or self.robot.has_coulomb:
            return None
        stiff = (ALLOWED_VELOCITIES @ reduced_damping(self.robot, source.body_damping())
                 @ ALLOWED_VELOCITIES.T)
        return KernelSpec(reduced_parameter_vector(self.robot), stiff, form, motors=values,
                          drive_states=drive_states)

    def compiled_trajectory(self, times: np.ndarray, states: np.ndarray, taus: np.ndarray,
                            accels: np.ndarray, own: np.ndarray | None = None,
                            work: dict[str, np.ndarray] | None = None, **meta: object
                            ) -> Trajectory:
        # tau = H^T tau_w has rank 2 (F_y = 0): the wheel torques from (F_x, M_z) exactly
        tau_w = np.linalg.solve(self._h_t[[0, 2]], taus[:, [0, 2]].T).T
        return self._with_signals(times, states[:, :3], states[:, 3:], accels, taus, tau_w,
                                  np.zeros((len(times), 0)) if own is None else own,
                                  work or {},
                                  jumps=tuple(getattr(self.wheel_torques, "breakpoints", ())),
                                  **meta)

    def _use_compiled(self, options: SimulationOptions, n_steps: int) -> bool:
        return _wheel_model_compiled(self, options, n_steps)

    def _run_compiled(self, eta0: np.ndarray, zeta0: np.ndarray, options: SimulationOptions,
                      grid: TimeGrid, notes: list[str], name: str) -> Trajectory:
        """The reduced model on the rigid body's kernels (:meth:`kernel_spec`)."""
        from wmrsim.sim import kernels  # imports numba: only runs that use the kernels pay

        times, states, taus, accels, own, works, failure = kernels.run_body(
            self.kernel_spec(), options.method, options.implicit_damping,
            np.concatenate([eta0, zeta0]), grid)
        message = (f"reduced model, {options.method} (compiled): {grid.n_steps} steps of "
                   f"dt = {grid.dt} s")
        trajectory = self.compiled_trajectory(times, states, taus, accels, own,
                                              work=self._named_works(works),
                                              method=options.method, name=name,
                                              message=message, warnings=tuple(notes))
        if failure is not None:
            raise failure.error(trajectory)
        return trajectory

    def _simulate(self, eta0: np.ndarray, zeta0: np.ndarray, options: SimulationOptions,
                  name: str) -> Trajectory:
        grid = options.grid(getattr(self.wheel_torques, "breakpoints", ()))
        problem = self._problem()
        notes = self.stability_notes(options, problem)
        _warn(notes)
        if self._use_compiled(options, grid.n_steps):
            trajectory = self._run_compiled(eta0, zeta0, options, grid, notes, name)
            return self._checked_slip(trajectory)
        velocity = zeta0[[0, 2]] if self.form == "reduced" else zeta0
        start = np.concatenate([eta0, velocity, self.wheel_torques.initial(),
                                np.zeros(len(self.work_names()))])
        run = integrate_problem(problem, options.method, start, grid,
                                implicit=options.implicit_damping, rtol=options.rtol,
                                atol=options.atol)
        trajectory = self._assemble(run.times, run.states, method=options.method, name=name,
                                    message=f"{self.form} model, {run.message}",
                                    warnings=tuple(notes))
        if run.failure is not None:
            raise run.failure.error(trajectory)
        return self._checked_slip(trajectory)

    def _checked_slip(self, trajectory: Trajectory) -> Trajectory:
        """The run with the slip note added when ``mu`` is given and ``|F_lat| > mu m g``."""
        if self.mu is not None:
            note = self._slip_note(trajectory)
            if note is not None:
                trajectory = replace(trajectory, warnings=(*trajectory.warnings, note))
        return trajectory

    def _assemble(self, times: np.ndarray, states: np.ndarray, **meta: object) -> Trajectory:
        """Body velocities, wrenches, accelerations and wheel signals at the stored states."""
        robot, layout = self.robot, self.layout
        eta = states[:, :3]
        k, first = self.wheel_torques.size, 5 if self.form == "reduced" else 6
        if self.form == "reduced":
            zeta = np.column_stack([states[:, 3], np.zeros(len(times)), states[:, 4]])
        else:
            zeta = states[:, 3:6]
        own = states[:, first:first + k]
        work = dict(zip(self.work_names(), states[:, first + k:].T, strict=True))
        tau_w = np.array([self.wheel_torques(t, e, z, s) for t, e, z, s in
                          zip(times, eta, zeta, own, strict=True)]).reshape(-1, 2)
        tau = layout.wrench(tau_w)
        if self.form == "reduced":
            nu_dot = np.array([reduced_acceleration(robot, z[0], z[2], f[0], f[2])
                               for z, f in zip(zeta, tau, strict=True)]).reshape(-1, 2)
            zeta_dot = nu_dot @ ALLOWED_VELOCITIES.T
        else:
            zeta_dot = np.array([constrained_acceleration(robot, self.alpha, z, f)[0]
                                 for z, f in zip(zeta, tau, strict=True)]).reshape(-1, 3)
        return self._with_signals(times, eta, zeta, zeta_dot, tau, tau_w, own, work, **meta)

    def _with_signals(self, times: np.ndarray, eta: np.ndarray, zeta: np.ndarray,
                      zeta_dot: np.ndarray, tau: np.ndarray, tau_w: np.ndarray, own: np.ndarray,
                      work: dict[str, np.ndarray], **meta: object) -> Trajectory:
        """The trajectory with the wheel signals: ``F_lat``, spin rates, wheel torques, the
        torque source's own signals and (multiplier form) the drift ``|v|``."""
        spins = self.layout.spin_rates(zeta)
        extra = {"F_lat": lateral_force(self.robot, zeta, zeta_dot, tau)}
        extra.update(zip(wheel_columns("phidot", 2), spins.T, strict=True))
        extra.update(zip(wheel_columns("tau_w", 2), tau_w.T, strict=True))
        extra.update(self.wheel_torques.signals(times, eta, zeta, own))
        if self.form == "multiplier":
            extra["drift"] = np.abs(zeta[:, 1])
        return Trajectory(times, eta, zeta, zeta_dot, tau, robot=self.robot, extra=extra,
                          work=work, **meta)

    def _slip_note(self, trajectory: Trajectory) -> str | None:
        """Warn (and return the text) or raise when ``|F_lat| > mu m g``; None when it holds."""
        grip = self.mu * self.robot.mass * GRAVITY
        over = np.flatnonzero(np.abs(trajectory.extra["F_lat"]) > grip)
        if over.size == 0:
            return None
        first = over[0]
        text = (f"no-slip assumption broken at t = {trajectory.t[first]:.4g} s: the lateral "
                f"force {trajectory.extra['F_lat'][first]:.4g} N exceeds mu m g = {grip:.4g} N; "
                "the wheels would skid (slow down, turn wider, or let them slide: "
                "wheels.contact: friction, SlidingDifferential)")
        if self.stop_on_slip:  # the run ends at the first row that slips
            kept = trajectory.head(first + 1, status="failed", message=text)
            raise SimulationError(text, time=float(trajectory.t[first]), step=int(first),
                                  component="F_lat", trajectory=kept)
        warnings.warn(text, WmrsimWarning, stacklevel=3)
        return text

