"""Tracking errors: the heading-wrapped pose error, along a reference, and its peak and RMS.

``e = eta_d - eta`` with the heading difference wrapped to ``[-pi, pi)``
(m, m, rad): written once here, used by the controllers, the run summary and
the command line.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.control.references import Reference
from wmrsim.errors import ConfigError, Text
from wmrsim.physics.kinematics import wrap_angle
from wmrsim.sim.summary import peak_and_rms
from wmrsim.validation import floats, three_vectors

#: Header of ``tracking.csv``: time, desired pose, errors ``eta_d - eta`` (SI units).
TRACKING_COLUMNS = ("t", "x_d", "y_d", "psi_d", "e_x", "e_y", "e_psi")


def pose_error(eta_d: ArrayLike, eta: ArrayLike) -> np.ndarray:
    """``eta_d - eta`` (m, m, rad), the heading difference wrapped to ``[-pi, pi)``.

    One pose (3,) or a stack (N, 3).
    """
    eta_d = three_vectors("eta_d", eta_d, "desired poses [x m, y m, psi rad]")
    eta = three_vectors("eta", eta, "poses [x m, y m, psi rad]")
    if eta.shape != eta_d.shape:
        raise ConfigError("eta", Text(f"an array of shape {eta.shape}"),
                          f"one pose per desired pose, shape {eta_d.shape}")
    error = eta_d - eta
    error[..., 2] = wrap_angle(error[..., 2])
    return error


def tracking_error(reference: Reference, t: ArrayLike, eta: ArrayLike) -> np.ndarray:
    """The pose error :func:`pose_error` from ``reference`` at times ``t`` (s).

    ``t`` a number and ``eta`` (3,), or ``t`` (N,) and ``eta`` (N, 3): the
    error along a trajectory, e.g. ``tracking_error(reference, run.t, run.eta)``.
    """
    if not isinstance(reference, Reference):
        raise ConfigError("reference", reference, "a wmrsim Reference")
    t = floats("t", t, "a time or an array of times, s")
    eta_d = reference.sample(t)[0]
    return pose_error(eta_d if np.ndim(t) else eta_d[0], eta)


def tracking_table(reference: Reference, t: ArrayLike, eta: ArrayLike) -> np.ndarray:
    """The rows of ``tracking.csv`` (:data:`TRACKING_COLUMNS`): t, the desired pose, the errors."""
    eta_d = reference.sample(t)[0]
    return np.column_stack([np.asarray(t, dtype=float), eta_d, pose_error(eta_d, eta)])


def error_summary(errors: ArrayLike) -> dict[str, Any]:
    """Largest and RMS magnitude of each error component ``[x m, y m, psi rad]``."""
    peak, rms = peak_and_rms(errors)
    return {"max": peak.tolist(), "rms": rms.tolist()}
