"""One entry point for a run: :func:`simulate` returns a :class:`Trajectory`.

Forward dynamics integrates, in the body frame (default)::

    zeta_dot = D^-1 (tau - n(zeta) - B zeta),   eta_dot = J(psi) zeta

or, in the inertial frame, ``eta_ddot = D_eta^-1 (tau_eta - n_eta + J tau_friction)``
with the state ``[eta, eta_dot]``. Both describe the same motion.
:func:`simulate_kinematics` integrates the pose from given body velocities.
"""

from __future__ import annotations

import math
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from wmrsim import equations
from wmrsim.dynamics import (
    damping_rate,
    forward_dynamics,
    inertial_forward_dynamics,
    inertial_wrench,
    inverse_mass_matrix,
    kinetic_energy,
    parameter_vector,
)
from wmrsim.errors import ConfigError, SimulationError, WmrsimWarning
from wmrsim.inputs import Wrench, WrenchFunction, as_wrench
from wmrsim.integrators import ADAPTIVE, FIXED_STEP, SCHEME_CODES, OdeProblem, check_method
from wmrsim.kinematics import body_to_inertial, inertial_to_body
from wmrsim.robot import Robot
from wmrsim.trajectory import Trajectory
from wmrsim.validation import finite_vector, positive_number

#: A state component beyond this magnitude counts as a blow-up.
DIVERGENCE_LIMIT = 1e10
#: Relative growth of kinetic energy, with no input and no friction, that is warned about.
ENERGY_GROWTH_WARNING = 0.01
FRAMES = ("body", "inertial")
#: ``auto`` uses the compiled kernels where they apply and pay; ``python`` forces the reference.
ENGINES = ("auto", "compiled", "python")
#: Below this many steps ``auto`` runs the reference path unless the kernel is already loaded:
#: loading compiled code from numba's cache (~0.5 s) costs more than such a run in Python.
COMPILED_MIN_STEPS = 20_000

#: Names of the integrated state's components, per model, for error messages.
STATE_NAMES = {
    "body": ("eta[0] (x)", "eta[1] (y)", "eta[2] (psi)", "zeta[0] (u)", "zeta[1] (v)",
             "zeta[2] (r)"),
    "inertial": ("eta[0] (x)", "eta[1] (y)", "eta[2] (psi)", "eta_dot[0] (x_dot)",
                 "eta_dot[1] (y_dot)", "eta_dot[2] (psi_dot)"),
    "kinematic": ("eta[0] (x)", "eta[1] (y)", "eta[2] (psi)"),
    "reduced": ("eta[0] (x)", "eta[1] (y)", "eta[2] (psi)", "zeta[0] (u)", "zeta[2] (r)"),
}


def body_frame_problem(robot: Robot, wrench: Wrench) -> OdeProblem:
    """State ``x = [eta, zeta]``; ``x_dot = [J(psi) zeta, D^-1 (tau - n - B zeta)]``.

    The friction ``-D^-1 B zeta`` is the constant stiff part offered to the
    implicit Euler variants.
    """

    p = parameter_vector(robot)

    def position_rate(x: np.ndarray) -> np.ndarray:
        return body_to_inertial(x[2], x[3:])

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        tau = wrench(t, x[:3], x[3:])
        _, _, psi, u, v, r = x.tolist()
        return np.array(equations.body_rates(p, math.cos(psi), math.sin(psi), u, v, r,
                                             float(tau[0]), float(tau[1]), float(tau[2])))

    stiff = np.zeros((6, 6))
    stiff[3:, 3:] = -inverse_mass_matrix(robot) @ robot.damping_matrix
    return OdeProblem(rhs, 3, position_rate, stiff)


def inertial_frame_problem(robot: Robot, wrench: Wrench) -> OdeProblem:
    """State ``x = [eta, eta_dot]``; ``x_dot = [eta_dot, D_eta^-1 (tau_eta - n_eta + J tau_f)]``."""

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        eta, eta_dot = x[:3], x[3:]
        tau = wrench(t, eta, inertial_to_body(eta[2], eta_dot))
        eta_ddot = inertial_forward_dynamics(robot, eta, eta_dot, inertial_wrench(eta[2], tau))
        return np.concatenate([eta_dot, eta_ddot])

    return OdeProblem(rhs, 3, lambda x: x[3:], None)


