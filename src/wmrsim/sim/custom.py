"""The custom-model protocol: ``D(p) zeta_dot + bias(p, eta, zeta) = tau``.

A user's own equations of motion run through :func:`wmrsim.simulate` (and
every integrator) as a :class:`CustomModel`: a constant mass matrix ``D(p)``
(3 x 3, symmetric positive definite; kg, kg m, kg m^2) and a bias
``bias(p, eta, zeta)`` (3,) that holds every other term of the equations, the
Coriolis and centripetal vector ``n(zeta)`` and any friction (N, N, N m), both
functions of the parameter vector ``p`` (the values of :attr:`CustomModel.parameters`,
in their order). :meth:`wmrsim.symbolic.Derivation.model` builds one from a
symbolic derivation (a point mass, viscous terms, spinning wheels added); any
pair of Python functions will do::

    D zeta_dot + bias(p, eta, zeta) = tau,    eta_dot = J(psi) zeta

The mass matrix is constant in body axes, as it is for any planar body whose
parts are fixed to it (wheels spin about body-fixed axles: their share
``H^T diag(J) H`` is constant too); the bias carries the state dependence.
The run integrates the works of the wrench (``W_input``) and of the bias
(``W_viscous``: ``zeta^T n(zeta) = 0`` for the Coriolis part, so this is the
friction's), so ``T = 1/2 zeta^T D zeta`` balances them exactly.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError, Text, quote
from wmrsim.physics.dynamics import mass_matrix as body_mass_matrix
from wmrsim.physics.equations import BODY_STATES
from wmrsim.physics.kinematics import body_to_inertial
from wmrsim.physics.robot import Robot
from wmrsim.sim.inputs import Wrench, WrenchFunction, as_wrench
from wmrsim.sim.integrators import OdeProblem
from wmrsim.sim.models import Model, SimulationOptions, initial_state
from wmrsim.sim.stepping import integrate_problem
from wmrsim.sim.trajectory import Trajectory
from wmrsim.validation import call_user, user_vector

#: The range of a custom mass matrix's largest entry (SI: kg, kg m, kg m^2).
MIN_MASS_SCALE, MAX_MASS_SCALE = 1e-9, 1e12
#: The works a custom model's run integrates (J).
CUSTOM_WORKS = ("W_input", "W_viscous")


@dataclass(frozen=True, eq=False)
class CustomModel:
    """A model of one's own for :func:`wmrsim.simulate`: ``D(p) zeta_dot + bias(p, eta, zeta)
    = tau`` in body axes.

    Parameters
    ----------
    mass_matrix : callable or array (3, 3)
        ``D(p)``: the constant mass matrix (kg, kg m, kg m^2; symmetric positive
        definite), or a function of the parameter vector ``p`` returning it.
    bias : callable
        ``bias(p, eta, zeta) -> (3,)`` (N, N, N m): every term besides ``D zeta_dot``
        and the applied wrench, i.e. ``n(zeta)`` plus friction. ``eta`` is the
        pose (m, m, rad), ``zeta`` the body velocity (m/s, m/s, rad/s).
    parameters : mapping of str to float
        The model's parameters by name; ``p`` is their values in this order.
    robot : Robot, optional
        The body for drawing (its footprint) and the run's record. Its own mass
        matrix must be contained in ``D`` (``D - D_robot`` positive semi-definite):
        the trajectory records the rest as the robot's ``drive_inertia``, so its
        kinetic energy is the model's. Default: a stand-in whose mass matrix is ``D``.
    name : str
        What the model is, for messages ("a custom model").

    Examples
    --------
    A body with quadratic drag, ``bias = n(zeta) + c |zeta| zeta``:

    >>> import numpy as np, wmrsim
    >>> body = wmrsim.Robot(mass=10.0, inertia=0.1)
    >>> drag = wmrsim.CustomModel(
    ...     wmrsim.mass_matrix(body),
    ...     lambda p, eta, zeta: wmrsim.coriolis_vector(body, zeta) + p[0] * np.abs(zeta) * zeta,
    ...     parameters={"c": 2.0}, robot=body)
    >>> run = wmrsim.simulate(drag, wrench=[2.0, 0.0, 0.0], duration=60.0, dt=0.05, method="rk4")
    >>> round(float(run.zeta[-1, 0]), 2)     # 2 N = c u^2 at u = 1 m/s
    1.0
    >>> bool(abs(run.energy_residual).max() < 1e-6)   # T balances the wrench's and drag's work
    True
    """

    mass_matrix: Callable[[np.ndarray], ArrayLike] | ArrayLike
    bias: Callable[[np.ndarray, np.ndarray, np.ndarray], ArrayLike]
    parameters: Mapping[str, float] = field(default_factory=dict)
    robot: Robot | None = None
    name: str = "a custom model"

    def __post_init__(self) -> None:
        if not callable(self.bias):
            raise ConfigError("bias", type(self.bias).__name__, "a function bias(p, eta, zeta) "
                              "returning 3 numbers (N, N, N m)")
        if not isinstance(self.parameters, Mapping) or not all(
                isinstance(key, str) for key in self.parameters):
            raise ConfigError("parameters", self.parameters, "a mapping of names to numbers")
        values = {}
        for key, value in self.parameters.items():
            try:
                number = float(value) if isinstance(value, numbers.Real) and not isinstance(
                    value, bool | np.bool_) else math.nan
            except OverflowError:  # an int beyond floating point
                number = math.inf
            if not math.isfinite(number):
                raise ConfigError(f"parameters[{key!r}]", value, "a finite number")
            values[key] = number
        object.__setattr__(self, "parameters", values)
        if self.robot is not None and not isinstance(self.robot, Robot):
            raise ConfigError("robot", type(self.robot).__name__, "a wmrsim.Robot or None")

    @property
    def values(self) -> np.ndarray:
        """The parameter vector ``p`` (read-only)."""
        p = np.array(list(self.parameters.values()), dtype=float)
        p.setflags(write=False)
        return p

    def matrix(self) -> np.ndarray:
        """``D(p)``, checked: 3 x 3, finite, symmetric and positive definite."""
        expected = ("a symmetric positive definite 3 x 3 mass matrix (kg, kg m, kg m^2) "
                    f"of finite numbers, its largest entry from {MIN_MASS_SCALE:g} to "
                    f"{MAX_MASS_SCALE:g}")
        if callable(self.mass_matrix):
            try:
                raw = self.mass_matrix(self.values)
            except Exception as error:
                raise ConfigError("mass_matrix", Text(
                    f"a function that raised {type(error).__name__}: {quote(str(error))}"),
                    "a function D(p) of the parameter vector p returning a 3 x 3 matrix"
                ) from error
        else:
            raw = self.mass_matrix
        try:
            d = np.array(raw, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError("mass_matrix", raw, expected) from None
        if d.shape != (3, 3) or not np.all(np.isfinite(d)):
            raise ConfigError("mass_matrix", raw, expected)
        scale = float(np.abs(d).max())
        if not MIN_MASS_SCALE <= scale <= MAX_MASS_SCALE \
                or np.abs(d - d.T).max() > 1e-12 * scale:
            raise ConfigError("mass_matrix", d.tolist(), expected)
        smallest = float(np.linalg.eigvalsh(0.5 * (d + d.T)).min())
        if smallest <= 0.0:
            raise ConfigError("mass_matrix", d.tolist(), f"{expected} (its smallest "
                              f"eigenvalue is {smallest:.3g})")
        if smallest <= 1e-12 * scale:
            raise ConfigError("mass_matrix", d.tolist(), "a mass matrix whose eigenvalues lie "
                              "within 12 orders of magnitude of each other (this one's are "
                              f"{smallest:.3g} and up to {scale:.3g}: ill-conditioned)")
        return 0.5 * (d + d.T)

    def recorded_robot(self, d: np.ndarray) -> Robot:
        """The robot the trajectory records: :attr:`robot` with the rest of ``D`` as its
        ``drive_inertia``, or a stand-in whose mass matrix is ``D``."""
        if self.robot is None:
            share = 0.5 * float(np.linalg.eigvalsh(d).min())
            base = Robot(mass=share, inertia=share)
        else:
            base = replace(self.robot, drive_inertia=None)
        rest = d - body_mass_matrix(base)
        scale = float(np.abs(d).max())
        if np.linalg.eigvalsh(rest).min() < -1e-9 * scale:
            raise ConfigError("robot", base, "a body whose own mass matrix the model's contains "
                              "(D - D_robot positive semi-definite), or None")
        if np.abs(rest).max() <= 1e-12 * scale:
            return base
        # remove the round-off that would make the rest's smallest eigenvalue negative
        w, v = np.linalg.eigh(rest)
        return replace(base, drive_inertia=(v * np.maximum(w, 0.0)) @ v.T)


class CustomBody(Model):
    """The :class:`CustomModel` as a run: ``zeta_dot = D^-1 (tau - bias(p, eta, zeta))``.

    Body frame only; every integrator of :data:`wmrsim.sim.integrators.METHODS`
    (``implicit_damping`` refused: the model's friction is inside its bias).
    """

    def __init__(self, model: CustomModel,
                 wrench: Wrench | WrenchFunction | ArrayLike | None = None) -> None:
        if not isinstance(model, CustomModel):
            raise ConfigError("model", type(model).__name__, "a wmrsim.CustomModel")
        self.model = model
        self.label = model.name
        self.d = model.matrix()
        self.d_inv = np.linalg.inv(self.d)
        self.robot = model.recorded_robot(self.d)
        self.wrench = as_wrench(wrench)
        if getattr(self.wrench, "layout", None) is not None:
            raise ConfigError("wrench", type(self.wrench).__name__, "a body wrench (three "
                              "numbers, a built-in input or a callable tau(t, eta, zeta)) for "
                              f"{self.label}: wheel drives add their own terms; put them in "
                              "the model (e.g. wmrsim.symbolic.derive(wheels=...))")

    def check(self, eta0: ArrayLike, zeta0: ArrayLike, options: SimulationOptions
              ) -> tuple[np.ndarray, np.ndarray]:
        if options.frame != "body":
            raise self._refuse("frame", options.frame, "'body'")
        if options.implicit_damping:
            raise self._refuse("implicit_damping", True, "False (the friction is in the bias)")
        if options.engine == "compiled":
            raise self._refuse("engine", "compiled", "'auto' or 'python' (the compiled "
                               "kernels run the built-in models)")
        eta0, zeta0 = initial_state(eta0, zeta0)
        self.bias_at(0.0, eta0, zeta0)  # a bias that cannot be evaluated fails here, by name
        self.check_storage(options)
        return eta0, zeta0

    def bias_at(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        """The model's bias at the state (N, N, N m), checked."""
        model = self.model
        raw = call_user("bias", lambda _, e, z: model.bias(model.values, e, z), t, eta, zeta,
                        expected="a function bias(p, eta, zeta) returning 3 numbers")
        return user_vector("bias", raw, 3, t, "3 finite numbers (N, N, N m)")

    def problem(self) -> OdeProblem:
        """State ``x = [eta, zeta, W_input, W_viscous]``."""
        d_inv, wrench, bias_at = self.d_inv, self.wrench, self.bias_at

        def rhs(t: float, x: np.ndarray) -> np.ndarray:
            eta, zeta = x[:3], x[3:6]
            tau = np.asarray(wrench(t, eta, zeta), dtype=float)
            bias = bias_at(t, eta, zeta)
            return np.concatenate([body_to_inertial(eta[2], zeta), d_inv @ (tau - bias),
                                   [tau @ zeta, -bias @ zeta]])

        return OdeProblem(rhs, 3, lambda x: body_to_inertial(x[2], x[3:6]), None,
                          (*BODY_STATES, *(f"{name} (work, J)" for name in CUSTOM_WORKS)),
                          len(CUSTOM_WORKS))

    def _simulate(self, eta0: np.ndarray, zeta0: np.ndarray, options: SimulationOptions,
                  name: str) -> Trajectory:
        grid = options.grid(self.wrench.breakpoints)
        run = integrate_problem(self.problem(), options.method,
                                np.concatenate([eta0, zeta0, np.zeros(len(CUSTOM_WORKS))]), grid,
                                rtol=options.rtol, atol=options.atol)

        def build(**more: Any) -> Trajectory:
            eta, zeta = run.states[:, :3], run.states[:, 3:6]
            tau = np.array([self.wrench(t, e, z) for t, e, z in zip(run.times, eta, zeta,
                                                                    strict=True)],
                           dtype=float).reshape(len(run.times), 3)
            bias = np.array([self.bias_at(t, e, z) for t, e, z in zip(run.times, eta, zeta,
                                                                      strict=True)],
                            dtype=float).reshape(len(run.times), 3)
            works = dict(zip(CUSTOM_WORKS, run.states[:, 6:].T, strict=True))
            return Trajectory(run.times, eta, zeta, (tau - bias) @ self.d_inv.T, tau,
                              robot=self.robot, method=options.method, frame="body",
                              name=name, work=works, **more)

        if run.failure is not None:
            raise run.failure.error(build())
        return build(message=f"{run.message} ({self.label})")
