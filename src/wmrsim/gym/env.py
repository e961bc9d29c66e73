"""``wmrsim/WheeledRobot-v0``: one wheeled robot learning to reach a pose or track a path."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

from wmrsim.errors import ConfigError, Text
from wmrsim.gym.fleet import FREE, Fleet
from wmrsim.gym.spaces import (
    action_space,
    fleet_config,
    observation_space,
    seed_of,
    single_action,
)
from wmrsim.physics.robot import Robot


class WheeledRobotEnv(gymnasium.Env):
    """One robot under a :class:`~wmrsim.gym.fleet.Fleet` of one: the same compiled code
    as the vector environment (:class:`~wmrsim.gym.vector.WheeledRobotVectorEnv`).

    Parameters
    ----------
    layout : str or WheelLayout
        ``"differential"`` (default), ``"skid-steer-4"``, ``"omni-3"``, ``"mecanum-4"``,
        ``"free"`` or a layout with torque limits.
    task : {"reach", "track"}
        Drive to a goal pose (default) or follow a reference.
    robot : Robot, optional
        The nominal body (default :data:`~wmrsim.gym.fleet.DEFAULT_ROBOT`).
    randomize : mapping, optional
        Per-episode ranges, e.g. ``{"mass": [8, 12], "com_x": [-0.05, 0.05]}``
        (:data:`~wmrsim.gym.fleet.RANDOMIZE`).
    **settings
        The other fields of :class:`~wmrsim.gym.fleet.FleetConfig`: ``control_period``
        (0.01 s), ``substeps`` (10), ``time_limit`` (10 s), ``goal_distance``,
        ``tolerance``, ``reference``, reward weights, ...

    Notes
    -----
    Action: ``Box(-1, 1, (n,))``, each wheel's torque over its limit (the free body:
    ``F_x, F_y, M_z`` over :data:`~wmrsim.gym.fleet.FREE_LIMITS`), clipped to [-1, 1]
    and held for one control period. Observation: ``Box((10,))`` float32,
    :data:`~wmrsim.gym.spaces.OBSERVATION`. Reward and ends: :mod:`wmrsim.gym.kernel`.
    Info: ``reached``, ``diverged`` (bool) and ``time`` (s into the episode).
    """

    metadata = {"render_modes": []}

    def __init__(self, layout: Any = "differential", task: Any = "reach",
                 robot: Robot | None = None, randomize: Mapping[str, Any] | None = None,
                 **settings: Any) -> None:
        self.config = fleet_config(layout, task, robot, randomize, settings)
        self.fleet = Fleet(self.config, 1)
        self.action_space = action_space(self.fleet.n_actions)
        self.observation_space = observation_space()
        self._seeded = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        seed = None if seed is None else seed_of(seed)
        if options is not None and not isinstance(options, dict):
            raise ConfigError("options", options, "a dict of reset options, or None")
        super().reset(seed=seed)
        if seed is not None:
            self.fleet.seed([seed])
        elif not self._seeded:  # Gymnasium seeds np_random from entropy
            self.fleet.seed([int(self.np_random.integers(2**63))])
        self._seeded = True
        self.fleet.reset()
        return self.fleet.obs[0].copy(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        fleet = self.fleet
        if not self._seeded:
            raise ConfigError("step", Text("a step before the first reset"),
                              "env.reset() first: it draws the robot and its goal")
        fleet.step(single_action(action, fleet.n_actions, fleet.kind == FREE)[None])
        return (fleet.obs[0].copy(), float(fleet.reward[0]), bool(fleet.terminated[0]),
                bool(fleet.truncated[0]), self._info())

    def _info(self) -> dict[str, Any]:
        fleet = self.fleet
        return {"reached": bool(fleet.reached[0]), "diverged": bool(fleet.diverged[0]),
                "time": float(fleet.steps[0] * self.config.control_period)}
