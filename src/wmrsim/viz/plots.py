"""Static figures of a :class:`~wmrsim.sim.trajectory.Trajectory`, as the lecture shows them.

The figures are built on :class:`matplotlib.figure.Figure` directly (no
pyplot state, no display needed) and written through
:func:`~wmrsim.io.formats.atomic_write`.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import wraps
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from matplotlib.figure import Figure

from wmrsim.io.formats import atomic_write
from wmrsim.sim.trajectory import Trajectory
from wmrsim.viz.drawing import (
    BODY_COLOUR,
    COMPONENT_COLOURS,
    EDGE_COLOUR,
    drawing_scale,
    footprint_corners,
    scale_note,
    wheel_outlines,
)

#: Most ticks per axis: creating tick artists is most of matplotlib's drawing time, so the
#: figures use a few (MaxNLocator's ``nbins``) and draw about a quarter faster.
TICK_BINS = 4

F = TypeVar("F", bound=Callable[..., Figure])


class InlineFigure(Figure):
    """A matplotlib figure that a Jupyter notebook shows inline (PNG), with or without pyplot
    and its inline backend."""

    def _repr_png_(self) -> bytes:
        import io

        buffer = io.BytesIO()
        self.savefig(buffer, format="png", dpi=72)
        return buffer.getvalue()


def lean_ticks(plot: F) -> F:
    """Give every axes of the figure ``plot`` returns at most :data:`TICK_BINS` tick intervals."""

    @wraps(plot)
    def wrapper(*args: object, **kwargs: object) -> Figure:
        figure = plot(*args, **kwargs)
        for ax in figure.axes:
            ax.locator_params(nbins=TICK_BINS)
        return figure

    return wrapper  # type: ignore[return-value]


#: Legend labels of the three wrench components.
WRENCH_LABELS = ("F_x (N)", "F_y (N)", "M_z (N m)")


def plot_components(ax: Any, t: np.ndarray, data: np.ndarray, labels: tuple[str, ...],
                    ylabel: str) -> None:
    """Each column of ``data`` (N, k) against ``t`` (s), in the component colours, labelled."""
    for j, label in enumerate(labels):
        ax.plot(t, data[:, j], color=COMPONENT_COLOURS[j], label=label)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")


@lean_ticks
def plot_states(trajectory: Trajectory) -> Figure:
    """Pose ``eta`` and body velocity ``zeta`` against time, one panel per component."""
    # fixed margins: a constrained layout costs more than the rest of the figure
    figure = InlineFigure(figsize=(10, 6))
    figure.subplots_adjust(left=0.07, right=0.985, bottom=0.09, top=0.92, wspace=0.32,
                           hspace=0.12)
    axes = figure.subplots(2, 3, sharex=True)
    labels = (
        ("x (m)", "y (m)", "psi (rad)"),
        ("u (m/s)", "v (m/s)", "r (rad/s)"),
    )
    rows = zip((trajectory.eta, trajectory.zeta), labels, strict=True)
    for row, (data, names) in enumerate(rows):
        for j, (ax, label) in enumerate(zip(axes[row], names, strict=True)):
            ax.plot(trajectory.t, data[:, j], color=COMPONENT_COLOURS[j])
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    title = trajectory.name or "run"
    figure.suptitle(f"{title}: pose and body velocity ({trajectory.method})")
    return figure


@lean_ticks
def plot_path(trajectory: Trajectory, snapshots: int = 8,
              wheels: np.ndarray | None = None) -> Figure:
    """The x-y path of B with footprint outlines and heading arrows at ``snapshots`` times.

    ``wheels`` (rows ``[x, y, beta, radius]``, see :meth:`WheelLayout.geometry`)
    draws the wheels on each footprint.
    """
    figure = InlineFigure(figsize=(7, 6), layout="constrained")
    ax = figure.subplots()
    eta = trajectory.eta
    ax.plot(eta[:, 0], eta[:, 1], color="tab:blue", lw=1.5, label="path of B")
    picks = np.unique(np.linspace(0, len(trajectory) - 1, max(snapshots, 2)).round().astype(int))
    scale = drawing_scale(trajectory.robot.footprint, eta)
    footprint = tuple(scale * np.asarray(trajectory.robot.footprint))
    corners = footprint_corners(footprint, eta[picks])
    for k, outline in enumerate(corners):
        ax.fill(outline[:, 0], outline[:, 1], facecolor=BODY_COLOUR, edgecolor=EDGE_COLOUR,
                alpha=0.5, lw=1.0, label=f"footprint{scale_note(scale)}" if k == 0 else None)
        if wheels is not None:
            for wheel in wheel_outlines(wheels, eta[picks[k]], scale):
                ax.fill(wheel[:, 0], wheel[:, 1], facecolor="0.2", edgecolor="0.1", lw=0.5)
    arrow = 0.5 * footprint[0]
    ax.quiver(eta[picks, 0], eta[picks, 1], arrow * np.cos(eta[picks, 2]),
              arrow * np.sin(eta[picks, 2]), angles="xy", scale_units="xy", scale=1.0,
              color="tab:red", width=0.004, label="heading (body x)")
    ax.plot(*eta[0, :2], "o", color="tab:green", label="start")
    ax.plot(*eta[-1, :2], "s", color="black", label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    ax.set_title(f"{trajectory.name or 'run'}: path, t = 0 ... {trajectory.t[-1]:.4g} s")
    return figure


def save_figure(figure: Figure, path: str | Path, dpi: int = 100) -> Path:
    """Save ``figure`` (format from the suffix: png, svg, pdf) without clobbering on failure."""
    path = Path(path)
    with atomic_write(path, "wb") as stream:
        figure.savefig(stream, format=path.suffix.lstrip(".") or "png", dpi=dpi)
    return path


@lean_ticks
def plot_tracking(trajectory: Trajectory, eta_d: np.ndarray, errors: np.ndarray) -> Figure:
    """Desired against actual path, and the tracking errors against time.

    Parameters
    ----------
    trajectory : Trajectory
    eta_d : ndarray (N, 3)
        The desired pose at ``trajectory.t``.
    errors : ndarray (N, 3)
        ``eta_d - eta`` with the heading wrapped (m, m, rad).
    """
    figure = InlineFigure(figsize=(11, 5))
    figure.subplots_adjust(left=0.07, right=0.98, bottom=0.11, top=0.9, wspace=0.3)
    path_ax, error_ax = figure.subplots(1, 2)
    path_ax.plot(eta_d[:, 0], eta_d[:, 1], "--", color="0.4", lw=1.5, label="desired")
    path_ax.plot(trajectory.eta[:, 0], trajectory.eta[:, 1], color="tab:blue", lw=1.5,
                 label="actual")
    path_ax.plot(*trajectory.eta[0, :2], "o", color="tab:green", label="start")
    path_ax.set_aspect("equal", adjustable="datalim")
    path_ax.set_xlabel("x (m)")
    path_ax.set_ylabel("y (m)")
    path_ax.grid(True, alpha=0.3)
    path_ax.legend(loc="best", fontsize="small")
    path_ax.set_title("path of B")
    plot_components(error_ax, trajectory.t, errors, ("e_x (m)", "e_y (m)", "e_psi (rad)"),
                    "tracking error eta_d - eta")
    error_ax.set_xlabel("t (s)")
    error_ax.set_title("tracking errors")
    figure.suptitle(f"{trajectory.name or 'run'}: tracking")
    return figure


@lean_ticks
def plot_required_wrench(t: np.ndarray, tau: np.ndarray, tau_eta: np.ndarray,
                         name: str = "") -> Figure:
    """The required wrench against time, body axes (top) and inertial axes (bottom)."""
    figure = InlineFigure(figsize=(10, 6))
    figure.subplots_adjust(left=0.08, right=0.98, bottom=0.09, top=0.92, hspace=0.15)
    body_ax, inertial_ax = figure.subplots(2, 1, sharex=True)
    for ax, data, frame in ((body_ax, tau, "body"), (inertial_ax, tau_eta, "inertial")):
        plot_components(ax, t, data, WRENCH_LABELS, f"{frame} axes")
    inertial_ax.set_xlabel("t (s)")
    figure.suptitle(f"{name or 'reference'}: required wrench at B")
    return figure


@lean_ticks
def plot_resimulation(t: np.ndarray, logged: np.ndarray, simulated: np.ndarray,
                      rms: dict[str, float], name: str = "") -> Figure:
    """The logged body velocities (points) against the identified model's re-simulation
    (lines) from the same start under the same inputs: u, v (m/s) and r (rad/s)."""
    figure = InlineFigure(figsize=(10, 7))
    figure.subplots_adjust(left=0.09, right=0.98, bottom=0.08, top=0.92, hspace=0.15)
    axes = figure.subplots(3, 1, sharex=True)
    every = max(1, len(t) // 400)
    for j, (ax, label) in enumerate(zip(axes, ("u (m/s)", "v (m/s)", "r (rad/s)"),
                                        strict=True)):
        ax.plot(t[::every], logged[::every, j], ".", color="0.55", markersize=3, label="log")
        ax.plot(t, simulated[:, j], color=COMPONENT_COLOURS[j], label="identified model")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small",
                  title=f"RMS {rms['uvr'[j]]:.3g}", title_fontsize="small")
    axes[-1].set_xlabel("t (s)")
    figure.suptitle(f"{name or 'log'}: re-simulation of the identified model")
    return figure


@lean_ticks
def plot_comparison(runs: list[Trajectory]) -> Figure:
    """Overlay of several runs: the paths, and eta and zeta against time."""
    figure = InlineFigure(figsize=(12, 7))
    figure.subplots_adjust(left=0.06, right=0.98, bottom=0.08, top=0.93, wspace=0.35,
                           hspace=0.3)
    grid = figure.add_gridspec(2, 4)
    path_ax = figure.add_subplot(grid[:, :2])
    axes = [figure.add_subplot(grid[i, 2 + j]) for i in range(2) for j in range(2)]
    for k, run in enumerate(runs):
        style = {"lw": 1.5, "ls": ("-", "--", ":", "-.")[k % 4], "label": run.name or f"run {k}"}
        path_ax.plot(run.eta[:, 0], run.eta[:, 1], **style)
        for ax, data in zip(axes, (run.eta[:, 2], run.zeta[:, 0], run.zeta[:, 1],
                                   run.zeta[:, 2]), strict=True):
            ax.plot(run.t, data, **style)
    path_ax.set_aspect("equal", adjustable="datalim")
    path_ax.set_xlabel("x (m)")
    path_ax.set_ylabel("y (m)")
    path_ax.grid(True, alpha=0.3)
    path_ax.legend(loc="best", fontsize="small")
    for ax, label in zip(axes, ("psi (rad)", "u (m/s)", "v (m/s)", "r (rad/s)"), strict=True):
        ax.set_ylabel(label)
        ax.set_xlabel("t (s)")
        ax.grid(True, alpha=0.3)
    figure.suptitle("comparison of runs")
    return figure


#: Per-wheel signals the inputs figure draws when a run has them: prefix, axis label, unit.
WHEEL_PANELS = (("tau_w_", "wheel torques", "N m"), ("voltage_", "motor voltages", "V"),
                ("current_", "motor currents", "A"))


@lean_ticks
def plot_inputs(trajectory: Trajectory) -> Figure:
    """The applied wrench in body axes against time; wheel torques, and for motors their
    voltages and currents, when the run has them."""
    panels = [(label, unit, [key for key in trajectory.extra if key.startswith(prefix)])
              for prefix, label, unit in WHEEL_PANELS]
    panels = [panel for panel in panels if panel[2]]
    rows = 1 + len(panels)
    figure = InlineFigure(figsize=(10, 3.2 * rows + 0.6))
    figure.subplots_adjust(left=0.08, right=0.98, bottom=0.12 if rows == 1 else 0.08,
                           top=0.88 if rows == 1 else 0.92, hspace=0.25)
    axes = np.atleast_1d(figure.subplots(rows, 1, sharex=True))
    plot_components(axes[0], trajectory.t, trajectory.tau, WRENCH_LABELS,
                    "wrench at B, body axes")
    for ax, (label, unit, keys) in zip(axes[1:], panels, strict=True):
        for key in keys:
            ax.plot(trajectory.t, trajectory.extra[key], label=f"{key} ({unit})")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("t (s)")
    figure.suptitle(f"{trajectory.name or 'run'}: inputs")
    return figure


#: How the energy figure labels each work channel (J), with its colour.
WORK_LABELS = {
    "W_input": ("work of the input (the wheels' work for a wheel drive)", "tab:blue"),
    "W_viscous": ("work of viscous friction", "tab:red"),
    "W_tyres": ("tyre dissipation (rolling, skidding)", "tab:orange"),
    "W_electrical": ("electrical energy supplied", "tab:green"),
    "W_copper": ("copper loss (-R i^2)", "tab:brown"),
    "W_gearbox": ("gearbox loss", "tab:pink"),
}


@lean_ticks
def plot_energy(trajectory: Trajectory) -> Figure:
    """Kinetic energy, each work channel and the balance residual (J).

    The works are those the run integrated (:meth:`Trajectory.works`): the
    input's (or the wheels'), viscous friction, and for drives the tyres' and
    the motors' electrical energy and losses.
    """
    figure = InlineFigure(figsize=(10, 4.5))
    figure.subplots_adjust(left=0.08, right=0.98, bottom=0.12, top=0.88, wspace=0.25)
    balance, residual = figure.subplots(1, 2)
    energy = trajectory.kinetic_energy
    balance.plot(trajectory.t, energy - energy[0], color="black",
                 label="T(t) - T(0) (with the wheels' spin)")
    for name, values in trajectory.works().items():
        label, colour = WORK_LABELS.get(name, (name, None))
        balance.plot(trajectory.t, values, color=colour, label=label)
    balance.set_ylabel("energy (J)")
    residual.plot(trajectory.t, trajectory.energy_residual, color="tab:purple")
    residual.set_ylabel("residual T - T0 - W_input - W_viscous - W_tyres (J)")
    for ax in (balance, residual):
        ax.set_xlabel("t (s)")
        ax.grid(True, alpha=0.3)
    balance.legend(loc="best", fontsize="small")
    figure.suptitle(f"{trajectory.name or 'run'}: energy balance")
    return figure
