"""``wmrsim/WheeledRobot-v0``: one wheeled robot learning to reach a pose or track a path."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

from wmrsim.errors import ConfigError, Text
from wmrsim.gym.fleet import FREE, Fleet
from wmrsim.gym.render import FRAME_PIXELS, FrameDrawer
from wmrsim.gym.spaces import (
    action_space,
    fleet_config,
    observation_space,
    seed_of,
    single_action,
)
from wmrsim.physics.robot import Robot

#: The most trail points a rendered episode keeps (one per step).
MAX_TRAIL = 100_000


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
    render_mode : {None, "rgb_array"}
        ``"rgb_array"``: :meth:`render` returns a frame of the robot (uint8, 400 x 400 x 3).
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

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, layout: Any = "differential", task: Any = "reach",
                 robot: Robot | None = None, randomize: Mapping[str, Any] | None = None,
                 render_mode: str | None = None, **settings: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError("render_mode", render_mode, "None, or 'rgb_array' (env.render() "
                              "then returns a frame of the robot, its trail and its task as "
                              f"an RGB array, {FRAME_PIXELS} x {FRAME_PIXELS} x 3 uint8)")
        self.config = fleet_config(layout, task, robot, randomize, settings)
        self.fleet = Fleet(self.config, 1)
        self.action_space = action_space(self.fleet.n_actions)
        self.observation_space = observation_space()
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.config.control_period}
        self._seeded = False
        self._trail: list[np.ndarray] = []
        self._drawer: FrameDrawer | None = None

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
        self._trail = [self._pose()[:2]] if self.render_mode else []
        return self.fleet.obs[0].copy(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        fleet = self.fleet
        if not self._seeded:
            raise ConfigError("step", Text("a step before the first reset"),
                              "env.reset() first: it draws the robot and its goal")
        fleet.step(single_action(action, fleet.n_actions, fleet.kind == FREE)[None])
        if self.render_mode and len(self._trail) < MAX_TRAIL:
            self._trail.append(self._pose()[:2])
        return (fleet.obs[0].copy(), float(fleet.reward[0]), bool(fleet.terminated[0]),
                bool(fleet.truncated[0]), self._info())

    def _pose(self) -> np.ndarray:
        """The robot's pose (x, y, psi; m, m, rad) now."""
        return self.fleet.state[:3, 0].copy()

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``, a frame (``FRAME_PIXELS`` square, RGB uint8) of the
        robot as the animation draws it, its trail since the reset and its goal pose (reach)
        or reference path (track); without a render mode, None with Gymnasium's warning."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render mode draws nothing: make the "
                                  "environment with render_mode='rgb_array'")
            return None
        if not self._seeded:
            raise ConfigError("render", Text("a frame before the first reset"),
                              "env.reset() first: it places the robot and its goal")
        fleet = self.fleet
        if self._drawer is None:
            wheels = None if fleet.layout is None else fleet.layout.geometry()
            self._drawer = FrameDrawer(self.config.robot.footprint, self.config.robot.com,
                                       wheels)
        path = None
        if self.config.task == "track":
            start = int(fleet.offset[0])
            path = fleet.table[start:start + self.config.max_steps + 1:max(
                1, self.config.max_steps // 2000), :2]
        goal = fleet.goal[0, :3] if self.config.task == "reach" else None
        return self._drawer.draw(self._pose(), np.array(self._trail), goal, path,
                                 self._info()["time"])

    def _info(self) -> dict[str, Any]:
        fleet = self.fleet
        return {"reached": bool(fleet.reached[0]), "diverged": bool(fleet.diverged[0]),
                "time": float(fleet.steps[0] * self.config.control_period)}
