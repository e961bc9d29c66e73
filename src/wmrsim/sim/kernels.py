"""Compiled fixed-step integration of the body-frame model (numba, cached on disk).

The kernels step the same equations as the reference path — they call the
functions of :mod:`wmrsim.physics.equations` and :func:`wmrsim.sim.inputs.input_at` —
with the state held in scalars, so a step allocates nothing. Every model the
kernels run is the rigid body's equations with its own parameter vector (a
differential drive's ``D^-1`` carries its constraint), its own input (a
wrench schedule, or DC motors' commands through
:func:`~wmrsim.physics.equations.motor_drive`, whose currents and speed-loop
integrals are carried as states) and, for skid-steer tyres,
:func:`~wmrsim.physics.equations.tyre_wrench` added at every stage
(:class:`wmrsim.sim.models.KernelSpec`). Three things differ from the
reference path only at round-off level (tests hold them to 1e-12):

- ``cos psi, sin psi`` are carried from step to step and rotated by each
  stage's heading increment — the short series
  :func:`~wmrsim.physics.equations.rotate_by_series` up to 0.125 rad, beyond
  it :func:`~wmrsim.physics.equations.rotate_by` (single robots) or the wide
  :func:`~wmrsim.physics.equations.rotate_by_polynomial` (the SIMD batch) —
  and resynchronised with the library functions every :data:`RESYNC` steps
  (:data:`VECTOR_RESYNC` in the SIMD batch, which renormalises every step),
  instead of calling the trigonometric functions at every stage;
- sums are evaluated in a fixed order rather than by BLAS, and multiply-adds
  may be fused (FMA);
- the wrench and acceleration stored with a state come from the next step's
  first stage, which evaluates exactly them.

Results are equal to 1e-12 relative to each quantity's scale on every
machine (a heading wound up to |psi| = 1000 rad brings its own round-off,
~5e-12); they may differ in the last bits between CPUs and vector widths
(:func:`wide_vectors` picks 512-bit vectors where the CPU has AVX-512,
unless ``WMRSIM_VECTOR_WIDTH=256``). The ``wide`` of the SIMD batch's steppers
is unrelated: the rotation that reaches 4 rad.

:func:`integrate_body` runs one robot (one compiled copy per input kind ×
tyres × motors, each built on first use); :func:`integrate_batch` runs many in
parallel (``prange`` over robots), each with its own parameters, state,
input and tyres; :func:`integrate_batch_vector` vectorises a shared input
across robots in cache-sized blocks. The batch kernels store every
``stride``-th step or only the final state and running reductions. The loops hand tuples of
scalars to the inlined step, never arrays: numba counts references to every
array passed to an inlined function, which cost half of an rk4 step.

Threads follow the work: each parallel kernel has a serial copy, run for work too small
to pay for a thread (:func:`thread_count`, :func:`run_threaded`), so a single robot or a
small batch never starts numba's thread pool; where the user chose no threading layer the
kernels ask for a fork-safe one (:func:`fork_safe_layer`). Without a writable cache
folder they are compiled for the process only (:func:`disk_cache`).

This module holds the single-robot kernel and the three entry points, which pick a
kernel's compiled copy and its threads, and exports every name of the kernels; the rest
lives beneath it, each file cached by numba on its own (each stamped by
:func:`drop_stale_cache`):

- :mod:`wmrsim.sim.kernel_setup`: the vector width, the disk cache and its
  stale-cache guard, the threading layer and thread counts, Ctrl-C;
- :mod:`wmrsim.sim.kernel_steps`: the per-robot step both per-robot kernels inline;
- :mod:`wmrsim.sim.batch_kernel`: the loop of :func:`integrate_batch`;
- :mod:`wmrsim.sim.block_kernel`: the SIMD blocks of :func:`integrate_batch_vector`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from wmrsim.physics.equations import MOTOR_STATES, body_acceleration
from wmrsim.sim.batch_kernel import BATCH_INTEGRATORS
from wmrsim.sim.block_kernel import (
    BLOCK,
    BLOCK_BASE,
    BLOCK_COS,
    BLOCK_OK,
    BLOCK_PARAMS,
    BLOCK_ROWS,
    BLOCK_SIN,
    VECTOR_INTEGRATORS,
    VECTOR_RESYNC,
    rk4_block_step,
    rk4_block_step_wide,
    vector_step,
)
from wmrsim.sim.inputs import CONSTANT, PIECEWISE, SINE, TABLE, input_at
from wmrsim.sim.integrators import EULER, SCHEME_CODES, SEMI_IMPLICIT_EULER, implicit_inverse
from wmrsim.sim.integrators import RK4_CODE as RK4
from wmrsim.sim.kernel_setup import (
    FINGERPRINT_FILE,
    FORK_SAFE_LAYER,
    INLINED_MODULES,
    LANE_STAGE_SECONDS,
    LAYER_VARIABLES,
    NO_CACHE_NOTE,
    SCALAR_STAGE_SECONDS,
    SECONDS_PER_THREAD,
    VECTOR_WIDTH_VARIABLE,
    WIDE_VECTORS,
    cache_folder,
    disk_cache,
    drop_stale_cache,
    fork_safe_layer,
    interruptible,
    layer_started,
    run_threaded,
    source_fingerprint,
    thread_count,
    thread_limit,
    wide_vectors,
)
from wmrsim.sim.kernel_steps import (
    CANCEL_MASK,
    CANCELLED,
    KERNEL_WORKS,
    NO_DRIVE,
    NO_MOTORS,
    NO_TYRES,
    NO_WORK,
    NONE,
    OWN_STATES,
    QUASI_STATIC,
    RESYNC,
    STATEFUL,
    first_bad,
    first_bad_drive,
    matrix_rows,
    motor_mode,
    parameter_values,
    stage_inputs,
    stage_inputs_from,
    stage_plain,
    stage_quasi_static,
    stage_stateful,
    stage_tracked,
    step_plain,
    step_quasi_static,
    step_stateful,
    step_tracked,
    store_works,
)
from wmrsim.sim.stepping import Divergence, TimeGrid

if TYPE_CHECKING:
    from wmrsim.sim.models import KernelSpec

#: The names of the kernels, here and in the modules beneath (one place to import them from).
__all__ = [
    "BLOCK", "BLOCK_BASE", "BLOCK_COS", "BLOCK_OK", "BLOCK_PARAMS", "BLOCK_ROWS", "BLOCK_SIN",
    "CACHE", "CANCELLED", "CANCEL_MASK", "EULER", "FINGERPRINT_FILE",
    "FORK_SAFE_LAYER", "INLINED_MODULES", "KERNEL_WORKS", "LANE_STAGE_SECONDS",
    "LAYER_VARIABLES", "NONE", "NO_CACHE_NOTE", "NO_DRIVE", "NO_MOTORS", "NO_TYRES", "NO_WORK",
    "OWN_STATES", "QUASI_STATIC", "RESYNC", "RK4", "SCALAR_STAGE_SECONDS",
    "SCHEME_CODES", "SECONDS_PER_THREAD", "SEMI_IMPLICIT_EULER", "STATEFUL",
    "VECTOR_RESYNC", "VECTOR_WIDTH_VARIABLE", "WIDE_VECTORS", "cache_folder", "disk_cache",
    "drop_stale_cache", "fork_safe_layer", "integrate_batch", "integrate_batch_vector",
    "integrate_body", "interruptible", "is_loaded", "kernel_grid", "last_step", "layer_started",
    "motor_mode", "rk4_block_step", "rk4_block_step_wide", "run_body", "run_threaded",
    "source_fingerprint", "thread_count", "thread_limit", "vector_step", "wide_vectors",
]
#: The SIMD block kernel's step by its former name (``benchmarks/roofline.py`` counts its flops).
_vector_step = vector_step


def _cache_probe() -> None:
    """Nothing: numba's cache locators are asked about this function (this file's folder)."""


#: Whether this file's kernels are cached on disk (:func:`disk_cache`): numba's own folders,
#: else none.
CACHE = disk_cache(_cache_probe)


@njit(cache=CACHE, inline="always")
def _store_drive(drive, row, q):
    """Keep the motors' states ``q`` in row ``row`` of ``drive`` (rows, MOTOR_STATES)."""
    for j in range(MOTOR_STATES):
        drive[row, j] = q[j]


