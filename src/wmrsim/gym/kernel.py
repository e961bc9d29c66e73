"""The learning task's step for N robots at once, compiled: integration, observation, reward.

The robots live in blocks of :data:`~wmrsim.sim.kernels.BLOCK` lanes, the
layout of the SIMD batch kernel (:data:`~wmrsim.sim.kernels.BLOCK_ROWS` rows:
the state ``x, y, psi, u, v, r``, ``cos psi, sin psi``, a flag, the parameter
vector ``p`` and the held wrench), kept from step to step. :func:`step_blocks`
moves each block through one control period with the batch kernel's own rk4
block stepper (:data:`~wmrsim.sim.kernels.rk4_block_step`) and, in the same
pass over the block while it is in cache, writes each robot's observation,
reward and episode end; a robot integrated elsewhere (the tyres of a
skid-steer, by the per-robot batch kernel) is taken in instead. Each kernel has a
parallel copy (``prange`` over blocks or robots) and a serial one, which the fleet runs
for work too small to pay for a thread (:func:`threads_for`): a single environment never
starts numba's thread pool. The quantities (SI units):

- the target: the goal pose (task ``reach``) or the reference's pose and body
  velocity at the robot's own time (task ``track``, a table row per control
  period);
- the error in the robot's axes, ``e_x = cos(psi) dx + sin(psi) dy``,
  ``e_y = -sin(psi) dx + cos(psi) dy`` (m), and the heading error ``e_psi``;
- the observation, 10 numbers (float32): ``e_x, e_y`` (m), ``sin e_psi,
  cos e_psi``, the body velocity ``u, v, r`` (m/s, m/s, rad/s) and the
  target's own body velocity ``u_t, v_t, r_t`` (zero for a goal);
- the distance ``d = |(e_x, e_y)|`` (m) and the heading cost
  ``h = (1 - cos e_psi) / 2`` in [0, 1].

Rewards (``w_h``: m, the heading weight; ``w_a`` the effort weight; ``a`` the
action, the wheel torques over their limits; ``dt`` the control period):

- reach: ``Phi' - Phi - w_a dt mean(a^2)`` with the potential ``Phi = -(d + w_h h)``
  (shaping that keeps the best policy, Ng, Harada and Russell 1999), plus the
  bonus on reaching (``d`` and ``|e_psi|`` within the tolerances), which ends
  the episode;
- track: ``dt (1 - d / d_lost - w_h h - w_a mean(a^2))``: up to ``dt`` per step
  close to the reference, so an episode's return is about the seconds tracked
  well; straying beyond ``d_lost`` ends the episode;
- a robot whose new state is not finite or beyond :data:`STATE_LIMITS`, or whose
  heading turned by more than the wide rotation's 4 rad in a stage (diverged),
  keeps its last good state, earns ``-penalty`` and ends its episode.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit, prange

from wmrsim.physics.equations import renormalised, rotate_by
from wmrsim.sim import kernels
from wmrsim.sim.kernels import (
    BLOCK,
    BLOCK_BASE,
    BLOCK_COS,
    BLOCK_OK,
    BLOCK_ROWS,
    BLOCK_SIN,
    rk4_block_step,
    rk4_block_step_wide,
)

#: Task codes.
REACH, TRACK = 0, 1
#: Length of the observation vector.
OBSERVATION_SIZE = 10
#: Beyond these the state has diverged: |x|, |y| (m), |psi| (rad), |u|, |v| (m/s), |r| (rad/s).
STATE_LIMITS = (1e6, 1e6, 1e9, 1e3, 1e3, 1e4)
#: Entries of the ``weights`` array: heading weight w_h (m), effort weight w_a (-), reach bonus,
#: divergence penalty, lost distance d_lost (m), control period dt (s).
W_HEADING, W_EFFORT, W_BONUS, W_PENALTY, W_LOST, W_DT = 0, 1, 2, 3, 4, 5
#: Control steps between exact ``cos psi, sin psi`` (library calls) in place of the carried
#: ones: a power of two, so the test is a mask, not an integer division per robot.
RESYNC = 128
#: Rows saved before a block is stepped: the state and its cos, sin.
_SAVED = 8


def _cache_probe() -> None:
    """Nothing: numba's cache locators are asked about this function (this file's folder)."""


#: Whether these kernels are cached on disk (:func:`wmrsim.sim.kernels.disk_cache`).
CACHE = kernels.disk_cache(_cache_probe)


def _prepare_for(loop):
    """:func:`prepare` with ``loop`` ``prange`` (the parallel copy) or ``range`` (the serial
    copy, which never touches numba's thread pool); ``loop`` is a closure cell, so the copies
    have different keys in numba's disk cache (it knows nothing of the ``parallel`` flag)."""

    @njit(cache=CACHE, parallel=loop is prange)
    def prepare(actions, allocation, wrench, effort):
        """Clip the actions (N, n; finite, :func:`~wmrsim.gym.fleet.actions_of` checks them)
        to [-1, 1], map them to body wrenches ``clipped @ allocation`` (N, 3) and their
        effort ``mean(clipped^2)`` (N,)."""
        n_actions = actions.shape[1]
        for i in loop(actions.shape[0]):
            total = f_x = f_y = m_z = 0.0
            for k in range(n_actions):
                a = min(max(float(actions[i, k]), -1.0), 1.0)
                total += a * a
                f_x += a * allocation[k, 0]
                f_y += a * allocation[k, 1]
                m_z += a * allocation[k, 2]
            effort[i] = total / n_actions
            wrench[i, 0], wrench[i, 1], wrench[i, 2] = f_x, f_y, m_z

    return prepare


@njit(cache=CACHE, inline="always")
def _observe_one(task, blk, j, i, step, goal, table, offset, obs):
    """Write the observation of robot ``i`` (lane ``j`` of ``blk``) at control step ``step``;
    return ``(d, h, cos e_psi)``.

    ``goal`` rows and ``table`` rows carry the target heading's cosine and sine
    (columns 3, 4 of a goal, 6, 7 of a table row), so the heading error's come from
    the angle difference formulas with the lane's carried ``cos psi, sin psi``: no
    library call per robot.
    """
    b = BLOCK
    x, y = blk[j], blk[b + j]
    c, s = blk[BLOCK_COS * b + j], blk[BLOCK_SIN * b + j]
    if task == REACH:
        gx, gy, cg, sg = goal[i, 0], goal[i, 1], goal[i, 3], goal[i, 4]
        tu = tv = tr = 0.0
    else:
        row = min(offset[i] + step, table.shape[0] - 1)  # stepped on past the time limit
        gx, gy, cg, sg = table[row, 0], table[row, 1], table[row, 6], table[row, 7]
        tu, tv, tr = table[row, 3], table[row, 4], table[row, 5]
    dx, dy = gx - x, gy - y
    e_x = c * dx + s * dy
    e_y = -s * dx + c * dy
    ce = cg * c + sg * s  # cos(psi_t - psi)
    se = sg * c - cg * s  # sin(psi_t - psi)
    obs[i, 0], obs[i, 1], obs[i, 2], obs[i, 3] = e_x, e_y, se, ce
    obs[i, 4], obs[i, 5], obs[i, 6] = blk[3 * b + j], blk[4 * b + j], blk[5 * b + j]
    obs[i, 7], obs[i, 8], obs[i, 9] = tu, tv, tr
    # within the state limits no square overflows: sqrt, not the slower hypot
    return math.sqrt(e_x * e_x + e_y * e_y), 0.5 * (1.0 - ce), ce


def _observe_for(loop):
    """:func:`observe` with ``loop`` ``prange`` or ``range`` (see :func:`_prepare_for`)."""

    @njit(cache=CACHE, parallel=loop is prange)
    def observe(blocks, index, task, steps, goal, table, offset, weights, obs, potential):
        """Observations (and reach potentials) of the robots ``index`` after their reset."""
        for k in loop(index.shape[0]):
            i = index[k]
            distance, cost, _ = _observe_one(task, blocks[i // BLOCK], i % BLOCK, i, steps[i],
                                             goal, table, offset, obs)
            potential[i] = -(distance + weights[W_HEADING] * cost)

    return observe


def _step_blocks_for(loop):
    """:func:`step_blocks` with ``loop`` ``prange`` or ``range`` (see :func:`_prepare_for`)."""

    @njit(cache=CACHE, parallel=loop is prange)
    def step_blocks(blocks, n, wrench, effort, substeps, h, outside, final, fine, task, limits,
                    steps, goal, table, offset, potential, weights, tolerance, max_steps, obs,
                    reward, terminated, truncated, reached, diverged):
        """One control period for the ``n`` robots in ``blocks`` (n_blocks,
        BLOCK_ROWS * BLOCK), in place (the module's docstring).

        Each robot holds ``wrench[i]`` (N, N, N m) for ``substeps`` rk4 steps of ``h`` (s);
        a block with a lane that turned too fast for the short rotation series is stepped
        again with the wide one. With ``outside`` the robots were integrated elsewhere:
        ``final`` (N, 6) are their new states and ``fine`` whether they are good, and each
        lane's ``cos psi, sin psi`` is turned by the change of ``psi``. ``effort`` (N,) is
        ``mean(a^2)`` of the actions; ``tolerance`` the reach tolerances ``(d_max m,
        cos(e_psi_max))``; ``max_steps`` the time limit in control steps (truncation). The
        lanes past ``n`` in the last block repeat its last robot.
        """
        b = BLOCK
        dt = weights[W_DT]
        zero = (0.0, 0.0, 0.0)
        for block in loop(blocks.shape[0]):
            blk = blocks[block]
            lo = block * b
            m = min(b, n - lo)
            saved = np.empty(_SAVED * b)
            for j in range(b):
                if j >= m:  # padding: a copy of the block's last robot, so it stays finite
                    for k in range(BLOCK_ROWS):
                        blk[k * b + j] = blk[k * b + m - 1]
                source = lo + min(j, m - 1)
                for k in range(3):
                    blk[(BLOCK_BASE + k) * b + j] = wrench[source, k]
                for k in range(_SAVED):
                    saved[k * b + j] = blk[k * b + j]
                blk[BLOCK_OK * b + j] = 1.0
            if outside:
                for j in range(m):
                    i = lo + j
                    c, s = renormalised(*rotate_by(blk[BLOCK_COS * b + j], blk[BLOCK_SIN * b + j],
                                                   final[i, 2] - blk[2 * b + j]))
                    for k in range(6):
                        blk[k * b + j] = final[i, k]
                    blk[BLOCK_COS * b + j], blk[BLOCK_SIN * b + j] = c, s
                    blk[BLOCK_OK * b + j] = 1.0 if fine[i] else 0.0
            else:
                for _ in range(substeps):
                    rk4_block_step(blk, zero, zero, zero, h)
                spun = False
                for j in range(m):
                    if blk[BLOCK_OK * b + j] != 1.0:
                        spun = True
                if spun:
                    for j in range(b):
                        for k in range(_SAVED):
                            blk[k * b + j] = saved[k * b + j]
                        blk[BLOCK_OK * b + j] = 1.0
                    for _ in range(substeps):
                        rk4_block_step_wide(blk, zero, zero, zero, h)
            for j in range(m):
                i = lo + j
                good = blk[BLOCK_OK * b + j] == 1.0
                for k in range(6):
                    if not abs(blk[k * b + j]) <= limits[k]:  # NaN fails too
                        good = False
                diverged[i] = not good
                reached[i] = False
                if good:
                    steps[i] += 1
                    if (steps[i] & (RESYNC - 1)) == 0:
                        blk[BLOCK_COS * b + j] = math.cos(blk[2 * b + j])
                        blk[BLOCK_SIN * b + j] = math.sin(blk[2 * b + j])
                else:  # the last good state stays
                    for k in range(_SAVED):
                        blk[k * b + j] = saved[k * b + j]
                distance, turn, ce = _observe_one(task, blk, j, i, steps[i], goal, table, offset,
                                                  obs)
                cost = weights[W_EFFORT] * effort[i]
                if not good:
                    reward[i] = -weights[W_PENALTY]
                    terminated[i] = True
                elif task == REACH:
                    phi = -(distance + weights[W_HEADING] * turn)
                    reward[i] = phi - potential[i] - dt * cost
                    potential[i] = phi
                    reached[i] = distance <= tolerance[0] and ce >= tolerance[1]
                    if reached[i]:
                        reward[i] += weights[W_BONUS]
                    terminated[i] = reached[i]
                else:
                    reward[i] = dt * (1.0 - distance / weights[W_LOST]
                                      - weights[W_HEADING] * turn - cost)
                    terminated[i] = distance > weights[W_LOST]
                truncated[i] = steps[i] >= max_steps and not terminated[i]

    return step_blocks


#: The kernels, each in a parallel copy (``prange`` over robots or blocks) and a serial one:
#: :func:`wmrsim.sim.kernels.run_threaded` runs one or the other for the threads of
#: :func:`threads_for`.
prepare, prepare_serial = _prepare_for(prange), _prepare_for(range)
observe, observe_serial = _observe_for(prange), _observe_for(range)
step_blocks, step_blocks_serial = _step_blocks_for(prange), _step_blocks_for(range)
#: Estimated seconds of :func:`prepare` and of :func:`observe` for one robot.
PREPARE_SECONDS, OBSERVE_SECONDS = 5e-9, 20e-9


def threads_for(n: int, substeps: int) -> int:
    """Threads for :func:`step_blocks` of ``n`` robots with ``substeps`` rk4 steps each in
    their blocks (0: integrated elsewhere, observed only): a block computes all its lanes,
    four stages a step (:data:`~wmrsim.sim.kernels.LANE_STAGE_SECONDS`), and the blocks are
    the parallel items (:func:`~wmrsim.sim.kernels.thread_count`)."""
    blocks = (n + BLOCK - 1) // BLOCK
    seconds = blocks * BLOCK * (4 * substeps * kernels.LANE_STAGE_SECONDS + OBSERVE_SECONDS)
    return kernels.thread_count(seconds, blocks)


#: Modules these kernels compile in: a change to any of them drops their cached copies.
INLINED_MODULES = ("wmrsim.sim.kernels", *kernels.INLINED_MODULES)
kernels.drop_stale_cache(prepare, Path(__file__), INLINED_MODULES)
