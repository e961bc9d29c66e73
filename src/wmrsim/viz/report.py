"""A self-contained interactive report of a run: one HTML file that works offline.

``wmrsim report RUN_DIR`` reads the run's ``run.json`` and ``trajectory.csv``
(and ``tracking.csv`` when present) and writes ``report.html``. The charts are
Plotly's, its script embedded, so the page needs no network:

- the path of B with the robot drawn as the animation draws it — footprint,
  wheels, heading, centre of mass and the force at B — moved by a time slider
  and a play button, and the desired path of a tracking run;
- time plots with axes and units, hover read-outs and zoom: the pose and body
  velocity, the wrench at B, the wheel signals a wheeled run carries (torques,
  spin rates, lateral forces, motor currents and voltages, ...) and a tracking
  run's errors; a cursor on each follows the slider, hovering a plot moves the
  robot to that time, and zooming the time axis narrows the slider to the window;
- the run's parameters.

``report.html#t=12.5`` opens the page at t = 12.5 s with the read-outs shown.
The robot's outlines come from :mod:`wmrsim.viz.drawing`, computed here for
each embedded sample, so the page only picks them.
"""

from __future__ import annotations

import html
import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim.control.tracking import TRACKING_COLUMNS
from wmrsim.errors import ConfigError
from wmrsim.io.formats import (
    RUN_RECORD,
    TRAJECTORY_CSV,
    RunRecord,
    atomic_write,
    has_mark,
    output_path,
    owned_target,
    path_kind,
    read_table,
    read_trajectory,
)
from wmrsim.sim.trajectory import Trajectory, column_unit
from wmrsim.validation import strictly_increasing_times
from wmrsim.viz import drawing

#: Most samples embedded in the page; longer runs are thinned evenly.
MAX_SAMPLES = 2000
#: Decimals kept of the embedded numbers (m, s, SI): 10 um, and a smaller page.
DECIMALS = 6
#: Most wheel-signal panels drawn (in the order the run carries them).
MAX_SIGNAL_PANELS = 8
#: Each time panel's height, px.
PANEL_HEIGHT = 190


def _thin(count: int) -> np.ndarray:
    return np.unique(np.linspace(0, count - 1, min(count, MAX_SAMPLES)).round().astype(int))


def _numbers(values: Any) -> Any:
    """Rows for JSON, rounded; a non-finite value as null (the charts draw a gap there)."""
    values = np.asarray(values, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):  # no rounding where it would overflow
        values = np.where(np.abs(values) < 1e15, np.round(values, DECIMALS), values)
    return np.where(np.isfinite(values), values, None).tolist()


def _layout_of(record: RunRecord) -> Any:
    """The run's wheel layout from its scenario, or None (no wheels, or unreadable)."""
    if record.scenario.get("wheels") is None:
        return None
    from wmrsim.io.scenario import parse_scenario, wheels_of

    try:
        found = wheels_of(parse_scenario(record.scenario, source="run.json scenario"))
    except ConfigError:  # an edited run.json: the page goes without the wheels
        return None
    return None if found is None else found[0]


