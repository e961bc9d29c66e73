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

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, Text

#: Most point masses a derivation adds.
MAX_POINT_MASSES = 4
#: The derivations and the frames they end in.
METHODS = ("lagrange", "newton-euler")
FRAMES = ("body", "inertial")


@dataclass(frozen=True, eq=False)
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
    spin_rows : sympy.Matrix
        The wheels' spin rows ``H`` (k x 3; 0 x 3 without wheels).
    """

    method: str
    frame: str
    D: Any
    n: Any
    D_eta: Any = None
    n_eta: Any = None
    steps: dict[str, Any] = field(default_factory=dict)
    symbols: dict[str, Any] = field(default_factory=dict)
    spin_rows: Any = None

    @property
    def parameters(self) -> tuple[str, ...]:
        """The names of the model's parameters, in the order :meth:`model` takes them: ``m``,
        ``I_cz``, ``x_bc``, ``y_bc``, then each extension's (point masses, ``b_u, b_v, b_r``,
        ``J_i``)."""
        names, k = ["m", "I_cz", "x_bc", "y_bc"], 1
        while f"m_{k}" in self.symbols:
            names += [f"m_{k}", f"x_{k}", f"y_{k}"]
            k += 1
        names += [f"b_{c}" for c in "uvr" if f"b_{c}" in self.symbols]
        names += [f"J_{i + 1}" for i in range(0 if self.spin_rows is None else self.spin_rows.rows)]
        return tuple(names)

    def model(self, values: dict[str, float], *, compiled: bool = False,
              footprint: tuple[float, float] | None = None) -> Any:
        """The body-frame equations as a :class:`~wmrsim.sim.custom.CustomModel` that
        :func:`wmrsim.simulate` runs: ``D`` and ``n`` lambdified to NumPy (``compiled``:
        to scalar code compiled with numba), at the parameter ``values`` (SI units) by
        name, every one of :attr:`parameters`. The run records the body ``m``, ``I_cz``,
        ``(x_bc, y_bc)`` (with ``footprint``, m) and the rest of ``D`` as its
        drive inertia, so its energies are the model's.

        Examples
        --------
        >>> import wmrsim
        >>> from wmrsim.symbolic import derive
        >>> model = derive(point_masses=1).model({"m": 10.0, "I_cz": 0.1, "x_bc": 0.0,
        ...     "y_bc": 0.0, "m_1": 2.0, "x_1": 0.1, "y_1": 0.0})
        >>> run = wmrsim.simulate(model, wrench=[0.0, 0.0, 0.1], duration=1.0, dt=0.01)
        >>> float(run.zeta[-1, 1]) < 0    # it turns about C, ahead of B: B swings right
        True
        """
        return symbolic_model(self, values, compiled=compiled, footprint=footprint)


def symbols() -> dict[str, Any]:
    """The derivation's symbols by name (real; ``m`` and ``I_cz`` positive)."""
    import sympy as sp

    m, i_cz = sp.symbols("m I_cz", positive=True)
    names = ("x y x_bc y_bc u v r u_dot v_dot r_dot psi x_dot y_dot psi_dot x_ddot y_ddot "
             "psi_ddot")
    return {"m": m, "I_cz": i_cz, **dict(zip(names.split(), sp.symbols(names, real=True),
                                             strict=True))}


def _tidy(expression: Any) -> Any:
    """``expression`` (or each entry of a matrix) expanded, ``sin^2 + cos^2`` reduced and
    common factors pulled out: the simplification these equations need, at a fraction of
    ``sympy.simplify``'s cost."""
    import sympy as sp

    def tidy(entry: Any) -> Any:
        return sp.factor_terms(sp.trigsimp(sp.expand(entry)))

    return expression.applyfunc(tidy) if isinstance(expression, sp.MatrixBase) else tidy(
        expression)


