"""``forceinv/PathTracking-v0``: the model plant on a reference path, fast, for RL.

The car is :class:`~forceinv.plants.ModelPlant`'s model (the enhanced
bicycle by default) integrated with RK4; a whole step (action check, RK4,
ideal IMUs, Frenet update, reward) is one compiled call
(:func:`forceinv.envs.kernels.model_stepper`) on the model plant's state and
packed parameter vector, so it steps as the plant does without the
plant's per-step Python.  Observation, reward, termination: :mod:`.base`
and :mod:`.options`; the IMUs are ideal (no noise), computed from the
model's accelerations at the mount points of the MuJoCo car's IMUs.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from forceinv.envs import kernels
from forceinv.envs import options as opt
from forceinv.envs.base import ForceinvEnv
from forceinv.interfaces import Observation
from forceinv.plants import ModelPlant

__all__ = ["PathTrackingEnv"]

_STEPPERS: dict = {}
_OBS_KEYS = ("body", "imu_front", "imu_rear", "frenet")


def _stepper(model):
    if model not in _STEPPERS:
        _STEPPERS[model] = kernels.model_stepper(model.derivatives_packed,
                                                 model.derivatives4_packed)
    return _STEPPERS[model]


class PathTrackingEnv(ForceinvEnv):
    """The model plant following a path (``gymnasium.make("forceinv/PathTracking-v0")``).

    Parameters
    ----------
    render_mode : {"rgb_array", None}, default None
        ``"rgb_array"``: :meth:`render` returns a bird's-eye frame (matplotlib).
    preset : str or VehicleParams, default "f1tenth"
        The car (a preset name, a TOML file or parameters).
    path : Path, str or None, default None
        The reference: a :class:`~forceinv.paths.Path`, a generator name
        (``"circle"``, ...), a circuit name or a track file; None: a 3 m x 2 m
        ellipse at 2 m/s.
    speed : float or None, default None
        [m/s] Reference speed put on the path; None keeps the path's.
    dt : float, default 0.004
        [s] Env step (the plant's control interval).
    reward : RewardWeights, mapping or None, default None
        Reward weights (:class:`~forceinv.envs.options.RewardWeights`).
    max_cross_track : float, default 2.0
        [m] Terminate beyond this cross-track error.
    random_start : bool, default False
        Start each episode at a uniformly drawn arc length (from the env's seed).
    model : {"enhanced", "dynamic"}, default "enhanced"
        The model plant's model.
    config : ModelConfig or None, default None
        Layers of the enhanced model (None: all on).
    substeps : int, default 1
        RK4 steps per env step.

    Raises
    ------
    OptionError
        For an unknown option (the message lists the valid ones) or a bad value.
    ParameterError, PathError
        For an unknown preset or path.
    """

    env_id = "forceinv/PathTracking-v0"
    OPTIONS = {**ForceinvEnv.OPTIONS, "model": "enhanced", "config": None, "substeps": 1}

    def __init__(self, render_mode: str | None = None, **options):
        super().__init__(render_mode, **options)
        o = self.options
        self.plant = ModelPlant(self.params, model=o["model"], config=o["config"], dt=self.dt,
                                substeps=o["substeps"])
        self.path = opt.resolve_path(o["path"], o["speed"])
        self._path_setup()
        self.observation_space = spaces.Dict(self._base_spaces())
        self._low, self._high = self._bounds(_OBS_KEYS)
        model, p = self.plant.model, self.params
        state_names = model.STATE
        tau = p.steer_lag
        lag_blend = 1.0 - math.exp(-(self.dt / self.plant.substeps) / tau) if tau > 0 else 1.0
        config = np.zeros(kernels.N_CONFIG)
        config[kernels.C_STEER_MAX] = p.steer_max
        config[kernels.C_FORCE_MAX] = p.mass * p.accel_max
        config[kernels.C_DT] = self.dt
        config[kernels.C_SUBSTEPS] = self.plant.substeps
        config[kernels.C_LAG_BLEND] = lag_blend
        config[kernels.C_LAG_IN_MODEL] = 1.0 if self.plant._lag_in_model else 0.0
        config[kernels.C_GRAVITY] = 9.81
        config[kernels.C_IMU_FRONT] = 0.75 * p.cg_to_front
        config[kernels.C_IMU_REAR] = -0.75 * p.cg_to_rear
        for slot, name in ((kernels.C_ROLL, "roll"), (kernels.C_ROLL_RATE, "roll_rate"),
                           (kernels.C_STEER, "steer")):
            config[slot] = state_names.index(name) if name in state_names else -1
        config[kernels.C_CTE_LIMIT] = self.max_cross_track
        self._config = config
        self._step = _stepper(model)
        self._out = np.zeros(kernels.N_OUT)
        self._friction = np.full(4, p.mu)

    # ------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: ``options={"pose": (x, y, yaw), "speed": v}`` places the car
        (default: the path start, at the path's heading and reference speed).

        Raises
        ------
        OptionError
            For an unknown or invalid reset option.
        """
        super().reset(seed=seed)
        (x, y, yaw), speed = self._start(options)
        self.plant.reset(Observation(time=0.0, x=x, y=y, yaw=yaw, v_x=speed))
        self.time = 0.0
        self._state = self.plant.state
        self._trail = []
        self._record_trail(x, y)
        out = self._out
        out[:] = 0.0
        s = self._state
        out[0:5] = (s[3], s[4], s[5], 0.0, 0.0)
        rates = self.plant.model.derivatives_packed(s, np.zeros(2), self.plant._p)
        for at, mount in ((kernels.O_IMU_FRONT, kernels.C_IMU_FRONT),
                          (kernels.O_IMU_REAR, kernels.C_IMU_REAR)):
            kernels.imu(rates, s, self._config, self._config[mount], out, at)
        out[kernels.O_FRENET:kernels.O_FRENET + 4] = self._frenet_now(x, y, yaw)
        return self._observation(), self._info(x, y, yaw)

    def step(self, action):
        """Apply the normalised action for ``dt``: (obs, reward, terminated, truncated, info).

        Raises
        ------
        CommandError
            When ``action`` is not 4 numbers inside the action space (the
            message names the channel); the state is then unchanged.
        """
        values = opt.action_array(action)
        status = self._step(self._state, values, self.plant._p, self._config, self._table,
                            self._geometry, self._memory, self._weights, self._out)
        if status >= 0:
            raise opt.channel_error(values, status)
        out = self._out
        if status == kernels.DIVERGED:
            s = self._state
            info = self._stop_info(self._info(s[0], s[1], s[2]), "diverged")
            return self._observation(), -self.weights.termination, True, False, info
        self.time += self.dt
        self.plant.time = self.time
        s = self._state
        reward = out[kernels.O_REWARD]
        info = self._info(s[0], s[1], s[2])
        terminated = status == kernels.OFF_PATH
        if terminated:
            reward -= self.weights.termination
            self._stop_info(info, "cross_track_error")
        self._record_trail(s[0], s[1])
        return self._observation(), float(reward), terminated, False, info

    def render(self):
        """A bird's-eye frame (height x width x 3 uint8) with ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            return None
        from forceinv.envs.render import BirdsEye

        if self._renderer is None:
            self._renderer = BirdsEye(self.path, self.params)
        s = self._state
        return self._renderer.frame(self._trail, (s[0], s[1], s[2]), self.time)

    # ------------------------------------------------------------ internals
    def _observation(self) -> dict:
        values = np.clip(self._out[:21], self._low, self._high).astype(np.float32)
        return {"body": values[0:5], "imu_front": values[5:11], "imu_rear": values[11:17],
                "frenet": values[17:21]}

    def _info(self, x, y, yaw) -> dict:
        out = self._out
        s = self._state
        return {"time": self.time, "pose_true": (float(x), float(y), float(yaw)),
                "progress": float(self._memory[2]),
                "cross_track_error": float(out[kernels.O_FRENET]),
                "heading_error": float(out[kernels.O_FRENET + 1]),
                "speed": math.hypot(s[3], s[4]),
                "wheel_friction": self._friction.copy(),
                "reward_terms": {"progress": float(out[kernels.O_PROGRESS_TERM]),
                                 "tracking": float(out[kernels.O_TRACKING_TERM]),
                                 "effort": float(out[kernels.O_EFFORT_TERM])}}

