"""The MuJoCo plant (thesis sec. 8.1): our own MJCF race car and a ModelPlant-compatible adapter.

    from forceinv.plants.mujoco import MujocoPlant
    plant = MujocoPlant(load_preset("thesis_sedan"), mu=1.0)
    observation = plant.reset(start)
    observation = plant.step(Command(steer=0.05, drive_force=500.0))

:mod:`.mjcf` builds the model text (``build_mjcf``; needs no MuJoCo);
:mod:`.plant` steps it.  :mod:`.sensors` (IMUs, magnetometer, wheel speeds),
:mod:`.lidar`, :mod:`.camera` and :mod:`.apriltags` are the car's sensors,
:mod:`.arena` its walls and tag boards:

    plant = MujocoPlant(params, sensors=SensorConfig(seed=1), arena=("room", 10, 6))
    plant.step(command); readings = plant.sensors.pop()  # .imu, .lidar, ... with ground truth
  ``MujocoPlant`` and ``TIRE_MODELS`` are loaded on
first access, so importing this package does not import ``mujoco``.
"""

from __future__ import annotations

import importlib

from forceinv.plants.mujoco.apriltags import TagBoard
from forceinv.plants.mujoco.arena import Arena, as_arena
from forceinv.plants.mujoco.camera import CameraConfig, CameraFrame, RenderingUnavailable
from forceinv.plants.mujoco.lidar import LidarConfig, LidarScan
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
from forceinv.plants.mujoco.sensors import (
    ChannelNoise,
    GroundTruth,
    ImuConfig,
    ImuReading,
    MagnetometerConfig,
    SensorConfig,
    SensorReadings,
    WheelSpeedConfig,
)

__all__ = ["CORNERS", "TIRE_MODELS", "Arena", "CameraConfig", "CameraFrame", "CarGeometry",
           "ChannelNoise", "FrictionPatch", "GroundTruth", "ImuConfig", "ImuReading",
           "LidarConfig", "LidarScan", "MagnetometerConfig", "MujocoPlant",
           "RenderingUnavailable", "SensorConfig", "SensorReadings", "TagBoard",
           "WheelSpeedConfig", "ackermann_angles", "as_arena", "bicycle_from_ackermann",
           "build_mjcf", "car_geometry", "composite_inertia"]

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
