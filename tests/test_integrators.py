"""Integrators against closed forms, the lecture's MATLAB loop, SciPy and measured orders."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import LECTURE_ROBOT, OFFSET_ROBOT, reference_loop
from wmrsim import ConfigError, Robot, SimulationError, SineWrench, WmrsimWarning, simulate
from wmrsim.physics.dynamics import coriolis_vector, mass_matrix
from wmrsim.sim.integrators import FIXED_STEP, METHODS


def surge_closed_form(t, force, b, m):
    """Constant F_x, viscous b, from rest: u(t) and the distance travelled s(t)."""
    decay = np.exp(-b * t / m)
    return force / b * (1 - decay), force / b * (t - m / b * (1 - decay))


SURGE_ROBOT = Robot(mass=10.0, inertia=0.2, com=(0.15, 0.0), viscous=0.4)
PSI0 = 0.3


def surge_error(method: str, dt: float) -> float:
    run = simulate(SURGE_ROBOT, [1.0, -2.0, PSI0], wrench=[2.0, 0.0, 0.0], duration=20.0, dt=dt,
                   method=method, rtol=1e-12, atol=1e-14)
    u, s = surge_closed_form(run.t, 2.0, 0.4, 10.0)
    expected = np.column_stack([1.0 + np.cos(PSI0) * s, -2.0 + np.sin(PSI0) * s])
    return max(np.abs(run.zeta[:, 0] - u).max(), np.abs(run.eta[:, :2] - expected).max(),
               np.abs(run.zeta[:, 1:]).max(), np.abs(run.eta[:, 2] - PSI0).max())


@pytest.mark.parametrize("method", ["rk4", "dop853"])
def test_surge_under_viscous_friction_matches_the_closed_form(method):
    assert surge_error(method, 0.01) <= 1e-8


def test_semi_implicit_euler_converges_to_the_closed_form_at_order_one():
    errors = [surge_error("semi-implicit-euler", dt) for dt in (0.1, 0.05, 0.025)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 1.0, atol=0.1)


def test_lecture_scheme_equals_its_discrete_geometric_series():
    """u_{i+1} = u_i + dt (F - b u_i)/m gives u_n = F/b (1 - (1 - b dt/m)^n) exactly."""
    robot = Robot(mass=10.0, inertia=0.1, viscous=0.3)
    run = simulate(robot, [0, 0, np.pi / 4], wrench=[1.0, 0, 0], duration=30.0, dt=0.1)
    n = np.arange(len(run))
    np.testing.assert_allclose(run.zeta[:, 0], (1 / 0.3) * (1 - (1 - 0.3 * 0.1 / 10) ** n),
                               rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize(
    ("robot", "b", "zeta0", "tau"),
    [
        (LECTURE_ROBOT, 0.0, [0, 0, 0], [1.0, 0.5, 0.0]),
        (Robot(mass=10.0, inertia=0.1, viscous=0.5), 0.5, [0, 0, 0], [1.0, 0.5, 0.1]),
        (Robot(mass=7.0, inertia=0.4, com=(0.1, -0.07), viscous=0.2), 0.2, [0.3, -0.2, 0.6],
         [0.8, -0.3, 0.25]),
    ],
)
def test_semi_implicit_euler_is_the_lecture_matlab_loop_step_for_step(robot, b, zeta0, tau):
    eta0 = [0.2, -0.1, np.pi / 4]
    run = simulate(robot, eta0, zeta0, tau, duration=100.0, dt=0.1, method="semi-implicit-euler")
    eta, zeta = reference_loop(robot, eta0, zeta0, tau, dt=0.1, steps=1000, b=b)
    np.testing.assert_allclose(run.eta, eta, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(run.zeta, zeta, rtol=1e-12, atol=1e-12)


def rich_run(method, dt, frame="body", **options):
    """Offsets on both axes, anisotropic friction, a moment and a non-zero start."""
    wrench = SineWrench(offset=[1.0, 0.4, 0.3], amplitude=[0.5, -0.3, 0.2],
                        omega=[1.3, 0.7, 2.1], phase=[0.0, 0.5, 1.0])
    return simulate(OFFSET_ROBOT, [0.5, -1.0, 2.5], [0.4, -0.3, 1.1], wrench, duration=3.0,
                    dt=dt, method=method, frame=frame, **options)


@pytest.fixture(scope="module")
def reference():
    return rich_run("dop853", 1e-3, rtol=1e-12, atol=1e-13, output_dt=1e-3)


def test_rk4_matches_scipy_dop853_with_every_term_switched_on(reference):
    run = rich_run("rk4", 1e-3)
    np.testing.assert_allclose(run.eta, reference.eta, atol=1e-8)
    np.testing.assert_allclose(run.zeta, reference.zeta, atol=1e-8)


def test_inertial_frame_form_gives_the_same_trajectory_as_the_body_frame(reference):
    inertial = rich_run("rk4", 1e-3, frame="inertial")
    np.testing.assert_allclose(inertial.eta, reference.eta, atol=1e-8)
    np.testing.assert_allclose(inertial.zeta, reference.zeta, atol=1e-8)
    adaptive = rich_run("dop853", 1e-3, frame="inertial", rtol=1e-12, atol=1e-13, output_dt=1e-3)
    np.testing.assert_allclose(adaptive.eta, reference.eta, atol=1e-8)


def test_adaptive_rk45_reports_on_the_output_grid_and_agrees(reference):
    run = rich_run("rk45", 1e-3, rtol=1e-9, atol=1e-11, output_dt=0.1)
    np.testing.assert_allclose(run.t, np.round(np.arange(0, 3.0001, 0.1), 12), atol=1e-12)
    np.testing.assert_allclose(run.eta, reference.eta[::100], atol=1e-6)


@pytest.mark.parametrize(("method", "order"), [("euler", 1), ("semi-implicit-euler", 1),
                                                ("rk4", 4)])
def test_measured_order_of_convergence(method, order, reference):
    errors = []
    for dt in (0.02, 0.01, 0.005):
        run = rich_run(method, dt)
        errors.append(np.abs(np.concatenate([run.eta[-1] - reference.eta[-1],
                                             run.zeta[-1] - reference.zeta[-1]])).max())
    measured = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(measured, order, atol=0.15)
    assert FIXED_STEP[method].order == order


def test_work_energy_theorem_without_friction():
    """T(t) - T(0) equals the work of tau, to the integrator's and quadrature's accuracy."""
    robot = Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05))
    wrench = SineWrench(offset=[0.5, 0.2, 0.05], amplitude=[1.0, 0.5, 0.1],
                        omega=[1.0, 2.0, 0.5], phase=[0.0, 0.0, 0.0])
    run = simulate(robot, zeta0=[0.2, 0.1, 0.3], wrench=wrench, duration=10.0, dt=1e-3,
                   method="rk4")
    work = run.cumulative_work(run.input_power)
    energy = run.kinetic_energy
    assert np.abs(work).max() > 1.0
    np.testing.assert_allclose(energy - energy[0], work, atol=1e-6 * np.abs(work).max())


def test_rk4_keeps_energy_without_input_or_friction_and_euler_gains_every_step():
    zeta0 = [0.5, -0.2, 0.3]
    rk4 = simulate(OFFSET_ROBOT.__class__(12.0, 0.35, (0.08, -0.05)), zeta0=zeta0,
                   duration=10.0, dt=0.1, method="rk4")
    energy = rk4.kinetic_energy
    assert np.abs(energy - energy[0]).max() <= 1e-6 * energy[0]
    with pytest.warns(WmrsimWarning, match="kinetic energy grew"):
        euler = simulate(Robot(12.0, 0.35, (0.08, -0.05)), zeta0=zeta0, duration=10.0, dt=0.1,
                         method="euler")
    assert np.all(np.diff(euler.kinetic_energy) > 0)
    assert euler.warnings and "kinetic energy grew" in euler.warnings[0]


def test_implicit_damping_step_solves_the_spec_equation():
    """(D + dt B) zeta_next = D zeta + dt (tau - n(zeta)), then the lecture's pose update."""
    robot, dt = OFFSET_ROBOT, 0.05
    eta0, zeta0, tau = np.array([0.1, 0.2, 0.3]), np.array([0.4, -0.3, 0.9]), np.array([1, 2, 0.5])
    run = simulate(robot, eta0, zeta0, tau, duration=dt, dt=dt, implicit_damping=True)
    d = mass_matrix(robot)
    zeta1 = np.linalg.solve(d + dt * robot.damping_matrix,
                            d @ zeta0 + dt * (tau - coriolis_vector(robot, zeta0)))
    c, s = np.cos(eta0[2]), np.sin(eta0[2])
    eta1 = eta0 + dt * np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ zeta1
    np.testing.assert_allclose(run.zeta[-1], zeta1, rtol=1e-12)
    np.testing.assert_allclose(run.eta[-1], eta1, rtol=1e-12)


