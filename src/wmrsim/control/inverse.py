"""Inverse dynamics along a desired trajectory, and its allocation to the wheels.

Inverse dynamics (SPEC): for a reference ``eta_d(t)`` with its derivatives,

    tau_eta = D_eta(psi_d) eta_ddot_d + n_eta(eta_d, eta_dot_d) - J tau_friction,
    tau = J(psi_d)^T tau_eta,

the wrench that makes the model follow ``eta_d`` exactly (including the part
that cancels the model's friction). :func:`allocate_to_wheels` turns it into
wheel torques for a layout.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.control.references import Reference
from wmrsim.errors import ConfigError, Text
from wmrsim.physics.dynamics import body_wrench, inertial_inverse_dynamics, power
from wmrsim.physics.kinematics import inertial_to_body, transport_rate
from wmrsim.physics.robot import Robot
from wmrsim.physics.wheels import WheelLayout, wheel_columns
from wmrsim.sim.inputs import Wrench
from wmrsim.sim.summary import peak_and_rms
from wmrsim.validation import strictly_increasing_times

#: Columns of the required-wrench table (``wmrsim inverse``).
REQUIRED_COLUMNS = ("t", "x_d", "y_d", "psi_d", "Fx", "Fy", "Mz", "Fx_I", "Fy_I", "Mz_I",
                    "power")


@dataclass(frozen=True, eq=False)
class RequiredWrench:
    """The wrench that produces a desired trajectory, in both frames (SI units).

    Attributes
    ----------
    t : ndarray (N,)
    eta_d, eta_dot_d, eta_ddot_d : ndarray (N, 3)
        The desired pose and its derivatives.
    tau : ndarray (N, 3)
        Body-frame wrench at B (N, N, N m).
    tau_eta : ndarray (N, 3)
        The same wrench in inertial axes.
    power : ndarray (N,)
        ``tau . zeta_d`` (W).
    approximate : bool
        True when the derivatives were estimated from samples.
    """

    t: np.ndarray
    eta_d: np.ndarray
    eta_dot_d: np.ndarray
    eta_ddot_d: np.ndarray
    tau: np.ndarray
    tau_eta: np.ndarray
    power: np.ndarray
    approximate: bool = False

    @property
    def peak(self) -> np.ndarray:
        """Largest magnitude of each body-frame component ``[F_x, F_y, M_z]``."""
        return peak_and_rms(self.tau)[0]

    @property
    def rms(self) -> np.ndarray:
        """Root mean square of each body-frame component over the samples."""
        return peak_and_rms(self.tau)[1]

    def summary(self) -> dict[str, Any]:
        """Peak and RMS of the wrench in both frames (N, N, N m) and the peak power (W)."""
        (body_peak, body_rms), (inertial_peak, inertial_rms) = (
            peak_and_rms(self.tau), peak_and_rms(self.tau_eta))
        return {"peak": {"body": body_peak.tolist(), "inertial": inertial_peak.tolist()},
                "rms": {"body": body_rms.tolist(), "inertial": inertial_rms.tolist()},
                "peak_power_W": float(peak_and_rms(self.power)[0])}

    def table(self) -> np.ndarray:
        """Columns :data:`REQUIRED_COLUMNS`."""
        return np.column_stack([self.t, self.eta_d, self.tau, self.tau_eta, self.power])

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`table` with a header line (SI units), via io.formats."""
        from wmrsim.io.formats import write_table  # convenience: the format lives in io

        return write_table(path, self.table(), REQUIRED_COLUMNS)


def _required(robot: Robot, t: np.ndarray, eta: np.ndarray, eta_dot: np.ndarray,
              eta_ddot: np.ndarray, approximate: bool) -> RequiredWrench:
    tau_eta = inertial_inverse_dynamics(robot, eta, eta_dot, eta_ddot)
    tau = body_wrench(eta[:, 2], tau_eta)
    zeta = inertial_to_body(eta[:, 2], eta_dot)
    return RequiredWrench(t, eta, eta_dot, eta_ddot, tau, tau_eta, power(tau, zeta), approximate)


