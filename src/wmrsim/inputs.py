"""Applied wrenches ``tau(t, eta, zeta) = [F_x, F_y, M_z]`` at B, body axes (N, N, N m).

Every input is a callable with the signature ``tau(t, eta, zeta)`` returning
an array of shape ``(3,)``; the integrators evaluate it at their own stage
times. :func:`as_wrench` turns what a user passes (nothing, three numbers, a
callable) into one.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError
from wmrsim.validation import finite_vector, strictly_increasing_times

WrenchFunction = Callable[[float, np.ndarray, np.ndarray], ArrayLike]

#: Column names of a wrench table file.
TABLE_COLUMNS = ("t", "Fx", "Fy", "Mz")


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


def _wrench_rows(path: str, values: Any, count: int) -> np.ndarray:
    """Validate ``count`` rows of three finite numbers."""
    expected = f"{count} rows of 3 finite numbers [F_x N, F_y N, M_z N m]"
    try:
        rows = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(path, values, expected) from None
    if rows.shape != (count, 3) or not np.all(np.isfinite(rows)):
        raise ConfigError(path, values, expected)
    return rows


class Wrench:
    """Base of the built-in inputs: a callable ``tau(t, eta, zeta)``."""

    #: True when the wrench is identically zero (no input at all).
    is_zero: bool = False
    #: Times (s) at which the wrench jumps; integration steps are aligned to them.
    breakpoints: tuple[float, ...] = ()

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        raise NotImplementedError


@dataclass(frozen=True, eq=False)
class ConstantWrench(Wrench):
    """A constant wrench ``tau = value``."""

    value: np.ndarray

    def __post_init__(self) -> None:
        value = finite_vector("wrench", self.value, 3, "[F_x N, F_y N, M_z N m]")
        object.__setattr__(self, "value", _readonly(value))

    @property
    def is_zero(self) -> bool:  # type: ignore[override]
        return not np.any(self.value)

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        return self.value


@dataclass(frozen=True, eq=False)
class _TimedRows(Wrench):
    """Wrench rows ``values[k]`` (N, N, N m) at strictly increasing ``times[k]`` (s)."""

    times: np.ndarray
    values: np.ndarray
    #: Fewest rows the subclass accepts.
    minimum_rows: ClassVar[int] = 1

    def __post_init__(self) -> None:
        times = strictly_increasing_times("times", self.times, minimum=self.minimum_rows)
        values = _wrench_rows("values", self.values, times.size)
        object.__setattr__(self, "times", _readonly(times))
        object.__setattr__(self, "values", _readonly(values))

    @property
    def is_zero(self) -> bool:  # type: ignore[override]
        return not np.any(self.values)


@dataclass(frozen=True, eq=False)
class PiecewiseWrench(_TimedRows):
    """Piecewise-constant schedule.

    Value ``k`` holds on ``[times[k], times[k+1])``, the last value until the
    end of the run, and the wrench is zero before ``times[0]``.
    """

    @property
    def breakpoints(self) -> tuple[float, ...]:  # type: ignore[override]
        return tuple(self.times.tolist())

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        return self.values[k] if k >= 0 else np.zeros(3)


@dataclass(frozen=True, eq=False)
class SineWrench(Wrench):
    """Per-component sine ``tau_j(t) = offset_j + amplitude_j sin(omega_j t + phase_j)``.

    ``omega`` in rad/s, ``phase`` in rad, ``offset`` and ``amplitude`` in
    N, N, N m.
    """

    offset: np.ndarray
    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray

    def __post_init__(self) -> None:
        for name, unit in (
            ("offset", "[N, N, N m]"),
            ("amplitude", "[N, N, N m]"),
            ("omega", "in rad/s"),
            ("phase", "in rad"),
        ):
            value = finite_vector(name, getattr(self, name), 3, unit)
            object.__setattr__(self, name, _readonly(value))

    @property
    def is_zero(self) -> bool:  # type: ignore[override]
        return not np.any(self.offset) and not np.any(self.amplitude)

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        return self.offset + self.amplitude * np.sin(self.omega * t + self.phase)


@dataclass(frozen=True, eq=False)
class TableWrench(_TimedRows):
    """Wrench interpolated linearly in time from a table.

    Outside the table's time range the first or last row is held.
    """

    minimum_rows: ClassVar[int] = 2

    @classmethod
    def from_csv(cls, path: str | Path) -> TableWrench:
        """Read a CSV file with the header ``t,Fx,Fy,Mz`` (s, N, N, N m).

        Raises
        ------
        ConfigError
            If the file is missing, its header differs or a cell is not a
            number; the message names the file, the row and the column.
        """
        path = Path(path)
        if not path.is_file():
            raise ConfigError("file", str(path), "an existing CSV file with columns t,Fx,Fy,Mz")
        with path.open(newline="") as handle:
            rows = [row for row in csv.reader(handle) if row and any(cell.strip() for cell in row)]
        header = tuple(cell.strip() for cell in rows[0]) if rows else ()
        if header != TABLE_COLUMNS:
            raise ConfigError(
                "file", f"{path} with header {','.join(header)!r}", "the header t,Fx,Fy,Mz"
            )
        data = np.empty((len(rows) - 1, 4))
        for i, row in enumerate(rows[1:]):
            for j, cell in enumerate(row[:4] if len(row) == 4 else [None] * 4):
                try:
                    data[i, j] = float(cell)
                except (TypeError, ValueError):
                    raise ConfigError(
                        "file",
                        f"{path}, data row {i + 1}: {','.join(row)!r}",
                        "four numbers per row (t s, Fx N, Fy N, Mz N m)",
                    ) from None
        try:
            return cls(data[:, 0], data[:, 1:])
        except ConfigError as error:
            columns = "column t" if error.path == "times" else "columns Fx,Fy,Mz"
            raise ConfigError("file", f"{path}, {columns}", error.expected) from None

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        return np.array([np.interp(t, self.times, self.values[:, j]) for j in range(3)])


@dataclass(frozen=True, eq=False)
class CallableWrench(Wrench):
    """A user's law ``tau(t, eta, zeta)``; its result is checked at every call."""

    function: WrenchFunction

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        tau = np.asarray(self.function(t, eta, zeta), dtype=float)
        if tau.shape != (3,):
            raise ConfigError(
                "wrench",
                f"a callable returning shape {tau.shape} at t={t}",
                "a callable tau(t, eta, zeta) returning 3 numbers [F_x, F_y, M_z]",
            )
        return tau


def as_wrench(value: Wrench | WrenchFunction | ArrayLike | None) -> Wrench:
    """Turn ``None`` (no input), three numbers or a callable into a :class:`Wrench`."""
    if isinstance(value, Wrench):
        return value
    if value is None:
        return ConstantWrench(np.zeros(3))
    if callable(value):
        return CallableWrench(value)
    return ConstantWrench(value)
