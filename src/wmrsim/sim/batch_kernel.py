"""The per-robot batch kernel: N robots, each with its own parameters, input, tyres, motors.

The loop of :func:`wmrsim.sim.kernels.integrate_batch` (which documents its
arguments and picks the copy and the threads): one compiled copy per tyres ×
``motored`` (:data:`~wmrsim.sim.kernel_steps.NONE`, ``QUASI_STATIC``,
``STATEFUL``), each in a parallel copy (``prange`` over robots) and a serial
one (:data:`BATCH_INTEGRATORS`). Each robot steps through the shared
per-robot step (:mod:`wmrsim.sim.kernel_steps`), so it gets the numbers of
the single-robot kernel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numba.np.unsafe.ndarray import to_fixed_tuple

from wmrsim.physics.equations import MOTOR_FIELDS, MOTOR_SLOTS, MOTOR_STATES
from wmrsim.sim.kernel_setup import INLINED_MODULES, disk_cache, drop_stale_cache
from wmrsim.sim.kernel_steps import (
    CANCEL_MASK,
    KERNEL_WORKS,
    NO_DRIVE,
    NO_MOTORS,
    NO_TYRES,
    NO_WORK,
    NONE,
    QUASI_STATIC,
    RESYNC,
    STATEFUL,
    first_bad,
    first_bad_drive,
    matrix_rows,
    parameter_values,
    stage_inputs,
    step_plain,
    step_quasi_static,
    step_stateful,
    step_tracked,
    store_works,
)


def _cache_probe() -> None:
    """Nothing: numba's cache locators are asked about this function (this file's folder)."""


#: Whether this file's kernels are cached on disk (:func:`~wmrsim.sim.kernel_setup.disk_cache`).
CACHE = disk_cache(_cache_probe)


@njit(cache=CACHE, inline="always")
def _tyre_values(row):
    """A kernel's ``tyres`` tuple from a row of an array (see :func:`parameter_values`)."""
    return (row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7], row[8], row[9],
            row[10], row[11], row[12], row[13], row[14], row[15], row[16])


#: Numbers of a kernel's ``motors`` tuple (a global: ``to_fixed_tuple`` needs a constant).
_MOTOR_NUMBERS = MOTOR_FIELDS * MOTOR_SLOTS


@njit(cache=CACHE, inline="always")
def _motor_values(row):
    """A kernel's ``motors`` tuple from a row of an array (see :func:`parameter_values`)."""
    return to_fixed_tuple(row, _MOTOR_NUMBERS)