def rotation(psi: Any) -> Any:
    """``J(psi)`` as a SymPy matrix."""
    import sympy as sp

    return sp.Matrix([[sp.cos(psi), -sp.sin(psi), 0], [sp.sin(psi), sp.cos(psi), 0],
                      [0, 0, 1]])


#: One rigid part fixed to the body: its mass, its own yaw inertia about its centre of mass,
#: and that centre in body axes (symbols or numbers).
Part = tuple[Any, Any, Any, Any]


def _parts(s: dict[str, Any]) -> list[Part]:
    """The body, then each point mass of the derivation (no inertia of its own)."""
    parts = [(s["m"], s["I_cz"], s["x_bc"], s["y_bc"])]
    k = 1
    while f"m_{k}" in s:
        parts.append((s[f"m_{k}"], 0, s[f"x_{k}"], s[f"y_{k}"]))
        k += 1
    return parts


def _lagrange(s: dict[str, Any], rows: Any, stage: Callable[[str], None]
              ) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
    """``D``, ``n``, ``D_eta``, ``n_eta`` and the steps of Lagrange's equations.

    The generalised coordinates are ``eta`` and, with wheels, each wheel's angle
    ``phi_i``; the rolling constraints ``phi_dot = H J^T eta_dot`` enter as
    multipliers (Lagrange–d'Alembert), eliminated by projecting onto the allowed
    velocities ``q_dot = S zeta`` with ``S = [J; H]``: ``S^T (M q_ddot + c) = S^T Q``.
    Viscous friction enters as Rayleigh's function ``R = 1/2 zeta^T B zeta``.
    """
    import sympy as sp

    stage("the kinetic energy")
    t = sp.Symbol("t", real=True)
    names = ["x", "y", "psi", *(f"phi_{i + 1}" for i in range(rows.rows))]
    q = [sp.Function(name, real=True)(t) for name in names]
    x, y, psi = q[:3]
    kinetic, positions = 0, {}
    for k, (mass, inertia, px, py) in enumerate(_parts(s)):
        r_k = sp.Matrix([x, y]) + rotation(psi)[:2, :2] @ sp.Matrix([px, py])
        v_k = r_k.diff(t)
        kinetic += sp.Rational(1, 2) * mass * (v_k.T @ v_k)[0] \
            + sp.Rational(1, 2) * inertia * psi.diff(t) ** 2
        positions["C" if k == 0 else f"P{k}"] = (r_k, v_k)
    for i, phi in enumerate(q[3:]):
        kinetic += sp.Rational(1, 2) * s[f"J_{i + 1}"] * phi.diff(t) ** 2
    q_dot = [qi.diff(t) for qi in q]
    stage("Lagrange's equations")
    equations = [sp.diff(kinetic.diff(qd), t) - kinetic.diff(qi) for qi, qd in zip(q, q_dot,
                                                                               strict=True)]
    if "b_u" in s:  # Rayleigh's dissipation function in the body velocity
        body = rotation(psi).T @ sp.Matrix(q_dot[:3])
        rayleigh = sp.Rational(1, 2) * sum(s[f"b_{c}"] * body[i] ** 2
                                           for i, c in enumerate("uvr"))
        equations = [e + rayleigh.diff(qd) for e, qd in zip(equations, q_dot, strict=True)]
    plain, rates, accelerations = {}, [], []
    for qi, name in zip(q, names, strict=True):
        rate = s.setdefault(f"{name}_dot", sp.Symbol(f"{name}_dot", real=True))
        acceleration = s.setdefault(f"{name}_ddot", sp.Symbol(f"{name}_ddot", real=True))
        plain[qi.diff(t, 2)], plain[qi.diff(t)] = acceleration, rate
        rates.append(rate)
        accelerations.append(acceleration)
    plain.update({qi: s.setdefault(name, sp.Symbol(name, real=True))
                  for qi, name in zip(q, names, strict=True)})
    lhs = sp.Matrix([sp.expand(e.subs(plain)) for e in equations])
    stage("the mass matrix and the bias")
    m_q = _tidy(lhs.jacobian(accelerations))
    c_q = _tidy(lhs - m_q @ sp.Matrix(accelerations))
    steps: dict[str, Any] = {}
    for key, (r_k, v_k) in positions.items():
        steps[f"r_{key}"], steps[f"v_{key}"] = r_k.subs(plain), v_k.subs(plain)
    steps["T"] = _tidy(kinetic.subs(plain))
    steps["lagrange_equations"] = lhs
    j = rotation(s["psi"])
    zeta = sp.Matrix([s["u"], s["v"], s["r"]])
    select = sp.Matrix.vstack(j, rows)  # q_dot = S zeta
    select_dot = sp.Matrix.vstack(j.diff(s["psi"]) * s["r"], sp.zeros(rows.rows, 3))
    allowed = dict(zip(rates, select @ zeta, strict=True))
    stage("the body frame (q_dot = S zeta)")
    d = _tidy(select.T @ m_q @ select)
    n = _tidy(select.T @ (m_q @ select_dot @ zeta + c_q.subs(allowed)))
    if rows.rows:
        steps["constraints: phi_dot = H J^T eta_dot"] = rows
        steps["q_dot = S zeta"] = select
        steps["D = S^T M S"], steps["n = S^T (M S_dot zeta + c)"] = d, n
        return d, n, None, None, steps
    steps["D = J^T D_eta J"], steps["n = J^T (D_eta J_dot zeta + n_eta)"] = d, n
    return d, n, m_q, c_q, steps


