"""Derivatives of a log's motion: the sampling interval, the derivative filters'
cut-off from the log's spectrum, Savitzky–Golay and zero-phase Butterworth derivatives,
body velocities from poses, and the window integrals of the integral form."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, Text
from wmrsim.physics.kinematics import inertial_to_body
from wmrsim.studies.noise import noise_level

#: The Savitzky–Golay polynomial order: exact for polynomials to degree 5.
SAVGOL_ORDER = 5
#: Relative jitter of the sampling interval up to which a log counts as uniformly sampled.
JITTER = 1e-6


def sampling_interval(t: np.ndarray) -> tuple[float, bool]:
    steps = np.diff(t)
    dt = float(np.median(steps))
    return dt, bool(np.max(np.abs(steps - dt)) <= JITTER * dt)


def chosen_cutoff(t: np.ndarray, zeta: np.ndarray) -> tuple[float, str]:
    """The low-pass cut-off (Hz) of the derivative filters, and why, from the log's spectrum.

    The velocities' power spectrum (linear trend removed) holds the motion at low
    frequencies and white measurement noise as a floor. The cut-off is three times
    the frequency below which 99.9 % of the power above the floor lies; a log
    without a floor (noise-free) gets the Nyquist frequency's 0.4 (the shortest
    filter).
    """
    dt, _ = sampling_interval(t)
    fs = 1.0 / dt
    n = len(t)
    x = np.arange(n)
    detrended = zeta - np.polynomial.polynomial.polyval(
        x, np.polynomial.polynomial.polyfit(x, zeta, 1)).T
    spectrum = np.abs(np.fft.rfft(detrended * np.hanning(n)[:, None], axis=0)) ** 2
    power = spectrum / np.maximum(spectrum.sum(axis=0), 1e-300)
    freqs = np.fft.rfftfreq(n, dt)
    top = freqs >= 0.6 * freqs[-1]
    floor = np.median(power[top], axis=0) if np.any(top) else np.zeros(power.shape[1])
    cutoffs = []
    floorless = False
    for j in range(power.shape[1]):
        if power[:, j].sum() == 0.0:
            continue
        above = np.maximum(power[:, j] - floor[j], 0.0)
        if floor[j] * len(freqs) < 1e-8:  # no noise floor worth the name
            cutoffs.append(0.4 * fs)
            floorless = True
            continue
        cumulative = np.cumsum(above) / max(above.sum(), 1e-300)
        cutoffs.append(3.0 * float(freqs[np.searchsorted(cumulative, 0.999)]))
    if not cutoffs:
        return 0.4 * fs, "the log does not move: the shortest filter"
    cutoff = float(np.clip(min(cutoffs) if all(c >= 0.4 * fs for c in cutoffs)
                           else max(c for c in cutoffs if c < 0.4 * fs), 4.0 * fs / n,
                           0.4 * fs))
    if cutoff < 0.4 * fs:
        why = "three times the band holding 99.9 % of the power above the noise floor"
    elif floorless:
        why = "no noise floor in the spectrum (a noise-free log): the shortest filter"
    else:  # a floor, but power above it up to 0.4 fs: the noise is not white, or the log coarse
        why = ("the power above the noise floor reaches 0.4 of the sampling rate (noise that "
               "is not white, or motion too fast for the rate): the shortest filter")
    return cutoff, why


def savgol_window(cutoff: float, fs: float, n: int) -> int:
    """The Savitzky–Golay window (samples, odd) of a -3 dB cut-off (Schafer 2011:
    ``f_c / f_Nyquist = (N + 1) / (3.2 M - 4.6)`` for half-width M and order N)."""
    half = ((SAVGOL_ORDER + 1) / min(cutoff / (0.5 * fs), 1.0) + 4.6) / 3.2
    window = 2 * max(int(round(half)), (SAVGOL_ORDER + 2) // 2) + 1
    return int(min(window, n - (1 - n % 2)))


def smoothed_derivatives(t: np.ndarray, zeta: np.ndarray, method: str,
                         cutoff: float | None) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """``(zeta, zeta_dot)`` smoothed and differentiated by zero-phase filters, and what
    was done (method, cut-off in Hz and why, window in samples)."""
    from scipy import signal

    dt, _ = sampling_interval(t)
    fs = 1.0 / dt
    why = "given"
    if cutoff is None:
        cutoff, why = chosen_cutoff(t, zeta)
    elif not 0 < cutoff < 0.5 * fs:
        raise ConfigError("cutoff", cutoff, f"a cut-off between 0 and the Nyquist frequency "
                          f"{0.5 * fs:g} Hz of this log")
    info: dict[str, Any] = {"method": method, "cutoff_hz": cutoff, "cutoff_reason": why,
                            "sample_rate_hz": fs}
    if method == "savgol":
        window = savgol_window(cutoff, fs, len(t))
        if window <= SAVGOL_ORDER:
            raise ConfigError("log", Text(f"{len(t)} samples"), "a longer log for the "
                              f"Savitzky-Golay filter (order {SAVGOL_ORDER})")
        smooth = signal.savgol_filter(zeta, window, SAVGOL_ORDER, axis=0, mode="interp")
        rate = signal.savgol_filter(zeta, window, SAVGOL_ORDER, deriv=1, delta=dt, axis=0,
                                    mode="interp")
        info.update(window_samples=window, order=SAVGOL_ORDER)
        return smooth, rate, info
    b, a = signal.butter(4, cutoff, fs=fs)
    pad = min(3 * max(len(a), len(b)) * 10, len(t) - 1)
    smooth = signal.filtfilt(b, a, zeta, axis=0, padlen=pad)
    rate = np.gradient(smooth, t, axis=0, edge_order=2)
    info.update(order=4, window_samples=int(math.ceil(fs / cutoff)))
    return smooth, rate, info


#: Pose-only logs: the smallest ratio of the accelerations' RMS to their noise (from the
#: poses' noise through the derivative filter) that the fit accepts.
MIN_POSE_SNR = 20.0


def pose_rates(t: np.ndarray, eta: np.ndarray, window: int | None = None
                ) -> tuple[np.ndarray, str, dict[str, Any]]:
    """``zeta = J^T(psi) eta_dot`` of logged poses (the heading unwrapped), and what was done.

    On a uniform log ``eta_dot`` is a Savitzky–Golay derivative (order 5) whose window comes
    from the poses' spectrum (:func:`chosen_cutoff`: three times the band above their noise
    floor; ``window`` when given) — 7 samples for noise-free poses; on a log whose sampling
    interval varies, second-order central differences.
    The poses' noise (:func:`noise_level`) through that filter's second derivative, against
    the accelerations' RMS, is the log's signal-to-noise ratio (``info["snr"]``).
    """
    from scipy.signal import savgol_coeffs, savgol_filter

    pose = np.column_stack([eta[:, 0], eta[:, 1], np.unwrap(eta[:, 2])])
    dt, uniform = sampling_interval(t)
    sigma = noise_level(pose)
    info: dict[str, Any] = {"pose_noise": [float(s) for s in sigma]}
    if not uniform:
        eta_dot = np.gradient(pose, t, axis=0, edge_order=2)
        return inertial_to_body(pose[:, 2], eta_dot), \
            "central differences (the sampling interval varies)", info
    cutoff, why = chosen_cutoff(t, pose)
    if window is None:
        window = 7 if cutoff >= 0.4 / dt else savgol_window(cutoff, 1.0 / dt, len(t))
        window = max(7, min(window, len(t) - (1 - len(t) % 2)))
    eta_dot = savgol_filter(pose, window, SAVGOL_ORDER, deriv=1, delta=dt, axis=0,
                            mode="interp")
    accel = savgol_filter(pose, window, SAVGOL_ORDER, deriv=2, delta=dt, axis=0,
                          mode="interp")
    gain = float(np.linalg.norm(savgol_coeffs(window, SAVGOL_ORDER, deriv=2, delta=dt)))
    heading = np.array([1.0, 1.0, 0.0])  # x and y (m): the position's acceleration
    size = float(np.sqrt(np.mean(np.sum((accel[:, :2] - accel[:, :2].mean(axis=0)) ** 2,
                                        axis=1))))
    noise = float(np.sqrt(np.sum((heading * sigma) ** 2))) * gain
    turn = float(np.std(accel[:, 2]))
    snr = min(size / max(noise, 1e-300), turn / max(sigma[2] * gain, 1e-300))
    info.update(pose_cutoff_hz=cutoff, pose_cutoff_reason=why, pose_window_samples=window,
                snr=snr)
    how = f"a {window}-sample Savitzky-Golay derivative"
    return inertial_to_body(pose[:, 2], eta_dot), how, info


def window_integrals(t: np.ndarray, values: np.ndarray, window: int) -> np.ndarray:
    """Simpson's integrals of ``values`` (n, ...) over consecutive windows of ``window``
    intervals (even), sharing their end samples: (windows, ...)."""
    from scipy.integrate import simpson

    starts = np.arange(0, len(t) - window, window)
    return np.array([simpson(values[s:s + window + 1], x=t[s:s + window + 1], axis=0)
                     for s in starts])
