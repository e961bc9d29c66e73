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
"""

from __future__ import annotations

import math
import os
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable
from numba.np.unsafe.ndarray import to_fixed_tuple

from wmrsim._jit import JITABLE
from wmrsim.physics.equations import (
    MOTOR_FIELDS,
    MOTOR_SLOTS,
    MOTOR_STATES,
    N_PARAMETERS,
    POLYNOMIAL_RANGE,
    SERIES_ANGLE,
    TYRE_SLOTS,
    body_acceleration,
    body_rates,
    matrix_vector,
    motor_drive,
    renormalised,
    rotate_by,
    rotate_by_polynomial,
    rotate_by_series,
    tyre_wrench,
)
from wmrsim.sim.inputs import (
    CONSTANT,
    PIECEWISE,
    SINE,
    TABLE,
    channels_of,
    input_at,
    segment_from,
    wrench_at,
)
from wmrsim.sim.integrators import EULER, SCHEME_CODES, SEMI_IMPLICIT_EULER, implicit_inverse
from wmrsim.sim.integrators import RK4_CODE as RK4
from wmrsim.sim.stepping import DIVERGENCE_LIMIT, Divergence, TimeGrid, step_time

#: ``WMRSIM_VECTOR_WIDTH=256`` keeps LLVM's own choice of vector width (see :func:`wide_vectors`).
VECTOR_WIDTH_VARIABLE = "WMRSIM_VECTOR_WIDTH"


def wide_vectors() -> bool:
    """Let LLVM use 512-bit vectors on a CPU with AVX-512; return whether the kernels get them.

    LLVM's tuning for Intel's AVX-512 CPUs prefers 256-bit vectors (the first
    such parts lowered their clock under 512-bit code); the vectorised batch
    kernel runs faster with 512-bit ones on the CPUs measured
    (``benchmarks/bench_performance.py``). The choice is made once, when this
    module loads, through numba's process-wide target features
    (``numba.config.CPU_FEATURES``: the host's features and
    ``-prefer-256-bit``), so other numba code in the process gets the same
    preference. It is left alone when the user set ``NUMBA_CPU_NAME`` or
    ``NUMBA_CPU_FEATURES``, set ``WMRSIM_VECTOR_WIDTH=256`` (any value but
    256, 512 or nothing is ignored with a warning), or numba's CPU target was
    set up before this module loaded (by compiling, or even decorating, a
    function). Results are equal to 1e-12 whatever
    the width; bit-identical only on the same kind of CPU with the same setting.
    """
    from numba.core import config, registry
    from numba.core.codegen import get_host_cpu_features

    asked = os.environ.get(VECTOR_WIDTH_VARIABLE, "").strip()
    if asked not in ("", "256", "512"):  # said on every CPU, with AVX-512 or without
        import warnings

        from wmrsim.errors import WmrsimWarning

        warnings.warn(f"{VECTOR_WIDTH_VARIABLE}={asked!r} is neither 256 nor 512: ignored "
                      "(set 256 to keep LLVM's choice of vector width, 512 or nothing for "
                      "512-bit vectors where the CPU has them)", WmrsimWarning, stacklevel=2)
    features = get_host_cpu_features()
    if "+avx512f" not in features.split(","):
        return False
    if config.CPU_FEATURES is not None or config.CPU_NAME is not None:
        return "-prefer-256-bit" in (config.CPU_FEATURES or "")
    started = "_toplevel_target_context" in vars(registry.cpu_target)  # codegen made already
    if asked == "256" or started:
        return False
    config.CPU_FEATURES = features + ",-prefer-256-bit"
    return True


#: Whether the kernels were compiled for 512-bit vectors (:func:`wide_vectors`).
WIDE_VECTORS = wide_vectors()


def _cache_probe() -> None:
    """Nothing: numba's cache locators are asked about this function (this file's folder)."""


#: The note, once a process, when numba can keep no compiled kernel on disk (docs/development.md).
NO_CACHE_NOTE = ("numba finds no writable folder for its cache of compiled kernels "
                 "(NUMBA_CACHE_DIR, the package's __pycache__, the user cache folder): the "
                 "kernels are compiled for this process only; set NUMBA_CACHE_DIR to a writable "
                 "folder to keep them")
_NOTED: list[bool] = []


def disk_cache(probe: Any) -> bool:
    """Whether numba can cache the compiled functions of ``probe``'s file on disk (a plain
    function of that file); when it cannot, say so once a process (a :class:`WmrsimWarning`,
    one line) and return False: the kernels are then compiled with ``cache=False``.

    numba tries its cache locators in turn (``NUMBA_CACHE_DIR``; the ``__pycache__`` beside
    the source; the user-wide cache folder, ``~/.cache/numba`` on Linux), each only when it
    can write there; with none, decorating a kernel with ``cache=True`` would raise numba's
    "no locator available" error at import. Asking for ``probe`` costs a directory check and
    a temporary file in the folder found.
    """
    from numba.core.caching import FunctionCache

    try:
        FunctionCache(probe)
    except RuntimeError as error:  # "cannot cache function ...: no locator available ..."
        if "no locator available" not in str(error):
            raise  # numba's own word on its configuration (NUMBA_CACHE_LOCATOR_CLASSES)
        if not _NOTED:
            import warnings

            from wmrsim.errors import WmrsimWarning

            _NOTED.append(True)
            # explicit and source-less: one line, not the line of code beneath it
            warnings.warn_explicit(NO_CACHE_NOTE, WmrsimWarning, __name__, 0, module=__name__)
        return False
    return True


#: Whether the kernels are cached on disk (:func:`disk_cache`): numba's own folders, else none.
CACHE = disk_cache(_cache_probe)

#: The threading layer the kernels ask numba for when the user chose none: TBB where it is
#: installed, else (on Linux) numba's ``workqueue`` -- not GNU OpenMP, numba's default there,
#: which aborts a forked child ("fork() called from a process already using GNU OpenMP").
FORK_SAFE_LAYER = "forksafe"
#: The environment variables by which a user chooses numba's threading layer: then left alone.
LAYER_VARIABLES = ("NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY")


def layer_started() -> bool:
    """Whether numba's threading layer (its thread pool) runs in this process already."""
    from numba.np.ufunc import parallel

    return bool(getattr(parallel, "_is_initialized", False))


