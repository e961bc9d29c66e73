"""Errors and warnings raised by wmrsim.

Every error is a :class:`ValueError` subclass whose message names the field
(or key path), the value received and what would be accepted instead, so a
user can fix the input without reading a traceback.
"""

from __future__ import annotations

import reprlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from wmrsim.sim.trajectory import Trajectory

#: Most characters of an offending value quoted in a message.
MAX_QUOTE = 200
#: Most errors one ConfigErrors lists; the rest are counted.
MAX_LISTED = 20

_QUOTE = reprlib.Repr()
_QUOTE.maxstring = _QUOTE.maxother = MAX_QUOTE
_QUOTE.maxlist = _QUOTE.maxtuple = _QUOTE.maxdict = _QUOTE.maxset = 8
_QUOTE.maxlevel = 4


class Text(str):
    """A value described in words: quoted in a message as it is, without repr's quotes."""

    def __repr__(self) -> str:
        return str(self)


#: The value of a key or block that is not there.
MISSING = Text("nothing")


def quote(value: Any) -> str:
    """``repr(value)`` bounded in work and in length (at most about :data:`MAX_QUOTE` characters).

    Huge or deeply nested values (a YAML alias bomb, a million-element array)
    are abbreviated with ``...``, so no message ever grows with its input.
    """
    text = _QUOTE.repr(value)
    return text if len(text) <= MAX_QUOTE else text[: MAX_QUOTE - 3] + "..."


def short_path(path: str) -> str:
    """A key path as a message shows it: at most about :data:`MAX_QUOTE` characters (a key of
    a million characters is abbreviated in the middle), control characters escaped (``\\n``)
    so a key cannot forge lines of the message or move the terminal's cursor."""
    path = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(path))
    if len(path) <= MAX_QUOTE:
        return path
    half = MAX_QUOTE // 2 - 2
    return f"{path[:half]}...{path[-half:]}"


class WmrsimWarning(UserWarning):
    """A run that completed but whose numbers deserve a second look."""


class ConfigError(ValueError):
    """Invalid input: a parameter, a scenario key or an option.

    Parameters
    ----------
    path : str
        The field or key path at fault, e.g. ``"robot.mass"`` or ``"dt"``.
    value : object
        The value that was received.
    expected : str
        What would be accepted, phrased as a fix ("a positive number of kg").
    """

    def __init__(self, path: str, value: Any, expected: str) -> None:
        self.path = path
        self.value = value
        self.expected = expected
        shown = short_path(path)
        if value is MISSING:
            super().__init__(f"{shown}: missing; expected {expected}")
        else:
            super().__init__(f"{shown}: got {quote(value)}; expected {expected}")

    def __reduce__(self) -> tuple[Any, ...]:  # picklable: errors cross process boundaries
        return type(self), (self.path, self.value, self.expected)

    def under(self, prefix: str) -> ConfigError:
        """Return the same error with its path placed under ``prefix``."""
        if not self.path:
            path = prefix
        elif self.path.startswith("["):
            path = f"{prefix}{self.path}"
        else:
            path = f"{prefix}.{self.path}"
        return ConfigError(path, self.value, self.expected)


class ConfigErrors(ConfigError):
    """Several configuration errors found in one pass over a scenario."""

    def __init__(self, errors: list[ConfigError]) -> None:
        self.errors = list(errors)
        first = self.errors[0]
        lines = [str(e) for e in self.errors[:MAX_LISTED]]
        if len(self.errors) > MAX_LISTED:
            lines.append(f"... and {len(self.errors) - MAX_LISTED} more errors")
        ValueError.__init__(self, "\n".join(lines))
        self.path, self.value, self.expected = first.path, first.value, first.expected

    def __reduce__(self) -> tuple[Any, ...]:
        return type(self), (self.errors,)

    def under(self, prefix: str) -> ConfigErrors:
        return ConfigErrors([e.under(prefix) for e in self.errors])


class SimulationError(ValueError):
    """A run that could not be completed (diverged or the solver failed).

    Attributes
    ----------
    time : float
        Simulation time (s) at which the run went bad.
    step : int
        Index of the integration step that went bad.
    component : str or None
        State component that became non-finite or huge, e.g. ``"zeta[2] (r)"``.
    trajectory : Trajectory or None
        The run up to the last good step.
    """

    def __init__(
        self,
        message: str,
        *,
        time: float,
        step: int,
        component: str | None = None,
        trajectory: Trajectory | None = None,
    ) -> None:
        super().__init__(message)
        self.time = time
        self.step = step
        self.component = component
        self.trajectory = trajectory

    def __reduce__(self) -> tuple[Any, ...]:
        return _rebuild_simulation_error, (str(self), self.time, self.step, self.component,
                                           self.trajectory)


class OutputError(OSError):
    """Outputs that could not be written (a full disk, a folder without permission).

    Attributes
    ----------
    folder : Path
        Where the outputs were to go.
    cause : OSError
        The operating system's error.
    """

    def __init__(self, folder: Path, cause: OSError) -> None:
        super().__init__(f"cannot write outputs to {folder}: {cause}")
        self.folder = folder
        self.cause = cause

    def __reduce__(self) -> tuple[Any, ...]:
        return type(self), (self.folder, self.cause)


def _rebuild_simulation_error(message: str, time: float, step: int, component: str | None,
                              trajectory: Trajectory | None) -> SimulationError:
    return SimulationError(message, time=time, step=step, component=component,
                           trajectory=trajectory)
