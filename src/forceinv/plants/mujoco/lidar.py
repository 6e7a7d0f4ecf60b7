"""A 2-D scanning LiDAR on the MuJoCo car, modelled on the LDROBOT LD08.

Angles.  The real LD08 reports each point's scan angle in degrees, 0 at the
sensor's forward mark and *increasing clockwise* seen from above.  A
:class:`LidarScan` keeps that form as ``raw_angles`` [rad, clockwise, in
[0, 2 pi)] with ``raw_ranges`` in the order the sensor emits the beams (beam
k at ``2 pi k / beams``), and the ISO 8855 form that estimators and the gym
environment use: ``angles`` [rad] counter-clockwise from the sensor's forward
axis, wrapped to [-pi, pi) and sorted increasing, with ``ranges`` in that
order.  The two describe the same beams: ``angles = wrap(-raw_angles)``.

Timing.  A revolution takes ``1 / rate`` seconds on the real sensor; here
every revolution is cast at one instant, its start ``time``, in one batched
``mujoco.mj_multiRay`` call, from the sensor's pose at that instant
(``origin``).  The scan skew a moving real sensor shows (its beams leave from
different poses over the revolution) is therefore not modelled; de-skewing
code can be tested by adding it on top of the ground-truth trajectory.

Ranges.  Rays see every geom outside the car's own geom group (walls, tag
boards, the ground when the car pitches) up to ``range_max``; a return closer
than ``range_min`` or beyond ``range_max``, no hit, and a dropout (each beam
independently with probability ``dropout``) read NaN.  Range noise is
Gaussian with standard deviation ``range_noise`` [m], added before the range
limits are applied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError
from forceinv.plants.mujoco.options import check_options
from forceinv.plants.mujoco.options import finite_option as _finite
from forceinv.plants.mujoco.options import position_option as _position

CAR_GEOM_GROUP = 2
"""MJCF geom group of the car's own geoms (chassis shell, tires, bumper); the LiDAR skips it."""


@dataclass(frozen=True)
class LidarConfig:
    """Settings of the 2-D LiDAR (defaults: LDROBOT LD08).

    Parameters
    ----------
    rate : float, default 10.0
        [Hz] Revolutions per second.
    beams : int, default 360
        Beams per revolution, evenly spaced.
    range_min, range_max : float, default 0.1, 8.0
        [m] Valid range; returns outside it read NaN.
    range_noise : float, default 0.0
        [m] Standard deviation of the Gaussian range noise.
    dropout : float, default 0.0
        Probability that a beam returns nothing (NaN), independently per beam.
    position : (x, y, z) or None, default None
        [m] Mount point in the chassis frame, from the CG; None: above the CG
        at half the CG height.
    yaw : float, default 0.0
        [rad] Mount yaw of the sensor's forward mark, counter-clockwise.
    """

    rate: float = 10.0
    beams: int = 360
    range_min: float = 0.1
    range_max: float = 8.0
    range_noise: float = 0.0
    dropout: float = 0.0
    position: tuple | None = None
    yaw: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "rate", _finite("lidar", "rate", self.rate, 0.0, low_open=True))
        beams = self.beams
        if isinstance(beams, bool) or not isinstance(beams, int | np.integer) or beams < 1:
            raise OptionError(f"invalid lidar.beams={beams!r}: must be an integer >= 1")
        set_(self, "beams", int(beams))
        set_(self, "range_min", _finite("lidar", "range_min", self.range_min, 0.0))
        set_(self, "range_max", _finite("lidar", "range_max", self.range_max, self.range_min,
                                        low_open=True))
        set_(self, "range_noise", _finite("lidar", "range_noise", self.range_noise, 0.0))
        set_(self, "dropout", _finite("lidar", "dropout", self.dropout, 0.0, 1.0))
        set_(self, "position", _position("lidar", "position", self.position))
        set_(self, "yaw", _finite("lidar", "yaw", self.yaw))

    @classmethod
    def from_options(cls, options) -> LidarConfig:
        """Build from a mapping; an unknown key raises :class:`OptionError` naming it."""
        return cls(**check_options(cls, options, "lidar"))

    def mount(self, params) -> tuple[float, float, float]:
        """The mount point [m] in the chassis frame for the car ``params``."""
        return self.position or (0.0, 0.0, 0.5 * params.cg_height)


