"""The models: one way to run each, and every option honoured or refused by name."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import OFFSET_ROBOT, assert_config_error
from wmrsim import ConfigError, Robot
from wmrsim.physics.skid_steer import SkidFriction
from wmrsim.physics.wheels import differential, mecanum_4, skid_steer_4
from wmrsim.sim.integrators import METHODS
from wmrsim.sim.models import (
    DifferentialDrive,
    HolonomicDrive,
    RigidBody,
    SimulationOptions,
    SkidSteer,
)

#: One of each model, all with friction and offsets in the centre of mass.
MODELS = {
    "rigid body": lambda: RigidBody(OFFSET_ROBOT, [1.0, 0.5, 0.2]),
    "holonomic": lambda: HolonomicDrive(OFFSET_ROBOT, mecanum_4(), [0.05, 0.1, 0.05, 0.0]),
    "skid-steer": lambda: SkidSteer(Robot(mass=20.0, inertia=0.8, com=(0.05, 0.02),
                                          viscous=0.5), skid_steer_4(), [0.5, 0.6, 0.6, 0.5],
                                    SkidFriction(smoothing=0.1)),  # dt = 0.01 s resolves it
    "differential": lambda: DifferentialDrive(OFFSET_ROBOT, differential(), [0.2, 0.3]),
}
#: Options a model refuses, by model: option -> value.
REFUSED = {"differential": {"frame": "inertial"}}  # wheel torque schedules run compiled
OPTIONS = [{"method": method} for method in METHODS] + [
    {"frame": "inertial", "method": "rk4"},
    {"implicit_damping": True, "method": "semi-implicit-euler"},
    {"implicit_damping": True, "method": "euler"},
    {"engine": "compiled", "method": "rk4"},
    {"engine": "python", "method": "rk4"},
    {"output_dt": 0.05, "method": "rk4"},
    {"rtol": 1e-4, "atol": 1e-6, "method": "rk45"},
]


def option_id(options: dict) -> str:
    return ",".join(f"{key}={value}" for key, value in options.items())


@pytest.mark.parametrize("options", OPTIONS, ids=option_id)
@pytest.mark.parametrize("name", sorted(MODELS))
def test_every_option_is_honoured_or_refused_by_name(name, options):
    model = MODELS[name]()
    settings = SimulationOptions(duration=1.0, dt=0.01, **options)
    refused = {key: value for key, value in REFUSED.get(name, {}).items()
               if options.get(key) == value}
    if refused:
        with pytest.raises(ConfigError) as caught:
            model.simulate(options=settings)
        assert caught.value.path in refused and model.label in str(caught.value)
        return
    run = model.simulate(options=settings)
    assert run.t[-1] == 1.0 and np.all(np.isfinite(run.zeta))
    assert run.frame == settings.frame
    if "output_dt" in options:
        assert len(run) == 21
    if options.get("engine") == "compiled":
        assert "compiled" in run.message


def test_the_inertial_frame_gives_the_body_frame_s_trajectory_for_every_wrench_model():
    for name in ("rigid body", "holonomic", "skid-steer"):
        model = MODELS[name]()
        body = model.simulate(options=SimulationOptions(duration=2.0, dt=1e-3, method="rk4"))
        inertial = model.simulate(options=SimulationOptions(duration=2.0, dt=1e-3, method="rk4",
                                                            frame="inertial"))
        np.testing.assert_allclose(inertial.eta, body.eta, atol=1e-9, err_msg=name)


def differential_error(**options):
    """Equal torques on a differential drive: u = (F/b)(1 - exp(-b t / m)), F = 2 tau / r_w."""
    robot = Robot(mass=10.0, inertia=0.2, viscous=(0.5, 0.5, 0.3))
    model = DifferentialDrive(robot, differential(wheel_radius=0.1), [0.2, 0.2])
    run = model.simulate(options=SimulationOptions(duration=10.0, **options))
    u = 4.0 / 0.5 * (1 - np.exp(-0.5 * run.t / 10.0))
    return np.abs(run.zeta[:, 0] - u).max()


def test_the_differential_drive_takes_its_tolerances_from_the_options():
    tight = differential_error(dt=0.01, method="rk45", rtol=1e-10, atol=1e-12)
    loose = differential_error(dt=0.01, method="rk45", rtol=1e-3, atol=1e-6)
    assert tight < 1e-8 < loose  # before, its tolerances were fixed and the options ignored


def test_the_differential_drive_integrates_stiff_friction_implicitly_when_asked():
    """b/m = 40 /s at dt = 0.1 s: explicit Euler grows by |1 - 4| a step, implicit settles."""
    robot = Robot(mass=1.0, inertia=0.05, viscous=(40.0, 40.0, 8.0))
    model = DifferentialDrive(robot, differential(wheel_radius=0.1), [0.2, 0.2])
    steady = 4.0 / 40.0
    implicit = model.simulate(options=SimulationOptions(duration=5.0, dt=0.1,
                                                        implicit_damping=True))
    np.testing.assert_allclose(implicit.zeta[-1], [steady, 0.0, 0.0], atol=1e-12)
    with pytest.warns(UserWarning, match="large for the friction"):
        explicit = model.simulate(options=SimulationOptions(duration=1.0, dt=0.1,
                                                            method="euler"))
    assert np.abs(explicit.zeta[:, 0] - steady).max() > 10 * steady


@pytest.mark.parametrize(("data", "path", "words"), [
    ({"wheels": {"layout": "differential"}, "simulation": {"frame": "inertial"}},
     "simulation.frame", "for the differential drive"),
    ({"wheels": {"layout": "mecanum-4"}, "input": {"wheel_torques": [1, 1, 1, 1]},
      "simulation": {"method": "rk45"}}, None, None),
    ({"wheels": {"layout": "differential"}, "initial": {"velocity": [1, 0.5, 0]}},
     "initial.velocity[1]", "do not slide sideways"),
])
def test_scenario_options_reach_the_model_and_its_refusals_name_the_key(data, path, words):
    if path is None:
        from wmrsim.io.scenario import build_run, parse_scenario

        run = build_run(parse_scenario(data))
        assert run.options.method == "rk45" and run.model.label == "the holonomic wheel drive"
        return
    assert_config_error(data, path, words)
