"""Sweeps end to end: the table against simulate, grids, sensitivity against closed forms,
failures, bad specs, resume after a kill, and the Dask backends."""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from tests.conftest import invoke

from wmrsim.errors import ConfigError, ConfigErrors, SimulationError, WmrsimWarning
from wmrsim.io.scenario import build_run
from wmrsim.studies.designs import Distribution, morris_points, morris_unit_points, saltelli_points
from wmrsim.studies.execute import run_chunk, vector_refusal
from wmrsim.studies.run import read_table, sweep
from wmrsim.studies.sensitivity import morris_indices, sobol_indices
from wmrsim.studies.spec import load_sweep

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CIRCLE = {"base": "circle", "design": {"type": "random", "samples": 300, "seed": 3},
          "parameters": {"robot.mass": {"uniform": [5.0, 15.0]},
                         "robot.com[0]": {"uniform": [-0.1, 0.1]},
                         "friction.viscous": {"normal": [0.5, 0.2]},
                         "input.wrench[2]": {"uniform": [0.0, 0.2]}},
          "metrics": ["final.x", "final.psi", "final.u", "final.r", "max.r", "min.u",
                      "max.speed", "energy.input", "energy.friction", "max.wrench.Mz"],
          "chunk": 128}


def expected_metrics(study, row):
    """The metrics of one sample from its own scenario and simulate, computed here."""
    run = build_run(study.scenario(row), study.folder)
    options = replace(run.options, engine="compiled")
    run.model.check(run.eta0, run.zeta0, options)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WmrsimWarning)
        trajectory = run.model.simulate(run.eta0, run.zeta0, options)
    states = np.column_stack([trajectory.eta, trajectory.zeta])
    works = trajectory.works()
    names = ("x", "y", "psi", "u", "v", "r")
    out = {}
    for name in study.metrics:
        group, _, what = name.partition(".")
        if group == "final":
            out[name] = states[-1, names.index(what)]
        elif name == "max.speed":
            out[name] = max(math.hypot(u, v) for u, v in trajectory.zeta[:, :2])
        elif group in ("min", "max") and what in names:
            column = states[:, names.index(what)]
            out[name] = column.min() if group == "min" else column.max()
        elif name == "max.wrench.Mz":
            out[name] = trajectory.tau[:, 2].max()
        elif name == "energy.input":
            out[name] = works["W_input"][-1]
        elif name == "energy.friction":
            out[name] = works["W_viscous"][-1]
        elif name == "peak.wheel_torque":
            out[name] = max(np.abs(trajectory.extra["tau_w_1"]).max(),
                            np.abs(trajectory.extra["tau_w_2"]).max())
        elif name == "peak.lateral_force":
            out[name] = np.abs(trajectory.extra["F_lat"]).max()
    return out


def check_rows(study, table, rows):
    for i in rows:
        row = table.iloc[i]
        values = [row[path] for path in study.paths]
        assert np.array_equal(values, study.points(int(row["sample"]), 1)[0])
        try:
            expected = expected_metrics(study, values)
        except (ConfigError, ConfigErrors):
            assert row["status"] == "refused" and row["reason"], row
            continue
        except SimulationError as error:
            assert row["status"] == "diverged" and row["t_fail"] == error.time
            continue
        assert row["status"] == "ok", row["reason"]
        for name, value in expected.items():
            assert row[name] == pytest.approx(value, rel=1e-12, abs=1e-12), name


def test_vectorised_rows_equal_simulate_of_their_scenarios():
    study = load_sweep(CIRCLE)
    assert vector_refusal(study) == ""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WmrsimWarning)
        table = sweep(study, scheduler="serial")
    assert list(table["sample"]) == list(range(300))
    statuses = set(table["status"])
    assert "refused" in statuses  # viscous ~ N(0.5, 0.2) reaches below zero
    refused = table[table["status"] == "refused"]
    assert all("friction.viscous" in reason for reason in refused["reason"])
    assert refused[["final.u", "energy.input"]].isna().all().all()
    rng = np.random.default_rng(0)
    check_rows(study, table, [*rng.choice(300, 12, replace=False),
                              *refused.index[:2]])


