"""Plants: what the controller drives. ``reset(initial)``, ``step(command, dt)``.

:class:`ModelPlant` integrates any forceinv vehicle model with RK4;
:class:`MujocoPlant` (:mod:`forceinv.plants.mujoco`) is the MuJoCo race car,
loaded on first access so ``import forceinv.plants`` does not import
``mujoco``.  Both follow the :class:`~forceinv.interfaces.Plant` contract.
"""

from __future__ import annotations

import importlib

from forceinv.interfaces import Plant
from forceinv.plants.model_plant import PLANT_MODELS, ModelPlant

__all__ = ["PLANT_MODELS", "ModelPlant", "MujocoPlant", "Plant"]


def __getattr__(name: str):
    if name != "MujocoPlant":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = importlib.import_module("forceinv.plants.mujoco.plant").MujocoPlant
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | {"MujocoPlant"})
