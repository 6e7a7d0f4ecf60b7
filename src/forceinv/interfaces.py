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
import numbers
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Protocol, runtime_checkable

from forceinv.errors import CommandError, ContractError, ObservationError

if TYPE_CHECKING:  # annotations only: the contracts import no layer above them
    from forceinv.params import VehicleParams
    from forceinv.paths import Path

__all__ = ["Command", "Controller", "Observation", "Plant", "check_channel", "check_controller",
           "check_plant"]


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
    brakes through the drivetrain); ``brake``: service brake, a fraction 0..1
    of the car's ``brake_force_max`` (split front/rear by its ``brake_bias``);
    ``handbrake``: rear-axle handbrake, a fraction 0..1 of its
    ``handbrake_torque`` (:mod:`forceinv.vehicle.longitudinal`).  Both default
    to 0 ("not used"), so ``Command(steer, drive_force)`` keeps its meaning for
    every caller and plant.

    Raises
    ------
    CommandError
        When ``brake`` or ``handbrake`` is not a number in [0, 1] (NaN included).
    """

    steer: float
    drive_force: float
    brake: float = 0.0
    handbrake: float = 0.0

    def __post_init__(self) -> None:
        for name in ("brake", "handbrake"):
            check_channel(name, getattr(self, name))

    def is_finite(self) -> bool:
        return all(math.isfinite(getattr(self, name)) for name in self.__dataclass_fields__)


def check_channel(name: str, value) -> float:
    """``value`` of the brake or handbrake channel as a float in [0, 1].

    Parameters
    ----------
    name : str
        The channel (``"brake"`` or ``"handbrake"``), for the message.
    value : float
        Its value.

    Returns
    -------
    float
        ``value`` as a float.

    Raises
    ------
    CommandError
        When ``value`` is not a real number in [0, 1] (NaN and infinity included).
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise CommandError(f"command {name}={value!r} must be a number in [0, 1]")
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise CommandError(f"command {name}={value!r} must lie in [0, 1] (a fraction of the "
                           f"car's maximum {'brake force' if name == 'brake' else 'handbrake'})")
    return value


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
        """Apply ``command`` for ``dt`` seconds (the plant's ``dt`` when None): the new
        observation."""


