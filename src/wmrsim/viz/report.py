"""A self-contained interactive report of a run: one HTML file that works offline.

``wmrsim report RUN_DIR`` reads the run's ``run.json`` and ``trajectory.csv``
(and ``tracking.csv`` when present) and writes ``report.html``: the path with
the robot's outline moved by a time slider and a play button, the desired path
of a tracking run, six state plots linked to the slider, and the run's
parameters. Everything — data, styles, script — is inside the file: no CDN,
no network.
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim.control.tracking import TRACKING_COLUMNS
from wmrsim.errors import ConfigError
from wmrsim.io.formats import (
    COMPARE_RECORD,
    INVERSE_RECORD,
    RUN_RECORD,
    TRAJECTORY_CSV,
    RunRecord,
    atomic_write,
    output_path,
    path_kind,
    read_table,
    read_trajectory,
)

#: Most samples embedded in the page; longer runs are thinned evenly.
MAX_SAMPLES = 2000


def _thin(count: int) -> np.ndarray:
    return np.unique(np.linspace(0, count - 1, min(count, MAX_SAMPLES)).round().astype(int))


def report_data(run_dir: str | Path) -> dict[str, Any]:
    """The data the page embeds: samples, footprint, desired path and parameters."""
    folder = Path(run_dir)
    expected = f"a folder written by 'wmrsim run' ({RUN_RECORD} and {TRAJECTORY_CSV})"
    if path_kind(folder / RUN_RECORD, "run", expected) != "file" \
            or path_kind(folder / TRAJECTORY_CSV, "run", expected) != "file":
        raise ConfigError("run", str(folder), f"a folder written by 'wmrsim run' ({RUN_RECORD} "
                          f"and {TRAJECTORY_CSV})")
    record = RunRecord.read(folder)
    trajectory = read_trajectory(folder / TRAJECTORY_CSV)
    keep = _thin(len(trajectory))
    robot = record.scenario.get("robot", {})
    data: dict[str, Any] = {
        "name": record.name or folder.name,
        "t": trajectory.t[keep].tolist(),
        "eta": _json_numbers(trajectory.eta[keep]),
        "zeta": _json_numbers(trajectory.zeta[keep]),
        "footprint": robot.get("footprint", [0.6, 0.4]),
        "com": robot.get("com", [0.0, 0.0]),
        "desired": None,
        "parameters": _parameters(record),
    }
    tracking = folder / "tracking.csv"
    if tracking.is_file():
        _, table = read_table(tracking, TRACKING_COLUMNS, what="tracking table")
        data["desired"] = _json_numbers(table[_thin(table.shape[0]), 1:3])
    return data


def _json_numbers(values: np.ndarray) -> list[Any]:
    """Rows as lists for JSON, a non-finite value as null (the page draws a gap there)."""
    return np.where(np.isfinite(values), values, None).tolist()


def _parameters(record: RunRecord) -> list[list[str]]:
    scenario = record.scenario
    robot, simulation = scenario.get("robot", {}), scenario.get("simulation", {})
    rows = [
        ["mass", f"{robot.get('mass')} kg"],
        ["yaw inertia about C", f"{robot.get('inertia')} kg m^2"],
        ["centre of mass (x_bc, y_bc)", f"{robot.get('com')} m"],
        ["viscous friction", f"{scenario.get('friction', {}).get('viscous')} N s/m"],
        ["method", str(record.method)],
        ["dt", f"{simulation.get('dt')} s"],
        ["duration", f"{simulation.get('duration')} s"],
        ["status", f"{record.status}: {record.message}"],
        ["wmrsim", str(record.wmrsim_version)],
    ]
    return [[html.escape(a), html.escape(b)] for a, b in rows]


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><meta name="generator" content="wmrsim report">
<title>wmrsim report: __NAME__</title>
<style>
body { font-family: sans-serif; margin: 1.2em; color: #222; }
h1 { font-size: 1.3em; } .row { display: flex; flex-wrap: wrap; gap: 1.5em; }
svg { background: #fff; border: 1px solid #ccc; }
.controls { margin: 0.6em 0; } .controls input[type=range] { width: 480px; }
table { border-collapse: collapse; } td { border-bottom: 1px solid #eee; padding: 2px 8px; }
.charts { display: grid; grid-template-columns: repeat(3, 250px); gap: 8px; }
</style></head>
<body>
<h1>wmrsim report: __NAME__</h1>
<div class="row">
 <div>
  <svg id="path" width="560" height="480" viewBox="0 0 560 480"></svg>
  <div class="controls">
   <button id="play" type="button">play</button>
   <input id="slider" type="range" min="0" max="0" value="0">
   <span id="clock">t = 0 s</span>
  </div>
 </div>
 <div>
  <table id="parameters"></table>
  <div class="charts" id="charts"></div>
 </div>
</div>
<script id="data" type="application/json">__DATA__</script>
<script>
"use strict";
window.onerror = function (message) { document.body.dataset.error = String(message); };
const data = JSON.parse(document.getElementById("data").textContent);
const NS = "http://www.w3.org/2000/svg";
function el(name, attrs, parent) {
  const node = document.createElementNS(NS, name);
  for (const key in attrs) node.setAttribute(key, attrs[key]);
  if (parent) parent.appendChild(node);
  return node;
}
function known(p) { return p !== null && p[0] !== null && p[1] !== null; }
function runs(points) {  // the stretches between missing (non-finite) samples: drawn with gaps
  const out = [[]];
  for (const p of points) { if (known(p)) out[out.length - 1].push(p); else out.push([]); }
  return out.filter(run => run.length > 0);
}
function bounds(points) {
  let lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
  for (const p of points) if (known(p)) for (let k = 0; k < 2; k++) {
    lo[k] = Math.min(lo[k], p[k]); hi[k] = Math.max(hi[k], p[k]);
  }
  if (!(lo[0] <= hi[0])) return [[-1, -1], [1, 1]];
  return [lo, hi];
}
const n = data.t.length;
const reach = 0.6 * Math.hypot(data.footprint[0], data.footprint[1]);
const all = data.desired ? data.eta.concat(data.desired) : data.eta;
let [lo, hi] = bounds(all);
lo = [lo[0] - reach, lo[1] - reach]; hi = [hi[0] + reach, hi[1] + reach];
const W = 560, H = 480, pad = 30;
const scale = Math.min((W - 2 * pad) / (hi[0] - lo[0]), (H - 2 * pad) / (hi[1] - lo[1]));
const cx = (lo[0] + hi[0]) / 2, cy = (lo[1] + hi[1]) / 2;
function sx(x) { return W / 2 + (x - cx) * scale; }
function sy(y) { return H / 2 - (y - cy) * scale; }
const svg = document.getElementById("path");
function polyline(points, attrs) {
  for (const run of runs(points)) {
    el("polyline", Object.assign({ points: run.map(p => sx(p[0]) + "," + sy(p[1])).join(" "),
      fill: "none" }, attrs), svg);
  }
}
if (data.desired) polyline(data.desired, { stroke: "#777", "stroke-dasharray": "6 4", "stroke-width": 1.5 });
polyline(data.eta, { stroke: "#1f77b4", "stroke-width": 1.5 });
const robot = el("polygon", { fill: "#f2c94c", stroke: "#8a6d00", "stroke-width": 1.5, id: "robot" }, svg);
const heading = el("line", { stroke: "#d62728", "stroke-width": 2 }, svg);
const com = el("circle", { r: 3, fill: "#000" }, svg);
el("text", { x: 8, y: 18, "font-size": 12 }, svg).textContent = "x right, y up (m); " +
  "1 m = " + scale.toFixed(1) + " px";
const charts = [];
const names = ["x (m)", "y (m)", "psi (rad)", "u (m/s)", "v (m/s)", "r (rad/s)"];
for (let k = 0; k < 6; k++) {
  const box = el("svg", { width: 250, height: 150, viewBox: "0 0 250 150" });
  document.getElementById("charts").appendChild(box);
  const series = data.t.map((t, i) => k < 3 ? data.eta[i][k] : data.zeta[i][k - 3]);
  const values = series.filter(y => y !== null);
  let ymin = values.length ? values.reduce((a, b) => Math.min(a, b)) : -1;
  let ymax = values.length ? values.reduce((a, b) => Math.max(a, b)) : 1;
  if (ymax - ymin < 1e-12) { ymin -= 1; ymax += 1; }
  const t0 = data.t[0], t1 = data.t[n - 1] > t0 ? data.t[n - 1] : t0 + 1;
  const px = t => 35 + (t - t0) / (t1 - t0) * 205, py = y => 130 - (y - ymin) / (ymax - ymin) * 110;
  for (const run of runs(series.map((y, i) => y === null ? null : [data.t[i], y]))) {
    el("polyline", { points: run.map(([t, y]) => px(t) + "," + py(y)).join(" "),
      fill: "none", stroke: "#1f77b4", "stroke-width": 1.2 }, box);
  }
  el("text", { x: 35, y: 14, "font-size": 11 }, box).textContent = names[k];
  el("text", { x: 2, y: 24, "font-size": 9 }, box).textContent = ymax.toPrecision(3);
  el("text", { x: 2, y: 132, "font-size": 9 }, box).textContent = ymin.toPrecision(3);
  const cursor = el("line", { y1: 18, y2: 132, stroke: "#d62728", "stroke-width": 1 }, box);
  charts.push({ cursor, px });
}
const table = document.getElementById("parameters");
for (const [key, value] of data.parameters) {
  const row = table.insertRow(); row.insertCell().innerHTML = key; row.insertCell().innerHTML = value;
}
const slider = document.getElementById("slider");
slider.max = n - 1;
function draw(i) {
  document.getElementById("clock").textContent = "t = " + data.t[i].toFixed(2) + " s";
  const [x, y, psi] = data.eta[i], [l, w] = data.footprint;
  if (x === null || y === null || psi === null) { robot.setAttribute("points", ""); return; }
  const c = Math.cos(psi), s = Math.sin(psi);
  const corners = [[-1, -1], [1, -1], [1, 1], [-1, 1]].map(([a, b]) => {
    const bx = a * l / 2, by = b * w / 2;
    return sx(x + c * bx - s * by) + "," + sy(y + s * bx + c * by);
  });
  robot.setAttribute("points", corners.join(" "));
  heading.setAttribute("x1", sx(x)); heading.setAttribute("y1", sy(y));
  heading.setAttribute("x2", sx(x + 0.6 * l * c)); heading.setAttribute("y2", sy(y + 0.6 * l * s));
  com.setAttribute("cx", sx(x + c * data.com[0] - s * data.com[1]));
  com.setAttribute("cy", sy(y + s * data.com[0] + c * data.com[1]));
  for (const chart of charts) {
    const X = chart.px(data.t[i]); chart.cursor.setAttribute("x1", X); chart.cursor.setAttribute("x2", X);
  }
  document.getElementById("clock").textContent = "t = " + data.t[i].toFixed(2) + " s";
}
slider.addEventListener("input", () => draw(Number(slider.value)));
let timer = null;
document.getElementById("play").addEventListener("click", function () {
  if (timer) { clearInterval(timer); timer = null; this.textContent = "play"; return; }
  this.textContent = "pause";
  timer = setInterval(() => {
    const next = (Number(slider.value) + Math.max(1, Math.round(n / 300))) % n;
    slider.value = next; draw(next);
  }, 33);
});
draw(Math.floor((n - 1) / 2));
slider.value = Math.floor((n - 1) / 2);
document.body.dataset.ready = "1";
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
    target = output_path(path, Path(run_dir) / "report.html")
    if target.suffix.lower() not in (".html", ".htm"):
        raise ConfigError("out", str(path), "a file name ending in .html (the report is a web "
                          "page; another file there would be overwritten)")
    kind = path_kind(target, "out", "a file path the system accepts")
    if kind == "folder":
        raise ConfigError("out", str(path), "a file name ending in .html; this is a folder")
    if kind != "missing" and not _is_report(target):
        raise ConfigError("out", str(path), "a new file, or a report wmrsim wrote: this page "
                          "is someone else's, which writing would replace")
    parent = target.absolute().parent
    if parent.resolve() == Path(run_dir).resolve():
        if target.name != "report.html":
            raise ConfigError("out", str(path), "report.html, the one page of a run folder, or "
                              "a path outside it")
        return target
    for record in (RUN_RECORD, INVERSE_RECORD, COMPARE_RECORD):
        if (parent / record).is_file():
            raise ConfigError("out", str(path), f"a path outside other wmrsim folders: "
                              f"{parent} holds another run ({record})")
    return target


def _is_report(path: Path) -> bool:
    """Whether ``path`` is a page :func:`write_report` wrote (its generator tag)."""
    try:
        with path.open("rb") as stream:
            return GENERATOR in stream.read(4096)
    except OSError:
        return False


#: The tag by which a report page is recognised.
GENERATOR = b'<meta name="generator" content="wmrsim report">'


def write_report(run_dir: str | Path, path: str | Path | None = None) -> Path:
    """Write the run's interactive report (default ``RUN_DIR/report.html``).

    A report written into the run folder joins the outputs its ``run.json`` lists.
    """
    data = report_data(run_dir)
    target = report_path(run_dir, path)
    payload = json.dumps(data, allow_nan=False).replace("</", "<\\/")  # no early </script>
    page = _PAGE.replace("__NAME__", html.escape(str(data["name"]))).replace("__DATA__", payload)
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
