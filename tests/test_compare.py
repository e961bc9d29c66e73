"""Comparing runs: known differences by construction, and the lecture's Euler against rk4."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from conftest import invoke
from wmrsim import ConfigError, Robot, simulate
from wmrsim.io.formats import load_run
from wmrsim.sim.summary import compare


def test_a_shifted_start_shows_exactly_the_shift(tmp_path):
    robot = Robot(mass=10.0, inertia=0.1, viscous=0.5)
    a = simulate(robot, [0, 0, 0.3], wrench=[1.0, 0.5, 0.0], duration=10.0, dt=0.1, name="a")
    b = simulate(robot, [1.5, -0.25, 0.3], wrench=[1.0, 0.5, 0.0], duration=10.0, dt=0.1,
                 name="b")
    result = compare([a, b])
    np.testing.assert_allclose(result.max_difference[0, :2], [1.5, 0.25], atol=1e-12)
    np.testing.assert_allclose(result.max_difference[0, 2:], 0.0, atol=1e-12)
    assert result.names == ("a", "b")


def test_runs_on_different_grids_are_compared_on_the_reference_times():
    robot = Robot(mass=10.0, inertia=0.1, viscous=0.5)
    coarse = simulate(robot, wrench=[1.0, 0.0, 0.0], duration=10.0, dt=0.1, method="rk4")
    fine = simulate(robot, wrench=[1.0, 0.0, 0.0], duration=5.0, dt=0.01, method="rk4")
    result = compare([coarse, fine])
    assert result.t[-1] == pytest.approx(5.0) and result.t.size == 51
    assert result.max_difference[0, 3] < 1e-4  # u agrees to the interpolation error


def test_the_cli_compares_the_lecture_scheme_with_rk4(tmp_path):
    scenario = tmp_path / "vd.yaml"
    scenario.write_text(yaml.safe_dump({"name": "vd", "friction": {"viscous": 0.5},
                                        "initial": {"pose": [0, 0, "45 deg"]},
                                        "input": {"wrench": [1.0, 0.5, 0.0]},
                                        "simulation": {"duration": 100.0, "dt": 0.1,
                                                       "output_dt": 0.1}}))
    for method in ("semi-implicit-euler", "rk4"):
        assert invoke("run", str(scenario), "--method", method, "--no-animation", "--quiet",
                      "--out", str(tmp_path / method)).exit_code == 0
    result = invoke("compare", str(tmp_path / "semi-implicit-euler"), str(tmp_path / "rk4"),
                    "--out", str(tmp_path / "cmp"))
    assert result.exit_code == 0, result.output
    record = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    u_index = record["channels"].index("u")
    euler, rk4 = load_run(tmp_path / "semi-implicit-euler"), load_run(tmp_path / "rk4")
    np.testing.assert_allclose(record["max_difference"][0][u_index],
                               np.abs(euler.zeta[:, 0] - rk4.zeta[:, 0]).max(), rtol=1e-9)
    assert 1e-4 < record["max_difference"][0][u_index] < 0.01  # first-order scheme error
    assert (tmp_path / "cmp" / "compare.png").is_file()


def test_bad_comparisons_are_clear(tmp_path):
    with pytest.raises(ConfigError, match="run folder"):
        load_run(tmp_path / "nothing-here")
    robot = Robot()
    one = simulate(robot, duration=1.0)
    with pytest.raises(ConfigError, match="at least two"):
        compare([one])
    assert invoke("compare", str(tmp_path / "missing")).exit_code == 2


def test_many_runs_get_each_channels_spread_and_the_outputs_are_named(tmp_path):
    runs = []
    for k, dt in enumerate([0.1, 0.05, 0.02, 0.1, 0.05, 0.02, 0.01, 0.1]):
        folder = tmp_path / f"run{k}"
        assert invoke("run", "circle", "--out", folder, "--duration", "3", "--dt", str(dt),
                      "--no-figures", "--no-animation", "-q").exit_code == 0
        runs.append(str(folder))
    out = tmp_path / "cmp"
    result = invoke("compare", *runs, "--out", out)
    assert result.exit_code == 0, result.output
    assert f"outputs in {out}/: compare.png, compare.json" in result.stdout
    words = " ".join(result.stdout.split())
    assert "over 7 runs" in words and "run with the largest" in words
    record = json.loads((out / "compare.json").read_text())
    differences = np.array(record["max_difference"])
    x = record["channels"].index("x")
    worst = int(np.argmax(differences[:, x]))
    row = next(line for line in result.stdout.splitlines() if line.startswith("│ x "))
    cells = [cell.strip() for cell in row.strip("│").split("│")]
    assert float(cells[1]) == pytest.approx(np.median(differences[:, x]), rel=1e-3)
    assert float(cells[2]) == pytest.approx(differences[worst, x], rel=1e-3)
    assert cells[3] == f"run{worst + 1}"
    assert max(len(line) for line in result.stdout.splitlines() if line[:1] in "┏┃┡│└") <= 80
