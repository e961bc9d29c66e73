"""One chunk of a sweep: its samples simulated, measured and marked (ok, diverged, refused).

Two paths give the same numbers (a test holds them to 1e-12):

* **vectorised** — a rigid body driven by a wrench, whose parameters are
  robot, friction, initial-state or constant-wrench keys, in the body frame
  with a fixed-step method: the chunk's rows become the arrays of one
  :func:`~wmrsim.simulate_batch` call (no scenario is built per sample); rows
  a scenario would refuse (a mass <= 0) take the path below, which says why;
* **per sample** — everything else (controllers, wheels, motors, time steps,
  adaptive methods): each row's scenario (:meth:`Sweep.scenario`) is built
  and run (:meth:`~wmrsim.io.scenario.Run.simulate`, on the compiled kernels
  where they run it).

Each row's status is ``ok``, ``diverged`` (the run blew up: ``t_fail`` is
when, the metrics are NaN) or ``refused`` (the scenario refuses the values:
``reason`` says which key and why); never a silent NaN.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, ConfigErrors, SimulationError, WmrsimWarning
from wmrsim.studies.metrics import (
    STATE_METRICS,
    STATES,
    available_metrics,
    metric_columns,
    trajectory_metrics,
    trapezoid_end,
)

#: The statuses of a sample.
STATUSES = ("ok", "diverged", "refused")
#: Bytes of stored rows one batch call of the vectorised path may hold.
ROWS_BUDGET = 64 * 2**20
#: A refused batch of at most this many rows runs sample by sample (larger ones are halved).
_ONE_BY_ONE = 16
#: The (section, key) pairs the vectorised path maps into batch arrays.
_FAST_KEYS = frozenset({("robot", "mass"), ("robot", "inertia"), ("robot", "com"),
                        ("friction", "viscous"), ("initial", "pose"), ("initial", "velocity"),
                        ("input", "wrench")})


def probe_metrics(base: Any, folder: Path) -> tuple[str, ...]:
    """The metrics a (validated) base scenario has: one step of it is run to see its
    signals; ``folder`` is where its relative files are."""
    from wmrsim.io.scenario import build_run

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WmrsimWarning)
        run = build_run(base, folder)
        options = replace(run.options, duration=run.options.dt, output_dt=None)
        try:
            trajectory = run.model.simulate(run.eta0, run.zeta0, options)
        except SimulationError as error:
            trajectory = error.trajectory
    return available_metrics(tuple(trajectory.extra), tuple(trajectory.works()),
                             run.reference is not None)


def vector_refusal(sweep: Any) -> str:
    """Why the sweep's samples cannot run as one batch of arrays ("" when they can)."""
    from wmrsim.sim.batch import SCHEME_CODES

    base = sweep.base
    if base.wheels is not None or base.controller is not None or base.reference is not None:
        return "the base scenario has wheels, a controller or a reference"
    if base.simulation.method not in SCHEME_CODES or base.simulation.frame != "body":
        return f"method {base.simulation.method} in the {base.simulation.frame} frame"
    if not isinstance(base.input.wrench, list):
        return "input.wrench is not a constant"
    if np.any(np.asarray(base.friction.coulomb, dtype=float) != 0):
        return "the base scenario has Coulomb friction (the batch kernels hold viscous only)"
    for keys in sweep.keys:  # (the file's checks: a path ends at one number, a list's at most 3)
        if tuple(keys[:2]) not in _FAST_KEYS:
            return f"{'.'.join(map(str, keys[:2]))} is not a robot, friction, initial or " \
                   "wrench key"
    return ""


def _empty(sweep: Any, metrics: tuple[str, ...], start: int, points: np.ndarray
           ) -> dict[str, np.ndarray]:
    count = len(points)
    columns: dict[str, np.ndarray] = {"sample": np.arange(start, start + count, dtype=np.int64)}
    for k, path in enumerate(sweep.paths):
        columns[path] = np.ascontiguousarray(points[:, k], dtype=float)
    for name in metrics:
        columns[name] = np.full(count, np.nan)
    columns["status"] = np.full(count, "ok", dtype=object)
    columns["t_fail"] = np.full(count, np.nan)
    columns["reason"] = np.full(count, "", dtype=object)
    return columns


