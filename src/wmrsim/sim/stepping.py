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
import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from wmrsim._jit import jitable
from wmrsim.errors import ConfigError, SimulationError, Text
from wmrsim.sim.integrators import ADAPTIVE, FIXED_STEP, OdeProblem
from wmrsim.validation import positive_number

if TYPE_CHECKING:
    from wmrsim.sim.trajectory import Trajectory

#: A state component beyond this magnitude counts as a blow-up.
DIVERGENCE_LIMIT = 1e10


def check_start(path: str, state: np.ndarray) -> None:
    """Refuse a start ``state`` (any shape) with a component beyond :data:`DIVERGENCE_LIMIT`:
    the first step would count it as a blow-up. The error names the first such index."""
    beyond = np.argwhere(np.abs(state) > DIVERGENCE_LIMIT)
    if beyond.size:
        index = tuple(int(i) for i in beyond[0])
        raise ConfigError(path + "".join(f"[{i}]" for i in index), float(state[index]),
                          f"a value within {DIVERGENCE_LIMIT:g} in SI units (a state beyond "
                          "it counts as a blow-up)")


#: What a step's arithmetic raises when a stage overflows (math.cos(inf), a solve with inf);
#: the step counts as a blow-up. A ConfigError (a user's callable) is re-raised.
STAGE_ERRORS = (ValueError, ArithmeticError, IndexError, np.linalg.LinAlgError)
#: Most steps of one run: 1e10 steps take about 20 min compiled and a day in Python.
MAX_STEPS = 10**10
#: Most right-hand-side evaluations of one adaptive run (about 20 s of Python time).
MAX_EVALUATIONS = 2_000_000


@jitable
def step_time(i, dt, duration, n_steps, snap_steps, snap_times, snap):
    """Time of step ``i`` (s), and the snap index after it.

    ``i dt``, the last one ``duration``, or the breakpoint it snaps to:
    ``snap_steps`` (sorted) and ``snap_times`` are :attr:`TimeGrid.snaps`, and
    ``snap`` is the index of the first snap not yet passed, which a loop over
    the steps carries. Computing each time from its index (no accumulation,
    no array of every step) keeps a run of 1e8 steps in memory that does not
    grow with its length.
    """
    if i == n_steps:
        return duration, snap
    if snap < snap_steps.shape[0]:
        if snap_steps[snap] == i:
            return snap_times[snap], snap + 1
    return min(i * dt, duration), snap


@dataclass(frozen=True)
class TimeGrid:
    """Integration steps and stored rows of a run.

    ``n_steps`` steps of ``dt`` (s; the last one shorter when ``duration`` is
    not a multiple of ``dt``); every ``stride``-th step and the final one are
    stored. Step times within 1e-9 dt of a ``breakpoint`` (an input switch, s)
    are moved onto it. Step times are computed from their index
    (:func:`step_time`), never stored for every step.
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
        steps = duration / dt
        if steps > MAX_STEPS:
            raise ConfigError("duration", Text(f"{duration:g} s at dt = {dt:g} s, {steps:.3g} "
                                               "steps"),
                              f"at most {MAX_STEPS:.0e} steps (about 20 min compiled, a day in "
                              "Python): a shorter duration or a larger dt")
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

    @property
    def rows(self) -> int:
        """Number of stored rows: every ``stride``-th step from step 0, and the last."""
        n = self.n_steps
        return n // self.stride + 1 + (1 if n % self.stride else 0)

    @property
    def snaps(self) -> tuple[np.ndarray, np.ndarray]:
        """Steps (sorted, int64) moved onto a breakpoint, and the breakpoint times (s)."""
        steps, times = [], []
        for b in sorted(set(self.breakpoints)):
            if not 0.0 < b < self.duration:  # (a time past the run, 1e308 s: no step to move)
                continue
            k = round(b / self.dt)
            if 0 < k < self.n_steps and abs(k * self.dt - b) <= 1e-9 * self.dt \
                    and (not steps or steps[-1] != k):
                steps.append(k)
                times.append(b)
        return np.array(steps, dtype=np.int64), np.array(times, dtype=float)

    def times_of(self, steps: np.ndarray) -> np.ndarray:
        """Times (s) of the steps ``steps`` (sorted indices), as :func:`step_time` gives them."""
        steps = np.asarray(steps, dtype=np.int64)
        times = steps * self.dt
        np.minimum(times, self.duration, out=times)
        times[np.searchsorted(steps, self.n_steps):] = self.duration  # sorted: only a tail
        snap_steps, snap_times = self.snaps
        if not snap_steps.size:  # no breakpoint on the grid: nothing to move
            return times
        where = np.searchsorted(snap_steps, steps)
        hit = where < snap_steps.size
        hit[hit] = snap_steps[where[hit]] == steps[hit]
        times[hit] = snap_times[where[hit]]
        return times

    def step_times(self) -> np.ndarray:
        """Times of every step ``0 .. n_steps`` (s); for short grids and tests."""
        return self.times_of(np.arange(self.n_steps + 1))

    def stored(self, step: int) -> bool:
        return step % self.stride == 0 or step == self.n_steps

    def stored_steps(self) -> np.ndarray:
        """Indices of the stored steps: every ``stride``-th and the last."""
        steps = np.arange(0, self.n_steps + 1, self.stride)
        return steps if steps[-1] == self.n_steps else np.append(steps, self.n_steps)

    def output_times(self) -> np.ndarray:
        """Times of the stored rows, s."""
        return self.times_of(self.stored_steps())


def available_memory() -> int:
    """Bytes of memory available now (Linux ``/proc/meminfo``; else the physical pages)."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:  # pragma: no cover - not Linux
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - e.g. Windows
        return 8 * 2**30


