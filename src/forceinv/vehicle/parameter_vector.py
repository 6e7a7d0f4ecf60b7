"""The packed float64 parameter vector the compiled kernels read.

Python code works with :class:`forceinv.params.VehicleParams`; compiled kernels
take one flat array so they can be called from other compiled code (RK4,
batches, the inverse, MPPI) without Python objects.  ``pack`` builds it, the
``P_*`` constants index it.  Model-layer switches of the enhanced model
(tire choice, load transfer, roll, aero, steering lag, brakes, wheel lock) are stored in
the same
vector, so one array fully describes one model instance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.errors import ParameterError
from forceinv.params import (
    GRAVITY,
    LENGTH_RANGE,
    SPEED_LIMITS,
    UPPER_LIMITS,
    VehicleParams,
    check_plausible,
)
from forceinv.vehicle.tires import TIRE_MODELS

(P_MASS, P_YAW_INERTIA, P_ROLL_INERTIA, P_CG_TO_FRONT, P_CG_TO_REAR, P_WHEELBASE,
 P_TRACK_WIDTH, P_CG_HEIGHT, P_MU, P_STIFFNESS_FRONT, P_STIFFNESS_REAR, P_PACEJKA_SHAPE,
 P_PACEJKA_CURVATURE, P_LOAD_EXPONENT, P_ROLL_STIFFNESS, P_ROLL_DAMPING, P_DRAG_FACTOR,
 P_ROLLING_RESISTANCE, P_STEER_LAG, P_DRIVE_SPLIT, P_LOAD_FRONT, P_LOAD_REAR, P_GRAVITY,
 P_SWITCH_SPEED, P_STEER_MAX, P_STEER_RATE_MAX, P_ACCEL_MIN, P_ACCEL_MAX,
 P_TIRE_MODEL, P_LONGITUDINAL_TRANSFER, P_LATERAL_TRANSFER, P_ROLL, P_AERO,
 P_LAG, P_FRICTION_LIMITED, P_ACCEL_SWITCH_SPEED, P_SPEED_MIN, P_SPEED_MAX,
 P_BRAKE_FORCE_MAX, P_BRAKE_BIAS, P_HANDBRAKE_TORQUE, P_WHEEL_RADIUS, P_BRAKES,
 P_WHEEL_LOCK) = range(44)
N_PARAMS = 44


@dataclass(frozen=True)
class ModelConfig:
    """Which layers of the enhanced bicycle are on (thesis sec. 2.4, Fig. 5).

    ``tire`` is one of ``linear``, ``fiala``, ``pacejka``, ``dugoff``.
    ``brakes``: the brake and handbrake channels act (off: they are ignored);
    ``wheel_lock``: an axle braked past its grip locks and slides (off: its braking
    demand is friction-limited like the drive force and it never locks); see
    :mod:`forceinv.vehicle.longitudinal`.
    """

    tire: str = "pacejka"
    longitudinal_load_transfer: bool = True
    lateral_load_transfer: bool = True
    roll: bool = True
    aero: bool = True
    steering_lag: bool = True
    brakes: bool = True
    wheel_lock: bool = True

    def __post_init__(self) -> None:
        if self.tire not in TIRE_MODELS:
            raise ValueError(f"invalid parameter tire={self.tire!r}: "
                             f"choose one of {', '.join(TIRE_MODELS)}")

    @classmethod
    def all_off(cls, tire: str = "fiala") -> ModelConfig:
        return cls(tire=tire, longitudinal_load_transfer=False, lateral_load_transfer=False,
                   roll=False, aero=False, steering_lag=False, brakes=False, wheel_lock=False)


def pack(params: VehicleParams, config: ModelConfig | None = None,
         friction_limited: bool = False) -> np.ndarray:
    """Flatten parameters (and the model switches) for the kernels.

    ``friction_limited`` is read only by the kinematic body-frame model.
    """
    if not isinstance(params, VehicleParams):
        raise TypeError(f"expected VehicleParams, got {type(params).__name__}")
    config = config or ModelConfig()
    p = np.empty(N_PARAMS)
    p[P_MASS] = params.mass
    p[P_YAW_INERTIA] = params.yaw_inertia
    p[P_ROLL_INERTIA] = params.roll_inertia
    p[P_CG_TO_FRONT] = params.cg_to_front
    p[P_CG_TO_REAR] = params.cg_to_rear
    p[P_WHEELBASE] = params.wheelbase
    p[P_TRACK_WIDTH] = params.track_width
    p[P_CG_HEIGHT] = params.cg_height
    p[P_MU] = params.mu
    p[P_STIFFNESS_FRONT] = params.tire.cornering_stiffness_front
    p[P_STIFFNESS_REAR] = params.tire.cornering_stiffness_rear
    p[P_PACEJKA_SHAPE] = params.tire.pacejka_shape
    p[P_PACEJKA_CURVATURE] = params.tire.pacejka_curvature
    p[P_LOAD_EXPONENT] = params.tire.load_exponent
    p[P_ROLL_STIFFNESS] = params.roll_stiffness
    p[P_ROLL_DAMPING] = params.roll_damping
    p[P_DRAG_FACTOR] = params.drag_factor
    p[P_ROLLING_RESISTANCE] = params.rolling_resistance
    p[P_STEER_LAG] = params.steer_lag
    p[P_DRIVE_SPLIT] = params.drive_split
    p[P_LOAD_FRONT] = params.static_load_front
    p[P_LOAD_REAR] = params.static_load_rear
    p[P_GRAVITY] = GRAVITY
    p[P_SWITCH_SPEED] = params.kinematic_switch_speed
    p[P_STEER_MAX] = params.steer_max
    p[P_STEER_RATE_MAX] = params.steer_rate_max
    p[P_ACCEL_MIN] = params.accel_min
    p[P_ACCEL_MAX] = params.accel_max
    p[P_TIRE_MODEL] = TIRE_MODELS[config.tire]
    p[P_LONGITUDINAL_TRANSFER] = float(config.longitudinal_load_transfer)
    p[P_LATERAL_TRANSFER] = float(config.lateral_load_transfer)
    p[P_ROLL] = float(config.roll)
    p[P_AERO] = float(config.aero)
    # A lag layer with tau = 0 is no lag at all.
    p[P_LAG] = float(config.steering_lag and params.steer_lag > 0.0)
    p[P_FRICTION_LIMITED] = float(friction_limited)
    # The optional CommonRoad drive limits; an unset one is infinite (never reached).
    for index in _SPEED_LIMIT_ENTRIES:
        value = getattr(params, NAMES[index])
        p[index] = SPEED_LIMITS[NAMES[index]][2] if value is None else value
    # The brake and handbrake channels (forceinv.vehicle.longitudinal).
    p[P_BRAKE_FORCE_MAX] = params.brake_force_limit
    p[P_BRAKE_BIAS] = params.brake_bias
    p[P_HANDBRAKE_TORQUE] = params.handbrake_torque_limit
    p[P_WHEEL_RADIUS] = params.wheel_radius
    p[P_BRAKES] = float(config.brakes)
    p[P_WHEEL_LOCK] = float(config.wheel_lock)
    return p


def as_vector(params, config: ModelConfig | None = None) -> np.ndarray:
    """Accept VehicleParams (packed here) or an already packed vector (shape checked only:
    the plants and controllers call this every step; :func:`validate` checks the values)."""
    if isinstance(params, np.ndarray):
        if params.shape != (N_PARAMS,):
            raise ParameterError(f"packed parameter vector must have shape ({N_PARAMS},), "
                                 f"got {params.shape}")
        return params
    return pack(params, config)


NAMES = ("mass", "yaw_inertia", "roll_inertia", "cg_to_front", "cg_to_rear", "wheelbase",
         "track_width", "cg_height", "mu", "cornering_stiffness_front",
         "cornering_stiffness_rear", "pacejka_shape", "pacejka_curvature", "load_exponent",
         "roll_stiffness", "roll_damping", "drag_factor", "rolling_resistance", "steer_lag",
         "drive_split", "static_load_front", "static_load_rear", "gravity",
         "kinematic_switch_speed", "steer_max", "steer_rate_max", "accel_min", "accel_max",
         "tire_model", "longitudinal_load_transfer", "lateral_load_transfer", "roll", "aero",
         "lag", "friction_limited", "accel_switch_speed", "speed_min", "speed_max",
         "brake_force_max", "brake_bias", "handbrake_torque", "wheel_radius", "brakes",
         "wheel_lock")
"""The name of each entry of the packed vector, in ``P_*`` order."""

_POSITIVE = (P_MASS, P_YAW_INERTIA, P_ROLL_INERTIA, P_CG_TO_FRONT, P_CG_TO_REAR, P_WHEELBASE,
             P_TRACK_WIDTH, P_CG_HEIGHT, P_MU, P_STIFFNESS_FRONT, P_STIFFNESS_REAR,
             P_LOAD_FRONT, P_LOAD_REAR, P_GRAVITY, P_SWITCH_SPEED, P_STEER_MAX,
             P_STEER_RATE_MAX, P_ACCEL_MAX)
_NON_NEGATIVE = (P_ROLL_STIFFNESS, P_ROLL_DAMPING, P_DRAG_FACTOR, P_ROLLING_RESISTANCE,
                 P_STEER_LAG, P_LOAD_EXPONENT, P_BRAKE_FORCE_MAX, P_HANDBRAKE_TORQUE)
_SWITCHES = (P_LONGITUDINAL_TRANSFER, P_LATERAL_TRANSFER, P_ROLL, P_AERO, P_LAG,
             P_FRICTION_LIMITED, P_BRAKES, P_WHEEL_LOCK)
_SPEED_LIMIT_ENTRIES = (P_ACCEL_SWITCH_SPEED, P_SPEED_MIN, P_SPEED_MAX)
_MAX_DRAG_FACTOR = 0.5 * (UPPER_LIMITS["air_density"][0] * UPPER_LIMITS["drag_coefficient"][0]
                          * UPPER_LIMITS["frontal_area"][0])


def _bad(index: int, value: float, requirement: str) -> ParameterError:
    return ParameterError(f"invalid packed parameter {NAMES[index]}={value!r} "
                          f"(entry {index}): {requirement}")


def validate(p) -> np.ndarray:
    """Check an already packed parameter vector once, before compiled code reads it.

    The kernels divide by the mass, the inertias and the lengths and never look
    at what they are given; a packed vector that did not come from :func:`pack`
    (or was edited) is checked here against the same rules
    :class:`~forceinv.params.VehicleParams` enforces: finite entries (an unset
    speed limit of :mod:`forceinv.vehicle.drive_limit` is infinite), positive
    masses, inertias, lengths, loads and stiffnesses, ``0 < mu <= 3``, the
    actuator signs, the brake bias in [0, 1], non-negative brake and handbrake
    limits, a positive wheel radius, the layer switches and the plausibility bounds of
    :func:`forceinv.params.check_plausible`.

    Parameters
    ----------
    p : numpy.ndarray
        The packed vector (layout ``P_*`` of this module).

    Returns
    -------
    numpy.ndarray
        ``p`` itself.

    Raises
    ------
    ParameterError
        ``p`` is not a float64 vector of :data:`N_PARAMS` entries, or an entry
        breaks a rule; the message names the entry, its value and the rule.
    """
    if not isinstance(p, np.ndarray) or p.dtype != np.float64 or p.shape != (N_PARAMS,):
        kind = f"{p.dtype} {p.shape}" if isinstance(p, np.ndarray) else type(p).__name__
        raise ParameterError(f"packed parameter vector must be float64 with shape "
                             f"({N_PARAMS},), got {kind}")
    values = p.tolist()
    # An unset speed limit is infinite ("off"); every other entry must be finite.
    unlimited = {index: SPEED_LIMITS[NAMES[index]][2] for index in _SPEED_LIMIT_ENTRIES}
    bad = [NAMES[i] for i, value in enumerate(values)
           if not math.isfinite(value) and unlimited.get(i) != value]
    if bad:
        raise ParameterError(f"packed parameter vector must be finite; not finite: "
                             f"{', '.join(bad)}")
    for i in _POSITIVE:
        if not values[i] > 0.0:
            raise _bad(i, values[i], "must be > 0")
    for i in _NON_NEGATIVE:
        if not values[i] >= 0.0:
            raise _bad(i, values[i], "must be >= 0")
    rules = (
        (P_MU, values[P_MU] <= 3.0, "a friction coefficient above 3 is not physical"),
        (P_STEER_MAX, values[P_STEER_MAX] < math.pi / 2, "must be < pi/2 rad"),
        (P_ACCEL_MIN, values[P_ACCEL_MIN] < 0.0, "must be < 0 (braking)"),
        (P_DRIVE_SPLIT, 0.0 <= values[P_DRIVE_SPLIT] <= 1.0, "must lie in [0, 1]"),
        (P_WHEELBASE, abs(values[P_CG_TO_FRONT] + values[P_CG_TO_REAR] - values[P_WHEELBASE])
         <= 1e-6 * values[P_WHEELBASE], "must equal cg_to_front + cg_to_rear"),
        (P_PACEJKA_SHAPE, 0.0 < values[P_PACEJKA_SHAPE] < 2.0, "must lie in (0, 2)"),
        (P_PACEJKA_CURVATURE, values[P_PACEJKA_CURVATURE] <= 1.0, "must be <= 1"),
        (P_LOAD_EXPONENT, values[P_LOAD_EXPONENT] < 1.0, "must lie in [0, 1)"),
        (P_DRAG_FACTOR, values[P_DRAG_FACTOR] <= _MAX_DRAG_FACTOR,
         f"must lie in [0, {_MAX_DRAG_FACTOR:g}] kg/m"),
        (P_TIRE_MODEL, values[P_TIRE_MODEL] in TIRE_MODELS.values(),
         "must be one of the tire model codes "
         + ", ".join(f"{code} ({name})" for name, code in TIRE_MODELS.items())),
        (P_LAG, values[P_LAG] < 0.5 or values[P_STEER_LAG] > 0.0,
         "the steering-lag layer needs steer_lag > 0"),
        (P_BRAKE_BIAS, 0.0 <= values[P_BRAKE_BIAS] <= 1.0, "must lie in [0, 1]"),
        (P_WHEEL_RADIUS, 0.0 < values[P_WHEEL_RADIUS] <= LENGTH_RANGE[1],
         f"must lie in (0, {LENGTH_RANGE[1]:g}] m"),
    )
    for index, holds, requirement in rules:
        if not holds:
            raise _bad(index, values[index], requirement)
    for i in _SWITCHES:
        if values[i] not in (0.0, 1.0):
            raise _bad(i, values[i], "a layer switch must be 0 or 1")
    for i in _SPEED_LIMIT_ENTRIES:
        low, high, off = SPEED_LIMITS[NAMES[i]]
        if not (low <= values[i] <= high or values[i] == off):
            raise _bad(i, values[i], f"must lie in [{low:g}, {high:g}] m/s or be {off} (off)")
    plausible = {name: values[i] for i, name in enumerate(NAMES[:P_TIRE_MODEL])
                 if name not in ("drag_factor", "gravity")}
    plausible.update(brake_force_max=values[P_BRAKE_FORCE_MAX],
                     handbrake_torque=values[P_HANDBRAKE_TORQUE])
    check_plausible(plausible)
    return p
