"""The ICP family on ray-cast scans of a synthetic room."""

from __future__ import annotations

import numpy as np
import pytest

from forceinv.errors import OptionError
from forceinv.odometry import estimate, se2
from forceinv.odometry.icp import densify, deskew, icp, local_curvature

from .synthetic import room_scan


def test_icp_recovers_a_known_transform_on_a_room_scan():
    truth = np.array([0.25, -0.12, 0.12])
    first = room_scan([0.0, 0.0, 0.0])
    second = room_scan(truth)
    target = densify(first.points(), np.arctan2(*first.points()[:, ::-1].T), 0.01, 0.3)
    result = icp(second.points(), target, max_iterations=100, tolerance=1e-7)
    assert np.allclose(result.pose[:2], truth[:2], atol=5e-3)
    assert abs(result.pose[2] - truth[2]) < 2e-3
    assert result.matches > 200


def test_plain_icp_without_densification_is_biased_by_the_beam_spacing():
    truth = np.array([0.1, -0.05, 0.05])
    first, second = room_scan([0.0, 0.0, 0.0]), room_scan(truth)
    raw = icp(second.points(), first.points(), max_iterations=100, tolerance=1e-7).pose
    target = densify(first.points(), np.arctan2(*first.points()[:, ::-1].T), 0.01, 0.3)
    dense = icp(second.points(), target, max_iterations=100, tolerance=1e-7).pose
    assert np.linalg.norm(dense[:2] - truth[:2]) < np.linalg.norm(raw[:2] - truth[:2])


def test_densify_adds_points_on_the_segment_between_close_neighbours_only():
    points = np.array([[1.0, 0.0], [1.0, 0.1], [5.0, 3.0]])
    angles = np.arctan2(points[:, 1], points[:, 0])
    dense = densify(points, angles, 0.02, 0.3)
    added = dense[3:]
    assert len(added) == 4  # 0.1 m gap at 0.02 m spacing; the 5 m gaps stay open
    assert np.allclose(added[:, 0], 1.0) and np.all((added[:, 1] > 0) & (added[:, 1] < 0.1))


def test_deskew_moves_each_beam_to_the_scan_start_frame():
    motion = np.array([0.4, 0.0, 0.3])  # fast and turning: the skew is large
    skewed = room_scan([0.0, 0.0, 0.0], motion=motion)
    still = room_scan([0.0, 0.0, 0.0])
    fixed = deskew(skewed.points(), skewed.valid_offsets(), motion, 0.1)
    from scipy.spatial import cKDTree

    target = densify(still.points(), np.arctan2(*still.points()[:, ::-1].T), 0.005, 0.3)
    before = np.median(cKDTree(target).query(skewed.points())[0])
    after = np.median(cKDTree(target).query(fixed)[0])
    assert after < 0.005 < before


def test_de_skewing_icp_tracks_a_fast_turning_sensor_better():
    motion = np.array([0.35, 0.0, 0.25])  # per 0.1 s scan: 3.5 m/s, 2.5 rad/s
    pose, scans = np.array([-1.5, -0.5, 0.3]), []
    for k in range(6):
        scans.append(room_scan(pose, 0.1 * k, motion=motion))
        pose = se2.compose(pose, motion)
    errors = {}
    for flag in (True, False):
        trajectory = estimate(scans, "svd_icp", deskew=flag)
        steps = se2.relative(trajectory.poses[:-1], trajectory.poses[1:])
        errors[flag] = np.abs(steps[2:] - motion).max()
    assert errors[True] < 0.02 and errors[True] < 0.5 * errors[False]


def test_curvature_is_zero_on_a_line_and_large_at_a_corner():
    line = np.column_stack((np.linspace(0, 1, 21), np.zeros(21)))
    corner = np.vstack((line, np.column_stack((np.ones(20), np.linspace(0.05, 1, 20)))))
    assert np.allclose(local_curvature(line, 5), 0.0, atol=1e-12)
    curvature = local_curvature(corner, 5)
    assert curvature[20] > 0.1 > curvature[5]


