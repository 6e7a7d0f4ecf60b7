"""Building blocks of the thesis' odometry (App. C.2.2-C.2.3, A.5) on synthetic geometry."""

from __future__ import annotations

import numpy as np
import pytest

from forceinv.errors import OptionError
from forceinv.odometry.circulation import contour_moments
from forceinv.odometry.clustering import (
    CLUSTER_METHODS,
    cluster_points,
    feature_clusters,
    radius_components,
    score_clustering,
)
from forceinv.odometry.curves import (
    curve_from_cluster,
    fit_polynomial,
    irls_huber,
    order_by_angle,
    split_chain,
)
from forceinv.odometry.local_frame import pca_local_frame
from forceinv.odometry.polynomial import PolyRansac, align_curves, match_curves
from forceinv.odometry.temporal_cluster import (
    ClusterKalmanFilter,
    ClusterTracker,
    SlidingWindowOdometry,
    TemporalCluster,
)


def wall(start, end, spacing=0.02, noise=0.0, rng=None):
    start, end = np.asarray(start, float), np.asarray(end, float)
    count = int(np.ceil(np.hypot(*(end - start)) / spacing)) + 1
    points = start + np.linspace(0.0, 1.0, count)[:, None] * (end - start)
    if noise:
        points = points + rng.normal(0.0, noise, points.shape)
    return points


# ----------------------------------------------------------------------------- PCA frame

def test_pca_frame_axis_is_sign_fixed_and_independent_of_point_order():
    rng = np.random.default_rng(3)
    points = wall((2.0, 1.0), (0.5, 3.0), noise=0.005, rng=rng)  # runs towards -x
    frames = [pca_local_frame(points), pca_local_frame(points[::-1]),
              pca_local_frame(points[rng.permutation(len(points))])]
    for frame in frames:
        assert frame.rotation[0, 0] > 0  # major axis in the +x half-plane
        assert np.linalg.det(frame.rotation) == pytest.approx(1.0)
        np.testing.assert_allclose(frame.rotation, frames[0].rotation, atol=1e-12)
        np.testing.assert_allclose(frame.centroid, points.mean(axis=0), atol=1e-12)
    direction = np.array([-1.5, 2.0]) / 2.5
    assert abs(frames[0].rotation[:, 0] @ direction) == pytest.approx(1.0, abs=1e-4)
    assert frames[0].variances[0] > 100 * frames[0].variances[1]


def test_pca_frame_of_a_wall_along_y_points_up():
    frame = pca_local_frame(wall((1.0, 2.0), (1.0, -2.0)))
    np.testing.assert_allclose(frame.rotation[:, 0], [0.0, 1.0], atol=1e-12)
    with pytest.raises(OptionError):
        pca_local_frame(np.zeros((1, 2)))


# ----------------------------------------------------------------------------- curves

def test_irls_huber_rejects_gross_outliers_where_least_squares_does_not():
    rng = np.random.default_rng(0)
    u = np.linspace(-1.0, 1.0, 200)
    truth = np.array([0.2, -0.5, 0.3])
    X = np.vander(u, 3, increasing=True)
    y = X @ truth + rng.normal(0.0, 0.005, u.size)
    outliers = rng.choice(u.size, 40, replace=False)
    y[outliers] += rng.uniform(0.3, 0.8, outliers.size)
    ordinary = np.linalg.lstsq(X, y, rcond=None)[0]
    robust, weights = irls_huber(X, y, delta=0.03)
    assert np.max(np.abs(robust - truth)) < 0.2 * np.max(np.abs(ordinary - truth))
    assert np.max(np.abs(robust - truth)) < 0.03
    assert np.all(weights[outliers] < 0.15)
    assert np.median(weights[np.setdiff1d(np.arange(u.size), outliers)]) == 1.0


def test_fitted_polynomial_recovers_known_coefficients():
    # a symmetric arc y = 1 + 0.4 x^2: its principal axis is x, its centroid (0, mean y)
    x = np.linspace(-1.0, 1.0, 81)
    points = np.column_stack((x, 1.0 + 0.4 * x**2))
    model = fit_polynomial(points, degree=2)
    np.testing.assert_allclose(model.frame.rotation, np.eye(2), atol=1e-12)
    offset = 1.0 - points[:, 1].mean()
    np.testing.assert_allclose(model.coefficients, [offset, 0.0, 0.4], atol=1e-9)
    assert model.inlier_ratio == 1.0 and model.mse < 1e-20
    assert model.support == pytest.approx(2.0)


