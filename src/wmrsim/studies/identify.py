"""Identification of a robot's dynamic parameters from a log of its motion.

The model is linear in its parameters, ``tau = Y(zeta, zeta_dot) pi``
(:mod:`wmrsim.physics.regressor`), so the parameters are a weighted linear
least-squares fit of the logged inputs against the regressor of the logged
motion:

1. **The log** (:class:`Log`): times, body velocities (measured, or
   ``zeta = J^T eta_dot`` from the poses) and the measured body wrench — the
   wrench itself, or ``H^T tau_w`` of the wheel torques (currents times
   ``eta N k_t``). A differential drive's lateral force is not measured (it is
   the ground's reaction): only its ``F_x`` and ``M_z`` rows enter.
2. **The equations** (:func:`equations`): the derivative form (the velocities
   smoothed and differentiated by a Savitzky–Golay or a zero-phase Butterworth
   filter, the cut-off chosen from the log's spectrum and reported) or the
   integral form, which integrates both sides over windows and needs no
   acceleration (``A(zeta_dot)`` integrates exactly to ``A(Delta zeta)``).
3. **The fit** (:func:`fit`): each channel weighted by its residual's
   standard deviation (two passes), the columns scaled before the condition
   number is reported or the rank judged, so neither depends on units;
   parameters the log cannot separate are named from the null space of the
   scaled regressor. The covariance ``s^2 (Y_w^T Y_w)^-1`` gives standard errors
   and 95 % intervals (the delta method for the centre of mass and the yaw
   inertia about it), and a block bootstrap gives a second interval. Residuals that
   fail a Ljung–Box test (unmodelled dynamics, filtered noise) get a Newey–West
   covariance and bootstrap blocks as long as its bandwidth, and a warning; noise in
   the logged motion (white, or ``q^2 / 12`` of a quantised column) is taken off the
   normal equations (errors in the variables).

Structurally unidentifiable parameters are reported as such, not as numbers:
for a differential drive ``v = 0``, so ``b_v`` and ``c_v`` never act, and the
wheels' spin inertia ``J`` only adds to ``m`` and ``I_B`` (``m + 2 J / r_w^2``,
``I_B + 2 J b^2 / r_w^2``) unless it is given.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, Text
from wmrsim.physics import regressor as reg
from wmrsim.physics.differential import check_differential_layout
from wmrsim.physics.kinematics import inertial_to_body
from wmrsim.physics.robot import COULOMB_SMOOTHING, GRAVITY, Robot
from wmrsim.physics.wheels import WheelLayout, wheel_columns

#: Fewest samples of a log.
MIN_SAMPLES = 20
#: Derivative estimators of the derivative form, and the integral form.
METHODS = ("savgol", "butterworth", "integral")
#: Friction models fitted.
FRICTIONS = ("viscous", "viscous+coulomb")
#: The Savitzky–Golay polynomial order: exact for polynomials to degree 5.
SAVGOL_ORDER = 5
#: A scaled regressor whose smallest singular value is below this fraction of its largest
#: is rank-deficient: the log cannot separate the parameters of its null space.
RANK_TOLERANCE = 1e-9
#: Bootstrap resamples, and the most a run may ask for.
BOOTSTRAP = 200
MAX_BOOTSTRAP = 10_000
#: Largest magnitude of a logged value (SI units): beyond it products overflow.
MAX_LOG_VALUE = 1e9
#: Relative jitter of the sampling interval up to which a log counts as uniformly sampled.
JITTER = 1e-6


@dataclass(frozen=True, eq=False)
class Log:
    """A log as the identification reads it (SI units).

    Attributes
    ----------
    t : ndarray (n,)
        Times, s, increasing.
    zeta : ndarray (n, 3)
        Body velocities (m/s, m/s, rad/s).
    eta : ndarray (n, 3) or None
        Poses (m, m, rad), when logged.
    tau : ndarray (n, 3)
        The measured body wrench at B (N, N, N m); only ``channels`` are measured.
    channels : tuple of int
        The rows of ``tau`` that are measured (0 F_x, 1 F_y, 2 M_z).
    layout : WheelLayout or None
        The wheels that drove the log (None: the wrench itself was logged).
    wheel_torques : ndarray (n, k) or None
        The wheels' torques (N m), for the re-simulation.
    spin : ndarray (k,) or None
        The wheels' spin inertias (kg m^2) when known; None when not.
    source : str
        What the inputs were, in words.
    """

    t: np.ndarray
    zeta: np.ndarray
    eta: np.ndarray | None
    tau: np.ndarray
    channels: tuple[int, ...]
    layout: WheelLayout | None = None
    wheel_torques: np.ndarray | None = None
    spin: np.ndarray | None = None
    source: str = ""
    notes: tuple[str, ...] = ()
    #: The Savitzky–Golay window (samples) the velocities were taken from the poses with;
    #: None when the velocities were logged.
    pose_window: int | None = None

    @property
    def differential(self) -> bool:
        return self.layout is not None and not self.layout.holonomic


def _column(columns: dict[str, np.ndarray], name: str, where: str) -> np.ndarray:
    if name not in columns:
        shown = ", ".join(list(columns)[:12])
        raise ConfigError("log", Text(f"no column {name!r} (columns: {shown})"),
                          f"{where}")
    return columns[name]


def log_from_columns(columns: dict[str, np.ndarray], *, layout: WheelLayout | None = None,
                     wrench: bool = False, spin: float | np.ndarray | None = None,
                     motor: dict[str, float] | None = None) -> Log:
    """A :class:`Log` from named columns (:func:`wmrsim.io.logs.read_log_columns`).

    The inputs are the body wrench ``Fx, Fy, Mz`` (``wrench``, or when no layout is
    given), or with a ``layout`` the wheel torques ``tau_w_1 .. tau_w_n`` — or, with
    ``motor`` (``torque_constant`` N m/A, ``gear_ratio``, ``efficiency``), the motor
    currents ``current_1 .. current_n``, turned into wheel torques through the gearbox
    (:func:`~wmrsim.physics.equations.gearbox_torque`). The motion is the body velocities
    ``u, v, r`` when logged, else ``zeta = J^T eta_dot`` of the poses ``x, y, psi``
    (central differences of the unwrapped heading).
    """
    t = _column(columns, "t", "a time column t (s)")
    n = len(t)
    if n < MIN_SAMPLES:
        raise ConfigError("log", Text(f"{n} rows"), f"a log of at least {MIN_SAMPLES} samples")
    bad = ~np.isfinite(t)
    if bad.any():
        raise ConfigError("log.t", Text(f"a non-finite time at row {int(np.argmax(bad)) + 1}"),
                          "finite times (s)")
    steps = np.diff(t)
    if np.any(steps <= 0):
        row = int(np.argmax(steps <= 0)) + 2
        raise ConfigError("log.t", Text(f"time {float(t[row - 1])!r} s at row {row} after "
                                        f"{float(t[row - 2])!r} s"),
                          "increasing times (sort the log, drop repeated rows)")
    for name, values in columns.items():
        if not np.all(np.isfinite(values)):
            row = int(np.argmax(~np.isfinite(values))) + 1
            raise ConfigError(f"log.{name}", Text(f"{float(values[row - 1])!r} at row {row}"),
                              "finite numbers in every row (drop or fill the gaps)")
        if np.any(np.abs(values) > MAX_LOG_VALUE):
            row = int(np.argmax(np.abs(values) > MAX_LOG_VALUE)) + 1
            raise ConfigError(f"log.{name}", Text(f"{float(values[row - 1])!r} at row {row}"),
                              f"a robot's numbers in SI units, within {MAX_LOG_VALUE:g}")
    notes: list[str] = []
    eta = None
    pose_window = None
    if all(name in columns for name in ("x", "y", "psi")):
        eta = np.column_stack([columns["x"], columns["y"], columns["psi"]])
    if all(name in columns for name in ("u", "v", "r")):
        zeta = np.column_stack([columns["u"], columns["v"], columns["r"]])
        motion = "body velocities u, v, r"
    elif eta is not None:
        zeta, how, pose_info = _pose_rates(t, eta)
        pose_window = pose_info.get("pose_window_samples")
        motion = f"poses x, y, psi (zeta = J^T eta_dot, {how})"
        snr = pose_info.get("snr", math.inf)
        if snr < MIN_POSE_SNR:
            noise = ", ".join(f"{1e3 * s:.2g}" for s in pose_info["pose_noise"])
            raise ConfigError("log", Text(f"poses alone (x, y, psi) with noise of about "
                                          f"{noise} mm, mm, mrad: their accelerations' "
                                          f"signal-to-noise ratio is {snr:.3g}, below "
                                          f"{MIN_POSE_SNR:g}"),
                              "the body velocities u, v, r beside the poses (wheel odometry "
                              "u_odom, r_odom, an IMU's r_imu, a twist in nav_msgs/Odometry) "
                              "— poses differentiated twice give accelerations too noisy to "
                              "fit; or a longer, faster excitation, or less noisy poses")
        notes.append(f"velocities from the poses: {how} (cut-off "
                     f"{pose_info.get('pose_cutoff_hz', math.nan):.3g} Hz), accelerations' "
                     f"signal-to-noise ratio {snr:.3g}")
    else:
        raise ConfigError("log", Text(f"neither u, v, r nor x, y, psi (columns: "
                                      f"{', '.join(list(columns)[:12])})"),
                          "body velocities u, v, r or poses x, y, psi")
    torques = None
    if layout is None or wrench:
        if layout is not None:
            raise ConfigError("wrench", True, "either the body wrench (Fx, Fy, Mz) or a wheel "
                              "layout, not both")
        tau = np.column_stack([_column(columns, key, "the body wrench Fx, Fy, Mz (N, N, N m), "
                                       "or wheel torques with a layout (--layout)")
                               for key in ("Fx", "Fy", "Mz")])
        channels = (0, 1, 2)
        what = "the body wrench Fx, Fy, Mz"
    else:
        k = len(layout)
        for prefix in ("tau_w", "current"):
            extra = [name for name in columns if re.fullmatch(rf"{prefix}_(\d+)", name)
                     and int(name.rsplit("_", 1)[1]) > k]
            if extra:
                raise ConfigError("log", Text(f"column {extra[0]} beyond the {k} wheels of "
                                              f"the {layout.name} layout"),
                                  "the layout of the robot that made the log (--layout)")
        if motor is None:
            names = wheel_columns("tau_w", k)
            torques = np.column_stack([_column(columns, name, f"wheel torques "
                                               f"{', '.join(names)} (N m), one per wheel")
                                       for name in names])
            what = f"wheel torques {', '.join(names)} ({layout.name} layout)"
        else:
            from wmrsim.physics.equations import gearbox_torque

            names = wheel_columns("current", k)
            currents = np.column_stack([_column(columns, name, f"motor currents "
                                                f"{', '.join(names)} (A), one per wheel")
                                        for name in names])
            phidot = zeta @ layout.spin_matrix.T
            torques = gearbox_torque(currents, phidot, motor["torque_constant"],
                                     motor["gear_ratio"], motor["efficiency"])
            what = (f"motor currents {', '.join(names)} x eta N k_t ({layout.name} layout)")
        tau = torques @ layout.spin_matrix
        if layout.holonomic:
            channels = (0, 1, 2)
        else:
            check_differential_layout(layout)
            channels = (0, 2)
            notes.append("differential drive: its lateral force is the ground's reaction, not "
                         "an input, so only the F_x and M_z rows are fitted")
    spins = None
    if spin is not None and layout is not None:
        spins = np.broadcast_to(np.asarray(spin, dtype=float), (len(layout),)).copy()
    return Log(np.asarray(t, dtype=float), zeta, eta, tau, channels, layout, torques, spins,
               f"{what}; {motion}", tuple(notes), pose_window)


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


#: Pose-only logs: the smallest ratio of the accelerations' RMS to their noise (from the
#: poses' noise through the derivative filter) that the fit accepts.
MIN_POSE_SNR = 20.0


def _pose_rates(t: np.ndarray, eta: np.ndarray, window: int | None = None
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
    dt, uniform = _uniform(t)
    sigma = noise_level(pose)
    info: dict[str, Any] = {"pose_noise": [float(s) for s in sigma]}
    if not uniform:
        eta_dot = np.gradient(pose, t, axis=0, edge_order=2)
        return inertial_to_body(pose[:, 2], eta_dot), \
            "central differences (the sampling interval varies)", info
    cutoff, why = chosen_cutoff(t, pose)
    if window is None:
        window = 7 if cutoff >= 0.4 / dt else _savgol_window(cutoff, 1.0 / dt, len(t))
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


#: Where ``measured`` columns come from, in order of preference (docs/identification.md).
MEASURED_SOURCES = {"u": ("u_measured", "u_odom"), "v": ("v_measured", "v_odom"),
                    "r": ("r_measured", "r_imu", "r_odom"),
                    "x": ("x_measured", "x_odom"), "y": ("y_measured", "y_odom"),
                    "psi": ("psi_measured", "psi_odom"),
                    **{key: (f"{key}_measured",) for key in ("Fx", "Fy", "Mz")}}


def measured_columns(columns: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], list[str]]:
    """The log's sensor columns in the place of the true ones (a wmrsim run with a
    ``sensors:`` block writes both): ``u_measured`` or the wheel odometry's ``u_odom``,
    ``r_measured``, the IMU's ``r_imu`` or ``r_odom``, ``tau_w_k_measured``,
    ``current_k_measured``, ``Fx_measured`` ...; notes say which were used and which true
    columns had no measured one."""
    out = dict(columns)
    used, missing = [], []
    sources = dict(MEASURED_SOURCES)
    for key in columns:
        if re.fullmatch(r"(tau_w|current)_\d+", key):
            sources[key] = (f"{key}_measured",)
    for key, candidates in sources.items():
        if key not in columns:
            continue
        found = next((name for name in candidates if name in columns), None)
        if found is None:
            missing.append(key)
        else:
            out[key] = columns[found]
            used.append(f"{key} <- {found}")
    if any(re.fullmatch(r"(tau_w|current)_\d+", key) for key in columns):
        missing = [key for key in missing if key not in ("Fx", "Fy", "Mz")]  # wheels drive it
    notes = [f"measured columns: {', '.join(used)}" if used else
             "measured columns: none in this log"]
    if missing:
        notes.append(f"no measured column for {', '.join(missing)}: the true ones are used")
    return out, notes


# ---------------------------------------------------------------- the equations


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


def _uniform(t: np.ndarray) -> tuple[float, bool]:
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
    dt, _ = _uniform(t)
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


def _savgol_window(cutoff: float, fs: float, n: int) -> int:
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

    dt, _ = _uniform(t)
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
        window = _savgol_window(cutoff, fs, len(t))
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


def _window_integrals(t: np.ndarray, values: np.ndarray, window: int) -> np.ndarray:
    """Simpson's integrals of ``values`` (n, ...) over consecutive windows of ``window``
    intervals (even), sharing their end samples: (windows, ...)."""
    from scipy.integrate import simpson

    starts = np.arange(0, len(t) - window, window)
    return np.array([simpson(values[s:s + window + 1], x=t[s:s + window + 1], axis=0)
                     for s in starts])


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
    dt, uniform = _uniform(t)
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
        Y = _window_integrals(t, velocity, width)
        Y[:, :, :4] += reg.acceleration_columns(zeta[ends] - zeta[starts])
        y = _window_integrals(t, tau, width)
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


# ---------------------------------------------------------------- the fit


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
    #: Per channel: the residuals' lag-one autocorrelation, Ljung–Box statistic and p-value.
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
        noise: dict[int, tuple[np.ndarray, np.ndarray]] | None = None) -> Fit:
    """Weighted least squares on :class:`Equations`, each channel weighted by its
    first-pass residual's standard deviation; refused, naming the parameters, when the
    scaled regressor is rank-deficient.

    ``noise`` (per channel ``E[dY^T dY], E[dY^T dy]``, :func:`_noise_moments`) corrects the
    normal equations for noise in the regressor (errors in the variables, which otherwise
    attenuate the estimates): ``(Y_w^T Y_w - W^2 M) pi = Y_w^T y_w - W^2 c``. Residuals
    that are not white (:func:`whiteness_test`) give a Newey–West covariance and bootstrap
    blocks as long as its bandwidth."""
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
        gram = Yw.T @ Yw - sum(moment[0] / sigma[k] ** 2 for k, moment in noise.items())
        rhs = Yw.T @ (weights * y) - sum(moment[1] / sigma[k] ** 2 for k, moment in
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
    whiteness = {k: whiteness_test(residual[channel == k]) for k in channels}
    size = {k: float(np.sqrt(np.mean(y[channel == k] ** 2))) or 1.0 for k in channels}
    correlated = [k for k in channels if _correlated(whiteness[k], rms_of(residual, channel, k)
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


#: Lags of the Ljung–Box test of the residuals' whiteness.
WHITENESS_LAGS = 10
#: Residuals are taken as correlated (unmodelled dynamics, filtered noise) when the
#: Ljung–Box test rejects whiteness at this level and the lag-one autocorrelation passes
#: :data:`CORRELATED` ...
WHITENESS_LEVEL = 1e-3
#: ... in size.
CORRELATED = 0.1


def whiteness_test(residual: np.ndarray, lags: int = WHITENESS_LAGS) -> dict[str, float]:
    """The residuals' lag-one autocorrelation ``rho_1``, the Ljung–Box statistic
    ``Q = n (n + 2) sum_k rho_k^2 / (n - k)`` over ``lags`` lags with its chi-squared
    p-value, and Andrews' (1991) AR(1) bandwidth for a Bartlett kernel,
    ``1.1447 (4 rho^2 / ((1 - rho)^2 (1 + rho)^2) n)^(1/3)`` samples."""
    from scipy.stats import chi2

    x = np.asarray(residual, dtype=float) - float(np.mean(residual))
    n = len(x)
    spread = float(np.sum(x * x))
    lags = int(min(lags, max(n - 2, 1)))
    if spread <= 0 or n < 4:
        return {"rho_1": 0.0, "ljung_box": 0.0, "p_value": 1.0, "bandwidth": 0.0}
    rho = np.array([float(np.sum(x[k:] * x[:-k])) / spread for k in range(1, lags + 1)])
    q = float(n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1))))
    r1 = float(np.clip(rho[0], -0.999, 0.999))
    alpha = 4 * r1**2 / ((1 - r1) ** 2 * (1 + r1) ** 2)
    return {"rho_1": float(rho[0]), "ljung_box": q, "p_value": float(chi2.sf(q, lags)),
            "bandwidth": float(math.ceil(1.1447 * (alpha * n) ** (1 / 3)))}


def _correlated(test: dict[str, float], share: float) -> bool:
    """Residuals that are not white, and more than round-off (a noise-free log's residuals
    of 1e-10 are correlated but tell nothing)."""
    return test["p_value"] < WHITENESS_LEVEL and abs(test["rho_1"]) > CORRELATED \
        and share > 1e-6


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


# ---------------------------------------------------------------- the result


@dataclass(frozen=True)
class Identification:
    """Identified parameters with their uncertainty, as :func:`identify` returns them."""

    fit: Fit
    log: Log
    equations_info: dict[str, Any]
    unidentifiable: dict[str, str]
    friction: str
    smoothing: float
    robot: Robot
    estimates: dict[str, Any]
    checks: dict[str, Any]
    notes: tuple[str, ...]

    def scenario_blocks(self) -> dict[str, Any]:
        """The ``robot`` and ``friction`` blocks (and ``wheels`` for a wheel-driven log) of
        a scenario that runs the identified model."""
        robot = self.robot
        blocks: dict[str, Any] = {
            "robot": {"mass": robot.mass, "inertia": robot.inertia, "com": list(robot.com)},
            "friction": {"viscous": list(robot.viscous)},
        }
        if self.friction == "viscous+coulomb":
            blocks["friction"]["coulomb"] = list(robot.coulomb)
            blocks["friction"]["smoothing"] = robot.smoothing
        return blocks


def _derived(values: np.ndarray, names: tuple[str, ...]) -> dict[str, Any]:
    """mass, com, inertia, viscous, coulomb (and J) from a parameter vector; missing
    parameters (unidentifiable) are None."""
    get = {name: float(values[k]) for k, name in enumerate(names)}
    m, com, inertia = reg.body_of([get[key] for key in reg.INERTIAL])
    out: dict[str, Any] = {"mass": m, "com": list(com), "inertia": inertia,
                           "viscous": [get.get(key) for key in reg.VISCOUS]}
    if "c_u" in get or "c_r" in get:
        out["coulomb"] = [get.get(key) for key in reg.COULOMB]
    if "J" in get:
        out["wheel_inertia"] = get["J"]
    return out


def _gradients(values: np.ndarray, names: tuple[str, ...]) -> dict[str, list[np.ndarray | None]]:
    """The delta method's gradients of each derived quantity (component by component)."""
    index = {name: k for k, name in enumerate(names)}
    p = len(names)
    m, mx, my = (values[index[key]] for key in ("m", "m_x_bc", "m_y_bc"))

    def unit(name: str) -> np.ndarray | None:
        if name not in index:
            return None
        e = np.zeros(p)
        e[index[name]] = 1.0
        return e

    com_x, com_y = np.zeros(p), np.zeros(p)
    com_x[[index["m"], index["m_x_bc"]]] = [-mx / m**2, 1.0 / m]
    com_y[[index["m"], index["m_y_bc"]]] = [-my / m**2, 1.0 / m]
    inertia = np.zeros(p)
    inertia[[index["m"], index["m_x_bc"], index["m_y_bc"], index["I_B"]]] = [
        (mx**2 + my**2) / m**2, -2 * mx / m, -2 * my / m, 1.0]
    out = {"mass": [unit("m")], "com": [com_x, com_y], "inertia": [inertia],
           "viscous": [unit(key) for key in reg.VISCOUS]}
    if "c_u" in index or "c_r" in index:
        out["coulomb"] = [unit(key) for key in reg.COULOMB]
    if "J" in index:
        out["wheel_inertia"] = [unit("J")]
    return out


