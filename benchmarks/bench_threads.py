"""Threads that follow the work: simulate_batch and a gym fleet step, idle and under load.

    python benchmarks/bench_threads.py [--sizes 1 16 128 1024] [--repeats 7]
                                       [--layer workqueue|omp|tbb] [--load-seconds 120]

For each N robots, three calls:

* ``simd``: ``simulate_batch`` of N copies of a robot under one shared wrench, 1 s of
  rk4 at dt = 1 ms, final states only (the SIMD block kernel);
* ``per-robot``: the same with a constant wrench of its own for each robot (the per-robot
  kernel; for N = 1 the one input is shared, so it runs the SIMD kernel too);
* ``fleet``: one step of a :class:`wmrsim.gym.fleet.Fleet` of N differential drives on the
  reach task (10 rk4 steps; under 16 robots, the per-robot kernel), the engine under both
  Gymnasium environments.

each timed two ways, in turns: ``auto``, the kernels' own choice (``kernels.thread_count``:
one thread, the serial copy, for small work), and ``pool``, every kernel on numba's pool
with all its threads whatever the work (how the kernels ran before). Both on the machine as
it is, then with one CPU-burning process per core (started here, stopped after, each
bounded by ``--load-seconds``): a shared machine, where a pool's idle threads compete with
the other work. ``--layer`` sets ``NUMBA_THREADING_LAYER`` for this run (default: the
kernels' fork-safe request); ``omp`` with ``pool`` is the old behaviour.

Reported: the median over ``--repeats`` interleaved samples (each about 20 ms of calls)
of the time per call, in microseconds; other tenants of a shared machine make every figure
indicative. Writes ``benchmarks/results/threads.json``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path

RESULTS = Path(__file__).with_name("results")
SAMPLE_SECONDS = 0.02


def burn(deadline: float) -> None:
    """Spin until ``deadline`` (time.time()): one core's worth of load."""
    count = 0
    while time.time() < deadline:
        count += 1