def robot_shapes(trajectory: Trajectory, footprint: tuple[float, float],
                 com: tuple[float, float], wheels: np.ndarray | None) -> dict[str, Any]:
    """The robot's outlines at each sample, in the inertial frame (m): the footprint, the
    wheels, the heading line, the centre of mass and the force arrow at B (its length
    ``force_scale`` m per N), magnified by ``scale`` on a long path as the figures do."""
    eta = np.where(np.isfinite(trajectory.eta), trajectory.eta, 0.0)
    scale = drawing.drawing_scale(footprint, eta)
    size = tuple(scale * np.asarray(footprint, dtype=float))
    body = drawing.footprint_corners(size, eta)
    c, s = np.cos(eta[:, 2]), np.sin(eta[:, 2])
    reach = 0.6 * size[0]
    heading = np.stack([eta[:, :2], eta[:, :2] + reach * np.column_stack([c, s])], axis=1)
    x_c, y_c = scale * np.asarray(com, dtype=float)
    centre = eta[:, :2] + np.column_stack([c * x_c - s * y_c, s * x_c + c * y_c])
    force = np.column_stack([c * trajectory.tau[:, 0] - s * trajectory.tau[:, 1],
                             s * trajectory.tau[:, 0] + c * trajectory.tau[:, 1]])
    peak = float(np.nanmax(np.hypot(force[:, 0], force[:, 1]), initial=0.0))
    force_scale = 0.8 * size[0] / peak if peak > 0 else 0.0
    arrow = np.stack([eta[:, :2], eta[:, :2] + force_scale * force], axis=1)
    shapes: dict[str, Any] = {"body": _numbers(body), "heading": _numbers(heading),
                              "com": _numbers(centre), "force": _numbers(arrow),
                              "scale": scale, "force_scale": force_scale, "wheels": None}
    if wheels is not None and len(wheels):
        outlines = np.array([drawing.wheel_outlines(wheels, pose, scale) for pose in eta])
        gaps = np.full((len(eta), len(wheels), 1, 2), np.nan)  # a break between wheels
        shapes["wheels"] = _numbers(np.concatenate([outlines, gaps], axis=2).reshape(
            len(eta), -1, 2))
    return shapes


def signal_panels(trajectory: Trajectory) -> list[tuple[str, str, list[str]]]:
    """The wheel signals a run carries, grouped by name (``tau_w_1``, ``tau_w_2``: one
    panel), with their units: ``(group, unit, columns)``."""
    groups: dict[str, list[str]] = {}
    for key in trajectory.extra:
        group = re.sub(r"_\d+$", "", key)
        groups.setdefault(group, []).append(key)
    return [(group, column_unit(keys[0]), keys)
            for group, keys in list(groups.items())[:MAX_SIGNAL_PANELS]]


def report_data(run_dir: str | Path) -> dict[str, Any]:
    """What the page embeds: the samples, the robot's outlines, the panels, the desired
    path, the parameters and the Plotly figures."""
    folder = Path(run_dir)
    expected = f"a folder written by 'wmrsim run' ({RUN_RECORD} and {TRAJECTORY_CSV})"
    if path_kind(folder / RUN_RECORD, "run", expected) != "file" \
            or path_kind(folder / TRAJECTORY_CSV, "run", expected) != "file":
        raise ConfigError("run", str(folder), f"a folder written by 'wmrsim run' ({RUN_RECORD} "
                          f"and {TRAJECTORY_CSV})")
    record = RunRecord.read(folder)
    full = read_trajectory(folder / TRAJECTORY_CSV)
    keep = _thin(len(full))
    trajectory = Trajectory(full.t[keep], full.eta[keep], full.zeta[keep], full.zeta_dot[keep],
                            full.tau[keep], extra={k: v[keep] for k, v in full.extra.items()})
    robot = record.scenario.get("robot", {})  # validated when the record was read
    footprint = tuple(robot.get("footprint", (0.6, 0.4)))
    com = tuple(robot.get("com", (0.0, 0.0)))
    layout = _layout_of(record)
    desired = errors = None
    tracking = folder / "tracking.csv"
    if tracking.is_file():
        _, table = read_table(tracking, TRACKING_COLUMNS, what="tracking table")
        strictly_increasing_times(f"{tracking}: t", table[:, 0], minimum=1)
        rows = _thin(table.shape[0])
        desired, errors = table[rows, 1:3], (table[rows, 0], table[rows, 4:7])
    shapes = robot_shapes(trajectory, footprint, com,
                          None if layout is None else layout.geometry())
    name = record.name or folder.name
    return {
        "name": name,
        "t": _numbers(trajectory.t),
        "shapes": shapes,
        "parameters": _parameters(record),
        "path": _path_figure(trajectory, desired, shapes, layout is not None),
        "time": _time_figure(trajectory, errors),
    }


