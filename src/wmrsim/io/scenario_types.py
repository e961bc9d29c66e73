"""Value types of the scenario schema: numbers, SI angles with optional degrees, vectors, gains.

Shared by :mod:`wmrsim.io.scenario` and :mod:`wmrsim.io.scenario_blocks` so
every block of a scenario file accepts the same spellings (``1e-3``,
``45 deg``, ``10 deg/s``) and refuses the same mistakes (booleans as numbers,
vectors of the wrong length) in the words of the Python API
(``3 finite numbers [x m, y m, psi rad], not 2``). A value that may take
several forms (a number or a vector, a gain) is checked by one validator with
one message, so a mistake is reported once, under its own key.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any

from pydantic import BeforeValidator, Field

_NUMBER = r"[-+]?(?:\d[\d_]*\.?[\d_]*|\.\d[\d_]*)(?:[eE][-+]?\d+)?"
_ANGLE = re.compile(rf"^\s*({_NUMBER})\s*(deg|rad)?\s*$")
_RATE = re.compile(rf"^\s*({_NUMBER})\s*(deg/s|rad/s)?\s*$")


def plain_number(value: Any) -> float:
    """A finite real number: an int or a float, or a string that is one (``"1e-3"``).

    Not a boolean, and not ``.nan`` or ``.inf`` (no key of a scenario means
    "unbounded" by infinity, and a NaN would reach the numbers).
    """
    if isinstance(value, bool):
        raise ValueError("expected a number, not a boolean")
    number = None
    if isinstance(value, int | float):
        try:
            number = float(value)
        except OverflowError:  # an integer beyond the largest float
            pass
    elif isinstance(value, str):
        try:
            number = float(value.strip().replace("_", ""))
        except ValueError:
            pass
    if number is None:
        raise ValueError("expected a number")
    if not math.isfinite(number):
        raise ValueError("expected a finite number")
    return number


def with_unit(pattern: re.Pattern[str], example: str) -> Any:
    """A number in SI units, or a string with a unit such as ``"45 deg"`` (degrees converted)."""

    def parse(value: Any) -> float:
        if isinstance(value, str):
            match = pattern.match(value)
            if match is None:
                raise ValueError(f"expected a number in SI units or a string like {example!r}")
            number = plain_number(match.group(1))
            return math.radians(number) if (match.group(2) or "").startswith("deg") else number
        return plain_number(value)

    return parse


def length(count: int, what: str) -> Any:
    """Check a list's length before its items, in the library's words (the items follow)."""

    def check(value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) != count:
            raise ValueError(f"expected {count} finite numbers {what}, not {len(value)}")
        if not isinstance(value, list | tuple):
            raise ValueError(f"expected {count} finite numbers {what}")
        return value

    return check


def number_or_numbers(count: int, what: str) -> Any:
    """One number (the same for every component) or a list of ``count`` numbers."""
    expected = f"expected a number or {count} finite numbers {what}"

    def check(value: Any) -> float | list[float]:
        try:
            if isinstance(value, list | tuple):
                if len(value) != count:
                    raise ValueError
                return [plain_number(item) for item in value]
            return plain_number(value)
        except ValueError:
            raise ValueError(expected) from None

    return check


def number_or_list(what: str) -> Any:
    """One number (the same for every item) or a list of numbers, its length checked later
    (by whoever knows how many: a layout's wheel count)."""
    expected = f"expected a number or a list of finite numbers ({what})"

    def check(value: Any) -> float | list[float]:
        try:
            if isinstance(value, list | tuple):
                return [plain_number(item) for item in value]
            return plain_number(value)
        except ValueError:
            raise ValueError(expected) from None

    return check


def gain(value: Any) -> float | list[float] | list[list[float]]:
    """A gain: one number, a diagonal of 3, or a 3 x 3 matrix (its rows)."""
    try:
        if isinstance(value, list | tuple) and value and all(
                isinstance(row, list | tuple) for row in value):
            if len(value) != 3 or any(len(row) != 3 for row in value):
                raise ValueError
            return [[plain_number(item) for item in row] for row in value]
        return number_or_numbers(3, "")(value)
    except ValueError:
        raise ValueError("expected a number, 3 numbers (a diagonal) or a 3x3 matrix "
                         "of numbers") from None


Number = Annotated[float, BeforeValidator(plain_number)]
#: A list's items are checked up to the first bad one (pydantic's fail_fast).
STOP_AT_FIRST = Field(fail_fast=True)
#: A list of numbers of any length (times, constant inputs); checking stops at the first bad
#: item (STOP_AT_FIRST), so a list of 50 000 bad values is one error, not 50 000.
Numbers = Annotated[list[Number], STOP_AT_FIRST]
#: Rows of numbers (a piecewise input's values), checked up to the first bad one.
Rows = Annotated[list[Numbers], STOP_AT_FIRST]
#: An angle in rad; also accepts strings such as ``"45 deg"`` or ``"0.5 rad"``.
Angle = Annotated[float, BeforeValidator(with_unit(_ANGLE, "45 deg"))]
#: An angular rate in rad/s; also accepts ``"10 deg/s"`` or ``"0.2 rad/s"``.
AngularRate = Annotated[float, BeforeValidator(with_unit(_RATE, "10 deg/s"))]
#: Lists of angles (rad) and angular rates (rad/s), units allowed, checked up to the first bad one.
Angles = Annotated[list[Angle], STOP_AT_FIRST]
AngularRates = Annotated[list[AngularRate], STOP_AT_FIRST]
#: A position in the plane, m.
Pair = Annotated[list[Number], BeforeValidator(length(2, "[x m, y m]"))]
#: The centre-of-mass offset, m (the words of :class:`~wmrsim.physics.robot.Robot`).
Com = Annotated[list[Number], BeforeValidator(length(2, "(x_bc, y_bc) in m"))]
#: Points in the plane ([x m, y m] each), checked up to the first bad one.
Points = Annotated[list[Pair], STOP_AT_FIRST]
Footprint = Annotated[list[Number], BeforeValidator(length(2, "(length, width) in m"))]
Pose = Annotated[tuple[Number, Number, Angle], BeforeValidator(length(3, "[x m, y m, psi rad]"))]
Velocity = Annotated[tuple[Number, Number, AngularRate],
                     BeforeValidator(length(3, "[u m/s, v m/s, r rad/s]"))]
#: Viscous friction: one coefficient or ``[b_u, b_v, b_r]``.
Viscous = Annotated[Any, BeforeValidator(number_or_numbers(
    3, "[b_u, b_v, b_r] (N s/m, N s/m, N m s/rad)"))]
#: Standard deviations of three measured components (SI units), one for all three or three.
Noise = Annotated[Any, BeforeValidator(number_or_numbers(3, "standard deviations of the "
                                                         "three components (SI units)"))]
#: Coulomb friction levels: one for every component or ``[c_u N, c_v N, c_r N m]``.
Coulomb = Annotated[Any, BeforeValidator(number_or_numbers(3, "[c_u, c_v, c_r] (N, N, N m)"))]
Gain = Annotated[Any, BeforeValidator(gain)]
#: Saturation limits: one for every component or ``[F_x N, F_y N, M_z N m]``.
PerWheel = Annotated[Any, BeforeValidator(number_or_list("one for every wheel or one per wheel"))]
Limits = Annotated[Any, BeforeValidator(
    lambda value: None if value is None else number_or_numbers(
        3, "[F_x N, F_y N, M_z N m] (or null for none)")(value))]