class Load:
    """One burning process per core while inside the ``with`` (at most ``seconds``)."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self.processes: list[multiprocessing.Process] = []

    def __enter__(self) -> Load:
        context = multiprocessing.get_context("spawn")  # no copy of numba's threads
        deadline = time.time() + self.seconds
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") \
            else os.cpu_count() or 1
        self.processes = [context.Process(target=burn, args=(deadline,), daemon=True)
                          for _ in range(cores)]
        for process in self.processes:
            process.start()
        time.sleep(0.5)  # running before the clock starts
        return self

    def __exit__(self, *exc: object) -> None:
        for process in self.processes:
            process.terminate()
        for process in self.processes:
            process.join()


def per_call(function: Callable[[], object], calls: int) -> Callable[[], object]:
    def run() -> None:
        for _ in range(calls):
            function()
    return run


def interleaved_medians(functions: dict[str, Callable[[], object]], repeats: int
                        ) -> dict[str, float]:
    """Median seconds per call of each function, samples taken in turns (one of each, then
    the next round) so that a slow spell touches every case alike; each sample repeats the
    call for about SAMPLE_SECONDS."""
    batched = {}
    for key, function in functions.items():
        function()  # warm-up: compilation, cached kernels loaded, first-touch memory
        start = time.perf_counter()
        function()
        calls = max(1, int(SAMPLE_SECONDS / max(time.perf_counter() - start, 1e-7)))
        batched[key] = (per_call(function, calls), calls)
    samples: dict[str, list[float]] = {key: [] for key in functions}
    for _ in range(repeats):
        for key, (run, calls) in batched.items():
            start = time.perf_counter()
            run()
            samples[key].append((time.perf_counter() - start) / calls)
    return {key: statistics.median(values) for key, values in samples.items()}


def cases(n: int) -> dict[str, tuple[Callable[[], object], int]]:
    """The three calls for N robots, each with the threads the kernels choose for it."""
    import numpy as np

    import wmrsim
    from wmrsim.gym import kernel as task_kernel
    from wmrsim.gym.fleet import Fleet, FleetConfig
    from wmrsim.sim import kernels

    robot = wmrsim.Robot(mass=10.0, inertia=0.3, com=(0.05, 0.01), viscous=(0.5, 0.5, 0.1))
    settings = {"n": n, "duration": 1.0, "dt": 1e-3, "method": "rk4", "save": "final"}
    wrenches = [wmrsim.ConstantWrench([1.0 + 1e-3 * i, 0.0, 0.2]) for i in range(n)]
    fleet = Fleet(FleetConfig(), n)
    fleet.seed(np.arange(n, dtype=np.uint64))
    fleet.reset()
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (n, fleet.n_actions))
    blocks = (n + kernels.BLOCK - 1) // kernels.BLOCK
    steps = 1000
    simd = kernels.thread_count(blocks * kernels.BLOCK * steps * 4 * kernels.LANE_STAGE_SECONDS,
                                blocks)
    scalar = simd if n == 1 else kernels.thread_count(
        n * steps * 4 * kernels.SCALAR_STAGE_SECONDS, n)
    return {
        "simd": (lambda: wmrsim.simulate_batch(robot, wrench=[1.0, 0.0, 0.2], **settings), simd),
        "per-robot": (lambda: wmrsim.simulate_batch(robot, wrench=wrenches, **settings), scalar),
        "fleet": (lambda: fleet.step(actions),
                  task_kernel.threads_for(n, 0 if fleet.per_robot else fleet.config.substeps)),
    }


def measure(sizes: list[int], repeats: int) -> dict[str, dict[int, dict[str, float]]]:
    """Seconds per call of every case and size, ``auto`` and ``pool``."""
    from wmrsim.sim import kernels

    chosen = kernels.thread_count

    def pool(seconds: float, items: int) -> int:
        return kernels.thread_limit()  # all threads, whatever the work (as before)

    table: dict[str, dict[int, dict[str, float]]] = {}
    for n in sizes:
        for name, (function, threads) in cases(n).items():
            def forced(function: Callable[[], object] = function) -> None:
                kernels.thread_count = pool
                try:
                    function()
                finally:
                    kernels.thread_count = chosen
            times = interleaved_medians({"auto": function, "pool": forced}, repeats)
            table.setdefault(name, {})[n] = {"threads": threads, **times}
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 128, 1024])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--layer", choices=["workqueue", "omp", "tbb"], default=None)
    parser.add_argument("--load-seconds", type=float, default=120.0)
    args = parser.parse_args()
    if args.layer:
        os.environ["NUMBA_THREADING_LAYER"] = args.layer  # before numba is imported
    import numba

    from wmrsim.sim import kernels

    idle = measure(args.sizes, args.repeats)
    with Load(args.load_seconds):
        loaded = measure(args.sizes, args.repeats)
    layer = numba.threading_layer() if kernels.layer_started() else "(not started)"
    print(f"threading layer {layer}, NUMBA_NUM_THREADS {numba.config.NUMBA_NUM_THREADS}; "
          "microseconds per call (median)")
    print(f"{'case':>9} {'N':>5} {'threads':>7}  {'idle auto':>10} {'idle pool':>10}  "
          f"{'loaded auto':>11} {'loaded pool':>11}")
    for name, rows in idle.items():
        for n, row in rows.items():
            other = loaded[name][n]
            print(f"{name:>9} {n:>5} {row['threads']:>7}  {row['auto'] * 1e6:10.1f} "
                  f"{row['pool'] * 1e6:10.1f}  {other['auto'] * 1e6:11.1f} "
                  f"{other['pool'] * 1e6:11.1f}")
    RESULTS.mkdir(exist_ok=True)
    results = {"layer": layer, "num_threads": numba.config.NUMBA_NUM_THREADS,
               "idle": idle, "loaded": loaded, "unit": "s per call (median)"}
    (RESULTS / "threads.json").write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