class Controller(ABC):
    """Base class of every controller: ``reset(path, params)``, then ``step(observation)``.

    :meth:`step` is the contract, enforced here once: it refuses to run
    before :meth:`reset` (:class:`~forceinv.errors.ContractError`) or on a
    non-finite observation (:class:`~forceinv.errors.ObservationError`),
    calls the subclass's :meth:`_step` for the raw command and its
    diagnostics, and passes them through :meth:`finalize`, the single exit
    every command takes: non-finite values are replaced by a safe command
    and the command is clipped to the vehicle limits (|steer| <= steer_max,
    drive force within m * [accel_min, accel_max]; brake and handbrake pass
    through, a :class:`Command` holds them in [0, 1]), so no controller ever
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
        limited = Command(steer_limited, force_limited, getattr(command, "brake", 0.0),
                          getattr(command, "handbrake", 0.0))
        self._last_command = limited
        return limited, info


# ------------------------------------------------------------------ contract checks
# In the spirit of Gymnasium's ``check_env``: exercise an object through its
# contract and raise a ContractError naming the first rule it breaks.


def _require(condition: bool, who: str, rule: str) -> None:
    if not condition:
        raise ContractError(f"{who}: {rule}")


def _start_observation(path: Path, offset: float = 0.0, speed: float | None = None) -> Observation:
    """The car on the path start, ``offset`` metres to its left, at the reference speed."""
    point = path.at(0.0)
    heading = float(point.heading)
    v_x = max(float(point.v_ref), 1.0) if speed is None else speed
    return Observation(time=0.0, x=float(point.x) - offset * math.sin(heading),
                       y=float(point.y) + offset * math.cos(heading), yaw=heading, v_x=v_x)


def check_controller(controller: Controller, path: Path, params: VehicleParams,
                     steps: int = 5, dt: float = 0.004) -> None:
    """Exercise ``controller`` through the :class:`Controller` contract.

    On a controller that was not reset yet, ``step`` must raise
    :class:`~forceinv.errors.ContractError`; after ``reset(path, params)`` a
    non-finite observation must raise
    :class:`~forceinv.errors.ObservationError`, and every step from the path
    start (on the path, 0.5 m off it, at rest) must return a finite
    :class:`Command` within the vehicle limits and a ``dict`` of diagnostics.

    Parameters
    ----------
    controller : Controller
        The controller to check; it is reset (and stepped) by the check.
    path : Path
        A reference path to reset it on.
    params : VehicleParams
        The vehicle parameters it is reset with; they set the limits.
    steps : int, default 5
        Steps taken from each start.
    dt : float, default 0.004
        [s] Time between the observations of consecutive steps.

    Raises
    ------
    ContractError
        Naming the first rule the controller breaks.
    """
    who = f"controller {getattr(controller, 'name', type(controller).__name__)!r}"
    _require(isinstance(controller, Controller), who, "is not a forceinv.interfaces.Controller")
    start = _start_observation(path)
    if not controller._ready:
        try:
            controller.step(start)
        except ContractError:
            pass
        else:
            _require(False, who, "step() before reset() must raise ContractError")
    for offset, speed in ((0.0, None), (0.5, None), (0.0, 0.0)):
        controller.reset(path, params)
        observation = _start_observation(path, offset, speed)
        for _ in range(steps):
            result = controller.step(observation)
            _require(isinstance(result, tuple) and len(result) == 2, who,
                     f"step() must return (Command, info), got {result!r}")
            command, info = result
            _require(isinstance(command, Command), who, f"returned {command!r}, not a Command")
            _require(
                isinstance(info, dict), who, f"returned info {type(info).__name__}, not a dict"
            )
            _require(command.is_finite(), who, f"returned a non-finite command {command}")
            _require(abs(command.steer) <= params.steer_max, who,
                     f"steer {command.steer!r} exceeds steer_max {params.steer_max!r}")
            _require(params.mass * params.accel_min <= command.drive_force
                     <= params.mass * params.accel_max, who,
                     f"drive force {command.drive_force!r} outside m * [accel_min, accel_max]")
            observation = Observation(observation.time + dt, observation.x, observation.y,
                                      observation.yaw, observation.v_x)
    nan_observation = Observation(observation.time + dt, math.nan, observation.y,
                                  observation.yaw, observation.v_x)
    try:
        controller.step(nan_observation)
    except ObservationError:
        pass
    else:
        _require(False, who, "a non-finite observation must raise ObservationError")


def check_plant(plant: Plant, initial: Observation | None = None, steps: int = 5) -> None:
    """Exercise ``plant`` through the :class:`Plant` contract.

    ``reset`` must return a finite :class:`Observation` at the initial time;
    ``step(command)`` and ``step(command, dt)`` must return finite
    observations and advance the time by the plant's ``dt`` and by ``dt``; a
    non-finite command and a non-finite initial observation must be refused
    with a ``ValueError`` (the forceinv plants raise
    :class:`~forceinv.errors.CommandError` / ``ObservationError``).

    Parameters
    ----------
    plant : Plant
        The plant to check; it is reset and stepped by the check.
    initial : Observation or None, default None
        Where to start; None starts at the origin at 5 m/s.
    steps : int, default 5
        Steps taken with the plant's ``dt`` (and as many with twice it).

    Raises
    ------
    ContractError
        Naming the first rule the plant breaks.
    """
    who = f"plant {type(plant).__name__}"
    _require(isinstance(plant, Plant), who, "lacks dt, params, reset() or step()")
    _require(isinstance(plant.dt, (int, float)) and math.isfinite(plant.dt) and plant.dt > 0, who,
             f"dt={plant.dt!r} must be a positive number of seconds")
    initial = Observation(0.0, 0.0, 0.0, 0.0, v_x=5.0) if initial is None else initial
    observation = plant.reset(initial)
    _require(isinstance(observation, Observation), who, "reset() must return an Observation")
    _require(observation.is_finite(), who, f"reset() returned a non-finite {observation}")
    _require(math.isclose(observation.time, initial.time, abs_tol=1e-9), who,
             f"reset() returned time {observation.time!r}, not {initial.time!r}")
    command = Command(0.01, 0.1 * plant.params.mass)
    for dt in [None] * steps + [2.0 * plant.dt] * steps:
        expected = observation.time + (plant.dt if dt is None else dt)
        observation = plant.step(command) if dt is None else plant.step(command, dt)
        _require(isinstance(observation, Observation), who, "step() must return an Observation")
        _require(observation.is_finite(), who, f"step() returned a non-finite {observation}")
        _require(math.isclose(observation.time, expected, rel_tol=1e-9, abs_tol=1e-9), who,
                 f"step() advanced time to {observation.time!r}, expected {expected!r}")
    for what, call in (("a non-finite command", lambda: plant.step(Command(math.nan, 0.0))),
                       ("a non-finite initial observation",
                        lambda: plant.reset(Observation(0.0, math.nan, 0.0, 0.0, 1.0)))):
        try:
            call()
        except ValueError:
            continue
        _require(False, who, f"{what} must raise a ValueError")
