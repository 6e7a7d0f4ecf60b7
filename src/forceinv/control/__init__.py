"""Controllers: one contract, a lazy registry, geometric, inverse and published controllers.

``make(name, **options)`` builds one, ``names()`` lists them and
``controller_class(name)`` gives the class; a controller's module is imported
only when that controller is asked for (``make("stanley")`` does not import
CasADi).  See :mod:`forceinv.interfaces` for the contract.
"""

from __future__ import annotations

import importlib

from forceinv.control.base import (
    Command,
    Controller,
    Observation,
    SpeedPI,
    check_number,
    controller_class,
    make,
    names,
    register,
)

__all__ = ["Command", "Controller", "Observation", "SpeedPI", "check_number", "controller_class",
           "make", "names", "register"]

# Public classes defined in modules with heavy imports, loaded on first access.
_LAZY_ATTRIBUTES = {
    "MPC": "forceinv.control.mpc",
    "MPPI": "forceinv.control.mppi",
}


def __getattr__(name: str):
    module = _LAZY_ATTRIBUTES.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY_ATTRIBUTES))