def check_memory(needed: float, path: str, what: str, fix: str,
                 limit: float | None = None) -> None:
    """Refuse, before allocating, storage of ``needed`` bytes over ``limit`` (default: half
    the memory available now), naming the option ``path`` that fixes it."""
    source = "half the memory available" if limit is None else "max_memory"
    limit = available_memory() / 2 if limit is None else limit
    if needed > limit:
        raise ConfigError(path, Text(f"{what}: {needed / 2**30:.3g} GiB"),
                          f"less than {limit / 2**30:.3g} GiB ({source}); "
                          f"{fix}")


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


def first_bad(x: np.ndarray, n_work: int = 0) -> int | None:
    """Index of the first non-finite component of ``x`` or one beyond the limit, else None
    (the last ``n_work`` components, works, count only when not finite)."""
    bad = ~(np.abs(x) <= DIVERGENCE_LIMIT)
    if n_work:
        bad[x.size - n_work:] = ~np.isfinite(x[x.size - n_work:])
    return int(np.argmax(bad)) if bad.any() else None


def _integrate_fixed(problem: OdeProblem, method: str, x0: np.ndarray, grid: TimeGrid,
                     implicit: bool) -> Integration:
    """Step a fixed-step scheme over ``grid``, storing every ``stride``-th step."""
    scheme = FIXED_STEP[method]
    steppers: dict[float, Callable[[float, np.ndarray], np.ndarray]] = {}
    times = grid.output_times()
    states = np.empty((times.size, x0.size))
    states[0] = x0
    row, x = 1, x0
    message = f"{method}: {grid.n_steps} steps of dt = {grid.dt} s"
    dt, duration, n_steps = grid.dt, grid.duration, grid.n_steps
    snap_steps, snap_times = grid.snaps
    t_next, snap = 0.0, 0
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(n_steps):
            t = float(t_next)
            t_next, snap = step_time(i + 1, dt, duration, n_steps, snap_steps, snap_times, snap)
            h = float(t_next) - t
            step = steppers.get(h)
            if step is None:
                step = steppers[h] = scheme.stepper(problem, h, implicit)
            try:
                x_next = step(t, x)
            except STAGE_ERRORS as error:  # a stage overflowed before the step could end
                if isinstance(error, ConfigError):
                    raise
                x_next = np.full_like(x, np.nan)
            bad = first_bad(x_next, problem.n_work)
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


class _NotFinite(Exception):
    """A solver asked for the slope at a state that is no longer a number."""

    def __init__(self, state: np.ndarray, slope: np.ndarray) -> None:
        super().__init__("non-finite state")
        self.state, self.slope = np.array(state), np.array(slope, dtype=float)

    def where(self, problem: OdeProblem) -> tuple[str, float]:
        """The first state component that is not finite, or the first whose rate is not."""
        for values, prefix in ((self.state, ""), (self.slope, "the rate of ")):
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                return prefix + problem.component(int(bad[0])), float(values[bad[0]])
        return problem.component(0), float("nan")  # pragma: no cover - raised only when bad


