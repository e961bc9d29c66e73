"""The weighted least-squares fit of :class:`~wmrsim.studies.fit_rows.Equations`: channel
weights from the residuals (two passes), the rank judged on the scaled regressor, the
errors-in-variables correction, the covariance (``s^2 (Y_w^T Y_w)^-1``, or Newey–West for
residuals that are not white) and a block bootstrap."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from wmrsim.errors import ConfigError, Text
from wmrsim.studies.fit_rows import Equations
from wmrsim.studies.noise import NoiseMoments, not_white, whiteness_test

#: A scaled regressor whose smallest singular value is below this fraction of its largest
#: is rank-deficient: the log cannot separate the parameters of its null space.
RANK_TOLERANCE = 1e-9
#: Bootstrap resamples, and the most a run may ask for.
BOOTSTRAP = 200
MAX_BOOTSTRAP = 10_000


@dataclass(frozen=True)
class Fit:
    """The weighted least-squares solution: parameters, covariance, and diagnostics."""

    names: tuple[str, ...]
    values: np.ndarray
    covariance: np.ndarray
    sigma: dict[int, float]
    condition: float
    residual_rms: dict[int, float]
    rows: int
    bootstrap: np.ndarray | None = None
    #: Per channel: the residuals' lag-one autocorrelation, Ljung–Box statistic and p-value
    #: (with a noisy motion also those of the correlation beyond the filtered noise's,
    #: :func:`~wmrsim.studies.noise.whiteness_test`).
    whiteness: dict[int, dict[str, float]] = field(default_factory=dict)
    #: The Newey–West bandwidth (samples) of the covariance; 0: the residuals are white.
    bandwidth: int = 0
    #: The bootstrap's block length (samples).
    block: int = 1
    #: Whether the normal equations were corrected for the motion's noise.
    corrected: bool = False
    #: The motion's noise's largest share of the scaled normal equations' smallest
    #: direction (0: noise-free; near 1: the regressor is mostly noise).
    attenuation: float = 0.0


def _scaled_svd(Yw: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    scale = np.linalg.norm(Yw, axis=0)
    scale[scale == 0] = 1.0
    u, s, vt = np.linalg.svd(Yw / scale, full_matrices=False)
    return u, s, vt, scale


def _null_space_message(names: tuple[str, ...], vt: np.ndarray, small: np.ndarray) -> str:
    groups = []
    for row in vt[small]:
        involved = [names[k] for k in np.argsort(-np.abs(row)) if abs(row[k]) > 0.2]
        groups.append(" and ".join(involved))
    return "; ".join(groups)


def scaled_condition(eqs: Equations) -> float:
    """The condition number of the regressor with each channel weighted by its RMS and each
    column scaled to unit norm (independent of units); infinite with a zero column."""
    Y, y, channel = eqs.Y, eqs.y, eqs.channel
    if any(not np.any(Y[:, k]) for k in range(Y.shape[1])):
        return math.inf
    weights = np.ones(len(y))
    for k in set(channel.tolist()):
        rows = channel == k
        weights[rows] = 1.0 / (float(np.sqrt(np.mean(y[rows] ** 2))) or 1.0)
    _, s, _, _ = _scaled_svd(Y * weights[:, None])
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def fit(eqs: Equations, bootstrap: int = BOOTSTRAP, seed: int = 0,
        progress: Callable[[int, int], None] | None = None,
        noise: dict[int, NoiseMoments] | None = None) -> Fit:
    """Weighted least squares on :class:`Equations`, each channel weighted by its
    first-pass residual's standard deviation; refused, naming the parameters, when the
    scaled regressor is rank-deficient.

    ``noise`` (per channel ``M = E[dY^T dY], c = E[dY^T dy]`` and their lagged sums,
    :class:`~wmrsim.studies.noise.NoiseMoments` of
    :func:`~wmrsim.studies.fit_rows.noise_moments`) corrects the normal equations for noise
    in the regressor (errors in the variables, which otherwise attenuate the estimates):
    ``(Y_w^T Y_w - W^2 M) pi = Y_w^T y_w - W^2 c``; each channel's whiteness test also
    measures the residuals' correlation beyond what that noise gives them. Residuals
    that are not white (:func:`~wmrsim.studies.noise.whiteness_test`) give a Newey–West
    covariance and bootstrap blocks as long as its bandwidth."""
    Y, y, channel = eqs.Y, eqs.y, eqs.channel
    names = eqs.names
    if len(y) < 2 * Y.shape[1]:
        raise ConfigError("log", Text(f"{len(y)} equations for {Y.shape[1]} parameters"),
                          "a longer log (or, with the integral form, a smaller --window): at "
                          "least twice as many equations as parameters")
    if not (np.all(np.isfinite(Y)) and np.all(np.isfinite(y))):
        raise ConfigError("log", Text("values whose products overflow"), "a log of a "
                          "robot's numbers (SI units, well below 1e100)")
    zero = [names[k] for k in range(Y.shape[1]) if not np.any(Y[:, k])]
    if zero:
        raise ConfigError("log", Text(f"no excitation of {', '.join(zero)}: their regressor "
                                      "columns are zero"),
                          "a log whose motion excites every parameter (turning, speeding up "
                          "and slowing down, on every axis the model fits); or fewer "
                          "parameters")
    channels = sorted(set(channel.tolist()))
    # a channel's first-pass weight: its input's RMS, floored at 1e-3 of the largest so that
    # an input of round-off (no sideways push at all) does not outweigh the others by 1e15
    rms = {k: float(np.sqrt(np.mean(y[channel == k] ** 2))) for k in channels}
    top = max(rms.values()) or 1.0
    scale = {k: max(value, 1e-3 * top) for k, value in rms.items()}
    weights = np.array([1.0 / scale[k] for k in channel])
    values = _solve(Y, y, weights, names)
    residual = y - Y @ values
    p = Y.shape[1]
    sigma = {}
    for k in channels:
        rows = channel == k
        dof = max(int(rows.sum()) - p * int(rows.sum()) / len(y), 1.0)
        sigma[k] = max(float(np.sqrt(np.sum(residual[rows] ** 2) / dof)), 1e-13 * scale[k],
                       1e-300)
    weights = np.array([1.0 / sigma[k] for k in channel])
    values = _solve(Y, y, weights, names)
    Yw = Y * weights[:, None]
    residual = y - Y @ values
    _, s, vt, col = _scaled_svd(Yw)
    inverse = (vt.T / s**2) @ vt
    corrected: tuple[np.ndarray, np.ndarray] | None = None
    attenuation = 0.0
    if noise:
        gram = Yw.T @ Yw - sum(share.gram / sigma[k] ** 2 for k, share in noise.items())
        rhs = Yw.T @ (weights * y) - sum(share.moment / sigma[k] ** 2 for k, share in
                                         noise.items())
        scaled = gram / np.outer(col, col)
        low = float(np.min(np.linalg.eigvalsh(scaled)))
        attenuation = float(np.clip(1.0 - low / float(s[-1]) ** 2, 0.0, 1.0))
        if low > 0.1 * float(s[-1]) ** 2:  # the noise a small share of every direction
            inverse = np.linalg.inv(scaled)
            values = inverse @ (rhs / col) / col
            residual = y - Y @ values
            corrected = (Yw.T @ Yw - gram, Yw.T @ (weights * y) - rhs)
    dof = max(len(y) - p, 1)
    s2 = float(np.sum((weights * residual) ** 2) / dof)
    covariance = s2 * inverse / np.outer(col, col)
    whiteness = {k: whiteness_test(residual[channel == k], noise=None if k not in (noise or {})
                                   else noise[k].residual_autocovariance(values))
                 for k in channels}
    size = {k: float(np.sqrt(np.mean(y[channel == k] ** 2))) or 1.0 for k in channels}
    correlated = [k for k in channels if not_white(whiteness[k], rms_of(residual, channel, k)
                                                     / size[k])]
    bandwidth = 0
    if correlated:  # Newey–West: the scores' autocovariances, Bartlett-weighted
        count = int(eqs.sample.max()) + 1
        bandwidth = min(max(int(whiteness[k]["bandwidth"]) for k in correlated),
                        max(count // 4, 1))
        scores = np.zeros((count, p))
        np.add.at(scores, eqs.sample, Yw * (weights * residual)[:, None])
        scores /= col
        # the corrected normal equations leave the scores a mean (the noise's share): the
        # corrected score of each sample is its score less that mean
        scores -= scores.mean(axis=0)
        meat = _newey_west(scores, bandwidth)
        hac = inverse @ meat @ inverse / np.outer(col, col) * (len(y) / dof)
        covariance = hac
    rms = {k: rms_of(residual, channel, k) for k in channels}
    samples = None
    block = max(int(eqs.block), bandwidth, 1)
    if bootstrap:
        samples = _bootstrap(Y, y, weights, eqs.sample, block, bootstrap, seed, progress,
                             corrected)
    return Fit(names, values, covariance, sigma, float(s[0] / s[-1]), rms, len(y), samples,
               whiteness, bandwidth, block, corrected is not None, attenuation)


def rms_of(residual: np.ndarray, channel: np.ndarray, k: int) -> float:
    return float(np.sqrt(np.mean(residual[channel == k] ** 2)))


def _newey_west(scores: np.ndarray, bandwidth: int) -> np.ndarray:
    """``sum_l w_l (G_l + G_l^T)`` of the scores' (n, p) autocovariances ``G_l``, Bartlett
    weights ``w_l = 1 - l / (L + 1)`` (``w_0 = 1/2``): positive semi-definite."""
    meat = scores.T @ scores
    for lag in range(1, bandwidth + 1):
        gamma = scores[lag:].T @ scores[:-lag]
        meat += (1.0 - lag / (bandwidth + 1.0)) * (gamma + gamma.T)
    return meat


def _solve(Y: np.ndarray, y: np.ndarray, weights: np.ndarray, names: tuple[str, ...]
           ) -> np.ndarray:
    Yw = Y * weights[:, None]
    u, s, vt, scale = _scaled_svd(Yw)
    small = s < RANK_TOLERANCE * s[0]
    if np.any(small) or not np.all(np.isfinite(s)):
        raise ConfigError("log", Text(f"a motion that cannot separate "
                                      f"{_null_space_message(names, vt, small)} (the scaled "
                                      f"regressor's condition number is "
                                      f"{s[0] / max(s[-1], 1e-300):.3g})"),
                          "a log whose motion excites those parameters apart (vary the "
                          "speed and the turn rate independently), or fewer parameters")
    return (vt.T @ ((u.T @ (y * weights)) / s)) / scale


def _bootstrap(Y: np.ndarray, y: np.ndarray, weights: np.ndarray, sample: np.ndarray,
               block: int, count: int, seed: int,
               progress: Callable[[int, int], None] | None = None,
               correction: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Block bootstrap: the samples cut into consecutive blocks of ``block`` (rows that share
    a filter window, or residuals correlated over ``block`` samples), blocks resampled with
    replacement, the normal equations solved again (count, p).

    The normal equations are summed per block first, so memory grows with the number of
    blocks, not of rows; a batch of resamples is one product of their block counts with
    the blocks' sums. ``progress(done, count)`` is called after each batch.
    ``correction`` (the noise's share of ``Y_w^T Y_w`` and ``Y_w^T y_w``) is taken off each
    resample's normal equations, as off the fit's.
    """
    Yw, yw = Y * weights[:, None], y * weights
    p = Y.shape[1]
    n = int(sample.max()) + 1
    block = int(min(max(block, 1), max(n // 4, 1)))
    which = sample // block
    blocks = int(which.max()) + 1
    gram = np.zeros((blocks, p, p))
    moment = np.zeros((blocks, p))
    for start in range(0, len(y), 200_000):  # in slices: no (rows, p, p) array
        part = slice(start, start + 200_000)
        np.add.at(gram, which[part], Yw[part, :, None] * Yw[part, None, :])
        np.add.at(moment, which[part], Yw[part] * yw[part, None])
    rng = np.random.default_rng(seed)
    scale = np.sqrt(np.maximum(np.einsum("ii->i", gram.sum(axis=0)), 1e-300))
    gram = (gram / np.outer(scale, scale)).reshape(blocks, p * p)
    moment = moment / scale
    if correction is None:
        correction = (np.zeros((p, p)), np.zeros(p))
    minus_gram = (correction[0] / np.outer(scale, scale)).reshape(p * p)
    minus_moment = correction[1] / scale
    out = np.empty((count, p))
    batch = int(max(1, min(256, 2_000_000 // max(blocks, 1))))
    done = 0
    while done < count:
        size = min(batch, count - done)
        counts = np.zeros((size, blocks))
        picks = rng.integers(0, blocks, (size, blocks))
        np.add.at(counts, (np.repeat(np.arange(size), blocks), picks.ravel()), 1.0)
        g = (counts @ gram - minus_gram).reshape(size, p, p)
        m = counts @ moment - minus_moment
        try:
            out[done:done + size] = np.linalg.solve(g, m[:, :, None])[:, :, 0] / scale
        except np.linalg.LinAlgError:  # one singular resample: solve them one by one
            for b in range(size):
                try:
                    out[done + b] = np.linalg.solve(g[b], m[b]) / scale
                except np.linalg.LinAlgError:
                    out[done + b] = np.nan
        done += size
        if progress is not None:
            progress(done, count)
    return out
