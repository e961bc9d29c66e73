"""The ``wmrsim`` command line: parse, call the library, write the outputs.

Exit codes: 0 success, 1 outputs could not be written, 2 bad input,
3 the simulation failed (the partial trajectory is still written).
"""

from __future__ import annotations

import json
import time
import warnings
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
import yaml
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from wmrsim import __version__
from wmrsim.animation import AnimationOptions, write_animation
from wmrsim.compare import compare, load_run
from wmrsim.config import Scenario, build_run, load_scenario, with_overrides
from wmrsim.control import required_wrench
from wmrsim.errors import ConfigError, ConfigErrors, SimulationError, WmrsimWarning
from wmrsim.inputs import Wrench
from wmrsim.integrators import METHODS
from wmrsim.plots import (
    plot_comparison,
    plot_energy,
    plot_inputs,
    plot_path,
    plot_required_wrench,
    plot_states,
    plot_tracking,
    save_figure,
)
from wmrsim.references import Reference
from wmrsim.report import write_report
from wmrsim.scenarios import BUILTIN, DEFAULT_SCENARIO
from wmrsim.simulate import TimeGrid
from wmrsim.summary import run_summary
from wmrsim.tracking import error_summary, tracking_errors
from wmrsim.trajectory import Trajectory, atomic_write, write_table
from wmrsim.wheels import WheelLayout

#: Header of ``tracking.csv``: time, desired pose, errors ``eta_d - eta`` (SI units).
TRACKING_COLUMNS = ("t", "x_d", "y_d", "psi_d", "e_x", "e_y", "e_psi")

EXIT_OK, EXIT_WRITE_FAILED, EXIT_BAD_INPUT, EXIT_SIMULATION_FAILED = 0, 1, 2, 3

