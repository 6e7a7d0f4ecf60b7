"""The estimator of the MuJoCo car: AHRS per IMU, dual-IMU fusion and the planar EKF (A.3).

:class:`SensorEstimator` consumes the readings of
:class:`forceinv.plants.mujoco.SensorSuite` in time order:

* each IMU sample pair (front and rear, same stamp) updates the two attitude
  filters (:mod:`.attitude`; the centripetal acceleration ``r x v`` of the
  current estimate, ``v_dot + r x v`` with ``v_dot`` the low-passed rate of the
  estimated velocity, is taken off the specific force before the gravity
  correction, so cornering is not read as roll nor acceleration as pitch), feeds the dual-IMU
  confidence window (:mod:`.fusion`) and drives one EKF prediction
  (:mod:`.ekf`) with

  - the yaw rate: the world-z components of the two gyroscopes, fused with
    the confidence weights;
  - the acceleration of the CG: the two levelled accelerometer readings
    combined with the lever-arm weights ``w_f = -x_r / (x_f - x_r)``,
    ``w_r = x_f / (x_f - x_r)`` (``x_f``, ``x_r`` the mounts ahead of and
    behind the CG), under which the rigid-body terms ``r_dot x`` and
    ``-r^2 x`` of the two mounts cancel;

* each wheel-speed sample updates the EKF with the axle-mean ground speeds
  (wheel radius times spin; the front axle with the measured steer);
* each camera frame whose AprilTags gave a car pose updates the EKF with
  that pose (``apriltag`` noise model);
* optional motion-capture poses at ``mocap_rate``: the plant's ground-truth
  pose plus white Gaussian noise of the EKF's own ``mocap`` noise model
  (the thesis' OptiTrack, which the simulator does not otherwise have);
* optional LiDAR odometry (``odometry``, a :data:`forceinv.odometry.METHODS`
  name): each revolution goes through the scan-matching algorithm, whose
  increment ``S = (dx, dy, dpsi)`` (the sensor's motion since the previous
  revolution, in the previous sensor frame) becomes the CG's increment
  ``B = M S M^-1`` through the mount ``M = (x, y, yaw)`` of the LiDAR on the
  chassis, and updates the EKF's stochastic-cloning increment update
  (:meth:`.PlanarEkf.update_odometry`), gated as the other updates.  Its
  covariance (:class:`ScanPairNoise`) is the motion-scaled ``odometry_noise``
  plus, with ``odometry_information``, the inverse of the scan pair's
  point-to-line information (:func:`forceinv.odometry.fused.icp_information`),
  carried to the CG through the mount: a direction the walls do not
  constrain (along a straight corridor) gets a large variance, so the EKF
  takes it from the wheels instead of the matcher's prior.  A revolution the
  algorithm could not match (no returns) re-anchors the clone without an update.

Between samples the EKF is advanced with the last input held, so each
update and each output belongs to its own time stamp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from forceinv.errors import OptionError
from forceinv.estimation.attitude import AttitudeFilter, AttitudeSettings
from forceinv.estimation.ekf import EkfSettings, OdometryNoise, PlanarEkf, level_acceleration
from forceinv.estimation.fusion import DualImuYaw, FusionSettings, circular_mean, wrap_angle
from forceinv.interfaces import Observation


@dataclass(frozen=True)
class EstimatorSettings:
    """Settings of :class:`SensorEstimator`.

    Parameters
    ----------
    attitude : AttitudeSettings, default: Madgwick, accel_gate 1.0 m/s^2
        The attitude filter of each IMU.
    fusion : FusionSettings, default FusionSettings()
        The dual-IMU confidence weights.
    ekf : EkfSettings, default EkfSettings()
        The EKF's noise models and gate.
    mocap_rate : float or None, default 20.0
        [Hz] Rate of the motion-capture pose updates (None: none).
    wheel_speeds : bool, default True
        Use the wheel-speed sensors.
    apriltags : bool, default True
        Use the car poses the camera's AprilTag detections give (when the
        plant has a camera and tag boards).
    seed : int or None, default 0
        Seed of the motion-capture noise.
    kinematic_cutoff : float, default 1.0
        [Hz] Low-pass cut-off of the estimated velocity's rate, the CG
        acceleration the attitude filters take off the specific force.
    odometry : str or None, default None
        LiDAR-odometry algorithm fed with the plant's LiDAR revolutions (a
        :data:`forceinv.odometry.METHODS` name; None: no LiDAR odometry).
    odometry_settings : mapping, default {}
        Settings of that algorithm (``forceinv.odometry.make(odometry, **settings)``).
    odometry_noise : OdometryNoise or None, default OdometryNoise(0.005, 0.001, 0.01, 0.01)
        Motion-scaled noise of one LiDAR-odometry increment of the CG (the scan
        matcher of a 10 Hz LiDAR between walls is far more precise per
        revolution than the EKF's generic ``ekf.odometry``, which None selects).
    odometry_information : bool, default True
        Add the inverse of the scan pair's information to the increment covariance
        (:class:`ScanPairNoise`); False: the motion-scaled model alone.
    """

    attitude: AttitudeSettings = field(
        default_factory=lambda: AttitudeSettings(accel_gate=1.0))
    fusion: FusionSettings = field(default_factory=FusionSettings)
    ekf: EkfSettings = field(default_factory=EkfSettings)
    mocap_rate: float | None = 20.0
    wheel_speeds: bool = True
    apriltags: bool = True
    seed: int | None = 0
    kinematic_cutoff: float = 1.0
    odometry: str | None = None
    odometry_settings: tuple = ()
    odometry_noise: OdometryNoise | None = field(
        default_factory=lambda: OdometryNoise(0.005, 0.001, 0.01, 0.01))
    odometry_information: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.odometry_noise, dict):
            object.__setattr__(self, "odometry_noise", OdometryNoise(**self.odometry_noise))
        if not isinstance(self.odometry_noise, OdometryNoise | None):
            raise OptionError(f"invalid estimator.odometry_noise={self.odometry_noise!r}: "
                              "expected an OdometryNoise or None")
        for name, cls in (("attitude", AttitudeSettings), ("fusion", FusionSettings),
                          ("ekf", EkfSettings)):
            value = getattr(self, name)
            if isinstance(value, dict):
                value = cls(**value)
            if not isinstance(value, cls):
                raise OptionError(f"invalid estimator.{name}={value!r}: expected a "
                                  f"{cls.__name__}")
            object.__setattr__(self, name, value)
        rate = self.mocap_rate
        if rate is not None and not (isinstance(rate, (int, float)) and math.isfinite(rate)
                                     and rate > 0):
            raise OptionError(f"invalid estimator.mocap_rate={rate!r}: must be > 0 or None")
        cutoff = self.kinematic_cutoff
        if not (isinstance(cutoff, (int, float)) and math.isfinite(cutoff) and cutoff > 0):
            raise OptionError(f"invalid estimator.kinematic_cutoff={cutoff!r}: must be > 0")
        if self.odometry is not None:
            from forceinv.odometry import METHODS
            if self.odometry not in METHODS:
                raise OptionError(f"invalid estimator.odometry={self.odometry!r}: choose one of "
                                  f"{', '.join(METHODS)} (or None)")
        options = self.odometry_settings
        items = options.items() if isinstance(options, dict) else options
        try:
            items = tuple(sorted((str(k), v) for k, v in items))
        except (TypeError, ValueError):
            raise OptionError(f"invalid estimator.odometry_settings={options!r}: expected a "
                              "mapping") from None
        if items and self.odometry is None:
            raise OptionError("estimator.odometry_settings given without estimator.odometry")
        object.__setattr__(self, "odometry_settings", items)
        if self.odometry is not None:
            from forceinv.odometry import make
            make(self.odometry, **dict(items))  # an unknown or bad setting fails here, named


def mount_increment(increment, mount) -> np.ndarray:
    """The CG's planar increment from a sensor's, ``B = M S M^-1``.

    Parameters
    ----------
    increment : (dx, dy, dpsi)
        The sensor's motion since the previous sample, in the previous sensor frame.
    mount : (x, y, yaw)
        [m, m, rad] The sensor's pose in the chassis frame, from the CG.

    Returns
    -------
    ndarray
        ``(dx, dy, dpsi)`` of the CG, in the previous chassis frame.
    """
    dx, dy, dpsi = (float(v) for v in increment)
    mx, my, myaw = (float(v) for v in mount)
    c, s = math.cos(myaw), math.sin(myaw)
    # M S: the sensor's new pose in the old chassis frame
    px, py = mx + c * dx - s * dy, my + s * dx + c * dy
    # (M S) M^-1: take the mount off again, at the new heading myaw + dpsi - myaw = dpsi
    cb, sb = math.cos(dpsi), math.sin(dpsi)
    return np.array([px - (cb * mx - sb * my), py - (sb * mx + cb * my), dpsi])


def _mount_jacobian(increment, mount) -> np.ndarray:
    """d mount_increment / d increment (3 x 3), by central differences."""
    jacobian = np.empty((3, 3))
    for k in range(3):
        step = np.zeros(3)
        step[k] = 1e-6
        jacobian[:, k] = (mount_increment(np.asarray(increment) + step, mount)
                          - mount_increment(np.asarray(increment) - step, mount)) / 2e-6
    return jacobian


@dataclass(frozen=True)
class ScanPairNoise:
    """Covariance of one LiDAR-odometry increment of the CG (the EKF's odometry noise).

    ``R = C(z) + J Lambda^-1 J^T``: ``C`` the motion-scaled
    :class:`~forceinv.estimation.ekf.OdometryNoise` of the CG increment ``z``
    (the floor: residuals of neighbouring returns are not independent, so
    ``Lambda^-1`` alone would be far too confident where the walls constrain
    the motion), ``Lambda`` the point-to-line information
    ``sum J_i^T J_i / sigma^2`` of the sensor increment on the scan pair and
    ``J`` the mount's Jacobian.  Eigenvalues of ``Lambda`` are floored at
    ``1e-9`` (a direction without information gets a variance of order 1e9).

    Parameters
    ----------
    motion : OdometryNoise
        The motion-scaled part.
    information : ndarray or None
        (3, 3) information of the sensor increment (None: ``C`` alone).
    jacobian : ndarray or None
        (3, 3) d(CG increment) / d(sensor increment).
    """

    motion: object
    information: np.ndarray | None = None
    jacobian: np.ndarray | None = None

    def covariance(self, increment) -> np.ndarray:
        """The (3, 3) covariance of the CG increment ``increment``."""
        R = self.motion.covariance(increment)
        if self.information is None:
            return R
        values, vectors = np.linalg.eigh(0.5 * (self.information + self.information.T))
        sensor = vectors @ np.diag(1.0 / np.maximum(values, 1e-9)) @ vectors.T
        J = np.eye(3) if self.jacobian is None else self.jacobian
        return R + J @ sensor @ J.T


class SensorEstimator:
    """The state of the MuJoCo car from its sensors (module docstring).

    Parameters
    ----------
    imu_mounts : dict
        ``{"front": (x, y, z), "rear": (x, y, z)}`` [m] from the CG, chassis
        frame (``ImuConfig.mounts(params)``).
    wheel_radius : float
        [m] The wheels' rolling radius.
    cg_to_front : float
        [m] CG to front axle (for the steered front wheel speeds).
    settings : EstimatorSettings or None, default None
    lidar_mount : (x, y, yaw) or None, default None
        [m, m, rad] The LiDAR's pose in the chassis frame, from the CG
        (needed with ``settings.odometry``).
    """

    def __init__(self, imu_mounts: dict, wheel_radius: float, cg_to_front: float,
                 settings: EstimatorSettings | None = None, lidar_mount=None):
        self.settings = settings or EstimatorSettings()
        if self.settings.odometry is not None and lidar_mount is None:
            raise OptionError(f"LiDAR odometry ({self.settings.odometry}) needs a LiDAR: "
                              "give its mount (a plant with a LiDAR)")
        self.lidar_mount = None if lidar_mount is None else tuple(float(v) for v in lidar_mount)
        self.odometry = None
        x_f, x_r = float(imu_mounts["front"][0]), float(imu_mounts["rear"][0])
        if not x_f > x_r:
            raise OptionError(f"the front IMU (x={x_f}) must be ahead of the rear one (x={x_r})")
        self.lever_weights = (-x_r / (x_f - x_r), x_f / (x_f - x_r))
        self.wheel_radius = float(wheel_radius)
        self.cg_to_front = float(cg_to_front)
        self.ekf: PlanarEkf | None = None

    def reset(self, observation: Observation) -> None:
        """Start from a known state (the run's start), level, with zero bias."""
        s = self.settings
        self.ekf = PlanarEkf([observation.x, observation.y, observation.yaw, observation.v_x,
                              observation.v_y, 0.0], s.ekf, time=observation.time)
        self.attitude = {name: AttitudeFilter.from_yaw(observation.yaw, s.attitude)
                         for name in DualImuYaw.NAMES}
        self.fusion = DualImuYaw(s.fusion)
        self._input = (np.zeros(2), float(observation.yaw_rate))
        self._imu_time = observation.time
        self._next_mocap = observation.time
        self._rng = np.random.default_rng(s.seed)
        self.fused_yaw = observation.yaw
        self._velocity = np.array([observation.v_x, observation.v_y], float)
        self._velocity_rate = np.zeros(2)
        self._scans = 0
        self._previous_points = None
        if s.odometry is not None:
            from forceinv.odometry import make
            self.odometry = make(s.odometry, **dict(s.odometry_settings))

    def _advance(self, time: float) -> None:
        dt = time - self.ekf.time
        if dt > 1e-9:
            self.ekf.predict(self._input[0], self._input[1], dt)

    def _imu(self, front, rear) -> None:
        ekf = self.ekf
        state = ekf.state
        dt = front.time - self._imu_time
        self._imu_time = front.time
        if dt <= 0.0:
            return
        r = ekf.yaw_rate
        velocity = state[3:5]
        alpha = dt / (dt + 1.0 / (2.0 * math.pi * self.settings.kinematic_cutoff))
        self._velocity_rate += alpha * ((velocity - self._velocity) / dt - self._velocity_rate)
        self._velocity = velocity
        # the CG's own acceleration in the heading frame, v_dot + r x v, off the specific force
        kinematic = np.array([self._velocity_rate[0] - r * state[4],
                              self._velocity_rate[1] + r * state[3], 0.0])
        levelled, rates = [], []
        for reading in (front, rear):
            attitude = self.attitude[reading.name]
            attitude.update(reading.gyro, reading.accel - kinematic, dt)
            rotation = attitude.matrix
            levelled.append(level_acceleration(reading.accel, rotation))
            rates.append(float(rotation[2] @ reading.gyro))  # world-z rate; the EKF owns b_g
            self.fusion.add(reading.name, reading.gyro, reading.accel)
        w_f, w_r = self.lever_weights
        accel = w_f * levelled[0] + w_r * levelled[1]
        yaw_rate = float(self.fusion.fuse_vectors([rates[0]], [rates[1]])[0])
        self._advance(front.time - dt)
        self._input = (accel, yaw_rate)
        self._advance(front.time)
        self.fused_yaw = self.fusion.fuse(self.attitude["front"].euler[2],
                                          self.attitude["rear"].euler[2])

    def _wheels(self, reading, steer: float) -> None:
        self._advance(reading.time)
        fl, fr, rl, rr = (float(v) for v in reading.speeds)
        radius = self.wheel_radius
        self.ekf.update_wheel_speeds(rear=radius * 0.5 * (rl + rr),
                                     front=radius * 0.5 * (fl + fr), steer=steer,
                                     cg_to_front=self.cg_to_front)

    def _lidar(self, scan) -> None:
        from forceinv.odometry import Scan

        self._advance(scan.time)
        algorithm = self.odometry
        skipped = getattr(algorithm, "skipped", 0)
        increment = algorithm.update(Scan.from_lidar(scan))
        first = self._scans == 0
        self._scans += 1
        previous, points = self._previous_points, scan.points("sensor")
        self._previous_points = points
        if first or getattr(algorithm, "skipped", 0) != skipped \
                or not np.all(np.isfinite(increment)):
            self.ekf.clone_pose()  # the first revolution, or one without a match: re-anchor
            return
        increment = np.asarray(increment, float)
        information = jacobian = None
        if self.settings.odometry_information:
            from forceinv.odometry.fused import icp_information

            information = icp_information(previous, points, increment)
            jacobian = _mount_jacobian(increment, self.lidar_mount)
        motion = self.settings.odometry_noise or self.settings.ekf.odometry
        noise = ScanPairNoise(motion, information, jacobian)
        self.ekf.update_odometry(mount_increment(increment, self.lidar_mount), noise)

    def process(self, readings, truth: Observation) -> Observation:
        """Take the readings since the last call and return the estimate at ``truth.time``.

        ``truth`` is the plant's true state now: its steer passes through (the
        steer is measured, as without the estimator) and its pose feeds the
        motion-capture updates; nothing else of it reaches the estimate.
        """
        if self.ekf is None:
            raise OptionError("SensorEstimator.process called before reset")
        events = []
        imu = readings.imu
        for k in range(0, len(imu) - 1, 2):
            events.append((imu[k].time, 0, (imu[k], imu[k + 1])))
        if self.settings.wheel_speeds:
            events += [(w.time, 1, w) for w in readings.wheel_speeds]
        if self.settings.apriltags:
            events += [(f.time, 2, f) for f in readings.camera if f.pose is not None]
        if self.odometry is not None:
            events += [(scan.time, 3, scan) for scan in readings.lidar]
        events.sort(key=lambda e: (e[0], e[1]))
        for time, kind, payload in events:
            if kind == 0:
                self._imu(*payload)
            elif kind == 1:
                self._wheels(payload, truth.steer)
            elif kind == 3:
                self._lidar(payload)
            else:
                self._advance(time)
                self.ekf.update_pose(np.asarray(payload.pose, float)[:3], kind="apriltag")
        self._advance(truth.time)
        rate = self.settings.mocap_rate
        if rate is not None and truth.time + 1e-9 >= self._next_mocap:
            self._next_mocap += 1.0 / rate * max(1, math.floor(
                (truth.time - self._next_mocap) * rate + 1e-9) + 1)
            noise = self.settings.ekf.mocap
            pose = np.array([truth.x, truth.y, truth.yaw]) + self._rng.standard_normal(3) * (
                noise.position, noise.position, noise.yaw)
            pose[2] = wrap_angle(pose[2])
            self.ekf.update_pose(pose, kind="mocap")
        return self.observation(truth.time, truth.steer)

    def observation(self, time: float, steer: float) -> Observation:
        """The current estimate as an :class:`Observation` (roll: the IMUs' mean roll)."""
        x, y, yaw, v_x, v_y, _ = self.ekf.state
        roll = circular_mean([self.attitude[n].euler[0] for n in DualImuYaw.NAMES])
        return Observation(time=time, x=float(x), y=float(y), yaw=float(yaw), v_x=float(v_x),
                           v_y=float(v_y), yaw_rate=float(self.ekf.yaw_rate), steer=steer,
                           roll=roll)

    def errors(self, estimate: Observation, truth: Observation) -> dict:
        """Flat diagnostics: estimate minus truth per field, the bias, stds and gate counts."""
        P = self.ekf.covariance
        out = {f"estimate_error_{name}": float(getattr(estimate, name) - getattr(truth, name))
               for name in ("x", "y", "v_x", "v_y", "yaw_rate")}
        out["estimate_error_yaw"] = float(wrap_angle(estimate.yaw - truth.yaw))
        out["estimate_gyro_bias"] = float(self.ekf.state[5])
        out["estimate_position_std"] = float(math.sqrt(P[0, 0] + P[1, 1]))
        out["estimate_yaw_std"] = float(math.sqrt(P[2, 2]))
        out["estimate_fused_imu_yaw"] = float(self.fused_yaw)
        out["estimate_rejected"] = self.ekf.rejected
        if self.odometry is not None:
            stats = self.ekf.stats.get("lidar_odometry")
            out["estimate_odometry_accepted"] = 0 if stats is None else stats.accepted
            out["estimate_odometry_rejected"] = 0 if stats is None else stats.rejected
        return out


class EstimatingController:
    """A controller driven from the estimate of a :class:`SensorEstimator` (``--estimator ekf``).

    Each ``step(observation)`` takes the plant's new sensor readings, updates
    the estimator and hands the estimate (position, yaw, velocities, yaw rate
    and roll estimated; steer measured) to the wrapped controller; the
    returned ``info`` gains the ``estimate_*`` diagnostics of
    :meth:`SensorEstimator.errors`.  The rollout still logs the true state
    it passes in.  Every other attribute is the wrapped controller's.

    Parameters
    ----------
    controller : Controller
        The controller to drive.
    plant : MujocoPlant
        A plant with IMUs (and wheel speeds, if used; a LiDAR with
        ``settings.odometry``): ``plant.sensors``.
    settings : EstimatorSettings or None, default None
    """

    def __init__(self, controller, plant, settings: EstimatorSettings | None = None):
        sensors = getattr(plant, "sensors", None)
        if sensors is None or sensors.config.imu is None:
            raise OptionError("the EKF estimator needs a plant with IMUs (MuJoCo with sensors)")
        lidar = sensors.config.lidar
        mount = None
        if lidar is not None:
            x, y, _ = lidar.mount(plant.params)
            mount = (x, y, lidar.yaw)
        if settings is not None and settings.odometry is not None and lidar is None:
            raise OptionError(f"LiDAR odometry ({settings.odometry}) needs a plant with a LiDAR")
        self.controller = controller
        self.plant = plant
        self.estimator = SensorEstimator(sensors.config.imu.mounts(plant.params),
                                         plant.geometry.wheel_radius,
                                         plant.params.cg_to_front, settings, lidar_mount=mount)

    def __getattr__(self, name):
        if name == "controller":  # not set yet (a copy being built): no recursion
            raise AttributeError(name)
        return getattr(self.controller, name)

    def reset(self, path, params) -> None:
        self.controller.reset(path, params)
        self.plant.sensors.pop()
        self.estimator.reset(self.plant.observe())

    def step(self, observation: Observation):
        estimate = self.estimator.process(self.plant.sensors.pop(), observation)
        command, info = self.controller.step(estimate)
        info = dict(info)
        info.update(self.estimator.errors(estimate, observation))
        return command, info
