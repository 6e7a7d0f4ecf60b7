"""2-D LiDAR odometry: scans, SE(2) trajectories, the thesis' algorithms and metrics (issue 16).

    from forceinv.odometry import Scan, estimate, evaluate, METHODS
    scans = [Scan(t, angles, ranges) for t, angles, ranges in my_log]
    trajectory = estimate(scans, method="svd_icp")   # the sensor's pose, first scan = identity
    metrics = evaluate(trajectory, ground_truth)       # .ate [m], .rte [m], .hdg [rad]

:data:`METHODS` names the algorithms (thesis App. C.2.4 and the KISS-ICP and
small_gicp anchors); :mod:`.methods` says what an algorithm is.  The synthetic
MuJoCo sessions of the benchmark are in :mod:`.sessions`,
``forceinv bench odometry`` runs every method on every session.
"""

from __future__ import annotations

from forceinv.odometry.methods import METHODS, estimate, make, method_class
from forceinv.odometry.metrics import OdometryMetrics, evaluate
from forceinv.odometry.scan import Scan, ScanError, check_scans
from forceinv.odometry.trajectory import PoseTrajectory

__all__ = ["METHODS", "OdometryMetrics", "PoseTrajectory", "Scan", "ScanError", "check_scans",
           "estimate", "evaluate", "make", "method_class"]
