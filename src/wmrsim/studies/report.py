"""What a finished sweep's folder gets beside its table: summary, sensitivity tables, plots.

* ``summary.csv``: per metric, its unit, the samples that ran (``ok``), mean,
  standard deviation, min and max over them; and a row per status with its
  count. Read chunk by chunk: the driver holds one chunk at a time.
* ``sobol.csv`` (``saltelli`` designs): per metric and parameter ``S1``,
  ``S1_conf``, ``ST``, ``ST_conf`` (95 % intervals), the base rows used and
  the failed samples; ``sobol2.csv`` with second-order indices;
  ``morris.csv`` (``morris`` designs): ``mu``, ``mu_star``, ``mu_star_conf``,
  ``sigma``. One metric's column is read at a time (8 bytes per sample).
* ``plots/``: ``<metric>.png``, the metric against each parameter (at most
  :data:`SCATTER_POINTS` samples, evenly spread over the table); for a grid
  of two parameters, ``heatmap-<metric>.png``; ``sobol.png`` or
  ``morris.png``, the indices as bars with their intervals.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim.io.formats import atomic_write
from wmrsim.studies.execute import STATUSES
from wmrsim.studies.metrics import METRICS
from wmrsim.studies.run import chunk_files
from wmrsim.studies.sensitivity import morris_indices, sobol_indices
from wmrsim.studies.tables import read_columns

#: The most samples drawn in one scatter plot.
SCATTER_POINTS = 20000
#: The largest two-parameter grid drawn as a heat map.
MAX_HEATMAP = 10**6


def _columns(folder: Path, names: list[str]) -> Iterator[dict[str, np.ndarray]]:
    """The columns ``names`` of each chunk file in turn (in sample order)."""
    for path in chunk_files(folder):
        yield read_columns(path, names)


def _column(folder: Path, name: str) -> np.ndarray:
    return np.concatenate([part[name] for part in _columns(folder, [name])])


def summary_rows(folder: Path, metrics: tuple[str, ...]) -> list[list[Any]]:
    """The rows of ``summary.csv`` (see the module's docstring), computed chunk by chunk."""
    # per metric: samples, mean and sum of squared deviations, merged chunk by chunk
    # (Chan, Golub and LeVeque's update: no cancellation for metrics far from zero)
    count, mean, spread = dict.fromkeys(metrics, 0), dict.fromkeys(metrics, 0.0), \
        dict.fromkeys(metrics, 0.0)
    low, high = dict.fromkeys(metrics, math.inf), dict.fromkeys(metrics, -math.inf)
    statuses = dict.fromkeys(STATUSES, 0)
    for part in _columns(folder, [*metrics, "status"]):
        ok = part["status"] == "ok"
        for name in STATUSES:
            statuses[name] += int((part["status"] == name).sum())
        for m in metrics:
            values = part[m][ok]
            if values.size:
                n, part_mean = values.size, float(values.mean())
                part_spread = float(((values - part_mean) ** 2).sum())
                total = count[m] + n
                delta = part_mean - mean[m]
                spread[m] += part_spread + delta * delta * count[m] * n / total
                mean[m] += delta * n / total
                count[m] = total
                low[m], high[m] = min(low[m], float(values.min())), max(high[m],
                                                                       float(values.max()))
    rows: list[list[Any]] = [["metric", "unit", "ok", "mean", "std", "min", "max"]]
    for m in metrics:
        n = count[m]
        rows.append([m, METRICS[m], n, mean[m] if n else math.nan,
                     math.sqrt(spread[m] / n) if n else math.nan,
                     low[m] if n else math.nan, high[m] if n else math.nan])
    rows += [[f"status.{name}", "samples", statuses[name], "", "", "", ""] for name in STATUSES]
    return rows


def _write_csv(path: Path, rows: list[list[Any]]) -> Path:
    with atomic_write(path, "w") as stream:
        writer = csv.writer(stream, lineterminator="\n")
        for row in rows:
            writer.writerow([f"{v:.10g}" if isinstance(v, float) else v for v in row])
    return path


def sensitivity_tables(folder: Path, sweep: Any, on_failure: str = "refuse"
                       ) -> tuple[dict[str, Path], dict[str, dict[str, Any]]]:
    """``sobol.csv`` (and ``sobol2.csv``) or ``morris.csv`` for a sensitivity design; the
    files written and each metric's indices. Raises
    :class:`~wmrsim.studies.sensitivity.FailedSamples` when samples failed and
    ``on_failure`` is ``"refuse"`` (nothing is written then)."""
    design = sweep.spec.design
    names = list(sweep.paths)
    for stale in ("sobol.csv", "sobol2.csv", "morris.csv", "plots/sobol.png",
                  "plots/morris.png"):  # an earlier run's indices never outlive a refusal
        (folder / stale).unlink(missing_ok=True)
    ok = _column(folder, "status") == "ok"
    failed = int((~ok).sum())
    results: dict[str, dict[str, Any]] = {}
    if design.type == "morris":  # the design on the unit cube, which the effects are per
        from wmrsim.studies.designs import morris_unit_points

        x = morris_unit_points(len(names), design.seed, 0, sweep.samples, design.samples,
                               design.levels)
    for metric in sweep.metrics:
        y = _column(folder, metric)
        if design.type == "saltelli":
            results[metric] = sobol_indices(names, y, ok, second_order=design.second_order,
                                            on_failure=on_failure, seed=design.seed)
        else:
            results[metric] = morris_indices(names, x, y, ok, levels=design.levels,
                                             on_failure=on_failure, seed=design.seed)
    files = {}
    if design.type == "saltelli":
        rows = [["metric", "parameter", "S1", "S1_conf", "ST", "ST_conf", "base_rows",
                 "failed_samples"]]
        rows += [[m, p, r["S1"][j], r["S1_conf"][j], r["ST"][j], r["ST_conf"][j], r["blocks"],
                  failed] for m, r in results.items() for j, p in enumerate(names)]
        files["sobol"] = _write_csv(folder / "sobol.csv", rows)
        if design.second_order:
            pairs = [["metric", "parameter_1", "parameter_2", "S2", "S2_conf"]]
            pairs += [[m, names[i], names[k], r["S2"][i, k], r["S2_conf"][i, k]]
                      for m, r in results.items() for i in range(len(names))
                      for k in range(i + 1, len(names))]
            files["sobol2"] = _write_csv(folder / "sobol2.csv", pairs)
    else:
        rows = [["metric", "parameter", "mu", "mu_star", "mu_star_conf", "sigma",
                 "trajectories", "failed_samples"]]
        rows += [[m, p, r["mu"][j], r["mu_star"][j], r["mu_star_conf"][j], r["sigma"][j],
                  r["trajectories"], failed] for m, r in results.items()
                 for j, p in enumerate(names)]
        files["morris"] = _write_csv(folder / "morris.csv", rows)
    return files, results


def _thinned(folder: Path, names: list[str], samples: int) -> dict[str, np.ndarray]:
    """Every k-th sample of the columns ``names`` (at most :data:`SCATTER_POINTS`)."""
    step = max(1, math.ceil(samples / SCATTER_POINTS))
    out: dict[str, list[np.ndarray]] = {name: [] for name in names}
    for part in _columns(folder, ["sample", *names]):
        keep = part["sample"] % step == 0
        for name in names:
            out[name].append(part[name][keep])
    return {name: np.concatenate(values) for name, values in out.items()}


def write_plots(folder: Path, sweep: Any, indices: dict[str, dict[str, Any]] | None = None
                ) -> list[Path]:
    """The plots of ``plots/`` (see the module's docstring); the files written."""
    from matplotlib.figure import Figure

    from wmrsim.viz.plots import save_figure

    plots = folder / "plots"
    names = list(sweep.paths)
    data = _thinned(folder, [*names, *sweep.metrics, "status"], sweep.samples)
    ok = data["status"] == "ok"
    written = []
    for metric in sweep.metrics:
        columns = min(len(names), 4)
        rows = math.ceil(len(names) / columns)
        figure = Figure(figsize=(3.2 * columns, 2.8 * rows), layout="constrained")
        for j, name in enumerate(names[:16]):
            ax = figure.add_subplot(rows, columns, j + 1)
            ax.plot(data[name][ok], data[metric][ok], ".", markersize=2, alpha=0.4)
            if (~ok).any():
                ax.plot(data[name][~ok], np.full((~ok).sum(), np.nanmin(data[metric][ok])
                                                 if ok.any() else 0.0), "x", color="red",
                        markersize=3, label="failed")
            ax.set_xlabel(name)
            ax.set_ylabel(f"{metric} ({METRICS[metric]})")
            ax.grid(True, alpha=0.3)
        figure.suptitle(f"{metric} over {int(ok.sum()):,} of {len(ok):,} plotted samples")
        written.append(save_figure(figure, plots / f"{_file_name(metric)}.png"))
    if sweep.spec.design.type == "grid" and len(names) == 2 and sweep.samples <= MAX_HEATMAP:
        shape = tuple(len(p.values) for p in sweep.parameters)
        for metric in sweep.metrics:
            values = _column(folder, metric).reshape(shape)
            figure = Figure(figsize=(5.5, 4.2), layout="constrained")
            ax = figure.add_subplot()
            mesh = ax.pcolormesh(sweep.parameters[1].values, sweep.parameters[0].values,
                                 values, shading="nearest")
            figure.colorbar(mesh, ax=ax, label=f"{metric} ({METRICS[metric]})")
            ax.set_xlabel(names[1])
            ax.set_ylabel(names[0])
            ax.set_title(f"{metric} over the grid (blank: failed)")
            written.append(save_figure(figure, plots / f"heatmap-{_file_name(metric)}.png"))
    if indices:
        saltelli = sweep.spec.design.type == "saltelli"
        figure = Figure(figsize=(max(5.0, 1.2 * len(names) + 2), 2.6 * len(indices)),
                        layout="constrained")
        x = np.arange(len(names))
        for k, (metric, r) in enumerate(indices.items()):
            ax = figure.add_subplot(len(indices), 1, k + 1)
            if saltelli:
                ax.bar(x - 0.2, r["S1"], 0.4, yerr=r["S1_conf"], capsize=3, label="S1")
                ax.bar(x + 0.2, r["ST"], 0.4, yerr=r["ST_conf"], capsize=3, label="ST")
            else:
                ax.bar(x, r["mu_star"], 0.6, yerr=r["mu_star_conf"], capsize=3, label="mu*")
                ax.plot(x, r["sigma"], "o", color="black", label="sigma")
            ax.set_xticks(x, names)
            ax.set_title(metric, fontsize="medium")
            ax.grid(True, axis="y", alpha=0.3)
            ax.legend(loc="best", fontsize="small")
        written.append(save_figure(figure, plots / ("sobol.png" if saltelli else "morris.png")))
    return written


def _file_name(metric: str) -> str:
    return metric.replace(".", "_")


def write_summary(folder: Path, sweep: Any) -> Path:
    """``summary.csv`` of a results folder."""
    return _write_csv(folder / "summary.csv", summary_rows(folder, sweep.metrics))
