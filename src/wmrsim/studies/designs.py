"""Designs of a parameter study: the table of parameter values, addressed by sample index.

A design turns each parameter's description — a list of levels for a grid, a
distribution for the others — into rows of values, one row per sample. Every
row is a pure function of the design, its seed and the row's index, so a study
split into chunks (or run on many machines, in any order) sees exactly the
table of one uninterrupted run, and no chunk needs the whole table:

- ``grid``: the Cartesian product of each parameter's :class:`Levels`, the last
  parameter varying fastest (row ``k`` is ``numpy.unravel_index(k, sizes)``);
- ``random``: independent draws of each parameter's :class:`Distribution`, by
  inverse transform of uniforms drawn in blocks of :data:`BLOCK` rows, each
  block from its own generator (``SeedSequence(seed, spawn_key=(block,))``);
- ``sobol``: a scrambled Sobol' sequence (``scipy.stats.qmc.Sobol``), whose
  size must be a power of two (its balance properties hold only then), read
  from row ``start`` with ``fast_forward``;
- ``lhs``: a Latin hypercube: each parameter's range cut into ``n`` strata of
  equal probability, one sample in each, the strata shuffled per parameter by
  a permutation drawn from the seed (held in memory: 8 bytes per sample and
  parameter) and the position within each stratum drawn by block as for
  ``random``.

- ``saltelli``: Saltelli's extension of a scrambled Sobol' sequence of ``2D``
  dimensions (as ``SALib.sample.sobol.sample``, which the tests compare it
  with): each of the ``N`` base rows gives a block of ``D + 2`` rows (``A``,
  ``A`` with column ``i`` from ``B`` for each ``i``, ``B``), or ``2D + 2``
  with second-order indices (``B`` with column ``i`` from ``A`` too), in which
  Sobol' indices are estimated (``N`` a power of two);
- ``morris``: ``N`` trajectories of ``D + 1`` rows on a grid of ``levels``
  levels of each parameter's probability, each moving one parameter at a time
  by ``levels / (2 (levels - 1))`` of its range, in a random order and
  direction drawn from ``SeedSequence(seed, spawn_key=(3, trajectory))``
  (bounded distributions only: the grid reaches probabilities 0 and 1).

Values are in the parameter's own units; uniforms are kept inside ``(0, 1)``
so that a normal or lognormal never maps to an infinite value.
"""

from __future__ import annotations

import math
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from statistics import NormalDist
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, Text
from wmrsim.sim.stepping import check_memory
from wmrsim.validation import finite_number

#: Rows drawn together from one generator (``random`` and ``lhs``): a row's values depend on
#: its block's index and its place in the block, never on how the table is chunked.
BLOCK = 4096
#: The design types of this module.
DESIGNS = ("grid", "random", "lhs", "sobol", "saltelli", "morris")
#: Designs whose rows feed a sensitivity analysis, not a table alone.
SENSITIVITY_DESIGNS = ("saltelli", "morris")
#: Distributions by name, with their parameters (in the parameter's units, except the
#: lognormal's, which are those of its logarithm).
DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "lognormal": ("mean of log", "std of log"),
    "truncnormal": ("mean", "std", "low", "high"),
}
#: The most samples a design takes (beyond it, the indices no longer fit a float's mantissa).
MAX_SAMPLES = 2**50
#: The most levels of one grid parameter.
MAX_LEVELS = 10**7
#: Uniforms are clipped to ``[TINY, 1 - TINY]``: inside the open interval.
TINY = 2.0**-54
#: The standard normal's quantile at TINY (about -8.3): the farthest a normal draw reaches.
_Z_TINY = NormalDist().inv_cdf(TINY)
#: The largest logarithm of a finite float.
_LOG_MAX = math.log(sys.float_info.max)


