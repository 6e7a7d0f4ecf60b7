"""Our own MJCF race car, generated from a :class:`~forceinv.params.VehicleParams` preset.

The scene (thesis sec. 8.1: 6-DOF free joint, per-wheel suspension,
six-dimensional frictional contact, 4 ms timestep) is::

    world
      ground            plane, visual only: tires touch it through explicit <pair>s
      patch_<name>      thin boxes marking low-friction patches (visual only; the
                        plant switches the tire friction when a wheel is inside)
      chassis           free joint; body origin = the car's CG at ride height (site "cg")
        wheel_fl, wheel_fr   joints in this order: suspension (slide z), steer (hinge z),
                             spin (hinge y)
        wheel_rl, wheel_rr   suspension (slide z), spin (hinge y)

ISO axes: x forward, y left, z up.  Names of every body, joint, geom, site,
actuator, sensor and contact pair are fixed (see ``CORNERS`` and the helpers
below) and the plant looks them up by name, never by index.

Mass properties.  The *whole* car (chassis + four wheels) has the preset's
mass, its CG at (x = 0 between the axles at a behind the front axle, z =
cg_height above the ground) and, about that CG, the preset's roll and yaw
inertias (pitch inertia defaults to the yaw inertia: the preset has none).
The chassis inertial is what is left after the wheels (mass, spin and
diametral inertia, parallel-axis terms) are taken out; its COM sits a little
off the CG to compensate for the wheels, and its inertia tensor gets the
resulting products of inertia (``fullinertia``).

Suspension.  One vertical slide joint per corner with a linear spring and
damper.  A roll angle phi deflects the two corners of an axle by +-(W/2) phi,
so one axle gives a roll moment 2 k (W/2)^2 phi = k W^2/2 phi and the two axles
together k W^2 phi.  Equal springs on all four corners therefore reproduce the
preset's roll stiffness with ``k = K_phi / W^2`` per corner (and ``c = D_phi /
W^2`` for the damping).  The roll centre of a slide-joint suspension is at the
ground, as in the enhanced model's roll layer.  ``springref`` preloads each
spring with its corner's static sprung load, so the car sits level at its
ride height with every slide joint at 0 (the plant additionally takes out the
~mm static tire penetration of the soft contact).

Steering.  Each front wheel has its own steer hinge driven by its own
position servo (critically damped, natural frequency ``steer_servo_frequency``,
stiff enough that the largest torsional contact torque moves the wheel by at
most 0.2 mrad; an ``armature`` on the steer hinge stands for the steering
system's inertia); the plant sets the two servo targets to the exact
Ackermann angles of the lagged bicycle angle (``ackermann_angles``:
cot d_out - cot d_in = W/L).

Drive.  A torque motor on each spin hinge; the plant splits the drive force
``drive_split`` front / rear and equally left / right (an open differential).
Brakes are the spin hinges' dry friction (``frictionloss``), which the plant
sets per step from the brake and handbrake channels (see
:mod:`forceinv.plants.mujoco.plant`); the MJCF itself carries none.

Tires.  Ellipsoids with semi-axes (R, w/2, R): a body of revolution about the
axle, so spinning does not change the shape and the plane contact is a single
point under the hub (on the steer axis, so tire forces load no steer servo).
Contact is ``condim=6`` (tangential, torsional and rolling friction) on an
elliptic cone with sliding friction ``mu`` (the run's plant friction, default
1.0 as in thesis sec. 8.7), torsional friction 0.01 R and rolling friction
1e-4 R (MuJoCo's defaults are for metre-sized objects; on a 4 cm F1TENTH
wheel they would bend the steering), explicit ``<pair>``s between each tire
and the ground (nothing else collides), solref 0.02 s and a flat solimp 0.95
(constant softness, so the static tire penetration, ~0.7 mm, is known).  How
the tangential forces depend on slip is set by the contact's
``solreffriction``; see :mod:`forceinv.plants.mujoco.plant`.  Low-friction
patches are visual boxes: the plant switches each tire's pair friction while
the wheel is inside one (as the thesis' ``race_car_env`` did for its "ice" and
"oil" zones), so a tire never touches two surfaces at once.

Solver.  ``implicitfast``: velocity-dependent forces (the suspension dampers,
the steer servos' damping) are integrated implicitly, which keeps the stiff
servos and dampers stable at 4 ms; it costs one dynamics evaluation per step
(RK4 costs four, buys nothing across the non-smooth contact, and falls back to
Euler under the mj_step1/mj_step2 split the plant uses to read fresh
sensors).  Newton solver (50 iterations, tolerance 1e-10), elliptic cones
(needed for solreffriction and for a round friction circle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from forceinv.errors import OptionError
from forceinv.params import GRAVITY, VehicleParams

CORNERS = ("fl", "fr", "rl", "rr")
"""Corner order used everywhere in the MuJoCo plant (front-left, front-right,
rear-left, rear-right)."""
FRONT = ("fl", "fr")

TIMESTEP = 0.004
"""Thesis sec. 8.1: the MuJoCo timestep is 4 ms."""

TORSIONAL_FRICTION = 0.01
"""Torsional (spin about the contact normal) friction, as a fraction of the wheel radius."""
ROLLING_FRICTION = 0.0001
"""Rolling friction, as a fraction of the wheel radius (rolling-resistance coefficient 1e-4)."""


def body_name(corner: str) -> str:
    return f"wheel_{corner}"


def joint_name(kind: str, corner: str) -> str:
    """``kind`` is one of "suspension", "steer", "spin"."""
    return f"{kind}_{corner}"


def tire_name(corner: str) -> str:
    return f"tire_{corner}"


def pair_name(corner: str) -> str:
    return f"contact_{corner}"


@dataclass(frozen=True)
class FrictionPatch:
    """An axis-aligned low-friction rectangle on the ground ("ice", "oil", ...).

    ``x``, ``y`` is the centre in the world frame [m]; ``size_x``, ``size_y``
    are the patch's full side lengths [m] (not MuJoCo half-sizes); ``mu`` is
    the tire-road friction coefficient inside it.
    """

    name: str
    x: float
    y: float
    size_x: float
    size_y: float
    mu: float

    def __post_init__(self) -> None:
        if not self.name or not all(c.isalnum() or c in "_-" for c in self.name):
            raise OptionError(f"invalid patch name {self.name!r}: use letters, digits, '_' or '-'")
        for field in ("x", "y", "size_x", "size_y", "mu"):
            value = getattr(self, field)
            if not math.isfinite(value):
                raise OptionError(f"invalid patch {self.name!r}: {field}={value!r} must be finite")
        if self.size_x <= 0 or self.size_y <= 0:
            raise OptionError(f"invalid patch {self.name!r}: sizes must be > 0 m")
        if not 0.0 < self.mu <= 3.0:
            raise OptionError(f"invalid patch {self.name!r}: mu={self.mu!r} must lie in (0, 3]")

    def contains(self, x: float, y: float) -> bool:
        return abs(x - self.x) <= 0.5 * self.size_x and abs(y - self.y) <= 0.5 * self.size_y


def as_patches(patches) -> tuple[FrictionPatch, ...]:
    """``FrictionPatch`` objects or ``(name, x, y, size_x, size_y, mu)`` tuples -> patches."""
    result = []
    for patch in patches or ():
        if not isinstance(patch, FrictionPatch):
            try:
                name, x, y, size_x, size_y, mu = patch
            except (TypeError, ValueError):
                raise OptionError(
                    f"invalid patch {patch!r}: expected (name, x, y, size_x, size_y, mu)"
                ) from None
            patch = FrictionPatch(
                str(name), float(x), float(y), float(size_x), float(size_y), float(mu)
            )
        result.append(patch)
    names = [p.name for p in result]
    if len(set(names)) != len(names):
        raise OptionError(f"patch names must be unique, got {names}")
    return tuple(result)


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
    * per-corner spring k = K_phi / W^2 and damper c = D_phi / W^2 (module docstring);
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


def _f(x: float) -> str:
    return repr(float(x))


def _v(values) -> str:
    return " ".join(_f(v) for v in values)


def build_mjcf(
    params: VehicleParams,
    *,
    mu: float = 1.0,
    patches=None,
    timestep: float = TIMESTEP,
    geometry: CarGeometry | None = None,
    sensors=None,
    arena=None,
) -> str:
    """The MJCF text of the car on a flat ground with sliding friction ``mu``.

    ``patches``: :class:`FrictionPatch` objects or ``(name, x, y, size_x,
    size_y, mu)`` tuples, drawn as thin visual boxes named ``patch_<name>``.
    The file loads on its own (``mujoco.MjModel.from_xml_string``) with
    MuJoCo's default soft tangential contact; :class:`MujocoPlant` adds the
    run-time parts (tire law, patch friction, drive, Ackermann targets).
    ``sensors`` (a :class:`~forceinv.plants.mujoco.sensors.SensorConfig`) and
    ``arena`` (an :class:`~forceinv.plants.mujoco.arena.Arena`) add the parts
    listed in :mod:`forceinv.plants.mujoco.scene`.
    """
    if not (0.0 < mu <= 3.0 and math.isfinite(mu)):
        raise OptionError(f"invalid mu={mu!r}: must lie in (0, 3]")
    if not (timestep > 0 and math.isfinite(timestep)):
        raise OptionError(f"invalid timestep={timestep!r}: must be > 0 s")
    g = geometry or car_geometry(params)
    patches = as_patches(patches)
    chassis_mass, chassis_com, chassis_inertia = chassis_inertial(params, g)
    positions = corner_positions(params, g)
    loads = static_corner_loads(params)
    R, w = g.wheel_radius, g.wheel_width
    k, c = g.suspension_stiffness, g.suspension_damping
    omega = g.steer_servo_frequency
    torsion, rolling = TORSIONAL_FRICTION * R, ROLLING_FRICTION * R
    # Steer servo: stiff enough that the largest torsional contact torque (mu_t F_z) deflects a
    # front wheel by at most 0.2 mrad; the inertia it acts on is the wheel's plus an armature
    # (the steering system) that puts the critically damped servo at ``omega``.
    kp = max(g.wheel_diametral_inertia * omega**2, torsion * max(mu, 1.0) * loads["fl"] / 2e-4)
    armature = kp / omega**2 - g.wheel_diametral_inertia
    kv = 2.0 * kp / omega
    steer_limit = (
        max(
            abs(a) for a in ackermann_angles(params.steer_max, params.wheelbase, params.track_width)
        )
        + 0.2
    )
    d = g.contact_impedance
    solimp = f"{_f(d)} {_f(d)} 0.001 0.5 2"
    solref = f"{_f(g.contact_timeconst)} 1"
    length = params.wheelbase + 2 * R
    body_size = (0.5 * length, 0.5 * params.track_width, 0.25 * params.cg_height)
    ixx, iyy, izz = np.diag(chassis_inertia)
    ixy, ixz, iyz = chassis_inertia[0, 1], chassis_inertia[0, 2], chassis_inertia[1, 2]
    from forceinv.plants.mujoco.scene import scene_parts

    scene = scene_parts(params, g, sensors, arena)
    car_group = scene["car_group"]  # empty for the plain car: its MJCF (and hash) stays as it was

    out = []
    add = out.append
    add(f"<mujoco model={quoteattr('forceinv_' + params.name)}>")
    add('  <compiler angle="radian" autolimits="true"/>')
    add(
        f'  <option timestep="{_f(timestep)}" gravity="0 0 {_f(-GRAVITY)}"'
        ' integrator="implicitfast"'
        ' cone="elliptic" solver="Newton" iterations="50" tolerance="1e-10"'
        f'{scene["option"]}/>'
    )
    add('  <visual><global offwidth="1280" offheight="720"/></visual>')
    add("  <asset>")
    add(
        '    <texture name="grid" type="2d" builtin="checker"'
        ' rgb1="0.3 0.32 0.34" rgb2="0.25 0.27 0.29"'
        ' width="512" height="512"/>'
    )
    add('    <material name="ground" texture="grid" texrepeat="1 1" texuniform="true"/>')
    out += scene["asset"]
    add("  </asset>")
    add("  <worldbody>")
    add('    <light name="sun" pos="0 0 50" dir="0 0 -1" directional="true"/>')
    add(
        '    <geom name="ground" type="plane" size="0 0 1" material="ground" contype="0"'
        ' conaffinity="0"/>'
    )
    for patch in patches:
        colour = "0.7 0.85 1 0.6" if "ice" in patch.name.lower() else "0.15 0.1 0.05 0.6"
        add(
            f'    <geom name="patch_{patch.name}" type="box" pos="{_v((patch.x, patch.y, 0.0005))}"'
            f' size="{_v((0.5 * patch.size_x, 0.5 * patch.size_y, 0.0005))}" rgba="{colour}"'
            ' contype="0" conaffinity="0"/>'
        )
    out += scene["world"]
    add(f'    <body name="chassis" pos="0 0 {_f(params.cg_height)}">')
    add('      <freejoint name="chassis_free"/>')
    add(
        f'      <inertial pos="{_v(chassis_com)}" mass="{_f(chassis_mass)}"'
        f' fullinertia="{_v((ixx, iyy, izz, ixy, ixz, iyz))}"/>'
    )
    add('      <site name="cg" pos="0 0 0" size="0.02"/>')
    out += scene["chassis"]
    add(
        f'      <geom name="chassis_shell" type="box" pos="0 0 {_f(0.1 * params.cg_height)}"'
        f' size="{_v(body_size)}" rgba="0.8 0.1 0.1 0.5" contype="0" conaffinity="0" mass="0"'
        f'{car_group}/>'
    )
    for corner in CORNERS:
        spring_ref = -(loads[corner] - g.wheel_mass * GRAVITY) / k
        add(f'      <body name="{body_name(corner)}" pos="{_v(positions[corner])}">')
        add(
            f'        <joint name="{joint_name("suspension", corner)}" type="slide" axis="0 0 1"'
            f' stiffness="{_f(k)}" damping="{_f(c)}" springref="{_f(spring_ref)}"'
            f' range="{_f(-g.suspension_travel)} {_f(g.suspension_travel)}"/>'
        )
        if corner in FRONT:
            add(
                f'        <joint name="{joint_name("steer", corner)}" type="hinge" axis="0 0 1"'
                f' range="{_f(-steer_limit)} {_f(steer_limit)}" armature="{_f(armature)}"/>'
            )
        add(f'        <joint name="{joint_name("spin", corner)}" type="hinge" axis="0 1 0"/>')
        add(
            f'        <inertial pos="0 0 0" mass="{_f(g.wheel_mass)}" diaginertia="'
            f'{_v((g.wheel_diametral_inertia, g.wheel_spin_inertia, g.wheel_diametral_inertia))}"/>'
        )
        add(
            f'        <geom name="{tire_name(corner)}" type="ellipsoid"'
            f' size="{_v((R, 0.5 * w, R))}"'
            f' rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0" mass="0"{car_group}/>'
        )
        add("      </body>")
    add("    </body>")
    add("  </worldbody>")
    add("  <contact>")
    for corner in CORNERS:
        add(
            f'    <pair name="{pair_name(corner)}" geom1="{tire_name(corner)}"'
            ' geom2="ground" condim="6"'
            f' friction="{_v((mu, mu, torsion, rolling, rolling))}"'
            f' solref="{solref}" solimp="{solimp}"/>'
        )
    add("  </contact>")
    add("  <actuator>")
    for corner in FRONT:
        add(
            f'    <general name="steer_servo_{corner}" joint="{joint_name("steer", corner)}"'
            f' gaintype="fixed" gainprm="{_f(kp)}"'
            f' biastype="affine" biasprm="0 {_f(-kp)} {_f(-kv)}"/>'
        )
    for corner in CORNERS:
        add(f'    <motor name="drive_{corner}" joint="{joint_name("spin", corner)}" gear="1"/>')
    add("  </actuator>")
    add("  <sensor>")
    add('    <framepos name="cg_pos" objtype="site" objname="cg"/>')
    add('    <framequat name="cg_quat" objtype="site" objname="cg"/>')
    add('    <velocimeter name="cg_vel" site="cg"/>')
    add('    <gyro name="cg_gyro" site="cg"/>')
    add('    <accelerometer name="cg_accel" site="cg"/>')
    for corner in FRONT:
        add(f'    <jointpos name="steer_{corner}_angle" joint="{joint_name("steer", corner)}"/>')
    for corner in CORNERS:
        add(
            f'    <jointpos name="suspension_{corner}_pos"'
            f' joint="{joint_name("suspension", corner)}"/>'
        )
        add(f'    <jointvel name="spin_{corner}_rate" joint="{joint_name("spin", corner)}"/>')
    out += scene["sensor"]
    add("  </sensor>")
    add("</mujoco>")
    return "\n".join(out) + "\n"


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
