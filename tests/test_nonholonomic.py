"""Kanayama tracking of a differential drive: the error follows the closed loop's
linearisation, a figure-eight is tracked, a wrong model keeps it bounded, and what a
differential drive cannot follow is refused."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

import wmrsim
from wmrsim.control.nonholonomic import Kanayama, error_dynamics, robot_frame_error
from wmrsim.errors import ConfigError

LAYOUT = wmrsim.differential(half_track=0.2, wheel_radius=0.1, wheel_inertia=0.002)
ROBOT = wmrsim.Robot(mass=10.0, inertia=0.3, com=(0.08, 0.0), viscous=(0.5, 0.0, 0.1))


def errors(controller, run):
    eta_d = controller.reference.sample(run.t)[0]
    return np.array([robot_frame_error(d, e) for d, e in zip(eta_d, run.eta, strict=True)])


@pytest.mark.parametrize("path", [wmrsim.Line(speed=0.8), wmrsim.Circle(radius=2.0, rate=0.4)],
                         ids=["line", "circle"])
def test_the_error_decays_as_the_closed_loop_linearisation_predicts(path):
    """Started on the outer loop's command (no inner transient) with a small offset, the
    error is expm(A t) e0 with A of :func:`error_dynamics` (v_r, w_r constant)."""
    reference = wmrsim.Reference(path)
    controller = Kanayama(ROBOT, LAYOUT, reference, k_x=1.5, k_y=3.0, k_psi=3.0)
    eta_d0 = reference.sample([0.0])[0][0]
    start = eta_d0 + wmrsim.body_to_inertial(eta_d0[2], [0.0, 0.01, 0.0]) * [1, 1, 0] \
        + [0.0, 0.0, 0.01]
    u0, r0 = controller.command(0.0, start)
    run = wmrsim.simulate_differential(ROBOT, LAYOUT, controller, eta0=start,
                                       velocity0=(u0, r0), duration=8.0, dt=0.005)
    e = errors(controller, run)
    v_r = 0.8 if isinstance(path, wmrsim.Line) else 0.8
    w_r = 0.0 if isinstance(path, wmrsim.Line) else 0.4
    a = error_dynamics(v_r, w_r, 1.5, 3.0, 3.0)
    predicted = np.array([expm(a * t) @ e[0] for t in run.t])
    assert np.abs(e - predicted).max() < 0.02 * np.abs(e[0]).max()
    assert np.abs(e[-1]).max() < 0.05 * np.abs(e[0]).max()  # and it has decayed
    assert np.all(np.linalg.eigvals(a).real < 0)


def test_a_figure_eight_is_tracked_and_a_wrong_model_stays_bounded():
    reference = wmrsim.Reference(wmrsim.FigureEight(size=2.0, rate=0.4))
    start = reference.sample([0.0])[0][0] + [0.0, 0.2, 0.1]
    for model, final in ((ROBOT, 1e-3), (wmrsim.Robot(mass=8.0, inertia=0.24, com=(0.08, 0.0),
                                                      viscous=(0.5, 0.0, 0.1)), 0.05)):
        controller = Kanayama(model, LAYOUT, reference)
        run = wmrsim.simulate_differential(ROBOT, LAYOUT, controller, eta0=start,
                                           duration=2 * np.pi / 0.4 * 1.5, dt=0.01)
        e = errors(controller, run)
        late = run.t > 2 * np.pi / 0.4
        assert np.abs(e[late, :2]).max() < final, model
    assert np.abs(run.zeta[:, 1]).max() == 0.0  # the reduced model: never a sideways slip


def test_torques_stay_within_the_limits():
    reference = wmrsim.Reference(wmrsim.Circle(radius=1.0, rate=0.8))
    controller = Kanayama(ROBOT, LAYOUT, reference, limits=0.3)
    run = wmrsim.simulate_differential(ROBOT, LAYOUT, controller, eta0=(0.0, -1.0, 0.0),
                                       duration=3.0, dt=0.01)
    torques = np.column_stack([run.extra["tau_w_1"], run.extra["tau_w_2"]])
    assert np.abs(torques).max() <= 0.3 + 1e-12 and np.isclose(np.abs(torques).max(), 0.3)


def test_what_a_differential_drive_cannot_follow_is_refused():
    held = wmrsim.Reference(wmrsim.Line(speed=0.5), heading="hold", hold=1.0)
    controller = Kanayama(ROBOT, LAYOUT, held)
    with pytest.raises(ConfigError, match="reference.*sideways to its heading at t = 0 s"):
        controller(0.0, np.zeros(3), np.zeros(3))
    with pytest.raises(ConfigError, match="layout"):
        Kanayama(ROBOT, "mecanum-4", held)
    with pytest.raises(ConfigError, match="k_y"):
        Kanayama(ROBOT, LAYOUT, held, k_y=-1.0)
    with pytest.raises(ConfigError, match="limits"):
        Kanayama(ROBOT, LAYOUT, held, limits=[0.1, -0.1])


EXAMPLE = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / \
    "differential-figure-eight.yaml"


def test_the_example_scenario_tracks_its_figure_eight_from_an_offset_start(tmp_path):
    from tests.conftest import invoke

    out = tmp_path / "run"
    result = invoke("run", str(EXAMPLE), "--out", str(out), "--no-animation", "--no-figures",
                    "--quiet")
    assert result.exit_code == 0, result.output
    table = np.loadtxt(out / "tracking.csv", delimiter=",", skiprows=1)
    assert np.abs(table[0, 4:7]).max() > 0.2  # it starts off the path
    late = table[:, 0] > 15.0
    assert np.abs(table[late, 4:7]).max() < 1e-6
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    columns = [header.index("tau_w_1"), header.index("tau_w_2")]
    torques = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1, usecols=columns)
    assert np.abs(torques).max() <= 2.0  # the wheels' torque_limit clips the start
    assert np.isclose(np.abs(torques).max(), 2.0)


def test_kanayama_blocks_are_validated_by_name(tmp_path):
    import yaml
    from tests.conftest import invoke

    base = yaml.safe_load(EXAMPLE.read_text())
    cases = [
        ({"controller": {"type": "kanayama", "kp": 3.0}}, "controller.kp"),
        ({"controller": {"type": "kanayama", "k_y": -1.0}}, "k_y"),
        ({"controller": {"type": "computed-torque", "k_x": 1.0}}, "controller.k_x"),
        ({"wheels": {"layout": "mecanum-4"}}, "controller"),
        ({"wheels": None}, "controller"),
        ({"reference": {"type": "line", "speed": 0.5, "heading": "hold", "hold": 1.0}},
         "reference.*sideways to its heading"),
    ]
    for change, words in cases:
        scenario = {**base, **change}
        if scenario.get("wheels") is None:
            scenario.pop("wheels")
        path = tmp_path / "bad.yaml"
        path.write_text(yaml.safe_dump(scenario))
        result = invoke("check", str(path))
        assert result.exit_code == 2, (change, result.output)
        assert __import__("re").search(words, result.output), (change, result.output)


def test_the_point_offset_law_makes_p_s_error_decay_exactly_as_e_to_the_minus_k_t():
    """Feedback linearisation: with an exact model and the velocities started on their
    command, P's position error is e^(-k t) e0 (the law is exact, not a linearisation)."""
    from wmrsim.control.nonholonomic import PointOffset

    reference = wmrsim.Reference(wmrsim.FigureEight(size=2.0, rate=0.4))
    controller = PointOffset(ROBOT, LAYOUT, reference, offset=0.25, k=1.2)
    start = reference.sample([0.0])[0][0] + [0.1, -0.15, 0.3]
    u0, r0 = controller.command(0.0, start)
    run = wmrsim.simulate_differential(ROBOT, LAYOUT, controller, eta0=start,
                                       velocity0=(u0, r0), duration=6.0, dt=0.005)
    eta_d = reference.sample(run.t)[0]
    target = eta_d[:, :2] + 0.25 * np.column_stack([np.cos(eta_d[:, 2]), np.sin(eta_d[:, 2])])
    error = target - controller.point(run.eta)
    predicted = np.exp(-1.2 * run.t)[:, None] * error[0]
    assert np.abs(error - predicted).max() < 1e-6 * np.abs(error[0]).max() + 1e-9
    with pytest.raises(ConfigError, match="offset"):
        PointOffset(ROBOT, LAYOUT, reference, offset=0.0)
    with pytest.raises(ConfigError, match="k: got -1"):
        PointOffset(ROBOT, LAYOUT, reference, k=-1.0)


