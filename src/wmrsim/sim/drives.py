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

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError
from wmrsim.physics.robot import Robot
from wmrsim.physics.skid_steer import (
    SkidFriction,
    contact_forces,
    contact_velocities,
    wheel_loads,
    wheel_wrench,
)
from wmrsim.physics.wheels import WheelLayout, as_layout, wheel_columns
from wmrsim.sim.inputs import Wrench
from wmrsim.validation import call_user, finite_vector, user_vector

#: Wheel torques as a function of time and state: ``(t, eta, zeta) -> (n,)`` in N m.
TorqueLaw = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def torque_law(layout: WheelLayout, torques: ArrayLike | Callable[..., ArrayLike]) -> TorqueLaw:
    """Wheel torques as a checked law ``(t, eta, zeta) -> (n,)`` clipped to each wheel's limit.

    ``torques`` is a constant (one per wheel, N m) or a callable (a schedule or
    a control law); a result of the wrong length is an error naming
    ``wheel_torques``.
    """
    layout = as_layout(layout)
    n, limits = len(layout), layout.torque_limits
    if callable(torques):
        source = torques
    else:
        constant = finite_vector("wheel_torques", torques, n, "wheel torques, N m")

        def source(t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
            return constant

    expected = f"a callable torques(t, eta, zeta) returning {n} finite torques, one per wheel (N m)"

    def law(t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        raw = call_user("wheel_torques", source, t, eta, zeta, expected=expected)
        return np.clip(user_vector("wheel_torques", raw, n, t, expected), -limits, limits)

    law.breakpoints = tuple(getattr(source, "breakpoints", ()))  # type: ignore[attr-defined]
    return law


def wheel_signals(layout: WheelLayout, law: TorqueLaw, t: np.ndarray, eta: np.ndarray,
                  zeta: np.ndarray) -> dict[str, np.ndarray]:
    """Spin rates ``phidot_i`` (rad/s) and torques ``tau_w_i`` (N m) at stored states."""
    spins = layout.spin_rates(zeta)
    torques = np.array([law(ti, e, z) for ti, e, z in zip(t, eta, zeta, strict=True)])
    torques = torques.reshape(len(t), len(layout))
    out = dict(zip(wheel_columns("phidot", len(layout)), spins.T, strict=True))
    out.update(zip(wheel_columns("tau_w", len(layout)), torques.T, strict=True))
    return out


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

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        return self._h_t @ self.wheel_torques(t, eta, zeta)

    def signals(self, t: np.ndarray, eta: np.ndarray, zeta: np.ndarray) -> dict[str, np.ndarray]:
        """Wheel spin rates and torques at the stored states (:func:`wheel_signals`)."""
        return wheel_signals(self.layout, self.wheel_torques, t, eta, zeta)


class SkidSteerDrive(Wrench):
    """The wheels' contact forces as the input ``tau(t, eta, zeta)`` of the 3-DOF model.

    ``torques`` are ``[tau_FL, tau_FR, tau_RR, tau_RL]`` (N m), constant or a
    callable ``(t, eta, zeta)``, clipped to the wheels' limits; ``friction``
    the tyre model (default :class:`~wmrsim.physics.skid_steer.SkidFriction`).
    """

    def __init__(self, robot: Robot, layout: WheelLayout, torques: ArrayLike | Callable,
                 friction: SkidFriction | None = None) -> None:
        self.loads = wheel_loads(robot, layout)  # checks the layout and the centre of mass
        self.layout = layout
        self.friction = friction or SkidFriction()
        self.wheel_torques = torque_law(layout, torques)
        self.breakpoints = self.wheel_torques.breakpoints

    def _forces(self, t: float, eta: np.ndarray, zeta: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        torques = self.wheel_torques(t, eta, zeta)
        longitudinal, lateral = contact_forces(self.layout, self.loads, self.friction, zeta,
                                               torques)
        return torques, longitudinal, lateral

    def __call__(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        _, longitudinal, lateral = self._forces(t, eta, zeta)
        return wheel_wrench(self.layout, longitudinal, lateral)

    def powers(self, t: float, eta: np.ndarray, zeta: np.ndarray) -> tuple[float, float]:
        """Traction power and tyre friction power (W) at one state."""
        v_long, v_lat = contact_velocities(self.layout, zeta)
        torques, longitudinal, lateral = self._forces(t, eta, zeta)
        traction = torques / self.layout.radii
        return (float(traction @ v_long),
                float((longitudinal - traction) @ v_long + lateral @ v_lat))

    def signals(self, t: np.ndarray, eta: np.ndarray, zeta: np.ndarray) -> dict[str, np.ndarray]:
        """Spin rates and torques of the wheels, and each wheel's lateral force ``F_lat_i`` (N)."""
        out = wheel_signals(self.layout, self.wheel_torques, t, eta, zeta)
        lateral = np.array([self._forces(ti, e, z)[2] for ti, e, z in
                            zip(t, eta, zeta, strict=True)]).reshape(len(t), len(self.layout))
        out.update(zip(wheel_columns("F_lat", len(self.layout)), lateral.T, strict=True))
        return out
