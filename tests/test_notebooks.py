"""The course notebooks: committed without outputs, executed top to bottom in the small-
parameter mode (``WMRSIM_NOTEBOOK_QUICK=1``), and their exercises' checker."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wmrsim.errors import ConfigError
from wmrsim.teach.exercises import EXERCISES, check_answer

nbformat = pytest.importorskip("nbformat")

FOLDER = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(FOLDER.glob("*.ipynb"))
#: The six notebooks of the course (issue 15), in order.
TOPICS = ("the-model", "equations-of-motion", "forward-dynamics",
          "inverse-dynamics-and-control", "wheel-configurations", "design-study")


def test_the_six_notebooks_are_there_in_order():
    assert [path.stem.split("-", 1)[1] for path in NOTEBOOKS] == list(TOPICS)
    assert [path.stem[:2] for path in NOTEBOOKS] == ["01", "02", "03", "04", "05", "06"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_a_committed_notebook_carries_no_outputs(path):
    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    for cell in notebook.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, \
                f"{path.name}: strip the outputs (jupyter nbconvert --clear-output)"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_each_notebook_ends_in_exercises_it_can_check(path):
    notebook = nbformat.read(path, as_version=4)
    keys = [key for cell in notebook.cells if cell.cell_type == "code"
            for key in EXERCISES if f'check_answer("{key}"' in cell.source]
    assert 2 <= len(keys) <= 3 and all(key.startswith(path.stem[1]) for key in keys)
    assert notebook.cells[-1].cell_type == "code" and "check_answer" in notebook.cells[-1].source


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_a_notebook_runs_top_to_bottom(path, tmp_path, monkeypatch):
    nbclient = pytest.importorskip("nbclient")
    notebook = nbformat.read(path, as_version=4)
    monkeypatch.setenv("WMRSIM_NOTEBOOK_QUICK", "1")  # the kernel inherits it
    nbclient.NotebookClient(notebook, timeout=120, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [output for cell in notebook.cells if cell.cell_type == "code"
               for output in cell.outputs]
    assert not [output for output in outputs if output.output_type == "error"]
    pictures = [output for output in outputs if "image/png" in output.get("data", {})]
    assert pictures, "every notebook shows at least one plot"
    answers = [output for cell in notebook.cells
               if cell.cell_type == "code" and "check_answer(" in cell.source
               for output in cell.outputs if output.output_type == "execute_result"]
    assert answers and all("Not answered yet" in output["data"]["text/plain"]
                           for output in answers)


# -- check_answer: each answer recomputed here by another path

def _independent_answers():
    import wmrsim
    from wmrsim.control import required_wrench

    m, i_cz, x, y = 10.0, 0.1, 0.1, 0.05
    d = np.array([[m, 0, -m * y], [0, m, m * x], [-m * y, m * x, i_cz + m * (x * x + y * y)]])
    y_bc = 0.05
    d2 = np.array([[m, 0, -m * y_bc], [0, m, 0], [-m * y_bc, 0, i_cz + m * y_bc ** 2]])
    reference = wmrsim.Reference(wmrsim.FigureEight(size=2.0, rate=0.5))
    times = np.linspace(0.0, 4.0 * math.pi, 4001)
    return {
        "1.1": math.cos(math.pi / 6) - 0.5 * math.sin(math.pi / 6),
        "1.2": 2.0, "1.3": 4.0 * math.pi,
        "2.1": m * m * i_cz,                           # det D = m^2 I_cz
        "2.2": np.linalg.solve(d2, [1.0, 0.0, 0.0])[2],
        "2.3": 0.0,
        "3.1": 2.0 * i_cz / 0.5,                       # the yaw decays fastest, b / I_cz
        "3.2": 4.0,
        "3.3": 0.1 / 0.5,                              # r = M_z / b
        "4.1": np.abs(required_wrench(wmrsim.Robot(), reference, times).tau[:, 2]).max(),
        "4.2": -2.0, "4.3": "no",
        "5.1": 0.2 * (0.5 - 0.3) / 0.1,
        "5.2": 2,
        "5.3": 10.0 * 1.0 * 0.5,                       # m u r
        "6.1": 0.1 / 0.5,
        "6.2": "robot.mass",
    } | {"_det": np.linalg.det(d)}


@pytest.fixture(scope="module")
def answers():
    return _independent_answers()


@pytest.mark.parametrize("key", list(EXERCISES))
def test_check_answer_takes_the_right_answer_and_refuses_a_wrong_one(key, answers):
    right = answers[key]
    verdict = check_answer(key, right)
    assert verdict and repr(verdict).startswith("Right"), repr(verdict)
    exercise = EXERCISES[key]
    wrong = {"yes/no": "yes", "word": "friction.viscous"}.get(exercise.kind)
    if wrong is None:
        wrong = right + max(1.0, abs(right))
    refused = check_answer(key, wrong)
    assert not refused and "Hint" in repr(refused)
    unanswered = check_answer(key, None)
    assert not unanswered and repr(unanswered).startswith("Not answered yet")


def test_check_answer_survives_anything_a_student_types():
    for junk in ("two", float("nan"), float("inf"), [1, 2], {"a": 1}, b"\xff", 10 ** 400, True,
                 object(), "x" * 10_000):
        verdict = check_answer("2.1", junk)
        assert not verdict and len(repr(verdict)) < 400
    assert check_answer("6.2", " Robot.Mass ")  # spaces and case do not matter
    assert not check_answer("6.2", "the wheels")
    assert check_answer("4.3", False) and not check_answer("4.3", "maybe")
    page = check_answer("2.1", "<b>")._repr_html_()
    assert "<b>" not in page and "&lt;b&gt;" in page
    with pytest.raises(ConfigError, match="key: got '9.9'"):
        check_answer("9.9", 1.0)


def test_the_checker_matches_the_closed_form_determinant(answers):
    assert answers["_det"] == pytest.approx(answers["2.1"], rel=1e-12)
