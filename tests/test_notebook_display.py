"""What a notebook shows: animations inline (HTML5 video or JavaScript player, with a frame
cap), figures as PNG without pyplot, a run as its summary table and path."""

from __future__ import annotations

import base64
import re

import matplotlib as mpl
import numpy as np
import pytest
from PIL import Image

import wmrsim
from wmrsim.errors import ConfigError
from wmrsim.viz.animation import NOTEBOOK_MAX_FRAMES


@pytest.fixture(scope="module")
def run():
    return wmrsim.simulate(wmrsim.Robot(viscous=0.5), wrench=[1.0, 0.2, 0.1], duration=30.0,
                           name="<script>alert(1)</script>")


def test_the_frame_cap_holds_a_long_run_and_can_be_changed(run):
    assert wmrsim.animate(run).frame_count == NOTEBOOK_MAX_FRAMES  # 30 s at 20 frames/s: 601
    assert wmrsim.animate(run, max_frames=12).frame_count == 12
    short = wmrsim.simulate(wmrsim.Robot(viscous=0.5), wrench=[1.0, 0.0, 0.0], duration=1.0)
    assert wmrsim.animate(short).frame_count == 21  # real time, 20 frames/s, both ends


def test_the_video_is_an_mp4_and_the_player_holds_every_frame(run):
    animation = wmrsim.animate(run, max_frames=12)
    video = animation._repr_html_()
    data = base64.b64decode(re.search(r"base64,([A-Za-z0-9+/=]+)", video).group(1))
    assert video.startswith("<video") and data[4:8] == b"ftyp"  # an MP4 container
    player = wmrsim.animate(run, max_frames=12, display="jshtml")._repr_html_()
    assert player.count("data:image/png;base64") == 12 and "<script" in player


def test_a_player_over_the_embed_limit_is_refused_not_cut_short(run):
    with mpl.rc_context({"animation.embed_limit": 0.01}):
        with pytest.raises(ConfigError, match="max_frames.*embed limit of 0.01 MB"):
            wmrsim.animate(run, max_frames=12, display="jshtml").to_jshtml()


def test_the_same_call_writes_a_gif(run, tmp_path):
    path = tmp_path / "run.gif"
    animation = wmrsim.animate(run, max_frames=9, save=path, layout="differential",
                               reference=np.column_stack([run.eta[:, 0], run.eta[:, 1] + 0.1]))
    with Image.open(path) as image:
        assert image.n_frames == 9 and image.size == (480, 360)
    assert animation.save(tmp_path / "again.mp4").stat().st_size > 0


def test_bad_animation_arguments_name_the_field(run):
    with pytest.raises(ConfigError, match="display"):
        wmrsim.animate(run, display="flash")
    with pytest.raises(ConfigError, match="max_frames"):
        wmrsim.animate(run, max_frames=0)
    with pytest.raises(ConfigError, match="reference"):
        wmrsim.animate(run, reference=[[np.nan, 0.0]])
    with pytest.raises(ConfigError, match="trajectory"):
        wmrsim.animate("run.csv")


def test_figures_show_as_png_without_pyplot(run):
    from wmrsim.viz.plots import plot_states

    assert plot_states(run)._repr_png_()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_run_shows_its_summary_and_path_escaped(run):
    page = run._repr_html_()
    assert "<script>" not in page and "&lt;script&gt;" in page
    final = run.eta[-1]
    assert f"{final[0]:.4g} m" in page and "energy balance residual" in page
    assert "data:image/png;base64" in page
    assert repr(run).startswith("<Trajectory '<script>") and "301 rows" in repr(run)


def lost_rows(rows=10, lost=3):
    """A trajectory whose rows from ``lost`` on are NaN, like a failed run's."""
    from wmrsim.sim.trajectory import Trajectory

    t = np.linspace(0.0, 1.0, rows)
    state = np.zeros((rows, 3))
    state[:, 0] = t
    state[lost:] = np.nan
    return Trajectory(t, state, state, state, state)


def test_a_failed_run_s_lost_rows_are_drawn_as_gaps(tmp_path):
    from wmrsim.viz.drawing import drawing_scale

    broken = lost_rows()
    assert drawing_scale((0.6, 0.4), broken.eta) == 1.0
    for suffix in ("gif", "mp4"):
        assert wmrsim.animate(broken, max_frames=5, save=tmp_path / f"x.{suffix}").frame_count
    assert "data:image/png" in broken._repr_html_()
    nothing = lost_rows(lost=0)
    assert "no path plot" in nothing._repr_html_()
    wmrsim.animate(nothing, max_frames=3, save=tmp_path / "y.gif")


def test_an_empty_run_still_shows_its_table():
    from wmrsim.sim.trajectory import Trajectory

    empty = np.zeros((0, 3))
    page = Trajectory(np.zeros(0), empty, empty, empty, empty)._repr_html_()
    assert "stored rows" in page and "<img" not in page


def test_an_animation_is_never_written_over_a_folder_or_under_a_file(run, tmp_path):
    (tmp_path / "v.mp4").mkdir()
    (tmp_path / "file").write_text("x")
    for target, words in ((tmp_path / "v.mp4", "folder"), (tmp_path / "file" / "x.gif",
                          "is a file"), (tmp_path / "file" / "x.mp4", "is a file"),
                          (5, "ending in .gif")):
        with pytest.raises(ConfigError, match=words):
            wmrsim.animate(run, max_frames=3, save=target)
    assert list((tmp_path / "v.mp4").iterdir()) == [] and not list(tmp_path.glob(".*partial*"))
    assert wmrsim.animate(run, max_frames=np.int64(4)).frame_count == 4
