"""DC motors as the wheels' torque source: commanded by voltage, duty cycle or wheel speed.

:class:`MotorDrive` turns a command into wheel torques through one
:class:`~wmrsim.physics.drivetrain.DCMotor` per wheel (SPEC, "Drive train")::

    V = R i + L di/dt + k_e N phidot,     tau_w = eta N k_t i  (or N k_t i / eta back-driven)

The command is one of

- ``voltages``: terminal voltages (V, one per wheel), clipped to each motor's
  ``voltage_limit`` and ``supply_voltage`` (the smaller, where given);
- ``duty``: PWM duty cycles in [-1, 1], ``V = duty * supply_voltage`` (within
  ``voltage_limit``, where given);
- ``speeds``: wheel-speed set-points (rad/s) tracked by a per-wheel PI loop on
  the voltage (:class:`SpeedLoop`), with the back-EMF as feed-forward and
  conditional integration as anti-windup; :func:`body_speed_setpoints` makes
  them from a body velocity command (``cmd_vel``).

Each is a constant, a :class:`~wmrsim.sim.inputs.Schedule` or a callable
``(t, eta, zeta)``. Currents beyond ``current_limit`` are held at it (with
inductance, the driver keeps the voltage within ``k_e N phidot +- R i_max``,
so the current approaches the limit and never passes it). A motor
with inductance carries its current as a state, a speed loop its integrators;
the wheel models integrate them with the body (:class:`~wmrsim.sim.drives.TorqueSource`).

Trajectory columns (``k`` = 1..n in the layout's order; docs/scenario-files.md,
"Column names"): ``voltage_k`` (V, at the terminals), ``current_k`` (A), and the
totals ``power_electrical`` (W, ``sum V i``), ``power_copper`` (W, ``sum R i^2``),
``power_gearbox`` (W, the gearbox loss ``sum (N k_t i - tau_w) phidot``) and
``energy_magnetic`` (J, ``sum L i^2 / 2``); a speed loop adds ``phidot_d_k``
(the set-point) and ``e_phidot_k`` (set-point minus spin rate), rad/s. With
``k_t = k_e`` (SI) the electrical balance is ``integral power_electrical =
integral (power_copper + power_gearbox + tau_w . phidot) + energy_magnetic(t) -
energy_magnetic(0)``; the runs integrate it (``W_electrical``, ``W_copper``,
``W_gearbox`` in :attr:`~wmrsim.sim.trajectory.Trajectory.work`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError, Text
from wmrsim.physics import equations
from wmrsim.physics.drivetrain import DCMotor, back_emf_damping, motors_for
from wmrsim.physics.wheels import WheelLayout, as_layout, wheel_columns
from wmrsim.sim.drives import NO_STATE, TorqueSource
from wmrsim.sim.inputs import CONSTANT, SINE, KernelMotors, Schedule
from wmrsim.validation import call_user, finite_vector, nonnegative_number, user_vector

#: The commands a motor drive takes, by name.
COMMANDS = ("voltages", "duty", "speeds")
#: The largest magnitude of a command: volts, rad/s, m/s (a real drive's are far below).
MAX_COMMAND = 1e6
#: The largest speed-loop gain (V per rad/s, V per rad).
MAX_GAIN = 1e6


@dataclass(frozen=True)
class SpeedLoop:
    """A per-wheel PI speed loop on the motor voltage.

    ``V = k_e N phidot_d + kp e + ki integral(e)`` with ``e = phidot_d -
    phidot`` (rad/s), clipped to the motor's voltage limit (the smaller of
    ``voltage_limit`` and ``supply_voltage``, if given); while clipped, the
    integrator stops where integrating would push further into the limit.

    Attributes
    ----------
    kp : float
        Proportional gain, V per rad/s, >= 0.
    ki : float
        Integral gain, V per rad, >= 0.
    feedforward : bool
        Add the back-EMF ``k_e N phidot_d`` of the set-point.
    """

    kp: float = 2.0
    ki: float = 20.0
    feedforward: bool = True

    def __post_init__(self) -> None:
        for key, unit in (("kp", "V per rad/s"), ("ki", "V per rad")):
            gain = nonnegative_number(key, getattr(self, key), f"a gain, {unit}")
            if gain > MAX_GAIN:
                raise ConfigError(key, gain, f"a gain from 0 to {MAX_GAIN:g} ({unit})")
            object.__setattr__(self, key, gain)
        if not isinstance(self.feedforward, bool | np.bool_):
            raise ConfigError("feedforward", self.feedforward, "True or False")
        object.__setattr__(self, "feedforward", bool(self.feedforward))


def _command_law(path: str, command: Any, n: int, unit: str, limit: float = MAX_COMMAND,
                 per: str = "one per wheel") -> Callable[..., np.ndarray]:
    """A command as a checked ``(t, eta, zeta) -> (n,)``: constant, schedule or callable;
    a constant or schedule reaching beyond :data:`MAX_COMMAND` is refused, and so is a
    callable's value beyond ``limit`` (at the time it returns it). A law this module made
    (``checked``) is taken as it is."""
    if getattr(command, "checked", False):
        return command
    expected = f"{n} finite numbers, {per} ({unit})"
    if isinstance(command, Schedule):
        if command.width != n:
            raise ConfigError(path, Text(f"a schedule of {command.width} channels"), expected)
        reach = command.bound()
        if not reach <= MAX_COMMAND:
            raise ConfigError(path, Text(f"a command reaching {reach:g}"),
                              f"values within {MAX_COMMAND:g} ({unit})")
    if callable(command):
        def law(t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
            raw = call_user(path, command, t, eta, zeta,
                            expected=f"a callable (t, eta, zeta) returning {expected}")
            value = user_vector(path, raw, n, t, f"a callable returning {expected}")
            if np.abs(value).max() > limit:
                raise ConfigError(path, Text(f"a callable that returned {value.tolist()} at "
                                             f"t = {t:g} s"),
                                  f"values within {limit:g} ({unit})")
            return value

        law.breakpoints = tuple(getattr(command, "breakpoints", ()))  # type: ignore[attr-defined]
        return law
    constant = finite_vector(path, command, n, unit)
    if np.abs(constant).max() > MAX_COMMAND:
        raise ConfigError(path, constant.tolist(), f"values within {MAX_COMMAND:g} ({unit})")
    law = lambda t, eta, zeta: constant  # noqa: E731
    law.breakpoints = ()  # type: ignore[attr-defined]
    return law


def body_speed_setpoints(layout: WheelLayout, cmd_vel: Any) -> Callable[..., np.ndarray]:
    """Wheel-speed set-points ``phidot_d = H zeta_ref`` (rad/s) of a body velocity command.

    ``cmd_vel`` gives ``[v_x m/s, omega rad/s]`` (2 channels: the robot's
    forward speed and yaw rate, ``v_y = 0``) or ``[v_x, v_y, omega]``
    (3 channels, for holonomic layouts), constant, a schedule or a callable
    (returning 3 numbers for a holonomic layout, else 2). A constant,
    piecewise or table command gives a :class:`~wmrsim.sim.inputs.Schedule` of
    the set-points (one channel per wheel, which the compiled kernels run); a
    sine or a callable gives a callable ``(t, eta, zeta) -> (n,)``.
    """
    layout = as_layout(layout)
    width = getattr(cmd_vel, "width", None) or (
        (3 if layout.holonomic else 2) if callable(cmd_vel) else np.size(cmd_vel))
    if width not in (2, 3):
        raise ConfigError("cmd_vel", cmd_vel, "[v_x m/s, omega rad/s] or [v_x m/s, v_y m/s, "
                          "omega rad/s]")
    if width == 3 and not layout.holonomic:
        raise ConfigError("cmd_vel", cmd_vel, f"2 channels [v_x m/s, omega rad/s] for this "
                          f"{layout.name} layout (its wheels cannot drive sideways)")
    unit = "v_x m/s, omega rad/s" if width == 2 else "v_x m/s, v_y m/s, omega rad/s"
    command = _command_law("cmd_vel", cmd_vel, width, unit, per="the body's velocity")
    h = layout.spin_matrix
    columns = [0, 2] if width == 2 else [0, 1, 2]
    if not callable(cmd_vel) or (isinstance(cmd_vel, Schedule) and cmd_vel.kind != SINE):
        # a constant, piecewise or table command maps row by row (H is linear, so it
        # commutes with the interpolation): the set-points are a schedule the kernels run
        schedule = cmd_vel if isinstance(cmd_vel, Schedule) else Schedule(
            CONSTANT, np.zeros(1), command(0.0, None, None)[None, :])
        return Schedule(schedule.kind, schedule.times, schedule.values @ h[:, columns].T)

    def setpoints(t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        return h[:, columns] @ command(t, eta, zeta)

    if isinstance(cmd_vel, Schedule):  # a sine: H mixes sines of different channels
        why = ("a sine cmd_vel (its wheels' set-points mix sines of different channels, no "
               "built-in schedule: give it as a table)")
        setpoints.kernel_refusal = why  # type: ignore[attr-defined]

    setpoints.breakpoints = command.breakpoints  # type: ignore[attr-defined]
    setpoints.checked = True  # type: ignore[attr-defined]  # cmd_vel's law checks each value
    return setpoints


class MotorDrive(TorqueSource):
    """DC motors behind the wheels: a voltage, duty-cycle or wheel-speed command.

    Parameters
    ----------
    layout : WheelLayout
    motors : DCMotor or list of DCMotor
        One motor for every wheel, or one per wheel in the layout's order.
        Their inductances must be all zero (quasi-static) or all positive.
    voltages, duty, speeds : array (n,) or callable
        Exactly one: terminal voltages (V), duty cycles in [-1, 1] (with each
        motor's ``supply_voltage``), or wheel-speed set-points (rad/s) for
        ``loop``.
    loop : SpeedLoop, optional
        The speed loop's gains (default :class:`SpeedLoop`); only with ``speeds``.
    """

    def __init__(self, layout: WheelLayout, motors: DCMotor | Sequence[DCMotor], *,
                 voltages: ArrayLike | Callable | None = None,
                 duty: ArrayLike | Callable | None = None,
                 speeds: ArrayLike | Callable | None = None,
                 loop: SpeedLoop | None = None) -> None:
        self.layout = layout = as_layout(layout)
        n = len(layout)
        self.motors = motors_for(layout, motors)
        given = [name for name, value in zip(COMMANDS, (voltages, duty, speeds), strict=True)
                 if value is not None]
        if len(given) != 1:
            raise ConfigError("command", given or None, "exactly one of voltages, duty or "
                              "speeds")
        self.command = given[0]
        if loop is not None and self.command != "speeds":
            raise ConfigError("loop", loop, "no speed loop without speed set-points (speeds)")
        if self.command == "speeds" and loop is None:
            loop = SpeedLoop()
        if loop is not None and not isinstance(loop, SpeedLoop):
            raise ConfigError("loop", loop, "a wmrsim.sim.motors.SpeedLoop")
        self.loop = loop
        supplies = [m.supply_voltage for m in self.motors]
        if self.command == "duty" and None in supplies:
            raise ConfigError("supply_voltage", None, "a supply voltage (V) for every motor "
                              "driven by duty cycles (V = duty * supply_voltage)")
        if self.command == "voltages":
            self._command = _command_law("voltages", voltages, n, "V")
        elif self.command == "duty":
            self._command = _command_law("duty", duty, n, "duty cycles in [-1, 1]", limit=1.0)
            reach = duty.bound() if isinstance(duty, Schedule) else None if callable(duty) \
                else float(np.max(np.abs(self._command(0.0, None, None))))
            if reach is not None and reach > 1.0:
                raise ConfigError("duty", Text(f"a duty cycle reaching {reach:g}"),
                                  "duty cycles in [-1, 1] (a fraction of the supply voltage)")
        else:
            self._command = _command_law("speeds", speeds, n, "wheel speeds, rad/s")
        self.breakpoints = self._command.breakpoints
        self._given = given_command = {"voltages": voltages, "duty": duty,
                                       "speeds": speeds}[self.command]
        #: The command as a built-in schedule (None for a callable): what the kernels read.
        self.schedule = given_command if isinstance(given_command, Schedule) else (
            None if callable(given_command) else Schedule(
                CONSTANT, np.zeros(1), self._command(0.0, None, None)[None, :]))
        self.is_constant = self.schedule is not None and self.schedule.kind == CONSTANT
        inductances = np.array([m.inductance for m in self.motors])
        if np.any(inductances > 0) and not np.all(inductances > 0):
            raise ConfigError("inductance", inductances.tolist(), "every motor's inductance "
                              "zero (quasi-static) or every one positive")
        self._dynamic = bool(np.all(inductances > 0))
        self._k = {key: np.array([getattr(m, key) for m in self.motors]) for key in (
            "torque_constant", "back_emf_constant", "resistance", "inductance", "gear_ratio",
            "efficiency")}
        self._current_limit = np.array([np.inf if m.current_limit is None else m.current_limit
                                        for m in self.motors])
        self._voltage_limit = np.array([min(np.inf if m.voltage_limit is None else m.voltage_limit,
                                            np.inf if m.supply_voltage is None
                                            else m.supply_voltage) for m in self.motors])
        self._supply = np.array([0.0 if s is None else s for s in supplies])
        self._torque_limit = layout.torque_limits
        self._h = layout.spin_matrix
        names = []
        if self._dynamic:
            names += [f"current[{k}] (i_{k + 1})" for k in range(n)]
        if self.loop is not None:
            names += [f"integral[{k}] (speed error of wheel {k + 1})" for k in range(n)]
        self.state_names = tuple(names)
        self.size = len(names)

    # -- the motor equations at one state

    def _command_at(self, t: float | np.ndarray, eta: np.ndarray, zeta: np.ndarray
                    ) -> np.ndarray:
        """The command at one time, or at every row of ``t`` (N,) with ``eta``, ``zeta`` (N, 3):
        a schedule sampled in one call, a callable once per row."""
        if np.ndim(t) == 0:
            return self._command(t, eta, zeta)
        if self.schedule is not None:
            return self.schedule.sample(t)
        return np.array([self._command(ti, e, z) for ti, e, z in zip(t, eta, zeta, strict=True)]
                        ).reshape(len(t), len(self.layout))

    def _command_voltage(self, t: float | np.ndarray, eta: np.ndarray, zeta: np.ndarray,
                         phidot: np.ndarray, s: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The commanded terminal voltages (V), the command itself, and a speed loop's
        ``(error, unclipped voltage)`` (rad/s, V); one state or rows of them."""
        command = self._command_at(t, eta, zeta)
        if self.command == "voltages":
            return np.clip(command, -self._voltage_limit, self._voltage_limit), command, None
        if self.command == "duty":  # within the voltage limit too, if it is below the supply
            return np.clip(np.clip(command, -1.0, 1.0) * self._supply, -self._voltage_limit,
                           self._voltage_limit), command, None
        error = command - phidot
        raw = self.loop.kp * error + self.loop.ki * s[..., -len(self.layout):]
        if self.loop.feedforward:
            raw = raw + self._k["back_emf_constant"] * self._k["gear_ratio"] * command
        return np.clip(raw, -self._voltage_limit, self._voltage_limit), command, \
            np.stack([error, raw])

    def _operating_point(self, t: float | np.ndarray, eta: np.ndarray, zeta: np.ndarray,
                         s: np.ndarray) -> dict[str, Any]:
        """Everything of the motors at one state (or at rows of states: ``t`` (N,), ``zeta``
        (N, 3), ``s`` (N, size)): spin rates, the terminal voltage they see (the command's, or
        the lower one a driver holding its current limit applies), the currents, their rates
        (with inductance) and the wheel torques."""
        k, n = self._k, len(self.layout)
        phidot = np.asarray(zeta) @ self._h.T
        voltage, command, loop = self._command_voltage(t, eta, zeta, phidot, s)
        emf = k["back_emf_constant"] * k["gear_ratio"] * phidot
        if self._dynamic:
            # the driver limits the current by the voltage: within e +- R i_max, at which
            # the limit current would flow (i then approaches it, never passes it)
            margin = k["resistance"] * self._current_limit
            voltage = np.clip(voltage, emf - margin, emf + margin)
            current = s[..., :n]
            rate = equations.motor_current_rate(voltage, current, phidot, k["resistance"],
                                                k["inductance"], k["back_emf_constant"],
                                                k["gear_ratio"])
        else:
            raw = equations.quasi_static_current(voltage, phidot, k["resistance"],
                                                 k["back_emf_constant"], k["gear_ratio"])
            current, rate = np.clip(raw, -self._current_limit, self._current_limit), None
            # a driver that holds the current applies the voltage that keeps it: R i + e
            voltage = np.where(current != raw, k["resistance"] * current + emf, voltage)
        torques = np.clip(equations.gearbox_torque(current, phidot, k["torque_constant"],
                                                   k["gear_ratio"], k["efficiency"]),
                          -self._torque_limit, self._torque_limit)
        return {"phidot": phidot, "voltage": voltage, "current": current, "rate": rate,
                "torques": torques, "command": command, "loop": loop}

    #: The electrical work channels: supplied, lost in the windings, lost in the gearbox (J).
    power_names = ("W_electrical", "W_copper", "W_gearbox")

    def evaluate(self, t: float, eta: np.ndarray, zeta: np.ndarray, s: np.ndarray = NO_STATE
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Wheel torques (N m) and the powers (W) of :attr:`power_names`: ``sum V i``,
        ``-sum R i^2`` and ``-sum (N k_t i - tau_w) phidot`` (losses as negative work)."""
        point = self._operating_point(t, eta, zeta, s)
        return point["torques"], self._powers(point)[:3] * np.array([1.0, -1.0, -1.0])

    def _powers(self, point: dict[str, Any]) -> np.ndarray:
        """``[sum V i, sum R i^2, gearbox loss, sum L i^2 / 2]`` (W, W, W, J) at a point."""
        k, current, phidot = self._k, point["current"], point["phidot"]
        shaft = k["gear_ratio"] * k["torque_constant"] * current
        return np.array([point["voltage"] @ current, k["resistance"] @ current**2,
                         (shaft - point["torques"]) @ phidot, 0.5 * k["inductance"] @ current**2])

    def _rows_powers(self, point: dict[str, Any]) -> np.ndarray:
        """:meth:`_powers` at rows of states: shape (N, 4)."""
        k, current, phidot = self._k, point["current"], point["phidot"]
        shaft = k["gear_ratio"] * k["torque_constant"] * current
        return np.column_stack([(point["voltage"] * current).sum(axis=-1),
                                current**2 @ k["resistance"],
                                ((shaft - point["torques"]) * phidot).sum(axis=-1),
                                0.5 * current**2 @ k["inductance"]])

    def kernel_motors(self) -> KernelMotors | None:
        """The motors for the compiled kernels: the command schedule ``(kind, times, values)``,
        :func:`~wmrsim.physics.equations.motor_drive`'s tuple and the motors' own states as
        ``(slot in q, name)`` in :attr:`state_names`' order (the currents are ``q[0:4]``, the
        integrals ``q[4:8]``). None (the reference path runs them) for a callable command
        or over four wheels."""
        n = len(self.layout)
        if self.schedule is None or n > equations.MOTOR_SLOTS:
            return None
        k, loop = self._k, self.loop
        slots = []
        for i in range(n):
            if loop is not None:  # V = kp e + ki integral + k_e N phidot_d (feed-forward)
                feed = k["back_emf_constant"][i] * k["gear_ratio"][i] if loop.feedforward \
                    else 0.0
                gains = (loop.kp, loop.ki, 1.0)
            else:  # V = scale * command: volts, or duty cycles of the supply
                feed = self._supply[i] if self.command == "duty" else 1.0
                gains = (0.0, 0.0, 0.0)
            slots += [*self._h[i], k["torque_constant"][i], k["back_emf_constant"][i],
                      k["resistance"][i], k["gear_ratio"][i], k["efficiency"][i],
                      self._current_limit[i], feed, self._voltage_limit[i],
                      self._torque_limit[i], k["inductance"][i] if self._dynamic else 0.0,
                      *gains]
        # an unused slot: no spin, no command, unit resistance (so its current is 0, not 0/0)
        slots += [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                  0.0] * (equations.MOTOR_SLOTS - n)
        own = ([*range(n)] if self._dynamic else []) + (
            [equations.MOTOR_SLOTS + i for i in range(n)] if loop is not None else [])
        schedule = self.schedule
        return ((schedule.kind, schedule.times, schedule.values), tuple(map(float, slots)),
                tuple(zip(own, self.state_names, strict=True)))

    def kernel_refusal(self) -> str:
        """Why the compiled kernels cannot run these motors ("" when they can)."""
        if self.kernel_motors() is not None:
            return ""
        if self.schedule is None:
            return getattr(self._given, "kernel_refusal", "a motor command given as a callable")
        return f"motors on {len(self.layout)} wheels (the kernels take up to four)"

    def initial(self) -> np.ndarray:
        return np.zeros(self.size)

    def steady_torques(self, zeta: np.ndarray) -> np.ndarray:
        """Wheel torques at a steady ``zeta``: the currents quasi-static (``di/dt = 0``)."""
        k = self._k
        phidot = self._h @ zeta
        voltage, _, _ = self._command_voltage(0.0, np.zeros(3), zeta, phidot, self.initial())
        current = np.clip(equations.quasi_static_current(voltage, phidot, k["resistance"],
                                                         k["back_emf_constant"],
                                                         k["gear_ratio"]),
                          -self._current_limit, self._current_limit)
        return np.clip(equations.gearbox_torque(current, phidot, k["torque_constant"],
                                                k["gear_ratio"], k["efficiency"]),
                       -self._torque_limit, self._torque_limit)


    def rate(self, t: float, eta: np.ndarray, zeta: np.ndarray, s: np.ndarray) -> np.ndarray:
        point = self._operating_point(t, eta, zeta, s)
        rates = [] if point["rate"] is None else [point["rate"]]
        if point["loop"] is not None:
            error, raw = point["loop"]
            clipped = np.abs(raw) > self._voltage_limit
            rates.append(np.where(clipped & (error * raw > 0), 0.0, error))  # anti-windup
        return np.concatenate(rates)

    def state_stiffness(self) -> np.ndarray:
        """``-R / L`` on the currents (1/s); the integrators have no linear part in ``s``."""
        stiff = np.zeros((self.size, self.size))
        if self._dynamic:
            n = len(self.layout)
            stiff[:n, :n] = np.diag(-self._k["resistance"] / self._k["inductance"])
        return stiff

    def body_damping(self) -> np.ndarray:
        """The quasi-static back-EMF as viscous friction at B, with a speed loop's
        proportional gain: ``H^T diag(eta N k_t (k_e N + kp) / R) H`` (none with inductance:
        then the current is a state)."""
        if self._dynamic:
            return np.zeros((3, 3))
        return back_emf_damping(self.layout, self.motors,
                                0.0 if self.loop is None else self.loop.kp)

    def signals(self, t: np.ndarray, eta: np.ndarray, zeta: np.ndarray, states: np.ndarray
                ) -> dict[str, np.ndarray]:
        """Voltages, currents, powers and (with a loop) set-points at rows of states, in one
        evaluation of the motor equations over all rows."""
        n, rows = len(self.layout), len(t)
        point = self._operating_point(np.asarray(t, dtype=float), np.reshape(eta, (rows, 3)),
                                      np.reshape(zeta, (rows, 3)),
                                      np.reshape(states, (rows, self.size)))
        powers = self._rows_powers(point)
        out = dict(zip(wheel_columns("voltage", n), point["voltage"].T, strict=True))
        out.update(zip(wheel_columns("current", n), point["current"].T, strict=True))
        out.update(zip(("power_electrical", "power_copper", "power_gearbox", "energy_magnetic"),
                       powers.T, strict=True))
        if self.loop is not None:
            out.update(zip(wheel_columns("e_phidot", n), (point["command"] - point["phidot"]).T,
                           strict=True))
            out.update(zip(wheel_columns("phidot_d", n), point["command"].T, strict=True))
        return out

    def torques_at(self, t: np.ndarray, eta: np.ndarray, zeta: np.ndarray, states: np.ndarray
                   ) -> np.ndarray:
        """Wheel torques (N m) at rows of states, shape (N, wheels), in one evaluation."""
        rows = len(t)
        return self._operating_point(np.asarray(t, dtype=float), np.reshape(eta, (rows, 3)),
                                     np.reshape(zeta, (rows, 3)),
                                     np.reshape(states, (rows, self.size)))["torques"]
