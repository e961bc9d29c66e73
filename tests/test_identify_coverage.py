"""Identification's 95 % intervals, measured: how often they cover the parameters of the
wmrsim run that made the log, over many noisy logs of each kind a robot gives.

- a wrench log whose velocities carry white noise (errors in the variables);
- a differential drive's wheel-torque log whose velocities come from quantised wheel-speed
  readings (an encoder's speed readout, a step of 2 pi / (N dt) rad/s);
- a log of poses alone with 1 mm (1 mrad) of noise, the velocities differentiated.

Each log is a run with known parameters (wmrsim, rk4 at 1 ms) plus fresh noise; the truth
is the run's robot, so the rates are the intervals' measured coverage.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.conftest import DIFFERENTIAL

import wmrsim
from wmrsim.io.scenario import prepare_run
from wmrsim.sim.inputs import SineWrench
from wmrsim.studies.identify import consistency_problems, identify, log_from_columns

ROBOT = wmrsim.Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.6, 0.9, 0.15))
TRUE = {"mass": [12.0], "inertia": [0.35], "com": [0.08, -0.05], "viscous": [0.6, 0.9, 0.15]}
EXCITATION = SineWrench([1.0, 0.3, 0.05], [6.0, 5.0, 1.2], [0.9, 1.7, 1.3], [0.0, 0.5, 1.1])
#: The differential drive of tests/conftest.py (its wheels' spin inertia given).
DIFFERENTIAL_TRUE = {"mass": [8.0], "inertia": [0.15], "com": [0.06, -0.03],
                     "viscous": [0.4, None, 0.08]}
VELOCITY_NOISE = {"u": 0.01, "v": 0.01, "r": 0.005}       # m/s, m/s, rad/s
POSE_NOISE = {"x": 1e-3, "y": 1e-3, "psi": 1e-3}          # m, m, rad
#: Counts per wheel revolution of the encoder whose speed readout is logged.
RESOLUTION = 8192


def wrench_run(duration: float, rate: float) -> dict[str, np.ndarray]:
    run = wmrsim.simulate(ROBOT, wrench=EXCITATION, duration=duration, dt=1e-3, method="rk4",
                          output_dt=1.0 / rate)
    return {"t": run.t, "u": run.zeta[:, 0], "v": run.zeta[:, 1], "r": run.zeta[:, 2],
            "x": run.eta[:, 0], "y": run.eta[:, 1], "psi": run.eta[:, 2],
            "Fx": run.tau[:, 0], "Fy": run.tau[:, 1], "Mz": run.tau[:, 2]}


def noisy_wrench_logs(noise, duration=10.0, rate=100.0):
    """Logs of the wrench and the motion columns of ``noise`` (key: sigma), each draw with its
    own white noise."""
    base = wrench_run(duration, rate)

    def make(rng):
        columns = {key: base[key] for key in ("t", "Fx", "Fy", "Mz")}
        for key, sigma in noise.items():
            columns[key] = base[key] + rng.normal(0.0, sigma, len(base["t"]))
        return log_from_columns(columns)
    return make, TRUE


def velocity_logs(duration=10.0, rate=100.0):
    return noisy_wrench_logs(VELOCITY_NOISE, duration, rate)


def pose_logs(duration=10.0, rate=100.0):
    return noisy_wrench_logs(POSE_NOISE, duration, rate)


def encoder_logs(duration=6.0, resolution=RESOLUTION):
    scenario = {**DIFFERENTIAL, "name": "encoder",
                "simulation": {**DIFFERENTIAL["simulation"], "duration": duration}}
    run = prepare_run(scenario)[1].simulate()
    layout = wmrsim.differential(0.15, 0.05)
    phidot = run.zeta @ layout.spin_matrix.T
    dt = float(np.median(np.diff(run.t)))
    step = 2.0 * math.pi / resolution / dt          # rad/s per count and sample

    def make(rng):
        offset = rng.uniform(0.0, step, 2)          # where the counts fall: the randomness
        rate = (np.floor((phidot + offset) / step) + 0.5) * step - offset
        odometry = rate @ np.linalg.pinv(layout.spin_matrix).T
        columns = {"t": run.t, "u": odometry[:, 0], "v": odometry[:, 1],
                   "r": odometry[:, 2], "tau_w_1": run.extra["tau_w_1"],
                   "tau_w_2": run.extra["tau_w_2"]}
        return log_from_columns(columns, layout=layout, spin=2e-4)
    return make, DIFFERENTIAL_TRUE


def coverage(logs, count: int, seed: int, **options) -> dict[str, float]:
    """Each parameter's share of ``count`` logs whose 95 % covariance interval covers it."""
    make, true = logs
    rng = np.random.default_rng(seed)
    hits: dict[str, list[bool]] = {}
    for _ in range(count):
        estimates = identify(make(rng), bootstrap=0, **options).estimates
        for key, values in true.items():
            entry = estimates[key]
            bounds = entry["ci95"] if isinstance(entry["value"], list) else [entry["ci95"]]
            for j, value in enumerate(values):
                if value is not None:
                    low, high = bounds[j]
                    hits.setdefault(f"{key}[{j}]", []).append(low <= value <= high)
    return {key: float(np.mean(found)) for key, found in hits.items()}


