"""A time-stamped SE(2) trajectory: what odometry estimates and ground truth provides."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceinv.odometry import se2
from forceinv.odometry.scan import ScanError

__all__ = ["PoseTrajectory"]


def _column(name: str, values) -> np.ndarray:
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ScanError(f"trajectory {name} must be numbers") from None
    if array.ndim != 1:
        raise ScanError(f"trajectory {name} must be 1-D, got shape {array.shape}")
    return array


@dataclass(frozen=True, eq=False)
class PoseTrajectory:
    """Poses (x [m], y [m], yaw [rad]) of a sensor at strictly increasing times [s].

    Parameters
    ----------
    times : array_like
        [s] Strictly increasing time stamps.
    x, y : array_like
        [m] Position in the trajectory's world frame.
    yaw : array_like
        [rad] Heading, counter-clockwise; stored wrapped to [-pi, pi).

    Raises
    ------
    ScanError
        When the arrays differ in length, are empty, hold a non-finite value
        or the times do not strictly increase (the message names the index).
    """

    times: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray

    def __post_init__(self) -> None:
        columns = {name: _column(name, getattr(self, name)) for name in ("times", "x", "y", "yaw")}
        n = columns["times"].size
        if n == 0:
            raise ScanError("empty trajectory: no poses")
        for name, values in columns.items():
            if values.size != n:
                raise ScanError(f"trajectory {name} has {values.size} values, times has {n}")
            bad = ~np.isfinite(values)
            if bad.any():
                raise ScanError(f"trajectory {name}[{int(np.argmax(bad))}] is not finite")
        step = np.diff(columns["times"])
        if np.any(step <= 0):
            k = int(np.argmax(step <= 0)) + 1
            raise ScanError(f"trajectory times must strictly increase: times[{k}]="
                            f"{columns['times'][k]!r} after times[{k - 1}]="
                            f"{columns['times'][k - 1]!r}")
        columns["yaw"] = se2.wrap_angle(columns["yaw"])
        for name, values in columns.items():
            values.flags.writeable = False
            object.__setattr__(self, name, values)

    @classmethod
    def from_poses(cls, times, poses) -> PoseTrajectory:
        """From times (n,) and an (n, 3) array of (x, y, yaw)."""
        poses = np.asarray(poses, float)
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise ScanError(f"poses must be an (n, 3) array of (x, y, yaw), got {poses.shape}")
        return cls(times, poses[:, 0], poses[:, 1], poses[:, 2])

    def __len__(self) -> int:
        return int(self.times.size)

    @property
    def poses(self) -> np.ndarray:
        """(n, 3) array of (x, y, yaw)."""
        return np.column_stack((self.x, self.y, self.yaw))

    @property
    def distance(self) -> float:
        """[m] Length of the polyline through the positions."""
        return float(np.sum(np.hypot(np.diff(self.x), np.diff(self.y))))

    @property
    def duration(self) -> float:
        """[s] Time from the first pose to the last."""
        return float(self.times[-1] - self.times[0])

    def interpolate(self, times) -> PoseTrajectory:
        """The poses at ``times``: linear in x and y, yaw along the shorter arc.

        Parameters
        ----------
        times : array_like
            [s] Strictly increasing times inside ``[times[0], times[-1]]``.

        Returns
        -------
        PoseTrajectory
            The interpolated poses.

        Raises
        ------
        ScanError
            When a time lies outside the trajectory's span (or the times do not increase).
        """
        query = _column("query times", times)
        t0, t1 = float(self.times[0]), float(self.times[-1])
        tol = 1e-9 * max(1.0, abs(t0), abs(t1))
        outside = (query < t0 - tol) | (query > t1 + tol)
        if outside.any():
            k = int(np.argmax(outside))
            raise ScanError(f"time {query[k]!r} s is outside the trajectory's span "
                            f"[{t0:.6g}, {t1:.6g}] s")
        query = np.clip(query, t0, t1)
        if len(self) == 1:
            return PoseTrajectory(query, np.full_like(query, self.x[0]),
                                  np.full_like(query, self.y[0]), np.full_like(query, self.yaw[0]))
        unwrapped = np.unwrap(self.yaw)
        return PoseTrajectory(query, np.interp(query, self.times, self.x),
                              np.interp(query, self.times, self.y),
                              np.interp(query, self.times, unwrapped))

    def overlap(self, other: PoseTrajectory) -> tuple[float, float] | None:
        """The common time span ``(start, end)`` with ``other``, or None when there is none."""
        start = max(float(self.times[0]), float(other.times[0]))
        end = min(float(self.times[-1]), float(other.times[-1]))
        return (start, end) if end >= start else None
