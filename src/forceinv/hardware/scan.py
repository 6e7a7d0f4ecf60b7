"""The LiDAR scan record the hardware readers emit: :class:`forceinv.odometry.Scan`.

One type serves the drivers, the recorder and the odometry algorithms; this module keeps
the name importable from ``forceinv.hardware.scan``.
"""

from __future__ import annotations

from forceinv.odometry.scan import Scan

__all__ = ["Scan"]