@dataclass(frozen=True)
class TimeGrid:
    """Integration steps and stored rows of a run.

    ``n_steps`` steps of ``dt`` (the last one shorter when ``duration`` is not
    a multiple of ``dt``); every ``stride``-th step and the final one are stored.
    """

    duration: float
    dt: float
    stride: int
    breakpoints: tuple[float, ...] = ()

    @classmethod
    def build(
        cls, duration: float, dt: float, output_dt: float | None,
        breakpoints: tuple[float, ...] = (),
    ) -> TimeGrid:
        dt = positive_number("dt", dt, "s")
        duration = positive_number("duration", duration, "s")
        if duration < dt * (1 - 1e-12):
            raise ConfigError("duration", duration, f"a duration of at least dt = {dt} s")
        if output_dt is None:
            return cls(duration, dt, 1, breakpoints)
        output_dt = positive_number("output_dt", output_dt, "s")
        ratio = output_dt / dt
        stride = round(ratio)
        if stride < 1 or abs(ratio - stride) > 1e-9 * ratio:
            raise ConfigError(
                "output_dt", output_dt, f"a whole multiple of dt = {dt} s (e.g. {dt}, {2 * dt})"
            )
        return cls(duration, dt, stride, breakpoints)

    @property
    def n_steps(self) -> int:
        whole = math.floor(self.duration / self.dt + 1e-9)
        return whole + (1 if self.duration - whole * self.dt > 1e-9 * self.dt else 0)

    def step_times(self) -> np.ndarray:
        """Times of steps ``0 .. n_steps`` (s), each computed as ``i dt`` (no accumulation).

        A step time within 1e-9 dt of an input breakpoint is that breakpoint
        exactly, so a switch meant to fall on a step boundary does; the last
        time is ``duration``.
        """
        times = np.minimum(np.arange(self.n_steps + 1) * self.dt, self.duration)
        times[-1] = self.duration
        for b in self.breakpoints:
            times[np.abs(times - b) <= 1e-9 * self.dt] = b
        return times

    def stored(self, step: int) -> bool:
        return step % self.stride == 0 or step == self.n_steps

    def stored_steps(self) -> np.ndarray:
        """Indices of the stored steps: every ``stride``-th and the last."""
        steps = np.arange(0, self.n_steps + 1, self.stride)
        return steps if steps[-1] == self.n_steps else np.append(steps, self.n_steps)

    def output_times(self) -> np.ndarray:
        return self.step_times()[self.stored_steps()]


class _Divergence(Exception):
    """Where a run went bad: the step (adaptive: stored row), time, component and value."""

    def __init__(
        self, step: int, time: float, index: int, value: float, reason: str | None = None
    ) -> None:
        self.step, self.time, self.index, self.value = step, time, index, value
        self.reason = reason


def _first_bad(x: np.ndarray) -> int | None:
    """Index of the first non-finite or huge component of ``x``, else None."""
    bad = ~(np.abs(x) <= DIVERGENCE_LIMIT)
    return int(np.argmax(bad)) if bad.any() else None


def _integrate_fixed(
    problem: OdeProblem, method: str, x0: np.ndarray, grid: TimeGrid, implicit: bool
) -> tuple[np.ndarray, np.ndarray, _Divergence | None]:
    """Step a fixed-step scheme over ``grid``; return stored times, states and any blow-up."""
    scheme = FIXED_STEP[method]
    steppers: dict[float, Callable[[float, np.ndarray], np.ndarray]] = {}
    step_times = grid.step_times()
    times = step_times[grid.stored_steps()]
    states = np.empty((times.size, x0.size))
    states[0] = x0
    row, x = 1, x0
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(grid.n_steps):
            t = float(step_times[i])
            h = float(step_times[i + 1]) - t
            step = steppers.get(h)
            if step is None:
                step = steppers[h] = scheme.stepper(problem, h, implicit)
            x_next = step(t, x)
            bad = _first_bad(x_next)
            if bad is not None:
                if not grid.stored(i):
                    times[row], states[row] = t, x
                    row += 1
                return times[:row], states[:row], _Divergence(i + 1, t + h, bad, x_next[bad])
            x = x_next
            if grid.stored(i + 1):
                states[row] = x
                row += 1
    return times, states, None


