"""The controller registry and the pieces every controller shares.

The contract itself (:class:`Observation`, :class:`Command`,
:class:`Controller`) lives in :mod:`forceinv.interfaces` and is re-exported
here.  A controller is reset on a path with the vehicle parameters, then
stepped with observations::

    controller = forceinv.control.make("stanley", k=1.0)
    controller.reset(path, params)
    command, info = controller.step(observation)

``command`` is a :class:`Command` (road-wheel steer command [rad], drive
force [N]); ``info`` is a dict of diagnostics (solver results for inverse
controllers).
"""

from __future__ import annotations

import math
from typing import Callable

from forceinv.interfaces import Command, Controller, Observation
from forceinv.params import VehicleParams

__all__ = ["Command", "Controller", "Observation", "SpeedPI", "check_number", "make", "names",
           "register"]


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

    def drive_force(self, observation: Observation, speed_ref: float, params: VehicleParams,
                    accel_ref: float = 0.0) -> tuple[float, dict]:
        """Drive force [N] on v_x towards ``speed_ref`` with the profile's acceleration
        ``accel_ref`` and the aero drag as feedforward, and its diagnostics."""
        accel = self.accel(observation.time, observation.v_x, speed_ref, params,
                           feedforward_accel=accel_ref)
        force = params.mass * accel + aero_drag(params, observation.v_x)
        return force, {"speed_ref": speed_ref, "speed_error": speed_ref - observation.v_x,
                       "accel_command": accel}


def aero_drag(params: VehicleParams, v_x: float) -> float:
    """Aero drag [N] a controller expects at v_x (feedforward for speed loops)."""
    return 0.5 * params.air_density * params.drag_coefficient * params.frontal_area * v_x * abs(v_x)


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
