"""The equations of motion derived symbolically (SymPy), by Lagrange and by Newton–Euler.

The planar rigid body of the lecture: B at ``(x, y)`` with heading ``psi``, the
centre of mass C at ``(x_bc, y_bc)`` in body axes, mass ``m``, yaw inertia
``I_cz`` about C, driven by the wrench ``tau = (F_x, F_y, M_z)`` at B in body
axes (SPEC, "Body-frame equation of motion").

- **Lagrange** (generalised coordinates ``eta = (x, y, psi)``): the position of
  C in the inertial frame, its velocity, the kinetic energy
  ``T = 1/2 m |v_C|^2 + 1/2 I_cz psi_dot^2`` and Lagrange's equations
  ``d/dt dT/d eta_dot - dT/d eta = tau_eta`` give ``D_eta`` (the Hessian of T in
  the velocities) and ``n_eta`` (the rest); the body frame follows with
  ``eta_dot = J zeta``, ``eta_ddot = J zeta_dot + J_dot zeta`` and
  ``tau = J^T tau_eta``: ``D = J^T D_eta J``, ``n = J^T (D_eta J_dot zeta + n_eta)``.
- **Newton–Euler** (body axes): the velocity of C, ``v_C = (u - r y_bc, v + r x_bc)``,
  its acceleration in the rotating frame ``a_C = dv_C/dt + omega x v_C``, the
  force balance ``F = m a_C`` and the moment balance at C,
  ``M_C = I_cz r_dot``, transported to B: ``M_z = M_C + x_bc F_y - y_bc F_x``;
  ``D`` collects the accelerations' coefficients and ``n`` the rest; the
  inertial frame follows with ``D_eta = J D J^T``,
  ``n_eta = J (n - D J^T J_dot zeta)``.

Both end in the matrices :mod:`wmrsim.physics.dynamics` evaluates; the tests
hold them equal symbolically and numerically.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from wmrsim.errors import ConfigError

#: The derivations and the frames they end in.
METHODS = ("lagrange", "newton-euler")
FRAMES = ("body", "inertial")


@dataclass(frozen=True)
class Derivation:
    """A derivation's result: the matrices and the steps that led to them.

    Attributes
    ----------
    method, frame : str
    D, n : sympy.Matrix
        The body-frame mass matrix (3 x 3) and Coriolis–centripetal vector (3 x 1),
        in the parameters ``m, I_cz, x_bc, y_bc`` and the body velocity ``u, v, r``.
    D_eta, n_eta : sympy.Matrix or None
        The inertial form, in ``psi`` and ``x_dot, y_dot, psi_dot`` (inertial frame only).
    steps : dict
        Each intermediate quantity by name, in the order of the derivation.
    symbols : dict
        The symbols by name (``m``, ``I_cz``, ``x_bc``, ``y_bc``, ``u``, ``v``, ``r``,
        ``u_dot``, ``v_dot``, ``r_dot``, ``psi``, ``x_dot``, ``y_dot``, ``psi_dot``).
    """

    method: str
    frame: str
    D: Any
    n: Any
    D_eta: Any = None
    n_eta: Any = None
    steps: dict[str, Any] = field(default_factory=dict)
    symbols: dict[str, Any] = field(default_factory=dict)


def symbols() -> dict[str, Any]:
    """The derivation's symbols by name (real; ``m`` and ``I_cz`` positive)."""
    import sympy as sp

    m, i_cz = sp.symbols("m I_cz", positive=True)
    names = ("x y x_bc y_bc u v r u_dot v_dot r_dot psi x_dot y_dot psi_dot x_ddot y_ddot "
             "psi_ddot")
    return {"m": m, "I_cz": i_cz, **dict(zip(names.split(), sp.symbols(names, real=True),
                                             strict=True))}


def rotation(psi: Any) -> Any:
    """``J(psi)`` as a SymPy matrix."""
    import sympy as sp

    return sp.Matrix([[sp.cos(psi), -sp.sin(psi), 0], [sp.sin(psi), sp.cos(psi), 0],
                      [0, 0, 1]])


