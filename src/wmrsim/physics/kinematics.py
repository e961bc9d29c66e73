"""Planar kinematics: the rotation J(psi) between body and inertial axes.

Conventions (ROS REP 103): inertial x, y in the ground plane, z up; body x
forward, body y left; yaw ``psi`` counter-clockwise from inertial x to body x.

    eta_dot = J(psi) zeta,   J(psi) = [[cos psi, -sin psi, 0],
                                       [sin psi,  cos psi, 0],
                                       [0,        0,       1]]

Every function accepts a single state (shape ``(3,)``) or a stack of them
(shape ``(N, 3)`` with ``psi`` of shape ``(N,)``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError, Text
from wmrsim.validation import floats, strictly_increasing_times, three_vectors


def rotation(psi: ArrayLike) -> np.ndarray:
    """Return ``J(psi)``, shape ``(3, 3)`` or ``(N, 3, 3)``.

    Parameters
    ----------
    psi : float or array of shape (N,)
        Heading in rad.
    """
    psi = floats("psi", psi, "a heading or an array of headings, rad")
    c, s = np.cos(psi), np.sin(psi)
    if psi.ndim == 0:  # the common case inside integrators, ~10x faster than stacking
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    zero, one = np.zeros_like(psi), np.ones_like(psi)
    return np.stack(
        [np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1), np.stack([zero, zero, one], -1)],
        -2,
    )


def rotation_rate(psi: ArrayLike, r: ArrayLike) -> np.ndarray:
    """Return ``J_dot = r [[-sin psi, -cos psi, 0], [cos psi, -sin psi, 0], [0, 0, 0]]``.

    Parameters
    ----------
    psi : float or array of shape (N,)
        Heading in rad.
    r : float or array of shape (N,)
        Yaw rate ``psi_dot`` in rad/s.
    """
    psi = floats("psi", psi, "a heading or an array of headings, rad")
    r = floats("r", r, "a yaw rate or an array of them, rad/s")
    c, s = np.cos(psi), np.sin(psi)
    zero = np.zeros_like(psi * r)
    return r[..., None, None] * np.stack(
        [
            np.stack([-s + zero, -c + zero, zero], -1),
            np.stack([c + zero, -s + zero, zero], -1),
            np.stack([zero, zero, zero], -1),
        ],
        -2,
    )


def body_to_inertial(psi: ArrayLike, body: ArrayLike) -> np.ndarray:
    """Rotate a body-axes 3-vector into inertial axes: ``J(psi) body``.

    Used for velocities (``eta_dot = J zeta``) and wrenches
    (``tau_eta = J tau``): the third component (yaw rate, moment) is unchanged.

    Parameters
    ----------
    psi : float or array of shape (N,)
        Heading in rad.
    body : array of shape (3,) or (N, 3)
        Vector in body axes, e.g. ``[u, v, r]`` (m/s, m/s, rad/s).
    """
    psi = floats("psi", psi, "a heading or an array of headings, rad")
    body = three_vectors("vector", body, "body-axes vectors")
    if psi.shape != body.shape[:-1] and psi.ndim:
        raise ConfigError("psi", Text(f"an array of shape {psi.shape}"),
                          f"one heading or one per vector, shape {body.shape[:-1]}")
    c, s = np.cos(psi), np.sin(psi)
    a, b, z = body[..., 0], body[..., 1], body[..., 2]
    return np.stack([c * a - s * b, s * a + c * b, z + 0.0 * c], -1)


def inertial_to_body(psi: ArrayLike, inertial: ArrayLike) -> np.ndarray:
    """Rotate an inertial-axes 3-vector into body axes: ``J(psi)^T inertial``.

    Inverse differential kinematics ``zeta = J^T eta_dot`` and the wrench map
    ``tau = J^T tau_eta``.
    """
    return body_to_inertial(-floats("psi", psi, "a heading or an array of headings, rad"),
                            inertial)


def transport_rate(zeta: ArrayLike) -> np.ndarray:
    """Return ``J^T J_dot zeta = r [-v, u, 0]``, independent of psi.

    Parameters
    ----------
    zeta : array of shape (3,) or (N, 3)
        Body velocity ``[u, v, r]`` (m/s, m/s, rad/s).
    """
    zeta = three_vectors("zeta", zeta, "body velocities [u m/s, v m/s, r rad/s]")
    u, v, r = zeta[..., 0], zeta[..., 1], zeta[..., 2]
    return np.stack([-r * v, r * u, 0.0 * r], -1)


def wrap_angle(angle: ArrayLike) -> np.ndarray:
    """Wrap angles (rad) to ``[-pi, pi)``."""
    return (floats("angle", angle, "angles in rad") + np.pi) % (2.0 * np.pi) - np.pi


def body_velocity_from_path(times: ArrayLike, eta: ArrayLike) -> np.ndarray:
    """Inverse differential kinematics of a sampled pose path.

    Estimates ``eta_dot`` by second-order finite differences
    (:func:`numpy.gradient`) of the unwrapped heading and position, then
    returns ``zeta = J^T(psi) eta_dot`` (m/s, m/s, rad/s), shape ``(N, 3)``.

    Parameters
    ----------
    times : array of shape (N,)
        Strictly increasing sample times, s; N >= 3.
    eta : array of shape (N, 3)
        Poses ``[x, y, psi]`` (m, m, rad).
    """
    times = strictly_increasing_times("times", times, minimum=3)
    eta = np.asarray(eta, dtype=float)
    if eta.shape != (times.size, 3):
        raise ConfigError("eta", f"array of shape {eta.shape}", f"shape ({times.size}, 3)")
    unwrapped = eta.copy()
    unwrapped[:, 2] = np.unwrap(eta[:, 2])
    eta_dot = np.gradient(unwrapped, times, axis=0, edge_order=2)
    return inertial_to_body(eta[:, 2], eta_dot)
