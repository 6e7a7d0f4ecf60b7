"""One 2-D LiDAR revolution, validated on construction (issue 16).

A :class:`Scan` holds the beams of one revolution in the sensor frame (ISO
8855: x forward, y left, angles counter-clockwise from x, radians) with their
ranges [m].  ``NaN`` is "no return"; ``+inf`` (what some drivers write for a
beam that saw nothing) is stored as ``NaN`` too.  Negative ranges, non-finite
angles, arrays of different lengths, an empty scan and a non-finite time are
errors (:class:`ScanError`).

Timing.  ``time`` [s] is when the revolution starts; the sensor's pose at
``time`` is the pose a trajectory assigns to the scan.  A spinning LiDAR
such as the LD08 takes each beam at its own instant: ``offsets`` [s], when
given, is each beam's delay after ``time`` (>= 0), which is what de-skewing
algorithms use.  ``offsets=None`` means every beam was taken at ``time``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.errors import ForceinvError

__all__ = ["Scan", "ScanError", "check_scans"]


class ScanError(ForceinvError, ValueError):
    """Malformed odometry input: a scan, a sequence of scans or a pose trajectory."""


def _vector(name: str, values, size: int | None) -> np.ndarray:
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ScanError(f"scan {name} must be numbers") from None
    if array.ndim != 1:
        raise ScanError(f"scan {name} must be 1-D, got shape {array.shape}")
    if size is not None and array.size != size:
        raise ScanError(f"scan {name} has {array.size} values but angles has {size}: "
                        "every beam needs one of each")
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
class Scan:
    """One revolution of a 2-D LiDAR (module docstring).

    Parameters
    ----------
    time : float
        [s] Start of the revolution.
    angles : array_like
        [rad] Beam directions, counter-clockwise from the sensor's x axis (any order).
    ranges : array_like
        [m] Range of each beam; NaN (or +inf) for no return.
    intensities : array_like or None, default None
        Return strength of each beam (unitless), if the sensor gives one.
    offsets : array_like or None, default None
        [s] Each beam's delay after ``time`` (>= 0); None: all beams at ``time``.

    Raises
    ------
    ScanError
        For a non-finite time, an empty scan, arrays of different lengths,
        a non-finite angle or offset, a negative offset, or a negative or
        ``-inf`` range (the message names the beam).
    """

    time: float
    angles: np.ndarray
    ranges: np.ndarray
    intensities: np.ndarray | None = None
    offsets: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        try:
            time = float(self.time)
        except (TypeError, ValueError):
            raise ScanError(f"scan time {self.time!r} is not a number") from None
        if not math.isfinite(time):
            raise ScanError(f"scan time {time!r} is not finite")
        set_(self, "time", time)
        angles = _vector("angles", self.angles, None)
        if angles.size == 0:
            raise ScanError(f"empty scan at t={time:.6g} s: no beams")
        bad = ~np.isfinite(angles)
        if bad.any():
            raise ScanError(f"scan at t={time:.6g} s: angle of beam {int(np.argmax(bad))} "
                            "is not finite")
        ranges = np.array(_vector("ranges", self.ranges, angles.size))
        if np.any(ranges == -np.inf) or np.any(ranges < 0):
            k = int(np.argmax((ranges < 0) | (ranges == -np.inf)))
            raise ScanError(f"scan at t={time:.6g} s: range of beam {k} is {ranges[k]!r} "
                            "(ranges must be >= 0, NaN or +inf for no return)")
        ranges[np.isinf(ranges)] = np.nan
        ranges.flags.writeable = False
        set_(self, "angles", angles)
        set_(self, "ranges", ranges)
        if self.intensities is not None:
            set_(self, "intensities", _vector("intensities", self.intensities, angles.size))
        if self.offsets is not None:
            offsets = _vector("offsets", self.offsets, angles.size)
            if not np.all(np.isfinite(offsets)) or np.any(offsets < 0):
                k = int(np.argmax(~np.isfinite(offsets) | (offsets < 0)))
                raise ScanError(f"scan at t={time:.6g} s: offset of beam {k} is "
                                f"{offsets[k]!r} (must be finite and >= 0 s)")
            set_(self, "offsets", offsets)

    def __len__(self) -> int:
        return int(self.angles.size)

    @property
    def valid(self) -> np.ndarray:
        """Boolean mask of the beams with a return."""
        return np.isfinite(self.ranges)

    def points(self) -> np.ndarray:
        """(n, 2) float64 end points of the valid returns in the sensor frame [m]."""
        valid = self.valid
        r, a = self.ranges[valid], self.angles[valid]
        return np.column_stack((r * np.cos(a), r * np.sin(a)))

    def valid_offsets(self) -> np.ndarray:
        """[s] The offsets of the valid returns (zeros when the scan has none)."""
        if self.offsets is None:
            return np.zeros(int(np.count_nonzero(self.valid)))
        return np.asarray(self.offsets[self.valid])

    @classmethod
    def from_lidar(cls, scan) -> Scan:
        """A :class:`Scan` from the MuJoCo car's :class:`~forceinv.plants.mujoco.LidarScan`."""
        return cls(scan.time, scan.angles, scan.ranges)


def check_scans(scans) -> list[Scan]:
    """The scans as a list, checked to be :class:`Scan` objects with increasing times.

    Parameters
    ----------
    scans : iterable of Scan
        The revolutions in the order they were taken.

    Returns
    -------
    list of Scan
        The same scans.

    Raises
    ------
    ScanError
        When the sequence is empty, an item is not a Scan, or a scan's time is
        not later than the one before it (the message names both indices).
    """
    scans = list(scans)
    if not scans:
        raise ScanError("no scans: odometry needs at least one")
    for k, scan in enumerate(scans):
        if not isinstance(scan, Scan):
            raise ScanError(f"item {k} is a {type(scan).__name__}, not a forceinv.odometry.Scan")
        if k and not scan.time > scans[k - 1].time:
            raise ScanError(f"scan times must increase: scan {k} at t={scan.time:.6g} s "
                            f"follows scan {k - 1} at t={scans[k - 1].time:.6g} s")
    return scans
