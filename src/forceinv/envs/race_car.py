"""``forceinv/RaceCar-v0``: the MuJoCo car with its sensors, in an arena, four channels.

The plant is :class:`~forceinv.plants.mujoco.MujocoPlant` with the sensors
of :mod:`forceinv.plants.mujoco.sensors` (two IMUs, wheel speeds and the
LD08-like LiDAR by default; a camera with AprilTag detection on request),
an arena (walls, tag boards) and friction patches.  The observation holds
the newest reading of each sensor (:mod:`.base`, plus the keys below); the
info dict every reading's details with the ground truth.

Observation keys beyond :mod:`.base`:

================ ========= ==========================================================
``wheel_speeds`` (4,)      spin rates fl, fr, rl, rr [rad/s], positive rolling forward
``lidar``        (beams,)  ranges [m] of the newest revolution, ISO order (angles
                           increasing counter-clockwise from -pi); no return reads
                           ``range_max``
``lidar_valid``  (beams,)  1 where the beam returned, 0 where it did not (the NaN of
                           ``info["lidar"]``): a Box cannot hold NaN
================ ========= ==========================================================

Info: ``pose_true`` (x, y, yaw), ``time``, ``progress``, ``cross_track_error``,
``heading_error``, ``speed``, ``wheel_friction`` (the friction coefficient under
each wheel, fl, fr, rl, rr), ``boundary_contact``, ``reward_terms``; on a step
that completed a LiDAR revolution ``lidar`` = ``{"time", "angles", "ranges",
"origin"}`` (ISO angles [rad], ranges [m] with NaN for no return, the sensor's
world pose (x, y, yaw) at the revolution), older revolutions of the same step
in ``lidar_earlier``; on a camera capture ``apriltags`` (id, centre, corners,
R, t of each detection) and ``tag_pose`` (the triangulated car pose or None).
``reset`` takes one reading of every sensor at the start pose, so its info
has them too.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from forceinv.envs import kernels
from forceinv.envs import options as opt
from forceinv.envs.base import ForceinvEnv
from forceinv.errors import OptionError
from forceinv.interfaces import Command, Observation

__all__ = ["RaceCarEnv"]

DEFAULT_ARENA = ("room", 8.0, 6.0)
"""The default arena: an 8 m x 6 m room centred on the origin."""


def _default_path(spec, arena, speed):
    """The reference when none is given (see :class:`RaceCarEnv`'s ``path``)."""
    import os

    from forceinv.paths import Path, ellipse

    if arena is None:
        return opt.resolve_path(None, speed)
    if isinstance(spec, Path | str | os.PathLike):
        return opt.resolve_path(spec, speed)
    if arena.name.startswith("room ") and arena.boundaries:
        ring = np.asarray(arena.boundaries[0][0])
        a, b = 0.75 * ring[:, 0].max(), 0.75 * ring[:, 1].max()
        return ellipse(max(a, b), min(a, b), speed=2.0 if speed is None else speed)
    return None


class RaceCarEnv(ForceinvEnv):
    """The MuJoCo race car (``gymnasium.make("forceinv/RaceCar-v0", preset=..., arena=...)``).

    Parameters
    ----------
    render_mode : {"rgb_array", None}, default None
        ``"rgb_array"``: :meth:`render` returns a chase-camera frame, rendered
        offscreen by MuJoCo; without offscreen OpenGL the constructor raises
        :class:`~forceinv.plants.mujoco.RenderingUnavailable`.
    preset : str or VehicleParams, default "f1tenth"
        The car.
    arena : Arena, track, list of polygons, ("room", length, width) or None
        The walls (:func:`forceinv.plants.mujoco.as_arena`); default an 8 m x 6 m room.
    path : Path, str or None, default None
        The reference; None: the arena's track centre line, an ellipse inside
        a room (3/4 of its half length and width), no path for polygons or no arena.
    speed : float or None, default None
        [m/s] Reference speed put on the path; None keeps the path's (2 m/s for the
        default ellipse).
    dt : float, default 0.004
        [s] Env step: ``substeps`` MuJoCo steps of ``dt / substeps``.
    sensors : SensorConfig, mapping or None, default None
        The sensors (None: two IMUs, wheel speeds and the LiDAR at their defaults);
        their noise is seeded from the env's seed at every reset.
    tags : sequence of TagBoard, default ()
        AprilTag boards added to an arena built from a spec.
    patches : sequence or None, default None
        Friction patches ``(name, x, y, size_x, size_y, mu)`` or ``FrictionPatch``.
    mu : float, default 1.0
        The road's friction outside the patches.
    tire : {"contact", "calibrated"}, default "contact"
        The MuJoCo tire model.
    substeps : int, default 1
        MuJoCo steps per 4 ms.
    reward, max_cross_track, random_start
        As :class:`~forceinv.envs.PathTrackingEnv`.

    Raises
    ------
    OptionError
        For an unknown option (listing the valid ones), a bad sensor option or arena.
    PathError
        For a track arena without widths or an unknown path.
    """

    env_id = "forceinv/RaceCar-v0"
    OPTIONS = {**ForceinvEnv.OPTIONS, "arena": DEFAULT_ARENA, "sensors": None, "tags": (),
               "patches": None, "mu": 1.0, "tire": "contact", "substeps": 1}

    def __init__(self, render_mode: str | None = None, **options):
        super().__init__(render_mode, **options)
        from forceinv.plants.mujoco import MujocoPlant, SensorConfig, as_arena
        from forceinv.plants.mujoco.arena import Arena

        o = self.options
        arena = as_arena(o["arena"], tags=o["tags"])
        if isinstance(o["arena"], Arena) and o["tags"]:
            raise OptionError("tags= adds boards to an arena built from a spec; put them in "
                              "the Arena itself")
        sensors = SensorConfig() if o["sensors"] is None else SensorConfig.from_options(
            o["sensors"])
        mu = opt.finite("mu", o["mu"], 1e-3, 3.0)
        self.plant = MujocoPlant(self.params, mu=mu, dt=self.dt, patches=o["patches"],
                                 substeps=o["substeps"], tire=o["tire"], sensors=sensors,
                                 arena=arena)
        self.arena = arena
        self.sensor_config = sensors
        if o["path"] is not None:
            self.path = opt.resolve_path(o["path"], o["speed"])
        else:
            self.path = _default_path(o["arena"], arena, o["speed"])
        if self.path is not None:
            self._path_setup()
        keys = self._base_spaces()
        if sensors.imu is None:
            del keys["imu_front"], keys["imu_rear"]
        if sensors.wheel_speeds is not None:
            keys["wheel_speeds"] = spaces.Box(-1e4, 1e4, (4,), np.float32)
        lidar = sensors.lidar
        if lidar is not None:
            keys["lidar"] = spaces.Box(0.0, lidar.range_max, (lidar.beams,), np.float32)
            keys["lidar_valid"] = spaces.Box(0, 1, (lidar.beams,), np.int8)
        self.observation_space = spaces.Dict(keys)
        self._body_low, self._body_high = self._bounds(["body"])
        if self.path is not None:
            self._frenet_low, self._frenet_high = self._bounds(["frenet"])
        if render_mode is not None:
            from forceinv.envs.render import ChaseCamera

            self._renderer = ChaseCamera(self.plant)
        self._held: dict = {}

    # ------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: ``options={"pose": (x, y, yaw), "speed": v}`` places the car
        (default: the path start at the path's heading and reference speed, or the origin
        at rest without a path).

        Raises
        ------
        OptionError
            For an unknown or invalid reset option.
        """
        super().reset(seed=seed)
        (x, y, yaw), speed = self._start(options)
        self.plant.sensors.reseed(int(self.np_random.integers(2**63)))
        observed = self.plant.reset(Observation(time=0.0, x=x, y=y, yaw=yaw, v_x=speed))
        self._observed = observed
        self.time = 0.0
        self._trail = []
        self._record_trail(x, y)
        self._held = {}
        if self.sensor_config.lidar is not None:
            beams = self.sensor_config.lidar.beams
            self._held["lidar"] = np.full(beams, self.sensor_config.lidar.range_max, np.float32)
            self._held["lidar_valid"] = np.zeros(beams, np.int8)
        if self.sensor_config.imu is not None:
            self._held["imu_front"] = np.zeros(6, np.float32)
            self._held["imu_rear"] = np.zeros(6, np.float32)
        if self.sensor_config.wheel_speeds is not None:
            self._held["wheel_speeds"] = np.zeros(4, np.float32)
        self._free_progress = 0.0
        self._frenet = self._frenet_now(x, y, yaw) if self.path is not None else None
        self.plant.sensors.sample(self.plant.time)  # one reading of the start
        info = self._info(observed, np.zeros(3))
        self._read_sensors(info)
        return self._observation(observed), info

    def step(self, action):
        """Apply the normalised action for ``dt``: (obs, reward, terminated, truncated, info).

        Raises
        ------
        CommandError
            When ``action`` is not 4 numbers inside the action space (the
            message names the channel); nothing reaches MuJoCo then.
        """
        a = opt.check_action(action)
        p = self.params
        command = Command(steer=a[0] * p.steer_max, drive_force=a[1] * p.mass * p.accel_max,
                          brake=a[2], handbrake=a[3])
        before = self._observed
        try:
            observed = self.plant.step(command, self.dt)
        except FloatingPointError:
            info = self._stop_info(self._info(before, np.zeros(3)), "diverged")
            return self._observation(before), -self.weights.termination, True, False, info
        self._observed = observed
        self.time = observed.time
        terms = np.zeros(3)
        if self.path is not None:
            frenet = np.zeros(4)
            progress = kernels.frenet_update(self._table, self._geometry, self._memory,
                                             observed.x, observed.y, observed.yaw, frenet, 0)
            self._frenet = frenet
            e, e_psi = frenet[0], frenet[1]
        else:
            progress = ((observed.x - before.x) * math.cos(before.yaw)
                        + (observed.y - before.y) * math.sin(before.yaw))
            self._free_progress += progress
            e = e_psi = 0.0
        reward = kernels.reward(progress, e, e_psi, a, self.dt, self._weights, terms, 0)
        info = self._info(observed, terms)
        self._read_sensors(info)
        terminated = True
        if self.plant.boundary_contact:
            self._stop_info(info, "boundary_contact")
        elif abs(e) > self.max_cross_track:
            self._stop_info(info, "cross_track_error")
        elif self.plant.upset:
            self._stop_info(info, "rolled_over")
        else:
            terminated = False
        if terminated:
            reward -= self.weights.termination
        self._record_trail(observed.x, observed.y)
        return self._observation(observed), float(reward), terminated, False, info

    def render(self):
        """A chase-camera frame (height x width x 3 uint8) with ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            return None
        return self._renderer.frame()

    # ------------------------------------------------------------ internals
    def _read_sensors(self, info: dict) -> None:
        """Fold the readings since the last call into the held observation and ``info``."""
        readings = self.plant.sensors.pop()
        held = self._held
        for reading in readings.imu:
            held[f"imu_{reading.name}"] = np.concatenate((reading.accel, reading.gyro)).astype(
                np.float32)
        if readings.wheel_speeds:
            held["wheel_speeds"] = readings.wheel_speeds[-1].speeds.astype(np.float32)
        if readings.lidar:
            scans = [{"time": s.time, "angles": s.angles.copy(), "ranges": s.ranges.copy(),
                      "origin": tuple(s.origin)} for s in readings.lidar]
            info["lidar"] = scans[-1]
            if len(scans) > 1:
                info["lidar_earlier"] = scans[:-1]
            ranges = readings.lidar[-1].ranges
            valid = np.isfinite(ranges)
            held["lidar"] = np.where(valid, ranges, self.sensor_config.lidar.range_max).astype(
                np.float32)
            held["lidar_valid"] = valid.astype(np.int8)
        if readings.camera:
            frame = readings.camera[-1]
            info["apriltags"] = [{"id": d.tag_id, "center": np.array(d.center),
                                  "corners": np.array(d.corners), "R": np.array(d.R),
                                  "t": np.array(d.t)} for d in frame.detections]
            info["tag_pose"] = None if frame.pose is None else tuple(map(float, frame.pose))
            info["camera_time"] = frame.time

    def _observation(self, observed: Observation) -> dict:
        """Fresh arrays (gymnasium's check: no two observations share memory), clipped to the
        boxes; the LiDAR ranges lie in [0, range_max] by construction."""
        body = np.array([observed.v_x, observed.v_y, observed.yaw_rate, observed.steer,
                         observed.roll])
        result = {"body": np.minimum(np.maximum(body, self._body_low),
                                     self._body_high).astype(np.float32)}
        held, spaces_ = self._held, self.observation_space
        for key in ("imu_front", "imu_rear", "wheel_speeds"):
            if key in held:
                result[key] = np.minimum(np.maximum(held[key], spaces_[key].low),
                                         spaces_[key].high)
        if self.path is not None:
            frenet = np.minimum(np.maximum(self._frenet, self._frenet_low), self._frenet_high)
            result["frenet"] = frenet.astype(np.float32)
        for key in ("lidar", "lidar_valid"):
            if key in held:
                result[key] = held[key].copy()
        return {key: result[key] for key in spaces_}

    def _info(self, observed: Observation, terms) -> dict:
        plant = self.plant
        on_path = self.path is not None
        return {"time": observed.time,
                "pose_true": (float(observed.x), float(observed.y), float(observed.yaw)),
                "progress": float(self._memory[2]) if on_path else self._free_progress,
                "cross_track_error": float(self._frenet[0]) if on_path else 0.0,
                "heading_error": float(self._frenet[1]) if on_path else 0.0,
                "speed": observed.speed,
                "wheel_friction": plant.wheel_friction(),
                "boundary_contact": bool(plant.boundary_contact),
                "reward_terms": {"progress": float(terms[0]), "tracking": float(terms[1]),
                                 "effort": float(terms[2])}}
