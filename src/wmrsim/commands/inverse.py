"""``wmrsim inverse``: the wrench (and the wheel torques) a scenario's reference needs.

Writes ``required_wrench.csv`` (t, desired pose, body and inertial wrench,
power), ``required_wrench.png``, ``wheel_torques.csv`` when the scenario has
wheels, and ``inverse.json`` (peak and RMS of each component). For a skid-steer
the wheel torques come from inverting its tyre friction
(:func:`~wmrsim.control.inverse.skid_steer_inverse`): they reproduce the
reference's ``u`` and ``r``, and the file adds the lateral velocity the tyres
set and the followed path's deviation from the reference.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wmrsim._version import version
from wmrsim.commands.run import default_folder
from wmrsim.control.inverse import (
    REQUIRED_COLUMNS,
    RequiredWrench,
    WheelTorques,
    allocate_to_wheels,
    required_wrench,
    skid_steer_inverse,
    skid_steer_torques,
)
from wmrsim.errors import MISSING, ConfigError, OutputError
from wmrsim.io.formats import (
    INVERSE_FILES,
    INVERSE_RECORD,
    check_output_folder,
    output_path,
    staged_folder,
    write_json,
    write_table,
)
from wmrsim.io.scenario import prepare_run
from wmrsim.sim.models import SkidSteer


@dataclass(frozen=True, eq=False)
class InverseOutcome:
    """What :func:`inverse_scenario` computed and wrote."""

    name: str
    folder: Path
    need: RequiredWrench
    wheels: WheelTorques | None
    record: dict[str, Any]


def inverse_scenario(source: str | Path | dict[str, Any], *, out: str | Path | None = None
                     ) -> InverseOutcome:
    """Inverse dynamics along the scenario's reference, at its output times.

    Parameters
    ----------
    source : str, path or dict
        A scenario with a ``reference`` block.
    out : path, optional
        The folder; default ``wmrsim-out/STEM-inverse`` (see
        :func:`~wmrsim.commands.run.default_folder`), replaced as a whole.

    Raises
    ------
    ConfigError
        For a bad scenario or one without a reference (nothing is written).
    OutputError
        When the outputs cannot be written.
    """
    scenario, run = prepare_run(source)
    if run.reference is None:
        raise ConfigError("reference", MISSING, "a reference block to invert (docs/tracking.md)")
    times = run.options.grid().output_times()
    need = required_wrench(run.robot, run.reference, times)
    wheels = None
    if isinstance(run.model, SkidSteer):  # its tyres set v: invert through them
        drive = run.model.wrench
        wheels = skid_steer_torques(skid_steer_inverse(run.robot, run.layout, drive.friction,
                                                       run.reference, times), run.layout)
    elif run.layout is not None:
        wheels = allocate_to_wheels(run.layout, need)
    folder = output_path(out, default_folder(source, scenario.name, "-inverse"))
    check_output_folder(folder, INVERSE_FILES, INVERSE_RECORD)
    outputs = ["required_wrench.csv", "required_wrench.png", INVERSE_RECORD]
    if wheels is not None:
        outputs.insert(2, "wheel_torques.csv")
    record = {"wmrsim_version": version(), "scenario": scenario.resolved(),
              **need.summary(), "outputs": outputs}
    if wheels is not None:
        record["wheels"] = wheels.summary()
    from wmrsim.viz.plots import plot_required_wrench, save_figure

    try:
        with staged_folder(folder, INVERSE_FILES, INVERSE_RECORD) as staging:
            write_table(staging / "required_wrench.csv", need.table(), REQUIRED_COLUMNS)
            save_figure(plot_required_wrench(need.t, need.tau, need.tau_eta, scenario.name),
                        staging / "required_wrench.png")
            if wheels is not None:
                write_table(staging / "wheel_torques.csv", wheels.table(), wheels.columns)
            write_json(staging / INVERSE_RECORD, record)
    except OSError as error:
        raise OutputError(folder, error) from None
    return InverseOutcome(scenario.name, folder, need, wheels, record)