def _newton_euler(s: dict[str, Any], rows: Any, stage: Callable[[str], None]
                  ) -> tuple[Any, Any, dict[str, Any]]:
    """``D``, ``n`` and the steps of the force and moment balances in body axes; with wheels,
    their axle equations ``J_i phi_ddot_i = tau_w,i - r_i f_i`` eliminated."""
    import sympy as sp

    stage("the force and moment balances")
    u, v, r, u_dot, v_dot, r_dot = (s[k] for k in ("u", "v", "r", "u_dot", "v_dot", "r_dot"))
    force, moment_b, steps = sp.zeros(2, 1), 0, {}
    for k, (mass, inertia, px, py) in enumerate(_parts(s)):
        v_k = sp.Matrix([u - r * py, v + r * px])
        # d/dt in the rotating frame, plus omega x v with omega = r z
        a_k = sp.Matrix([u_dot - r_dot * py - r * v_k[1], v_dot + r_dot * px + r * v_k[0]])
        f_k = mass * a_k
        force += f_k
        moment_b += inertia * r_dot + px * f_k[1] - py * f_k[0]
        key = "C" if k == 0 else f"P{k}"
        steps[f"v_{key}"], steps[f"a_{key}"] = v_k, a_k
        if k == 0:
            steps["F = m a_C"], steps["M_C = I_cz r_dot"] = f_k, inertia * r_dot
    if len(steps) > 4:
        steps["F = sum m_k a_k"] = force
    steps["M_z = M_C + r_BC x F"] = moment_b
    tau = sp.Matrix([sp.expand(force[0]), sp.expand(force[1]), sp.expand(moment_b)])
    if "b_u" in s:
        tau += sp.Matrix([s["b_u"] * u, s["b_v"] * v, s["b_r"] * r])
        steps["+ B zeta"] = tau
    rates = [u_dot, v_dot, r_dot]
    if rows.rows:  # H^T (r f) = H^T (tau_w - diag(J) H zeta_dot) acts on the body
        spins = sp.diag(*(s[f"J_{i + 1}"] for i in range(rows.rows)))
        steps["axle equations: r f = tau_w - diag(J) H zeta_dot"] = spins @ rows @ sp.Matrix(
            rates)
        tau += rows.T @ spins @ rows @ sp.Matrix(rates)
    d = _tidy(tau.jacobian(rates))
    n = _tidy(tau - d @ sp.Matrix(rates))
    return d, n, steps