def _integrate_adaptive(
    problem: OdeProblem, method: str, x0: np.ndarray, grid: TimeGrid, rtol: float, atol: float
) -> tuple[np.ndarray, np.ndarray, _Divergence | None, str]:
    """Integrate with :func:`scipy.integrate.solve_ivp`, reporting on the output grid."""
    import scipy.integrate  # imported here: slow to import, and fixed-step runs never need it

    def blow_up(t: float, x: np.ndarray) -> float:
        return DIVERGENCE_LIMIT - float(np.max(np.abs(x)))

    blow_up.terminal = True  # type: ignore[attr-defined]
    times = grid.output_times()
    with np.errstate(over="ignore", invalid="ignore"):
        solution = scipy.integrate.solve_ivp(
            problem.rhs, (0.0, grid.duration), x0, method=ADAPTIVE[method], t_eval=times,
            rtol=rtol, atol=atol, first_step=min(grid.dt, grid.duration), events=blow_up,
        )
    states = solution.y.T
    message = f"{method}: {solution.message} ({solution.nfev} right-hand-side evaluations)"
    if solution.status == 0 and np.all(np.abs(states) <= DIVERGENCE_LIMIT):
        return times, states, None, message
    good = np.all(np.abs(states) <= DIVERGENCE_LIMIT, axis=1)
    keep = int(np.argmin(good)) if not good.all() else states.shape[0]
    if solution.status == 1:  # the blow-up event fired: report the state where it did
        at, state = float(solution.t_events[0][-1]), solution.y_events[0][-1]
        index = int(np.argmax(np.abs(state)))
        failure = _Divergence(keep, at, index, float(state[index]))
    else:
        at = float(solution.t[keep - 1]) if keep else 0.0
        failure = _Divergence(keep, at, 0, float("nan"), reason=solution.message)
    return solution.t[:keep], states[:keep], failure, message


def integrate_problem(
    problem: OdeProblem, method: str, x0: np.ndarray, grid: TimeGrid, implicit: bool,
    rtol: float, atol: float,
) -> tuple[np.ndarray, np.ndarray, _Divergence | None, str]:
    """Integrate ``problem`` over ``grid``: stored times, states, any blow-up and a message."""
    if method in FIXED_STEP:
        times, states, failure = _integrate_fixed(problem, method, x0, grid, implicit)
        return times, states, failure, f"{method}: {grid.n_steps} steps of dt = {grid.dt} s"
    return _integrate_adaptive(problem, method, x0, grid, rtol, atol)


def _use_compiled(engine: str, method: str, frame: str, wrench: Wrench, n_steps: int) -> bool:
    """Whether the compiled kernels run this simulation (see :data:`ENGINES`)."""
    if engine not in ENGINES:
        raise ConfigError("engine", engine, "'auto', 'compiled' or 'python'")
    eligible = method in SCHEME_CODES and frame == "body" and wrench.kernel_form() is not None
    if engine == "compiled" and not eligible:
        raise ConfigError(
            "engine", engine,
            "'auto' or 'python' here: the compiled path covers the fixed-step methods in the "
            "body frame with a built-in input (constant, piecewise, sine or table)",
        )
    if engine == "python" or not eligible:
        return False
    if engine == "compiled" or n_steps >= COMPILED_MIN_STEPS:
        return True
    kernels = sys.modules.get("wmrsim.kernels")  # loaded earlier in this process?
    return kernels is not None and kernels.is_loaded(wrench.kernel_form()[0])


