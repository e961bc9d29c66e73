"""The ``wmrsim`` command line: parse the arguments, call one library function, print.

Each command calls one function of :mod:`wmrsim.commands` (or of the library
for ``check``, ``report`` and ``scenarios``), prints what it returns and sets
the exit code: 0 success, 1 outputs could not be written, 2 bad input, 3 the
simulation failed (the partial trajectory is still written; for ``identify``, a fit that
is no body), 4 a sweep interrupted by the loss of its cluster (the chunks written are
kept, and the ``--resume`` command is printed), 128 + the signal when stopped by one. The library is
imported inside each command, so ``wmrsim --help`` and ``wmrsim check`` never
load SciPy, matplotlib or numba.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from wmrsim.errors import MAX_LISTED, ConfigError, ConfigErrors, OutputError

if TYPE_CHECKING:
    from wmrsim.commands.run import RunOutcome

EXIT_OK, EXIT_WRITE_FAILED, EXIT_BAD_INPUT, EXIT_SIMULATION_FAILED = 0, 1, 2, 3
#: The methods, listed in ``--help`` (kept in step with wmrsim.sim.integrators.METHODS by a test).
METHOD_NAMES = ("semi-implicit-euler", "euler", "rk4", "rk45", "rk23", "dop853", "radau", "bdf",
                "lsoda")
#: Library argument names and the options of this command line that set them.
FLAGS = {"figure_format": "--figures", "video_format": "--format", "fps": "--fps",
         "max_frames": "--max-frames", "speed": "--speed", "out": "--out"}

app = typer.Typer(
    name="wmrsim",
    help="Dynamics of wheeled mobile robots: simulate, plot and animate scenario runs.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain help: no "<bool>" on flags, brackets printed as written
)
# user text (names, paths, values) is printed as written: no markup, no ":emoji:" codes
console = Console(emoji=False, highlight=False)
errors = Console(stderr=True, emoji=False, highlight=False)


def _fail_config(error: ConfigError, typed: dict[str, str] | None = None) -> typer.Exit:
    """Print ``error`` (each of several), naming the option the user typed where it set
    the key (:data:`FLAGS`, and ``typed``: keys the command's options overrode)."""
    flags = FLAGS | (typed or {})
    issues = error.errors if isinstance(error, ConfigErrors) else [error]
    for issue in issues[:MAX_LISTED]:
        if issue.path in flags:
            issue = ConfigError(flags[issue.path], issue.value, issue.expected)
        errors.print(f"[bold red]error:[/] {escape(str(issue))}", highlight=False, soft_wrap=True)
    if len(issues) > MAX_LISTED:
        errors.print(f"... and {len(issues) - MAX_LISTED} more errors", highlight=False)
    return typer.Exit(EXIT_BAD_INPUT)


def _progress(what: str, counted: str | None = None, show: bool = True) -> Any:
    """A progress display on stderr for long work: ``what``, then a bar with the count of
    ``counted`` things done of their total (``?`` while it is unknown) and the time left,
    or, without ``counted``, a spinner, the stage (the task's description) and the time
    spent. Only on a terminal (a log or a pipe gets no cursor tricks and no blank line),
    and gone when the work ends."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = ((TextColumn(what), BarColumn(), MofNCompleteColumn(), TextColumn(counted),
                TimeRemainingColumn()) if counted is not None else
               (SpinnerColumn(), TextColumn(f"{what} {{task.description}}"),
                TimeElapsedColumn()))
    return Progress(*columns, console=errors, transient=True,
                    disable=not (show and errors.is_terminal))


def _fail_write(error: OutputError) -> typer.Exit:
    errors.print(f"[bold red]error:[/] {escape(str(error))}", soft_wrap=True)
    return typer.Exit(EXIT_WRITE_FAILED)


def _print_summary(outcome: RunOutcome) -> None:
    trajectory, summary = outcome.trajectory, outcome.record.summary
    table = Table(title=f"{trajectory.name}: {trajectory.message}", show_header=True)
    table.add_column("quantity")
    table.add_column("value", justify="right")
    final = summary["final"]
    table.add_row("final time (s)", f"{final['t']:.6g}")
    table.add_row("final pose x, y (m), psi (rad)", ", ".join(f"{v:.6g}" for v in final["eta"]))
    table.add_row("final velocity u, v (m/s), r (rad/s)",
                  ", ".join(f"{v:.6g}" for v in final["zeta"]))
    steady = summary["steady_state"]
    if steady is not None and "none" in steady:
        table.add_row("steady state", steady["none"])
    elif steady is not None:
        table.add_row("steady state u, v, r", ", ".join(f"{v:.6g}" for v in steady["zeta"]))
        table.add_row("distance from steady state", f"{steady['distance']:.3g}")
        if steady["radius"] is not None:
            table.add_row("steady path radius (m)", f"{steady['radius']:.6g}")
    energy = summary["energy"]
    table.add_row("kinetic energy start -> end (J)",
                  f"{energy['kinetic_start']:.6g} -> {energy['kinetic_end']:.6g}")
    table.add_row("work in (the wheels' for a wheel drive), viscous friction (J)",
                  f"{energy['work_in']:.6g}, {energy['work_friction']:.6g}")
    if "work_tyres" in energy:
        table.add_row("tyre dissipation (J)", f"{energy['work_tyres']:.6g}")
    if "electrical_in" in energy:
        table.add_row("electrical in, copper, gearbox loss (J)",
                      f"{energy['electrical_in']:.6g}, {energy['copper_loss']:.6g}, "
                      f"{energy['gearbox_loss']:.6g}")
    table.add_row("energy residual (J)", f"{energy['residual']:.3g}")
    if "electrical_residual" in energy:
        table.add_row("electrical energy residual (J)", f"{energy['electrical_residual']:.3g}")
    if "tracking" in summary:
        for key in ("max", "rms"):
            values = ", ".join(f"{v:.3g}" for v in summary["tracking"][key])
            table.add_row(f"tracking error {key}: x, y (m), psi (rad)", values)
    table.add_row("wall time (s)", f"{outcome.wall_time:.3g}")
    console.print(table)


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(
        help="Scenario file (.yaml/.json) or built-in name; see 'wmrsim scenarios'.",
    )] = "viscous-diagonal",
    out: Annotated[str | None, typer.Option(
        "--out", "-o", help="Output folder, replaced as a whole (default: wmrsim-out/NAME/, "
                            "NAME the file's stem or the built-in's name).",
    )] = None,
    method: Annotated[str | None, typer.Option(
        help=f"Integration method override: {', '.join(METHOD_NAMES)}.",
    )] = None,
    dt: Annotated[float | None, typer.Option(
        help="Integration step override, s (the file's output_dt is fitted to it).",
    )] = None,
    output_dt: Annotated[float | None, typer.Option(
        "--output-dt", help="Spacing of stored rows, s, a whole multiple of dt.",
    )] = None,
    duration: Annotated[float | None, typer.Option(help="Duration override, s.")] = None,
    no_animation: Annotated[bool, typer.Option(
        "--no-animation", help="Skip the animation.",
    )] = False,
    no_figures: Annotated[bool, typer.Option(
        "--no-figures", help="Skip the static figures (states, path, inputs, energy, tracking).",
    )] = False,
    fps: Annotated[float, typer.Option(help="Animation frame rate, frames/s.")] = 20.0,
    speed: Annotated[float | None, typer.Option(
        help="Real-time factor of the animation, simulated s per s (default: real time, "
             "faster when the frame budget requires).",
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
    """Simulate a scenario; write trajectory.csv, run.json, the figures and the animation."""
    from wmrsim.commands.run import OutputOptions, run_scenario
    from wmrsim.viz.animation import AnimationOptions

    overrides = {"method": method, "dt": dt, "duration": duration, "output_dt": output_dt}
    try:
        animation = AnimationOptions(fps=fps, max_frames=max_frames, speed=speed)  # checked
        asked = OutputOptions(figure_format=figure_format, animation=animation,
                              video_format=video)  # every option checked, also when unused
        outputs = replace(asked, figure_format=None if no_figures else figure_format,
                          animation=None if no_animation else animation)
        if no_animation or quiet:
            outcome = run_scenario(scenario, out=out, outputs=outputs, overrides=overrides)
        else:
            with _progress("animation", "frames") as bar:
                task = bar.add_task("frames", total=None)
                outcome = run_scenario(
                    scenario, out=out, outputs=outputs, overrides=overrides,
                    progress=lambda done, total: bar.update(task, completed=done, total=total))
    except ConfigError as error:  # a key an option overrode is named by the option
        raise _fail_config(error, {f"simulation.{key}": f"--{key.replace('_', '-')}"
                                   for key, value in overrides.items()
                                   if value is not None}) from None
    except OutputError as error:
        raise _fail_write(error) from None
    for note in outcome.record.notes:
        errors.print(f"note: {escape(note)}", highlight=False, soft_wrap=True)
    for note in outcome.trajectory.warnings:
        errors.print(f"[yellow]warning:[/] {escape(note)}", highlight=False, soft_wrap=True)
    if outcome.failure is not None:
        errors.print(f"[bold red]simulation failed:[/] {escape(str(outcome.failure))}",
                     highlight=False, soft_wrap=True)
        errors.print(f"partial trajectory ({len(outcome.trajectory)} rows) written to "
                     f"{escape(str(outcome.folder))}", highlight=False)
        raise typer.Exit(EXIT_SIMULATION_FAILED)
    if not quiet:
        _print_summary(outcome)
        console.print(f"outputs in {escape(str(outcome.folder))}/: "
                      f"{escape(', '.join(outcome.record.outputs))}", highlight=False)


@app.command()
def inverse(
    scenario: Annotated[str, typer.Argument(help="Scenario file with a reference block.")],
    out: Annotated[str | None, typer.Option(
        "--out", "-o", help="Output folder (default: wmrsim-out/NAME-inverse/).",
    )] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary.")] = False,
) -> None:
    """Inverse dynamics: the wrench that makes the robot follow the scenario's reference.

    Writes required_wrench.csv (t, desired pose, body and inertial wrench, power),
    required_wrench.png, wheel_torques.csv for a wheeled robot, and inverse.json
    (peak and RMS of each component).
    """
    from wmrsim.commands.inverse import inverse_scenario

    try:
        outcome = inverse_scenario(scenario, out=out)
    except ConfigError as error:
        raise _fail_config(error) from None
    except OutputError as error:
        raise _fail_write(error) from None
    if not quiet:
        table = Table(title=f"{outcome.name}: required wrench at B")
        for column in ("component", "peak", "RMS"):
            table.add_column(column)
        need = outcome.need
        for j, label in enumerate(("F_x (N)", "F_y (N)", "M_z (N m)")):
            table.add_row(label, f"{need.peak[j]:.4g}", f"{need.rms[j]:.4g}")
        console.print(table)
        console.print(f"outputs in {escape(str(outcome.folder))}/: "
                      f"{', '.join(outcome.record['outputs'])}", highlight=False)


#: Most runs compared in a table with a column each; more get a table of each channel's spread.
WIDE_COMPARE = 6


@app.command("compare")
def compare_runs(
    runs: Annotated[list[str], typer.Argument(
        help="Run folders (with trajectory.csv) or trajectory files; the first is the reference.",
    )],
    out: Annotated[str, typer.Option(
        "--out", "-o", help="Folder for compare.png and compare.json.",
    )] = "wmrsim-out/compare",
) -> None:
    """Overlay several runs and print their largest differences from the first."""
    from wmrsim.commands.compare import compare_runs as compare_folders

    try:
        outcome = compare_folders(runs, out=out)
    except ConfigError as error:
        raise _fail_config(error) from None
    except OutputError as error:
        raise _fail_write(error) from None
    import numpy as np

    result = outcome.result
    title = (f"largest differences from {escape(result.names[0])} over t = "
             f"{result.t[0]:.4g} ... {result.t[-1]:.4g} s")
    others = result.names[1:]
    if len(others) <= WIDE_COMPARE:  # a column per run
        table = Table(title=title)
        table.add_column("channel")
        for name in others:
            table.add_column(escape(name), justify="right")
        for j, channel in enumerate(result.channels):
            table.add_row(channel, *(f"{row[j]:.4g}" for row in result.max_difference))
    else:  # too many runs for a column each: each channel's spread over the runs
        table = Table(title=f"{title}, over {len(others)} runs (each run's: compare.json)")
        for column in ("channel", "median", "largest", "run with the largest"):
            table.add_column(column, justify="left" if column in ("channel", "run with the "
                                                                  "largest") else "right")
        differences = np.asarray(result.max_difference)
        for j, channel in enumerate(result.channels):
            worst = int(np.nanargmax(differences[:, j])) if np.any(
                np.isfinite(differences[:, j])) else 0
            table.add_row(channel, f"{np.nanmedian(differences[:, j]):.4g}",
                          f"{differences[worst, j]:.4g}", escape(others[worst]))
    console.print(table)
    for note in outcome.record["notes"]:
        errors.print(f"note: {escape(note)}", highlight=False, soft_wrap=True)
    console.print(f"outputs in {escape(str(outcome.folder))}/: "
                  f"{escape(', '.join(outcome.record['outputs']))}", highlight=False,
                  soft_wrap=True)


@app.command()
def sweep(
    spec: Annotated[str, typer.Argument(help="Sweep file (.yaml/.json); see docs/sweeps.md.")],
    out: Annotated[str, typer.Option(
        "--out", "-o", help="Results folder: results/part-NNNNN.parquet, manifest.json, "
                            "summary.csv, sobol.csv or morris.csv, plots/.",
    )] = "wmrsim-sweep",
    scheduler: Annotated[str, typer.Option(
        help="local (a Dask cluster of processes on this machine), serial (this process), "
             "or a Dask scheduler's address, e.g. tcp://10.0.0.5:8786.",
    )] = "local",
    workers: Annotated[int | None, typer.Option(
        help="Workers of the local cluster (default: one per core).",
    )] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Go on with the sweep in --out: skip its finished chunks.",
    )] = False,
    on_failure: Annotated[str, typer.Option(
        "--on-failure", help="Failed samples in a sensitivity design: refuse (no indices) or "
                             "drop their blocks (indices biased, with a warning).",
    )] = "refuse",
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the plots.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Run a parameter study on Dask: Parquet table, summary, sensitivity indices, plots.

    Exit codes: 0 done; 1 an output could not be written; 2 a bad sweep file, option or
    --out folder, or a --scheduler where no Dask scheduler answers; 3 failed samples stop
    the sensitivity analysis; 4 interrupted: the Dask cluster is gone (its scheduler, or
    every worker for a minute), the chunks written are kept and the message gives the
    --resume command; 128 + the signal after Ctrl-C or SIGTERM.
    """
    import pyarrow

    from wmrsim.commands.sweep import EXIT_INTERRUPTED, resume_command, sweep_study
    from wmrsim.studies.run import SweepInterrupted

    # this process only writes and reads chunks: the system allocator hands their memory
    # back, where Arrow's default pool keeps it (tens of MB of a driver's 200 MB budget)
    pyarrow.set_memory_pool(pyarrow.system_memory_pool())
    try:
        outcome = sweep_study(spec, out, scheduler=scheduler, workers=workers, resume=resume,
                              on_failure=on_failure, plots=not no_plots, progress=not quiet)
    except ConfigError as error:
        raise _fail_config(error) from None
    except SweepInterrupted as error:
        command = resume_command(spec, out, scheduler=scheduler, workers=workers,
                                 on_failure=on_failure, plots=not no_plots, progress=not quiet)
        errors.print(f"[bold red]sweep interrupted:[/] {escape(str(error))}. Once the cluster "
                     f"is back, go on with: {escape(command)}", highlight=False,
                     soft_wrap=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except OSError as error:
        raise _fail_write(OutputError(Path(out), error)) from None
    for note in outcome.notes:
        errors.print(f"[yellow]warning:[/] {escape(note)}", highlight=False, soft_wrap=True)
    status = ", ".join(f"{count:,} {name}" for name, count in outcome.status.items())
    console.print(f"{outcome.samples:,} samples ({status}) in {outcome.wall_time:.3g} s; "
                  f"outputs in {escape(str(outcome.folder))}/: "
                  f"{escape(', '.join(outcome.files))}", highlight=False, soft_wrap=True)
    if outcome.refused is not None:
        errors.print(f"[bold red]sensitivity analysis refused:[/] {escape(outcome.refused)}",
                     highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_SIMULATION_FAILED)


@app.command()
def report(
    run_dir: Annotated[str, typer.Argument(help="A folder written by 'wmrsim run'.")],
    out: Annotated[str | None, typer.Option(
        "--out", "-o", help="The HTML file (default: RUN_DIR/report.html).",
    )] = None,
) -> None:
    """Write a self-contained, offline HTML report of a run: slider, play, linked plots."""
    from wmrsim.viz.report import write_report

    try:
        path = write_report(run_dir, out)
    except ConfigError as error:
        raise _fail_config(error) from None
    except OSError as error:  # name the page that could not be written
        target = Path(run_dir) / "report.html" if out is None else Path(out)
        raise _fail_write(OutputError(target, error)) from None
    console.print(f"report: {escape(str(path))}", highlight=False)


@app.command()
def identify(
    log: Annotated[str, typer.Argument(help="The log: CSV or Parquet with t and the inputs "
                                            "and motion (docs/identification.md); a wmrsim "
                                            "trajectory.csv is one.")],
    out: Annotated[str | None, typer.Option(
        "--out", "-o", help="Output folder (default: wmrsim-out/STEM-identified).",
    )] = None,
    layout: Annotated[str | None, typer.Option(
        help="The wheels behind wheel-torque columns tau_w_k: differential, omni-3 or "
             "mecanum-4 (a wmrsim run's own come from its run.json).",
    )] = None,
    half_track: Annotated[float | None, typer.Option("--half-track", help="m.")] = None,
    half_wheelbase: Annotated[float | None, typer.Option("--half-wheelbase", help="m.")] = None,
    radius: Annotated[float | None, typer.Option(help="m, omni-3's wheel distance.")] = None,
    wheel_radius: Annotated[float | None, typer.Option("--wheel-radius", help="m.")] = None,
    wheel_inertia: Annotated[float | None, typer.Option(
        "--wheel-inertia", help="Each wheel's spin inertia with its rotor, kg m^2, if known.",
    )] = None,
    wrench: Annotated[bool, typer.Option(
        "--wrench", help="The inputs are the body wrench columns Fx, Fy, Mz.",
    )] = False,
    torque_constant: Annotated[float | None, typer.Option(
        "--torque-constant", help="N m/A: the inputs are motor currents current_k.",
    )] = None,
    gear_ratio: Annotated[float, typer.Option("--gear-ratio", help="With currents.")] = 1.0,
    efficiency: Annotated[float, typer.Option(help="Gearbox efficiency, with currents.")] = 1.0,
    friction: Annotated[str, typer.Option(
        help="viscous, or viscous+coulomb (with --smoothing).",
    )] = "viscous",
    smoothing: Annotated[float, typer.Option(
        help="eps of the Coulomb friction's smooth sign, m/s (rad/s for r).",
    )] = 0.01,
    method: Annotated[str, typer.Option(
        help="savgol or butterworth (derivatives, zero-phase) or integral (no derivatives).",
    )] = "savgol",
    cutoff: Annotated[float | None, typer.Option(
        help="Derivative filter cut-off, Hz (default: chosen from the log's spectrum).",
    )] = None,
    window: Annotated[int | None, typer.Option(
        help="The integral form's window, sampling intervals (even).",
    )] = None,
    bootstrap: Annotated[int, typer.Option(help="Bootstrap resamples (0: none).")] = 200,
    mu: Annotated[float | None, typer.Option(
        help="Ground friction coefficient, for a differential drive's no-slip check.",
    )] = None,
    odom_topic: Annotated[str | None, typer.Option(
        "--odom-topic", help="MCAP / rosbag2: the nav_msgs/Odometry topic (default /odom).",
    )] = None,
    joints_topic: Annotated[str | None, typer.Option(
        "--joints-topic", help="MCAP / rosbag2: the sensor_msgs/JointState topic whose "
                               "efforts are the wheel torques (default /joint_states).",
    )] = None,
    wrench_topic: Annotated[str | None, typer.Option(
        "--wrench-topic", help="MCAP / rosbag2: a geometry_msgs/WrenchStamped topic "
                               "(default /wrench).",
    )] = None,
    measured: Annotated[bool, typer.Option(
        "--measured", help="Fit the sensor columns (u_measured or u_odom, r_imu, "
                           "tau_w_k_measured, ...) of a run with a sensors: block.",
    )] = False,
) -> None:
    """Identify mass, inertia, centre of mass and friction, with intervals, from a log."""
    from wmrsim.commands.identify import identify_log

    # a short bootstrap takes well under a second
    bar = _progress("bootstrap", "resamples", show=bootstrap >= 500)
    task = bar.add_task("bootstrap", total=max(bootstrap, 1))
    try:
        with bar:
            outcome = identify_log(
                log, out=out, layout=layout, half_track=half_track,
                half_wheelbase=half_wheelbase, radius=radius, wheel_radius=wheel_radius,
                wheel_inertia=wheel_inertia, wrench=wrench, torque_constant=torque_constant,
                gear_ratio=gear_ratio, efficiency=efficiency, friction=friction,
                method=method, cutoff=cutoff, window=window, smoothing=smoothing,
                bootstrap=bootstrap, mu=mu,
                topics={key: value for key, value in (
                    ("odom", odom_topic), ("joints", joints_topic),
                    ("wrench", wrench_topic)) if value is not None} or None,
                measured=measured,
                progress=lambda done, total: bar.update(task, completed=done, total=total))
    except ConfigError as error:
        raise _fail_config(error) from None
    except OutputError as error:
        raise _fail_write(error) from None
    record = outcome.record
    table = Table(title=f"identified from {escape(log)} ({record['derivatives']['method']})")
    for column in ("parameter", "value", "95 % interval", "unit"):
        table.add_column(column, justify="right" if column != "parameter" else "left")
    from wmrsim.physics.regressor import COULOMB_UNITS, VISCOUS_UNITS

    rows = [("mass", ("kg",)), ("inertia", ("kg m^2",)), ("com", ("m", "m")),
            ("viscous", VISCOUS_UNITS), ("coulomb", COULOMB_UNITS),
            ("wheel_inertia", ("kg m^2",))]
    for key, units in rows:
        entry = record.get(key)
        if entry is None:
            continue
        values = entry["value"] if isinstance(entry["value"], list) else [entry["value"]]
        bounds = entry["ci95"] if isinstance(entry["value"], list) else [entry["ci95"]]
        for j, (value, bound) in enumerate(zip(values, bounds, strict=True)):
            name = key if len(values) == 1 else f"{key}[{j}]"
            unit = units[min(j, len(units) - 1)]
            if value is None:
                table.add_row(name, "not identifiable", "", unit)
            else:
                table.add_row(name, f"{value:.6g}", f"[{bound[0]:.4g}, {bound[1]:.4g}]", unit)
    console.print(table)
    rms = record["resimulation_rms"]
    if "failed" in rms:  # the identified model diverged on the log's own inputs
        resimulation = f"re-simulation failed: {escape(str(rms['failed']))}"
    else:
        resimulation = f"re-simulation RMS u {rms['u']:.3g} m/s, r {rms['r']:.3g} rad/s"
    console.print(f"cond(Y) (scaled) = {record['cond_Y']:.3g}; {resimulation}",
                  highlight=False)
    for name, why in record["unidentifiable"].items():
        errors.print(f"[yellow]not identifiable:[/] {escape(name)}: {escape(why)}",
                     highlight=False, soft_wrap=True)
    for note in outcome.problems:
        errors.print(f"[yellow]warning:[/] {escape(note)}", highlight=False, soft_wrap=True)
    console.print(f"outputs in {escape(str(outcome.folder))}/: {', '.join(record['outputs'])}",
                  highlight=False, soft_wrap=True)
    if outcome.failures:  # the outputs say why; no scenario of a body that is none
        errors.print(f"[bold red]identification failed:[/] {escape('; '.join(outcome.failures))}"
                     ": the log cannot tell the body's mass properties (log its velocities "
                     "and a motion that accelerates and turns; wmrsim excite designs one); "
                     "no identified.yaml written", highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_SIMULATION_FAILED)


@app.command()
def derive(
    method: Annotated[str, typer.Option(help="lagrange or newton-euler.")] = "lagrange",
    frame: Annotated[str, typer.Option(help="body, or inertial (adds D_eta, n_eta).")] = "body",
    format: Annotated[str, typer.Option("--format", help="markdown or latex.")] = "markdown",
    out: Annotated[str | None, typer.Option(
        "--out", "-o", help="The document (default: derivation.md, or derivation.tex with "
                            "--format latex).",
    )] = None,
    point_masses: Annotated[int, typer.Option(
        "--point-masses", help="Point masses m_k at body positions (x_k, y_k) to add (0-4; "
                               "Lagrange's with 4 and wheels takes up to a minute).",
    )] = 0,
    viscous: Annotated[bool, typer.Option(help="Add the viscous friction B zeta.")] = False,
    wheels: Annotated[str | None, typer.Option(
        help="Add the spin inertia J_i of a preset layout's wheels (differential, "
             "skid-steer-4, omni-3, mecanum-4; its default dimensions).",
    )] = None,
) -> None:
    """Derive the equations of motion symbolically and write them as a document."""
    from wmrsim.teach.symbolic import write_derivation

    if out is None:
        out = "derivation.tex" if format == "latex" else "derivation.md"
    try:
        if not out.strip():
            raise ConfigError("--out", out, "a file name (it is empty)")
        try:
            with _progress("deriving") as bar:
                task = bar.add_task("", total=None)
                write_derivation(out, method, frame, format, point_masses=point_masses,
                                 viscous=viscous, wheels=wheels, progress=lambda stage:
                                 bar.update(task, description=stage))
        except ConfigError as error:
            flag = {"path": "--out", "layout": "--wheels", "wheels": "--wheels",
                    "point_masses": "--point-masses", "format": "--format",
                    "method": "--method", "frame": "--frame"}.get(error.path)
            if flag is not None:
                raise ConfigError(flag, error.value, error.expected) from None
            raise
    except ConfigError as error:
        raise _fail_config(error) from None
    except OSError as error:
        raise _fail_write(OutputError(Path(out), error)) from None
    console.print(f"derivation by {method} ({frame} frame): {escape(out)}", highlight=False)


@app.command()
def excite(
    scenario: Annotated[str | None, typer.Argument(
        help="A scenario file (or built-in name) with the robot to excite; or give --layout.",
    )] = None,
    limits: Annotated[str | None, typer.Option(
        help="Peak wheel torque, N m (one, or one per wheel, comma-separated); for a body "
             "without wheels F_x,F_y,M_z (N, N, N m).",
    )] = None,
    speed_limit: Annotated[float | None, typer.Option(
        "--speed-limit", help="The wheels' largest spin rate, rad/s (a free body: m/s; "
                              "default: the rims, or the body, at 2 m/s).",
    )] = None,
    duration: Annotated[float, typer.Option(help="s, one period of the base frequency.")] = 20.0,
    harmonics: Annotated[int, typer.Option(help="Harmonics per channel.")] = 5,
    base_frequency: Annotated[float | None, typer.Option(
        "--base-frequency", help="Hz (default 1 / duration).",
    )] = None,
    rate: Annotated[float, typer.Option(help="Samples per second of the table, Hz.")] = 100.0,
    friction: Annotated[str, typer.Option(help="viscous or viscous+coulomb.")] = "viscous",
    evaluations: Annotated[int, typer.Option(help="Simulations the search may spend.")] = 300,
    seed: Annotated[int, typer.Option(help="Of the random starts.")] = 0,
    layout: Annotated[str | None, typer.Option(
        help="Without a scenario: differential, omni-3 or mecanum-4.",
    )] = None,
    half_track: Annotated[float | None, typer.Option("--half-track", help="m.")] = None,
    half_wheelbase: Annotated[float | None, typer.Option("--half-wheelbase", help="m.")] = None,
    radius: Annotated[float | None, typer.Option(help="m, omni-3's wheel distance.")] = None,
    wheel_radius: Annotated[float | None, typer.Option("--wheel-radius", help="m.")] = None,
    mass: Annotated[float | None, typer.Option(help="Nominal mass, kg (with --layout).")] = None,
    inertia: Annotated[float | None, typer.Option(
        help="Nominal yaw inertia, kg m^2 (with --layout).",
    )] = None,
    out: Annotated[str | None, typer.Option(
        "--out", "-o", help="Output folder (default: wmrsim-out/NAME-excitation).",
    )] = None,
) -> None:
    """Design wheel torques (or a wrench) that identify the robot well: a table input."""
    from wmrsim.commands.excite import excite as design

    try:
        values = None
        if limits is not None:
            try:
                values = [float(item) for item in limits.split(",")]
            except ValueError:
                raise ConfigError("--limits", limits, "numbers separated by commas") from None
        with _progress("excitation search", "simulations") as bar:
            task = bar.add_task("search", total=None)
            outcome = design(scenario, out=out, layout=layout, half_track=half_track,
                             half_wheelbase=half_wheelbase, radius=radius,
                             wheel_radius=wheel_radius, mass=mass, inertia=inertia,
                             limits=values, speed_limit=speed_limit, duration=duration,
                             harmonics=harmonics, base_frequency=base_frequency, rate=rate,
                             friction=friction, evaluations=evaluations, seed=seed,
                             progress=lambda done, total: bar.update(task, completed=done,
                                                                     total=total))
    except ConfigError as error:
        raise _fail_config(error) from None
    except OutputError as error:
        raise _fail_write(error) from None
    record = outcome.record
    unit = "rad/s" if record["columns"][0].startswith("tau_w") else "m/s"
    console.print(f"cond(Y) {record['condition']:.3g} (best random start "
                  f"{record['start_condition']:.3g}) after {record['evaluations']} "
                  f"simulations; peak speed {record['peak_speed']:.3g} {unit} (limit "
                  f"{record['speed_limit']:.3g} {unit}); outputs in "
                  f"{escape(str(outcome.folder))}/: {', '.join(record['outputs'])}",
                  highlight=False, soft_wrap=True)


@app.command()
def export(
    run: Annotated[str, typer.Argument(help="A folder written by 'wmrsim run' (or its "
                                            "trajectory.csv).")],
    format: Annotated[str, typer.Option(
        "--format", help="mcap (ROS 2 messages; Foxglove, ros2 bag), rosbag2 (a bag folder) "
                         "or parquet (the table with the run's record).",
    )] = "mcap",
    out: Annotated[str | None, typer.Option(
        "--out", "-o", help="The file or bag folder (default: beside the run folder).",
    )] = None,
    storage: Annotated[str, typer.Option(
        help="rosbag2 storage: sqlite3 or mcap.",
    )] = "sqlite3",
) -> None:
    """Export a run for robotics tools: MCAP, rosbag2 or Parquet (docs/export.md)."""
    from wmrsim.commands.export import export_run

    try:
        outcome = export_run(run, format, out=out, storage=storage)
    except ConfigError as error:
        raise _fail_config(error) from None
    except OutputError as error:
        raise _fail_write(error) from None
    for note in outcome.notes:
        errors.print(f"[yellow]warning:[/] {escape(note)}", highlight=False, soft_wrap=True)
    topics = f" ({', '.join(outcome.topics)})" if outcome.topics else ""
    console.print(f"{outcome.rows:,} rows as {outcome.format}{topics}: "
                  f"{escape(str(outcome.path))}", highlight=False, soft_wrap=True)


@app.command("import-urdf")
def import_urdf(
    urdf: Annotated[str, typer.Argument(help="The robot's URDF (or .xacro) file.")],
    base_link: Annotated[str | None, typer.Option(
        "--base-link", help="The base link (default: base_link, else the URDF's root).",
    )] = None,
    reference: Annotated[str, typer.Option(
        help="Where B goes: axle (the drive axle's midpoint, the wheels' centroid for four) "
             "or base-link (its origin; omni-3 and mecanum-4 only).",
    )] = "axle",
    layout: Annotated[str | None, typer.Option(
        help="differential, skid-steer-4, omni-3 or mecanum-4 (the first two are inferred).",
    )] = None,
    wheel_radius: Annotated[float | None, typer.Option(
        "--wheel-radius", help="Wheel radius in m, for wheels drawn as meshes.",
    )] = None,
    wheel_joints: Annotated[str | None, typer.Option(
        "--wheel-joints", help="The drive wheels' joints, comma-separated (default: every "
                               "continuous joint with a horizontal axis on the base).",
    )] = None,
    xacro_arg: Annotated[list[str] | None, typer.Option(
        "--xacro-arg", help="NAME:=VALUE for a xacro file (repeat for several).",
    )] = None,
    repair_inertia: Annotated[bool, typer.Option(
        "--repair-inertia", help="Replace each inertia tensor no body can have (a negative "
                                 "moment, the triangle inequality broken) by the nearest "
                                 "valid one, saying by how much.",
    )] = False,
    out: Annotated[str | None, typer.Option(
        "--out", "-o", help="Write the scenario here (default: standard output).",
    )] = None,
) -> None:
    """Import a URDF robot as a scenario: merged body, wheel layout, each number's source."""
    import sys

    from wmrsim.io.urdf import load

    try:
        arguments = {}
        for item in xacro_arg or []:
            name, separator, value = item.partition(":=")
            if not separator or not name:
                raise ConfigError("--xacro-arg", item, "NAME:=VALUE")
            arguments[name] = value
        joints = None if wheel_joints is None else [
            name.strip() for name in wheel_joints.split(",") if name.strip()]
        try:
            imported = load(urdf, base_link=base_link, reference=reference, layout=layout,
                            wheel_radius=wheel_radius, wheel_joints=joints,
                            xacro_args=arguments or None, repair_inertia=repair_inertia)
        except ConfigError as error:  # the library's keywords are this command's options
            from wmrsim.commands.options import as_option

            raise as_option(error, ("base_link", "reference", "layout", "wheel_radius",
                                    "wheel_joints")) from None
        text = imported.to_yaml()
        if out is not None:
            from wmrsim.io.urdf import write_scenario

            try:
                write_scenario(out, text)
            except OSError as error:
                raise _fail_write(OutputError(Path(out), error)) from None
    except ConfigError as error:
        raise _fail_config(error) from None
    for note in imported.warnings[:MAX_LISTED]:
        errors.print(f"[yellow]warning:[/] {escape(note)}", highlight=False, soft_wrap=True)
    if len(imported.warnings) > MAX_LISTED:
        errors.print(f"[yellow]warning:[/] ... and {len(imported.warnings) - MAX_LISTED} more "
                     "(in the scenario's comments)", highlight=False)
    if out is None:
        sys.stdout.write(text)
        sys.stdout.flush()
    from wmrsim.errors import short_path

    wheels = ", ".join(short_path(wheel.joint) for wheel in imported.wheels)
    errors.print(escape(f"{imported.scenario['name']}: {imported.robot.mass:.6g} kg, "
                        f"I_cz {imported.robot.inertia:.6g} kg m^2, "
                        f"{imported.layout.name} wheels {wheels}"
                        + (f"; written to {out}" if out is not None else "")),
                 highlight=False, soft_wrap=True)


@app.command()
def scenarios(
    export: Annotated[str | None, typer.Option(
        help="Print this built-in scenario as YAML, a starting point for a file.",
    )] = None,
) -> None:
    """List the built-in scenarios (the lecture's reference runs)."""
    from wmrsim.io.builtin import BUILTIN, DEFAULT_SCENARIO, export_builtin

    if export is not None:
        try:
            text = export_builtin(export)
        except ConfigError as error:
            raise _fail_config(ConfigError("--export", error.value, error.expected)) from None
        console.print(escape(text), end="", highlight=False)
        return
    from rich import box

    # narrow columns of short numbers, so that the description keeps most of 80 columns
    table = Table(title="built-in scenarios", box=box.SIMPLE_HEAD, pad_edge=False)
    table.add_column("name", no_wrap=True)
    table.add_column("wrench\nN, N, N m", no_wrap=True)
    table.add_column("b\nN s/m", no_wrap=True, justify="right")
    table.add_column("time\ns", no_wrap=True, justify="right")
    table.add_column("description", ratio=1, overflow="fold")
    for name, data in BUILTIN.items():
        table.add_row(name, ", ".join(f"{value:g}" for value in data["input"]["wrench"]),
                      f"{data['friction']['viscous']:g}",
                      f"{data['simulation']['duration']:g}", data["description"])
    console.print(table)
    console.print(f"default: {DEFAULT_SCENARIO}", highlight=False)


@app.command()
def check(
    scenario: Annotated[str, typer.Argument(help="Scenario file or built-in name.")],
) -> None:
    """Validate a scenario without running it."""
    from wmrsim.io.scenario import prepare_run

    try:
        resolved, _ = prepare_run(scenario)
    except ConfigError as error:
        raise _fail_config(error) from None
    sim = resolved.simulation
    console.print(f"ok: {escape(resolved.name)} ({sim.method}, dt = {sim.dt} s, "
                  f"duration = {sim.duration} s)", highlight=False)


def _print_version(value: bool) -> None:
    if value:
        from wmrsim._version import version

        console.print(f"wmrsim {version()}")
        raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option(
        "--version", help="Print the version and exit.", callback=_print_version, is_eager=True,
    )] = False,
) -> None:
    """Dynamics of wheeled mobile robots: simulate, plot and animate scenario runs."""


