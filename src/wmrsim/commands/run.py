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
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim._version import version
from wmrsim.control.tracking import TRACKING_COLUMNS, error_summary, tracking_table
from wmrsim.errors import ConfigError, OutputError, SimulationError, WmrsimWarning
from wmrsim.io.formats import (
    RUN_RECORD,
    TRAJECTORY_CSV,
    RunRecord,
    check_output_folder,
    output_path,
    staged_folder,
    write_table,
    write_trajectory,
)
from wmrsim.io.scenario import Run, Scenario, prepare_run, valid_name
from wmrsim.sim.summary import run_summary
from wmrsim.sim.trajectory import Trajectory
from wmrsim.viz.animation import MAX_GIF_FRAMES, AnimationOptions, Progress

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
        if self.video_format == "gif" and self.animation is not None \
                and self.animation.max_frames > MAX_GIF_FRAMES:
            raise ConfigError("max_frames", self.animation.max_frames,
                              f"at most {MAX_GIF_FRAMES:,} frames for a GIF, which is held in "
                              "memory until written (or the mp4 format, streamed to the file)")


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


#: Relative cost of drawing each picture (measured on the default scenario), to share them
#: between two processes.
PICTURE_COST = {"states": 3.0, "path": 2.0, "energy": 2.0, "tracking": 2.0, "inputs": 1.0,
                "animation": 10.0}


def draw_figure(stem: str, trajectory: Trajectory, path: Path, wheels: np.ndarray | None = None,
                tracking: np.ndarray | None = None) -> str:
    """Draw and save one static figure of a run (``states``, ``path``, ``inputs``, ``energy``
    or ``tracking``); returns the file name."""
    from wmrsim.viz import plots  # matplotlib: imported only for runs that draw

    if stem == "states":
        figure = plots.plot_states(trajectory)
    elif stem == "path":
        figure = plots.plot_path(trajectory, wheels=wheels)
    elif stem == "inputs":
        figure = plots.plot_inputs(trajectory)
    elif stem == "energy":
        figure = plots.plot_energy(trajectory)
    else:
        figure = plots.plot_tracking(trajectory, tracking[:, 1:4], tracking[:, 4:7])
    return plots.save_figure(figure, path).name


def _can_fork() -> bool:
    """Whether a second process can share the drawing: Linux's fork, and a second core."""
    import multiprocessing
    import os
    import sys

    return (sys.platform == "linux" and (os.cpu_count() or 1) >= 2
            and "fork" in multiprocessing.get_all_start_methods())


def _die_with_parent(parent: int) -> None:
    """Ask Linux to kill this process when its parent dies (``PR_SET_PDEATHSIG``): a run
    killed mid-way must not leave its drawing process writing into the staging folder."""
    import ctypes
    import os
    import signal

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not glibc/musl Linux
        return
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)


def _child(jobs: list[Callable[[], str]], send: Any, parent: int = 0) -> None:
    if parent:
        _die_with_parent(parent)
    try:
        send.send(("ok", [job() for job in jobs]))
    except BaseException as error:  # handed to the parent, which raises it
        send.send(("error", error))
    finally:
        send.close()


def run_shared(jobs: list[tuple[float, Callable[[], Any]]], keep: int | None = None
               ) -> list[Any]:
    """Run ``(cost, job)`` pairs, sharing them between this process and a forked one.

    Each job writes one file and returns what says so (its name); the results
    come back in the jobs' order. Job ``keep`` (e.g. an animation reporting progress) stays in
    this process. The jobs are shared by cost, largest first; where fork is
    not available (macOS, Windows, one core) they run here, one after another.
    A job's error is raised here, whichever process ran it.
    """
    if len(jobs) < 2 or not _can_fork():
        return [job() for _, job in jobs]
    here, there, load = [], [], [0.0, 0.0]
    if keep is not None:
        here.append(keep)
        load[0] += jobs[keep][0]
    for index in sorted(set(range(len(jobs))) - {keep}, key=lambda i: -jobs[i][0]):
        side = int(load[1] < load[0])
        (here, there)[side].append(index)
        load[side] += jobs[index][0]
    import multiprocessing

    context = multiprocessing.get_context("fork")
    receive, send = context.Pipe(duplex=False)
    import os

    child = context.Process(target=_child, args=([jobs[i][1] for i in there], send,
                                                 os.getpid()), daemon=True)
    child.start()
    send.close()
    names: dict[int, str] = {}
    try:
        names.update((i, jobs[i][1]()) for i in here)
    finally:
        try:
            status, result = receive.recv() if there else ("ok", [])
        except EOFError:  # the child died without a word
            status, result = "error", OSError(f"the drawing process ended with exit code "
                                              f"{child.exitcode}")
        child.join()
    if status == "error":
        raise result
    names.update(zip(there, result, strict=True))
    return [names[i] for i in range(len(jobs))]


#: What a picture of extreme values can raise inside matplotlib or Pillow.
DRAWING_ERRORS = (ValueError, OverflowError, FloatingPointError, ZeroDivisionError)