def test_fitted_curve_passes_through_a_rotated_cubic():
    u = np.linspace(-0.8, 0.8, 60)
    local = np.column_stack((u, 0.05 + 0.1 * u - 0.2 * u**3))
    angle = 0.7
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    points = local @ rotation.T + [3.0, -1.0]
    model = fit_polynomial(points, degree=3)
    feet, normals, inside = model.closest(points)
    assert inside[1:-1].all()  # the cubic is not exactly a polynomial in its own PCA frame
    np.testing.assert_allclose(feet, points, atol=2e-3)
    np.testing.assert_allclose(np.hypot(*normals.T), 1.0)


def test_curve_from_cluster_applies_the_rejection_rules():
    rng = np.random.default_rng(1)
    good = curve_from_cluster(wall((0.0, 0.0), (1.5, 0.5), noise=0.005, rng=rng))
    assert good is not None and good.inlier_ratio > 0.95
    assert good.support == pytest.approx(np.hypot(1.5, 0.5), abs=0.05)
    short = wall((0.0, 0.0), (0.2, 0.0), spacing=0.01)
    assert fit_polynomial(short).support < 0.3
    assert curve_from_cluster(short) is None
    blob = rng.normal(0.0, 0.3, (200, 2))
    assert fit_polynomial(blob).inlier_ratio < 0.5
    assert curve_from_cluster(blob) is None


def test_split_chain_cuts_a_corner_into_its_two_walls():
    corner = np.concatenate((wall((3.0, -2.0), (3.0, 1.0)), wall((3.0, 1.0), (0.0, 1.0))[1:]))
    corner = corner[order_by_angle(corner)]
    pieces = split_chain(corner, degree=2, tolerance=0.03)
    assert len(pieces) == 2
    for piece in pieces:
        model = curve_from_cluster(corner[piece])
        assert model is not None and model.rmse < 0.01
    assert {round(abs(curve_from_cluster(corner[p]).angle), 2) for p in pieces} == {0.0, 1.57}


# ----------------------------------------------------------------------------- clustering

@pytest.mark.parametrize("method", CLUSTER_METHODS)
def test_every_clustering_family_separates_two_walls(method):
    rng = np.random.default_rng(2)
    left = wall((1.0, 1.5), (3.0, 1.5), noise=0.005, rng=rng)
    right = wall((1.0, -1.5), (3.0, -1.5), noise=0.005, rng=rng)
    points = np.concatenate((left, right))
    options = {"k": 2} if method == "kmeans" else {}
    labels = cluster_points(points, method, min_size=5, **options)
    side = np.r_[np.zeros(len(left), int), np.ones(len(right), int)]
    clustered = labels >= 0
    assert clustered.mean() > 0.9
    for label in np.unique(labels[clustered]):  # no cluster mixes the walls
        assert len(np.unique(side[labels == label])) == 1
    if method in ("dbscan", "optics", "radius", "kmeans"):
        assert len(np.unique(labels[clustered])) == 2


def test_radius_components_is_single_linkage():
    points = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [1.0, 0.0], [1.05, 0.0]])
    labels = radius_components(points, 0.12)
    assert labels[0] == labels[1] == labels[2] != labels[3] == labels[4]


def test_clustering_rejects_unknown_methods_and_options():
    points = np.zeros((5, 2))
    with pytest.raises(OptionError, match="spectral"):
        cluster_points(points, "spectral")
    with pytest.raises(OptionError, match="epsilon"):
        cluster_points(points, "dbscan", epsilon=0.1)


def test_feature_clusters_keep_only_points_near_features():
    points = np.concatenate((wall((0.0, 0.0), (2.0, 0.0)), wall((0.0, 3.0), (2.0, 3.0))))
    labels = feature_clusters(points, np.array([[1.0, 0.0]]), radius=0.5, link_radius=0.1,
                              min_size=5)
    near = np.hypot(points[:, 0] - 1.0, points[:, 1]) < 0.5
    assert np.all(labels[near] == 0) and np.all(labels[~near] == -1)


