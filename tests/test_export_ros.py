"""Export for robotics tools: MCAP and rosbag2 with ROS 2 messages, Parquet; each file read
back with the libraries those tools use (mcap_ros2's decoder, rosbags, pyarrow)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from tests.conftest import DIFFERENTIAL, invoke, run_folder

from wmrsim.io.formats import load_run, read_table
from wmrsim.io.ros import TOPICS
from wmrsim.sim.sensors import wheel_angles


@pytest.fixture(scope="module")
def wheel_run(tmp_path_factory):
    """A differential run folder (wheel signals, a turning path)."""
    out = run_folder(DIFFERENTIAL, tmp_path_factory.mktemp("export"), "diff")
    return out


def decoded_mcap(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        messages = [(schema, channel, message, decoded) for schema, channel, message, decoded
                    in reader.iter_decoded_messages()]
        metadata = list(reader.iter_metadata())
    return header, messages, metadata


def yaw(q):
    return 2.0 * math.atan2(q.z, q.w)


def test_an_mcap_file_decodes_as_ros2_messages_equal_to_the_run(wheel_run, tmp_path):
    out = tmp_path / "run.mcap"
    result = invoke("export", wheel_run, "--out", out)
    assert result.exit_code == 0, result.output
    trajectory = load_run(wheel_run)
    header, messages, metadata = decoded_mcap(out)
    assert header.profile == "ros2"
    by_topic: dict[str, list] = {}
    for schema, channel, message, decoded in messages:
        assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
        assert schema.name == TOPICS[channel.topic]
        by_topic.setdefault(channel.topic, []).append((message, decoded))
    rows = len(trajectory.t)
    assert {topic: len(items) for topic, items in by_topic.items()} == {
        "/odom": rows, "/tf": rows, "/wrench": rows, "/joint_states": rows}
    for items in by_topic.values():
        stamps = [m.log_time for m, _ in items]
        assert stamps == sorted(stamps) and len(set(stamps)) == rows
    odom = [d for _, d in by_topic["/odom"]]
    stamp = np.array([d.header.stamp.sec + 1e-9 * d.header.stamp.nanosec for d in odom])
    assert stamp == pytest.approx(trajectory.t, abs=1e-9)
    assert {d.header.frame_id for d in odom} == {"odom"}
    assert {d.child_frame_id for d in odom} == {"base_link"}
    pose = np.array([[d.pose.pose.position.x, d.pose.pose.position.y, yaw(d.pose.pose.orientation)]
                     for d in odom])
    assert pose[:, :2] == pytest.approx(trajectory.eta[:, :2], abs=0, rel=0)
    assert np.abs(np.angle(np.exp(1j * (pose[:, 2] - trajectory.eta[:, 2])))).max() < 1e-12
    twist = np.array([[d.twist.twist.linear.x, d.twist.twist.linear.y, d.twist.twist.angular.z]
                      for d in odom])
    assert np.array_equal(twist, trajectory.zeta)          # the body twist is exactly zeta
    transforms = [d.transforms[0] for _, d in by_topic["/tf"]]
    assert [t.transform.translation.x for t in transforms] == trajectory.eta[:, 0].tolist()
    wrench = np.array([[d.wrench.force.x, d.wrench.force.y, d.wrench.torque.z]
                       for _, d in by_topic["/wrench"]])
    assert np.array_equal(wrench, trajectory.tau)
    joints = [d for _, d in by_topic["/joint_states"]]
    assert joints[0].name == ["wheel_1", "wheel_2"]
    phidot = np.column_stack([trajectory.extra["phidot_1"], trajectory.extra["phidot_2"]])
    assert np.array_equal(np.array([d.velocity for d in joints]), phidot)
    assert np.array_equal(np.array([d.effort for d in joints]),
                          np.column_stack([trajectory.extra["tau_w_1"],
                                           trajectory.extra["tau_w_2"]]))
    # the angle is the integral of the spin rate: its difference quotient is the mean rate
    angle = np.array([d.position for d in joints])
    assert np.diff(angle, axis=0) / np.diff(trajectory.t)[:, None] == pytest.approx(
        0.5 * (phidot[1:] + phidot[:-1]), rel=1e-12, abs=1e-12)
    record = json.loads(metadata[0].metadata["run"])
    assert metadata[0].name == "wmrsim" and record["scenario"]["wheels"]["layout"] == \
        "differential"


def test_a_rosbag2_folder_reads_back_with_rosbags_and_its_mcap_storage_with_mcap(wheel_run,
                                                                               tmp_path):
    from rosbags.highlevel import AnyReader

    from wmrsim.io.ros import typestore

    trajectory = load_run(wheel_run)
    for storage in ("sqlite3", "mcap"):
        bag = tmp_path / f"bag-{storage}"
        result = invoke("export", wheel_run, "--format", "rosbag2", "--storage", storage,
                        "--out", bag)
        assert result.exit_code == 0, result.output
        assert (bag / "metadata.yaml").is_file()
        with AnyReader([bag], default_typestore=typestore()) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
            assert counts == {"/odom": len(trajectory.t), "/tf": len(trajectory.t),
                              "/wrench": len(trajectory.t), "/joint_states": len(trajectory.t)}
            odom = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(
                connections=[c for c in reader.connections if c.topic == "/odom"])]
        assert [m.twist.twist.linear.x for m in odom] == trajectory.zeta[:, 0].tolist()
        if storage == "mcap":
            (storage_file,) = bag.glob("*.mcap")
            _, messages, _ = decoded_mcap(storage_file)
            assert len(messages) == 4 * len(trajectory.t)
        again = invoke("export", wheel_run, "--format", "rosbag2", "--out", bag)
        assert again.exit_code == 2 and "it exists; rosbag2 writes only new ones" in again.stderr


def test_parquet_carries_the_table_the_record_and_the_units(wheel_run, tmp_path):
    import pyarrow.parquet as pq

    result = invoke("export", wheel_run, "--format", "parquet")
    assert result.exit_code == 0, result.output
    path = wheel_run.parent / "diff.parquet"
    table = pq.read_table(path)
    header, data = read_table(wheel_run / "trajectory.csv")
    assert tuple(table.column_names) == header
    for k, name in enumerate(header):
        assert np.array_equal(table.column(name).to_numpy(), data[:, k])
    meta = table.schema.metadata
    assert json.loads(meta[b"wmrsim.run"]) == json.loads((wheel_run / "run.json").read_text())
    units = json.loads(meta[b"wmrsim.units"])
    assert units["u"] == "m/s" and units["tau_w_2"] == "N m" and units["Mz"] == "N m"


def test_a_tracking_run_carries_its_reference_path(tmp_path):
    out = tmp_path / "track"
    result = invoke("run", "examples/figure-eight-tracking.yaml", "--out", out,
                    "--no-animation", "--no-figures", "--quiet", "--duration", "2")
    assert result.exit_code == 0, result.output
    assert invoke("export", out, "--out", tmp_path / "track.mcap").exit_code == 0
    _, messages, _ = decoded_mcap(tmp_path / "track.mcap")
    paths = [d for _, channel, _, d in messages if channel.topic == "/reference/path"]
    assert len(paths) == 1
    _, rows = read_table(out / "tracking.csv")
    poses = paths[0].poses
    assert len(poses) == len(rows)
    assert [p.pose.position.x for p in poses] == rows[:, 1].tolist()
    assert np.abs(np.angle(np.exp(1j * (np.array([yaw(p.pose.orientation) for p in poses])
                                        - rows[:, 3])))).max() < 1e-12


def test_trajectory_to_mcap_and_what_is_refused(wheel_run, tmp_path):
    import wmrsim

    run = wmrsim.simulate(wmrsim.Robot(viscous=0.5), wrench=[1.0, 0.5, 0.1], duration=1.0)
    path = run.to_mcap(tmp_path / "body.mcap")
    _, messages, metadata = decoded_mcap(path)
    assert {channel.topic for _, channel, _, _ in messages} == {"/odom", "/tf", "/wrench"}
    assert metadata == []
    for options, expected in [
        (["--format", "bag"], "format: got 'bag'"),
        (["--storage", "mcap"], "no --storage: it applies to --format rosbag2"),
        (["--out", str(tmp_path)], "an MCAP file name ending in .mcap; this is a folder"),
        (["--out", ""], "a file path (it is empty)"),
    ]:
        result = invoke("export", wheel_run, *options)
        assert result.exit_code == 2, (options, result.output)
        assert expected in result.stderr, (options, result.stderr)
    assert invoke("export", tmp_path / "nothing").exit_code == 2


def test_a_failed_export_keeps_the_earlier_file(wheel_run, tmp_path, monkeypatch):
    from wmrsim.io import ros

    out = tmp_path / "kept.mcap"
    out.write_bytes(b"earlier")

    def broken(*args, **kwargs):  # the disk fills up while the messages are written
        raise OSError(28, "No space left on device")
        yield

    monkeypatch.setattr(ros, "ros_messages", broken)
    result = invoke("export", wheel_run, "--out", out)
    assert result.exit_code != 0
    assert out.read_bytes() == b"earlier"
    assert not list(tmp_path.glob(".kept.mcap.*"))


def test_identify_reads_mcap_and_rosbag2_logs(wheel_run, tmp_path):
    mcap_path = tmp_path / "log.mcap"
    assert invoke("export", wheel_run, "--out", mcap_path).exit_code == 0
    result = invoke("identify", mcap_path, "--out", tmp_path / "from-mcap", "--bootstrap", "0")
    assert result.exit_code == 0, result.output   # the wheels come from the file's record
    record = json.loads((tmp_path / "from-mcap" / "identification.json").read_text())
    assert record["mass"]["value"] == pytest.approx(8.0, rel=1e-6)
    bag = tmp_path / "log-bag"
    assert invoke("export", wheel_run, "--format", "rosbag2", "--out", bag).exit_code == 0
    result = invoke("identify", bag, "--out", tmp_path / "from-bag", "--bootstrap", "0",
                    "--layout", "differential", "--half-track", "0.15", "--wheel-radius",
                    "0.05", "--wheel-inertia", "2e-4")
    assert result.exit_code == 0, result.output
    record = json.loads((tmp_path / "from-bag" / "identification.json").read_text())
    assert record["inertia"]["value"] == pytest.approx(0.15, rel=1e-6)
    # the bag's metadata carries the run's record: its wheels and spin inertias
    result = invoke("identify", bag, "--out", tmp_path / "from-bag-record", "--bootstrap", "0")
    assert result.exit_code == 0, result.output
    record = json.loads((tmp_path / "from-bag-record" / "identification.json").read_text())
    assert record["mass"]["value"] == pytest.approx(8.0, rel=1e-6)
    missing = invoke("identify", bag, "--out", tmp_path / "x", "--odom-topic", "/nothing",
                     "--layout", "differential", "--half-track", "0.15", "--wheel-radius",
                     "0.05")
    assert missing.exit_code == 2 and "nav_msgs/Odometry messages on /nothing" in missing.stderr
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 64)
    refused = invoke("identify", garbage, "--out", tmp_path / "y")
    assert refused.exit_code == 2 and "an MCAP file or a rosbag2 folder" in refused.stderr
    assert wheel_angles(np.array([0.0, 1.0, 3.0]), np.array([[1.0], [3.0], [3.0]])).ravel(
    ).tolist() == [0.0, 2.0, 8.0]


def test_export_stays_outside_output_folders_and_refuses_broken_runs(wheel_run, tmp_path,
                                                                     monkeypatch):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(wheel_run, copy)
    monkeypatch.chdir(copy)
    result = invoke("export", ".")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "copy.mcap").is_file() and not list(copy.glob("*.mcap"))
    inside = invoke("export", ".", "--out", "inside.mcap")
    assert inside.exit_code == 2 and "outside other wmrsim output folders" in inside.stderr
    text = (copy / "trajectory.csv").read_text().splitlines()
    cells = text[5].split(",")
    cells[1] = "nan"
    text[5] = ",".join(cells)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "trajectory.csv").write_text("\n".join(text) + "\n")
    refused = invoke("export", broken, "--out", tmp_path / "b.mcap")
    assert refused.exit_code == 2 and "data row 5" in refused.stderr


def test_every_column_a_run_can_carry_has_a_unit(tmp_path):
    """Motors with a speed loop and every sensor: the Parquet export's units name each one."""
    import yaml

    import wmrsim
    from wmrsim.io.ros import write_parquet
    from wmrsim.sim.trajectory import column_unit

    scenario = yaml.safe_load(open("examples/differential-motors.yaml"))
    scenario["wheels"]["speed_loop"] = {"kp": 2.0, "ki": 20.0}
    scenario["input"] = {"wheel_speeds": [20.0, 25.0]}
    scenario["simulation"] = {"duration": 0.5, "dt": 1e-3, "method": "rk4", "output_dt": 0.01}
    scenario["sensors"] = {"seed": 1, "encoder": {"resolution": 4096},
                           "imu": {"yaw_rate_noise": 0.01}, "torque_noise": 0.01,
                           "wrench_noise": [0.1, 0.1, 0.01], "current_noise": 0.01,
                           "velocity_noise": [0.01, 0.01, 0.01], "pose_noise": [0.01] * 3}
    run = wmrsim.simulate_scenario(scenario)
    assert {"energy_magnetic", "e_phidot_1", "angle_1_measured", "u_odom", "ax_imu",
            "current_2_measured"} <= set(run.columns)
    path = write_parquet(tmp_path / "all.parquet", run)
    import pyarrow.parquet as pq

    units = json.loads(pq.read_schema(path).metadata[b"wmrsim.units"])
    assert [name for name, unit in units.items() if not unit] == []
    assert units["energy_magnetic"] == "J" and units["e_phidot_1"] == "rad"
    assert units["u_odom"] == "m/s" and units["ax_imu"] == "m/s^2"
    assert column_unit("not_a_column") == ""