FIGURE_EIGHT = wmrsim.Reference(wmrsim.FigureEight(size=2.0, rate=0.4))


def test_feedback_linearisation_makes_the_position_error_a_linear_second_order_system():
    """Oriolo, De Luca and Vendittelli's law with u as the compensator: with an exact model
    and r started on its command, each axis of B's error is expm(A t) (e0, e_dot0) with
    A = [[0, 1], [-k_p, -k_d]], exactly (to the integrator's error)."""
    from wmrsim.control.nonholonomic import FeedbackLinearisation

    controller = FeedbackLinearisation(ROBOT, LAYOUT, FIGURE_EIGHT, k_p=2.0, k_d=2.5)
    start = FIGURE_EIGHT.sample([0.0])[0][0] + [0.15, -0.2, 0.3]
    u0, r0 = controller.command(0.0, start)
    run = wmrsim.simulate_differential(ROBOT, LAYOUT, controller, eta0=start,
                                       velocity0=(u0, r0), duration=6.0, dt=0.002)
    position, velocity = FIGURE_EIGHT.path.derivatives(run.t)[:2]
    e = position - run.eta[:, :2]
    e_dot0 = velocity[0] - u0 * np.array([np.cos(start[2]), np.sin(start[2])])
    a = controller.error_dynamics()
    predicted = np.array([[expm(a * t) @ [e[0, k], e_dot0[k]] for k in range(2)]
                          for t in run.t])[:, :, 0]
    assert np.abs(e - predicted).max() < 1e-6
    assert np.abs(e[-1]).max() < 0.02 * np.abs(e[0]).max()


