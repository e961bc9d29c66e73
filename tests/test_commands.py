"""The command functions as a library: run folders, shared drawing, errors that cross processes."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest

from wmrsim import ConfigError, OutputError, SimulationError
from wmrsim.commands import run as run_command
from wmrsim.commands.run import OutputOptions, run_scenario, run_shared
from wmrsim.errors import ConfigErrors
from wmrsim.io.formats import RunRecord, read_trajectory
from wmrsim.viz.animation import AnimationOptions


def pid_job(name):
    return lambda: f"{name}:{os.getpid()}"


def failing_job():
    raise ConfigError("figure_format", "bmp", "png, svg or pdf")


@pytest.mark.skipif(not run_command._can_fork(), reason="needs fork and a second core")
def test_shared_jobs_run_in_two_processes_and_come_back_in_order():
    jobs = [(1.0, pid_job(f"job{i}")) for i in range(4)] + [(10.0, pid_job("kept"))]
    names = run_shared(jobs, keep=4)
    assert [name.split(":")[0] for name in names] == ["job0", "job1", "job2", "job3", "kept"]
    pids = {name.split(":")[1] for name in names}
    assert len(pids) == 2 and names[4].endswith(str(os.getpid()))  # the kept job stays here


@pytest.mark.skipif(not run_command._can_fork(), reason="needs fork and a second core")
def test_an_error_in_the_other_process_is_raised_here():
    with pytest.raises(ConfigError, match="figure_format: got 'bmp'"):
        run_shared([(5.0, pid_job("here")), (1.0, failing_job)], keep=0)


def test_errors_survive_pickling_with_their_fields():
    config = ConfigError("robot.mass", -1.0, "a positive finite number (kg)")
    several = ConfigErrors([config, ConfigError("dt", 0, "positive")])
    failure = SimulationError("diverged", time=1.5, step=15, component="zeta[2] (r)")
    output = OutputError("wmrsim-out/x", PermissionError(13, "Permission denied"))
    for error in (config, several, failure, output):
        copy = pickle.loads(pickle.dumps(error))
        assert type(copy) is type(error) and str(copy) == str(error)
    assert pickle.loads(pickle.dumps(failure)).step == 15
    assert [e.path for e in pickle.loads(pickle.dumps(several)).errors] == ["robot.mass", "dt"]


def test_run_scenario_writes_a_folder_whose_record_lists_its_files(tmp_path):
    outcome = run_scenario("push", out=tmp_path / "push", overrides={"duration": 2.0},
                           outputs=OutputOptions(figure_format="svg", animation=None))
    folder = tmp_path / "push"
    record = RunRecord.read(folder)
    assert sorted(record.outputs) == sorted(p.name for p in folder.iterdir())
    assert record.scenario["simulation"]["duration"] == 2.0 and record.status == "success"
    stored = read_trajectory(folder / "trajectory.csv")
    np.testing.assert_allclose(stored.zeta[-1], outcome.trajectory.zeta[-1], rtol=1e-15)
    np.testing.assert_allclose(stored.zeta[-1, 0], 0.1 * 2.0, rtol=1e-12)  # u = F t / m


def test_bad_output_options_name_the_argument():
    with pytest.raises(ConfigError, match="figure_format"):
        OutputOptions(figure_format="bmp")
    with pytest.raises(ConfigError, match="video_format"):
        OutputOptions(video_format="avi")


def listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_a_rerun_replaces_the_whole_folder_and_the_record_lists_exactly_its_files(tmp_path):
    folder = tmp_path / "push"
    run_scenario("push", out=folder, outputs=OutputOptions(figure_format="png",
                                                           animation=AnimationOptions(
                                                               max_frames=4)))
    assert "animation.gif" in listing(folder)
    run_scenario("push", out=folder, outputs=OutputOptions(figure_format=None, animation=None))
    assert listing(folder) == ["run.json", "trajectory.csv"]  # no stale GIF or figures
    assert sorted(RunRecord.read(folder).outputs) == listing(folder)
    assert not list(tmp_path.glob(".push.*"))  # no staging or previous folder left behind


def test_a_failed_run_over_a_good_one_leaves_only_the_failed_run(tmp_path):
    folder = tmp_path / "run"
    run_scenario("push", out=folder)
    bad = {"name": "bad", "robot": {"mass": 10.0, "inertia": 0.1},
           "initial": {"velocity": [1.0, 0.0, 10.0]},
           "simulation": {"duration": 100.0, "dt": 1.0, "method": "euler"}}
    outcome = run_scenario(bad, out=folder)
    assert outcome.failure is not None and RunRecord.read(folder).status == "failed"
    assert "animation.gif" not in listing(folder)
    assert sorted(RunRecord.read(folder).outputs) == listing(folder)


def test_a_folder_with_files_wmrsim_did_not_write_is_never_replaced(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "thesis.tex").write_text("precious")
    with pytest.raises(ConfigError, match="thesis.tex"):
        run_scenario("push", out=folder)
    assert (folder / "thesis.tex").read_text() == "precious"
    with pytest.raises(ConfigError, match="this is a file"):
        run_scenario("push", out=folder / "thesis.tex")


def test_the_report_joins_the_outputs_and_a_rerun_keeps_working(tmp_path):
    from wmrsim.viz.report import write_report

    folder = tmp_path / "circle"
    run_scenario("circle", out=folder, outputs=OutputOptions(figure_format=None, animation=None))
    write_report(folder)
    assert "report.html" in RunRecord.read(folder).outputs
    assert sorted(RunRecord.read(folder).outputs) == listing(folder)
    run_scenario("circle", out=folder, outputs=OutputOptions(figure_format=None, animation=None))
    assert "report.html" not in listing(folder)


def test_a_scenario_file_writes_under_its_own_name_and_dt_alone_refits_output_dt(tmp_path,
                                                                                 monkeypatch):
    import yaml

    from wmrsim.io.builtin import BUILTIN

    monkeypatch.chdir(tmp_path)
    (tmp_path / "my-circle.yaml").write_text(yaml.safe_dump(BUILTIN["circle"]))
    outcome = run_scenario("my-circle.yaml", overrides={"dt": 0.2, "duration": 10.0},
                           outputs=OutputOptions(figure_format=None, animation=None))
    assert outcome.folder == run_command.Path("wmrsim-out/my-circle")
    assert outcome.run.options.output_dt == pytest.approx(0.2)
    assert "output_dt 0.1 s is not a whole multiple of dt = 0.2 s" in outcome.record.notes[0]
    assert len(outcome.trajectory) == 51


@pytest.mark.slow
def test_a_run_killed_mid_way_leaves_the_previous_folder_intact(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    folder = tmp_path / "push"
    run_scenario("push", out=folder, outputs=OutputOptions(figure_format=None, animation=None))
    before = {name: (folder / name).read_bytes() for name in listing(folder)}
    child = subprocess.Popen([sys.executable, "-m", "wmrsim", "run", "circle", "--out",
                              str(folder), "--quiet", "--format", "mp4", "--max-frames", "20000",
                              "--fps", "120", "--speed", "0.01"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    staging = None
    while time.monotonic() < deadline and child.poll() is None:
        found = [p for p in tmp_path.glob(".push.staging-*") if (p / "trajectory.csv").exists()]
        if found:
            staging = found[0]
            time.sleep(0.5)  # well inside the animation
            break
        time.sleep(0.05)
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert staging is not None, "the run ended before it could be killed"
    assert {name: (folder / name).read_bytes() for name in listing(folder)} == before
    assert RunRecord.read(folder).scenario["name"] == "push"
    run_scenario("push", out=folder, outputs=OutputOptions(figure_format=None, animation=None))
    assert not list(tmp_path.glob(".push.*"))  # what the killed run left is tidied


@pytest.mark.slow
def test_ctrl_c_ends_a_run_with_130_and_removes_its_staging_folder(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    folder = tmp_path / "circle"
    child = subprocess.Popen([sys.executable, "-m", "wmrsim", "run", "circle", "--out",
                              str(folder), "--quiet", "--format", "mp4", "--max-frames", "20000",
                              "--fps", "120", "--speed", "0.01"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline \
                and not list(tmp_path.glob(".circle.staging-*/run.json")):
            if list(tmp_path.glob(".circle.staging-*/trajectory.csv")):
                break
            time.sleep(0.05)
        time.sleep(0.5)
        child.send_signal(signal.SIGINT)
        _, stderr = child.communicate(timeout=60)
    finally:  # a child that did not stop must not run on after the test
        child.kill()
        child.wait()
    assert child.returncode == 130 and "interrupted" in stderr and "Traceback" not in stderr
    assert not folder.exists() and not list(tmp_path.glob(".circle.*"))


_LONG_KERNEL = """
import signal, sys, wmrsim
# a job started in the background by a shell inherits SIGINT ignored: Ctrl-C is the subject
signal.signal(signal.SIGINT, signal.default_int_handler)
robot = wmrsim.Robot()
small = dict(duration=1.0, dt=1e-3, method="rk4")
long = dict(duration=1e4, dt=1e-5, method="rk4", output_dt=1e3)
if sys.argv[1] == "single":
    run = lambda **k: wmrsim.simulate(robot, wrench=[1, 0, 0.1], engine="compiled", **k)
else:
    run = lambda **k: wmrsim.simulate_batch([robot] * 4, wrench=[1, 0, 0.1], save="final", **k)
run(**small)  # compiles (or loads) the kernel
print("go", flush=True)
try:
    run(**long)
except KeyboardInterrupt:
    print("stopped", flush=True)
    sys.exit(7)
"""


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["single", "batch"])
def test_ctrl_c_stops_a_compiled_kernel_within_a_second(kind):
    """1e9 steps would take minutes; SIGINT must stop the compiled loop almost at once."""
    import signal
    import subprocess
    import sys
    import time

    child = subprocess.Popen([sys.executable, "-c", _LONG_KERNEL, kind], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "go"
        time.sleep(1.0)
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=60)
    finally:  # a child that did not stop must not run on (1e9 steps) after the test
        child.kill()
        child.wait()
    assert child.returncode == 7, err
    assert out.strip() == "stopped"
    assert time.monotonic() - sent < 5.0
