"""The MuJoCo car's geometry and mass properties, derived from a preset.

:class:`CarGeometry` (wheels, suspension, steer servos, contact softness) and
its defaults (:func:`car_geometry`), the wheel positions and static loads, the
chassis inertial that makes the whole car match the preset (and
:func:`composite_inertia`, which checks a compiled model against it), and the
Ackermann steering linkage.  How :mod:`.mjcf` turns them into a model is its
module docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError
from forceinv.params import GRAVITY, VehicleParams


@dataclass(frozen=True)
class CarGeometry:
    """Everything the MJCF needs beyond the preset: wheels, suspension, servos, contact."""

    wheel_radius: float
    wheel_width: float
    wheel_mass: float
    pitch_inertia: float
    suspension_stiffness: float  # per corner [N/m]
    suspension_damping: float  # per corner [N s/m]
    suspension_travel: float  # +- slide range [m]
    steer_servo_frequency: float  # [rad/s], critically damped
    contact_impedance: float  # solimp dmin = dmax (flat): constant contact softness
    contact_timeconst: float  # normal-direction solref time constant [s]

    @property
    def wheel_spin_inertia(self) -> float:
        """Solid-disc approximation 0.5 m R^2 [kg m^2]."""
        return 0.5 * self.wheel_mass * self.wheel_radius**2

    @property
    def wheel_diametral_inertia(self) -> float:
        """Solid cylinder about a diameter, m (3 R^2 + w^2) / 12 [kg m^2]."""
        return self.wheel_mass * (3 * self.wheel_radius**2 + self.wheel_width**2) / 12.0

    @property
    def steer_servo_delay(self) -> float:
        """Mean delay 2/omega of the critically damped steer servo [s]."""
        return 2.0 / self.steer_servo_frequency


def car_geometry(
    params: VehicleParams,
    *,
    wheel_radius: float | None = None,
    wheel_width: float | None = None,
    wheel_mass_fraction: float = 0.025,
    pitch_inertia: float | None = None,
    steer_servo_frequency: float = 150.0,
    contact_impedance: float = 0.95,
    contact_timeconst: float = 0.02,
) -> CarGeometry:
    """Default geometry for ``params`` (each choice is overridable).

    * wheel radius ``params.wheel_radius`` = 0.6 cg_height (thesis sedan 0.30 m,
      F1TENTH 0.044 m; the radius the model's handbrake uses too), width 0.7 R;
    * each wheel (with its upright) 2.5 % of the car's mass (10 % unsprung);
    * pitch inertia = yaw inertia (the preset has none; it keeps the inertia
      tensor physical for any roll/yaw pair with I_x <= 2 I_z);
    * per-corner spring k = K_phi / W^2 and damper c = D_phi / W^2 (:mod:`.mjcf` docstring);
    * suspension travel +-0.4 W (only a guard: normal driving stays well inside);
    * steer servo natural frequency 150 rad/s (mean delay 13 ms, stable at 4 ms).
    """
    radius = params.wheel_radius if wheel_radius is None else wheel_radius
    width = 0.7 * radius if wheel_width is None else wheel_width
    if not (radius > 0 and width > 0):
        raise OptionError(f"invalid wheel size radius={radius!r}, width={width!r}: must be > 0 m")
    if not 0.0 < wheel_mass_fraction < 0.2:
        raise OptionError(
            f"invalid wheel_mass_fraction={wheel_mass_fraction!r}: must lie in (0, 0.2)"
        )
    if not 0.0 < contact_impedance < 1.0:
        raise OptionError(f"invalid contact_impedance={contact_impedance!r}: must lie in (0, 1)")
    track = params.track_width
    stiffness = params.roll_stiffness / track**2
    if stiffness <= 0:
        raise OptionError(
            "the MuJoCo car needs roll_stiffness > 0 to carry the chassis on its springs"
        )
    return CarGeometry(
        wheel_radius=radius,
        wheel_width=width,
        wheel_mass=wheel_mass_fraction * params.mass,
        pitch_inertia=params.yaw_inertia if pitch_inertia is None else pitch_inertia,
        suspension_stiffness=stiffness,
        suspension_damping=params.roll_damping / track**2,
        suspension_travel=0.4 * track,
        steer_servo_frequency=steer_servo_frequency,
        contact_impedance=contact_impedance,
        contact_timeconst=contact_timeconst,
    )


def corner_positions(params: VehicleParams, geometry: CarGeometry) -> dict[str, np.ndarray]:
    """Wheel centres relative to the CG in the chassis frame at ride height [m]."""
    a, b, half = params.cg_to_front, params.cg_to_rear, 0.5 * params.track_width
    z = geometry.wheel_radius - params.cg_height
    return {
        "fl": np.array([a, half, z]),
        "fr": np.array([a, -half, z]),
        "rl": np.array([-b, half, z]),
        "rr": np.array([-b, -half, z]),
    }


def static_corner_loads(params: VehicleParams) -> dict[str, float]:
    """Static tire normal loads [N]: half the axle load m g b/L (front), m g a/L (rear)."""
    front = 0.5 * params.mass * GRAVITY * params.cg_to_rear / params.wheelbase
    rear = 0.5 * params.mass * GRAVITY * params.cg_to_front / params.wheelbase
    return {"fl": front, "fr": front, "rl": rear, "rr": rear}


def chassis_inertial(params: VehicleParams, geometry: CarGeometry):
    """(mass, com, 3x3 inertia about com) of the chassis so the whole car matches the preset."""
    wheel_mass = geometry.wheel_mass
    chassis_mass = params.mass - 4 * wheel_mass
    if chassis_mass <= 0:
        raise OptionError("wheels are heavier than the car; lower wheel_mass_fraction")
    positions = corner_positions(params, geometry)
    com = -wheel_mass * sum(positions.values()) / chassis_mass
    total = np.diag([params.roll_inertia, geometry.pitch_inertia, params.yaw_inertia])
    wheel_own = np.diag(
        [
            geometry.wheel_diametral_inertia,
            geometry.wheel_spin_inertia,
            geometry.wheel_diametral_inertia,
        ]
    )
    inertia = total.copy()
    for d in positions.values():
        inertia -= wheel_own + wheel_mass * (d @ d * np.eye(3) - np.outer(d, d))
    inertia -= chassis_mass * (com @ com * np.eye(3) - np.outer(com, com))
    principal = np.linalg.eigvalsh(inertia)
    ordered = np.sort(principal)
    if ordered[0] <= 0 or ordered[0] + ordered[1] < ordered[2] * (1 - 1e-9):
        raise OptionError(
            f"preset inertias (roll {params.roll_inertia}, pitch {geometry.pitch_inertia}, yaw "
            f"{params.yaw_inertia} kg m^2) leave no physical chassis inertia once the wheels "
            f"are taken out (principal moments {principal}); lower wheel_mass_fraction or "
            "adjust pitch_inertia"
        )
    return chassis_mass, com, inertia


def ackermann_angles(steer: float, wheelbase: float, track_width: float) -> tuple[float, float]:
    """(left, right) road-wheel angles for the bicycle angle ``steer`` [rad].

    Exact Ackermann about the rear-axle line: cot(d_left) = cot(steer) - W/(2L),
    cot(d_right) = cot(steer) + W/(2L), so cot d_out - cot d_in = W/L for
    either turn direction (the inner wheel is the left one in a left turn).
    """
    t = math.tan(steer)
    k = 0.5 * track_width / wheelbase
    return math.atan(t / (1.0 - k * t)), math.atan(t / (1.0 + k * t))


def bicycle_from_ackermann(
    left: float, right: float, wheelbase: float, track_width: float
) -> float:
    """Mean of the bicycle angles implied by each front wheel (inverse of ``ackermann_angles``)."""
    k = 0.5 * track_width / wheelbase
    tl, tr = math.tan(left), math.tan(right)
    return 0.5 * (math.atan(tl / (1.0 + k * tl)) + math.atan(tr / (1.0 - k * tr)))


def composite_inertia(model, data, root: str = "chassis"):
    """(mass, com [world], 3x3 inertia about com in the root body's frame) of a subtree.

    Needs kinematics (``mj_forward`` or ``mj_kinematics`` + ``mj_comPos``) on ``data``.
    Used to check that the whole car matches the preset.
    """
    import mujoco

    root_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, root)
    if root_id < 0:
        raise OptionError(f"no body named {root!r}")
    bodies = [i for i in range(model.nbody) if _descends(model, i, root_id)]
    masses = np.array([model.body_mass[i] for i in bodies])
    coms = np.array([data.xipos[i] for i in bodies])
    total = float(masses.sum())
    com = masses @ coms / total
    inertia = np.zeros((3, 3))
    for i, m, p in zip(bodies, masses, coms, strict=True):
        rot = data.ximat[i].reshape(3, 3)
        own = rot @ np.diag(model.body_inertia[i]) @ rot.T
        d = p - com
        inertia += own + m * (d @ d * np.eye(3) - np.outer(d, d))
    frame = data.xmat[root_id].reshape(3, 3)
    return total, com, frame.T @ inertia @ frame


def _descends(model, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = model.body_parentid[body]
    return root == 0


__all__ = ["CarGeometry", "ackermann_angles", "bicycle_from_ackermann", "car_geometry",
           "chassis_inertial", "composite_inertia", "corner_positions", "static_corner_loads"]
