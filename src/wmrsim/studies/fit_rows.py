"""The rows ``Y pi = y`` of a log (:func:`equations`): the derivative form (the velocities
smoothed and differentiated) or the integral form (both sides integrated over windows), known
wheel spin inertias moved to the measured side; and the share of the normal equations that
draws of the motion's noise model give (:func:`noise_moments`, errors in the variables)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError
from wmrsim.physics import regressor as reg
from wmrsim.physics.robot import COULOMB_SMOOTHING
from wmrsim.studies.derivatives import (
    pose_rates,
    sampling_interval,
    smoothed_derivatives,
    window_integrals,
)
from wmrsim.studies.motion_log import Log
from wmrsim.studies.noise import NoiseMoments

#: Derivative estimators of the derivative form, and the integral form.
METHODS = ("savgol", "butterworth", "integral")
#: Friction models fitted.
FRICTIONS = ("viscous", "viscous+coulomb")


@dataclass(frozen=True)
class Equations:
    """The stacked rows of the fit: ``Y pi = y`` row by row.

    ``Y`` (rows, p), ``y`` (rows,), ``channel`` (rows,) the wrench component of each
    row, ``sample`` (rows,) the sample (or window) it belongs to; ``names`` the
    parameters of the columns; ``info`` how the derivatives were taken.
    """

    Y: np.ndarray
    y: np.ndarray
    channel: np.ndarray
    sample: np.ndarray
    names: tuple[str, ...]
    block: int
    info: dict[str, Any]
    unidentifiable: dict[str, str] = field(default_factory=dict)


def equations(log: Log, *, method: str = "savgol", friction: str = "viscous",
              smoothing: float = COULOMB_SMOOTHING, cutoff: float | None = None,
              window: int | None = None) -> Equations:
    """The rows ``Y pi = y`` of a log (see :class:`Equations`).

    ``method``: ``savgol`` or ``butterworth`` (the derivative form) or ``integral``
    (windows of ``window`` sampling intervals, default the Savitzky–Golay window of the
    chosen cut-off, at least 2). Known wheel spin inertias move ``H^T diag(J) H
    zeta_dot`` to the measured side; unknown ones are a parameter ``J`` for holonomic
    layouts and part of ``m`` and ``I_B`` for a differential drive.
    """
    if method not in METHODS:
        raise ConfigError("method", method, f"one of {', '.join(METHODS)}")
    if friction not in FRICTIONS:
        raise ConfigError("friction", friction, f"one of {', '.join(FRICTIONS)}")
    coulomb = friction == "viscous+coulomb"
    t, zeta = log.t, log.zeta
    dt, uniform = sampling_interval(t)
    notes = []
    tau = log.tau
    if not uniform:  # filters and windows need one sampling interval
        grid = np.arange(t[0], t[-1] + 0.5 * dt, dt)
        zeta = np.column_stack([np.interp(grid, t, zeta[:, j]) for j in range(3)])
        tau = np.column_stack([np.interp(grid, t, tau[:, j]) for j in range(3)])
        notes.append(f"resampled to a uniform {dt:g} s (the log's median interval) by linear "
                     "interpolation: its sampling interval varies")
        t = grid
    names = list(reg.parameter_names(coulomb))
    unknown_spin = log.layout is not None and log.spin is None
    spin_matrix = None if log.layout is None else log.layout.spin_matrix
    if method == "integral":
        probe = smoothed_derivatives(t, zeta, "savgol", cutoff)[2]
        width = window if window is not None else max(2, probe["window_samples"] - 1)
        if window is None:
            width += width % 2
        top = (len(t) - 2) - (len(t) - 2) % 2
        if isinstance(width, bool) or not isinstance(width, int) or width % 2 or width < 2 \
                or width > top:
            raise ConfigError("window", window, f"an even number of intervals from 2 to {top} "
                              "(Simpson's rule takes pairs of intervals)")
        starts = np.arange(0, len(t) - width, width)
        ends = starts + width
        velocity = reg.velocity_columns(zeta, coulomb, smoothing)
        Y = window_integrals(t, velocity, width)
        Y[:, :, :4] += reg.acceleration_columns(zeta[ends] - zeta[starts])
        y = window_integrals(t, tau, width)
        rates = zeta[ends] - zeta[starts]
        info = {"method": "integral", "window_intervals": width,
                "window_s": width * dt, "cutoff_hz": None,
                "cutoff_reason": "none: the integral form needs no derivative"}
        block = 1
    else:
        smooth, rate, info = smoothed_derivatives(t, zeta, method, cutoff)
        Y = reg.regressor(smooth, rate, coulomb, smoothing)
        y = tau
        rates = rate
        block = max(1, int(info["window_samples"]))
    if log.layout is not None and log.spin is not None:  # known: to the measured side
        h = spin_matrix
        y = y - rates @ (h.T @ np.diag(log.spin) @ h).T
    if unknown_spin and log.layout.holonomic:
        Y = np.concatenate([Y, reg.spin_column(spin_matrix, rates)[:, :, None]], axis=2)
        names.append("J")
    unidentifiable: dict[str, str] = {}
    keep = list(range(len(names)))
    if log.differential:
        for name in ("b_v", "c_v"):
            if name in names:
                unidentifiable[name] = ("a differential drive never slides sideways (v = 0) "
                                        "and its lateral force is not measured")
                keep.remove(names.index(name))
        if unknown_spin:
            unidentifiable["J"] = ("the wheels' spin inertia adds to m and I_B alone (m + 2 J "
                                   "/ r_w^2, I_B + 2 J b^2 / r_w^2): only those sums are "
                                   "identified; give the wheel inertia to separate them")
    channels = list(log.channels)
    rows = Y[:, channels][:, :, keep]
    count = rows.shape[0]
    return Equations(rows.reshape(-1, len(keep)), y[:, channels].reshape(-1),
                     np.tile(np.array(channels), count), np.repeat(np.arange(count),
                                                                   len(channels)),
                     tuple(names[k] for k in keep), block, {**info, "notes": notes},
                     unidentifiable)


#: Draws of the motion's noise whose regressors give the errors-in-variables correction.
NOISE_DRAWS = 6


def noise_moments(log: Log, eqs: Equations, noise: dict[str, Any], method: str,
                   friction: str, smoothing: float, seed: int
                  ) -> dict[int, NoiseMoments] | None:
    """The noise's share of the normal equations and of the residuals' autocovariance, per
    channel (:class:`~wmrsim.studies.noise.NoiseMoments`: ``E[dY^T dY]``, ``E[dY^T dy]``
    and their lagged sums) over :data:`NOISE_DRAWS` draws of the motion's noise model
    (white Gaussian, or uniform over a quantisation step: variance ``q^2 / 12``) added to
    the log and taken through the same filters; None for a noise-free motion."""
    poses = log.pose_window is not None
    names = ("x", "y", "psi") if poses else ("u", "v", "r")
    sigma = np.array([noise[name]["sigma"] for name in names])
    base = log.eta if poses else log.zeta
    size = np.sqrt(np.mean((base - base.mean(axis=0)) ** 2, axis=0)) + 1e-300
    if np.all(sigma <= 1e-9 * size):
        return None
    rng = np.random.default_rng(seed + 7919)
    steps = [noise[name]["quantisation_step"] for name in names]
    fixed = {"cutoff": eqs.info.get("cutoff_hz")} if method != "integral" else {
        "window": eqs.info["window_intervals"]}
    p = eqs.Y.shape[1]
    moments = {k: NoiseMoments.zeros(p, NOISE_DRAWS) for k in set(eqs.channel.tolist())}
    for d in range(NOISE_DRAWS):
        draw = np.column_stack([rng.uniform(-0.5, 0.5, len(log.t)) * q if q else
                                rng.normal(0.0, s, len(log.t))
                                for q, s in zip(steps, sigma, strict=True)])
        if poses:
            zeta = pose_rates(log.t, log.eta + draw, log.pose_window)[0]
        else:
            zeta = log.zeta + draw
        other = equations(replace(log, zeta=zeta), method=method, friction=friction,
                          smoothing=smoothing, **fixed)
        dY, dy = other.Y - eqs.Y, other.y - eqs.y
        for k, share in moments.items():
            rows = eqs.channel == k
            share.add(d, dY[rows], dy[rows])
    return moments
