"""``wmrsim export``: a run folder as MCAP, rosbag2 or Parquet for robotics tools.

See :mod:`wmrsim.io.ros` for the topics, message types and frames.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wmrsim.control.tracking import TRACKING_COLUMNS
from wmrsim.errors import ConfigError, OutputError
from wmrsim.io.formats import (
    RUN_RECORD,
    load_run,
    path_kind,
    read_json,
    read_table,
    refuse_inside_outputs,
)
from wmrsim.io.ros import FORMATS, write_mcap, write_parquet, write_rosbag2

#: The rosbag2 storage plugins.
STORAGES = ("sqlite3", "mcap")


@dataclass(frozen=True)
class ExportOutcome:
    """What :func:`export_run` wrote: the path, its format and the rows exported."""

    path: Path
    format: str
    rows: int
    topics: tuple[str, ...]
    notes: tuple[str, ...] = ()


def default_target(run: Path, format: str) -> Path:
    """Beside the run folder: ``RUN.mcap``, ``RUN-rosbag2/`` or ``RUN.parquet``."""
    run = run.absolute()
    run = Path(os.path.normpath(run))  # "." and ".." by name
    folder = run if run.is_dir() else run.parent
    stem = folder.name if run.is_dir() or run.name == "trajectory.csv" else run.stem
    suffix = {"mcap": ".mcap", "rosbag2": "-rosbag2", "parquet": ".parquet"}[format]
    return folder.parent / f"{stem}{suffix}"


def export_run(run: str | Path, format: str = "mcap", *, out: str | Path | None = None,
               storage: str = "sqlite3") -> ExportOutcome:
    """Export a run (a folder written by ``wmrsim run``, or its ``trajectory.csv``).

    ``format``: ``mcap`` (one file of ROS 2 messages in CDR), ``rosbag2`` (a folder with
    ``metadata.yaml`` and a ``storage`` of ``sqlite3`` or ``mcap``) or ``parquet`` (the
    table, with ``run.json`` in the schema's metadata). A tracking run's ``tracking.csv``
    adds its reference as ``/reference/path``.

    Raises
    ------
    ConfigError
        For a bad run, format, storage or ``out`` (nothing is written).
    OutputError
        When the file cannot be written (an earlier file at ``out`` is kept).
    """
    if format not in FORMATS:
        raise ConfigError("--format", format, f"one of {', '.join(FORMATS)}")
    if storage not in STORAGES:
        raise ConfigError("--storage", storage, f"one of {', '.join(STORAGES)} (rosbag2 only)")
    if storage != "sqlite3" and format != "rosbag2":
        raise ConfigError("--storage", storage, "no --storage: it applies to --format rosbag2")
    if out is not None and not str(out).strip():
        raise ConfigError("out", str(out), f"a {'folder' if format == 'rosbag2' else 'file'} "
                          "path (it is empty); leave the option out for the default")
    source = Path(run)
    trajectory = load_run(source)
    for name, values in (("eta", trajectory.eta), ("zeta", trajectory.zeta),
                         ("tau", trajectory.tau)):
        if not np.all(np.isfinite(values)):
            row = int(np.argmax(~np.all(np.isfinite(values), axis=1))) + 1
            raise ConfigError("run", f"{source}, data row {row}", f"a run whose states and "
                              f"inputs are finite ({name} is not there): cut the trajectory "
                              "before that row")
    folder = source if path_kind(source, "run", "a run folder") == "folder" else source.parent
    target = Path(out) if out is not None else default_target(source, format)
    refuse_inside_outputs(target)
    record_path, tracking_path = folder / RUN_RECORD, folder / "tracking.csv"
    record = read_json(record_path, "run record") if record_path.is_file() else None
    notes = []
    if record is not None and record.get("status") == "failed":
        notes.append(f"the run failed ({str(record.get('message', ''))[:200]}): its rows up "
                     "to the failure are exported")
    reference = None
    if tracking_path.is_file():
        _, rows = read_table(tracking_path, TRACKING_COLUMNS, what="tracking table")
        reference = np.ascontiguousarray(rows[:, :4])
    try:
        if format == "mcap":
            path = write_mcap(target, trajectory, reference, record)
        elif format == "rosbag2":
            path = write_rosbag2(target, trajectory, reference, storage, record)
        else:
            path = write_parquet(target, trajectory, record)
    except OSError as error:
        raise OutputError(target, error) from None
    topics = () if format == "parquet" else tuple(
        topic for topic in ("/odom", "/tf", "/wrench", "/joint_states", "/reference/path")
        if topic != "/joint_states" or "phidot_1" in trajectory.extra
        if topic != "/reference/path" or reference is not None)
    return ExportOutcome(path, format, len(trajectory.t), topics, tuple(notes))
