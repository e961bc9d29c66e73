"""Differential drive without lateral slip: closed forms, both models agree, slip detection."""

from __future__ import annotations

import numpy as np
import pytest

from wmrsim import ConfigError, Robot, SimulationError, WmrsimWarning
from wmrsim.physics.wheels import differential, mecanum_4
from wmrsim.sim.simulate import simulate_differential

B, R_W = 0.2, 0.1
LAYOUT = differential(half_track=B, wheel_radius=R_W)


def test_equal_torques_drive_straight_at_the_closed_form_speed():
    """F_x = 2 tau / r_w, u(t) = (F_x / b)(1 - exp(-b t / m)), no turn."""
    robot = Robot(mass=10.0, inertia=0.2, viscous=(0.5, 0.5, 0.3))
    run = simulate_differential(robot, LAYOUT, [0.2, 0.2], eta0=[1, 2, 0.4], duration=20.0,
                                dt=0.01)
    force = 2 * 0.2 / R_W
    u = force / 0.5 * (1 - np.exp(-0.5 * run.t / 10.0))
    np.testing.assert_allclose(run.zeta[:, 0], u, atol=1e-9)
    np.testing.assert_allclose(run.eta[:, 2], 0.4, atol=1e-15)
    np.testing.assert_allclose(run.extra["F_lat"], 0.0, atol=1e-12)
    np.testing.assert_allclose(run.extra["phidot_1"], run.extra["phidot_2"])


def test_opposite_torques_spin_in_place():
    robot = Robot(mass=10.0, inertia=0.2, viscous=(0.5, 0.5, 0.3))
    run = simulate_differential(robot, LAYOUT, [-0.1, 0.1], duration=30.0, dt=0.01)
    np.testing.assert_allclose(run.eta[:, :2], 0.0, atol=1e-15)
    m_z = B * (0.1 - (-0.1)) / R_W
    np.testing.assert_allclose(run.zeta[-1, 2], m_z / 0.3, rtol=1e-6)  # r -> M_z / b_r
    np.testing.assert_allclose(run.extra["phidot_2"], -run.extra["phidot_1"])


def test_unequal_torques_settle_on_the_steady_circle_of_the_reduced_equations():
    """x_bc = 0: u = F_x / b_u, r = M_z / b_r; the path is a circle of radius u / r."""
    robot = Robot(mass=10.0, inertia=0.2, viscous=(0.5, 0.5, 0.3))
    tau_l, tau_r = 0.15, 0.25
    run = simulate_differential(robot, LAYOUT, [tau_l, tau_r], duration=320.0, dt=0.05)
    f_x, m_z = (tau_l + tau_r) / R_W, B * (tau_r - tau_l) / R_W
    np.testing.assert_allclose(run.zeta[-1], [f_x / 0.5, 0.0, m_z / 0.3], rtol=1e-6)
    late = run.t > 250
    radius = (f_x / 0.5) / (m_z / 0.3)
    heading = run.eta[late, 2]
    centre = run.eta[late, :2] + radius * np.column_stack([-np.sin(heading), np.cos(heading)])
    assert np.ptp(centre, axis=0).max() < 1e-4 * radius


@pytest.mark.parametrize("com", [(0.12, 0.0), (-0.08, 0.0), (0.1, 0.06)])
def test_reduced_and_multiplier_forms_agree_and_the_lateral_force_is_the_formula(com):
    robot = Robot(mass=12.0, inertia=0.3, com=com, viscous=(0.4, 0.9, 0.2))

    def torques(t, eta, zeta):
        return [0.3 + 0.2 * np.sin(t), 0.5 - 0.1 * np.cos(2 * t)]

    reduced = simulate_differential(robot, LAYOUT, torques, velocity0=[0.5, 0.3], duration=8.0,
                                    dt=0.005)
    multiplier = simulate_differential(robot, LAYOUT, torques, velocity0=[0.5, 0.3],
                                       duration=8.0, dt=0.005, form="multiplier")
    np.testing.assert_allclose(reduced.eta, multiplier.eta, atol=1e-8)
    np.testing.assert_allclose(reduced.zeta, multiplier.zeta, atol=1e-8)
    assert multiplier.extra["drift"].max() < 1e-12
    u, r, r_dot = reduced.zeta[:, 0], reduced.zeta[:, 2], reduced.zeta_dot[:, 2]
    x_bc, y_bc = com
    expected = 12.0 * (u * r + x_bc * r_dot - y_bc * r**2)
    np.testing.assert_allclose(reduced.extra["F_lat"], expected, atol=1e-10)
    np.testing.assert_allclose(multiplier.extra["F_lat"], expected, atol=1e-8)


