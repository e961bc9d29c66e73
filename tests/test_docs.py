"""The docs run as written: every Python snippet, every README command, and their numbers."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wmrsim

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = [README, *sorted((ROOT / "docs").glob("*.md")), ROOT / "notebooks" / "README.md"]


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def bash_blocks(text: str) -> list[str]:
    return re.findall(r"```bash\n(.*?)```", text, flags=re.S)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_python_snippet_runs_in_order(doc, tmp_path, monkeypatch):
    """In a fresh folder holding the examples, as in a clone."""
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for number, block in enumerate(python_blocks(doc.read_text())):
        if not optional_tool_present(block):
            continue
        exec(compile(block, f"{doc.name} python block {number + 1}", "exec"), namespace)


def optional_tool_present(block: str) -> bool:
    """Whether a snippet's optional tool, named on its first line as ``# needs: module``
    (the README's optional tools: Stable-Baselines3), is installed; CI sets
    WMRSIM_REQUIRE_SB3 and then a missing one fails."""
    first = block.splitlines()[0] if block.strip() else ""
    if not first.startswith("# needs: "):
        return True
    module = first.removeprefix("# needs: ").strip()
    try:
        __import__(module)
    except ImportError:
        if os.environ.get("WMRSIM_REQUIRE_SB3"):
            raise
        return False
    return True


@pytest.mark.slow
def test_every_readme_command_runs_when_pasted_in_order(tmp_path):
    """The ``wmrsim`` lines of the README's shell blocks, in order, in a fresh folder."""
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    script = Path(sys.executable).with_name("wmrsim")
    env = {**os.environ, "PATH": f"{script.parent}{os.pathsep}{os.environ['PATH']}"}
    lines = [line.split("  #")[0].strip() for block in bash_blocks(README.read_text())
             for line in block.splitlines() if line.startswith("wmrsim ")]
    assert len(lines) >= 10
    for line in lines:
        done = subprocess.run(line, shell=True, cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, f"{line}\n{done.stderr}"
        assert "Traceback" not in done.stderr, line
    assert (tmp_path / "wmrsim-out" / "my-robot" / "run.json").is_file()
    assert (tmp_path / "wmrsim-out" / "circle" / "report.html").is_file()
    assert shlex.split(lines[0]) == ["wmrsim", "run"]


def test_readme_python_example_runs_and_matches_its_comments():
    blocks = python_blocks(README.read_text())
    assert blocks, "the README has a Python example"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    run = namespace["run"]
    np.testing.assert_allclose(run.zeta[-1], [0.355, -0.408, 0.2], atol=1e-3)
    assert list(run.to_dataframe().columns)[:4] == ["t", "x", "y", "psi"]
    study, fleet = namespace["study"], namespace["fleet"]
    assert not study.failed.any() and np.ptp(study.final_zeta[:, 2]) > 0.01
    for i in (0, 9999):
        single = wmrsim.simulate(fleet.robot(i), wrench=[1.0, 0.5, 0.1], duration=100.0, dt=0.01,
                                 method="rk4")
        np.testing.assert_allclose(study.final_zeta[i], single.zeta[-1], rtol=1e-12)
        np.testing.assert_allclose(study.reductions["r"]["max"][i], single.zeta[:, 2].max(),
                                   rtol=1e-12)


def test_readme_figure_eight_numbers_are_what_the_example_gives():
    from wmrsim.control import required_wrench
    from wmrsim.control.tracking import tracking_error
    from wmrsim.io.scenario import build_run, read_scenario_file
    from wmrsim.sim.stepping import TimeGrid

    example = README.parent / "examples" / "figure-eight-tracking.yaml"
    scenario, base = read_scenario_file(example)
    spec = build_run(scenario, base)
    run = spec.simulate()
    errors = np.abs(tracking_error(spec.reference, run.t, run.eta)).max(axis=0)
    np.testing.assert_allclose(errors, [0.016, 0.030, 0.035], atol=0.001)
    sim = scenario.simulation
    times = TimeGrid.build(sim.duration, sim.dt, sim.output_dt).output_times()
    peak = required_wrench(spec.robot, spec.reference, times).peak
    np.testing.assert_allclose(peak, [6.0, 9.6, 1.2], atol=0.05)
    text = README.read_text()
    assert "1.6 cm in x, 3.0 cm in y and 0.035 rad" in text and "6.0 N, 9.6 N and 1.2 N m" in text


def test_the_readme_performance_table_is_the_one_the_benchmark_json_gives():
    """Every figure in the README's table comes from benchmarks/results/performance.json."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import readme_table
    finally:
        sys.path.pop(0)
    import json

    results = json.loads(readme_table.RESULTS.read_text())
    text = README.read_text()
    assert readme_table.updated(text, results) == text, (
        "run python benchmarks/readme_table.py after the benchmark")
