"""Excitation design: inputs that make a log identify the robot well.

The identification is a least-squares fit of ``tau = Y pi``
(:mod:`wmrsim.studies.identify`); its variance is ``s^2 (Y^T Y)^-1``, so a
motion whose scaled regressor is well conditioned identifies every parameter
about equally well. :func:`design_excitation` searches periodic inputs — a
Fourier series per channel (wheel torque, or wrench component),

    tau_k(t) = s_k sum_h [a_kh sin(w_h t) + b_kh (cos(w_h t) - 1)],   w_h = 2 pi h f_0,

zero at ``t = 0`` so the robot starts from rest smoothly, each channel scaled
so that its peak is the channel's limit — for the one that minimises the
condition number of the scaled regressor of the motion a nominal robot makes
under it (simulated, noise-free), with a penalty where the wheels' spin rates
(or the speed, for a free body) pass their limit. A random search picks the
start, Nelder–Mead refines it.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, SimulationError
from wmrsim.physics.robot import Robot
from wmrsim.physics.wheels import WheelLayout, wheel_columns

#: Penalty weight on the relative excess of a speed over its limit.
SPEED_PENALTY = 50.0
#: Random starts before the local refinement.
STARTS = 16
#: Longest excitation (s), highest table rate (Hz), most samples and largest limit (N, N m).
MAX_DURATION, MAX_RATE, MAX_SAMPLES, MAX_LIMIT = 1e5, 1e4, 1_000_000, 1e6
#: The speed the default speed limit allows, m/s: of the wheels' rims, or of the body.
DEFAULT_SPEED = 2.0


@dataclass(frozen=True, eq=False)
class Excitation:
    """A designed excitation and what it achieves (SI units).

    Attributes
    ----------
    t : ndarray (n,)
        Times, s, from 0 to the duration.
    inputs : ndarray (n, k)
        The channels at ``t``: wheel torques (N m) or the wrench (N, N, N m).
    columns : tuple of str
        Their names as a table input holds them (``tau_w_1 ..`` or ``Fx, Fy, Mz``).
    condition, start_condition : float
        The scaled regressor's condition number of the design and of the best random
        start (the nominal robot's noise-free motion).
    peak_speed : float
        The largest wheel spin rate (rad/s), or body speed (m/s) for a free body.
    """

    t: np.ndarray
    inputs: np.ndarray
    columns: tuple[str, ...]
    condition: float
    start_condition: float
    peak_speed: float
    limits: np.ndarray
    speed_limit: float | None
    base_frequency: float
    harmonics: int
    evaluations: int

    def table(self) -> np.ndarray:
        """``t`` and the channels as the rows of a table input (n, 1 + k)."""
        return np.column_stack([self.t, self.inputs])


def _series(coefficients: np.ndarray, t: np.ndarray, harmonics: int, base: float,
            limits: np.ndarray) -> np.ndarray:
    """The channels (n, k) of Fourier coefficients (k x harmonics x 2), each scaled so
    that its peak is its limit."""
    k = len(limits)
    c = coefficients.reshape(k, harmonics, 2)
    w = 2.0 * math.pi * base * np.arange(1, harmonics + 1)
    sines, cosines = np.sin(np.outer(t, w)), np.cos(np.outer(t, w)) - 1.0
    raw = sines @ c[:, :, 0].T + cosines @ c[:, :, 1].T
    peak = np.max(np.abs(raw), axis=0)
    return raw * (limits / np.where(peak > 0, peak, 1.0))


def _motion(robot: Robot, layout: WheelLayout | None, t: np.ndarray, inputs: np.ndarray,
            engine: str) -> Any:
    from wmrsim.sim.inputs import Schedule, TableWrench
    from wmrsim.sim.models import DifferentialDrive, HolonomicDrive, RigidBody, SimulationOptions

    dt = float(t[1] - t[0])
    if layout is None:
        model = RigidBody(robot, TableWrench(t, inputs))
    else:
        torques = Schedule.table(t, inputs, len(layout), "N m")
        model = HolonomicDrive(robot, layout, torques) if layout.holonomic \
            else DifferentialDrive(robot, layout, torques)
    options = SimulationOptions(duration=float(t[-1]), dt=dt, method="rk4", engine=engine)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return model.simulate(options=options)


def design_excitation(robot: Robot, layout: WheelLayout | None = None, *,
                      limits: float | list[float] = 1.0, speed_limit: float | None = None,
                      duration: float = 20.0, harmonics: int = 5,
                      base_frequency: float | None = None, rate: float = 100.0,
                      friction: str = "viscous", evaluations: int = 300,
                      seed: int = 0,
                      progress: Callable[[int, int], None] | None = None) -> Excitation:
    """Design an excitation for the robot (see the module docstring).

    Parameters
    ----------
    robot : Robot
        The nominal robot (a guess is enough: the design needs its motion's shape).
    layout : WheelLayout, optional
        Its wheels (differential, omni, mecanum); None for a body driven by its wrench.
    limits : float or list of float
        Each channel's peak: wheel torque (N m), or ``F_x, F_y, M_z`` (N, N, N m).
    speed_limit : float, optional
        The wheels' largest spin rate (rad/s), or the body's largest speed (m/s); by
        default the rate at which the largest wheel's rim moves at ``DEFAULT_SPEED``
        (2 m/s), or 2 m/s for a body.
    duration : float
        s; one period of the base frequency unless ``base_frequency`` (Hz) is given.
    harmonics : int
        Harmonics of the base frequency per channel.
    rate : float
        Samples per second of the written table (Hz).
    friction : {"viscous", "viscous+coulomb"}
        The model the log will be fitted with.
    evaluations : int
        Simulations the search may spend.
    seed : int
        Of the random starts.
    progress : callable, optional
        Called as ``progress(done, total)`` after each simulation of the search (a
        progress display's hook; ``total`` is ``evaluations``).
    """
    from scipy.optimize import minimize

    from wmrsim.studies.identify import FRICTIONS, equations, log_from_columns, scaled_condition
    from wmrsim.validation import number_in, whole_number

    if friction not in FRICTIONS:
        raise ConfigError("friction", friction, f"one of {', '.join(FRICTIONS)}")
    duration = number_in("duration", duration, 0.5, MAX_DURATION, "s")
    rate = number_in("rate", rate, 1.0, MAX_RATE, "Hz")
    harmonics = whole_number("harmonics", harmonics, 1, 50, "harmonics")
    evaluations = whole_number("evaluations", evaluations, 20, 100_000, "simulations")
    seed = whole_number("seed", seed, 0, 2**63 - 1)
    base = 1.0 / duration if base_frequency is None else number_in(
        "base_frequency", base_frequency, 1e-6, MAX_RATE, "Hz")
    if base * harmonics >= 0.25 * rate:
        raise ConfigError("base_frequency", base, f"harmonics below a quarter of the rate "
                          f"{rate:g} Hz (the highest is {base * harmonics:g} Hz)")
    if not 50 <= duration * rate <= MAX_SAMPLES:
        raise ConfigError("duration", duration, f"a duration of 50 to {MAX_SAMPLES:,} samples "
                          f"at {rate:g} Hz (this is {duration * rate:,.0f})")
    samples = int(round(duration * rate)) + 1
    count = 3 if layout is None else len(layout)
    values = np.atleast_1d(np.asarray(limits, dtype=float))
    if values.size == 1:
        values = np.full(count, float(values[0]))
    if values.shape != (count,) or not np.all(np.isfinite(values)) or np.any(values <= 0) \
            or np.any(values > MAX_LIMIT):
        raise ConfigError("limits", np.asarray(limits).tolist(), f"one positive limit up to "
                          f"{MAX_LIMIT:g}, or {count} (one per "
                          f"{'wheel' if layout else 'wrench component'})")
    if speed_limit is None:  # a robot's usual pace: the wheels' rims (or the body) at 2 m/s
        speed_limit = DEFAULT_SPEED if layout is None else DEFAULT_SPEED / float(
            np.max(layout.radii))
    speed_limit = number_in("speed_limit", speed_limit, 1e-3, 1e4, "rad/s" if layout else "m/s")
    t = np.linspace(0.0, duration, samples)
    columns = tuple(wheel_columns("tau_w", count)) if layout is not None else ("Fx", "Fy", "Mz")
    engine = "python" if robot.has_coulomb else "compiled"
    spent = 0

    def measure(coefficients: np.ndarray, peaks: np.ndarray
                ) -> tuple[float, float, float, np.ndarray]:
        nonlocal spent
        spent += 1
        if progress is not None:
            progress(min(spent, evaluations), evaluations)
        inputs = _series(coefficients, t, harmonics, base, peaks)
        try:
            run = _motion(robot, layout, t, inputs, engine)
        except SimulationError:
            return math.inf, math.inf, math.inf, inputs
        log_columns = {"t": run.t, "u": run.zeta[:, 0], "v": run.zeta[:, 1],
                       "r": run.zeta[:, 2]}
        if layout is None:
            log_columns.update(Fx=run.tau[:, 0], Fy=run.tau[:, 1], Mz=run.tau[:, 2])
            speed = float(np.max(np.hypot(run.zeta[:, 0], run.zeta[:, 1])))
        else:
            for k, name in enumerate(columns):
                log_columns[name] = np.interp(run.t, t, inputs[:, k])
            speed = float(np.max(np.abs(run.zeta @ layout.spin_matrix.T)))
        log = log_from_columns(log_columns, layout=layout, spin=None if layout is None
                               else layout.inertias)
        try:
            condition = scaled_condition(equations(log, friction=friction))
        except ConfigError:
            condition = math.inf
        excess = 0.0 if speed_limit is None else min(max(0.0, speed / speed_limit - 1.0), 1e3)
        score = math.log10(condition) + SPEED_PENALTY * excess**2 if math.isfinite(
            condition) else 1e6
        return score, condition, speed, inputs

    def settle(coefficients: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray]:
        """The design within the speed limit: its inputs scaled down (all channels alike)
        until the wheels keep up; ``(condition, speed, inputs, peaks)``."""
        peaks = values
        _, condition, speed, inputs = measure(coefficients, peaks)
        for _ in range(8):
            if speed_limit is None or speed <= speed_limit * (1 + 1e-9) \
                    or not math.isfinite(speed):
                break
            peaks = peaks * (0.95 * speed_limit / speed)
            _, condition, speed, inputs = measure(coefficients, peaks)
        return condition, speed, inputs, peaks

    rng = np.random.default_rng(seed)
    size = count * harmonics * 2
    decay = np.repeat(1.0 / np.arange(1, harmonics + 1), 2)  # smoother starts
    starts = [rng.normal(size=size) * np.tile(decay, count) for _ in range(STARTS)]
    scored = [(measure(c, values)[0], c) for c in starts]
    best_score, start = min(scored, key=lambda item: item[0])
    best = start
    budget = max(evaluations - spent - 20, 0)  # (the settling's share kept back)
    if budget:
        result = minimize(lambda c: measure(c, values)[0], start, method="Nelder-Mead",
                          options={"maxfev": budget, "xatol": 1e-4, "fatol": 1e-5,
                                   "adaptive": True})
        if result.fun < best_score:
            best = result.x
    start_condition = settle(start)[0]
    condition, speed, inputs, peaks = settle(best)
    if not condition <= start_condition:  # the refinement lost it to the speed limit
        condition, speed, inputs, peaks = settle(start)
    if not math.isfinite(condition):
        raise ConfigError("limits", values.tolist(), "limits under which the nominal robot's "
                          "motion stays finite and excites every parameter (the design found "
                          "none: limits of the robot's size, a longer duration or more "
                          "harmonics)")
    values = peaks
    return Excitation(t, inputs, columns, condition, start_condition, speed, values,
                      speed_limit, base, harmonics, spent)
