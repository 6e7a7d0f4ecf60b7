"""The controller contract, the registry, and the pieces every controller shares.

A controller is reset on a path with the vehicle parameters, then stepped
with observations::

    controller = forceinv.control.make("stanley", k=1.0)
    controller.reset(path, params)
    command, info = controller.step(observation)

``command`` is a :class:`Command` (road-wheel steer command [rad], drive
force [N]); ``info`` is a dict of diagnostics (solver results for inverse
controllers).  :meth:`Controller.finalize` is the single exit every
controller's command passes through: it replaces non-finite values with a
safe command and clips to the vehicle limits (|steer| <= steer_max, drive
force within m * [accel_min, accel_max]), so no controller ever emits NaN or
an out-of-limit command.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Callable, ClassVar

from forceinv.params import VehicleParams
from forceinv.paths import Path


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
    """Road-wheel steer command [rad] and longitudinal drive force [N]."""

    steer: float
    drive_force: float


def check_number(name: str, value, minimum: float = 0.0, strict: bool = False, integer: bool = False):
    """``value`` as a float (an int with ``integer``), or one ValueError naming the option
    when it is not a finite number >= (> with ``strict``) ``minimum``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"invalid {name}={value!r}: must be a number") from None
    if not math.isfinite(number) or (number <= minimum if strict else number < minimum):
        relation = ">" if strict else ">="
        raise ValueError(f"invalid {name}={value!r}: must be finite and {relation} {minimum}")
    if integer:
        if number != int(number):
            raise ValueError(f"invalid {name}={value!r}: must be an integer")
        return int(number)
    return number


class Controller(ABC):
    """Base class: ``reset(path, params)`` then ``step(observation)``."""

    name: ClassVar[str] = "controller"
    uses_internal_model: ClassVar[bool] = False
    """True for controllers that take ``internal_model`` / ``internal_params`` options."""

    def reset(self, path: Path, params: VehicleParams) -> None:
        self.path = path
        self.params = params
        self._last_command = Command(0.0, 0.0)

    @abstractmethod
    def step(self, observation: Observation) -> tuple[Command, dict]:
        """Compute the command for this observation."""

    def check_step(self, observation: Observation, ready: bool) -> None:
        """The errors a ``step`` raises: called before ``reset`` (``ready`` False), or a
        non-finite observation."""
        if not ready:
            raise RuntimeError(f"controller {self.name!r}: call reset(path, params) before step()")
        if not observation.is_finite():
            raise ValueError(f"controller {self.name!r} got a non-finite observation: {observation}")

    # Shared helpers -------------------------------------------------------
    def finalize(self, steer: float, drive_force: float, info: dict) -> tuple[Command, dict]:
        """Clip to the vehicle limits and never emit a non-finite value."""
        p = self.params
        if not (math.isfinite(steer) and math.isfinite(drive_force)):
            info["nonfinite_replaced"] = True
            steer, drive_force = self._last_command.steer, 0.0
        steer_limited = min(max(steer, -p.steer_max), p.steer_max)
        force_min, force_max = p.mass * p.accel_min, p.mass * p.accel_max
        force_limited = min(max(drive_force, force_min), force_max)
        info["steer_saturated"] = steer_limited != steer
        info["force_saturated"] = force_limited != drive_force
        command = Command(steer_limited, force_limited)
        self._last_command = command
        return command, info

    def pi_drive_force(self, speed_loop: "SpeedPI", observation: Observation, speed_ref: float,
                       accel_ref: float = 0.0) -> tuple[float, dict]:
        """Drive force [N] of a PI speed loop on v_x with the profile's acceleration and the
        aero drag as feedforward, and its diagnostics."""
        accel = speed_loop.accel(observation.time, observation.v_x, speed_ref, self.params,
                                 feedforward_accel=accel_ref)
        force = self.params.mass * accel + self.resistance_estimate(observation.v_x)
        return force, {"speed_ref": speed_ref, "speed_error": speed_ref - observation.v_x,
                       "accel_command": accel}

    def resistance_estimate(self, v_x: float) -> float:
        """Aero drag the controller expects at v_x (feedforward for speed loops)."""
        p = self.params
        return 0.5 * p.air_density * p.drag_coefficient * p.frontal_area * v_x * abs(v_x)


class SpeedPI:
    """PI speed loop giving a drive force: F = m (k_p e + k_i int e) + drag feedforward.

    The integrator is clamped (anti-windup) so the acceleration it asks for
    stays inside the vehicle's acceleration range.
    """

    def __init__(self, kp: float = 1.0, ki: float = 0.2, integral_limit: float = math.inf):
        """``integral_limit`` [m/s^2]: the most acceleration the integrator may ask for
        (besides the acceleration range)."""
        if kp < 0 or ki < 0:
            raise ValueError(f"invalid speed gains kp={kp!r}, ki={ki!r}: must be >= 0")
        if not integral_limit > 0:
            raise ValueError(f"invalid integral_limit={integral_limit!r}: must be > 0 m/s^2")
        self.kp, self.ki, self.integral_limit = kp, ki, integral_limit
        self.integral = 0.0
        self._time: float | None = None

    def reset(self) -> None:
        self.integral = 0.0
        self._time = None

    def accel(self, time: float, speed: float, speed_ref: float, params: VehicleParams,
              feedforward_accel: float = 0.0, hold: bool = False) -> float:
        """Acceleration command; ``hold`` freezes the integrator for this step
        (conditional integration, e.g. while the tires are at their limit)."""
        dt = 0.0 if self._time is None else max(time - self._time, 0.0)
        self._time = time
        error = speed_ref - speed
        if self.ki > 0 and not hold:
            self.integral += error * dt
            bound = min(max(abs(params.accel_min), params.accel_max), self.integral_limit) / self.ki
            self.integral = min(max(self.integral, -bound), bound)
        accel = feedforward_accel + self.kp * error + self.ki * self.integral
        return min(max(accel, params.accel_min), params.accel_max)


_REGISTRY: dict[str, Callable[..., Controller]] = {}


def register(name: str):
    """Class decorator adding a controller to the registry under ``name``."""
    def wrap(cls):
        if name in _REGISTRY:
            raise ValueError(f"controller {name!r} registered twice")
        cls.name = name
        _REGISTRY[name] = cls
        return cls
    return wrap


def names() -> list[str]:
    """Registered controller names."""
    _load_all()
    return sorted(_REGISTRY)


def make(name: str, **options) -> Controller:
    """A new controller by registry name, with options passed to its constructor."""
    _load_all()
    if name not in _REGISTRY:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(sorted(_REGISTRY))}")
    try:
        return _REGISTRY[name](**options)
    except TypeError as exc:
        raise ValueError(f"bad option for controller {name!r}: {exc}") from None


def _load_all() -> None:
    """Import the controller modules so their @register decorators run."""
    import importlib
    import pkgutil

    import forceinv.control as package

    for module in pkgutil.iter_modules(package.__path__):
        if module.name not in ("base",):
            importlib.import_module(f"forceinv.control.{module.name}")
