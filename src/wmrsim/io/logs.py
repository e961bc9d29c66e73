"""Logs of a robot's motion: CSV or Parquet tables of named numeric columns, MCAP files and
rosbag2 folders of ROS 2 messages.

A log has a time column ``t`` (s) and any of the columns the identification
reads (docs/identification.md): the body wrench ``Fx, Fy, Mz``, wheel torques
``tau_w_1 .. tau_w_n`` or motor currents ``current_1 .. current_n``, poses
``x, y, psi`` or body velocities ``u, v, r``. A wmrsim ``trajectory.csv`` is a
log; its ``run.json`` beside it says how the run was driven.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, Text
from wmrsim.io.formats import MAX_OUTPUT_BYTES, RUN_RECORD, existing_file, read_json, read_table

#: The table kinds a log may be, by suffix (besides .mcap and rosbag2 folders).
LOG_SUFFIXES = (".csv", ".parquet", ".pq")
#: Most rows a log may hold.
MAX_LOG_ROWS = 1_000_000
#: The columns the identification reads (docs/identification.md), with a sensor run's
#: measured and odometry variants: a Parquet column of one of these names must be numbers.
LOG_COLUMN = re.compile(r"(t|Fx|Fy|Mz|u|v|r|x|y|psi|tau_w_\d+|current_\d+)"
                        r"(_measured|_odom|_imu)?")
#: The ROS 2 message type each topic role must carry.
TOPIC_TYPES = {"odom": "nav_msgs/msg/Odometry", "joints": "sensor_msgs/msg/JointState",
               "wrench": "geometry_msgs/msg/WrenchStamped"}


def read_log_columns(path: str | Path) -> dict[str, np.ndarray]:
    """The numeric columns of a CSV or Parquet log by name (float arrays of one length).

    Refused, naming the file: a suffix other than .csv, .parquet or .pq, a file over
    :data:`~wmrsim.io.formats.MAX_OUTPUT_BYTES`, a CSV cell that is not a number, a
    Parquet file that cannot be read or whose columns are not numbers, more than
    :data:`MAX_LOG_ROWS` rows, a column name given twice.
    """
    path = existing_file(path, "log (CSV or Parquet)")
    suffix = path.suffix.lower()
    if suffix not in LOG_SUFFIXES:
        raise ConfigError("file", str(path), "a log ending in .csv, .parquet, .pq or .mcap, "
                          "or a rosbag2 folder")
    size = path.stat().st_size
    if size > MAX_OUTPUT_BYTES:
        raise ConfigError("file", Text(f"{path} ({size:,} bytes)"),
                          f"a log of at most {MAX_OUTPUT_BYTES:,} bytes")
    if suffix == ".csv":
        header, data = read_table(path, what="CSV log")
        names = list(header)
        columns = {name: np.ascontiguousarray(data[:, k]) for k, name in enumerate(names)}
    else:
        names, columns = _parquet_columns(path)
    if len(set(names)) != len(names):
        twice = sorted({name for name in names if names.count(name) > 1})
        raise ConfigError("file", str(path), f"column names given once (twice: "
                          f"{', '.join(twice[:5])})")
    rows = len(next(iter(columns.values()))) if columns else 0
    if rows > MAX_LOG_ROWS:
        raise ConfigError("file", Text(f"{path} ({rows:,} rows)"),
                          f"a log of at most {MAX_LOG_ROWS:,} rows (resample it)")
    return columns


def _parquet_columns(path: Path) -> tuple[list[str], dict[str, np.ndarray]]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.ParquetFile(path).read()
    except (OSError, pa.ArrowException, ValueError) as error:
        raise ConfigError("file", str(path), f"a Parquet file ({str(error)[:200]})") from None
    names = list(table.column_names)
    columns: dict[str, np.ndarray] = {}
    for name in names:
        column = table.column(name)
        kind = column.type
        if not (pa.types.is_floating(kind) or pa.types.is_integer(kind)):
            if LOG_COLUMN.fullmatch(name):  # a column the identification reads, not numbers
                times = "; times in s from the start" if name == "t" else ""
                raise ConfigError("file", Text(f"{path}: column {name!r} exists but has type "
                                               f"{kind}"),
                                  f"numbers (floats or integers) in column {name!r} (write it "
                                  f"as float64{times})")
            continue  # text, flags and other columns are not the log's numbers
        values = column.combine_chunks()
        if values.null_count:
            raise ConfigError("file", f"{path}, column {name!r}", "a value in every row "
                              f"({values.null_count} are missing)")
        columns[name] = np.asarray(values.to_numpy(zero_copy_only=False), dtype=float)
    return names, columns


def read_log(path: str | Path, topics: dict[str, str] | None = None
             ) -> tuple[dict[str, np.ndarray], dict[str, Any] | None]:
    """A log's columns and the wmrsim run record that says how it was driven (or None):
    an MCAP file or a rosbag2 folder (:func:`wmrsim.io.ros.bag_columns`, ``topics`` naming
    the odometry, joint-state and wrench topics), or a CSV / Parquet table
    (:func:`read_log_columns`) with the ``run.json`` beside a wmrsim ``trajectory.csv``."""
    from wmrsim.io.formats import path_kind
    from wmrsim.io.ros import bag_columns

    kind = path_kind(path, "file", "a log: CSV, Parquet, MCAP or a rosbag2 folder")
    if kind == "folder":
        if not (Path(path) / "metadata.yaml").is_file():
            raise ConfigError("file", str(path), "a log file, or a rosbag2 folder (with its "
                              "metadata.yaml)")
        check_topics(path, topics)
        return bag_columns(path, topics)
    if Path(path).suffix.lower() == ".mcap":
        existing_file(path, "MCAP log")
        check_topics(path, topics)
        return bag_columns(path, topics)
    if topics:
        raise ConfigError("topics", dict(topics), "no topics: they apply to MCAP files and "
                          "rosbag2 folders")
    return read_log_columns(path), run_record_beside(path) or parquet_record(path)


def parquet_record(path: str | Path) -> dict[str, Any] | None:
    """The wmrsim run record a Parquet export carries in its schema (``wmrsim.run``)."""
    import json

    if Path(path).suffix.lower() not in (".parquet", ".pq"):
        return None
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        metadata = pq.read_schema(path).metadata or {}
        record = json.loads(metadata.get(b"wmrsim.run", b"null"))
    except (OSError, pa.ArrowException, ValueError):
        return None
    return record if isinstance(record, dict) and record else None


def run_record_beside(path: str | Path) -> dict[str, Any] | None:
    """The ``run.json`` beside a wmrsim ``trajectory.csv`` (as a dict), or None."""
    record = Path(path).with_name(RUN_RECORD)
    if Path(path).name != "trajectory.csv" or not record.is_file():
        return None
    return read_json(record, "run record")


def topic_types(path: str | Path) -> dict[str, str]:
    """The message type of each topic of an MCAP file or a rosbag2 folder
    (``nav_msgs/msg/Odometry`` ...); empty when the file does not say."""
    path = Path(path)
    try:
        if path.is_dir():
            import yaml

            info = yaml.safe_load((path / "metadata.yaml").read_text()) or {}
            bag = info.get("rosbag2_bagfile_information", {})
            return {entry["topic_metadata"]["name"]: entry["topic_metadata"]["type"]
                    for entry in bag.get("topics_with_message_count", [])}
        from mcap.reader import make_reader

        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
        if summary is None:
            return {}
        return {channel.topic: summary.schemas[channel.schema_id].name
                for channel in summary.channels.values()
                if channel.schema_id in summary.schemas}
    except Exception:  # noqa: BLE001 - a damaged file: the reader says so later
        return {}


def _of_type(types: dict[str, str], expected: str) -> str:
    return ", ".join(t for t, k in types.items() if _same_type(k, expected)) or "none"


def _same_type(found: str, expected: str) -> bool:
    return found.replace("/msg/", "/") == expected.replace("/msg/", "/")


def check_topics(path: str | Path, topics: dict[str, str] | None) -> None:
    """Refuse a topic given for a role (``--odom-topic``, ``--joints-topic``,
    ``--wrench-topic``) whose messages are of another type, or one topic for two roles,
    naming the topic, its type and the type expected."""
    from wmrsim.io.ros import READ_TOPICS

    chosen = {**READ_TOPICS, **(topics or {})}
    types = topic_types(path)
    for role, topic in chosen.items():
        found = types.get(topic)
        if found is not None and not _same_type(found, TOPIC_TYPES[role]):
            raise ConfigError(f"--{role}-topic", Text(f"{topic}, a topic of {found} messages"),
                              f"a topic of {TOPIC_TYPES[role]} messages (the topics of "
                              f"that type here: {_of_type(types, TOPIC_TYPES[role])})")
    given = set(topics or {})
    roles: dict[str, str] = {}
    for role, topic in chosen.items():
        if topic in roles and (role in given or roles[topic] in given):
            raise ConfigError(f"--{role}-topic", topic, f"a topic of its own: {topic} is "
                              f"the {roles[topic]} topic too")
        roles[topic] = role
