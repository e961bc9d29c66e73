"""The lecture's six reference runs, built in by name (SPEC, "Reference scenarios").

Common to all: m = 10 kg, I_cz = 0.1 kg m^2, centre of mass at B, footprint
0.6 m x 0.4 m, dt = 0.1 s, zeta0 = 0, the lecture's semi-implicit Euler.
Each entry is a mapping in the scenario-file schema of :mod:`wmrsim.io.scenario`,
so a built-in and a file go through the same validation.
"""

from __future__ import annotations

import math
from typing import Any

from wmrsim.errors import ConfigError

#: The scenario that ``wmrsim run`` uses when given none.
DEFAULT_SCENARIO = "viscous-diagonal"

_QUARTER = math.pi / 4


def _lecture_run(
    name: str, description: str, heading: float, wrench: list[float], viscous: float,
    duration: float,
) -> dict[str, Any]:
    return {
        "name": name,
        "description": description,
        "robot": {"mass": 10.0, "inertia": 0.1, "com": [0.0, 0.0], "footprint": [0.6, 0.4]},
        "friction": {"viscous": viscous},
        "initial": {"pose": [0.0, 0.0, heading], "velocity": [0.0, 0.0, 0.0]},
        "input": {"wrench": wrench},
        "simulation": {"duration": duration, "dt": 0.1, "method": "semi-implicit-euler",
                       "output_dt": 0.1, "frame": "body"},
    }


BUILTIN: dict[str, dict[str, Any]] = {
    run["name"]: run
    for run in (
        _lecture_run("push", "Straight line along x; u grows 0.1 m/s per s.",
                     0.0, [1.0, 0.0, 0.0], 0.0, 10.0),
        _lecture_run("push-diagonal", "Inclined straight line under F_x = 1 N, F_y = 0.5 N.",
                     0.0, [1.0, 0.5, 0.0], 0.0, 10.0),
        _lecture_run("push-diagonal-45", "The same motion rotated by 45 deg; psi stays pi/4.",
                     _QUARTER, [1.0, 0.5, 0.0], 0.0, 10.0),
        _lecture_run("viscous", "Viscous friction b = 0.3: u saturates towards 1/0.3 m/s.",
                     _QUARTER, [1.0, 0.0, 0.0], 0.3, 30.0),
        _lecture_run("viscous-diagonal", "Friction b = 0.5: u -> 2 m/s, v -> 1 m/s.",
                     _QUARTER, [1.0, 0.5, 0.0], 0.5, 100.0),
        _lecture_run("circle", "A yaw moment too: r -> 0.2 rad/s, the path closes into a circle.",
                     _QUARTER, [1.0, 0.5, 0.1], 0.5, 100.0),
    )
}


def export_builtin(name: str) -> str:
    """The built-in scenario ``name`` as YAML text: a starting point for a scenario file."""
    import yaml

    if name not in BUILTIN:
        raise ConfigError("scenario", name, f"a built-in name, one of {', '.join(BUILTIN)}")
    return yaml.safe_dump(BUILTIN[name], sort_keys=False)