def test_per_sample_rows_equal_simulate_for_a_differential_drive(tmp_path):
    base = yaml.safe_load((EXAMPLES / "differential-circle.yaml").read_text())
    base["simulation"].update(duration=2.0, dt=0.01)
    (tmp_path / "diff.yaml").write_text(yaml.safe_dump(base))
    study = load_sweep({"base": str(tmp_path / "diff.yaml"),
                        "design": {"type": "lhs", "samples": 6, "seed": 1},
                        "parameters": {"robot.mass": {"uniform": [6.0, 14.0]},
                                       "input.wheel_torques[1]": {"uniform": [0.1, 0.4]}},
                        "metrics": ["final.u", "final.r", "max.r", "peak.wheel_torque",
                                    "peak.lateral_force", "energy.input"], "chunk": 4})
    assert "wheels" in vector_refusal(study)
    table = sweep(study, scheduler="serial")
    assert (table["status"] == "ok").all()
    check_rows(study, table, range(6))


def test_a_diverging_sample_is_marked_with_its_time_on_both_paths():
    spec = {**CIRCLE, "design": {"type": "grid"}, "metrics": ["final.r"],
            "parameters": {"robot.inertia": {"values": [0.1, 1e-4]}}}
    study = load_sweep(spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WmrsimWarning)
        table = sweep(study, scheduler="serial")
    assert list(table["status"]) == ["ok", "diverged"]
    assert np.isnan(table["final.r"][1]) and table["t_fail"][1] > 0
    check_rows(study, table, [0, 1])  # t_fail equal to simulate's SimulationError.time


def test_grid_rows_are_the_cartesian_product():
    spec = {"base": "circle", "design": {"type": "grid"}, "metrics": ["final.r"],
            "parameters": {"input.wrench[2]": {"values": [0.05, 0.1, 0.2]},
                           "friction.viscous": {"linspace": [0.3, 0.7, 5]},
                           "robot.mass": {"values": [8.0, 12.0]}}, "chunk": 7}
    table = sweep(spec, scheduler="serial")
    product = list(itertools.product([0.05, 0.1, 0.2], np.linspace(0.3, 0.7, 5), [8.0, 12.0]))
    assert [tuple(row) for row in table[list(spec["parameters"])].to_numpy()] == product
    # with the centre of mass at B the yaw rate settles at M_z / b_r whatever the mass
    assert np.allclose(table["final.r"], table["input.wrench[2]"] / table["friction.viscous"],
                       rtol=1e-9)


def test_ishigami_indices_within_their_confidence_intervals():
    a, b = 7.0, 0.1
    parameters = [Distribution("uniform", (-math.pi, math.pi), f"x{i}") for i in range(3)]
    x = saltelli_points(parameters, 11, 0, 2048 * 5, 2048)
    y = np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])
    v1 = 0.5 * (1 + b * math.pi**4 / 5) ** 2
    v2, v13 = a**2 / 8, b**2 * math.pi**8 * 8 / 225
    total = v1 + v2 + v13
    s1, st = np.array([v1, v2, 0.0]) / total, np.array([v1 + v13, v2, v13]) / total
    result = sobol_indices(["x0", "x1", "x2"], y, np.ones(len(y), bool), seed=1)
    assert np.all(np.abs(result["S1"] - s1) <= result["S1_conf"])
    assert np.all(np.abs(result["ST"] - st) <= result["ST_conf"])


def test_saltelli_rows_equal_salib_sample():
    from SALib.sample import sobol

    problem = {"num_vars": 3, "names": list("abc"), "bounds": [[1, 3], [-1, 2], [0, 1]]}
    parameters = [Distribution("uniform", tuple(map(float, bounds)), name)
                  for name, bounds in zip("abc", problem["bounds"], strict=True)]
    for second in (False, True):
        table = sobol.sample(problem, 32, calc_second_order=second, seed=5)
        assert np.array_equal(saltelli_points(parameters, 5, 0, len(table), 32, second), table)
        assert np.array_equal(saltelli_points(parameters, 5, 37, 50, 32, second),
                              table[37:87])


def test_morris_effects_of_a_linear_function_are_its_slopes_times_the_range():
    slopes, bounds = np.array([3.0, -1.0, 0.5]), [(0.0, 2.0), (-1.0, 1.0), (10.0, 14.0)]
    parameters = [Distribution("uniform", bound, f"x{i}") for i, bound in enumerate(bounds)]
    x = morris_points(parameters, 4, 0, 40 * 4, 40, 4)
    unit = morris_unit_points(3, 4, 0, 40 * 4, 40, 4)
    result = morris_indices(["x0", "x1", "x2"], unit, x @ slopes, np.ones(160, bool), seed=0)
    spans = np.array([hi - lo for lo, hi in bounds])
    assert np.allclose(result["mu_star"], np.abs(slopes) * spans)
    assert np.allclose(result["mu"], slopes * spans) and np.allclose(result["sigma"], 0.0)