@dataclass(frozen=True)
class Distribution:
    """A parameter drawn from a distribution: ``kind`` in :data:`DISTRIBUTIONS`, ``args`` its
    numbers (``uniform: [low, high]``, ``normal: [mean, std]``, ``lognormal: [mean, std]``
    of the logarithm, ``truncnormal: [mean, std, low, high]``)."""

    kind: str
    args: tuple[float, ...]
    path: str = "parameter"

    def __post_init__(self) -> None:
        if self.kind not in DISTRIBUTIONS:
            raise ConfigError(self.path, self.kind, f"one of {', '.join(DISTRIBUTIONS)}")
        names = DISTRIBUTIONS[self.kind]
        where = f"{self.path}.{self.kind}"
        if isinstance(self.args, str | bytes) or not isinstance(self.args, Sequence) \
                or len(self.args) != len(names):
            raise ConfigError(where, self.args, f"[{', '.join(names)}]: {len(names)} numbers")
        args = tuple(finite_number(f"{where}[{i}]", value, f"a finite number ({name})")
                     for i, (value, name) in enumerate(zip(self.args, names, strict=True)))
        object.__setattr__(self, "args", args)
        if self.kind in ("normal", "lognormal", "truncnormal") and not args[1] > 0.0:
            raise ConfigError(f"{where}[1]", args[1], "a positive standard deviation")
        low, high = (args[0], args[1]) if self.kind == "uniform" else (
            (args[2], args[3]) if self.kind == "truncnormal" else (None, None))
        if low is not None and not low < high:
            raise ConfigError(where, list(args), f"low < high (got low {low:g}, high {high:g})")
        if low is not None and not math.isfinite(high - low):
            raise ConfigError(where, list(args), "bounds whose difference is a finite number")
        if self.kind in ("normal", "lognormal"):  # its draws, at the clipped probabilities
            reach = abs(args[0]) + abs(_Z_TINY) * args[1]
            if not math.isfinite(reach) or (self.kind == "lognormal" and reach > _LOG_MAX):
                raise ConfigError(where, list(args), "a distribution whose draws are finite "
                                  "numbers (its draws overflowed: a smaller mean or spread)")

    def support(self) -> tuple[float, float]:
        """The smallest and largest values the distribution can give (may be infinite)."""
        if self.kind == "uniform":
            return self.args
        if self.kind == "truncnormal":
            return self.args[2], self.args[3]
        return (0.0 if self.kind == "lognormal" else -math.inf), math.inf

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The values at the probabilities ``u`` in (0, 1): the inverse of the distribution's
        cumulative function."""
        u = np.asarray(u, dtype=float)
        if self.kind == "uniform":
            low, high = self.args
            return low + u * (high - low)
        from scipy import special  # only studies pay for importing SciPy (stats: 50 MB)

        if self.kind == "normal":
            return self.args[0] + self.args[1] * special.ndtri(u)
        if self.kind == "lognormal":
            return np.exp(self.args[0] + self.args[1] * special.ndtri(u))
        from scipy import stats

        mean, std, low, high = self.args
        return stats.truncnorm.ppf(u, (low - mean) / std, (high - mean) / std, loc=mean,
                                   scale=std)


@dataclass(frozen=True)
class Levels:
    """The values a grid parameter takes, in order (``values: [...]`` or
    ``linspace: [start, stop, count]``)."""

    values: tuple[float, ...]

    @classmethod
    def listed(cls, values: Any, path: str = "parameter") -> Levels:
        """Explicit levels: a non-empty list of finite numbers, without repeats."""
        where = f"{path}.values"
        if isinstance(values, str | bytes) or not isinstance(values, Sequence) or not values:
            raise ConfigError(where, values, "a non-empty list of finite numbers")
        if len(values) > MAX_LEVELS:
            raise ConfigError(where, Text(f"{len(values)} levels"), f"at most {MAX_LEVELS:g}")
        numbers = tuple(finite_number(f"{where}[{i}]", value) for i, value in enumerate(values))
        if len(set(numbers)) != len(numbers):
            raise ConfigError(where, list(numbers), "distinct levels (a repeat runs the same "
                              "sample twice)")
        return cls(numbers)

    @classmethod
    def linspace(cls, spec: Any, path: str = "parameter") -> Levels:
        """``[start, stop, count]``: ``count`` evenly spaced levels from start to stop."""
        where = f"{path}.linspace"
        if isinstance(spec, str | bytes) or not isinstance(spec, Sequence) or len(spec) != 3:
            raise ConfigError(where, spec, "[start, stop, count]")
        start = finite_number(f"{where}[0]", spec[0])
        stop = finite_number(f"{where}[1]", spec[1])
        count = spec[2]
        if isinstance(count, bool) or not isinstance(count, int | np.integer) \
                or not 2 <= count <= MAX_LEVELS or start == stop:
            raise ConfigError(f"{where}[2]" if start != stop else where, count if start != stop
                              else list(spec), f"a whole number of levels from 2 to "
                              f"{MAX_LEVELS:g}, between a start and a stop that differ")
        return cls(tuple(np.linspace(start, stop, int(count)).tolist()))


def _rows(path: str, start: int, count: int, total: int) -> None:
    """Refuse a row range outside ``[0, total)``."""
    for name, value in (("start", start), ("count", count)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
            raise ConfigError(name, value, "a whole number >= 0")
    if start + count > total:
        raise ConfigError(path, Text(f"rows {start} to {start + count - 1}"),
                          f"rows of the design's {total} samples")


def grid_size(levels: Sequence[Levels]) -> int:
    """The number of samples of a grid: the product of the level counts."""
    return math.prod(len(level.values) for level in levels)


def grid_points(levels: Sequence[Levels], start: int, count: int) -> np.ndarray:
    """Rows ``start .. start + count - 1`` of the grid's Cartesian product, (count, D): the
    last parameter varies fastest."""
    total = grid_size(levels)
    _rows("grid", start, count, total)
    index = np.unravel_index(np.arange(start, start + count), [len(x.values) for x in levels])
    return np.column_stack([np.asarray(level.values)[i] for level, i in
                            zip(levels, index, strict=True)]) if levels else np.empty((count, 0))


def _check_total(total: int, design: str) -> None:
    if isinstance(total, bool) or not isinstance(total, int | np.integer) \
            or not 1 <= total <= MAX_SAMPLES:
        raise ConfigError("design.samples", total, f"a whole number of samples from 1 to "
                          f"2^50 for a {design} design")


def _check_power_of_two(total: int, design: str) -> None:
    """Refuse a Sobol' sequence's size that is not a power of two, naming the two nearest."""
    _check_total(total, design)
    if total & (total - 1):
        below = 1 << (int(total).bit_length() - 1)
        raise ConfigError("design.samples", total, f"a power of two for a {design} design (a "
                          f"Sobol' sequence is balanced only then): {below} or {2 * below}")


def _uniform_blocks(seed: int, start: int, count: int, width: int, salt: int = 0
                    ) -> np.ndarray:
    """Uniforms in (0, 1) for rows ``start .. start + count - 1``, (count, width): block ``b``
    of :data:`BLOCK` rows comes from ``SeedSequence(seed, spawn_key=(salt, b))``."""
    out = np.empty((count, width))
    row = start
    while row < start + count:
        block, offset = divmod(row, BLOCK)
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(salt, block)))
        values = rng.random((BLOCK, width))
        take = min(BLOCK - offset, start + count - row)
        out[row - start: row - start + take] = values[offset: offset + take]
        row += take
    return np.clip(out, TINY, 1.0 - TINY)


def _checked_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError("design.seed", seed, "a whole number >= 0")
    return int(seed)


def random_points(distributions: Sequence[Distribution], seed: int, start: int, count: int,
                  total: int) -> np.ndarray:
    """Rows of a ``random`` design of ``total`` samples: independent draws, (count, D)."""
    _check_total(total, "random")
    seed = _checked_seed(seed)
    _rows("random", start, count, total)
    u = _uniform_blocks(seed, start, count, len(distributions))
    return _mapped(distributions, u)


def _mapped(distributions: Sequence[Distribution], u: np.ndarray) -> np.ndarray:
    """The values of each parameter at its probabilities ``u[:, j]``; a distribution whose
    values overflow (a huge standard deviation) is refused by name."""
    columns = []
    for j, distribution in enumerate(distributions):
        with np.errstate(over="ignore", invalid="ignore"):
            values = distribution.ppf(u[:, j])
        if not np.all(np.isfinite(values)):
            raise ConfigError(distribution.path, Text(f"{distribution.kind} "
                                                      f"{list(distribution.args)}"),
                              "a distribution whose values are finite numbers (its draws "
                              "overflowed: a smaller spread)")
        columns.append(values)
    return np.column_stack(columns) if columns else np.empty((u.shape[0], 0))


def sobol_points(distributions: Sequence[Distribution], seed: int, start: int, count: int,
                 total: int) -> np.ndarray:
    """Rows of a scrambled Sobol' design of ``total`` samples (a power of two), (count, D)."""
    _check_power_of_two(total, "sobol")
    seed = _checked_seed(seed)
    _rows("sobol", start, count, total)
    if not distributions or not count:
        return np.empty((count, len(distributions)))
    from scipy.stats import qmc  # here: checking a design (count 0) needs none of it

    engine = qmc.Sobol(len(distributions), scramble=True, seed=np.random.default_rng(seed))
    if start:  # (SciPy refuses a fast-forward by 0)
        engine.fast_forward(start)
    with warnings.catch_warnings():  # a chunk of a power-of-two design need not be one
        warnings.filterwarnings("ignore", "The balance properties", UserWarning)
        u = engine.random(count)
    return _mapped(distributions, np.clip(u, TINY, 1.0 - TINY))


