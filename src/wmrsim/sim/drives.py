"""Wheel torques as inputs: torque laws, the wheel signals of a run, and two wheel drives.

A wheel-torque input is a constant (one torque per wheel, N m), a
:class:`~wmrsim.sim.inputs.Schedule` of one channel per wheel, or any callable
``(t, eta, zeta) -> (n,)``; :func:`torque_law` checks it and clips it to the
wheels' limits. Two drives turn the torques into the body wrench of the 3-DOF
model:

- :class:`WheelDrive` for holonomic layouts (omni, mecanum): ``tau = H^T tau_w``;
- :class:`SkidSteerDrive` for skid-steer: the tyre contact forces of
  :mod:`wmrsim.physics.skid_steer`.

Both record each wheel's spin rate and torque (and the skid-steer's lateral
forces) as trajectory columns named by :func:`~wmrsim.physics.wheels.wheel_columns`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError, Text
from wmrsim.physics.drivetrain import motors_for
from wmrsim.physics.robot import Robot
from wmrsim.physics.skid_steer import (
    SkidFriction,
    contact_forces,
    contact_loads,
    contact_velocities,
    kernel_tyres,
    wheel_wrench,
)
from wmrsim.physics.wheels import WheelLayout, as_layout, wheel_columns
from wmrsim.sim.inputs import CONSTANT, SINE, KernelMotors, Schedule, Wrench
from wmrsim.validation import call_user, finite_vector, user_vector

#: Wheel torques as a function of time and state: ``(t, eta, zeta) -> (n,)`` in N m.
TorqueLaw = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
#: The internal state of a torque source that has none.
NO_STATE = np.zeros(0)
NO_STATE.setflags(write=False)


class TorqueSource:
    """Wheel torques ``tau_w(t, eta, zeta, s)`` (N m, one per wheel), ``s`` the source's states.

    A plain torque input (:class:`Torques`) has no states; a DC motor with
    inductance carries its currents and a speed loop its integrators
    (:mod:`wmrsim.sim.motors`). The wheel models integrate ``s`` beside the
    body: ``s_dot = rate(t, eta, zeta, s)``.

    Attributes
    ----------
    layout : WheelLayout
    size : int
        Number of internal states.
    state_names : tuple of str
        Their names, for trajectories and messages.
    motors : tuple of DCMotor or None
        The motors behind the wheels, whose rotors add to the drive train's inertia.
    breakpoints : tuple of float
        Times (s) at which the input jumps.
    """

    layout: WheelLayout
    size: int = 0
    state_names: tuple[str, ...] = ()
    motors: tuple[Any, ...] | None = None
    breakpoints: tuple[float, ...] = ()
    #: Names of the work channels :meth:`evaluate` gives the powers of (motors: electrical).
    power_names: tuple[str, ...] = ()

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray,
                 s: np.ndarray = NO_STATE) -> np.ndarray:
        return self.evaluate(t, eta, zeta, s)[0]

    def evaluate(self, t: float, eta: np.ndarray, zeta: np.ndarray, s: np.ndarray = NO_STATE
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The wheel torques (N m) and the powers (W) of :attr:`power_names` at one state."""
        raise NotImplementedError

    def initial(self) -> np.ndarray:
        """The internal states at t = 0."""
        return NO_STATE

    def rate(self, t: float, eta: np.ndarray, zeta: np.ndarray, s: np.ndarray) -> np.ndarray:
        """``s_dot`` (the internal states' time derivative)."""
        return NO_STATE

    #: True when the command does not change with time (a constant or a constant schedule).
    is_constant: bool = False

    def steady_torques(self, zeta: np.ndarray) -> np.ndarray:
        """The wheel torques (N m) at a steady body velocity ``zeta`` under a constant
        command (the internal states at rest: a motor's current quasi-static)."""
        return self(0.0, np.zeros(3), zeta, self.initial())

    def state_stiffness(self) -> np.ndarray:
        """The linear part of :meth:`rate` in ``s`` (size x size, 1/s), for implicit steps."""
        return np.zeros((self.size, self.size))

    def body_damping(self) -> np.ndarray:
        """Viscous-like damping the source puts on the body at B (3 x 3, SI), e.g. back-EMF."""
        return np.zeros((3, 3))

    def signals(self, t: np.ndarray, eta: np.ndarray, zeta: np.ndarray, states: np.ndarray
                ) -> dict[str, np.ndarray]:
        """Trajectory columns of the source's own at stored rows (none for plain torques)."""
        return {}


