"""The interactive report page, and in a real headless browser (Debian's chromium).

Without a chromium on PATH the browser tests are skipped with the reason;
``WMRSIM_REQUIRE_BROWSER=1`` (set by ``.ci/run``) makes a missing browser a failure.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from conftest import invoke
from wmrsim import ConfigError
from wmrsim.viz.report import write_report

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


NO_BROWSER = ("no chromium on PATH: install it to check the report page in a browser "
              "(Debian: apt-get install chromium; macOS: brew install --cask chromium)")


def browser() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    if os.environ.get("WMRSIM_REQUIRE_BROWSER"):
        raise AssertionError(NO_BROWSER)
    pytest.skip(NO_BROWSER)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    example = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / \
        "figure-eight-tracking.yaml"
    assert invoke("run", str(example), "--out", str(folder), "--no-animation", "--quiet",
                  "--duration", "18").exit_code == 0
    result = invoke("report", str(folder))
    assert result.exit_code == 0, result.output
    return folder / "report.html"


def run_browser(*arguments, profile):
    return subprocess.run([browser(), *FLAGS, f"--user-data-dir={profile}", *arguments],
                          capture_output=True, text=True, timeout=120, check=True)


def test_the_page_is_self_contained(page):
    text = page.read_text()
    assert "http://" not in text.replace("http://www.w3.org/2000/svg", "")
    assert "https://" not in text and "<script src" not in text


def test_the_page_renders_without_errors_and_draws_the_robot_to_scale(page, tmp_path):
    dom = run_browser("--dump-dom", page.as_uri(), profile=tmp_path / "a").stdout
    body = re.search(r"<body[^>]*>", dom).group(0)
    assert 'data-ready="1"' in body and "data-error" not in body
    scale = float(re.search(r"1 m = ([0-9.]+) px", dom).group(1))
    points = re.search(r'id="robot" points="([^"]+)"', dom)
    if points is None:  # attribute order is the browser's
        points = re.search(r'points="([^"]+)"[^>]*id="robot"', dom)
    corners = np.array([[float(v) for v in p.split(",")] for p in points.group(1).split()])
    sides = np.linalg.norm(np.diff(np.vstack([corners, corners[:1]]), axis=0), axis=1)
    np.testing.assert_allclose(sides, np.array([0.6, 0.4, 0.6, 0.4]) * scale, rtol=2e-3)
    np.testing.assert_allclose(sides[0] / sides[1], 0.6 / 0.4, rtol=1e-9)  # the footprint
    assert dom.count("<polyline") >= 2 + 6  # path, desired path, six state charts


def test_a_screenshot_shows_the_robot(page, tmp_path):
    shot = tmp_path / "shot.png"
    run_browser("--window-size=1200,900", f"--screenshot={shot}", page.as_uri(),
                profile=tmp_path / "b")
    image = np.asarray(Image.open(shot).convert("RGB"), dtype=int)
    robot = np.abs(image - [242, 201, 76]).sum(axis=2) < 40
    assert robot.sum() > 200


def test_report_needs_a_run_folder(tmp_path):
    with pytest.raises(ConfigError, match="wmrsim run"):
        write_report(tmp_path)
    assert invoke("report", str(tmp_path)).exit_code == 2


def test_a_run_with_missing_samples_still_renders_with_gaps(tmp_path):
    """A NaN in trajectory.csv is embedded as null: the page renders, its lines break there."""
    folder = tmp_path / "run"
    assert invoke("run", "circle", "--out", str(folder), "--duration", "10", "--no-figures",
                  "--no-animation", "--quiet").exit_code == 0
    rows = (folder / "trajectory.csv").read_text().splitlines()
    for k in (30, 31, 60):  # x of three samples, two in a row
        cells = rows[k].split(",")
        cells[1] = "nan"
        rows[k] = ",".join(cells)
    (folder / "trajectory.csv").write_text("\n".join(rows) + "\n")
    assert invoke("report", str(folder)).exit_code == 0
    dom = run_browser("--dump-dom", (folder / "report.html").as_uri(),
                      profile=tmp_path / "c").stdout
    body = re.search(r"<body[^>]*>", dom).group(0)
    assert 'data-ready="1"' in body and "data-error" not in body
    assert dom.count("<polyline") >= 3 + 6 + 2  # the path and the x chart in three pieces each