@lru_cache(maxsize=2)
def _strata(seed: int, total: int, width: int) -> np.ndarray:
    """Each parameter's shuffled strata of a Latin hypercube, (total, width), drawn once per
    design (a study's chunks read their rows of it)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1,)))
    strata = np.column_stack([rng.permutation(total) for _ in range(width)]) if width \
        else np.empty((total, 0), dtype=np.int64)
    strata.setflags(write=False)
    return strata


def lhs_points(distributions: Sequence[Distribution], seed: int, start: int, count: int,
               total: int) -> np.ndarray:
    """Rows of a Latin hypercube of ``total`` samples, (count, D): in each parameter, exactly
    one sample falls in each of the ``total`` strata of equal probability."""
    _check_total(total, "lhs")
    seed = _checked_seed(seed)
    _rows("lhs", start, count, total)
    width = len(distributions)
    if not count:  # checking the design: no strata drawn
        return np.empty((0, width))
    strata = _strata(seed, total, width)[start: start + count]
    jitter = _uniform_blocks(seed, start, count, width, salt=2)
    return _mapped(distributions, np.clip((strata + jitter) / total, TINY, 1.0 - TINY))


def saltelli_size(base: int, width: int, second_order: bool = False) -> int:
    """Rows of a Saltelli design of ``base`` base rows and ``width`` parameters."""
    return base * ((2 if second_order else 1) * width + 2)


def table_rows(design: str, samples: int, width: int, second_order: bool = False) -> int:
    """Rows of a design's table: ``samples`` itself, except for ``saltelli`` (``samples``
    base rows, :func:`saltelli_size`) and ``morris`` (``samples`` trajectories of
    ``width + 1`` rows)."""
    if design == "saltelli":
        return saltelli_size(samples, width, second_order)
    return samples * (width + 1) if design == "morris" else samples


def saltelli_points(distributions: Sequence[Distribution], seed: int, start: int, count: int,
                    base: int, second_order: bool = False) -> np.ndarray:
    """Rows of a Saltelli design of ``base`` base rows (a power of two), (count, D)."""
    _check_power_of_two(base, "saltelli")
    if base < 4:
        raise ConfigError("design.samples", base, "at least 4 base rows (a power of two) for a "
                          "saltelli design: fewer give indices outside [0, 1]; 512 or more for "
                          "useful intervals")
    seed = _checked_seed(seed)
    width = len(distributions)
    block = saltelli_size(1, width, second_order)
    _rows("saltelli", start, count, base * block)
    if not count:
        return np.empty((0, width))
    from scipy.stats import qmc

    first, last = start // block, (start + count - 1) // block
    engine = qmc.Sobol(2 * width, scramble=True, seed=seed)  # as SALib seeds it
    if first:
        engine.fast_forward(first)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "The balance properties", UserWarning)
        ab = engine.random(last - first + 1)
    a, b = ab[:, :width], ab[:, width:]
    rows = np.arange(start, start + count)
    which, within = rows // block - first, rows % block
    u = a[which].copy()
    crossed = (within >= 1) & (within <= width)  # A with column i from B
    u[crossed, within[crossed] - 1] = b[which[crossed], within[crossed] - 1]
    if second_order:  # B with column i from A
        back = (within > width) & (within <= 2 * width)
        u[back] = b[which[back]]
        u[back, within[back] - width - 1] = a[which[back], within[back] - width - 1]
    u[within == block - 1] = b[which[within == block - 1]]
    return _mapped(distributions, np.clip(u, TINY, 1.0 - TINY))


def morris_unit_points(width: int, seed: int, start: int, count: int, trajectories: int,
                       levels: int) -> np.ndarray:
    """Rows of a Morris design on the unit cube (probabilities in [0, 1]), (count, D)."""
    _check_total(trajectories, "morris")
    if trajectories < 2:
        raise ConfigError("design.samples", trajectories, "at least 2 trajectories for a morris "
                          "design (sigma needs two effects; 10 or more are usual)")
    seed = _checked_seed(seed)
    if isinstance(levels, bool) or not isinstance(levels, int) or levels < 2 or levels % 2 \
            or levels > 1000:
        raise ConfigError("design.levels", levels, "an even number of levels from 2 to 1000 "
                          "(4 is usual)")
    _rows("morris", start, count, trajectories * (width + 1))
    delta = levels / (2.0 * (levels - 1))
    out = np.empty((count, width))
    rows = np.arange(start, start + count)
    for trajectory in np.unique(rows // (width + 1)):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(3, int(trajectory))))
        low = rng.integers(0, levels // 2, width) / (levels - 1)  # x + delta stays <= 1
        up = rng.random(width) < 0.5  # moving up from low, or down from low + delta
        order = rng.permutation(width)
        path = np.empty((width + 1, width))
        path[0] = np.where(up, low, low + delta)
        for step, j in enumerate(order):
            path[step + 1] = path[step]
            path[step + 1, j] += delta if up[j] else -delta
        take = rows // (width + 1) == trajectory
        out[take] = path[rows[take] % (width + 1)]
    return out


def morris_points(distributions: Sequence[Distribution], seed: int, start: int, count: int,
                  trajectories: int, levels: int = 4) -> np.ndarray:
    """Rows of a Morris design of ``trajectories`` trajectories, in the parameters' units."""
    for distribution in distributions:
        if not all(math.isfinite(x) for x in distribution.support()):
            raise ConfigError(distribution.path, Text(f"{distribution.kind} "
                                                      f"{list(distribution.args)}"),
                              "a bounded distribution (uniform or truncnormal) for a morris "
                              "design: its levels reach both ends of the range")
    u = morris_unit_points(len(distributions), seed, start, count, trajectories, levels)
    return _mapped(distributions, u)