def test_shi_tomasi_features_sit_on_the_room_corners_and_boxes():
    pytest.importorskip("cv2")
    from forceinv.odometry.raster import rasterize, shi_tomasi_features

    points = room_scan([0.3, 0.2, 0.0]).points()
    corners = shi_tomasi_features(points)
    assert len(corners) >= 4
    from scipy.spatial import cKDTree

    distance, _ = cKDTree(points).query(corners)
    assert np.median(distance) < 0.1  # features lie on the scanned structure
    raster = rasterize(points, 0.05)
    assert raster.image.dtype == np.uint8 and raster.image.max() == 255
    assert np.allclose(raster.to_metric(raster.to_pixels(points)), points)
    with pytest.raises(OptionError, match="resolution"):
        rasterize(points, 0.0)


def test_a_scan_without_returns_keeps_the_constant_velocity_prediction():
    motion = np.array([0.1, 0.0, 0.02])
    scans = [room_scan(se2.compose(np.zeros(3), motion * k), 0.1 * k) for k in range(3)]
    from forceinv.odometry import Scan

    blind = Scan(0.3, scans[0].angles, np.full(len(scans[0]), np.nan))
    from forceinv.odometry import make

    algorithm = make("svd_icp")
    increments = [algorithm.update(s) for s in [*scans, blind]]
    assert np.allclose(increments[-1], increments[-2])
    assert algorithm.skipped == 1


def test_point_to_line_icp_recovers_a_known_transform_on_a_room_scan():
    from scipy.spatial import cKDTree

    from forceinv.odometry.icp import icp_line, line_normals

    truth = np.array([0.25, -0.12, 0.12])
    first, second = room_scan([0.0, 0.0, 0.0]), room_scan(truth)
    points = first.points()
    normals = line_normals(points, np.arctan2(points[:, 1], points[:, 0]), 0.3)
    ordered = points[np.argsort(np.arctan2(points[:, 1], points[:, 0]), kind="stable")]
    result = icp_line(second.points(), cKDTree(ordered), normals, max_iterations=50,
                      tolerance=1e-8)
    assert np.allclose(result.pose[:2], truth[:2], atol=3e-3)
    assert abs(result.pose[2] - truth[2]) < 1e-3


def test_line_normals_are_perpendicular_to_a_wall():
    from forceinv.odometry.icp import line_normals

    wall = np.column_stack((np.full(11, 2.0), np.linspace(-1, 1, 11)))  # the wall x = 2
    normals = line_normals(wall, np.arctan2(wall[:, 1], wall[:, 0]), 0.3)
    assert np.allclose(np.abs(normals[:, 0]), 1.0) and np.allclose(normals[:, 1], 0.0)


def test_point_to_line_keeps_the_prior_along_a_featureless_corridor():
    # two parallel walls: the motion along them is unobservable, across them it is not
    y = np.r_[np.full(200, 1.0), np.full(200, -1.0)]
    x = np.r_[np.linspace(-6, 6, 200), np.linspace(-6, 6, 200)]
    corridor = np.column_stack((x, y))
    truth = np.array([0.3, 0.05, 0.0])
    seen = se2.transform_points(se2.inverse(truth), corridor[np.abs(corridor[:, 0]) < 5])
    from scipy.spatial import cKDTree

    from forceinv.odometry.icp import icp_line

    normals = np.column_stack((np.zeros(len(corridor)), np.ones(len(corridor))))
    prior = np.array([0.25, 0.0, 0.0])
    result = icp_line(seen, cKDTree(corridor), normals, prior, max_iterations=30)
    assert abs(result.pose[1] - truth[1]) < 1e-6  # across: measured
    assert abs(result.pose[0] - prior[0]) < 1e-6  # along: the prior, untouched


def test_the_line_metric_is_a_setting_of_the_icp_family():
    from forceinv.odometry import make

    assert make("svd_icp", metric="line").settings.metric == "line"
    with pytest.raises(OptionError, match="metric='plane'"):
        make("curvature_icp", metric="plane")
