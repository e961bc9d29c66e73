"""Animations: MP4 frames read back, memory stays flat while streaming, frames show the robot."""

from __future__ import annotations

import tracemalloc

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from wmrsim import ConfigError, Robot, simulate
from wmrsim.io.scenario import build_run, load_scenario
from wmrsim.viz.animation import AnimationOptions, frame_indices, write_animation


@pytest.fixture(scope="module")
def circle():
    scenario, base = load_scenario("circle")
    return build_run(scenario, base).simulate()


def test_mp4_has_the_planned_frames_at_the_frame_rate(circle, tmp_path):
    options = AnimationOptions(fps=10.0, max_frames=120, size=(320, 240))
    path = write_animation(circle, tmp_path / "run.mp4", options)
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert frames == len(options.frame_times(100.0)) == 120
    assert seconds == pytest.approx(12.0, abs=0.2)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    assert tuple(meta["size"]) == (320, 240)
    first = np.frombuffer(next(reader), dtype=np.uint8).reshape(240, 320, 3)
    assert first.std() > 10  # not blank


@pytest.mark.slow
def test_streaming_an_mp4_keeps_memory_flat(circle, tmp_path):
    """240 frames of 256 x 192 would hold 35 MB if kept; streaming holds a few frames."""
    options = AnimationOptions(fps=30.0, max_frames=240, size=(256, 192))
    tracemalloc.start()
    write_animation(circle, tmp_path / "long.mp4", options)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 15e6


def test_frames_draw_the_robot_where_the_trajectory_puts_it(circle, tmp_path):
    options = AnimationOptions(fps=5.0, max_frames=30)
    path = write_animation(circle, tmp_path / "run.gif", options)
    with Image.open(path) as gif:
        assert gif.n_frames == 30 and gif.size == (640, 480)
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"), dtype=int)
        gif.seek(29)
        last = np.asarray(gif.convert("RGB"), dtype=int)
    yellow = (np.abs(last - [242, 201, 76]).sum(axis=2) < 60)  # the footprint's colour
    assert yellow.sum() > 20 and (np.abs(first - last).sum(axis=2) > 30).sum() > 500


def test_real_time_factor_and_frame_choice():
    options = AnimationOptions(fps=20.0, speed=5.0, max_frames=10_000)
    times = options.frame_times(100.0)
    assert len(times) == 401 and times[-1] == 100.0  # 100 s at 5x and 20 fps: 20 s of video
    np.testing.assert_array_equal(frame_indices(np.array([0.0, 1.0, 2.0]),
                                                np.array([0.4, 0.6, 2.0])), [0, 1, 2])


def test_bad_animation_requests_are_clear(tmp_path):
    run = simulate(Robot(), duration=1.0)
    with pytest.raises(ConfigError, match="gif or .mp4"):
        write_animation(run, tmp_path / "run.avi")
    with pytest.raises(ConfigError, match="even"):
        AnimationOptions(size=(641, 480))
    with pytest.raises(ConfigError, match="fps"):
        AnimationOptions(fps=0.0)


def test_wheel_force_arrows_are_drawn(tmp_path):
    from wmrsim.physics.wheels import mecanum_4
    from wmrsim.sim.drives import WheelDrive

    layout = mecanum_4()
    run = simulate(Robot(mass=8.0, inertia=0.3, viscous=2.0),
                   wrench=WheelDrive(layout, [-0.1, 0.1, -0.1, 0.1]), duration=3.0, dt=0.01,
                   method="rk4")
    options = AnimationOptions(fps=5.0, max_frames=5)
    plain = write_animation(run, tmp_path / "plain.gif", options, wheels=layout.geometry())
    arrows = write_animation(run, tmp_path / "arrows.gif", options, wheels=layout.geometry(),
                             wheel_forces=layout.wheel_forces(run.extra))

    def orange(path):
        with Image.open(path) as gif:
            gif.seek(4)
            image = np.asarray(gif.convert("RGB"), dtype=int)
        return (np.abs(image - [255, 127, 14]).sum(axis=2) < 60).sum()

    assert orange(arrows) > orange(plain) + 50
