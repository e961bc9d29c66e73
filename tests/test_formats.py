"""File formats: tables, trajectories and run records, each read back by the reader beside it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import OFFSET_ROBOT
from wmrsim import ConfigError, SineWrench, Trajectory, simulate
from wmrsim.io.formats import (
    RunRecord,
    atomic_write,
    load_run,
    read_input_table,
    read_json,
    read_table,
    read_trajectory,
    write_json,
    write_table,
    write_trajectory,
)
from wmrsim.sim.trajectory import CSV_COLUMNS


@pytest.fixture(scope="module")
def run():
    wrench = SineWrench(offset=[1.0, 0.2, 0.1], amplitude=[0.5, 0.5, 0.05], omega=[1, 2, 3],
                        phase=[0, 0, 0])
    return simulate(OFFSET_ROBOT, [1, 2, 0.5], [0.1, 0.0, 0.2], wrench, duration=2.0, dt=1e-2,
                    method="rk4", name="rich")


def test_npz_round_trip_is_lossless(run, tmp_path):
    loaded = Trajectory.load(run.save(tmp_path / "run.npz"))
    for key in ("t", "eta", "zeta", "zeta_dot", "tau"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(run, key))
    assert loaded.robot == run.robot and loaded.method == "rk4" and loaded.name == "rich"



def test_csv_has_the_documented_header_and_round_trips(run, tmp_path):
    path = run.to_csv(tmp_path / "trajectory.csv")
    assert path.read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    loaded = Trajectory.load(path)
    np.testing.assert_array_equal(loaded.eta, run.eta)
    np.testing.assert_array_equal(loaded.tau, run.tau)



def test_a_failed_write_leaves_the_earlier_file_intact(tmp_path):
    path = tmp_path / "trajectory.csv"
    path.write_text("earlier results\n")
    with pytest.raises(RuntimeError):
        with atomic_write(path) as stream:
            stream.write("half of a new file")
            raise RuntimeError("disk full")
    assert path.read_text() == "earlier results\n"
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.csv"]


def test_tables_round_trip_at_full_precision_and_a_bom_is_accepted(tmp_path):
    table = np.array([[0.1, 1 / 3, -2e-300], [1.0, np.pi, 7.0]])
    path = write_table(tmp_path / "t.csv", table, ("t", "a", "b"))
    header, read = read_table(path, ("t", "a", "b"))
    assert header == ("t", "a", "b")
    np.testing.assert_array_equal(read, table)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    np.testing.assert_array_equal(read_table(bom, ("t", "a", "b"))[1], table)


@pytest.mark.parametrize(("content", "words"), [
    (b"t,Fx,Fy,Mz\n0,1,2\n", "data row 1"),
    (b"t,Fx,Fy,Mz\n0,1,2,3\n1,1,x,3\n", "data row 2"),
    (b"t,Fx,Fy,Mz\n\xff\xfe\x00\x01\n", "UTF-8"),
    (b"time,Fx,Fy,Mz\n0,0,0,0\n", "header"),
])
def test_bad_tables_name_the_file_and_the_problem(tmp_path, content, words):
    path = tmp_path / "bad.csv"
    path.write_bytes(content)
    with pytest.raises(ConfigError) as caught:
        read_table(path, ("t", "Fx", "Fy", "Mz"))
    assert words in str(caught.value) and "bad.csv" in str(caught.value)


def test_input_tables_of_any_width_become_table_schedules(tmp_path):
    path = tmp_path / "wheels.csv"
    path.write_text("t,tau_w_1,tau_w_2\n0,0,1\n2,1,1\n")
    schedule = read_input_table(path, ("tau_w_1", "tau_w_2"), "N m, one per wheel")
    np.testing.assert_allclose(schedule(1.0), [0.5, 1.0])
    path.write_text("t,tau_w_1,tau_w_2\n2,0,1\n1,1,1\n")
    with pytest.raises(ConfigError, match="column t"):
        read_input_table(path, ("tau_w_1", "tau_w_2"), "N m, one per wheel")


def test_extras_round_trip_through_csv_and_npz(run, tmp_path):
    marked = Trajectory(run.t, run.eta, run.zeta, run.zeta_dot, run.tau, robot=run.robot,
                        extra={"phidot_1": np.sin(run.t)})
    for name in ("x.csv", "x.npz"):
        back = read_trajectory(write_trajectory(marked, tmp_path / name))
        np.testing.assert_array_equal(back.extra["phidot_1"], np.sin(run.t))
    assert (tmp_path / "x.csv").read_text().splitlines()[0].endswith(",Mz,phidot_1")


def test_a_run_folder_is_read_by_its_folder_name(run, tmp_path):
    write_trajectory(run, tmp_path / "my-run" / "trajectory.csv")
    loaded = load_run(tmp_path / "my-run")
    assert loaded.name == "my-run" and len(loaded) == len(run)
    with pytest.raises(ConfigError, match="run folder"):
        load_run(tmp_path / "nothing-here")


def test_run_records_round_trip_and_damaged_ones_name_the_file(tmp_path):
    record = RunRecord(scenario={"name": "circle"}, method="rk4", frame="body",
                       status="success", message="ok", warnings=[], rows=3,
                       wall_time_s={"total": 0.1}, summary={}, outputs=["run.json"],
                       wmrsim_version="0.2.0", extra={"note": 1})
    record.write(tmp_path)
    assert RunRecord.read(tmp_path) == record and RunRecord.read(tmp_path).name == "circle"
    for damage in ("{not json", "[1, 2]", json.dumps({"scenario": "circle"}), ""):
        (tmp_path / "run.json").write_text(damage)
        with pytest.raises(ConfigError, match="run.json"):
            RunRecord.read(tmp_path)
    write_json(tmp_path / "deep.json", {"a": 1})
    assert read_json(tmp_path / "deep.json") == {"a": 1}
    (tmp_path / "deep.json").write_text("[" * 100_000)
    with pytest.raises(ConfigError, match="valid JSON"):
        read_json(tmp_path / "deep.json")
