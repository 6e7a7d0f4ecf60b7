"""Gymnasium environments of the forceinv car (issue 14, sec. 3) and a controller adapter.

``import forceinv.envs`` registers two environments with gymnasium:

* ``forceinv/RaceCar-v0`` (:class:`RaceCarEnv`): the MuJoCo car with its
  sensors (IMUs, wheel speeds, LiDAR, optional camera and AprilTags), an
  arena, friction patches and the four-channel action;
* ``forceinv/PathTracking-v0`` (:class:`PathTrackingEnv`): the model plant on
  a path, one compiled call per step, for reinforcement learning.

::

    import gymnasium
    import forceinv.envs

    env = gymnasium.make("forceinv/RaceCar-v0", preset="f1tenth", arena=("room", 8, 6))
    obs, info = env.reset(seed=1, options={"pose": (0.0, 0.0, 0.0), "speed": 1.0})
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

``gymnasium.make("forceinv.envs:forceinv/PathTracking-v0")`` imports the
package itself (gymnasium 1.x has no plugin entry points).  Any forceinv
controller drives either environment through :class:`ControllerPolicy`.
Action, observation, reward and termination: :mod:`.options` and :mod:`.base`.

Needs the optional ``gymnasium`` package: ``pip install 'forceinv[envs]'``.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as error:  # pragma: no cover - exercised without the extra installed
    raise ImportError("forceinv.envs needs the optional gymnasium package: install it with "
                      "pip install 'forceinv[envs]'") from error

from forceinv.envs.options import CHANNELS, RewardWeights
from forceinv.envs.path_tracking import PathTrackingEnv
from forceinv.envs.policy import ControllerPolicy
from forceinv.envs.race_car import RaceCarEnv

__all__ = ["CHANNELS", "ENV_IDS", "ControllerPolicy", "PathTrackingEnv", "RaceCarEnv",
           "RewardWeights", "register"]

ENV_IDS = ("forceinv/RaceCar-v0", "forceinv/PathTracking-v0")
MAX_EPISODE_STEPS = {"forceinv/RaceCar-v0": 5000, "forceinv/PathTracking-v0": 5000}
"""Registered time limits (gymnasium ``TimeLimit``): 20 s at the default 4 ms step."""


def register() -> None:
    """Register both environments with gymnasium (done on import; repeating is harmless)."""
    entry = {"forceinv/RaceCar-v0": "forceinv.envs.race_car:RaceCarEnv",
             "forceinv/PathTracking-v0": "forceinv.envs.path_tracking:PathTrackingEnv"}
    for env_id, entry_point in entry.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point,
                               max_episode_steps=MAX_EPISODE_STEPS[env_id])


register()