def required_wrench(robot: Robot, reference: Reference, times: ArrayLike) -> RequiredWrench:
    """Inverse dynamics along ``reference`` at ``times`` (s), from exact derivatives."""
    if not isinstance(reference, Reference):
        raise ConfigError("reference", type(reference).__name__, "a wmrsim Reference")
    t = strictly_increasing_times("times", times, minimum=1)
    return _required(robot, t, *reference.checked_sample(t), approximate=False)


def required_wrench_from_samples(
    robot: Robot, times: ArrayLike, poses: ArrayLike, smoothing: float | None = None
) -> RequiredWrench:
    """Inverse dynamics of a sampled pose path (approximate).

    Each of ``x``, ``y`` and the unwrapped ``psi`` is fitted with a smoothing
    spline (:func:`scipy.interpolate.make_smoothing_spline`; ``smoothing`` is
    its ``lam``, chosen by generalised cross-validation when None) whose first
    and second derivatives stand in for the exact ones. Noise and the
    smoothing both bias the result, which is flagged ``approximate``.

    Parameters
    ----------
    times : array (N,)
        Strictly increasing sample times, s; N >= 5.
    poses : array (N, 3)
        Sampled ``[x, y, psi]`` (m, m, rad).
    """
    from scipy.interpolate import make_smoothing_spline

    t = strictly_increasing_times("times", times, minimum=5)
    poses = np.asarray(poses, dtype=float)
    if poses.shape != (t.size, 3) or not np.all(np.isfinite(poses)):
        raise ConfigError("poses", f"array of shape {poses.shape}",
                          f"shape ({t.size}, 3): x m, y m, psi rad per sample")
    unwrapped = poses.copy()
    unwrapped[:, 2] = np.unwrap(poses[:, 2])
    splines = [make_smoothing_spline(t, unwrapped[:, j], lam=smoothing) for j in range(3)]
    eta = np.column_stack([s(t) for s in splines])
    eta_dot = np.column_stack([s.derivative(1)(t) for s in splines])
    eta_ddot = np.column_stack([s.derivative(2)(t) for s in splines])
    return _required(robot, t, eta, eta_dot, eta_ddot, approximate=True)


class FeedforwardWrench(Wrench):
    """The required wrench of a reference as an input: ``tau(t)`` from exact inverse dynamics.

    Ignores the state (open loop). From the reference's initial state, forward
    dynamics with this input reproduces the reference to integration accuracy.
    """

    def __init__(self, robot: Robot, reference: Reference) -> None:
        self.robot = robot
        self.reference = reference

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        return required_wrench(self.robot, self.reference, [t]).tau[0]


@dataclass(frozen=True, eq=False)
class WheelTorques:
    """The required wrench allocated to the wheels of a layout, sample by sample (SI units).

    Attributes
    ----------
    layout : WheelLayout
    t : ndarray (N,)
        s.
    torques : ndarray (N, n)
        Wheel torques within the limits, N m.
    shortfall : ndarray (N, 3)
        The part of the wrench the wheels cannot give (N, N, N m): for wheels
        that cannot slide sideways, the lateral force the ground supplies as
        long as the tyres grip; with torque limits, what the limits cut.
    saturated : ndarray (N,) of bool
        Where a torque limit scaled the allocation down.
    skid : SkidSteerInverse or None
        For a skid-steer, the inverse through its tyre friction: the lateral
        velocity the tyres set and the path that follows (then the torques are
        exact and nothing falls short).
    """

    layout: WheelLayout
    t: np.ndarray
    torques: np.ndarray
    shortfall: np.ndarray
    saturated: np.ndarray
    skid: SkidSteerInverse | None = None

    @property
    def columns(self) -> tuple[str, ...]:
        """Header of ``wheel_torques.csv``: ``t, tau_w_1 .. tau_w_n, short_Fx, short_Fy,
        short_Mz, saturated``, and for a skid-steer :data:`SKID_COLUMNS`."""
        return ("t", *wheel_columns("tau_w", len(self.layout)), "short_Fx", "short_Fy",
                "short_Mz", "saturated", *(SKID_COLUMNS if self.skid is not None else ()))

    def table(self) -> np.ndarray:
        """The rows of :attr:`columns`."""
        skid = () if self.skid is None else (self.skid.v, self.skid.deviation)
        return np.column_stack([self.t, self.torques, self.shortfall, self.saturated, *skid])

    def summary(self) -> dict[str, Any]:
        """Peak torque of each wheel (N m), peak shortfall and the saturated fraction of
        samples; for a skid-steer the lateral velocity and path deviation too."""
        summary = {"layout": self.layout.name,
                   "peak_torque_Nm": peak_and_rms(self.torques)[0].tolist(),
                   "peak_shortfall": peak_and_rms(self.shortfall)[0].tolist(),
                   "saturated_fraction": float(np.mean(self.saturated))}
        if self.skid is not None:
            summary["skid_steer"] = self.skid.summary()
        return summary


