"""A time-stamped 2-D LiDAR scan in the sensor's frame (the record issue 16's odometry reads).

It lives here until the odometry package exists; its fields are exactly the ones that
package names, so it can move there unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Scan"]


@dataclass(frozen=True)
class Scan:
    """One revolution of a planar LiDAR.

    Attributes
    ----------
    time : float
        Host time of the revolution's first packet [s].
    angles : numpy.ndarray
        (n,) beam angles [rad], ISO 8855 (counter-clockwise from the sensor's x axis seen
        from above), in (-pi, pi], ascending.
    ranges : numpy.ndarray
        (n,) ranges [m]; NaN where the beam has no valid return.
    intensities : numpy.ndarray or None
        (n,) return strengths (the LD08's confidence byte), or None.
    """

    time: float
    angles: np.ndarray
    ranges: np.ndarray
    intensities: np.ndarray | None = None

    def __post_init__(self):
        angles = np.asarray(self.angles, dtype=float)
        ranges = np.asarray(self.ranges, dtype=float)
        if angles.ndim != 1 or angles.shape != ranges.shape:
            raise ValueError(f"scan angles {angles.shape} and ranges {ranges.shape} must be "
                             "1-D arrays of one length")
        object.__setattr__(self, "angles", angles)
        object.__setattr__(self, "ranges", ranges)
        if self.intensities is not None:
            intensities = np.asarray(self.intensities, dtype=float)
            if intensities.shape != angles.shape:
                raise ValueError(f"scan intensities {intensities.shape} do not match the "
                                 f"angles {angles.shape}")
            object.__setattr__(self, "intensities", intensities)

    def points(self) -> np.ndarray:
        """(m, 2) Cartesian points [m] of the valid returns, in the sensor's ISO frame."""
        valid = np.isfinite(self.ranges)
        r, a = self.ranges[valid], self.angles[valid]
        return np.column_stack([r * np.cos(a), r * np.sin(a)])
