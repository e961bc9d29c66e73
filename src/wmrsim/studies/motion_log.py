"""A log as the identification reads it (:class:`Log`): times, body velocities (measured,
or ``zeta = J^T eta_dot`` from the poses) and the measured body wrench (the wrench itself,
or ``H^T tau_w`` of the wheel torques or motor currents); the sensor columns in the place of
the true ones; and the noise model of the logged motion."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, Text
from wmrsim.physics.differential import check_differential_layout
from wmrsim.physics.wheels import WheelLayout, wheel_columns
from wmrsim.studies.derivatives import MIN_POSE_SNR, pose_rates
from wmrsim.studies.noise import noise_level, quantisation_step

#: Fewest samples of a log.
MIN_SAMPLES = 20
#: Largest magnitude of a logged value (SI units): beyond it products overflow.
MAX_LOG_VALUE = 1e9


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
        zeta, how, pose_info = pose_rates(t, eta)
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
    if not used:
        raise ConfigError("--measured", Text("a log without sensor columns"), "a log with "
                          "u_measured, u_odom, r_imu, tau_w_k_measured, ... (a run of a "
                          "scenario with a sensors: block), or leave --measured out")
    notes = [f"measured columns: {', '.join(used)}"]
    if missing:
        notes.append(f"no measured column for {', '.join(missing)}: the true ones are used")
    return out, notes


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
