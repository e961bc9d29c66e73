"""The symbolic derivation: Lagrange and Newton–Euler agree with each other symbolically,
with the numeric model to 1e-12, and with the identities the lecture states."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import wmrsim
from wmrsim.errors import ConfigError
from wmrsim.physics.dynamics import (
    coriolis_vector,
    inertial_bias,
    inertial_mass_matrix,
    mass_matrix,
)
from wmrsim.symbolic import derive, numeric


@pytest.fixture(scope="module")
def derivations():
    return {method: derive(method, "inertial") for method in ("lagrange", "newton-euler")}


def test_lagrange_and_newton_euler_agree_symbolically(derivations):
    lagrange, newton = derivations["lagrange"], derivations["newton-euler"]
    assert sp.simplify(lagrange.D - newton.D) == sp.zeros(3, 3)
    assert sp.simplify(lagrange.n - newton.n) == sp.zeros(3, 1)
    assert sp.simplify(lagrange.D_eta - newton.D_eta) == sp.zeros(3, 3)
    assert sp.simplify(lagrange.n_eta - newton.n_eta) == sp.zeros(3, 1)
    assert "T" in lagrange.steps and "a_C" in newton.steps


def test_the_identities_the_lecture_states(derivations):
    d = derivations["lagrange"]
    s = d.symbols
    zeta = sp.Matrix([s["u"], s["v"], s["r"]])
    assert sp.simplify((zeta.T @ d.n)[0]) == 0                     # n does no work
    assert d.D == d.D.T                                            # symmetric
    assert sp.simplify(d.D.det() - s["m"] ** 2 * s["I_cz"]) == 0   # det D = m^2 I_cz
    # positive definite: the leading minors are m, m^2 and m^2 I_cz
    assert sp.simplify(d.D[:2, :2].det() - s["m"] ** 2) == 0
    assert d.D.subs({s["x_bc"]: 0, s["y_bc"]: 0}) == sp.diag(s["m"], s["m"], s["I_cz"])


def test_the_derivations_are_the_numeric_model_to_1e_12(derivations):
    rng = np.random.default_rng(12)
    for derivation in derivations.values():
        d_of = numeric(derivation.D, derivation, ("m", "I_cz", "x_bc", "y_bc"))
        n_of = numeric(derivation.n, derivation, ("m", "x_bc", "y_bc", "u", "v", "r"))
        d_eta_of = numeric(derivation.D_eta, derivation, ("m", "I_cz", "x_bc", "y_bc", "psi"))
        n_eta_of = numeric(derivation.n_eta, derivation,
                           ("m", "x_bc", "y_bc", "psi", "x_dot", "y_dot", "psi_dot"))
        for _ in range(25):
            m, i_cz = rng.uniform(1, 30), rng.uniform(0.01, 3)
            com = tuple(rng.uniform(-0.4, 0.4, 2))
            robot = wmrsim.Robot(mass=m, inertia=i_cz, com=com)
            zeta, psi, eta_dot = rng.normal(size=3), rng.uniform(-4, 4), rng.normal(size=3)
            assert np.array(d_of(m, i_cz, *com), float) == pytest.approx(mass_matrix(robot),
                                                                          rel=1e-12, abs=1e-12)
            assert np.array(n_of(m, *com, *zeta), float).ravel() == pytest.approx(
                coriolis_vector(robot, zeta), rel=1e-12, abs=1e-12)
            assert np.array(d_eta_of(m, i_cz, *com, psi), float) == pytest.approx(
                inertial_mass_matrix(robot, psi), rel=1e-12, abs=1e-12)
            assert np.array(n_eta_of(m, *com, psi, *eta_dot), float).ravel() == pytest.approx(
                inertial_bias(robot, [0.0, 0.0, psi], eta_dot), rel=1e-12, abs=1e-12)


def test_bad_choices_are_refused():
    with pytest.raises(ConfigError, match="method: got 'hamilton'"):
        derive("hamilton")
    with pytest.raises(ConfigError, match="frame: got 'world'"):
        derive("lagrange", "world")
    assert derive("newton-euler", "body").D_eta is None


def test_wmrsim_derive_writes_the_derivation_a_student_reads(tmp_path, derivations):
    from tests.conftest import invoke

    from wmrsim.teach.symbolic import _latex

    out = tmp_path / "derivation.md"
    result = invoke("derive", "--frame", "inertial", "--out", out)
    assert result.exit_code == 0, result.output
    text = out.read_text()
    lagrange = derivations["lagrange"]
    assert text.startswith("# The equations of motion of a planar robot by Lagrange's")
    # it ends in the matrices the simulator uses, in the lecture's notation
    assert f"D = {_latex(lagrange.D, lagrange)}" in text
    assert f"n_\\eta = {_latex(lagrange.n_eta, lagrange)}" in text
    assert "\\dot{\\psi}" in text and "x_{bc}" in text
    latex = tmp_path / "derivation.tex"
    assert invoke("derive", "--method", "newton-euler", "--format", "latex", "--out",
                  latex).exit_code == 0
    document = latex.read_text()
    assert document.startswith("\\documentclass{article}") and document.count(
        "\\begin{equation*}") == document.count("\\end{equation*}") >= 6
    assert invoke("derive", "--format", "pdf", "--out", tmp_path / "x").exit_code == 2
    assert invoke("derive", "--out", tmp_path).exit_code == 2


# -- extensions: point masses, viscous terms, spinning wheels; the custom-model protocol

BODY = {"m": 8.0, "I_cz": 0.3, "x_bc": 0.04, "y_bc": -0.03}
PAYLOAD = {"m_1": 2.5, "x_1": 0.15, "y_1": 0.05}


def combined_robot(**extra) -> wmrsim.Robot:
    """The body and the payload as one rigid body: summed mass, the mass-weighted centre,
    the parallel-axis inertia about it (an independent path to the symbolic point mass)."""
    m, m1 = BODY["m"], PAYLOAD["m_1"]
    c, p = np.array([BODY["x_bc"], BODY["y_bc"]]), np.array([PAYLOAD["x_1"], PAYLOAD["y_1"]])
    total = m + m1
    com = (m * c + m1 * p) / total
    inertia = BODY["I_cz"] + m * np.sum((c - com) ** 2) + m1 * np.sum((p - com) ** 2)
    return wmrsim.Robot(mass=total, inertia=float(inertia), com=tuple(com), **extra)


@pytest.fixture(scope="module")
def extended():
    return {(method, kind): derive(method, **options) for method in ("lagrange", "newton-euler")
            for kind, options in (("payload", {"point_masses": 1, "viscous": True}),
                                  ("wheels", {"wheels": "differential"}))}


@pytest.mark.parametrize("kind", ["payload", "wheels"])
def test_the_extensions_agree_between_the_methods_symbolically(extended, kind):
    lagrange, newton = extended["lagrange", kind], extended["newton-euler", kind]
    assert sp.simplify(lagrange.D - newton.D) == sp.zeros(3, 3)
    assert sp.simplify(lagrange.n - newton.n) == sp.zeros(3, 1)
    assert lagrange.parameters == newton.parameters


@pytest.mark.parametrize("method", ["lagrange", "newton-euler"])
def test_a_point_mass_added_symbolically_is_the_combined_robot(extended, method):
    derivation = extended[method, "payload"]
    friction = {"b_u": 0.7, "b_v": 3.0, "b_r": 0.2}
    values = BODY | PAYLOAD | friction
    robot = combined_robot(viscous=(0.7, 3.0, 0.2))
    model = derivation.model(values)
    np.testing.assert_allclose(model.matrix(), mass_matrix(robot), rtol=1e-12, atol=1e-14)
    for zeta in np.random.default_rng(3).normal(size=(5, 3)):
        np.testing.assert_allclose(model.bias(model.values, np.zeros(3), zeta),
                                   coriolis_vector(robot, zeta) + robot.damping_matrix @ zeta,
                                   rtol=1e-12, atol=1e-12)
    # and it runs: the custom-model protocol against the built-in rigid body
    wrench = wmrsim.SineWrench((0.0, 0.0, 0.0), (2.0, 1.0, 0.3), (2.5, 2.5, 2.5), (0.0, 1.0, 2.0))
    options = {"duration": 4.0, "dt": 0.01, "method": "rk4"}
    custom = wmrsim.simulate(model, (0.1, 0.2, 0.3), (0.5, 0.0, 0.4), wrench, **options)
    built_in = wmrsim.simulate(robot, (0.1, 0.2, 0.3), (0.5, 0.0, 0.4), wrench, **options)
    np.testing.assert_allclose(custom.eta, built_in.eta, atol=1e-11)
    np.testing.assert_allclose(custom.zeta_dot, built_in.zeta_dot, atol=1e-10)
    np.testing.assert_allclose(custom.kinetic_energy, built_in.kinetic_energy, rtol=1e-11)
    assert abs(custom.energy_residual).max() < 1e-8 and custom.works()["W_viscous"][-1] < 0


@pytest.mark.parametrize("method", ["lagrange", "newton-euler"])
def test_a_symbolic_wheel_inertia_is_the_drive_train_model(extended, method):
    derivation = extended[method, "wheels"]
    layout = wmrsim.differential(wheel_inertia=(0.004, 0.006))
    robot = wmrsim.Robot(mass=BODY["m"], inertia=BODY["I_cz"], com=(BODY["x_bc"], BODY["y_bc"]))
    model = derivation.model(BODY | {"J_1": 0.004, "J_2": 0.006})
    driven = wmrsim.with_drive_train(robot, layout)
    np.testing.assert_allclose(model.matrix(), mass_matrix(driven), rtol=1e-12, atol=1e-14)
    zeta = np.array([0.6, -0.2, 0.9])
    np.testing.assert_allclose(model.bias(model.values, np.zeros(3), zeta),
                               coriolis_vector(robot, zeta), rtol=1e-12)
    # the SPEC's reduced model's first row: (m + 2J/r^2) u_dot is what D holds at y_bc = 0
    r_w = 0.1
    assert model.matrix()[0, 0] == pytest.approx(BODY["m"] + (0.004 + 0.006) / r_w ** 2)
    run = wmrsim.simulate(model, zeta0=(0.5, 0.0, 0.2), wrench=(1.0, 0.0, 0.1), duration=2.0,
                          dt=0.01, method="rk4")
    reference = wmrsim.simulate(driven, zeta0=(0.5, 0.0, 0.2), wrench=(1.0, 0.0, 0.1),
                                duration=2.0, dt=0.01, method="rk4", engine="python")
    np.testing.assert_allclose(run.eta, reference.eta, atol=1e-11)
    np.testing.assert_allclose(run.kinetic_energy, reference.kinetic_energy, rtol=1e-11)


def test_substituting_the_constraint_into_the_lagrangian_would_differ(extended):
    """The SPEC's warning, shown: the wheels' energy with phi_dot = H J^T eta_dot substituted,
    through Lagrange's equations in eta, adds velocity terms to n; the multiplier form adds
    none (the tests above: n is the body's)."""
    derivation = extended["lagrange", "wheels"]
    s = derivation.symbols
    t = sp.Symbol("t", real=True)
    q = [sp.Function(k, real=True)(t) for k in ("x", "y", "psi")]
    j = wmrsim.symbolic.rotation(q[2])
    spins = derivation.spin_rows @ j.T @ sp.Matrix([qi.diff(t) for qi in q])
    wheels = sum(sp.Rational(1, 2) * s[f"J_{i + 1}"] * spins[i] ** 2 for i in range(2))
    equations = sp.Matrix([sp.diff(wheels.diff(qi.diff(t)), t) - wheels.diff(qi) for qi in q])
    plain = {}
    for qi, k in zip(q, ("x", "y", "psi"), strict=True):
        plain[qi.diff(t, 2)], plain[qi.diff(t)], plain[qi] = (s[f"{k}_ddot"], s[f"{k}_dot"],
                                                               s[k])
    equations = equations.subs(plain)
    accelerations = [s["x_ddot"], s["y_ddot"], s["psi_ddot"]]
    m_w = equations.jacobian(accelerations)
    c_w = equations - m_w @ sp.Matrix(accelerations)
    zeta = sp.Matrix([s["u"], s["v"], s["r"]])
    j = wmrsim.symbolic.rotation(s["psi"])
    allowed = dict(zip((s["x_dot"], s["y_dot"], s["psi_dot"]), j @ zeta, strict=True))
    spurious = sp.simplify(j.T @ (m_w @ j.diff(s["psi"]) * s["r"] @ zeta + c_w.subs(allowed)))
    assert spurious != sp.zeros(3, 1)
    value = spurious.subs({s["J_1"]: 0.01, s["J_2"]: 0.01, s["u"]: 1.0, s["v"]: 0.0,
                           s["r"]: 0.5, s["psi"]: 0.3})
    assert float(sp.Abs(value[1])) > 0.1  # a sideways force from spinning wheels: spurious


def test_a_compiled_model_is_the_numpy_one(extended):
    derivation = extended["newton-euler", "payload"]
    values = BODY | PAYLOAD | {"b_u": 0.7, "b_v": 3.0, "b_r": 0.2}
    fast, plain = derivation.model(values, compiled=True), derivation.model(values)
    zeta = np.array([0.3, -0.1, 0.8])
    np.testing.assert_allclose(fast.bias(fast.values, np.zeros(3), zeta),
                               plain.bias(plain.values, np.zeros(3), zeta), rtol=1e-14)


def test_the_extensions_and_custom_models_refuse_bad_input(extended):
    derivation = extended["newton-euler", "payload"]
    with pytest.raises(ConfigError, match="values.*m_1"):
        derivation.model(BODY)
    with pytest.raises(ConfigError, match="point_masses"):
        derive(point_masses=-1)
    with pytest.raises(ConfigError, match="point_masses"):
        derive(point_masses=True)
    with pytest.raises(ConfigError, match="wheels"):
        derive(wheels=42)
    with pytest.raises(ConfigError, match="wheels"):
        derive(wheels=sp.zeros(2, 2))
    with pytest.raises(ConfigError, match="mass_matrix"):
        wmrsim.simulate(wmrsim.CustomModel(np.diag([1.0, -1.0, 1.0]),
                                           lambda p, e, z: np.zeros(3)))
    with pytest.raises(ConfigError, match="mass_matrix"):
        wmrsim.simulate(wmrsim.CustomModel([[np.nan] * 3] * 3, lambda p, e, z: np.zeros(3)))
    with pytest.raises(ConfigError, match="bias"):
        wmrsim.simulate(wmrsim.CustomModel(np.eye(3), lambda p, e, z: [1.0, 2.0]))
    with pytest.raises(ConfigError, match="bias.*ZeroDivisionError"):
        wmrsim.simulate(wmrsim.CustomModel(np.eye(3), lambda p, e, z: 1 / 0))
    with pytest.raises(ConfigError, match="bias"):
        wmrsim.CustomModel(np.eye(3), "n(zeta)")
    with pytest.raises(ConfigError, match=r"parameters\['c'\]"):
        wmrsim.CustomModel(np.eye(3), lambda p, e, z: np.zeros(3), parameters={"c": np.nan})
    model = wmrsim.CustomModel(np.eye(3), lambda p, e, z: np.zeros(3))
    with pytest.raises(ConfigError, match="frame.*'body'"):
        wmrsim.simulate(model, frame="inertial")
    with pytest.raises(ConfigError, match="robot"):
        wmrsim.simulate(wmrsim.CustomModel(np.eye(3) * 0.1, lambda p, e, z: np.zeros(3),
                                           robot=wmrsim.Robot(mass=10.0)))
    with pytest.raises(ConfigError, match="wrench"):
        wmrsim.simulate(model, wrench=wmrsim.WheelDrive(wmrsim.mecanum_4(), [0.1] * 4))


def test_wmrsim_derive_writes_an_extended_derivation(tmp_path):
    from tests.conftest import invoke

    out = tmp_path / "wheels.md"
    result = invoke("derive", "--method", "newton-euler", "--point-masses", "1", "--viscous",
                    "--wheels", "differential", "--out", out)
    assert result.exit_code == 0, result.output
    text = out.read_text()
    assert "J_{1}" in text and "m_{1}" in text and "b_{u}" in text and "axle equation" in text
    assert invoke("derive", "--point-masses", "99", "--out", out).exit_code == 2
    assert invoke("derive", "--wheels", "tricycle", "--out", out).exit_code == 2


def test_wmrsim_derive_never_replaces_a_file_it_did_not_write(tmp_path):
    from tests.conftest import invoke

    foreign = tmp_path / "notes.md"
    foreign.write_text("my own notes\n")
    result = invoke("derive", "--method", "newton-euler", "--out", foreign)
    assert result.exit_code == 2 and "someone else's" in result.output
    assert foreign.read_text() == "my own notes\n"
    ours = tmp_path / "derivation.md"
    for _ in range(2):  # a derivation it wrote is replaced
        assert invoke("derive", "--method", "newton-euler", "--out", ours).exit_code == 0
    csv = tmp_path / "trajectory.csv"
    csv.write_text("t,x\n0,0\n")
    assert invoke("derive", "--out", csv).exit_code == 2 and csv.read_text() == "t,x\n0,0\n"
    assert invoke("derive", "--format", "latex", "--out", tmp_path / "d.md").exit_code == 2
    result = invoke("derive", "--method", "newton-euler", "--out", foreign / "x.md")
    assert result.exit_code == 2 and "--out" in result.output and "is a file" in result.output
    result = invoke("derive", "--method", "newton-euler", "--wheels", "nope", "--out", ours)
    assert result.exit_code == 2 and "--wheels" in result.output


def test_preset_wheels_come_out_exact():
    omni = derive("newton-euler", wheels="omni-3")
    assert omni.D[0, 1] == 100 * sp.sqrt(3) * (omni.symbols["J_2"] - omni.symbols["J_3"])
    assert not omni.D[1, 1].has(sp.Float) and omni.D[0, 0].coeff(omni.symbols["J_1"]) == 0
    with pytest.raises(ConfigError, match="wheels"):
        derive(wheels=sp.Matrix([[sp.nan, 0, 0]]))


def test_model_values_are_checked_by_name(extended):
    derivation = extended["newton-euler", "payload"]
    values = BODY | PAYLOAD | {"b_u": 0.7, "b_v": 3.0, "b_r": 0.2}
    with pytest.raises(ConfigError, match=r"values\['m_1'\].*positive"):
        derivation.model(values | {"m_1": -0.5})
    with pytest.raises(ConfigError, match=r"values\['b_v'\]"):
        derivation.model(values | {"b_v": -1e-3})
    with pytest.raises(ConfigError, match=r"values\['x_1'\]"):
        derivation.model(values | {"x_1": 10 ** 400})
    with pytest.raises(ConfigError, match="unknown zz"):
        derivation.model(values | {"zz": 1.0})
    assert derivation.model(values | {"m_1": np.float32(2.5)}).parameters["m_1"] == 2.5


def test_custom_mass_matrices_that_misbehave_are_refused_by_name():
    zero = lambda p, e, z: np.zeros(3)  # noqa: E731
    with pytest.raises(ConfigError, match="mass_matrix.*ZeroDivisionError"):
        wmrsim.simulate(wmrsim.CustomModel(lambda p: 1 / 0, zero))
    with pytest.raises(ConfigError, match="mass_matrix.*TypeError"):
        wmrsim.simulate(wmrsim.CustomModel(lambda: np.eye(3), zero))
    with pytest.raises(ConfigError, match="mass_matrix"):
        wmrsim.simulate(wmrsim.CustomModel(np.eye(3) * 1e308, zero))
    with pytest.raises(ConfigError, match="ill-conditioned"):
        wmrsim.simulate(wmrsim.CustomModel(np.diag([1e10, 1.0, 1e-3]), zero))
    with pytest.raises(ConfigError, match=r"parameters\['a'\]"):
        wmrsim.CustomModel(np.eye(3), zero, {"a": 10 ** 400})
    assert wmrsim.CustomModel(np.eye(3), zero, {"a": np.int64(3)}).parameters == {"a": 3.0}



@pytest.mark.slow
@pytest.mark.parametrize("method", ["lagrange", "newton-euler"])
def test_the_document_reads_in_words_and_reports_its_stages(method):
    from wmrsim.teach.symbolic import _HEADINGS, derive, document

    stages = []
    derivation = derive(method, "inertial", point_masses=1, viscous=True, wheels="differential",
                        progress=stages.append)
    text = document(derivation)
    headings = [line.split(".**")[0][2:] for line in text.splitlines() if line.startswith("**")]
    assert len(headings) == len(derivation.steps) + 4
    for key in derivation.steps:  # every step is named in words, not by its key
        assert key in _HEADINGS or key[:2] in ("r_", "v_", "a_")
    internal = ("lagrange_equations", "SPEC", "_dot", "_ddot", "zeta", "eta_dot", "D_eta J")
    assert not [word for word in internal for heading in headings if word in heading], headings
    assert "SPEC" not in text
    expected = {"lagrange": ["the kinetic energy", "Lagrange's equations",
                             "the mass matrix and the bias", "the body frame (q_dot = S zeta)",
                             "the inertial frame (D_eta, n_eta)"],
                "newton-euler": ["the force and moment balances",
                                 "the inertial frame (D_eta, n_eta)"]}[method]
    assert stages == expected


def test_the_default_document_follows_the_format(tmp_path, monkeypatch):
    from tests.conftest import invoke

    monkeypatch.chdir(tmp_path)
    result = invoke("derive", "--method", "newton-euler", "--format", "latex")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "derivation.tex").read_text().startswith(r"\documentclass")
    assert invoke("derive", "--method", "newton-euler").exit_code == 0
    assert (tmp_path / "derivation.md").read_text().startswith("# The equations of motion")
