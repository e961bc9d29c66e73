"""Applied wrenches ``tau(t, eta, zeta) = [F_x, F_y, M_z]`` at B, body axes (N, N, N m).

Every input is a callable with the signature ``tau(t, eta, zeta)`` returning
an array of shape ``(3,)``; the integrators evaluate it at their own stage
times. :func:`as_wrench` turns what a user passes (nothing, three numbers, a
callable) into one.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from wmrsim._jit import jitable
from wmrsim.errors import ConfigError
from wmrsim.validation import finite_vector, strictly_increasing_times

WrenchFunction = Callable[[float, np.ndarray, np.ndarray], ArrayLike]

#: Column names of a wrench table file.
TABLE_COLUMNS = ("t", "Fx", "Fy", "Mz")

#: Kinds of input a compiled kernel evaluates with :func:`wrench_at`.
CONSTANT, PIECEWISE, SINE, TABLE = 0, 1, 2, 3
#: ``(kind, times, values)``: the data :func:`wrench_at` reads.
KernelForm = tuple[int, np.ndarray, np.ndarray]
_NO_TIMES = np.zeros(1)
_NO_TIMES.setflags(write=False)


@jitable
def wrench_at(kind, times, values, t):
    """``(F_x, F_y, M_z)`` of a built-in input at time ``t`` (s).

    One definition of each input's meaning, used by the Python classes below
    and compiled into the kernels of :mod:`wmrsim.kernels`:

    - ``CONSTANT``: ``values[0]``.
    - ``PIECEWISE``: ``values[k]`` on ``[times[k], times[k+1])``, the last
      value to the end, zero before ``times[0]``.
    - ``SINE``: rows offset, amplitude, omega, phase;
      ``offset_j + amplitude_j sin(omega_j t + phase_j)``.
    - ``TABLE``: linear interpolation of the rows over ``times``, holding the
      first and last row outside them.
    """
    if kind == CONSTANT:
        return values[0, 0], values[0, 1], values[0, 2]
    if kind == PIECEWISE:
        k = np.searchsorted(times, t, side="right") - 1
        if k < 0:
            return 0.0, 0.0, 0.0
        return values[k, 0], values[k, 1], values[k, 2]
    if kind == SINE:
        return (
            values[0, 0] + values[1, 0] * math.sin(values[2, 0] * t + values[3, 0]),
            values[0, 1] + values[1, 1] * math.sin(values[2, 1] * t + values[3, 1]),
            values[0, 2] + values[1, 2] * math.sin(values[2, 2] * t + values[3, 2]),
        )
    return (
        np.interp(t, times, values[:, 0]),
        np.interp(t, times, values[:, 1]),
        np.interp(t, times, values[:, 2]),
    )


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

    def kernel_form(self) -> KernelForm | None:
        """The ``(kind, times, values)`` of :func:`wrench_at`, or None if not built in."""
        return None

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        form = self.kernel_form()
        if form is None:
            raise NotImplementedError
        return np.array(wrench_at(form[0], form[1], form[2], t))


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

    def kernel_form(self) -> KernelForm:
        return CONSTANT, _NO_TIMES, self.value[None, :]

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        return self.value  # wrench_at(CONSTANT, ...) without the per-call cost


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

    def kernel_form(self) -> KernelForm:
        return PIECEWISE, self.times, self.values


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

    def kernel_form(self) -> KernelForm:
        return SINE, _NO_TIMES, self._rows

    @cached_property
    def _rows(self) -> np.ndarray:
        return _readonly(np.stack([self.offset, self.amplitude, self.omega, self.phase]))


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

    def kernel_form(self) -> KernelForm:
        return TABLE, self.times, self.values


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


def values_at(kind: int, times: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """:func:`wrench_at` for any number of channels (e.g. one torque per wheel), as an array.

    The same four meanings (``CONSTANT``, ``PIECEWISE``, ``SINE``, ``TABLE``)
    on ``values`` of shape ``(rows, channels)``; the tests hold the two equal.
    """
    if kind == CONSTANT:
        return values[0]
    if kind == PIECEWISE:
        k = int(np.searchsorted(times, t, side="right")) - 1
        return values[k] if k >= 0 else np.zeros(values.shape[1])
    if kind == SINE:
        return values[0] + values[1] * np.sin(values[2] * t + values[3])
    return np.array([np.interp(t, times, values[:, j]) for j in range(values.shape[1])])


@dataclass(frozen=True, eq=False)
class Schedule:
    """A schedule of ``width`` channels (wheel torques, N m): ``(t, eta, zeta) -> (width,)``.

    ``kind`` and the ``values`` rows as in :func:`values_at`; built by
    :func:`schedule_from` from the scenario forms.
    """

    kind: int
    times: np.ndarray
    values: np.ndarray

    @property
    def width(self) -> int:
        return int(self.values.shape[1])

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return tuple(self.times.tolist()) if self.kind == PIECEWISE else ()

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        return values_at(self.kind, self.times, self.values, t)


def schedule_from(spec: Any, width: int, base: Path, what: str) -> Schedule:
    """A :class:`Schedule` from a constant list or a piecewise/sine/table mapping.

    ``spec`` is a list of ``width`` numbers, or an object with ``type`` and the
    keys of the wrench inputs (``times``/``values``; ``offset``, ``amplitude``,
    ``omega``, ``phase``; ``file`` with columns ``t`` and one per channel).
    """
    kind = getattr(spec, "type", "constant")
    unit = f"{width} values ({what})"
    if kind == "constant":
        return Schedule(CONSTANT, _NO_TIMES, _readonly(finite_vector("", spec, width, unit)[None]))
    if kind == "piecewise":
        times = strictly_increasing_times("times", spec.times, minimum=1)
        rows = np.asarray(spec.values, dtype=float)
        if rows.shape != (times.size, width) or not np.all(np.isfinite(rows)):
            raise ConfigError("values", spec.values, f"{times.size} rows of {unit}")
        return Schedule(PIECEWISE, _readonly(times), _readonly(rows))
    if kind == "sine":
        rows = [finite_vector(name, getattr(spec, name), width, unit)
                for name in ("offset", "amplitude", "omega", "phase")]
        return Schedule(SINE, _NO_TIMES, _readonly(np.stack(rows)))
    path = Path(spec.file)
    path = path if path.is_absolute() else base / path
    if not path.is_file():
        raise ConfigError("file", str(path), f"an existing CSV file with columns t and {unit}")
    try:
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as error:
        raise ConfigError("file", str(path), f"numbers only below the header ({error})") from None
    if table.shape[1] != width + 1:
        raise ConfigError("file", f"{path} with {table.shape[1]} columns",
                          f"{width + 1} columns: t and {unit}")
    times = strictly_increasing_times("t", table[:, 0], minimum=2)
    return Schedule(TABLE, _readonly(times), _readonly(table[:, 1:]))
