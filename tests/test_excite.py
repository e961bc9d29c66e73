"""Excitation design: the inputs keep their limits, the design's regressor is better
conditioned than its start, and driving the designed inputs gives a log that identifies
the robot."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from tests.conftest import invoke

import wmrsim
from wmrsim.errors import ConfigError
from wmrsim.studies.excite import design_excitation

ROBOT = wmrsim.Robot(mass=8.0, inertia=0.15, com=(0.06, -0.03), viscous=(0.4, 0.5, 0.08))
LAYOUT = wmrsim.differential(0.15, 0.05, wheel_inertia=2e-4)


def test_the_design_keeps_its_limits_and_improves_on_its_start():
    design = design_excitation(ROBOT, LAYOUT, limits=[0.5, 0.4], speed_limit=30.0,
                               duration=10.0, harmonics=3, evaluations=40)
    # each channel peaks at its limit (scaled down together if the wheels ran too fast)
    assert np.abs(design.inputs).max(axis=0) == pytest.approx(design.limits, rel=1e-12)
    assert design.limits[0] / design.limits[1] == pytest.approx(0.5 / 0.4)
    assert np.all(design.limits <= [0.5, 0.4])
    assert design.peak_speed <= 30.0 * (1 + 1e-9)
    assert design.condition <= design.start_condition
    assert design.inputs[0].tolist() == [0.0, 0.0]          # it starts from rest
    assert design.table().shape == (1001, 3) and design.columns == ("tau_w_1", "tau_w_2")
    # the spectrum holds only the harmonics of 1 / duration, up to the third
    spectrum = np.abs(np.fft.rfft(design.inputs[:-1], axis=0))
    assert spectrum[4:].max() < 1e-9 * spectrum[1:4].max()


def test_a_free_body_gets_a_wrench_and_a_speed_limit_scales_it_down():
    body = wmrsim.Robot(mass=10.0, inertia=0.2, com=(0.05, 0.02), viscous=0.5)
    free = design_excitation(body, None, limits=[5.0, 5.0, 1.0], duration=10.0, harmonics=3,
                             evaluations=30)
    slow = design_excitation(body, None, limits=[5.0, 5.0, 1.0], speed_limit=0.5 * free
                             .peak_speed, duration=10.0, harmonics=3, evaluations=30)
    assert free.columns == ("Fx", "Fy", "Mz")
    assert slow.peak_speed <= 0.5 * free.peak_speed * (1 + 1e-9)
    assert np.all(slow.limits <= free.limits)


def test_bad_designs_are_refused_by_name():
    for kwargs, expected in [({"limits": -1.0}, "limits"), ({"limits": [1.0, 2.0, 3.0]},
                                                             "one per wheel"),
                             ({"harmonics": 0}, "harmonics"), ({"evaluations": 5},
                                                               "evaluations"),
                             ({"base_frequency": 20.0}, "a quarter of the rate"),
                             ({"duration": float("nan")}, "duration")]:
        with pytest.raises(ConfigError, match=expected):
            design_excitation(ROBOT, LAYOUT, **{"limits": 0.5, **kwargs})


def test_the_written_excitation_drives_a_log_that_identifies_the_robot(tmp_path):
    scenario = {"name": "bot", "robot": {"mass": 8.0, "inertia": 0.15, "com": [0.06, -0.03]},
                "friction": {"viscous": [0.4, 0.5, 0.08]},
                "wheels": {"layout": "differential", "half_track": 0.15,
                           "wheel_radius": 0.05, "wheel_inertia": 2e-4},
                "input": {"wheel_torques": [0.1, 0.1]}}
    path = tmp_path / "bot.yaml"
    path.write_text(yaml.safe_dump(scenario))
    out = tmp_path / "excitation"
    result = invoke("excite", path, "--limits", "0.5", "--speed-limit", "40", "--duration",
                    "10", "--harmonics", "3", "--evaluations", "30", "--out", out)
    assert result.exit_code == 0, result.output
    record = json.loads((out / "excitation.json").read_text())
    assert record["peak_inputs"] == pytest.approx([0.5, 0.5]) and record["peak_speed"] <= 40
    run = tmp_path / "run"
    assert invoke("run", out / "excitation.yaml", "--out", run, "--no-animation",
                  "--no-figures", "--quiet").exit_code == 0
    found = invoke("identify", run / "trajectory.csv", "--out", tmp_path / "id",
                   "--bootstrap", "0")
    assert found.exit_code == 0, found.output
    identified = json.loads((tmp_path / "id" / "identification.json").read_text())
    assert identified["mass"]["value"] == pytest.approx(8.0, rel=1e-4)
    assert identified["com"]["value"] == pytest.approx([0.06, -0.03], rel=1e-4)
    for options, expected in [([], "SCENARIO: got None"),
                              ([str(path), "--layout", "differential"], "no robot options"),
                              (["--layout", "skid-steer-4", "--limits", "1"],
                               "differential, omni-3 or mecanum-4"),
                              ([str(path), "--limits", "a,b"], "numbers separated by commas"),
                              ([str(path)], "--limits")]:
        refused = invoke("excite", *options, "--out", tmp_path / "x")
        assert refused.exit_code == 2, (options, refused.output)
        assert expected in refused.stderr, (options, refused.stderr)


def test_the_search_reports_its_progress_up_to_its_budget():
    from wmrsim import Robot
    from wmrsim.physics.wheels import differential
    from wmrsim.studies.excite import design_excitation

    seen = []
    design = design_excitation(Robot(mass=12.0, inertia=0.4), differential(0.2, 0.05),
                               limits=0.3, duration=4.0, rate=50.0, evaluations=30,
                               progress=lambda done, total: seen.append((done, total)))
    assert seen[0] == (1, 30) and seen[-1][0] == min(design.evaluations, 30)
    assert all(total == 30 for _, total in seen)
    assert [done for done, _ in seen] == sorted(done for done, _ in seen)  # never backwards
