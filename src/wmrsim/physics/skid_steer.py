"""Skid-steer: standard wheels that must skid sideways to turn, as a friction model.

The same tyre model lets a differential drive slide (``contact: friction``):
its two wheels on the axle, loaded by :func:`contact_loads`.

A skid-steer robot has no exact no-slip constraint: turning needs lateral
skidding. It is simulated in the full 3-DOF equations with the wheel contact
forces on the right-hand side (SPEC, "Wheels")::

    D zeta_dot + n(zeta) = sum_i wrench_i - B zeta

For wheel ``i`` at ``(x_i, y_i)`` with contact velocity
``(v_long, v_lat) = (u - r y_i, v + r x_i)`` (body axes, drive along x):

- traction ``tau_i / r_w`` minus rolling resistance ``c_rr N_i tanh(v_long / eps)``;
- lateral Coulomb friction ``-mu N_i tanh(v_lat / eps)`` (a smooth sign);
- static wheel loads from the centre of mass,
  ``N_i = (m g / 4)(1 + x_bc x_i / l^2)(1 + y_bc y_i / w^2)`` for the four
  corners ``(+-l, +-w)``, which carry ``m g`` and balance its moments.

The instantaneous centre of rotation ``(-v / r, u / r)`` is not imposed: it
comes out of the simulation. :class:`wmrsim.sim.drives.SkidSteerDrive` turns
these forces into the input of the 3-DOF model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError
from wmrsim.physics.equations import TYRE_SLOTS, tyre_forces
from wmrsim.physics.robot import GRAVITY, Robot
from wmrsim.physics.wheels import WheelLayout, as_layout
from wmrsim.validation import finite_number, positive_number


@dataclass(frozen=True)
class SkidFriction:
    """Tyre friction of a skid-steer model.

    Attributes
    ----------
    mu : float
        Lateral Coulomb coefficient (-).
    rolling : float
        Rolling-resistance coefficient c_rr (-).
    smoothing : float
        Velocity scale ``eps`` of the smooth sign ``tanh(v / eps)``, m/s.
    """

    mu: float = 0.6
    rolling: float = 0.02
    smoothing: float = 0.01

    def __post_init__(self) -> None:
        mu = positive_number("mu", self.mu, "a friction coefficient")
        if mu > 10.0:
            raise ConfigError("mu", mu, "a friction coefficient up to 10 (tyres on dry "
                              "asphalt are about 1)")
        rolling = finite_number("rolling", self.rolling, "a rolling coefficient in [0, 1)")
        if not 0.0 <= rolling < 1.0:
            raise ConfigError("rolling", self.rolling, "a rolling coefficient in [0, 1)")
        smoothing = positive_number("smoothing", self.smoothing, "m/s")
        if not 1e-6 <= smoothing <= 10.0:
            raise ConfigError("smoothing", smoothing, "a velocity scale from 1e-06 to 10 m/s "
                              "(the smooth sign tanh(v / smoothing); below 1e-6 m/s the tyres "
                              "are stiffer than any step can follow)")
        for key, value in (("mu", mu), ("rolling", rolling), ("smoothing", smoothing)):
            object.__setattr__(self, key, value)


def check_skid_steer_layout(layout: WheelLayout) -> WheelLayout:
    """Return ``layout`` if it is a skid-steer layout; else raise naming ``layout``.

    A skid-steer layout here is four standard wheels driving along body x at
    the corners ``(+-l, +-w)`` of a rectangle centred on B.
    """
    layout = as_layout(layout)
    positions = np.array([w.position for w in layout.wheels])
    ok = (len(layout) == 4 and all(w.kind == "standard" and w.beta == 0.0 for w in layout.wheels)
          and np.allclose(np.abs(positions), np.abs(positions[0])) and
          np.all(np.abs(positions[0]) > 0) and np.allclose(positions.sum(axis=0), 0.0))
    if not ok:
        raise ConfigError("layout", layout.name, "a skid-steer layout: four standard wheels at "
                          "(+-l, +-w) about B driving along x (wmrsim.physics.wheels.skid_steer_4)")
    return layout


def corner_loads(mass: ArrayLike, com: ArrayLike, positions: np.ndarray) -> np.ndarray:
    """``N_i = (m g / 4)(1 + x_bc x_i / l^2)(1 + y_bc y_i / w^2)`` (N) of the wheels at the
    corners ``positions`` (4, 2; m) for masses (kg) and centres of mass (m) of any shape:
    ``mass`` (...,) and ``com`` (..., 2) give (..., 4). Not checked: a load <= 0 is a wheel
    that lifts off."""
    mass, com = np.asarray(mass, dtype=float), np.asarray(com, dtype=float)
    half_l, half_w = np.abs(positions[0])
    along = 1 + com[..., 0, None] * positions[:, 0] / half_l**2
    across = 1 + com[..., 1, None] * positions[:, 1] / half_w**2
    return 0.25 * mass[..., None] * GRAVITY * along * across


def wheel_loads(robot: Robot, layout: WheelLayout) -> np.ndarray:
    """Static normal loads ``N_i`` (N) of the four wheels from the centre-of-mass position."""
    positions = np.array([w.position for w in check_skid_steer_layout(layout).wheels])
    loads = corner_loads(robot.mass, robot.com, positions)
    if np.any(loads <= 0):
        raise ConfigError("com", list(robot.com), "a centre of mass inside the wheel rectangle "
                          "(a wheel would lift off)")
    return loads


def contact_loads(robot: Robot, layout: WheelLayout) -> np.ndarray:
    """Static normal loads ``N_i`` (N) of the wheels of a friction-contact model.

    A skid-steer's four corners (:func:`wheel_loads`), or a differential
    drive's two wheels on the axle: ``N_L,R = (m g / 2)(1 +- y_bc / b)``, the
    whole weight on the drive wheels (casters, if any, are taken as unloaded
    and frictionless).
    """
    from wmrsim.physics.differential import check_differential_layout

    if len(layout) != 2:
        return wheel_loads(robot, layout)
    check_differential_layout(layout)
    b = layout.wheels[0].position[1]
    loads = 0.5 * robot.mass * GRAVITY * (1 + robot.y_bc * np.array([1.0, -1.0]) / b)
    if np.any(loads <= 0):
        raise ConfigError("com", list(robot.com), "a centre of mass between the two wheels "
                          "(|y_bc| < b: a wheel would lift off)")
    return loads


def contact_velocities(layout: WheelLayout, zeta: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Velocity of each contact point along body x and y: ``(u - r y_i, v + r x_i)`` (m/s).

    ``zeta`` (3,) gives arrays (wheels,); ``zeta`` (N, 3) gives (N, wheels).
    """
    positions = np.array([w.position for w in layout.wheels])
    zeta = np.asarray(zeta, dtype=float)
    u, v, r = zeta[..., 0, None], zeta[..., 1, None], zeta[..., 2, None]
    return u - r * positions[:, 1], v + r * positions[:, 0]


