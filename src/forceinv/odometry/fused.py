"""Fused odometry: ICP and polynomial curves combined (thesis App. C.2.4 algorithm 5).

The thesis lists "Fused (ICP + polynomial)" without saying how the two are
combined.  This module's reading: both estimators run on every scan pair,
each from its own constant-velocity prior,

- the point ICP: :class:`forceinv.odometry.icp.SvdIcp` when that module is
  present, else the small point-to-point ICP of this module
  (:class:`PointIcp`: nearest neighbours, a correspondence gate, trimming,
  :func:`~forceinv.odometry.se2.fit_rigid` per iteration);
- the polynomial curves: :class:`forceinv.odometry.polynomial.PolyRansac`,

and their increments are fused by their information matrices:
``x = (I_icp + I_poly)^-1 (I_icp x_icp + I_poly x_poly)``.  Each information
matrix is the point-to-line Gauss-Newton matrix ``sum J^T J / sigma^2`` of
that estimator's own residuals (the ICP's at its matched points with the
normals of the previous scan, the curves' at their samples with the curve
normals), so a direction that one estimator cannot see (along a straight
wall) is taken from the other, and an estimator that fails (no curves, too
few matches) drops out.  When the two disagree beyond their uncertainty
(squared Mahalanobis distance above :data:`CONSISTENCY_GATE`) one of them has
found a wrong minimum; the one under which the two scans overlap better
(:func:`overlap_residual`) is kept alone.  With both failing the increment is the
constant-velocity prior.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from forceinv.odometry.polynomial import (
    PolyRansac,
    ThesisAlgorithm,
    check_flag,
    check_settings,
    transform,
)
from forceinv.odometry.se2 import fit_rigid, wrap_angle

__all__ = ["Fused", "FusedSettings", "PointIcp", "PointIcpSettings", "densify", "icp_information",
           "overlap_residual"]


@dataclass(frozen=True)
class PointIcpSettings:
    """Settings of :class:`PointIcp`.

    Parameters
    ----------
    max_iterations : int, default 30
        Most ICP iterations per scan pair.
    tolerance : float, default 1e-6
        [m, rad] Stop when an iteration changes the pose by less than this.
    max_correspondence : float, default 0.5
        [m] Pairs farther apart are not matched.
    trim : float, default 0.9
        Fraction of the matched pairs kept (the closest).
    min_points : int, default 10
        Fewest matches to register.
    """

    max_iterations: int = 30
    tolerance: float = 1e-6
    max_correspondence: float = 0.5
    trim: float = 0.9
    min_points: int = 10

    def __post_init__(self) -> None:
        label = "fused icp"
        check_settings(self, label, (
            ("max_iterations", 1, math.inf, True, False), ("tolerance", 0.0, math.inf, False, True),
            ("max_correspondence", 0.0, math.inf, False, True), ("trim", 0.0, 1.0, False, True),
            ("min_points", 3, math.inf, True, False)))


class PointIcp(ThesisAlgorithm):
    """Frame-to-frame point-to-point ICP (the fallback ICP half of :class:`Fused`).

    Parameters
    ----------
    **settings
        Fields of :class:`PointIcpSettings`.
    """

    Settings = PointIcpSettings
    name = "fused icp"

    def reset(self) -> None:
        super().reset()
        self._tree = None
        self._points = None

    def _estimate(self, points, offsets, dt):
        s = self.settings
        previous_tree = self._tree
        self._tree = cKDTree(densify(points)) if len(points) else None
        self._points = points
        if dt is None:
            return np.zeros(3)
        pose = self.prior(dt)
        if previous_tree is None or len(points) < s.min_points:
            self.last_status = "too few returns: constant-velocity prior"
            return pose
        for _ in range(s.max_iterations):
            moved = transform(pose, points)
            distance, index = previous_tree.query(moved, distance_upper_bound=s.max_correspondence)
            keep = np.flatnonzero(np.isfinite(distance))
            if len(keep) < s.min_points:
                self.last_status = "too few matches: constant-velocity prior"
                return self.prior(dt)
            keep = keep[np.argsort(distance[keep])[:max(s.min_points, int(s.trim * len(keep)))]]
            updated = fit_rigid(points[keep], previous_tree.data[index[keep]])
            change = max(abs(updated[0] - pose[0]), abs(updated[1] - pose[1]),
                         abs(float(wrap_angle(updated[2] - pose[2]))))
            pose = updated
            if change < s.tolerance:
                break
        self.last_status = "registered"
        return pose


def densify(points, spacing: float = 0.02, max_gap: float = 0.3) -> np.ndarray:
    """The points plus points every ``spacing`` [m] between bearing neighbours closer than
    ``max_gap`` [m], so that a nearest neighbour lies on the surface, not on a beam."""
    points = np.asarray(points, float)
    if len(points) < 2:
        return points
    ordered = points[np.argsort(np.arctan2(points[:, 1], points[:, 0]), kind="stable")]
    edges = np.roll(ordered, -1, axis=0) - ordered
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    joined = (lengths > spacing) & (lengths <= max_gap)
    if not joined.any():
        return ordered
    starts, edge, length = ordered[joined], edges[joined], lengths[joined]
    counts = np.ceil(length / spacing).astype(int) - 1  # the points between the two ends
    owner = np.repeat(np.arange(len(counts)), counts)
    step = np.arange(owner.size) - (np.cumsum(counts) - counts)[owner] + 1
    fractions = step * spacing / length[owner]
    return np.concatenate((ordered, starts[owner] + fractions[:, None] * edge[owner]))


CONSISTENCY_GATE = 16.27
"""Squared Mahalanobis distance between the two halves' increments above which they are not
fused (the chi-square 99.9 % point for 3 degrees of freedom)."""


def overlap_residual(previous_points, current_points, increment, clip: float = 0.1) -> float:
    """[m^2] Mean clipped squared distance of the current points, moved by ``increment``, to
    the previous scan's surface (the common yardstick of the two halves)."""
    tree = cKDTree(densify(previous_points))
    distance, _ = tree.query(transform(increment, current_points))
    return float(np.mean(np.minimum(distance, clip) ** 2))