def spin_rows(wheels: Any) -> Any:
    """The wheels' spin rows ``H`` (``phi_dot = H zeta``; 1/m, 1/m, 1) as a SymPy matrix: of
    a :class:`~wmrsim.physics.wheels.WheelLayout` or a preset's name (its numbers), or a
    SymPy matrix (k x 3) as given."""
    import sympy as sp

    from wmrsim.physics.wheels import WheelLayout, preset

    if wheels is None:
        return sp.zeros(0, 3)
    if isinstance(wheels, sp.MatrixBase):
        if wheels.cols != 3 or not 1 <= wheels.rows <= 16:
            raise ConfigError("wheels", f"a {wheels.rows} x {wheels.cols} matrix",
                              "one row (h_i1, h_i2, h_i3) per wheel, 1 to 16 wheels")
        if any(entry.has(sp.nan, sp.oo, -sp.oo, sp.zoo) for entry in wheels):
            raise ConfigError("wheels", wheels.tolist(), "spin rows of finite entries")
        return sp.Matrix(wheels)
    layout = preset(wheels) if isinstance(wheels, str) else wheels
    if not isinstance(layout, WheelLayout):
        raise ConfigError("wheels", type(wheels).__name__, "a WheelLayout, a preset's name "
                          "(e.g. 'differential') or a SymPy matrix of spin rows")
    return sp.Matrix([[_exact(value, float(np.abs(layout.spin_matrix).max())) for value in row]
                      for row in layout.spin_matrix.tolist()])


def _exact(value: float, scale: float) -> Any:
    """A layout's number as SymPy holds it exactly: round-off of a cosine (6e-17 for
    cos 90 deg) as 0, multiples of sqrt(2) and sqrt(3) (45 and 30 deg wheels) recognised,
    else the decimal as written."""
    import sympy as sp

    if abs(value) <= 1e-12 * scale:
        return sp.Integer(0)
    guess = sp.nsimplify(value, [sp.sqrt(2), sp.sqrt(3)], tolerance=1e-12 * max(1.0, abs(value)))
    if len(str(guess)) <= 24 and abs(float(guess) - value) <= 1e-12 * max(1.0, abs(value)):
        return guess
    return sp.Rational(repr(value))


def symbols_for(point_masses: int = 0, viscous: bool = False, wheels: int = 0
                ) -> dict[str, Any]:
    """:func:`symbols` with the extensions' parameters: ``m_k``, ``x_k``, ``y_k`` of each point
    mass (kg, m, m), ``b_u``, ``b_v``, ``b_r`` (N s/m, N s/m, N m s/rad), ``J_i`` of each
    wheel (kg m^2)."""
    import sympy as sp

    s = symbols()
    for k in range(1, point_masses + 1):
        s[f"m_{k}"] = sp.Symbol(f"m_{k}", positive=True)
        s[f"x_{k}"], s[f"y_{k}"] = sp.symbols(f"x_{k} y_{k}", real=True)
    if viscous:
        s.update({f"b_{c}": sp.Symbol(f"b_{c}", nonnegative=True) for c in "uvr"})
    s.update({f"J_{i}": sp.Symbol(f"J_{i}", nonnegative=True) for i in range(1, wheels + 1)})
    return s