@njit(cache=CACHE)
def _store(states, taus, accels, row, p, f, x, y, psi, u, v, r):
    """Keep a state with the wrench ``f`` (unless ``taus`` has no rows: a constant input)
    and the ``zeta_dot`` evaluated at it (a plain call: only the last row and a blow-up's
    need it)."""
    states[row, 0], states[row, 1], states[row, 2] = x, y, psi
    states[row, 3], states[row, 4], states[row, 5] = u, v, r
    if taus.shape[0]:
        taus[row, 0], taus[row, 1], taus[row, 2] = f[0], f[1], f[2]
    a = body_acceleration(p, u, v, r, f[0], f[1], f[2])
    accels[row, 0], accels[row, 1], accels[row, 2] = a[0], a[1], a[2]


def _body_integrator(kind, tyred, motored):
    """Compile :func:`integrate_body` for one input ``kind``, with or without tyre friction,
    and with no, quasi-static or stateful motors (``motored``; constants of the copy).

    Knowing the kind at compile time lets the input evaluation inline into
    the step, which about doubles the speed of the loop. A copy with tyres or
    motors also keeps the works of :data:`KERNEL_WORKS` at every stored row,
    integrated with the motion (their fast transients, a motor's current
    rising in a millisecond, fall between the stored rows, where trapezoids
    would miss them).
    """
    tracked = tyred or motored != NONE

    @njit(cache=CACHE, nogil=True, fastmath={"contract"})
    def integrate(scheme, implicit, p_array, solve_array, solve_last_array, stiff_array,
                  in_times, in_values, tyres, motors, x0, dt, duration, n, snap_steps,
                  snap_times, stride, states, taus, accels, drive, work, cancel):
        """The loop of :func:`integrate_body` for this input kind."""
        p, stiff = parameter_values(p_array), matrix_rows(stiff_array)
        solve, solve_last = matrix_rows(solve_array), matrix_rows(solve_last_array)
        f0 = input_at(kind, in_times, in_values, 0.0)
        row_in = -1  # the input's row at the current step (piecewise and table inputs)
        t_next, snap, n_snaps = 0.0, 0, snap_steps.shape[0]
        x, y, psi, u, v, r = x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]
        c, s = math.cos(psi), math.sin(psi)
        q = NO_DRIVE  # the motors' states start at zero (MotorDrive.initial)
        works = NO_WORK
        states[0, 0], states[0, 1], states[0, 2] = x, y, psi
        states[0, 3], states[0, 4], states[0, 5] = u, v, r
        if motored == STATEFUL:
            _store_drive(drive, 0, q)
        if tracked:
            store_works(work, 0, works)
        pending = 0  # stored row whose wrench and acceleration the next step provides
        row = 1
        countdown = stride  # steps to the next stored row (a counter: no division per step)
        for i in range(n):
            if (i & CANCEL_MASK) == 0 and cancel[0] != 0:
                return row, CANCELLED, -1, 0.0
            t = t_next
            # the time of the next step, as stepping.step_time gives it (written out here:
            # called as a function, numba counts references to its two arrays at every
            # step, measured 13 % of an rk4 step)
            if i + 1 == n:
                t_next = duration
            elif snap < n_snaps and snap_steps[snap] == i + 1:
                t_next = snap_times[snap]
                snap += 1
            else:
                t_next = min((i + 1) * dt, duration)
            h = t_next - t
            if kind == CONSTANT:  # a constant of this copy: the branch is compiled away
                f1 = f2 = f4 = f0
            elif kind == SINE:
                f1, f2, f4 = stage_inputs(scheme, kind, in_times, in_values, t, h)
            else:
                f1, f2, f4, row_in = stage_inputs_from(scheme, kind, in_times, in_values, t, h,
                                                        row_in)
            m = solve_last if implicit and i == n - 1 else solve
            if motored == STATEFUL:  # a constant of the copy: numba keeps one branch
                out = step_stateful(scheme, implicit, p, m, stiff, h, x, y, psi, u, v, r, c, s,
                                     f1, f2, f4, tyred, tyres, motors, q, works)
            elif motored == QUASI_STATIC:
                out = step_quasi_static(scheme, implicit, p, m, stiff, h, x, y, psi, u, v, r,
                                         c, s, f1, f2, f4, tyred, tyres, motors, q, works)
            elif tracked:
                out = step_tracked(scheme, implicit, p, m, stiff, h, x, y, psi, u, v, r, c, s,
                                    f1, f2, f4, tyred, tyres, motors, q, works)
            else:
                out = step_plain(scheme, implicit, p, m, stiff, h, x, y, psi, u, v, r, c, s, f1,
                                  f2, f4, tyred, tyres, motors, q, works)
            nx, ny, npsi, nu, nv, nr, c, s = out[:8]
            nq = out[14]
            if pending >= 0:
                if kind != CONSTANT or tyred or motored:  # a constant wrench: not row by row
                    taus[pending, 0], taus[pending, 1], taus[pending, 2] = out[11], out[12], \
                        out[13]
                accels[pending, 0], accels[pending, 1] = out[8], out[9]
                accels[pending, 2] = out[10]
                pending = -1
            if (i + 1) % RESYNC == 0:
                c, s = math.cos(npsi), math.sin(npsi)
            bad = first_bad(nx, ny, npsi, nu, nv, nr)
            if motored == STATEFUL and bad < 0:
                bad = first_bad_drive(nq)
                bad = bad + 6 if bad >= 0 else bad
            if bad >= 0:
                value = (nx, ny, npsi, nu, nv, nr)[bad] if bad < 6 else nq[bad - 6]
                if i % stride != 0:
                    _store(states, taus, accels, row, p, (out[11], out[12], out[13]),
                           x, y, psi, u, v, r)
                    if motored == STATEFUL:
                        _store_drive(drive, row, q)
                    if tracked:
                        store_works(work, row, works)
                    row += 1
                return row, i + 1, bad, value
            x, y, psi, u, v, r, q = nx, ny, npsi, nu, nv, nr, nq
            if tracked:
                works = out[15]
            countdown -= 1
            if countdown == 0 or i + 1 == n:
                countdown = stride
                states[row, 0], states[row, 1], states[row, 2] = x, y, psi
                states[row, 3], states[row, 4], states[row, 5] = u, v, r
                if motored == STATEFUL:
                    _store_drive(drive, row, q)
                if tracked:
                    store_works(work, row, works)
                pending = row
                row += 1
        if pending >= 0:  # the final state: no next step to provide them
            f = input_at(kind, in_times, in_values, duration)
            if motored == STATEFUL:  # a constant of the copy: numba keeps one branch
                w = stage_stateful(tyred, tyres, motors, f, u, v, r, q)
            elif motored == QUASI_STATIC:
                w = stage_quasi_static(tyred, tyres, motors, f, u, v, r, q)
            elif tracked:
                w = stage_tracked(tyred, tyres, motors, f, u, v, r, q)
            else:
                w = stage_plain(tyred, tyres, motors, f, u, v, r, q)
            _store(states, taus, accels, pending, p, w, x, y, psi, u, v, r)
        return row, -1, -1, 0.0

    return integrate