def _estimates(fit: Fit) -> dict[str, Any]:
    """Each quantity as ``{value, stderr, ci95, ci95_bootstrap}`` (lists for com, viscous,
    coulomb); an unidentifiable component is None, with the reason in ``unidentifiable``."""
    derived = _derived(fit.values, fit.names)
    gradients = _gradients(fit.values, fit.names)
    boot = None
    if fit.bootstrap is not None:
        good = fit.bootstrap[np.all(np.isfinite(fit.bootstrap), axis=1)]
        boot = [_derived(row, fit.names) for row in good]
    out: dict[str, Any] = {}
    for key, value in derived.items():
        vector = isinstance(value, list)
        components = value if vector else [value]
        entries = []
        for j, component in enumerate(components):
            grad = gradients[key][j]
            if component is None or grad is None:
                entries.append(None)
                continue
            stderr = float(np.sqrt(max(grad @ fit.covariance @ grad, 0.0)))
            entry = {"value": component, "stderr": stderr,
                     "ci95": [component - 1.96 * stderr, component + 1.96 * stderr]}
            if boot:
                draws = np.array([(row[key][j] if vector else row[key]) for row in boot])
                entry["ci95_bootstrap"] = [float(np.percentile(draws, 2.5)),
                                           float(np.percentile(draws, 97.5))]
            entries.append(entry)
        if vector:
            out[key] = {field_: [None if e is None else e[field_] for e in entries]
                        for field_ in ("value", "stderr", "ci95", "ci95_bootstrap")
                        if any(e is not None and field_ in e for e in entries)}
        else:
            out[key] = entries[0]
    return out