def _integrate_compiled(
    robot: Robot, wrench: Wrench, method: str, x0: np.ndarray, grid: TimeGrid, implicit: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, _Divergence | None]:
    """Run :func:`wmrsim.kernels.integrate_body`; return times, states, wrenches, accelerations."""
    from wmrsim import kernels  # imports numba: only runs that use the kernels pay for it

    step_times = grid.step_times()
    stored = grid.stored_steps()
    states = np.empty((stored.size, 6))
    taus, accels = np.empty((stored.size, 3)), np.empty((stored.size, 3))
    stiff = -inverse_mass_matrix(robot) @ robot.damping_matrix
    last = float(step_times[-1] - step_times[-2])
    solve, solve_last = kernels.implicit_solve(stiff, grid.dt), kernels.implicit_solve(stiff, last)
    kind, in_times, in_values = wrench.kernel_form()
    rows, bad_step, bad_index, bad_value = kernels.integrate_body(
        kernels.SCHEME_CODES[method], implicit, parameter_vector(robot), solve, solve_last, stiff,
        kind, np.ascontiguousarray(in_times), np.ascontiguousarray(in_values), x0, step_times,
        grid.stride, states, taus, accels,
    )
    for array in (states, taus, accels):
        array.setflags(write=False)  # handed to the Trajectory without a copy
    failure = None
    if bad_step >= 0:
        failure = _Divergence(bad_step, float(step_times[bad_step]), bad_index, bad_value)
    times = step_times[stored[:rows]]
    if failure is not None:  # the last row holds the last good state, stored or not
        times = np.append(step_times[stored[: rows - 1]], step_times[bad_step - 1])
    return times, states[:rows], taus[:rows], accels[:rows], failure


def _divergence_message(failure: _Divergence, frame: str) -> str:
    component = STATE_NAMES[frame][failure.index]
    if failure.reason is not None:
        return (
            f"the adaptive solver stopped after t = {failure.time:.6g} s: {failure.reason}; "
            "loosen rtol/atol, or try 'radau' or 'bdf' for a stiff problem"
        )
    return (
        f"simulation diverged at t = {failure.time:.6g} s (step {failure.step}): {component} "
        f"became {failure.value:.6g} (limit |x| <= {DIVERGENCE_LIMIT:g}); "
        "reduce dt, add friction or choose an implicit or adaptive method"
    )


def divergence_error(failure: _Divergence, frame: str,
                     trajectory: Trajectory | None = None) -> SimulationError:
    """The :class:`SimulationError` of a blow-up, keeping ``trajectory`` (marked failed)."""
    text = _divergence_message(failure, frame)
    if trajectory is not None:
        trajectory = replace(trajectory, status="failed", message=text)
    return SimulationError(text, time=failure.time, step=failure.step,
                           component=STATE_NAMES[frame][failure.index], trajectory=trajectory)


def _check_frame(frame: str) -> str:
    if frame not in FRAMES:
        raise ConfigError("frame", frame, "'body' or 'inertial'")
    return frame


def _trajectory(
    robot: Robot, wrench: Wrench, frame: str, times: np.ndarray, states: np.ndarray, **meta: object
) -> Trajectory:
    """Rebuild body velocities, wrenches and accelerations at the stored states."""
    eta = states[:, :3]
    zeta = states[:, 3:] if frame == "body" else inertial_to_body(eta[:, 2], states[:, 3:])
    tau = np.array([wrench(t, e, z) for t, e, z in zip(times, eta, zeta, strict=True)])
    tau = tau.reshape(len(times), 3)
    zeta_dot = forward_dynamics(robot, zeta, tau)
    return Trajectory(times, eta, zeta, zeta_dot, tau, robot=robot, frame=frame, **meta)


def _stability_warnings(robot: Robot, method: str, dt: float, implicit: bool) -> list[str]:
    if method not in FIXED_STEP or implicit or not robot.has_friction:
        return []
    stiffness = dt * damping_rate(robot)
    if stiffness < 1.0:
        return []
    return [
        f"dt * lambda_max(D^-1 B) = {stiffness:.3g} >= 1: dt = {dt} s is large for the "
        f"friction and explicit friction may oscillate or diverge; use dt < "
        f"{1.0 / damping_rate(robot):.3g} s or implicit_damping=True"
    ]


def _energy_warnings(robot: Robot, wrench: Wrench, trajectory: Trajectory) -> list[str]:
    if not wrench.is_zero or robot.has_friction or len(trajectory) < 2:
        return []
    energy = kinetic_energy(robot, trajectory.zeta)
    if energy[0] <= 0.0:
        return []
    growth = (np.max(energy) - energy[0]) / energy[0]
    if growth <= ENERGY_GROWTH_WARNING:
        return []
    return [
        f"kinetic energy grew by {100 * growth:.3g} % with no input and no friction: "
        f"method {trajectory.method!r} adds energy at this dt; use rk4 or a smaller dt"
    ]


