"""Skid-steer as a friction model: straight runs, skidding turns, loads, energy balance."""

from __future__ import annotations

import numpy as np
import pytest

from wmrsim import ConfigError, Robot, WmrsimWarning, simulate
from wmrsim.physics.dynamics import mass_matrix
from wmrsim.physics.skid_steer import (
    SkidFriction,
    centre_of_rotation,
    contact_damping,
    wheel_loads,
)
from wmrsim.physics.wheels import differential, omni_3, skid_steer_4
from wmrsim.sim.drives import SkidSteerDrive
from wmrsim.sim.models import SimulationOptions, SkidSteer

L, W, R_W = 0.3, 0.25, 0.1
LAYOUT = skid_steer_4(half_wheelbase=L, half_track=W, wheel_radius=R_W)
ROBOT = Robot(mass=20.0, inertia=0.8, com=(0.05, 0.0))
FRICTION = SkidFriction(mu=0.6, rolling=0.02, smoothing=0.01)


def run_with(torques, duration=6.0, robot=ROBOT, zeta0=(0.0, 0.0, 0.0), friction=FRICTION):
    wrench = SkidSteerDrive(robot, LAYOUT, torques, friction)
    return simulate(robot, zeta0=zeta0, wrench=wrench, duration=duration, dt=0.002,
                    method="rk4"), wrench


def test_loads_carry_the_weight_and_balance_the_centre_of_mass():
    robot = Robot(mass=20.0, inertia=0.8, com=(0.05, -0.04))
    loads = wheel_loads(robot, LAYOUT)
    positions = np.array([w.position for w in LAYOUT.wheels])
    np.testing.assert_allclose(loads.sum(), 20.0 * 9.81)
    np.testing.assert_allclose(loads @ positions, 20.0 * 9.81 * np.array([0.05, -0.04]))
    assert loads[0] > loads[3]  # front-left carries more than rear-left: C is ahead of B


def test_equal_sides_drive_straight_and_settle_where_traction_meets_rolling_resistance():
    run, _ = run_with([0.05, 0.05, 0.05, 0.05])
    np.testing.assert_allclose(run.eta[:, 1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(run.zeta[:, 1:], 0.0, atol=1e-12)
    # steady: 4 tau / r_w = c_rr m g tanh(u / eps) (no viscous friction)
    expected = 0.01 * np.arctanh(4 * 0.05 / R_W / (0.02 * 20.0 * 9.81))
    assert np.all(np.diff(run.zeta[:, 0]) >= -1e-12)
    np.testing.assert_allclose(run.zeta[-1, 0], expected, rtol=1e-6)
    run_long, _ = run_with([0.05, 0.05, 0.05, 0.05], duration=1.0,
                           zeta0=(expected, 0.0, 0.0))
    np.testing.assert_allclose(run_long.zeta[:, 0], expected, rtol=1e-9)


def test_turning_skids_and_the_centre_of_rotation_emerges_inside_the_wheelbase():
    robot = Robot(mass=20.0, inertia=0.8, com=(0.05, 0.0), viscous=(8.0, 8.0, 2.0))
    run, _ = run_with([-1.0, 3.0, 3.0, -1.0], duration=10.0, robot=robot, zeta0=(0.5, 0.0, 0.0),
                      friction=SkidFriction(mu=0.3))
    late = run.t > 7.0
    lateral_speed = run.zeta[late, 1] + run.zeta[late, 2] * np.array([[L], [-L]])  # front, rear
    assert np.all(np.abs(lateral_speed) > 1e-3)  # the wheels slide sideways: skidding
    icr = centre_of_rotation(run.zeta[late])
    assert np.all(run.zeta[late, 2] > 0)  # right side faster: turning left
    assert np.all(np.abs(icr[:, 0]) < L)  # x of the centre of rotation between the axles
    assert np.all(icr[:, 1] > 0)  # and to the left of B: a left turn
    assert np.ptp(icr[-50:], axis=0).max() < 1e-3  # it settles: a steady skidding circle
    lateral = sum(run.extra[f"F_lat_{i}"] for i in range(1, 5))
    np.testing.assert_allclose(lateral, run.tau[:, 1], atol=1e-9)  # the wheels' F_y
    np.testing.assert_allclose(run.extra["tau_w_2"], 3.0)


def test_energy_dissipated_equals_the_friction_work():
    run, wrench = run_with([0.5, 3.0, 3.0, 0.5], duration=6.0, zeta0=(0.5, 0.0, 0.2))
    powers = np.array([wrench.powers(t, e, z) for t, e, z in zip(run.t, run.eta, run.zeta,
                                                                 strict=True)])
    traction_work = run.cumulative_work(powers[:, 0])
    friction_work = run.cumulative_work(powers[:, 1])
    energy = run.kinetic_energy
    assert friction_work[-1] < -1.0  # the tyres dissipate
    np.testing.assert_allclose(energy - energy[0], traction_work + friction_work,
                               atol=1e-4 * np.abs(traction_work).max())
    np.testing.assert_allclose(powers.sum(axis=1), run.input_power, atol=1e-9)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: SkidSteerDrive(ROBOT, omni_3(), [1, 1, 1]), "skid-steer layout"),
        (lambda: SkidSteerDrive(Robot(com=(0, 0.3)), differential(), [1, 1]), "lift off"),
        (lambda: SkidSteerDrive(ROBOT, LAYOUT, [1, 1]), "wheel_torques"),
        (lambda: SkidSteerDrive(Robot(com=(0.5, 0.0)), LAYOUT, [1, 1, 1, 1]), "lift off"),
        (lambda: SkidFriction(mu=0.0), "mu"),
        (lambda: SkidFriction(rolling=1.5), "rolling"),
    ],
)
def test_bad_skid_steer_drive_input(call, match):
    with pytest.raises(ConfigError, match=match):
        call()