def _parameters(record: RunRecord) -> list[list[str]]:
    scenario = record.scenario
    robot, simulation = scenario.get("robot", {}), scenario.get("simulation", {})
    rows = [
        ["mass", f"{robot.get('mass')} kg"],
        ["yaw inertia about C", f"{robot.get('inertia')} kg m^2"],
        ["centre of mass (x_bc, y_bc)", f"{robot.get('com')} m"],
        ["viscous friction", f"{scenario.get('friction', {}).get('viscous')} N s/m "
                             "(N m s/rad for r)"],
        ["wheels", str((scenario.get("wheels") or {}).get("layout", "none"))],
        ["method", str(record.method)],
        ["dt", f"{simulation.get('dt')} s"],
        ["duration", f"{simulation.get('duration')} s"],
        ["status", f"{record.status}: {record.message}"],
        ["wmrsim", str(record.wmrsim_version)],
    ]
    return [[html.escape(a), html.escape(b)] for a, b in rows]


#: Plotly's colours for x/u, y/v, psi/r (and the first three lines of every panel).
LINE_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")


def _path_figure(trajectory: Trajectory, desired: np.ndarray | None, shapes: dict[str, Any],
                 wheeled: bool) -> dict[str, Any]:
    """The x-y chart: the path, the desired path, and the robot's traces at the middle
    sample (the page moves them); returns the figure as Plotly JSON."""
    import plotly.graph_objects as go

    middle = (len(trajectory) - 1) // 2
    note = drawing.scale_note(shapes["scale"])
    figure = go.Figure()
    custom = np.column_stack([trajectory.t, trajectory.eta[:, 2]])
    figure.add_trace(go.Scatter(
        x=_numbers(trajectory.eta[:, 0]), y=_numbers(trajectory.eta[:, 1]), mode="lines",
        name="path of B", line={"color": LINE_COLOURS[0], "width": 1.5},
        customdata=_numbers(custom),
        hovertemplate="t = %{customdata[0]:.3f} s<br>x = %{x:.4f} m<br>y = %{y:.4f} m<br>"
                      "psi = %{customdata[1]:.4f} rad<extra></extra>"))
    if desired is not None:
        figure.add_trace(go.Scatter(
            x=_numbers(desired[:, 0]), y=_numbers(desired[:, 1]), mode="lines",
            name="desired path", line={"color": "#555", "width": 1.5, "dash": "dash"},
            hovertemplate="desired<br>x = %{x:.4f} m<br>y = %{y:.4f} m<extra></extra>"))
    body = np.array(shapes["body"][middle], dtype=float)
    drawn = "" if shapes["scale"] == 1.0 else f" (drawn x{shapes['scale']:g})"
    figure.add_trace(go.Scatter(x=body[:, 0], y=body[:, 1], mode="lines", fill="toself",
                                fillcolor=drawing.BODY_COLOUR, line={"color": drawing.EDGE_COLOUR},
                                name=f"robot{drawn}", hoverinfo="skip", meta="robot"))
    if wheeled and shapes["wheels"] is not None:
        wheels = np.array(shapes["wheels"][middle], dtype=float)
        figure.add_trace(go.Scatter(x=wheels[:, 0], y=wheels[:, 1], mode="lines",
                                    fill="toself", fillcolor="#333", line={"color": "#111"},
                                    name="wheels", hoverinfo="skip", meta="wheels"))
    heading = np.array(shapes["heading"][middle], dtype=float)
    figure.add_trace(go.Scatter(x=heading[:, 0], y=heading[:, 1], mode="lines",
                                line={"color": "#d62728", "width": 2}, name="heading (body x)",
                                hoverinfo="skip", meta="heading"))
    force = np.array(shapes["force"][middle], dtype=float)
    figure.add_trace(go.Scatter(
        x=force[:, 0], y=force[:, 1], mode="lines+markers", meta="force",
        marker={"symbol": "arrow", "angleref": "previous", "size": [0, 12],
                "color": "#9467bd"}, line={"color": "#9467bd", "width": 2},
        name=f"force at B ({shapes['force_scale']:.3g} m per N)", hoverinfo="skip"))
    centre = shapes["com"][middle]
    figure.add_trace(go.Scatter(x=[centre[0]], y=[centre[1]], mode="markers", meta="com",
                                marker={"color": "black", "size": 7}, name="centre of mass C",
                                hoverinfo="skip"))
    figure.update_layout(
        title=f"path{note}", height=560, margin={"l": 60, "r": 20, "t": 50, "b": 50},
        xaxis={"title": {"text": "x (m)"}, "constrain": "domain"},
        yaxis={"title": {"text": "y (m)"}, "scaleanchor": "x", "scaleratio": 1},
        legend={"orientation": "h", "y": -0.15}, hovermode="closest", template="plotly_white")
    return json.loads(figure.to_json())


