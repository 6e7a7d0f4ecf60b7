"""Clustering of 2-D LiDAR scans and the A.5.3 score (thesis App. A.5).

The families of A.5, all on a scan's sensor-frame points:

- density and hierarchy (A.5.2), from scikit-learn: DBSCAN (nominal
  ``eps = 0.12`` m, ``min_samples = 10``), OPTICS with xi extraction
  (``min_samples = 10``, ``xi = 0.05``), BIRCH in single-pass mode (a leaf
  radius ``threshold``, no global step) and k-means (``k`` clusters);
- radius connected components (single linkage at ``radius = 0.12`` m,
  thesis App. C.2.3), the stable labelling the temporal tracker prefers;
- Shi-Tomasi features (A.5.1): the scan is rasterised, corners are found by
  ``cv2.goodFeaturesToTrack`` (score ``min(lambda_1, lambda_2)``, eqs. 98-99)
  and tracked into the next scan's raster by pyramidal Lucas-Kanade; the scan
  points within ``radius`` of a feature are grouped by connected components.

Clusters smaller than ``min_size`` points are relabelled noise (-1); the
thesis keeps clusters of at least 80 of its 2000-8000 points per scan, so the
default here is smaller for the LD08's 360 beams.  Scans over ``max_points``
points are randomly subsampled first (A.5.2: 4000).

Scoring (A.5.3).  :func:`score_clustering` fits every surviving cluster with
:func:`~forceinv.odometry.curves.curve_from_cluster` and combines, each in
[0, 1] (the thesis names the terms but not their formulas, so these are this
module's reading): coverage (fraction of points in accepted curves),
compactness (thinness ``1 - sqrt(var_minor / var_major)`` of the clusters, a
wall-like cluster scores 1), the span-RMSE fit quality (support-weighted
``exp(-(rmse / 0.03 m)^2)``), the inter-frame match (the best curve aligned
to the next scan's curves under SE(2), ``exp(-(rms / 0.03 m)^2)``),
silhouette cohesion (``(s + 1) / 2`` of scikit-learn's silhouette score) and
the cluster count (1 inside [2, 12] clusters, falling off outside).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from forceinv.errors import OptionError
from forceinv.odometry.curves import RMSE_REF, PolyModel, curves_from_labels

__all__ = ["CLUSTER_METHODS", "ClusterScore", "cluster_points", "feature_clusters",
           "filter_small", "radius_components", "score_clustering", "shi_tomasi_clusters",
           "subsample", "track_features"]

CLUSTER_METHODS = ("dbscan", "optics", "birch", "kmeans", "radius")
"""Names :func:`cluster_points` takes (Shi-Tomasi grouping: :func:`feature_clusters`)."""

_OPTIONS = {
    "dbscan": {"eps": 0.12, "min_samples": 10},
    "optics": {"min_samples": 10, "xi": 0.05},
    "birch": {"threshold": 0.2},
    "kmeans": {"k": 6, "seed": 0},
    "radius": {"radius": 0.12},
}

SCORE_WEIGHTS = {"coverage": 0.25, "compactness": 0.1, "fit": 0.25, "match": 0.2,
                 "silhouette": 0.1, "count": 0.1}
"""Weights of the A.5.3 score's terms (they sum to 1)."""


def _checked_points(points) -> np.ndarray:
    points = np.asarray(points, float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise OptionError(f"scan points are an (n, 2) array, got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        raise OptionError("scan points must be finite")
    return points


def subsample(points, max_points: int = 4000, seed: int = 0) -> np.ndarray:
    """Indices of at most ``max_points`` points, drawn at random without replacement (A.5.2),
    in their original order; all indices when the scan is smaller."""
    count = len(_checked_points(points))
    if count <= max_points:
        return np.arange(count)
    chosen = np.random.default_rng(seed).choice(count, size=int(max_points), replace=False)
    return np.sort(chosen)


def filter_small(labels, min_size: int) -> np.ndarray:
    """Labels with every cluster of fewer than ``min_size`` points set to noise (-1) and the
    survivors renumbered 0, 1, ... in order of first appearance."""
    labels = np.asarray(labels, int)
    result = np.full(labels.shape, -1)
    next_label = 0
    _, first = np.unique(labels, return_index=True)
    for label in labels[np.sort(first)]:
        if label < 0:
            continue
        members = labels == label
        if np.count_nonzero(members) >= min_size:
            result[members] = next_label
            next_label += 1
    return result


def radius_components(points, radius: float = 0.12) -> np.ndarray:
    """Single-linkage clusters: connected components of the graph joining points closer than
    ``radius`` [m] (thesis App. C.2.3).  Every point gets a label (no noise)."""
    points = _checked_points(points)
    if not radius > 0:
        raise OptionError(f"invalid radius={radius!r}: must be > 0")
    if len(points) == 0:
        return np.zeros(0, int)
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(points), len(points)))
    return connected_components(graph, directed=False)[1]


