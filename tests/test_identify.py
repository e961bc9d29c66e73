"""Identification: the regressor against the equations of motion, noise-free logs to 1e-4,
noisy ones inside their intervals, interval coverage by Monte Carlo, the structural limits
of a differential drive, and bad logs refused naming the problem."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from tests.conftest import DIFFERENTIAL, invoke, run_folder

import wmrsim
from wmrsim.errors import ConfigError
from wmrsim.io.scenario import prepare_run
from wmrsim.physics import regressor as reg
from wmrsim.physics.drivetrain import drive_inertia
from wmrsim.physics.dynamics import inverse_dynamics
from wmrsim.sim.inputs import SineWrench
from wmrsim.studies.identify import (
    Equations,
    consistency_problems,
    fit,
    identify,
    log_from_columns,
)

ROBOT = wmrsim.Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.6, 0.9, 0.15))
TRUE = {"mass": 12.0, "inertia": 0.35, "com": [0.08, -0.05], "viscous": [0.6, 0.9, 0.15]}
#: A smooth excitation on every axis (N, N, N m).
EXCITATION = SineWrench([1.0, 0.3, 0.05], [6.0, 5.0, 1.2], [0.9, 1.7, 1.3], [0.0, 0.5, 1.1])


def wrench_log(robot=ROBOT, duration=20.0, rate=200.0, wrench=EXCITATION, poses=False):
    """A 200 Hz log of a wmrsim run (rk4 at 1 ms) as named columns."""
    run = wmrsim.simulate(robot, wrench=wrench, duration=duration, dt=1e-3, method="rk4",
                          output_dt=1.0 / rate)
    columns = {"t": run.t, "Fx": run.tau[:, 0], "Fy": run.tau[:, 1], "Mz": run.tau[:, 2]}
    if poses:
        columns.update(x=run.eta[:, 0], y=run.eta[:, 1], psi=run.eta[:, 2])
    else:
        columns.update(u=run.zeta[:, 0], v=run.zeta[:, 1], r=run.zeta[:, 2])
    return columns


def values(identification):
    e = identification.estimates
    return {"mass": e["mass"]["value"], "inertia": e["inertia"]["value"],
            "com": e["com"]["value"], "viscous": e["viscous"]["value"]}


def assert_close(found, true, rel):
    for key, value in true.items():
        assert np.allclose(found[key], value, rtol=rel, atol=0), (key, found[key], value)


def test_the_regressor_is_the_equations_of_motion_column_by_column():
    rng = np.random.default_rng(7)
    for _ in range(50):
        robot = wmrsim.Robot(mass=rng.uniform(1, 50), inertia=rng.uniform(0.01, 5),
                             com=tuple(rng.uniform(-0.3, 0.3, 2)),
                             viscous=tuple(rng.uniform(0, 2, 3)),
                             coulomb=tuple(rng.uniform(0, 3, 3)), smoothing=rng.uniform(1e-3, 1))
        zeta, zeta_dot = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
        for coulomb in (False, True):
            plain = robot if coulomb else wmrsim.Robot(robot.mass, robot.inertia, robot.com,
                                                       viscous=robot.viscous)
            Y = reg.regressor(zeta, zeta_dot, coulomb, robot.smoothing)
            tau = np.einsum("nkp,p->nk", Y, reg.parameters_of(plain, coulomb))
            assert tau == pytest.approx(inverse_dynamics(plain, zeta, zeta_dot), rel=1e-12,
                                        abs=1e-12)
    # the acceleration part is linear: A(a) + A(b) = A(a + b), and V holds no acceleration
    a, b = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    assert reg.acceleration_columns(a) + reg.acceleration_columns(b) == pytest.approx(
        reg.acceleration_columns(a + b))
    back = reg.robot_of(reg.parameters_of(ROBOT), footprint=ROBOT.footprint)
    assert back.mass == ROBOT.mass and back.com == pytest.approx(ROBOT.com)
    assert back.inertia == pytest.approx(ROBOT.inertia)


def test_the_spin_column_is_the_drive_trains_share_of_the_mass_matrix():
    layout = wmrsim.mecanum_4(0.25, 0.2, 0.05)
    rates = np.random.default_rng(1).normal(size=(4, 3))
    spin = 3e-4
    assert spin * reg.spin_column(layout.spin_matrix, rates) == pytest.approx(
        rates @ drive_inertia(wmrsim.preset("mecanum-4", half_wheelbase=0.25, half_track=0.2,
                                            wheel_radius=0.05, wheel_inertia=spin)).T)


@pytest.mark.parametrize("method", ["savgol", "butterworth", "integral"])
def test_a_noise_free_log_gives_the_parameters_to_1e_4(method):
    identification = identify(log_from_columns(wrench_log()), method=method, bootstrap=20)
    assert_close(values(identification), TRUE, 1e-4)
    assert identification.fit.condition < 10        # the scaled regressor of a rich excitation
    assert identification.checks["mass_positive"] and identification.checks["inertia_positive"]


def test_poses_alone_are_differentiated_into_body_velocities():
    identification = identify(log_from_columns(wrench_log(poses=True)), bootstrap=0)
    assert_close(values(identification), TRUE, 1e-4)
    assert "poses x, y, psi" in identification.log.source


def test_coulomb_friction_is_identified_with_its_smooth_sign():
    robot = wmrsim.Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.6, 0.9, 0.15),
                         coulomb=(1.5, 2.0, 0.3), smoothing=0.05)
    columns = wrench_log(robot, duration=10.0)
    identification = identify(log_from_columns(columns), friction="viscous+coulomb",
                              smoothing=0.05, bootstrap=0)
    assert_close(values(identification), TRUE, 1e-4)
    assert identification.estimates["coulomb"]["value"] == pytest.approx([1.5, 2.0, 0.3],
                                                                          rel=1e-4)
    assert identification.robot.coulomb == pytest.approx((1.5, 2.0, 0.3), rel=1e-4)


def test_noisy_torques_give_estimates_inside_their_intervals():
    columns = wrench_log()
    rng = np.random.default_rng(11)
    for key, sigma in (("Fx", 0.3), ("Fy", 0.3), ("Mz", 0.05)):
        columns[key] = columns[key] + rng.normal(0, sigma, len(columns[key]))
    identification = identify(log_from_columns(columns), bootstrap=200)
    e = identification.estimates
    for key, true in TRUE.items():
        for j, value in enumerate(np.atleast_1d(true)):
            ci = e[key]["ci95"][j] if isinstance(true, list) else e[key]["ci95"]
            boot = e[key]["ci95_bootstrap"][j] if isinstance(true, list) \
                else e[key]["ci95_bootstrap"]
            assert ci[0] <= value <= ci[1], (key, ci, value)
            assert boot[0] <= value <= boot[1], (key, boot, value)
    # the weights are the noise: each channel's residual RMS is its standard deviation
    assert identification.fit.residual_rms[0] == pytest.approx(0.3, rel=0.05)
    assert identification.fit.residual_rms[2] == pytest.approx(0.05, rel=0.05)


def test_unmodelled_coulomb_friction_in_a_noise_free_log_is_named_with_the_hint():
    """0.3 N of Coulomb friction on the 12 kg body, fitted as viscous from a noise-free log:
    no measurement noise explains the residuals' correlation (the draws of the noise the
    log's fourth differences show give it no share of their variance), so the warning
    names F_x as unmodelled dynamics and suggests the Coulomb model."""
    robot = wmrsim.Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.6, 0.9, 0.15),
                         coulomb=(0.3, 0.3, 0.0))
    found = identify(log_from_columns(wrench_log(robot, duration=10.0, rate=100.0)),
                     bootstrap=0)
    test = found.checks["residual_whiteness"]["F_x"]
    assert not test["white"] and not test["filtered_noise"]
    assert test["noise_share"] < 1e-6            # the filtered noise: none of the variance
    warning = [line for line in consistency_problems(found) if "not white" in line]
    assert len(warning) == 1 and "F_x" in warning[0]
    assert "--friction viscous+coulomb" in warning[0] and "unmodelled dynamics" in warning[0]
    assert not any("coloured by the filtered measurement noise" in line
                   for line in consistency_problems(found))


def test_velocity_noise_through_the_filter_colours_the_residuals_without_the_coulomb_hint():
    """A viscous robot's log with 1 cm/s (5 mrad/s) of white noise on its velocities: the
    derivative filter correlates the noise (lag-one autocorrelation about 0.9), which the
    Ljung–Box test rejects; the noise draws through the same filter correlate their residuals
    as much (their own lag-one autocorrelation matches, their variance is the residuals' to
    within its scatter), so the warning says the noise colours them and keeps the Coulomb
    hint out; the covariance is still Newey-West."""
    columns = wrench_log(duration=10.0, rate=100.0)
    rng = np.random.default_rng(4)
    for key, sigma in (("u", 0.01), ("v", 0.01), ("r", 0.005)):
        columns[key] = columns[key] + rng.normal(0.0, sigma, len(columns["t"]))
    found = identify(log_from_columns(columns), bootstrap=0)
    whiteness = found.checks["residual_whiteness"]
    for test in whiteness.values():
        assert not test["white"] and test["filtered_noise"], test
        assert test["noise_rho_1"] == pytest.approx(test["rho_1"], abs=0.1)
        assert 0.3 < test["noise_share"] < 3.0
    assert "Newey-West" in found.checks["covariance"]
    problems = consistency_problems(found)
    coloured = [line for line in problems if "coloured by the filtered measurement noise" in line]
    assert len(coloured) == 1 and all(name in coloured[0] for name in ("F_x", "F_y", "M_z"))
    assert "Newey-West" in coloured[0]
    assert not any("viscous+coulomb" in line or "not white" in line for line in problems)


@pytest.mark.slow
def test_the_95_percent_intervals_cover_the_truth_95_percent_of_the_time():
    """200 logs with white noise on the measured wrench (the velocities exact, so the
    covariance's assumptions hold): every parameter's interval covers it 90-99 % of the time."""
    base = wrench_log(duration=10.0, rate=100.0)
    rng = np.random.default_rng(2026)
    hits: dict[str, list[bool]] = {}
    for _ in range(200):
        columns = dict(base)
        for key, sigma in (("Fx", 0.4), ("Fy", 0.4), ("Mz", 0.06)):
            columns[key] = base[key] + rng.normal(0, sigma, len(base[key]))
        e = identify(log_from_columns(columns), bootstrap=0).estimates
        for key, true in TRUE.items():
            for j, value in enumerate(np.atleast_1d(true)):
                ci = e[key]["ci95"][j] if isinstance(true, list) else e[key]["ci95"]
                hits.setdefault(f"{key}[{j}]", []).append(ci[0] <= value <= ci[1])
    rates = {key: float(np.mean(found)) for key, found in hits.items()}
    assert all(0.90 <= rate <= 0.99 for rate in rates.values()), rates


@pytest.fixture(scope="module")
def differential_log(tmp_path_factory):
    """The trajectory.csv of a wmrsim differential run, with its run.json beside it."""
    return differential_run(tmp_path_factory.mktemp("differential"))


def differential_run(tmp_path, wheel_inertia=2e-4):
    scenario = {**DIFFERENTIAL,
                "wheels": {**DIFFERENTIAL["wheels"], "wheel_inertia": wheel_inertia},
                "simulation": {**DIFFERENTIAL["simulation"], "duration": 8.0}}
    return run_folder(scenario, tmp_path) / "trajectory.csv"


def test_a_wmrsim_differential_run_is_identified_in_one_command(tmp_path, differential_log):
    log = differential_log
    out = tmp_path / "identified"
    result = invoke("identify", log, "--out", out)
    assert result.exit_code == 0, result.output
    record = json.loads((out / "identification.json").read_text())
    assert record["mass"]["value"] == pytest.approx(8.0, rel=1e-6)
    assert record["inertia"]["value"] == pytest.approx(0.15, rel=1e-6)
    assert record["com"]["value"] == pytest.approx([0.06, -0.03], rel=1e-6)
    assert record["viscous"]["value"][0] == pytest.approx(0.4, rel=1e-6)
    assert record["viscous"]["value"][1] is None and "b_v" in record["unidentifiable"]
    assert record["viscous"]["value"][2] == pytest.approx(0.08, rel=1e-6)
    assert "the wheels of its run.json" in " ".join(record["notes"])
    assert record["checks"]["no_slip"]["peak_lateral_force"] > 0
    assert record["resimulation_rms"]["u"] < 1e-4
    # the identified scenario blocks run
    scenario = yaml.safe_load((out / "identified.yaml").read_text())
    scenario.update(name="again", input={"wheel_torques": [0.1, 0.1]},
                    simulation={"duration": 1.0, "dt": 0.01, "method": "rk4"})
    prepare_run(scenario)
    # again into the same folder: replaced; into a folder of other files: refused
    assert invoke("identify", log, "--out", out).exit_code == 0
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    refused = invoke("identify", log, "--out", foreign)
    assert refused.exit_code == 2 and "notes.txt" in refused.stderr
    assert (foreign / "notes.txt").read_text() == "mine"


def test_without_the_wheel_inertia_a_differential_drive_gives_the_sums(tmp_path,
                                                                     differential_log):
    """A log alone, the wheels' J unknown: the fit finds m + 2 J / r_w^2 and
    I_B + 2 J b^2 / r_w^2 (SPEC, "Drive train"), and says so."""
    source = differential_log
    alone = tmp_path / "alone.csv"
    alone.write_text(source.read_text())           # no run.json beside it
    out = tmp_path / "sums"
    result = invoke("identify", alone, "--out", out, "--layout", "differential",
                    "--half-track", "0.15", "--wheel-radius", "0.05", "--bootstrap", "0")
    assert result.exit_code == 0, result.output
    record = json.loads((out / "identification.json").read_text())
    m, spin, r_w, b = 8.0, 2e-4, 0.05, 0.15
    apparent = m + 2 * spin / r_w**2
    i_b = 0.15 + m * (0.06**2 + 0.03**2) + 2 * spin * b**2 / r_w**2
    assert record["mass"]["value"] == pytest.approx(apparent, rel=1e-6)
    com = np.array([0.06, -0.03]) * m / apparent
    assert record["com"]["value"] == pytest.approx(com, rel=1e-6)
    assert record["inertia"]["value"] == pytest.approx(i_b - apparent * com @ com, rel=1e-6)
    assert "J" in record["unidentifiable"] and "m + 2 J / r_w^2" in record["unidentifiable"]["J"]
    # given the wheel inertia, the body's own mass comes back
    exact = invoke("identify", alone, "--out", tmp_path / "exact", "--layout", "differential",
                   "--half-track", "0.15", "--wheel-radius", "0.05", "--wheel-inertia", "2e-4",
                   "--bootstrap", "0")
    assert exact.exit_code == 0, exact.output
    record = json.loads((tmp_path / "exact" / "identification.json").read_text())
    assert record["mass"]["value"] == pytest.approx(8.0, rel=1e-6)


def test_a_log_that_never_turns_names_what_it_cannot_identify():
    straight = SineWrench([1.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.8, 0.0, 0.0], [0.0, 0.0, 0.0])
    columns = wrench_log(wmrsim.Robot(mass=10.0, inertia=0.2, viscous=0.5), duration=5.0,
                         wrench=straight)
    with pytest.raises(ConfigError, match="no excitation of m_x_bc, I_B, b_v, b_r") as refused:
        identify(log_from_columns(columns))
    assert "their regressor columns are zero" in str(refused.value)
    # columns that move together (not zero): named from the scaled regressor's null space
    x = np.linspace(0.0, 1.0, 40)
    eqs = Equations(np.column_stack([x, -2.0 * x, np.cos(x)]), np.sin(x), np.zeros(40, int),
                    np.arange(40), ("a", "b", "c"), 1, {})
    with pytest.raises(ConfigError, match="a motion that cannot separate (a and b|b and a) "):
        fit(eqs)


BAD_LOGS = [
    ("t,u,v,r\n0,0,0,0\n", "a log of at least 20 samples"),
    ("t,u,v,r\n" + "".join(f"{k * 0.01},{k},0,0\n" for k in range(30)),
     "the body wrench Fx, Fy, Mz"),
    ("t,Fx,Fy,Mz\n" + "".join(f"{k * 0.01},1,0,0\n" for k in range(30)),
     "body velocities u, v, r or poses x, y, psi"),
    ("t,u,v,r,Fx,Fy,Mz\n" + "".join(f"{(k if k != 9 else 5) * 0.01},{k},0,0,1,0,0\n"
                                    for k in range(30)), "log.t: got time 0.05 s at row 10"),
    ("t,u,v,r,Fx,Fy,Mz\n" + "".join(f"{k * 0.01},{'nan' if k == 3 else k},0,0,1,0,0\n"
                                    for k in range(30)), "log.u: got nan at row 4"),
    ("t,u,v,r,Fx,Fy,Mz\n0,a,b,c,1,2,3\n", "plain numbers per row"),
    ("t,u,u,r,Fx,Fy,Mz\n" + "0,0,0,0,0,0,0\n" * 25, "column names given once"),
]


@pytest.mark.parametrize(("text", "expected"), BAD_LOGS)
def test_bad_logs_exit_2_naming_the_problem(tmp_path, text, expected):
    path = tmp_path / "log.csv"
    path.write_text(text)
    result = invoke("identify", path, "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert expected in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()


def write_csv(path, columns):
    """``columns`` (name: array) written as a CSV log at full precision; ``path``."""
    names = list(columns)
    path.write_text(",".join(names) + "\n" + "\n".join(
        ",".join(repr(float(columns[n][k])) for n in names) for k in range(len(columns["t"]))))
    return path


def wrench_csv(tmp_path, duration):
    """:func:`wrench_log` written as ``log.csv``; its path."""
    return write_csv(tmp_path / "log.csv", wrench_log(duration=duration))


def test_bad_options_exit_2_naming_them(tmp_path):
    path = wrench_csv(tmp_path, duration=1.0)
    for options, expected in [
        (["--layout", "differential"], "--half-track: missing"),
        (["--layout", "skid-steer-4"], "a skid-steer's tyre forces are not in the log"),
        (["--half-track", "0.2"], "--half-track: got 0.2; expected a --layout for it"),
        (["--method", "magic"], "method: got 'magic'"),
        (["--friction", "dry"], "friction: got 'dry'"),
        (["--cutoff", "500"], "a cut-off between 0 and the Nyquist frequency"),
        (["--bootstrap", "-1"], "bootstrap"),
        (["--smoothing", "0"], "smoothing"),
        (["--wrench", "--layout", "differential"], "no wheel options with --wrench"),
        (["--torque-constant", "0.03"], "a --layout: motor currents drive wheels"),
    ]:
        result = invoke("identify", path, "--out", tmp_path / "out", *options)
        assert result.exit_code == 2, (options, result.output)
        assert expected in result.stderr, (options, result.stderr)
    other = tmp_path / "log.txt"
    other.write_text("t\n")
    assert "a log ending in .csv, .parquet, .pq or .mcap" in invoke("identify", other).stderr


def test_parquet_logs_and_motor_currents(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    source = differential_run(tmp_path, wheel_inertia=0.0)
    from wmrsim.io.formats import read_table

    header, data = read_table(source)
    columns = {name: data[:, k] for k, name in enumerate(header)}
    # currents of a 0.03 N m/A motor behind a 10:1, 90 % gearbox that made those torques
    layout = wmrsim.differential(0.15, 0.05)
    phidot = np.column_stack([columns["u"], columns["v"], columns["r"]]) @ layout.spin_matrix.T
    for k in (1, 2):
        torque = columns.pop(f"tau_w_{k}")
        motoring = torque * phidot[:, k - 1] >= 0
        columns[f"current_{k}"] = torque / (10 * 0.03 * np.where(motoring, 0.9, 1 / 0.9))
    columns["frame"] = np.array(["base_link"] * len(columns["t"]))   # text: not a number
    path = tmp_path / "log.parquet"
    pq.write_table(pa.table(columns), path)
    result = invoke("identify", path, "--out", tmp_path / "currents", "--layout",
                    "differential", "--half-track", "0.15", "--wheel-radius", "0.05",
                    "--torque-constant", "0.03", "--gear-ratio", "10", "--efficiency", "0.9",
                    "--bootstrap", "0")
    assert result.exit_code == 0, result.output
    record = json.loads((tmp_path / "currents" / "identification.json").read_text())
    assert record["mass"]["value"] == pytest.approx(8.0, rel=1e-6)
    assert "motor currents current_1, current_2" in record["inputs"]


def test_what_a_hostile_log_found_is_refused_or_handled(tmp_path, differential_log):
    """An input of round-off on one channel, too few equations, overflowing values, wheel
    columns without a layout, or wheel columns beyond the layout."""
    omni = tmp_path / "omni"
    assert invoke("run", "examples/omni-spin-and-go.yaml", "--out", omni, "--no-animation",
                  "--no-figures", "--quiet").exit_code == 0
    # 20 Hz rows of torque steps: the derivatives smear the steps, and the fit says so
    result = invoke("identify", omni / "trajectory.csv", "--out", tmp_path / "omni-id",
                    "--bootstrap", "0")
    assert result.exit_code == 0, result.output
    assert "unexplained" in result.stderr and "intervals understate" in result.stderr
    # a channel whose input is round-off (never pushed sideways) does not outweigh the rest
    sideways_free = SineWrench([1.0, 0.0, 0.05], [6.0, 0.0, 1.2], [0.9, 0.0, 1.3],
                               [0.0, 0.0, 1.1])
    quiet = wrench_log(duration=10.0, wrench=sideways_free)
    quiet["Fy"] = 1e-12 * np.random.default_rng(0).normal(size=len(quiet["t"]))
    assert_close(values(identify(log_from_columns(quiet), bootstrap=0)), TRUE, 1e-4)
    path = tmp_path / "log.csv"
    columns = wrench_log(duration=2.0)
    names = list(columns)

    def write(cols):
        path.write_text(",".join(cols) + "\n" + "\n".join(
            ",".join(repr(float(cols[n][k])) for n in cols) for k in range(len(cols["t"]))))

    write(columns)
    rows = len(columns["t"])
    few = invoke("identify", path, "--out", tmp_path / "x", "--method", "integral",
                 "--window", str(rows - 3 - (rows - 3) % 2))
    assert few.exit_code == 2 and "equations for 7 parameters" in few.stderr
    odd = invoke("identify", path, "--out", tmp_path / "x", "--method", "integral",
                 "--window", "3")
    assert odd.exit_code == 2 and "an even number of intervals" in odd.stderr
    huge = dict(columns, Fx=columns["Fx"].copy())
    huge["Fx"][5] = 1e100
    write(huge)
    refused = invoke("identify", path, "--out", tmp_path / "x")
    assert refused.exit_code == 2 and "log.Fx: got 1e+100 at row 6" in refused.stderr
    alone = tmp_path / "alone.csv"
    alone.write_text(differential_log.read_text())
    missing = invoke("identify", alone, "--out", tmp_path / "x")
    assert missing.exit_code == 2 and "--layout: missing" in missing.stderr
    more = invoke("identify", omni / "trajectory.csv", "--out", tmp_path / "x", "--layout",
                  "differential", "--half-track", "0.2", "--wheel-radius", "0.05")
    assert more.exit_code == 2 and "column tau_w_3 beyond the 2 wheels" in more.stderr
    assert invoke("identify", path, "--out", tmp_path / "x", "--gear-ratio",
                  "5").exit_code == 2
    assert names  # (the log had its columns)


def test_poses_with_a_millimetre_of_noise_give_the_mass_not_a_gram():
    """1 mm (1 mrad) of noise on poses alone: once differentiated by a 7-sample filter it
    gave 0.0015 kg for 12 kg. The window from the poses' spectrum and the errors-in-variables
    correction give it to 2 %; ten times the noise is refused, saying what to log instead."""
    columns = wrench_log(poses=True)
    rng = np.random.default_rng(3)
    noisy = dict(columns)
    for key in ("x", "y", "psi"):
        noisy[key] = columns[key] + rng.normal(0.0, 1e-3, len(columns["t"]))
    found = identify(log_from_columns(noisy), bootstrap=0)
    assert found.estimates["mass"]["value"] == pytest.approx(12.0, rel=0.02)
    assert found.estimates["inertia"]["value"] == pytest.approx(0.35, rel=0.05)
    assert found.checks["motion_noise"]["x"]["sigma"] == pytest.approx(1e-3, rel=0.1)
    short = {key: value[:1001] for key, value in columns.items()}   # 5 s
    for key in ("x", "y", "psi"):
        short[key] = short[key] + rng.normal(0.0, 1e-2, 1001)
    with pytest.raises(ConfigError, match="signal-to-noise ratio") as refused:
        log_from_columns(short)
    assert "u, v, r" in str(refused.value) and "odometry" in str(refused.value)


def test_a_diverged_resimulation_is_a_warning_after_the_outputs(tmp_path, monkeypatch):
    import wmrsim.commands.identify as command

    path = wrench_csv(tmp_path, duration=2.0)
    monkeypatch.setattr(command, "resimulate", lambda identification: (
        None, {"failed": "the state diverged at t = 0.3 s", "time": 0.3}))
    result = invoke("identify", path, "--out", tmp_path / "out", "--bootstrap", "0")
    assert result.exit_code == 0, result.output
    assert "re-simulation failed: the state diverged" in result.output
    assert "could not be re-simulated" in result.stderr
    record = json.loads((tmp_path / "out" / "identification.json").read_text())
    assert record["resimulation_rms"]["failed"].startswith("the state diverged")
    # the table's units are the coefficients' own
    assert "N s/m" in result.output and "N m s/rad" in result.output


def test_a_body_that_is_none_fails_with_its_reasons_and_no_scenario(tmp_path):
    """The wrench's sign flipped flips every parameter of tau = Y pi: the mass comes out as
    -12 kg, and no scenario of such a body is written."""
    columns = wrench_log(duration=2.0)
    for key in ("Fx", "Fy", "Mz"):
        columns[key] = -columns[key]
    path = write_csv(tmp_path / "log.csv", columns)
    result = invoke("identify", path, "--out", tmp_path / "out", "--bootstrap", "0")
    assert result.exit_code == 3, result.output
    assert "identification failed: the identified mass is -" in result.stderr
    record = json.loads((tmp_path / "out" / "identification.json").read_text())
    assert record["status"] == "failed" and record["mass"]["value"] < 0
    assert record["mass"]["value"] == pytest.approx(-TRUE["mass"], rel=1e-6)  # m flipped
    assert "identified.yaml" not in record["outputs"]
    assert not (tmp_path / "out" / "identified.yaml").exists()


def test_a_log_whose_inputs_are_zero_is_refused_by_name(tmp_path):
    columns = wrench_log(duration=2.0)
    for key in ("Fx", "Fy", "Mz"):
        columns[key] = np.zeros_like(columns[key])
    result = invoke("identify", write_csv(tmp_path / "log.csv", columns), "--out",
                    tmp_path / "out", "--bootstrap", "0")
    assert result.exit_code == 2, result.output
    assert "log: got a log whose inputs" in result.stderr and "zero throughout" in result.stderr
    assert not (tmp_path / "out").exists()


def test_the_bootstrap_is_bounded_and_reports_its_progress(tmp_path):
    path = wrench_csv(tmp_path, duration=2.0)
    for count in ("100000", "10001", "-1"):
        result = invoke("identify", path, "--out", tmp_path / "out", "--bootstrap", count)
        assert result.exit_code == 2, result.output
        assert f"--bootstrap: got {count}" in result.stderr
        assert "from 0 to 10000" in result.stderr
    from wmrsim.commands.identify import identify_log

    seen = []
    outcome = identify_log(path, out=tmp_path / "progress", bootstrap=600,
                           progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (600, 600) and len(seen) >= 3
    assert [done for done, _ in seen] == sorted(done for done, _ in seen)
    assert len(outcome.identification.fit.bootstrap) == 600


def test_parquet_columns_of_the_wrong_type_are_named(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = wrench_log(duration=1.0)
    n = len(columns["t"])
    cases = [
        ("Fx", pa.array([f"{v:.3f}" for v in columns["Fx"]]), "column 'Fx' exists but has type "
         "string"),
        ("t", pa.array(np.datetime64("2026-01-01") + (columns["t"] * 1e6).astype(
            "timedelta64[us]")), "column 't' exists but has type timestamp"),
        ("u", pa.array(columns["u"] > 0), "column 'u' exists but has type bool"),
    ]
    for name, values, expected in cases:
        table = {key: pa.array(value) for key, value in columns.items()}
        table[name] = values
        path = tmp_path / f"{name}.parquet"
        pq.write_table(pa.table(table), path)
        result = invoke("identify", path, "--out", tmp_path / "out")
        assert result.exit_code == 2, result.output
        assert expected in result.stderr and "expected numbers" in result.stderr, result.stderr
    # a flag column that is not one of the log's is ignored, as text is
    table = {key: pa.array(value) for key, value in columns.items()}
    table["moving"] = pa.array(np.ones(n, dtype=bool))
    pq.write_table(pa.table(table), tmp_path / "flag.parquet")
    assert invoke("identify", tmp_path / "flag.parquet", "--out", tmp_path / "flag",
                  "--bootstrap", "0").exit_code == 0


def test_a_topic_of_the_wrong_message_type_is_named_with_both_types(tmp_path):
    from wmrsim.io.ros import write_mcap

    run = wmrsim.simulate(ROBOT, wrench=EXCITATION, duration=1.0, dt=1e-3, method="rk4",
                          output_dt=5e-3)
    path = write_mcap(tmp_path / "run.mcap", run)
    result = invoke("identify", path, "--out", tmp_path / "out", "--wrench-topic", "/odom")
    assert result.exit_code == 2, result.output
    assert "--wrench-topic" in result.stderr and "/odom" in result.stderr
    assert "nav_msgs/msg/Odometry" in result.stderr
    assert "geometry_msgs/msg/WrenchStamped" in result.stderr
    assert "AttributeError" not in result.stderr
    wrong = invoke("identify", path, "--out", tmp_path / "out", "--odom-topic", "/wrench")
    assert wrong.exit_code == 2 and "a topic of nav_msgs/msg/Odometry messages" in wrong.stderr
