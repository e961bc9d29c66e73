"""Stable-Baselines3's ``VecEnv`` interface over the native vector environment.

SB3 steps its own vector type (``VecEnv``: ``reset() -> obs``, ``step() -> obs,
rewards, dones, infos`` with one dict per environment) and does not take a
Gymnasium ``VectorEnv``. :class:`StableBaselinesVecEnv` is that interface over
:class:`~wmrsim.gym.vector.WheeledRobotVectorEnv` in ``SameStep`` autoreset mode:
an environment whose episode ends is reset in the same step, its last
observation in ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` true when the time limit ended it (what SB3's
own ``DummyVecEnv`` does)::

    from stable_baselines3 import PPO
    from wmrsim.gym.sb3 import StableBaselinesVecEnv

    venv = StableBaselinesVecEnv(num_envs=64, layout="differential", task="reach")
    PPO("MlpPolicy", venv).learn(100_000)

Needs Stable-Baselines3 (``pip install -e ".[rl]" (from a clone)``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from wmrsim.errors import ConfigError
from wmrsim.gym.spaces import INFO_KEYS
from wmrsim.gym.vector import WheeledRobotVectorEnv


class StableBaselinesVecEnv(VecEnv):
    """A :class:`~wmrsim.gym.vector.WheeledRobotVectorEnv` as an SB3 ``VecEnv``.

    Parameters
    ----------
    env : WheeledRobotVectorEnv, optional
        In ``SameStep`` autoreset mode; default one built from ``**settings``.
    **settings
        ``num_envs`` and the environment's settings, when ``env`` is not given.
    """

    def __init__(self, env: WheeledRobotVectorEnv | None = None, **settings: Any) -> None:
        if "autoreset_mode" in settings:
            raise ConfigError("autoreset_mode", settings["autoreset_mode"], "nothing: SB3 "
                              "resets an ended environment in the same step (SameStep)")
        if env is None:
            env = WheeledRobotVectorEnv(autoreset_mode=AutoresetMode.SAME_STEP, **settings)
        elif settings:
            raise ConfigError(next(iter(settings)), sorted(settings),
                              "no settings beside env (they are the env's own)")
        if not isinstance(env, WheeledRobotVectorEnv):
            raise ConfigError("env", type(env).__name__, "a wmrsim.gym.WheeledRobotVectorEnv")
        if env.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ConfigError("env.autoreset_mode", env.autoreset_mode.value,
                              "SameStep (SB3 resets an ended environment in the same step)")
        self.env = env
        self.render_mode = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        if any(self._options):
            raise ConfigError("options", self._options, "no reset options: every environment "
                              "resets whole (set_options has nothing to give it)")
        seeds = self._seeds
        given = [seed is not None for seed in seeds]
        if all(given):
            obs, info = self.env.reset(seed=list(seeds))
        elif any(given):
            raise ConfigError("seed", seeds, "a seed for every environment or for none")
        else:
            obs, info = self.env.reset()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise ConfigError("step_wait", "called first", "step_async(actions) before it")
        obs, reward, terminated, truncated, info = self.env.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        source = info.get("final_info", info)  # an ended environment's: its last step's
        columns = {key: source[key].tolist() for key in (*INFO_KEYS, "time")}
        timeouts = (truncated & ~terminated).tolist()
        infos = [{"TimeLimit.truncated": timeouts[i],
                  **{key: values[i] for key, values in columns.items()}}
                 for i in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = info["final_obs"][i]
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.env.close()

    def _indices(self, indices: Any) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The (shared) attribute of the environments ``indices``."""
        value = getattr(self, attr_name) if attr_name == "render_mode" \
            else getattr(self.env, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an attribute of the vector environment (shared by every sub-environment)."""
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        """Call a method of the vector environment once; its result for each of ``indices``."""
        result = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No sub-environment is wrapped: there are none, only the fleet."""
        return [False for _ in self._indices(indices)]

