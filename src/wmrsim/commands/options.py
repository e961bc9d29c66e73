"""Options several commands share, checked in one place."""

from __future__ import annotations

from wmrsim.errors import MISSING, ConfigError
from wmrsim.physics.wheels import PRESETS, WheelLayout, preset

#: The dimensions (m) each wheel layout the logging commands take needs.
LAYOUT_DIMENSIONS = {"differential": ("half_track", "wheel_radius"),
                     "omni-3": ("radius", "wheel_radius"),
                     "mecanum-4": ("half_wheelbase", "half_track", "wheel_radius")}


def flag(key: str) -> str:
    """A library key as its command-line option: ``half_track`` -> ``--half-track``."""
    return f"--{key.replace('_', '-')}"


def as_option(error: ConfigError, keys: tuple[str, ...]) -> ConfigError:
    """``error`` naming the option a user typed (``--cutoff``) where it names one of the
    library's ``keys`` (``cutoff``); any other error as it is."""
    if error.path in keys:
        return ConfigError(flag(error.path), error.value, error.expected)
    return error


def wheel_layout(layout: str, dimensions: dict[str, float | None]) -> WheelLayout:
    """The preset ``--layout`` with every dimension it needs given (no defaults: a default
    would describe another robot); errors name the option.

    A skid-steer is refused: its logged wheel torques do not give its body wrench (the
    tyres' forces are not measured).
    """
    given = {key: value for key, value in dimensions.items() if value is not None}
    if layout not in PRESETS:
        raise ConfigError("--layout", layout, f"one of {', '.join(LAYOUT_DIMENSIONS)}")
    if layout not in LAYOUT_DIMENSIONS:
        raise ConfigError("--layout", layout, "a differential, omni-3 or mecanum-4 layout: a "
                          "skid-steer's tyre forces are not in the log, so its wheel torques do "
                          "not give the body wrench")
    needed = LAYOUT_DIMENSIONS[layout]
    for key in needed:
        if key not in given:
            raise ConfigError(flag(key), MISSING, f"the {layout} layout's "
                              f"{key.replace('_', ' ')} in m (the robot's, not a default)")
    for key, value in given.items():
        if key not in needed:
            raise ConfigError(flag(key), value, f"only {', '.join(map(flag, needed))} for the "
                              f"{layout} layout")
    try:
        return preset(layout, **given)
    except ConfigError as error:
        raise ConfigError(flag(error.path), error.value, error.expected) from None