#: Draws of the motion's noise whose regressors give the errors-in-variables correction.
NOISE_DRAWS = 6


def motion_noise(log: Log) -> dict[str, Any]:
    """The logged motion's noise: per column (u, v, r for logged velocities, x, y, psi for
    poses) the white-noise standard deviation of its fourth differences
    (:func:`noise_level`), the step of a quantised column (:func:`quantisation_step`) and the
    noise model's standard deviation ``sqrt(s^2 + q^2 / 12)`` (SI units)."""
    poses = log.pose_window is not None
    values = np.column_stack([log.eta[:, 0], log.eta[:, 1], np.unwrap(log.eta[:, 2])]) \
        if poses else log.zeta
    names = ("x", "y", "psi") if poses else ("u", "v", "r")
    white = noise_level(values)
    out: dict[str, Any] = {"columns": "poses" if poses else "velocities"}
    for j, name in enumerate(names):
        step = quantisation_step(values[:, j])
        sigma = math.sqrt(float(white[j]) ** 2 + (step or 0.0) ** 2 / 12.0)
        out[name] = {"white": float(white[j]), "quantisation_step": step, "sigma": sigma}
    return out


def _noise_moments(log: Log, eqs: Equations, noise: dict[str, Any], method: str,
                   friction: str, smoothing: float, seed: int
                   ) -> dict[int, tuple[np.ndarray, np.ndarray]] | None:
    """The noise's share of the normal equations, per channel: ``E[dY^T dY]`` and
    ``E[dY^T dy]`` over :data:`NOISE_DRAWS` draws of the motion's noise model (white
    Gaussian, or uniform over a quantisation step: variance ``q^2 / 12``) added to the log
    and taken through the same filters; None for a noise-free motion."""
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
    moments = {k: (np.zeros((p, p)), np.zeros(p)) for k in set(eqs.channel.tolist())}
    for _ in range(NOISE_DRAWS):
        draw = np.column_stack([rng.uniform(-0.5, 0.5, len(log.t)) * q if q else
                                rng.normal(0.0, s, len(log.t))
                                for q, s in zip(steps, sigma, strict=True)])
        if poses:
            zeta = _pose_rates(log.t, log.eta + draw, log.pose_window)[0]
        else:
            zeta = log.zeta + draw
        other = equations(replace(log, zeta=zeta), method=method, friction=friction,
                          smoothing=smoothing, **fixed)
        dY, dy = other.Y - eqs.Y, other.y - eqs.y
        for k, (gram, moment) in moments.items():
            rows = eqs.channel == k
            gram += dY[rows].T @ dY[rows] / NOISE_DRAWS
            moment += dY[rows].T @ dy[rows] / NOISE_DRAWS
    return moments


