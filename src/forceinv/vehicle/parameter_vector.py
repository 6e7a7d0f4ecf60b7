"""The packed float64 parameter vector the compiled kernels read.

Python code works with :class:`forceinv.params.VehicleParams`; compiled kernels
take one flat array so they can be called from other compiled code (RK4,
batches, the inverse, MPPI) without Python objects.  ``pack`` builds it, the
``P_*`` constants index it.  Model-layer switches of the enhanced model
(tire choice, load transfer, roll, aero, steering lag) are stored in the same
vector, so one array fully describes one model instance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceinv.params import GRAVITY, VehicleParams
from forceinv.vehicle.tires import TIRE_MODELS

(P_MASS, P_YAW_INERTIA, P_ROLL_INERTIA, P_CG_TO_FRONT, P_CG_TO_REAR, P_WHEELBASE,
 P_TRACK_WIDTH, P_CG_HEIGHT, P_MU, P_STIFFNESS_FRONT, P_STIFFNESS_REAR, P_PACEJKA_SHAPE,
 P_PACEJKA_CURVATURE, P_LOAD_EXPONENT, P_ROLL_STIFFNESS, P_ROLL_DAMPING, P_DRAG_FACTOR,
 P_ROLLING_RESISTANCE, P_STEER_LAG, P_DRIVE_SPLIT, P_LOAD_FRONT, P_LOAD_REAR, P_GRAVITY,
 P_SWITCH_SPEED, P_STEER_MAX, P_STEER_RATE_MAX, P_ACCEL_MIN, P_ACCEL_MAX,
 P_TIRE_MODEL, P_LONGITUDINAL_TRANSFER, P_LATERAL_TRANSFER, P_ROLL, P_AERO,
 P_LAG, P_FRICTION_LIMITED) = range(35)
N_PARAMS = 35


@dataclass(frozen=True)
class ModelConfig:
    """Which layers of the enhanced bicycle are on (thesis sec. 2.4, Fig. 5).

    ``tire`` is one of ``linear``, ``fiala``, ``pacejka``, ``dugoff``.
    """

    tire: str = "pacejka"
    longitudinal_load_transfer: bool = True
    lateral_load_transfer: bool = True
    roll: bool = True
    aero: bool = True
    steering_lag: bool = True

    def __post_init__(self) -> None:
        if self.tire not in TIRE_MODELS:
            raise ValueError(f"invalid parameter tire={self.tire!r}: "
                             f"choose one of {', '.join(TIRE_MODELS)}")

    @classmethod
    def all_off(cls, tire: str = "fiala") -> ModelConfig:
        return cls(tire=tire, longitudinal_load_transfer=False, lateral_load_transfer=False,
                   roll=False, aero=False, steering_lag=False)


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
    return p


def as_vector(params, config: ModelConfig | None = None) -> np.ndarray:
    """Accept VehicleParams (packed here) or an already packed vector."""
    if isinstance(params, np.ndarray):
        if params.shape != (N_PARAMS,):
            raise ValueError(f"packed parameter vector must have shape ({N_PARAMS},), "
                             f"got {params.shape}")
        return params
    return pack(params, config)