def derive(method: str = "lagrange", frame: str = "body", *, point_masses: int = 0,
           viscous: bool = False, wheels: Any = None,
           progress: Callable[[str], None] | None = None) -> Derivation:
    """Derive ``D`` and ``n(zeta)`` (and for ``frame="inertial"`` also ``D_eta``,
    ``n_eta``) by Lagrange's equations or by the Newton–Euler balances.

    Parameters
    ----------
    method : {"lagrange", "newton-euler"}
    frame : {"body", "inertial"}
    point_masses : int
        Up to :data:`MAX_POINT_MASSES` point masses ``m_k`` fixed at body positions
        ``(x_k, y_k)``, k = 1, 2, ... (a payload, a battery): their kinetic energy
        (Lagrange) or their ``m_k a_k`` (Newton–Euler) joins the body's.
    viscous : bool
        Viscous friction ``B zeta``, ``B = diag(b_u, b_v, b_r)``, joins ``n`` (Rayleigh's
        dissipation function, or the friction force in the balances): then
        ``zeta^T n = zeta^T B zeta`` instead of 0.
    wheels : WheelLayout, str or sympy.Matrix, optional
        Wheels with spin inertias ``J_i`` about axles fixed in the body, spinning at
        ``phi_dot = H zeta`` (the layout's spin rows, or symbolic rows). Lagrange takes
        the rolling constraints as multipliers (Lagrange–d'Alembert) and eliminates them
        by projecting onto ``q_dot = S zeta``; Newton–Euler eliminates the wheels' axle
        equations. Both add ``H^T diag(J) H`` to ``D`` and leave ``n`` the body's (SPEC,
        "Drive train"): substituting the constraint into the Lagrangian would not.
    progress : callable, optional
        Called with the name of each stage as it starts (the largest derivations take a
        minute): a progress display's hook.

    Examples
    --------
    >>> from wmrsim.symbolic import derive
    >>> derive("newton-euler").D[2, 2]
    I_cz + m*x_bc**2 + m*y_bc**2
    >>> derive("lagrange", point_masses=1).D[0, 0]
    m + m_1
    """
    import sympy as sp

    if method not in METHODS:
        raise ConfigError("method", method, f"one of {', '.join(METHODS)}")
    if frame not in FRAMES:
        raise ConfigError("frame", frame, f"one of {', '.join(FRAMES)}")
    if isinstance(point_masses, bool) or not isinstance(point_masses, int) \
            or not 0 <= point_masses <= MAX_POINT_MASSES:
        raise ConfigError("point_masses", point_masses, f"a whole number from 0 to "
                          f"{MAX_POINT_MASSES} (each one grows the derivation; Lagrange's "
                          "with 4 and wheels takes up to a minute)")
    if not isinstance(viscous, bool):
        raise ConfigError("viscous", viscous, "True or False")
    rows = spin_rows(wheels)
    s = symbols_for(point_masses, viscous, rows.rows)
    j = rotation(s["psi"])
    zeta = sp.Matrix([s["u"], s["v"], s["r"]])
    j_dot = j.diff(s["psi"]) * s["r"]
    stage = progress or (lambda name: None)
    if method == "lagrange":
        d, n, d_eta, n_eta, steps = _lagrange(s, rows, stage)
    else:
        d, n, steps = _newton_euler(s, rows, stage)
        d_eta = n_eta = None
    if frame == "inertial" and d_eta is None:
        stage("the inertial frame (D_eta, n_eta)")
        eta_dot = sp.Matrix([s["x_dot"], s["y_dot"], s["psi_dot"]])
        body = j.T @ eta_dot
        velocity = {s["u"]: body[0], s["v"]: body[1], s["r"]: body[2]}
        d_eta = _tidy(j @ d @ j.T)
        n_eta = _tidy((j @ (n - d @ j.T @ j_dot @ zeta)).subs(velocity))
        steps["D_eta = J D J^T"], steps["n_eta = J (n - D J^T J_dot zeta)"] = d_eta, n_eta
    if frame == "body":
        d_eta = n_eta = None
    return Derivation(method, frame, d, n, d_eta, n_eta, steps, s, rows)


def _parameter_value(name: str, value: Any) -> float:
    """A parameter's value checked: finite; masses and ``I_cz`` positive, spin inertias and
    friction coefficients non-negative (SI units)."""
    import numbers

    key = f"values[{name!r}]"
    unit = {"m": "kg", "I": "kg m^2", "J": "kg m^2", "b": "SI"}.get(name[0], "m")
    try:
        number = float(value) if isinstance(value, numbers.Real) and not isinstance(
            value, bool) else math.nan
    except OverflowError:
        number = math.inf
    if not math.isfinite(number) or abs(number) > 1e12:
        raise ConfigError(key, value, f"a finite number within 1e12 ({unit})")
    if name == "m" or name == "I_cz" or (name.startswith("m_") and name[2:].isdigit()):
        if number <= 0:
            raise ConfigError(key, value, f"a positive number ({unit})")
    elif name[:2] in ("J_", "b_") and number < 0:
        raise ConfigError(key, value, f"a number >= 0 ({unit})")
    return number


