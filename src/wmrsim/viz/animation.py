"""Animations of a run (GIF or MP4): footprint, body axes, centre of mass, wheels, forces, trail.

Frames are drawn with matplotlib's Agg canvas and blitting (the static
background is rendered once, the moving artists on top of it per frame) and
handed one at a time to the writer: Pillow for GIF (no ffmpeg needed), the
ffmpeg that ships with imageio-ffmpeg for MP4. matplotlib and Pillow are
imported when the first frame is drawn, so :class:`AnimationOptions` is cheap
to import.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wmrsim.errors import ConfigError
from wmrsim.io.formats import atomic_write
from wmrsim.sim.trajectory import Trajectory
from wmrsim.validation import positive_number
from wmrsim.viz.drawing import (
    BODY_COLOUR,
    EDGE_COLOUR,
    drawing_scale,
    footprint_corners,
    scale_note,
    wheel_outlines,
)

Progress = Callable[[int, int], None]
#: Upper bounds of an animation: frame rate (frames/s), frames, and frames a GIF may hold
#: (Pillow keeps a GIF's frames in memory until it writes the file; an MP4 is streamed).
MAX_FPS = 120.0
#: Lowest frame rate, frames/s: one frame every ten seconds.
MIN_FPS = 0.1
MAX_FRAMES = 20_000
MAX_GIF_FRAMES = 2_000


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
        fps = positive_number("fps", self.fps, "frames per second")
        if fps > MAX_FPS:
            raise ConfigError("fps", self.fps, f"at most {MAX_FPS:g} frames per second (a "
                              "screen shows no more; use speed to play faster)")
        if fps < MIN_FPS:
            raise ConfigError("fps", self.fps, f"at least {MIN_FPS:g} frames per second (one "
                              "frame every 10 s; use speed to play slower)")
        if isinstance(self.max_frames, bool) or not isinstance(self.max_frames, int) \
                or not 1 <= self.max_frames <= MAX_FRAMES:
            raise ConfigError("max_frames", self.max_frames, f"a whole number from 1 to "
                              f"{MAX_FRAMES:,} (at ~150 frames/s, {MAX_FRAMES:,} frames render "
                              "in about 2 minutes)")
        if self.speed is not None:
            positive_number("speed", self.speed, "simulated s per playback s")
        size = self.size
        if not (isinstance(size, tuple | list) and len(size) == 2
                and all(isinstance(n, int) and not isinstance(n, bool) for n in size)):
            raise ConfigError("size", size, "two even pixel counts, e.g. (640, 480)")
        width, height = size
        if not (64 <= width <= 3840 and 64 <= height <= 2160 and width % 2 == 0
                and height % 2 == 0):
            raise ConfigError("size", self.size, "two even pixel counts from 64 x 64 to "
                              "3840 x 2160, e.g. (640, 480)")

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
                 wheels: np.ndarray | None = None, desired: np.ndarray | None = None,
                 wheel_forces: np.ndarray | None = None) -> None:
        # matplotlib is imported here, so AnimationOptions costs nothing to import
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import FancyArrowPatch, Polygon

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
        if desired is not None:
            ax.plot(desired[:, 0], desired[:, 1], "--", color="0.45", lw=1.2, zorder=1.5,
                    label="desired")
        # arrows are scaled to the run's largest force and speed
        force = np.hypot(trajectory.tau[:, 0], trajectory.tau[:, 1])
        speed = np.hypot(trajectory.eta_dot[:, 0], trajectory.eta_dot[:, 1])
        longest = max(0.12 * 2 * half, 0.9 * self.footprint[0])  # visible at any zoom
        self.arc_radius = 0.5 * longest
        self.force_scale = longest / max(float(force.max()), 1e-12)
        self.speed_scale = longest / max(float(speed.max()), 1e-12)
        self.moment_scale = np.pi / max(float(np.abs(trajectory.tau[:, 2]).max()), 1e-12)
        self.force = FancyArrowPatch((0, 0), (0, 0), arrowstyle="-|>", mutation_scale=12,
                                     color="tab:red", lw=1.8, zorder=6, animated=True)
        self.velocity = FancyArrowPatch((0, 0), (0, 0), arrowstyle="-|>", mutation_scale=12,
                                        color="tab:blue", lw=1.8, zorder=6, animated=True)
        ax.add_patch(self.force)
        ax.add_patch(self.velocity)
        self.moment = ax.plot([], [], color="tab:purple", lw=2.0, zorder=6, animated=True)[0]
        self.wheel_forces = wheel_forces if wheels is not None else None
        self.wheel_arrows = []
        if self.wheel_forces is not None:
            peak = max(float(np.hypot(*np.moveaxis(self.wheel_forces, -1, 0)).max()), 1e-12)
            self.wheel_force_scale = 0.6 * longest / peak
            for _ in range(self.wheel_forces.shape[1]):
                arrow = FancyArrowPatch((0, 0), (0, 0), arrowstyle="-|>", mutation_scale=9,
                                        color="tab:orange", lw=1.4, zorder=6, animated=True)
                ax.add_patch(arrow)
                self.wheel_arrows.append(arrow)
            ax.text(0.98, 0.81, "wheel forces", color="tab:orange", transform=ax.transAxes,
                    ha="right", va="top", fontsize="small")
        ax.text(0.98, 0.96, "force F at B", color="tab:red", transform=ax.transAxes, ha="right",
                va="top", fontsize="small")
        ax.text(0.98, 0.91, "velocity of B", color="tab:blue", transform=ax.transAxes,
                ha="right", va="top", fontsize="small")
        ax.text(0.98, 0.86, "moment M_z", color="tab:purple", transform=ax.transAxes,
                ha="right", va="top", fontsize="small")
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
                       self.com, self.force, self.velocity, self.moment, *self.wheel_arrows,
                       self.clock)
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
        f_x, f_y, m_z = trajectory.tau[index]
        self.force.set_positions((x, y), (x + self.force_scale * (c * f_x - s * f_y),
                                          y + self.force_scale * (s * f_x + c * f_y)))
        vx, vy = trajectory.eta_dot[index, :2]
        self.velocity.set_positions((x, y), (x + self.speed_scale * vx, y + self.speed_scale * vy))
        span = np.linspace(0.0, self.moment_scale * m_z, 24) + psi
        self.moment.set_data(x + self.arc_radius * np.cos(span), y + self.arc_radius * np.sin(span))
        if self.wheel_arrows:
            for arrow, (wx, wy, *_), (fx, fy) in zip(self.wheel_arrows, self.wheels,
                                                     self.wheel_forces[index], strict=True):
                bx, by = x + self.scale * (c * wx - s * wy), y + self.scale * (s * wx + c * wy)
                k = self.wheel_force_scale
                tip = (bx + k * (c * fx - s * fy), by + k * (s * fx + c * fy))
                arrow.set_positions((bx, by), tip)
        self.canvas.restore_region(self.background)
        for artist in self.moving:
            self.ax.draw_artist(artist)
        self.canvas.blit(self.figure.bbox)
        return np.asarray(self.canvas.buffer_rgba())[..., :3]


def _frames(trajectory: Trajectory, options: AnimationOptions, progress: Progress | None,
            wheels: np.ndarray | None, desired: np.ndarray | None,
            wheel_forces: np.ndarray | None) -> Iterator[np.ndarray]:
    """Rendered RGB frames, one at a time (the writers consume them as they come)."""
    duration = float(trajectory.t[-1] - trajectory.t[0])
    indices = frame_indices(trajectory.t, trajectory.t[0] + options.frame_times(duration))
    scene = _Scene(trajectory, options.size, wheels, desired, wheel_forces)
    for done, index in enumerate(indices, start=1):
        yield scene.render(trajectory, int(index))
        if progress is not None:
            progress(done, len(indices))


def write_animation(
    trajectory: Trajectory,
    path: str | Path,
    options: AnimationOptions | None = None,
    progress: Progress | None = None,
    wheels: np.ndarray | None = None,
    desired: np.ndarray | None = None,
    wheel_forces: np.ndarray | None = None,
) -> Path:
    """Write an animation of ``trajectory``: GIF (Pillow) or MP4 (imageio-ffmpeg), by suffix.

    The frames show the footprint with its body axes, the centre of mass, the
    wheels (``wheels``: rows ``[x, y, beta, radius]``), the trail, the desired
    path (``desired``: (N, 2+) positions), arrows for the force at B and the
    velocity of B, an arc for M_z, each wheel's force (``wheel_forces``:
    (N, n, 2) in body axes, see :meth:`WheelLayout.wheel_forces`), and the
    time. An MP4 is streamed to the encoder frame by frame, so memory stays
    flat for any length of run; a GIF keeps its palette frames until Pillow
    writes the file.

    Parameters
    ----------
    trajectory : Trajectory
    path : path
        ``.gif`` or ``.mp4``; replaced only when the whole file is written.
    options : AnimationOptions, optional
        Frame rate, frame budget, real-time factor and size.
    progress : callable, optional
        Called as ``progress(done, total)`` after each frame.
    """
    options = options or AnimationOptions()
    path = Path(path)
    if len(trajectory) < 1:
        raise ConfigError("trajectory", "an empty trajectory", "at least one stored step")
    if path.suffix not in (".gif", ".mp4"):
        raise ConfigError("path", str(path), "a file name ending in .gif or .mp4")
    duration = float(trajectory.t[-1] - trajectory.t[0])
    if path.suffix == ".gif" and len(options.frame_times(duration)) > MAX_GIF_FRAMES:
        raise ConfigError("max_frames", options.max_frames, f"at most {MAX_GIF_FRAMES:,} frames "
                          "for a GIF, which is held in memory until written (or --format mp4, "
                          "streamed to the file)")
    frames = _frames(trajectory, options, progress, wheels, desired, wheel_forces)
    if path.suffix == ".mp4":
        return _write_mp4(frames, path, options)
    return _write_gif(frames, path, options)


def _write_mp4(frames: Iterator[np.ndarray], path: Path, options: AnimationOptions) -> Path:
    import imageio_ffmpeg

    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.stem}.partial.mp4")
    writer = imageio_ffmpeg.write_frames(str(partial), options.size, fps=options.fps,
                                         quality=7, macro_block_size=2)
    writer.send(None)  # start the encoder
    try:
        for frame in frames:
            writer.send(np.ascontiguousarray(frame))
    except BaseException:
        writer.close()
        partial.unlink(missing_ok=True)
        raise
    writer.close()
    partial.replace(path)
    return path


def _write_gif(frames: Iterator[np.ndarray], path: Path, options: AnimationOptions) -> Path:
    from PIL import Image

    # One palette for the whole GIF, from the first frame and the final scene: mapping
    # to a fixed palette is ~30x faster than quantising each frame, and colours stay put.
    images = [Image.fromarray(frame) for frame in frames]
    ends = np.concatenate([np.asarray(images[0]), np.asarray(images[-1])])
    palette = Image.fromarray(ends).quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    quantised = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in images]
    milliseconds = max(20, round(1000.0 / options.fps))
    with atomic_write(path, "wb") as stream:
        quantised[0].save(stream, format="GIF", save_all=True, append_images=quantised[1:],
                          duration=milliseconds, loop=0, optimize=False)
    return path