class Torques(TorqueSource):
    """Wheel torques given directly: a constant, a schedule or a callable ``(t, eta, zeta)``,
    checked and clipped to each wheel's limit.

    ``motors`` (optional) are the motors that deliver them in torque (current)
    mode: their rotors add to the drive train's inertia, their current limits
    bound the torques (``eta N k_t i_max``); their back-EMF is the driver's
    business.
    """

    def __init__(self, layout: WheelLayout, torques: ArrayLike | Callable[..., ArrayLike],
                 motors: Any = None) -> None:
        self.layout = layout = as_layout(layout)
        n, self._limits = len(layout), layout.torque_limits
        if motors is not None:  # a motor's current limit bounds its torque: eta N k_t i_max
            self.motors = motors_for(layout, motors)
            self._limits = np.minimum(self._limits, [
                np.inf if m.current_limit is None
                else m.efficiency * m.gear_ratio * m.torque_constant * m.current_limit
                for m in self.motors])
        #: The built-in schedule the torques come from (None for any other callable).
        self.schedule = torques if isinstance(torques, Schedule) else None
        if self.schedule is not None and self.schedule.width != n:
            raise ConfigError("wheel_torques", Text(f"a schedule of {self.schedule.width} "
                                                    "channels"),
                              f"{n} channels, one torque per wheel (N m) in the layout's order")
        if callable(torques):
            self._source = torques
        else:
            constant = finite_vector("wheel_torques", torques, n, "wheel torques, N m")
            self._source = lambda t, eta, zeta: constant
            self.schedule = Schedule(CONSTANT, np.zeros(0), constant[None, :])
        self.is_constant = not callable(torques) or (isinstance(torques, Schedule)
                                                  and torques.kind == CONSTANT)
        self._expected = (f"a callable torques(t, eta, zeta) returning {n} finite torques, one "
                          "per wheel (N m)")
        self.breakpoints = tuple(getattr(torques, "breakpoints", ()))

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray,
                 s: np.ndarray = NO_STATE) -> np.ndarray:
        raw = call_user("wheel_torques", self._source, t, eta, zeta, expected=self._expected)
        return np.clip(user_vector("wheel_torques", raw, len(self.layout), t, self._expected),
                       -self._limits, self._limits)

    def evaluate(self, t: float, eta: np.ndarray, zeta: np.ndarray, s: np.ndarray = NO_STATE
                 ) -> tuple[np.ndarray, np.ndarray]:
        return self(t, eta, zeta, s), NO_STATE


def torque_law(layout: WheelLayout, torques: ArrayLike | Callable[..., ArrayLike] | TorqueSource
               ) -> TorqueSource:
    """Wheel torques as a checked :class:`TorqueSource`, clipped to each wheel's limit.

    ``torques`` is a constant (one per wheel, N m), a callable (a schedule or
    a control law) or a source of its own (a motor drive); a result of the
    wrong length is an error naming ``wheel_torques``.
    """
    layout = as_layout(layout)
    if isinstance(torques, TorqueSource):
        if len(torques.layout) != len(layout):
            raise ConfigError("wheel_torques", f"a source for {len(torques.layout)} wheels",
                              f"one for the layout's {len(layout)} wheels")
        return torques
    return Torques(layout, torques)


def source_states(source: TorqueSource, states: np.ndarray | None, rows: int) -> np.ndarray:
    """The source's stored states (rows, size); none stored means none to have."""
    return np.zeros((rows, 0)) if states is None else states.reshape(rows, source.size)