def drawn(path: Path, job: Callable[[], str]) -> tuple[str | None, str | None]:
    """Run one drawing ``job`` writing ``path``: ``(file name, None)``, or ``(None, note)``.

    Values a picture cannot show (a wrench of 1e308 N overflows the axis
    ticks) leave that picture out, with a note saying why, instead of
    losing the run; the numerical warnings of drawing are not the run's.
    """
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            return job(), None
    except ConfigError:
        raise
    except DRAWING_ERRORS as error:
        path.unlink(missing_ok=True)
        return None, f"{path.name} not drawn: the values are beyond what a picture can show " \
                     f"({type(error).__name__}: {str(error)[:120]})"


def write_pictures(trajectory: Trajectory, folder: Path, run: Run, outputs: OutputOptions,
                   tracking: np.ndarray | None = None, progress: Progress | None = None
                   ) -> tuple[list[str], list[str]]:
    """The figures and the animation of a run, drawn by two processes.

    Returns the names of the files written and a note for each picture left
    out (see :func:`drawn`). ``tracking`` holds the rows of ``tracking.csv``
    (:data:`TRACKING_COLUMNS`) for a tracking run: its desired path is drawn
    and its errors plotted.
    """
    wheels = None if run.layout is None else run.layout.geometry()
    jobs: list[tuple[float, Callable[[], str]]] = []
    if outputs.figure_format is not None:
        stems = ["states", "path", "inputs", "energy"] + (["tracking"] if tracking is not None
                                                           else [])
        for stem in stems:
            path = folder / f"{stem}.{outputs.figure_format}"
            jobs.append((PICTURE_COST[stem], partial(drawn, path, partial(
                draw_figure, stem, trajectory, path, wheels, tracking))))
    keep = None
    if outputs.animation is not None:
        from wmrsim.viz.animation import write_animation

        forces = None if run.layout is None else run.layout.wheel_forces(trajectory.extra)
        path = folder / f"animation.{outputs.video_format}"
        animate = partial(write_animation, trajectory, path, outputs.animation,
                          progress=progress, wheels=wheels,
                          desired=None if tracking is None else tracking[:, 1:4],
                          wheel_forces=forces)
        keep = len(jobs)
        jobs.append((PICTURE_COST["animation"], partial(drawn, path, lambda: animate().name)))
    results = run_shared(jobs, keep)
    return ([name for name, _ in results if name is not None],
            [note for _, note in results if note is not None])


def run_scenario(source: str | Path | dict[str, Any], *, out: str | Path | None = None,
                 overrides: dict[str, Any] | None = None,
                 outputs: OutputOptions | None = None,
                 progress: Progress | None = None) -> RunOutcome:
    """Simulate a scenario (built-in name, file or mapping) and write its run folder.

    Parameters
    ----------
    source : str, path or dict
    out : path, optional
        The folder; default :func:`default_folder`. It is written beside itself
        and swapped in when the run ends (:func:`~wmrsim.io.formats.staged_folder`),
        so it always holds exactly one run's files; a folder holding files
        wmrsim did not write is refused.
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
    folder = output_path(out, default_folder(source, scenario.name))
    check_output_folder(folder)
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
    summary = run_summary(trajectory, steady=run.model.steady_state(trajectory.zeta[-1]))
    tracking = None
    if run.reference is not None:
        tracking = tracking_table(run.reference, trajectory.t, trajectory.eta)
        summary["tracking"] = error_summary(tracking[:, 4:])
    try:
        with staged_folder(folder) as staging:
            written = [write_trajectory(trajectory, staging / TRAJECTORY_CSV, "csv").name]
            if tracking is not None:
                written.append(write_table(staging / "tracking.csv", tracking,
                                           TRACKING_COLUMNS).name)
            pictures, left_out = write_pictures(trajectory, staging, run, outputs, tracking,
                                                progress)
            written += pictures
            record = RunRecord(
                scenario=scenario.resolved(), method=trajectory.method,
                frame=trajectory.frame, status=trajectory.status, message=trajectory.message,
                warnings=list(trajectory.warnings), rows=len(trajectory),
                wall_time_s={"simulation": simulated - started,
                             "total": time.perf_counter() - started},
                summary=summary, outputs=[*written, RUN_RECORD], wmrsim_version=version(),
                notes=[*run.notes, *left_out, *uncached_note()])
            record.write(staging)
    except OSError as error:
        raise OutputError(folder, error) from None
    return RunOutcome(scenario, run, folder, trajectory, record, failure)


def uncached_note() -> list[str]:
    """The note that the compiled kernels have no writable cache folder, when this process
    loaded them (:data:`wmrsim.sim.kernels.NO_CACHE_NOTE`); numba is never imported here."""
    import sys

    kernels = sys.modules.get("wmrsim.sim.kernels")
    return [kernels.NO_CACHE_NOTE] if kernels is not None and not kernels.CACHE else []


def default_folder(source: str | Path | dict[str, Any], name: str, suffix: str = "") -> Path:
    """``wmrsim-out/STEM`` for a scenario file, ``wmrsim-out/NAME`` for a built-in or a mapping.

    A file edited from an exported built-in keeps the built-in's ``name`` but
    writes beside it, under its own file name.
    """
    from wmrsim.io.builtin import BUILTIN

    if isinstance(source, str | Path) and not (isinstance(source, str) and source in BUILTIN):
        stem = Path(source).stem
        name = stem if valid_name(stem) else name  # '..yaml' names no folder: the scenario's
    return Path("wmrsim-out") / f"{name}{suffix}"