def symbolic_model(derivation: Derivation, values: dict[str, float], *, compiled: bool = False,
                   footprint: tuple[float, float] | None = None) -> Any:
    """:meth:`Derivation.model`: the derivation's body-frame ``D`` and ``n`` at ``values`` as
    a :class:`~wmrsim.sim.custom.CustomModel`."""
    import sympy as sp

    from wmrsim.physics.robot import Robot
    from wmrsim.sim.custom import CustomModel

    names = derivation.parameters
    expected = f"a number (SI units) for each of {', '.join(names)} and nothing else"
    if not isinstance(values, dict):
        raise ConfigError("values", type(values).__name__, expected)
    missing = [name for name in names if name not in values]
    unknown = [str(name) for name in values if name not in names]
    if missing or unknown:
        raise ConfigError("values", Text(", ".join(
            ([f"no {', '.join(missing)}"] if missing else [])
            + ([f"unknown {', '.join(unknown[:8])}"] if unknown else []))), expected)
    values = {name: _parameter_value(name, values[name]) for name in names}
    s = derivation.symbols
    arguments = [s[name] for name in names]
    mass = sp.lambdify(arguments, derivation.D, "numpy")
    velocity = [s["u"], s["v"], s["r"]]
    if compiled:
        import numba

        scalar = numba.njit(cache=False)(sp.lambdify([*arguments, *velocity],
                                                     tuple(derivation.n), "math"))
    else:
        scalar = sp.lambdify([*arguments, *velocity], tuple(derivation.n), "numpy")

    def bias(p: Any, eta: Any, zeta: Any) -> Any:
        return np.array(scalar(*p, *zeta), dtype=float)

    parameters = {name: values[name] for name in names}
    body = Robot(mass=values["m"], inertia=values["I_cz"], com=(values["x_bc"], values["y_bc"]),
                 **({} if footprint is None else {"footprint": footprint}))
    return CustomModel(lambda p: mass(*p), bias, parameters, robot=body,
                       name=f"the derived model ({derivation.method})")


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
    "F = sum m_k a_k": "The force at B: the body's and every point mass's m a.",
    "+ B zeta": "The balances with the viscous friction B ζ moved to the left-hand side.",
    "constraints: phi_dot = H J^T eta_dot": "The rolling constraints: each wheel spins at "
                                             "φ̇_i = h_i · ζ (the rows of H), constraints on "
                                             "q = (x, y, ψ, φ_1, …) taken with multipliers "
                                             "(Lagrange–d'Alembert), never substituted into T.",
    "q_dot = S zeta": "The velocities the constraints allow: q̇ = S ζ, S = [J; H]; projecting "
                      "Lagrange's equations onto them, Sᵀ (M q̈ + c) = Sᵀ Q, removes the "
                      "multipliers.",
    "D = S^T M S": "The body-frame mass matrix, the wheels' spin inertia included.",
    "n = S^T (M S_dot zeta + c)": "The body-frame bias, with q̈ = S ζ̇ + Ṡ ζ: the wheels add "
                                  "nothing to it.",
    "axle equations: r f = tau_w - diag(J) H zeta_dot": "Each wheel's axle equation, "
                                                         "J_i φ̈_i = τ_w,i − r_i f_i with "
                                                         "φ̈ = H ζ̇: the traction the body "
                                                         "feels, Hᵀ (r f), eliminated.",
}


