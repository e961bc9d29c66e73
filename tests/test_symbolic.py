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
