"""The native vector environment: N robots stepped in one compiled call."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from wmrsim.errors import ConfigError, Text
from wmrsim.gym.fleet import Fleet
from wmrsim.gym.spaces import INFO_KEYS, action_space, fleet_config, observation_space, seed_of
from wmrsim.physics.robot import Robot
from wmrsim.validation import ndim


class WheeledRobotVectorEnv(VectorEnv):
    """``num_envs`` robots under one task (the single environment's settings,
    :class:`~wmrsim.gym.env.WheeledRobotEnv`), each with its own randomised parameters
    and episodes, stepped together by the batch kernels.

    ``gymnasium.make_vec("wmrsim/WheeledRobot-v0", num_envs=N,
    vectorization_mode="vector_entry_point", ...)`` builds it. Sub-environment ``i`` reset
    with ``seed=s`` lives the episodes of the single environment reset with ``seed=s + i``
    (as ``SyncVectorEnv`` seeds its copies).

    Parameters
    ----------
    num_envs : int
        Environments, 1 to :data:`~wmrsim.gym.fleet.MAX_ROBOTS`.
    autoreset_mode : AutoresetMode or str
        ``NextStep`` (default, as Gymnasium's vector environments: the step after an
        episode's end returns the reset observation, reward 0, and ignores that
        environment's action), ``SameStep`` (the reset observation at once, the final one
        in ``info["final_obs"]`` with ``info["final_info"]``) or ``Disabled`` (reset
        ended environments yourself, ``reset(options={"reset_mask": mask})``).
    layout, task, robot, randomize, **settings
        As for the single environment.
    render_mode : None
        The vector environment does not render (any other value is refused, naming the
        single environment's ``render_mode="rgb_array"``).
    """

    def __init__(self, num_envs: int = 1, *, autoreset_mode: AutoresetMode | str
                 = AutoresetMode.NEXT_STEP, layout: Any = "differential", task: Any = "reach",
                 robot: Robot | None = None, randomize: Mapping[str, Any] | None = None,
                 render_mode: str | None = None, **settings: Any) -> None:
        if render_mode is not None:
            raise ConfigError("render_mode", render_mode, "None: the vector environment "
                              "does not draw its robots (make single environments with "
                              "gymnasium.make(..., render_mode='rgb_array') to draw them)")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ConfigError("autoreset_mode", autoreset_mode, "one of "
                              f"{', '.join(m.value for m in AutoresetMode)}") from None
        self.config = fleet_config(layout, task, robot, randomize, settings)
        self.fleet = Fleet(self.config, num_envs)
        self.num_envs = self.fleet.n
        self.autoreset_mode = mode
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.single_action_space = action_space(self.fleet.n_actions)
        self.single_observation_space = observation_space()
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._ended = np.zeros(self.num_envs, dtype=bool)
        self._seeded = False

    def _seeds(self, seed: int | Sequence[int] | None) -> np.ndarray | None:
        if seed is None:
            return None
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            base = seed_of(seed)
            if base + self.num_envs > 2**64:
                raise ConfigError("seed", seed, f"at most 2^64 - {self.num_envs} (environment "
                                  "i is seeded seed + i)")
            return base + np.arange(self.num_envs, dtype=np.uint64)
        if isinstance(seed, str | bytes | Mapping) or ndim(seed) != 1 \
                or len(seed) != self.num_envs:
            raise ConfigError("seed", seed, f"None, one whole number, or {self.num_envs} of "
                              "them (one per environment)")
        return np.array([seed_of(value) for value in seed], dtype=np.uint64)

    def reset(self, *, seed: int | Sequence[int] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every environment, or those of ``options["reset_mask"]`` (bool, (num_envs,))."""
        seeds = self._seeds(seed)
        if options is not None and not isinstance(options, dict):
            raise ConfigError("options", options, "a dict of reset options, or None")
        mask = None if options is None else options.get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ConfigError("options.reset_mask", Text(f"an array of shape {mask.shape} "
                                                             f"({mask.dtype})"),
                                  f"a bool array of shape ({self.num_envs},)")
        super().reset(seed=None if seeds is None else int(seeds[0]))
        index = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        if seeds is not None:
            self.fleet.seed(seeds[index], index)  # their episodes count from the first again
        elif not self._seeded:
            base = int(self.np_random.integers(2**63))
            self.fleet.seed(base + np.arange(self.num_envs, dtype=np.uint64))
        self._seeded = True
        self.fleet.reset(index)
        self._ended[index] = False
        return self.fleet.obs.copy(), self._info()

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        fleet = self.fleet
        if not self._seeded:
            raise ConfigError("step", Text("a step before the first reset"),
                              "envs.reset() first: it draws the robots and their goals")
        ended = np.flatnonzero(self._ended)
        if ended.size and ndim(actions) == 2 and np.shape(actions)[0] == self.num_envs:
            actions = np.array(actions)  # an ended environment's action is ignored: zero
            if actions.dtype.kind in "fiu":
                actions[ended] = 0
        fleet.step(actions)  # an ended environment moves on too: its reset overwrites it
        info = self._info()
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and ended.size:
            fleet.reset(ended)
            info = self._info()
        elif self.autoreset_mode == AutoresetMode.SAME_STEP:
            now = np.flatnonzero(fleet.terminated | fleet.truncated)
            if now.size:  # the step's outcome kept, the reset observation returned
                mask = np.zeros(self.num_envs, dtype=bool)
                mask[now] = True
                final_obs, final_info = fleet.obs.copy(), info
                reward, terminated, truncated = (fleet.reward.copy(), fleet.terminated.copy(),
                                                 fleet.truncated.copy())
                fleet.reset(now)
                fleet.reward[:], fleet.terminated[:], fleet.truncated[:] = (reward, terminated,
                                                                            truncated)
                info = self._info()
                info["final_obs"], info["_final_obs"] = final_obs, mask
                info["final_info"], info["_final_info"] = final_info, mask.copy()
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._ended = fleet.terminated | fleet.truncated
        return (fleet.obs.copy(), fleet.reward.copy(), fleet.terminated.copy(),
                fleet.truncated.copy(), info)

    def _info(self) -> dict[str, Any]:
        fleet = self.fleet
        info: dict[str, Any] = {}
        every = np.ones(self.num_envs, dtype=bool)
        for key in INFO_KEYS:
            info[key], info[f"_{key}"] = getattr(fleet, key).copy(), every
        info["time"] = fleet.steps * self.config.control_period
        info["_time"] = every
        return info
