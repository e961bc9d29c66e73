"""Identification of a robot's dynamic parameters from a log of its motion.

The model is linear in its parameters, ``tau = Y(zeta, zeta_dot) pi``
(:mod:`wmrsim.physics.regressor`), so the parameters are a weighted linear
least-squares fit of the logged inputs against the regressor of the logged
motion:

1. **The log** (:class:`Log`, :mod:`~wmrsim.studies.motion_log`): times, body
   velocities (measured, or ``zeta = J^T eta_dot`` from the poses) and the measured
   body wrench — the wrench itself, or ``H^T tau_w`` of the wheel torques (currents times
   ``eta N k_t``). A differential drive's lateral force is not measured (it is
   the ground's reaction): only its ``F_x`` and ``M_z`` rows enter.
2. **The equations** (:func:`equations`, :mod:`~wmrsim.studies.fit_rows`; the filters
   of :mod:`~wmrsim.studies.derivatives`): the derivative form (the velocities
   smoothed and differentiated by a Savitzky–Golay or a zero-phase Butterworth
   filter, the cut-off chosen from the log's spectrum and reported) or the
   integral form, which integrates both sides over windows and needs no
   acceleration (``A(zeta_dot)`` integrates exactly to ``A(Delta zeta)``).
3. **The fit** (:func:`fit`, :mod:`~wmrsim.studies.least_squares`; the noise and
   whiteness tests of :mod:`~wmrsim.studies.noise`): each channel weighted by its
   residual's standard deviation (two passes), the columns scaled before the condition
   number is reported or the rank judged, so neither depends on units;
   parameters the log cannot separate are named from the null space of the
   scaled regressor. The covariance ``s^2 (Y_w^T Y_w)^-1`` gives standard errors
   and 95 % intervals (the delta method for the centre of mass and the yaw
   inertia about it), and a block bootstrap gives a second interval. Residuals that
   fail a Ljung–Box test get a Newey–West covariance and bootstrap blocks as long as
   its bandwidth, and a warning that tells measurement noise coloured by the filters
   (as much correlation as draws of the noise give) from unmodelled dynamics; noise in
   the logged motion (white, or ``q^2 / 12`` of a quantised column) is taken off the
   normal equations (errors in the variables).

Structurally unidentifiable parameters are reported as such, not as numbers:
for a differential drive ``v = 0``, so ``b_v`` and ``c_v`` never act, and the
wheels' spin inertia ``J`` only adds to ``m`` and ``I_B`` (``m + 2 J / r_w^2``,
``I_B + 2 J b^2 / r_w^2``) unless it is given.

This module runs the steps (:func:`identify`), judges the result
(:func:`consistency_problems`), re-simulates it and writes its record; the names of the
steps' modules are importable from here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, Text
from wmrsim.physics import regressor as reg
from wmrsim.physics.robot import COULOMB_SMOOTHING, GRAVITY, Robot
from wmrsim.physics.wheels import WheelLayout
from wmrsim.studies.derivatives import (
    JITTER,
    MIN_POSE_SNR,
    SAVGOL_ORDER,
    chosen_cutoff,
    sampling_interval,
    smoothed_derivatives,
)
from wmrsim.studies.fit_rows import (
    FRICTIONS,
    METHODS,
    NOISE_DRAWS,
    Equations,
    equations,
    noise_moments,
)
from wmrsim.studies.least_squares import (
    BOOTSTRAP,
    MAX_BOOTSTRAP,
    RANK_TOLERANCE,
    Fit,
    fit,
    rms_of,
    scaled_condition,
)
from wmrsim.studies.motion_log import (
    MAX_LOG_VALUE,
    MEASURED_SOURCES,
    MIN_SAMPLES,
    Log,
    log_from_columns,
    measured_columns,
    motion_noise,
)
from wmrsim.studies.noise import (
    CORRELATED,
    NOISE_MARGIN,
    NOISE_SCATTER,
    WHITENESS_LAGS,
    WHITENESS_LEVEL,
    coloured_by_noise,
    noise_level,
    not_white,
    quantisation_step,
    whiteness_test,
)

#: The identification's public names: those of this module and of the steps it runs, which
#: live beside it (``motion_log``, ``derivatives``, ``fit_rows``, ``least_squares``,
#: ``noise``) and are imported from here.
__all__ = [
    "ATTENUATION", "BOOTSTRAP", "CORRELATED", "FRICTIONS", "JITTER", "MAX_BOOTSTRAP",
    "MAX_LOG_VALUE", "MEASURED_SOURCES", "METHODS", "MIN_POSE_SNR", "MIN_SAMPLES", "MISFIT",
    "NOISE_DRAWS", "NOISE_MARGIN", "NOISE_SCATTER", "NOISE_SHARE", "RANK_TOLERANCE", "SAVGOL_ORDER",
    "WHITENESS_LAGS", "WHITENESS_LEVEL",
    "Equations", "Fit", "Identification", "Log", "chosen_cutoff", "consistency_problems",
    "equations", "fit", "identification_record", "identify", "log_from_columns",
    "measured_columns", "motion_noise", "noise_level", "quantisation_step", "resimulate",
    "rms_of", "scaled_condition", "smoothed_derivatives", "whiteness_test",
]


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
    if not np.any(log.tau):  # tau = Y pi with tau = 0: every parameter is zero, no body
        raise ConfigError("log", Text("a log whose inputs (the wrench, or the wheel torques "
                                      "or currents behind it) are zero throughout"),
                          "a log in which the inputs drive the robot: what moves it must be "
                          "logged (wmrsim excite designs such inputs)")
    eqs = equations(log, method=method, friction=friction, smoothing=smoothing, cutoff=cutoff,
                    window=window)
    noise = motion_noise(log)
    moments = noise_moments(log, eqs, noise, method, friction, smoothing, seed)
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
            "p_value": test["p_value"], "white": not not_white(test, share),
            "noise_rho_1": test.get("noise_rho_1", 0.0),
            "noise_share": test.get("noise_share", 0.0),
            "noise_ljung_box": test.get("noise_ljung_box", 0.0),
            "filtered_noise": coloured_by_noise(test, share)}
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
#: Filtered noise of less than this share of a channel's residual variance goes unmentioned
#: in the warning of residuals that are not white.
NOISE_SHARE = 0.01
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
    block = checks.get("bootstrap_block", 1)
    filtered = {channel: test for channel, test in coloured.items()
                if test.get("filtered_noise")}
    if filtered:
        through = ("window integrals" if identification.equations_info.get("method")
                   == "integral" else "derivative filter")
        which = ", ".join(f"{channel} (lag-one autocorrelation {test['rho_1']:.2g}, the "
                          f"filtered noise's {test['noise_rho_1']:.2g})"
                          for channel, test in filtered.items())
        out.append(f"the residuals of {which} are coloured by the filtered measurement noise: "
                   f"the logged motion's noise, through the {through}, correlates them as "
                   f"they are, and no correlation is left beyond it (no sign of an unmodelled "
                   f"effect); the intervals use the Newey-West covariance and bootstrap "
                   f"blocks {block} samples long, for the correlation")
    unmodelled = {channel: test for channel, test in coloured.items()
                  if channel not in filtered}
    if unmodelled:
        noisy = [test.get("noise_share", 0.0) > NOISE_SHARE for test in unmodelled.values()]
        which = ", ".join(f"{channel} (lag-one autocorrelation {test['rho_1']:.2g}"
                          + (f", the filtered noise's {test['noise_rho_1']:.2g}"
                             if loud else "")
                          + f", Ljung-Box p = {test['p_value']:.2g})"
                          for (channel, test), loud in zip(unmodelled.items(), noisy,
                                                           strict=True))
        beyond = " beyond what the filtered measurement noise explains" if any(noisy) else ""
        hint = ("try --friction viscous+coulomb (Coulomb friction is the usual one), and "
                if identification.friction == "viscous" else "")
        out.append(f"the residuals of {which} are not white{beyond}: unmodelled dynamics (dry "
                   f"friction, tyre forces, motor dynamics, delays) — "
                   f"{hint}treat the estimates with care: a missing effect biases them, "
                   f"which wider intervals do not cure (the covariance is Newey-West and the "
                   f"bootstrap's blocks {block} samples long, to "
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
    dt, _ = sampling_interval(t)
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
