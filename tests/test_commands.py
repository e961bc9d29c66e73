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