def _batch_integrator(tyred, motored, loop):
    """Compile :func:`~wmrsim.sim.kernels.integrate_batch` without or with tyre friction,
    with no, quasi-static or stateful motors (constants of the copy); with tyres or motors it
    keeps the works.

    ``loop`` is ``prange`` (the parallel copy, robots shared among threads) or ``range``
    (the serial copy: no thread pool). It is a closure cell, so the two copies have
    different keys in numba's disk cache, which knows nothing of the ``parallel`` flag."""
    tracked = tyred or motored != NONE

    @njit(cache=CACHE, nogil=True, parallel=loop is prange)
    def integrate(scheme, implicit, params, solve, solve_last, stiff, kinds, in_times,
                  in_counts, in_values, tyre_rows, motor_rows, x0, dt, duration, n, snap_steps,
                  snap_times, stride, save_every, channels, states, drive, work, final, low,
                  high, bad_steps, bad_indices, cancel):
        """The loop of :func:`~wmrsim.sim.kernels.integrate_batch` for these options."""
        n_robots = x0.shape[0]
        n_channels = channels.shape[0]
        for i in loop(n_robots):
            p = parameter_values(params[i])
            tyres = _tyre_values(tyre_rows[i]) if tyred else NO_TYRES
            motors = _motor_values(motor_rows[i]) if motored != NONE else NO_MOTORS
            m, m_last = matrix_rows(solve[i]), matrix_rows(solve_last[i])
            stiff_i = matrix_rows(stiff[i])
            kind = kinds[i]
            count = in_counts[i]
            tt = in_times[i, :count]
            vv = in_values[i, :count]
            x, y, psi, u, v, r = x0[i, 0], x0[i, 1], x0[i, 2], x0[i, 3], x0[i, 4], x0[i, 5]
            c, s = math.cos(psi), math.sin(psi)
            q, works = NO_DRIVE, NO_WORK
            for k in range(n_channels):
                value = (x, y, psi, u, v, r)[channels[k]]
                low[i, k] = value
                high[i, k] = value
            row = 0
            if save_every:
                for j in range(6):
                    states[i, 0, j] = (x, y, psi, u, v, r)[j]
                if motored == STATEFUL:
                    for j in range(MOTOR_STATES):
                        drive[i, 0, j] = 0.0
                if tracked:
                    store_works(work[i], 0, works)
                row = 1
            bad_steps[i] = -1
            bad_indices[i] = -1
            t_next, snap, n_snaps = 0.0, 0, snap_steps.shape[0]
            for step in range(n):
                if (step & CANCEL_MASK) == 0 and cancel[0] != 0:
                    break
                t = t_next
                if step + 1 == n:  # the next step's time, written out as in integrate_body
                    t_next = duration
                elif snap < n_snaps and snap_steps[snap] == step + 1:
                    t_next = snap_times[snap]
                    snap += 1
                else:
                    t_next = min((step + 1) * dt, duration)
                h = t_next - t
                f1, f2, f4 = stage_inputs(scheme, kind, tt, vv, t, h)
                mm = m_last if step == n - 1 else m
                if motored == STATEFUL:  # a constant of the copy: numba keeps one branch
                    out = step_stateful(scheme, implicit, p, mm, stiff_i, h, x, y, psi, u, v, r,
                                         c, s, f1, f2, f4, tyred, tyres, motors, q, works)
                elif motored == QUASI_STATIC:
                    out = step_quasi_static(scheme, implicit, p, mm, stiff_i, h, x, y, psi, u,
                                             v, r, c, s, f1, f2, f4, tyred, tyres, motors, q,
                                             works)
                elif tracked:
                    out = step_tracked(scheme, implicit, p, mm, stiff_i, h, x, y, psi, u, v, r,
                                        c, s, f1, f2, f4, tyred, tyres, motors, q, works)
                else:
                    out = step_plain(scheme, implicit, p, mm, stiff_i, h, x, y, psi, u, v, r, c,
                                      s, f1, f2, f4, tyred, tyres, motors, q, works)
                nx, ny, npsi, nu, nv, nr, c, s = out[:8]
                nq = out[14]
                if (step + 1) % RESYNC == 0:
                    c, s = math.cos(npsi), math.sin(npsi)
                bad = first_bad(nx, ny, npsi, nu, nv, nr)
                if motored == STATEFUL and bad < 0:
                    bad = first_bad_drive(nq)
                    bad = bad + 6 if bad >= 0 else bad
                if bad >= 0:
                    bad_steps[i] = step + 1
                    bad_indices[i] = bad
                    break
                x, y, psi, u, v, r, q = nx, ny, npsi, nu, nv, nr, nq
                if tracked:
                    works = out[15]
                for k in range(n_channels):
                    value = (x, y, psi, u, v, r)[channels[k]]
                    low[i, k] = min(low[i, k], value)
                    high[i, k] = max(high[i, k], value)
                if save_every and ((step + 1) % stride == 0 or step + 1 == n):
                    for j in range(6):
                        states[i, row, j] = (x, y, psi, u, v, r)[j]
                    if motored == STATEFUL:
                        for j in range(MOTOR_STATES):
                            drive[i, row, j] = q[j]
                    if tracked:
                        store_works(work[i], row, works)
                    row += 1
            final[i, 0], final[i, 1], final[i, 2] = x, y, psi
            final[i, 3], final[i, 4], final[i, 5] = u, v, r
            if save_every:
                for later in range(row, states.shape[1]):
                    for j in range(6):
                        states[i, later, j] = np.nan
                    if motored == STATEFUL:
                        for j in range(MOTOR_STATES):
                            drive[i, later, j] = np.nan
                    if tracked:
                        for j in range(len(KERNEL_WORKS)):
                            work[i, later, j] = np.nan

    return integrate


#: :func:`~wmrsim.sim.kernels.integrate_batch` compiled without and with tyre friction, for
#: each ``motored``, in parallel (True) and serially (False); each copy is compiled on its
#: first use.
BATCH_INTEGRATORS = {(tyred, motored, parallel): _batch_integrator(tyred, motored,
                                                                   prange if parallel else range)
                     for tyred in (False, True) for motored in (NONE, QUASI_STATIC, STATEFUL)
                     for parallel in (True, False)}


drop_stale_cache(BATCH_INTEGRATORS[False, NONE, False], __file__, INLINED_MODULES)
