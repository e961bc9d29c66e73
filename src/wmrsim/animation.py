"""Animated GIF of a run: the moving footprint, its body axes, the centre of mass and the trail.

Frames are drawn with matplotlib's Agg canvas and blitting (the static
background is rendered once, the moving artists on top of it per frame) and
written with Pillow, so no ffmpeg is needed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from PIL import Image

from wmrsim.errors import ConfigError
from wmrsim.plots import (
    BODY_COLOUR,
    EDGE_COLOUR,
    drawing_scale,
    footprint_corners,
    scale_note,
    wheel_outlines,
)
from wmrsim.trajectory import Trajectory, atomic_write
from wmrsim.validation import positive_number

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class AnimationOptions:
    """How a run becomes frames.

    Attributes
    ----------
    fps : float
        Playback frame rate, frames per second.
    max_frames : int
        Upper bound on frames; a long run plays faster than real time to fit.
    speed : float or None
        Real-time factor (simulated seconds per second of playback). None picks
        real time, or faster when ``max_frames`` would be exceeded.
    size : (int, int)
        Frame width and height in pixels; both even (video encoders need it).
    """

    fps: float = 20.0
    max_frames: int = 200
    speed: float | None = None
    size: tuple[int, int] = (640, 480)

    def __post_init__(self) -> None:
        positive_number("fps", self.fps, "frames per second")
        if not isinstance(self.max_frames, int) or self.max_frames < 1:
            raise ConfigError("max_frames", self.max_frames, "a whole number >= 1")
        if self.speed is not None:
            positive_number("speed", self.speed, "simulated s per playback s")
        width, height = self.size
        if not (width >= 64 and height >= 64 and width % 2 == 0 and height % 2 == 0):
            raise ConfigError("size", self.size, "two even pixel counts >= 64, e.g. (640, 480)")

    def frame_times(self, duration: float) -> np.ndarray:
        """Simulated times of the frames, s (always including t = 0 and the end)."""
        speed = 1.0 if self.speed is None else self.speed
        count = min(self.max_frames, int(np.floor(duration * self.fps / speed + 1e-9)) + 1)
        return np.linspace(0.0, duration, max(count, 2))

    def playback_speed(self, duration: float) -> float:
        """Simulated seconds shown per second of playback."""
        return duration / max((len(self.frame_times(duration)) - 1) / self.fps, 1e-12)


def frame_indices(times: np.ndarray, frame_times: np.ndarray) -> np.ndarray:
    """Index of the stored row nearest each frame time."""
    if len(times) == 1:
        return np.zeros(len(frame_times), dtype=int)
    right = np.clip(np.searchsorted(times, frame_times), 1, len(times) - 1)
    left = right - 1
    nearer_left = (frame_times - times[left]) <= (times[right] - frame_times)
    return np.where(nearer_left, left, right)


class _Scene:
    """The figure and its moving artists, drawn with blitting."""

    def __init__(self, trajectory: Trajectory, size: tuple[int, int],
                 wheels: np.ndarray | None = None) -> None:
        dpi = 100
        self.figure = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        ax = self.figure.add_axes((0.1, 0.1, 0.85, 0.82))
        self.ax = ax
        self.robot = trajectory.robot
        eta = trajectory.eta
        self.scale = drawing_scale(self.robot.footprint, eta)
        self.footprint = tuple(self.scale * np.asarray(self.robot.footprint))
        reach = 0.6 * float(np.hypot(*self.footprint))
        low = eta[:, :2].min(axis=0) - reach
        high = eta[:, :2].max(axis=0) + reach
        centre, half = (low + high) / 2, max(*(high - low)) / 2
        aspect = size[0] / size[1]
        ax.set_xlim(centre[0] - half * aspect, centre[0] + half * aspect)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(True, alpha=0.3)
        ax.set_title(f"{trajectory.name or 'run'}{scale_note(self.scale)}", fontsize="medium")
        ax.plot(eta[:, 0], eta[:, 1], color="0.85", lw=1.0, zorder=1)
        self.trail = ax.plot([], [], color="tab:blue", lw=1.5, zorder=2, animated=True)[0]
        self.body = Polygon(np.zeros((5, 2)), closed=True, facecolor=BODY_COLOUR,
                            edgecolor=EDGE_COLOUR, lw=1.5, zorder=3, animated=True)
        ax.add_patch(self.body)
        self.wheels = None if wheels is None else np.asarray(wheels, dtype=float)
        self.wheel_patches = []
        for _ in range(0 if self.wheels is None else len(self.wheels)):
            patch = Polygon(np.zeros((5, 2)), closed=True, facecolor="0.2", edgecolor="0.1",
                            lw=0.8, zorder=3.5, animated=True)
            ax.add_patch(patch)
            self.wheel_patches.append(patch)
        self.x_axis = ax.plot([], [], color="tab:red", lw=2, zorder=4, animated=True)[0]
        self.y_axis = ax.plot([], [], color="tab:green", lw=2, zorder=4, animated=True)[0]
        self.com = ax.plot([], [], "o", color="black", ms=5, zorder=5, animated=True)[0]
        self.clock = ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top", animated=True)
        self.moving = (self.trail, self.body, *self.wheel_patches, self.x_axis, self.y_axis,
                       self.com, self.clock)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.figure.bbox)

    def render(self, trajectory: Trajectory, index: int) -> np.ndarray:
        x, y, psi = trajectory.eta[index]
        c, s = np.cos(psi), np.sin(psi)
        axis = 0.35 * self.footprint[0]
        x_bc, y_bc = self.scale * np.asarray(self.robot.com)
        self.trail.set_data(trajectory.eta[: index + 1, 0], trajectory.eta[: index + 1, 1])
        self.body.set_xy(footprint_corners(self.footprint, trajectory.eta[index]))
        if self.wheels is not None:
            outlines = wheel_outlines(self.wheels, trajectory.eta[index], self.scale)
            for patch, outline in zip(self.wheel_patches, outlines, strict=True):
                patch.set_xy(outline)
        self.x_axis.set_data([x, x + axis * c], [y, y + axis * s])
        self.y_axis.set_data([x, x - axis * s], [y, y + axis * c])
        self.com.set_data([x + c * x_bc - s * y_bc], [y + s * x_bc + c * y_bc])
        self.clock.set_text(f"t = {trajectory.t[index]:7.2f} s")
        self.canvas.restore_region(self.background)
        for artist in self.moving:
            self.ax.draw_artist(artist)
        self.canvas.blit(self.figure.bbox)
        return np.asarray(self.canvas.buffer_rgba())[..., :3]


def write_gif(
    trajectory: Trajectory,
    path: str | Path,
    options: AnimationOptions | None = None,
    progress: Progress | None = None,
    wheels: np.ndarray | None = None,
) -> Path:
    """Write an animated GIF of ``trajectory``.

    Parameters
    ----------
    trajectory : Trajectory
    path : path
        Output file (``.gif``); replaced only when the whole file is written.
    options : AnimationOptions, optional
        Frame rate, frame budget, real-time factor and size.
    progress : callable, optional
        Called as ``progress(done, total)`` after each frame.
    wheels : ndarray (n, 4), optional
        ``[x, y, beta, radius]`` of each wheel, drawn turning with the body.
    """
    options = options or AnimationOptions()
    if len(trajectory) < 1:
        raise ConfigError("trajectory", "an empty trajectory", "at least one stored step")
    duration = float(trajectory.t[-1] - trajectory.t[0])
    indices = frame_indices(trajectory.t, trajectory.t[0] + options.frame_times(duration))
    scene = _Scene(trajectory, options.size, wheels)
    # One palette for the whole GIF, from the first and last frames (which show
    # every colour the run uses): mapping to a fixed palette is ~30x faster
    # than quantising each frame and keeps colours steady between frames.
    ends = np.concatenate([scene.render(trajectory, int(i)) for i in (indices[0], indices[-1])])
    palette = Image.fromarray(ends).quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    frames = []
    for done, index in enumerate(indices, start=1):
        rgb = Image.fromarray(scene.render(trajectory, int(index)))
        frames.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
        if progress is not None:
            progress(done, len(indices))
    milliseconds = max(20, round(1000.0 / options.fps))
    with atomic_write(path, "wb") as stream:
        frames[0].save(stream, format="GIF", save_all=True, append_images=frames[1:],
                       duration=milliseconds, loop=0, optimize=False)
    return Path(path)
