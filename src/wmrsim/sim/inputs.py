"""Inputs: built-in schedules and applied wrenches ``tau(t, eta, zeta)``.

A built-in input is a :class:`Schedule` of one or more channels — three for a
wrench ``[F_x, F_y, M_z]`` at B in body axes (N, N, N m), one per wheel for
wheel torques (N m) — of one of four kinds:

- ``CONSTANT``: ``values[0]``;
- ``PIECEWISE``: ``values[k]`` on ``[times[k], times[k+1])``, the last value to
  the end of the run, zero before ``times[0]``;
- ``SINE``: rows offset, amplitude, omega (rad/s), phase (rad):
  ``offset_j + amplitude_j sin(omega_j t + phase_j)``;
- ``TABLE``: linear interpolation over ``times`` (s), the first and last row
  held outside them.

Each kind is evaluated by one pair of functions, :func:`segment` and
:func:`channel_at`, in Python and inside the compiled kernels alike, and each
is validated by one constructor of :class:`Schedule`, whatever the number of
channels. An applied wrench is any callable ``tau(t, eta, zeta)`` returning
three numbers; :func:`as_wrench` turns what a user passes (nothing, three
numbers, a callable) into a :class:`Wrench`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim._jit import jitable
from wmrsim.errors import ConfigError, Text
from wmrsim.validation import (
    call_user,
    finite_vector,
    floats,
    plain,
    strictly_increasing_times,
    user_vector,
)

WrenchFunction = Callable[[float, np.ndarray, np.ndarray], ArrayLike]

#: Kinds of built-in input, evaluated by :func:`segment` and :func:`channel_at`.
CONSTANT, PIECEWISE, SINE, TABLE = 0, 1, 2, 3
#: The kinds by their scenario-file name.
KINDS = {"constant": CONSTANT, "piecewise": PIECEWISE, "sine": SINE, "table": TABLE}
#: Channels of a wrench: table column names and their units.
WRENCH_CHANNELS = ("Fx", "Fy", "Mz")
WRENCH_UNITS = "F_x N, F_y N, M_z N m"
#: Header of a wrench table file.
TABLE_COLUMNS = ("t", *WRENCH_CHANNELS)
#: ``(kind, times, values)``: the data :func:`wrench_at` reads.
KernelForm = tuple[int, np.ndarray, np.ndarray]
#: Motors as the kernels run them: their commands' form, the tuple of
#: :func:`~wmrsim.physics.equations.motor_drive` and their own states as
#: ``(slot in q, name)`` (see ``MotorDrive.kernel_motors``).
KernelMotors = tuple[KernelForm, tuple[float, ...], tuple[tuple[int, str], ...]]
_NO_TIMES = np.zeros(1)
_NO_TIMES.setflags(write=False)


@jitable
def segment(kind, times, t):
    """Row ``k`` and interpolation weight ``w`` of a built-in input at time ``t`` (s).

    ``PIECEWISE``: the row whose interval holds ``t`` (-1 before the first
    time). ``TABLE``: the row at or before ``t`` and the fraction ``w`` of the
    way to the next, clamped to the first and last row. Otherwise ``(0, 0)``.
    """
    if kind == PIECEWISE:
        return np.searchsorted(times, t, side="right") - 1, 0.0
    if kind == TABLE:
        last = times.shape[0] - 1
        if t <= times[0]:
            return 0, 0.0
        if t >= times[last]:
            return last, 0.0
        k = np.searchsorted(times, t, side="right") - 1
        return k, (t - times[k]) / (times[k + 1] - times[k])
    return 0, 0.0


@jitable
def channel_at(kind, values, k, w, t, j):
    """Channel ``j`` of a built-in input at time ``t`` (s).

    ``(k, w)`` is ``segment(kind, times, t)``.
    """
    if kind == PIECEWISE:
        return values[k, j] if k >= 0 else 0.0
    if kind == SINE:
        return values[0, j] + values[1, j] * math.sin(values[2, j] * t + values[3, j])
    if kind == TABLE and w != 0.0:
        return values[k, j] + w * (values[k + 1, j] - values[k, j])
    return values[k, j]


@jitable
def wrench_at(kind, times, values, t):
    """``(F_x, F_y, M_z)`` of a three-channel built-in input at time ``t`` (s), as a tuple."""
    k, w = segment(kind, times, t)
    return (channel_at(kind, values, k, w, t, 0), channel_at(kind, values, k, w, t, 1),
            channel_at(kind, values, k, w, t, 2))


@jitable
def segment_from(kind, times, t, start):
    """:func:`segment` for a time at or after the one whose row was ``start``: the row is
    found by stepping forward from ``start`` instead of a binary search, which is what a
    loop whose times only grow wants (the same ``(k, w)``; ``start = -1`` at first)."""
    last = times.shape[0] - 1
    k = start
    while k < last and times[k + 1] <= t:
        k += 1
    if kind != TABLE:
        return k, 0.0
    if t <= times[0]:
        return 0, 0.0
    if t >= times[last]:
        return last, 0.0
    return k, (t - times[k]) / (times[k + 1] - times[k])


@jitable
def channels_of(kind, values, k, w, t):
    """The first four channels at ``(k, w) = segment(kind, times, t)``, zero past the width."""
    width = values.shape[1]
    return (channel_at(kind, values, k, w, t, 0),
            channel_at(kind, values, k, w, t, 1) if width > 1 else 0.0,
            channel_at(kind, values, k, w, t, 2) if width > 2 else 0.0,
            channel_at(kind, values, k, w, t, 3) if width > 3 else 0.0)


@jitable
def input_at(kind, times, values, t):
    """The first four channels of a built-in input at time ``t`` (s), zero past its width:
    the kernels' common form of a wrench (3 channels) and of motor commands (one per wheel)."""
    k, w = segment(kind, times, t)
    return channels_of(kind, values, k, w, t)