def fork_safe_layer() -> str:
    """Ask numba for a fork-safe threading layer (:data:`FORK_SAFE_LAYER`) unless the user
    chose one (:data:`LAYER_VARIABLES`, or ``numba.config.THREADING_LAYER`` set in code) or
    the layer started already; return the request in force.

    The layer is numba's, one per process, chosen when the first parallel kernel runs:
    the request holds for other numba code of the process too. The kernels ask again before
    each parallel run (numba's configuration is reread when a ``NUMBA_`` variable changes).
    """
    from numba.core import config

    if not any(name in os.environ for name in LAYER_VARIABLES) and not layer_started() \
            and str(config.THREADING_LAYER).lower() == "default":
        config.THREADING_LAYER = FORK_SAFE_LAYER
    return str(config.THREADING_LAYER)


fork_safe_layer()

#: Seconds of compiled work that pay for one more thread: waking a pooled thread costs 0.1 to
#: 0.3 ms with the ``workqueue`` layer, on an idle machine or a loaded one
#: (``benchmarks/bench_threads.py``), so a thread gets a millisecond or more of work.
SECONDS_PER_THREAD = 1e-3
#: Estimated seconds of one stage (an rk4 step has four) of one robot's step: the per-robot
#: kernel's (tyres or motors double it), and a lane's of the SIMD block kernels.
SCALAR_STAGE_SECONDS = 30e-9
LANE_STAGE_SECONDS = 3e-9


