"""Time integrators: fixed-step schemes behind one small contract, and SciPy's adaptive ones.

The contract
------------
An integrator sees an :class:`OdeProblem`, never the robot model:

1. ``problem.rhs(t, x)`` returns ``x_dot`` for the state ``x`` (shape ``(n,)``).
2. ``x = [q, p]``: the first ``problem.n_position`` entries are positions
   ``q`` whose rate ``q_dot = problem.position_rate(x)`` depends on the
   velocities ``p``; partitioned schemes (semi-implicit Euler) use it.
3. ``problem.stiff_matrix``, when given, is a constant matrix ``A`` with
   ``rhs(t, x) = g(t, x) + A x``; schemes that support it integrate the
   ``A x`` part implicitly (linearly-implicit Euler), which removes the step
   limit of stiff viscous friction.
4. ``problem.state_names`` names the components of ``x`` for messages.

A fixed-step scheme has a ``name``, an ``order`` and ``stepper(problem, dt,
implicit)`` returning a function ``(t, x) -> x_next``; the stepper may
precompute what depends only on ``dt``. :data:`FIXED_STEP` and
:data:`ADAPTIVE` are the name registries used by the API, scenario files and
the command line.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wmrsim.errors import ConfigError

Rhs = Callable[[float, np.ndarray], np.ndarray]
Step = Callable[[float, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class OdeProblem:
    """A first-order system ``x_dot = rhs(t, x)`` with the structure some schemes exploit."""

    rhs: Rhs
    n_position: int
    position_rate: Callable[[np.ndarray], np.ndarray]
    stiff_matrix: np.ndarray | None = None
    state_names: tuple[str, ...] = ()
    #: The last ``n_work`` components accumulate works (J): integrated like the rest, but a
    #: large work is not a blow-up (only a non-finite one is).
    n_work: int = 0

    def limited(self, x: np.ndarray) -> np.ndarray:
        """The components the blow-up limit applies to (all but the works), of a state or a
        stack of states."""
        return x[..., :x.shape[-1] - self.n_work]

    def component(self, index: int) -> str:
        """The name of state component ``index`` (``x[index]`` when unnamed)."""
        return self.state_names[index] if index < len(self.state_names) else f"x[{index}]"


def implicit_inverse(stiff: np.ndarray, dt: float) -> np.ndarray:
    """``(I - dt A)^-1`` for a stiff block ``A`` (n, n) or a stack of them (N, n, n).

    The linearly-implicit step's matrix; the compiled kernels take the same one.
    """
    stiff = np.asarray(stiff, dtype=float)
    return np.linalg.inv(np.eye(stiff.shape[-1]) - dt * stiff)


def _implicit_solver(problem: OdeProblem, dt: float, rows: slice) -> np.ndarray:
    """Return ``(I - dt A)^-1`` restricted to ``rows``, for the linearly-implicit step."""
    if problem.stiff_matrix is None:
        raise ConfigError(
            "implicit_damping",
            True,
            "False for this problem: implicit damping needs a constant friction matrix "
            "(use frame 'body')",
        )
    return implicit_inverse(problem.stiff_matrix[rows, rows], dt)


@dataclass(frozen=True)
class Euler:
    """Explicit Euler, ``x_{i+1} = x_i + dt f(t_i, x_i)``; order 1.

    With ``implicit=True`` the stiff linear part is taken at the new step:
    ``(I - dt A) x_{i+1} = x_i + dt (f(t_i, x_i) - A x_i)``.
    """

    name: str = "euler"
    order: int = 1
    supports_implicit: bool = True
    #: Largest ``dt * rate`` at which a linear decay stays a decay without sign flips
    #: (``1 - z`` turns negative beyond 1).
    decay_limit: float = 1.0

    def stepper(self, problem: OdeProblem, dt: float, implicit: bool = False) -> Step:
        rhs = problem.rhs
        if not implicit:
            return lambda t, x: x + dt * rhs(t, x)
        solve = _implicit_solver(problem, dt, slice(None))
        a = problem.stiff_matrix

        def step(t: float, x: np.ndarray) -> np.ndarray:
            return solve @ (x + dt * (rhs(t, x) - a @ x))

        return step


@dataclass(frozen=True)
class SemiImplicitEuler:
    """Symplectic (semi-implicit) Euler, the lecture's MATLAB recipe; order 1.

    ``p_{i+1} = p_i + dt p_dot(t_i, x_i)``, then
    ``q_{i+1} = q_i + dt q_dot(q_i, p_{i+1})``. For the robot this is
    ``zeta_{i+1} = zeta_i + dt zeta_dot_i`` and
    ``eta_{i+1} = eta_i + dt J(psi_i) (zeta_i + dt zeta_dot_i)``.
    With ``implicit=True`` the velocity update becomes
    ``(I - dt A_pp) p_{i+1} = p_i + dt (p_dot_i - A_pp p_i)``, i.e.
    ``(D + dt B) zeta_{i+1} = D zeta_i + dt (tau_i - n(zeta_i))``.
    """

    name: str = "semi-implicit-euler"
    order: int = 1
    supports_implicit: bool = True
    #: The velocity update is explicit Euler's: its decay limit, 1.
    decay_limit: float = 1.0

    def stepper(self, problem: OdeProblem, dt: float, implicit: bool = False) -> Step:
        rhs, rate, n = problem.rhs, problem.position_rate, problem.n_position
        velocities = slice(n, None)
        solve = _implicit_solver(problem, dt, velocities) if implicit else None
        a = None if solve is None else problem.stiff_matrix[velocities, velocities]

        def step(t: float, x: np.ndarray) -> np.ndarray:
            x_next = x.copy()
            p_dot = rhs(t, x)[velocities]
            if solve is None:
                x_next[velocities] = x[velocities] + dt * p_dot
            else:
                p = x[velocities]
                x_next[velocities] = solve @ (p + dt * (p_dot - a @ p))
            mixed = np.concatenate([x[:n], x_next[velocities]])
            x_next[:n] = x[:n] + dt * rate(mixed)
            return x_next

        return step


@dataclass(frozen=True)
class RK4:
    """Classic fourth-order Runge-Kutta with a fixed step; order 4.

    The last stage is evaluated at the left limit of the step end
    (``nextafter(t + dt, t)``, one rounding unit earlier), so an input that
    switches exactly at a step boundary is integrated as the constant it is
    on the step; for smooth inputs the difference is below round-off.
    """

    name: str = "rk4"
    order: int = 4
    supports_implicit: bool = False
    #: ``R(-z) = 1 - z + z^2/2 - z^3/6 + z^4/24`` stays positive for every z and below 1
    #: up to z = 2.785: a linear decay is resolved up to there.
    decay_limit: float = 2.785

    def stepper(self, problem: OdeProblem, dt: float, implicit: bool = False) -> Step:
        rhs = problem.rhs
        half = 0.5 * dt

        def step(t: float, x: np.ndarray) -> np.ndarray:
            k1 = rhs(t, x)
            k2 = rhs(t + half, x + half * k1)
            k3 = rhs(t + half, x + half * k2)
            k4 = rhs(np.nextafter(t + dt, t), x + dt * k3)
            return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

        return step


FixedStepScheme = Euler | SemiImplicitEuler | RK4

#: Fixed-step schemes by name.
FIXED_STEP: dict[str, FixedStepScheme] = {
    scheme.name: scheme for scheme in (SemiImplicitEuler(), Euler(), RK4())
}

#: Adaptive methods by name, mapped to :func:`scipy.integrate.solve_ivp` methods.
ADAPTIVE: dict[str, str] = {
    "rk45": "RK45",
    "rk23": "RK23",
    "dop853": "DOP853",
    "radau": "Radau",
    "bdf": "BDF",
    "lsoda": "LSODA",
}

#: Codes of the fixed-step schemes in the compiled kernels (:mod:`wmrsim.sim.kernels`).
SEMI_IMPLICIT_EULER, EULER, RK4_CODE = 0, 1, 2
SCHEME_CODES: dict[str, int] = {"semi-implicit-euler": SEMI_IMPLICIT_EULER, "euler": EULER,
                                "rk4": RK4_CODE}

#: Every method name accepted by :func:`wmrsim.simulate` and the models.
METHODS: tuple[str, ...] = (*FIXED_STEP, *ADAPTIVE)


def check_method(name: str, implicit: bool = False) -> str:
    """Return ``name`` if it is a known method that supports ``implicit``; else raise."""
    if name not in METHODS:
        raise ConfigError("method", name, f"one of {', '.join(METHODS)}")
    if implicit and not (name in FIXED_STEP and FIXED_STEP[name].supports_implicit):
        raise ConfigError(
            "implicit_damping",
            True,
            f"False with method {name!r}; implicit damping applies to "
            "'euler' and 'semi-implicit-euler' (adaptive 'radau' or 'bdf' handle stiff friction)",
        )
    return name
