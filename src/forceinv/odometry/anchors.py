"""The two anchors of the benchmark: KISS-ICP and small_gicp on 2-D scans (issue 16).

Both libraries register 3-D clouds; a 2-D scan is handed to them in the
horizontal plane of the sensor and the 3-D result is projected back onto
SE(2) (x, y and the yaw of the rotation block).

* :class:`KissIcp` runs the ``kiss_icp`` package's own pipeline
  (``KissICP.register_frame``: adaptive threshold, voxel-hash local map,
  constant-velocity prior and, with ``deskew``, its motion compensation) on
  the points with z = 0.  KISS-ICP de-skews a revolution to the frame of its
  *last* beam; the pose reported here is moved back to the scan-start frame
  along KISS-ICP's own last motion, so every method is compared at the scan
  times.
* :class:`SmallGicp` registers each scan onto the previous one with
  ``small_gicp.align`` (GICP by default).  GICP fits a plane to each point's
  neighbours, which for points all at z = 0 is the floor: each return is
  therefore extruded into a short vertical column (``layers`` points over
  ``column_height``), so the neighbourhoods are the walls' vertical planes.

When a package is not installed, building the algorithm raises
:class:`~forceinv.errors.OptionError` saying which (the benchmark records the
method as skipped with that reason).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError
from forceinv.odometry import se2
from forceinv.odometry.icp import _check
from forceinv.odometry.methods import OdometryAlgorithm

__all__ = ["KissIcp", "KissIcpSettings", "SmallGicp", "SmallGicpSettings", "planar_pose"]


def planar_pose(matrix) -> np.ndarray:
    """(x, y, yaw) of a 4x4 homogeneous transform (yaw = atan2(R10, R00))."""
    m = np.asarray(matrix, float)
    return np.array([m[0, 3], m[1, 3], math.atan2(m[1, 0], m[0, 0])])


def _matrix(pose) -> np.ndarray:
    x, y, yaw = (float(v) for v in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[0, 3], m[1, 3] = x, y
    return m


def _require(module: str, extra: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise OptionError(f"the {module} package is not installed: pip install "
                          f"'forceinv[{extra}]'") from None


@dataclass(frozen=True)
class KissIcpSettings:
    """Settings of the KISS-ICP anchor (passed to ``kiss_icp.config.KISSConfig``).

    Parameters
    ----------
    max_range : float, default 8.0
        [m] Returns beyond this are dropped (the LD08's range).
    min_range : float, default 0.1
        [m] Returns closer than this are dropped.
    voxel_size : float, default 0.05
        [m] Voxel of KISS-ICP's local map.
    deskew : bool, default True
        Use KISS-ICP's motion compensation (needs per-beam offsets).
    initial_threshold : float, default 0.5
        [m] KISS-ICP's first correspondence threshold.
    min_motion : float, default 0.01
        [m] Motion below which KISS-ICP does not adapt its threshold.
    """

    max_range: float = 8.0
    min_range: float = 0.1
    voxel_size: float = 0.05
    deskew: bool = True
    initial_threshold: float = 0.5
    min_motion: float = 0.01

    def __post_init__(self) -> None:
        set_, label = object.__setattr__, "kiss_icp"
        set_(self, "min_range", _check(label, "min_range", self.min_range, 0.0))
        set_(self, "max_range", _check(label, "max_range", self.max_range, self.min_range,
                                       low_open=True))
        set_(self, "voxel_size", _check(label, "voxel_size", self.voxel_size, 0.0,
                                        low_open=True))
        set_(self, "initial_threshold", _check(label, "initial_threshold",
                                               self.initial_threshold, 0.0, low_open=True))
        set_(self, "min_motion", _check(label, "min_motion", self.min_motion, 0.0))
        if not isinstance(self.deskew, bool | np.bool_):
            raise OptionError(f"invalid kiss_icp setting deskew={self.deskew!r}: must be a bool")
        set_(self, "deskew", bool(self.deskew))


class KissIcp(OdometryAlgorithm):
    """KISS-ICP (``kiss-icp`` package) on the scan points with z = 0 (module docstring)."""

    name = "kiss_icp"
    Settings = KissIcpSettings
    deskews = True

    def __init__(self, **settings):
        self._kiss = _require("kiss_icp.kiss_icp", "odometry")
        self._config_module = _require("kiss_icp.config", "odometry")
        super().__init__(**settings)

    def reset(self) -> None:
        super().reset()
        s = self.settings
        config = self._config_module.KISSConfig()
        config.data.max_range = s.max_range
        config.data.min_range = s.min_range
        config.data.deskew = s.deskew
        config.mapping.voxel_size = s.voxel_size
        config.adaptive_threshold.initial_threshold = s.initial_threshold
        config.adaptive_threshold.min_motion_th = s.min_motion
        config.registration.max_num_threads = 1
        self._odometry = self._kiss.KissICP(config)
        self._pose = np.zeros(3)
        self._increment = np.zeros(3)
        self.skipped = 0

    def _update(self, scan) -> np.ndarray:
        points = scan.points()
        previous = self._pose
        if len(points) < 3:  # nothing to register: keep the last motion (constant velocity)
            self.skipped += 1
            return self._increment.copy()
        frame = np.column_stack((points, np.zeros(len(points))))
        offsets = scan.valid_offsets()
        span = float(offsets.max() - offsets.min()) if offsets.size else 0.0
        stamps = offsets if span > 0 else np.zeros(0)  # no stamps: KISS-ICP skips de-skew
        self._odometry.register_frame(frame, stamps.astype(np.float64))
        end_pose = planar_pose(self._odometry.last_pose)
        pose = end_pose
        if self.settings.deskew and span > 0 and self._previous_time is not None:
            # KISS-ICP's frame is the last beam's; step back along its last motion
            dt = scan.time - self._previous_time
            delta = planar_pose(self._odometry.last_delta)
            back = se2.interpolate(delta, -min(span / dt, 1.0) if dt > 0 else 0.0)
            pose = se2.compose(end_pose, back)
        if self._previous_time is None:
            self._origin = pose
            self._pose = np.zeros(3)
            return np.zeros(3)
        self._pose = se2.relative(self._origin, pose)
        self._increment = se2.relative(previous, self._pose)
        return self._increment.copy()


@dataclass(frozen=True)
class SmallGicpSettings:
    """Settings of the small_gicp anchor (``small_gicp.align`` frame to frame).

    Parameters
    ----------
    registration : str, default "GICP"
        ``"GICP"``, ``"ICP"`` or ``"PLANE_ICP"``.
    downsampling : float, default 0.03
        [m] Voxel of small_gicp's downsampling.
    max_correspondence : float, default 0.5
        [m] Largest matched distance.
    max_iterations : int, default 30
        Most iterations per pair.
    layers : int, default 3
        Points per vertical column of the extruded scan.
    column_height : float, default 0.2
        [m] Height of that column.
    """

    registration: str = "GICP"
    downsampling: float = 0.03
    max_correspondence: float = 0.5
    max_iterations: int = 30
    layers: int = 3
    column_height: float = 0.2

    def __post_init__(self) -> None:
        set_, label = object.__setattr__, "small_gicp"
        if self.registration not in ("GICP", "ICP", "PLANE_ICP"):
            raise OptionError(f"invalid small_gicp setting registration={self.registration!r}: "
                              "choose GICP, ICP or PLANE_ICP")
        set_(self, "downsampling", _check(label, "downsampling", self.downsampling, 0.0,
                                          low_open=True))
        set_(self, "max_correspondence", _check(label, "max_correspondence",
                                                self.max_correspondence, 0.0, low_open=True))
        set_(self, "max_iterations", _check(label, "max_iterations", self.max_iterations, 1,
                                            integer=True))
        set_(self, "layers", _check(label, "layers", self.layers, 2, integer=True))
        set_(self, "column_height", _check(label, "column_height", self.column_height, 0.0,
                                           low_open=True))


class SmallGicp(OdometryAlgorithm):
    """small_gicp registration of consecutive scans, extruded to vertical columns."""

    name = "small_gicp"
    Settings = SmallGicpSettings
    deskews = False

    def __init__(self, **settings):
        self._gicp = _require("small_gicp", "odometry")
        super().__init__(**settings)

    def reset(self) -> None:
        super().reset()
        self._target = None
        self._increment = np.zeros(3)
        self._dt = None
        self.skipped = 0

    def _column(self, points) -> np.ndarray:
        s = self.settings
        heights = np.linspace(-0.5, 0.5, s.layers) * s.column_height
        n = len(points)
        cloud = np.empty((n * s.layers, 3))
        cloud[:, :2] = np.tile(points, (s.layers, 1))
        cloud[:, 2] = np.repeat(heights, n)
        return cloud

    def _update(self, scan) -> np.ndarray:
        s = self.settings
        points = scan.points()
        cloud = self._column(points) if len(points) >= 3 else None
        if self._previous_time is None:
            self._target = cloud
            return np.zeros(3)
        dt = scan.time - self._previous_time
        guess = se2.interpolate(self._increment, dt / self._dt) if self._dt else np.zeros(3)
        increment = guess
        if cloud is None or self._target is None:
            self.skipped += 1
        else:
            result = self._gicp.align(self._target, cloud, _matrix(guess),
                                      registration_type=s.registration,
                                      downsampling_resolution=s.downsampling,
                                      max_correspondence_distance=s.max_correspondence,
                                      num_threads=1, max_iterations=s.max_iterations)
            increment = planar_pose(result.T_target_source)
        if cloud is not None:
            self._target = cloud
        self._increment, self._dt = np.asarray(increment, float), dt
        return self._increment.copy()
