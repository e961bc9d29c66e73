"""Roofline figures for the compiled kernels: machine peak, flops per step, compile times.

Used by ``bench_performance.py``. The peak is a numba loop of independent
fused multiply-adds compiled in the same process as the kernels (so with the
same vector width, :data:`wmrsim.sim.kernels.WIDE_VECTORS`); the flops of one
robot-step are counted by running the vectorised kernel's step in plain
Python (``NUMBA_DISABLE_JIT=1``, in a subprocess) on numbers that count their
own arithmetic; compile and cache-load times are the first calls of fresh
processes with an empty and then a filled numba cache folder.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from numba import njit, prange

from wmrsim.sim import kernels  # first: it chooses the vector width for this process

#: Values per lane array of the peak loop: eight arrays of this many stay in L1.
LANES = 512
#: Dependent multiply-adds per value and round: long enough to hide the loads.
CHAIN = 16


@njit(parallel=True, fastmath={"contract"}, cache=False)
def _fma_loop(rounds, a, b, x):
    """Eight independent FMA chains per lane (FMA latency x ports), every lane SIMD."""
    for t in prange(x.shape[0]):
        x0, x1, x2, x3 = x[t, 0], x[t, 1], x[t, 2], x[t, 3]
        x4, x5, x6, x7 = x[t, 4], x[t, 5], x[t, 6], x[t, 7]
        for _ in range(rounds):
            for j in range(LANES):
                v0, v1, v2, v3 = x0[j], x1[j], x2[j], x3[j]
                v4, v5, v6, v7 = x4[j], x5[j], x6[j], x7[j]
                for _k in range(CHAIN):
                    v0 = v0 * a + b
                    v1 = v1 * a + b
                    v2 = v2 * a + b
                    v3 = v3 * a + b
                    v4 = v4 * a + b
                    v5 = v5 * a + b
                    v6 = v6 * a + b
                    v7 = v7 * a + b
                x0[j], x1[j], x2[j], x3[j] = v0, v1, v2, v3
                x4[j], x5[j], x6[j], x7[j] = v4, v5, v6, v7
    return x


def machine_peak(threads: int, repeats: int = 5) -> float:
    """Double-precision FMA peak of this machine, flop/s (one FMA = 2 flops), fastest repeat."""
    x = np.ones((threads, 8, LANES))
    rounds = 2000
    _fma_loop(1, 0.999, 0.001, x)
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        _fma_loop(rounds, 0.999, 0.001, x)
        best = min(best, time.perf_counter() - start)
    return 2.0 * CHAIN * 8 * LANES * rounds * threads / best


_COUNT_FLOPS = r"""
import json
from wmrsim.sim import kernels

class Counted(float):
    count = 0
    def _op(self, other, f):
        Counted.count += 1
        return Counted(f(float(self), float(other)))
    __add__ = lambda s, o: s._op(o, float.__add__)
    __radd__ = lambda s, o: s._op(o, float.__radd__)
    __sub__ = lambda s, o: s._op(o, float.__sub__)
    __rsub__ = lambda s, o: s._op(o, float.__rsub__)
    __mul__ = lambda s, o: s._op(o, float.__mul__)
    __rmul__ = lambda s, o: s._op(o, float.__rmul__)
    __truediv__ = lambda s, o: s._op(o, float.__truediv__)
    __rtruediv__ = lambda s, o: s._op(o, float.__rtruediv__)
    __neg__ = lambda s: Counted(-float(s))
    __abs__ = lambda s: Counted(abs(float(s)))

out = {}
for name, scheme in (("rk4", kernels.RK4), ("semi-implicit-euler", kernels.SEMI_IMPLICIT_EULER)):
    p = tuple(Counted(v) for v in [10.0, 0.05, -0.03, 0.5, 0.5, 0.5] + [0.1] * 9)
    state = [Counted(v) for v in (0.0, 0.0, 0.0, 0.2, -0.1, 0.3)]
    f = tuple(Counted(v) for v in (1.0, 0.5, 0.1))
    Counted.count = 0
    kernels._vector_step(scheme, False, p, Counted(1.0), Counted(0.0), *state, f, f, f,
                         Counted(0.001))
    out[name] = Counted.count
print(json.dumps(out))
"""


def flops_per_robot_step() -> dict[str, int]:
    """Additions, subtractions, multiplications and divisions in one step of the vectorised
    kernel (the divergence check's sum of magnitudes is counted; abs, max and the
    comparisons are not)."""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    out = subprocess.run([sys.executable, "-c", _COUNT_FLOPS], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)


_FIRST_CALLS = r"""
import time
start = time.perf_counter()
import numpy as np, wmrsim
from wmrsim.sim.batch import simulate_batch
robot = wmrsim.Robot(mass=10.0, inertia=0.1, com=(0.05, -0.03), viscous=0.5)
t0 = time.perf_counter()
wmrsim.simulate(robot, zeta0=[0.2, -0.1, 0.3], wrench=[1.0, 0.5, 0.1], duration=1.0, dt=0.001,
                method="rk4", engine="compiled")
t1 = time.perf_counter()
simulate_batch(robot, n=8, zeta0=[0.2, -0.1, 0.3], wrench=[1.0, 0.5, 0.1], duration=1.0,
               dt=0.001, method="rk4", save="final")
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def first_call_seconds() -> dict[str, float]:
    """First ``simulate`` (rk4, constant wrench) and first ``simulate_batch`` of a process:
    compiling into an empty cache folder, then loading from it (s)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        figures = {}
        for label in ("compile", "cache_load"):
            out = subprocess.run([sys.executable, "-c", _FIRST_CALLS], env=env, check=True,
                                 capture_output=True, text=True).stdout.split()
            figures[f"single_{label}_s"], figures[f"batch_{label}_s"] = map(float, out)
        return figures


def vector_width() -> int:
    """Bits of the vectors LLVM was told to prefer for the kernels in this process (256 is
    LLVM's own choice, which is 128 on a CPU without AVX)."""
    return 512 if kernels.WIDE_VECTORS else 256
