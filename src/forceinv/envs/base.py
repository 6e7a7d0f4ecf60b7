"""The base class of the forceinv environments: options, spaces, starts, the shared info.

Observation (a ``Dict`` of float32 boxes; values are clipped to the bounds):

============== ======= ===================================================================
key            shape   content
============== ======= ===================================================================
``body``       (5,)    v_x, v_y [m/s] (heading frame), yaw rate [rad/s], road-wheel steer
                       [rad], roll [rad]
``imu_front``  (6,)    front IMU: specific force x, y, z [m/s^2] (+9.81 on z at rest) and
``imu_rear``   (6,)    angular rate x, y, z [rad/s], chassis axes; rear IMU likewise
``frenet``     (4,)    cross-track error [m] (positive left), heading error [rad],
                       path curvature [1/m] and reference speed [m/s] at the foot point
============== ======= ===================================================================

``frenet`` is there when the environment has a path.  Each environment
adds its own keys (:mod:`.race_car`: wheel speeds and the LiDAR).

Termination: the cross-track error beyond ``max_cross_track`` (2 m, thesis
sec. 8.1), a boundary contact (RaceCar), or a simulation that left the
finite numbers; ``info["stop_reason"]`` says which.  Truncation: the time
limit of the registered ``max_episode_steps`` (gymnasium's ``TimeLimit``,
applied by ``gymnasium.make``; pass ``max_episode_steps=`` to change it).
"""

from __future__ import annotations

import math

import gymnasium
import numpy as np
from gymnasium import spaces

from forceinv import params as parameters
from forceinv.envs import options as opt
from forceinv.errors import OptionError

__all__ = ["ForceinvEnv"]

GYRO_LIMIT = math.radians(2000.0)
ACCEL_LIMIT = 16.0 * parameters.GRAVITY


def box(low, high) -> spaces.Box:
    return spaces.Box(np.asarray(low, np.float32), np.asarray(high, np.float32), dtype=np.float32)


class ForceinvEnv(gymnasium.Env):
    """Shared machinery of :class:`~forceinv.envs.PathTrackingEnv` and
    :class:`~forceinv.envs.RaceCarEnv` (module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    env_id = "forceinv"
    OPTIONS: dict = {"preset": "f1tenth", "path": None, "speed": None, "dt": 0.004,
                     "reward": None, "max_cross_track": 2.0, "random_start": False}

    def __init__(self, render_mode: str | None = None, **options):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise OptionError(f"unknown render_mode={render_mode!r}; valid: "
                              f"{', '.join(self.metadata['render_modes'])} or None")
        self.render_mode = render_mode
        given = opt.check_options(options, self.OPTIONS, f"{self.env_id} option")
        self.options = {**self.OPTIONS, **given}
        o = self.options
        self.params = parameters.resolve(o["preset"])
        self.dt = opt.finite("dt", o["dt"], 1e-4, 1.0)
        self.weights = opt.RewardWeights.coerce(o["reward"])
        self._weights = self.weights.as_array()
        self.max_cross_track = opt.finite("max_cross_track", o["max_cross_track"], 0.0)
        self.random_start = bool(o["random_start"])
        self.action_space = opt.action_space()
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self.dt))}
        self.path = None
        self.time = 0.0
        self._trail: list = []
        self._renderer = None

    # ------------------------------------------------------------ spaces
    def _base_spaces(self) -> dict:
        p = self.params
        body = box([-200.0, -200.0, -50.0, -p.steer_max, -math.pi],
                   [200.0, 200.0, 50.0, p.steer_max, math.pi])
        imu = box([-ACCEL_LIMIT] * 3 + [-GYRO_LIMIT] * 3, [ACCEL_LIMIT] * 3 + [GYRO_LIMIT] * 3)
        result = {"body": body, "imu_front": imu, "imu_rear": box(imu.low, imu.high)}
        if self.path is not None:
            result["frenet"] = box([-100.0, -math.pi, -100.0, 0.0], [100.0, math.pi, 100.0, 200.0])
        return result

    def _bounds(self, keys) -> tuple[np.ndarray, np.ndarray]:
        """Concatenated float64 low/high of the observation boxes ``keys``."""
        low = np.concatenate([self.observation_space[k].low for k in keys]).astype(np.float64)
        high = np.concatenate([self.observation_space[k].high for k in keys]).astype(np.float64)
        return low, high

    # ------------------------------------------------------------ helpers
    def _path_setup(self) -> None:
        from forceinv.paths import FrenetProjector

        self._table, self._geometry = opt.path_arrays(self.path)
        self._projector = FrenetProjector(self.path)
        self._memory = np.zeros(4)

    def _start(self, options):
        """(pose, speed) of the new episode; the Frenet memory restarts there."""
        pose, speed = opt.reset_options(options)
        if self.path is None:
            return pose or (0.0, 0.0, 0.0), 0.0 if speed is None else speed
        pose, speed, projection = opt.start_on_path(self.path, self._projector, self.np_random,
                                                    self.random_start, pose, speed)
        self._memory[:] = (projection.index, projection.s, 0.0, 0.0)
        return pose, speed

    def _frenet_now(self, x: float, y: float, yaw: float) -> np.ndarray:
        """Frenet errors at the reset pose (no progress is counted)."""
        from forceinv.envs import kernels

        out = np.zeros(4)
        memory = self._memory.copy()
        kernels.frenet_update(self._table, self._geometry, memory, x, y, yaw, out, 0)
        return out

    @staticmethod
    def _stop_info(info: dict, reason: str) -> dict:
        info["stop_reason"] = reason
        return info

    def _record_trail(self, x: float, y: float) -> None:
        if self.render_mode is not None:
            self._trail.append((x, y))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