def values_at(kind: int, times: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """Every channel of a built-in input at time ``t`` (s), as an array of shape ``(width,)``."""
    k, w = segment(kind, times, t)
    return np.array([channel_at(kind, values, k, w, t, j) for j in range(values.shape[1])])


#: Largest sine frequency (rad/s) and phase (rad): ``omega t`` stays finite for any run.
MAX_SINE_ARGUMENT = 1e9


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


def channel_rows(path: str, values: Any, rows: int, width: int, what: str) -> np.ndarray:
    """``rows`` rows of ``width`` finite numbers (units ``what``), as a read-only array."""
    expected = f"{rows} rows of {width} finite numbers ({what})"
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(path, values, expected) from None
    if array.shape != (rows, width) or not np.all(np.isfinite(array)):
        raise ConfigError(path, plain(values), expected)
    return _readonly(array)


class Schedule:
    """A built-in input of ``width`` channels: ``(t, eta, zeta) -> (width,)``, ignoring the state.

    Build one with :meth:`constant`, :meth:`piecewise`, :meth:`sine` or
    :meth:`table`, which validate their arguments (one wording for every
    input: a key path relative to the input, the value and the fix).

    Attributes
    ----------
    kind : int
        ``CONSTANT``, ``PIECEWISE``, ``SINE`` or ``TABLE``.
    times : ndarray (K,)
        Switch or sample times, s (unused by constants and sines).
    values : ndarray (rows, width)
        The rows :func:`channel_at` reads.
    """

    __slots__ = ("kind", "times", "values")

    def __init__(self, kind: int, times: np.ndarray, values: np.ndarray) -> None:
        self.kind, self.times, self.values = kind, _readonly(times), _readonly(values)

    @classmethod
    def constant(cls, value: Any, width: int, what: str, path: str = "") -> Schedule:
        """``value``: ``width`` finite numbers."""
        row = finite_vector(path, value, width, f"({what})")
        return cls(CONSTANT, _NO_TIMES, row[None, :])

    @classmethod
    def piecewise(cls, times: Any, values: Any, width: int, what: str) -> Schedule:
        """Value ``k`` on ``[times[k], times[k+1])``; zero before ``times[0]``."""
        times = strictly_increasing_times("times", times, minimum=1)
        return cls(PIECEWISE, times, channel_rows("values", values, times.size, width, what))

    @classmethod
    def sine(cls, offset: Any, amplitude: Any, omega: Any, phase: Any, width: int,
             what: str) -> Schedule:
        """``offset + amplitude sin(omega t + phase)`` per channel (omega rad/s, phase rad)."""
        rows = [finite_vector(name, value, width, f"({unit})") for name, value, unit in (
            ("offset", offset, what), ("amplitude", amplitude, what),
            ("omega", omega, "rad/s"), ("phase", phase, "rad"))]
        for name, row in zip(("omega", "phase"), rows[2:], strict=True):
            if np.any(np.abs(row) > MAX_SINE_ARGUMENT):
                raise ConfigError(name, plain(row), f"{width} numbers within "
                                  f"{MAX_SINE_ARGUMENT:g} ({'rad/s' if name == 'omega' else 'rad'})"
                                  f": omega t + phase must stay finite over the run")
        return cls(SINE, _NO_TIMES, np.stack(rows))

    @classmethod
    def table(cls, times: Any, values: Any, width: int, what: str) -> Schedule:
        """Linear interpolation of ``values`` over ``times``; the end rows held outside."""
        times = strictly_increasing_times("times", times, minimum=2)
        return cls(TABLE, times, channel_rows("values", values, times.size, width, what))

    def __repr__(self) -> str:
        kind = ("constant", "piecewise", "sine", "table")[self.kind]
        return f"<Schedule: {kind}, {self.values.shape[0]} rows of {self.width} channels>"

    @property
    def width(self) -> int:
        """Number of channels."""
        return int(self.values.shape[1])

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times (s) at which the schedule jumps: a piecewise schedule's switch times."""
        return tuple(self.times.tolist()) if self.kind == PIECEWISE else ()

    def bound(self) -> float:
        """The largest magnitude any channel reaches at any time (``|offset| + |amplitude|``
        for a sine; a table's rows, between which it interpolates)."""
        if self.kind == SINE:
            with np.errstate(over="ignore"):  # 1e308 + 1e308 is beyond any bound: inf
                return float(np.max(np.abs(self.values[0]) + np.abs(self.values[1])))
        return float(np.max(np.abs(self.values)))

    @property
    def is_zero(self) -> bool:
        """True when every channel is zero at all times."""
        if self.kind == SINE:
            return not np.any(self.values[:2])
        return not np.any(self.values)

    def sample(self, times: np.ndarray) -> np.ndarray:
        """The channels at each of ``times`` (s, sorted or not), shape ``(len(times), width)``.

        What :meth:`__call__` gives at each time (the same formulas, to
        round-off), evaluated for all of them at once: for the signals of a
        long run, where one call per stored row would cost more than the run.
        """
        t = floats("times", times, "a 1-D array of finite times, s")
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            what = f"an array of shape {t.shape}" if t.ndim != 1 else "a time that is not finite"
            raise ConfigError("times", Text(what), "a 1-D array of finite times, s")
        if self.kind == CONSTANT:
            return np.repeat(self.values[:1], t.size, axis=0)
        if self.kind == SINE:
            offset, amplitude, omega, phase = self.values
            return offset + amplitude * np.sin(np.outer(t, omega) + phase)
        k = np.searchsorted(self.times, t, side="right") - 1
        if self.kind == PIECEWISE:
            return np.where((k >= 0)[:, None], self.values[np.maximum(k, 0)], 0.0)
        k = np.clip(k, 0, self.times.size - 2)  # a table: the row at or before t, clamped
        start, step = self.times[k], self.times[k + 1] - self.times[k]
        w = np.clip((t - start) / step, 0.0, 1.0)[:, None]
        return self.values[k] + w * (self.values[k + 1] - self.values[k])

    def __call__(self, t: float, eta: np.ndarray | None = None,
                 zeta: np.ndarray | None = None) -> np.ndarray:
        if type(t) is not float and np.ndim(t) != 0:  # the common case costs one type check
            raise ConfigError("t", Text(f"an array of shape {np.shape(t)}"),
                              "one time in s (call a schedule once per time)")
        if self.kind == CONSTANT:
            return self.values[0]
        return values_at(self.kind, self.times, self.values, t)


class Wrench:
    """Base of the applied wrenches: a callable ``tau(t, eta, zeta) -> (3,)`` (N, N, N m)."""

    #: True when the wrench is identically zero (no input at all).
    is_zero: bool = False
    #: Times (s) at which the wrench jumps; integration steps are aligned to them.
    breakpoints: tuple[float, ...] = ()

    def kernel_form(self) -> KernelForm | None:
        """The ``(kind, times, values)`` of :func:`wrench_at`, or None if not built in."""
        return None

    def kernel_tyres(self) -> tuple[float, ...] | None:
        """Tyre friction the kernels add to :meth:`kernel_form`
        (:func:`wmrsim.physics.equations.tyre_wrench`'s tuple), or None."""
        return None

    def kernel_motors(self) -> KernelMotors | None:
        """Motors the kernels run instead of :meth:`kernel_form` (:data:`KernelMotors`: their
        commands as a built-in schedule, :func:`wmrsim.physics.equations.motor_drive`'s
        tuple and their own states), or None."""
        return None

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class ScheduledWrench(Wrench):
    """A wrench given by a three-channel :class:`Schedule`: the built-in inputs.

    Subclasses name the four kinds; :meth:`of` picks the right one for a schedule.
    """

    schedule: Schedule

    def __init__(self, schedule: Schedule) -> None:
        if not isinstance(schedule, Schedule) or schedule.width != 3:
            raise ConfigError("schedule", type(schedule).__name__,
                              "a Schedule of 3 channels (F_x N, F_y N, M_z N m)")
        self.schedule = schedule

    @staticmethod
    def of(schedule: Schedule) -> ScheduledWrench:
        """The built-in wrench of ``schedule``'s kind (a :class:`ConstantWrench`, ...)."""
        kind = {CONSTANT: ConstantWrench, PIECEWISE: PiecewiseWrench, SINE: SineWrench,
                TABLE: TableWrench}[schedule.kind]
        wrench = object.__new__(kind)
        ScheduledWrench.__init__(wrench, schedule)
        return wrench

    @property
    def is_zero(self) -> bool:  # type: ignore[override]
        return self.schedule.is_zero

    @property
    def breakpoints(self) -> tuple[float, ...]:  # type: ignore[override]
        return self.schedule.breakpoints

    @property
    def times(self) -> np.ndarray:
        """The schedule's switch or sample times, s."""
        return self.schedule.times

    @property
    def values(self) -> np.ndarray:
        """The schedule's rows (N, N, N m), as :func:`channel_at` reads them."""
        return self.schedule.values

    def kernel_form(self) -> KernelForm:
        return self.schedule.kind, self.schedule.times, self.schedule.values

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        return self.schedule(t)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(times={self.schedule.times.tolist()}, " \
               f"values={self.schedule.values.tolist()})"


class ConstantWrench(ScheduledWrench):
    """A constant wrench ``tau = value`` (N, N, N m)."""

    def __init__(self, value: ArrayLike) -> None:
        super().__init__(Schedule.constant(value, 3, WRENCH_UNITS, path="wrench"))

    @property
    def value(self) -> np.ndarray:
        return self.schedule.values[0]

    def __repr__(self) -> str:
        return f"ConstantWrench({self.value.tolist()})"


class PiecewiseWrench(ScheduledWrench):
    """Piecewise-constant schedule.

    Value ``k`` (N, N, N m) holds on ``[times[k], times[k+1])`` (s), the last
    value until the end of the run, and the wrench is zero before ``times[0]``.
    """

    def __init__(self, times: ArrayLike, values: ArrayLike) -> None:
        super().__init__(Schedule.piecewise(times, values, 3, WRENCH_UNITS))


class SineWrench(ScheduledWrench):
    """Per-component sine ``tau_j(t) = offset_j + amplitude_j sin(omega_j t + phase_j)``.

    ``omega`` in rad/s, ``phase`` in rad, ``offset`` and ``amplitude`` in
    N, N, N m.
    """

    def __init__(self, offset: ArrayLike, amplitude: ArrayLike, omega: ArrayLike,
                 phase: ArrayLike) -> None:
        super().__init__(Schedule.sine(offset, amplitude, omega, phase, 3, WRENCH_UNITS))

    offset = property(lambda self: self.schedule.values[0])
    amplitude = property(lambda self: self.schedule.values[1])
    omega = property(lambda self: self.schedule.values[2])
    phase = property(lambda self: self.schedule.values[3])


class TableWrench(ScheduledWrench):
    """Wrench interpolated linearly in time from a table (s; N, N, N m).

    Outside the table's time range the first or last row is held.
    """

    def __init__(self, times: ArrayLike, values: ArrayLike) -> None:
        super().__init__(Schedule.table(times, values, 3, WRENCH_UNITS))

    @classmethod
    def from_csv(cls, path: str | Path) -> TableWrench:
        """Read a CSV file with the header ``t,Fx,Fy,Mz`` (s, N, N, N m).

        Reads with :func:`wmrsim.io.formats.read_input_table`, the reader of every
        input table.

        Raises
        ------
        ConfigError
            If the file is missing, its header differs or a cell is not a
            number; the message names the file, the row and the column.
        """
        from wmrsim.io.formats import read_input_table  # convenience: the reader lives in io

        return cls.of(read_input_table(path, WRENCH_CHANNELS, WRENCH_UNITS))


class CallableWrench(Wrench):
    """A user's law ``tau(t, eta, zeta)``; its result is checked at every call."""

    def __init__(self, function: WrenchFunction) -> None:
        self.function = function

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        expected = "a callable tau(t, eta, zeta) returning 3 finite numbers [F_x N, F_y N, M_z N m]"
        raw = call_user("wrench", self.function, t, eta, zeta, expected=expected)
        return user_vector("wrench", raw, 3, t, expected)


def as_wrench(value: Wrench | WrenchFunction | ArrayLike | None) -> Wrench:
    """Turn ``None`` (no input), three numbers or a callable into a :class:`Wrench`."""
    if isinstance(value, Wrench):
        return value
    if value is None:
        return ConstantWrench(np.zeros(3))
    if callable(value):
        return CallableWrench(value)
    return ConstantWrench(value)