KINDS = {"velocity noise": velocity_logs, "encoder": encoder_logs, "pose noise": pose_logs}


#: What 100 logs of each kind measured (seed 2027), as docs/identification.md reports it:
#: with noise in the motion the Newey-West intervals are conservative (some cover the truth
#: in every log), except the mass of a pose-only log, which the output says under-covers.
MEASURED = {"velocity noise": (0.95, 1.0), "encoder": (0.92, 1.0), "pose noise": (0.92, 1.0)}
#: The exception, measured: a pose-only log's mass interval covers the truth in 63 % of logs.
POSE_MASS = 0.63


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(KINDS))
def test_the_95_percent_intervals_cover_at_least_89_percent_of_noisy_logs(kind):
    rates = coverage(KINDS[kind](), 100, seed=2027)
    make, _ = KINDS[kind]()
    notes = " ".join(identify(make(np.random.default_rng(0)), bootstrap=0).notes)
    assert "conservative" in notes           # rates past 99 %: the output says so
    if kind == "pose noise":
        assert rates.pop("mass[0]") == pytest.approx(POSE_MASS, abs=0.011)
        assert "the mass's interval from poses alone is too narrow" in notes
    assert all(rate >= 0.89 for rate in rates.values()), rates
    low, high = MEASURED[kind]
    assert min(rates.values()) == pytest.approx(low, abs=0.011), rates
    assert max(rates.values()) == pytest.approx(high, abs=0.011), rates


def test_noisy_velocities_are_corrected_not_attenuated():
    """Fewer logs, a coarser check: without the errors-in-variables correction the mass of
    the derivative form is attenuated by about 0.8 % (several of its standard errors) and
    its interval covers it in under a third of the logs; corrected, the mean error over 12
    logs is within 0.3 % and most intervals cover it."""
    make, _ = velocity_logs()
    rng = np.random.default_rng(5)
    found = [identify(make(rng), bootstrap=0) for _ in range(12)]
    masses = np.array([f.estimates["mass"]["value"] for f in found])
    assert abs(np.mean(masses) / 12.0 - 1.0) < 3e-3
    covered = [f.estimates["mass"]["ci95"][0] <= 12.0 <= f.estimates["mass"]["ci95"][1]
               for f in found]
    assert np.mean(covered) >= 0.75
    assert all(f.checks["errors_in_variables"]["corrected"] for f in found)


def test_a_quantised_velocity_is_noise_of_a_twelfth_of_its_step_squared():
    make, _ = encoder_logs(duration=2.0)
    log = make(np.random.default_rng(0))
    noise = identify(log, bootstrap=0).checks["motion_noise"]
    step = 0.05 * (2.0 * math.pi / RESOLUTION / 5e-3) / 2   # r_w (phidot_1 + phidot_2) / 2
    assert noise["u"]["quantisation_step"] == pytest.approx(step, rel=1e-6)
    # the noise model: the white noise the fourth differences see, plus q^2 / 12
    assert noise["u"]["sigma"] ** 2 - noise["u"]["white"] ** 2 == pytest.approx(step**2 / 12,
                                                                                rel=1e-6)
    assert noise["v"]["quantisation_step"] is None     # v = 0: nothing to quantise
    # a column that is not quantised has no step
    plain = {k: v for k, v in wrench_run(1.0, 100.0).items() if k not in ("x", "y", "psi")}
    noise = identify(log_from_columns(plain), bootstrap=0).checks["motion_noise"]
    assert noise["u"]["quantisation_step"] is None and noise["u"]["sigma"] < 1e-6


def test_unmodelled_coulomb_friction_is_named_from_the_residuals():
    """0.3 N of Coulomb friction fitted as viscous: the residuals of F_x and F_y are not
    white, a warning names them and suggests the Coulomb model, and the covariance turns
    Newey-West; fitted with it, the residuals are white again."""
    robot = wmrsim.Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.6, 0.9, 0.15),
                         coulomb=(0.3, 0.3, 0.0))
    run = wmrsim.simulate(robot, wrench=EXCITATION, duration=20.0, dt=1e-3, method="rk4",
                          output_dt=5e-3)
    rng = np.random.default_rng(0)
    columns = {"t": run.t, "u": run.zeta[:, 0], "v": run.zeta[:, 1], "r": run.zeta[:, 2]}
    for j, (key, sigma) in enumerate((("Fx", 0.3), ("Fy", 0.3), ("Mz", 0.05))):
        columns[key] = run.tau[:, j] + rng.normal(0.0, sigma, len(run.t))
    viscous = identify(log_from_columns(columns), bootstrap=100)
    whiteness = viscous.checks["residual_whiteness"]
    assert not whiteness["F_x"]["white"] and not whiteness["F_y"]["white"]
    assert whiteness["F_x"]["p_value"] < 1e-6
    assert "Newey-West" in viscous.checks["covariance"]
    warning = " ".join(consistency_problems(viscous))
    assert "F_x" in warning and "--friction viscous+coulomb" in warning
    both = identify(log_from_columns(columns), friction="viscous+coulomb", smoothing=0.01,
                    bootstrap=0)
    assert all(test["white"] for test in both.checks["residual_whiteness"].values())
    assert both.estimates["viscous"]["value"][0] == pytest.approx(0.6, rel=0.1)