def identify(log: Log, *, method: str = "savgol", friction: str = "viscous",
             smoothing: float = COULOMB_SMOOTHING, cutoff: float | None = None,
             window: int | None = None, bootstrap: int = BOOTSTRAP, seed: int = 0,
             mu: float | None = None,
             progress: Callable[[int, int], None] | None = None) -> Identification:
    """Identify the parameters of the robot that produced ``log``.

    Parameters
    ----------
    log : Log
    method : {"savgol", "butterworth", "integral"}
        How accelerations are handled: a zero-phase derivative filter, or the integral
        (momentum) form that needs none.
    friction : {"viscous", "viscous+coulomb"}
    smoothing : float
        ``eps`` of the Coulomb friction's smooth sign (m/s; rad/s for r), as the model has it.
    cutoff : float, optional
        The derivative filter's cut-off (Hz); chosen from the spectrum when not given.
    window : int, optional
        The integral form's window, in sampling intervals (even).
    bootstrap : int
        Bootstrap resamples for the second interval (0 to :data:`MAX_BOOTSTRAP`; 0: none).
    progress : callable, optional
        ``progress(done, total)`` after each batch of bootstrap resamples.
    mu : float, optional
        The ground's friction coefficient, for a differential drive's no-slip check.

    Raises
    ------
    ConfigError
        For a log that cannot identify the parameters (too short, not excited: the
        message names the parameters it cannot separate).
    """
    from wmrsim.validation import positive_number

    smoothing = positive_number("smoothing", smoothing, "m/s (rad/s for r)")
    if isinstance(bootstrap, bool) or not isinstance(bootstrap, int) or not 0 <= bootstrap \
            <= MAX_BOOTSTRAP:
        raise ConfigError("bootstrap", bootstrap, f"a whole number of resamples from 0 to "
                          f"{MAX_BOOTSTRAP} (200 give 95 % intervals to about 1 %)")
    eqs = equations(log, method=method, friction=friction, smoothing=smoothing, cutoff=cutoff,
                    window=window)
    noise = motion_noise(log)
    moments = _noise_moments(log, eqs, noise, method, friction, smoothing, seed)
    result = fit(eqs, bootstrap, seed, progress, moments)
    unidentifiable = dict(eqs.unidentifiable)
    estimates = _estimates(result)
    derived = _derived(result.values, result.names)
    notes = list(log.notes) + list(eqs.info.get("notes", []))
    if log.differential and log.spin is None:
        notes.append("mass is m + 2 J / r_w^2 and the yaw inertia includes 2 J b^2 / r_w^2 "
                     "(the wheels' spin inertia J was not given): the identified robot with "
                     "no wheel inertia moves as the real one does")
    clipped = [f"{name} = {value:.3g}" for name, value in (
        *zip(reg.VISCOUS, derived["viscous"], strict=True),
        *zip(reg.COULOMB, derived.get("coulomb", (None, None, None)), strict=True))
        if value is not None and value < 0]
    if clipped:
        notes.append(f"negative friction written as 0 in the scenario: {', '.join(clipped)}")
    robot = Robot(mass=max(derived["mass"], 1e-12), inertia=max(derived["inertia"], 1e-12),
                  com=tuple(derived["com"]),
                  viscous=tuple(max(b or 0.0, 0.0) for b in derived["viscous"]),
                  coulomb=tuple(max(c or 0.0, 0.0) for c in derived.get("coulomb",
                                                                        (0.0, 0.0, 0.0))),
                  smoothing=smoothing)
    checks = _checks(derived, estimates, log, robot, mu)
    checks["unexplained"], checks["residual_autocorrelation"] = {}, {}
    checks["residual_whiteness"] = {}
    for k in result.residual_rms:
        name = ("F_x", "F_y", "M_z")[k]
        share = float(result.residual_rms[k] / max(
            float(np.sqrt(np.mean(eqs.y[eqs.channel == k] ** 2))), 1e-300))
        test = result.whiteness[k]
        checks["unexplained"][name] = share
        checks["residual_autocorrelation"][name] = test["rho_1"]
        checks["residual_whiteness"][name] = {
            "rho_1": test["rho_1"], "ljung_box": test["ljung_box"], "lags": WHITENESS_LAGS,
            "p_value": test["p_value"], "white": not _correlated(test, share)}
    checks["covariance"] = ("Newey-West (residuals correlated), bandwidth "
                            f"{result.bandwidth} samples" if result.bandwidth
                            else "s^2 (Y_w^T Y_w)^-1 (residuals white)")
    checks["bootstrap_block"] = result.block
    checks["motion_noise"] = noise
    if result.corrected:
        notes.append("the logged motion is noisy: the estimates are corrected for errors in "
                     "the variables (noise model: white noise from fourth differences, "
                     "q^2 / 12 for a quantised column) and the intervals are Newey-West; they "
                     "are conservative (over 100 test logs each 95 % interval covered the "
                     "truth 92-100 % of the time, docs/identification.md)")
        if log.pose_window is not None:
            notes.append("the mass's interval from poses alone is too narrow: over 100 test "
                         "logs with 1 mm of pose noise its 95 % interval covered the truth "
                         "63 % of the time (the correction leaves a bias of about 0.4 %); "
                         "log the velocities for an honest one")
    checks["errors_in_variables"] = {"corrected": result.corrected,
                                     "attenuation": result.attenuation}
    return Identification(result, log, eqs.info, unidentifiable, friction, smoothing, robot,
                          estimates, checks, tuple(notes))