def skid_steer_torques(inverse: SkidSteerInverse, layout: WheelLayout) -> WheelTorques:
    """The torques of :func:`skid_steer_inverse` as a :class:`WheelTorques` (exact, no
    shortfall), carrying the lateral velocity and the path deviation."""
    rows = inverse.t.size
    return WheelTorques(layout, inverse.t, inverse.torques, np.zeros((rows, 3)),
                        np.zeros(rows, dtype=bool), inverse)


def allocate_to_wheels(layout: WheelLayout, need: RequiredWrench) -> WheelTorques:
    """Allocate the required wrench to the wheels at each sample (:meth:`WheelLayout.allocate`)."""
    allocations = [layout.allocate(tau) for tau in need.tau]
    return WheelTorques(layout, need.t, np.array([a.torques for a in allocations]),
                        np.array([a.shortfall for a in allocations]),
                        np.array([a.saturated for a in allocations], dtype=bool))


#: Extra columns of ``wheel_torques.csv`` for a skid-steer: the lateral velocity the tyres
#: set, and how far the followed path is from the reference (desired - followed).
SKID_COLUMNS = ("v", "e_x", "e_y", "e_psi")


@dataclass(frozen=True, eq=False)
class SkidSteerInverse:
    """Wheel torques that make a skid-steer follow a reference's ``u(t)`` and ``r(t)``.

    A skid-steer cannot choose its lateral velocity: the tyres set it. The
    torques come from the same friction model the forward run uses
    (:func:`wmrsim.physics.skid_steer.contact_forces`), and the lateral
    velocity ``v(t)`` and the path it leads to are integrated with them.

    Attributes
    ----------
    t : ndarray (N,)
        s.
    torques : ndarray (N, n)
        Wheel torques (N m) in the layout's order, equal on each side
        (``[tau_FL, tau_FR, tau_RR, tau_RL]`` for skid-steer-4).
    v : ndarray (N,)
        The lateral velocity the tyres give, m/s.
    eta : ndarray (N, 3)
        The pose followed (m, m, rad), against the reference's ``eta_d``.
    eta_d : ndarray (N, 3)
    torque : callable
        ``torque(t) -> (n,)``: the torques at any time (dense output of the solve).
    """

    t: np.ndarray
    torques: np.ndarray
    v: np.ndarray
    eta: np.ndarray
    eta_d: np.ndarray
    torque: Any

    @property
    def deviation(self) -> np.ndarray:
        """``eta_d - eta`` (m, m, rad), the heading wrapped to [-pi, pi)."""
        from wmrsim.physics.kinematics import wrap_angle

        error = self.eta_d - self.eta
        error[:, 2] = wrap_angle(error[:, 2])
        return error

    def summary(self) -> dict[str, Any]:
        """The largest lateral velocity (m/s) and path deviations (m, rad), and at the end."""
        error = self.deviation
        distance = np.hypot(error[:, 0], error[:, 1])
        return {"peak_lateral_velocity": float(np.abs(self.v).max()),
                "peak_path_deviation_m": float(distance.max()),
                "final_path_deviation_m": float(distance[-1]),
                "peak_heading_deviation_rad": float(np.abs(error[:, 2]).max())}