def thread_limit() -> int:
    """The most threads a kernel run from this thread may use: numba's ``get_num_threads()``
    (a user's ``numba.set_num_threads``) once its threading layer started, else
    ``NUMBA_NUM_THREADS`` (the layer is not started to find out)."""
    from numba.core import config

    if layer_started():
        import numba

        return int(numba.get_num_threads())
    return int(config.NUMBA_NUM_THREADS)


def thread_count(seconds: float, items: int) -> int:
    """Threads for ``seconds`` of estimated work over ``items`` parallel items (robots,
    blocks): ``min(limit, items, ceil(seconds / SECONDS_PER_THREAD))``, at least 1, with the
    limit :func:`thread_limit`. One thread means the serial copy of a kernel: no pool."""
    if seconds <= SECONDS_PER_THREAD or items <= 1:
        return 1
    return max(1, min(thread_limit(), int(items), math.ceil(seconds / SECONDS_PER_THREAD)))


_LAUNCH = [threading.Lock()]  # one parallel run at a time (run_threaded)


def _new_launch_lock() -> None:
    _LAUNCH[0] = threading.Lock()  # a fork while another thread held it would keep it held


os.register_at_fork(after_in_child=_new_launch_lock)


def run_threaded(parallel: Any, serial: Any, threads: int, *args: Any) -> Any:
    """``serial(*args)`` for one thread, else ``parallel(*args)`` on ``threads`` threads.

    The serial copy is the same code compiled without ``parallel``: it runs in the calling
    thread and never touches numba's thread pool (a pool's start and wake-up cost more than
    small work, its idle threads may spin, and a forked child inherits none). The parallel
    copy runs with ``numba.set_num_threads(threads)`` in the calling thread (numba's count is
    per thread), after :func:`fork_safe_layer`. Parallel runs from several threads take
    turns: the ``workqueue`` layer aborts the process when two threads launch parallel work
    at once, and under any layer each run has the cores it was counted for.
    """
    if threads <= 1:
        return serial(*args)
    import numba

    fork_safe_layer()
    with _LAUNCH[0]:  # the pool's start and its runs: one thread at a time
        previous = numba.get_num_threads()  # starts the layer on the first parallel run
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        try:
            return parallel(*args)
        finally:
            numba.set_num_threads(previous)

if TYPE_CHECKING:
    from wmrsim.sim.models import KernelSpec

for _function in JITABLE:  # the equations and inputs become callable from kernels
    register_jitable(_function)
#: Steps between resynchronising the carried cos psi, sin psi with the library functions.
RESYNC = 64
#: The same for the vectorised batch, whose carried pair is renormalised every step: only
#: its phase can drift (by round-off, ~1e-16 a step), so it is resynchronised less often.
VECTOR_RESYNC = 1024
#: The kernels look at their ``cancel`` flag every ``CANCEL_MASK + 1`` steps (a power of two).
CANCEL_MASK = 65535
#: ``bad_step`` of :func:`integrate_body` when the run was cancelled (Ctrl-C).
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
def _values(p):
    """The parameter vector as a tuple: a kernel's loop then holds no array reference.

    numba counts references to every array handed to an inlined function
    (an atomic increment and decrement, which took half the time of an rk4
    step), so the loops pass tuples of scalars to the step instead.
    """
    return (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12],
            p[13], p[14])


@njit(cache=CACHE, inline="always")
def _rows(a):
    """A 3 x 3 array as a tuple of rows (see :func:`_values`)."""
    return ((a[0, 0], a[0, 1], a[0, 2]), (a[1, 0], a[1, 1], a[1, 2]), (a[2, 0], a[2, 1], a[2, 2]))


