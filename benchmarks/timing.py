"""Timing helpers shared by the benchmark scripts."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def timings(function: Callable[[], object], repeats: int = 5) -> list[float]:
    """Wall times (s) of ``repeats`` calls of ``function()``, after one warm-up call.

    The warm-up takes compilation and first-touch memory out of the figures.
    """
    function()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        samples.append(time.perf_counter() - start)
    return samples


def median_seconds(function: Callable[[], object], repeats: int = 5) -> float:
    """Median wall time (s) of ``function()`` over ``repeats`` calls (see :func:`timings`)."""
    return statistics.median(timings(function, repeats))


def best_seconds(function: Callable[[], object], repeats: int = 7) -> float:
    """Fastest wall time (s) of ``function()`` over ``repeats`` calls (see :func:`timings`).

    For compute kernels on a shared machine: other tenants only ever slow a
    run down, so the fastest repeat estimates what the code does on the
    machine, as ``timeit`` recommends; the medians go into the JSON beside it.
    """
    return min(timings(function, repeats))


def interleaved_best(functions: dict[str, Callable[[], object]], repeats: int = 7
                     ) -> dict[str, float]:
    """Fastest wall time (s) of each function, the repeats taken in turn (one of each, then
    the next round), so that a slow spell of a shared machine touches every case alike."""
    for function in functions.values():
        function()  # warm-up: compilation and first-touch memory
    best = dict.fromkeys(functions, float("inf"))
    for _ in range(repeats):
        for key, function in functions.items():
            start = time.perf_counter()
            function()
            best[key] = min(best[key], time.perf_counter() - start)
    return best