def test_a_tight_fast_turn_breaks_the_no_slip_assumption():
    robot = Robot(mass=10.0, inertia=0.2, viscous=(0.2, 0.2, 0.05))
    with pytest.warns(WmrsimWarning, match="no-slip assumption broken"):
        simulate_differential(robot, LAYOUT, [0.2, 1.0], velocity0=[2.0, 0.0], duration=10.0,
                              dt=0.01, mu=0.05)
    with pytest.raises(SimulationError, match="exceeds mu m g") as caught:
        simulate_differential(robot, LAYOUT, [0.2, 1.0], velocity0=[2.0, 0.0], duration=10.0,
                              dt=0.01, mu=0.05, stop_on_slip=True)
    assert caught.value.component == "F_lat"
    kept = caught.value.trajectory  # the run ends at the first row that slips
    assert kept.status == "failed" and len(kept) == caught.value.step + 1
    grip = 0.05 * 10.0 * 9.81
    assert abs(kept.extra["F_lat"][-1]) > grip and np.abs(kept.extra["F_lat"][:-1]).max() <= grip
    calm = simulate_differential(robot, LAYOUT, [0.2, 0.2], duration=5.0, dt=0.01, mu=0.8)
    assert np.abs(calm.extra["F_lat"]).max() < 0.8 * 10.0 * 9.81


def test_outputs_carry_the_wheel_signals(tmp_path):
    robot = Robot(mass=10.0, inertia=0.2, viscous=0.3)
    run = simulate_differential(robot, LAYOUT, [0.1, 0.3], duration=2.0, dt=0.01)
    header = run.to_csv(tmp_path / "t.csv").read_text().splitlines()[0]
    assert header.endswith("Mz,F_lat,phidot_1,phidot_2,tau_w_1,tau_w_2")
    np.testing.assert_allclose(run.extra["phidot_1"], (run.zeta[:, 0] - B * run.zeta[:, 2]) / R_W)
    np.testing.assert_allclose(run.tau[:, 0], (0.1 + 0.3) / R_W)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: simulate_differential(Robot(), mecanum_4(), [1, 1]), "differential drive"),
        (lambda: simulate_differential(Robot(), LAYOUT, [1, 1, 1]), "wheel_torques"),
        (lambda: simulate_differential(Robot(), LAYOUT, [1, 1], form="magic"), "form"),
        (lambda: simulate_differential(Robot(), LAYOUT, [1, 1], mu=-0.5), "mu"),
    ],
)
def test_bad_differential_input(call, match):
    with pytest.raises(ConfigError, match=match):
        call()


def test_a_sliding_differential_approaches_the_no_slip_model_as_its_tyres_stiffen():
    """contact: friction at low demand: the lateral Coulomb force -mu N tanh(v / eps) holds
    v near 0 more tightly as eps shrinks; the run converges to the no-slip one, to first
    order in eps."""
    from wmrsim.physics.skid_steer import SkidFriction
    from wmrsim.sim.models import DifferentialDrive, SimulationOptions, SlidingDifferential

    robot = Robot(mass=10.0, inertia=0.2, com=(0.08, 0.0), viscous=(0.3, 0.3, 0.05))
    torques = [0.1, 0.16]
    options = SimulationOptions(duration=3.0, dt=0.01, method="radau", rtol=1e-10,
                                atol=1e-12, output_dt=0.05)
    no_slip = DifferentialDrive(robot, LAYOUT, torques).simulate(options=options)
    gaps = []
    for eps in (1e-2, 1e-3, 1e-4):
        friction = SkidFriction(mu=0.8, rolling=0.0, smoothing=eps)
        sliding = SlidingDifferential(robot, LAYOUT, torques, friction).simulate(options=options)
        gaps.append(np.abs(sliding.zeta - no_slip.zeta).max())
    assert gaps[0] > gaps[1] > gaps[2]
    np.testing.assert_allclose(gaps[1] / gaps[0], 0.1, rtol=0.3)
    assert gaps[2] < 1e-4 * np.abs(no_slip.zeta).max()


