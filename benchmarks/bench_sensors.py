"""Sensor overhead of the MuJoCo plant per plant step (never asserted in tests).

Usage::

    python benchmarks/bench_sensors.py [--steps 2000] [--rounds 5] [--preset f1tenth]
                                       [--arena room|monza] [--beams 360]

Each configuration drives the car with a speed loop, on a gentle circle in
the room (steer 0.05 rad) or down Monza's main straight, for ``--steps``
plant steps of 4 ms and reads the sensors after every step
(``plant.sensors.pop()``), as a gym environment would.  The configurations
are interleaved over ``--rounds`` rounds and the fastest round of each is
kept (CPU time of this thread, so other processes on the machine matter
less).  Reported: microseconds per plant step, the overhead over the bare
plant, and the plant steps per second that leaves.
No rendering.
"""

from __future__ import annotations

import argparse
import math
import time

from forceinv.control.base import Command, Observation
from forceinv.params import load_preset
from forceinv.plants.mujoco import (
    ImuConfig,
    LidarConfig,
    MagnetometerConfig,
    MujocoPlant,
    SensorConfig,
    WheelSpeedConfig,
)


def _configs(beams: int) -> dict:
    lidar = LidarConfig(beams=beams, range_noise=0.01, dropout=0.01)
    return {
        "bare plant": (None, False),
        "arena only": (None, True),
        "IMUs (2 x 104 Hz)": (SensorConfig(imu=ImuConfig(), wheel_speeds=None, lidar=None),
                              True),
        "wheel speeds (100 Hz)": (SensorConfig(imu=None, lidar=None,
                                               wheel_speeds=WheelSpeedConfig()), True),
        f"LiDAR ({beams} beams, 10 Hz)": (SensorConfig(imu=None, wheel_speeds=None,
                                                       lidar=lidar), True),
        "all (IMUs, magnetometer, wheels, LiDAR)": (SensorConfig(
            lidar=lidar, magnetometer=MagnetometerConfig()), True),
    }


def _run(plant, steps: int, speed: float, start, steer: float) -> float:
    p = plant.params
    x, y, yaw = start
    observation = plant.reset(Observation(time=0.0, x=x, y=y, yaw=yaw, v_x=speed))
    sensors = plant.sensors
    started = time.thread_time_ns()
    for _ in range(steps):
        force = p.mass * 2.0 * (speed - observation.v_x)
        observation = plant.step(Command(steer, force))
        if sensors is not None:
            sensors.pop()
    return (time.thread_time_ns() - started) / 1e3 / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--preset", default="f1tenth")
    parser.add_argument("--arena", default="room", choices=("room", "monza"))
    parser.add_argument("--beams", type=int, default=360)
    args = parser.parse_args()

    params = load_preset(args.preset)
    if args.arena == "room":
        size = 40.0 * params.cg_height  # a few car lengths
        arena, speed, start = ("room", 2.0 * size, size), 0.5 * math.sqrt(size), (0.0, 0.0, 0.0)
        steer = 0.05
    else:
        from forceinv.paths import load_circuit

        path = load_circuit("Monza")
        arena, speed, start = "Monza", 10.0, (path.x[0], path.y[0], path.heading[0])
        steer = 0.0  # down the main straight, clear of the walls
    plants = {}
    for name, (sensors, with_arena) in _configs(args.beams).items():
        plants[name] = MujocoPlant(params, sensors=sensors, arena=arena if with_arena else None)
    best = dict.fromkeys(plants, math.inf)
    for _ in range(args.rounds):
        for name, plant in plants.items():
            best[name] = min(best[name], _run(plant, args.steps, speed, start, steer))
    bare = best["bare plant"]
    walls = len(plants["arena only"].arena.walls)
    print(f"{args.preset}, arena {args.arena} ({walls} walls), {args.steps} steps x "
          f"{args.rounds} rounds "
          "(fastest round, CPU time of this thread)")
    print(f"{'configuration':42s} {'us/step':>9s} {'overhead':>9s} {'steps/s':>9s}")
    for name, value in best.items():
        print(f"{name:42s} {value:9.1f} {value - bare:9.1f} {1e6 / value:9.0f}")


if __name__ == "__main__":
    main()
