"""Gymnasium environments of wheeled robots: ``import wmrsim.gym`` registers them.

``gymnasium.make("wmrsim/WheeledRobot-v0")`` is one robot (a differential drive
learning to reach a pose, by default); ``gymnasium.make_vec("wmrsim/WheeledRobot-v0",
num_envs=N, vectorization_mode="vector_entry_point")`` is N of them stepped in one
compiled call. Without the import, ``gymnasium.make("wmrsim.gym:wmrsim/WheeledRobot-v0")``
imports this module first. Settings, spaces, rewards: docs/learning.md.

Needs Gymnasium (``pip install -e ".[gym]" from a clone``).
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError:  # pragma: no cover - the dev extra installs it
    raise ImportError("wmrsim.gym needs Gymnasium: pip install -e '.[gym]' from a clone (or "
                      "gymnasium>=1.0)") from None

from wmrsim.gym.env import WheeledRobotEnv
from wmrsim.gym.vector import WheeledRobotVectorEnv

#: The environment's id.
ENV_ID = "wmrsim/WheeledRobot-v0"


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium (again, harmlessly, if it is there)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="wmrsim.gym.env:WheeledRobotEnv",
                           vector_entry_point="wmrsim.gym.vector:WheeledRobotVectorEnv")


register()

__all__ = ["ENV_ID", "WheeledRobotEnv", "WheeledRobotVectorEnv", "register"]