class Interrupted(BaseException):
    """Ctrl-C or a termination signal, raised past the command-line framework so the
    library's cleanup runs; ``code`` is the exit status (128 + the signal's number)."""

    def __init__(self, code: int = 130) -> None:
        super().__init__(code)
        self.code = code


def _interrupt(signum: int, frame: Any) -> None:
    raise Interrupted(128 + signum)


#: The start of the kernels' note that their cache has no writable folder
#: (wmrsim.sim.kernels.NO_CACHE_NOTE; a test holds the two together).
NO_CACHE_START = "numba finds no writable folder"


def _show_note(message: Any, category: Any, filename: str, lineno: int, file: Any = None,
               line: Any = None) -> None:
    """A library warning the command line lets through, printed as one note line."""
    errors.print(f"note: {escape(str(message))}", highlight=False, soft_wrap=True)


#: The signals that end a command cleanly: Ctrl-C, kill (SIGTERM), a closed terminal (SIGHUP).
STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


def main() -> Any:
    """Console-script entry point.

    Ctrl-C, SIGTERM and SIGHUP end a command with exit code 128 + the signal
    (130, 143, 129) and leave earlier outputs untouched (a run folder being
    written is removed, the old one kept). Library warnings are not printed:
    wmrsim's own are kept with the run and printed by the command.
    """
    import signal
    import sys
    import warnings

    warnings.simplefilter("ignore")
    # but the one line on compiled kernels that cannot be cached on disk, as a note
    warnings.filterwarnings("always", message=NO_CACHE_START)
    shown = warnings.showwarning
    warnings.showwarning = _show_note
    previous = {}
    for name in STOP_SIGNALS:
        number = getattr(signal, name, None)
        if number is not None:
            previous[number] = signal.signal(number, _interrupt)
    try:
        return app()
    except Interrupted as stop:
        errors.print("interrupted: earlier outputs are untouched", highlight=False)
        sys.exit(stop.code)
    except OSError as error:  # a last resort: every command handles its own files' errors
        errors.print(f"[bold red]error:[/] {escape(str(error))}", highlight=False,
                     soft_wrap=True)
        sys.exit(EXIT_WRITE_FAILED)
    finally:
        warnings.showwarning = shown
        for number, handler in previous.items():
            signal.signal(number, handler)
