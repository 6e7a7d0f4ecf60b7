"""Measure the brake and handbrake channels on both plants (issue 14, section 1).

Usage::

    python benchmarks/brake_channels.py

For each preset (thesis_sedan from 10 m/s, f1tenth from 5 m/s): the distance a steady
``brake = 0.5`` needs to stop the car on MuJoCo and on the model plant, and the
deceleration of a full handbrake pull on a straight (between 0.12 s and 0.52 s after the
pull) against mu g times the rear axle's share of the load, both the share under braking
a / (L + mu h) and the static one a / L, with the largest rear rim speed relative to the
car's speed (0 = locked).  MuJoCo runs at its own friction (``MujocoPlant.mu``), the model
at the preset's.
"""

from __future__ import annotations

from forceinv.interfaces import Command, Observation
from forceinv.params import GRAVITY, load_preset
from forceinv.plants import ModelPlant
from forceinv.plants.mujoco import MujocoPlant

CASES = (("thesis_sedan", 10.0), ("f1tenth", 5.0))


def stopping_distance(plant, speed: float, brake: float = 0.5) -> float:
    """Distance [m] the plant travels from ``speed`` until it is below 0.01 m/s."""
    observation = plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=speed))
    while observation.v_x > 0.01 and observation.time < 10.0:
        observation = plant.step(Command(0.0, 0.0, brake=brake))
    return observation.x


def handbrake_pull(plant, speed: float) -> tuple[float, float]:
    """(deceleration [m/s^2], largest rear rim speed / car speed) of a full handbrake pull."""
    observation = plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=speed))
    speeds, rim = [], []
    for _ in range(150):
        observation = plant.step(Command(0.0, 0.0, handbrake=1.0))
        speeds.append(observation.v_x)
        if isinstance(plant, MujocoPlant):
            spin = plant.wheel_spin_rates()[2:].max() * plant.rolling_radius[2]
            rim.append(spin / observation.v_x)
    return (speeds[30] - speeds[130]) / (100 * plant.dt), max(rim[30:130], default=0.0)


def main() -> None:
    for name, speed in CASES:
        params = load_preset(name)
        mujoco_stop = stopping_distance(MujocoPlant(params), speed)
        model_stop = stopping_distance(ModelPlant(params), speed)
        print(f"{name}: brake 0.5 from {speed:g} m/s stops in {mujoco_stop:.3f} m on MuJoCo, "
              f"{model_stop:.3f} m on the model ({mujoco_stop / model_stop - 1:+.1%})")
        for plant in (MujocoPlant(params), ModelPlant(params)):
            mu = plant.mu
            decel, rim = handbrake_pull(plant, speed)
            braking = mu * GRAVITY * params.cg_to_front / (params.wheelbase
                                                          + mu * params.cg_height)
            static = mu * GRAVITY * params.cg_to_front / params.wheelbase
            print(f"  handbrake on {type(plant).__name__} (mu {mu:g}): {decel:.3f} m/s^2; "
                  f"mu g x rear share under braking {braking:.3f} ({decel / braking - 1:+.1%}), "
                  f"static {static:.3f} ({decel / static - 1:+.1%})"
                  + (f"; rear rim speed / v at most {rim:.4f}"
                     if isinstance(plant, MujocoPlant) else ""))


if __name__ == "__main__":
    main()
