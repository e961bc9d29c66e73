"""Wheel layouts: from wheel torques to the body wrench, and back (SPEC, "Wheels").

One rule covers every layout. With wheel spin rates ``phidot = H zeta``
(``H`` is n_wheels x 3), equal power on both sides gives::

    tau = H^T tau_w               (tau_w: wheel torques, N m)
    tau = E f,  E = H^T diag(r)   (f = tau_w / r: traction force of each wheel, N)
    zeta = pinv(H) phidot         (odometry)
    tau_w = pinv(H^T) tau         (least-norm torque allocation)

Row of ``H`` for a wheel at ``(x_i, y_i)`` (body axes, m) whose drive
direction makes angle ``beta_i`` with body x, roller angle ``gamma_i`` (0 for
omni wheels, +-45 deg for mecanum) and radius ``r_i``::

    h_i = 1/(r_i cos gamma_i) [cos(beta_i + gamma_i), sin(beta_i + gamma_i),
                               x_i sin(beta_i + gamma_i) - y_i cos(beta_i + gamma_i)]

A positive spin rate (rad/s) rolls the wheel along its drive direction.
Presets and their numbering (ROS REP 103 axes: x forward, y left):

- ``differential``: 1 = left (y = +b), 2 = right (y = -b), standard wheels;
  ``phidot_1 = (u - b r)/r_w`` (left), ``phidot_2 = (u + b r)/r_w`` (right).
- ``skid-steer-4``: 1 = front-left, 2 = front-right, 3 = rear-right,
  4 = rear-left, standard wheels.
- ``mecanum-4``: the same numbering, X pattern: rollers -45, +45, -45, +45 deg,
  so that ``H = (1/r) [[1,-1,-(l+w)], [1,1,(l+w)], [1,-1,(l+w)], [1,1,-(l+w)]]``.
- ``omni-3``: wheels at radius d, wheel 1 straight ahead (on +x), 2 and 3 at
  +120 and +240 deg; each drives along the counter-clockwise tangent, so a
  pure positive yaw rate spins every wheel forward at ``d r / r_w``.

In every preset except ``omni-3``, pure +x motion spins every wheel forward.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError, Text
from wmrsim.validation import (
    finite_number,
    finite_vector,
    floats,
    nonnegative_number,
    number_in,
    positive_number,
    three_vectors,
)

#: Kinds of wheel: a standard wheel cannot slide sideways; omni and mecanum
#: wheels roll freely along their rollers.
KINDS = ("standard", "omni", "mecanum")
PRESETS = ("differential", "skid-steer-4", "omni-3", "mecanum-4")


def wheel_columns(quantity: str, count: int) -> list[str]:
    """Column names of a per-wheel quantity: ``quantity_1 .. quantity_n`` in the layout's order.

    The one naming scheme for wheel signals in trajectories and tables
    (``phidot`` rad/s, ``tau_w`` N m, ``F_lat`` N; docs/scenario-files.md).
    """
    return [f"{quantity}_{i + 1}" for i in range(count)]


@dataclass(frozen=True)
class Wheel:
    """One wheel of a layout.

    Attributes
    ----------
    position : (float, float)
        ``(x_i, y_i)`` of the contact point in body axes, m.
    beta : float
        Drive direction, rad from body x.
    gamma : float
        Roller angle, rad: 0 for standard and omni wheels, +-pi/4 for mecanum.
    radius : float
        m, > 0.
    kind : {"standard", "omni", "mecanum"}
    torque_limit : float or None
        Largest torque magnitude the motor delivers, N m.
    inertia : float
        Spin inertia of the wheel about its axle, kg m^2, >= 0 (a motor's
        rotor adds ``N^2 I_rotor``: :mod:`wmrsim.physics.drivetrain`).
    """

    position: tuple[float, float]
    beta: float = 0.0
    gamma: float = 0.0
    radius: float = 0.1
    kind: str = "standard"
    torque_limit: float | None = None
    inertia: float = 0.0

    def __post_init__(self) -> None:
        position = finite_vector("position", self.position, 2, "(x, y) in m")
        if np.any(np.abs(position) > MAX_LENGTH):
            raise ConfigError("position", position.tolist(), f"(x, y) in m, each within "
                              f"{MAX_LENGTH:g} m of B")
        object.__setattr__(self, "position", tuple(position))
        object.__setattr__(self, "beta", finite_number("beta", self.beta, "an angle in rad"))
        gamma = finite_number("gamma", self.gamma, "an angle in rad")
        if abs(math.cos(gamma)) < 1e-9:
            raise ConfigError("gamma", gamma, "a roller angle other than +-90 deg "
                              "(such a wheel transmits no force along its drive direction)")
        object.__setattr__(self, "gamma", gamma)
        object.__setattr__(self, "radius", layout_length("radius", self.radius))
        if self.kind not in KINDS:
            raise ConfigError("kind", self.kind, f"one of {', '.join(KINDS)}")
        if self.kind != "mecanum" and gamma != 0.0:
            raise ConfigError("gamma", gamma, f"0 for a {self.kind} wheel (rollers only on "
                              "mecanum wheels)")
        if self.torque_limit is not None:
            limit = positive_number("torque_limit", self.torque_limit, "N m")
            if limit > MAX_TORQUE:
                raise ConfigError("torque_limit", limit, f"a torque limit up to {MAX_TORQUE:g} "
                                  "N m")
            object.__setattr__(self, "torque_limit", limit)
        inertia = nonnegative_number("inertia", self.inertia, "kg m^2")
        if inertia > MAX_WHEEL_INERTIA:
            raise ConfigError("inertia", inertia, f"at most {MAX_WHEEL_INERTIA:g} kg m^2 (a "
                              "wheel's spin inertia)")
        object.__setattr__(self, "inertia", inertia)

    def row(self) -> np.ndarray:
        """``h_i``: spin rate per unit body velocity (rad/s per m/s, m/s, rad/s)."""
        x, y = self.position
        angle = self.beta + self.gamma
        return np.array([math.cos(angle), math.sin(angle),
                         x * math.sin(angle) - y * math.cos(angle)]) / (
            self.radius * math.cos(self.gamma))


@dataclass(frozen=True)
class Allocation:
    """Wheel torques for a requested wrench, and what they deliver.

    Attributes
    ----------
    torques : ndarray (n,)
        Wheel torques, N m, within the limits.
    delivered : ndarray (3,)
        ``H^T torques`` (N, N, N m).
    shortfall : ndarray (3,)
        ``requested - delivered``: what the layout or the limits could not give.
    saturated : bool
        True when the torque limits kept part of the request back (``fraction < 1``).
    fraction : float
        The share of the request delivered along its direction (1 when nothing
        saturates; for a layout that cannot produce every wrench, of the part
        it can produce).
    """

    torques: np.ndarray
    delivered: np.ndarray
    shortfall: np.ndarray
    saturated: bool
    fraction: float = 1.0


#: Largest spin inertia of one wheel, kg m^2 (a mining truck's tyre is about 1e4).
MAX_WHEEL_INERTIA = 1e6
#: The range of a layout's lengths (m): wheel radii, half-tracks, wheel positions' offsets.
MIN_LENGTH, MAX_LENGTH = 1e-4, 1e3
#: Largest torque limit of a wheel, N m.
MAX_TORQUE = 1e9


def layout_length(path: str, value: Any) -> float:
    """A wheel radius, half-track, half-wheelbase or wheel distance (m), from
    :data:`MIN_LENGTH` to :data:`MAX_LENGTH`: a 1e-300 m wheel would spin at 1e300 rad/s."""
    return number_in(path, value, MIN_LENGTH, MAX_LENGTH, "m")
#: Most wheels of one layout (real robots have 2 to 8; the maps and drawings scale with n).
MAX_WHEELS = 32


@dataclass(frozen=True)
class WheelLayout:
    """A set of wheels and the maps between wheel and body quantities."""

    wheels: tuple[Wheel, ...]
    name: str = "custom"

    def __post_init__(self) -> None:
        wheels = self.wheels
        if not isinstance(wheels, list | tuple) or not all(isinstance(w, Wheel) for w in wheels):
            raise ConfigError("wheels", wheels, "a list of Wheel objects "
                              "(wmrsim.Wheel), or a preset such as wmrsim.differential()")
        if not 2 <= len(wheels) <= MAX_WHEELS:
            raise ConfigError("wheels", Text(f"{len(wheels)} wheel" + "s" * (len(wheels) != 1)),
                              f"from 2 to {MAX_WHEELS} wheels")
        object.__setattr__(self, "wheels", tuple(wheels))

    def __len__(self) -> int:
        return len(self.wheels)

    @property
    def spin_matrix(self) -> np.ndarray:
        """``H`` (n x 3): ``phidot = H zeta`` (rad/s from m/s, m/s, rad/s)."""
        return np.array([wheel.row() for wheel in self.wheels])

    @property
    def radii(self) -> np.ndarray:
        return np.array([wheel.radius for wheel in self.wheels])

    @property
    def force_matrix(self) -> np.ndarray:
        """``E = H^T diag(r)`` (3 x n): ``tau = E f`` for traction forces ``f`` (N)."""
        return self.spin_matrix.T * self.radii

    @property
    def rank(self) -> int:
        """Rank of ``H``: 3 when the wheels can command every body velocity component."""
        return int(np.linalg.matrix_rank(self.spin_matrix))

    @property
    def holonomic(self) -> bool:
        """True when no wheel resists sliding and ``H`` has rank 3 (omni, mecanum)."""
        return self.rank == 3 and all(w.kind != "standard" for w in self.wheels)

    def geometry(self) -> np.ndarray:
        """``[x, y, beta, radius]`` of every wheel (n, 4), for drawing (m, m, rad, m)."""
        return np.array([[*w.position, w.beta, w.radius] for w in self.wheels])

    def wheel_forces(self, extra: dict[str, np.ndarray]) -> np.ndarray | None:
        """Each wheel's force on the body in body axes (N, n, 2), from a run's wheel signals.

        A wheel torque ``tau_i`` pushes ``tau_i (h_i,x, h_i,y)`` (N) at the
        wheel (the first two entries of its row of H); a lateral ground force
        ``F_lat_i`` (skid-steer) adds along body y. None when the run has no
        wheel torques.
        """
        names = wheel_columns("tau_w", len(self))
        if not all(name in extra for name in names):
            return None
        torques = np.column_stack([extra[name] for name in names])
        forces = torques[:, :, None] * self.spin_matrix[None, :, :2]
        for i, name in enumerate(wheel_columns("F_lat", len(self))):
            if name in extra:
                forces[:, i, 1] += extra[name]
        return forces

    @property
    def inertias(self) -> np.ndarray:
        """Each wheel's own spin inertia about its axle (n,), kg m^2."""
        return np.array([wheel.inertia for wheel in self.wheels])

    @property
    def torque_limits(self) -> np.ndarray:
        return np.array([np.inf if w.torque_limit is None else w.torque_limit
                         for w in self.wheels])

    def spin_rates(self, zeta: ArrayLike) -> np.ndarray:
        """``phidot = H zeta`` (rad/s), for one state (3,) or a stack (N, 3)."""
        return three_vectors("zeta", zeta, "body velocities [u m/s, v m/s, r rad/s]") \
            @ self.spin_matrix.T

    def odometry(self, phidot: ArrayLike) -> np.ndarray:
        """``zeta = pinv(H) phidot``: body velocity from measured spin rates (least squares)."""
        phidot = floats("phidot", phidot, f"{len(self)} wheel spin rates (rad/s)")
        if phidot.shape[-1:] != (len(self),) or phidot.ndim > 2:
            raise ConfigError("phidot", Text(f"an array of shape {phidot.shape}"),
                              f"{len(self)} spin rates (rad/s), one per wheel, or (N, "
                              f"{len(self)})")
        return phidot @ np.linalg.pinv(self.spin_matrix).T

    def wrench(self, torques: ArrayLike) -> np.ndarray:
        """``tau = H^T tau_w``: the body wrench of wheel torques (N, N, N m)."""
        torques = floats("wheel_torques", torques, f"{len(self)} torques, one per wheel (N m)")
        if torques.shape[-1:] != (len(self),):
            raise ConfigError("wheel_torques", f"shape {torques.shape}",
                              f"{len(self)} torques, one per wheel (N m)")
        return torques @ self.spin_matrix

    def allocate(self, tau: ArrayLike, exact: bool = False) -> Allocation:
        """Wheel torques for a wrench, within the torque limits.

        Within the limits, the least-norm torques ``tau_w = pinv(H^T) tau``.
        When a limit is hit, a layout that can produce every wrench (rank 3:
        omni, mecanum) delivers the largest fraction of the request along its
        direction that the limits allow (:func:`best_fraction`, a linear
        programme), with the least-norm torques among those that do; other
        layouts scale the least-norm torques down uniformly. ``saturated`` is
        set and ``fraction`` says how much was delivered. With ``exact=True`` a
        wrench the layout cannot produce at all (outside the range of ``H^T``,
        e.g. a sideways force on a differential drive) is an error naming the
        component.
        """
        tau = finite_vector("tau", tau, 3, "[F_x N, F_y N, M_z N m]")
        h = self.spin_matrix
        torques = np.linalg.pinv(h.T) @ tau
        missing = tau - h.T @ torques
        scale = 1e-9 * (1.0 + np.abs(tau).max())
        if exact and np.abs(missing).max() > scale:
            component = ("F_x", "F_y", "M_z")[int(np.argmax(np.abs(missing)))]
            raise ConfigError("tau", tau.tolist(),
                              f"a wrench this {self.name} layout can produce: its {component} "
                              f"is out of reach by {np.abs(missing).max():.3g}")
        limits = self.torque_limits
        ratio = float(np.max(np.abs(torques) / limits))
        if ratio <= 1.0:
            return Allocation(torques, h.T @ torques, tau - h.T @ torques, False, 1.0)
        if self.rank == 3:  # the programme in units of the request: any magnitude solves
            size = float(np.abs(tau).max())
            torques, fraction = best_fraction(h, tau / size, limits / size)
            torques = torques * size
        else:
            torques, fraction = torques / ratio, 1.0 / ratio
        delivered = h.T @ torques
        return Allocation(torques, delivered, tau - delivered, fraction < 1.0 - 1e-12,
                          min(max(fraction, 0.0), 1.0))