def _normals(points, tree, neighbours: int = 5) -> np.ndarray:
    """Unit normals of a 2-D point set from the PCA of each point's neighbourhood."""
    k = min(neighbours, len(points))
    _, index = tree.query(points, k=k)
    index = np.asarray(index).reshape(len(points), -1)
    patches = points[index] - points[index].mean(axis=1, keepdims=True)
    covariance = np.einsum("nki,nkj->nij", patches, patches)
    _, vectors = np.linalg.eigh(covariance)
    return vectors[:, :, 0]


def icp_information(previous_points, current_points, increment, max_correspondence: float = 0.3,
                    floor: float = 0.01) -> np.ndarray:
    """The point-to-line information matrix ``sum J^T J / sigma^2`` of an ICP increment.

    Parameters
    ----------
    previous_points, current_points : array_like
        (n, 2), (k, 2) sensor-frame points of the two scans.
    increment : array_like
        (3,) the current frame in the previous one.
    max_correspondence : float, default 0.3
        [m] Current points farther from the previous scan are left out.
    floor : float, default 0.01
        [m] Smallest residual standard deviation ``sigma``.

    Returns
    -------
    ndarray
        (3, 3) information of (x, y, yaw); zeros without matches.
    """
    previous_points = np.asarray(previous_points, float)
    if len(previous_points) < 3 or len(current_points) < 3:
        return np.zeros((3, 3))
    previous_points = densify(previous_points)
    tree = cKDTree(previous_points)
    moved = transform(increment, current_points)
    distance, index = tree.query(moved, distance_upper_bound=max_correspondence)
    keep = np.isfinite(distance)
    if np.count_nonzero(keep) < 3:
        return np.zeros((3, 3))
    normals = _normals(previous_points, tree)[index[keep]]
    p, q = moved[keep], previous_points[index[keep]]
    residual = np.sum(normals * (p - q), axis=1)
    sigma2 = max(float(np.mean(residual**2)), floor**2)
    jacobian = np.column_stack((normals, normals[:, 1] * p[:, 0] - normals[:, 0] * p[:, 1]))
    return jacobian.T @ jacobian / sigma2


