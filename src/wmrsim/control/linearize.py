"""Linearisation: ``A = df/dx``, ``B = df/du`` of ``x_dot = f(x, u)``, from analytic Jacobians.

Three models, chosen by the wheels:

- **the body under a wrench** (no ``layout``): ``x = [x, y, psi, u, v, r]`` (m, m,
  rad, m/s, m/s, rad/s), ``u = tau = [F_x, F_y, M_z]`` (N, N, N m)::

      f = [J(psi) zeta,  D^-1 (tau - n(zeta) - B zeta - c tanh(zeta / eps))]

      A = [[dJ/dpsi zeta e_psi^T,  J(psi)                       ],
           [0,                     -D^-1 (dn/dzeta + B + C(zeta))]],   B = [[0], [D^-1]]

  with ``C = diag(c / eps / cosh^2(zeta / eps))`` the Coulomb term's slope;
- **omni and mecanum wheels** (a holonomic ``layout``): the same state, ``u`` the
  wheel torques ``tau_w`` (N m), ``tau = H^T tau_w``, so ``B = [[0], [D^-1 H^T]]``;
  ``D`` holds the spinning wheels' ``H^T diag(J) H``;
- **a skid-steer** (a skid-steer ``layout``, with ``friction``): the same state and
  input, and the tyres' friction ``f_t(zeta)``
  (:func:`~wmrsim.physics.equations.tyre_wrench`) on the right, so its slope
  ``df_t/dzeta`` joins the friction's in ``A``: with ``g_i = k_i / eps sech^2(s_i)``
  of each tyre's longitudinal and lateral slip ``s_i``, its rows are
  ``[-sum g_l, 0, sum g_l y]``, ``[0, -sum g_t, -sum g_t x]`` and
  ``[sum g_l y, -sum g_t x, -sum (g_t x^2 + g_l y^2)]``;
- **a differential drive** (its reduced model, :mod:`wmrsim.physics.differential`):
  ``x = [x, y, psi, u, r]``, ``u = tau_w`` (2), ``zeta = S nu``, ``M = S^T D S``::

      f = [J(psi) S nu,  M^-1 S^T (H^T tau_w - n(S nu) - B S nu + c(S nu))]

:func:`linearize_along` does it at sampled times of a run. The tests hold every
Jacobian to central finite differences of the models' own right-hand sides.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError
from wmrsim.physics import equations
from wmrsim.physics.differential import ALLOWED_VELOCITIES, check_differential_layout
from wmrsim.physics.drivetrain import with_drive_train
from wmrsim.physics.dynamics import (
    coriolis_jacobian,
    coriolis_vector,
    coulomb_jacobian,
    friction_wrench,
    inverse_mass_matrix,
    mass_matrix,
)
from wmrsim.physics.kinematics import body_to_inertial, rotation, rotation_rate
from wmrsim.physics.robot import Robot
from wmrsim.physics.skid_steer import (
    SkidFriction,
    check_skid_steer_layout,
    contact_velocities,
    kernel_tyres,
    tyre_coefficients,
    wheel_loads,
)
from wmrsim.physics.wheels import WheelLayout, as_layout, preset
from wmrsim.validation import finite_vector

#: The states of the full and of the reduced (differential-drive) models.
BODY_STATE_NAMES = ("x", "y", "psi", "u", "v", "r")
REDUCED_STATE_NAMES = ("x", "y", "psi", "u", "r")
WRENCH_NAMES = ("F_x", "F_y", "M_z")


@dataclass(frozen=True)
class Linearization:
    """``x_dot ~ f0 + A (x - x0) + B (u - u0)`` about the point ``(x0, u0)``.

    Attributes
    ----------
    A : ndarray (n, n)
        ``df/dx`` (1/s for the velocity block; SI throughout).
    B : ndarray (n, k)
        ``df/du``.
    x0, u0, f0 : ndarray
        The point and ``f(x0, u0)``: ``f0 = 0`` only at an equilibrium.
    states, inputs : tuple of str
        The names of the state and input components, in order.
    model : str
        ``"body"``, ``"holonomic"`` or ``"differential"``.
    """

    A: np.ndarray
    B: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    f0: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    model: str

    def to_statespace(self) -> Any:
        """The linearisation as a ``control.StateSpace`` (python-control), with all states
        as outputs (``C = I``, ``D = 0``) and the names of :attr:`states` and :attr:`inputs`."""
        try:
            import control
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError("Linearization.to_statespace needs python-control: "
                              "pip install control") from None
        n = len(self.states)
        return control.ss(self.A, self.B, np.eye(n), np.zeros((n, len(self.inputs))),
                          states=list(self.states), inputs=list(self.inputs),
                          outputs=list(self.states))


def _model(robot: Robot, layout: Any) -> tuple[Robot, WheelLayout | None, str]:
    if not isinstance(robot, Robot):
        raise ConfigError("robot", type(robot).__name__, "a wmrsim.Robot")
    if layout is None:
        return robot, None, "body"
    layout = as_layout(preset(layout) if isinstance(layout, str) else layout)
    robot = with_drive_train(robot, layout)
    if layout.holonomic:
        return robot, layout, "holonomic"
    try:
        check_skid_steer_layout(layout)
    except ConfigError:
        check_differential_layout(layout)
        return robot, layout, "differential"
    return robot, layout, "skid-steer"


def tyre_slope(layout: WheelLayout, loads: np.ndarray, friction: SkidFriction,
               zeta: np.ndarray) -> np.ndarray:
    """``df_t/dzeta`` of the tyres' friction wrench (3 x 3; N s/m, N s, N m s/rad) of a
    skid-steer at the body velocity ``zeta``, loads ``loads`` (N)."""
    positions = np.array([wheel.position for wheel in layout.wheels])
    x, y = positions[:, 0], positions[:, 1]
    k_long, k_lat = tyre_coefficients(loads, friction)
    slip_long, slip_lat = contact_velocities(layout, zeta)
    g_l = k_long / friction.smoothing / np.cosh(slip_long / friction.smoothing) ** 2
    g_t = k_lat / friction.smoothing / np.cosh(slip_lat / friction.smoothing) ** 2
    return np.array([[-g_l.sum(), 0.0, (g_l * y).sum()],
                     [0.0, -g_t.sum(), -(g_t * x).sum()],
                     [(g_l * y).sum(), -(g_t * x).sum(), -(g_t * x**2 + g_l * y**2).sum()]])


def friction_slope(robot: Robot, zeta: np.ndarray) -> np.ndarray:
    """``dn/dzeta + B + C(zeta)``: how the body's bias and friction grow with ``zeta``
    (3 x 3; N s/m, N s, N m s/rad)."""
    slope = coriolis_jacobian(robot, zeta) + robot.damping_matrix
    return slope + coulomb_jacobian(robot, zeta) if robot.has_coulomb else slope


@np.errstate(all="ignore")  # a point too large for floating point is refused at the end
def linearize(robot: Robot, state: ArrayLike, input: ArrayLike, *,
              layout: WheelLayout | str | None = None,
              friction: SkidFriction | None = None) -> Linearization:
    """``A``, ``B`` of ``x_dot = f(x, u)`` at ``(state, input)``.

    Parameters
    ----------
    robot : Robot
    state : array
        ``[x, y, psi, u, v, r]`` (m, m, rad, m/s, m/s, rad/s); for a differential
        drive ``[x, y, psi, u, r]`` (``v`` is 0 by the constraint).
    input : array
        The wrench ``[F_x, F_y, M_z]`` (N, N, N m) without a layout, else one
        torque per wheel (N m).
    layout : WheelLayout or str, optional
        Omni or mecanum wheels (input: their torques), a skid-steer (with its tyres), or
        a differential drive (its reduced model); the wheels' spin inertia joins ``D``.
    friction : SkidFriction, optional
        A skid-steer's tyres (default ``SkidFriction()``); only for a skid-steer.

    Examples
    --------
    >>> import numpy as np, wmrsim
    >>> from wmrsim.control.linearize import linearize
    >>> robot = wmrsim.Robot(mass=10.0, inertia=0.1, viscous=0.5)
    >>> lin = linearize(robot, [0, 0, 0, 1.0, 0, 0], [0.5, 0, 0])
    >>> np.round(np.linalg.eigvals(lin.A[3:, 3:]).real, 3).tolist()  # -b/m, -b/m, -b/I
    [-0.05, -0.05, -5.0]
    """
    body = robot
    robot, wheels, model = _model(robot, layout)
    if friction is not None and model != "skid-steer":
        raise ConfigError("friction", friction, "no tyre friction: only a skid-steer's "
                          "linearisation has tyres")
    if friction is not None and not isinstance(friction, SkidFriction):
        raise ConfigError("friction", type(friction).__name__, "a wmrsim.SkidFriction")
    size = 5 if model == "differential" else 6
    x0 = finite_vector("state", state, size, "[x m, y m, psi rad, u m/s, r rad/s]"
                       if size == 5 else "[x m, y m, psi rad, u m/s, v m/s, r rad/s]")
    width = 3 if wheels is None else len(wheels)
    u0 = finite_vector("input", input, width, "[F_x N, F_y N, M_z N m]" if wheels is None
                       else f"{width} wheel torques (N m)")
    select = ALLOWED_VELOCITIES if model == "differential" else np.eye(3)
    velocity = x0[3:]
    zeta = select @ velocity
    tau = u0 if wheels is None else wheels.spin_matrix.T @ u0
    turn = rotation_rate(x0[2], 1.0)  # dJ/dpsi
    if model == "differential":
        reduced = select.T @ mass_matrix(robot) @ select
        inverse = np.linalg.inv(reduced) @ select.T
    else:
        inverse = np.asarray(inverse_mass_matrix(robot))
    a = np.zeros((size, size))
    a[:3, 2] = turn @ zeta
    a[:3, 3:] = rotation(x0[2]) @ select
    slope = friction_slope(robot, zeta)
    rest = tau - coriolis_vector(robot, zeta) + friction_wrench(robot, zeta)
    if model == "skid-steer":
        tyres = SkidFriction() if friction is None else friction
        loads = wheel_loads(body, wheels)
        slope = slope - tyre_slope(wheels, loads, tyres, zeta)
        rest = rest + np.array(equations.tyre_wrench(kernel_tyres(wheels, loads, tyres), *zeta))
    a[3:, 3:] = -inverse @ slope @ select
    b = np.zeros((size, width))
    b[3:] = inverse if wheels is None else inverse @ wheels.spin_matrix.T
    f0 = np.concatenate([body_to_inertial(x0[2], zeta), inverse @ rest])
    if not (np.isfinite(a).all() and np.isfinite(b).all() and np.isfinite(f0).all()):
        raise ConfigError("state", x0.tolist(), "a point whose rates are finite in floating "
                          "point (state and input of a robot's size, SI units)")
    inputs = WRENCH_NAMES if wheels is None else tuple(f"tau_w_{i + 1}" for i in range(width))
    states = REDUCED_STATE_NAMES if model == "differential" else BODY_STATE_NAMES
    return Linearization(a, b, x0, u0, f0, states, inputs, model)


def linearize_along(robot: Robot, trajectory: Any, times: ArrayLike, *,
                    layout: WheelLayout | str | None = None,
                    friction: SkidFriction | None = None) -> list[Linearization]:
    """:func:`linearize` at the stored rows of ``trajectory`` nearest each of ``times`` (s),
    with the run's input there: its wrench, or with ``layout`` its wheel torques
    (the ``tau_w_i`` signals of a wheel-driven run)."""
    from wmrsim.validation import floats

    t = floats("times", times, "times in s within the run")
    if t.ndim != 1 or not np.all(np.isfinite(t)) or t.size == 0 \
            or t.min() < trajectory.t[0] or t.max() > trajectory.t[-1]:
        raise ConfigError("times", t.tolist() if t.size <= 8 else f"{t.size} times",
                          f"finite times within the run, {trajectory.t[0]:g} ... "
                          f"{trajectory.t[-1]:g} s")
    rows = np.clip(np.searchsorted(trajectory.t, t), 0, len(trajectory) - 1)
    out = []
    for row in rows:
        zeta = trajectory.zeta[row]
        if layout is None:
            state, given = np.concatenate([trajectory.eta[row], zeta]), trajectory.tau[row]
        else:
            keys = sorted((key for key in trajectory.extra if key.startswith("tau_w_")),
                          key=lambda key: int(key.rsplit("_", 1)[1]))
            if not keys:
                raise ConfigError("trajectory", "a run without wheel torques (tau_w_i)",
                                  "a wheel-driven run for a layout, or layout=None")
            given = np.array([trajectory.extra[key][row] for key in keys])
            _, _, model = _model(robot, layout)
            state = np.concatenate([trajectory.eta[row], zeta[[0, 2]] if model ==
                                    "differential" else zeta])
        out.append(linearize(robot, state, given, layout=layout, friction=friction))
    return out
