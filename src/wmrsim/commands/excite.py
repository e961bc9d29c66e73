"""``wmrsim excite``: inputs to drive before logging, designed to identify the robot well.

Writes ``excitation.csv`` (a table input: ``t`` and each wheel's torque, or the
wrench), ``excitation.yaml`` (the scenario that drives the robot with it) and
``excitation.json`` (the condition numbers, limits, peaks and design). See
docs/identification.md, "Designing the excitation".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from wmrsim._version import version
from wmrsim.commands.options import as_option, flag, wheel_layout
from wmrsim.errors import ConfigError, OutputError
from wmrsim.io.formats import (
    EXCITE_FILES,
    EXCITE_RECORD,
    check_output_folder,
    output_path,
    staged_folder,
    write_json,
    write_table,
)
from wmrsim.physics.robot import Robot
from wmrsim.studies.excite import Excitation, design_excitation
from wmrsim.validation import number_in

#: The outputs of an excitation folder, in the order they are listed.
OUTPUTS = ("excitation.csv", "excitation.yaml", EXCITE_RECORD)


@dataclass(frozen=True, eq=False)
class ExciteOutcome:
    """What :func:`excite` designed and wrote."""

    excitation: Excitation
    folder: Path
    record: dict[str, Any]


def _robot_and_wheels(scenario: str | None, layout: str | None,
                      dimensions: dict[str, float | None], mass: float | None,
                      inertia: float | None) -> tuple[Robot, Any, dict[str, Any], dict[str, Any]]:
    """The nominal robot, its wheels and the scenario blocks they come from: a scenario
    file (or built-in name), or a layout with its dimensions and a nominal mass and
    inertia."""
    given = {key: value for key, value in dimensions.items() if value is not None}
    if scenario is not None:
        options = {"layout": layout, **given, "mass": mass, "inertia": inertia}
        extra = [key for key, value in options.items() if value is not None]
        if extra:
            raise ConfigError(flag(extra[0]), options[extra[0]],
                              "no robot options with a SCENARIO: the scenario has the robot")
        from wmrsim.io.scenario import prepare_run, wheels_of

        resolved, run = prepare_run(scenario)
        found = wheels_of(resolved)
        if found is not None and found[1] == "skid-steer":
            raise ConfigError("wheels.layout", resolved.wheels.layout, "a differential, omni "
                              "or mecanum robot: a skid-steer's logged torques do not give "
                              "its body wrench (its tyre forces are not measured)")
        blocks = {key: value for key, value in resolved.resolved().items()
                  if key in ("robot", "friction", "wheels")}
        return run.robot, None if found is None else found[0], blocks, {"name": resolved.name}
    if layout is None:
        raise ConfigError("SCENARIO", layout, "a scenario file (the robot to excite), or "
                          "--layout with its dimensions")
    wheels = wheel_layout(layout, given)
    for key, value, low, high, unit in (("mass", mass, 1e-3, 1e6, "kg"),
                                        ("inertia", inertia, 1e-6, 1e6, "kg m^2")):
        if value is not None:  # a nominal robot: of a robot's size, or no motion to design
            number_in(flag(key), value, low, high, unit)
    try:
        robot = Robot(**{key: value for key, value in (("mass", mass), ("inertia", inertia))
                         if value is not None})
    except ConfigError as error:
        raise ConfigError(flag(error.path), error.value, error.expected) from None
    blocks = {"robot": {"mass": robot.mass, "inertia": robot.inertia},
              "wheels": {"layout": layout, **given}}
    return robot, wheels, blocks, {"name": f"{layout}-excitation"}


def excite(scenario: str | None = None, *, out: str | Path | None = None,
           layout: str | None = None, half_track: float | None = None,
           half_wheelbase: float | None = None, radius: float | None = None,
           wheel_radius: float | None = None, mass: float | None = None,
           inertia: float | None = None, limits: list[float] | None = None,
           speed_limit: float | None = None, duration: float = 20.0, harmonics: int = 5,
           base_frequency: float | None = None, rate: float = 100.0,
           friction: str = "viscous", evaluations: int = 300, seed: int = 0,
           progress: Callable[[int, int], None] | None = None) -> ExciteOutcome:
    """Design an excitation for a scenario's robot (or a layout's) and write it.

    ``limits`` are the peak wheel torques (N m; one for all or one per wheel) or, for a
    body without wheels, ``F_x, F_y, M_z``; ``speed_limit`` the wheels' largest spin rate
    (rad/s) or the body's speed (m/s). The folder ``out`` (default
    ``wmrsim-out/NAME-excitation``) is replaced as a whole.
    """
    robot, wheels, blocks, meta = _robot_and_wheels(
        scenario, layout, {"half_track": half_track, "half_wheelbase": half_wheelbase,
                           "radius": radius, "wheel_radius": wheel_radius}, mass, inertia)
    if limits is None:
        raise ConfigError("--limits", None, "the peak wheel torque (N m), or F_x, F_y, M_z "
                          "limits for a body without wheels")
    name = meta["name"] if meta["name"].endswith("-excitation") else f"{meta['name']}-excitation"
    folder = output_path(out, Path("wmrsim-out") / name)
    check_output_folder(folder, EXCITE_FILES, EXCITE_RECORD)
    try:
        design = design_excitation(robot, wheels, limits=limits, speed_limit=speed_limit,
                                   duration=duration, harmonics=harmonics,
                                   base_frequency=base_frequency, rate=rate,
                                   friction=friction, evaluations=evaluations, seed=seed,
                                   progress=progress)
    except ConfigError as error:  # the library's keys are this command's options
        raise as_option(error, ("limits", "speed_limit", "duration", "harmonics",
                                "base_frequency", "rate", "friction", "evaluations",
                                "seed")) from None
    key = "wheel_torques" if wheels is not None else "wrench"
    scenario_text = {"name": name, "description": "an excitation designed by wmrsim excite: "
                     "drive it, log it, then wmrsim identify the log",
                     **blocks, "input": {key: {"type": "table", "file": "excitation.csv"}},
                     "simulation": {"duration": duration, "dt": min(1.0 / rate, 0.01),
                                    "method": "rk4", "output_dt": 1.0 / rate}}
    record = {"wmrsim_version": version(), "condition": design.condition,
              "start_condition": design.start_condition,
              "limits": design.limits.tolist(), "speed_limit": design.speed_limit,
              "peak_speed": design.peak_speed, "peak_inputs": [
                  float(abs(design.inputs[:, k]).max()) for k in range(len(design.columns))],
              "columns": list(design.columns), "duration": duration, "rate": rate,
              "base_frequency": design.base_frequency, "harmonics": design.harmonics,
              "friction": friction, "evaluations": design.evaluations,
              "outputs": list(OUTPUTS)}
    try:
        with staged_folder(folder, EXCITE_FILES, EXCITE_RECORD) as staging:
            write_table(staging / "excitation.csv", design.table(), ("t", *design.columns))
            (staging / "excitation.yaml").write_text(
                f"# wmrsim {version()} excite: cond(Y) {design.condition:.3g} (scaled) for "
                "the nominal robot\n" + yaml.safe_dump(scenario_text, sort_keys=False,
                                                       default_flow_style=None))
            write_json(staging / EXCITE_RECORD, record)
    except OSError as error:
        raise OutputError(folder, error) from None
    return ExciteOutcome(design, folder, record)