def _checks(derived: dict[str, Any], estimates: dict[str, Any], log: Log, robot: Robot,
            mu: float | None) -> dict[str, Any]:
    """Physical consistency (m > 0, I_cz > 0, no friction coefficient negative beyond its
    95 % interval) and, for a differential drive, the lateral force the no-slip constraint
    needs, predicted by the F_y row (:func:`~wmrsim.physics.differential.lateral_force` of
    the identified ``robot``)."""
    size = np.sqrt(np.mean(log.tau**2, axis=0)) + 1e-300  # each wrench channel's RMS

    def below_zero(key: str) -> bool:
        """A coefficient negative beyond its interval and by more than round-off (its
        force below 1e-6 of the channel's RMS is none)."""
        entry = estimates.get(key)
        if entry is None:
            return False
        scale = np.sqrt(np.mean(log.zeta**2, axis=0)) if key == "viscous" else np.ones(3)
        return any(ci is not None and ci[1] < 0 and abs(value) * scale[j] > 1e-6 * size[j]
                   for j, (value, ci) in enumerate(zip(entry["value"], entry["ci95"],
                                                       strict=True)))

    checks: dict[str, Any] = {
        "mass_positive": derived["mass"] > 0,
        "inertia_positive": derived["inertia"] > 0,
        "friction_nonnegative": not below_zero("viscous") and not below_zero("coulomb"),
    }
    if log.differential:
        from wmrsim.physics.differential import lateral_force

        rate = np.gradient(log.zeta, log.t, axis=0, edge_order=2)
        peak = float(np.max(np.abs(lateral_force(robot, log.zeta, rate, log.tau))))
        m = derived["mass"]
        checks["no_slip"] = {"peak_lateral_force": peak,
                             "needed_mu": peak / (max(m, 1e-300) * GRAVITY)}
        if mu is not None:
            checks["no_slip"]["mu"] = mu
            checks["no_slip"]["holds"] = peak <= mu * m * GRAVITY
    return checks