@dataclass(frozen=True, eq=False)
class LidarScan:
    """One LiDAR revolution (see the module docstring for the two angle forms).

    Attributes
    ----------
    time : float
        [s] Simulation time of the revolution (all beams are cast at it).
    angles : ndarray
        [rad] ISO: counter-clockwise from the sensor's forward axis, in [-pi, pi), increasing.
    ranges : ndarray
        [m] Range of each beam of ``angles``; NaN for no valid return.
    origin : tuple
        The sensor's world pose (x [m], y [m], yaw [rad]) at ``time``.
    raw_angles : ndarray
        [rad] As the LD08 reports them: clockwise from the forward mark, in [0, 2 pi),
        in emission order.
    raw_ranges : ndarray
        [m] Ranges in emission order (``raw_ranges[k]`` belongs to ``raw_angles[k]``).
    truth : GroundTruth
        The car's true pose and body velocities at ``time``.
    """

    time: float
    angles: np.ndarray
    ranges: np.ndarray
    origin: tuple
    raw_angles: np.ndarray
    raw_ranges: np.ndarray
    truth: object = None

    def as_dict(self) -> dict:
        """``time``, ``angles``, ``ranges``, ``origin`` (the gym environment's form)."""
        return {"time": self.time, "angles": self.angles, "ranges": self.ranges,
                "origin": self.origin}

    def points(self, frame: str = "sensor") -> np.ndarray:
        """(n, 2) end points of the valid beams, in the sensor frame or the world frame."""
        valid = np.isfinite(self.ranges)
        r, a = self.ranges[valid], self.angles[valid]
        if frame == "sensor":
            return np.column_stack((r * np.cos(a), r * np.sin(a)))
        if frame == "world":
            x, y, yaw = self.origin
            return np.column_stack((x + r * np.cos(a + yaw), y + r * np.sin(a + yaw)))
        raise OptionError(f"unknown frame={frame!r}; choose 'sensor' or 'world'")


class Lidar:
    """Casts the revolutions of one :class:`LidarConfig` on a compiled model.

    ``site`` is the sensor's MJCF site (its x axis the forward mark, z up).
    """

    def __init__(self, model, data, config: LidarConfig, site: int, rng: np.random.Generator):
        import mujoco

        self._multi_ray = mujoco.mj_multiRay
        self.model, self.data, self.config, self.site = model, data, config, site
        self.rng = rng
        n = config.beams
        self.raw_angles = 2.0 * np.pi * np.arange(n) / n
        iso = -self.raw_angles
        self._local = np.column_stack((np.cos(iso), np.sin(iso), np.zeros(n)))
        wrapped = (iso + np.pi) % (2.0 * np.pi) - np.pi
        self._order = np.argsort(wrapped, kind="stable")
        self.angles = wrapped[self._order]
        self.angles.flags.writeable = False
        self.raw_angles.flags.writeable = False
        self._geomgroup = np.ones(6, np.uint8)
        self._geomgroup[CAR_GEOM_GROUP] = 0
        self._geomid = np.zeros(n, np.int32)
        self._dist = np.zeros(n)

    def cast(self) -> tuple[np.ndarray, tuple]:
        """Raw-order ranges and the sensor's (x, y, yaw) for the current kinematics."""
        c, d = self.config, self.data
        origin = d.site_xpos[self.site]
        rot = d.site_xmat[self.site].reshape(3, 3)
        directions = self._local @ rot.T
        self._multi_ray(self.model, d, origin, directions.ravel(), self._geomgroup, 1, -1,
                           self._geomid, self._dist, None, c.beams, c.range_max)
        ranges = self._dist.copy()
        ranges[self._geomid < 0] = np.nan
        if c.range_noise > 0.0:
            ranges += c.range_noise * self.rng.standard_normal(c.beams)
        if c.dropout > 0.0:
            ranges[self.rng.random(c.beams) < c.dropout] = np.nan
        with np.errstate(invalid="ignore"):
            ranges[(ranges < c.range_min) | (ranges > c.range_max)] = np.nan
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        return ranges, (float(origin[0]), float(origin[1]), yaw)

    def scan(self, time: float, truth=None) -> LidarScan:
        """One revolution at ``time`` (the current state of ``data``)."""
        raw, origin = self.cast()
        raw.flags.writeable = False
        ranges = raw[self._order]
        ranges.flags.writeable = False
        return LidarScan(time=time, angles=self.angles, ranges=ranges, origin=origin,
                         raw_angles=self.raw_angles, raw_ranges=raw, truth=truth)
