"""The noise in a log's columns and in a fit's residuals: the white-noise level of a column
(its fourth differences), the step of a quantised one, and the Ljung–Box test of whether a
fit's residuals are white."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def noise_level(x: np.ndarray) -> np.ndarray:
    """Each column's white-noise standard deviation (its units), from its fourth differences.

    A smooth signal sampled well above its band has fourth differences near zero, and those
    of white noise of variance ``s^2`` have variance ``70 s^2`` (``C(8, 4)``); the median
    absolute deviation (times 1.4826) keeps steps and outliers from inflating it.
    """
    x = np.asarray(x, dtype=float).reshape(len(x), -1)
    if len(x) < 8:
        return np.zeros(x.shape[1])
    d4 = np.diff(x, 4, axis=0)
    mad = np.median(np.abs(d4 - np.median(d4, axis=0)), axis=0)
    return 1.4826 * mad / math.sqrt(70.0)


def quantisation_step(x: np.ndarray) -> float | None:
    """The step ``q`` of a column whose values lie on a lattice ``x0 + k q`` (an encoder's
    counts, a rate of differenced counts), or None; a quantised column carries noise of
    variance ``q^2 / 12`` (uniform over one step)."""
    x = np.asarray(x, dtype=float)
    steps = np.abs(np.diff(x))
    scale = float(np.max(np.abs(x))) if len(x) else 0.0
    steps = steps[steps > 1e-9 * max(scale, 1e-300)]
    if len(steps) < 10:
        return None
    q = float(np.min(steps))
    multiples = steps / q
    if np.max(multiples) > 1e4 or np.max(np.abs(multiples - np.round(multiples))) > 1e-4:
        return None  # a continuous column: its steps are no whole multiples of the least
    return q


#: Lags of the Ljung–Box test of the residuals' whiteness.
WHITENESS_LAGS = 10
#: Residuals are taken as correlated (unmodelled dynamics, filtered noise) when the
#: Ljung–Box test rejects whiteness at this level and the lag-one autocorrelation passes
#: :data:`CORRELATED` ...
WHITENESS_LEVEL = 1e-3
#: ... in size.
CORRELATED = 0.1
#: The realised variance of heavily filtered noise scatters about its expectation by tens of
#: percent (a log holds few filter windows): residuals may be filtered noise of up to this
#: multiple of the noise's expected lag-one autocovariance.
NOISE_SCATTER = 3.0
#: ... and of a Ljung–Box statistic up to this multiple of the noise draws' largest: the
#: noise's error in the estimates leaves the residuals a slow share, ``Y (pi_hat - pi)``,
#: that draws taken at the estimates lack (up to 1.3 times over 16 logs with 1 cm/s of
#: velocity noise; unmodelled Coulomb friction in a noise-free log, 13 times).
NOISE_MARGIN = 1.5


def whiteness_test(residual: np.ndarray, lags: int = WHITENESS_LAGS,
                   noise: np.ndarray | None = None) -> dict[str, float]:
    """The residuals' lag-one autocorrelation ``rho_1``, the Ljung–Box statistic
    ``Q = n (n + 2) sum_k rho_k^2 / (n - k)`` over ``lags`` lags with its chi-squared
    p-value, and Andrews' (1991) AR(1) bandwidth for a Bartlett kernel,
    ``1.1447 (4 rho^2 / ((1 - rho)^2 (1 + rho)^2) n)^(1/3)`` samples.

    ``noise`` (draws, lags + 1), when given, holds the autocovariances ``gamma_0 ..
    gamma_L`` (sums over the rows, the residuals' units squared) that draws of the motion's
    measurement noise, through the same filters, give these residuals
    (:meth:`NoiseMoments.residual_autocovariance`). Then the filtered noise's own
    Ljung–Box statistic, the largest of the draws', is ``noise_ljung_box``; of the draws'
    mean autocovariance, ``noise_rho_1 = gamma_1 / gamma_0`` is its lag-one autocorrelation
    and ``noise_share = gamma_0 / R_0`` its share of the residuals' variance
    ``R_0 = sum_t x_t^2`` (:func:`coloured_by_noise` compares them).
    """
    x = np.asarray(residual, dtype=float) - float(np.mean(residual))
    n = len(x)
    spread = float(np.sum(x * x))
    lags = int(min(lags, max(n - 2, 1)))
    if spread <= 0 or n < 4:
        out = {"rho_1": 0.0, "ljung_box": 0.0, "p_value": 1.0, "bandwidth": 0.0}
        if noise is not None:
            out.update(noise_rho_1=0.0, noise_share=0.0, noise_ljung_box=0.0)
        return out
    autocovariance = np.array([float(np.sum(x[k:] * x[:-k])) for k in range(1, lags + 1)])
    rho = autocovariance / spread
    q, p_value = _ljung_box(rho, n)
    r1 = float(np.clip(rho[0], -0.999, 0.999))
    alpha = 4 * r1**2 / ((1 - r1) ** 2 * (1 + r1) ** 2)
    out = {"rho_1": float(rho[0]), "ljung_box": q, "p_value": p_value,
           "bandwidth": float(math.ceil(1.1447 * (alpha * n) ** (1 / 3)))}
    if noise is not None:
        draws = np.asarray(noise, dtype=float)[:, :lags + 1]
        own = [_ljung_box(gamma[1:] / gamma[0], n)[0] for gamma in draws if gamma[0] > 0]
        gamma = draws.mean(axis=0)
        out.update(noise_rho_1=float(gamma[1] / gamma[0]) if gamma[0] > 0 else 0.0,
                   noise_share=max(float(gamma[0]) / spread, 0.0),
                   noise_ljung_box=max(own, default=0.0))
    return out


def _ljung_box(rho: np.ndarray, n: int) -> tuple[float, float]:
    """``Q = n (n + 2) sum_k rho_k^2 / (n - k)`` of autocorrelations ``rho_1 .. rho_L`` of
    ``n`` samples, and its chi-squared p-value (``L`` degrees of freedom)."""
    from scipy.stats import chi2

    lags = len(rho)
    q = float(n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1))))
    return q, float(chi2.sf(q, lags))


def not_white(test: dict[str, float], share: float) -> bool:
    """Residuals that are not white, and more than round-off (a noise-free log's residuals
    of 1e-10 are correlated but tell nothing)."""
    return test["p_value"] < WHITENESS_LEVEL and abs(test["rho_1"]) > CORRELATED \
        and share > 1e-6


def coloured_by_noise(test: dict[str, float], share: float) -> bool:
    """Residuals that are not white (:func:`not_white`) but no more correlated than the
    filtered measurement noise makes them (:func:`whiteness_test` with ``noise``): their
    Ljung–Box statistic at most :data:`NOISE_MARGIN` times the noise draws' largest, and
    their lag-one
    autocovariance ``R_1`` of the sign of the noise's ``gamma_1`` and at most
    :data:`NOISE_SCATTER` times its size — the
    filters colour the noise, and no unmodelled effect shows."""
    if "noise_ljung_box" not in test:
        return False
    noise_lag = test["noise_share"] * test["noise_rho_1"]  # gamma_1 / R_0
    lag_one = test["rho_1"] * noise_lag > 0 and abs(test["rho_1"]) <= NOISE_SCATTER * abs(
        noise_lag)
    return not_white(test, share) and lag_one \
        and test["ljung_box"] <= NOISE_MARGIN * test["noise_ljung_box"]


@dataclass
class NoiseMoments:
    """One channel's share of draws of the motion's noise.

    With ``dY`` (rows, p) and ``dy`` (rows,) what a draw of the noise, taken through the
    filters, changes in the channel's rows: their means over the draws ``gram = E[dY^T dY]``
    and ``moment = E[dY^T dy]`` (the share of the normal equations, errors in the
    variables), and per draw, for lags ``l = 0 .. L`` of the rows less their means,
    ``lag_gram[d, l] = sum_t dY_t^T dY_(t+l)`` (draws, L + 1, p, p), ``lag_ahead[d, l] =
    sum_t dY_t dy_(t+l)``, ``lag_behind[d, l] = sum_t dY_(t+l) dy_t`` (draws, L + 1, p) and
    ``lag_input[d, l] = sum_t dy_t dy_(t+l)`` (draws, L + 1): the autocovariance of the
    residual ``dy - dY pi`` each draw gives a fit ``pi``.
    """

    gram: np.ndarray
    moment: np.ndarray
    lag_gram: np.ndarray
    lag_ahead: np.ndarray
    lag_behind: np.ndarray
    lag_input: np.ndarray

    @classmethod
    def zeros(cls, p: int, draws: int, lags: int = WHITENESS_LAGS) -> NoiseMoments:
        return cls(np.zeros((p, p)), np.zeros(p), np.zeros((draws, lags + 1, p, p)),
                   np.zeros((draws, lags + 1, p)), np.zeros((draws, lags + 1, p)),
                   np.zeros((draws, lags + 1)))

    def add(self, draw: int, dY: np.ndarray, dy: np.ndarray) -> None:
        """Take in draw number ``draw``'s ``dY`` (rows, p) and ``dy`` (rows,)."""
        draws, lags = self.lag_input.shape
        self.gram += dY.T @ dY / draws
        self.moment += dY.T @ dy / draws
        dY, dy = dY - dY.mean(axis=0), dy - dy.mean()
        n = len(dy)
        for lag in range(min(lags, n)):
            self.lag_gram[draw, lag] = dY[:n - lag].T @ dY[lag:]
            self.lag_ahead[draw, lag] = dY[:n - lag].T @ dy[lag:]
            self.lag_behind[draw, lag] = dY[lag:].T @ dy[:n - lag]
            self.lag_input[draw, lag] = float(dy[:n - lag] @ dy[lag:])

    def residual_autocovariance(self, values: np.ndarray) -> np.ndarray:
        """``gamma[d, l] = sum_t e_t e_(t+l)`` (draws, L + 1) of the residual ``e = dy - dY
        pi`` each draw gives the fit ``values`` (pi): ``v^T G_l v - v . a_l - v . b_l +
        d_l``."""
        v = np.asarray(values, dtype=float)
        return np.einsum("i,dlij,j->dl", v, self.lag_gram, v) - self.lag_ahead @ v \
            - self.lag_behind @ v + self.lag_input