def _lagrange(s: dict[str, Any]) -> tuple[Any, Any, dict[str, Any]]:
    """``D_eta``, ``n_eta`` and the steps of Lagrange's equations in ``eta``."""
    import sympy as sp

    t = sp.Symbol("t", real=True)
    x, y, psi = (sp.Function(name, real=True)(t) for name in ("x", "y", "psi"))
    m, i_cz, x_bc, y_bc = s["m"], s["I_cz"], s["x_bc"], s["y_bc"]
    r_c = sp.Matrix([x, y]) + rotation(psi)[:2, :2] @ sp.Matrix([x_bc, y_bc])
    v_c = r_c.diff(t)
    kinetic = sp.Rational(1, 2) * m * (v_c.T @ v_c)[0] + sp.Rational(1, 2) * i_cz \
        * psi.diff(t) ** 2
    q = [x, y, psi]
    equations = [sp.diff(kinetic.diff(qi.diff(t)), t) - kinetic.diff(qi) for qi in q]
    # functions of time -> plain symbols: eta, eta_dot, eta_ddot
    plain = {**{qi.diff(t, 2): s[f"{n}_ddot"] for qi, n in zip(q, ("x", "y", "psi"),
                                                               strict=True)},
             **{qi.diff(t): s[f"{n}_dot"] for qi, n in zip(q, ("x", "y", "psi"), strict=True)},
             psi: s["psi"], x: s["x"], y: s["y"]}
    lhs = sp.Matrix([sp.expand(e.subs(plain)) for e in equations])
    accelerations = [s["x_ddot"], s["y_ddot"], s["psi_ddot"]]
    d_eta = sp.simplify(lhs.jacobian(accelerations))
    n_eta = sp.simplify(lhs - d_eta @ sp.Matrix(accelerations))
    steps = {"r_C": r_c.subs(plain), "v_C": v_c.subs(plain), "T": sp.simplify(kinetic.subs(
        plain)), "lagrange_equations": lhs}
    return d_eta, n_eta, steps


def _newton_euler(s: dict[str, Any]) -> tuple[Any, Any, dict[str, Any]]:
    """``D``, ``n`` and the steps of the force and moment balances in body axes."""
    import sympy as sp

    m, i_cz, x_bc, y_bc = s["m"], s["I_cz"], s["x_bc"], s["y_bc"]
    u, v, r, u_dot, v_dot, r_dot = (s[k] for k in ("u", "v", "r", "u_dot", "v_dot", "r_dot"))
    v_c = sp.Matrix([u - r * y_bc, v + r * x_bc])
    # d/dt in the rotating frame, plus omega x v_C with omega = r z
    a_c = sp.Matrix([u_dot - r_dot * y_bc - r * v_c[1], v_dot + r_dot * x_bc + r * v_c[0]])
    force = m * a_c
    moment_c = i_cz * r_dot
    moment_b = moment_c + x_bc * force[1] - y_bc * force[0]
    tau = sp.Matrix([sp.expand(force[0]), sp.expand(force[1]), sp.expand(moment_b)])
    rates = [u_dot, v_dot, r_dot]
    d = sp.simplify(tau.jacobian(rates))
    n = sp.simplify(tau - d @ sp.Matrix(rates))
    steps = {"v_C": v_c, "a_C": a_c, "F = m a_C": force, "M_C = I_cz r_dot": moment_c,
             "M_z = M_C + r_BC x F": moment_b}
    return d, n, steps