#: :func:`integrate_body` compiled for each input kind (see :mod:`wmrsim.sim.inputs`), without
#: and with tyre friction, with no, quasi-static or stateful motors (each copy compiles when
#: first run).
_BODY_INTEGRATORS = {(kind, tyred, motored): _body_integrator(kind, tyred, motored)
                     for kind in (CONSTANT, PIECEWISE, SINE, TABLE) for tyred in (False, True)
                     for motored in (NONE, QUASI_STATIC, STATEFUL)}



def is_loaded(kind: int, tyred: bool = False, motored: int = NONE) -> bool:
    """Whether the single-robot kernel for input ``kind`` is compiled in this process."""
    return bool(_BODY_INTEGRATORS[kind, tyred, motored].signatures)


def integrate_body(scheme, implicit, p, solve, solve_last, stiff, kind, in_times, in_values, x0,
                   grid, stride, states, taus, accels, drive, work, tyres, motors, motored,
                   cancel):
    """Integrate one robot over a time grid, storing every ``stride``-th step.

    ``grid`` is ``(dt, duration, n_steps, snap_steps, snap_times)`` (s, s, -,
    :attr:`~wmrsim.sim.stepping.TimeGrid.snaps`): each step's time is computed
    from its index (:func:`~wmrsim.sim.stepping.step_time`), so memory does
    not grow with the number of steps.

    Fills ``states`` (rows, 6) with ``[x, y, psi, u, v, r]``, ``taus`` and
    ``accels`` (rows, 3) with the wrench and ``zeta_dot`` at each stored
    state (for a constant input ``taus`` has no rows and is left alone), and
    with ``STATEFUL`` motors ``drive`` (rows, MOTOR_STATES) with their states
    (:func:`~wmrsim.physics.equations.motor_drive`'s ``q``, zero at the start), and with tyres or
    motors ``work`` (rows, 6) with the works of :data:`KERNEL_WORKS` (J); the
    final step is always stored. Returns ``(rows, bad_step, bad_index,
    bad_value)``: on a blow-up the step and component that went bad (0-5
    the body's state, 6 + j the motors' ``q[j]``; the last good state is
    stored too), :data:`CANCELLED` when
    ``cancel[0]`` was set (looked at every ``CANCEL_MASK + 1`` steps), else
    ``bad_step = -1``.
    ``solve`` is ``(I - dt A)^-1`` for the regular step and ``solve_last``
    the same for the last step, which is shorter when the duration is not a
    multiple of dt. ``tyres`` (:func:`~wmrsim.physics.equations.tyre_wrench`'s
    tuple, or None) adds the tyres' friction to the input; with ``motors``
    (:func:`~wmrsim.physics.equations.motor_drive`'s tuple, or None) the input
    is the motors' commands, ``motored`` saying
    whether they have states (:func:`motor_mode`). Dispatches to the copy
    compiled for the input ``kind``, the tyres and the motors.
    """
    kernel = _BODY_INTEGRATORS[kind, tyres is not None, motored]
    return kernel(scheme, implicit, p, solve, solve_last, stiff, in_times, in_values,
                  NO_TYRES if tyres is None else tyres, NO_MOTORS if motors is None else motors,
                  x0, *grid, stride, states, taus, accels, drive, work, cancel)