def simulate(
    robot: Robot,
    eta0: ArrayLike = (0.0, 0.0, 0.0),
    zeta0: ArrayLike = (0.0, 0.0, 0.0),
    wrench: Wrench | WrenchFunction | ArrayLike | None = None,
    *,
    duration: float = 10.0,
    dt: float = 0.1,
    method: str = "semi-implicit-euler",
    output_dt: float | None = None,
    frame: str = "body",
    implicit_damping: bool = False,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    name: str = "",
    engine: str = "auto",
) -> Trajectory:
    """Forward dynamics of ``robot`` under ``wrench`` from the state ``(eta0, zeta0)``.

    Parameters
    ----------
    robot : Robot
        Mass, inertia, centre-of-mass offset and viscous friction.
    eta0 : array (3,)
        Initial pose ``[x, y, psi]`` (m, m, rad).
    zeta0 : array (3,)
        Initial body velocity ``[u, v, r]`` (m/s, m/s, rad/s).
    wrench : Wrench, callable, array (3,) or None
        Applied wrench ``[F_x, F_y, M_z]`` at B in body axes (N, N, N m):
        constant, a built-in input from :mod:`wmrsim.inputs`, or any callable
        ``tau(t, eta, zeta)``. None means no input.
    duration : float
        End time, s (the run starts at t = 0).
    dt : float
        Step of the fixed-step schemes; first step of the adaptive ones (s).
    method : str
        One of :data:`wmrsim.integrators.METHODS`. ``"semi-implicit-euler"``
        is the lecture's MATLAB recipe.
    output_dt : float, optional
        Spacing of stored rows, a multiple of ``dt`` (default: every step).
        The final state is always stored.
    frame : {"body", "inertial"}
        Which form of the equations is integrated.
    implicit_damping : bool
        Integrate the viscous friction implicitly in the Euler schemes,
        ``(D + dt B) zeta_next = D zeta + dt (tau - n(zeta))``.
    rtol, atol : float
        Tolerances of the adaptive methods.
    name : str
        Label stored in the trajectory.
    engine : {"auto", "compiled", "python"}
        ``auto`` runs the fixed-step methods in the body frame with a built-in
        input on compiled kernels (:mod:`wmrsim.kernels`) when the run has at
        least :data:`COMPILED_MIN_STEPS` steps or the kernel is already loaded
        in this process, and everything else (short runs, callables, adaptive
        methods, the inertial frame) on the reference path; the two agree to
        1e-12. ``python`` forces the reference path, ``compiled`` the kernels.

    Returns
    -------
    Trajectory

    Raises
    ------
    ConfigError
        For invalid options, naming the argument and the value.
    SimulationError
        When a state component becomes non-finite or exceeds 1e10; its
        ``trajectory`` attribute holds the run up to the last good step.

    Warns
    -----
    WmrsimWarning
        When ``dt * lambda_max(D^-1 B) >= 1`` for an explicit scheme, or when
        the kinetic energy grows by more than 1 % with no input and no friction.
    """
    if not isinstance(robot, Robot):
        raise ConfigError("robot", type(robot).__name__, "a wmrsim.Robot")
    frame = _check_frame(frame)
    method = check_method(method, implicit_damping)
    if implicit_damping and frame != "body":
        raise ConfigError("implicit_damping", True, "False with frame 'inertial' (use 'body')")
    wrench = as_wrench(wrench)
    grid = TimeGrid.build(duration, dt, output_dt, wrench.breakpoints)
    rtol = positive_number("rtol", rtol, "relative tolerance")
    atol = positive_number("atol", atol, "absolute tolerance")
    eta0 = finite_vector("eta0", eta0, 3, "[x m, y m, psi rad]")
    zeta0 = finite_vector("zeta0", zeta0, 3, "[u m/s, v m/s, r rad/s]")

    if frame == "body":
        problem, x0 = body_frame_problem(robot, wrench), np.concatenate([eta0, zeta0])
    else:
        problem = inertial_frame_problem(robot, wrench)
        x0 = np.concatenate([eta0, body_to_inertial(eta0[2], zeta0)])

    compiled = _use_compiled(engine, method, frame, wrench, grid.n_steps)
    notes = _stability_warnings(robot, method, grid.dt, implicit_damping)
    for note in notes:
        warnings.warn(note, WmrsimWarning, stacklevel=2)
    if compiled:
        times, states, taus, accels, failure = _integrate_compiled(
            robot, wrench, method, x0, grid, implicit_damping)
        message = f"{method} (compiled): {grid.n_steps} steps of dt = {grid.dt} s"

        def build(**meta: object) -> Trajectory:
            return Trajectory(times, states[:, :3], states[:, 3:], accels, taus, robot=robot,
                              frame=frame, **meta)
    else:
        times, states, failure, message = integrate_problem(
            problem, method, x0, grid, implicit_damping, rtol, atol
        )

        def build(**meta: object) -> Trajectory:
            return _trajectory(robot, wrench, frame, times, states, **meta)
    meta = {"method": method, "name": name}
    if failure is not None:
        raise divergence_error(failure, frame, build(warnings=tuple(notes), **meta))
    trajectory = build(message=message, **meta)
    if hasattr(wrench, "signals"):  # inputs with signals of their own, e.g. wheel speeds
        trajectory = replace(trajectory, extra=wrench.signals(trajectory.t, trajectory.eta,
                                                              trajectory.zeta))
    energy_notes = _energy_warnings(robot, wrench, trajectory)
    for note in energy_notes:
        warnings.warn(note, WmrsimWarning, stacklevel=2)
    return _with_warnings(trajectory, notes + energy_notes)


