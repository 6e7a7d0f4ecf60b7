"""The MuJoCo plant: a drop-in replacement for :class:`~forceinv.plants.ModelPlant`.

``MujocoPlant(params).reset(observation)`` places the car; ``step(command,
dt)`` applies a :class:`~forceinv.control.base.Command` (road-wheel bicycle
steer [rad], drive force [N]) for ``dt`` and returns the new
:class:`~forceinv.control.base.Observation`, so
``forceinv.sim.rollout.rollout(MujocoPlant(params), controller, path, params)``
works unchanged.

Actuation (as ModelPlant).  The steer command is clipped to +-steer_max and
passes a first-order lag, then the two front steer servos are sent the exact
Ackermann angles of the lagged bicycle angle.  The lag's time constant is
``steer_lag`` minus the servo's own mean delay 2/omega, so command-to-wheel has
about the preset's ``steer_lag`` in total.  The drive force is clipped to
m [accel_min, accel_max] (the upper bound lowered above the preset's
``accel_switch_speed``, :mod:`forceinv.vehicle.drive_limit`, at the v_x of the
start of the step) and becomes wheel torques F R (``drive_split`` to the
front axle, the rest to the rear, equal left/right: an open differential);
negative forces brake through the same motors (and, as in ModelPlant, would
reverse a stopped car).  Aero drag 0.5 rho C_d A v_x|v_x| and the preset's
rolling resistance act at the CG as an external force.

Brakes.  ``Command.brake`` b puts a brake torque on every wheel's spin hinge:
b ``brake_force_max`` R split ``brake_bias`` to the front axle and the rest to
the rear, equal left/right (R the rolling radius, so an unlocked car brakes
with the force the model brakes with); ``Command.handbrake`` h adds
h ``handbrake_torque`` / 2 on each rear hinge.  Each torque is the hinge's
dry friction (MuJoCo's ``frictionloss``, set per step on the spin dof): a
constraint that opposes the wheel's spin with at most that torque, so a brake
never spins a wheel backwards and holds a stopped car.  The constraint is soft
(``BRAKE_SOLREF``, ``BRAKE_SOLIMP``): below the torque limit it acts as a stiff
damper on the spin, which smooths the torque through zero spin.  Wheel spin is
a real degree of freedom: when the brake torque is larger than the torque the
road can put back through the tire (mu F_z R), the wheel stops turning and the
tire slides on its friction circle.  Locking emerges from the contact.

A sliding tire on MuJoCo's soft elliptic cone.  A tangential row asks for the
reference acceleration B |v_t| (v_t the contact's slip velocity); when that is
far more than its friction limit produces, (A + R) mu f_n (A the row's inverse
inertia), the solver raises the normal force to widen the cone, and a tire
that slides fast (a locked wheel at road speed) is pushed off the ground and
hops.  While any brake is on, each tire's tangential damping B is therefore
capped before every constraint build so that B |v_t| is at most
``SLIDING_DEMAND`` (A + R) mu F_z (F_z the tire's last load, or its static
one while it is off the ground): a rolling tire, whose demand is below the
cap, is untouched, and a sliding one still saturates on its friction circle,
with far less of the spurious lift (a locked wheel still leaves the ground for
a step now and then, but it stays locked instead of spinning up at every
landing).  With the brakes released the tires are as without brakes.  A new
brake value rebuilds the step's constraints (one extra ``mj_step1``); with
b = h = 0 nothing is added and the plant steps exactly as without brakes.

How MuJoCo makes a tire force.  Tangential contact friction is a soft
constraint.  Inside the friction cone each tangential row obeys
``R f = -B v - J qacc``: v the contact-point slip velocity, B the rows'
reference damping (``solref``/``solreffriction``) and R their regulariser,
``R = (1-d)/d * diagApprox / impratio`` (d the impedance ``solimp``, diagApprox
the contact's inverse weight ``body_invweight0``).  Writing ``J qacc = dv/dt -
b`` with ``b = (dJ/dt) qvel``, a contact behaves like a slip damper
``c = B / R`` with a relaxation time 1/B and a bias force ``b / R``; for a
rolling, yawing wheel ``b`` is about ``-r V`` sideways (r the yaw rate, V the
rolling speed), a phantom inertia 1/R per tire that needs centripetal force.
A tire rolling at V with slip angle alpha slips sideways at V tan(alpha), so
its cornering stiffness is ``c V``; the elliptic cone caps the force at
mu F_z (a friction circle).

``tire="contact"`` (default): MuJoCo's own contact softness (solref 0.02 s,
solimp 0.95).  c is constant, 2/(0.02 (1-d) diagApprox): ~2.1e5 N s/m per
thesis-sedan tire (tangent cornering stiffness 1.7e6 N/rad at 8 m/s, ~40x the
preset's 4e4 per tire) and ~490 N s/m per F1TENTH tire (~30x at 3 m/s): the
tires are nearly kinematic until they reach the friction circle, then slide
(Coulomb).  The bias adds the same slip r/B (B = 105 1/s) to every tire, which
shifts the body slip angle by ~r/105 but leaves the yaw response alone (the
secant stiffness F_y/alpha of an axle is then ~6x the preset's).

``tire="calibrated"``: the preset's linear tire on MuJoCo's contact.
Before every MuJoCo step each tire's ``solreffriction`` (direct form) is set so
``c = C / V``, C the preset's per-tire cornering stiffness (half the axle
value), load-sensitive ``C (F_z/F_z0)^(1-p)`` with p = ``load_exponent`` if
``load_sensitive``.  ``impratio`` is lowered (to ~0.05) so the phantom
inertia 1/R is a quarter of the static corner mass, and the bias force is
cancelled by an applied generalised force ``-J^T P b / R`` (P the ground-plane
projector, b from ``mj_jacDot`` corrected for the contact point's own motion
over the tire), faded out between 0.7 and 0.95 of the friction circle so the
net force stays within mu F_z.  The result is linear in slip angle and slip
ratio (longitudinal stiffness = C) up to the friction circle, with a
relaxation length V^2 / (C R) (0.15 m for the sedan at 8 m/s); the steady
circle reproduces the preset's axle stiffnesses within 1 %.  Below
``floor_speed`` the stiffness falls off as ``max_viscous * V``: the wheel-spin
row (small spin inertia, stiff damper) is explicit in the damping and goes
unstable above h A c R / (A + R) ~ 1, so c is capped at half that
(``floor_speed`` ~3 m/s for the thesis sedan, ~1.4 m/s for the F1TENTH car
at 4 ms; ``substeps=2`` halves it).

Sensors (framepos/framequat/velocimeter/gyro on the "cg" site, steer joint
angles) are read by name after ``mj_step1``, so every observation is of the
current state.  Velocities are reported in the heading (yaw-only) frame: the
horizontal CG velocity rotated by -yaw, and yaw_rate = d(yaw)/dt; they equal
the chassis-frame values to second order in roll and pitch.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from forceinv.errors import CommandError, ContractError, ObservationError, OptionError
from forceinv.interfaces import Command, Observation, check_channel
from forceinv.params import GRAVITY, VehicleParams
from forceinv.plants.mujoco import arena as arena_module
from forceinv.plants.mujoco import mjcf, scene
from forceinv.plants.mujoco import sensors as sensor_module
from forceinv.plants.mujoco.mjcf import CORNERS, FRONT
from forceinv.vehicle import parameter_vector
from forceinv.vehicle.drive_limit import limit_drive_force_packed
from forceinv.vehicle.resistance import resistance_force

TIRE_MODELS = ("contact", "calibrated")
PHANTOM_MASS_SHARE = 0.25
"""Calibrated tires: the contact's phantom inertia 1/R as a share of the static corner mass."""
STABILITY_FACTOR = 0.5
"""Calibrated tires: bound on h A c R / (A + R) for every tangential contact row."""
FADE_START, FADE_END = 0.7, 0.95
"""Calibrated tires: the bias compensation is full while a tire's constraint force is below
FADE_START mu F_z and off above FADE_END mu F_z (linear in between)."""
BRAKE_SOLREF = 2.0
"""Time constant of the brake (spin-hinge frictionloss) constraint, in MuJoCo timesteps
(2 is the smallest MuJoCo accepts), damping ratio 1."""
BRAKE_SOLIMP = (0.99, 0.99, 0.001, 0.5, 2.0)
"""Impedance of the brake constraint: near-hard, so a locked wheel creeps little."""
SLIDING_DEMAND = 1.0
"""Braked car: a tire's tangential reference acceleration B |v_t| is capped at this many times
(A + R) mu F_z, the acceleration its friction limit mu F_z produces (module docstring)."""
_BAD_STATE_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                       mujoco.mjtWarning.mjWARN_BADQACC)


