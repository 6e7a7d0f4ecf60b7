"""The contracts every layer shares: what a controller sees, what it sends, plants, controllers.

This module sits below :mod:`forceinv.control`, :mod:`forceinv.plants`,
:mod:`forceinv.planning` and :mod:`forceinv.sim` and imports nothing above
them, so each of those layers can depend on it without depending on the
others::

    observation = plant.reset(initial)            # Plant
    controller.reset(path, params)                # Controller
    command, info = controller.step(observation)  # -> Command, diagnostics
    observation = plant.step(command, dt)

Frames and units: ISO 8855 (x forward, y left, z up, yaw and steer positive
counter-clockwise), SI units, radians.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Protocol, runtime_checkable

from forceinv.errors import ContractError, ObservationError

if TYPE_CHECKING:  # annotations only: the contracts import no layer above them
    from forceinv.params import VehicleParams
    from forceinv.paths import Path

__all__ = ["Command", "Controller", "Observation", "Plant"]


@dataclass(frozen=True)
class Observation:
    """What a controller sees at one instant (ISO axes, SI units).

    Pose of the centre of gravity in the world frame, body-frame velocities,
    the measured road-wheel steer angle and the roll angle.
    """

    time: float
    x: float
    y: float
    yaw: float
    v_x: float
    v_y: float = 0.0
    yaw_rate: float = 0.0
    steer: float = 0.0
    roll: float = 0.0

    @property
    def speed(self) -> float:
        return math.hypot(self.v_x, self.v_y)

    @property
    def slip_angle(self) -> float:
        """Body slip angle beta = atan2(v_y, v_x) (eq. 53)."""
        return math.atan2(self.v_y, self.v_x) if self.speed > 1e-6 else 0.0

    def is_finite(self) -> bool:
        return all(math.isfinite(getattr(self, name)) for name in self.__dataclass_fields__)


@dataclass(frozen=True)
class Command:
    """What a controller sends to the car.

    ``steer``: road-wheel steer command [rad] (positive = left turn);
    ``drive_force``: longitudinal drive force at the wheels [N] (negative
    brakes through the drivetrain).  Further actuation channels (brake,
    handbrake) are added as keyword fields with a default that means "not
    used", so ``Command(steer, drive_force)`` keeps its meaning for every
    caller and plant.
    """

    steer: float
    drive_force: float

    def is_finite(self) -> bool:
        return all(math.isfinite(getattr(self, name)) for name in self.__dataclass_fields__)


@runtime_checkable
class Plant(Protocol):
    """A simulated (or real) car: ``reset(initial)``, then ``step(command, dt)``.

    ``dt`` is the plant's own step [s] (used when ``step`` gets none);
    ``params`` the vehicle parameters it simulates.
    """

    dt: float
    params: VehicleParams

    def reset(self, initial: Observation) -> Observation:
        """Place the car at ``initial`` (pose, velocities, steer) and return what it observes."""

    def step(self, command: Command, dt: float | None = None) -> Observation:
        """Apply ``command`` for ``dt`` seconds (the plant's ``dt`` when None); the new observation."""


class Controller(ABC):
    """Base class of every controller: ``reset(path, params)``, then ``step(observation)``.

    :meth:`step` is the contract, enforced here once: it refuses to run
    before :meth:`reset` (:class:`~forceinv.errors.ContractError`) or on a
    non-finite observation (:class:`~forceinv.errors.ObservationError`),
    calls the subclass's :meth:`_step` for the raw command and its
    diagnostics, and passes them through :meth:`finalize`, the single exit
    every command takes: non-finite values are replaced by a safe command
    and the command is clipped to the vehicle limits (|steer| <= steer_max,
    drive force within m * [accel_min, accel_max]), so no controller ever
    emits NaN or an out-of-limit command.
    """

    name: ClassVar[str] = "controller"
    uses_internal_model: ClassVar[bool] = False
    """True for controllers that take ``internal_model`` / ``internal_params`` options."""

    _ready: bool = False

    def reset(self, path: Path, params: VehicleParams) -> None:
        """Start on ``path`` with the car's parameters ``params``; subclasses extend it."""
        self.path = path
        self.params = params
        self._last_command = Command(0.0, 0.0)
        self._ready = True

    def step(self, observation: Observation) -> tuple[Command, dict]:
        """The command for this observation and a dict of diagnostics."""
        if not self._ready:
            raise ContractError(f"controller {self.name!r}: call reset(path, params) before step()")
        if not observation.is_finite():
            raise ObservationError(f"controller {self.name!r} got a non-finite observation: "
                                   f"{observation}")
        command, info = self._step(observation)
        return self.finalize(command, info)

    @abstractmethod
    def _step(self, observation: Observation) -> tuple[Command, dict]:
        """The subclass's raw command (before limits) and diagnostics for a checked observation."""

    def finalize(self, command: Command, info: dict) -> tuple[Command, dict]:
        """Clip ``command`` to the vehicle limits and never emit a non-finite value."""
        p = self.params
        steer, drive_force = command.steer, command.drive_force
        if not (math.isfinite(steer) and math.isfinite(drive_force)):
            info["nonfinite_replaced"] = True
            steer, drive_force = self._last_command.steer, 0.0
        steer_limited = min(max(steer, -p.steer_max), p.steer_max)
        force_min, force_max = p.mass * p.accel_min, p.mass * p.accel_max
        force_limited = min(max(drive_force, force_min), force_max)
        info["steer_saturated"] = steer_limited != steer
        info["force_saturated"] = force_limited != drive_force
        limited = Command(steer_limited, force_limited)
        self._last_command = limited
        return limited, info