def _per_sample(sweep: Any, metrics: tuple[str, ...], points: np.ndarray, rows: np.ndarray,
                columns: dict[str, np.ndarray]) -> None:
    """Rows ``rows`` of the chunk, each through its own scenario."""
    from wmrsim.io.scenario import build_run

    for i in rows:
        try:
            run = build_run(sweep.scenario(points[i]), sweep.folder)
            options = replace(run.options, engine="compiled")
            try:
                run.model.check(run.eta0, run.zeta0, options)
            except ConfigError:
                options = run.options  # no compiled kernel for it: the reference path
            trajectory = run.model.simulate(run.eta0, run.zeta0, options)
        except (ConfigError, ConfigErrors) as error:
            columns["status"][i], columns["reason"][i] = "refused", str(error)
            continue
        except SimulationError as error:
            columns["status"][i], columns["t_fail"][i] = "diverged", error.time
            columns["reason"][i] = str(error).splitlines()[0]
            continue
        for name, value in trajectory_metrics(metrics, trajectory, run.reference).items():
            columns[name][i] = value


def _base_arrays(sweep: Any, points: np.ndarray) -> dict[tuple[str, str], np.ndarray]:
    """The batch arrays of the vectorised path: the base's values, each parameter's column
    written where its key path points."""
    base = sweep.base
    viscous = base.friction.viscous
    values = {("robot", "mass"): base.robot.mass, ("robot", "inertia"): base.robot.inertia,
              ("robot", "com"): base.robot.com,
              ("friction", "viscous"): [viscous] * 3 if isinstance(viscous, float | int)
              else viscous, ("initial", "pose"): base.initial.pose,
              ("initial", "velocity"): base.initial.velocity,
              ("input", "wrench"): base.input.wrench}
    count = len(points)
    arrays = {key: np.tile(np.asarray(value, dtype=float).reshape(-1), (count, 1))
              for key, value in values.items()}
    scalar_viscous = isinstance(viscous, float | int)
    for k, keys in enumerate(sweep.keys):
        section = tuple(keys[:2])
        if section == ("friction", "viscous") and scalar_viscous and len(keys) == 2:
            arrays[section][:, :] = points[:, k:k + 1]  # one coefficient for all three
        else:
            arrays[section][:, keys[2] if len(keys) == 3 else 0] = points[:, k]
    return arrays


def _accepted(sweep: Any, row: np.ndarray) -> bool:
    """Whether the scenario of ``row`` builds (nothing is run)."""
    from wmrsim.io.scenario import build_run

    try:
        build_run(sweep.scenario(row), sweep.folder)
    except (ConfigError, ConfigErrors):
        return False
    return True


def _plain(arrays: dict[tuple[str, str], np.ndarray]) -> np.ndarray:
    """Rows whose values every check of a scenario takes (finite, mass and inertia > 0,
    friction >= 0); the others are built one by one, which names what is wrong."""
    ok = np.all([np.isfinite(a).all(axis=1) for a in arrays.values()], axis=0)
    with np.errstate(invalid="ignore"):
        ok &= (arrays["robot", "mass"][:, 0] > 0) & (arrays["robot", "inertia"][:, 0] > 0)
        ok &= (arrays["friction", "viscous"] >= 0).all(axis=1)
    return ok


def batch_save(metrics: tuple[str, ...], grid: Any) -> str:
    """What the vectorised path keeps of each run: ``"final"`` (the end state and running
    extremes) when the metrics are states taken at every step or at the end, else
    ``"every"`` stored row (in parts of at most :data:`ROWS_BUDGET` bytes)."""
    only_states = set(metrics) <= STATE_METRICS
    every_step = grid.stride == 1
    return "final" if only_states and (every_step or all(m.startswith("final.")
                                                         for m in metrics)) else "every"