def _lookup(model, obj, name: str) -> int:
    index = mujoco.mj_name2id(model, obj, name)
    if index < 0:
        raise RuntimeError(f"MuJoCo model has no {obj.name[6:].lower()} named {name!r}")
    return index


def _quat_to_matrix(w, x, y, z):
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _yaw_roll_quat(yaw: float, roll: float):
    """Quaternion (w, x, y, z) of R = Rz(yaw) Rx(roll)."""
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    return (cy * cr, cy * sr, sy * sr, sy * cr)


class MujocoPlant:
    """The MJCF race car of :mod:`forceinv.plants.mujoco.mjcf` stepped by MuJoCo.

    ``mu`` is the plant's tire-road friction (thesis sec. 8.7 holds it at 1.0,
    independent of the preset's mu, which is the controller's assumption);
    ``patches`` are low-friction rectangles ``(name, x, y, size_x, size_y, mu)``
    (full side lengths, see :class:`~forceinv.plants.mujoco.mjcf.FrictionPatch`);
    ``dt`` is the control interval and ``dt / substeps`` the MuJoCo timestep;
    ``tire`` is ``"contact"`` or ``"calibrated"`` (module docstring);
    ``sensors`` and ``arena`` add the sensors of :mod:`.sensors` (read with
    ``plant.sensors.pop()``) and the walls of :mod:`.arena`;
    ``boundary_contact`` is True once the car has touched a wall since reset.
    """

    def __init__(self, params: VehicleParams, mu: float = 1.0, dt: float = 0.004,
                 patches=None, substeps: int = 1, *, tire: str = "contact",
                 load_sensitive: bool = True, geometry: mjcf.CarGeometry | None = None,
                 sensors=None, arena=None):
        """Build the MJCF car for ``params`` and load it into MuJoCo.

        Parameters
        ----------
        params : VehicleParams
            The simulated car.
        mu : float, default 1.0
            The plant's tire-road friction (thesis sec. 8.7 holds it at 1.0,
            independent of the preset's mu, which is the controller's assumption).
        dt : float, default 0.004
            [s] Control interval, used when :meth:`step` is given none.
        patches : sequence or None, default None
            Low-friction rectangles ``(name, x, y, size_x, size_y, mu)`` (full
            side lengths, see :class:`~forceinv.plants.mujoco.mjcf.FrictionPatch`).
        substeps : int, default 1
            MuJoCo steps per ``dt``: the MuJoCo timestep is ``dt / substeps``.
        tire : str, default "contact"
            ``"contact"`` (MuJoCo's soft contact) or ``"calibrated"`` (see the
            module docstring).
        load_sensitive : bool, default True
            With ``tire="calibrated"``: scale each tire's cornering stiffness
            with its normal load, ``C (F_z/F_z0)^(1-p)`` (module docstring).
        geometry : CarGeometry or None, default None
            Wheels, suspension, servos and contact settings beyond the preset;
            None derives them from ``params``.
        sensors : SensorConfig, mapping, True or None, default None
            The sensors to carry (:mod:`forceinv.plants.mujoco.sensors`; True:
            the defaults); read them with ``plant.sensors.pop()`` after a step.
        arena : Arena, track, list of polygons, ("room", length, width) or None
            Walls and tag boards (:mod:`forceinv.plants.mujoco.arena`); touching
            one sets :attr:`boundary_contact`.

        Raises
        ------
        OptionError
            When ``dt``, ``substeps``, ``tire``, ``mu``, a patch, a sensor option
            or an arena polygon is invalid.
        PathError
            When ``arena`` is a track without boundary widths.
        """
        if not (dt > 0 and math.isfinite(dt)):
            raise OptionError(f"invalid dt={dt!r}: must be a positive number of seconds")
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise OptionError(f"invalid substeps={substeps!r}: must be an integer >= 1")
        if tire not in TIRE_MODELS:
            raise OptionError(f"unknown tire={tire!r}; choose one of {', '.join(TIRE_MODELS)}")
        self.params = params
        self.dt = dt
        self.substeps = int(substeps)
        self.timestep = dt / self.substeps
        self.tire = tire
        self.load_sensitive = load_sensitive
        self.geometry = geometry or mjcf.car_geometry(params)
        self.patches = mjcf.as_patches(patches)
        self._mu = float(mu)
        self._limits = parameter_vector.pack(params)  # read by the drive limit only
        self.arena = arena_module.as_arena(arena)
        sensor_config = (None if sensors is None or sensors is False
                         else sensor_module.SensorConfig.from_options(sensors))
        self.tag_height = scene.tag_height(sensor_config, params)
        self.xml = mjcf.build_mjcf(params, mu=mu, patches=self.patches, timestep=self.timestep,
                                   geometry=self.geometry, sensors=sensor_config,
                                   arena=self.arena)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._bind_names()
        self._derive_constants()
        self.boundary_contact = False
        self._touch = None
        if self.arena is not None:
            self.arena.upload_textures(self.model)
            touch = _lookup(self.model, mujoco.mjtObj.mjOBJ_SENSOR, "bumper_touch")
            self._touch = int(self.model.sensor_adr[touch])
        self.sensors = (None if sensor_config is None
                        else sensor_module.SensorSuite(self, sensor_config))
        self.steer = 0.0  # lagged bicycle steer angle (plant-side lag state)
        self.time = 0.0
        self._ready = False

    # ------------------------------------------------------------------ setup
    def _bind_names(self) -> None:
        m, obj = self.model, mujoco.mjtObj
        self.chassis_id = _lookup(m, obj.mjOBJ_BODY, "chassis")
        self.cg_site = _lookup(m, obj.mjOBJ_SITE, "cg")
        free = _lookup(m, obj.mjOBJ_JOINT, "chassis_free")
        self._free_qpos = int(m.jnt_qposadr[free])
        self._free_qvel = int(m.jnt_dofadr[free])
        self.wheel_ids = [_lookup(m, obj.mjOBJ_BODY, mjcf.body_name(c)) for c in CORNERS]
        self.tire_geoms = [_lookup(m, obj.mjOBJ_GEOM, mjcf.tire_name(c)) for c in CORNERS]
        self.pair_ids = [_lookup(m, obj.mjOBJ_PAIR, mjcf.pair_name(c)) for c in CORNERS]

        def joint(kind, corner):
            return _lookup(m, obj.mjOBJ_JOINT, mjcf.joint_name(kind, corner))

        self._suspension_qpos = [int(m.jnt_qposadr[joint("suspension", c)]) for c in CORNERS]
        self._spin_qvel = [int(m.jnt_dofadr[joint("spin", c)]) for c in CORNERS]
        self._steer_qpos = [int(m.jnt_qposadr[joint("steer", c)]) for c in FRONT]
        self._steer_servo = [_lookup(m, obj.mjOBJ_ACTUATOR, f"steer_servo_{c}") for c in FRONT]
        self._drive = [_lookup(m, obj.mjOBJ_ACTUATOR, f"drive_{c}") for c in CORNERS]

        def sensor(name):
            index = _lookup(m, obj.mjOBJ_SENSOR, name)
            adr = int(m.sensor_adr[index])
            return slice(adr, adr + int(m.sensor_dim[index]))

        self._s_pos = sensor("cg_pos")
        self._s_quat = sensor("cg_quat")
        self._s_vel = sensor("cg_vel")
        self._s_gyro = sensor("cg_gyro")
        self._s_steer = [sensor(f"steer_{c}_angle") for c in FRONT]
        self._geom_corner = {g: i for i, g in enumerate(self.tire_geoms)}

    def _derive_constants(self) -> None:
        p, g, m = self.params, self.geometry, self.model
        d = g.contact_impedance
        # Inverse weight of each tire contact (wheel body + the static world).
        self._contact_weight = np.array([m.body_invweight0[w, 0] for w in self.wheel_ids])
        loads = mjcf.static_corner_loads(p)
        self.static_loads = np.array([loads[c] for c in CORNERS])
        # Static penetration of the soft normal contact: f = -pos / ((1-d) diagApprox tc^2).
        self.static_penetration = (self.static_loads * (1 - d) * self._contact_weight
                                   * g.contact_timeconst ** 2)
        # Re-preload the springs so that equilibrium is at slide = -penetration (chassis at
        # ride height).
        for i in range(4):
            sprung = self.static_loads[i] - g.wheel_mass * GRAVITY
            m.qpos_spring[self._suspension_qpos[i]] = (
                -sprung / g.suspension_stiffness - self.static_penetration[i]
            )
        self.rolling_radius = g.wheel_radius - 0.5 * self.static_penetration
        self.corner_xy = np.array([mjcf.corner_positions(p, g)[c][:2] for c in CORNERS])
        t = p.tire
        self.cornering_stiffness = np.array(
            [0.5 * t.cornering_stiffness_front] * 2 + [0.5 * t.cornering_stiffness_rear] * 2
        )
        self._load_power = 1.0 - t.load_exponent
        if self.tire == "calibrated":
            # Phantom inertia 1/R = PHANTOM_MASS_SHARE x static corner mass (R = R0 / impratio).
            normal_regulariser = (1 - d) / d * self._contact_weight
            corner_mass = self.static_loads / GRAVITY
            m.opt.impratio = float(np.mean(normal_regulariser * PHANTOM_MASS_SHARE * corner_mass))
        self._impratio = float(m.opt.impratio)
        self.friction_regulariser = (1 - d) / d * self._contact_weight / self._impratio
        inverse_mass = self._contact_inverse_mass()
        r = self.friction_regulariser
        self.max_viscous = (
            STABILITY_FACTOR * (inverse_mass + r) / (self.timestep * inverse_mass * r)
        )
        self.floor_speed = self.cornering_stiffness / self.max_viscous
        self._lag = max(p.steer_lag - g.steer_servo_delay, 0.0)
        self._cg_from_com = tuple(-float(v) for v in m.body_ipos[self.chassis_id])  # chassis frame
        self._torque_share = (
            np.array([0.5 * p.drive_split] * 2 + [0.5 * (1 - p.drive_split)] * 2)
            * self.rolling_radius
        )
        self._friction = np.full(4, self._mu)
        self._saturation = np.zeros(4)
        self._loads = self.static_loads.copy()
        self._compensation = np.zeros((4, 2))
        # Brakes: torque per unit brake (bias, R) and handbrake on the spin hinges.
        bias = p.brake_bias
        self._brake_torque_share = (
            np.array([0.5 * bias] * 2 + [0.5 * (1.0 - bias)] * 2)
            * p.brake_force_limit * self.rolling_radius
        )
        self._handbrake_torque_share = np.array([0.0, 0.0, 0.5, 0.5]) * p.handbrake_torque_limit
        for dof in self._spin_qvel:
            m.dof_solref[dof] = (BRAKE_SOLREF * self.timestep, 1.0)
            m.dof_solimp[dof] = BRAKE_SOLIMP
        self._brake_torques = np.zeros(4)
        self._contact_solreffriction = [m.pair_solreffriction[pair].copy()
                                        for pair in self.pair_ids]
        nv = m.nv
        self._jacp, self._jacr = np.zeros((3, nv)), np.zeros((3, nv))
        self._jacp_dot, self._jacr_dot = np.zeros((3, nv)), np.zeros((3, nv))

    def _contact_inverse_mass(self) -> np.ndarray:
        """Largest horizontal inverse inertia J M^-1 J' at each tire contact (car at rest)."""
        m = self.model
        data = mujoco.MjData(m)
        mujoco.mj_forward(m, data)
        result = np.empty(4)
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        solved = np.zeros((2, m.nv))
        for i, body in enumerate(self.wheel_ids):
            point = data.xpos[body] - np.array([0.0, 0.0, self.geometry.wheel_radius])
            mujoco.mj_jac(m, data, jacp, jacr, point, body)
            horizontal = np.ascontiguousarray(jacp[:2])
            mujoco.mj_solveM(m, data, solved, horizontal)
            result[i] = np.linalg.eigvalsh(horizontal @ solved.T).max()
        return result

    @property
    def mu(self) -> float:
        """The plant's (ground) friction coefficient."""
        return self._mu

    # ------------------------------------------------------------ interface
    def saturate(self, command: Command) -> tuple[float, float]:
        """``command`` clipped to +-steer_max and to the drive limit at the current v_x
        (m [accel_min, accel_max], lowered above ``accel_switch_speed``): (steer, force)."""
        p = self.params
        steer = min(max(command.steer, -p.steer_max), p.steer_max)
        force = command.drive_force
        if not math.isnan(force):
            force = limit_drive_force_packed(self._chassis_state()[3], force, self._limits)
        if not (math.isfinite(steer) and math.isfinite(force)):
            raise CommandError(f"non-finite command {command}")
        return steer, force

    def brake_torques(self, command: Command) -> np.ndarray:
        """The brake torque limit [N m] on each spin hinge (fl, fr, rl, rr) for ``command``.

        Parameters
        ----------
        command : Command
            Its ``brake`` and ``handbrake`` (0 when it has none).

        Returns
        -------
        numpy.ndarray
            b ``brake_force_max`` R by ``brake_bias`` and axle side, plus h
            ``handbrake_torque`` / 2 on each rear wheel.

        Raises
        ------
        CommandError
            When the brake or handbrake is not a number in [0, 1] (NaN included).
        """
        brake = check_channel("brake", getattr(command, "brake", 0.0))
        handbrake = check_channel("handbrake", getattr(command, "handbrake", 0.0))
        return brake * self._brake_torque_share + handbrake * self._handbrake_torque_share

    def _set_brake_torques(self, torques: np.ndarray) -> None:
        m = self.model
        for dof, torque in zip(self._spin_qvel, torques, strict=True):
            m.dof_frictionloss[dof] = torque
        self._brake_torques = np.array(torques, dtype=float)

    @property
    def _braking(self) -> bool:
        return bool(np.any(self._brake_torques > 0.0))

    def _cap_sliding_tires(self) -> None:
        """Cap each tire's tangential reference acceleration at SLIDING_DEMAND (A + R) mu F_z.

        Runs where :meth:`_update_tires` runs (after it), so the next constraint build uses
        it; A and R are the tire's tangential row of the last build, v_t its contact point's
        velocity now (the wheel's material point at the contact, in the contact frame).  A
        tire off the ground keeps its last setting, so it lands with the damping it slid with.
        """
        m, d = self.model, self.data
        impedance = self.geometry.contact_impedance
        capped = set()
        for k in range(d.ncon):
            geoms = d.contact.geom[k]
            corner = self._geom_corner.get(int(geoms[0]), self._geom_corner.get(int(geoms[1])))
            adr = int(d.contact.efc_address[k])
            if corner is None or adr < 0 or corner in capped:
                continue
            capped.add(corner)
            pair = self.pair_ids[corner]
            if self.tire == "contact":
                m.pair_solreffriction[pair] = self._contact_solreffriction[corner]
            mujoco.mj_jac(m, d, self._jacp, None, d.contact.pos[k], self.wheel_ids[corner])
            velocity = self._jacp @ d.qvel
            frame = d.contact.frame[k]
            slip = math.hypot(frame[3:6] @ velocity, frame[6:9] @ velocity)
            load = self._loads[corner] if self._loads[corner] > 0.0 else self.static_loads[corner]
            cap = (SLIDING_DEMAND * (d.efc_diagA[adr + 1] + d.efc_R[adr + 1])
                   * self._friction[corner] * load / max(slip, 1e-9))
            if cap < self._friction_damping(pair):
                m.pair_solreffriction[pair, 0] = 0.0
                m.pair_solreffriction[pair, 1] = -cap * impedance

    def _friction_damping(self, pair: int) -> float:
        """B of a contact pair's tangential rows as now set (direct form: -solreffriction[1]/d)."""
        m, impedance = self.model, self.geometry.contact_impedance
        ref = m.pair_solreffriction[pair]
        if ref[0] == 0 and ref[1] == 0:
            ref = m.pair_solref[pair]
        if ref[1] > 0:
            return 2.0 / (impedance * max(ref[0], 2 * self.timestep))
        return -ref[1] / impedance

    def _release_sliding_cap(self) -> None:
        """Brakes released: every tire's contact damping as without brakes."""
        if self.tire == "calibrated":
            self._update_tires()
        else:
            for pair, ref in zip(self.pair_ids, self._contact_solreffriction, strict=True):
                self.model.pair_solreffriction[pair] = ref

    def wheel_spin_rates(self) -> np.ndarray:
        """Wheel spin rates [rad/s] (fl, fr, rl, rr), positive rolling forwards."""
        return np.array([self.data.qvel[dof] for dof in self._spin_qvel])

    def reset(self, initial: Observation) -> Observation:
        """Place the car at ``initial`` and return what it observes there.

        CG pose (at ride height), body velocities, steer (both front wheels
        at its Ackermann angles), roll; every wheel spinning at its rolling
        speed, the suspension at static equilibrium (springs preloaded; with
        a non-zero roll the wheels are put on the ground and the suspension
        starts from there).

        Parameters
        ----------
        initial : Observation
            Time, pose, body velocities, road-wheel steer and roll to start from.

        Returns
        -------
        Observation
            The plant's observation after placing the car.

        Raises
        ------
        ObservationError
            When ``initial`` has a non-finite field.
        """
        if not initial.is_finite():
            raise ObservationError(f"initial observation has non-finite values: {initial}")
        m, d, p = self.model, self.data, self.params
        mujoco.mj_resetData(m, d)
        self._set_brake_torques(np.zeros(4))  # brakes released
        for pair, ref in zip(self.pair_ids, self._contact_solreffriction, strict=True):
            m.pair_solreffriction[pair] = ref  # (calibrated tires are rewritten below)
        steer = min(max(initial.steer, -p.steer_max), p.steer_max)
        qa, qv = self._free_qpos, self._free_qvel
        quat = _yaw_roll_quat(initial.yaw, initial.roll)
        d.qpos[qa : qa + 3] = (initial.x, initial.y, p.cg_height)
        d.qpos[qa + 3 : qa + 7] = quat
        rot = np.array(_quat_to_matrix(*quat))
        c, s = math.cos(initial.yaw), math.sin(initial.yaw)
        d.qvel[qv : qv + 3] = (
            c * initial.v_x - s * initial.v_y,
            s * initial.v_x + c * initial.v_y,
            0.0,
        )
        d.qvel[qv + 3 : qv + 6] = rot.T @ np.array([0.0, 0.0, initial.yaw_rate])
        positions = mjcf.corner_positions(p, self.geometry)
        for i, corner in enumerate(CORNERS):
            hub = p.cg_height + rot[2] @ positions[corner]
            target = self.geometry.wheel_radius - self.static_penetration[i]
            d.qpos[self._suspension_qpos[i]] = (target - hub) / rot[2, 2]
        angles = mjcf.ackermann_angles(steer, p.wheelbase, p.track_width)
        for adr, angle, servo in zip(self._steer_qpos, angles, self._steer_servo, strict=True):
            d.qpos[adr] = angle
            d.ctrl[servo] = angle
        wheel_steer = (angles[0], angles[1], 0.0, 0.0)
        for i in range(4):
            x_i, y_i = self.corner_xy[i]
            v_long = initial.v_x - initial.yaw_rate * y_i
            v_lat = initial.v_y + initial.yaw_rate * x_i
            v_roll = v_long * math.cos(wheel_steer[i]) + v_lat * math.sin(wheel_steer[i])
            d.qvel[self._spin_qvel[i]] = v_roll / self.rolling_radius[i]
        self.steer = steer
        self.time = initial.time
        d.time = initial.time
        self._loads = self.static_loads.copy()
        self._saturation[:] = 0.0
        self._compensation[:] = 0.0
        self._friction[:] = -1.0  # force the first patch update to write every pair
        self._warnings = self._warning_count()
        self._update_tires()
        mujoco.mj_forward(m, d)
        self._read_contact_forces()
        self.boundary_contact = bool(self._touch is not None and d.sensordata[self._touch] > 0.0)
        if self.sensors is not None:
            self.sensors.reset(initial.time)
        self._ready = True
        return self.observe()

    def step(self, command: Command, dt: float | None = None) -> Observation:
        """Apply ``command`` for ``dt`` seconds and return the new observation.

        Parameters
        ----------
        command : Command
            Steer command [rad] (through the steering lag to the Ackermann
            servos) and drive force [N] (split over the driven wheels);
            both saturated to the car's limits.  Brake and handbrake (0..1)
            are friction torques on the wheel hinges (module docstring).
        dt : float or None, default None
            [s] Duration, a multiple of the MuJoCo timestep; None uses ``dt``.

        Returns
        -------
        Observation
            The state at ``time + dt``.

        Raises
        ------
        ContractError
            When called before :meth:`reset`.
        OptionError
            When ``dt`` is not a multiple of the timestep.
        CommandError
            When ``command`` has a non-finite field or a brake or handbrake
            outside [0, 1]; nothing reaches MuJoCo then.
        """
        if not self._ready:
            raise ContractError("call reset(initial_observation) before step()")
        dt = self.dt if dt is None else dt
        n = int(round(dt / self.timestep))
        if n < 1 or abs(n * self.timestep - dt) > 1e-9 * max(dt, 1.0):
            raise OptionError(
                f"dt={dt!r} must be a multiple of the MuJoCo timestep {self.timestep!r} s"
            )
        steer_cmd, force = self.saturate(command)
        brake_torques = self.brake_torques(command)
        m, d, p = self.model, self.data, self.params
        if not np.array_equal(brake_torques, self._brake_torques):
            self._set_brake_torques(brake_torques)
            if self._braking:
                self._fresh_loads()
                self._cap_sliding_tires()
            else:
                self._release_sliding_cap()
            mujoco.mj_step1(m, d)  # rebuild this step's constraints with the new brake rows
        braking = self._braking
        blend = 1.0 - math.exp(-self.timestep / self._lag) if self._lag > 0 else 1.0
        torques = force * self._torque_share
        for _ in range(n):
            self.steer += (steer_cmd - self.steer) * blend
            left, right = mjcf.ackermann_angles(self.steer, p.wheelbase, p.track_width)
            d.ctrl[self._steer_servo[0]] = left
            d.ctrl[self._steer_servo[1]] = right
            for actuator, torque in zip(self._drive, torques, strict=True):
                d.ctrl[actuator] = torque
            self._apply_resistance()
            if self.tire == "calibrated":
                self._compensate_bias()
            state_time = d.time
            mujoco.mj_step2(m, d)
            if self._touch is not None and d.sensordata[self._touch] > 0.0:
                self.boundary_contact = True  # the bumper touches a wall or a tag board
            if self.sensors is not None:  # every sensor value now belongs to state_time
                self.sensors.sample(state_time)
            if self._tires_need_state or braking:
                self._read_contact_forces()
                self._loads_stale = False
                if self._tires_need_state:
                    self._update_tires()
                if braking:
                    self._cap_sliding_tires()
            else:
                self._loads_stale = True
            mujoco.mj_step1(m, d)
        warnings = self._warning_count()
        if warnings != self._warnings or not (
            np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
        ):
            self._warnings = warnings
            self._ready = False
            raise FloatingPointError(f"MuJoCo plant state became invalid at t={self.time:.3f} s")
        self.time += dt
        return self.observe()

    def observe(self) -> Observation:
        """The current state (fresh sensors: the data is always after mj_step1 or mj_forward)."""
        sd = self.data.sensordata
        x, y, _ = sd[self._s_pos]
        rot = _quat_to_matrix(*sd[self._s_quat])
        v_body = sd[self._s_vel]
        w_body = sd[self._s_gyro]
        yaw = math.atan2(rot[1][0], rot[0][0])
        roll = math.atan2(rot[2][1], rot[2][2])
        pitch = -math.asin(max(-1.0, min(1.0, rot[2][0])))
        vw_x = rot[0][0] * v_body[0] + rot[0][1] * v_body[1] + rot[0][2] * v_body[2]
        vw_y = rot[1][0] * v_body[0] + rot[1][1] * v_body[1] + rot[1][2] * v_body[2]
        c, s = math.cos(yaw), math.sin(yaw)
        yaw_rate = (w_body[1] * math.sin(roll) + w_body[2] * math.cos(roll)) / max(
            math.cos(pitch), 1e-6
        )
        p = self.params
        steer = mjcf.bicycle_from_ackermann(
            float(sd[self._s_steer[0]][0]),
            float(sd[self._s_steer[1]][0]),
            p.wheelbase,
            p.track_width,
        )
        # Lateral velocity at the roll axis (the ground), the v_y of the single-track
        # models that sets the slip angles: the CG above it swings by -h * roll_rate.
        roll_rate = w_body[0] + (
            w_body[1] * math.sin(roll) + w_body[2] * math.cos(roll)
        ) * math.tan(pitch)
        v_y = -s * vw_x + c * vw_y + p.cg_height * roll_rate
        return Observation(
            time=self.time,
            x=float(x),
            y=float(y),
            yaw=yaw,
            v_x=float(c * vw_x + s * vw_y),
            v_y=float(v_y),
            yaw_rate=float(yaw_rate),
            steer=steer,
            roll=roll,
        )

    # ------------------------------------------------------------ diagnostics
    @property
    def pitch(self) -> float:
        rot = _quat_to_matrix(*self.data.sensordata[self._s_quat])
        return -math.asin(max(-1.0, min(1.0, rot[2][0])))

    @property
    def upset(self) -> bool:
        """True when the chassis is tipped past 60 degrees (rolled over)."""
        rot = _quat_to_matrix(*self.data.sensordata[self._s_quat])
        return rot[2][2] < 0.5

    @property
    def _tires_need_state(self) -> bool:
        """Calibrated tires and friction patches update every step; MuJoCo's own dry
        contact needs nothing, so the per-tire bookkeeping then waits for a diagnostic call."""
        return self.tire == "calibrated" or bool(self.patches)

    def _fresh_loads(self) -> None:
        if getattr(self, "_loads_stale", False):
            mujoco.mj_forward(self.model, self.data)  # re-solve the current contacts
            self._read_contact_forces()
            self._loads_stale = False

    def wheel_loads(self) -> np.ndarray:
        """Tire normal forces [N] (fl, fr, rl, rr) of the last solved step."""
        self._fresh_loads()
        return self._loads.copy()

    def slip_angles(self) -> np.ndarray:
        """Tire slip angles [rad] (fl, fr, rl, rr): delta_i - atan2(v_lat_i, v_long_i) at each hub.

        Positive slip gives a positive (leftward) lateral force in the linear range.
        """
        _, _, _, v_x, v_y, yaw_rate, _ = self._chassis_state()
        steer = self._wheel_steer()
        out = np.empty(4)
        for i in range(4):
            x_i, y_i = self.corner_xy[i]
            out[i] = steer[i] - math.atan2(v_y + yaw_rate * x_i, v_x - yaw_rate * y_i)
        return out

    def tire_forces(self) -> np.ndarray:
        """Ground forces on each tire in its wheel frame, rows (longitudinal, lateral, normal) [N].

        The longitudinal axis is the wheel heading (yaw + steer), lateral is
        90 degrees to its left.  Calibrated tires include the bias
        compensation (the net tire force the car feels).
        """
        self._fresh_loads()
        m, d = self.model, self.data
        world = np.zeros((4, 3))
        wrench = np.zeros(6)
        for k in range(d.ncon):
            geoms = d.contact.geom[k]
            corner = self._geom_corner.get(int(geoms[1]))
            sign = 1.0
            if corner is None:
                corner, sign = self._geom_corner.get(int(geoms[0])), -1.0
            if corner is None:
                continue
            mujoco.mj_contactForce(m, d, k, wrench)
            world[corner] += sign * (d.contact.frame[k].reshape(3, 3).T @ wrench[:3])
        world[:, :2] += self._compensation
        _, _, yaw, _, _, _, _ = self._chassis_state()
        steer = self._wheel_steer()
        out = np.empty((4, 3))
        for i in range(4):
            c, s = math.cos(yaw + steer[i]), math.sin(yaw + steer[i])
            out[i] = (
                c * world[i, 0] + s * world[i, 1],
                -s * world[i, 0] + c * world[i, 1],
                world[i, 2],
            )
        return out

    def wheel_friction(self) -> np.ndarray:
        """The friction coefficient each tire is on now (fl, fr, rl, rr)."""
        return self._friction.copy()

    def tire_viscous_coefficients(self) -> np.ndarray:
        """c = B / R [N s/m] of each tire's tangential contact rows as now set.

        A tire rolling at V then has the cornering stiffness c V [N/rad].
        """
        m, d = self.model, self.geometry.contact_impedance
        out = np.empty(4)
        for i, pair in enumerate(self.pair_ids):
            ref = m.pair_solreffriction[pair]
            if ref[0] == 0 and ref[1] == 0:
                ref = m.pair_solref[pair]
            damping = 2.0 / (d * max(ref[0], 2 * self.timestep)) if ref[1] > 0 else -ref[1] / d
            out[i] = damping / self.friction_regulariser[i]
        return out

    # ------------------------------------------------------------ internals
    def _warning_count(self) -> int:
        return sum(int(self.data.warning[w].number) for w in _BAD_STATE_WARNINGS)

    def _read_contact_forces(self) -> None:
        """Normal loads and friction use |f_t| / (mu f_n) per tire (valid right after a solve)."""
        d = self.data
        loads = np.zeros(4)
        saturation = np.zeros(4)
        if d.ncon:
            geoms = d.contact.geom
            addresses = d.contact.efc_address
            for k in range(d.ncon):
                corner = self._geom_corner.get(
                    int(geoms[k, 0]), self._geom_corner.get(int(geoms[k, 1]))
                )
                adr = int(addresses[k])
                if corner is None or adr < 0:
                    continue
                f = d.efc_force[adr : adr + 3]
                loads[corner] += f[0]
                if f[0] > 0:
                    saturation[corner] = math.hypot(f[1], f[2]) / (self._friction[corner] * f[0])
        self._loads = loads
        self._saturation = saturation

    def _chassis_state(self):
        """(x, y, yaw, v_x, v_y, yaw_rate, rotation) of the chassis straight from qpos/qvel."""
        d, qa, qv = self.data, self._free_qpos, self._free_qvel
        w, qx, qy, qz = d.qpos[qa + 3 : qa + 7]
        rot = _quat_to_matrix(w, qx, qy, qz)
        yaw = math.atan2(rot[1][0], rot[0][0])
        c, s = math.cos(yaw), math.sin(yaw)
        vx_w, vy_w = d.qvel[qv], d.qvel[qv + 1]
        omega = d.qvel[qv + 3 : qv + 6]
        yaw_rate = rot[2][0] * omega[0] + rot[2][1] * omega[1] + rot[2][2] * omega[2]
        return (
            d.qpos[qa],
            d.qpos[qa + 1],
            yaw,
            c * vx_w + s * vy_w,
            -s * vx_w + c * vy_w,
            yaw_rate,
            rot,
        )

    def _wheel_steer(self):
        d = self.data
        return (d.qpos[self._steer_qpos[0]], d.qpos[self._steer_qpos[1]], 0.0, 0.0)

    def _update_tires(self) -> None:
        """Per-tire friction (patches) and, for calibrated tires, the contact damping.

        Runs between mj_step2 and mj_step1 (and before mj_forward in reset),
        from qpos/qvel, so the next constraint build uses the current state.
        """
        m = self.model
        x, y, yaw, v_x, v_y, yaw_rate, _ = self._chassis_state()
        c, s = math.cos(yaw), math.sin(yaw)
        steer = self._wheel_steer()
        calibrated = self.tire == "calibrated"
        for i, pair in enumerate(self.pair_ids):
            x_i, y_i = self.corner_xy[i]
            mu = self._mu
            if self.patches:
                wx, wy = x + c * x_i - s * y_i, y + s * x_i + c * y_i
                for patch in self.patches:
                    if patch.contains(wx, wy):
                        mu = patch.mu
            if mu != self._friction[i]:
                self._friction[i] = mu
                m.pair_friction[pair, 0] = mu
                m.pair_friction[pair, 1] = mu
            if calibrated:
                v_long = v_x - yaw_rate * y_i
                v_lat = v_y + yaw_rate * x_i
                v_roll = abs(v_long * math.cos(steer[i]) + v_lat * math.sin(steer[i]))
                stiffness = self.cornering_stiffness[i]
                if self.load_sensitive:
                    ratio = self._loads[i] / self.static_loads[i]
                    if ratio > 0.0:
                        stiffness *= min(max(ratio, 0.05), 3.0) ** self._load_power
                viscous = min(stiffness / max(v_roll, 1e-3), self.max_viscous[i])
                # direct form: B = -solreffriction[1] / d and c = B / R
                direct = viscous * self.friction_regulariser[i] * self.geometry.contact_impedance
                m.pair_solreffriction[pair, 0] = 0.0
                m.pair_solreffriction[pair, 1] = -direct

    def _compensate_bias(self) -> None:
        """Cancel the contact rows' velocity-product bias b / R (calibrated tires).

        b = (dJ/dt) qvel of the contact point (a point that stays under the
        hub, so the material-point Jacobian derivative is corrected by the
        point's own motion over the tire), projected on the ground plane.
        """
        m, d = self.model, self.data
        total = np.zeros(m.nv)
        self._compensation[:] = 0.0
        if d.ncon:
            geoms = d.contact.geom
            addresses = d.contact.efc_address
            positions = d.contact.pos
            jacp, jacr, jacp_dot, jacr_dot = self._jacp, self._jacr, self._jacp_dot, self._jacr_dot
            for k in range(d.ncon):
                corner = self._geom_corner.get(
                    int(geoms[k, 0]), self._geom_corner.get(int(geoms[k, 1]))
                )
                adr = int(addresses[k])
                if corner is None or adr < 0:
                    continue
                fade = (FADE_END - self._saturation[corner]) / (FADE_END - FADE_START)
                if fade <= 0.0:
                    continue
                body = self.wheel_ids[corner]
                point = positions[k]
                mujoco.mj_jac(m, d, jacp, jacr, point, body)
                mujoco.mj_jacDot(m, d, jacp_dot, jacr_dot, point, body)
                omega = jacr @ d.qvel
                centripetal = _cross(omega, _cross(omega, point - d.xpos[body]))
                bias = jacp_dot[:2] @ d.qvel
                bias[0] -= centripetal[0]
                bias[1] -= centripetal[1]
                force = -min(fade, 1.0) / d.efc_R[adr + 1] * bias  # a point force at the contact
                self._compensation[corner] = force
                total += jacp[:2].T @ force
        d.qfrc_applied[:] = total

    def _apply_resistance(self) -> None:
        """Aero drag and rolling resistance at the CG (xfrc_applied acts at the chassis COM)."""
        p, d = self.params, self.data
        _, _, yaw, v_x, _, _, rot = self._chassis_state()
        force = resistance_force(v_x, p)
        f = (-force * math.cos(yaw), -force * math.sin(yaw), 0.0)
        offset = self._cg_from_com
        arm = [
            rot[i][0] * offset[0] + rot[i][1] * offset[1] + rot[i][2] * offset[2] for i in range(3)
        ]
        d.xfrc_applied[self.chassis_id, :3] = f
        d.xfrc_applied[self.chassis_id, 3:] = _cross(arm, f)
