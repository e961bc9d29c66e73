"""``wmrsim identify``: a robot's dynamic parameters, with intervals, from a log of its motion.

Writes ``identified.yaml`` (the scenario blocks of the identified robot, ready
to run), ``identification.json`` (every estimate with its standard error and
95 % intervals, ``cond(Y)``, what cannot be identified and why, the checks, the
re-simulation's RMS) and ``resimulation.png``. See docs/identification.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from wmrsim._version import version
from wmrsim.commands.options import as_option, flag, wheel_layout
from wmrsim.errors import MISSING, ConfigError, OutputError, Text
from wmrsim.io.formats import (
    IDENTIFY_FILES,
    IDENTIFY_RECORD,
    check_output_folder,
    output_path,
    staged_folder,
    write_json,
)
from wmrsim.io.logs import read_log
from wmrsim.physics.robot import COULOMB_SMOOTHING
from wmrsim.physics.wheels import WheelLayout
from wmrsim.studies.identify import (
    BOOTSTRAP,
    MAX_BOOTSTRAP,
    Identification,
    consistency_problems,
    identification_record,
    identify,
    log_from_columns,
    measured_columns,
    resimulate,
)

#: The outputs of an identification folder, in the order they are listed.
OUTPUTS = ("identified.yaml", "resimulation.png", IDENTIFY_RECORD)


@dataclass(frozen=True, eq=False)
class IdentifyOutcome:
    """What :func:`identify_log` identified and wrote."""

    identification: Identification
    folder: Path
    record: dict[str, Any]
    problems: list[str]
    #: Why the identified body is not a body (a mass or an inertia not positive): then no
    #: ``identified.yaml`` is written and the command fails (exit 3).
    failures: tuple[str, ...] = ()


def _layout(layout: str | None, dimensions: dict[str, float | None], wrench: bool,
            record: dict[str, Any] | None, spin: float | None
            ) -> tuple[WheelLayout | None, Any, list[str]]:
    """The wheels that drove the log (or None for a wrench log), their spin inertias, and
    where they came from: the options, or a wmrsim run's record beside its trajectory."""
    given = {key: value for key, value in dimensions.items() if value is not None}
    if wrench:
        if layout is not None or given:
            key = "--layout" if layout is not None else flag(next(iter(given)))
            raise ConfigError(key, layout or next(iter(given.values())),
                              "no wheel options with --wrench")
        return None, None, []
    if layout is not None:
        return wheel_layout(layout, given), spin, []
    if given:
        key = next(iter(given))
        raise ConfigError(flag(key), given[key], "a --layout for it")
    if record is None or not isinstance(record.get("scenario"), dict) \
            or record["scenario"].get("wheels") is None:
        return None, None, []
    from wmrsim.io.scenario import parse_scenario, wheels_of

    scenario = parse_scenario(record["scenario"], source="run.json scenario")
    found = wheels_of(scenario)
    assert found is not None  # the scenario has a wheels block
    wheels, kind, spins = found
    if kind == "skid-steer":
        raise ConfigError("log", Text("a skid-steer run (its run.json)"), "a differential, "
                          "omni or mecanum run, or --wrench: a skid-steer's tyre forces are not "
                          "in the log, so its wheel torques do not give the body wrench")
    note = f"the wheels of its run.json: {wheels.name} layout"
    if spin is None:
        spin = spins
        note += f", spin inertias {', '.join(f'{j:g}' for j in spins)} kg m^2"
    return wheels, spin, [note]


