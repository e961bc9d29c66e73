"""The drive train: spinning wheels and rotors, and DC motors (SPEC, "Drive train").

Rolling wheels spin at ``phidot = H zeta`` with ``H`` constant in body axes.
Each wheel's axle equation ``J_i phidot_ddot_i = tau_w,i - r_i f_i``, with
the spin inertia ``J_i = I_w,i + N_i^2 I_rotor,i`` of the wheel and its
motor's rotor (reflected through the gear ratio ``N_i``), eliminates to::

    (D + H^T diag(J) H) zeta_dot + n(zeta) = H^T tau_w   (+ friction)

so the drive train adds to the mass matrix only: ``n(zeta)`` stays the
body's own. The rolling constraint is nonholonomic, so this is *not* what
substituting ``phidot = H zeta`` into the Lagrangian gives (that adds
spurious velocity terms). :func:`with_drive_train` returns the robot whose
mass matrix carries the wheels' share (:attr:`Robot.drive_inertia`); every
model, energy and inverse-dynamics function then includes it.

For skid-steer layouts the same elimination assumes the wheels do not slip
longitudinally (their spin follows the contact point's forward speed); their
lateral skidding is the tyre model's (:mod:`wmrsim.physics.skid_steer`).

A DC motor per wheel (:class:`DCMotor`)::

    V = R i + L di/dt + k_e N phidot,   tau_w = eta N k_t i    (motoring, i phidot >= 0)
                                        tau_w = N k_t i / eta  (back-driven)

quasi-static (``L = 0``, the default: ``i = (V - k_e N phidot) / R``) or with
the current as a state (``L > 0``).

The gearbox efficiency ``eta`` applies in the direction power flows, so a
back-driven motor never creates energy. The back-EMF acts on the body like
viscous friction of matrix ``H^T diag(eta N^2 k_t k_e / R) H``
(:func:`back_emf_damping`), often far stiffer than the friction itself.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from wmrsim.errors import ConfigError, WmrsimWarning
from wmrsim.physics import equations
from wmrsim.physics.robot import Robot
from wmrsim.physics.wheels import WheelLayout, as_layout
from wmrsim.validation import finite_number

#: Relative difference of ``k_t`` and ``k_e`` above which a motor is not SI-consistent.
CONSTANT_MISMATCH = 0.02
#: The range of each motor value (SI): wider than any real motor's, narrow enough that the
#: motor's equations stay finite (a gear ratio of 1e200 squares to infinity).
MOTOR_RANGES = {
    "torque_constant": (1e-6, 1e3, "N m/A"), "back_emf_constant": (1e-6, 1e3, "V s/rad"),
    "resistance": (1e-6, 1e6, "ohm"), "inductance": (1e-9, 1e3, "H, or 0"),
    "gear_ratio": (1e-3, 1e5, "motor turns per wheel turn"),
    "efficiency": (0.01, 1.0, "a fraction: a gearbox cannot deliver more than it takes"),
    "rotor_inertia": (0.0, 1e3, "kg m^2"), "current_limit": (1e-6, 1e6, "A"),
    "voltage_limit": (1e-6, 1e6, "V"), "supply_voltage": (1e-6, 1e6, "V"),
}
#: Largest entry of the drive train's H^T diag(J) H (kg, kg m, kg m^2).
MAX_DRIVE_INERTIA = 1e12


def _in_range(key: str, value: object) -> float:
    low, high, unit = MOTOR_RANGES[key]
    expected = f"a number from {low:g} to {high:g} ({unit})"
    number = finite_number(key, value, expected)
    if key in ("inductance", "rotor_inertia") and number == 0.0:
        return 0.0
    if not low <= number <= high:
        raise ConfigError(key, value, expected)
    return number


@dataclass(frozen=True)
class DCMotor:
    """A permanent-magnet DC motor with a gearbox, driving one wheel.

    Attributes
    ----------
    torque_constant : float
        ``k_t``, N m/A, > 0.
    back_emf_constant : float
        ``k_e``, V s/rad, > 0 (equal to ``k_t`` in SI units for an ideal motor;
        a difference of more than 2 % warns).
    resistance : float
        Armature resistance ``R``, ohm, > 0.
    inductance : float
        Armature inductance ``L``, H, >= 0: 0 for the quasi-static motor
        (``i = (V - k_e N phidot) / R``), positive to integrate the current
        ``L di/dt = V - R i - k_e N phidot`` as a state.
    gear_ratio : float
        ``N`` >= 1 typically (motor turns per wheel turn), > 0.
    efficiency : float
        Gearbox efficiency ``eta`` in (0, 1], applied in the direction power flows.
    rotor_inertia : float
        Rotor inertia about its shaft, kg m^2, >= 0 (reflected as ``N^2 I_rotor``).
    current_limit : float or None
        Largest current magnitude, A (the driver's limit).
    voltage_limit : float or None
        Largest terminal voltage magnitude, V.
    supply_voltage : float or None
        Supply voltage, V, for duty-cycle inputs (``V = duty * supply``).
    """

    torque_constant: float
    back_emf_constant: float
    resistance: float
    inductance: float = 0.0
    gear_ratio: float = 1.0
    efficiency: float = 1.0
    rotor_inertia: float = 0.0
    current_limit: float | None = None
    voltage_limit: float | None = None
    supply_voltage: float | None = None

    def __post_init__(self) -> None:
        for key in MOTOR_RANGES:
            if getattr(self, key) is not None or key in ("torque_constant", "back_emf_constant",
                                                         "resistance"):
                object.__setattr__(self, key, _in_range(key, getattr(self, key)))
        k_t, k_e = self.torque_constant, self.back_emf_constant
        if abs(k_t - k_e) > CONSTANT_MISMATCH * max(k_t, k_e):
            warnings.warn(f"torque_constant {k_t:g} N m/A and back_emf_constant {k_e:g} V s/rad "
                          "differ: in SI units an ideal DC motor has k_t = k_e (check the "
                          "datasheet's units, e.g. rpm/V or oz in/A)", WmrsimWarning,
                          stacklevel=3)

    def damping(self, kp: float = 0.0) -> float:
        """``eta N k_t (k_e N + kp) / R`` (N m s/rad): the back-EMF's viscous coefficient at
        the wheel, with a speed loop's proportional gain ``kp`` (V s/rad)
        (:func:`~wmrsim.physics.equations.motor_damping`)."""
        return equations.motor_damping(self.efficiency, self.gear_ratio, self.torque_constant,
                                       self.back_emf_constant, self.resistance, kp)


def motors_for(layout: WheelLayout, motors: DCMotor | Sequence[DCMotor]) -> tuple[DCMotor, ...]:
    """One :class:`DCMotor` per wheel: one for every wheel, or a list in the layout's order."""
    count = len(as_layout(layout))
    chosen = (motors,) * count if isinstance(motors, DCMotor) else tuple(motors) \
        if isinstance(motors, list | tuple) else None
    if chosen is None or len(chosen) != count or not all(isinstance(m, DCMotor) for m in chosen):
        raise ConfigError("motor", type(motors).__name__, f"one DCMotor for every wheel, or a "
                          f"list of {count} (one per wheel)")
    return chosen


def spin_inertias(layout: WheelLayout, motors: Sequence[DCMotor] | None = None) -> np.ndarray:
    """``J_i = I_w,i + N_i^2 I_rotor,i`` of every wheel (n,), kg m^2."""
    layout = as_layout(layout)
    wheels = layout.inertias
    if motors is None:
        return wheels
    motors = motors_for(layout, motors)
    return np.array([equations.spin_inertia(w, m.gear_ratio, m.rotor_inertia)
                     for w, m in zip(wheels, motors, strict=True)])


def drive_inertia(layout: WheelLayout, motors: Sequence[DCMotor] | None = None) -> np.ndarray:
    """``H^T diag(J) H`` (3 x 3; kg, kg m, kg m^2): the drive train's share of the mass matrix."""
    layout = as_layout(layout)
    with np.errstate(all="ignore"):  # an overflow is refused by with_drive_train, by name
        return np.array(equations.drive_inertia_rows(layout.spin_matrix,
                                                     spin_inertias(layout, motors)))


def with_drive_train(robot: Robot, layout: WheelLayout,
                     motors: Sequence[DCMotor] | None = None) -> Robot:
    """``robot`` with the spinning wheels' (and rotors') inertia added to its mass matrix.

    The robot's own ``drive_inertia``, if any, is kept and the layout's added
    to it; a layout without inertia returns ``robot`` unchanged.
    """
    if not isinstance(robot, Robot):
        raise ConfigError("robot", type(robot).__name__, "a wmrsim.Robot")
    added = drive_inertia(layout, motors)
    if not np.all(np.abs(added) <= MAX_DRIVE_INERTIA):
        raise ConfigError("wheel_inertia", spin_inertias(layout, motors).tolist(),
                          f"spin inertias and wheel radii whose share of the mass matrix, "
                          f"J / r^2 and J (x / r)^2, stays within {MAX_DRIVE_INERTIA:g} (SI)")
    if not np.any(added):
        return robot
    own = np.zeros((3, 3)) if robot.drive_inertia is None else np.array(robot.drive_inertia)
    return replace(robot, drive_inertia=own + added)


def back_emf_damping(layout: WheelLayout, motors: Sequence[DCMotor], kp: float = 0.0
                     ) -> np.ndarray:
    """``H^T diag(eta N k_t (k_e N + kp) / R) H`` (3 x 3, SI): the back-EMF (and a speed
    loop's gain ``kp``, V s/rad) as viscous friction at B.

    Exact for motoring, quasi-static motors below their limits; the part the
    dt warning and the implicit-damping schemes take.
    """
    layout = as_layout(layout)
    coefficients = np.array([m.damping(kp) for m in motors_for(layout, motors)])
    return np.array(equations.drive_inertia_rows(layout.spin_matrix, coefficients))