def test_backstepping_makes_lyapunovs_function_fall_at_the_rate_the_analysis_gives():
    """Fierro and Lewis's law from rest (far from the commanded velocity): V decreases,
    and its measured rate equals -k_x e_x^2 - (v_r k_psi/k_y) sin^2 e_psi - k_v |eps|^2."""
    from wmrsim.control.nonholonomic import Backstepping

    controller = Backstepping(ROBOT, LAYOUT, FIGURE_EIGHT, k_v=6.0)
    start = FIGURE_EIGHT.sample([0.0])[0][0] + [0.1, 0.25, -0.3]
    run = wmrsim.simulate_differential(ROBOT, LAYOUT, controller, eta0=start, duration=8.0,
                                       dt=0.002)
    v = np.array([controller.lyapunov(t, eta, zeta)
                  for t, eta, zeta in zip(run.t, run.eta, run.zeta, strict=True)])
    rate = np.array([controller.lyapunov_rate(t, eta, zeta)
                     for t, eta, zeta in zip(run.t, run.eta, run.zeta, strict=True)])
    measured = np.gradient(v, run.t)
    assert np.all(np.diff(v) <= 1e-12)
    inner = slice(5, -5)
    assert np.abs(measured[inner] - rate[inner]).max() < 1e-4 * np.abs(rate).max()
    assert v[-1] < 1e-3 * v[0]