def test_the_tyre_damping_is_the_contact_wrenchs_slope_at_zero_slip():
    """contact_damping against central differences of the contact wrench at rest."""
    loads = wheel_loads(ROBOT, LAYOUT)
    drive = SkidSteerDrive(ROBOT, LAYOUT, [0.0] * 4, FRICTION)
    h = 1e-7
    slope = np.column_stack([(drive(0.0, np.zeros(3), h * e) - drive(0.0, np.zeros(3), -h * e))
                             / (2 * h) for e in np.eye(3)])
    damping = contact_damping(LAYOUT, loads, FRICTION)
    np.testing.assert_allclose(damping, -slope, rtol=1e-6)
    np.testing.assert_allclose(damping, damping.T)
    assert np.all(np.linalg.eigvalsh(damping) >= 0)


def test_a_fixed_step_too_long_for_the_tyres_is_reported():
    """At dt = 0.02 s rk4 is beyond its decay limit for these tyres (about 0.002 s allowed)."""
    model = SkidSteer(ROBOT, LAYOUT, [0.05, 0.05, 0.05, 0.05], FRICTION)
    rate = np.max(np.linalg.eigvals(np.linalg.solve(mass_matrix(ROBOT),
                                                    contact_damping(LAYOUT, wheel_loads(
                                                        ROBOT, LAYOUT), FRICTION))).real)
    limit = 2.785 / rate
    with pytest.warns(WmrsimWarning, match="tyres' decay rate"):
        model.simulate(options=SimulationOptions(duration=0.1, dt=1.2 * limit, method="rk4"))
    quiet = model.simulate(options=SimulationOptions(duration=0.1, dt=0.8 * limit,
                                                     method="rk4"))
    assert quiet.warnings == ()


def skid_reference():
    from wmrsim.control.references import FigureEight, Reference

    return Reference(FigureEight((0.0, 0.0), 2.0, 0.3), "tangent")


def test_inverse_through_the_tyres_round_trips_u_and_r():
    """The torques of the skid-steer inverse, fed to the forward model, reproduce the
    reference's u and r (and the inverse's own v and path) to the integrator's accuracy."""
    from wmrsim.control.inverse import skid_steer_inverse
    from wmrsim.physics.kinematics import inertial_to_body

    robot = Robot(mass=20.0, inertia=0.8, com=(0.05, 0.0), viscous=0.5)
    layout = skid_steer_4(half_wheelbase=0.2, half_track=0.25, wheel_radius=0.1)
    friction = SkidFriction(mu=0.6, rolling=0.02, smoothing=0.05)
    reference = skid_reference()
    inverse = skid_steer_inverse(robot, layout, friction, reference, np.linspace(0, 6, 151))
    eta0, zeta0 = reference.initial_state()
    run = SkidSteer(robot, layout, inverse.torque, friction).simulate(
        eta0, zeta0, SimulationOptions(duration=6.0, dt=0.01, method="dop853", rtol=1e-11,
                                       atol=1e-12, output_dt=0.04))
    eta_d, eta_dot_d, _ = reference.sample(run.t)
    zeta_d = inertial_to_body(eta_d[:, 2], eta_dot_d)
    np.testing.assert_allclose(run.zeta[:, [0, 2]], zeta_d[:, [0, 2]], atol=1e-8)
    np.testing.assert_allclose(run.zeta[:, 1], inverse.v, atol=1e-8)
    np.testing.assert_allclose(run.eta, inverse.eta, atol=1e-8)
    assert np.abs(inverse.v).max() > 0.05  # the tyres really make it slide
    assert inverse.summary()["peak_path_deviation_m"] > 0.05
    torques = inverse.torques
    np.testing.assert_allclose(torques[:, 0], torques[:, 3])  # equal on each side
    np.testing.assert_allclose(torques[:, 1], torques[:, 2])