def _vectorised(sweep: Any, metrics: tuple[str, ...], points: np.ndarray,
                columns: dict[str, np.ndarray]) -> None:
    from wmrsim.sim.batch import RobotBatch, simulate_batch
    from wmrsim.sim.stepping import TimeGrid

    arrays = _base_arrays(sweep, points)
    good = _plain(arrays)
    # the chunk's extreme rows through the scenario checks: a rule the arrays miss shows there
    extremes = {int(np.argmin(np.where(good, points[:, k], np.inf))) for k in
                range(points.shape[1])} | {int(np.argmax(np.where(good, points[:, k], -np.inf)))
                                          for k in range(points.shape[1])}
    for i in sorted(extremes):
        if good[i] and not _accepted(sweep, points[i]):
            good[i] = False
    _per_sample(sweep, metrics, points, np.flatnonzero(~good), columns)
    rows = np.flatnonzero(good)
    options = sweep.base.simulation
    grid = TimeGrid.build(options.duration, options.dt, options.output_dt, ())
    save = batch_save(metrics, grid)
    reduce = [s for s in STATES if f"min.{s}" in metrics or f"max.{s}" in metrics]
    # robots per batch call: all, or as many as keep their stored states and wrenches (9
    # numbers a row) within ROWS_BUDGET
    size = max(1, len(rows) if save == "final" else ROWS_BUDGET // (grid.rows * 9 * 8))
    parts = [rows[lo:lo + size] for lo in range(0, len(rows), size)]
    while parts:
        part = parts.pop()
        wrench = arrays["input", "wrench"][part]
        try:
            batch = RobotBatch(arrays["robot", "mass"][part, 0],
                               arrays["robot", "inertia"][part, 0], arrays["robot", "com"][part],
                               arrays["friction", "viscous"][part],
                               tuple(sweep.base.robot.footprint))
            result = simulate_batch(
                batch, arrays["initial", "pose"][part], arrays["initial", "velocity"][part],
                wrench, duration=options.duration, dt=options.dt, method=options.method,
                save=save, output_dt=options.output_dt, reduce=reduce,
                implicit_damping=options.implicit_damping)
        except ConfigError:  # a value the arrays' rules take and a robot's or a start's
            if len(part) > _ONE_BY_ONE:  # checks do not: halve the part to find its rows,
                parts += [part[:len(part) // 2], part[len(part) // 2:]]
            else:  # then run them one by one, which names the key of each refused sample
                _per_sample(sweep, metrics, points, part, columns)
            continue
        if save == "every":
            tau = np.broadcast_to(wrench[:, None, :], (*result.states.shape[:2], 3))
            states = result.states
            works = _works(result.t, states, tau, batch) if any(
                m.startswith("energy.") for m in metrics) else None
            values = metric_columns(metrics, result.t, states, tau, works)
        else:
            values = _reduced(metrics, result)
        for name, column in values.items():
            columns[name][part] = column
        failed = np.flatnonzero(result.failed)
        if failed.size:
            where = part[failed]
            columns["status"][where] = "diverged"
            columns["t_fail"][where] = grid.times_of(result.failed_step[failed])
            for name in metrics:
                columns[name][where] = np.nan
            for j, k in zip(where, result.failed_component[failed], strict=True):
                columns["reason"][j] = f"{STATES[k]} blew up"  # (a rigid body: 6 states)


def _works(t: np.ndarray, states: np.ndarray, tau: np.ndarray, batch: Any
           ) -> dict[str, np.ndarray]:
    """``W_input`` and ``W_viscous`` at the end (J): trapezoids of ``tau . zeta`` and
    ``-zeta^T B zeta`` over the stored rows, as a compiled run's trajectory takes them."""
    from wmrsim.physics.dynamics import power

    zeta = states[:, :, 3:].reshape(-1, 3)
    friction = -zeta * np.repeat(batch.viscous, states.shape[1], axis=0)
    shape = states.shape[:2]
    return {"W_input": trapezoid_end(t, power(tau.reshape(-1, 3), zeta).reshape(shape)),
            "W_viscous": trapezoid_end(t, power(friction, zeta).reshape(shape))}


def _reduced(metrics: tuple[str, ...], result: Any) -> dict[str, np.ndarray]:
    """State metrics from a batch that kept the final state and the running extremes."""
    out = {}
    for name in metrics:
        group, what = name.split(".")
        out[name] = result.final[:, STATES.index(what)] if group == "final" \
            else result.reductions[what][group]
    return out


def run_chunk(sweep: Any, start: int, count: int) -> dict[str, np.ndarray]:
    """Rows ``start .. start + count - 1`` of the sweep's design, simulated and measured:
    one array of ``count`` per column (``sample``, the parameters by key path, the
    sweep's metrics, ``status``, ``t_fail``, ``reason``)."""
    metrics = sweep.metrics
    points = np.asarray(sweep.points(start, count), dtype=float)
    columns = _empty(sweep, metrics, start, points)
    with warnings.catch_warnings():  # a sample's notes (a large dt, a blow-up) are its row's
        warnings.simplefilter("ignore", WmrsimWarning)
        if vector_refusal(sweep):
            _per_sample(sweep, metrics, points, np.arange(len(points)), columns)
        else:
            _vectorised(sweep, metrics, points, columns)
    return columns
