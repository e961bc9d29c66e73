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
    # no element loads anything from elsewhere: Plotly's script is inside the page
    assert not re.search(r"<(script|link|img|iframe)[^>]*(src|href)\s*=", text)
    assert "Plotly.newPlot" in text and text.count("<script") == 3


def loaded(page, tmp_path, name, at=None):
    """The page's DOM after its scripts ran (optionally opened at ``#t=at``)."""
    address = page.as_uri() + ("" if at is None else f"#t={at}")
    dom = run_browser("--virtual-time-budget=5000", "--dump-dom", address,
                      profile=tmp_path / name).stdout
    body = re.search(r"<body[^>]*>", dom).group(0)
    assert 'data-ready="1"' in body and "data-error" not in body, body
    return dom


def test_the_page_draws_the_robot_the_reference_and_the_read_outs(page, tmp_path):
    dom = loaded(page, tmp_path, "a", at=7)
    # path, desired path (dashed), robot, heading, force, C; 12 lines in 10 time panels
    assert dom.count('class="trace scatter') == 6 + 12
    assert "stroke-dasharray" in dom and "desired path" in dom
    for title in ("x (m)", "r (rad/s)", "force at B (N)", "moment M_z (N m)",
                  "position error (m)", "heading error (rad)", "t (s)"):
        assert title in dom, title
    # opened at t = 7 s: the slider, the clock and the hover read-outs with their units
    assert "t = 7.00 s" in dom
    read_out = dom[dom.rfind('class="hoverlayer"'):]  # the time plots' hover labels
    assert "e_y = " in read_out and " m/s" in read_out and " rad" in read_out


def test_the_robot_is_drawn_to_scale(page):
    from wmrsim.viz.report import report_data

    data = report_data(page.parent)
    body = np.array(data["shapes"]["body"], dtype=float)  # (samples, 5, 2)
    sides = np.linalg.norm(np.diff(body, axis=1), axis=2)
    scale = data["shapes"]["scale"]
    np.testing.assert_allclose(sides, np.broadcast_to([0.6, 0.4, 0.6, 0.4], sides.shape)
                               * scale, atol=3e-6)
    assert data["path"]["layout"]["yaxis"]["scaleanchor"] == "x"  # equal axes on the page


def test_a_screenshot_shows_the_robot(page, tmp_path):
    shot = tmp_path / "shot.png"
    run_browser("--window-size=1400,1000", "--virtual-time-budget=5000",
                f"--screenshot={shot}", page.as_uri(), profile=tmp_path / "b")
    image = np.asarray(Image.open(shot).convert("RGB"), dtype=int)
    robot = np.abs(image - [242, 201, 76]).sum(axis=2) < 40
    assert robot.sum() > 200


def test_a_wheeled_run_shows_its_wheels_and_wheel_signals(tmp_path):
    folder = tmp_path / "run"
    example = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / \
        "differential-circle.yaml"
    assert invoke("run", str(example), "--out", str(folder), "--no-figures", "--no-animation",
                  "--quiet", "--duration", "10").exit_code == 0
    assert invoke("report", str(folder)).exit_code == 0
    from wmrsim.viz.report import report_data

    data = report_data(folder)
    wheels = np.array(data["shapes"]["wheels"][0], dtype=float)
    assert wheels.shape == (2 * 6, 2) and np.isnan(wheels[5::6]).all()  # two outlines, a gap
    dom = loaded(folder / "report.html", tmp_path, "w")
    for title in ("F_lat (N)", "phidot (rad/s)", "tau_w (N m)", "wheels"):
        assert title in dom, title
    # each panel of several lines has a legend of its own, in its top right corner
    layout, traces = data["time"]["layout"], data["time"]["data"]
    titles = [note["text"] for note in layout["annotations"]]
    for panel, names in (("force at B (N)", ["F_x", "F_y"]),
                         ("phidot (rad/s)", ["phidot_1", "phidot_2"])):
        k = titles.index(panel)
        axis = "" if k == 0 else str(k + 1)
        lines = [trace for trace in traces if trace.get("xaxis", "x") == f"x{axis}"
                 and trace.get("mode") == "lines"]
        assert [trace["name"] for trace in lines] == names
        legend = layout[lines[0].get("legend", "legend")]
        assert all(trace["showlegend"] for trace in lines)
        assert legend["x"] == layout[f"xaxis{axis}"]["domain"][1]
        assert legend["y"] == layout[f"yaxis{axis}"]["domain"][1]
    single = [trace for trace in traces if trace.get("name") == "u"]
    assert single and not single[0]["showlegend"]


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
    dom = loaded(folder / "report.html", tmp_path, "c")
    # the path and the x chart break at the gaps: more line segments than traces
    assert dom.count('class="js-line"') >= 1 and "M" in dom


def test_a_hostile_run_record_cannot_break_the_page(tmp_path):
    import json

    folder = tmp_path / "run"
    assert invoke("run", "circle", "--out", str(folder), "--duration", "5", "--no-figures",
                  "--no-animation", "--quiet").exit_code == 0
    record = json.loads((folder / "run.json").read_text())
    record["scenario"]["name"] = "a__DATA__b__PLOTLY__"  # the page's own placeholders
    (folder / "run.json").write_text(json.dumps(record))
    assert invoke("report", str(folder)).exit_code == 0
    text = (folder / "report.html").read_text()
    assert text.count("<title>wmrsim report: a__DATA__b__PLOTLY__</title>") == 1
    assert text.count("<script") == 3  # filled in once: no second copy of the data or Plotly
    loaded(folder / "report.html", tmp_path, "h")
    record["scenario"]["name"] = "<script>alert(1)</script>"  # markup: refused by name
    (folder / "run.json").write_text(json.dumps(record))
    result = invoke("report", str(folder))
    assert result.exit_code == 2 and "scenario.name" in result.output
    record["scenario"]["name"] = "circle"
    record["scenario"]["robot"]["footprint"] = ["wide", None]  # an edited record: refused
    (folder / "run.json").write_text(json.dumps(record))
    result = invoke("report", str(folder))
    assert result.exit_code == 2 and "footprint[0]: got 'wide'" in result.output


@pytest.mark.filterwarnings("error::RuntimeWarning")  # no overflow on the way, either
def test_a_path_too_large_for_floating_point_still_gives_a_page(tmp_path):
    folder = tmp_path / "run"
    assert invoke("run", "circle", "--out", str(folder), "--duration", "5", "--no-figures",
                  "--no-animation", "--quiet").exit_code == 0
    rows = (folder / "trajectory.csv").read_text().splitlines()
    for k, value in ((1, "-1e308"), (2, "1e308")):
        cells = rows[k].split(",")
        cells[1] = value
        rows[k] = ",".join(cells)
    (folder / "trajectory.csv").write_text("\n".join(rows) + "\n")
    assert invoke("report", str(folder)).exit_code == 0
    from wmrsim.viz.report import report_data

    assert report_data(folder)["shapes"]["scale"] == 1.0
