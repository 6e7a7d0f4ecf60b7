"""Plausibility bounds of vehicle parameters, and the constants they are stated in.

Besides signs and finiteness (checked by the dataclasses of :mod:`forceinv.params`),
:func:`check_plausible` holds every parameter set inside generous physical bounds (mass,
lengths, radii of gyration, cornering stiffness per axle load, actuator and resistance
limits), so an absurd but positive value (``yaw_inertia = 1e-12``, ``mass = 1e308``) is an
error naming the accepted range instead of a simulation that overflows or returns NaN.
Every name here is also importable from :mod:`forceinv.params`.
"""

from __future__ import annotations

import math

from forceinv.errors import ParameterError

GRAVITY = 9.81
"""Gravitational acceleration used everywhere in forceinv [m/s^2] (thesis sec. 2.2)."""

MASS_RANGE = (0.1, 1.0e5)
"""Accepted vehicle mass [kg]: a 0.1 kg toy to a 100 t truck."""

LENGTH_RANGE = (0.01, 50.0)
"""Accepted ``cg_to_front``, ``cg_to_rear``, ``wheelbase``, ``track_width``, ``cg_height`` [m]."""

YAW_GYRATION_RANGE = (0.05, 2.0)
"""Accepted yaw radius of gyration sqrt(yaw_inertia / mass), as multiples of the wheelbase."""

ROLL_GYRATION_RANGE = (0.005, 50.0)
"""Accepted roll radius of gyration sqrt(roll_inertia / mass) [m] (wide: the default
roll_inertia is a sedan's, and a small car that never switches the roll layer on keeps it)."""

STIFFNESS_PER_LOAD_RANGE = (0.1, 1.0e4)
"""Accepted cornering stiffness per static axle load, C_alpha / F_z0 [1/rad].  Wide on purpose:
the effective stiffnesses calibrated against MuJoCo (``presets/calibrated``) are an order of
magnitude above the presets', and the calibration searches up to 200 times a preset's."""

UPPER_LIMITS = {
    "accel_max": (100.0, "m/s^2"),
    "steer_rate_max": (100.0, "rad/s"),
    "steer_lag": (10.0, "s"),
    "roll_stiffness": (1.0e8, "N m/rad"),
    "roll_damping": (1.0e7, "N m s/rad"),
    "drag_coefficient": (50.0, ""),
    "frontal_area": (100.0, "m^2"),
    "air_density": (10.0, "kg/m^3"),
    "rolling_resistance": (1.0, ""),
    "kinematic_switch_speed": (20.0, "m/s"),
}
"""Generous upper limits (value, unit) of the fields that have no natural scale; ``accel_min``
has the mirrored lower limit."""

_POSITIVE = {"accel_max", "steer_rate_max", "kinematic_switch_speed"}

MAX_SPEED = 200.0
"""The highest speed [m/s] a run, a reference path or a manoeuvre may ask for (720 km/h)."""

SPEED_LIMITS = {"accel_switch_speed": (0.01, MAX_SPEED, math.inf),
                "speed_max": (0.01, MAX_SPEED, math.inf),
                "speed_min": (-MAX_SPEED, 0.0, -math.inf)}
"""The optional drive limits' speeds: name -> (low, high) accepted [m/s], and the infinite
value that means "off" (stored as None; see :mod:`forceinv.vehicle.drive_limit`)."""

WHEEL_RADIUS_PER_CG_HEIGHT = 0.6
"""The wheel radius forceinv's cars are built with, as a fraction of the CG height (thesis
sedan 0.30 m, F1TENTH 0.044 m): the MuJoCo car's default wheels
(:func:`forceinv.plants.mujoco.mjcf.car_geometry`) and the radius the model turns the
handbrake torque into a force at the contact with (:attr:`VehicleParams.wheel_radius`)."""

BRAKE_DECEL_RANGE = (0.0, 5.0)
"""Accepted ``brake_force_max / (mass g)``: no service brake to a 5 g racing brake."""

HANDBRAKE_RANGE = (0.0, 20.0)
"""Accepted ``handbrake_torque / (mass g wheel_radius)``: the handbrake as the rear-axle
friction force it could hold, in multiples of the car's weight."""

def _check(condition: bool, name: str, value, requirement: str) -> None:
    if not condition:
        raise ParameterError(f"invalid parameter {name}={value!r}: {requirement}")


def _check_range(name: str, value: float, low: float, high: float, unit: str) -> None:
    _check(low <= value <= high, name, value, f"must lie in [{low:g}, {high:g}] {unit}")


