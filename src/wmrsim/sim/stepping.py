"""The stepping layer: the time grid, the integration loops and the report of a blow-up.

Every model integrates through :func:`integrate_problem`: the fixed-step
schemes of :mod:`wmrsim.sim.integrators` stepped over a :class:`TimeGrid`,
or SciPy's adaptive solvers reporting on the grid's output times. A state
component that becomes non-finite or exceeds :data:`DIVERGENCE_LIMIT` stops
the run with a :class:`Divergence` naming the step, the time and the
component (named by the problem itself, so this layer knows no model's
states). The compiled kernels use the same grid and the same limit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from wmrsim.errors import ConfigError, SimulationError
from wmrsim.sim.integrators import ADAPTIVE, FIXED_STEP, OdeProblem
from wmrsim.validation import positive_number

if TYPE_CHECKING:
    from wmrsim.sim.trajectory import Trajectory

#: A state component beyond this magnitude counts as a blow-up.
DIVERGENCE_LIMIT = 1e10


@dataclass(frozen=True)
class TimeGrid:
    """Integration steps and stored rows of a run.

    ``n_steps`` steps of ``dt`` (s; the last one shorter when ``duration`` is
    not a multiple of ``dt``); every ``stride``-th step and the final one are
    stored. Step times within 1e-9 dt of a ``breakpoint`` (an input switch, s)
    are moved onto it.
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
        """Validate ``duration``, ``dt`` and ``output_dt`` (s) and build the grid."""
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
        """Times of the stored rows, s."""
        return self.step_times()[self.stored_steps()]


@dataclass(frozen=True)
class Divergence:
    """Where a run went bad.

    Attributes
    ----------
    step : int
        The step that went bad (adaptive methods: the stored row).
    time : float
        s.
    component : str
        The state component, e.g. ``"zeta[2] (r)"``.
    value : float
        What it became.
    reason : str or None
        The adaptive solver's own message when it stopped for another reason.
    """

    step: int
    time: float
    component: str
    value: float
    reason: str | None = None

    def message(self) -> str:
        """The error message: what went bad, where, and what to try."""
        if self.reason is not None:
            return (
                f"the adaptive solver stopped after t = {self.time:.6g} s: {self.reason}; "
                "loosen rtol/atol, or try 'radau' or 'bdf' for a stiff problem"
            )
        return (
            f"simulation diverged at t = {self.time:.6g} s (step {self.step}): {self.component} "
            f"became {self.value:.6g} (limit |x| <= {DIVERGENCE_LIMIT:g}); "
            "reduce dt, add friction or choose an implicit or adaptive method"
        )

    def error(self, trajectory: Trajectory | None = None) -> SimulationError:
        """The :class:`SimulationError` of this blow-up, keeping ``trajectory`` (marked failed)."""
        text = self.message()
        if trajectory is not None:
            trajectory = replace(trajectory, status="failed", message=text)
        return SimulationError(text, time=self.time, step=self.step, component=self.component,
                               trajectory=trajectory)


@dataclass(frozen=True, eq=False)
class Integration:
    """What :func:`integrate_problem` returns.

    ``times`` (rows,) s and ``states`` (rows, n) of the stored steps (on a
    blow-up, up to and including the last good state), the ``failure`` if any,
    and a ``message`` saying what was integrated.
    """

    times: np.ndarray
    states: np.ndarray
    failure: Divergence | None
    message: str


def first_bad(x: np.ndarray) -> int | None:
    """Index of the first non-finite component of ``x`` or one beyond the limit, else None."""
    bad = ~(np.abs(x) <= DIVERGENCE_LIMIT)
    return int(np.argmax(bad)) if bad.any() else None


def _integrate_fixed(problem: OdeProblem, method: str, x0: np.ndarray, grid: TimeGrid,
                     implicit: bool) -> Integration:
    """Step a fixed-step scheme over ``grid``, storing every ``stride``-th step."""
    scheme = FIXED_STEP[method]
    steppers: dict[float, Callable[[float, np.ndarray], np.ndarray]] = {}
    step_times = grid.step_times()
    times = step_times[grid.stored_steps()]
    states = np.empty((times.size, x0.size))
    states[0] = x0
    row, x = 1, x0
    message = f"{method}: {grid.n_steps} steps of dt = {grid.dt} s"
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(grid.n_steps):
            t = float(step_times[i])
            h = float(step_times[i + 1]) - t
            step = steppers.get(h)
            if step is None:
                step = steppers[h] = scheme.stepper(problem, h, implicit)
            x_next = step(t, x)
            bad = first_bad(x_next)
            if bad is not None:
                if not grid.stored(i):
                    times[row], states[row] = t, x
                    row += 1
                failure = Divergence(i + 1, t + h, problem.component(bad), float(x_next[bad]))
                return Integration(times[:row], states[:row], failure, message)
            x = x_next
            if grid.stored(i + 1):
                states[row] = x
                row += 1
    return Integration(times, states, None, message)


def _integrate_adaptive(problem: OdeProblem, method: str, x0: np.ndarray, grid: TimeGrid,
                        rtol: float, atol: float) -> Integration:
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
        return Integration(times, states, None, message)
    good = np.all(np.abs(states) <= DIVERGENCE_LIMIT, axis=1)
    keep = int(np.argmin(good)) if not good.all() else states.shape[0]
    if solution.status == 1:  # the blow-up event fired: report the state where it did
        at, state = float(solution.t_events[0][-1]), solution.y_events[0][-1]
        index = int(np.argmax(np.abs(state)))
        failure = Divergence(keep, at, problem.component(index), float(state[index]))
    else:
        at = float(solution.t[keep - 1]) if keep else 0.0
        failure = Divergence(keep, at, problem.component(0), float("nan"),
                             reason=solution.message)
    return Integration(solution.t[:keep], states[:keep], failure, message)


def integrate_problem(problem: OdeProblem, method: str, x0: np.ndarray, grid: TimeGrid, *,
                      implicit: bool = False, rtol: float = 1e-8,
                      atol: float = 1e-10) -> Integration:
    """Integrate ``problem`` from ``x0`` over ``grid`` with ``method``.

    Fixed-step methods step every ``grid.dt`` (``implicit``: the stiff linear
    part at the new step); adaptive methods use ``rtol`` and ``atol`` and
    report on the grid's output times.
    """
    if method in FIXED_STEP:
        return _integrate_fixed(problem, method, x0, grid, implicit)
    return _integrate_adaptive(problem, method, x0, grid, rtol, atol)