def run_body(spec: KernelSpec, method: str, implicit: bool, x0: np.ndarray, grid: TimeGrid
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None,
                        dict[str, np.ndarray] | None, Divergence | None]:
    """One robot on :func:`integrate_body`: stored times, states, wrenches, accelerations,
    the drive's own states, the works, blow-up.

    ``spec`` is the model as the kernels take it
    (:class:`~wmrsim.sim.models.KernelSpec`: the parameter vector, the
    friction block ``-D^-1 B`` (1/s), the input's ``(kind, times, values)``,
    the tyre friction added to it (:func:`~wmrsim.physics.equations.tyre_wrench`) and the motors, if
    any). The drive's own states (motor currents, speed-loop integrals) come
    as the reference path's columns (:meth:`~wmrsim.sim.models.KernelSpec.own_states`),
    None without them; the works of :data:`KERNEL_WORKS` (J, integrated with
    the run) by name for a model with tyres or motors, else None. The arrays
    are read-only (handed to a Trajectory without a copy); on a blow-up the
    last row holds the last good state, stored or not.
    """
    stored = grid.stored_steps()
    p, stiff, (kind, in_times, in_values) = spec.parameters, spec.stiff, spec.form
    states, accels = np.empty((stored.size, 6)), np.empty((stored.size, 3))
    # a constant input's wrench is one row seen at every stored step: no bytes per step
    constant = kind == CONSTANT and spec.tyres is None and spec.motors is None
    taus = np.empty((0 if constant else stored.size, 3))
    stateful = bool(spec.drive_states)
    drive = np.empty((stored.size if stateful else 0, MOTOR_STATES))
    tracked = spec.tyres is not None or spec.motors is not None
    work = np.empty((stored.size if tracked else 0, len(KERNEL_WORKS)))
    rows, bad_step, bad_index, bad_value = interruptible(
        integrate_body, SCHEME_CODES[method], implicit, p, implicit_inverse(stiff, grid.dt),
        implicit_inverse(stiff, last_step(grid)), stiff, kind, np.ascontiguousarray(in_times),
        np.ascontiguousarray(in_values), x0, kernel_grid(grid), grid.stride, states, taus,
        accels, drive, work, spec.tyres, spec.motors, motor_mode(spec.motors, stateful),
    )
    if constant:
        taus = np.broadcast_to(np.asarray(in_values[0], dtype=float), (stored.size, 3))
    own = spec.own_states(drive[:rows]) if stateful else None
    works = dict(zip(KERNEL_WORKS, work[:rows].T, strict=True)) if tracked else None
    for array in (states, taus, accels, *(() if own is None else (own,)), work):
        array.setflags(write=False)
    times = grid.times_of(stored[:rows])
    failure = None
    if bad_step >= 0:
        bad_time, last_good = grid.times_of([bad_step, bad_step - 1])
        failure = Divergence(int(bad_step), float(bad_time), spec.state_name(int(bad_index)),
                             float(bad_value))
        times = np.append(times[: rows - 1], last_good)
    return times, states[:rows], taus[:rows], accels[:rows], own, works, failure