def _time_figure(trajectory: Trajectory, errors: tuple[np.ndarray, np.ndarray] | None
                 ) -> dict[str, Any]:
    """The time plots (two columns, one shared time axis) with a cursor shape on each."""
    from plotly.subplots import make_subplots

    t = trajectory.t
    panels: list[tuple[str, list[tuple[str, np.ndarray, np.ndarray]]]] = []
    states = (("x", "m", trajectory.eta[:, 0]), ("u", "m/s", trajectory.zeta[:, 0]),
              ("y", "m", trajectory.eta[:, 1]), ("v", "m/s", trajectory.zeta[:, 1]),
              ("psi", "rad", trajectory.eta[:, 2]), ("r", "rad/s", trajectory.zeta[:, 2]))
    panels += [(f"{name} ({unit})", [(name, t, values)]) for name, unit, values in states]
    panels.append(("force at B (N)", [("F_x", t, trajectory.tau[:, 0]),
                                      ("F_y", t, trajectory.tau[:, 1])]))
    panels.append(("moment M_z (N m)", [("M_z", t, trajectory.tau[:, 2])]))
    for group, unit, keys in signal_panels(trajectory):
        label = f"{group} ({unit})" if unit else group
        panels.append((label, [(key, t, trajectory.extra[key]) for key in keys]))
    if errors is not None:
        times, values = errors
        panels.append(("position error (m)", [("e_x", times, values[:, 0]),
                                              ("e_y", times, values[:, 1])]))
        panels.append(("heading error (rad)", [("e_psi", times, values[:, 2])]))
    rows = (len(panels) + 1) // 2
    figure = make_subplots(rows=rows, cols=2, shared_xaxes="all", vertical_spacing=0.25 / rows,
                           horizontal_spacing=0.12, subplot_titles=[p[0] for p in panels])
    legends: dict[str, Any] = {}
    for k, (title, lines) in enumerate(panels):
        row, col = k // 2 + 1, k % 2 + 1
        unit = title[title.rfind("(") + 1:-1] if title.endswith(")") else ""
        legend = None
        if len(lines) > 1:  # a legend of its own in the panel's top right corner
            legend = "legend" if not legends else f"legend{len(legends) + 1}"
            axis = "" if k == 0 else str(k + 1)
            legends[legend] = {
                "x": figure.layout[f"xaxis{axis}"].domain[1],
                "y": figure.layout[f"yaxis{axis}"].domain[1], "xanchor": "right",
                "yanchor": "top", "orientation": "h", "font": {"size": 10},
                "bgcolor": "rgba(255, 255, 255, 0.7)"}
        for j, (name, times, values) in enumerate(lines):
            figure.add_trace({"type": "scatter", "x": _numbers(times), "y": _numbers(values),
                              "mode": "lines", "name": name, "showlegend": legend is not None,
                              **({"legend": legend} if legend else {}),
                              "line": {"color": LINE_COLOURS[j % len(LINE_COLOURS)],
                                       "width": 1.4},
                              "hovertemplate": f"{name} = %{{y:.5g}} {unit}<extra></extra>"},
                             row=row, col=col)
        figure.add_vline(x=float(t[(len(t) - 1) // 2]), line={"color": "#d62728", "width": 1},
                         row=row, col=col)
    for col in (1, 2):  # the time axis named under each column's last panel
        last = (len(panels) - col) // 2 + 1
        figure.update_xaxes(title_text="t (s)", row=last, col=col)
    figure.update_xaxes(hoverformat=".3f")  # the read-out's time, s
    figure.update_layout(height=PANEL_HEIGHT * rows + 80, hovermode="x unified",
                         margin={"l": 50, "r": 20, "t": 40, "b": 40}, template="plotly_white",
                         autosize=True, **legends)
    return json.loads(figure.to_json())


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><meta name="generator" content="wmrsim report">
<title>wmrsim report: __NAME__</title>
<style>
body { font-family: sans-serif; margin: 1.2em; color: #222; }
h1 { font-size: 1.3em; } .row { display: flex; flex-wrap: wrap; gap: 1.5em; }
.controls { margin: 0.6em 0; } .controls input[type=range] { width: min(460px, 70%); }
table { border-collapse: collapse; margin-top: 0.5em; }
td { border-bottom: 1px solid #eee; padding: 2px 8px; }
.row > div:first-child { flex: 0 1 560px; min-width: 320px; }
#path { width: 100%; } #time { flex: 1 1 640px; min-width: 400px; }
</style>
<script>__PLOTLY__</script>
</head>
<body>
<h1>wmrsim report: __NAME__</h1>
<div class="row">
 <div>
  <div id="path"></div>
  <div class="controls">
   <button id="play" type="button">play</button>
   <input id="slider" type="range" min="0" max="0" value="0">
   <span id="clock">t = 0 s</span>
  </div>
  <table id="parameters"></table>
 </div>
 <div id="time"></div>
</div>
<script id="data" type="application/json">__DATA__</script>
<script>
"use strict";
window.onerror = function (message) { document.body.dataset.error = String(message); };
const data = JSON.parse(document.getElementById("data").textContent);
const n = data.t.length, shapes = data.shapes;
const pathDiv = document.getElementById("path"), timeDiv = document.getElementById("time");
const config = { responsive: true, displaylogo: false };
const moving = {};  // the robot's traces by role, as the page draws them
data.path.data.forEach((trace, k) => { if (trace.meta) moving[trace.meta] = k; });
const cursors = data.time.layout.shapes.length;
const slider = document.getElementById("slider");
let low = 0, high = n - 1, current = 0;
slider.max = n - 1;
function column(points, k) { return points.map(p => p[k]); }
function draw(i) {
  current = i;
  const roles = [], xs = [], ys = [];
  for (const role of ["robot", "wheels", "heading", "force", "com"]) {
    if (!(role in moving)) continue;
    const points = role === "robot" ? shapes.body[i] : role === "com" ? [shapes.com[i]]
      : shapes[role][i];
    roles.push(moving[role]); xs.push(column(points, 0)); ys.push(column(points, 1));
  }
  Plotly.restyle(pathDiv, { x: xs, y: ys }, roles);
  const update = {};
  for (let k = 0; k < cursors; k++) { update["shapes[" + k + "].x0"] = data.t[i];
                                      update["shapes[" + k + "].x1"] = data.t[i]; }
  Plotly.relayout(timeDiv, update);
  document.getElementById("clock").textContent = "t = " + data.t[i].toFixed(2) + " s";
  slider.value = i;
}
function nearest(t) {
  let best = 0;
  for (let k = 1; k < n; k++) if (Math.abs(data.t[k] - t) < Math.abs(data.t[best] - t)) best = k;
  return best;
}
const table = document.getElementById("parameters");
for (const [key, value] of data.parameters) {
  const row = table.insertRow(); row.insertCell().innerHTML = key; row.insertCell().innerHTML = value;
}
Promise.all([Plotly.newPlot(pathDiv, data.path.data, data.path.layout, config),
             Plotly.newPlot(timeDiv, data.time.data, data.time.layout, config)]).then(() => {
  slider.addEventListener("input", () => draw(Number(slider.value)));
  timeDiv.on("plotly_hover", event => {  // hovering a time plot moves the robot there
    if (event.points.length) draw(nearest(event.points[0].x));
  });
  timeDiv.on("plotly_relayout", event => {  // zooming the time axis narrows the slider
    const a = event["xaxis.range[0]"], b = event["xaxis.range[1]"];
    if (a !== undefined && b !== undefined) { low = nearest(a); high = nearest(b); }
    else if (event["xaxis.autorange"]) { low = 0; high = n - 1; }
    else return;
    slider.min = low; slider.max = high;
    if (current < low || current > high) draw(low);
  });
  let timer = null;
  document.getElementById("play").addEventListener("click", function () {
    if (timer) { clearInterval(timer); timer = null; this.textContent = "play"; return; }
    this.textContent = "pause";
    timer = setInterval(() => {
      const span = high - low + 1, step = Math.max(1, Math.round(span / 300));
      draw(low + (current - low + step) % span);
    }, 40);
  });
  const hash = /t=([0-9.eE+-]+)/.exec(window.location.hash);  // report.html#t=12.5
  const start = hash ? nearest(Number(hash[1])) : Math.floor((n - 1) / 2);
  draw(start);
  if (hash) Plotly.Fx.hover(timeDiv, { xval: data.t[start] }, data.time.data.map(
    trace => (trace.xaxis || "x") + (trace.yaxis || "y")));
  document.body.dataset.ready = "1";
});
</script>
</body></html>
"""


def report_path(run_dir: str | Path, path: str | Path | None = None) -> Path:
    """Where the report goes: ``RUN_DIR/report.html``, or ``path``, which must name an HTML file.

    A path that does not end in ``.html`` (it could be the run's CSV or a
    scenario file), a folder, an existing page wmrsim did not write, or a
    path inside another wmrsim folder is a :class:`~wmrsim.errors.ConfigError`
    naming ``out``: a report never overwrites anything but a report.
    """
    if path is None:  # the run folder's own page, listed in its run.json
        return Path(run_dir) / "report.html"
    target = owned_target(output_path(path, Path(run_dir) / "report.html"), "out",
                          "HTML report", _is_report, suffixes=(".html", ".htm"), inside=run_dir)
    if target.absolute().parent.resolve() == Path(run_dir).resolve() \
            and target.name != "report.html":
        raise ConfigError("out", str(path), "report.html, the one page of a run folder, or "
                          "a path outside it")
    return target


def _is_report(path: Path) -> bool:
    """Whether ``path`` is a page :func:`write_report` wrote (its generator tag)."""
    return has_mark(path, GENERATOR)


#: The tag by which a report page is recognised.
GENERATOR = b'<meta name="generator" content="wmrsim report">'


def write_report(run_dir: str | Path, path: str | Path | None = None) -> Path:
    """Write the run's interactive report (default ``RUN_DIR/report.html``).

    A report written into the run folder joins the outputs its ``run.json`` lists.
    """
    from plotly.offline import get_plotlyjs

    data = report_data(run_dir)
    target = report_path(run_dir, path)
    pieces = {"NAME": html.escape(str(data["name"])),
              "DATA": json.dumps(data, allow_nan=False).replace("</", "<\\/"),  # no </script>
              "PLOTLY": get_plotlyjs().replace("</script", "<\\/script")}
    # one pass: a name or a number that reads __DATA__ is not filled in again
    page = re.sub(r"__(NAME|DATA|PLOTLY)__", lambda match: pieces[match.group(1)], _PAGE)
    existed = target.exists()
    with atomic_write(target) as stream:
        stream.write(page)
    if target.resolve().parent == Path(run_dir).resolve():
        try:
            RunRecord.read(run_dir).with_output(target.name).write(run_dir)
        except BaseException:  # the record could not list it: leave no unlisted page behind
            if not existed:
                target.unlink(missing_ok=True)
            raise
    return target