def test_yaw_rate_sobol_split_is_the_closed_form(tmp_path):
    """r_ss = M_z / b_r with the centre of mass at B: mass has no part; the split between
    M_z ~ U(m0, m1) and b ~ U(b0, b1) follows from E[1/b] and E[1/b^2]."""
    (m0, m1), (b0, b1) = (0.05, 0.15), (0.3, 0.7)
    spec = {"base": "circle", "design": {"type": "saltelli", "samples": 1024, "seed": 2},
            "parameters": {"robot.mass": {"uniform": [5.0, 15.0]},
                           "friction.viscous": {"uniform": [b0, b1]},
                           "input.wrench[2]": {"uniform": [m0, m1]}},
            "metrics": ["final.r"], "chunk": 2048}
    out = tmp_path / "study"
    result = invoke("sweep", tmp_path / "s.yaml", "--out", out, "--scheduler", "serial",
                    "--quiet") if (tmp_path / "s.yaml").write_text(yaml.safe_dump(spec)) \
        else None
    assert result.exit_code == 0, result.output
    inv, inv2 = math.log(b1 / b0) / (b1 - b0), 1 / (b0 * b1)
    mean_m, var_m = (m0 + m1) / 2, (m1 - m0) ** 2 / 12
    var = (var_m + mean_m**2) * inv2 - mean_m**2 * inv**2
    s_m, s_b = inv**2 * var_m / var, mean_m**2 * (inv2 - inv**2) / var
    rows = {line.split(",")[1]: [float(v) for v in line.split(",")[2:6]]
            for line in (out / "sobol.csv").read_text().splitlines()[1:]}
    for name, (s1, st) in {"robot.mass": (0.0, 0.0), "friction.viscous": (s_b, 1 - s_m),
                           "input.wrench[2]": (s_m, 1 - s_b)}.items():
        got_s1, conf_s1, got_st, conf_st = rows[name]
        assert abs(got_s1 - s1) <= max(conf_s1, 1e-9), name
        assert abs(got_st - st) <= max(conf_st, 1e-9), name
    assert (out / "plots" / "sobol.png").stat().st_size > 0
    summary = (out / "summary.csv").read_text()
    assert "final.r,rad/s,5120," in summary and "status.ok,samples,5120" in summary


def test_failed_samples_refuse_the_indices_or_are_dropped_with_a_warning(tmp_path):
    spec = {"base": "circle", "design": {"type": "saltelli", "samples": 64, "seed": 2},
            "parameters": {"friction.viscous": {"normal": [0.4, 0.2]},
                           "input.wrench[2]": {"uniform": [0.05, 0.15]}},
            "metrics": ["final.r"], "chunk": 100}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(spec))
    result = invoke("sweep", path, "--out", tmp_path / "a", "--scheduler", "serial", "-q")
    assert result.exit_code == 3
    assert "samples failed" in result.output and "narrow" in result.output
    assert not (tmp_path / "a" / "sobol.csv").exists()
    assert len(read_table(tmp_path / "a")) == 256  # the table is kept
    result = invoke("sweep", path, "--out", tmp_path / "b", "--scheduler", "serial", "-q",
                    "--on-failure", "drop")
    assert result.exit_code == 0, result.output
    assert "biased" in result.output
    assert ",64," not in (tmp_path / "b" / "sobol.csv").read_text().splitlines()[1]