app = typer.Typer(
    name="wmrsim",
    help="Dynamics of wheeled mobile robots: simulate, plot and animate scenario runs.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
console = Console()
errors = Console(stderr=True)


def _fail_config(error: ConfigError) -> typer.Exit:
    issues = error.errors if isinstance(error, ConfigErrors) else [error]
    for issue in issues:
        errors.print(f"[bold red]error:[/] {escape(str(issue))}", highlight=False, soft_wrap=True)
    return typer.Exit(EXIT_BAD_INPUT)


def _fail_write(folder: Path, error: OSError) -> typer.Exit:
    errors.print(f"[bold red]error:[/] cannot write outputs to {escape(str(folder))}: "
                 f"{escape(str(error))}", soft_wrap=True)
    return typer.Exit(EXIT_WRITE_FAILED)


def _load(source: str, **overrides: Any) -> tuple[Scenario, Path]:
    scenario, base = load_scenario(source)
    return with_overrides(scenario, **overrides), base


def _write_tracking(trajectory: Trajectory, reference: Reference, out: Path,
                    figure_format: str | None = "png") -> list[str]:
    """``tracking.csv`` (t, the desired pose, the errors) and the ``tracking`` figure."""
    eta_d, _, _ = reference.sample(trajectory.t)
    errors = tracking_errors(trajectory, reference)
    write_table(out / "tracking.csv", np.column_stack([trajectory.t, eta_d, errors]),
                TRACKING_COLUMNS)
    if figure_format is None:
        return ["tracking.csv"]
    figure = plot_tracking(trajectory, eta_d, errors)
    return ["tracking.csv", save_figure(figure, out / f"tracking.{figure_format}").name]


def _write_outputs(
    trajectory: Trajectory, out: Path, *, animation: bool, options: AnimationOptions,
    quiet: bool, video: str = "gif", figure_format: str | None = "png",
    reference: Reference | None = None,
    wheels: np.ndarray | None = None, wheel_forces: np.ndarray | None = None,
) -> list[str]:
    """Write the CSV, the figures and (optionally) the GIF; return the file names."""
    written = [trajectory.to_csv(out / "trajectory.csv").name]
    if figure_format is not None:
        figures = {"states": plot_states(trajectory), "path": plot_path(trajectory, wheels=wheels),
                   "inputs": plot_inputs(trajectory), "energy": plot_energy(trajectory)}
        for stem, figure in figures.items():
            written.append(save_figure(figure, out / f"{stem}.{figure_format}").name)
    if reference is not None:
        written += _write_tracking(trajectory, reference, out, figure_format)
    if animation:
        with Progress(
            TextColumn("animation"), BarColumn(),
            TextColumn("{task.completed}/{task.total} frames"), TimeRemainingColumn(),
            console=errors, transient=True, disable=quiet,
        ) as bar:
            task = bar.add_task("frames", total=None)

            def advance(done: int, total: int) -> None:
                bar.update(task, completed=done, total=total)

            desired = None if reference is None else reference.sample(trajectory.t)[0]
            written.append(write_animation(trajectory, out / f"animation.{video}", options,
                                           progress=advance, wheels=wheels, desired=desired,
                                           wheel_forces=wheel_forces).name)
    return written


def _print_summary(trajectory: Trajectory, summary: dict[str, Any], wall: float) -> None:
    table = Table(title=f"{trajectory.name}: {trajectory.message}", show_header=True)
    table.add_column("quantity")
    table.add_column("value", justify="right")
    final = summary["final"]
    table.add_row("final time (s)", f"{final['t']:.6g}")
    table.add_row("final pose x, y (m), psi (rad)", ", ".join(f"{v:.6g}" for v in final["eta"]))
    table.add_row("final velocity u, v (m/s), r (rad/s)",
                  ", ".join(f"{v:.6g}" for v in final["zeta"]))
    steady = summary["steady_state"]
    if steady is not None:
        table.add_row("steady state u, v, r", ", ".join(f"{v:.6g}" for v in steady["zeta"]))
        table.add_row("distance from steady state", f"{steady['distance']:.3g}")
        if steady["radius"] is not None:
            table.add_row("steady path radius (m)", f"{steady['radius']:.6g}")
    energy = summary["energy"]
    table.add_row("kinetic energy start -> end (J)",
                  f"{energy['kinetic_start']:.6g} -> {energy['kinetic_end']:.6g}")
    table.add_row("work in, friction work (J)",
                  f"{energy['work_in']:.6g}, {energy['work_friction']:.6g}")
    table.add_row("energy residual (J)", f"{energy['residual']:.3g}")
    if "tracking" in summary:
        for key in ("max", "rms"):
            values = ", ".join(f"{v:.3g}" for v in summary["tracking"][key])
            table.add_row(f"tracking error {key}: x, y (m), psi (rad)", values)
    table.add_row("wall time (s)", f"{wall:.3g}")
    console.print(table)


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(
        help="Scenario file (.yaml/.json) or built-in name; see 'wmrsim scenarios'.",
    )] = DEFAULT_SCENARIO,
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Output folder (default: wmrsim-out/NAME/, NAME from the scenario).",
    )] = None,
    method: Annotated[str | None, typer.Option(
        help=f"Integration method override: {', '.join(METHODS)}.",
    )] = None,
    dt: Annotated[float | None, typer.Option(help="Integration step override, s.")] = None,
    duration: Annotated[float | None, typer.Option(help="Duration override, s.")] = None,
    no_animation: Annotated[bool, typer.Option(
        "--no-animation", help="Skip the animation.",
    )] = False,
    no_figures: Annotated[bool, typer.Option(
        "--no-figures", help="Skip the static figures (states, path, inputs, energy, tracking).",
    )] = False,
    fps: Annotated[float, typer.Option(help="Animation frame rate, frames/s.")] = 20.0,
    speed: Annotated[float | None, typer.Option(
        help="Real-time factor of the animation (simulated s per s) [default: real time, "
             "faster when the frame budget requires].",
    )] = None,
    video: Annotated[str, typer.Option(
        "--format", help="Animation format: gif (Pillow) or mp4 (imageio-ffmpeg).",
    )] = "gif",
    max_frames: Annotated[int, typer.Option(help="Most frames in the animation.")] = 200,
    figure_format: Annotated[str, typer.Option(
        "--figures", help="Format of the static figures: png, svg or pdf.",
    )] = "png",
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary or progress.")] = False,
) -> None:
    """Simulate a scenario; write trajectory.csv, run.json, states.png, path.png, the animation."""
    started = time.perf_counter()
    try:
        resolved, base = _load(scenario, method=method, dt=dt, duration=duration)
        spec = build_run(resolved, base)
        options = AnimationOptions(fps=fps, max_frames=max_frames, speed=speed)
        if video not in ("gif", "mp4"):
            raise ConfigError("--format", video, "gif or mp4")
        if figure_format not in ("png", "svg", "pdf"):
            raise ConfigError("--figures", figure_format, "png, svg or pdf")
    except ConfigError as error:
        raise _fail_config(error) from None
    folder = out if out is not None else Path("wmrsim-out") / resolved.name
    failure: SimulationError | None = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WmrsimWarning)
        try:
            trajectory = spec.run()
        except SimulationError as error:
            failure = error
            trajectory = error.trajectory
    simulated = time.perf_counter()
    for note in trajectory.warnings:
        errors.print(f"[yellow]warning:[/] {escape(note)}", highlight=False, soft_wrap=True)
    try:
        outputs = _write_outputs(trajectory, folder, animation=failure is None and not no_animation,
                                 options=options, quiet=quiet, video=video,
                                 figure_format=None if no_figures else figure_format,
                                 reference=spec.reference,
                                 wheels=None if spec.layout is None else spec.layout.geometry(),
                                 wheel_forces=None if spec.layout is None
                                 else spec.layout.wheel_forces(trajectory.extra))
        summary = run_summary(trajectory, spec.wrench if isinstance(spec.wrench, Wrench) else None)
        if spec.reference is not None:
            summary["tracking"] = error_summary(tracking_errors(trajectory, spec.reference))
        record = {
            "wmrsim_version": __version__,
            "scenario": resolved.model_dump(mode="json"),
            "method": trajectory.method,
            "frame": trajectory.frame,
            "status": trajectory.status,
            "message": trajectory.message,
            "warnings": list(trajectory.warnings),
            "rows": len(trajectory),
            "wall_time_s": {"simulation": simulated - started,
                            "total": time.perf_counter() - started},
            "summary": summary,
            "outputs": [*outputs, "run.json"],
        }
        with atomic_write(folder / "run.json") as stream:
            json.dump(record, stream, indent=2)
    except OSError as error:
        raise _fail_write(folder, error) from None
    if failure is not None:
        errors.print(f"[bold red]simulation failed:[/] {escape(str(failure))}", highlight=False,
                     soft_wrap=True)
        errors.print(f"partial trajectory ({len(trajectory)} rows) written to {folder}")
        raise typer.Exit(EXIT_SIMULATION_FAILED)
    if not quiet:
        _print_summary(trajectory, summary, time.perf_counter() - started)
        console.print(f"outputs in {folder}/: {', '.join(record['outputs'])}", highlight=False)