#: Each step's heading in a document, in the lecture's notation (not the step's key).
_HEADINGS = {
    "r_C": "Position of the centre of mass", "v_C": "Velocity of the centre of mass",
    "a_C": "Acceleration of the centre of mass", "T": "Kinetic energy",
    "lagrange_equations": "Lagrange's equations",
    "D = J^T D_eta J": "Mass matrix in the body frame, D = Jᵀ D_η J",
    "n = J^T (D_eta J_dot zeta + n_eta)": "Bias in the body frame, n = Jᵀ (D_η J̇ ζ + n_η)",
    "F = m a_C": "Newton's law, F = m a_C", "M_C = I_cz r_dot": "Euler's law, M_C = I_cz ṙ",
    "M_z = M_C + r_BC x F": "Moment about B, M_z = M_C + r_BC × F",
    "D_eta = J D J^T": "Mass matrix in the inertial frame, D_η = J D Jᵀ",
    "n_eta = J (n - D J^T J_dot zeta)": "Bias in the inertial frame, n_η = J (n − D Jᵀ J̇ ζ)",
    "F = sum m_k a_k": "Force at B, F = Σ m_k a_k", "+ B zeta": "Viscous friction, B ζ",
    "constraints: phi_dot = H J^T eta_dot": "Rolling constraints, φ̇ = H Jᵀ η̇",
    "q_dot = S zeta": "Allowed velocities, q̇ = S ζ",
    "D = S^T M S": "Mass matrix with the wheels, D = Sᵀ M S",
    "n = S^T (M S_dot zeta + c)": "Bias with the wheels, n = Sᵀ (M Ṡ ζ + c)",
    "axle equations: r f = tau_w - diag(J) H zeta_dot":
        "Axle equations, r f = τ_w − diag(J) H ζ̇",
    "D": "The simulator's mass matrix D", "n": "The simulator's bias n(ζ)",
    "D_eta": "The simulator's inertial mass matrix D_η", "n_eta": "The simulator's inertial "
                                                                "bias n_η",
}


def _heading(name: str) -> str:
    """The heading of step ``name`` (a point mass's: "Velocity of point mass 2")."""
    if name in _HEADINGS:
        return _HEADINGS[name]
    key, _, part = name.partition("_")
    if part.startswith("P") and key in ("r", "v", "a"):
        what = {"r": "Position", "v": "Velocity", "a": "Acceleration"}[key]
        return f"{what} of point mass {part[1:]}"
    return name


#: The left-hand side of each step's equation, in LaTeX.
_LABELS = {"T": "T", "lagrange_equations": r"\tau_\eta", "F = m a_C": "F",
           "M_C = I_cz r_dot": "M_C", "M_z = M_C + r_BC x F": "M_z", "D": "D",
           "n": r"n(\zeta)", "D_eta": r"D_\eta", "n_eta": r"n_\eta", "D = J^T D_eta J": "D",
           "D_eta = J D J^T": r"D_\eta", "n = J^T (D_eta J_dot zeta + n_eta)": r"n(\zeta)",
           "n_eta = J (n - D J^T J_dot zeta)": r"n_\eta", "F = sum m_k a_k": "F",
           "+ B zeta": r"\tau", "constraints: phi_dot = H J^T eta_dot": "H",
           "q_dot = S zeta": "S", "D = S^T M S": "D", "n = S^T (M S_dot zeta + c)": r"n(\zeta)",
           "axle equations: r f = tau_w - diag(J) H zeta_dot": r"\tau_w - r f"}