#: A channel whose residual RMS passes this fraction of its input's RMS is worth a warning.
MISFIT = 0.15
#: Noise in the logged motion past this share of the regressor's weakest direction is
#: worth a warning: the errors-in-variables correction is then a first-order one.
ATTENUATION = 0.2


def consistency_problems(identification: Identification) -> list[str]:
    """The physical-consistency checks that failed, and channels the model does not explain
    (residual RMS over :data:`MISFIT` of the input's), in words."""
    checks = identification.checks
    out = []
    for channel, share in checks.get("unexplained", {}).items():
        if share > MISFIT:
            out.append(f"the model leaves {100 * share:.3g} % of {channel} unexplained "
                       f"(residual lag-one autocorrelation "
                       f"{checks['residual_autocorrelation'][channel]:.2g}): noisy inputs, or "
                       "effects the model lacks (tyre forces, motor dynamics between samples, "
                       "other friction, a coarse sampling) — then the intervals understate "
                       "the error")
    coloured = {channel: test for channel, test in checks.get("residual_whiteness", {}).items()
                if not test["white"]}
    if coloured:
        which = ", ".join(f"{channel} (lag-one autocorrelation {test['rho_1']:.2g}, "
                          f"Ljung-Box p = {test['p_value']:.2g})"
                          for channel, test in coloured.items())
        hint = ("try --friction viscous+coulomb (Coulomb friction is the usual one), and "
                if identification.friction == "viscous" else "")
        out.append(f"the residuals of {which} are not white: unmodelled dynamics (dry "
                   f"friction, tyre forces, motor dynamics, delays) or filtered noise — "
                   f"{hint}treat the estimates with care: a missing effect biases them, "
                   f"which wider intervals do not cure (the covariance is Newey-West and the "
                   f"bootstrap's blocks {checks.get('bootstrap_block', 1)} samples long, to "
                   f"widen the intervals for the correlation)")
    eiv = checks.get("errors_in_variables", {})
    if eiv.get("attenuation", 0.0) > ATTENUATION:
        done = ("corrected for it" if eiv.get("corrected") else
                "too noisy to correct for it")
        out.append(f"the logged motion is noisy (its noise is {100 * eiv['attenuation']:.2g} % "
                   f"of the regressor's weakest direction; the estimates are {done}): the "
                   "95 % intervals may not hold — log velocities with less noise, a finer "
                   "encoder, or a stronger excitation")
    if not checks["mass_positive"]:
        out.append("the identified mass is not positive")
    if not checks["inertia_positive"]:
        out.append("the identified yaw inertia about the centre of mass is not positive")
    if not checks["friction_nonnegative"]:
        out.append("an identified friction coefficient is negative beyond its 95 % interval "
                   "(the model misses an effect, or the inputs are biased); the scenario "
                   "takes it as 0")
    slip = checks.get("no_slip", {})
    if slip.get("holds") is False:
        out.append(f"the no-slip assumption breaks: the motion needs a lateral force of "
                   f"{slip['peak_lateral_force']:.3g} N, mu {slip['needed_mu']:.3g} > "
                   f"{slip['mu']:g}")
    return out