def design_points(design: str, parameters: Sequence[Distribution | Levels], seed: int,
                  total: int | None, start: int, count: int, *, second_order: bool = False,
                  levels: int = 4) -> np.ndarray:
    """Rows ``start .. start + count - 1`` of a design (see the module's docstring), (count, D).

    ``parameters`` are :class:`Levels` for a ``grid`` (whose size is their product:
    ``total`` is then None or that product) and :class:`Distribution` for the others.
    """
    if design not in DESIGNS:
        raise ConfigError("design.type", design, f"one of {', '.join(DESIGNS)}")
    wanted = Levels if design == "grid" else Distribution
    for i, parameter in enumerate(parameters):
        if not isinstance(parameter, wanted):
            what = ("values or linspace" if design == "grid" else
                    f"a distribution ({', '.join(DISTRIBUTIONS)})")
            raise ConfigError(getattr(parameter, "path", f"parameters[{i}]"),
                              Text(type(parameter).__name__), f"{what} for a {design} design")
    check_memory(3 * 8.0 * count * max(len(parameters), 1), "count",
                 f"{count} rows of {len(parameters)} parameters", "read the design in chunks")
    if design == "lhs":
        check_memory(8.0 * (total or 0) * len(parameters), "design.samples",
                     f"the strata of a Latin hypercube of {total} samples",
                     "fewer samples, or a sobol or random design")
    if design == "grid":
        size = grid_size(parameters)
        if size > MAX_SAMPLES:
            raise ConfigError("parameters", Text(f"a grid of {size:.3g} samples"),
                              "at most 2^50 samples (fewer levels)")
        if total is not None and total != size:
            raise ConfigError("design.samples", total, f"nothing, or {size}: a grid's samples "
                              "are the product of its level counts")
        return grid_points(parameters, start, count)
    if total is None:
        raise ConfigError("design.samples", None, f"a number of samples for a {design} design")
    if design == "saltelli":  # total: the table's rows, N (D + 2) or N (2 D + 2)
        block = saltelli_size(1, len(parameters), second_order)
        if total % block:
            raise ConfigError("design.samples", total, f"a multiple of {block} rows")
        return saltelli_points(parameters, seed, start, count, total // block, second_order)
    if design == "morris":  # total: trajectories x (D + 1) rows
        if total % (len(parameters) + 1):
            raise ConfigError("design.samples", total, f"a multiple of {len(parameters) + 1}")
        return morris_points(parameters, seed, start, count, total // (len(parameters) + 1),
                             levels)
    points = {"random": random_points, "sobol": sobol_points, "lhs": lhs_points}[design]
    return points(parameters, seed, start, count, total)
