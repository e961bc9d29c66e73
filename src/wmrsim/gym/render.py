"""The picture of an environment: ``render_mode="rgb_array"`` draws the robot as the
animation does (footprint, wheels, heading, centre of mass), its trail since the reset
and the task's goal pose or reference path, with matplotlib's Agg canvas (no pyplot, no
window)."""

from __future__ import annotations

import numpy as np

from wmrsim.viz import drawing

#: The frame's side, pixels (square), and its resolution, dots per inch.
FRAME_PIXELS, FRAME_DPI = 400, 100


class FrameDrawer:
    """One reusable figure that draws frames (``FRAME_PIXELS`` square, RGB uint8)."""

    def __init__(self, footprint: tuple[float, float], com: tuple[float, float],
                 wheels: np.ndarray | None) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        size = FRAME_PIXELS / FRAME_DPI
        self.figure = Figure(figsize=(size, size), dpi=FRAME_DPI)
        self.canvas = FigureCanvasAgg(self.figure)
        self.ax = self.figure.add_axes((0.15, 0.12, 0.8, 0.8))
        self.footprint, self.com, self.wheels = footprint, com, wheels

    def draw(self, eta: np.ndarray, trail: np.ndarray, goal: np.ndarray | None,
             path: np.ndarray | None, time: float) -> np.ndarray:
        """The frame of the robot at pose ``eta`` (m, m, rad) after ``trail`` (k, 2; m), with a
        reach task's ``goal`` pose or a track task's reference ``path`` (k, 2; m)."""
        from matplotlib.patches import Polygon

        ax = self.ax
        ax.cla()
        reach = 1.5 * max(self.footprint)
        points = [trail, eta[None, :2]] + [p for p in (path, None if goal is None
                                                       else goal[None, :2]) if p is not None]
        low, high = drawing.view_box(np.column_stack([np.vstack(points), np.zeros(
            sum(len(p) for p in points))]), reach)
        centre, half = (low + high) / 2, float(np.max(high - low)) / 2
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        if path is not None:
            ax.plot(path[:, 0], path[:, 1], "--", color="0.6", lw=1, label="reference")
        if goal is not None:
            ax.add_patch(Polygon(drawing.footprint_corners(self.footprint, goal[:3]),
                                 fill=False, ls=":", ec="tab:green", label="goal"))
        ax.plot(trail[:, 0], trail[:, 1], color="tab:blue", lw=1)
        ax.add_patch(Polygon(drawing.footprint_corners(self.footprint, eta),
                             fc=drawing.BODY_COLOUR, ec=drawing.EDGE_COLOUR))
        if self.wheels is not None:
            for outline in drawing.wheel_outlines(self.wheels, eta):
                ax.add_patch(Polygon(outline, fc="0.2", ec="0.2"))
        c, s = np.cos(eta[2]), np.sin(eta[2])
        axis = 0.35 * self.footprint[0]
        ax.plot([eta[0], eta[0] + axis * c], [eta[1], eta[1] + axis * s], color="tab:red")
        x_bc, y_bc = self.com
        ax.plot([eta[0] + c * x_bc - s * y_bc], [eta[1] + s * x_bc + c * y_bc], "ko", ms=3)
        ax.set_title(f"t = {time:.2f} s", fontsize=9)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()
