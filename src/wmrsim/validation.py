"""Checks at the library's boundary, each raising a :class:`ConfigError`.

These are the only places where user numbers are judged; the physics modules
trust what passed through here.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError


def finite_number(path: str, value: Any, expected: str = "a finite number") -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    if isinstance(value, bool):
        raise ConfigError(path, value, expected)
    try:
        number = float(value)
    except (TypeError, ValueError):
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
    if array.shape != (length,) or not np.all(np.isfinite(array)):
        raise ConfigError(path, _plain(value), expected)
    return array


def _plain(value: Any) -> Any:
    """Show arrays as lists in messages, so they read like the input."""
    return value.tolist() if isinstance(value, np.ndarray) else value


def strictly_increasing_times(path: str, value: Any, minimum: int = 2) -> np.ndarray:
    """Return ``value`` as a 1-D float array of strictly increasing finite times (s)."""
    expected = f"at least {minimum} finite, strictly increasing times in s"
    try:
        times = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(path, value, expected) from None
    if times.ndim != 1 or times.size < minimum or not np.all(np.isfinite(times)):
        raise ConfigError(path, _plain(value), expected)
    if np.any(np.diff(times) <= 0):
        raise ConfigError(path, _plain(value), expected)
    return times