def cluster_points(points, method: str = "dbscan", min_size: int = 10, **options) -> np.ndarray:
    """Cluster labels of a scan's points by one of the A.5 families.

    Parameters
    ----------
    points : array_like
        (n, 2) sensor-frame points [m].
    method : str, default "dbscan"
        One of :data:`CLUSTER_METHODS`.
    min_size : int, default 10
        Clusters with fewer points become noise (-1).
    **options
        The method's options (defaults in brackets): dbscan ``eps`` [0.12 m],
        ``min_samples`` [10]; optics ``min_samples`` [10], ``xi`` [0.05]; birch
        ``threshold`` [0.2 m]; kmeans ``k`` [6], ``seed`` [0]; radius ``radius``
        [0.12 m].

    Returns
    -------
    ndarray
        (n,) integer labels, -1 for noise, clusters numbered from 0.

    Raises
    ------
    OptionError
        For an unknown method or option, or malformed points.
    """
    points = _checked_points(points)
    if method not in _OPTIONS:
        raise OptionError(f"unknown clustering method {method!r}; choose one of "
                          f"{', '.join(CLUSTER_METHODS)}")
    unknown = sorted(set(options) - set(_OPTIONS[method]))
    if unknown:
        raise OptionError(f"unknown option {unknown[0]!r} for clustering method {method!r}; "
                          f"options: {', '.join(sorted(_OPTIONS[method]))}")
    chosen = {**_OPTIONS[method], **options}
    if len(points) == 0:
        return np.zeros(0, int)
    if method == "radius":
        labels = radius_components(points, chosen["radius"])
    elif method == "dbscan":
        from sklearn.cluster import DBSCAN

        labels = DBSCAN(eps=chosen["eps"], min_samples=chosen["min_samples"]).fit(points).labels_
    elif method == "optics":
        from sklearn.cluster import OPTICS

        if len(points) < 2:
            return np.full(len(points), -1)
        samples = min(int(chosen["min_samples"]), len(points))
        labels = OPTICS(min_samples=samples, xi=chosen["xi"],
                        cluster_method="xi").fit(points).labels_
    elif method == "birch":
        from sklearn.cluster import Birch

        labels = Birch(threshold=chosen["threshold"], n_clusters=None).fit(points).labels_
    else:
        from sklearn.cluster import KMeans

        k = min(int(chosen["k"]), len(points))
        labels = KMeans(n_clusters=k, n_init=3,
                        random_state=int(chosen["seed"])).fit(points).labels_
    return filter_small(labels, int(min_size))


def feature_clusters(points, features, radius: float = 0.8, link_radius: float = 0.2,
                     min_size: int = 10) -> np.ndarray:
    """Clusters of the scan points near Shi-Tomasi features (thesis A.5.1).

    Parameters
    ----------
    points : array_like
        (n, 2) sensor-frame points [m].
    features : array_like
        (m, 2) feature positions [m] in the same frame.
    radius : float, default 0.8
        [m] A point within this of a feature is kept.
    link_radius : float, default 0.2
        [m] Radius of the connected components grouping the kept points.
    min_size : int, default 10
        Clusters with fewer points become noise.

    Returns
    -------
    ndarray
        (n,) labels, -1 for points far from every feature or in small clusters.
    """
    points = _checked_points(points)
    features = np.asarray(features, float).reshape(-1, 2)
    labels = np.full(len(points), -1)
    if len(points) == 0 or len(features) == 0:
        return labels
    distance, _ = cKDTree(features).query(points, distance_upper_bound=radius)
    near = np.isfinite(distance)
    if near.any():
        labels[near] = radius_components(points[near], link_radius)
    return filter_small(labels, int(min_size))