def _wheel_allocation(layout: WheelLayout, need: Any, folder: Path) -> dict[str, Any]:
    """Allocate the required wrench to the wheels; write ``wheel_torques.csv``; summarise.

    For wheels that cannot slide sideways the part of the wrench they cannot
    push (the lateral force of a differential drive) is the shortfall, which
    the ground supplies as long as the tyres grip.
    """
    allocations = [layout.allocate(tau) for tau in need.tau]
    torques = np.array([a.torques for a in allocations])
    shortfall = np.array([a.shortfall for a in allocations])
    saturated = np.array([a.saturated for a in allocations], dtype=float)
    names = [f"tau_w_{i + 1}" for i in range(len(layout))]
    write_table(folder / "wheel_torques.csv",
                np.column_stack([need.t, torques, shortfall, saturated]),
                ("t", *names, "short_Fx", "short_Fy", "short_Mz", "saturated"))
    return {"layout": layout.name, "peak_torque_Nm": np.abs(torques).max(axis=0).tolist(),
            "peak_shortfall": np.abs(shortfall).max(axis=0).tolist(),
            "saturated_fraction": float(saturated.mean())}


@app.command()
def inverse(
    scenario: Annotated[str, typer.Argument(help="Scenario file with a reference block.")],
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Output folder (default: wmrsim-out/NAME-inverse/).",
    )] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary.")] = False,
) -> None:
    """Inverse dynamics: the wrench that makes the robot follow the scenario's reference.

    Writes required_wrench.csv (t, desired pose, body and inertial wrench, power),
    required_wrench.png and inverse.json (peak and RMS of each component).
    """
    try:
        resolved, base = _load(scenario)
        spec = build_run(resolved, base)
        if spec.reference is None:
            raise ConfigError("reference", None, "a reference block (see docs/tracking.md)")
    except ConfigError as error:
        raise _fail_config(error) from None
    sim = resolved.simulation
    grid = TimeGrid.build(sim.duration, sim.dt, sim.output_dt)
    need = required_wrench(spec.robot, spec.reference, grid.output_times())
    folder = out if out is not None else Path("wmrsim-out") / f"{resolved.name}-inverse"
    record = {
        "wmrsim_version": __version__,
        "scenario": resolved.model_dump(mode="json"),
        "peak": {"body": need.peak.tolist(), "inertial": np.abs(need.tau_eta).max(axis=0).tolist()},
        "rms": {"body": need.rms.tolist(),
                "inertial": np.sqrt(np.mean(need.tau_eta**2, axis=0)).tolist()},
        "peak_power_W": float(np.abs(need.power).max()),
        "outputs": ["required_wrench.csv", "required_wrench.png", "inverse.json"],
    }
    if spec.layout is not None:
        record["wheels"] = _wheel_allocation(spec.layout, need, folder)
        record["outputs"].insert(2, "wheel_torques.csv")
    try:
        need.to_csv(folder / "required_wrench.csv")
        save_figure(plot_required_wrench(need.t, need.tau, need.tau_eta, resolved.name),
                    folder / "required_wrench.png")
        with atomic_write(folder / "inverse.json") as stream:
            json.dump(record, stream, indent=2)
    except OSError as error:
        raise _fail_write(folder, error) from None
    if not quiet:
        table = Table(title=f"{resolved.name}: required wrench at B")
        for column in ("component", "peak", "RMS"):
            table.add_column(column)
        for j, label in enumerate(("F_x (N)", "F_y (N)", "M_z (N m)")):
            table.add_row(label, f"{need.peak[j]:.4g}", f"{need.rms[j]:.4g}")
        console.print(table)
        console.print(f"outputs in {folder}/: {', '.join(record['outputs'])}", highlight=False)


