"""Synthetic sensors on the MuJoCo car, each reading with its ground truth (thesis App. A.2).

As on the thesis' car: two IMUs (front and rear of the chassis; accelerometer
+-16 g, gyroscope +-2000 deg/s, 104 Hz), an optional magnetometer, the four
wheel speeds and a 2-D LiDAR (:mod:`.lidar`); optionally a forward camera
(:mod:`.camera`).  MuJoCo computes the ideal values (``accelerometer``,
``gyro``, ``magnetometer`` sensors on sites, ``jointvel`` of the spin hinges);
:class:`ChannelNoise` adds the error model on top, drawn from one seeded
``numpy.random.Generator``.

Frames.  Every IMU site is aligned with the chassis (ISO 8855: x forward,
y left, z up), so the accelerometer reads the specific force ``a - g`` in
that frame: +9.81 m/s^2 on z at rest.  The gyroscope reads the chassis
angular velocity in the same axes, the magnetometer the world field
``MagnetometerConfig.field`` [T] in them.  Wheel speeds are the spin-hinge
rates [rad/s], positive rolling forward.

Sampling.  Each sensor runs on its own clock (``rate``) from the plant's
reset time, on the plant's step grid: a reading is taken at the first MuJoCo
state at or after its nominal time and stamped with that state's simulation
time (so the stamps jitter by up to one timestep; the schedule does not
drift).  The plant hands the suite every state right after ``mj_step2``, when
MuJoCo's position, velocity and acceleration sensors all belong to the same
instant; a reading of the newest state therefore arrives with the next plant
step.  A rate above the plant's step rate gives one reading per step.

Error model: :mod:`.noise` (bias random walk, white noise, saturation,
quantisation per axis).

Ground truth.  Every reading carries a :class:`GroundTruth`: the CG's world
pose (x, y, yaw) and its velocity in the heading (yaw-only) frame with the
yaw rate, at the reading's time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import NamedTuple

import numpy as np

from forceinv.errors import OptionError
from forceinv.plants.mujoco.lidar import Lidar, LidarConfig, LidarScan
from forceinv.plants.mujoco.noise import ACCEL_16G, GYRO_2000DPS, IDEAL, ChannelNoise, NoiseStack
from forceinv.plants.mujoco.options import check_options
from forceinv.plants.mujoco.options import finite_option as _finite
from forceinv.plants.mujoco.options import position_option as _position


def _rate(owner: str, value) -> float:
    return _finite(owner, "rate", value, 0.0, low_open=True)


@dataclass(frozen=True)
class ImuConfig:
    """The two IMUs (front and rear of the chassis).

    Parameters
    ----------
    rate : float, default 104.0
        [Hz] Output data rate of both IMUs.
    accel : ChannelNoise or mapping, default ACCEL_16G
        Accelerometer error model [m/s^2].
    gyro : ChannelNoise or mapping, default GYRO_2000DPS
        Gyroscope error model [rad/s].
    front, rear : (x, y, z) or None, default None
        [m] Mount points in the chassis frame from the CG; None: on the
        centre line at 0.75 a ahead of / 0.75 b behind the CG, at CG height.
    """

    rate: float = 104.0
    accel: ChannelNoise = ACCEL_16G
    gyro: ChannelNoise = GYRO_2000DPS
    front: tuple | None = None
    rear: tuple | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate", _rate("imu", self.rate))
        object.__setattr__(self, "accel", ChannelNoise.from_options(self.accel, "imu.accel"))
        object.__setattr__(self, "gyro", ChannelNoise.from_options(self.gyro, "imu.gyro"))
        object.__setattr__(self, "front", _position("imu", "front", self.front))
        object.__setattr__(self, "rear", _position("imu", "rear", self.rear))

    @classmethod
    def ideal(cls, rate: float = 104.0) -> ImuConfig:
        """IMUs without noise, bias, saturation or quantisation."""
        return cls(rate=rate, accel=IDEAL, gyro=IDEAL)

    def mounts(self, params) -> dict[str, tuple]:
        return {"front": self.front or (0.75 * params.cg_to_front, 0.0, 0.0),
                "rear": self.rear or (-0.75 * params.cg_to_rear, 0.0, 0.0)}


@dataclass(frozen=True)
class MagnetometerConfig:
    """The optional three-axis magnetometer (at the CG unless ``position`` says otherwise).

    ``field`` is the world magnetic field [T] (ISO world axes); the default
    points along +x and down, of Earth's order of magnitude.
    """

    rate: float = 100.0
    noise: ChannelNoise = ChannelNoise(noise=1e-7)
    field: tuple = (2.0e-5, 0.0, -4.5e-5)
    position: tuple | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate", _rate("magnetometer", self.rate))
        object.__setattr__(self, "noise",
                           ChannelNoise.from_options(self.noise, "magnetometer.noise"))
        object.__setattr__(self, "field", _position("magnetometer", "field", self.field))
        object.__setattr__(self, "position", _position("magnetometer", "position", self.position))


@dataclass(frozen=True)
class WheelSpeedConfig:
    """Wheel-speed sensors: ``noise`` std [rad/s], ``resolution`` [rad/s] (0: none)."""

    rate: float = 100.0
    noise: float = 0.0
    resolution: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate", _rate("wheel_speeds", self.rate))
        object.__setattr__(self, "noise", _finite("wheel_speeds", "noise", self.noise, 0.0))
        object.__setattr__(self, "resolution",
                           _finite("wheel_speeds", "resolution", self.resolution, 0.0))


_SECTIONS = {"imu": ImuConfig, "magnetometer": MagnetometerConfig,
             "wheel_speeds": WheelSpeedConfig, "lidar": LidarConfig}


def _camera_config():
    from forceinv.plants.mujoco.camera import CameraConfig

    return CameraConfig


@dataclass(frozen=True)
class SensorConfig:
    """Which sensors the car carries and how they err.

    Parameters
    ----------
    imu : ImuConfig or None, default ImuConfig()
        The two IMUs; None: none.
    magnetometer : MagnetometerConfig or None, default None
        The optional magnetometer.
    wheel_speeds : WheelSpeedConfig or None, default WheelSpeedConfig()
        The four wheel speeds.
    lidar : LidarConfig or None, default LidarConfig()
        The 2-D LiDAR.
    camera : CameraConfig or None, default None
        The forward camera (needs offscreen OpenGL, see :mod:`.camera`).
    seed : int or None, default None
        Seed of the noise generator (None: fresh entropy).
    """

    imu: ImuConfig | None = field(default_factory=ImuConfig)
    magnetometer: MagnetometerConfig | None = None
    wheel_speeds: WheelSpeedConfig | None = field(default_factory=WheelSpeedConfig)
    lidar: LidarConfig | None = field(default_factory=LidarConfig)
    camera: object | None = None
    seed: int | None = None

    def __post_init__(self) -> None:
        for name, cls in {**_SECTIONS, "camera": _camera_config()}.items():
            value = getattr(self, name)
            if value is None or isinstance(value, cls):
                continue
            if value is True:
                value = cls()
            elif hasattr(value, "items"):
                value = cls(**check_options(cls, value, name))
            else:
                raise OptionError(f"invalid sensor option {name}={value!r}: expected a "
                                  f"{cls.__name__}, a mapping of its fields, True or None")
            object.__setattr__(self, name, value)
        seed = self.seed
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)):
            raise OptionError(f"invalid sensor option seed={seed!r}: must be an integer or None")

    @classmethod
    def from_options(cls, options) -> SensorConfig:
        """Build from a mapping such as ``{"lidar": {"beams": 720}, "imu": None, "seed": 1}``.

        Raises
        ------
        OptionError
            When a key (at either level) is unknown or a value is invalid; the
            message names the field (e.g. ``lidar.beems``).
        """
        if isinstance(options, cls):
            return options
        if options is True:
            return cls()
        return cls(**check_options(cls, options, "sensors"))

    @classmethod
    def none(cls) -> SensorConfig:
        """A config with every sensor off (add the ones you want with ``dataclasses.replace``)."""
        return cls(imu=None, wheel_speeds=None, lidar=None)


class GroundTruth(NamedTuple):
    """The car's true state at a reading's time: CG pose and heading-frame velocities."""

    time: float
    x: float
    y: float
    yaw: float
    v_x: float
    v_y: float
    yaw_rate: float

    @property
    def pose(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.yaw)


class ImuReading(NamedTuple):
    """One IMU sample: ``accel`` [m/s^2] and ``gyro`` [rad/s] in the chassis axes."""

    time: float
    name: str
    accel: np.ndarray
    gyro: np.ndarray
    accel_true: np.ndarray
    gyro_true: np.ndarray
    truth: GroundTruth


class MagnetometerReading(NamedTuple):
    """One magnetometer sample [T] in the chassis axes."""

    time: float
    field: np.ndarray
    field_true: np.ndarray
    truth: GroundTruth


class WheelSpeedReading(NamedTuple):
    """The four spin rates [rad/s] (fl, fr, rl, rr), positive rolling forward."""

    time: float
    speeds: np.ndarray
    speeds_true: np.ndarray
    truth: GroundTruth


@dataclass(eq=False)
class SensorReadings:
    """What the sensors produced since the last :meth:`SensorSuite.pop`, oldest first."""

    imu: list = field(default_factory=list)
    magnetometer: list = field(default_factory=list)
    wheel_speeds: list = field(default_factory=list)
    lidar: list = field(default_factory=list)
    camera: list = field(default_factory=list)

    def __len__(self) -> int:
        return sum(len(getattr(self, f.name)) for f in fields(self))


class _Clock:
    __slots__ = ("period", "next", "last")

    def __init__(self, rate: float):
        self.period = 1.0 / rate
        self.next = 0.0
        self.last = 0.0

    def reset(self, time: float) -> None:
        self.next = time
        self.last = time

    def due(self, time: float) -> bool:
        if time + 1e-9 < self.next:
            return False
        self.next += self.period * max(1, math.floor((time - self.next) / self.period + 1e-9) + 1)
        return True


class SensorSuite:
    """The sensors of one :class:`~forceinv.plants.mujoco.MujocoPlant` (built by the plant).

    Use ``plant.sensors.pop()`` after each plant step for the new readings,
    ``plant.sensors.reseed(seed)`` for a reproducible noise stream.
    """

    def __init__(self, plant, config: SensorConfig):
        import mujoco

        self.config = config
        self.model, self.data = plant.model, plant.data
        self.rng = np.random.default_rng(config.seed)
        m = self.model

        def sensor(name):
            index = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
            if index < 0:
                raise RuntimeError(f"MuJoCo model has no sensor named {name!r}")
            adr = int(m.sensor_adr[index])
            return slice(adr, adr + int(m.sensor_dim[index]))

        def site(name):
            index = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
            if index < 0:
                raise RuntimeError(f"MuJoCo model has no site named {name!r}")
            return index

        truth = [sensor(name) for name in ("cg_pos", "cg_quat", "cg_vel", "cg_gyro")]
        self._truth_index = np.concatenate([np.arange(t.start, t.stop) for t in truth])
        if config.imu is not None:
            index = []
            for name in ("front", "rear"):
                for kind in ("accel", "gyro"):
                    part = sensor(f"imu_{name}_{kind}")
                    index += range(part.start, part.stop)
            self._imu_index = np.array(index)
            self._imu_noise = NoiseStack([config.imu.accel, config.imu.gyro] * 2)
            self._imu_clock = _Clock(config.imu.rate)
        if config.magnetometer is not None:
            self._mag = sensor("magnetometer")
            self._mag_noise = NoiseStack([config.magnetometer.noise])
            self._mag_clock = _Clock(config.magnetometer.rate)
        if config.wheel_speeds is not None:
            from forceinv.plants.mujoco.mjcf import CORNERS

            self._wheels = np.array([sensor(f"spin_{c}_rate").start for c in CORNERS])
            self._wheel_clock = _Clock(config.wheel_speeds.rate)
        self.lidar = None
        if config.lidar is not None:
            self.lidar = Lidar(m, self.data, config.lidar, site("lidar"), self.rng)
            self._lidar_clock = _Clock(config.lidar.rate)
        self.camera = None
        if config.camera is not None:
            from forceinv.plants.mujoco.camera import Camera

            self.camera = Camera(plant, config.camera)
            self._camera_clock = _Clock(config.camera.rate)
        self._readings = SensorReadings()
        self.reset(0.0)

    def reseed(self, seed: int | None) -> None:
        """Restart the noise generator from ``seed`` (biases are redrawn at the next reset)."""
        self.rng = np.random.default_rng(seed)
        if self.lidar is not None:
            self.lidar.rng = self.rng

    def reset(self, time: float) -> None:
        """Drop pending readings, redraw the biases and restart every clock at ``time``."""
        c = self.config
        self._readings = SensorReadings()
        if c.imu is not None:
            self._imu_clock.reset(time)
            self._imu_noise.reset(self.rng)
        if c.magnetometer is not None:
            self._mag_clock.reset(time)
            self._mag_noise.reset(self.rng)
        for name in ("_wheel_clock", "_lidar_clock", "_camera_clock"):
            if hasattr(self, name):
                getattr(self, name).reset(time)

    def truth(self, time: float) -> GroundTruth:
        """Ground truth of the state now in ``data`` (stamped ``time``)."""
        x, y, _, w, qx, qy, qz, vb0, vb1, vb2, wb0, wb1, wb2 = (
            self.data.sensordata[self._truth_index].tolist())
        r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - w * qz), 2 * (qx * qz + w * qy)
        r10, r11, r12 = 2 * (qx * qy + w * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - w * qx)
        r20, r21, r22 = 2 * (qx * qz - w * qy), 2 * (qy * qz + w * qx), 1 - 2 * (qx * qx + qy * qy)
        vx_w = r00 * vb0 + r01 * vb1 + r02 * vb2
        vy_w = r10 * vb0 + r11 * vb1 + r12 * vb2
        yaw = math.atan2(r10, r00)
        c, s = math.cos(yaw), math.sin(yaw)
        return GroundTruth(float(time), x, y, yaw, c * vx_w + s * vy_w, -s * vx_w + c * vy_w,
                           r20 * wb0 + r21 * wb1 + r22 * wb2)

    def sample(self, time: float) -> None:
        """Take every reading that is due at ``time`` (the plant calls this after mj_step2)."""
        c, sd, rng = self.config, self.data.sensordata, self.rng
        truth = None
        if c.imu is not None and self._imu_clock.due(time):
            truth = self.truth(time)
            self._imu_noise.walk(time - self._imu_clock.last, rng)
            self._imu_clock.last = time
            true = sd[self._imu_index]
            read = self._imu_noise.apply(true, rng)
            imu = self._readings.imu
            imu.append(ImuReading(time, "front", read[0:3], read[3:6], true[0:3], true[3:6],
                                  truth))
            imu.append(ImuReading(time, "rear", read[6:9], read[9:12], true[6:9], true[9:12],
                                  truth))
        if c.magnetometer is not None and self._mag_clock.due(time):
            truth = truth or self.truth(time)
            self._mag_noise.walk(time - self._mag_clock.last, rng)
            self._mag_clock.last = time
            value = sd[self._mag].copy()
            self._readings.magnetometer.append(
                MagnetometerReading(time, self._mag_noise.apply(value, rng), value, truth))
        if c.wheel_speeds is not None and self._wheel_clock.due(time):
            truth = truth or self.truth(time)
            w = c.wheel_speeds
            true = sd[self._wheels]
            value = true + w.noise * rng.standard_normal(4) if w.noise > 0 else true.copy()
            if w.resolution > 0:
                value = np.rint(value / w.resolution) * w.resolution
            self._readings.wheel_speeds.append(WheelSpeedReading(time, value, true, truth))
        if self.lidar is not None and self._lidar_clock.due(time):
            truth = truth or self.truth(time)
            self._readings.lidar.append(self.lidar.scan(time, truth))
        if self.camera is not None and self.camera.available and self._camera_clock.due(time):
            truth = truth or self.truth(time)
            self._readings.camera.append(self.camera.capture(time, truth))

    def pop(self) -> SensorReadings:
        """The readings taken since the last call (oldest first), and forget them."""
        readings, self._readings = self._readings, SensorReadings()
        return readings

    def scan_now(self, time: float | None = None) -> LidarScan:
        """A LiDAR revolution of the current kinematics, outside the schedule."""
        if self.lidar is None:
            raise OptionError("this plant has no LiDAR (SensorConfig.lidar is None)")
        time = float(self.data.time) if time is None else time
        return self.lidar.scan(time, self.truth(time))


__all__ = ["ACCEL_16G", "GYRO_2000DPS", "IDEAL", "ChannelNoise", "GroundTruth", "ImuConfig",
           "ImuReading", "LidarConfig", "LidarScan", "MagnetometerConfig", "MagnetometerReading",
           "NoiseStack", "SensorConfig", "SensorReadings", "SensorSuite", "WheelSpeedConfig",
           "WheelSpeedReading"]