@dataclass(frozen=True)
class FusedSettings:
    """Settings of :class:`Fused`.

    Parameters
    ----------
    max_correspondence : float, default 0.5
        [m] ICP correspondence gate.
    eps : float, default 0.2
        [m] DBSCAN radius of the polynomial half.
    min_cluster_points : int, default 10
        Smallest cluster the polynomial half fits.
    degree : int, default 2
        Polynomial degree.
    max_match_distance : float, default 0.5
        [m] Curve match gate.
    deskew : bool, default True
        Both halves remove the motion during the revolution (scans with per-beam offsets).
    """

    max_correspondence: float = 0.5
    eps: float = 0.2
    min_cluster_points: int = 10
    degree: int = 2
    max_match_distance: float = 0.5
    deskew: bool = True

    def __post_init__(self) -> None:
        label = "fused"
        check_settings(self, label, (
            ("max_correspondence", 0.0, math.inf, False, True), ("eps", 0.0, math.inf, False, True),
            ("min_cluster_points", 4, math.inf, True, False), ("degree", 1, math.inf, True, False),
            ("max_match_distance", 0.0, math.inf, False, True)))
        object.__setattr__(self, "deskew", check_flag(label, "deskew", self.deskew))


def _make_icp(settings: FusedSettings):
    try:
        from forceinv.odometry.icp import SvdIcp
    except ImportError:
        return PointIcp(max_correspondence=settings.max_correspondence)
    return SvdIcp(max_correspondence=settings.max_correspondence, deskew=settings.deskew)


class Fused(ThesisAlgorithm):
    """Fused ICP + polynomial odometry (thesis App. C.2.4 algorithm 5; reading in the module
    docstring).

    Parameters
    ----------
    **settings
        Fields of :class:`FusedSettings`.
    """

    Settings = FusedSettings
    name = "fused"
    deskews = True

    def reset(self) -> None:
        super().reset()
        s = self.settings
        self.icp = _make_icp(s)
        self.poly = PolyRansac(eps=s.eps, min_cluster_points=s.min_cluster_points,
                               degree=s.degree, max_match_distance=s.max_match_distance,
                               deskew=s.deskew)
        self._points = None
        self.weights = None

    def update(self, scan) -> np.ndarray:
        """The motion (x, y, yaw) from the previous scan to ``scan``, in the previous frame.

        Parameters
        ----------
        scan : Scan
            The next revolution (its time later than the previous one's).

        Returns
        -------
        ndarray
            (3,) increment; zeros for the first scan after :meth:`reset`.
        """
        self._scan = scan
        return super().update(scan)

    def _estimate(self, points, offsets, dt):
        x_icp = np.asarray(self.icp.update(self._scan), float)
        x_poly = np.asarray(self.poly.update(self._scan), float)
        previous, self._points = self._points, points
        if dt is None:
            return np.zeros(3)
        info_icp = icp_information(previous, points, x_icp) if previous is not None else None
        result = self.poly.last_result
        info_poly = result.information if result is not None else None
        icp_ok = info_icp is not None and np.trace(info_icp) > 0
        if not icp_ok and info_poly is None:
            self.last_status = "both halves failed: constant-velocity prior"
            return self.prior(dt)
        if info_poly is None:
            self.last_status = "ICP only"
            return x_icp
        if not icp_ok:
            self.last_status = "polynomial only"
            return x_poly
        x_poly = x_poly.copy()
        x_poly[2] = x_icp[2] + float(wrap_angle(x_poly[2] - x_icp[2]))
        difference = x_icp - x_poly
        covariance = (np.linalg.pinv(info_icp, rcond=1e-9, hermitian=True)
                      + np.linalg.pinv(info_poly, rcond=1e-9, hermitian=True))
        distance = float(difference @ np.linalg.pinv(covariance, rcond=1e-9, hermitian=True)
                         @ difference)
        if distance > CONSISTENCY_GATE:
            # the halves disagree beyond their uncertainty: one of them is in a wrong minimum;
            # keep the one under which the scans overlap better
            icp_fit = overlap_residual(previous, points, x_icp)
            poly_fit = overlap_residual(previous, points, x_poly)
            self.last_status = (f"halves inconsistent (Mahalanobis^2 {distance:.3g}): "
                                f"{'ICP' if icp_fit <= poly_fit else 'polynomial'} kept")
            return x_icp if icp_fit <= poly_fit else x_poly
        total = info_icp + info_poly + 1e-9 * np.eye(3)
        fused = np.linalg.solve(total, info_icp @ x_icp + info_poly @ x_poly)
        fused[2] = float(wrap_angle(fused[2]))
        self.weights = (info_icp, info_poly)
        self.last_status = "fused ICP and polynomial"
        return fused