def check_plausible(values: dict) -> None:
    """Reject physically absurd (if positive) vehicle parameters.

    Checks the generous plausibility bounds of this module on whichever of the
    fields are present in ``values``: the mass (:data:`MASS_RANGE`), the lengths
    (:data:`LENGTH_RANGE`), the radii of gyration (:data:`YAW_GYRATION_RANGE`,
    :data:`ROLL_GYRATION_RANGE`), the cornering stiffness per static axle load
    (:data:`STIFFNESS_PER_LOAD_RANGE`), the brake force per weight
    (:data:`BRAKE_DECEL_RANGE`), the handbrake torque per weight and wheel radius
    (:data:`HANDBRAKE_RANGE`) and the :data:`UPPER_LIMITS`.  Every
    shipped and calibrated preset lies well inside them.

    Parameters
    ----------
    values : dict
        Field name -> finite float, the names of :class:`VehicleParams` and
        :class:`TireParams` (``cornering_stiffness_front``, ...), plus
        ``static_load_front`` and ``static_load_rear`` [N] for the stiffness check.

    Raises
    ------
    ParameterError
        The first field out of its range; the message names the field, its
        value and the accepted range.
    """
    get = values.get
    if "mass" in values:
        _check_range("mass", values["mass"], *MASS_RANGE, "kg")
    for name in ("cg_to_front", "cg_to_rear", "wheelbase", "track_width", "cg_height",
                 "body_width", "body_length"):
        if name in values:
            _check_range(name, values[name], *LENGTH_RANGE, "m")
    mass, wheelbase = get("mass"), get("wheelbase")
    if mass and wheelbase and get("yaw_inertia") is not None:
        gyration = math.sqrt(values["yaw_inertia"] / mass)
        low, high = (factor * wheelbase for factor in YAW_GYRATION_RANGE)
        _check(low <= gyration <= high, "yaw_inertia", values["yaw_inertia"],
               f"the radius of gyration sqrt(yaw_inertia/mass) = {gyration:.4g} m must lie in "
               f"[{YAW_GYRATION_RANGE[0]:g}, {YAW_GYRATION_RANGE[1]:g}] x wheelbase = "
               f"[{low:.4g}, {high:.4g}] m")
    if mass and get("roll_inertia") is not None:
        gyration = math.sqrt(values["roll_inertia"] / mass)
        _check(ROLL_GYRATION_RANGE[0] <= gyration <= ROLL_GYRATION_RANGE[1], "roll_inertia",
               values["roll_inertia"],
               f"the radius of gyration sqrt(roll_inertia/mass) = {gyration:.4g} m must lie in "
               f"[{ROLL_GYRATION_RANGE[0]:g}, {ROLL_GYRATION_RANGE[1]:g}] m")
    for axle in ("front", "rear"):
        stiffness, load = get(f"cornering_stiffness_{axle}"), get(f"static_load_{axle}")
        if stiffness is not None and load:
            low, high = STIFFNESS_PER_LOAD_RANGE
            _check(low * load <= stiffness <= high * load, f"cornering_stiffness_{axle}",
                   stiffness,
                   f"per static {axle} axle load ({load:.4g} N) it is {stiffness / load:.4g} "
                   f"1/rad, which must lie in [{low:g}, {high:g}] 1/rad, i.e. "
                   f"[{low * load:.4g}, {high * load:.4g}] N/rad")
    for name, (limit, unit) in UPPER_LIMITS.items():
        if name in values:
            low = "(0" if name in _POSITIVE else "[0"
            _check(values[name] <= limit, name, values[name],
                   f"must lie in {low}, {limit:g}] {unit}".rstrip())
    weight = mass * GRAVITY if mass else None
    if weight and get("brake_force_max") is not None:
        low, high = BRAKE_DECEL_RANGE
        _check(low * weight <= values["brake_force_max"] <= high * weight, "brake_force_max",
               values["brake_force_max"],
               f"per vehicle weight ({weight:.4g} N) it must lie in [{low:g}, {high:g}], i.e. "
               f"[{low * weight:.4g}, {high * weight:.4g}] N")
    if weight and get("cg_height") and get("handbrake_torque") is not None:
        scale = weight * WHEEL_RADIUS_PER_CG_HEIGHT * values["cg_height"]
        low, high = HANDBRAKE_RANGE
        _check(low * scale <= values["handbrake_torque"] <= high * scale, "handbrake_torque",
               values["handbrake_torque"],
               f"per vehicle weight x wheel radius ({scale:.4g} N m) it must lie in "
               f"[{low:g}, {high:g}], i.e. [{low * scale:.4g}, {high * scale:.4g}] N m")
    if "accel_min" in values:
        limit = UPPER_LIMITS["accel_max"][0]
        _check(values["accel_min"] >= -limit, "accel_min", values["accel_min"],
               f"must lie in [{-limit:g}, 0) m/s^2")


__all__ = [
    "GRAVITY",
    "MASS_RANGE",
    "LENGTH_RANGE",
    "YAW_GYRATION_RANGE",
    "ROLL_GYRATION_RANGE",
    "STIFFNESS_PER_LOAD_RANGE",
    "UPPER_LIMITS",
    "MAX_SPEED",
    "SPEED_LIMITS",
    "WHEEL_RADIUS_PER_CG_HEIGHT",
    "BRAKE_DECEL_RANGE",
    "HANDBRAKE_RANGE",
    "check_plausible",
]
