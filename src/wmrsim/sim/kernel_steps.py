"""The per-robot step the compiled kernels share: inputs, stages, rk4 and Euler, checks.

:mod:`wmrsim.sim.kernels` (one robot) and :mod:`wmrsim.sim.batch_kernel` (many,
each with its own input) inline these functions into their loops: the step of
each ``motored`` (:data:`NONE`, :data:`QUASI_STATIC`, :data:`STATEFUL`) and
with or without the works (:func:`step_plain`, :func:`step_quasi_static`,
:func:`step_stateful`, :func:`step_tracked`), the input at a step's stages
(:func:`stage_inputs`, :func:`stage_inputs_from`), the stage's wrench of a
final state (:func:`stage_plain`, ...), and the blow-up checks
(:func:`first_bad`, :func:`first_bad_drive`). The state is held in scalars and
the arguments come as tuples of scalars (:func:`parameter_values`,
:func:`matrix_rows`): numba counts references to every array handed to an
inlined function. Importing this module registers the functions the physics
marks :func:`~wmrsim._jit.jitable` with numba, so every module of kernels
imports it before compiling any.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.extending import register_jitable

from wmrsim._jit import JITABLE
from wmrsim.physics.equations import (
    MOTOR_FIELDS,
    MOTOR_SLOTS,
    MOTOR_STATES,
    SERIES_ANGLE,
    TYRE_SLOTS,
    body_rates,
    matrix_vector,
    motor_drive,
    rotate_by,
    rotate_by_series,
    tyre_wrench,
)
from wmrsim.sim.inputs import PIECEWISE, channels_of, input_at, segment_from
from wmrsim.sim.integrators import EULER
from wmrsim.sim.integrators import RK4_CODE as RK4
from wmrsim.sim.kernel_setup import INLINED_MODULES, disk_cache, drop_stale_cache
from wmrsim.sim.stepping import DIVERGENCE_LIMIT


def _cache_probe() -> None:
    """Nothing: numba's cache locators are asked about this function (this file's folder)."""


#: Whether this file's kernels are cached on disk (:func:`~wmrsim.sim.kernel_setup.disk_cache`).
CACHE = disk_cache(_cache_probe)

for _function in JITABLE:  # the equations and inputs become callable from kernels
    register_jitable(_function)
#: Steps between resynchronising the carried cos psi, sin psi with the library functions.
RESYNC = 64
#: The kernels look at their ``cancel`` flag every ``CANCEL_MASK + 1`` steps (a power of two).
CANCEL_MASK = 65535
#: ``bad_step`` of :func:`~wmrsim.sim.kernels.integrate_body` when the run was cancelled
#: (Ctrl-C).
CANCELLED = -2


@njit(cache=CACHE, inline="always", fastmath={"contract"})
def _rotate(c, s, angle):
    """:func:`rotate_by` with its common case, the short series, inlined into the caller.

    Called out of line for every stage, :func:`rotate_by` made the compiler
    save every live value around the call; only increments beyond
    :data:`SERIES_ANGLE` now pay for it.
    """
    if abs(angle) <= SERIES_ANGLE:
        return rotate_by_series(c, s, angle)
    return rotate_by(c, s, angle)


@njit(cache=CACHE, inline="always")
def parameter_values(p):
    """The parameter vector as a tuple: a kernel's loop then holds no array reference.

    numba counts references to every array handed to an inlined function
    (an atomic increment and decrement, which took half the time of an rk4
    step), so the loops pass tuples of scalars to the step instead.
    """
    return (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12],
            p[13], p[14])


@njit(cache=CACHE, inline="always")
def matrix_rows(a):
    """A 3 x 3 array as a tuple of rows (see :func:`parameter_values`)."""
    return ((a[0, 0], a[0, 1], a[0, 2]), (a[1, 0], a[1, 1], a[1, 2]), (a[2, 0], a[2, 1], a[2, 2]))


@njit(cache=CACHE, inline="always")
def stage_inputs(scheme, kind, in_times, in_values, t, h):
    """The input at a step's start, middle and end (its left limit there: see integrators.RK4),
    four channels each (:func:`input_at`: a wrench, or motor commands).

    Only a piecewise input jumps, so only it needs the extra library call for
    the left limit; Euler schemes use the start value alone.
    """
    f1 = input_at(kind, in_times, in_values, t)
    if scheme != RK4:
        return f1, f1, f1
    f2 = input_at(kind, in_times, in_values, t + 0.5 * h)
    t_end = np.nextafter(t + h, t) if kind == PIECEWISE else t + h
    return f1, f2, input_at(kind, in_times, in_values, t_end)


@njit(cache=CACHE, inline="always")
def stage_inputs_from(scheme, kind, in_times, in_values, t, h, row):
    """:func:`stage_inputs` for a piecewise or table input, whose row at the step's
    start is at or after ``row`` (the step times only grow): the rows are found by
    stepping forward (:func:`segment_from`), not by three binary searches a step.
    Returns the three inputs and the start's row, the next step's ``row``."""
    k1, w1 = segment_from(kind, in_times, t, row)
    f1 = channels_of(kind, in_values, k1, w1, t)
    if scheme != RK4:
        return f1, f1, f1, k1
    t_mid = t + 0.5 * h
    k2, w2 = segment_from(kind, in_times, t_mid, k1)
    t_end = np.nextafter(t + h, t) if kind == PIECEWISE else t + h
    k4, w4 = segment_from(kind, in_times, t_end, k2)
    return (f1, channels_of(kind, in_values, k2, w2, t_mid),
            channels_of(kind, in_values, k4, w4, t_end), k1)


#: The ``tyres`` argument of a kernel without tyre friction (never read: ``tyred`` is False).
NO_TYRES = (1.0,) + (0.0,) * (4 * TYRE_SLOTS)
#: The ``motors`` argument of a kernel without motors (never read: ``motored`` is NONE).
NO_MOTORS = (0.0,) * (MOTOR_FIELDS * MOTOR_SLOTS)
#: The motors' own states (:data:`~wmrsim.physics.equations.MOTOR_STATES`) where there are none.
NO_DRIVE = (0.0,) * MOTOR_STATES
#: ``motored`` of a kernel copy: no motors (the input is the wrench), quasi-static motors
#: (the input is their commands), or motors with states of their own (inductance currents,
#: speed-loop integrals) carried through every stage with the body.
NONE, QUASI_STATIC, STATEFUL = 0, 1, 2
#: The work channels the kernels integrate with the motion (J), in this order; a model takes
#: those of its ``work_names``.
KERNEL_WORKS = ("W_input", "W_viscous", "W_tyres", "W_electrical", "W_copper", "W_gearbox")
#: The works at the start of a run.
NO_WORK = (0.0,) * len(KERNEL_WORKS)


def _stage_input_for(motored, tracked=True):
    """The stage input of the kernel copies with ``motored`` (NONE, QUASI_STATIC, STATEFUL)
    motors: ``stage(tyred, tyres, motors, f, u, v, r, q)`` returns the wrench of one
    stage from its input ``f`` (four channels) at ``(u, v, r)`` and the motors' states
    ``q``, with the rates of those states and the powers (W) of the input (the wheels'
    traction ``(H^T tau_w) . zeta``, or the wrench's ``tau . zeta``), of the tyres and of
    the motors (supplied, minus the copper and gearbox losses): ``(F_x, F_y, M_z, q_dot,
    (P_input, P_tyres, P_electrical, -P_copper, -P_gearbox))`` (zeros unless ``tracked``;
    an untracked stage is that of a copy without tyres: ``tyred`` is not read).

    With motors the input is their commands and the wrench their ``H^T tau_w``
    (:func:`motor_drive`; ``q_dot`` is zero unless they are ``STATEFUL``), else
    the input is the wrench; ``tyred`` adds the tyres' friction
    (:func:`tyre_wrench`). ``motored`` and ``tracked`` are constants of the closure, so numba
    prunes the other branches before compiling (an argument's branches would
    all be compiled into every copy, then discarded by LLVM: seconds of a
    first compile). (The arguments come one by one: a tuple of them unpacked
    here trips numba's parallel array analysis.)
    """

    @njit(inline="always", fastmath={"contract"})
    def stage(tyred, tyres, motors, f, u, v, r, q):
        if motored == STATEFUL:
            w_x, w_y, w_z, rates, flows = motor_drive(motors, f[0], f[1], f[2], f[3], u, v, r,
                                                      q)
        elif motored == QUASI_STATIC:
            w_x, w_y, w_z, _, flows = motor_drive(motors, f[0], f[1], f[2], f[3], u, v, r, q)
            rates = NO_DRIVE
        else:
            w_x, w_y, w_z, rates, flows = f[0], f[1], f[2], NO_DRIVE, (0.0, 0.0, 0.0)
        if not tracked:  # no works, and no tyres: a copy with tyres keeps its works
            return (w_x, w_y, w_z, rates, (0.0, 0.0, flows[0], -flows[1], -flows[2]))
        traction = w_x * u + w_y * v + w_z * r
        if tyred:
            t_x, t_y, t_z = tyre_wrench(tyres, u, v, r)
            return (w_x + t_x, w_y + t_y, w_z + t_z, rates,
                    (traction, t_x * u + t_y * v + t_z * r, flows[0], -flows[1], -flows[2]))
        return (w_x, w_y, w_z, rates, (traction, 0.0, flows[0], -flows[1], -flows[2]))

    return stage


@njit(cache=CACHE, inline="always", fastmath={"contract"})
def _stage_powers(p, u, v, r, stage):
    """The powers of :data:`KERNEL_WORKS` at a stage (W): the stage input's (see
    :func:`_stage_input_for`) with the viscous friction's ``-(b_u u^2 + b_v v^2 + b_r r^2)``."""
    flows = stage[4]
    return (flows[0], -(p[3] * u * u + p[4] * v * v + p[5] * r * r), flows[1], flows[2],
            flows[3], flows[4])


#: The states the kernels carry beside the body's: the motors' ``q``
#: (:data:`~wmrsim.physics.equations.MOTOR_STATES`), then the works of :data:`KERNEL_WORKS`;
#: the step moves them as one tuple (``q + works``, rates ``q_dot + powers``).
OWN_STATES = MOTOR_STATES + len(KERNEL_WORKS)


@njit(cache=CACHE, inline="always", fastmath={"contract"})
def _moved(x, a, d):
    """``x + a d`` for the carried states (tuples of :data:`OWN_STATES`)."""
    return (x[0] + a * d[0], x[1] + a * d[1], x[2] + a * d[2], x[3] + a * d[3],
            x[4] + a * d[4], x[5] + a * d[5], x[6] + a * d[6], x[7] + a * d[7],
            x[8] + a * d[8], x[9] + a * d[9], x[10] + a * d[10], x[11] + a * d[11],
            x[12] + a * d[12], x[13] + a * d[13])


@njit(cache=CACHE, inline="always", fastmath={"contract"})
def _rk4_moved(x, w, d1, d2, d3, d4):
    """``x + w (d1 + 2 d2 + 2 d3 + d4)``: rk4's update of the carried states."""
    return _moved(x, w, _moved(_moved(_moved(d1, 2.0, d2), 2.0, d3), 1.0, d4))


@njit(cache=CACHE, inline="always")
def _current_decay(motors, k):
    """``R / L`` of motor slot ``k`` (1/s), the stiff part of its current; 0 when quasi-static."""
    o = MOTOR_FIELDS * k
    return motors[o + 5] / motors[o + 12] if motors[o + 12] > 0.0 else 0.0


@njit(cache=CACHE, inline="always", fastmath={"contract"})
def _implicit_moved(motors, h, x, d):
    """The carried states after a linearly-implicit Euler step: each motor current's decay
    ``-R/L i`` taken at the new step, ``(i + h (di/dt + R/L i)) / (1 + h R/L)`` (the
    reference path's ``(I - h A)^-1`` on its diagonal block), the rest explicit."""
    g0, g1 = _current_decay(motors, 0), _current_decay(motors, 1)
    g2, g3 = _current_decay(motors, 2), _current_decay(motors, 3)
    n = _moved(x, h, d)
    return (n[0] + h * g0 * x[0]) / (1.0 + h * g0), (n[1] + h * g1 * x[1]) / (1.0 + h * g1), \
        (n[2] + h * g2 * x[2]) / (1.0 + h * g2), (n[3] + h * g3 * x[3]) / (1.0 + h * g3), \
        n[4], n[5], n[6], n[7], n[8], n[9], n[10], n[11], n[12], n[13]


def _stepper(motored, _stage_input, tracked=True):
    """The step of the kernel copies with ``motored`` motors (a constant of the closure, whose
    branches numba prunes: see :func:`_stage_input_for`):
    ``step(scheme, implicit, p, solve, stiff, h, x, y, psi, u, v, r, c, s, f1, f2, f4, tyred,
    tyres, motors, q, works)`` is one step of ``scheme`` from a state with ``c, s = cos psi,
    sin psi``.

    ``p`` is the parameter tuple (:func:`parameter_values`), ``solve`` and ``stiff``
    the implicit-damping rows (:func:`matrix_rows`), ``f1, f2, f4`` the input at
    the step's start, middle and end (:func:`stage_inputs`), made the
    stage's wrench by the motors and tyres, if any (:func:`_stage_input_for`);
    ``q`` the motors' own states, stepped with the body when they are
    ``STATEFUL`` (the semi-implicit scheme updates them with the velocities),
    and ``works`` those of :data:`KERNEL_WORKS` (J), integrated by the same
    scheme as the reference path integrates them. ``step`` returns one
    tuple: the new state (6), the new ``c, s`` (rotated by the step's turn),
    ``zeta_dot`` and the wrench at the *start* state (3 + 3), which a caller
    storing that state reuses instead of evaluating them again, the new
    ``q`` and the new works. ``_stage_input`` is :func:`_stage_input_for`'s for
    ``motored`` and ``tracked``: without ``tracked`` the works are not integrated
    (``works`` comes back as given).
    """

    @njit(inline="always", fastmath={"contract"})
    def step(scheme, implicit, p, solve, stiff, h, x, y, psi, u, v, r, c, s, f1, f2, f4, tyred,
             tyres, motors, q, works):
        w1 = _stage_input(tyred, tyres, motors, f1, u, v, r, q)
        k1 = body_rates(p, c, s, u, v, r, w1[0], w1[1], w1[2])
        p1 = _stage_powers(p, u, v, r, w1) if tracked else NO_WORK
        if scheme == RK4:
            half = 0.5 * h
            c2, s2 = _rotate(c, s, half * k1[2])
            u2, v2, r2 = u + half * k1[3], v + half * k1[4], r + half * k1[5]
            own = q + works  # the carried states and their rates (one by one: a tuple
            d1 = w1[3] + p1  # unpacked trips numba's parallel array analysis)
            q2 = _moved(own, half, d1)[:8] if motored == STATEFUL else q
            w2 = _stage_input(tyred, tyres, motors, f2, u2, v2, r2, q2)
            k2 = body_rates(p, c2, s2, u2, v2, r2, w2[0], w2[1], w2[2])
            c3, s3 = _rotate(c, s, half * k2[2])
            u3, v3, r3 = u + half * k2[3], v + half * k2[4], r + half * k2[5]
            p2 = _stage_powers(p, u2, v2, r2, w2) if tracked else NO_WORK
            d2 = w2[3] + p2
            q3 = _moved(own, half, d2)[:8] if motored == STATEFUL else q
            w3 = _stage_input(tyred, tyres, motors, f2, u3, v3, r3, q3)
            k3 = body_rates(p, c3, s3, u3, v3, r3, w3[0], w3[1], w3[2])
            c4, s4 = _rotate(c, s, h * k3[2])
            u4, v4, r4 = u + h * k3[3], v + h * k3[4], r + h * k3[5]
            p3 = _stage_powers(p, u3, v3, r3, w3) if tracked else NO_WORK
            d3 = w3[3] + p3
            q4 = _moved(own, h, d3)[:8] if motored == STATEFUL else q
            w4 = _stage_input(tyred, tyres, motors, f4, u4, v4, r4, q4)
            k4 = body_rates(p, c4, s4, u4, v4, r4, w4[0], w4[1], w4[2])
            w = h / 6.0
            turn = w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            nc, ns = _rotate(c, s, turn)
            if tracked:  # (the only copies with motors or tyres; q_dot is 0 unless STATEFUL)
                p4 = _stage_powers(p, u4, v4, r4, w4)
                own = _rk4_moved(own, w, d1, d2, d3, w4[3] + p4)
            nq = own[:8] if tracked else q
            nw = own[8:] if tracked else works
            return (
                x + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
                y + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
                psi + turn,
                u + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
                v + w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
                r + w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
                nc, ns, k1[3], k1[4], k1[5], w1[0], w1[1], w1[2], nq, nw,
            )
        if tracked:  # with the velocities: from the step's start
            own = q + works
            d1 = w1[3] + p1
            own = _implicit_moved(motors, h, own, d1) if implicit else _moved(own, h, d1)
        nq = own[:8] if tracked else q
        nw = own[8:] if tracked else works
        if implicit:
            a_u, a_v, a_r = matrix_vector(stiff, u, v, r)
            u1, v1, r1 = matrix_vector(solve, u + h * (k1[3] - a_u), v + h * (k1[4] - a_v),
                                       r + h * (k1[5] - a_r))
        else:
            u1, v1, r1 = u + h * k1[3], v + h * k1[4], r + h * k1[5]
        if scheme == EULER:
            nc, ns = _rotate(c, s, h * k1[2])
            return (x + h * k1[0], y + h * k1[1], psi + h * k1[2], u1, v1, r1, nc, ns,
                    k1[3], k1[4], k1[5], w1[0], w1[1], w1[2], nq, nw)
        # semi-implicit Euler: the pose moves with the updated velocity, J(psi_i) zeta_{i+1}
        nc, ns = _rotate(c, s, h * r1)
        return (x + h * (c * u1 - s * v1), y + h * (s * u1 + c * v1), psi + h * r1, u1, v1, r1,
                nc, ns, k1[3], k1[4], k1[5], w1[0], w1[1], w1[2], nq, nw)

    return step


#: The stage input and the step of each ``motored`` (module globals, not closure cells: numba's
#: disk cache keys a closure on its cells' pickles), inlined where a kernel copy's branch for
#: its ``motored`` names them.
stage_plain, stage_quasi_static, stage_stateful = (
    _stage_input_for(NONE, False), _stage_input_for(QUASI_STATIC),
    _stage_input_for(STATEFUL))
step_plain, step_quasi_static, step_stateful = (
    _stepper(NONE, stage_plain, False), _stepper(QUASI_STATIC, stage_quasi_static),
    _stepper(STATEFUL, stage_stateful))
#: The stage and step of tyres without motors, which integrate the works (the plain ones
#: neither integrate them nor read tyres).
stage_tracked = _stage_input_for(NONE, True)
step_tracked = _stepper(NONE, stage_tracked, True)


@njit(cache=CACHE, inline="always")
def first_bad(x, y, psi, u, v, r):
    """Index of the first component beyond the limit or not finite, else -1."""
    if abs(x) + abs(y) + abs(psi) + abs(u) + abs(v) + abs(r) <= DIVERGENCE_LIMIT:  # the common case
        return -1
    values = (x, y, psi, u, v, r)
    for j in range(6):
        if not abs(values[j]) <= DIVERGENCE_LIMIT:
            return j
    return -1


@njit(cache=CACHE, inline="always")
def first_bad_drive(q):
    """Index of the first of the motors' states beyond the limit or not finite, else -1."""
    if (abs(q[0]) + abs(q[1]) + abs(q[2]) + abs(q[3]) + abs(q[4]) + abs(q[5]) + abs(q[6])
            + abs(q[7]) <= DIVERGENCE_LIMIT):
        return -1
    for j in range(MOTOR_STATES):
        if not abs(q[j]) <= DIVERGENCE_LIMIT:
            return j
    return -1



@njit(cache=CACHE, inline="always")
def store_works(work, row, works):
    """Keep the works of :data:`KERNEL_WORKS` in row ``row`` of ``work`` (rows, 6)."""
    for j in range(len(KERNEL_WORKS)):
        work[row, j] = works[j]



def motor_mode(motors: tuple[float, ...] | None, stateful: bool) -> int:
    """``motored`` of the kernel copy for a spec's motors: NONE, QUASI_STATIC or STATEFUL."""
    return NONE if motors is None else STATEFUL if stateful else QUASI_STATIC


drop_stale_cache(first_bad, __file__, INLINED_MODULES)