def skid_steer_inverse(robot: Robot, layout: WheelLayout, friction: Any, reference: Reference,
                       times: ArrayLike) -> SkidSteerInverse:
    """Inverse dynamics of a skid-steer (or a sliding differential drive) through its tyre
    friction (SPEC, "Wheels").

    With ``zeta = (u_d, v, r_d)`` the three rows of
    ``D zeta_dot + n(zeta) + B zeta = G P s + f(zeta)`` (``G P s`` the traction
    of the side torques ``s = (tau_L, tau_R)``, each shared by a side's two
    wheels; ``f`` the rolling resistance and lateral friction at ``zeta``) are
    solved at each instant for ``(tau_L, tau_R, v_dot)``, and ``v`` and the
    pose are integrated (DOP853, rtol 1e-11) from the reference's start.
    ``robot`` carries the drive train's inertia when it has one.

    Raises
    ------
    ConfigError
        Naming ``reference`` where it cannot be followed: a side torque beyond
        the wheels' limit, a traction beyond the tyres' grip ``mu N_i`` (the
        wheels would spin; longitudinal slip is not modelled), or a lateral
        velocity that runs away.
    """
    from scipy.integrate import solve_ivp

    from wmrsim.physics.dynamics import coriolis_vector, friction_wrench, mass_matrix
    from wmrsim.physics.kinematics import body_to_inertial
    from wmrsim.physics.skid_steer import SkidFriction, contact_forces, contact_loads, wheel_wrench
    from wmrsim.physics.wheels import as_layout

    if not isinstance(reference, Reference):
        raise ConfigError("reference", type(reference).__name__, "a wmrsim Reference")
    if not isinstance(robot, Robot):
        raise ConfigError("robot", type(robot).__name__, "a wmrsim.Robot")
    if not isinstance(friction, SkidFriction):
        raise ConfigError("friction", type(friction).__name__, "a wmrsim.SkidFriction")
    layout = as_layout(layout)
    t = strictly_increasing_times("times", times, minimum=1)
    loads = contact_loads(robot, layout)
    n = len(layout)
    left = np.array([wheel.position[1] > 0 for wheel in layout.wheels])
    sides = np.column_stack([left, ~left]).astype(float)  # each wheel's side: left, right
    traction = np.column_stack([wheel_wrench(layout, column, np.zeros(n))
                                for column in (np.eye(n) / layout.radii[:, None]).T])
    d = mass_matrix(robot)
    system = np.column_stack([traction @ sides, -d[:, 1]])
    solve = np.linalg.inv(system)

    reference.checked_sample(t)  # refused here, not inside the solve, if it cannot be sampled

    def body(time: float) -> tuple[np.ndarray, np.ndarray]:
        eta, eta_dot, eta_ddot = reference.sample([time])
        zeta = inertial_to_body(eta[0, 2], eta_dot[0])
        zeta_dot = inertial_to_body(eta[0, 2], eta_ddot[0]) - transport_rate(zeta)
        return zeta, zeta_dot

    def unknowns(time: float, v: float) -> tuple[np.ndarray, np.ndarray]:
        """``(tau_L, tau_R, v_dot)`` and the body velocity at ``time`` for lateral ``v``."""
        zeta_d, zeta_dot_d = body(time)
        zeta = np.array([zeta_d[0], v, zeta_d[2]])
        longitudinal, lateral = contact_forces(layout, loads, friction, zeta, np.zeros(n))
        passive = wheel_wrench(layout, longitudinal, lateral)
        need = (d[:, 0] * zeta_dot_d[0] + d[:, 2] * zeta_dot_d[2] + coriolis_vector(robot, zeta)
                - friction_wrench(robot, zeta) - passive)
        return solve @ need, zeta

    evaluations = [0]

    def rhs(time: float, state: np.ndarray) -> np.ndarray:
        evaluations[0] += 1
        if evaluations[0] > INVERSE_EVALUATIONS:
            raise _Spent
        x, zeta = unknowns(time, state[3])
        return np.concatenate([body_to_inertial(state[2], zeta), [x[2]]])

    eta0, zeta0 = reference.initial_state()
    _check_skid_reachable(layout, loads, friction, t[:1],  # the start, before any solving
                          (sides @ unknowns(float(t[0]), float(zeta0[1]))[0][:2])[None])
    try:  # LSODA: the tyres make v stiff (mu N / smoothing), and it switches to BDF for that
        with np.errstate(all="ignore"):
            solution = solve_ivp(rhs, (float(t[0]), float(t[-1])), [*eta0, zeta0[1]],
                                 method="LSODA", rtol=1e-10, atol=1e-12, dense_output=True,
                                 t_eval=t) if t.size > 1 else None
    except _Spent:
        raise ConfigError("reference", Text(f"a motion this tyre model makes too stiff to "
                                            f"invert in {INVERSE_EVALUATIONS:.0e} evaluations"),
                          "a larger wheels.smoothing or a shorter duration") from None
    states = np.array([[*eta0, zeta0[1]]]) if solution is None else \
        np.asarray(solution.y, dtype=float).reshape(4, -1).T
    if solution is not None and (solution.status != 0 or states.shape[0] != t.size
                                 or not np.all(np.isfinite(states))
                                 or np.abs(states[:, 3]).max() > 1e3):
        raise ConfigError("reference", Text("a motion whose lateral velocity the tyres cannot "
                                            "settle (it runs away)"),
                          "a reference this robot can follow on its tyres: slower turns or "
                          "speeds")
    sides_at = np.array([unknowns(time, v)[0][:2] for time, v in zip(t, states[:, 3],
                                                                     strict=True)])
    torques = sides_at @ sides.T
    _check_skid_reachable(layout, loads, friction, t, torques)
    dense = solution.sol if solution is not None else None

    def torque(time: float, eta: Any = None, zeta: Any = None) -> np.ndarray:
        v = float(dense(time)[3]) if dense is not None else float(zeta0[1])
        return sides @ unknowns(time, v)[0][:2]

    eta_d = reference.checked_sample(t)[0]
    return SkidSteerInverse(t, torques, states[:, 3], states[:, :3], eta_d, torque)