def _integrate_adaptive(problem: OdeProblem, method: str, x0: np.ndarray, grid: TimeGrid,
                        rtol: float, atol: float) -> Integration:
    """Integrate with :func:`scipy.integrate.solve_ivp`, reporting on the output grid."""
    import scipy.integrate  # imported here: slow to import, and fixed-step runs never need it

    beyond: list[np.ndarray] = []  # the first state the solver reached beyond the limit

    def blow_up(t: float, x: np.ndarray) -> float:
        margin = DIVERGENCE_LIMIT - float(np.max(np.abs(problem.limited(x))))
        if not margin >= 0 and not beyond:
            beyond.append(np.array(x))
        return margin

    evaluations, spent = [0], [2.0 * grid.duration + 1.0]

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        evaluations[0] += 1
        return problem.rhs(t, x)

    def budget(t: float, x: np.ndarray) -> float:
        """Crosses zero at the first step end after the evaluation budget is spent (an event
        must change sign in t, so the budget becomes that time)."""
        if evaluations[0] > MAX_EVALUATIONS and spent[0] > grid.duration:
            spent[0] = t
        return spent[0] - t

    blow_up.terminal = True  # type: ignore[attr-defined]
    budget.terminal = True  # type: ignore[attr-defined]
    times = grid.output_times()
    reached = [0.0]

    def tracked(t: float, x: np.ndarray) -> np.ndarray:
        reached[0] = max(reached[0], t)
        slope = rhs(t, x)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(slope))):
            raise _NotFinite(x, slope)  # no solver recovers (LSODA would retry 2e6 times)
        return slope

    try:
        with np.errstate(all="ignore"):
            solution = scipy.integrate.solve_ivp(
                tracked, (0.0, grid.duration), x0, method=ADAPTIVE[method], t_eval=times,
                rtol=rtol, atol=atol, first_step=min(grid.dt, grid.duration),
                events=(blow_up, budget),
            )
    except _NotFinite as stop:
        failure = Divergence(1, reached[0], *stop.where(problem))
        return Integration(times[:1], x0[None], failure, f"{method}: diverged")
    except STAGE_ERRORS as error:  # the solver's own arithmetic failed (inf in a Jacobian)
        if isinstance(error, ConfigError):
            raise
        failure = Divergence(0, reached[0], problem.component(0), float("nan"),
                             reason=f"its arithmetic failed ({type(error).__name__}: "
                                    f"{str(error)[:120]}); the values are beyond floating point")
        return Integration(times[:1], x0[None], failure, f"{method}: failed")
    states = np.asarray(solution.y, dtype=float).reshape(x0.size, -1).T
    message = f"{method}: {solution.message} ({solution.nfev} right-hand-side evaluations)"
    within = np.abs(problem.limited(states)) <= DIVERGENCE_LIMIT
    if solution.status == 0 and np.all(within):
        return Integration(times, states, None, message)
    good = np.all(within, axis=1)
    keep = int(np.argmin(good)) if not good.all() else states.shape[0]
    spent_budget = solution.t_events[1].size > 0 and evaluations[0] > MAX_EVALUATIONS
    if solution.t_events[0].size or (beyond and not spent_budget):  # blew up: where it did
        at = float(solution.t_events[0][-1]) if solution.t_events[0].size else (
            float(solution.t[keep - 1]) if keep else 0.0)
        state = beyond[0] if beyond else solution.y_events[0][-1]
        limited = problem.limited(state)
        index = int(np.argmax(np.where(np.isfinite(limited), np.abs(limited), np.inf)))
        failure = Divergence(keep, at, problem.component(index), float(state[index]))
    else:
        reason = solution.message if not spent_budget else (
            f"more than {MAX_EVALUATIONS:.0e} right-hand-side evaluations (the limit of one run; "
            "a shorter duration or a fixed-step method also help)")
        at = float(solution.t[keep - 1]) if keep else 0.0
        if spent_budget:  # the budget ran out here
            at = float(solution.t_events[1][-1])
        failure = Divergence(keep, at, problem.component(0), float("nan"), reason=reason)
    if keep == 0:  # not even the start was reported: it is the one good row
        return Integration(times[:1], x0[None], failure, message)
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
