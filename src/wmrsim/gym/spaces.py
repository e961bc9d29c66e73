"""The settings, spaces and info of wmrsim's environments (the single and the vector one)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from wmrsim.errors import ConfigError
from wmrsim.gym import kernel as task_kernel
from wmrsim.gym.fleet import DEFAULT_ROBOT, FleetConfig, actions_of
from wmrsim.physics.robot import Robot

#: The observation's entries, in order, with their units.
OBSERVATION = ("e_x (m)", "e_y (m)", "sin e_psi", "cos e_psi", "u (m/s)", "v (m/s)",
               "r (rad/s)", "u_t (m/s)", "v_t (m/s)", "r_t (rad/s)")
#: The observation space's bounds: errors (m), sine and cosine, the robot's velocity (at its
#: divergence limits) and the target's (a reference's values stay within 1e10).
OBSERVATION_BOUNDS = (1e11, 1e11, 1.0, 1.0, *task_kernel.STATE_LIMITS[3:], 1e10, 1e10, 1e10)
#: Keys of every step's info.
INFO_KEYS = ("reached", "diverged")
_SETTINGS = tuple(f.name for f in dataclasses.fields(FleetConfig))


def fleet_config(layout: Any, task: Any, robot: Robot | None, randomize: Mapping | None,
                 settings: Mapping[str, Any]) -> FleetConfig:
    """The :class:`FleetConfig` of an environment's keyword arguments; an unknown one is an
    error naming it and the ones there are."""
    for key in settings:
        if key not in _SETTINGS:
            raise ConfigError(key, settings[key], f"a setting among {', '.join(_SETTINGS)}")
    return FleetConfig(layout=layout, task=task, robot=DEFAULT_ROBOT if robot is None else robot,
                       randomize={} if randomize is None else randomize, **settings)


def action_space(n_actions: int) -> spaces.Box:
    """Each wheel torque (or wrench component) over its limit, in [-1, 1]."""
    return spaces.Box(-1.0, 1.0, (n_actions,), dtype=np.float32)


def observation_space() -> spaces.Box:
    """The 10 numbers of :data:`OBSERVATION`, float32, within :data:`OBSERVATION_BOUNDS`."""
    high = np.array(OBSERVATION_BOUNDS, dtype=np.float32)
    return spaces.Box(-high, high, dtype=np.float32)


def seed_of(seed: Any) -> int:
    """A reset's seed as a whole number >= 0, or an error naming ``seed``."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed < 2**64:
        raise ConfigError("seed", seed, "a whole number from 0 to 2^64 - 1, or None")
    return int(seed)


def single_action(action: Any, n_actions: int, free: bool) -> np.ndarray:
    """One environment's action (n_actions,), checked by :func:`actions_of`."""
    return actions_of(action, (n_actions,), f"{n_actions} numbers in [-1, 1], one per "
                      f"{'wrench component' if free else 'wheel'}")