def identify_log(log_path: str | Path, *, out: str | Path | None = None,
                 layout: str | None = None, half_track: float | None = None,
                 half_wheelbase: float | None = None, radius: float | None = None,
                 wheel_radius: float | None = None, wheel_inertia: float | None = None,
                 wrench: bool = False, torque_constant: float | None = None,
                 gear_ratio: float = 1.0, efficiency: float = 1.0,
                 friction: str = "viscous", method: str = "savgol",
                 cutoff: float | None = None, window: int | None = None,
                 smoothing: float = COULOMB_SMOOTHING, bootstrap: int = BOOTSTRAP,
                 seed: int = 0, mu: float | None = None,
                 topics: dict[str, str] | None = None, measured: bool = False,
                 progress: Callable[[int, int], None] | None = None
                 ) -> IdentifyOutcome:
    """Identify the parameters of the robot that made the log at ``log_path``.

    The inputs are the body wrench (``wrench``, or a log with ``Fx, Fy, Mz`` and no
    layout), the wheel torques of a ``layout`` with its dimensions (m), or motor currents
    with ``torque_constant`` (N m/A), ``gear_ratio`` and ``efficiency``. A wmrsim
    ``trajectory.csv`` of a wheel-driven run is read with the wheels of its ``run.json``,
    an MCAP file exported by ``wmrsim export`` with the record it carries; ``topics``
    (``odom``, ``joints``, ``wrench``) name the topics of an MCAP file or rosbag2 folder.
    ``measured`` fits the sensor columns of a run with a ``sensors:`` block instead of the
    true ones (:func:`~wmrsim.studies.identify.measured_columns`).
    The folder ``out`` (default ``wmrsim-out/STEM-identified``, STEM the log's name or its
    run folder's) is replaced as a whole. ``bootstrap`` resamples (0 to
    :data:`~wmrsim.studies.identify.MAX_BOOTSTRAP`) report ``progress(done, total)`` as they
    go.

    Raises
    ------
    ConfigError
        For a bad log or option (nothing is written).
    OutputError
        When the outputs cannot be written.
    """
    from wmrsim.validation import nonnegative_number, number_in, positive_number

    if isinstance(bootstrap, bool) or not isinstance(bootstrap, int) \
            or not 0 <= bootstrap <= MAX_BOOTSTRAP:
        raise ConfigError("--bootstrap", bootstrap, f"a whole number of resamples from 0 to "
                          f"{MAX_BOOTSTRAP} (200 give the 95 % percentiles to about 1 %)")
    if wheel_inertia is not None:
        wheel_inertia = nonnegative_number("--wheel-inertia", wheel_inertia, "kg m^2")
        if wheel_inertia > 1e6:
            raise ConfigError("--wheel-inertia", wheel_inertia, "a spin inertia of at most "
                              "1e6 kg m^2")
    if torque_constant is None and (gear_ratio != 1.0 or efficiency != 1.0):
        raise ConfigError("--gear-ratio" if gear_ratio != 1.0 else "--efficiency",
                          gear_ratio if gear_ratio != 1.0 else efficiency,
                          "a --torque-constant: they turn motor currents into torques")
    if window is not None and method != "integral":
        raise ConfigError("--window", window, "--method integral: it is the integral form's "
                          "window")
    if friction != "viscous+coulomb" and smoothing != COULOMB_SMOOTHING:
        raise ConfigError("--smoothing", smoothing, "--friction viscous+coulomb: it is the "
                          "Coulomb friction's smoothing")
    if mu is not None:
        mu = number_in("--mu", mu, 1e-6, 10.0, "a friction coefficient, -")
    source = Path(log_path)
    stem = source.parent.name if source.name == "trajectory.csv" and source.parent.name \
        else source.stem  # a run folder's trajectory: the run's name
    folder = output_path(out, Path("wmrsim-out") / f"{stem}-identified")
    check_output_folder(folder, IDENTIFY_FILES, IDENTIFY_RECORD)
    columns, record = read_log(log_path, topics)
    measured_notes: list[str] = []
    if measured:
        columns, measured_notes = measured_columns(columns)
    wheels, spin, notes = _layout(layout, {"half_track": half_track,
                                          "half_wheelbase": half_wheelbase, "radius": radius,
                                          "wheel_radius": wheel_radius},
                                  wrench, record, wheel_inertia)
    if record is not None and wheels is None and not wrench and all(
            name in columns for name in ("Fx", "Fy", "Mz")):
        notes.append("a wmrsim run driven by its wrench: its Fx, Fy, Mz columns")
    if wheels is None and not wrench and any(name in columns for name in ("tau_w_1",
                                                                           "current_1")):
        raise ConfigError("--layout", MISSING, "the wheel layout with its dimensions: the log "
                          "has wheel columns (tau_w_1 ...) and no record of its wheels, and a "
                          "wheel-driven run's Fx, Fy, Mz hold no lateral ground force (give "
                          "--wrench to fit them anyway)")
    motor = None
    if torque_constant is not None:
        if wheels is None:
            raise ConfigError("--torque-constant", torque_constant, "a --layout: motor currents "
                              "drive wheels")
        motor = {"torque_constant": positive_number("--torque-constant", torque_constant,
                                                    "N m/A"),
                 "gear_ratio": positive_number("--gear-ratio", gear_ratio, "a ratio, -"),
                 "efficiency": positive_number("--efficiency", efficiency, "a fraction, -")}
        if motor["gear_ratio"] > 1e6 or motor["torque_constant"] > 1e6:
            raise ConfigError("--gear-ratio" if motor["gear_ratio"] > 1e6 else
                              "--torque-constant", max(motor["gear_ratio"],
                                                       motor["torque_constant"]),
                              "a motor's numbers, at most 1e6")
        if motor["efficiency"] > 1:
            raise ConfigError("--efficiency", efficiency, "a gearbox efficiency in (0, 1]")
    try:
        log = log_from_columns(columns, layout=wheels, spin=spin, motor=motor)
    except ConfigError as error:
        if error.path == "layout":
            raise ConfigError("--layout", error.value, error.expected) from None
        raise
    notes += measured_notes
    if notes:
        log = replace(log, notes=(*notes, *log.notes))
    try:
        identification = identify(log, method=method, friction=friction,
                                  smoothing=smoothing, cutoff=cutoff, window=window,
                                  bootstrap=bootstrap, seed=seed, mu=mu, progress=progress)
    except ConfigError as error:  # the library's keywords are this command's options
        raise as_option(error, ("method", "friction", "smoothing", "cutoff", "window",
                                "bootstrap", "mu")) from None
    trajectory, rms = resimulate(identification)
    result = identification_record(identification, rms)
    failures = unphysical(identification)
    outputs = [name for name in OUTPUTS if not (failures and name == "identified.yaml")]
    result.update(wmrsim_version=version(), log=str(log_path), outputs=outputs,
                  status="failed" if failures else "identified", failures=list(failures))
    problems = consistency_problems(identification)
    from wmrsim.viz.plots import plot_resimulation, save_figure

    times = log.t - log.t[0]
    if trajectory is None:
        problems.append(f"the identified model could not be re-simulated on the log's inputs "
                        f"({rms['failed']}): the identification is not to be trusted")
        simulated = np.full_like(log.zeta, np.nan)
        shown = {"u": math.nan, "v": math.nan, "r": math.nan}
    else:
        simulated = np.column_stack([np.interp(times, trajectory.t, trajectory.zeta[:, j])
                                     for j in range(3)])
        shown = rms
    try:
        with staged_folder(folder, IDENTIFY_FILES, IDENTIFY_RECORD) as staging:
            if not failures:  # a scenario of a body that is none would run as a clamped one
                (staging / "identified.yaml").write_text(identified_yaml(identification,
                                                                         log_path))
            save_figure(plot_resimulation(times, log.zeta, simulated, shown,
                                          Path(log_path).name), staging / "resimulation.png")
            write_json(staging / IDENTIFY_RECORD, result)
    except OSError as error:
        raise OutputError(folder, error) from None
    return IdentifyOutcome(identification, folder, result, problems, failures)