@app.command("compare")
def compare_runs(
    runs: Annotated[list[str], typer.Argument(
        help="Run folders (with trajectory.csv) or trajectory files; the first is the reference.",
    )],
    out: Annotated[Path, typer.Option(
        "--out", "-o", help="Folder for compare.png and compare.json.",
    )] = Path("wmrsim-out/compare"),
) -> None:
    """Overlay several runs and print their largest differences from the first."""
    try:
        loaded = [load_run(run) for run in runs]
        result = compare(loaded)
    except ConfigError as error:
        raise _fail_config(error) from None
    table = Table(title=f"largest differences from {result.names[0]} "
                        f"over t = {result.t[0]:.4g} ... {result.t[-1]:.4g} s")
    table.add_column("channel")
    for name in result.names[1:]:
        table.add_column(name, justify="right")
    for j, channel in enumerate(result.channels):
        table.add_row(channel, *(f"{row[j]:.4g}" for row in result.max_difference))
    console.print(table)
    record = {"reference": result.names[0], "runs": list(result.names[1:]),
              "channels": list(result.channels),
              "max_difference": result.max_difference.tolist(),
              "t": [float(result.t[0]), float(result.t[-1])]}
    try:
        save_figure(plot_comparison(loaded), out / "compare.png")
        with atomic_write(out / "compare.json") as stream:
            json.dump(record, stream, indent=2)
    except OSError as error:
        raise _fail_write(out, error) from None


@app.command()
def report(
    run_dir: Annotated[Path, typer.Argument(help="A folder written by 'wmrsim run'.")],
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="The HTML file (default: RUN_DIR/report.html).",
    )] = None,
) -> None:
    """Write a self-contained, offline HTML report of a run: slider, play, linked plots."""
    try:
        path = write_report(run_dir, out)
    except ConfigError as error:
        raise _fail_config(error) from None
    except OSError as error:
        raise _fail_write(run_dir, error) from None
    console.print(f"report: {path}", highlight=False)


@app.command()
def scenarios(
    export: Annotated[str | None, typer.Option(
        help="Print this built-in scenario as YAML, a starting point for a file.",
    )] = None,
) -> None:
    """List the built-in scenarios (the lecture's reference runs)."""
    if export is not None:
        if export not in BUILTIN:
            raise _fail_config(ConfigError("--export", export, f"one of {', '.join(BUILTIN)}"))
        console.print(yaml.safe_dump(BUILTIN[export], sort_keys=False), end="", highlight=False)
        return
    table = Table(title="built-in scenarios")
    for column in ("name", "wrench (N, N, N m)", "viscous b", "duration (s)", "description"):
        table.add_column(column)
    for name, data in BUILTIN.items():
        table.add_row(name, str(data["input"]["wrench"]), str(data["friction"]["viscous"]),
                      str(data["simulation"]["duration"]), data["description"])
    console.print(table)
    console.print(f"default: {DEFAULT_SCENARIO}", highlight=False)


@app.command()
def check(
    scenario: Annotated[str, typer.Argument(help="Scenario file or built-in name.")],
) -> None:
    """Validate a scenario without running it."""
    try:
        resolved, base = _load(scenario)
        build_run(resolved, base)
    except ConfigError as error:
        raise _fail_config(error) from None
    sim = resolved.simulation
    console.print(f"ok: {resolved.name} ({sim.method}, dt = {sim.dt} s, "
                  f"duration = {sim.duration} s)", highlight=False)


def _print_version(value: bool) -> None:
    if value:
        console.print(f"wmrsim {__version__}")
        raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option(
        "--version", help="Print the version and exit.", callback=_print_version, is_eager=True,
    )] = False,
) -> None:
    """Dynamics of wheeled mobile robots: simulate, plot and animate scenario runs."""


def main() -> None:
    """Console-script entry point."""
    app()