@pytest.mark.parametrize(("change", "key"), [
    ({"parameters": {"robot.masss": {"uniform": [1, 2]}}}, "parameters.robot.masss"),
    ({"parameters": {"robot.com[2]": {"uniform": [0, 0.1]}}}, "parameters.robot.com[2]"),
    ({"design": {"type": "sobol", "samples": 1000}}, "design.samples"),
    ({"design": {"type": "saltelli", "samples": 1000}}, "design.samples"),
    ({"parameters": {"robot.mass": {"uniform": [-1.0, 5.0]}}}, "parameters.robot.mass"),
    ({"metrics": ["tracking.rms_position"]}, "metrics[0]"),
    ({"metrics": ["peak.wheel_torque"]}, "metrics[0]"),
    ({"metrics": ["final.q"]}, "metrics[0]"),
    ({"design": {"type": "morris", "samples": 4},
      "parameters": {"robot.mass": {"normal": [10, 1]}}}, "parameters.robot.mass"),
    ({"chunk": 0}, "chunk"),
    ({"extra": 1}, "extra"),
    ({"parameters": {"input.wrench[2]": {"uniform": [0, 1]},
                     "input.wrench[02]": {"uniform": [1, 2]}}}, "parameters.input.wrench[2]"),
    ({"parameters": {"robot.mass": {"lognormal": [1000, 1]}}}, "parameters.robot.mass.lognormal"),
    ({"parameters": {"input.wrench[2]": {"normal": [10, 1e308]}}},
     "parameters.input.wrench[2].normal"),
    ({"design": {"type": "saltelli", "samples": 2}}, "design.samples"),
    ({"design": {"type": "morris", "samples": 1}}, "design.samples"),
    ({"design": {"type": "sobol", "samples": 2**50}, "chunk": 10**7}, "chunk"),
    ({"design": {"type": "random", "samples": 8, "levels": 6}}, "design.levels"),
    ({"design": {"type": "grid"}, "parameters": {f"robot.{k}": {"linspace": [1, 2, 10**5]}
                                                 for k in ("mass", "inertia")}
      | {"friction.viscous": {"linspace": [0.1, 2, 10**5]},
         "input.wrench[0]": {"linspace": [1, 2, 10**5]}}}, "parameters"),
])
def test_bad_sweep_files_exit_2_naming_the_key(tmp_path, change, key):
    spec = {"base": "circle", "design": {"type": "random", "samples": 8},
            "parameters": {"robot.mass": {"uniform": [5.0, 15.0]}}, **change}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(spec))
    result = invoke("sweep", path, "--out", tmp_path / "out", "--scheduler", "serial", "-q")
    assert result.exit_code == 2, result.output
    assert f"{key}:" in result.output, result.output
    assert not (tmp_path / "out").exists()


def test_hostile_files_and_folders_exit_2(tmp_path):
    garbage = tmp_path / "g.yaml"
    garbage.write_bytes(b"\xff\xfe\x00base: [")
    assert invoke("sweep", garbage, "--out", tmp_path / "o", "-q").exit_code == 2
    spec = tmp_path / "s.yaml"
    spec.write_text(yaml.safe_dump({"base": "circle", "design": {"type": "random", "samples": 4},
                                    "parameters": {"robot.mass": {"uniform": [5, 15]}},
                                    "chunk": 2}))
    a_file = tmp_path / "file"
    a_file.write_text("keep me")
    result = invoke("sweep", spec, "--out", a_file, "--scheduler", "serial", "-q")
    assert result.exit_code == 2 and a_file.read_text() == "keep me"
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    assert invoke("sweep", spec, "--out", other, "--scheduler", "serial", "-q").exit_code == 2
    assert invoke("sweep", spec, "--out", tmp_path / "o", "--scheduler", "nowhere",
                  "-q").exit_code == 2
    out = tmp_path / "done"
    assert invoke("sweep", spec, "--out", out, "--scheduler", "serial", "-q").exit_code == 0
    result = invoke("sweep", spec, "--out", out, "--scheduler", "serial", "-q")
    assert result.exit_code == 2 and "--resume" in result.output  # nothing overwritten
    spec.write_text(spec.read_text().replace("- 15", "- 16"))
    result = invoke("sweep", spec, "--out", out, "--scheduler", "serial", "-q", "--resume")
    assert result.exit_code == 2 and "digest" in result.output


def test_chunks_are_independent_of_how_the_table_is_cut():
    study = load_sweep({**CIRCLE, "chunk": 300})
    whole = run_chunk(study, 0, 300)
    part = run_chunk(study, 100, 50)
    for name in ("final.u", "energy.input"):
        assert np.array_equal(whole[name][100:150], part[name], equal_nan=True)
    assert list(whole["status"][100:150]) == list(part["status"])