def kernel_grid(grid: TimeGrid) -> tuple[float, float, int, np.ndarray, np.ndarray]:
    """``(dt, duration, n_steps, snap_steps, snap_times)``: the grid as the kernels take it."""
    return (grid.dt, grid.duration, grid.n_steps, *grid.snaps)


def last_step(grid: TimeGrid) -> float:
    """Length of the grid's last step, s (shorter when the duration is not a multiple of dt)."""
    before, end = grid.times_of([grid.n_steps - 1, grid.n_steps])
    return float(end - before)



def integrate_batch(scheme, implicit, params, solve, solve_last, stiff, kinds, in_times,
                    in_counts, in_values, tyre_rows, motor_rows, stateful, x0, dt, duration, n,
                    snap_steps, snap_times, stride, save_every, channels, states, drive, work,
                    final, low, high, bad_steps, bad_indices, cancel):
    """Integrate N robots in parallel over a shared time grid (:func:`kernel_grid`).

    Robot ``i`` has its parameter row ``params[i]`` (the layout of
    :mod:`wmrsim.physics.equations`), implicit-damping matrices ``solve[i]``,
    ``solve_last[i]``, ``stiff[i]``, and its own input: ``kinds[i]`` with the
    first ``in_counts[i]`` rows of ``in_times[i]`` and ``in_values[i]``, to
    which ``tyre_rows[i]`` (None, or an (N, 17) array of
    :func:`~wmrsim.physics.equations.tyre_wrench`'s tuples) adds tyre friction;
    with ``motor_rows`` (None, or (N, 64) of
    :func:`~wmrsim.physics.equations.motor_drive`'s tuples) the input is each robot's motor
    commands, and with ``stateful`` their states are carried (zero at the start).
    With ``save_every`` the state is written to ``states[i, row]`` every
    ``stride``-th step and at the end (with ``stateful`` the motors' states to
    ``drive[i, row]``, (N, rows, MOTOR_STATES), and with tyres or motors the
    works of :data:`KERNEL_WORKS` to ``work[i, row]``, (N, rows, 6)); always,
    ``final[i]`` gets the last good state and ``low[i, k]`` / ``high[i, k]``
    the running minimum and maximum of state component ``channels[k]`` over
    every step. A robot that blows up
    stops there: ``bad_steps[i]`` is the step (else -1) and ``bad_indices[i]``
    the component (6 + j: the motors' ``q[j]``); its later rows are NaN. A robot stops early when
    ``cancel[0]`` is set (looked at every ``CANCEL_MASK + 1`` steps).

    The robots are shared among :func:`thread_count` threads for the work estimated from
    their number, steps and stages (:data:`SCALAR_STAGE_SECONDS`); one thread runs the
    serial copy (:func:`run_threaded`).
    """
    count = len(x0)
    key = tyre_rows is not None, motor_mode(motor_rows, stateful)
    stages = 4 if scheme == RK4 else 1
    weight = 1 if key == (False, NONE) else 2  # tyres or motors: about twice a plain stage
    threads = thread_count(count * n * stages * weight * SCALAR_STAGE_SECONDS, count)
    return run_threaded(
        BATCH_INTEGRATORS[(*key, True)], BATCH_INTEGRATORS[(*key, False)], threads,
        scheme, implicit, params, solve, solve_last, stiff, kinds, in_times, in_counts,
        in_values, np.zeros((count, len(NO_TYRES))) if tyre_rows is None else tyre_rows,
        np.zeros((count, len(NO_MOTORS))) if motor_rows is None else motor_rows,
        x0, dt, duration, n, snap_steps, snap_times, stride, save_every, channels, states,
        drive, work, final, low, high, bad_steps, bad_indices, cancel)


