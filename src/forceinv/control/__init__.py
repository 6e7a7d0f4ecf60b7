"""Controllers: one contract, a lazy registry, geometric, inverse and published controllers.

``make(name, **options)`` builds one, ``names()`` lists them and
``controller_class(name)`` gives the class; a controller's module is imported
only when that controller is asked for (``make("stanley")`` does not import
CasADi).  The settings classes (:class:`Settings` and one subclass per group of
options, e.g. :class:`MpcSettings`, :class:`InverseSettings`) are exported here
and loaded on first access too.  See :mod:`forceinv.interfaces` for the contract.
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

# Public classes loaded on first access, so that ``import forceinv.control`` stays light
# (CasADi comes in with MPC only; the settings modules import no CasADi).
_LAZY_ATTRIBUTES = {
    "MPC": "forceinv.control.mpc",
    "MPPI": "forceinv.control.mppi",
    "Weights": "forceinv.control.mpc_settings",
    "MpcSettings": "forceinv.control.mpc_settings",
    "MppiSettings": "forceinv.control.mpc_settings",
    "RecedingHorizonSettings": "forceinv.control.mpc_settings",
    "Settings": "forceinv.control.settings",
    "InverseSettings": "forceinv.control.inverse_settings",
    "SpeedLoopSettings": "forceinv.control.inverse_settings",
    "CurvatureFeedbackSettings": "forceinv.control.inverse_settings",
    "LookaheadSettings": "forceinv.control.inverse_settings",
    "PredictionSettings": "forceinv.control.inverse_settings",
    "FullStateSettings": "forceinv.control.inverse_settings",
    "SpeedPISettings": "forceinv.control.model_based",
    "MAPSettings": "forceinv.control.map_pursuit",
    "KapaniaGerdesSettings": "forceinv.control.kapania_gerdes",
}

__all__ = ["Command", "Controller", "Observation", "SpeedPI", "check_number", "controller_class",
           "make", "names", "register", *_LAZY_ATTRIBUTES]


def __getattr__(name: str):
    module = _LAZY_ATTRIBUTES.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY_ATTRIBUTES))