def derive(method: str = "lagrange", frame: str = "body") -> Derivation:
    """Derive ``D`` and ``n(zeta)`` (and for ``frame="inertial"`` also ``D_eta``,
    ``n_eta``) by Lagrange's equations or by the Newton–Euler balances.

    Examples
    --------
    >>> from wmrsim.symbolic import derive
    >>> derive("newton-euler").D[2, 2]
    I_cz + m*x_bc**2 + m*y_bc**2
    """
    import sympy as sp

    if method not in METHODS:
        raise ConfigError("method", method, f"one of {', '.join(METHODS)}")
    if frame not in FRAMES:
        raise ConfigError("frame", frame, f"one of {', '.join(FRAMES)}")
    s = symbols()
    j = rotation(s["psi"])
    zeta = sp.Matrix([s["u"], s["v"], s["r"]])
    j_dot = j.diff(s["psi"]) * s["r"]
    if method == "lagrange":
        d_eta, n_eta, steps = _lagrange(s)
        eta_dot = j @ zeta
        velocity = {s["x_dot"]: eta_dot[0], s["y_dot"]: eta_dot[1], s["psi_dot"]: eta_dot[2]}
        d = sp.simplify(j.T @ d_eta @ j)
        n = sp.simplify(j.T @ (d_eta @ j_dot @ zeta + n_eta.subs(velocity)))
        steps["D = J^T D_eta J"], steps["n = J^T (D_eta J_dot zeta + n_eta)"] = d, n
    else:
        d, n, steps = _newton_euler(s)
        d_eta = n_eta = None
    if frame == "inertial" and d_eta is None:
        eta_dot = sp.Matrix([s["x_dot"], s["y_dot"], s["psi_dot"]])
        body = j.T @ eta_dot
        velocity = {s["u"]: body[0], s["v"]: body[1], s["r"]: body[2]}
        d_eta = sp.simplify(j @ d @ j.T)
        n_eta = sp.simplify((j @ (n - d @ j.T @ j_dot @ zeta)).subs(velocity))
        steps["D_eta = J D J^T"], steps["n_eta = J (n - D J^T J_dot zeta)"] = d_eta, n_eta
    if frame == "body":
        d_eta = n_eta = None
    return Derivation(method, frame, d, n, d_eta, n_eta, steps, s)


def numeric(expression: Any, derivation: Derivation, arguments: tuple[str, ...]) -> Any:
    """``expression`` as a NumPy function of the named symbols (``lambdify``), e.g.
    ``numeric(d.n, d, ("m", "x_bc", "y_bc", "u", "v", "r"))``."""
    import sympy as sp

    return sp.lambdify([derivation.symbols[name] for name in arguments], expression, "numpy")


#: The formats of :func:`document`.
FORMATS = ("markdown", "latex")

_TITLES = {"lagrange": "Lagrange's equations", "newton-euler": "the Newton–Euler balances"}
_WORDS = {
    "r_C": "The centre of mass C in the inertial frame: B's position plus C's offset turned "
           "by the heading.",
    "v_C": "The velocity of the centre of mass.",
    "T": "The kinetic energy: the translation of C and the rotation about it.",
    "lagrange_equations": "Lagrange's equations, d/dt ∂T/∂η̇ − ∂T/∂η = τ_η, in the "
                          "generalised coordinates η = (x, y, ψ).",
    "D = J^T D_eta J": "The body-frame mass matrix, with η̇ = J ζ and τ = Jᵀ τ_η.",
    "n = J^T (D_eta J_dot zeta + n_eta)": "The body-frame Coriolis and centripetal terms, with "
                                          "η̈ = J ζ̇ + J̇ ζ.",
    "a_C": "The acceleration of C in body axes: the rate of v_C plus ω × v_C (the frame "
           "turns at r).",
    "F = m a_C": "Newton's law for the force at B (the same force acts on the body at C).",
    "M_C = I_cz r_dot": "Euler's law about the centre of mass.",
    "M_z = M_C + r_BC x F": "The moment about B: the moment about C plus the force's moment "
                            "arm from B to C.",
    "D_eta = J D J^T": "The inertial-frame mass matrix.",
    "n_eta = J (n - D J^T J_dot zeta)": "The inertial-frame bias, with ζ = Jᵀ η̇.",
}


