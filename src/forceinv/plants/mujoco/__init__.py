"""The MuJoCo plant (thesis sec. 8.1): our own MJCF race car and a ModelPlant-compatible adapter.

    from forceinv.plants.mujoco import MujocoPlant
    plant = MujocoPlant(load_preset("thesis_sedan"), mu=1.0)
    observation = plant.reset(start)
    observation = plant.step(Command(steer=0.05, drive_force=500.0))

:mod:`.mjcf` builds the model text (``build_mjcf``; needs no MuJoCo);
:mod:`.plant` steps it.  ``MujocoPlant`` and ``TIRE_MODELS`` are loaded on
first access, so importing this package does not import ``mujoco``.
"""

from __future__ import annotations

import importlib

from forceinv.plants.mujoco.mjcf import (
    CORNERS,
    CarGeometry,
    FrictionPatch,
    ackermann_angles,
    bicycle_from_ackermann,
    build_mjcf,
    car_geometry,
    composite_inertia,
)

__all__ = ["CORNERS", "TIRE_MODELS", "CarGeometry", "FrictionPatch", "MujocoPlant",
           "ackermann_angles", "bicycle_from_ackermann", "build_mjcf", "car_geometry",
           "composite_inertia"]

_LAZY_ATTRIBUTES = {"MujocoPlant": "forceinv.plants.mujoco.plant",
                    "TIRE_MODELS": "forceinv.plants.mujoco.plant"}


def __getattr__(name: str):
    module = _LAZY_ATTRIBUTES.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY_ATTRIBUTES))
