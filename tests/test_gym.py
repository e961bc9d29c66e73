"""The Gymnasium environments: the API checker, the physics against simulate, the vector
environment against SyncVectorEnv of the single one, seeding, randomisation, rewards, ends,
bad input, and the Stable-Baselines3 adapter."""

from __future__ import annotations

import math
import os
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from scipy import stats

import wmrsim.gym
from wmrsim import ConfigError, Reference, Robot
from wmrsim.control.references import Circle, Line
from wmrsim.gym import WheeledRobotEnv, WheeledRobotVectorEnv
from wmrsim.gym.fleet import (
    FREE_LIMITS,
    PRESET_DRIVES,
    Fleet,
    FleetConfig,
    episode_uniforms,
    fleet_parameters,
)
from wmrsim.gym.kernel import STATE_LIMITS
from wmrsim.physics.skid_steer import SkidFriction
from wmrsim.physics.wheels import preset
from wmrsim.sim.models import (
    DifferentialDrive,
    HolonomicDrive,
    RigidBody,
    SimulationOptions,
    SkidSteer,
)

LAYOUTS = ("differential", "free", "omni-3", "mecanum-4", "skid-steer-4")
RANDOM = {"mass": [8.0, 12.0], "inertia": [0.2, 0.4], "com_x": [-0.05, 0.05],
          "com_y": [-0.03, 0.03], "viscous": [0.5, 1.5]}


def layout_of(name):
    limit, inertia = PRESET_DRIVES[name]
    return preset(name, torque_limit=limit, wheel_inertia=inertia)


@pytest.mark.parametrize("task", ["reach", "track"])
@pytest.mark.parametrize("layout", LAYOUTS)
def test_every_layout_and_task_passes_gymnasiums_checker_without_a_warning(layout, task):
    env = gymnasium.make(wmrsim.gym.ENV_ID, layout=layout, task=task, randomize=RANDOM)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_the_defaults_make_a_differential_drive_reaching_a_pose():
    env = gymnasium.make(wmrsim.gym.ENV_ID)
    assert env.action_space == gymnasium.spaces.Box(-1, 1, (2,), np.float32)
    assert env.observation_space.shape == (10,) and env.observation_space.dtype == np.float32
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space and info == {"reached": False, "diverged": False,
                                                     "time": 0.0}
    low, high = env.unwrapped.config.goal_distance
    assert low <= math.hypot(obs[0], obs[1]) <= high   # the goal, in the robot's axes


def test_the_module_path_form_imports_the_package_itself():
    env = gymnasium.make("wmrsim.gym:wmrsim/WheeledRobot-v0", layout="free")
    assert isinstance(env.unwrapped, WheeledRobotEnv) and env.action_space.shape == (3,)
    vec = gymnasium.make_vec(wmrsim.gym.ENV_ID, num_envs=3,
                             vectorization_mode="vector_entry_point")
    assert isinstance(vec.unwrapped, WheeledRobotVectorEnv) and vec.num_envs == 3
    assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP


# ---- the physics, against simulate -------------------------------------------------------

