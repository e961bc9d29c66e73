"""The README's Python example runs and its printed numbers are what the code gives."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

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
    study = namespace["study"]
    np.testing.assert_allclose(study.final_zeta[:, 2], 0.2, atol=1e-6)
    assert not study.failed.any()