def _latex(value: Any, derivation: Derivation) -> str:
    """``value`` in the lecture's notation: dots over rates, subscripts for the offsets."""
    import sympy as sp

    s = derivation.symbols
    names = {s["I_cz"]: "I_{cz}", s["x_bc"]: "x_{bc}", s["y_bc"]: "y_{bc}", s["psi"]: r"\psi",
             **{s[f"{k}_dot"]: rf"\dot{{{k}}}" for k in ("u", "v", "r", "x", "y")},
             s["psi_dot"]: r"\dot{\psi}",
             **{s[f"{k}_ddot"]: rf"\ddot{{{k}}}" for k in ("x", "y")},
             s["psi_ddot"]: r"\ddot{\psi}"}
    return sp.latex(value, symbol_names=names)


def document(derivation: Derivation, format: str = "markdown") -> str:
    """The derivation as a document a student can read: each step in words and as an
    equation (LaTeX), ending in the matrices the simulator uses."""

    if format not in FORMATS:
        raise ConfigError("format", format, f"one of {', '.join(FORMATS)}")
    title = (f"The equations of motion of a planar robot by {_TITLES[derivation.method]} "
             f"({derivation.frame} frame)")
    blocks = [(name, _WORDS.get(name, name), value) for name, value in derivation.steps.items()]
    blocks += [("D", "The mass matrix the simulator uses (wmrsim.physics.dynamics.mass_matrix).",
                derivation.D),
               ("n", "The Coriolis and centripetal vector (coriolis_vector): "
                     "D ζ̇ + n(ζ) = τ + τ_friction.", derivation.n)]
    if derivation.D_eta is not None:
        blocks += [("D_eta", "The inertial form's mass matrix (inertial_mass_matrix).",
                    derivation.D_eta),
                   ("n_eta", "The inertial form's bias (inertial_bias): D_η η̈ + n_η = τ_η.",
                    derivation.n_eta)]
    names = {"r_C": r"r_C", "v_C": r"v_C", "T": "T", "lagrange_equations": r"\tau_\eta",
             "a_C": "a_C", "F = m a_C": "F", "M_C = I_cz r_dot": "M_C",
             "M_z = M_C + r_BC x F": "M_z", "D": "D", "n": r"n(\zeta)", "D_eta": r"D_\eta",
             "n_eta": r"n_\eta", "D = J^T D_eta J": "D", "D_eta = J D J^T": r"D_\eta",
             "n = J^T (D_eta J_dot zeta + n_eta)": r"n(\zeta)",
             "n_eta = J (n - D J^T J_dot zeta)": r"n_\eta"}
    if format == "markdown":
        lines = [f"# {title}", "",
                 "Symbols: mass m (kg), yaw inertia I_cz about the centre of mass C (kg m²), "
                 "C at (x_bc, y_bc) in body axes (m), pose η = (x, y, ψ), body velocity "
                 "ζ = (u, v, r), wrench τ = (F_x, F_y, M_z) at B (SPEC, docs/model.md).", ""]
        for name, words, value in blocks:
            lines += [f"**{name}.** {words}", "", "$$", f"{names.get(name, name)} = "
                      f"{_latex(value, derivation)}", "$$", ""]
        return "\n".join(lines)
    lines = [r"\documentclass{article}", r"\usepackage{amsmath}", r"\begin{document}",
             rf"\section*{{{title}}}"]
    for name, words, value in blocks:
        lines += [rf"\paragraph{{${names.get(name, name)}$}} {words}",
                  r"\begin{equation*}",
                  f"{names.get(name, name)} = {_latex(value, derivation)}",
                  r"\end{equation*}"]
    lines.append(r"\end{document}")
    return "\n".join(lines) + "\n"


def write_derivation(path: str, method: str = "lagrange", frame: str = "body",
                     format: str = "markdown") -> str:
    """Derive and write the document of :func:`document` to ``path`` (atomically)."""
    from wmrsim.io.formats import atomic_write

    text = document(derive(method, frame), format)
    with atomic_write(path) as stream:
        stream.write(text)
    return path
