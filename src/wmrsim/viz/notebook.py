"""How a run shows itself in a Jupyter notebook: :meth:`Trajectory._repr_html_`.

A summary table (the run's name, method, status, duration, final pose and
velocity, energies and warnings, in SI units) beside a small path plot (PNG,
embedded), escaped so that no name or message can inject markup.
"""

from __future__ import annotations

import base64
import html
import io
from typing import Any

import numpy as np

from wmrsim.sim.summary import run_summary
from wmrsim.sim.trajectory import Trajectory

#: Positions beyond this (m) are not drawn: matplotlib cannot lay out such axes.
MAX_DRAWN = 1e12
#: Size of the path plot in the notebook, inches at 72 dpi.
PATH_SIZE = (4.2, 3.6)


def _row(name: str, value: Any) -> str:
    return f"<tr><th style='text-align:left'>{html.escape(name)}</th>" \
           f"<td style='text-align:left'>{html.escape(str(value))}</td></tr>"


def _triple(values: np.ndarray, units: tuple[str, str, str]) -> str:
    return ", ".join(f"{value:.4g} {unit}" for value, unit in zip(values, units, strict=True))


def summary_rows(trajectory: Trajectory) -> list[tuple[str, str]]:
    """The table's rows: what each is and its value with units."""
    rows = [("run", trajectory.name or "(unnamed)"),
            ("method", f"{trajectory.method or '?'} ({trajectory.frame} frame)"),
            ("status", trajectory.status + (f": {trajectory.message}" if trajectory.message
                                            else "")),
            ("stored rows", f"{len(trajectory):,}" + (
                f", t = {trajectory.t[0]:.4g} ... {trajectory.t[-1]:.4g} s"
                if len(trajectory) else ""))]
    if len(trajectory):
        rows += [("final pose (x, y, psi)", _triple(trajectory.eta[-1], ("m", "m", "rad"))),
                 ("final velocity (u, v, r)", _triple(trajectory.zeta[-1],
                                                      ("m/s", "m/s", "rad/s")))]
        energy = run_summary(trajectory)["energy"]
        rows += [("kinetic energy", f"{energy['kinetic_start']:.4g} J → "
                                    f"{energy['kinetic_end']:.4g} J"),
                 ("work of the input, of friction", f"{energy['work_in']:.4g} J, "
                                                    f"{energy['work_friction']:.4g} J"),
                 ("energy balance residual", f"{energy['residual']:.3g} J")]
    if trajectory.extra:
        shown = ", ".join(list(trajectory.extra)[:8])
        rows.append(("signals", shown + (", ..." if len(trajectory.extra) > 8 else "")))
    rows += [("warning", warning) for warning in trajectory.warnings]
    return rows


def path_png(trajectory: Trajectory) -> bytes:
    """The path plot (:func:`~wmrsim.viz.plots.plot_path`, four snapshots) as PNG bytes."""
    from wmrsim.viz.plots import plot_path

    figure = plot_path(trajectory, snapshots=4)
    figure.set_size_inches(*PATH_SIZE)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=72)
    return buffer.getvalue()


def trajectory_html(trajectory: Trajectory) -> str:
    """The run as HTML: the summary table beside the path plot."""
    table = "".join(_row(name, value) for name, value in summary_rows(trajectory))
    picture = ""
    positions = trajectory.eta[:, :2]
    known = positions[np.all(np.isfinite(positions), axis=1)]
    if len(known) and np.abs(known).max() <= MAX_DRAWN:
        data = base64.b64encode(path_png(trajectory)).decode("ascii")
        picture = (f"<img alt='path of the run' style='max-width:320px' "
                   f"src='data:image/png;base64,{data}'/>")
    elif len(trajectory):
        picture = "<p>(no path plot: no finite position, or one beyond 1e12 m)</p>"
    return ("<div style='display:flex;gap:1em;align-items:flex-start'>"
            f"<table>{table}</table>{picture}</div>")