def shi_tomasi_clusters(points, resolution: float = 0.05, max_corners: int = 48,
                        quality: float = 0.05, min_distance: float = 0.25, radius: float = 0.8,
                        link_radius: float = 0.2, min_size: int = 10):
    """Shi-Tomasi features of the rasterised scan and the clusters around them (A.5.1).

    Parameters
    ----------
    points : array_like
        (n, 2) sensor-frame points [m].
    resolution : float, default 0.05
        [m] Raster pixel size.
    max_corners : int, default 48
        Most features.
    quality : float, default 0.05
        Feature threshold, as a fraction of the strongest score (eq. 98).
    min_distance : float, default 0.25
        [m] Smallest distance between features.
    radius, link_radius, min_size
        As in :func:`feature_clusters`.

    Returns
    -------
    labels : ndarray
        (n,) cluster labels, -1 for noise.
    features : ndarray
        (m, 2) the features [m].
    """
    from forceinv.odometry.raster import shi_tomasi_features

    points = _checked_points(points)
    features = shi_tomasi_features(points, resolution=resolution, max_corners=max_corners,
                                   quality=quality, min_distance=min_distance)
    return feature_clusters(points, features, radius, link_radius, min_size), features


def track_features(previous_points, current_points, features, resolution: float = 0.05,
                   prior=None, max_error: float = 30.0):
    """Pyramidal Lucas-Kanade tracks of features from one scan's raster into the next (A.5.1).

    Both scans are rasterised on one grid (:func:`forceinv.odometry.raster.rasterize`
    with a common extent); the search starts where the motion ``prior`` puts each
    feature.

    Parameters
    ----------
    previous_points, current_points : array_like
        (n, 2) and (k, 2) sensor-frame points of the two scans [m].
    features : array_like
        (m, 2) features of the previous scan [m].
    resolution : float, default 0.05
        [m] Raster pixel size.
    prior : array_like or None, default None
        (3,) predicted increment (current frame in the previous one); None: no motion.
    max_error : float, default 30.0
        Tracks whose Lucas-Kanade error exceeds this are dropped.

    Returns
    -------
    start : ndarray
        (t, 2) tracked features in the previous frame [m].
    end : ndarray
        (t, 2) where they were found, in the current frame [m].
    """
    import cv2

    from forceinv.odometry.raster import rasterize

    previous_points = _checked_points(previous_points)
    current_points = _checked_points(current_points)
    features = np.asarray(features, float).reshape(-1, 2)
    empty = np.zeros((0, 2))
    if len(features) == 0 or len(previous_points) < 3 or len(current_points) < 3:
        return empty, empty
    reach = max(float(np.max(np.abs(previous_points))), float(np.max(np.abs(current_points))))
    extent = reach + 4 * resolution
    before = rasterize(previous_points, resolution, extent)
    after = rasterize(current_points, resolution, extent)
    guess = features
    if prior is not None:
        x, y, yaw = (float(v) for v in prior)
        c, s = np.cos(yaw), np.sin(yaw)
        shifted = features - np.array([x, y])
        guess = np.column_stack((c * shifted[:, 0] + s * shifted[:, 1],
                                 -s * shifted[:, 0] + c * shifted[:, 1]))
    start_px = before.to_pixels(features).astype(np.float32).reshape(-1, 1, 2)
    guess_px = after.to_pixels(guess).astype(np.float32).reshape(-1, 1, 2)
    end_px, status, error = cv2.calcOpticalFlowPyrLK(
        before.image, after.image, start_px, guess_px, winSize=(15, 15), maxLevel=3,
        flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
    if end_px is None:
        return empty, empty
    good = (status.reshape(-1) == 1) & (error.reshape(-1) <= max_error)
    end = after.to_metric(end_px.reshape(-1, 2)[good])
    return features[good], end


@dataclass(frozen=True)
class ClusterScore:
    """The A.5.3 score of one clustering of a scan (module docstring), each term in [0, 1].

    Attributes
    ----------
    coverage, compactness, fit, match, silhouette, count : float
        The terms.
    total : float
        Their weighted sum (:data:`SCORE_WEIGHTS`).
    curves : int
        Accepted curves.
    """

    coverage: float
    compactness: float
    fit: float
    match: float
    silhouette: float
    count: float
    total: float
    curves: int


def _match_term(curves: list[PolyModel], next_curves: list[PolyModel]) -> float:
    """The best curve aligned (SE(2), point to curve) to the nearest next-frame curve."""
    from forceinv.odometry.polynomial import align_curves

    if not curves or not next_curves:
        return 0.0
    best = max(curves, key=lambda curve: curve.support * np.exp(-(curve.rmse / RMSE_REF) ** 2))
    distances = [np.hypot(*(other.centroid - best.centroid)) for other in next_curves]
    partner = next_curves[int(np.argmin(distances))]
    result = align_curves([best], [partner], [(0, 0)], np.zeros(3))
    if result is None:
        return 0.0
    return float(np.exp(-(result.rms / RMSE_REF) ** 2))


def score_clustering(points, labels, next_points=None, next_labels=None, degree: int = 2,
                     max_silhouette_points: int = 1000) -> ClusterScore:
    """The A.5.3 composite score of a clustering (module docstring).

    Parameters
    ----------
    points : array_like
        (n, 2) sensor-frame points of the scan.
    labels : array_like
        (n,) its cluster labels, -1 for noise.
    next_points, next_labels : array_like or None, default None
        The next scan's points and labels, for the inter-frame match term (0 without them).
    degree : int, default 2
        Degree of the fitted curves.
    max_silhouette_points : int, default 1000
        The silhouette is computed on at most this many clustered points (random subset).

    Returns
    -------
    ClusterScore
        The terms and their weighted total.
    """
    points = _checked_points(points)
    labels = np.asarray(labels, int)
    if labels.shape != (len(points),):
        raise OptionError(f"labels must be ({len(points)},), got {labels.shape}")
    clustered = labels >= 0
    names = np.unique(labels[clustered])
    curves = curves_from_labels(points, labels, degree, split=False)
    covered = sum(curve.n_points * curve.inlier_ratio for curve in curves)
    coverage = float(covered / len(points)) if len(points) else 0.0
    thinness = []
    for name in names:
        cluster = points[labels == name]
        if len(cluster) >= 3:
            variances = np.linalg.eigvalsh(np.cov(cluster.T))
            thinness.append(1.0 - np.sqrt(max(variances[0], 0.0) / max(variances[1], 1e-12)))
    compactness = float(np.mean(thinness)) if thinness else 0.0
    supports = np.array([curve.support for curve in curves])
    quality = np.array([np.exp(-(curve.rmse / RMSE_REF) ** 2) for curve in curves])
    fit = float(supports @ quality / supports.sum()) if curves and supports.sum() > 0 else 0.0
    match = 0.0
    if next_points is not None and next_labels is not None:
        next_curves = curves_from_labels(_checked_points(next_points), next_labels, degree,
                                         split=False)
        match = _match_term(curves, next_curves)
    silhouette = 0.0
    if len(names) >= 2:
        from sklearn.metrics import silhouette_score

        members = np.flatnonzero(clustered)
        if len(members) > max_silhouette_points:
            members = np.sort(np.random.default_rng(0).choice(members, max_silhouette_points,
                                                              replace=False))
        if len(np.unique(labels[members])) >= 2:
            silhouette = 0.5 * (silhouette_score(points[members], labels[members]) + 1.0)
    n = len(names)
    count = 0.0 if n == 0 else min(1.0, n / 2.0) * min(1.0, 12.0 / n)
    terms = {"coverage": coverage, "compactness": compactness, "fit": fit, "match": match,
             "silhouette": float(silhouette), "count": count}
    total = sum(SCORE_WEIGHTS[name] * value for name, value in terms.items())
    return ClusterScore(**terms, total=float(total), curves=len(curves))