def _words(name: str) -> str:
    """What the step ``name`` is, in words."""
    if name in _WORDS:
        return _WORDS[name]
    key, _, part = name.partition("_")
    if part.startswith("P") and key in ("r", "v", "a"):
        what = {"r": "position in the inertial frame", "v": "velocity",
                "a": "acceleration in body axes"}[key]
        return f"The point mass {part[1:]}'s {what} (it sits at (x_{part[1:]}, y_{part[1:]}) " \
               "in body axes)."
    return name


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
    blocks = [(name, _words(name), value) for name, value in derivation.steps.items()]
    blocks += [("D", "The mass matrix the simulator uses (wmrsim.physics.dynamics.mass_matrix).",
                derivation.D),
               ("n", "The Coriolis and centripetal vector (coriolis_vector): "
                     "D ζ̇ + n(ζ) = τ + τ_friction.", derivation.n)]
    if derivation.spin_rows is not None and derivation.spin_rows.rows:
        blocks[-1] = ("n", "The Coriolis and centripetal vector, the body's own: D ζ̇ + n(ζ) = "
                      "τ + Hᵀ τ_w + τ_friction, D now holding the wheels' Hᵀ diag(J) H.",
                      derivation.n)
    if derivation.D_eta is not None:
        blocks += [("D_eta", "The inertial form's mass matrix (inertial_mass_matrix).",
                    derivation.D_eta),
                   ("n_eta", "The inertial form's bias (inertial_bias): D_η η̈ + n_η = τ_η.",
                    derivation.n_eta)]
    names = _LABELS | {f"{key}_{part}": f"{key}_{{{part}}}" for key in ("r", "v", "a")
                       for part in ("C", *(f"P{k}" for k in range(1, 9)))}
    if format == "markdown":
        lines = [f"# {title}", "",
                 "Symbols: mass m (kg), yaw inertia I_cz about the centre of mass C (kg m²), "
                 "C at (x_bc, y_bc) in body axes (m), pose η = (x, y, ψ), body velocity "
                 "ζ = (u, v, r), wrench τ = (F_x, F_y, M_z) at B (docs/model.md).", ""]
        for name, words, value in blocks:
            lines += [f"**{_heading(name)}.** {words}", "", "$$", f"{names.get(name, name)} = "
                      f"{_latex(value, derivation)}", "$$", ""]
        return "\n".join([*lines, f"<!-- {MARK} -->", ""])
    lines = [r"\documentclass{article}", r"\usepackage{amsmath}", r"\begin{document}",
             rf"\section*{{{title}}}"]
    for name, words, value in blocks:
        lines += [rf"\paragraph{{${names.get(name, name)}$}} {words}",
                  r"\begin{equation*}",
                  f"{names.get(name, name)} = {_latex(value, derivation)}",
                  r"\end{equation*}"]
    lines += [r"\end{document}", f"% {MARK}"]
    return "\n".join(lines) + "\n"


#: The line by which a document this module wrote is recognised (the only files it replaces).
MARK = "written by wmrsim derive"
#: The file names each format is written to.
SUFFIXES = {"markdown": (".md", ".markdown"), "latex": (".tex",)}


def _check_target(path: str, format: str) -> None:
    """Refuse a path that is not a new file, or a document :func:`write_derivation` wrote,
    with the format's suffix: a derivation never replaces anything else."""
    from wmrsim.io.formats import has_mark, owned_target

    owned_target(path, "path", f"{format} derivation",
                 lambda target: has_mark(target, MARK.encode(), "tail", 256),
                 suffixes=SUFFIXES.get(format, ()))


def write_derivation(path: str, method: str = "lagrange", frame: str = "body",
                     format: str = "markdown", **extensions: Any) -> str:
    """Derive (with :func:`derive`'s ``extensions``: ``point_masses``, ``viscous``,
    ``wheels``, ``progress``) and write the document of :func:`document` to ``path`` (atomically).

    ``path`` ends in ``.md`` (markdown) or ``.tex`` (latex) and is a new file or a
    derivation written before: anything else is refused, never replaced.
    """
    from wmrsim.io.formats import atomic_write

    if format not in FORMATS:
        raise ConfigError("format", format, f"one of {', '.join(FORMATS)}")
    _check_target(path, format)
    stage = extensions.get("progress") or (lambda name: None)
    derivation = derive(method, frame, **extensions)
    stage(f"the {format} document")
    text = document(derivation, format)
    with atomic_write(path) as stream:
        stream.write(text)
    return path