def _slow_spec(tmp_path: Path) -> Path:
    base = yaml.safe_load(yaml.safe_dump({"name": "fine", "robot": {"mass": 10.0},
                                          "friction": {"viscous": 0.5},
                                          "input": {"wrench": [1.0, 0.5, 0.1]},
                                          "simulation": {"duration": 40.0, "dt": 0.001,
                                                         "method": "rk4"}}))
    (tmp_path / "fine.yaml").write_text(yaml.safe_dump(base))
    spec = {"base": "fine.yaml", "design": {"type": "sobol", "samples": 4096, "seed": 9},
            "parameters": {"robot.mass": {"uniform": [5.0, 15.0]},
                           "robot.com[0]": {"uniform": [-0.05, 0.05]}},
            "metrics": ["final.u", "final.r", "max.r"], "chunk": 128}
    path = tmp_path / "slow.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.mark.slow
def test_a_sweep_killed_mid_way_and_resumed_gives_the_uninterrupted_table(tmp_path):
    spec = _slow_spec(tmp_path)
    out = tmp_path / "killed"
    command = [sys.executable, "-m", "wmrsim", "sweep", str(spec), "--out", str(out),
               "--scheduler", "serial", "--quiet", "--no-plots"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while len(list((out / "results").glob("part-*.parquet"))) < 4:
        assert process.poll() is None, "the sweep ended before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.02)
    process.send_signal(signal.SIGKILL)
    process.wait()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["state"] == "running"
    done = len(list((out / "results").glob("part-*.parquet")))
    assert 4 <= done < 32
    result = invoke("sweep", spec, "--out", out, "--scheduler", "serial", "-q", "--resume",
                    "--no-plots")
    assert result.exit_code == 0, result.output
    assert json.loads((out / "manifest.json").read_text())["state"] == "done"
    assert not list((out / "results").glob(".*tmp"))
    fresh = tmp_path / "fresh"
    assert invoke("sweep", spec, "--out", fresh, "--scheduler", "serial", "-q",
                  "--no-plots").exit_code == 0
    resumed, whole = read_table(out), read_table(fresh)
    assert resumed.equals(whole)


@pytest.mark.slow
def test_local_cluster_and_a_real_scheduler_give_the_serial_table(tmp_path):
    spec = {**CIRCLE, "chunk": 50}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WmrsimWarning)
        serial = sweep(spec, scheduler="serial")
        local = sweep(spec, scheduler="local", workers=2)
    assert serial.equals(local)
    scheduler_file = tmp_path / "scheduler.json"
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    processes = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                                   "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                   "--scheduler-file", str(scheduler_file)], **quiet)]
    try:
        deadline = time.monotonic() + 180
        while not scheduler_file.exists():
            assert time.monotonic() < deadline and processes[0].poll() is None
            time.sleep(0.1)
        time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        processes += [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                                        address, "--nthreads", "1", "--host", "127.0.0.1",
                                        "--no-dashboard", "--no-nanny"], **quiet)
                      for _ in range(2)]
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=180)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", WmrsimWarning)
            remote = sweep(spec, scheduler=address)
        assert remote.equals(serial)
    finally:
        _stop(processes[::-1])


def _stop(processes):
    """Stop dask processes in turn: SIGTERM, and SIGKILL for one still closing after 20 s.

    A worker started without a nanny may sit in its reconnect loop while it closes; that is
    the cluster's shutdown, not the sweep under test.
    """
    for process in processes:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=20)