def wheel_signals(layout: WheelLayout, law: TorqueSource, t: np.ndarray, eta: np.ndarray,
                  zeta: np.ndarray, states: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Spin rates ``phidot_i`` (rad/s), torques ``tau_w_i`` (N m) and the source's own
    columns (motor currents, voltages, powers) at stored states."""
    s = source_states(law, states, len(t))
    spins = layout.spin_rates(zeta)
    schedule = getattr(law, "schedule", None) if isinstance(law, Torques) else None
    if schedule is not None:  # a built-in schedule: every row at once, clipped as __call__ does
        torques = np.clip(schedule.sample(t), -law._limits, law._limits)
    elif hasattr(law, "torques_at"):  # motors: their equations over every row at once
        torques = law.torques_at(t, eta, zeta, s)
    else:
        torques = np.array([law(ti, e, z, si) for ti, e, z, si in
                            zip(t, eta, zeta, s, strict=True)]).reshape(len(t), len(layout))
    out = dict(zip(wheel_columns("phidot", len(layout)), spins.T, strict=True))
    out.update(zip(wheel_columns("tau_w", len(layout)), torques.T, strict=True))
    out.update(law.signals(t, eta, zeta, s))
    return out


def kernel_refusal(source: TorqueSource) -> str:
    """Why the compiled kernels cannot run these wheel torques ("" when they can)."""
    if hasattr(source, "kernel_refusal"):  # a source that says it itself (a motor drive)
        return source.kernel_refusal()
    schedule = getattr(source, "schedule", None)
    if not isinstance(source, Torques) or schedule is None:
        return "wheel torques given as a callable (a control law or user function)"
    if schedule.kind == SINE:
        return ("a sine torque schedule (H^T of per-wheel sines is no built-in wrench; "
                "give it as a table)")
    reach = np.abs(schedule.values).max(axis=0)
    over = np.flatnonzero(reach > source._limits)
    if over.size:
        i = int(over[0])
        return (f"torques reaching {reach[i]:g} N m at wheel {i + 1}, beyond its limit "
                f"{source._limits[i]:g} N m (clipping is not linear)")
    return ""


def schedule_wrench_form(source: TorqueSource, h_t: np.ndarray
                         ) -> tuple[int, np.ndarray, np.ndarray] | None:
    """Wheel torques as a body-wrench schedule ``(kind, times, values)`` for the kernels.

    Torques given as a constant, piecewise or table schedule within the
    wheels' limits map to ``tau = H^T tau_w`` row by row (linear, so it
    commutes with the schedule's interpolation). None for sines, callables,
    motors or torques the limits would clip (clipping is not linear).
    """
    if not isinstance(source, Torques) or kernel_refusal(source):
        return None
    schedule = source.schedule
    return schedule.kind, schedule.times, schedule.values @ h_t.T


class WheelDrive(Wrench):
    """Wheel torques as the input of the 3-DOF model: ``tau = H^T tau_w(t, eta, zeta)``.

    For holonomic layouts (omni, mecanum), whose wheels do not resist
    sliding, so the body wrench is exactly what the wheels push. Torques above
    a wheel's limit are clipped.

    Parameters
    ----------
    layout : WheelLayout
    torques : array (n,) or callable
        Constant wheel torques (N m), or ``torques(t, eta, zeta) -> (n,)``.
    """

    def __init__(self, layout: WheelLayout, torques: ArrayLike | Callable[..., ArrayLike]
                 ) -> None:
        if not as_layout(layout).holonomic:
            raise ConfigError("layout", layout.name, "an omni or mecanum layout: wheels that "
                              "cannot slide sideways constrain the motion and need a no-slip "
                              "or friction model, not a plain wrench")
        self.layout = layout
        self._h_t = layout.spin_matrix.T
        self.wheel_torques = torque_law(layout, torques)
        self.breakpoints = self.wheel_torques.breakpoints

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray,
                 s: np.ndarray = NO_STATE) -> np.ndarray:
        return self._h_t @ self.wheel_torques(t, eta, zeta, s)

    def steady_wrench(self, zeta: np.ndarray) -> np.ndarray:
        """The body wrench at a steady ``zeta`` under a constant command (N, N, N m)."""
        return self._h_t @ self.wheel_torques.steady_torques(zeta)

    def kernel_form(self) -> tuple[int, np.ndarray, np.ndarray] | None:
        """The body wrench as a built-in schedule for the compiled kernels, when it is one
        (:func:`schedule_wrench_form`)."""
        return schedule_wrench_form(self.wheel_torques, self._h_t)

    def kernel_motors(self) -> KernelMotors | None:
        """The wheels' motors for the kernels (see ``MotorDrive.kernel_motors``)."""
        source = self.wheel_torques
        return source.kernel_motors() if hasattr(source, "kernel_motors") else None

    @property
    def power_names(self) -> tuple[str, ...]:
        """The work channels of :meth:`evaluate`: the wheels' work, then the motors'."""
        return ("W_input", *self.wheel_torques.power_names)

    def evaluate(self, t: float, eta: np.ndarray, zeta: np.ndarray, s: np.ndarray = NO_STATE
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The body wrench and the powers (W) of :attr:`power_names`: the wheels' work
        ``sum tau_w phidot`` first."""
        torques, electrical = self.wheel_torques.evaluate(t, eta, zeta, s)
        return self._h_t @ torques, np.concatenate([[torques @ (self._h_t.T @ zeta)],
                                                    electrical])

    def signals(self, t: np.ndarray, eta: np.ndarray, zeta: np.ndarray,
                states: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Wheel spin rates and torques at the stored states (:func:`wheel_signals`)."""
        return wheel_signals(self.layout, self.wheel_torques, t, eta, zeta, states)


class SkidSteerDrive(Wrench):
    """The wheels' contact forces as the input ``tau(t, eta, zeta)`` of the 3-DOF model.

    For a skid-steer's four wheels, or a differential drive's two that may slide
    (:func:`~wmrsim.physics.skid_steer.contact_loads`).

    ``torques`` are ``[tau_FL, tau_FR, tau_RR, tau_RL]`` (N m), constant or a
    callable ``(t, eta, zeta)``, clipped to the wheels' limits; ``friction``
    the tyre model (default :class:`~wmrsim.physics.skid_steer.SkidFriction`).
    """

    def __init__(self, robot: Robot, layout: WheelLayout, torques: ArrayLike | Callable,
                 friction: SkidFriction | None = None) -> None:
        if not isinstance(robot, Robot):
            raise ConfigError("robot", type(robot).__name__, "a wmrsim.Robot")
        if friction is not None and not isinstance(friction, SkidFriction):
            raise ConfigError("friction", type(friction).__name__, "a wmrsim.SkidFriction, e.g. "
                              "SkidFriction(mu=0.6, rolling=0.02, smoothing=0.01)")
        layout = as_layout(layout)
        self.loads = contact_loads(robot, layout)  # checks the layout and the centre of mass
        self.layout = layout
        self.friction = friction or SkidFriction()
        self.wheel_torques = torque_law(layout, torques)
        self.breakpoints = self.wheel_torques.breakpoints

    def _forces(self, t: float, eta: np.ndarray, zeta: np.ndarray, s: np.ndarray = NO_STATE
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        torques = self.wheel_torques(t, eta, zeta, s)
        longitudinal, lateral = contact_forces(self.layout, self.loads, self.friction, zeta,
                                               torques)
        return torques, longitudinal, lateral

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray,
                 s: np.ndarray = NO_STATE) -> np.ndarray:
        _, longitudinal, lateral = self._forces(t, eta, zeta, s)
        return wheel_wrench(self.layout, longitudinal, lateral)

    def kernel_form(self) -> tuple[int, np.ndarray, np.ndarray] | None:
        """The traction ``H^T tau_w`` as a built-in schedule (:func:`schedule_wrench_form`);
        the kernels add the tyres' friction (:meth:`kernel_tyres`) to it."""
        return schedule_wrench_form(self.wheel_torques, self.layout.spin_matrix.T)

    kernel_motors = WheelDrive.kernel_motors

    def kernel_tyres(self) -> tuple[float, ...]:
        """The tyres' friction for the kernels (:func:`~wmrsim.physics.skid_steer.kernel_tyres`)."""
        return kernel_tyres(self.layout, self.loads, self.friction)

    def steady_wrench(self, zeta: np.ndarray) -> np.ndarray:
        """The contact wrench at a steady ``zeta`` under a constant command (N, N, N m)."""
        torques = self.wheel_torques.steady_torques(zeta)
        return wheel_wrench(self.layout, *contact_forces(self.layout, self.loads, self.friction,
                                                          zeta, torques))

    @property
    def power_names(self) -> tuple[str, ...]:
        """The work channels of :meth:`evaluate`: the wheels' (motors') work, the tyres'
        dissipation, then the motors' electrical flows."""
        return ("W_input", "W_tyres", *self.wheel_torques.power_names)

    def evaluate(self, t: float, eta: np.ndarray, zeta: np.ndarray, s: np.ndarray = NO_STATE
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The contact wrench and the powers (W): the wheels' work ``sum tau_w phidot``
        (no longitudinal slip: ``phidot = v_long / r_w``), the tyres' ``tau . zeta`` minus it
        (rolling resistance and lateral skidding, <= 0), the motors' electrical flows."""
        torques, electrical = self.wheel_torques.evaluate(t, eta, zeta, s)
        longitudinal, lateral = contact_forces(self.layout, self.loads, self.friction, zeta,
                                               torques)
        wrench = wheel_wrench(self.layout, longitudinal, lateral)
        v_long, _ = contact_velocities(self.layout, zeta)
        traction = torques @ (v_long / self.layout.radii)
        return wrench, np.concatenate([[traction, wrench @ zeta - traction], electrical])

    def powers(self, t: float, eta: np.ndarray, zeta: np.ndarray, s: np.ndarray = NO_STATE
               ) -> tuple[float, float]:
        """Traction power and tyre friction power (W) at one state."""
        v_long, v_lat = contact_velocities(self.layout, zeta)
        torques, longitudinal, lateral = self._forces(t, eta, zeta, s)
        traction = torques / self.layout.radii
        return (float(traction @ v_long),
                float((longitudinal - traction) @ v_long + lateral @ v_lat))

    def signals(self, t: np.ndarray, eta: np.ndarray, zeta: np.ndarray,
                states: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Spin rates and torques of the wheels, and each wheel's lateral force ``F_lat_i`` (N)."""
        out = wheel_signals(self.layout, self.wheel_torques, t, eta, zeta, states)
        no_torques = np.zeros(len(self.layout))  # the lateral force does not depend on them
        _, lateral = contact_forces(self.layout, self.loads, self.friction,
                                    np.reshape(zeta, (len(t), 3)), no_torques)
        out.update(zip(wheel_columns("F_lat", len(self.layout)), lateral.T, strict=True))
        return out
