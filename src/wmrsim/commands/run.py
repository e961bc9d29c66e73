"""``wmrsim run``: simulate a scenario and write its run folder.

The folder holds ``trajectory.csv``, the figures (``states``, ``path``,
``inputs``, ``energy``; ``tracking`` for a tracking run, with
``tracking.csv``), the animation and ``run.json``, which lists them all. A run
that blows up still writes its partial trajectory and ``run.json`` (status
``failed``), without the animation. Pictures are imported only when asked
for: a run without figures and animation never loads matplotlib.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim._version import version
from wmrsim.control.tracking import TRACKING_COLUMNS, error_summary, tracking_table
from wmrsim.errors import ConfigError, OutputError, SimulationError, WmrsimWarning
from wmrsim.io.formats import RUN_RECORD, TRAJECTORY_CSV, RunRecord, write_table, write_trajectory
from wmrsim.io.scenario import Run, Scenario, prepare_run
from wmrsim.sim.summary import run_summary
from wmrsim.sim.trajectory import Trajectory
from wmrsim.viz.animation import AnimationOptions, Progress

FIGURE_FORMATS = ("png", "svg", "pdf")
VIDEO_FORMATS = ("gif", "mp4")


@dataclass(frozen=True)
class OutputOptions:
    """Which pictures a run folder gets.

    Attributes
    ----------
    figure_format : {"png", "svg", "pdf"} or None
        Format of the static figures; None for none.
    animation : AnimationOptions or None
        The animation's timing and size; None for no animation.
    video_format : {"gif", "mp4"}
        GIF through Pillow, MP4 through imageio-ffmpeg.
    """

    figure_format: str | None = "png"
    animation: AnimationOptions | None = field(default_factory=AnimationOptions)
    video_format: str = "gif"

    def __post_init__(self) -> None:
        if self.figure_format is not None and self.figure_format not in FIGURE_FORMATS:
            raise ConfigError("figure_format", self.figure_format, "png, svg or pdf")
        if self.video_format not in VIDEO_FORMATS:
            raise ConfigError("video_format", self.video_format, "gif or mp4")


@dataclass(frozen=True, eq=False)
class RunOutcome:
    """What :func:`run_scenario` did: the scenario, the run, its trajectory and record."""

    scenario: Scenario
    run: Run
    folder: Path
    trajectory: Trajectory
    record: RunRecord
    failure: SimulationError | None

    @property
    def wall_time(self) -> float:
        """Seconds from loading the scenario to writing the record."""
        return float(self.record.wall_time_s["total"])


def write_pictures(trajectory: Trajectory, folder: Path, run: Run, outputs: OutputOptions,
                   tracking: np.ndarray | None = None, progress: Progress | None = None
                   ) -> list[str]:
    """The figures and the animation of a run; returns the file names written.

    ``tracking`` holds the rows of ``tracking.csv`` (:data:`TRACKING_COLUMNS`)
    for a tracking run: its desired path is drawn and its errors plotted.
    """
    written: list[str] = []
    wheels = None if run.layout is None else run.layout.geometry()
    desired = None if tracking is None else tracking[:, 1:4]
    if outputs.figure_format is not None:
        from wmrsim.viz import plots  # matplotlib: imported only for runs that draw

        figures = {"states": plots.plot_states(trajectory),
                   "path": plots.plot_path(trajectory, wheels=wheels),
                   "inputs": plots.plot_inputs(trajectory),
                   "energy": plots.plot_energy(trajectory)}
        if tracking is not None:
            figures["tracking"] = plots.plot_tracking(trajectory, desired, tracking[:, 4:7])
        for stem, figure in figures.items():
            path = folder / f"{stem}.{outputs.figure_format}"
            written.append(plots.save_figure(figure, path).name)
    if outputs.animation is not None:
        from wmrsim.viz.animation import write_animation

        forces = None if run.layout is None else run.layout.wheel_forces(trajectory.extra)
        path = folder / f"animation.{outputs.video_format}"
        written.append(write_animation(trajectory, path, outputs.animation, progress=progress,
                                       wheels=wheels, desired=desired,
                                       wheel_forces=forces).name)
    return written


def run_scenario(source: str | Path | dict[str, Any], *, out: str | Path | None = None,
                 overrides: dict[str, Any] | None = None,
                 outputs: OutputOptions | None = None,
                 progress: Progress | None = None) -> RunOutcome:
    """Simulate a scenario (built-in name, file or mapping) and write its run folder.

    Parameters
    ----------
    source : str, path or dict
    out : path, optional
        The folder; default ``wmrsim-out/NAME`` with the scenario's name.
    overrides : dict, optional
        ``simulation`` keys to replace (``method``, ``dt``, ``duration``, ...).
    outputs : OutputOptions, optional
        Figures and animation (default: PNG figures and a GIF).
    progress : callable, optional
        ``progress(done, total)`` after each animation frame.

    Returns
    -------
    RunOutcome
        With ``failure`` set (and no animation) when the run blew up.

    Raises
    ------
    ConfigError
        For a bad scenario or option (nothing is written).
    OutputError
        When the outputs cannot be written.
    """
    started = time.perf_counter()
    outputs = outputs or OutputOptions()
    scenario, run = prepare_run(source, **(overrides or {}))
    folder = Path(out) if out is not None else Path("wmrsim-out") / scenario.name
    failure: SimulationError | None = None
    with warnings.catch_warnings():  # they are kept in the trajectory and the record
        warnings.simplefilter("ignore", WmrsimWarning)
        try:
            trajectory = run.simulate()
        except SimulationError as error:
            failure, trajectory = error, error.trajectory
    simulated = time.perf_counter()
    if failure is not None:
        outputs = OutputOptions(outputs.figure_format, None, outputs.video_format)
    summary = run_summary(trajectory, run.model.constant_wrench())
    tracking = None
    if run.reference is not None:
        tracking = tracking_table(run.reference, trajectory.t, trajectory.eta)
        summary["tracking"] = error_summary(tracking[:, 4:])
    try:
        written = [write_trajectory(trajectory, folder / TRAJECTORY_CSV, "csv").name]
        if tracking is not None:
            written.append(write_table(folder / "tracking.csv", tracking, TRACKING_COLUMNS).name)
        written += write_pictures(trajectory, folder, run, outputs, tracking, progress)
        record = RunRecord(
            scenario=scenario.model_dump(mode="json"), method=trajectory.method,
            frame=trajectory.frame, status=trajectory.status, message=trajectory.message,
            warnings=list(trajectory.warnings), rows=len(trajectory),
            wall_time_s={"simulation": simulated - started,
                         "total": time.perf_counter() - started},
            summary=summary, outputs=[*written, RUN_RECORD], wmrsim_version=version())
        record.write(folder)
    except OSError as error:
        raise OutputError(folder, error) from None
    return RunOutcome(scenario, run, folder, trajectory, record, failure)