def model_of(layout_name, robot, torques, friction=None):
    if layout_name == "free":
        return RigidBody(robot, np.asarray(torques) * FREE_LIMITS)
    layout = layout_of(layout_name)
    torques = np.asarray(torques) * layout.torque_limits
    if layout_name == "differential":
        return DifferentialDrive(robot, layout, torques)
    if layout_name == "skid-steer-4":
        return SkidSteer(robot, layout, torques, friction)
    return HolonomicDrive(robot, layout, torques)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_held_actions_move_the_robot_as_simulate_does(layout):
    """A randomised robot holding one action for 50 control periods ends where
    ``simulate`` of its own model with those torques (rk4, dt = 1 ms, the Python engine)
    ends: an independent code path, to 1e-9."""
    env = WheeledRobotEnv(layout=layout, randomize=RANDOM)
    env.reset(seed=3)
    fleet = env.fleet
    start = fleet.state[:, 0].copy()
    action = np.linspace(0.9, -0.6, env.action_space.shape[0]).astype(np.float32)
    for _ in range(50):
        env.step(action)
    friction = SkidFriction(float(fleet.mu[0])) if layout == "skid-steer-4" else None
    model = model_of(layout, fleet.robot(0), action.astype(float), friction)
    run = model.simulate(start[:3], start[3:], SimulationOptions(
        duration=0.5, dt=0.001, method="rk4", engine="python"))
    expected = np.concatenate([run.eta[-1], run.zeta[-1]])
    np.testing.assert_allclose(fleet.state[:, 0], expected, rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("layout", ["differential", "omni-3", "mecanum-4", "skid-steer-4"])
def test_the_fleets_parameter_rows_are_the_models_kernel_rows(layout):
    robot = Robot(mass=9.0, inertia=0.25, com=(0.04, -0.02), viscous=(0.4, 0.6, 0.05))
    model = model_of(layout, robot, np.zeros(len(layout_of(layout))))
    kind = {"differential": "differential", "skid-steer-4": "skid-steer"}.get(layout,
                                                                             "holonomic")
    from wmrsim.physics.drivetrain import drive_inertia

    rows = fleet_parameters(kind, np.array([9.0]), np.array([0.25]), np.array([[0.04, -0.02]]),
                            np.array([[0.4, 0.6, 0.05]]), drive_inertia(layout_of(layout)))
    np.testing.assert_allclose(rows[0], model.kernel_spec().parameters, rtol=1e-12,
                               atol=1e-15)


def test_a_skid_steers_tyres_are_its_models_with_the_drawn_loads_and_mu():
    fleet = Fleet(FleetConfig(layout="skid-steer-4", randomize=dict(RANDOM, mu=[0.4, 0.9])), 5)
    fleet.seed(np.arange(5))
    fleet.reset()
    for i in range(5):
        model = SkidSteer(fleet.robot(i), layout_of("skid-steer-4"), np.zeros(4),
                          SkidFriction(float(fleet.mu[i])))
        np.testing.assert_allclose(fleet.tyres[i], model.kernel_spec().tyres, rtol=1e-12)


# ---- the vector environment --------------------------------------------------------------

def sync_of(n, **settings):
    return SyncVectorEnv([lambda: WheeledRobotEnv(**settings) for _ in range(n)])


@pytest.mark.parametrize("settings", [
    {"layout": "differential", "task": "reach", "time_limit": 0.3, "randomize": RANDOM},
    {"layout": "mecanum-4", "task": "track", "time_limit": 0.4, "lost_distance": 0.25,
     "start_error": (0.15, 0.3)},
])
def test_the_native_vector_env_lives_the_episodes_of_syncvectorenv_of_the_single_env(settings):
    """130 robots (two blocks, one partial) against Gymnasium's SyncVectorEnv of 130
    single environments, seeded alike, through autoresets: the same observations, rewards
    and ends (NextStep mode on both)."""
    n = 130
    native = WheeledRobotVectorEnv(num_envs=n, **settings)
    sync = sync_of(n, **settings)
    obs_a, _ = native.reset(seed=11)
    obs_b, _ = sync.reset(seed=11)
    np.testing.assert_allclose(obs_a, obs_b, rtol=1e-6, atol=1e-6)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(60):
        action = rng.uniform(-1.2, 1.2, native.action_space.shape).astype(np.float32)
        a = native.step(action)
        b = sync.step(action)
        np.testing.assert_allclose(a[0], b[0], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(a[1], b[1], rtol=1e-7, atol=1e-9)
        np.testing.assert_array_equal(a[2], b[2])
        np.testing.assert_array_equal(a[3], b[3])
        ended += int(np.sum(a[2] | a[3]))
    assert ended >= n  # every robot ended at least one episode on the way


def test_same_step_mode_returns_the_reset_and_keeps_the_final_observation():
    env = WheeledRobotVectorEnv(num_envs=4, autoreset_mode="SameStep", time_limit=0.05)
    env.reset(seed=0)
    zero = np.zeros((4, 2), np.float32)
    for _ in range(4):
        obs, reward, terminated, truncated, info = env.step(zero)
        assert not truncated.any() and "final_obs" not in info
    before = env.fleet.state.copy()
    obs, reward, terminated, truncated, info = env.step(zero)
    assert truncated.all() and info["_final_obs"].all()
    assert np.all(info["final_info"]["time"] == pytest.approx(0.05))
    assert np.all(info["time"] == 0.0) and not np.allclose(env.fleet.state, before)
    assert not np.array_equal(info["final_obs"], obs)   # the reset observation is returned


def test_disabled_mode_resets_only_the_masked_environments():
    env = WheeledRobotVectorEnv(num_envs=3, autoreset_mode=AutoresetMode.DISABLED)
    obs, _ = env.reset(seed=5)
    env.step(np.ones((3, 2), np.float32))
    moved = env.fleet.state.copy()
    again, _ = env.reset(options={"reset_mask": np.array([False, True, False])})
    np.testing.assert_array_equal(env.fleet.state[:, [0, 2]], moved[:, [0, 2]])
    assert env.fleet.steps.tolist() == [1, 0, 1]
    assert not np.array_equal(again[1], obs[1])  # its second episode, a new goal


def test_seeds_make_episodes_repeat_and_differ():
    env = WheeledRobotEnv(randomize=RANDOM)
    first = env.reset(seed=7)[0]
    assert np.array_equal(env.reset(seed=7)[0], first)
    assert not np.array_equal(env.reset(seed=8)[0], first)
    following = env.reset()[0]
    env.reset(seed=8)
    assert np.array_equal(env.reset()[0], following)  # the stream after a seed repeats


def test_episode_draws_are_uniform_and_independent_of_the_fleets_size():
    u = episode_uniforms(np.arange(20000), np.zeros(20000), 3)
    for column in u.T:
        assert stats.kstest(column, "uniform").pvalue > 1e-3
    assert abs(np.corrcoef(u[:, 0], u[:, 1])[0, 1]) < 0.05
    np.testing.assert_array_equal(episode_uniforms([5], [2], 3),
                                  episode_uniforms(np.arange(10), np.full(10, 2), 3)[5:6])


def test_randomised_parameters_cover_their_ranges_uniformly():
    fleet = Fleet(FleetConfig(randomize=RANDOM), 4000)
    fleet.seed(np.arange(4000))
    fleet.reset()
    for values, (low, high) in ((fleet.mass, RANDOM["mass"]), (fleet.com[:, 0], RANDOM["com_x"]),
                                (fleet.inertia, RANDOM["inertia"])):
        assert low <= values.min() and values.max() <= high
        assert stats.kstest(values, "uniform", args=(low, high - low)).pvalue > 1e-3


# ---- rewards and ends --------------------------------------------------------------------

def test_the_reach_rewards_telescope_to_the_potentials_change():
    """Reach shaping: the return is ``Phi_T - Phi_0 - w_a dt sum(mean a^2)`` (+ bonus)."""
    env = WheeledRobotEnv(layout="omni-3", effort_weight=0.3, time_limit=0.5)
    obs, _ = env.reset(seed=2)

    def potential(o):
        return -(math.hypot(o[0], o[1]) + 0.5 * 0.5 * (1.0 - o[3]))

    rng = np.random.default_rng(1)
    total = effort = 0.0
    start = potential(obs)
    done = False
    while not done:
        action = rng.uniform(-1, 1, 3).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        effort += float(np.mean(action.astype(float) ** 2))
        done = terminated or truncated
    assert truncated and not info["reached"]
    assert total == pytest.approx(potential(obs) - start - 0.3 * 0.01 * effort, abs=2e-6)


def test_a_free_body_under_a_pd_law_reaches_its_goal_and_earns_the_bonus():
    env = WheeledRobotEnv(layout="free", tolerance=(0.05, 0.2))
    obs, _ = env.reset(seed=4)
    for _ in range(1000):
        e_x, e_y, sin_e, _, u, v, r = obs[:7]
        wrench = np.array([40 * e_x - 20 * u, 40 * e_y - 20 * v, 3 * sin_e - 0.8 * r])
        obs, reward, terminated, truncated, info = env.step(
            (wrench / FREE_LIMITS).astype(np.float32))
        if terminated or truncated:
            break
    assert terminated and info["reached"] and not truncated
    assert math.hypot(obs[0], obs[1]) <= 0.05 and obs[3] >= math.cos(0.2)
    assert reward > 0.9  # the bonus of 1, less the last step's shaping and effort


def test_track_rewards_follow_the_distance_and_straying_ends_the_episode():
    env = WheeledRobotEnv(layout="free", task="track", reference="circle", lost_distance=0.5,
                          start_error=(0.0, 0.0))
    obs, _ = env.reset(seed=0)
    assert math.hypot(obs[0], obs[1]) < 1e-12 and obs[3] == pytest.approx(1.0)
    obs, reward, terminated, _, _ = env.step(np.zeros(3, np.float32))
    d = math.hypot(obs[0], obs[1])
    assert 0 < d < 0.01 and reward == pytest.approx(0.01 * (1 - d / 0.5 - 0.5 * 0.5 * (1 - obs[3])),
                                                    rel=1e-5)
    for _ in range(500):
        obs, reward, terminated, truncated, _ = env.step(np.array([-1, 1, 0], np.float32))
        if terminated:
            break
    assert terminated and math.hypot(obs[0], obs[1]) > 0.5


@pytest.mark.parametrize("n", [1, 20], ids=["per-robot kernel", "block kernel"])
def test_a_diverging_robot_ends_its_episode_with_a_finite_observation(n):
    """rk4 on friction of 1000 /s with 10 ms steps is unstable: the state grows without
    bound; the episode ends with the penalty and the last good observation (a fleet of one
    integrates robot by robot, one of 20 in a block of the SIMD kernel)."""
    robot = Robot(mass=1.0, inertia=0.01, viscous=1000.0)
    env = WheeledRobotVectorEnv(num_envs=n, autoreset_mode="Disabled", layout="free",
                                robot=robot, substeps=1, divergence_penalty=5.0)
    env.reset(seed=0)
    steps = 0
    terminated = np.zeros(n, dtype=bool)
    while not terminated.all() and steps < 200:
        obs, reward, terminated, truncated, info = env.step(np.ones((n, 3), np.float32))
        assert np.isfinite(obs).all() and obs in env.observation_space
        steps += 1
    assert info["diverged"].all() and np.all(reward == -5.0) and steps < 50
    assert np.all(np.abs(env.fleet.state) <= np.array(STATE_LIMITS)[:, None])


@pytest.mark.parametrize("n", [1, 20], ids=["per-robot kernel", "block kernel"])
def test_a_fast_spinner_is_integrated_with_the_wide_rotation(n):
    """A light free body spun hard turns more than the short series' 0.125 rad in a stage:
    in a block it is stepped again with the wide rotation, and its state still matches
    simulate."""
    robot = Robot(mass=5.0, inertia=0.0005)
    env = WheeledRobotVectorEnv(num_envs=n, layout="free", robot=robot)
    env.reset(seed=1)
    start = env.fleet.state[:, 0].copy()
    for _ in range(30):
        env.step(np.tile([0.0, 0.0, 1.0], (n, 1)).astype(np.float32))
    assert env.fleet.state[5, 0] > 300  # rad/s: over 0.15 rad in half a millisecond
    run = model_of("free", robot, [0.0, 0.0, 1.0]).simulate(
        start[:3], start[3:], SimulationOptions(duration=0.3, dt=0.001, method="rk4",
                                                engine="python"))
    np.testing.assert_allclose(env.fleet.state[:, 0],
                               np.concatenate([run.eta[-1], run.zeta[-1]]), rtol=1e-9)


@pytest.mark.parametrize("layout", ["differential", "mecanum-4"])
def test_a_block_fleet_moves_its_robots_as_simulate_does(layout):
    """The block path (20 robots) against simulate, as the single environment's path is."""
    env = WheeledRobotVectorEnv(num_envs=20, autoreset_mode="Disabled", layout=layout,
                                randomize=RANDOM)
    env.reset(seed=9)
    start = env.fleet.state[:, 7].copy()
    action = np.linspace(0.8, -0.5, env.single_action_space.shape[0]).astype(np.float32)
    for _ in range(40):
        env.step(np.tile(action, (20, 1)))
    run = model_of(layout, env.fleet.robot(7), action.astype(float)).simulate(
        start[:3], start[3:], SimulationOptions(duration=0.4, dt=0.001, method="rk4",
                                                engine="python"))
    np.testing.assert_allclose(env.fleet.state[:, 7],
                               np.concatenate([run.eta[-1], run.zeta[-1]]), rtol=1e-9,
                               atol=1e-11)


# ---- bad input ---------------------------------------------------------------------------

@pytest.mark.parametrize(("settings", "named"), [
    ({"layout": "tricycle"}, "layout"),
    ({"task": "park"}, "task"),
    ({"time_limt": 5.0}, "time_limt"),
    ({"randomize": {"mass": [-1.0, 2.0]}}, "randomize.mass"),
    ({"randomize": {"mass": [3.0, 2.0]}}, "randomize.mass"),
    ({"randomize": {"masss": [1.0, 2.0]}}, "randomize.masss"),
    ({"randomize": {"com_x": [0.0, float("nan")]}}, "randomize.com_x"),
    ({"randomize": {"mu": [0.5, 0.8]}}, "randomize.mu"),
    ({"layout": "skid-steer-4", "randomize": {"com_x": [-0.5, 0.0]}}, "randomize.com_x"),
    ({"control_period": 0.0}, "control_period"),
    ({"substeps": 2.5}, "substeps"),
    ({"time_limit": 1e12}, "time_limit"),
    ({"tolerance": (0.0, 0.1)}, "tolerance"),
    ({"robot": "heavy"}, "robot"),
    ({"task": "track", "reference": "spiral"}, "reference"),
    ({"task": "track", "reference": Reference(Circle(), heading="hold")}, "reference"),
    ({"layout": preset("mecanum-4")}, "layout"),
    ({"friction": SkidFriction(mu=0.8)}, "friction"),
    ({"time_limit": [1, [2, 3]]}, "time_limit"),
    ({"tolerance": [1, [2, 3]]}, "tolerance"),
    ({"randomize": {"mass": [1, [2, 3]]}}, "randomize.mass"),
    ({"task": np.array(["reach", "track"])}, "task"),
    ({"task": "track", "start_window": 1e308}, "start_window"),
    ({"goal_distance": (1.0, 1e308)}, "goal_distance"),
    ({"task": "track", "start_error": (1e308, 0.0)}, "start_error"),
    ({"task": "track", "start_error": (0.0, 10.0)}, "start_error"),
    ({"task": "track", "layout": "omni-3", "reference": Reference(Circle(radius=1e9))},
     "reference"),
    ({"task": "track", "layout": "omni-3", "reference": Reference(Circle(radius=1e-3,
                                                                        rate=1e6))},
     "reference"),
    ({"control_period": 1e308}, "control_period"),
    ({"lost_distance": 1e-320}, "lost_distance"),
    ({"layout": "skid-steer-4", "robot": Robot(mass=1e200, inertia=0.3, com=(0.05, 0.0))},
     "robot"),
    ({"layout": "skid-steer-4", "randomize": {"mass": [1e200, 1e200]}}, "randomize.mass"),
    ({"layout": "free", "randomize": {"mass": [1e-320, 1e-320]}}, "randomize.mass"),
    ({"layout": "skid-steer-4", "robot": Robot(mass=10.0, inertia=0.3, com=(5.0, 3.0))},
     "robot"),
])
def test_bad_settings_are_refused_by_name(settings, named):
    with pytest.raises(ConfigError) as caught:
        WheeledRobotEnv(**settings)
    assert caught.value.path == named


def test_a_holonomic_robot_may_track_a_reference_with_a_held_heading():
    env = WheeledRobotEnv(layout="omni-3", task="track",
                          reference=Reference(Line(speed=0.5), heading="hold",
                                              hold=1.0))
    obs, _ = env.reset(seed=0)
    assert obs[7] == pytest.approx(0.5 * math.cos(1.0)) and obs[8] == pytest.approx(
        -0.5 * math.sin(1.0))


@pytest.mark.parametrize(("action", "named"), [
    (np.array([np.nan, 0.0]), "action[0]"),
    (np.array([0.0, np.inf]), "action[1]"),
    (np.zeros(3), "action"),
    (np.array(["a", "b"]), "action"),
    ([0.5, [0.3]], "action"),
])
def test_bad_actions_are_refused_by_name_and_move_nothing(action, named):
    env = WheeledRobotEnv()
    env.reset(seed=0)
    before = env.fleet.state.copy()
    with pytest.raises(ConfigError) as caught:
        env.step(action)
    assert caught.value.path == named
    np.testing.assert_array_equal(env.fleet.state, before)


@pytest.mark.parametrize("dtype", [np.float16, ">f8", np.longdouble, np.int64])
def test_actions_of_any_real_dtype_act_as_their_float64_values(dtype):
    a, b = WheeledRobotEnv(), WheeledRobotEnv()
    a.reset(seed=0)
    b.reset(seed=0)
    action = np.array([1, -1]).astype(dtype)
    np.testing.assert_array_equal(a.step(action)[0], b.step(action.astype(float))[0])


def test_copies_and_pickles_of_an_env_live_its_episodes():
    import copy
    import pickle

    env = WheeledRobotEnv(layout="skid-steer-4", randomize=RANDOM)
    env.reset(seed=0)
    for twin in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        np.testing.assert_array_equal(twin.reset(seed=3)[0], env.reset(seed=3)[0])
        action = np.full(4, 0.7, np.float32)
        np.testing.assert_array_equal(twin.step(action)[0], env.step(action)[0])


def test_reseeding_some_environments_leaves_the_others_episodes_going_on():
    env = WheeledRobotVectorEnv(num_envs=2, autoreset_mode="Disabled")
    first = env.reset(seed=0)[0]
    env.reset(options={"reset_mask": np.array([False, True])})
    env.reset(seed=[7, 1], options={"reset_mask": np.array([True, False])})
    third = env.reset(options={"reset_mask": np.array([False, True])})[0]
    assert not np.array_equal(third[1], first[1])  # its third episode, not its first again
    assert env.fleet.episodes.tolist() == [1, 3]


def test_a_refused_reset_leaves_the_random_generator_alone():
    env = WheeledRobotVectorEnv(num_envs=3)
    env.reset(seed=5)
    state = env.np_random.bit_generator.state
    with pytest.raises(ConfigError):
        env.reset(seed=99, options={"reset_mask": [1, 0, 1]})
    assert env.np_random.bit_generator.state == state


def test_an_ended_environments_action_is_ignored_in_next_step_mode():
    env = WheeledRobotVectorEnv(num_envs=2, time_limit=0.01)
    env.reset(seed=0)
    env.step(np.zeros((2, 2), np.float32))            # both truncated
    obs, reward, terminated, truncated, _ = env.step(np.full((2, 2), np.nan))
    assert np.isfinite(obs).all() and not truncated.any() and np.all(reward == 0.0)


def test_the_time_limit_truncates_at_the_first_step_at_or_after_it():
    env = WheeledRobotEnv(time_limit=0.025)
    env.reset(seed=0)
    ends = [env.step(np.zeros(2))[3] for _ in range(3)]
    assert ends == [False, False, True]  # 0.03 s, not 0.02 s


def test_out_of_range_actions_are_clipped_to_the_limits():
    a, b = WheeledRobotEnv(), WheeledRobotEnv()
    a.reset(seed=0)
    b.reset(seed=0)
    np.testing.assert_array_equal(a.step(np.array([5.0, -9.0]))[0],
                                  b.step(np.array([1.0, -1.0]))[0])


@pytest.mark.parametrize(("call", "named"), [
    (lambda: WheeledRobotVectorEnv(num_envs=0), "num_envs"),
    (lambda: WheeledRobotVectorEnv(num_envs=2**40), "num_envs"),
    (lambda: WheeledRobotVectorEnv(num_envs=2, autoreset_mode="Later"), "autoreset_mode"),
    (lambda: WheeledRobotVectorEnv(num_envs=2).reset(seed=-1), "seed"),
    (lambda: WheeledRobotVectorEnv(num_envs=2).reset(seed=[1, 2, 3]), "seed"),
    (lambda: WheeledRobotVectorEnv(num_envs=2).reset(options={"reset_mask": [True]}),
     "options.reset_mask"),
    (lambda: WheeledRobotEnv().reset(seed=1.5), "seed"),
    (lambda: WheeledRobotVectorEnv(num_envs=3).reset(seed=[1, [2, 3], 4]), "seed"),
    (lambda: WheeledRobotVectorEnv(num_envs=3).reset(options="x"), "options"),
    (lambda: WheeledRobotEnv().reset(options="x"), "options"),
    (lambda: WheeledRobotEnv().step(np.zeros(2)), "step"),
    (lambda: WheeledRobotVectorEnv(num_envs=2).step(np.zeros((2, 2))), "step"),
])
def test_bad_vector_options_are_refused_by_name(call, named):
    with pytest.raises(ConfigError) as caught:
        call()
    assert caught.value.path == named


# ---- Stable-Baselines3 -------------------------------------------------------------------

def stable_baselines():
    try:
        import stable_baselines3
    except ImportError:
        if os.environ.get("WMRSIM_REQUIRE_SB3"):
            raise
        pytest.skip("Stable-Baselines3 is not installed (pip install 'wmrsim[rl]'); CI "
                    "installs it")
    return stable_baselines3


def test_the_sb3_adapter_steps_like_sb3s_own_dummyvecenv_of_the_single_env():
    stable_baselines()
    from stable_baselines3.common.vec_env import DummyVecEnv

    from wmrsim.gym.sb3 import StableBaselinesVecEnv

    settings = {"layout": "differential", "time_limit": 0.1}
    ours = StableBaselinesVecEnv(num_envs=3, **settings)
    theirs = DummyVecEnv([lambda: WheeledRobotEnv(**settings) for _ in range(3)])
    ours.seed(21)
    theirs.seed(21)
    np.testing.assert_allclose(ours.reset(), theirs.reset(), rtol=1e-6)
    rng = np.random.default_rng(3)
    for _ in range(25):
        action = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        a, b = ours.step(action), theirs.step(action)
        np.testing.assert_allclose(a[0], b[0], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(a[1], b[1], rtol=1e-6, atol=1e-9)
        np.testing.assert_array_equal(a[2], b[2])
        for mine, other in zip(a[3], b[3], strict=True):
            assert mine.keys() == other.keys()
            for key in ("reached", "diverged", "TimeLimit.truncated"):
                assert mine[key] == other[key]
            assert mine["time"] == pytest.approx(other["time"])
            if "terminal_observation" in mine:
                np.testing.assert_allclose(mine["terminal_observation"],
                                           other["terminal_observation"], rtol=1e-6, atol=1e-6)
                assert mine["TimeLimit.truncated"] == other["TimeLimit.truncated"]


def test_the_sb3_adapter_refuses_what_it_cannot_honour():
    stable_baselines()
    from wmrsim.gym.sb3 import StableBaselinesVecEnv

    with pytest.raises(ConfigError) as caught:
        StableBaselinesVecEnv(num_envs=2, autoreset_mode="NextStep")
    assert caught.value.path == "autoreset_mode"
    venv = StableBaselinesVecEnv(num_envs=2)
    with pytest.raises(ConfigError) as caught:
        venv.step_wait()
    assert caught.value.path == "step_wait"
    venv.set_options({"reset_mask": np.array([True, False])})
    with pytest.raises(ConfigError) as caught:
        venv.reset()
    assert caught.value.path == "options"


def test_ppo_trains_on_the_adapter():
    stable_baselines()
    from stable_baselines3 import PPO

    from wmrsim.gym.sb3 import StableBaselinesVecEnv

    venv = StableBaselinesVecEnv(num_envs=8, layout="free")
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0)
    model.learn(512)
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (8, 3)


@pytest.mark.slow
def test_the_training_example_runs_and_reports_its_scores(tmp_path):
    stable_baselines()
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "examples" / "learn_reach.py"
    done = subprocess.run([sys.executable, str(script), "--steps", "1024", "--envs", "8",
                           "--save", str(tmp_path / "policy.zip")], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "before training (zero torques): 0% of 200 episodes" in done.stdout
    assert "after 1,024 steps" in done.stdout and (tmp_path / "policy.zip").is_file()


def test_the_task_kernels_cache_is_stamped_with_what_they_inline():
    """numba keys its cache on kernel.py alone; the guard of sim.kernels, reused, stamps the
    gym kernels' folder with the fingerprint of every module they compile in."""
    import ast
    from pathlib import Path

    from wmrsim.gym import kernel as task_kernel
    from wmrsim.sim import kernels

    folder = kernels.cache_folder(task_kernel.prepare)
    stamp = folder / "wmrsim-kernel.fingerprint"
    assert stamp.read_text() == kernels.source_fingerprint(task_kernel.__file__,
                                                           task_kernel.INLINED_MODULES)
    tree = ast.parse(Path(task_kernel.__file__).read_text())
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                and (node.module or "").startswith("wmrsim")}
    imported |= {f"{node.module}.{alias.name}" for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.module == "wmrsim.sim"
                 for alias in node.names}
    imported.discard("wmrsim.sim")
    assert imported <= set(task_kernel.INLINED_MODULES), imported


@pytest.mark.parametrize("task", ["reach", "track"])
def test_a_rendered_frame_draws_the_robot_where_the_state_puts_it(task):
    from wmrsim.viz.drawing import BODY_COLOUR

    env = WheeledRobotEnv(task=task, render_mode="rgb_array")
    env.reset(seed=3)
    for _ in range(60):
        env.step(np.array([0.6, 0.9]))
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    ax = env._drawer.ax
    x, y, psi = env.fleet.state[:3, 0]
    # a point inside the footprint, a quarter of its length ahead of B (clear of the axes
    # and the centre-of-mass dot): the lecture's yellow, in the canvas's pixel rows
    ahead = np.array([x, y]) + 0.15 * np.array([np.cos(psi), np.sin(psi)]) \
        + 0.1 * np.array([-np.sin(psi), np.cos(psi)])
    column, row = ax.transData.transform(ahead)
    pixel = frame[int(round(400 - row)), int(round(column))]
    yellow = np.array([int(BODY_COLOUR[k:k + 2], 16) for k in (1, 3, 5)])
    assert np.abs(pixel.astype(int) - yellow).max() <= 2, pixel
    assert env.metadata["render_fps"] == pytest.approx(100.0)


def test_render_modes_are_named_and_render_without_one_draws_nothing():
    with pytest.raises(ConfigError, match="render_mode.*'rgb_array'"):
        WheeledRobotEnv(render_mode="human-ish")
    env = WheeledRobotEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode='rgb_array'"):
        assert env.render() is None
    with pytest.raises(ConfigError, match="reset"):
        WheeledRobotEnv(render_mode="rgb_array").render()


def test_a_lost_distance_within_the_start_error_and_a_goal_distance_by_name_are_refused():
    with pytest.raises(ConfigError, match=r"^lost_distance.*0\.2828 m"):
        WheeledRobotEnv(task="track", lost_distance=0.2)
    with pytest.raises(ConfigError, match=r"^goal_distance: got 'far'"):
        gymnasium.make(wmrsim.gym.ENV_ID, goal_distance="far")


def test_the_vector_environment_refuses_a_render_mode_naming_the_single_one():
    with pytest.raises(ConfigError, match=r"^render_mode: got 'rgb_array'.*gymnasium\.make"):
        gymnasium.make_vec(wmrsim.gym.ENV_ID, num_envs=4,
                           vectorization_mode="vector_entry_point", render_mode="rgb_array")
