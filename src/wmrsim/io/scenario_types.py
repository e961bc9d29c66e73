"""Value types of the scenario schema: numbers, SI angles with optional degrees, vectors.

Shared by :mod:`wmrsim.io.scenario` and :mod:`wmrsim.io.scenario_blocks` so every block of a
scenario file accepts the same spellings (``45 deg``, ``10 deg/s``) and
refuses the same mistakes (booleans as numbers, vectors of the wrong length).
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any

from pydantic import BeforeValidator, Field

_ANGLE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(deg|rad)\s*$")
_RATE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(deg/s|rad/s)\s*$")


def plain_number(value: Any) -> Any:
    """Refuse booleans, which YAML would otherwise turn into 0 and 1."""
    if isinstance(value, bool):
        raise ValueError("expected a number, not a boolean")
    return value


def with_unit(pattern: re.Pattern[str], example: str) -> Any:
    def parse(value: Any) -> Any:
        if isinstance(value, str):
            match = pattern.match(value)
            if match is None:
                raise ValueError(f"expected a number in SI units or a string like {example!r}")
            number, unit = float(match.group(1)), match.group(2)
            return math.radians(number) if unit.startswith("deg") else number
        return plain_number(value)

    return parse


def length(count: int, what: str) -> Any:
    """Check a sequence's length before its items, so the message names the whole vector."""

    def check(value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) != count:
            raise ValueError(f"expected {count} values {what}, not {len(value)}")
        return value

    return check


def viscous(value: Any) -> Any:
    if isinstance(value, list | tuple):
        return length(3, "[b_u, b_v, b_r] (N s/m, N s/m, N m s/rad)")(value)
    return plain_number(value)


Number = Annotated[float, BeforeValidator(plain_number)]
#: An angle in rad; also accepts strings such as ``"45 deg"`` or ``"0.5 rad"``.
Angle = Annotated[float, BeforeValidator(with_unit(_ANGLE, "45 deg"))]
#: An angular rate in rad/s; also accepts ``"10 deg/s"`` or ``"0.2 rad/s"``.
AngularRate = Annotated[float, BeforeValidator(with_unit(_RATE, "10 deg/s"))]
Vec2 = Annotated[list[Number], Field(min_length=2, max_length=2)]
Vec3 = Annotated[list[Number], Field(min_length=3, max_length=3)]
Pose = Annotated[tuple[Number, Number, Angle], BeforeValidator(length(3, "[x m, y m, psi rad]"))]
Velocity = Annotated[
    tuple[Number, Number, AngularRate], BeforeValidator(length(3, "[u m/s, v m/s, r rad/s]"))
]
Viscous = Annotated[float | list[float], BeforeValidator(viscous)]