def resimulate(identification: Identification) -> tuple[Any, dict[str, Any]]:
    """The identified model driven by the log's inputs from its first state: the
    trajectory at the log's times and the RMS differences of u, v, r (and of the
    position, when poses were logged); ``(None, {"failed": why})`` when the model blows up
    or cannot run (a sign of a bad identification)."""
    from wmrsim.sim.inputs import Schedule, TableWrench
    from wmrsim.sim.models import DifferentialDrive, HolonomicDrive, RigidBody, SimulationOptions

    log, robot = identification.log, identification.robot
    t = log.t
    dt, _ = _uniform(t)
    if log.layout is None:
        model = RigidBody(robot, TableWrench(t - t[0], log.tau))
    else:
        torques = Schedule.table(t - t[0], log.wheel_torques, len(log.layout), "N m")
        layout = log.layout
        if log.spin is not None:
            from wmrsim.physics.wheels import Wheel

            layout = WheelLayout(tuple(Wheel(w.position, w.beta, w.gamma, w.radius, w.kind,
                                             w.torque_limit, float(j))
                                       for w, j in zip(layout.wheels, log.spin, strict=True)),
                                 layout.name)
        model = (HolonomicDrive(robot, layout, torques) if layout.holonomic
                 else DifferentialDrive(robot, layout, torques))
    step = dt / max(1, int(math.ceil(dt / 0.01)))  # rk4 at <= 10 ms, on the log's own grid
    options = SimulationOptions(duration=float(t[-1] - t[0]), dt=step, method="rk4")
    eta0 = log.eta[0] if log.eta is not None else np.zeros(3)
    zeta0 = log.zeta[0].copy()
    if log.differential:
        zeta0[1] = 0.0
    import warnings

    from wmrsim.errors import SimulationError

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            run = model.simulate(eta0, zeta0, options)
        except SimulationError as error:  # a model that blows up under its own log's inputs
            return None, {"failed": str(error).splitlines()[0], "time": error.time}
        except ConfigError as error:
            return None, {"failed": str(error)}
    times = t - t[0]
    simulated = np.column_stack([np.interp(times, run.t, run.zeta[:, j]) for j in range(3)])
    rms = {name: float(np.sqrt(np.mean((simulated[:, j] - log.zeta[:, j]) ** 2)))
           for j, name in enumerate(("u", "v", "r"))}
    if log.eta is not None:
        position = np.column_stack([np.interp(times, run.t, run.eta[:, j]) for j in range(2)])
        rms["position"] = float(np.sqrt(np.mean(np.sum((position - log.eta[:, :2]) ** 2,
                                                        axis=1))))
    return replace(run, name="identified model"), rms


def identification_record(identification: Identification, rms: dict[str, float]
                          ) -> dict[str, Any]:
    """The ``identification.json`` record."""
    fit_ = identification.fit
    record: dict[str, Any] = {
        **identification.estimates,
        "cond_Y": fit_.condition,
        "parameters": {name: float(value) for name, value in zip(fit_.names, fit_.values,
                                                                  strict=True)},
        "unidentifiable": identification.unidentifiable,
        "friction": identification.friction,
        "smoothing": identification.smoothing,
        "inputs": identification.log.source,
        "derivatives": {key: value for key, value in identification.equations_info.items()
                        if key != "notes"},
        "residual_rms": {("F_x", "F_y", "M_z")[k]: v for k, v in fit_.residual_rms.items()},
        "channel_sigma": {("F_x", "F_y", "M_z")[k]: v for k, v in fit_.sigma.items()},
        "rows": fit_.rows,
        "checks": identification.checks,
        "resimulation_rms": rms,
        "notes": list(identification.notes),
    }
    return record