def test_chunk_files_round_trip_without_importing_pandas(tmp_path):
    """The driver writes and reads chunks without pandas (55 MB it does not need)."""
    script = f"""
import sys, numpy as np, pyarrow as pa, pyarrow.parquet as pq
from wmrsim.studies.tables import arrow_column, read_columns
columns = {{"sample": np.arange(4), "x": np.array([1.5, np.nan, -2.0, 1e300]),
           "status": np.array(["ok", "diverged", "ok", "refused"], dtype=object),
           "reason": np.array(["", "r blew up", "é ∞", ""], dtype=object)}}
table = pa.table({{k: arrow_column(v, ("ok", "diverged", "refused") if k == "status" else None)
                  for k, v in columns.items()}})
pq.write_table(table, {str(tmp_path / 'c.parquet')!r})
back = read_columns({str(tmp_path / 'c.parquet')!r}, list(columns))
assert back["sample"].tolist() == [0, 1, 2, 3] and back["sample"].dtype == np.int64
assert np.array_equal(back["x"], columns["x"], equal_nan=True)
assert back["status"].tolist() == columns["status"].tolist()
assert back["reason"].tolist() == columns["reason"].tolist()
assert "pandas" not in sys.modules
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("path", sorted((EXAMPLES / "studies").glob("*.yaml")), ids=str)
def test_every_example_study_loads(path):
    study = load_sweep(path)
    assert study.samples > 0 and study.metrics


def _circle_file(tmp_path, **change):
    spec = {"base": "circle", "design": {"type": "random", "samples": 40, "seed": 4},
            "parameters": {"robot.mass": {"uniform": [5.0, 15.0]}}, "metrics": ["final.r"],
            "chunk": 10, **change}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def test_resume_reads_only_this_sweeps_whole_chunk_files(tmp_path):
    path = _circle_file(tmp_path)
    out, fresh = tmp_path / "out", tmp_path / "fresh"
    assert invoke("sweep", path, "--out", fresh, "--scheduler", "serial", "-q",
                  "--no-plots").exit_code == 0
    assert invoke("sweep", path, "--out", out, "--scheduler", "serial", "-q",
                  "--no-plots").exit_code == 0
    results = out / "results"
    for name in ("part-00001-copy.parquet", "part-00033.parquet", "part-3.parquet"):
        (results / name).write_bytes((results / "part-00001.parquet").read_bytes())
    data = bytearray((results / "part-00002.parquet").read_bytes())
    data[len(data) // 3: len(data) // 3 + 64] = b"\x00" * 64  # damaged inside, footer whole
    (results / "part-00002.parquet").write_bytes(bytes(data))
    result = invoke("sweep", path, "--out", out, "--scheduler", "serial", "-q", "--resume",
                    "--no-plots")
    assert result.exit_code == 0, result.output
    assert read_table(out).equals(read_table(fresh))  # the copies not read, chunk 2 rerun
    assert "status.ok,samples,40" in (out / "summary.csv").read_text()
    assert (results / "part-00033.parquet").exists()  # what is not ours is left alone


def test_resume_refuses_a_changed_input_file_a_foreign_folder_and_a_bad_manifest(tmp_path):
    (tmp_path / "push.csv").write_text("t,Fx,Fy,Mz\n0,1,0,0.1\n10,1,0,0.1\n")
    base = {"name": "table-push", "friction": {"viscous": 0.5},
            "input": {"wrench": {"type": "table", "file": "push.csv"}},
            "simulation": {"duration": 2.0, "dt": 0.1}}
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    path = _circle_file(tmp_path, base="base.yaml")
    out = tmp_path / "out"
    assert invoke("sweep", path, "--out", out, "--scheduler", "serial", "-q").exit_code == 0
    (tmp_path / "push.csv").write_text("t,Fx,Fy,Mz\n0,5,0,0.1\n10,5,0,0.1\n")
    result = invoke("sweep", path, "--out", out, "--scheduler", "serial", "-q", "--resume")
    assert result.exit_code == 2 and "digest" in result.output
    (out / "manifest.json").write_text("{ not json")
    result = invoke("sweep", path, "--out", out, "--scheduler", "serial", "-q", "--resume")
    assert result.exit_code == 2 and "delete it" in result.output
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "summary.csv").write_text("precious")
    result = invoke("sweep", path, "--out", mine, "--scheduler", "serial", "-q", "--resume")
    assert result.exit_code == 2 and (mine / "summary.csv").read_text() == "precious"


def test_a_table_input_runs_sample_by_sample_and_equals_simulate(tmp_path):
    (tmp_path / "push.csv").write_text("t,Fx,Fy,Mz\n0,1,0,0.1\n1,2,0.5,0.0\n10,2,0.5,0\n")
    base = {"name": "table-push", "friction": {"viscous": 0.5},
            "input": {"wrench": {"type": "table", "file": "push.csv"}},
            "simulation": {"duration": 2.0, "dt": 0.01, "method": "rk4"}}
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    study = load_sweep(_circle_file(tmp_path, base="base.yaml",
                                    metrics=["final.u", "max.r", "energy.input"]))
    assert "constant" in vector_refusal(study)
    table = sweep(study, scheduler="serial")
    assert (table["status"] == "ok").all()
    check_rows(study, table, [0, 17, 39])


def test_starts_the_batch_refuses_are_refused_rows_naming_their_key():
    spec = {"base": "circle", "design": {"type": "random", "samples": 64, "seed": 1},
            "parameters": {"initial.velocity[0]": {"normal": [0.0, 1e10]}},
            "metrics": ["final.u"], "chunk": 64}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WmrsimWarning)
        table = sweep(spec, scheduler="serial")
    refused = table[table["status"] == "refused"]
    assert len(refused) and all(r.startswith("initial.velocity[0]") for r in refused["reason"])
    assert (np.abs(refused["initial.velocity[0]"]) > 1e10).all()


@pytest.mark.parametrize("address", ["tcp://", "http://x", "inproc://x", "tcp://127.0.0.1:9",
                                     "tcp://127.0.0.1:99999"])
def test_a_scheduler_that_cannot_be_reached_exits_2_and_makes_no_folder(tmp_path, address):
    result = invoke("sweep", _circle_file(tmp_path), "--out", tmp_path / "out", "--scheduler",
                    address, "-q")
    assert result.exit_code == 2 and "--scheduler" in result.output
    assert address[-5:] != "99999" or "a port from 1 to 65535" in result.output
    assert not (tmp_path / "out").exists()


def test_a_sweep_is_never_written_inside_another_wmrsim_folder(tmp_path):
    assert invoke("run", "push", "--out", tmp_path / "run", "-q", "--no-animation",
                  "--no-figures").exit_code == 0
    before = sorted(p.name for p in (tmp_path / "run").iterdir())
    result = invoke("sweep", _circle_file(tmp_path), "--out", tmp_path / "run" / "sweep",
                    "--scheduler", "serial", "-q")
    assert result.exit_code == 2 and "--out" in result.output and "run.json" in result.output
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == before


def test_more_local_workers_than_memory_holds_are_refused(tmp_path, monkeypatch):
    import wmrsim.studies.run as run

    monkeypatch.setattr(run, "available_memory", lambda: 4e9)  # 2 GB for the sweep
    assert run.fitting_workers() == 6                            # of 300 MB each
    result = invoke("sweep", _circle_file(tmp_path), "--out", tmp_path / "out",
                    "--workers", "7", "-q")
    assert result.exit_code == 2 and "--workers: got 7" in result.output
    assert "at most 6 workers" in result.output and not (tmp_path / "out").exists()


def test_a_refused_analysis_leaves_no_earlier_indices(tmp_path):
    spec = {"base": "circle", "design": {"type": "saltelli", "samples": 64, "seed": 2},
            "parameters": {"friction.viscous": {"normal": [0.4, 0.2]},
                           "input.wrench[2]": {"uniform": [0.05, 0.15]}},
            "metrics": ["final.r"], "chunk": 100}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = tmp_path / "out"
    assert invoke("sweep", path, "--out", out, "--scheduler", "serial", "-q",
                  "--on-failure", "drop").exit_code == 0
    assert (out / "sobol.csv").exists() and (out / "plots" / "sobol.png").exists()
    assert invoke("sweep", path, "--out", out, "--scheduler", "serial", "-q",
                  "--resume").exit_code == 3
    assert not (out / "sobol.csv").exists() and not (out / "plots" / "sobol.png").exists()


def test_a_second_sweep_into_a_folder_being_written_is_refused(tmp_path):
    fcntl = pytest.importorskip("fcntl", reason="no file locks on this system")
    path = _circle_file(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".lock", "a") as handle:  # what a running sweep holds
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        result = invoke("sweep", path, "--out", out, "--scheduler", "serial", "-q")
    assert result.exit_code == 2 and "no other sweep" in result.output
    assert invoke("sweep", path, "--out", out, "--scheduler", "serial", "-q").exit_code == 0


def test_the_python_api_names_bad_arguments():
    with pytest.raises(ConfigError, match="--out"):
        sweep(CIRCLE, out=123, scheduler="serial")
    with pytest.raises(ConfigError, match="row"):
        load_sweep(CIRCLE).scenario([1.0])
    with pytest.raises(ConfigError, match="--workers"):
        sweep(CIRCLE, scheduler="serial", workers=2)


def _server(reply: bytes | None):
    """A TCP server on 127.0.0.1 that answers each connection with ``reply`` and closes it,
    or (None) takes the connection and says nothing; its address and a stop function."""
    import socket
    import threading

    listener = socket.create_server(("127.0.0.1", 0))
    held, stop = [], threading.Event()

    def serve():
        listener.settimeout(0.1)
        while not stop.is_set():
            try:
                link, _ = listener.accept()
            except OSError:
                continue
            if reply is None:
                held.append(link)
            else:
                with link:
                    link.sendall(reply)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()

    def close():
        stop.set()
        thread.join(5)
        for link in held:
            link.close()
        listener.close()

    return f"tcp://127.0.0.1:{listener.getsockname()[1]}", close


@pytest.mark.parametrize(("reply", "said"), [
    (b"HTTP/1.1 400 Bad Request\r\n\r\n",
     "not a Dask scheduler answered: b'HTTP/1.1 400 Bad Request\\r\\n\\r\\n'"),
    (b"\xff" * 64, "not a Dask scheduler answered: b'\\xff\\xff"),
    (b"", "closed it without a greeting"),
    (None, "said nothing in 1 s"),
])
def test_a_scheduler_address_where_something_else_answers_exits_2_in_time(tmp_path, monkeypatch,
                                                                         reply, said):
    """Junk whose first 8 bytes Dask would read as a frame length of exabytes, a silent
    server that Dask would wait on for ever: refused by the greeting check, in its time."""
    import wmrsim.studies.cluster as cluster

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 1.0)
    address, close = _server(reply)
    try:
        clock = time.monotonic()
        result = invoke("sweep", _circle_file(tmp_path), "--out", tmp_path / "out",
                        "--scheduler", address, "-q")
        elapsed = time.monotonic() - clock
    finally:
        close()
    assert result.exit_code == 2, result.output
    assert "--scheduler" in result.output and said in " ".join(result.output.split())
    assert address in result.output and elapsed < 8
    assert not (tmp_path / "out").exists()


def test_a_chunk_estimate_bounds_what_it_takes():
    """The estimate of a chunk's memory against tracemalloc's peak of the same chunk: the
    worker's columns and their pickle, the driver's unpickled columns and Arrow table."""
    import pickle
    import tracemalloc

    import wmrsim.studies.run as run
    from wmrsim.studies.run import chunk_memory, chunk_table

    final = {**CIRCLE, "design": {"type": "random", "samples": 10000, "seed": 3},
             "metrics": ["final.x", "final.u", "max.r"], "chunk": 10000}
    every = {**CIRCLE, "design": {"type": "random", "samples": 2000, "seed": 3},
             "chunk": 2000}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WmrsimWarning)
        for spec in (final, every):
            study = load_sweep(spec)
            count = study.spec.chunk
            run_chunk(study, 0, count)  # the kernels loaded, the first call's caches filled
            tracemalloc.start()
            blob = pickle.dumps(run_chunk(study, 0, count))
            worker = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            tracemalloc.start()
            chunk_table(study, pickle.loads(blob), 0)
            driver = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            del blob
            estimate = chunk_memory(study, count)
            assert worker <= estimate[0] - run._FIRST_CALL <= 1.6 * worker, (
                spec["metrics"], worker, estimate)
            assert driver <= estimate[1] <= 2.5 * driver, (spec["metrics"], driver, estimate)


def test_a_chunk_too_large_for_memory_is_refused_with_one_that_fits(tmp_path, monkeypatch):
    import re

    import wmrsim.studies.run as run

    monkeypatch.setattr(run, "available_memory", lambda: 2 * 2**30)
    spec = {"base": "circle", "design": {"type": "random", "samples": 10**7, "seed": 1},
            "parameters": {"robot.mass": {"uniform": [5.0, 15.0]}}, "metrics": ["final.r"],
            "chunk": 10**7}
    path = tmp_path / "big.yaml"
    path.write_text(yaml.safe_dump(spec))
    result = invoke("sweep", path, "--out", tmp_path / "out", "--scheduler", "serial", "-q")
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    assert "chunk: got 10,000,000: a chunk of 10,000,000 samples" in text
    assert "less than 1 GiB (half the memory available)" in text
    largest = int(re.search(r"\(chunk: (\d+)\)", text).group(1))
    study = load_sweep({**spec, "chunk": largest})
    fits = sum(run.chunk_memory(study))  # serial: one process holds both
    assert fits <= 2**30 < sum(run.chunk_memory(study, largest + 2))
    assert not (tmp_path / "out").exists()