def best_fraction(spin_matrix: np.ndarray, tau: np.ndarray, limits: np.ndarray
                  ) -> tuple[np.ndarray, float]:
    """The most of ``tau`` (N, N, N m) the wheels can push along its direction, and how.

    A linear programme (:func:`scipy.optimize.linprog`, HiGHS): maximise
    ``alpha`` in [0, 1] subject to ``H^T tau_w = alpha tau`` and
    ``|tau_w,i| <= limit_i``. Among the torques that deliver ``alpha* tau``,
    the least-norm ones: with ``tau_w = alpha* pinv(H^T) tau + N z`` (``N`` an
    orthonormal basis of the null space of ``H^T``, orthogonal to the first
    term) the norm is smallest for the ``z`` nearest 0 inside the limits: the
    interval's point nearest 0 for one redundant wheel (mecanum-4, four omni
    wheels), a small QP (SLSQP from the programme's solution) for more. Returns
    the torques (N m, n) and ``alpha*``.
    """
    from scipy.linalg import null_space
    from scipy.optimize import linprog, minimize

    n = spin_matrix.shape[0]
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    equality = np.column_stack([spin_matrix.T, -tau])
    bounds = [(-limit, limit) for limit in limits] + [(0.0, 1.0)]
    solution = linprog(cost, A_eq=equality, b_eq=np.zeros(3), bounds=bounds, method="highs")
    if solution.status != 0:  # pragma: no cover - alpha = 0, tau_w = 0 is always feasible
        raise ConfigError("tau", tau.tolist(), f"a wrench the wheels can push towards "
                          f"({solution.message})")
    alpha = float(solution.x[-1])
    base = alpha * (np.linalg.pinv(spin_matrix.T) @ tau)
    basis = null_space(spin_matrix.T)
    if basis.shape[1] == 0:
        return np.clip(base, -limits, limits), alpha
    if basis.shape[1] == 1:
        column = basis[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            ends = np.stack([(-limits - base) / column, (limits - base) / column])
        moving = np.abs(column) > 1e-14
        low = float(np.max(np.min(ends[:, moving], axis=0)))
        high = float(np.min(np.max(ends[:, moving], axis=0)))
        z = min(max(0.0, low), high) if low <= high else 0.5 * (low + high)
        return np.clip(base + z * column, -limits, limits), alpha
    start = basis.T @ (solution.x[:n] - base)
    margin = [{"type": "ineq", "fun": lambda z: limits - (base + basis @ z)},
              {"type": "ineq", "fun": lambda z: limits + (base + basis @ z)}]
    nearest = minimize(lambda z: z @ z, start, jac=lambda z: 2.0 * z, constraints=margin,
                       method="SLSQP")
    z = nearest.x if nearest.success else start
    return np.clip(base + basis @ z, -limits, limits), alpha


def as_layout(layout: Any) -> WheelLayout:
    """``layout`` if it is a :class:`WheelLayout`; else an error naming ``layout``."""
    if not isinstance(layout, WheelLayout):
        raise ConfigError("layout", layout, "a WheelLayout, e.g. wmrsim.differential() or "
                          "wmrsim.preset('mecanum-4')")
    return layout


def _preset_layout(name: str, kind: str, places: list[tuple[tuple[float, float], float, float]],
                   wheel_radius: float, torque_limit: float | None,
                   wheel_inertia: float | Sequence[float]) -> WheelLayout:
    """A preset: wheels of one ``kind``, radius (m) and torque limit (N m) at ``places``,
    each ``(position, beta, gamma)``, with spin inertias ``wheel_inertia`` (kg m^2, one for
    every wheel or one per wheel); bad values are named by the preset's keywords."""
    radius = layout_length("wheel_radius", wheel_radius)
    inertias = wheel_inertias(wheel_inertia, len(places))
    return WheelLayout(tuple(Wheel(position, beta, gamma, radius, kind, torque_limit, inertia)
                             for (position, beta, gamma), inertia in
                             zip(places, inertias, strict=True)), name)


def wheel_inertias(value: float | Sequence[float], count: int) -> list[float]:
    """``wheel_inertia`` as ``count`` spin inertias (kg m^2): one number for every wheel, or
    one per wheel in the layout's order."""
    expected = f"a spin inertia in kg m^2 >= 0, or {count} of them (one per wheel)"
    if value is None or isinstance(value, bool | str | bytes):
        raise ConfigError("wheel_inertia", value, expected)
    array = floats("wheel_inertia", value, expected)
    if array.ndim == 0:
        array = np.full(count, float(array))
        single = True
    else:
        single = False
    if array.shape != (count,) or not np.all(np.isfinite(array)):
        raise ConfigError("wheel_inertia", value, expected)
    for index, inertia in enumerate(array):
        if not 0.0 <= inertia <= MAX_WHEEL_INERTIA:
            raise ConfigError("wheel_inertia" + ("" if single else f"[{index}]"), float(inertia),
                              f"a spin inertia from 0 to {MAX_WHEEL_INERTIA:g} kg m^2")
    return array.tolist()


def differential(half_track: float = 0.2, wheel_radius: float = 0.1,
                 torque_limit: float | None = None,
                 wheel_inertia: float | Sequence[float] = 0.0) -> WheelLayout:
    """Two standard wheels on an axle through B: 1 = left (y = +b), 2 = right (y = -b)."""
    b = layout_length("half_track", half_track)
    return _preset_layout("differential", "standard", [((0.0, y), 0.0, 0.0) for y in (b, -b)],
                          wheel_radius, torque_limit, wheel_inertia)


def _corners(half_wheelbase: float, half_track: float) -> list[tuple[float, float]]:
    l = layout_length("half_wheelbase", half_wheelbase)  # noqa: E741
    w = layout_length("half_track", half_track)
    return [(l, w), (l, -w), (-l, -w), (-l, w)]  # FL, FR, RR, RL


def skid_steer_4(half_wheelbase: float = 0.25, half_track: float = 0.2,
                 wheel_radius: float = 0.1, torque_limit: float | None = None,
                 wheel_inertia: float | Sequence[float] = 0.0) -> WheelLayout:
    """Four standard wheels: 1 = FL, 2 = FR, 3 = RR, 4 = RL, all driving along body x."""
    return _preset_layout("skid-steer-4", "standard",
                          [(p, 0.0, 0.0) for p in _corners(half_wheelbase, half_track)],
                          wheel_radius, torque_limit, wheel_inertia)


def mecanum_4(half_wheelbase: float = 0.25, half_track: float = 0.2,
              wheel_radius: float = 0.05, torque_limit: float | None = None,
              wheel_inertia: float | Sequence[float] = 0.0) -> WheelLayout:
    """Four mecanum wheels, X pattern: 1 = FL, 2 = FR, 3 = RR, 4 = RL (SPEC's H)."""
    quarter = math.pi / 4
    gammas = (-quarter, quarter, -quarter, quarter)
    return _preset_layout("mecanum-4", "mecanum",
                          [(p, 0.0, g) for p, g in zip(_corners(half_wheelbase, half_track),
                                                       gammas, strict=True)],
                          wheel_radius, torque_limit, wheel_inertia)


def omni_3(radius: float = 0.2, wheel_radius: float = 0.05,
           torque_limit: float | None = None,
           wheel_inertia: float | Sequence[float] = 0.0) -> WheelLayout:
    """Three omni wheels at ``radius`` from B, 120 deg apart, wheel 1 on +x, driving CCW."""
    d = layout_length("radius", radius)
    alphas = [2 * math.pi * k / 3 for k in range(3)]
    return _preset_layout("omni-3", "omni",
                          [((d * math.cos(a), d * math.sin(a)), a + math.pi / 2, 0.0)
                           for a in alphas], wheel_radius, torque_limit, wheel_inertia)


#: The named presets with their conventional default dimensions.
PRESET_FACTORIES: dict[str, Callable[..., WheelLayout]] = {
    "differential": differential, "skid-steer-4": skid_steer_4, "omni-3": omni_3,
    "mecanum-4": mecanum_4,
}


def preset_dimensions(name: str) -> tuple[str, ...]:
    """The keyword dimensions (and ``torque_limit``) a named preset takes."""
    if name not in PRESET_FACTORIES:
        raise ConfigError("layout", name, f"one of {', '.join(PRESETS)}")
    return tuple(inspect.signature(PRESET_FACTORIES[name]).parameters)


def preset(name: str, **dimensions: float) -> WheelLayout:
    """A named layout (see :data:`PRESETS`) with optional dimensions in m."""
    allowed = preset_dimensions(name)
    unknown = sorted(set(dimensions) - set(allowed))
    if unknown:
        raise ConfigError(unknown[0], dimensions[unknown[0]],
                          f"only {', '.join(allowed)} (the dimensions of layout {name})")
    return PRESET_FACTORIES[name](**dimensions)


def layout_from(wheels: Sequence[dict]) -> WheelLayout:
    """A layout from a list of wheel mappings (the scenario form)."""
    if isinstance(wheels, list | tuple) and len(wheels) > MAX_WHEELS:  # before building each
        raise ConfigError("wheels", Text(f"{len(wheels)} wheels"), f"from 2 to {MAX_WHEELS} wheels")
    built = []
    for index, spec in enumerate(wheels):
        try:
            built.append(Wheel(**spec))
        except ConfigError as error:
            raise error.under(f"wheels[{index}]") from None
        except TypeError:
            raise ConfigError(f"wheels[{index}]", spec, "keys position, beta, gamma, radius, "
                              "kind, torque_limit, inertia") from None
    return WheelLayout(tuple(built))
