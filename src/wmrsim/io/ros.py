"""Runs in the formats robotics tools open: MCAP and rosbag2 with ROS 2 messages, Parquet.

A run becomes the messages a ROS 2 robot would publish (REP 103 axes, REP 105
frames ``odom`` and ``base_link``), stamped with the run's time from zero:

======================  ===============================  =====================================
topic                   type                             content
======================  ===============================  =====================================
``/odom``               ``nav_msgs/msg/Odometry``        pose of B in ``odom`` (yaw as a
                                                         quaternion), twist in ``base_link``:
                                                         exactly ``zeta = (u, v, r)``
``/tf``                 ``tf2_msgs/msg/TFMessage``       ``odom -> base_link``
``/wrench``             ``geometry_msgs/msg/             the wrench at B in ``base_link``
                        WrenchStamped``                  ``(F_x, F_y, 0; 0, 0, M_z)``
``/joint_states``       ``sensor_msgs/msg/JointState``   wheel-driven runs: each wheel's angle
                                                         (rad, the trapezoid of its spin rate
                                                         from 0), spin rate (rad/s), torque
                                                         (N m), joints ``wheel_1 .. wheel_n``
``/reference/path``     ``nav_msgs/msg/Path``            tracking runs, once at the start: the
                                                         desired poses of ``tracking.csv``
======================  ===============================  =====================================

Messages are serialised to CDR by the ``rosbags`` type store (ROS 2 Humble
definitions); an MCAP file carries each type's full ``ros2msg`` definition as
its schema, so Foxglove decodes it without ROS and ``ros2 bag play`` plays it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError
from wmrsim.io.formats import atomic_write, has_mark, owned_target, path_kind
from wmrsim.physics.wheels import wheel_columns
from wmrsim.sim.sensors import wheel_angles
from wmrsim.sim.trajectory import Trajectory, column_unit

#: The frames of REP 105.
ODOM_FRAME, BASE_FRAME = "odom", "base_link"
#: The topics and their message types.
TOPICS = {"/odom": "nav_msgs/msg/Odometry", "/tf": "tf2_msgs/msg/TFMessage",
          "/wrench": "geometry_msgs/msg/WrenchStamped",
          "/joint_states": "sensor_msgs/msg/JointState",
          "/reference/path": "nav_msgs/msg/Path"}
#: The export formats.
FORMATS = ("mcap", "rosbag2", "parquet")


def typestore() -> Any:
    """The ROS 2 (Humble) message types of ``rosbags``."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def nanoseconds(t: np.ndarray) -> np.ndarray:
    """Times (s) as integer nanoseconds from zero."""
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def yaw_quaternion(psi: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``psi`` (rad) about z."""
    return 0.0, 0.0, math.sin(0.5 * psi), math.cos(0.5 * psi)


def ros_messages(trajectory: Trajectory, reference: np.ndarray | None = None
                 ) -> Iterator[tuple[str, int, Any]]:
    """``(topic, stamp ns, message)`` of a run, in time order (topics of :data:`TOPICS`).

    ``reference`` (rows of ``t, x_d, y_d, psi_d``) adds ``/reference/path`` at the start.
    """
    store = typestore()
    types = store.types
    Time = types["builtin_interfaces/msg/Time"]
    Header = types["std_msgs/msg/Header"]
    Point = types["geometry_msgs/msg/Point"]
    Quaternion = types["geometry_msgs/msg/Quaternion"]
    Vector3 = types["geometry_msgs/msg/Vector3"]
    Pose = types["geometry_msgs/msg/Pose"]
    PoseStamped = types["geometry_msgs/msg/PoseStamped"]
    covariance = np.zeros(36)
    stamps = nanoseconds(trajectory.t)
    count = 0  # the wheels: phidot_1, phidot_2, ... without a gap
    while f"phidot_{count + 1}" in trajectory.extra:
        count += 1
    joints = None
    if count:
        phidot = np.column_stack([trajectory.extra[name]
                                  for name in wheel_columns("phidot", count)])
        efforts = np.column_stack([trajectory.extra[name] for name in wheel_columns("tau_w",
                                                                                     count)]) \
            if all(name in trajectory.extra for name in wheel_columns("tau_w", count)) \
            else np.empty((len(phidot), 0))  # no torques logged: JointState's effort is empty
        joints = ([f"wheel_{k + 1}" for k in range(count)], wheel_angles(trajectory.t, phidot),
                  phidot, efforts)

    def header(stamp: int, frame: str) -> Any:
        return Header(stamp=Time(sec=int(stamp // 1_000_000_000),
                                 nanosec=int(stamp % 1_000_000_000)), frame_id=frame)

    def pose(x: float, y: float, psi: float) -> Any:
        return Pose(position=Point(x=float(x), y=float(y), z=0.0),
                    orientation=Quaternion(*yaw_quaternion(float(psi))))

    if reference is not None and len(reference):
        poses = [PoseStamped(header=header(int(s), ODOM_FRAME), pose=pose(*row[1:4]))
                 for s, row in zip(nanoseconds(reference[:, 0]), reference, strict=True)]
        yield "/reference/path", int(stamps[0]), types["nav_msgs/msg/Path"](
            header=header(int(stamps[0]), ODOM_FRAME), poses=poses)
    for i, stamp in enumerate(stamps.tolist()):
        x, y, psi = trajectory.eta[i]
        u, v, r = trajectory.zeta[i]
        f_x, f_y, m_z = trajectory.tau[i]
        yield "/odom", stamp, types["nav_msgs/msg/Odometry"](
            header=header(stamp, ODOM_FRAME), child_frame_id=BASE_FRAME,
            pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose(x, y, psi),
                                                                covariance=covariance),
            twist=types["geometry_msgs/msg/TwistWithCovariance"](
                twist=types["geometry_msgs/msg/Twist"](
                    linear=Vector3(x=float(u), y=float(v), z=0.0),
                    angular=Vector3(x=0.0, y=0.0, z=float(r))),
                covariance=covariance))
        yield "/tf", stamp, types["tf2_msgs/msg/TFMessage"](transforms=[
            types["geometry_msgs/msg/TransformStamped"](
                header=header(stamp, ODOM_FRAME), child_frame_id=BASE_FRAME,
                transform=types["geometry_msgs/msg/Transform"](
                    translation=Vector3(x=float(x), y=float(y), z=0.0),
                    rotation=Quaternion(*yaw_quaternion(float(psi)))))])
        yield "/wrench", stamp, types["geometry_msgs/msg/WrenchStamped"](
            header=header(stamp, BASE_FRAME), wrench=types["geometry_msgs/msg/Wrench"](
                force=Vector3(x=float(f_x), y=float(f_y), z=0.0),
                torque=Vector3(x=0.0, y=0.0, z=float(m_z))))
        if joints is not None:
            names, angles, rates, torques = joints
            yield "/joint_states", stamp, types["sensor_msgs/msg/JointState"](
                header=header(stamp, BASE_FRAME), name=names,
                position=np.ascontiguousarray(angles[i]), velocity=np.ascontiguousarray(rates[i]),
                effort=np.ascontiguousarray(torques[i]))


#: The start of an MCAP file (the format's magic bytes).
MCAP_MAGIC = b"\x89MCAP0\r\n"


def _is_our_mcap(path: Path) -> bool:
    """Whether ``path`` is an MCAP file wmrsim wrote: its header record names the library."""
    return has_mark(path, MCAP_MAGIC, size=len(MCAP_MAGIC)) and has_mark(path, b"wmrsim",
                                                                         size=64)


def _is_our_parquet(path: Path) -> bool:
    """Whether ``path`` is a Parquet file :func:`write_parquet` wrote (its ``wmrsim.run`` key)."""
    import pyarrow.parquet as pq

    if not has_mark(path, b"PAR1", "tail", 4):
        return False
    try:
        return b"wmrsim.run" in (pq.read_schema(path).metadata or {})
    except Exception:  # noqa: BLE001 - any file pyarrow cannot read is not ours
        return False


def write_mcap(path: str | Path, trajectory: Trajectory, reference: np.ndarray | None = None,
               record: dict[str, Any] | None = None) -> Path:
    """Write a run as an MCAP file of ROS 2 messages in CDR (see the module docstring),
    atomically: a failure leaves an earlier file at ``path`` untouched. ``record`` (the
    run's ``run.json``) goes into a metadata record ``wmrsim`` (key ``run``, JSON), from
    which ``wmrsim identify`` reads the wheels that drove the run."""
    import json

    from mcap.writer import CompressionType, Writer

    store = typestore()
    path = owned_target(path, "out", "MCAP file", _is_our_mcap, suffixes=(".mcap",))
    with atomic_write(path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="wmrsim")
        if record is not None:
            writer.add_metadata("wmrsim", {"run": json.dumps(record)})
        channels: dict[str, int] = {}
        for topic, stamp, message in ros_messages(trajectory, reference):
            if topic not in channels:
                typename = TOPICS[topic]
                schema = writer.register_schema(
                    typename, "ros2msg", store.generate_msgdef(typename, ros_version=2)[0]
                    .encode())
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            data = store.serialize_cdr(message, TOPICS[topic])
            writer.add_message(channels[topic], stamp, bytes(data), stamp)
        writer.finish()
    return path


def write_rosbag2(folder: str | Path, trajectory: Trajectory,
                  reference: np.ndarray | None = None, storage: str = "sqlite3",
                  record: dict[str, Any] | None = None) -> Path:
    """Write a run as a rosbag2 folder (``metadata.yaml`` and a ``sqlite3`` or ``mcap``
    storage file), through ``rosbags``; the folder must not exist (rosbag2's own rule),
    and a failure removes what was begun. ``record`` (the run's ``run.json``) goes into
    the metadata's ``custom_data`` as ``wmrsim.run`` (JSON)."""
    import json
    import shutil

    from rosbags.rosbag2 import StoragePlugin, Writer

    folder = Path(folder)
    if not str(folder).strip():
        raise ConfigError("out", str(folder), "a rosbag2 folder path (it is empty)")
    if path_kind(folder, "out", "a rosbag2 folder path") != "missing":
        raise ConfigError("out", str(folder), "a new folder for the rosbag2 (it exists; "
                          "rosbag2 writes only new ones)")
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    store = typestore()
    folder.parent.mkdir(parents=True, exist_ok=True)
    # written under a staging folder with its final name (rosbag2 names its storage file
    # after the folder), then moved into place whole
    staging = folder.parent / f".{folder.name}.staging-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        writer = Writer(staging / folder.name, version=8, storage_plugin=plugin)
        if record is not None:
            writer.set_custom_data("wmrsim.run", json.dumps(record))
        with writer:
            connections: dict[str, Any] = {}
            for topic, stamp, message in ros_messages(trajectory, reference):
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, TOPICS[topic],
                                                               typestore=store)
                writer.write(connections[topic], stamp,
                             store.serialize_cdr(message, TOPICS[topic]))
        os.replace(staging / folder.name, folder)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return folder


def write_parquet(path: str | Path, trajectory: Trajectory,
                  metadata: dict[str, Any] | None = None) -> Path:
    """Write a run's table (the columns of ``trajectory.csv``) as Parquet, with the run's
    record (``run.json``) and the columns' units in the schema's metadata (``wmrsim.run``,
    ``wmrsim.units``, JSON), atomically."""
    import json

    import pyarrow as pa
    import pyarrow.parquet as pq

    path = owned_target(path, "out", "Parquet file", _is_our_parquet,
                        suffixes=(".parquet", ".pq"))
    table = trajectory.table()
    columns = trajectory.columns
    arrays = [pa.array(np.ascontiguousarray(table[:, k])) for k in range(len(columns))]
    units = {name: column_unit(name) for name in columns}
    meta = {"wmrsim.run": json.dumps(metadata or {}), "wmrsim.units": json.dumps(units)}
    schema = pa.schema([pa.field(name, pa.float64()) for name in columns], metadata=meta)
    with atomic_write(path, "wb") as stream:
        pq.write_table(pa.Table.from_arrays(arrays, schema=schema), stream)
    return path


# ---------------------------------------------------------------- reading


#: The topics a log is read from, by default.
READ_TOPICS = {"odom": "/odom", "joints": "/joint_states", "wrench": "/wrench"}
#: Most messages read from one bag.
MAX_MESSAGES = 5_000_000


def _stamp(message: Any, log_time: int) -> float:
    header = getattr(message, "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is not None and (stamp.sec or stamp.nanosec):
        return stamp.sec + 1e-9 * stamp.nanosec
    return 1e-9 * log_time


def _bag_record(folder: Path) -> dict[str, Any] | None:
    """The wmrsim run record in a rosbag2 folder's ``metadata.yaml`` (``custom_data``)."""
    import json

    from wmrsim.io.formats import read_document

    try:
        document = read_document(folder / "metadata.yaml", "rosbag2 metadata")
        custom = document["rosbag2_bagfile_information"].get("custom_data") or {}
        record = json.loads(custom["wmrsim.run"]) if "wmrsim.run" in custom else None
    except (ConfigError, KeyError, TypeError, AttributeError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def bag_columns(path: str | Path, topics: dict[str, str] | None = None
                ) -> tuple[dict[str, np.ndarray], dict[str, Any] | None]:
    """The log columns of an MCAP file or a rosbag2 folder, and the wmrsim run record an
    MCAP written by :func:`write_mcap` carries (None otherwise).

    ``nav_msgs/Odometry`` on ``topics["odom"]`` gives ``t`` (its stamps, s), the pose
    ``x, y, psi`` (yaw from the quaternion) and the twist in the child frame ``u, v, r``;
    ``sensor_msgs/JointState`` efforts on ``topics["joints"]`` give ``tau_w_1 ..`` in the
    order of its joint names; ``geometry_msgs/WrenchStamped`` on ``topics["wrench"]`` gives
    ``Fx, Fy, Mz``; both interpolated linearly at the odometry's times within their span.
    """
    import json

    topics = {**READ_TOPICS, **(topics or {})}
    path = Path(path)
    kind = path_kind(path, "file", "an MCAP file or a rosbag2 folder")
    # each message's numbers, taken as it is decoded (no message objects kept)
    found: dict[str, list[tuple[float, ...]]] = {name: [] for name in topics}
    joint_names: list[str] | None = None
    wanted = {topic: name for name, topic in topics.items()}
    record = None
    count = 0

    def take(name: str, stamp: float, message: Any) -> None:
        nonlocal joint_names
        if name == "odom":
            pose, twist = message.pose.pose, message.twist.twist
            found[name].append((stamp, pose.position.x, pose.position.y,
                                2.0 * math.atan2(pose.orientation.z, pose.orientation.w),
                                twist.linear.x, twist.linear.y, twist.angular.z))
        elif name == "wrench":
            wrench = message.wrench
            found[name].append((stamp, wrench.force.x, wrench.force.y, wrench.torque.z))
        else:
            names = list(message.name)
            if joint_names is None:
                joint_names = names
            efforts = list(message.effort)
            if len(efforts) != len(names) or sorted(names) != sorted(joint_names):
                raise ConfigError("file", f"{path}, topic {topics['joints']}", "JointState "
                                  "messages naming the same joints, each with its effort")
            order = {joint: k for k, joint in enumerate(names)}
            found[name].append((stamp, *(efforts[order[j]] for j in joint_names)))

    try:
        if kind == "folder":
            from rosbags.highlevel import AnyReader

            record = _bag_record(path)
            with AnyReader([path], default_typestore=typestore()) as reader:
                connections = [c for c in reader.connections if c.topic in wanted]
                for connection, log_time, raw in reader.messages(connections=connections):
                    message = reader.deserialize(raw, connection.msgtype)
                    take(wanted[connection.topic], _stamp(message, log_time), message)
                    count += 1
                    if count > MAX_MESSAGES:
                        break
        else:
            from mcap.reader import make_reader
            from mcap_ros2.decoder import DecoderFactory

            with open(path, "rb") as stream:
                reader = make_reader(stream, decoder_factories=[DecoderFactory()])
                for metadata in reader.iter_metadata():
                    if metadata.name == "wmrsim" and "run" in metadata.metadata:
                        record = json.loads(metadata.metadata["run"])
                for _, channel, message, decoded in reader.iter_decoded_messages(
                        topics=list(wanted)):
                    take(wanted[channel.topic], _stamp(decoded, message.log_time), decoded)
                    count += 1
                    if count > MAX_MESSAGES:
                        break
    except ConfigError:
        raise
    except Exception as error:  # the readers' own errors: a damaged or foreign file
        reason = " ".join(f"{type(error).__name__}: {error}".split())[:200]
        raise ConfigError("file", str(path), f"an MCAP file or a rosbag2 folder the readers "
                          f"can decode ({reason})") from None
    if count > MAX_MESSAGES:
        raise ConfigError("file", str(path), f"a log of at most {MAX_MESSAGES:,} messages")
    if not found["odom"]:
        raise ConfigError("file", str(path), f"nav_msgs/Odometry messages on "
                          f"{topics['odom']} (--odom-topic names another topic)")
    odom = np.array(sorted(found["odom"]))
    t = odom[:, 0]
    columns = {"t": t - t[0], "x": odom[:, 1], "y": odom[:, 2], "psi": np.unwrap(odom[:, 3]),
               "u": odom[:, 4], "v": odom[:, 5], "r": odom[:, 6]}
    keep = np.ones(len(t), dtype=bool)
    for name in ("joints", "wrench"):
        if not found[name]:
            continue
        values = np.array(sorted(found[name]))
        times = values[:, 0]
        width = values.shape[1] - 1
        keys = ([f"tau_w_{k + 1}" for k in range(width)] if name == "joints"
                else ["Fx", "Fy", "Mz"])
        for k, key in enumerate(keys):
            columns[key] = np.interp(t, times, values[:, k + 1])
        keep &= (t >= times[0]) & (t <= times[-1])
        if not keep.any():
            raise ConfigError("file", f"{path}, topic {topics[name]}", "messages whose times "
                              "overlap the odometry's")
    return {key: value[keep] for key, value in columns.items()}, record
