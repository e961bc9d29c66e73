"""The SIMD block kernel: robots sharing one input, stepped 128 lanes at a time.

The loop of :func:`wmrsim.sim.kernels.integrate_batch_vector` (which
documents its arguments and picks the copy and the threads). The robots live
in blocks of :data:`BLOCK` lanes, each block one 1-D array with row ``k`` of
lane ``j`` at ``k * BLOCK + j`` (:data:`BLOCK_ROWS` rows: the state, ``cos
psi, sin psi``, a flag, the parameters and a per-robot constant wrench), so
the compiler proves the rows disjoint and vectorises across robots. A block
steps through :func:`vector_step`, whose heading rotations are branch-free
polynomials (:func:`~wmrsim.physics.equations.rotate_by_series`, or with
``wide`` :func:`~wmrsim.physics.equations.rotate_by_polynomial`) renormalised
every step and resynchronised every :data:`VECTOR_RESYNC` steps; a lane that
turned too fast for its rotation or blew up is flagged for a rerun. The
learning task's kernels (:mod:`wmrsim.gym.kernel`) keep their robots in the
same blocks and step them with :data:`rk4_block_step`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from wmrsim.physics.equations import (
    N_PARAMETERS,
    POLYNOMIAL_RANGE,
    SERIES_ANGLE,
    body_rates,
    renormalised,
    rotate_by_polynomial,
    rotate_by_series,
)
from wmrsim.sim.inputs import wrench_at
from wmrsim.sim.integrators import EULER, SEMI_IMPLICIT_EULER
from wmrsim.sim.integrators import RK4_CODE as RK4
from wmrsim.sim.kernel_setup import INLINED_MODULES, disk_cache, drop_stale_cache
from wmrsim.sim.kernel_steps import CANCEL_MASK  # first: it registers the jitable physics
from wmrsim.sim.stepping import DIVERGENCE_LIMIT, step_time


def _cache_probe() -> None:
    """Nothing: numba's cache locators are asked about this function (this file's folder)."""


#: Whether this file's kernels are cached on disk (:func:`~wmrsim.sim.kernel_setup.disk_cache`).
CACHE = disk_cache(_cache_probe)
#: Steps between resynchronising the carried cos psi, sin psi with the library functions:
#: the carried pair is renormalised every step, so only its phase can drift (by round-off,
#: ~1e-16 a step), and it is resynchronised less often than the per-robot kernels'
#: (:data:`~wmrsim.sim.kernel_steps.RESYNC`).
VECTOR_RESYNC = 1024

#: Robots per block of the vectorised batch kernel: a block's state fits in the L1/L2 cache.
BLOCK = 128
#: Rows of a block: state (6), cos psi, sin psi, ok, the parameters p (N_PARAMETERS), and the
#: per-robot constant wrench (3).
_COS, _SIN, _OK, _PARAMS = 6, 7, 8, 9
_BASE = _PARAMS + N_PARAMETERS
_ROWS = _BASE + 3


@njit(cache=CACHE, inline="always", fastmath={"contract"})
def _turned(wide, c, s, angle):
    """``c, s`` rotated by a stage's ``angle``: the short series, or with ``wide`` the
    polynomial that reaches 4 rad (a compile-time constant of each block stepper)."""
    if wide:
        return rotate_by_polynomial(c, s, angle)
    return rotate_by_series(c, s, angle)


@njit(cache=CACHE, inline="always", fastmath={"contract"})
def vector_step(scheme, wide, p, c, s, x, y, psi, u, v, r, f1, f2, f4, h):
    """One step with ``cos psi, sin psi`` carried in ``c, s``; returns the state, c, s, ok.

    The same stages as :func:`~wmrsim.sim.kernel_steps.step_plain` (without implicit
    damping), with every heading rotation done by :func:`rotate_by_series` (increments up to
    :data:`SERIES_ANGLE`) or, with ``wide``, :func:`rotate_by_polynomial` (up
    to :data:`POLYNOMIAL_RANGE`), so the loop over robots has no library calls
    and compiles to SIMD code; the carried ``c, s`` are renormalised every
    step. ``ok`` is False when a value is not finite or the sum of magnitudes
    passes the limit, or a heading increment passes the rotation's range;
    such robots are rerun (a fast spinner by the wide variant, the rest by
    the scalar kernel, which applies the exact rules).
    """
    k1 = body_rates(p, c, s, u, v, r, f1[0], f1[1], f1[2])
    if scheme == RK4:
        half = 0.5 * h
        a1 = half * k1[2]
        c2, s2 = _turned(wide, c, s, a1)
        k2 = body_rates(p, c2, s2, u + half * k1[3], v + half * k1[4], r + half * k1[5],
                        f2[0], f2[1], f2[2])
        a2 = half * k2[2]
        c3, s3 = _turned(wide, c, s, a2)
        k3 = body_rates(p, c3, s3, u + half * k2[3], v + half * k2[4], r + half * k2[5],
                        f2[0], f2[1], f2[2])
        a3 = h * k3[2]
        c4, s4 = _turned(wide, c, s, a3)
        k4 = body_rates(p, c4, s4, u + h * k3[3], v + h * k3[4], r + h * k3[5],
                        f4[0], f4[1], f4[2])
        w = h / 6.0
        turn = w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        nx = x + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        ny = y + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        nu = u + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        nv = v + w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
        nr = r + w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
        widest = max(max(abs(a1), abs(a2)), max(abs(a3), abs(turn)))
    else:
        nu, nv, nr = u + h * k1[3], v + h * k1[4], r + h * k1[5]
        if scheme == EULER:
            nx, ny, turn = x + h * k1[0], y + h * k1[1], h * k1[2]
        else:
            nx, ny, turn = x + h * (c * nu - s * nv), y + h * (s * nu + c * nv), h * nr
        widest = abs(turn)
    npsi = psi + turn
    if wide:
        nc, ns = rotate_by_polynomial(c, s, turn)  # renormalises itself
        reach = POLYNOMIAL_RANGE
    else:
        nc, ns = rotate_by_series(c, s, turn)
        nc, ns = renormalised(nc, ns)
        reach = SERIES_ANGLE
    total = abs(nx) + abs(ny) + abs(npsi) + abs(nu) + abs(nv) + abs(nr)
    ok = (total <= DIVERGENCE_LIMIT) & (widest <= reach)
    return nx, ny, npsi, nu, nv, nr, nc, ns, ok


def _block_stepper(scheme, wide):
    """Compile the SIMD loop that advances a whole block by one step of ``scheme``.

    All of a block lives in one 1-D array at offsets ``k * BLOCK + j``, which
    lets the compiler prove the rows disjoint and vectorise across robots;
    ``scheme`` and ``wide`` (the rotation, see :func:`vector_step`) are
    constants of each compiled copy, so the loop has no branch.
    """

    @njit(cache=CACHE, fastmath={"contract"})
    def advance(blk, g1, g2, g4, h):
        b = BLOCK
        for j in range(b):
            q = _PARAMS * b + j  # p[k] of robot j is blk[q + k b]
            p = (blk[q], blk[q + b], blk[q + 2 * b], blk[q + 3 * b], blk[q + 4 * b],
                 blk[q + 5 * b], blk[q + 6 * b], blk[q + 7 * b], blk[q + 8 * b], blk[q + 9 * b],
                 blk[q + 10 * b], blk[q + 11 * b], blk[q + 12 * b], blk[q + 13 * b],
                 blk[q + 14 * b])
            b0, b1, b2 = blk[_BASE * b + j], blk[(_BASE + 1) * b + j], blk[(_BASE + 2) * b + j]
            out = vector_step(scheme, wide, p, blk[_COS * b + j], blk[_SIN * b + j], blk[j],
                               blk[b + j], blk[2 * b + j], blk[3 * b + j], blk[4 * b + j],
                               blk[5 * b + j],
                               (b0 + g1[0], b1 + g1[1], b2 + g1[2]),
                               (b0 + g2[0], b1 + g2[1], b2 + g2[2]),
                               (b0 + g4[0], b1 + g4[1], b2 + g4[2]), h)
            blk[j] = out[0]
            blk[b + j] = out[1]
            blk[2 * b + j] = out[2]
            blk[3 * b + j] = out[3]
            blk[4 * b + j] = out[4]
            blk[5 * b + j] = out[5]
            blk[_COS * b + j] = out[6]
            blk[_SIN * b + j] = out[7]
            blk[_OK * b + j] = blk[_OK * b + j] * out[8]

    return advance


_advance_rk4 = _block_stepper(RK4, False)
_advance_euler = _block_stepper(EULER, False)
_advance_semi_implicit = _block_stepper(SEMI_IMPLICIT_EULER, False)
_advance_rk4_wide = _block_stepper(RK4, True)
_advance_euler_wide = _block_stepper(EULER, True)
_advance_semi_implicit_wide = _block_stepper(SEMI_IMPLICIT_EULER, True)

#: The block layout, for kernels that keep their robots in blocks (:mod:`wmrsim.gym.kernel`):
#: row ``k`` of lane ``j`` at ``k * BLOCK + j`` (the state's six, then the rows below).
BLOCK_ROWS, BLOCK_COS, BLOCK_SIN, BLOCK_OK, BLOCK_PARAMS, BLOCK_BASE = (_ROWS, _COS, _SIN, _OK,
                                                                        _PARAMS, _BASE)
#: One rk4 step of a whole block with the short and the wide rotation, for such kernels:
#: ``step(blk, g1, g2, g4, h)`` with the stage inputs added to each lane's base wrench.
rk4_block_step, rk4_block_step_wide = _advance_rk4, _advance_rk4_wide


def _batch_vector(wide, loop):
    """Compile :func:`~wmrsim.sim.kernels.integrate_batch_vector` for one rotation (``wide``: see
    :func:`vector_step`), a constant of each copy: numba prunes the other branch, so the
    common, narrow copy never compiles the wide steppers. (The steppers are module
    globals, not closure cells: numba's disk cache keys a closure on its cells' pickles.)
    ``loop`` is ``prange`` or ``range``: the parallel or the serial copy (see
    :mod:`wmrsim.sim.batch_kernel`)."""

    @njit(cache=CACHE, nogil=True, parallel=loop is prange)
    def integrate(scheme, params, base, kind, in_times, in_values, x0, dt, duration, n,
                  snap_steps, snap_times, stride, save_every, channels, states, final, low, high,
                  ok, cancel):
        """The loop of :func:`~wmrsim.sim.kernels.integrate_batch_vector` for this rotation."""
        n_robots = x0.shape[1]
        n_channels = channels.shape[0]
        n_blocks = (n_robots + BLOCK - 1) // BLOCK
        b = BLOCK
        for block in loop(n_blocks):
            lo = block * b
            m = min(b, n_robots - lo)
            blk = np.empty(_ROWS * b)
            for j in range(b):
                i = lo + min(j, m - 1)  # a partial block repeats its last robot
                for k in range(6):
                    blk[k * b + j] = x0[k, i]
                blk[_COS * b + j] = math.cos(x0[2, i])
                blk[_SIN * b + j] = math.sin(x0[2, i])
                blk[_OK * b + j] = 1.0
                for k in range(N_PARAMETERS):
                    blk[(_PARAMS + k) * b + j] = params[k, i]
                for k in range(3):
                    blk[(_BASE + k) * b + j] = base[k, i]
            for j in range(m):
                for k in range(n_channels):
                    low[lo + j, k] = blk[channels[k] * b + j]
                    high[lo + j, k] = blk[channels[k] * b + j]
            row = 0
            if save_every:
                for j in range(m):
                    for k in range(6):
                        states[lo + j, 0, k] = blk[k * b + j]
                row = 1
            t_next, snap = 0.0, 0
            for step in range(n):
                if (step & CANCEL_MASK) == 0 and cancel[0] != 0:
                    break
                t = t_next
                t_next, snap = step_time(step + 1, dt, duration, n, snap_steps, snap_times, snap)
                h = t_next - t
                g1 = wrench_at(kind, in_times, in_values, t)
                g2 = wrench_at(kind, in_times, in_values, t + 0.5 * h)
                g4 = wrench_at(kind, in_times, in_values, np.nextafter(t + h, t))
                if wide:
                    if scheme == RK4:
                        _advance_rk4_wide(blk, g1, g2, g4, h)
                    elif scheme == EULER:
                        _advance_euler_wide(blk, g1, g2, g4, h)
                    else:
                        _advance_semi_implicit_wide(blk, g1, g2, g4, h)
                elif scheme == RK4:
                    _advance_rk4(blk, g1, g2, g4, h)
                elif scheme == EULER:
                    _advance_euler(blk, g1, g2, g4, h)
                else:
                    _advance_semi_implicit(blk, g1, g2, g4, h)
                if (step + 1) % VECTOR_RESYNC == 0:
                    for j in range(b):
                        blk[_COS * b + j] = math.cos(blk[2 * b + j])
                        blk[_SIN * b + j] = math.sin(blk[2 * b + j])
                for k in range(n_channels):
                    offset = channels[k] * b
                    for j in range(m):
                        low[lo + j, k] = min(low[lo + j, k], blk[offset + j])
                        high[lo + j, k] = max(high[lo + j, k], blk[offset + j])
                if save_every and ((step + 1) % stride == 0 or step + 1 == n):
                    for j in range(m):
                        for k in range(6):
                            states[lo + j, row, k] = blk[k * b + j]
                    row += 1
            for j in range(m):
                ok[lo + j] = blk[_OK * b + j] == 1.0
                for k in range(6):
                    final[lo + j, k] = blk[k * b + j]

    return integrate


#: :func:`~wmrsim.sim.kernels.integrate_batch_vector` for each rotation, in parallel (True)
#: and serially (False).
VECTOR_INTEGRATORS = {(wide, parallel): _batch_vector(wide, prange if parallel else range)
                      for wide in (False, True) for parallel in (True, False)}


drop_stale_cache(_advance_rk4, __file__, INLINED_MODULES)