def test_the_skid_steer_loop_gives_the_asked_accelerations_through_the_tyre_model():
    """At a skidding state, the torques the loop computes, put through the simulated
    skid-steer's own contact forces (skid_steer.contact_forces) and forward dynamics,
    give the (u_dot, r_dot) asked for."""
    from wmrsim.physics.skid_steer import contact_forces, wheel_loads, wheel_wrench

    layout = wmrsim.skid_steer_4(wheel_inertia=0.002)
    friction = wmrsim.SkidFriction(mu=0.7, rolling=0.03, smoothing=0.05)
    robot = wmrsim.Robot(mass=20.0, inertia=1.2, com=(0.05, 0.02), viscous=(0.5, 0.5, 0.1))
    controller = Kanayama(robot, layout, FIGURE_EIGHT, friction=friction)
    zeta = np.array([0.6, 0.02, 0.4])
    asked = np.array([0.3, -0.5])
    torques = controller.torques(asked, zeta)
    wrench = wheel_wrench(layout, *contact_forces(layout, wheel_loads(robot, layout), friction,
                                                  zeta, torques))
    zeta_dot = wmrsim.forward_dynamics(wmrsim.with_drive_train(robot, layout), zeta, wrench)
    np.testing.assert_allclose(zeta_dot[[0, 2]], asked, rtol=1e-10, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize(("law", "bound"), [("Kanayama", 0.3), ("Backstepping", 0.3),
                                             ("PointOffset", 0.03)])
def test_the_laws_drive_a_skid_steer_along_a_figure_eight(law, bound):
    """A skid-steer must skid sideways to turn (its B slides by up to ~0.2 m/s here):
    Kanayama's and the backstepping law take that slip as a disturbance and stay within
    0.3 m; the point-offset law takes the measured slip out and its P (0.2 m ahead)
    tracks within centimetres. (Feedback linearisation of B is not robust there: the
    docs say so.)"""
    import wmrsim.control.nonholonomic as laws

    slow = wmrsim.Reference(wmrsim.FigureEight(size=2.0, rate=0.25))
    layout = wmrsim.skid_steer_4(torque_limit=5.0, wheel_inertia=0.002)
    friction = wmrsim.SkidFriction(mu=0.5, rolling=0.03, smoothing=0.05)
    robot = wmrsim.Robot(mass=20.0, inertia=1.2, com=(0.05, 0.0), viscous=(0.5, 0.5, 0.1))
    controller = getattr(laws, law)(robot, layout, slow, friction=friction)
    start = slow.sample([0.0])[0][0] + [0.0, 0.1, 0.1]
    run = wmrsim.SkidSteer(robot, layout, controller, friction).simulate(
        start, (*controller.command(0.0, start)[:1], 0.0, 0.0),
        wmrsim.SimulationOptions(duration=25.0, dt=0.01, method="rk4"))
    late = run.t > 15.0
    eta_d = slow.sample(run.t[late])[0]
    if law == "PointOffset":
        target = eta_d[:, :2] + 0.2 * np.column_stack([np.cos(eta_d[:, 2]),
                                                        np.sin(eta_d[:, 2])])
        here = controller.point(run.eta[late])
    else:
        target, here = eta_d[:, :2], run.eta[late, :2]
    assert np.hypot(*(target - here).T).max() < bound
    assert np.abs(run.zeta[late, 1]).max() > 0.05  # the tyres do slide sideways


def test_laws_refuse_a_layout_that_can_move_sideways_and_tyres_on_a_differential():
    from wmrsim.control.nonholonomic import Backstepping, FeedbackLinearisation

    with pytest.raises(ConfigError, match="layout"):
        Backstepping(ROBOT, "omni-3", FIGURE_EIGHT)
    with pytest.raises(ConfigError, match="friction"):
        FeedbackLinearisation(ROBOT, LAYOUT, FIGURE_EIGHT, friction=wmrsim.SkidFriction())
    with pytest.raises(ConfigError, match="min_speed"):
        FeedbackLinearisation(ROBOT, LAYOUT, FIGURE_EIGHT, min_speed=0.0)
    with pytest.raises(ConfigError, match="limits"):
        Kanayama(ROBOT, wmrsim.skid_steer_4(), FIGURE_EIGHT, limits=[1.0, 1.0])


@pytest.mark.parametrize(("law", "bound"), [("kanayama", 1e-5), ("backstepping", 1e-5),
                                             ("feedback-linearisation", 1e-5),
                                             ("point-offset", 0.05)])
def test_each_wheel_controller_tracks_the_example_figure_eight_from_its_scenario_file(
        tmp_path, law, bound):
    """The example file with only ``controller: {type: ...}``: each law's defaults track
    the figure-eight (B to a few micrometres late in the run; the point-offset law tracks
    a point 0.2 m ahead, so B trails the path by centimetres)."""
    import yaml

    scenario = yaml.safe_load(EXAMPLE.read_text())
    scenario["controller"] = {"type": law}
    scenario["simulation"]["duration"] = 20.0
    path = tmp_path / f"{law}.yaml"
    path.write_text(yaml.safe_dump(scenario))
    run = wmrsim.simulate_scenario(path)
    late = run.t > 15.0
    reference = wmrsim.Reference(wmrsim.FigureEight(size=2.0, rate=0.4))
    position = reference.sample(run.t[late])[0][:, :2]
    assert np.hypot(*(position - run.eta[late, :2]).T).max() < bound


def test_the_skid_steer_example_tracks_its_figure_eight_within_centimetres():
    """The point 0.2 m ahead stays within 2 cm of the reference's own point all along,
    while B slides sideways and trails by about 0.12 m."""
    example = EXAMPLE.with_name("skid-steer-figure-eight.yaml")
    run = wmrsim.simulate_scenario(example)
    eta_d = wmrsim.Reference(wmrsim.FigureEight(size=2.0, rate=0.25)).sample(run.t)[0]

    def ahead(eta):
        return eta[:, :2] + 0.2 * np.column_stack([np.cos(eta[:, 2]), np.sin(eta[:, 2])])

    assert np.hypot(*(ahead(eta_d) - ahead(run.eta)).T).max() < 0.02
    assert np.abs(run.zeta[:, 1]).max() > 0.1 and run.zeta[:, 0].min() > 0.2


def test_wheel_controller_blocks_name_the_key_at_fault(tmp_path):
    import yaml
    from tests.conftest import invoke

    base = yaml.safe_load(EXAMPLE.read_text())
    skid = yaml.safe_load(EXAMPLE.with_name("skid-steer-figure-eight.yaml").read_text())
    custom = {"layout": "custom", "wheels": [
        {"position": [0.0, -0.2], "radius": 0.1}, {"position": [0.0, 0.2], "radius": 0.1}]}
    cases = [
        (base, {"controller": {"type": "backstepping", "k_y": 1e308}}, "controller.k_y"),
        (base, {"controller": {"type": "point-offset", "offset": 1e308}}, "controller.offset"),
        (base, {"controller": {"type": "feedback-linearisation", "k_v": 1e308}},
         "controller.k_v"),
        (base, {"controller": {"type": "kanayama", "model": {"mass": -1.0}}},
         "error: controller.model.mass"),
        (skid, {"robot": {"mass": 20.0, "inertia": 1.2, "com": [0.3, 0.0]}}, "robot.com"),
        (skid, {"wheels": {**skid["wheels"], "mu": 1000.0}}, "wheels.mu"),
        (base, {"wheels": custom}, "wheels.layout"),
    ]
    for scenario, change, words in cases:
        path = tmp_path / "bad.yaml"
        path.write_text(yaml.safe_dump({**scenario, **change}))
        result = invoke("check", str(path))
        assert result.exit_code == 2, (change, result.output)
        assert words in result.output and "controller.controller" not in result.output, (
            change, result.output)


def test_an_inner_loop_too_fast_for_the_step_is_noted(tmp_path):
    import yaml

    scenario = yaml.safe_load(EXAMPLE.read_text())
    scenario["controller"] = {"type": "kanayama", "k_v": 400.0}
    scenario["simulation"]["duration"] = 0.1
    path = tmp_path / "fast.yaml"
    path.write_text(yaml.safe_dump(scenario))
    with pytest.warns(wmrsim.WmrsimWarning, match="k_v x dt = 400 /s x 0.01 s = 4"):
        wmrsim.simulate_scenario(path)


def test_bad_python_arguments_are_refused_by_name():
    for law in (Kanayama, __import__("wmrsim.control.nonholonomic").control.nonholonomic
                .FeedbackLinearisation):
        for limits in ("abc", [True, True]):
            with pytest.raises(ConfigError, match="limits"):
                law(ROBOT, LAYOUT, FIGURE_EIGHT, limits=limits)
    with pytest.raises(ConfigError, match="duration"):
        Kanayama(ROBOT, LAYOUT, FIGURE_EIGHT).check(float("nan"))


def test_a_tangent_heading_at_a_resting_start_is_the_way_the_path_sets_off():
    """A quintic from rest (zero velocity and acceleration at t = 0): the heading at t = 0
    is the limit of the direction of travel, not atan2(0, 0)."""
    for end, heading in (((1.0, 1.0), np.pi / 4), ((-1.0, 0.0), np.pi)):
        reference = wmrsim.Reference(wmrsim.Quintic((0.0, 0.0), end, 3.0))
        psi = reference.sample([0.0, 1e-6])[0][:, 2]
        np.testing.assert_allclose(psi, heading, atol=1e-6)
