"""Scans and trajectories refuse bad input with clear errors (issue 16, bad input)."""

from __future__ import annotations

import numpy as np
import pytest

from forceinv.errors import ForceinvError
from forceinv.odometry import PoseTrajectory, Scan, ScanError, check_scans, estimate


def test_points_are_the_valid_returns_in_the_sensor_frame():
    scan = Scan(0.0, [0.0, np.pi / 2, np.pi, -np.pi / 2], [1.0, np.nan, 2.0, np.inf])
    assert np.allclose(scan.points(), [[1.0, 0.0], [-2.0, 0.0]])
    assert scan.valid.tolist() == [True, False, True, False]
    assert np.isnan(scan.ranges[3])  # +inf (no return) is stored as NaN


def test_scan_errors_are_forceinv_value_errors():
    assert issubclass(ScanError, ForceinvError) and issubclass(ScanError, ValueError)


@pytest.mark.parametrize("kwargs, match", [
    ({"time": 0.0, "angles": [0.0, 1.0], "ranges": [1.0]}, "has 1 values but angles has 2"),
    ({"time": 0.0, "angles": [0.0, 1.0], "ranges": [1.0, 2.0], "intensities": [1.0]},
     "intensities has 1 values"),
    ({"time": 0.0, "angles": [], "ranges": []}, "empty scan"),
    ({"time": float("nan"), "angles": [0.0], "ranges": [1.0]}, "not finite"),
    ({"time": 0.0, "angles": [0.0, np.nan], "ranges": [1.0, 1.0]}, "angle of beam 1"),
    ({"time": 0.0, "angles": [0.0, 1.0], "ranges": [1.0, -0.5]}, "range of beam 1"),
    ({"time": 0.0, "angles": [0.0, 1.0], "ranges": [1.0, -np.inf]}, "range of beam 1"),
    ({"time": 0.0, "angles": [[0.0, 1.0]], "ranges": [[1.0, 1.0]]}, "1-D"),
    ({"time": 0.0, "angles": [0.0, 1.0], "ranges": [1.0, 1.0], "offsets": [0.0, -0.1]},
     "offset of beam 1"),
])
def test_malformed_scans_raise(kwargs, match):
    with pytest.raises(ScanError, match=match):
        Scan(**kwargs)


def test_an_all_nan_scan_is_valid_and_has_no_points():
    scan = Scan(0.0, [0.0, 1.0], [np.nan, np.inf])
    assert scan.points().shape == (0, 2)


def test_non_monotonic_scan_times_are_refused_naming_the_scans():
    scans = [Scan(t, [0.0, 1.0, 2.0], [1.0, 1.0, 1.0]) for t in (0.0, 0.2, 0.1)]
    with pytest.raises(ScanError, match="scan 2 at t=0.1 s follows scan 1"):
        check_scans(scans)
    with pytest.raises(ScanError, match="scan 2"):
        estimate(scans, "svd_icp")


def test_no_scans_and_wrong_items_are_refused():
    with pytest.raises(ScanError, match="no scans"):
        check_scans([])
    with pytest.raises(ScanError, match="not a forceinv.odometry.Scan"):
        check_scans([{"time": 0.0}])


def test_trajectory_validation():
    with pytest.raises(ScanError, match="strictly increase"):
        PoseTrajectory([0.0, 0.0], [0, 1], [0, 0], [0, 0])
    with pytest.raises(ScanError, match="y has 1 values"):
        PoseTrajectory([0.0, 1.0], [0, 1], [0], [0, 0])
    with pytest.raises(ScanError, match=r"x\[1\] is not finite"):
        PoseTrajectory([0.0, 1.0], [0, np.nan], [0, 0], [0, 0])
    with pytest.raises(ScanError, match="empty"):
        PoseTrajectory([], [], [], [])


def test_interpolation_takes_the_short_way_round_the_circle():
    trajectory = PoseTrajectory([0.0, 1.0], [0.0, 2.0], [0.0, -2.0], [3.0, -3.0])
    middle = trajectory.interpolate([0.5])
    assert np.allclose([middle.x[0], middle.y[0]], [1.0, -1.0])
    assert abs(abs(middle.yaw[0]) - np.pi) < 1e-9  # through +-pi, not through 0
    with pytest.raises(ScanError, match="outside the trajectory's span"):
        trajectory.interpolate([1.5])
