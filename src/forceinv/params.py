"""Vehicle and tire parameters: frozen dataclasses, validated on construction.

Every field is SI (kg, m, s, N, rad).  A parameter set is validated when it is
constructed: a bad value raises ``ValueError`` naming the field and the value.
Besides signs and finiteness, :func:`check_plausible` holds every set inside
generous physical bounds (mass, lengths, radii of gyration, cornering stiffness
per axle load, actuator and resistance limits), so an absurd but positive value
(``yaw_inertia = 1e-12``, ``mass = 1e308``) is an error naming the accepted
range instead of a simulation that overflows or returns NaN.

Presets ship as TOML files in ``forceinv/presets`` and load with
:func:`load_preset`; a user's own file (same layout) loads with :func:`load`.
The layout is two tables, ``[vehicle]`` and ``[tire]``, plus an optional
top-level ``name`` and ``description``.

The bounds live in :mod:`forceinv.param_bounds`, the file and preset I/O in
:mod:`forceinv.param_files`; this module re-exports every public name of both, so
``from forceinv.params import load_preset, GRAVITY`` stays the way to import them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from forceinv.param_bounds import (
    BRAKE_DECEL_RANGE,
    GRAVITY,
    HANDBRAKE_RANGE,
    LENGTH_RANGE,
    MASS_RANGE,
    MAX_SPEED,
    ROLL_GYRATION_RANGE,
    SPEED_LIMITS,
    STIFFNESS_PER_LOAD_RANGE,
    UPPER_LIMITS,
    WHEEL_RADIUS_PER_CG_HEIGHT,
    YAW_GYRATION_RANGE,
    _check,
    check_plausible,
)
from forceinv.param_files import (
    from_dict,
    load,
    load_preset,
    preset_description,
    preset_names,
    resolve,
    save,
)

ACTUATION_FIELDS = ("brake_force_max", "brake_bias", "handbrake_torque")
"""The fields of the brake and handbrake channels (:mod:`forceinv.vehicle.longitudinal`).
With ``Command.brake = Command.handbrake = 0`` they change nothing, so a calibration's
fingerprint leaves them out (:func:`forceinv.calibration.pipeline.fingerprint`)."""

DEFAULT_BRAKE_DECEL = 1.0
"""``brake_force_max`` of a car that does not set it, as a multiple of its weight m g."""

DEFAULT_HANDBRAKE_LOCK = 2.0
"""``handbrake_torque`` of a car that does not set it, as a multiple of the torque that locks
its rear axle on dry road, mu F_zr0 wheel_radius."""


def _check_finite(obj) -> None:
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        _check(math.isfinite(value), f.name, value, "must be a finite number")


@dataclass(frozen=True)
class TireParams:
    """Axle-level tire parameters (thesis Table 1, eq. 33-35, 38).

    Cornering stiffnesses are per axle (both tires together) at the static
    axle load, in N/rad.  The Pacejka stiffness factor B is not stored: it is
    derived so that B*C*D equals the cornering stiffness at nominal load
    (eq. 33-34).
    """

    cornering_stiffness_front: float
    cornering_stiffness_rear: float
    pacejka_shape: float = 1.90
    pacejka_curvature: float = 0.97
    load_exponent: float = 0.30

    def __post_init__(self) -> None:
        _check_finite(self)
        _check(self.cornering_stiffness_front > 0, "cornering_stiffness_front",
               self.cornering_stiffness_front, "must be > 0 N/rad")
        _check(self.cornering_stiffness_rear > 0, "cornering_stiffness_rear",
               self.cornering_stiffness_rear, "must be > 0 N/rad")
        _check(0.0 < self.pacejka_shape < 2.0, "pacejka_shape", self.pacejka_shape,
               "Magic Formula shape factor C must lie in (0, 2)")
        _check(self.pacejka_curvature <= 1.0, "pacejka_curvature", self.pacejka_curvature,
               "Magic Formula curvature factor E must be <= 1")
        _check(0.0 <= self.load_exponent < 1.0, "load_exponent", self.load_exponent,
               "load-sensitivity exponent p must lie in [0, 1)")


@dataclass(frozen=True)
class VehicleParams:
    """A single-track vehicle with the enhanced-model additions (thesis Table 1).

    ``cg_to_front`` (a) and ``cg_to_rear`` (b) must add up to ``wheelbase``
    (L).  ``drive_split`` is the share of drive force on the front axle
    (FWD 1, RWD 0, AWD 0.5; sec. 3.2).  ``steer_lag`` is the first-order
    steering time constant tau (0 disables the lag).  ``kinematic_switch_speed``
    is the speed below which the single-track model switches to kinematic
    (sec. 2.2.3).

    CommonRoad / F1TENTH gym limits (None or an infinite speed: off; see
    :mod:`forceinv.vehicle.drive_limit`): ``accel_switch_speed`` (``v_switch``),
    ``speed_min`` and ``speed_max`` (``v_min``, ``v_max``).  ``body_width`` and
    ``body_length`` are the body's outline (the gym's ``width``, ``length``).

    Brake and handbrake channels (:mod:`forceinv.vehicle.longitudinal`):
    ``brake_force_max`` [N] is the total service-brake force at ``Command.brake =
    1`` (None: :data:`DEFAULT_BRAKE_DECEL` m g), ``brake_bias`` its front share
    (0..1), ``handbrake_torque`` [N m] the rear-axle torque at ``Command.handbrake
    = 1`` (both rear wheels together; None: :data:`DEFAULT_HANDBRAKE_LOCK` times
    the torque that locks the rear axle, mu F_zr0 :attr:`wheel_radius`).
    """

    mass: float
    yaw_inertia: float
    cg_to_front: float
    cg_to_rear: float
    wheelbase: float
    cg_height: float
    mu: float
    steer_max: float
    accel_min: float
    accel_max: float
    tire: TireParams
    roll_inertia: float = 500.0
    track_width: float = 1.4
    steer_rate_max: float = 2.0
    drive_split: float = 0.5
    roll_stiffness: float = 25000.0
    roll_damping: float = 2000.0
    drag_coefficient: float = 0.35
    frontal_area: float = 2.2
    air_density: float = 1.225
    rolling_resistance: float = 0.0
    steer_lag: float = 0.05
    kinematic_switch_speed: float = 0.5
    accel_switch_speed: float | None = None
    speed_min: float | None = None
    speed_max: float | None = None
    body_width: float | None = None
    body_length: float | None = None
    brake_force_max: float | None = None
    brake_bias: float = 0.6
    handbrake_torque: float | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        for name, (_, _, off) in SPEED_LIMITS.items():
            if getattr(self, name) == off:
                object.__setattr__(self, name, None)
        _check_finite(self)
        for name in ("mass", "yaw_inertia", "roll_inertia", "cg_to_front", "cg_to_rear",
                     "wheelbase", "track_width", "cg_height", "mu", "steer_max",
                     "steer_rate_max", "kinematic_switch_speed"):
            value = getattr(self, name)
            _check(value > 0, name, value, "must be > 0")
        _check(abs(self.cg_to_front + self.cg_to_rear - self.wheelbase) <= 1e-6 * self.wheelbase,
               "wheelbase", self.wheelbase,
               f"must equal cg_to_front + cg_to_rear = {self.cg_to_front + self.cg_to_rear!r}")
        _check(self.steer_max < math.pi / 2, "steer_max", self.steer_max, "must be < pi/2 rad")
        _check(self.mu <= 3.0, "mu", self.mu, "a friction coefficient above 3 is not physical")
        _check(self.accel_min < 0, "accel_min", self.accel_min, "must be < 0 (braking)")
        _check(self.accel_max > 0, "accel_max", self.accel_max, "must be > 0")
        _check(0.0 <= self.drive_split <= 1.0, "drive_split", self.drive_split,
               "must lie in [0, 1] (1 = FWD, 0 = RWD)")
        for name in ("roll_stiffness", "roll_damping", "drag_coefficient", "frontal_area",
                     "air_density", "rolling_resistance", "steer_lag"):
            value = getattr(self, name)
            _check(value >= 0, name, value, "must be >= 0")
        _check(isinstance(self.tire, TireParams), "tire", self.tire, "must be a TireParams")
        _check(0.0 <= self.brake_bias <= 1.0, "brake_bias", self.brake_bias,
               "must lie in [0, 1] (the front axle's share of the brake force)")
        for name in ("brake_force_max", "handbrake_torque"):
            value = getattr(self, name)
            _check(value is None or value >= 0, name, value, "must be None (default) or >= 0")
        for name, (low, high, _) in SPEED_LIMITS.items():
            value = getattr(self, name)
            _check(value is None or low <= value <= high, name, value,
                   f"must be None (no limit) or lie in [{low:g}, {high:g}] m/s")
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                  if f.name not in ("tire", "name") and getattr(self, f.name) is not None}
        values.update(cornering_stiffness_front=self.tire.cornering_stiffness_front,
                      cornering_stiffness_rear=self.tire.cornering_stiffness_rear,
                      static_load_front=self.static_load_front,
                      static_load_rear=self.static_load_rear)
        check_plausible(values)

    # Derived quantities (never stored, so they cannot disagree with the fields).
    @property
    def weight(self) -> float:
        return self.mass * GRAVITY

    @property
    def static_load_front(self) -> float:
        """Static front axle normal load F_zf0 = m g b / L [N]."""
        return self.mass * GRAVITY * self.cg_to_rear / self.wheelbase

    @property
    def static_load_rear(self) -> float:
        """Static rear axle normal load F_zr0 = m g a / L [N]."""
        return self.mass * GRAVITY * self.cg_to_front / self.wheelbase

    @property
    def wheel_radius(self) -> float:
        """Wheel radius R_w = :data:`WHEEL_RADIUS_PER_CG_HEIGHT` cg_height [m]."""
        return WHEEL_RADIUS_PER_CG_HEIGHT * self.cg_height

    @property
    def brake_force_limit(self) -> float:
        """The service-brake force at full brake [N]: ``brake_force_max``, or
        :data:`DEFAULT_BRAKE_DECEL` m g when it is None."""
        if self.brake_force_max is not None:
            return self.brake_force_max
        return DEFAULT_BRAKE_DECEL * self.mass * GRAVITY

    @property
    def handbrake_torque_limit(self) -> float:
        """The rear-axle handbrake torque at full handbrake [N m]: ``handbrake_torque``, or
        :data:`DEFAULT_HANDBRAKE_LOCK` mu F_zr0 R_w when it is None."""
        if self.handbrake_torque is not None:
            return self.handbrake_torque
        return DEFAULT_HANDBRAKE_LOCK * self.mu * self.static_load_rear * self.wheel_radius

    @property
    def drag_factor(self) -> float:
        """Aero drag factor 0.5 rho C_d A [kg/m]: the drag is drag_factor v^2 (sec. 2.4)."""
        return 0.5 * self.air_density * self.drag_coefficient * self.frontal_area

    @property
    def rolling_resistance_force(self) -> float:
        """Rolling resistance c_rr m g [N] of the moving car."""
        return self.rolling_resistance * self.mass * GRAVITY

    @property
    def understeer_gradient(self) -> float:
        """Linear-tire understeer gradient K = m/L (b/C_f - a/C_r) [rad/(m/s^2)]."""
        t = self.tire
        return self.mass / self.wheelbase * (
            self.cg_to_rear / t.cornering_stiffness_front
            - self.cg_to_front / t.cornering_stiffness_rear)

    @property
    def min_turn_radius(self) -> float:
        """Kinematic minimum turning radius L / tan(delta_max) [m]."""
        return self.wheelbase / math.tan(self.steer_max)

    def replace(self, **changes) -> VehicleParams:
        """A copy with some fields changed; ``tire_<field>`` keys change tire fields."""
        tire_changes = {k[5:]: changes.pop(k) for k in list(changes) if k.startswith("tire_")}
        tire = dataclasses.replace(self.tire, **tire_changes) if tire_changes else self.tire
        return dataclasses.replace(self, tire=tire, **changes)

    @classmethod
    def from_f1tenth(cls, gym_params, base="f1tenth", name=None) -> VehicleParams:
        """An F1TENTH gym parameter dict -> parameters; delegates to
        :func:`forceinv.adapters.f1tenth.params_from_f1tenth` (same arguments)."""
        from forceinv.adapters.f1tenth import params_from_f1tenth

        return params_from_f1tenth(gym_params, base=base, name=name)

    def to_f1tenth(self) -> dict:
        """The F1TENTH gym parameter dict of this car (the gym's 18 names); delegates to
        :func:`forceinv.adapters.f1tenth.params_to_f1tenth`."""
        from forceinv.adapters.f1tenth import params_to_f1tenth

        return params_to_f1tenth(self)

    def to_dict(self) -> dict:
        """The TOML layout (``name``, ``vehicle``, ``tire``); unset optional limits are left out."""
        vehicle = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                   if f.name not in ("tire", "name") and getattr(self, f.name) is not None}
        return {"name": self.name, "vehicle": vehicle, "tire": dataclasses.asdict(self.tire)}


__all__ = [
    "GRAVITY",
    "MASS_RANGE",
    "LENGTH_RANGE",
    "MAX_SPEED",
    "SPEED_LIMITS",
    "ACTUATION_FIELDS",
    "BRAKE_DECEL_RANGE",
    "DEFAULT_BRAKE_DECEL",
    "DEFAULT_HANDBRAKE_LOCK",
    "HANDBRAKE_RANGE",
    "WHEEL_RADIUS_PER_CG_HEIGHT",
    "YAW_GYRATION_RANGE",
    "ROLL_GYRATION_RANGE",
    "STIFFNESS_PER_LOAD_RANGE",
    "UPPER_LIMITS",
    "check_plausible",
    "TireParams",
    "VehicleParams",
    "from_dict",
    "load",
    "save",
    "load_preset",
    "preset_names",
    "preset_description",
    "resolve",
]