def test_a_sliding_differential_slides_where_the_no_slip_model_only_warns():
    from wmrsim.physics.skid_steer import SkidFriction
    from wmrsim.sim.models import SimulationOptions, SlidingDifferential

    robot = Robot(mass=10.0, inertia=0.2, viscous=(0.2, 0.2, 0.05))
    with pytest.warns(WmrsimWarning, match="contact: friction"):
        simulate_differential(robot, LAYOUT, [0.2, 1.0], velocity0=[2.0, 0.0], duration=10.0,
                              dt=0.01, mu=0.05)
    sliding = SlidingDifferential(robot, LAYOUT, [0.2, 1.0],
                                  SkidFriction(mu=0.05, rolling=0.0, smoothing=0.01)).simulate(
        zeta0=[2.0, 0.0, 0.0], options=SimulationOptions(duration=10.0, dt=0.002, method="rk4"))
    assert np.abs(sliding.zeta[:, 1]).max() > 0.1  # it slides sideways
    lateral = sum(sliding.extra[f"F_lat_{k}"] for k in (1, 2))
    assert np.abs(lateral).max() <= 0.05 * 10.0 * 9.81 * (1 + 1e-9)  # never past the grip


DIFF_ROBOT = Robot(mass=10.0, inertia=0.3, com=(0.05, -0.02), viscous=(0.5, 0.5, 0.1))
TORQUE_SCHEDULES = {
    "constant": [0.3, 0.5],
    "piecewise": "piecewise",
    "table": "table",
}


def _torques(kind):
    from wmrsim.sim.inputs import Schedule

    times, values = [0.0, 1.0, 2.2], [[0.4, 0.4], [0.6, -0.2], [0.1, 0.5]]
    if kind == "piecewise":
        return Schedule.piecewise(times, values, 2, "wheel torques, N m")
    if kind == "table":
        return Schedule.table(times, values, 2, "wheel torques, N m")
    return TORQUE_SCHEDULES[kind]


@pytest.mark.parametrize(("method", "implicit"), [
    ("rk4", False), ("euler", False), ("euler", True), ("semi-implicit-euler", False),
    ("semi-implicit-euler", True)])
@pytest.mark.parametrize("kind", sorted(TORQUE_SCHEDULES))
def test_the_reduced_model_on_the_compiled_kernels_equals_its_reference_path(kind, method,
                                                                              implicit):
    """The rigid body's kernels with S (S^T D S)^-1 S^T for D^-1 are the reduced model:
    states, accelerations, wrench and every wheel signal to 1e-12 (wheel inertia, offset
    centre of mass on both axes, a last step shorter than dt)."""
    from conftest import assert_same_with_signals
    from wmrsim import DifferentialDrive, SimulationOptions

    model = DifferentialDrive(DIFF_ROBOT, differential(0.25, 0.05, wheel_inertia=0.002),
                              _torques(kind))
    runs = [model.simulate(eta0=[0.3, -0.2, 0.7], zeta0=[0.2, 0.0, 0.4],
                           options=SimulationOptions(duration=3.05, dt=0.01, method=method,
                                                     engine=engine, implicit_damping=implicit))
            for engine in ("compiled", "python")]
    fast, reference = runs
    assert "compiled" in fast.message and "compiled" not in reference.message
    assert_same_with_signals(fast, reference)
    assert np.all(fast.zeta[:, 1] == 0.0)
    # the works: trapezoid integrals of the stored powers against rk4's integrated ones (an
    # Euler scheme's own work integral is first order; a piecewise schedule's jumps take the
    # power's left limit, Trajectory.jumps)
    for key in ("W_input", "W_viscous") if method == "rk4" else ():
        np.testing.assert_allclose(fast.works()[key], reference.works()[key], rtol=0,
                                   atol=1e-3 * np.abs(reference.works()[key]).max())


def test_the_compiled_differential_refuses_what_it_cannot_run():
    from wmrsim import DifferentialDrive, SimulationOptions
    from wmrsim.sim.inputs import Schedule

    options = SimulationOptions(duration=1.0, dt=0.01, method="rk4", engine="compiled")
    sine = Schedule.sine([0.1, 0.1], [0.2, 0.1], [1.0, 2.0], [0.0, 0.0], 2, "N m") \
        if hasattr(Schedule, "sine") else (lambda t, eta, zeta: [0.1, 0.2])
    for model in (DifferentialDrive(DIFF_ROBOT, LAYOUT, [0.2, 0.3], form="multiplier"),
                  DifferentialDrive(DIFF_ROBOT, LAYOUT, sine),
                  DifferentialDrive(DIFF_ROBOT, differential(B, R_W, torque_limit=0.1),
                                    [0.2, 0.3])):
        with pytest.raises(ConfigError, match="engine.*the compiled path covers the reduced"):
            model.simulate(options=options)
    long_run = DifferentialDrive(DIFF_ROBOT, LAYOUT, [0.2, 0.3]).simulate(
        options=SimulationOptions(duration=25.0, dt=1e-3, method="rk4"))
    assert "compiled" in long_run.message  # auto: 25 000 steps run compiled
