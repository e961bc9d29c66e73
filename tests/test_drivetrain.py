"""The drive train's inertia, against numbers from elsewhere (SPEC, "Drive train").

- a Lagrange-d'Alembert simulation written here, with the wheel angles as
  coordinates, the rolling (and no-sideslip) constraints as multipliers and the
  body in inertial coordinates — not the production mass matrix reused;
- the coasting mecanum case whose velocity turns at ``m r0 / (m + 4 J / r_w^2)``;
- the energy balance integrated over a run (spin energy included);
- the differential drive's reduced equations as the SPEC writes them;
- the limit ``J -> 0``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wmrsim import ConfigError, Robot, simulate, simulate_batch
from wmrsim.physics.differential import reduced_acceleration
from wmrsim.physics.drivetrain import drive_inertia, with_drive_train
from wmrsim.physics.dynamics import kinetic_energy, mass_matrix
from wmrsim.physics.wheels import differential, mecanum_4, omni_3, preset
from wmrsim.sim.inputs import Schedule
from wmrsim.sim.models import DifferentialDrive, HolonomicDrive, SimulationOptions

BODY = Robot(mass=12.0, inertia=0.3, com=(0.06, -0.03), viscous=(0.4, 0.6, 0.05))


def rotation(psi):
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def lagrange_dalembert(robot, layout, spin, torques, eta0, zeta0, duration, sideslip=False):
    """Integrate the robot with wheel angles as coordinates: q = (x, y, psi, phi_1..phi_n).

    T = 1/2 m |v_C|^2 + 1/2 I_cz psi_dot^2 + 1/2 sum J_i phi_dot_i^2 with
    v_C = (x_dot, y_dot) + psi_dot R(psi) S c; constraints phi_dot_i = h_i . J(psi)^T eta_dot
    (and v = 0 with ``sideslip``), enforced by multipliers; viscous friction and wheel
    torques as generalised forces. Returns the body velocities at the end.
    """
    m, i_cz, c = robot.mass, robot.inertia, np.array(robot.com)
    h, n = layout.spin_matrix, len(layout)
    b = np.array(robot.viscous)
    s_mat = np.array([[0.0, -1.0], [1.0, 0.0]])

    def rhs(t, state):
        q, qd = state[:3 + n], state[3 + n:]
        psi, psid = q[2], qd[2]
        r2 = rotation(psi)[:2, :2]
        w = r2 @ s_mat @ c  # d p_C / d psi
        w_prime = -r2 @ c  # d w / d psi
        mass = np.zeros((3 + n, 3 + n))
        mass[:2, :2] = m * np.eye(2)
        mass[:2, 2] = mass[2, :2] = m * w
        mass[2, 2] = m * c @ c + i_cz
        mass[3:, 3:] = np.diag(spin)
        mass_dot = np.zeros_like(mass)  # dM/dt = psi_dot dM/dpsi
        mass_dot[:2, 2] = mass_dot[2, :2] = m * w_prime * psid
        dt_dq = np.zeros(3 + n)
        dt_dq[2] = m * psid * (qd[:2] @ w_prime)
        jt, jt_prime = rotation(psi).T, np.array([[-math.sin(psi), math.cos(psi), 0.0],
                                                 [-math.cos(psi), -math.sin(psi), 0.0],
                                                 [0.0, 0.0, 0.0]])
        rows = [np.concatenate([-h[i] @ jt, np.eye(n)[i]]) for i in range(n)]
        rows_dot = [np.concatenate([-h[i] @ jt_prime * psid, np.zeros(n)]) for i in range(n)]
        if sideslip:  # v = -sin psi x_dot + cos psi y_dot = 0
            rows.append(np.concatenate([jt[1], np.zeros(n)]))
            rows_dot.append(np.concatenate([jt_prime[1] * psid, np.zeros(n)]))
        a, a_dot = np.array(rows), np.array(rows_dot)
        zeta = jt @ qd[:3]
        forces = np.concatenate([rotation(psi) @ (-b * zeta), torques(t)])
        k = len(a)
        system = np.zeros((3 + n + k, 3 + n + k))
        system[:3 + n, :3 + n], system[:3 + n, 3 + n:], system[3 + n:, :3 + n] = mass, -a.T, a
        right = np.concatenate([forces - mass_dot @ qd + dt_dq, -a_dot @ qd])
        qdd = np.linalg.solve(system, right)[:3 + n]
        return np.concatenate([qd, qdd])

    eta_dot0 = rotation(eta0[2]) @ zeta0
    state0 = np.concatenate([eta0, np.zeros(n), eta_dot0, h @ zeta0])
    solution = solve_ivp(rhs, (0.0, duration), state0, method="DOP853", rtol=1e-12,
                         atol=1e-12)
    final = solution.y[:, -1]
    return final[:3], rotation(final[2]).T @ final[3 + n:6 + n]


def test_the_wheels_add_h_t_diag_j_h_to_the_mass_matrix_and_nothing_else():
    layout = mecanum_4(wheel_inertia=[0.01, 0.02, 0.03, 0.04])
    added = sum(j * np.outer(row, row) for j, row in zip(layout.inertias, layout.spin_matrix,
                                                         strict=True))
    np.testing.assert_allclose(drive_inertia(layout), added, rtol=1e-14, atol=1e-14)
    robot = with_drive_train(BODY, layout)
    np.testing.assert_allclose(mass_matrix(robot), mass_matrix(BODY) + added, rtol=1e-14,
                               atol=1e-14)
    zeta = np.array([0.7, -0.2, 1.3])
    spin_energy = 0.5 * np.sum(layout.inertias * (layout.spin_matrix @ zeta) ** 2)
    np.testing.assert_allclose(kinetic_energy(robot, zeta),
                               kinetic_energy(BODY, zeta) + spin_energy, rtol=1e-14)


@pytest.mark.parametrize("layout", [mecanum_4(wheel_inertia=0.02),
                                    omni_3(wheel_inertia=[0.01, 0.015, 0.02])],
                         ids=["mecanum-4", "omni-3"])
def test_a_holonomic_drive_with_wheel_inertia_matches_lagrange_dalembert(layout):
    torques = Schedule.sine([0.1, -0.05, 0.2, 0.0][:len(layout)], [0.3] * len(layout),
                            [1.0, 2.0, 0.5, 1.5][:len(layout)], [0.0] * len(layout),
                            len(layout), "wheel torques")
    eta0, zeta0 = np.array([0.1, -0.2, 0.4]), np.array([0.3, -0.1, 0.5])
    model = HolonomicDrive(BODY, layout, torques)
    run = model.simulate(eta0, zeta0, SimulationOptions(duration=3.0, dt=0.01, method="dop853",
                                                        rtol=1e-12, atol=1e-12))
    eta, zeta = lagrange_dalembert(BODY, layout, layout.inertias,
                                   lambda t: torques(t, None, None), eta0, zeta0, 3.0)
    np.testing.assert_allclose(run.eta[-1], eta, atol=1e-9)
    np.testing.assert_allclose(run.zeta[-1], zeta, atol=1e-9)


@pytest.mark.parametrize("form", ["reduced", "multiplier"])
def test_a_differential_drive_with_wheel_inertia_matches_lagrange_dalembert(form):
    layout = differential(half_track=0.2, wheel_radius=0.08, wheel_inertia=[0.02, 0.03])
    torques = Schedule.sine([0.3, 0.1], [0.2, 0.3], [1.0, 2.0], [0.0, 1.0], 2, "wheel torques")
    eta0, zeta0 = np.array([0.0, 0.0, 0.3]), np.array([0.4, 0.0, 0.2])
    model = DifferentialDrive(BODY, layout, torques, form=form)
    run = model.simulate(eta0, zeta0, SimulationOptions(duration=3.0, dt=0.01, method="dop853",
                                                        rtol=1e-12, atol=1e-12))
    eta, zeta = lagrange_dalembert(BODY, layout, layout.inertias,
                                   lambda t: torques(t, None, None), eta0, zeta0, 3.0,
                                   sideslip=True)
    np.testing.assert_allclose(run.eta[-1], eta, atol=1e-7)
    np.testing.assert_allclose(run.zeta[-1], zeta, atol=1e-7)


def test_the_differential_reduced_model_gains_the_spec_terms():
    """(m + 2J/r^2) u_dot - m x_bc r^2 = (tau_R + tau_L)/r_w and
    (I_cz + m x_bc^2 + 2 J b^2/r^2) r_dot + m x_bc u r = b (tau_R - tau_L)/r_w (y_bc = 0)."""
    body = Robot(mass=8.0, inertia=0.25, com=(0.07, 0.0))
    j, b, r_w = 0.015, 0.22, 0.06
    robot = with_drive_train(body, differential(half_track=b, wheel_radius=r_w, wheel_inertia=j))
    u, r, tau_l, tau_r = 0.8, -0.6, 0.4, 0.9
    f_x, m_z = (tau_l + tau_r) / r_w, b * (tau_r - tau_l) / r_w
    u_dot, r_dot = reduced_acceleration(robot, u, r, f_x, m_z)
    m, x_bc = body.mass, body.x_bc
    expected_u_dot = (f_x + m * x_bc * r**2) / (m + 2 * j / r_w**2)
    expected_r_dot = (m_z - m * x_bc * u * r) / (body.inertia + m * x_bc**2
                                                 + 2 * j * b**2 / r_w**2)
    np.testing.assert_allclose([u_dot, r_dot], [expected_u_dot, expected_r_dot], rtol=1e-12)


def test_a_coasting_mecanum_robot_turns_its_velocity_slower_than_it_yaws():
    """SPEC: zeta0 = (u0, 0, r0), no offset, friction or input: r = r0 and the body velocity
    turns at w' = m r0 / (m + 4 J / r_w^2): u = u0 cos(w' t), v = -u0 sin(w' t)."""
    m, j, r_w, u0, r0 = 10.0, 0.004, 0.05, 0.5, 0.8
    layout = mecanum_4(wheel_radius=r_w, wheel_inertia=j)
    model = HolonomicDrive(Robot(mass=m, inertia=0.2), layout, [0.0] * 4)
    run = model.simulate(zeta0=[u0, 0.0, r0],
                         options=SimulationOptions(duration=5.0, dt=0.001, method="rk4"))
    turn = m * r0 / (m + 4 * j / r_w**2)
    np.testing.assert_allclose(run.zeta[:, 2], r0, atol=1e-12)
    np.testing.assert_allclose(run.zeta[:, 0], u0 * np.cos(turn * run.t), atol=1e-10)
    np.testing.assert_allclose(run.zeta[:, 1], -u0 * np.sin(turn * run.t), atol=1e-10)
    assert turn < 0.9 * r0  # the wheels' spin really changes the motion


def test_the_energy_balance_holds_with_spin_energy_and_varying_torques():
    """T(t) - T(0) = integral of (zeta . H^T tau_w - zeta^T B zeta) dt, T with the wheels."""
    layout = mecanum_4(wheel_inertia=[0.01, 0.02, 0.015, 0.03])
    torques = Schedule.sine([0.2, 0.0, -0.1, 0.1], [0.3, 0.2, 0.1, 0.4], [1.0, 3.0, 2.0, 0.7],
                            [0.0, 0.5, 1.0, 1.5], 4, "wheel torques")
    model = HolonomicDrive(BODY, layout, torques)
    run = model.simulate(zeta0=[0.2, 0.1, -0.3],
                         options=SimulationOptions(duration=6.0, dt=0.001, method="rk4"))
    spins = layout.spin_rates(run.zeta)
    tau_w = np.column_stack([run.extra[f"tau_w_{i}"] for i in range(1, 5)])
    power_in = np.sum(tau_w * spins, axis=1)
    dissipated = np.einsum("ni,i,ni->n", run.zeta, np.array(BODY.viscous), run.zeta)
    from scipy.integrate import simpson

    work = simpson(power_in - dissipated, x=run.t)
    body_and_wheels = (0.5 * np.einsum("ni,ij,nj->n", run.zeta, mass_matrix(BODY), run.zeta)
                       + 0.5 * np.sum(layout.inertias * spins**2, axis=1))
    change = body_and_wheels[-1] - body_and_wheels[0]
    assert abs(change) > 0.1
    np.testing.assert_allclose(change, work, rtol=1e-8)
    without = HolonomicDrive(BODY, mecanum_4(), torques).simulate(
        zeta0=[0.2, 0.1, -0.3], options=SimulationOptions(duration=6.0, dt=0.001, method="rk4"))
    assert np.abs(without.zeta - run.zeta).max() > 1e-2  # the inertia matters here


def test_vanishing_wheel_inertia_gives_the_body_alone():
    torques = [0.1, 0.2, -0.1, 0.05]
    options = SimulationOptions(duration=2.0, dt=0.01, method="rk4")
    plain = HolonomicDrive(BODY, mecanum_4(), torques).simulate(options=options)
    gaps = [np.abs(HolonomicDrive(BODY, mecanum_4(wheel_inertia=j), torques).simulate(
        options=options).zeta - plain.zeta).max() for j in (1e-5, 1e-8, 1e-11)]
    np.testing.assert_allclose(gaps[1] / gaps[0], 1e-3, rtol=0.05)  # first order in J
    np.testing.assert_allclose(gaps[2] / gaps[1], 1e-3, rtol=0.05)
    assert gaps[2] < 1e-7
    assert HolonomicDrive(BODY, mecanum_4(wheel_inertia=0.0), torques).robot == BODY


@pytest.mark.parametrize(("call", "path"), [
    (lambda: mecanum_4(wheel_inertia=-0.1), "wheel_inertia"),
    (lambda: mecanum_4(wheel_inertia=[0.1, 0.1]), "wheel_inertia"),
    (lambda: preset("omni-3", wheel_inertia="heavy"), "wheel_inertia"),
    (lambda: Robot(drive_inertia=[[1, 2, 0], [0, 1, 0], [0, 0, 1]]), "drive_inertia"),
    (lambda: Robot(drive_inertia=[[-1, 0, 0], [0, 0, 0], [0, 0, 0]]), "drive_inertia"),
    (lambda: Robot(drive_inertia=[[1, 0], [0, 1]]), "drive_inertia"),
    (lambda: with_drive_train("robot", mecanum_4()), "robot"),
])
def test_bad_drive_train_values_name_the_field(call, path):
    with pytest.raises(ConfigError) as caught:
        call()
    assert caught.value.path.split("[")[0] == path


def test_a_robot_with_a_drive_train_runs_the_same_on_every_path():
    """Reference path, compiled kernel and batch all take D + H^T diag(J) H."""
    robot = with_drive_train(BODY, mecanum_4(wheel_inertia=0.02))
    wrench = [1.0, -0.5, 0.2]
    python = simulate(robot, wrench=wrench, duration=2.0, dt=0.01, method="rk4", engine="python")
    compiled = simulate(robot, wrench=wrench, duration=2.0, dt=0.01, method="rk4",
                        engine="compiled")
    batch = simulate_batch([BODY, robot], wrench=wrench, duration=2.0, dt=0.01, method="rk4")
    np.testing.assert_allclose(compiled.zeta, python.zeta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(batch.trajectory(1).zeta, python.zeta, rtol=0, atol=1e-12)
    body = simulate(BODY, wrench=wrench, duration=2.0, dt=0.01, method="rk4")
    np.testing.assert_allclose(batch.trajectory(0).zeta, body.zeta, rtol=0, atol=1e-12)
    assert np.abs(body.zeta - python.zeta).max() > 1e-2
    assert batch.robots.robot(1) == robot


@pytest.mark.parametrize("method", ["rk4", "euler", "semi-implicit-euler"])
@pytest.mark.parametrize("kind", ["constant", "piecewise", "table"])
def test_holonomic_torque_schedules_run_compiled_with_the_wheels_inertia(kind, method):
    """tau = H^T tau_w maps a constant, piecewise or table schedule row by row, and
    D + H^T diag(J) H is the robot's mass matrix: the compiled kernel equals the reference
    path to 1e-12; a sine, or torques beyond the limits (clipped), stays on the reference."""
    from wmrsim.sim.drives import WheelDrive

    rows = [[0.1, 0.2, -0.1, 0.05], [0.0, 0.0, 0.3, 0.1], [-0.2, 0.1, 0.0, 0.0]]
    torques = {"constant": rows[0],
               "piecewise": Schedule.piecewise([0.0, 1.0, 2.0], rows, 4, "N m"),
               "table": Schedule.table([0.0, 1.0, 3.0], rows, 4, "N m")}[kind]
    model = HolonomicDrive(BODY, mecanum_4(wheel_inertia=0.01), torques)
    python = model.simulate(options=SimulationOptions(duration=3.0, dt=1e-3, method=method,
                                                      engine="python"))
    compiled = model.simulate(options=SimulationOptions(duration=3.0, dt=1e-3, method=method,
                                                        engine="compiled"))
    assert "compiled" in compiled.message
    np.testing.assert_allclose(compiled.eta, python.eta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.zeta, python.zeta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.extra["tau_w_3"], python.extra["tau_w_3"], atol=1e-15)
    sine = Schedule.sine([0.1] * 4, [0.1] * 4, [1.0] * 4, [0.0] * 4, 4, "N m")
    assert WheelDrive(mecanum_4(), sine).kernel_form() is None
    assert WheelDrive(mecanum_4(torque_limit=0.15), rows[0]).kernel_form() is None
