"""The skeleton of the model-based published controllers (``map``, ``kapania_gerdes``).

Both follow the path with a steer law built on the internal model
(:mod:`forceinv.internal_model`) and hold the reference speed with the same
PI speed loop; :class:`ModelBasedController` holds what they share: the
internal-model options, a CG path tracker, the speed loop and the settings
conversion.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass
from typing import ClassVar

from forceinv.control.base import Command, Controller, Observation, SpeedPI
from forceinv.control.settings import Settings, number, settings_from_options
from forceinv.control.tracking import PathTracker, TrackingState
from forceinv.internal_model import CONTROLLER_OPTIONS, InternalModelChoice
from forceinv.params import VehicleParams

__all__ = ["ModelBasedController", "SpeedPISettings", "point_ahead"]


@dataclass(frozen=True)
class SpeedPISettings(Settings):
    """The PI speed loop on v_x of the model-based published controllers."""

    speed_kp: float = number(1.0)
    """Proportional gain [1/s] on the speed error."""
    speed_ki: float = number(0.2)
    """Integral gain [1/s^2] on the speed error."""


def point_ahead(path, s: float) -> tuple[float, float]:
    """World (x, y) of the path at arc length ``s``; an open path is continued along its end
    tangents."""
    if path.closed:
        point = path.at(s)
        return float(point.x), float(point.y)
    clipped = min(max(s, 0.0), path.length)
    point = path.at(clipped)
    beyond = s - clipped
    return (float(point.x) + beyond * math.cos(point.heading),
            float(point.y) + beyond * math.sin(point.heading))


class ModelBasedController(Controller):
    """Skeleton of the model-based published controllers (``map``, ``kapania_gerdes``).

    :meth:`step` projects the centre of gravity on the path, asks the
    subclass for the steer (:meth:`steer_command`), adds the drive force of
    the PI speed loop on v_x towards the reference speed at the CG's
    projection (with the profile's along-path acceleration as feedforward)
    plus the aero-drag feedforward, and returns through
    :meth:`~forceinv.control.base.Controller.finalize`.

    Parameters
    ----------
    speed : SpeedPISettings, optional
        The speed loop's gains.
    internal_model : str or InternalModel
        The internal model's name (default ``"enhanced"``) or a resolved one.
    internal_params : VehicleParams, str or pathlib.Path, optional
        What the model believes about the car (default: the parameters given
        to ``reset``, i.e. the model knows the plant; pass others to study
        mismatch).
    internal_config : ModelConfig, optional
        The enhanced model's layers and tire law.
    **options
        The subclass's settings groups and flat options (any field of them).

    Raises
    ------
    OptionError
        An unknown option or internal model, or an invalid value.
    ParameterError
        Internal parameters that do not resolve.
    """

    point = "cg"
    uses_internal_model = True
    settings_groups: ClassVar[dict[str, Settings]] = {"speed": SpeedPISettings()}
    """Constructor keyword -> default settings object, for every settings group."""

    def __init__(self, *, internal_model="enhanced", internal_params=None, internal_config=None,
                 **options):
        self.internal_choice = InternalModelChoice.from_options(internal_model, internal_params,
                                                                internal_config)
        self.internal_model_name = self.internal_choice.name
        for key, settings in settings_from_options(self.settings_groups, options, self.name,
                                                   CONTROLLER_OPTIONS).items():
            setattr(self, key, settings)
        self.speed_loop = SpeedPI(self.speed.speed_kp, self.speed.speed_ki)

    def reset(self, path, params: VehicleParams) -> None:
        super().reset(path, params)
        self.internal = self.internal_choice.resolve(params)
        self.tracker = PathTracker(path, params, self.point)
        self.speed_loop.reset()
        self.reset_internal()

    def reset_internal(self) -> None:
        """Hook: build what the controller needs from ``self.internal`` and ``self.path``."""

    def _step(self, observation: Observation):
        state = self.tracker.update(observation)
        steer, info = self.steer_command(observation, state)
        drive_force, speed_info = self.speed_loop.drive_force(observation, state.v_ref, self.params,
                                                              state.accel_ref)
        info.update(speed_info, cte=state.cross_track_error, heading_error=state.heading_error,
                    internal_model=self.internal.name)
        return Command(steer, drive_force), info

    @abstractmethod
    def steer_command(self, observation: Observation, state: TrackingState) -> tuple[float, dict]:
        """Road-wheel steer [rad] and diagnostics for the tracked CG state."""