def integrate_batch_vector(scheme, wide, params, base, kind, in_times, in_values, x0, dt,
                           duration, n, snap_steps, snap_times, stride, save_every, channels,
                           states, final, low, high, ok, cancel):
    """Vectorised batch for a shared input: blocks of robots in parallel, SIMD within a block.

    Structure of arrays: ``params`` (15, N), ``base`` (3, N) a per-robot
    constant wrench added to the shared input ``(kind, in_times, in_values)``
    (N, N, N m), ``x0`` (6, N). Outputs as :func:`integrate_batch`, plus
    ``ok[i]`` False for a robot that must be redone: by this kernel with
    ``wide`` (rotations of up to 4 rad a stage) when it spun too fast for the
    short series, else by the scalar kernel. The blocks are shared among
    :func:`thread_count` threads for the work of their lanes (:data:`LANE_STAGE_SECONDS`).
    """
    blocks = (x0.shape[1] + BLOCK - 1) // BLOCK
    stages = 4 if scheme == RK4 else 1
    threads = thread_count(blocks * BLOCK * n * stages * LANE_STAGE_SECONDS, blocks)
    return run_threaded(VECTOR_INTEGRATORS[wide, True], VECTOR_INTEGRATORS[wide, False],
                        threads, scheme, params, base, kind, in_times, in_values, x0, dt,
                        duration, n, snap_steps, snap_times, stride, save_every, channels,
                        states, final, low, high, ok, cancel)


drop_stale_cache(_store, __file__, INLINED_MODULES)