@njit(cache=CACHE, inline="always")
def _stage_wrenches(scheme, kind, in_times, in_values, t, h):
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
def _stage_inputs_from(scheme, kind, in_times, in_values, t, h, row):
    """:func:`_stage_wrenches` for a piecewise or table input, whose row at the step's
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

    ``p`` is the parameter tuple (:func:`_values`), ``solve`` and ``stiff``
    the implicit-damping rows (:func:`_rows`), ``f1, f2, f4`` the input at
    the step's start, middle and end (:func:`_stage_wrenches`), made the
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


#: The stage input and the step of each ``motored`` (module globals, not closure cells: see
#: :func:`_batch_vector`), inlined where a kernel copy's branch for its ``motored`` names them.
_stage_plain, _stage_quasi_static, _stage_stateful = (
    _stage_input_for(NONE, False), _stage_input_for(QUASI_STATIC),
    _stage_input_for(STATEFUL))
_step_plain, _step_quasi_static, _step_stateful = (
    _stepper(NONE, _stage_plain, False), _stepper(QUASI_STATIC, _stage_quasi_static),
    _stepper(STATEFUL, _stage_stateful))
#: The stage and step of tyres without motors, which integrate the works (the plain ones
#: neither integrate them nor read tyres).
_stage_tracked = _stage_input_for(NONE, True)
_step_tracked = _stepper(NONE, _stage_tracked, True)



@njit(cache=CACHE, inline="always")
def _first_bad(x, y, psi, u, v, r):
    """Index of the first component beyond the limit or not finite, else -1."""
    if abs(x) + abs(y) + abs(psi) + abs(u) + abs(v) + abs(r) <= DIVERGENCE_LIMIT:  # the common case
        return -1
    values = (x, y, psi, u, v, r)
    for j in range(6):
        if not abs(values[j]) <= DIVERGENCE_LIMIT:
            return j
    return -1


@njit(cache=CACHE, inline="always")
def _first_bad_drive(q):
    """Index of the first of the motors' states beyond the limit or not finite, else -1."""
    if (abs(q[0]) + abs(q[1]) + abs(q[2]) + abs(q[3]) + abs(q[4]) + abs(q[5]) + abs(q[6])
            + abs(q[7]) <= DIVERGENCE_LIMIT):
        return -1
    for j in range(MOTOR_STATES):
        if not abs(q[j]) <= DIVERGENCE_LIMIT:
            return j
    return -1


@njit(cache=CACHE, inline="always")
def _store_drive(drive, row, q):
    """Keep the motors' states ``q`` in row ``row`` of ``drive`` (rows, MOTOR_STATES)."""
    for j in range(MOTOR_STATES):
        drive[row, j] = q[j]


