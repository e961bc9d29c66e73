"""Animations of a run (GIF or MP4): footprint, body axes, centre of mass, wheels, forces, trail.

Frames are drawn with matplotlib's Agg canvas and blitting (the static
background is rendered once, the moving artists on top of it per frame) and
handed one at a time to the writer: Pillow for GIF (no ffmpeg needed), the
ffmpeg that ships with imageio-ffmpeg for MP4. matplotlib and Pillow are
imported when the first frame is drawn, so :class:`AnimationOptions` is cheap
to import.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError
from wmrsim.io.formats import atomic_write, writable_target
from wmrsim.sim.trajectory import Trajectory
from wmrsim.validation import positive_number
from wmrsim.viz.drawing import (
    BODY_COLOUR,
    EDGE_COLOUR,
    drawing_scale,
    footprint_corners,
    scale_note,
    view_box,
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
        if isinstance(self.max_frames, np.integer):
            object.__setattr__(self, "max_frames", int(self.max_frames))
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
        low, high = view_box(eta, reach)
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
        row = np.concatenate([trajectory.eta[index], trajectory.zeta[index],
                              trajectory.tau[index]])
        if not np.all(np.isfinite(row)):  # a failed run's lost rows: the clock and trail only
            self.clock.set_text(f"t = {trajectory.t[index]:7.2f} s (no state)")
            self.canvas.restore_region(self.background)
            for artist in (self.trail, self.clock):
                self.ax.draw_artist(artist)
            self.canvas.blit(self.figure.bbox)
            return np.asarray(self.canvas.buffer_rgba())[..., :3]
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
    if not isinstance(path, str | Path):
        raise ConfigError("path", path, "a file name ending in .gif or .mp4")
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


#: Frames an animation shown in a notebook holds by default: at 480 x 360 px a frame is
#: about 25-50 kB as PNG, so 150 frames stay well inside matplotlib's embed limit
#: (``matplotlib.rcParams["animation.embed_limit"]``, 20 MB by default; a player that
#: would exceed it is refused, never cut short). A longer run plays faster than real time.
NOTEBOOK_MAX_FRAMES = 150
#: Frame size of an animation shown in a notebook, px.
NOTEBOOK_SIZE = (480, 360)
#: How a notebook shows an animation: a JavaScript player (frames as PNG, scrubbable) or
#: an HTML5 video (H.264 MP4, smaller; needs imageio-ffmpeg's encoder).
DISPLAY_MODES = ("jshtml", "video")


class Animation:
    """An animation of a run that a Jupyter notebook shows inline and that saves GIF or MP4.

    Made by :func:`animate`. In a notebook the object displays itself
    (``_repr_html_``) as a JavaScript player (:meth:`to_jshtml`) or an HTML5 video
    (:meth:`to_html5_video`), as ``display`` says; :meth:`save` writes the same
    frames to a ``.gif`` or ``.mp4`` file.

    Attributes
    ----------
    trajectory : Trajectory
    options : AnimationOptions
        Frame rate, frame cap (``max_frames``), real-time factor, size.
    display : {"jshtml", "video"}
    """

    def __init__(self, trajectory: Trajectory, options: AnimationOptions, *,
                 wheels: np.ndarray | None = None, desired: np.ndarray | None = None,
                 wheel_forces: np.ndarray | None = None, display: str = "video") -> None:
        if not isinstance(trajectory, Trajectory) or len(trajectory) < 1:
            raise ConfigError("trajectory", type(trajectory).__name__, "a wmrsim.Trajectory "
                              "with at least one stored step")
        if display not in DISPLAY_MODES:
            raise ConfigError("display", display, "'jshtml' (a JavaScript player) or 'video' "
                              "(an HTML5 video)")
        self.trajectory, self.options, self.display = trajectory, options, display
        self._drawing = {"wheels": wheels, "desired": desired, "wheel_forces": wheel_forces}

    @property
    def frame_count(self) -> int:
        """How many frames the animation has (at most ``options.max_frames``)."""
        t = self.trajectory.t
        return len(self.options.frame_times(float(t[-1] - t[0])))

    def frames(self, progress: Progress | None = None) -> Iterator[np.ndarray]:
        """The RGB frames (height, width, 3), rendered one at a time."""
        d = self._drawing
        return _frames(self.trajectory, self.options, progress, d["wheels"], d["desired"],
                       d["wheel_forces"])

    def save(self, path: str | Path, progress: Progress | None = None) -> Path:
        """Write the animation to ``path`` (``.gif`` or ``.mp4``; see :func:`write_animation`)."""
        return write_animation(self.trajectory, path, self.options, progress, **self._drawing)

    def to_jshtml(self) -> str:
        """The animation as matplotlib's JavaScript player (one HTML fragment, PNG frames
        embedded): play, pause, step and scrub in the notebook.

        Raises
        ------
        ConfigError
            When the frames would exceed ``matplotlib.rcParams["animation.embed_limit"]``
            (MB), naming ``max_frames`` and the limit.
        """
        import matplotlib as mpl
        from matplotlib.animation import FuncAnimation
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        width, height = self.options.size
        figure = Figure(figsize=(width / 100, height / 100), dpi=100)
        FigureCanvasAgg(figure)
        axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
        axes.set_axis_off()
        frames = self.frames()
        image = axes.imshow(np.zeros((height, width, 3), dtype=np.uint8))
        limit = float(mpl.rcParams["animation.embed_limit"]) * 1024 * 1024
        count = self.frame_count

        def show(frame: np.ndarray) -> tuple[Any, ...]:
            image.set_data(frame)
            return (image,)

        player = FuncAnimation(figure, show, frames=frames, save_count=count,
                               init_func=lambda: (image,),  # else it would take frame 0
                               interval=1000.0 / self.options.fps, blit=False, repeat=False,
                               cache_frame_data=False)
        with warnings.catch_warnings(), _quiet_embed_limit():
            html = player.to_jshtml(fps=self.options.fps, default_mode="loop")
        if html.count("data:image/png;base64") < count:  # matplotlib dropped the frames over
            raise ConfigError("max_frames", self.options.max_frames, _embed_advice(limit))
        return html

    def to_html5_video(self) -> str:
        """The animation as an HTML5 ``<video>`` element (H.264 MP4, base64-embedded)."""
        import base64
        import tempfile

        with tempfile.TemporaryDirectory(prefix="wmrsim-video-") as folder:
            path = Path(folder) / "animation.mp4"
            self.save(path)
            data = base64.b64encode(path.read_bytes()).decode("ascii")
        width, height = self.options.size
        return (f'<video width="{width}" height="{height}" controls autoplay loop muted>'
                f'<source type="video/mp4" src="data:video/mp4;base64,{data}"></video>')

    def _repr_html_(self) -> str:
        return self.to_jshtml() if self.display == "jshtml" else self.to_html5_video()

    def __repr__(self) -> str:
        return (f"<wmrsim Animation: {self.frame_count} frames at {self.options.fps:g} "
                f"frames/s, {self.options.size[0]} x {self.options.size[1]} px>")


@contextmanager
def _quiet_embed_limit() -> Iterator[None]:
    """Silence matplotlib's log line about dropped frames: the caller refuses such a player."""
    import logging

    logger = logging.getLogger("matplotlib.animation")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _embed_advice(limit: float) -> str:
    return (f"fewer frames, a smaller size, or display='video': the player would exceed "
            f"matplotlib's embed limit of {limit / 1024 / 1024:g} MB (raise it with "
            "matplotlib.rcParams['animation.embed_limit'] = MB)")