#: Most right-hand-side evaluations of one tyre-friction inverse (about a minute of Python).
INVERSE_EVALUATIONS = 300_000


class _Spent(Exception):
    """The inverse's evaluation budget ran out."""


def _check_skid_reachable(layout: WheelLayout, loads: np.ndarray, friction: Any, t: np.ndarray,
                          torques: np.ndarray) -> None:
    """Refuse torques beyond the wheels' limits or tractions beyond ``mu N_i``, naming when."""
    names = ("front-left", "front-right", "rear-right", "rear-left") if len(layout) == 4 \
        else ("left", "right")
    over = np.abs(torques) > layout.torque_limits * (1 + 1e-12)
    if over.any():
        row, wheel = np.argwhere(over)[0]
        raise ConfigError("reference", Text(
            f"a motion that needs {torques[row, wheel]:.4g} N m on the {names[wheel]} wheel at "
            f"t = {t[row]:.4g} s, beyond its limit of {layout.torque_limits[wheel]:.4g} N m"),
            "a reference within the torque limits: slower turns or accelerations")
    grip = friction.mu * loads * layout.radii
    slip = np.abs(torques) > grip * (1 + 1e-12)
    if slip.any():
        row, wheel = np.argwhere(slip)[0]
        raise ConfigError("reference", Text(
            f"a traction of {torques[row, wheel] / layout.radii[wheel]:.4g} N on the "
            f"{names[wheel]} wheel at t = {t[row]:.4g} s, beyond its grip mu N = "
            f"{grip[wheel] / layout.radii[wheel]:.4g} N (the wheel would spin)"),
            "a reference the tyres can hold: slower turns or accelerations")
