"""The robot's drawing, in numbers: footprint corners, wheel outlines, magnification, colours.

Pure NumPy, shared by the static figures (:mod:`wmrsim.viz.plots`) and the
animation (:mod:`wmrsim.viz.animation`); nothing here imports matplotlib.
"""

from __future__ import annotations

import numpy as np

#: Matplotlib colours used for x/u, y/v and psi/r throughout.
COMPONENT_COLOURS = ("tab:blue", "tab:orange", "tab:green")
BODY_COLOUR = "#f2c94c"  # the lecture's yellow robot
EDGE_COLOUR = "#8a6d00"


def footprint_corners(footprint: tuple[float, float], eta: np.ndarray) -> np.ndarray:
    """Corners of the body rectangle in the inertial frame, closed (m).

    The rectangle of ``length x width`` is centred on B, as in the lecture's
    animation (``mr_co = [-l/2, l/2, l/2, -l/2, -l/2; -w/2, -w/2, w/2, w/2, -w/2]``).

    Parameters
    ----------
    footprint : (float, float)
        Length and width, m.
    eta : array (3,) or (N, 3)
        Poses ``[x, y, psi]``.

    Returns
    -------
    ndarray, shape (5, 2) or (N, 5, 2)
    """
    length, width = footprint
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * [length / 2, width / 2]
    eta = np.asarray(eta, dtype=float)
    c, s = np.cos(eta[..., 2]), np.sin(eta[..., 2])
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (..., 2, 2)
    return np.einsum("...ij,kj->...ki", rot, local) + eta[..., None, :2]


def wheel_outlines(wheels: np.ndarray, eta: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """Closed outlines (n, 5, 2) of the wheels at pose ``eta``, in the inertial frame (m).

    Each wheel of ``wheels`` (rows ``[x, y, beta, radius]`` in body axes) is a
    rectangle ``2 r`` long along its drive direction and ``0.8 r`` wide;
    ``scale`` magnifies the drawing about B as :func:`drawing_scale` does.
    """
    wheels = np.asarray(wheels, dtype=float)
    outlines = []
    for x, y, beta, radius in wheels:
        local = footprint_corners((2 * radius * scale, 0.8 * radius * scale),
                                  np.array([scale * x, scale * y, beta]))
        outlines.append(_place(local, np.asarray(eta, dtype=float)))
    return np.array(outlines).reshape(len(wheels), 5, 2)


def _place(points: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Body-axes points (k, 2) to the inertial frame at pose ``eta``."""
    c, s = np.cos(eta[2]), np.sin(eta[2])
    return points @ np.array([[c, s], [-s, c]]) + eta[:2]


#: The largest magnification drawn; a path that would need more is drawn at scale 1.
MAX_SCALE = 1e9


def drawing_scale(footprint: tuple[float, float], eta: np.ndarray, share: float = 0.06) -> float:
    """Magnification that keeps the robot visible on a long path.

    Returns 1 when the footprint is at least ``share`` of the path's span (its
    finite rows), else the smallest of 2, 5, 10, 20, 50 ... that makes it so, up
    to :data:`MAX_SCALE`. The lecture
    does the same ("scaled up according to the vehicle overall coordinate").
    """
    eta = np.asarray(eta, dtype=float)
    known = eta[np.all(np.isfinite(eta[:, :2]), axis=1), :2]  # a failed run's NaN rows aside
    if len(known) == 0:
        return 1.0
    with np.errstate(over="ignore"):
        span = float(np.max(np.ptp(known, axis=0)))
        needed = share * span / max(footprint)
    if not needed > 1.0 or not needed <= MAX_SCALE:  # no magnification shows such a path
        return 1.0
    decade = 10.0 ** np.floor(np.log10(needed))
    return float(next(k * decade for k in (1, 2, 5, 10) if k * decade >= needed))


def scale_note(scale: float) -> str:
    """Legend text for a magnified robot drawing."""
    return "" if scale == 1.0 else f" (robot drawn x{scale:g})"


def view_box(eta: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """The lower-left and upper-right corners (m) that hold the path's finite positions
    and ``reach`` around them; a path without one, or one too large for floating point,
    gets the square of ``reach`` about the origin (or its first finite position)."""
    positions = np.asarray(eta, dtype=float)[:, :2]
    known = positions[np.all(np.isfinite(positions), axis=1)]
    if len(known) == 0:
        return np.full(2, -reach), np.full(2, reach)
    low, high = known.min(axis=0) - reach, known.max(axis=0) + reach
    with np.errstate(over="ignore"):
        if not np.all(np.isfinite(high - low)):
            return known[0] - reach, known[0] + reach
    return low, high
