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

Brakes and tires.  ``Command.brake`` and ``Command.handbrake`` are friction
torques on the wheels' spin hinges, and a braked tire's contact damping is capped so
that a sliding tire stays on the ground (:mod:`.brakes`).  The tire forces come
from MuJoCo's soft contact, either as MuJoCo makes them (``tire="contact"``) or tuned
per tire and step to the preset's linear tire (``tire="calibrated"``); how, and why,
is in :mod:`.contact_tires`.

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
from forceinv.interfaces import Command, Observation
from forceinv.params import GRAVITY, VehicleParams
from forceinv.plants.mujoco import arena as arena_module
from forceinv.plants.mujoco import mjcf, scene
from forceinv.plants.mujoco import sensors as sensor_module
from forceinv.plants.mujoco.brakes import (
    BRAKE_SOLIMP,
    BRAKE_SOLREF,
    SLIDING_DEMAND,
    BrakeChannels,
)
from forceinv.plants.mujoco.contact_tires import (
    FADE_END,
    FADE_START,
    PHANTOM_MASS_SHARE,
    STABILITY_FACTOR,
    TIRE_MODELS,
    ContactTires,
    _cross,
)
from forceinv.plants.mujoco.mjcf import CORNERS, FRONT
from forceinv.vehicle import parameter_vector
from forceinv.vehicle.drive_limit import limit_drive_force_packed
from forceinv.vehicle.resistance import resistance_force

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


def _yaw_roll_quat(yaw: float, roll: float):
    """Quaternion (w, x, y, z) of R = Rz(yaw) Rx(roll)."""
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    return (cy * cr, cy * sr, sy * sr, sy * cr)


class MujocoPlant(BrakeChannels, ContactTires):
    """The MJCF race car of :mod:`forceinv.plants.mujoco.mjcf` stepped by MuJoCo.

    ``mu`` is the plant's tire-road friction (thesis sec. 8.7 holds it at 1.0,
    independent of the preset's mu, which is the controller's assumption);
    ``patches`` are low-friction rectangles ``(name, x, y, size_x, size_y, mu)``
    (full side lengths, see :class:`~forceinv.plants.mujoco.mjcf.FrictionPatch`);
    ``dt`` is the control interval and ``dt / substeps`` the MuJoCo timestep;
    ``tire`` is ``"contact"`` or ``"calibrated"`` (:mod:`.contact_tires`);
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
            ``"contact"`` (MuJoCo's soft contact) or ``"calibrated"`` (see
            :mod:`forceinv.plants.mujoco.contact_tires`).
        load_sensitive : bool, default True
            With ``tire="calibrated"``: scale each tire's cornering stiffness
            with its normal load, ``C (F_z/F_z0)^(1-p)`` (:mod:`.contact_tires`).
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
        self._init_tires()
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
        self._init_brakes()
        self._contact_solreffriction = [m.pair_solreffriction[pair].copy()
                                        for pair in self.pair_ids]
        nv = m.nv
        self._jacp, self._jacr = np.zeros((3, nv)), np.zeros((3, nv))
        self._jacp_dot, self._jacr_dot = np.zeros((3, nv)), np.zeros((3, nv))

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
            are friction torques on the wheel hinges (:mod:`.brakes`).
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

    # ------------------------------------------------------------ internals
    def _warning_count(self) -> int:
        return sum(int(self.data.warning[w].number) for w in _BAD_STATE_WARNINGS)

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


# The brakes' and the tires' constants are public names of this module too.
__all__ = ["MujocoPlant", "TIRE_MODELS", "PHANTOM_MASS_SHARE", "STABILITY_FACTOR", "FADE_START",
           "FADE_END", "BRAKE_SOLREF", "BRAKE_SOLIMP", "SLIDING_DEMAND"]