def unphysical(identification: Identification) -> tuple[str, ...]:
    """What makes the identified body no body: a mass (kg) or yaw inertia (kg m^2) that is
    not positive, from a log that cannot tell them (``checks``)."""
    estimates, checks = identification.estimates, identification.checks
    return tuple(f"the identified {name} is {estimates[name]['value']:.3g} {unit}, not "
                 "positive"
                 for name, unit, key in (("mass", "kg", "mass_positive"),
                                         ("inertia", "kg m^2", "inertia_positive"))
                 if not checks.get(key, True))


def identified_yaml(identification: Identification, log_path: str | Path) -> str:
    """The identified robot as scenario blocks, with what was identified and how."""
    blocks = identification.scenario_blocks()
    log = identification.log
    if log.layout is not None:
        from wmrsim.physics.wheels import PRESET_FACTORIES

        wheels = log.layout
        if wheels.name in PRESET_FACTORIES:
            block = {"layout": wheels.name}
            if wheels.name == "differential":
                block["half_track"] = float(abs(wheels.wheels[0].position[1]))
            elif wheels.name == "omni-3":
                block["radius"] = float(np.hypot(*wheels.wheels[0].position))
            else:
                block["half_wheelbase"] = float(abs(wheels.wheels[0].position[0]))
                block["half_track"] = float(abs(wheels.wheels[0].position[1]))
            block["wheel_radius"] = float(wheels.wheels[0].radius)
            spin = identification.estimates.get("wheel_inertia")
            if log.spin is not None:
                block["wheel_inertia"] = [float(j) for j in log.spin]
            elif spin is not None and spin["value"] > 0:
                block["wheel_inertia"] = float(spin["value"])
            blocks["wheels"] = block
        else:  # a custom layout: its wheels as they are
            blocks["wheels"] = {"layout": "custom", "wheels": [
                {"position": [float(w.position[0]), float(w.position[1])], "beta": float(w.beta),
                 "gamma": float(w.gamma), "radius": float(w.radius), "kind": w.kind,
                 "inertia": float(j)}
                for w, j in zip(wheels.wheels, log.spin if log.spin is not None
                                else wheels.inertias, strict=True)]}
    header = [f"# wmrsim {version()} identify of {Path(log_path).name}: "
              f"{identification.equations_info['method']} form, {identification.friction} "
              "friction",
              "# identification.json holds each value's standard error and 95 % intervals"]
    header += [f"# {note}" for note in identification.notes]
    header += [f"# not identifiable: {name}: {why}"
               for name, why in identification.unidentifiable.items()]
    text = yaml.safe_dump(blocks, sort_keys=False, default_flow_style=None)
    return "\n".join(header) + "\n" + text
