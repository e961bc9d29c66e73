"""The command line end to end, in temporary folders."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml
from PIL import Image

from conftest import BAD_SCENARIOS, invoke
from wmrsim.io.builtin import BUILTIN
from wmrsim.sim.trajectory import CSV_COLUMNS


def test_run_without_arguments_writes_every_output_of_the_default_scenario(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = invoke("run")
    assert result.exit_code == 0, result.output
    out = tmp_path / "wmrsim-out" / "viscous-diagonal"
    names = {p.name for p in out.iterdir()}
    assert names == {"trajectory.csv", "run.json", "states.png", "path.png", "inputs.png",
                     "energy.png", "animation.gif"}
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0] == ",".join(CSV_COLUMNS) == "t,x,y,psi,u,v,r,u_dot,v_dot,r_dot,Fx,Fy,Mz"
    assert len(lines) == 1 + 1001  # 100 s at output_dt = 0.1 s, both ends included
    table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[-1, 4:6], [2.0, 1.0], atol=2 * np.exp(-5) * 1.05)
    with Image.open(out / "states.png") as image:
        assert image.size == (1000, 600)
    with Image.open(out / "path.png") as image:
        assert image.size == (700, 600)
    for stem, size in (("inputs", (1000, 380)), ("energy", (1000, 450))):
        with Image.open(out / f"{stem}.png") as image:
            assert image.size == size
            assert np.asarray(image.convert("L"), dtype=float).std() > 5  # not blank
    with Image.open(out / "animation.gif") as gif:
        assert gif.size == (640, 480) and gif.n_frames == 200
        gif.seek(100)
        frame = np.asarray(gif.convert("RGB"), dtype=float)
        assert frame.std() > 10  # not blank
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "success" and record["method"] == "semi-implicit-euler"
    assert record["scenario"]["friction"]["viscous"] == 0.5
    assert set(record["outputs"]) == names and record["rows"] == 1001
    assert record["summary"]["steady_state"]["zeta"] == pytest.approx([2.0, 1.0, 0.0])
    assert record["wall_time_s"]["total"] > 0
    assert "steady state" in result.stdout


def test_run_a_file_with_overrides_and_a_chosen_folder(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump({**BUILTIN["circle"], "name": "mine"}))
    out = tmp_path / "results"
    result = invoke("run", str(path), "--out", str(out), "--method", "rk4", "--dt", "0.05",
                    "--duration", "20", "--no-animation", "--quiet")
    assert result.exit_code == 0, result.output
    assert not (out / "animation.gif").exists()
    record = json.loads((out / "run.json").read_text())
    assert record["scenario"]["simulation"]["method"] == "rk4"
    vector = tmp_path / "vector"
    assert invoke("run", str(path), "--out", str(vector), "--no-animation", "--quiet",
                  "--figures", "svg").exit_code == 0
    assert (vector / "states.svg").read_text().lstrip().startswith("<?xml")
    assert invoke("run", str(path), "--figures", "bmp").exit_code == 2
    bare = tmp_path / "bare"
    assert invoke("run", str(path), "--out", str(bare), "--no-animation", "--no-figures",
                  "--quiet").exit_code == 0
    assert {p.name for p in bare.iterdir()} == {"trajectory.csv", "run.json"}
    assert len((out / "trajectory.csv").read_text().splitlines()) == 1 + 201
    assert result.stdout == ""


@pytest.mark.parametrize(("data", "key", "words"), BAD_SCENARIOS)
def test_bad_input_exits_2_with_the_key_path_and_no_traceback(tmp_path, data, key, words):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    result = invoke("run", str(path), "--out", str(tmp_path / "out"))
    assert result.exit_code == 2
    assert f"{key}: got " in result.stderr and words in result.stderr
    assert "Traceback" not in result.output + result.stderr
    assert not (tmp_path / "out").exists()
    assert invoke("check", str(path)).exit_code == 2


def test_unknown_scenario_and_bad_options_exit_2(tmp_path):
    assert invoke("run", "no-such-scenario").exit_code == 2
    assert invoke("run", "push", "--dt", "-1", "--out", str(tmp_path)).exit_code == 2
    assert invoke("run", "push", "--method", "rk5", "--out", str(tmp_path)).exit_code == 2
    assert invoke("run", "push", "--fps", "0", "--out", str(tmp_path)).exit_code == 2


def test_a_run_that_blows_up_exits_3_and_keeps_the_partial_trajectory(tmp_path):
    path = tmp_path / "spin.yaml"
    path.write_text(yaml.safe_dump({
        "name": "spin",
        "initial": {"velocity": [1.0, 0.0, 10.0]},
        "simulation": {"duration": 100.0, "dt": 1.0, "method": "euler"},
    }))
    out = tmp_path / "out"
    result = invoke("run", str(path), "--out", str(out))
    assert result.exit_code == 3
    assert "diverged" in result.stderr and "Traceback" not in result.stderr
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert 5 < rows.shape[0] < 100 and np.all(np.isfinite(rows))
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "failed" and "diverged" in record["message"]
    assert not (out / "animation.gif").exists()


def test_scenarios_lists_and_exports_the_built_ins():
    result = invoke("scenarios")
    assert result.exit_code == 0
    lines = result.stdout.splitlines()
    assert max(map(len, lines)) <= 80  # readable in an 80-column terminal
    words = " ".join(result.stdout.split())
    for name, data in BUILTIN.items():  # never truncated: each row whole, in words
        wrench = ", ".join(f"{value:g}" for value in data["input"]["wrench"])
        assert (f"{name} {wrench} {data['friction']['viscous']:g} "
                f"{data['simulation']['duration']:g} {' '.join(data['description'].split())}"
                in words), name
    exported = invoke("scenarios", "--export", "circle")
    assert yaml.safe_load(exported.stdout) == BUILTIN["circle"]
    assert invoke("scenarios", "--export", "nope").exit_code == 2


def test_check_accepts_a_good_file(tmp_path):
    path = tmp_path / "good.yaml"
    path.write_text("name: good\ninitial:\n  pose: [0, 0, 45 deg]\n")
    result = invoke("check", str(path))
    assert result.exit_code == 0 and "ok: good" in result.stdout


def test_the_installed_console_script_reports_errors_without_a_traceback(tmp_path):
    script = shutil.which("wmrsim") or str(
        __import__("pathlib").Path(sys.executable).with_name("wmrsim"))
    version = subprocess.run([script, "--version"], capture_output=True, text=True, check=False)
    assert version.returncode == 0 and version.stdout.startswith("wmrsim ")
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: {inertia: 0}\n")
    failed = subprocess.run([script, "run", str(bad)], capture_output=True, text=True,
                            cwd=tmp_path, check=False)
    assert failed.returncode == 2
    assert "robot.inertia" in failed.stderr and "Traceback" not in failed.stderr


def test_an_unwritable_output_folder_exits_1_and_says_where(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    result = invoke("run", "push", "--out", str(blocker / "out"), "--no-animation")
    assert result.exit_code == 1
    assert "cannot write outputs" in result.stderr and "a-file" in result.stderr
    assert blocker.read_text() == "not a folder"


EXAMPLE = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / \
    "figure-eight-tracking.yaml"


def test_a_tracking_run_writes_errors_that_match_the_reference(tmp_path):
    out = tmp_path / "eight"
    result = invoke("run", str(EXAMPLE), "--out", str(out), "--no-animation", "--quiet",
                    "--duration", "9")
    assert result.exit_code == 0, result.output
    table = np.loadtxt(out / "tracking.csv", delimiter=",", skiprows=1)
    assert (out / "tracking.csv").read_text().splitlines()[0] == "t,x_d,y_d,psi_d,e_x,e_y,e_psi"
    states = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 1:3] - states[:, 1:3], table[:, 4:6], atol=1e-12)
    # the figure-eight of the example: x_d = 3 sin(0.35 t), y_d = 1.5 sin(0.7 t)
    np.testing.assert_allclose(table[:, 1], 3.0 * np.sin(0.35 * table[:, 0]), atol=1e-12)
    np.testing.assert_allclose(table[:, 2], 1.5 * np.sin(0.7 * table[:, 0]), atol=1e-12)
    record = json.loads((out / "run.json").read_text())
    assert max(record["summary"]["tracking"]["max"]) < 0.05  # 20 % model mismatch
    assert {"tracking.csv", "tracking.png"} <= set(record["outputs"])


def test_inverse_writes_the_required_wrench(tmp_path):
    out = tmp_path / "inverse"
    result = invoke("inverse", str(EXAMPLE), "--out", str(out))
    assert result.exit_code == 0, result.output
    table = np.loadtxt(out / "required_wrench.csv", delimiter=",", skiprows=1)
    assert table.shape == (721, 11)  # 36 s every 0.05 s
    record = json.loads((out / "inverse.json").read_text())
    np.testing.assert_allclose(record["peak"]["body"], np.abs(table[:, 4:7]).max(axis=0))
    # no sideslip on the tangent heading, y_bc = 0: F_y = m (u r + x_bc r_dot) > 0 somewhere
    assert record["peak"]["body"][1] > 1.0
    with Image.open(out / "required_wrench.png") as image:
        assert image.size == (1000, 600)
    missing = tmp_path / "plain.yaml"
    missing.write_text("name: plain\n")
    failed = invoke("inverse", str(missing))
    assert failed.exit_code == 2 and "reference" in failed.stderr


def test_the_help_lists_every_method():
    from wmrsim import cli
    from wmrsim.sim.integrators import METHODS

    assert cli.METHOD_NAMES == METHODS


def test_bad_picture_options_are_named_by_their_flags():
    result = invoke("run", "push", "--figures", "bmp", "--no-animation")
    assert result.exit_code == 2 and "--figures: got 'bmp'" in result.output
    result = invoke("run", "push", "--format", "avi")
    assert result.exit_code == 2 and "--format: got 'avi'" in result.output
