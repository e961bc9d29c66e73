"""The entry points of a run: :func:`simulate` and its two siblings.

:func:`simulate` integrates the rigid body under a wrench, in the body frame
(default)::

    zeta_dot = D^-1 (tau - n(zeta) - B zeta),   eta_dot = J(psi) zeta

or, in the inertial frame, ``eta_ddot = D_eta^-1 (tau_eta - n_eta + J tau_friction)``
with the state ``[eta, eta_dot]``. Both describe the same motion.
:func:`simulate_differential` runs a differential drive without lateral slip,
and :func:`simulate_kinematics` integrates the pose from given body velocities.
Each builds a model of :mod:`wmrsim.sim.models` and its
:class:`~wmrsim.sim.models.SimulationOptions`, and calls the model's ``simulate``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError
from wmrsim.physics.kinematics import body_to_inertial
from wmrsim.physics.robot import Robot
from wmrsim.physics.wheels import WheelLayout
from wmrsim.sim.custom import CustomBody, CustomModel
from wmrsim.sim.inputs import Wrench, WrenchFunction
from wmrsim.sim.integrators import OdeProblem, check_method
from wmrsim.sim.models import DifferentialDrive, RigidBody, SimulationOptions
from wmrsim.sim.stepping import TimeGrid, integrate_problem
from wmrsim.sim.trajectory import Trajectory
from wmrsim.validation import call_user, finite_vector, user_vector

#: Names of the pose state of :func:`simulate_kinematics`, for blow-up reports.
POSE_STATES = ("eta[0] (x)", "eta[1] (y)", "eta[2] (psi)")


def simulate(
    robot: Robot | CustomModel,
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
    robot : Robot or CustomModel
        Mass, inertia, centre-of-mass offset and viscous friction; or a model of
        one's own, ``D(p) zeta_dot + bias(p, eta, zeta) = tau``
        (:class:`~wmrsim.sim.custom.CustomModel`, the custom-model protocol:
        body frame, reference path).
    eta0 : array (3,)
        Initial pose ``[x, y, psi]`` (m, m, rad).
    zeta0 : array (3,)
        Initial body velocity ``[u, v, r]`` (m/s, m/s, rad/s).
    wrench : Wrench, callable, array (3,) or None
        Applied wrench ``[F_x, F_y, M_z]`` at B in body axes (N, N, N m):
        constant, a built-in input from :mod:`wmrsim.sim.inputs`, a wheel drive
        from :mod:`wmrsim.sim.drives`, or any callable ``tau(t, eta, zeta)``.
        None means no input (a free body).
    duration : float
        End time, s (the run starts at t = 0).
    dt : float
        Step of the fixed-step schemes; first step of the adaptive ones (s).
    method : str
        One of :data:`wmrsim.sim.integrators.METHODS`. ``"semi-implicit-euler"``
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
        input on compiled kernels (:mod:`wmrsim.sim.kernels`) when the run has
        at least :data:`~wmrsim.sim.models.COMPILED_MIN_STEPS` steps or the
        kernel is already loaded in this process, and everything else (short
        runs, callables, adaptive methods, the inertial frame) on the reference
        path; the two agree to 1e-12. ``python`` forces the reference path,
        ``compiled`` the kernels.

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
    model = CustomBody(robot, wrench) if isinstance(robot, CustomModel) \
        else RigidBody(robot, wrench)
    options = SimulationOptions(duration=duration, dt=dt, method=method, output_dt=output_dt,
                                frame=frame, implicit_damping=implicit_damping, rtol=rtol,
                                atol=atol, engine=engine)
    return model.simulate(eta0, zeta0, options, name=name)


def simulate_differential(
    robot: Robot,
    layout: WheelLayout,
    torques: ArrayLike | Callable[..., ArrayLike],
    eta0: ArrayLike = (0.0, 0.0, 0.0),
    velocity0: ArrayLike = (0.0, 0.0),
    *,
    duration: float = 10.0,
    dt: float = 0.01,
    method: str = "rk4",
    output_dt: float | None = None,
    implicit_damping: bool = False,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    form: str = "reduced",
    mu: float | None = None,
    stop_on_slip: bool = False,
    stabilisation: float = 20.0,
    name: str = "",
) -> Trajectory:
    """Simulate a differential drive from its wheel torques, without lateral slip.

    Builds a :class:`~wmrsim.sim.models.DifferentialDrive` (``robot``, ``layout``,
    ``torques``, ``form``, ``mu``, ``stop_on_slip`` and ``stabilisation`` are
    its parameters) and runs it from ``eta0`` (m, m, rad) and ``velocity0``,
    the initial ``(u, r)`` (m/s, rad/s): ``v`` starts, and stays, at zero.
    ``duration``, ``dt``, ``method``, ``output_dt``, ``implicit_damping``,
    ``rtol`` and ``atol`` are as in :func:`simulate`.

    Returns
    -------
    Trajectory
        With extras ``F_lat`` (N), ``phidot_1``, ``phidot_2`` (rad/s),
        ``tau_w_1``, ``tau_w_2`` (N m), and ``drift`` (``|v|``, m/s) for the
        multiplier form.
    """
    model = DifferentialDrive(robot, layout, torques, form=form, mu=mu,
                              stop_on_slip=stop_on_slip, stabilisation=stabilisation)
    u0, r0 = finite_vector("velocity0", velocity0, 2, "(u m/s, r rad/s)")
    options = SimulationOptions(duration=duration, dt=dt, method=method, output_dt=output_dt,
                                implicit_damping=implicit_damping, rtol=rtol, atol=atol)
    return model.simulate(eta0, (u0, 0.0, r0), options, name=name)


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
            expected = "a callable velocity(t) returning [u m/s, v m/s, r rad/s]"
            return user_vector("velocity", call_user("velocity", velocity, t, expected=expected),
                               3, t, expected)
    else:
        constant = finite_vector("velocity", velocity, 3, "[u m/s, v m/s, r rad/s]")

        def zeta_of(t: float) -> np.ndarray:
            return constant

    def rhs(t: float, eta: np.ndarray) -> np.ndarray:
        return body_to_inertial(eta[2], zeta_of(t))

    problem = OdeProblem(rhs, 3, lambda eta: np.zeros(3), None, POSE_STATES)
    run = integrate_problem(problem, method, eta0, grid, rtol=rtol, atol=atol)
    if run.failure is not None:
        raise run.failure.error()
    return PosePath(run.times, run.states, np.array([zeta_of(t) for t in run.times]))
