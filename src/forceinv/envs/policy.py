"""Any forceinv controller as a gymnasium policy: :class:`ControllerPolicy`.

The adapter turns what the environment returns into the controller's
:class:`~forceinv.interfaces.Observation` and the controller's
:class:`~forceinv.interfaces.Command` into the normalised action
(:mod:`forceinv.envs.options`):

* observation: the pose from ``info["pose_true"]`` (the ground truth: the
  controllers assume a localised car), the body velocities, yaw rate, steer
  and roll from ``obs["body"]``, the time from ``info["time"]``;
* action: ``steer / steer_max``; a positive drive force as throttle
  ``F / (m accel_max)``; a negative one (the controllers brake through the
  drivetrain) as brake ``-F / brake_force_max``, added to the command's own
  brake; the handbrake as it is.  Every channel is clipped to its range.

The controller is reset on the environment's path and car at the first call
of an episode (``info["time"]`` back at its start) or by :meth:`reset`.
"""

from __future__ import annotations

import numpy as np

from forceinv.errors import OptionError
from forceinv.interfaces import Command, Controller, Observation

__all__ = ["ControllerPolicy"]


class ControllerPolicy:
    """Drive a forceinv environment with a forceinv controller.

    Parameters
    ----------
    controller : Controller or str
        A controller, or a registry name for :func:`forceinv.control.make`.
    env : gymnasium.Env
        The environment (wrapped or not) whose path and car the controller is reset on.
    **options
        Controller options when ``controller`` is a name.

    Raises
    ------
    OptionError
        When the environment has no path to track, or ``options`` come with a
        controller object.
    """

    def __init__(self, controller, env, **options):
        if isinstance(controller, str):
            from forceinv import control

            controller = control.make(controller, **options)
        elif options:
            raise OptionError("controller options go with a controller name, not an object")
        if not isinstance(controller, Controller):
            raise OptionError(f"controller {controller!r} is not a forceinv Controller")
        self.controller = controller
        self.env = env.unwrapped
        if getattr(self.env, "path", None) is None:
            raise OptionError("ControllerPolicy needs an environment with a path to track")
        self._last_time = None
        self.last_info: dict = {}

    def reset(self) -> None:
        """Reset the controller on the environment's path and car parameters."""
        self.controller.reset(self.env.path, self.env.params)
        self._last_time = None

    def observation(self, obs: dict, info: dict) -> Observation:
        """The controller's observation for the environment's ``obs`` and ``info``."""
        x, y, yaw = info["pose_true"]
        v_x, v_y, yaw_rate, steer, roll = (float(v) for v in obs["body"])
        return Observation(time=float(info["time"]), x=x, y=y, yaw=yaw, v_x=v_x, v_y=v_y,
                           yaw_rate=yaw_rate, steer=steer, roll=roll)

    def action(self, command: Command) -> np.ndarray:
        """``command`` as the environment's normalised action (module docstring)."""
        p = self.env.params
        steer = command.steer / p.steer_max
        force = command.drive_force
        throttle = max(force, 0.0) / (p.mass * p.accel_max)
        brake = command.brake + max(-force, 0.0) / p.brake_force_limit
        values = np.array([steer, throttle, brake, command.handbrake])
        return np.clip(values, [-1.0, 0.0, 0.0, 0.0], 1.0).astype(np.float32)

    def __call__(self, obs: dict, info: dict) -> np.ndarray:
        """The action for this step; the controller's diagnostics go to :attr:`last_info`."""
        time = float(info["time"])
        if self._last_time is None or time < self._last_time:
            self.controller.reset(self.env.path, self.env.params)
        self._last_time = time
        command, self.last_info = self.controller.step(self.observation(obs, info))
        return self.action(command)