def animate(
    trajectory: Trajectory,
    *,
    layout: Any = None,
    reference: Any = None,
    fps: float = 20.0,
    max_frames: int = NOTEBOOK_MAX_FRAMES,
    speed: float | None = None,
    size: tuple[int, int] = NOTEBOOK_SIZE,
    display: str = "video",
    save: str | Path | None = None,
) -> Animation:
    """An animation of ``trajectory`` that a notebook shows inline and that saves GIF or MP4.

    Parameters
    ----------
    trajectory : Trajectory
    layout : WheelLayout or str, optional
        The wheels to draw (a layout, or a preset's name with its default dimensions),
        and their forces when the run carries them (``F_long_i``, ``F_lat_i`` or wheel
        torques).
    reference : Reference or array (N, 2+), optional
        A desired path to draw: a :class:`~wmrsim.control.references.Reference`,
        sampled at the run's times, or positions (m).
    fps, speed, size
        As in :class:`AnimationOptions` (frames/s; simulated s per playback s; px).
    max_frames : int
        The frame cap, :data:`NOTEBOOK_MAX_FRAMES` by default so the player stays
        within the notebook's embed limit; a longer run plays faster than real time.
    display : {"video", "jshtml"}
        How a notebook shows it: an HTML5 video (the default: small, ~0.015 s a frame to
        encode) or matplotlib's JavaScript player (PNG frames, ~0.06 s a frame, a few MB).
    save : path, optional
        Also write the animation here (``.gif`` or ``.mp4``) now.

    Examples
    --------
    >>> import wmrsim
    >>> from wmrsim.viz.animation import animate
    >>> run = wmrsim.simulate(wmrsim.Robot(), wrench=[1.0, 0.0, 0.1], duration=5.0)
    >>> animate(run, max_frames=40)
    <wmrsim Animation: 40 frames at 20 frames/s, 480 x 360 px>
    """
    options = AnimationOptions(fps=fps, max_frames=max_frames, speed=speed,
                               size=tuple(size) if isinstance(size, list) else size)
    wheels = forces = desired = None
    if layout is not None:
        from wmrsim.physics.wheels import as_layout, preset

        layout = as_layout(preset(layout) if isinstance(layout, str) else layout)
        wheels = layout.geometry()
        forces = layout.wheel_forces(trajectory.extra)
    if reference is not None:
        desired = _desired_positions(reference, trajectory)
    animation = Animation(trajectory, options, wheels=wheels, desired=desired,
                          wheel_forces=forces, display=display)
    if save is not None:
        animation.save(save)
    return animation


def _desired_positions(reference: Any, trajectory: Trajectory) -> np.ndarray:
    """A reference's positions at the run's times (m), or given positions checked."""
    if hasattr(reference, "sample"):
        return np.asarray(reference.sample(trajectory.t)[0])
    from wmrsim.validation import floats

    positions = floats("reference", reference, "a Reference or positions (N, 2) in m")
    if positions.ndim != 2 or positions.shape[1] < 2 or not np.all(np.isfinite(positions)):
        raise ConfigError("reference", f"shape {positions.shape}", "a Reference or finite "
                          "positions (N, 2) in m")
    return positions


def _write_mp4(frames: Iterator[np.ndarray], path: Path, options: AnimationOptions) -> Path:
    import imageio_ffmpeg

    path = writable_target(path)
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