def test_score_ranks_clean_wall_clusters_above_noise():
    rng = np.random.default_rng(4)
    walls = np.concatenate((wall((1.0, 1.5), (3.5, 1.5), noise=0.005, rng=rng),
                            wall((1.0, -1.5), (3.5, -1.5), noise=0.005, rng=rng)))
    clean = score_clustering(walls, cluster_points(walls, "dbscan", min_size=5),
                             walls + [0.02, 0.0], cluster_points(walls, "dbscan", min_size=5))
    noise = rng.uniform(-3.0, 3.0, (len(walls), 2))
    noisy_labels = cluster_points(noise, "kmeans", min_size=5, k=4)
    noisy = score_clustering(noise, noisy_labels, noise, noisy_labels)
    assert clean.curves == 2 and clean.fit > 0.9 and clean.match > 0.9
    assert clean.total > noisy.total + 0.3
    assert all(0.0 <= value <= 1.0 for value in (clean.coverage, clean.compactness, clean.fit,
                                                  clean.match, clean.silhouette, clean.count))


# ----------------------------------------------------------------------------- SE(2) on curves

def test_matched_curves_give_the_rigid_motion():
    rng = np.random.default_rng(5)
    segments = [((2.0, -2.0), (2.0, 2.0)), ((2.0, 2.0), (-1.0, 2.0)), ((-1.0, -2.0), (2.0, -2.0))]
    truth = np.array([0.05, -0.03, 0.04])
    c, s = np.cos(truth[2]), np.sin(truth[2])
    previous = [curve_from_cluster(wall(a, b, noise=0.002, rng=rng)) for a, b in segments]
    # the same walls seen from the moved sensor: p_current = R^T (p_previous - t)
    current = []
    for a, b in segments:
        points = wall(a, b, noise=0.002, rng=rng) - truth[:2]
        current.append(curve_from_cluster(points @ np.array([[c, -s], [s, c]])))
    pairs = match_curves(previous, current, np.zeros(3))
    assert sorted(pairs) == [(0, 0), (1, 1), (2, 2)]
    result = align_curves(previous, current, pairs, np.zeros(3))
    np.testing.assert_allclose(result.pose, truth, atol=2e-3)
    assert result.rms < 0.005
    assert np.all(np.linalg.eigvalsh(result.information) > 0)


# ----------------------------------------------------------------------------- Green's theorem

def test_contour_moments_of_a_rectangle():
    w, h = 4.0, 2.0
    corners = np.array([[0, 0], [w, 0], [w, h], [0, h]], float) + [1.0, -3.0]
    moments = contour_moments(corners)
    assert moments.area == pytest.approx(w * h)
    np.testing.assert_allclose(moments.centroid, [1.0 + w / 2, -3.0 + h / 2])
    np.testing.assert_allclose(moments.second, [h * w**3 / 12, w * h**3 / 12, 0.0], atol=1e-9)
    assert moments.axis == pytest.approx(0.0, abs=1e-12)
    assert contour_moments(corners[::-1]).area == pytest.approx(-w * h)


# ----------------------------------------------------------------------------- temporal parts

def test_kalman_filter_learns_a_constant_velocity():
    rng = np.random.default_rng(6)
    kf = ClusterKalmanFilter([0.0, 0.0], measurement_noise=0.02, acceleration_noise=0.05)
    for k in range(1, 60):
        kf.predict(0.1)
        kf.update(np.array([0.3, -0.1]) * 0.1 * k + rng.normal(0.0, 0.02, 2))
    np.testing.assert_allclose(kf.velocity, [0.3, -0.1], atol=0.05)


def test_tracker_keeps_identities_under_the_hungarian_assignment():
    tracker = ClusterTracker(gate=0.5)
    first = tracker.step([[0.0, 0.0], [2.0, 0.0]], 0.1)
    second = tracker.step([[2.05, 0.0], [0.05, 0.0]], 0.1)  # same clusters, listed swapped
    assert second == first[::-1]
    third = tracker.step([[5.0, 5.0]], 0.1)  # unknown cluster: a new track
    assert third[0] not in first


def test_sliding_window_median_rejects_one_bad_delta():
    window = SlidingWindowOdometry(5)
    for _ in range(4):
        window.push([0.1, 0.0, 0.01])
    np.testing.assert_allclose(window.push([0.9, 0.5, 0.4]), [0.1, 0.0, 0.01])


# ----------------------------------------------------------------------------- settings

@pytest.mark.parametrize("cls", [PolyRansac, TemporalCluster])
def test_unknown_or_invalid_settings_are_option_errors(cls):
    with pytest.raises(OptionError, match="not_a_setting"):
        cls(not_a_setting=1)
    with pytest.raises(OptionError, match="degree"):
        cls(degree=0)
    with pytest.raises(OptionError, match="deskew"):
        cls(deskew="yes")