def test_stiff_friction_explicit_diverges_and_implicit_reaches_the_steady_state():
    robot = Robot(mass=10.0, inertia=0.1, viscous=1000.0)
    with pytest.warns(WmrsimWarning, match="large for the friction"):
        with pytest.raises(SimulationError):
            simulate(robot, wrench=[5.0, 0.0, 0.0], duration=10.0, dt=0.1)
    for method in ("semi-implicit-euler", "euler"):
        run = simulate(robot, wrench=[5.0, 0.0, 0.0], duration=10.0, dt=0.1, method=method,
                       implicit_damping=True)
        np.testing.assert_allclose(run.zeta[-1], [5.0 / 1000.0, 0, 0], atol=1e-12)
        assert np.all(np.diff(run.zeta[:, 0]) >= -1e-15)


def test_output_spacing_stores_every_kth_step_without_changing_the_integration():
    full = rich_run("rk4", 0.01)
    thinned = rich_run("rk4", 0.01, output_dt=0.05)
    np.testing.assert_array_equal(thinned.t, full.t[::5])
    np.testing.assert_array_equal(thinned.eta, full.eta[::5])
    np.testing.assert_array_equal(thinned.zeta_dot, full.zeta_dot[::5])


def test_a_duration_that_is_not_a_multiple_of_dt_ends_with_a_shorter_step():
    run = simulate(SURGE_ROBOT, wrench=[2.0, 0, 0], duration=1.05, dt=0.1, method="rk4")
    assert run.t[-1] == 1.05 and len(run) == 12
    u, _ = surge_closed_form(1.05, 2.0, 0.4, 10.0)
    assert abs(run.zeta[-1, 0] - u) < 1e-9


def test_every_registered_method_runs_the_lecture_push():
    """u grows 0.1 m/s per s under F_x = 1 N on 10 kg, whatever the scheme."""
    for method in METHODS:
        run = simulate(LECTURE_ROBOT, wrench=[1.0, 0, 0], duration=10.0, dt=0.1, method=method)
        np.testing.assert_allclose(run.zeta[:, 0], 0.1 * run.t, atol=1e-9, err_msg=method)


def test_unknown_method_and_unsupported_options_are_rejected():
    with pytest.raises(ConfigError, match="method: got 'rk5'; expected one of"):
        simulate(LECTURE_ROBOT, method="rk5")
    with pytest.raises(ConfigError, match="implicit_damping"):
        simulate(LECTURE_ROBOT, method="rk4", implicit_damping=True)
    with pytest.raises(ConfigError, match="implicit_damping"):
        simulate(LECTURE_ROBOT, frame="inertial", implicit_damping=True)
    with pytest.raises(ConfigError, match="frame"):
        simulate(LECTURE_ROBOT, frame="world")
