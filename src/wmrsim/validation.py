"""Checks at the library's boundary, each raising a :class:`ConfigError`.

These are the only places where user numbers are judged, and each mistake has
one wording: the array checks (:func:`positive_numbers`, ...) report their
first bad element through the scalar check, so a batch of robots and a single
robot are refused in the same words. The physics modules trust what passed
through here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, Text, quote


def ndim(value: Any) -> int:
    """``np.ndim(value)``, or -1 for what NumPy cannot make an array of (a ragged list)."""
    try:
        return int(np.ndim(value))
    except (ValueError, TypeError):
        return -1


def finite_number(path: str, value: Any, expected: str = "a finite number") -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number (text such as
    ``"0.6"`` and booleans are refused: they are numbers only by accident)."""
    if isinstance(value, bool | str | bytes) or ndim(value) != 0:
        raise ConfigError(path, value, expected)
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(path, value, expected) from None
    if not math.isfinite(number):
        raise ConfigError(path, value, expected)
    return number


def positive_number(path: str, value: Any, unit: str) -> float:
    """Return ``value`` as a float, or raise unless it is finite and > 0."""
    expected = f"a positive finite number ({unit})"
    number = finite_number(path, value, expected)
    if number <= 0.0:
        raise ConfigError(path, value, expected)
    return number


def nonnegative_number(path: str, value: Any, unit: str) -> float:
    """Return ``value`` as a float, or raise unless it is finite and >= 0."""
    expected = f"a finite number >= 0 ({unit})"
    number = finite_number(path, value, expected)
    if number < 0.0:
        raise ConfigError(path, value, expected)
    return number


def number_in(path: str, value: Any, low: float, high: float, unit: str) -> float:
    """Return ``value`` as a float within ``[low, high]`` (in ``unit``), else raise saying the
    range: the bound every numeric option and key gets before it is used, so that no value
    at the edge of floating point (1e308, 1e-300) reaches a computation that overflows."""
    expected = f"a number from {low:g} to {high:g} ({unit})"
    number = finite_number(path, value, expected)
    if not low <= number <= high:
        raise ConfigError(path, value, expected)
    return number


def whole_number(path: str, value: Any, low: int, high: int, what: str = "") -> int:
    """Return ``value`` as an int within ``[low, high]`` (a count of ``what``, if given), else
    raise (a boolean and a float such as 2.5 included)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer) \
            or not low <= value <= high:
        of = f" of {what}" if what else ""
        raise ConfigError(path, value, f"a whole number{of} from {low:,} to {high:,}")
    return int(value)


def _first_bad(path: str, array: np.ndarray, good: np.ndarray) -> tuple[str, float] | None:
    """The key path and value of the first element where ``good`` is False, else None."""
    if good.all():
        return None
    index = np.unravel_index(int(np.argmin(good)), array.shape)
    return f"{path}[{', '.join(str(int(i)) for i in index)}]", array[index].item()


def _numbers(path: str, values: Any) -> np.ndarray:
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(path, values, "an array of finite numbers") from None


def positive_numbers(path: str, values: Any, unit: str) -> np.ndarray:
    """Every element finite and > 0; the first that is not is refused as :func:`positive_number`."""
    array = _numbers(path, values)
    bad = _first_bad(path, array, np.isfinite(array) & (array > 0))
    if bad is not None:
        positive_number(*bad, unit)
    return array


def nonnegative_numbers(path: str, values: Any, unit: str) -> np.ndarray:
    """Every element finite and >= 0; the first that is not is refused as
    :func:`nonnegative_number`."""
    array = _numbers(path, values)
    bad = _first_bad(path, array, np.isfinite(array) & (array >= 0))
    if bad is not None:
        nonnegative_number(*bad, unit)
    return array


def finite_numbers(path: str, values: Any, what: str) -> np.ndarray:
    """Every element finite; the first that is not is refused as :func:`finite_number`."""
    array = _numbers(path, values)
    bad = _first_bad(path, array, np.isfinite(array))
    if bad is not None:
        finite_number(*bad, f"a finite number ({what})")
    return array


def finite_vector(path: str, value: Any, length: int, what: str) -> np.ndarray:
    """Return ``value`` as a float array of shape ``(length,)``.

    Raises
    ------
    ConfigError
        If the value is not a sequence of ``length`` finite numbers.
    """
    expected = f"{length} finite numbers {what}"
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(path, value, expected) from None
    if array.ndim == 1 and array.shape[0] != length:
        raise ConfigError(path, plain(value), f"{expected}, not {array.shape[0]}")
    if array.shape != (length,) or not np.all(np.isfinite(array)):
        raise ConfigError(path, plain(value), expected)
    return array


def floats(path: str, value: Any, what: str) -> np.ndarray:
    """``value`` as a float array of any shape (a number, or an array of them); else an error."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(path, value, what) from None


def three_vectors(path: str, value: Any, what: str) -> np.ndarray:
    """``value`` as one 3-vector (3,) or a stack of them (N, 3), floats; else an error naming it.

    Light enough for the physics functions' every call: one conversion and a
    shape comparison.
    """
    array = floats(path, value, f"3 numbers or an (N, 3) array: {what}")
    if array.shape[-1:] != (3,) or array.ndim > 2:
        raise ConfigError(path, Text(f"an array of shape {array.shape}"),
                          f"shape (3,) or (N, 3): {what}")
    return array


def flag(path: str, value: Any) -> bool:
    """``True`` or ``False`` (NumPy's too); not ``"no"``, ``1`` or None, which would read wrong."""
    if not isinstance(value, bool | np.bool_):
        raise ConfigError(path, value, "True or False")
    return bool(value)


def call_user(path: str, function: Callable[..., Any], t: float, *args: Any,
              expected: str) -> Any:
    """``function(t, *args)``: the user's code, whose exceptions become a ConfigError naming
    ``path``, what it raised and the time ``t`` (s), with its traceback kept as the cause.
    Array arguments are passed as copies: a callable that writes into its state cannot
    change the integrator's."""
    args = tuple(arg.copy() if isinstance(arg, np.ndarray) else arg for arg in args)
    try:
        return function(t, *args)
    except Exception as error:
        raise ConfigError(path, Text(f"a callable that raised {type(error).__name__}: "
                                     f"{quote(str(error))} at t = {t:g} s"), expected) from error


def user_vector(path: str, raw: Any, length: int, t: float, expected: str) -> np.ndarray:
    """What a user's callable returned at ``t`` (s), as ``length`` finite numbers; else an
    error quoting it."""
    try:
        value = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        value = np.empty(0)
    if value.shape != (length,) or not np.all(np.isfinite(value)):
        raise ConfigError(path, Text(f"a callable that returned {quote(raw)} at t = {t:g} s"),
                          expected)
    return value


def plain(value: Any) -> Any:
    """Show small arrays as lists in messages, so they read like the input."""
    return value.tolist() if isinstance(value, np.ndarray) and value.size <= 64 else value


def strictly_increasing_times(path: str, value: Any, minimum: int = 2) -> np.ndarray:
    """Return ``value`` as a 1-D float array of strictly increasing finite times (s)."""
    expected = f"at least {minimum} finite, strictly increasing times in s"
    try:
        times = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(path, value, expected) from None
    if times.ndim != 1 or times.size < minimum or not np.all(np.isfinite(times)):
        raise ConfigError(path, plain(value), expected)
    if np.any(np.diff(times) <= 0):
        raise ConfigError(path, plain(value), expected)
    return times