def test_the_frictionless_allocation_would_have_missed_the_turn():
    """What wmrsim inverse gave before: the wrench's allocation ignores the skidding, so
    fed back through the tyres the robot barely turns; the friction inverse turns it."""
    from wmrsim.control.inverse import required_wrench, skid_steer_inverse

    robot = Robot(mass=20.0, inertia=0.8, viscous=0.5)
    layout = skid_steer_4(half_wheelbase=0.2, half_track=0.25, wheel_radius=0.1)
    friction = SkidFriction(mu=0.6, rolling=0.02, smoothing=0.05)
    reference = skid_reference()
    t = np.linspace(0.0, 10.0, 251)
    need = required_wrench(robot, reference, t)
    naive = np.array([layout.allocate(tau).torques for tau in need.tau])
    exact = skid_steer_inverse(robot, layout, friction, reference, t)
    assert np.abs(exact.torques).max() > 2 * np.abs(naive).max()


def test_a_reference_beyond_the_grip_is_refused_naming_the_wheel_and_time():
    """A long, narrow skid-steer needs more traction to skid-turn than its tyres hold."""
    from wmrsim.control.inverse import skid_steer_inverse
    from wmrsim.control.references import Circle, Reference

    robot = Robot(mass=20.0, inertia=0.8, viscous=0.5)
    long_narrow = skid_steer_4(half_wheelbase=0.5, half_track=0.1, wheel_radius=0.1)
    friction = SkidFriction(mu=0.8, rolling=0.02, smoothing=0.05)
    reference = Reference(Circle((0.0, 0.0), 1.0, 0.5), "tangent")
    with pytest.raises(ConfigError, match=r"reference: got a traction of .* wheel at t = .* "
                                          r"beyond its grip"):
        skid_steer_inverse(robot, long_narrow, friction, reference, np.linspace(0, 5, 51))
    limited = skid_steer_4(half_wheelbase=0.2, half_track=0.25, wheel_radius=0.1,
                           torque_limit=0.05)
    with pytest.raises(ConfigError, match="beyond its limit of 0.05 N m"):
        skid_steer_inverse(robot, limited, friction, skid_reference(), np.linspace(0, 5, 51))


def _schedule(kind, wheels):
    from wmrsim.sim.inputs import Schedule

    times = [0.0, 0.4, 1.1]
    rows = [[0.4, 0.6, 0.6, 0.4], [0.6, -0.2, -0.2, 0.6], [0.1, 0.5, 0.5, 0.1]]
    rows = [row[:wheels] for row in rows]
    if kind == "constant":
        return rows[0]
    return getattr(Schedule, kind)(times, rows, wheels, "wheel torques, N m")


@pytest.mark.parametrize(("method", "implicit"), [
    ("rk4", False), ("euler", False), ("semi-implicit-euler", False),
    ("semi-implicit-euler", True)])
@pytest.mark.parametrize("kind", ["constant", "piecewise", "table"])
@pytest.mark.parametrize("sliding", [False, True], ids=["skid-steer", "sliding-differential"])
def test_tyre_friction_on_the_compiled_kernels_equals_the_reference_path(kind, method, implicit,
                                                                         sliding):
    """H^T tau_w plus the tyres' tanh friction at every stage: states, contact wrench, the
    wheels' lateral forces and spins to 1e-12 (offset centre of mass, wheel inertia)."""
    from conftest import assert_same_with_signals
    from wmrsim.sim.models import SlidingDifferential

    robot = Robot(mass=10.0, inertia=0.3, com=(0.05, -0.02), viscous=(0.5, 0.5, 0.1))
    friction = SkidFriction(mu=0.6, rolling=0.02, smoothing=0.05)
    model = (SlidingDifferential(robot, differential(0.25, 0.05), _schedule(kind, 2), friction)
             if sliding else
             SkidSteer(robot, skid_steer_4(wheel_inertia=0.001), _schedule(kind, 4), friction))
    fast, reference = (model.simulate(eta0=[0.1, 0.2, -0.4], zeta0=[0.2, 0.05, 0.3],
                                      options=SimulationOptions(
                                          duration=1.5, dt=2e-3, method=method, engine=engine,
                                          implicit_damping=implicit))
                       for engine in ("compiled", "python"))
    assert "compiled" in fast.message and "compiled" not in reference.message
    assert_same_with_signals(fast, reference)
    if method == "rk4" and kind != "piecewise":  # trapezoids of the powers against rk4's works
        for key, work in reference.works().items():  # (the start's fast tyre transient: 2e-3)
            np.testing.assert_allclose(fast.works()[key], work, rtol=0,
                                       atol=2e-3 * np.abs(work).max() + 1e-12)