@njit(cache=CACHE, inline="always")
def _store_works(work, row, works):
    """Keep the works of :data:`KERNEL_WORKS` in row ``row`` of ``work`` (rows, 6)."""
    for j in range(len(KERNEL_WORKS)):
        work[row, j] = works[j]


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
        p, stiff = _values(p_array), _rows(stiff_array)
        solve, solve_last = _rows(solve_array), _rows(solve_last_array)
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
            _store_works(work, 0, works)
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
                f1, f2, f4 = _stage_wrenches(scheme, kind, in_times, in_values, t, h)
            else:
                f1, f2, f4, row_in = _stage_inputs_from(scheme, kind, in_times, in_values, t, h,
                                                        row_in)
            m = solve_last if implicit and i == n - 1 else solve
            if motored == STATEFUL:  # a constant of the copy: numba keeps one branch
                out = _step_stateful(scheme, implicit, p, m, stiff, h, x, y, psi, u, v, r, c, s,
                                     f1, f2, f4, tyred, tyres, motors, q, works)
            elif motored == QUASI_STATIC:
                out = _step_quasi_static(scheme, implicit, p, m, stiff, h, x, y, psi, u, v, r,
                                         c, s, f1, f2, f4, tyred, tyres, motors, q, works)
            elif tracked:
                out = _step_tracked(scheme, implicit, p, m, stiff, h, x, y, psi, u, v, r, c, s,
                                    f1, f2, f4, tyred, tyres, motors, q, works)
            else:
                out = _step_plain(scheme, implicit, p, m, stiff, h, x, y, psi, u, v, r, c, s, f1,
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
            bad = _first_bad(nx, ny, npsi, nu, nv, nr)
            if motored == STATEFUL and bad < 0:
                bad = _first_bad_drive(nq)
                bad = bad + 6 if bad >= 0 else bad
            if bad >= 0:
                value = (nx, ny, npsi, nu, nv, nr)[bad] if bad < 6 else nq[bad - 6]
                if i % stride != 0:
                    _store(states, taus, accels, row, p, (out[11], out[12], out[13]),
                           x, y, psi, u, v, r)
                    if motored == STATEFUL:
                        _store_drive(drive, row, q)
                    if tracked:
                        _store_works(work, row, works)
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
                    _store_works(work, row, works)
                pending = row
                row += 1
        if pending >= 0:  # the final state: no next step to provide them
            f = input_at(kind, in_times, in_values, duration)
            if motored == STATEFUL:  # a constant of the copy: numba keeps one branch
                w = _stage_stateful(tyred, tyres, motors, f, u, v, r, q)
            elif motored == QUASI_STATIC:
                w = _stage_quasi_static(tyred, tyres, motors, f, u, v, r, q)
            elif tracked:
                w = _stage_tracked(tyred, tyres, motors, f, u, v, r, q)
            else:
                w = _stage_plain(tyred, tyres, motors, f, u, v, r, q)
            _store(states, taus, accels, pending, p, w, x, y, psi, u, v, r)
        return row, -1, -1, 0.0

    return integrate


#: :func:`integrate_body` compiled for each input kind (see :mod:`wmrsim.sim.inputs`), without
#: and with tyre friction, with no, quasi-static or stateful motors (each copy compiles when
#: first run).
_BODY_INTEGRATORS = {(kind, tyred, motored): _body_integrator(kind, tyred, motored)
                     for kind in (CONSTANT, PIECEWISE, SINE, TABLE) for tyred in (False, True)
                     for motored in (NONE, QUASI_STATIC, STATEFUL)}


def motor_mode(motors: tuple[float, ...] | None, stateful: bool) -> int:
    """``motored`` of the kernel copy for a spec's motors: NONE, QUASI_STATIC or STATEFUL."""
    return NONE if motors is None else STATEFUL if stateful else QUASI_STATIC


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
    (:func:`motor_drive`'s ``q``, zero at the start), and with tyres or
    motors ``work`` (rows, 6) with the works of :data:`KERNEL_WORKS` (J); the
    final step is always stored. Returns ``(rows, bad_step, bad_index,
    bad_value)``: on a blow-up the step and component that went bad (0-5
    the body's state, 6 + j the motors' ``q[j]``; the last good state is
    stored too), :data:`CANCELLED` when
    ``cancel[0]`` was set (looked at every ``CANCEL_MASK + 1`` steps), else
    ``bad_step = -1``.
    ``solve`` is ``(I - dt A)^-1`` for the regular step and ``solve_last``
    the same for the last step, which is shorter when the duration is not a
    multiple of dt. ``tyres`` (:func:`tyre_wrench`'s tuple, or None) adds the
    tyres' friction to the input; with ``motors`` (:func:`motor_drive`'s
    tuple, or None) the input is the motors' commands, ``motored`` saying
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
    the tyre friction added to it (:func:`tyre_wrench`) and the motors, if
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


@njit(cache=CACHE, inline="always")
def _tyre_values(row):
    """A kernel's ``tyres`` tuple from a row of an array (see :func:`_values`)."""
    return (row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7], row[8], row[9],
            row[10], row[11], row[12], row[13], row[14], row[15], row[16])


#: Numbers of a kernel's ``motors`` tuple (a global: ``to_fixed_tuple`` needs a constant).
_MOTOR_NUMBERS = MOTOR_FIELDS * MOTOR_SLOTS


@njit(cache=CACHE, inline="always")
def _motor_values(row):
    """A kernel's ``motors`` tuple from a row of an array (see :func:`_values`)."""
    return to_fixed_tuple(row, _MOTOR_NUMBERS)


def _batch_integrator(tyred, motored, loop):
    """Compile :func:`integrate_batch` without or with tyre friction, with no, quasi-static or
    stateful motors (constants of the copy); with tyres or motors it keeps the works.

    ``loop`` is ``prange`` (the parallel copy, robots shared among threads) or ``range``
    (the serial copy: no thread pool). It is a closure cell, so the two copies have
    different keys in numba's disk cache, which knows nothing of the ``parallel`` flag."""
    tracked = tyred or motored != NONE

    @njit(cache=CACHE, nogil=True, parallel=loop is prange)
    def integrate(scheme, implicit, params, solve, solve_last, stiff, kinds, in_times,
                  in_counts, in_values, tyre_rows, motor_rows, x0, dt, duration, n, snap_steps,
                  snap_times, stride, save_every, channels, states, drive, work, final, low,
                  high, bad_steps, bad_indices, cancel):
        """The loop of :func:`integrate_batch` for these options."""
        n_robots = x0.shape[0]
        n_channels = channels.shape[0]
        for i in loop(n_robots):
            p = _values(params[i])
            tyres = _tyre_values(tyre_rows[i]) if tyred else NO_TYRES
            motors = _motor_values(motor_rows[i]) if motored != NONE else NO_MOTORS
            m, m_last, stiff_i = _rows(solve[i]), _rows(solve_last[i]), _rows(stiff[i])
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
                    _store_works(work[i], 0, works)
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
                f1, f2, f4 = _stage_wrenches(scheme, kind, tt, vv, t, h)
                mm = m_last if step == n - 1 else m
                if motored == STATEFUL:  # a constant of the copy: numba keeps one branch
                    out = _step_stateful(scheme, implicit, p, mm, stiff_i, h, x, y, psi, u, v, r,
                                         c, s, f1, f2, f4, tyred, tyres, motors, q, works)
                elif motored == QUASI_STATIC:
                    out = _step_quasi_static(scheme, implicit, p, mm, stiff_i, h, x, y, psi, u,
                                             v, r, c, s, f1, f2, f4, tyred, tyres, motors, q,
                                             works)
                elif tracked:
                    out = _step_tracked(scheme, implicit, p, mm, stiff_i, h, x, y, psi, u, v, r,
                                        c, s, f1, f2, f4, tyred, tyres, motors, q, works)
                else:
                    out = _step_plain(scheme, implicit, p, mm, stiff_i, h, x, y, psi, u, v, r, c,
                                      s, f1, f2, f4, tyred, tyres, motors, q, works)
                nx, ny, npsi, nu, nv, nr, c, s = out[:8]
                nq = out[14]
                if (step + 1) % RESYNC == 0:
                    c, s = math.cos(npsi), math.sin(npsi)
                bad = _first_bad(nx, ny, npsi, nu, nv, nr)
                if motored == STATEFUL and bad < 0:
                    bad = _first_bad_drive(nq)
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
                        _store_works(work[i], row, works)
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


#: :func:`integrate_batch` compiled without and with tyre friction, for each ``motored``, in
#: parallel (True) and serially (False); each copy is compiled on its first use.
_BATCH_INTEGRATORS = {(tyred, motored, parallel): _batch_integrator(tyred, motored,
                                                                    prange if parallel else range)
                      for tyred in (False, True) for motored in (NONE, QUASI_STATIC, STATEFUL)
                      for parallel in (True, False)}


def integrate_batch(scheme, implicit, params, solve, solve_last, stiff, kinds, in_times,
                    in_counts, in_values, tyre_rows, motor_rows, stateful, x0, dt, duration, n,
                    snap_steps, snap_times, stride, save_every, channels, states, drive, work,
                    final, low, high, bad_steps, bad_indices, cancel):
    """Integrate N robots in parallel over a shared time grid (:func:`kernel_grid`).

    Robot ``i`` has its parameter row ``params[i]`` (the layout of
    :mod:`wmrsim.physics.equations`), implicit-damping matrices ``solve[i]``,
    ``solve_last[i]``, ``stiff[i]``, and its own input: ``kinds[i]`` with the
    first ``in_counts[i]`` rows of ``in_times[i]`` and ``in_values[i]``, to
    which ``tyre_rows[i]`` (None, or an (N, 17) array of :func:`tyre_wrench`'s
    tuples) adds tyre friction; with ``motor_rows`` (None, or (N, 64) of
    :func:`motor_drive`'s tuples) the input is each robot's motor commands,
    and with ``stateful`` their states are carried (zero at the start).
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
        _BATCH_INTEGRATORS[(*key, True)], _BATCH_INTEGRATORS[(*key, False)], threads,
        scheme, implicit, params, solve, solve_last, stiff, kinds, in_times, in_counts,
        in_values, np.zeros((count, len(NO_TYRES))) if tyre_rows is None else tyre_rows,
        np.zeros((count, len(NO_MOTORS))) if motor_rows is None else motor_rows,
        x0, dt, duration, n, snap_steps, snap_times, stride, save_every, channels, states,
        drive, work, final, low, high, bad_steps, bad_indices, cancel)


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
def _vector_step(scheme, wide, p, c, s, x, y, psi, u, v, r, f1, f2, f4, h):
    """One step with ``cos psi, sin psi`` carried in ``c, s``; returns the state, c, s, ok.

    The same stages as :func:`_step` (without implicit damping), with every
    heading rotation done by :func:`rotate_by_series` (increments up to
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
    ``scheme`` and ``wide`` (the rotation, see :func:`_vector_step`) are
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
            out = _vector_step(scheme, wide, p, blk[_COS * b + j], blk[_SIN * b + j], blk[j],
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
    """Compile :func:`integrate_batch_vector` for one rotation (``wide``: see
    :func:`_vector_step`), a constant of each copy: numba prunes the other branch, so the
    common, narrow copy never compiles the wide steppers. (The steppers are module
    globals, not closure cells: numba's disk cache keys a closure on its cells' pickles.)
    ``loop`` is ``prange`` or ``range``: the parallel or the serial copy (see
    :func:`_batch_integrator`)."""

    @njit(cache=CACHE, nogil=True, parallel=loop is prange)
    def integrate(scheme, params, base, kind, in_times, in_values, x0, dt, duration, n,
                  snap_steps, snap_times, stride, save_every, channels, states, final, low, high,
                  ok, cancel):
        """The loop of :func:`integrate_batch_vector` for this rotation."""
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


#: :func:`integrate_batch_vector` for each rotation, in parallel (True) and serially (False).
_VECTOR_INTEGRATORS = {(wide, parallel): _batch_vector(wide, prange if parallel else range)
                       for wide in (False, True) for parallel in (True, False)}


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
    return run_threaded(_VECTOR_INTEGRATORS[wide, True], _VECTOR_INTEGRATORS[wide, False],
                        threads, scheme, params, base, kind, in_times, in_values, x0, dt,
                        duration, n, snap_steps, snap_times, stride, save_every, channels,
                        states, final, low, high, ok, cancel)


def interruptible(kernel, *args):
    """Call ``kernel(*args, cancel)`` so that Ctrl-C stops it within a fraction of a second.

    Compiled code never looks at Python's signals, so from the main thread
    the kernel (compiled ``nogil``) runs in a worker thread while this thread
    waits for it; on :class:`KeyboardInterrupt` (or whatever a signal handler
    raises) it sets the ``cancel`` flag the kernel looks at, waits for the
    kernel to stop and re-raises. From any other thread (where no signal
    arrives) the kernel is called directly. The worker thread gets the caller's
    ``numba.set_num_threads`` limit (:func:`thread_limit`).
    """
    cancel = np.zeros(1, dtype=np.int64)
    if threading.current_thread() is not threading.main_thread():
        return kernel(*args, cancel)
    outcome: list = []
    limit = thread_limit() if layer_started() else None  # numba's count is per thread

    def work() -> None:
        try:
            if limit is not None:
                import numba

                numba.set_num_threads(limit)
            outcome.append((True, kernel(*args, cancel)))
        except BaseException as error:  # noqa: BLE001 - re-raised in the calling thread
            outcome.append((False, error))

    worker = threading.Thread(target=work, name="wmrsim-kernel", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(0.1)
    except BaseException:  # Ctrl-C, or the command line's own interrupt
        cancel[0] = 1
        worker.join()
        raise
    done, value = outcome[0]
    if not done:
        raise value
    return value


#: Modules whose code the kernels compile in (through ``register_jitable`` or module
#: constants): numba keys its disk cache on this file alone, so these are fingerprinted too.
INLINED_MODULES = ("wmrsim.physics.equations", "wmrsim.sim.inputs", "wmrsim.sim.integrators",
                   "wmrsim.sim.stepping")
#: Name of the fingerprint file beside numba's cache files.
FINGERPRINT_FILE = "wmrsim-kernels.fingerprint"


def source_fingerprint(source: str | Path = __file__,
                       inlined: tuple[str, ...] = INLINED_MODULES) -> str:
    """SHA-256 of ``source`` (default this file) and of every module in ``inlined``
    (default :data:`INLINED_MODULES`)."""
    import hashlib
    import importlib

    digest = hashlib.sha256(Path(source).read_bytes())
    for name in inlined:
        digest.update(Path(importlib.import_module(name).__file__).read_bytes())
    return digest.hexdigest()


def cache_folder(dispatcher: Any = None) -> Path | None:
    """The folder numba caches ``dispatcher`` (default these kernels) in, or None when it
    cannot say.

    Read from a compiled dispatcher's cache locator (numba internals, stable
    since numba 0.49); every kernel of one module shares the one folder.
    """
    try:
        return Path((_advance_rk4 if dispatcher is None else dispatcher)._cache._cache_path)
    except AttributeError:  # pragma: no cover - a numba without that attribute
        return None


def drop_stale_cache(dispatcher: Any, source: str | Path, inlined: tuple[str, ...]) -> None:
    """Discard numba's on-disk cache of the kernels of the module ``source`` (whose
    ``dispatcher`` shows the folder) when the code they inline changed.

    numba checks only the module's own timestamp, so an edit to one of the modules
    ``inlined`` would otherwise keep running the old compiled code. The fingerprint of
    all of them (:func:`source_fingerprint`) sits beside the cache (this module's in
    :data:`FINGERPRINT_FILE`); when it differs, the module's cached kernels are removed
    before any is loaded.
    """
    folder = cache_folder(dispatcher)
    if folder is None:  # pragma: no cover
        return
    fingerprint = source_fingerprint(source, inlined)
    stem = Path(source).stem
    stamp = folder / f"wmrsim-{stem}.fingerprint"  # FINGERPRINT_FILE for this module's
    try:
        if stamp.is_file() and stamp.read_text() == fingerprint:
            return
        for cached in folder.glob(f"{stem}.*.nb[ic]"):
            cached.unlink(missing_ok=True)
        folder.mkdir(parents=True, exist_ok=True)
        stamp.write_text(fingerprint)
    except OSError:  # a read-only install: numba then caches elsewhere or not at all
        return


drop_stale_cache(_advance_rk4, __file__, INLINED_MODULES)
