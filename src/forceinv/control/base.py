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

import importlib
import inspect
import math
from collections.abc import Callable

from forceinv.errors import OptionError
from forceinv.interfaces import Command, Controller, Observation
from forceinv.params import VehicleParams
from forceinv.vehicle.resistance import aero_drag_force

__all__ = ["CONTROLLER_MODULES", "Command", "Controller", "Observation", "SpeedPI",
           "accepted_options", "check_number", "controller_class", "make", "names",
           "register"]


def check_number(name: str, value, minimum: float = 0.0, strict: bool = False,
                 integer: bool = False) -> float | int:
    """Validate one numeric option.

    Parameters
    ----------
    name : str
        The option's name, quoted in the error message.
    value : object
        The value given; anything ``float()`` accepts.
    minimum : float, default 0.0
        The smallest value allowed; ``-math.inf`` means "any finite number".
    strict : bool, default False
        Require ``value > minimum`` instead of ``value >= minimum``.
    integer : bool, default False
        Require an integral value and return it as an ``int``.

    Returns
    -------
    float or int
        ``value`` as a float (an int with ``integer``).

    Raises
    ------
    OptionError
        When ``value`` is not a finite number within the bound (or not integral).
    """
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"invalid {name}={value!r}: must be a number") from None
    if not math.isfinite(number) or (number <= minimum if strict else number < minimum):
        relation = ">" if strict else ">="
        bound = "" if minimum == -math.inf else f" and {relation} {minimum}"
        raise OptionError(f"invalid {name}={value!r}: must be finite{bound}")
    if integer:
        if number != int(number):
            raise OptionError(f"invalid {name}={value!r}: must be an integer")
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
            raise OptionError(f"invalid speed gains kp={kp!r}, ki={ki!r}: must be >= 0")
        if not integral_limit > 0:
            raise OptionError(f"invalid integral_limit={integral_limit!r}: must be > 0 m/s^2")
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
        force = params.mass * accel + aero_drag_force(observation.v_x, params)
        return force, {"speed_ref": speed_ref, "speed_error": speed_ref - observation.v_x,
                       "accel_command": accel}



CONTROLLER_MODULES: dict[str, str] = {
    "arc_replanning": "forceinv.control.pure_pursuit",
    "blended_stanley": "forceinv.control.stanley",
    "body_accel_inverse": "forceinv.control.inverse_family",
    "curvature_feedback_inverse": "forceinv.control.inverse_family",
    "full_state_lm_inverse": "forceinv.control.inverse_family",
    "hybrid_ff_stanley": "forceinv.control.hybrid",
    "kapania_gerdes": "forceinv.control.kapania_gerdes",
    "kinematic_inverse": "forceinv.control.kinematic_inverse",
    "lookahead_inverse": "forceinv.control.inverse_family",
    "map": "forceinv.control.map_pursuit",
    "mpc": "forceinv.control.mpc",
    "mppi": "forceinv.control.mppi",
    "predictive_lookahead_inverse": "forceinv.control.inverse_family",
    "pure_pursuit": "forceinv.control.pure_pursuit",
    "stanley": "forceinv.control.stanley",
    "stanley_pi": "forceinv.control.stanley",
}
"""Controller name -> the module that defines (and registers) it; imported only when asked for."""

_REGISTRY: dict[str, type[Controller]] = {}


def register(name: str) -> Callable[[type[Controller]], type[Controller]]:
    """Class decorator adding a controller to the registry under ``name``.

    Parameters
    ----------
    name : str
        The registry name; it must be a key of :data:`CONTROLLER_MODULES`, so
        the lazy table and the decorators cannot drift apart.

    Raises
    ------
    RuntimeError
        When ``name`` is not in the table or is registered twice (a programming error).
    """
    if name not in CONTROLLER_MODULES:
        raise RuntimeError(f"controller {name!r} is not in forceinv.control.base."
                            "CONTROLLER_MODULES: add it there")

    def wrap(cls):
        if name in _REGISTRY and _REGISTRY[name] is not cls:
            raise RuntimeError(f"controller {name!r} registered twice")
        cls.name = name
        _REGISTRY[name] = cls
        return cls
    return wrap


def names() -> list[str]:
    """The controller names :func:`make` accepts, sorted (imports no controller module)."""
    return sorted(CONTROLLER_MODULES)


def controller_class(name: str) -> type[Controller]:
    """The controller class registered under ``name``, importing its module on first use.

    Parameters
    ----------
    name : str
        A registry name (see :func:`names`).

    Returns
    -------
    type
        The :class:`Controller` subclass.

    Raises
    ------
    OptionError
        When ``name`` is not a controller name.
    """
    module = CONTROLLER_MODULES.get(name)
    if module is None:
        raise OptionError(f"unknown controller {name!r}; choose one of {', '.join(names())}")
    if name not in _REGISTRY:
        importlib.import_module(module)
    if name not in _REGISTRY:
        raise RuntimeError(f"module {module} did not register controller {name!r}")
    return _REGISTRY[name]


def accepted_options(cls: type) -> tuple[list[str], bool]:
    """The keyword options ``cls(...)`` accepts, following ``**kw`` chains up the MRO.

    Returns the sorted names and whether any keyword is accepted (a chain of
    ``**kw`` that reaches no explicit signature).  A class's ``settings_groups``
    (constructor keyword -> default settings object) adds those keywords and
    the flat option of every field of their settings classes
    (:meth:`forceinv.control.settings.Settings.option_names`).
    """
    accepted: set[str] = set()
    # Controllers with settings objects take each settings field's flat option too.
    for key, default in (getattr(cls, "settings_groups", None) or {}).items():
        accepted.add(key)
        accepted.update(default.option_names())
    for klass in cls.__mro__:
        if "__init__" not in vars(klass):
            continue
        if klass is object:
            return sorted(accepted), False
        parameters = list(inspect.signature(klass.__init__).parameters.values())[1:]
        accepted.update(p.name for p in parameters
                        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))
        if not any(p.kind is p.VAR_KEYWORD for p in parameters):
            return sorted(accepted), False
    return sorted(accepted), True


def make(name: str, **options) -> Controller:
    """A new controller by registry name.

    Parameters
    ----------
    name : str
        A controller name (see :func:`names`).
    **options
        Keyword options passed to the controller's constructor.

    Returns
    -------
    Controller
        The new controller; call ``reset(path, params)`` before ``step``.

    Raises
    ------
    OptionError
        When ``name`` is unknown, an option is not one the constructor
        accepts, or an option's value is invalid.  A ``TypeError`` raised
        inside a constructor is a programming error and propagates as is.
    """
    cls = controller_class(name)
    accepted, any_keyword = accepted_options(cls)
    if not any_keyword:
        unknown = sorted(set(options) - set(accepted))
        if unknown:
            listing = ", ".join(accepted) or "none"
            raise OptionError(f"unknown option{'s' if len(unknown) > 1 else ''} "
                              f"{', '.join(unknown)} for controller {name!r}; "
                              f"accepted: {listing}")
    return cls(**options)
