"""Compiled fixed-step integration of the body-frame model (numba, cached on disk).

The kernels step the same equations as the reference path — they call the
functions of :mod:`wmrsim.equations` and :func:`wmrsim.inputs.wrench_at` —
with the state held in scalars, so a step allocates nothing. Three things
differ from the reference path only at round-off level (tests hold them to
1e-12):

- ``cos psi, sin psi`` are carried from step to step and rotated by each
  stage's heading increment (:func:`wmrsim.equations.rotate_by`, or the
  branch-free :func:`~wmrsim.equations.rotate_by_polynomial` in the SIMD
  batch), and resynchronised with the library functions every
  :data:`RESYNC` steps, instead of calling the trigonometric functions at
  every stage;
- sums are evaluated in a fixed order rather than by BLAS, and multiply-adds
  may be fused (FMA);
- the wrench and acceleration stored with a state come from the next step's
  first stage, which evaluates exactly them.

:func:`integrate_body` runs one robot (compiled once per input kind);
:func:`integrate_batch` runs many in parallel (``prange`` over robots), each
with its own parameters, state and input; :func:`integrate_batch_vector`
vectorises a shared input across robots in cache-sized blocks. Both store
every ``stride``-th step or only the final state and running reductions.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

from wmrsim._jit import JITABLE
from wmrsim.equations import (
    POLYNOMIAL_RANGE,
    body_acceleration,
    body_rates,
    matrix_vector,
    rotate_by,
    rotate_by_polynomial,
)
from wmrsim.inputs import CONSTANT, PIECEWISE, SINE, TABLE, wrench_at
from wmrsim.integrators import EULER, SCHEME_CODES, SEMI_IMPLICIT_EULER  # noqa: F401
from wmrsim.integrators import RK4_CODE as RK4

for _function in JITABLE:  # the equations and inputs become callable from kernels
    register_jitable(_function)
LIMIT = 1e10
#: Steps between resynchronising the carried cos psi, sin psi with the library functions.
RESYNC = 64


def implicit_solve(stiff_velocity: np.ndarray, h: float) -> np.ndarray:
    """``(I - h A)^-1`` for the velocity block ``A = -D^-1 B`` (3 x 3), as the reference path."""
    return np.linalg.inv(np.eye(3) - h * stiff_velocity)


@njit(cache=True, inline="always", fastmath={"contract"})
def _step(scheme, implicit, p, solve, stiff, kind, in_times, in_values, t, h,
          x, y, psi, u, v, r, c, s):
    """One step of ``scheme`` from ``(t, state)`` with ``c, s = cos psi, sin psi``.

    Returns one tuple: the new state (6), the new ``c, s`` (rotated by the
    step's turn), and the wrench and ``zeta_dot`` at the *start* state (3 + 3),
    which a caller storing that state reuses instead of evaluating them again.
    """
    f_x, f_y, m_z = wrench_at(kind, in_times, in_values, t)
    k1 = body_rates(p, c, s, u, v, r, f_x, f_y, m_z)
    if scheme == RK4:
        half = 0.5 * h
        t_mid = t + half
        g_x, g_y, g_z = wrench_at(kind, in_times, in_values, t_mid)
        c2, s2 = rotate_by(c, s, half * k1[2])
        k2 = body_rates(p, c2, s2, u + half * k1[3], v + half * k1[4], r + half * k1[5],
                        g_x, g_y, g_z)
        c3, s3 = rotate_by(c, s, half * k2[2])
        k3 = body_rates(p, c3, s3, u + half * k2[3], v + half * k2[4], r + half * k2[5],
                        g_x, g_y, g_z)
        # the last stage takes the input's left limit at the step end (see integrators.RK4);
        # only a piecewise input jumps, so only it needs the extra library call
        t_end = np.nextafter(t + h, t) if kind == PIECEWISE else t + h
        e_x, e_y, e_z = wrench_at(kind, in_times, in_values, t_end)
        c4, s4 = rotate_by(c, s, h * k3[2])
        k4 = body_rates(p, c4, s4, u + h * k3[3], v + h * k3[4], r + h * k3[5], e_x, e_y, e_z)
        w = h / 6.0
        turn = w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        nc, ns = rotate_by(c, s, turn)
        return (
            x + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            y + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            psi + turn,
            u + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            v + w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            r + w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            nc, ns, f_x, f_y, m_z, k1[3], k1[4], k1[5],
        )
    if implicit:
        a_u, a_v, a_r = matrix_vector(stiff, u, v, r)
        u1, v1, r1 = matrix_vector(solve, u + h * (k1[3] - a_u), v + h * (k1[4] - a_v),
                                   r + h * (k1[5] - a_r))
    else:
        u1, v1, r1 = u + h * k1[3], v + h * k1[4], r + h * k1[5]
    if scheme == EULER:
        nc, ns = rotate_by(c, s, h * k1[2])
        return (x + h * k1[0], y + h * k1[1], psi + h * k1[2], u1, v1, r1, nc, ns,
                f_x, f_y, m_z, k1[3], k1[4], k1[5])
    # semi-implicit Euler: the pose moves with the updated velocity, J(psi_i) zeta_{i+1}
    nc, ns = rotate_by(c, s, h * r1)
    return (x + h * (c * u1 - s * v1), y + h * (s * u1 + c * v1), psi + h * r1, u1, v1, r1, nc, ns,
            f_x, f_y, m_z, k1[3], k1[4], k1[5])


@njit(cache=True, inline="always")
def _first_bad(x, y, psi, u, v, r):
    """Index of the first component beyond the limit or not finite, else -1."""
    if abs(x) + abs(y) + abs(psi) + abs(u) + abs(v) + abs(r) <= LIMIT:  # the common case
        return -1
    values = (x, y, psi, u, v, r)
    for j in range(6):
        if not abs(values[j]) <= LIMIT:
            return j
    return -1


@njit(cache=True, inline="always")
def _keep(states, row, x, y, psi, u, v, r):
    states[row, 0] = x
    states[row, 1] = y
    states[row, 2] = psi
    states[row, 3] = u
    states[row, 4] = v
    states[row, 5] = r


@njit(cache=True, inline="always")
def _store(states, taus, accels, row, p, kind, in_times, in_values, t, x, y, psi, u, v, r):
    """Keep a state with the wrench and ``zeta_dot`` evaluated at it."""
    _keep(states, row, x, y, psi, u, v, r)
    f_x, f_y, m_z = wrench_at(kind, in_times, in_values, t)
    taus[row, 0] = f_x
    taus[row, 1] = f_y
    taus[row, 2] = m_z
    a = body_acceleration(p, u, v, r, f_x, f_y, m_z)
    accels[row, 0] = a[0]
    accels[row, 1] = a[1]
    accels[row, 2] = a[2]


def _body_integrator(kind):
    """Compile :func:`integrate_body` for one input ``kind`` (a constant of the copy).

    Knowing the kind at compile time lets the input evaluation inline into
    the step, which about doubles the speed of the loop.
    """

    @njit(cache=True, fastmath={"contract"})
    def integrate(scheme, implicit, p, solve, solve_last, stiff, in_times, in_values, x0,
                  times, stride, states, taus, accels):
        """The loop of :func:`integrate_body` for this input kind."""
        n = times.shape[0] - 1
        x, y, psi, u, v, r = x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]
        c, s = math.cos(psi), math.sin(psi)
        _keep(states, 0, x, y, psi, u, v, r)
        pending = 0  # stored row whose wrench and acceleration the next step provides
        row = 1
        countdown = stride  # steps to the next stored row (a counter: no division per step)
        for i in range(n):
            t = times[i]
            h = times[i + 1] - t
            if implicit and i == n - 1:
                out = _step(scheme, implicit, p, solve_last, stiff, kind, in_times, in_values,
                            t, h, x, y, psi, u, v, r, c, s)
            else:
                out = _step(scheme, implicit, p, solve, stiff, kind, in_times, in_values, t, h,
                            x, y, psi, u, v, r, c, s)
            nx, ny, npsi, nu, nv, nr, c, s = out[:8]
            if pending >= 0:
                taus[pending, 0], taus[pending, 1], taus[pending, 2] = out[8], out[9], out[10]
                accels[pending, 0], accels[pending, 1] = out[11], out[12]
                accels[pending, 2] = out[13]
                pending = -1
            if (i + 1) % RESYNC == 0:
                c, s = math.cos(npsi), math.sin(npsi)
            bad = _first_bad(nx, ny, npsi, nu, nv, nr)
            if bad >= 0:
                if i % stride != 0:
                    _store(states, taus, accels, row, p, kind, in_times, in_values, t,
                           x, y, psi, u, v, r)
                    row += 1
                return row, i + 1, bad, (nx, ny, npsi, nu, nv, nr)[bad]
            x, y, psi, u, v, r = nx, ny, npsi, nu, nv, nr
            countdown -= 1
            if countdown == 0 or i + 1 == n:
                countdown = stride
                _keep(states, row, x, y, psi, u, v, r)
                pending = row
                row += 1
        if pending >= 0:  # the final state: no next step to provide them
            _store(states, taus, accels, pending, p, kind, in_times, in_values, times[n],
                   x, y, psi, u, v, r)
        return row, -1, -1, 0.0

    return integrate


#: :func:`integrate_body` compiled for each input kind (see :mod:`wmrsim.inputs`).
_BODY_INTEGRATORS = {kind: _body_integrator(kind) for kind in (CONSTANT, PIECEWISE, SINE, TABLE)}


def is_loaded(kind: int) -> bool:
    """Whether the single-robot kernel for input ``kind`` is compiled in this process."""
    return bool(_BODY_INTEGRATORS[kind].signatures)


def integrate_body(scheme, implicit, p, solve, solve_last, stiff, kind, in_times, in_values, x0,
                   times, stride, states, taus, accels):
    """Integrate one robot over the step times ``times`` (s), storing every ``stride``-th step.

    Fills ``states`` (rows, 6) with ``[x, y, psi, u, v, r]``, ``taus`` and
    ``accels`` (rows, 3) with the wrench and ``zeta_dot`` at each stored
    state; the final step is always stored. Returns ``(rows, bad_step,
    bad_index, bad_value)``: on a blow-up the step and component that went
    bad (the last good state is stored too), else ``bad_step = -1``.
    ``solve`` is ``(I - dt A)^-1`` for the regular step and ``solve_last``
    the same for the last step, which is shorter when the duration is not a
    multiple of dt. Dispatches to the copy compiled for the input ``kind``.
    """
    return _BODY_INTEGRATORS[kind](scheme, implicit, p, solve, solve_last, stiff, in_times,
                                   in_values, x0, times, stride, states, taus, accels)


@njit(cache=True, parallel=True)
def integrate_batch(scheme, implicit, params, solve, solve_last, stiff, kinds, in_times,
                    in_counts, in_values, x0, times, stride, save_every, channels, states,
                    final, low, high, bad_steps, bad_indices):
    """Integrate N robots in parallel over the shared step times ``times`` (s).

    Robot ``i`` has its parameter row ``params[i]`` (the layout of
    :mod:`wmrsim.equations`), implicit-damping matrices ``solve[i]``,
    ``solve_last[i]``, ``stiff[i]``, and its own input: ``kinds[i]`` with the
    first ``in_counts[i]`` rows of ``in_times[i]`` and ``in_values[i]``.
    With ``save_every`` the state is written to ``states[i, row]`` every
    ``stride``-th step and at the end; always, ``final[i]`` gets the last good
    state and ``low[i, k]`` / ``high[i, k]`` the running minimum and maximum
    of state component ``channels[k]`` over every step. A robot that blows up
    stops there: ``bad_steps[i]`` is the step (else -1) and ``bad_indices[i]``
    the component; its later rows are NaN.
    """
    n_robots = x0.shape[0]
    n = times.shape[0] - 1
    n_channels = channels.shape[0]
    for i in prange(n_robots):
        p = params[i]
        kind = kinds[i]
        count = in_counts[i]
        tt = in_times[i, :count]
        vv = in_values[i, :count]
        x, y, psi, u, v, r = x0[i, 0], x0[i, 1], x0[i, 2], x0[i, 3], x0[i, 4], x0[i, 5]
        c, s = math.cos(psi), math.sin(psi)
        for k in range(n_channels):
            value = (x, y, psi, u, v, r)[channels[k]]
            low[i, k] = value
            high[i, k] = value
        row = 0
        if save_every:
            for j in range(6):
                states[i, 0, j] = (x, y, psi, u, v, r)[j]
            row = 1
        bad_steps[i] = -1
        bad_indices[i] = -1
        for step in range(n):
            t = times[step]
            h = times[step + 1] - t
            m = solve_last[i] if step == n - 1 else solve[i]
            nx, ny, npsi, nu, nv, nr, c, s = _step(scheme, implicit, p, m, stiff[i], kind, tt,
                                                   vv, t, h, x, y, psi, u, v, r, c, s)[:8]
            if (step + 1) % RESYNC == 0:
                c, s = math.cos(npsi), math.sin(npsi)
            bad = _first_bad(nx, ny, npsi, nu, nv, nr)
            if bad >= 0:
                bad_steps[i] = step + 1
                bad_indices[i] = bad
                break
            x, y, psi, u, v, r = nx, ny, npsi, nu, nv, nr
            for k in range(n_channels):
                value = (x, y, psi, u, v, r)[channels[k]]
                low[i, k] = min(low[i, k], value)
                high[i, k] = max(high[i, k], value)
            if save_every and ((step + 1) % stride == 0 or step + 1 == n):
                for j in range(6):
                    states[i, row, j] = (x, y, psi, u, v, r)[j]
                row += 1
        final[i, 0], final[i, 1], final[i, 2] = x, y, psi
        final[i, 3], final[i, 4], final[i, 5] = u, v, r
        if save_every:
            for later in range(row, states.shape[1]):
                for j in range(6):
                    states[i, later, j] = np.nan



#: Robots per block of the vectorised batch kernel: a block's state fits in the L1/L2 cache.
BLOCK = 128
#: Rows of a block: state (0-5), cos psi (6), sin psi (7), ok (8), parameters (9-23), base (24-26).
_ROWS = 27


@njit(cache=True, inline="always", fastmath={"contract"})
def _vector_step(scheme, p, c, s, x, y, psi, u, v, r, f1, f2, f4, h):
    """One step with ``cos psi, sin psi`` carried in ``c, s``; returns the state, c, s, ok.

    The same stages as :func:`_step` (without implicit damping), with every
    heading rotation done by :func:`rotate_by_polynomial`, so the loop over
    robots has no library calls and compiles to SIMD code. ``ok`` is False
    when a value is not finite or the sum of magnitudes passes the limit, or
    a heading increment passes the polynomial's range; such robots are rerun
    by the scalar kernel, which applies the exact rules.
    """
    k1 = body_rates(p, c, s, u, v, r, f1[0], f1[1], f1[2])
    if scheme == RK4:
        half = 0.5 * h
        a1 = half * k1[2]
        c2, s2 = rotate_by_polynomial(c, s, a1)
        k2 = body_rates(p, c2, s2, u + half * k1[3], v + half * k1[4], r + half * k1[5],
                        f2[0], f2[1], f2[2])
        a2 = half * k2[2]
        c3, s3 = rotate_by_polynomial(c, s, a2)
        k3 = body_rates(p, c3, s3, u + half * k2[3], v + half * k2[4], r + half * k2[5],
                        f2[0], f2[1], f2[2])
        a3 = h * k3[2]
        c4, s4 = rotate_by_polynomial(c, s, a3)
        k4 = body_rates(p, c4, s4, u + h * k3[3], v + h * k3[4], r + h * k3[5],
                        f4[0], f4[1], f4[2])
        w = h / 6.0
        turn = w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        nx = x + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        ny = y + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        nu = u + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        nv = v + w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
        nr = r + w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
        widest = abs(a1) + abs(a2) + abs(a3) + abs(turn)
    else:
        nu, nv, nr = u + h * k1[3], v + h * k1[4], r + h * k1[5]
        if scheme == EULER:
            nx, ny, turn = x + h * k1[0], y + h * k1[1], h * k1[2]
        else:
            nx, ny, turn = x + h * (c * nu - s * nv), y + h * (s * nu + c * nv), h * nr
        widest = abs(turn)
    npsi = psi + turn
    nc, ns = rotate_by_polynomial(c, s, turn)
    total = abs(nx) + abs(ny) + abs(npsi) + abs(nu) + abs(nv) + abs(nr)
    ok = (total <= LIMIT) & (widest <= POLYNOMIAL_RANGE)
    return nx, ny, npsi, nu, nv, nr, nc, ns, ok


def _block_stepper(scheme):
    """Compile the SIMD loop that advances a whole block by one step of ``scheme``.

    All of a block lives in one 1-D array at offsets ``k * BLOCK + j``, which
    lets the compiler prove the rows disjoint and vectorise across robots;
    ``scheme`` is a constant of each compiled copy, so the loop has no branch.
    """

    @njit(cache=True, fastmath={"contract"})
    def advance(blk, g1, g2, g4, h):
        b = BLOCK
        for j in range(b):
            p = (blk[9 * b + j], blk[10 * b + j], blk[11 * b + j], blk[12 * b + j],
                 blk[13 * b + j], blk[14 * b + j], blk[15 * b + j], blk[16 * b + j],
                 blk[17 * b + j], blk[18 * b + j], blk[19 * b + j], blk[20 * b + j],
                 blk[21 * b + j], blk[22 * b + j], blk[23 * b + j])
            b0, b1, b2 = blk[24 * b + j], blk[25 * b + j], blk[26 * b + j]
            out = _vector_step(scheme, p, blk[6 * b + j], blk[7 * b + j], blk[j], blk[b + j],
                               blk[2 * b + j], blk[3 * b + j], blk[4 * b + j], blk[5 * b + j],
                               (b0 + g1[0], b1 + g1[1], b2 + g1[2]),
                               (b0 + g2[0], b1 + g2[1], b2 + g2[2]),
                               (b0 + g4[0], b1 + g4[1], b2 + g4[2]), h)
            blk[j] = out[0]
            blk[b + j] = out[1]
            blk[2 * b + j] = out[2]
            blk[3 * b + j] = out[3]
            blk[4 * b + j] = out[4]
            blk[5 * b + j] = out[5]
            blk[6 * b + j] = out[6]
            blk[7 * b + j] = out[7]
            blk[8 * b + j] = blk[8 * b + j] * out[8]

    return advance


_advance_rk4 = _block_stepper(RK4)
_advance_euler = _block_stepper(EULER)
_advance_semi_implicit = _block_stepper(SEMI_IMPLICIT_EULER)


@njit(cache=True, parallel=True)
def integrate_batch_vector(scheme, params, base, kind, in_times, in_values, x0, times, stride,
                           save_every, channels, states, final, low, high, ok):
    """Vectorised batch for a shared input: blocks of robots in parallel, SIMD within a block.

    Structure of arrays: ``params`` (15, N), ``base`` (3, N) a per-robot
    constant wrench added to the shared input ``(kind, in_times, in_values)``
    (N, N, N m), ``x0`` (6, N). Outputs as :func:`integrate_batch`, plus
    ``ok[i]`` False for a robot the scalar kernel must redo.
    """
    n_robots = x0.shape[1]
    n = times.shape[0] - 1
    n_channels = channels.shape[0]
    n_blocks = (n_robots + BLOCK - 1) // BLOCK
    b = BLOCK
    for block in prange(n_blocks):
        lo = block * b
        m = min(b, n_robots - lo)
        blk = np.empty(_ROWS * b)
        for j in range(b):
            i = lo + min(j, m - 1)  # a partial block repeats its last robot
            for k in range(6):
                blk[k * b + j] = x0[k, i]
            blk[6 * b + j] = math.cos(x0[2, i])
            blk[7 * b + j] = math.sin(x0[2, i])
            blk[8 * b + j] = 1.0
            for k in range(15):
                blk[(9 + k) * b + j] = params[k, i]
            for k in range(3):
                blk[(24 + k) * b + j] = base[k, i]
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
        for step in range(n):
            t = times[step]
            h = times[step + 1] - t
            g1 = wrench_at(kind, in_times, in_values, t)
            g2 = wrench_at(kind, in_times, in_values, t + 0.5 * h)
            g4 = wrench_at(kind, in_times, in_values, np.nextafter(t + h, t))
            if scheme == RK4:
                _advance_rk4(blk, g1, g2, g4, h)
            elif scheme == EULER:
                _advance_euler(blk, g1, g2, g4, h)
            else:
                _advance_semi_implicit(blk, g1, g2, g4, h)
            if (step + 1) % RESYNC == 0:
                for j in range(b):
                    blk[6 * b + j] = math.cos(blk[2 * b + j])
                    blk[7 * b + j] = math.sin(blk[2 * b + j])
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
            ok[lo + j] = blk[8 * b + j] == 1.0
            for k in range(6):
                final[lo + j, k] = blk[k * b + j]

#: Modules whose code the kernels compile in (through ``register_jitable`` or module
#: constants): numba keys its disk cache on this file alone, so these are fingerprinted too.
INLINED_MODULES = ("wmrsim.equations", "wmrsim.inputs", "wmrsim.integrators")
#: Name of the fingerprint file beside numba's cache files.
FINGERPRINT_FILE = "wmrsim-kernels.fingerprint"


def source_fingerprint() -> str:
    """SHA-256 of this file and of every module in :data:`INLINED_MODULES`."""
    import hashlib
    import importlib

    digest = hashlib.sha256(Path(__file__).read_bytes())
    for name in INLINED_MODULES:
        digest.update(Path(importlib.import_module(name).__file__).read_bytes())
    return digest.hexdigest()


def cache_folder() -> Path | None:
    """The folder numba caches these kernels in, or None when it cannot say.

    Read from a compiled dispatcher's cache locator (numba internals, stable
    since numba 0.49); every kernel of this module shares the one folder.
    """
    try:
        return Path(integrate_batch._cache._cache_path)
    except AttributeError:  # pragma: no cover - a numba without that attribute
        return None


def _drop_stale_cache() -> None:
    """Discard numba's on-disk cache of these kernels when the physics they inline changed.

    numba checks only this file's timestamp, so an edit to
    :mod:`wmrsim.equations`, :mod:`wmrsim.inputs` or :mod:`wmrsim.integrators`
    would otherwise keep running the old compiled code. The fingerprint of
    all of them (:func:`source_fingerprint`) sits beside the cache; when it
    differs, the cached kernels of this module are removed before any is loaded.
    """
    folder = cache_folder()
    if folder is None:  # pragma: no cover
        return
    fingerprint = source_fingerprint()
    stamp = folder / FINGERPRINT_FILE
    try:
        if stamp.is_file() and stamp.read_text() == fingerprint:
            return
        for cached in folder.glob(f"{Path(__file__).stem}.*.nb[ic]"):
            cached.unlink(missing_ok=True)
        folder.mkdir(parents=True, exist_ok=True)
        stamp.write_text(fingerprint)
    except OSError:  # a read-only install: numba then caches elsewhere or not at all
        return


_drop_stale_cache()
