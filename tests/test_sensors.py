"""Sensor models: encoders, odometry, IMU and measurement noise, against what each must
give (counts, closed-form drift, the noise's moments), and identification from them."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from tests.conftest import DIFFERENTIAL, invoke

from wmrsim.errors import ConfigError
from wmrsim.io.scenario import prepare_run
from wmrsim.sim.sensors import Sensors, quantised, wheel_angles

BASE = {**DIFFERENTIAL, "name": "sensed"}


def sensed(sensors, **changes):
    scenario = {**BASE, "sensors": sensors, **changes}
    _, run = prepare_run(scenario)
    return run.simulate()


def test_encoders_count_whole_steps_and_their_rates_add_up():
    run = sensed({"encoder": {"resolution": 512}})
    step = 2 * math.pi / 512
    true = wheel_angles(run.t, np.column_stack([run.extra["phidot_1"], run.extra["phidot_2"]]))
    for k in (1, 2):
        angle = run.extra[f"angle_{k}_measured"]
        assert np.allclose(np.round(angle / step), angle / step, atol=1e-9)   # whole counts
        assert np.all((true[:, k - 1] - angle >= -1e-12) & (true[:, k - 1] - angle < step))
        # the counted rates integrate back to the counted angle
        rate = run.extra[f"phidot_{k}_measured"]
        assert np.sum(rate[1:] * np.diff(run.t)) == pytest.approx(angle[-1], abs=1e-9)
    assert quantised(np.array([0.99 * step, step, -0.01 * step]), 512).tolist() == [
        0.0, step, -step]


def test_a_wheel_radius_believed_one_percent_large_drifts_one_percent():
    straight = {"wheel_torques": [0.1, 0.1]}
    run = sensed({"encoder": {"resolution": 10**6, "radius_error": 0.01}}, input=straight,
                 robot={"mass": 8.0, "inertia": 0.15, "com": [0.06, 0.0]})
    assert np.abs(run.eta[:, 1]).max() < 1e-12          # straight along x
    # (the counted rates are backward differences: the odometry lags half an output step)
    lag = 1.01 * run.zeta[-1, 0] * 0.005
    assert abs(run.extra["x_odom"][-1] - 1.01 * run.eta[-1, 0]) < lag
    assert run.extra["u_odom"][-1] == pytest.approx(1.01 * run.zeta[-1, 0], rel=1e-3)


@pytest.mark.slow
def test_the_imu_and_the_noise_have_the_moments_they_were_given():
    run = sensed({"seed": 5, "imu": {"yaw_rate_noise": 0.01, "yaw_rate_bias": 0.002,
                                     "acceleration_noise": 0.05},
                  "torque_noise": 0.02, "velocity_noise": [0.01, 0.02, 0.005],
                  "pose_noise": 0.003},
                 simulation={**BASE["simulation"], "duration": 12.0, "output_dt": 0.01})
    n = len(run.t)
    error = run.extra["r_imu"] - run.zeta[:, 2]
    assert abs(error.mean() - 0.002) < 4 * 0.01 / math.sqrt(n)
    assert error.std() == pytest.approx(0.01, rel=0.1)
    acceleration = run.extra["ax_imu"] - (run.zeta_dot[:, 0] - run.zeta[:, 1] * run.zeta[:, 2])
    assert acceleration.std() == pytest.approx(0.05, rel=0.1)
    assert (run.extra["tau_w_2_measured"] - run.extra["tau_w_2"]).std() == pytest.approx(
        0.02, rel=0.1)
    assert (run.extra["v_measured"] - run.zeta[:, 1]).std() == pytest.approx(0.02, rel=0.1)
    assert (run.extra["psi_measured"] - run.eta[:, 2]).std() == pytest.approx(0.003, rel=0.1)
    again = sensed({"seed": 5, "torque_noise": 0.02})
    other = sensed({"seed": 6, "torque_noise": 0.02})
    first = sensed({"seed": 5, "torque_noise": 0.02})
    assert np.array_equal(again.extra["tau_w_1_measured"], first.extra["tau_w_1_measured"])
    assert not np.array_equal(again.extra["tau_w_1_measured"], other.extra["tau_w_1_measured"])


def test_bad_sensor_blocks_are_refused_by_key():
    for sensors, changes, expected in [
        ({"torque_noise": -1.0}, {}, "sensors.torque_noise: got -1.0"),
        ({"encoder": {"resolution": 0}}, {}, "sensors.encoder.resolution"),
        ({"encoder": {"resolution": 100, "radius_error": 0.7}}, {}, "sensors.encoder.radius_error"),
        ({"velocity_noise": [0.1, 0.1]}, {}, "sensors.velocity_noise"),
        ({"current_noise": 0.1}, {}, "sensors.current_noise"),
        ({"encoder": {"resolution": 100}}, {"wheels": None, "input": {"wrench": [1, 0, 0]}},
         "sensors.encoder"),
        ({"camera": True}, {}, "sensors.camera"),
    ]:
        scenario = {**BASE, "sensors": sensors, **changes}
        scenario = {k: v for k, v in scenario.items() if v is not None}
        with pytest.raises(ConfigError) as refused:
            prepare_run(scenario)
        assert expected in str(refused.value), (sensors, str(refused.value))
    with pytest.raises(ConfigError, match="seed"):
        Sensors(seed=-1)


def test_identify_fits_the_measured_columns_when_asked(tmp_path):
    path = tmp_path / "sensed.yaml"
    path.write_text(yaml.safe_dump({**BASE, "sensors": {"seed": 2, "torque_noise": 0.005},
                                    "simulation": {**BASE["simulation"], "duration": 12.0}}))
    out = tmp_path / "run"
    assert invoke("run", path, "--out", out, "--no-animation", "--no-figures",
                  "--quiet").exit_code == 0
    result = invoke("identify", out / "trajectory.csv", "--measured", "--out",
                    tmp_path / "id", "--bootstrap", "0")
    assert result.exit_code == 0, result.output
    record = json.loads((tmp_path / "id" / "identification.json").read_text())
    assert any("tau_w_1 <- tau_w_1_measured" in note for note in record["notes"])
    for key, true in (("mass", 8.0), ("inertia", 0.15)):
        low, high = record[key]["ci95"]
        assert low <= true <= high and high - low > 1e-6      # noisy, and still covered