def tyre_coefficients(loads: np.ndarray, friction: SkidFriction) -> tuple[np.ndarray, np.ndarray]:
    """``(c_rr N_i, mu N_i)`` (N): the tyres' rolling and lateral coefficients."""
    return friction.rolling * loads, friction.mu * loads


def contact_forces(layout: WheelLayout, loads: np.ndarray, friction: SkidFriction,
                   zeta: ArrayLike, torques: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Longitudinal and lateral force of each wheel (N), from its load and contact velocity.

    The traction ``tau_i / r_i`` plus :func:`wmrsim.physics.equations.tyre_forces`;
    ``zeta`` (3,) or (N, 3) with ``torques`` (wheels,) or (N, wheels).
    """
    positions = np.array([w.position for w in layout.wheels])
    zeta = np.asarray(zeta, dtype=float)
    k_long, k_lat = tyre_coefficients(loads, friction)
    rolling, lateral = tyre_forces(k_long, k_lat, positions[:, 0], positions[:, 1],
                                   1.0 / friction.smoothing, zeta[..., 0, None],
                                   zeta[..., 1, None], zeta[..., 2, None])
    return np.asarray(torques, dtype=float) / layout.radii + rolling, lateral


def kernel_tyres(layout: WheelLayout, loads: np.ndarray, friction: SkidFriction
                 ) -> tuple[float, ...]:
    """The ``tyres`` tuple of :func:`wmrsim.physics.equations.tyre_wrench` for the kernels."""
    if len(layout) > TYRE_SLOTS:
        raise ConfigError("layout", layout.name, f"at most {TYRE_SLOTS} tyres")
    k_long, k_lat = tyre_coefficients(loads, friction)
    slots = [0.0] * (4 * TYRE_SLOTS)
    for i, wheel in enumerate(layout.wheels):
        slots[4 * i:4 * i + 4] = [wheel.position[0], wheel.position[1], k_long[i], k_lat[i]]
    return (1.0 / friction.smoothing, *map(float, slots))


def contact_damping(layout: WheelLayout, loads: np.ndarray, friction: SkidFriction
                    ) -> np.ndarray:
    """The tyres' damping at zero slip, ``-d(contact wrench)/d(zeta)`` (3 x 3, SI units).

    The slope of ``tanh(v / eps)`` is largest, ``1 / eps``, at zero slip, so
    this is the stiffest the contact forces get:
    ``sum_i (c_rr N_i / eps) g_i g_i^T + (mu N_i / eps) h_i h_i^T`` with
    ``g_i = [1, 0, -y_i]`` and ``h_i = [0, 1, x_i]`` (the contact velocities'
    gradients, which are also the forces' wrench directions). Symmetric,
    positive semi-definite: what an explicit step's ``dt`` must resolve.
    """
    positions = np.array([w.position for w in layout.wheels])
    ones, zeros = np.ones(len(positions)), np.zeros(len(positions))
    g = np.column_stack([ones, zeros, -positions[:, 1]])
    h = np.column_stack([zeros, ones, positions[:, 0]])
    k_long = friction.rolling * loads / friction.smoothing
    k_lat = friction.mu * loads / friction.smoothing
    return (g.T * k_long) @ g + (h.T * k_lat) @ h


def wheel_wrench(layout: WheelLayout, longitudinal: np.ndarray, lateral: np.ndarray
                 ) -> np.ndarray:
    """Body wrench of the contact forces: ``[sum F_long, sum F_lat, sum(x F_lat - y F_long)]``."""
    positions = np.array([w.position for w in layout.wheels])
    return np.array([longitudinal.sum(), lateral.sum(),
                     float(positions[:, 0] @ lateral - positions[:, 1] @ longitudinal)])


def centre_of_rotation(zeta: ArrayLike) -> np.ndarray:
    """Instantaneous centre of rotation in body axes, ``(-v / r, u / r)`` (m); NaN if r = 0."""
    zeta = np.asarray(zeta, dtype=float)
    u, v, r = zeta[..., 0], zeta[..., 1], zeta[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([np.where(r != 0, -v / r, np.nan), np.where(r != 0, u / r, np.nan)], -1)

