"""The README's Python example runs and its printed numbers are what the code gives."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

import wmrsim

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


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