def _with_warnings(trajectory: Trajectory, notes: list[str]) -> Trajectory:
    if not notes:
        return trajectory
    return replace(trajectory, warnings=tuple(notes))


@dataclass(frozen=True, eq=False)
class PosePath:
    """Result of a kinematic simulation: times (s), poses (m, m, rad), body velocities."""

    t: np.ndarray
    eta: np.ndarray
    zeta: np.ndarray


def simulate_kinematics(
    eta0: ArrayLike,
    velocity: ArrayLike | Callable[[float], ArrayLike],
    *,
    duration: float = 10.0,
    dt: float = 0.1,
    method: str = "rk4",
    output_dt: float | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
) -> PosePath:
    """Forward differential kinematics: integrate ``eta_dot = J(psi) zeta(t)``.

    Parameters
    ----------
    eta0 : array (3,)
        Initial pose ``[x, y, psi]`` (m, m, rad).
    velocity : array (3,) or callable
        Body velocity ``[u, v, r]`` (m/s, m/s, rad/s), constant or ``zeta(t)``.
    duration, dt, output_dt, rtol, atol
        As in :func:`simulate`.
    method : str
        ``"euler"``, ``"rk4"`` or an adaptive method (there are no velocity
        states, so ``"semi-implicit-euler"`` does not apply).
    """
    method = check_method(method)
    if method == "semi-implicit-euler":
        raise ConfigError("method", method, "'euler', 'rk4' or an adaptive method for kinematics")
    grid = TimeGrid.build(duration, dt, output_dt)
    eta0 = finite_vector("eta0", eta0, 3, "[x m, y m, psi rad]")
    if callable(velocity):
        def zeta_of(t: float) -> np.ndarray:
            return finite_vector("velocity", velocity(t), 3, "[u m/s, v m/s, r rad/s]")
    else:
        constant = finite_vector("velocity", velocity, 3, "[u m/s, v m/s, r rad/s]")

        def zeta_of(t: float) -> np.ndarray:
            return constant

    def rhs(t: float, eta: np.ndarray) -> np.ndarray:
        return body_to_inertial(eta[2], zeta_of(t))

    problem = OdeProblem(rhs, 3, lambda eta: np.zeros(3), None)
    times, states, failure, _ = integrate_problem(problem, method, eta0, grid, False, rtol, atol)
    if failure is not None:
        raise divergence_error(failure, "kinematic")
    return PosePath(times, states, np.array([zeta_of(t) for t in times]))
