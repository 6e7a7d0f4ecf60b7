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
from xml.sax.saxutils import quoteattr

import numpy as np

from forceinv.errors import OptionError
from forceinv.params import GRAVITY, VehicleParams
from forceinv.plants.mujoco.friction_patches import FrictionPatch, as_patches
from forceinv.plants.mujoco.geometry import (
    CarGeometry,
    ackermann_angles,
    bicycle_from_ackermann,
    car_geometry,
    chassis_inertial,
    composite_inertia,
    corner_positions,
    static_corner_loads,
)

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


__all__ = ["CORNERS", "FRONT", "ROLLING_FRICTION", "TIMESTEP", "TORSIONAL_FRICTION", "CarGeometry",
           "FrictionPatch", "ackermann_angles", "as_patches", "bicycle_from_ackermann", "body_name",
           "build_mjcf", "car_geometry", "chassis_inertial", "composite_inertia",
           "corner_positions", "joint_name", "pair_name", "static_corner_loads", "tire_name"]
