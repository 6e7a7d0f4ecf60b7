"""Robust polynomial curves fitted to LiDAR clusters (thesis App. C.2.2, A.5).

A wall, curb or barrier seen by a 2-D LiDAR is a thin cluster of points.  The
thesis fits each one with a polynomial ``v = p(u)`` of degree d in the
cluster's PCA local frame (:func:`forceinv.odometry.local_frame.pca_local_frame`),
by iteratively re-weighted least squares with a Huber loss whose threshold is
3 cm, the LD08's point spacing at 2 m (``_irls_huber``: :func:`irls_huber`).
``curve_from_cluster`` returns the coefficients with the inlier ratio, the
support length and the mean squared residual, and rejects a cluster whose
inlier ratio is below 0.5 or whose support is shorter than 0.3 m.

Reading of the thesis.  An inlier is a point whose residual lies in the
Huber loss' quadratic zone (|r| <= delta); the support is the extent of the
inliers along the local u axis.  A cluster found by density clustering often
holds several walls joined at a corner (a whole room is one connected chain),
which no single polynomial fits; :func:`split_chain` therefore cuts an
angle-ordered cluster at its corners (the point farthest from the chord, as in
split-and-merge line extraction) until each piece is fitted well, before the
rejection rules apply.  The thesis does not describe this step; without it
every corner cluster would be rejected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError
from forceinv.odometry.local_frame import LocalFrame, pca_local_frame

__all__ = ["HUBER_DELTA", "MIN_INLIER_RATIO", "MIN_SUPPORT", "RMSE_REF", "PolyModel",
           "curve_from_cluster", "curves_from_labels", "fit_polynomial", "irls_huber",
           "order_by_angle", "split_chain"]

HUBER_DELTA = 0.03
"""[m] Huber threshold of the IRLS fit (thesis App. C.2.2: the LD08 spacing at 2 m)."""
RMSE_REF = 0.03
"""[m] Reference curve RMSE of the A.5.2-A.5.3 fit-quality score."""
MIN_INLIER_RATIO = 0.5
"""A curve whose inlier ratio is below this is rejected (thesis App. C.2.2)."""
MIN_SUPPORT = 0.3
"""[m] A curve whose support is shorter than this is rejected (thesis App. C.2.2)."""


def irls_huber(X, y, delta: float = HUBER_DELTA, iters: int = 20):
    """Huber-loss linear regression by iteratively re-weighted least squares.

    Starts from ordinary least squares; each pass weights residual ``r`` by
    1 for ``|r| <= delta`` and ``delta / |r|`` beyond (the Huber influence), and
    stops when the coefficients no longer change or after ``iters`` passes
    (thesis App. C.2.2, ``_irls_huber``).

    Parameters
    ----------
    X : array_like
        (n, k) design matrix.
    y : array_like
        (n,) observations.
    delta : float, default HUBER_DELTA
        Huber threshold, in the units of ``y`` (> 0).
    iters : int, default 20
        Most re-weighting passes (>= 0).

    Returns
    -------
    beta : ndarray
        (k,) coefficients.
    weights : ndarray
        (n,) final Huber weights in (0, 1].

    Raises
    ------
    OptionError
        For mismatched shapes, fewer observations than coefficients, a non-finite
        input, ``delta <= 0`` or ``iters < 0``.
    """
    X, y = np.asarray(X, float), np.asarray(y, float)
    if X.ndim != 2 or y.shape != (X.shape[0],):
        raise OptionError(f"irls_huber needs X (n, k) and y (n,), got {X.shape} and {y.shape}")
    if X.shape[0] < X.shape[1]:
        raise OptionError(f"irls_huber needs at least {X.shape[1]} observations, got {X.shape[0]}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y))):
        raise OptionError("irls_huber needs finite X and y")
    if not delta > 0:
        raise OptionError(f"invalid delta={delta!r}: must be > 0")
    if int(iters) != iters or iters < 0:
        raise OptionError(f"invalid iters={iters!r}: must be an integer >= 0")
    beta = np.linalg.lstsq(X, y, rcond=None)[0]
    weights = np.ones(len(y))
    for _ in range(int(iters)):
        magnitude = np.abs(y - X @ beta)
        weights = np.where(magnitude <= delta, 1.0, delta / np.maximum(magnitude, delta))
        root = np.sqrt(weights)
        updated = np.linalg.lstsq(X * root[:, None], y * root, rcond=None)[0]
        converged = np.max(np.abs(updated - beta)) <= 1e-12 * (1.0 + np.max(np.abs(beta)))
        beta = updated
        if converged:
            break
    return beta, weights


@dataclass(frozen=True, eq=False)
class PolyModel:
    """A polynomial curve ``v = sum_k coefficients[k] u^k`` in a cluster's PCA frame.

    Attributes
    ----------
    coefficients : ndarray
        (degree + 1,) coefficients, constant term first, in metres of the local frame.
    frame : LocalFrame
        The cluster's PCA frame (rotation, centroid) the curve lives in.
    u_min, u_max : float
        [m] Extent of the inliers along the local u axis.
    inlier_ratio : float
        Fraction of the cluster's points with ``|residual| <= inlier tolerance``.
    support : float
        [m] ``u_max - u_min``: the curve's length along its axis.
    mse : float
        [m^2] Mean squared residual of the inliers.
    n_points : int
        Points in the cluster.
    """

    coefficients: np.ndarray
    frame: LocalFrame
    u_min: float
    u_max: float
    inlier_ratio: float
    support: float
    mse: float
    n_points: int

    def __post_init__(self) -> None:
        coefficients = np.asarray(self.coefficients, float)
        first = coefficients[1:] * np.arange(1, len(coefficients))
        second = first[1:] * np.arange(1, len(first))
        object.__setattr__(self, "coefficients", coefficients)
        object.__setattr__(self, "_first", first)
        object.__setattr__(self, "_second", second)

    @property
    def degree(self) -> int:
        """The polynomial's degree."""
        return len(self.coefficients) - 1

    @property
    def centroid(self) -> np.ndarray:
        """(2,) centroid of the cluster [m]."""
        return self.frame.centroid

    @property
    def angle(self) -> float:
        """[rad] Direction of the curve's axis (major principal axis), in (-pi/2, pi/2]."""
        return self.frame.angle

    @property
    def rmse(self) -> float:
        """[m] Root mean squared residual of the inliers."""
        return float(np.sqrt(self.mse))

    def value(self, u) -> np.ndarray:
        """``p(u)``: the local v coordinate of the curve at local u."""
        return _horner(self.coefficients, np.asarray(u, float))

    def slope(self, u) -> np.ndarray:
        """``p'(u)``."""
        return _horner(self._first, np.asarray(u, float))

    def sample(self, spacing: float = 0.05) -> np.ndarray:
        """(m, 2) parent-frame points along the curve over its support, about ``spacing`` apart."""
        count = max(2, int(np.ceil(self.support / spacing)) + 1)
        u = np.linspace(self.u_min, self.u_max, count)
        return self.frame.to_parent(np.column_stack((u, self.value(u))))

    def closest(self, points):
        """The curve's closest points to parent-frame points.

        Newton's method on the local u (from the point's own u), clipped to the
        support.

        Parameters
        ----------
        points : array_like
            (n, 2) parent-frame points.

        Returns
        -------
        feet : ndarray
            (n, 2) closest curve points, in the parent frame.
        normals : ndarray
            (n, 2) unit curve normals at the feet, in the parent frame.
        inside : ndarray
            (n,) True where the foot lies inside the support (not clipped to an end).
        """
        local = self.frame.to_local(points)
        u = local[:, 0].copy()
        for _ in range(3):
            value, slope = self.value(u), self.slope(u)
            curvature = _horner(self._second, u)
            gradient = (u - local[:, 0]) + (value - local[:, 1]) * slope
            hessian = 1.0 + slope * slope + (value - local[:, 1]) * curvature
            u = u - gradient / np.where(hessian > 0.1, hessian, 1.0)
        slack = 1e-9 * (1.0 + self.support)
        inside = (u >= self.u_min - slack) & (u <= self.u_max + slack)
        u = np.clip(u, self.u_min, self.u_max)
        slope = self.slope(u)
        feet = self.frame.to_parent(np.column_stack((u, self.value(u))))
        norm = np.sqrt(1.0 + slope * slope)
        normals = np.column_stack((-slope / norm, 1.0 / norm)) @ self.frame.rotation.T
        return feet, normals, inside

    def accepted(self, min_inlier_ratio: float = MIN_INLIER_RATIO,
                 min_support: float = MIN_SUPPORT) -> bool:
        """True when the curve passes the thesis' rejection rules (App. C.2.2)."""
        return self.inlier_ratio >= min_inlier_ratio and self.support >= min_support


def _horner(coefficients: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``sum_k coefficients[k] u^k`` (zeros for no coefficients)."""
    result = np.zeros_like(u)
    for coefficient in coefficients[::-1]:
        result = result * u + coefficient
    return result


def _checked_points(points) -> np.ndarray:
    points = np.asarray(points, float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise OptionError(f"a cluster is an (n, 2) array of points, got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        raise OptionError("a cluster's points must be finite")
    return points


def fit_polynomial(points, degree: int = 2, delta: float = HUBER_DELTA, iters: int = 20,
                   inlier_tolerance: float | None = None) -> PolyModel:
    """The IRLS-Huber polynomial of a cluster in its PCA frame, without the rejection rules.

    Parameters
    ----------
    points : array_like
        (n, 2) cluster points [m], n > degree + 1.
    degree : int, default 2
        Polynomial degree (>= 1).
    delta : float, default HUBER_DELTA
        [m] Huber threshold.
    iters : int, default 20
        Most IRLS passes.
    inlier_tolerance : float or None, default None
        [m] Largest inlier residual; None: ``delta``.

    Returns
    -------
    PolyModel
        The curve and its statistics.

    Raises
    ------
    OptionError
        For a malformed cluster, too few points or a bad option.
    """
    points = _checked_points(points)
    if isinstance(degree, bool) or int(degree) != degree or degree < 1:
        raise OptionError(f"invalid degree={degree!r}: must be an integer >= 1")
    degree = int(degree)
    if len(points) < degree + 2:
        raise OptionError(f"a degree-{degree} curve needs at least {degree + 2} points, "
                          f"got {len(points)}")
    tolerance = delta if inlier_tolerance is None else float(inlier_tolerance)
    if not tolerance > 0:
        raise OptionError(f"invalid inlier_tolerance={inlier_tolerance!r}: must be > 0")
    frame = pca_local_frame(points)
    u, v = frame.local[:, 0], frame.local[:, 1]
    scale = max(float(np.max(np.abs(u))), 1e-9)
    design = np.vander(u / scale, degree + 1, increasing=True)
    beta, _ = irls_huber(design, v, delta, iters)
    coefficients = beta / scale ** np.arange(degree + 1)
    residual = v - design @ beta
    inliers = np.abs(residual) <= tolerance
    if inliers.any():
        u_min, u_max = float(u[inliers].min()), float(u[inliers].max())
        mse = float(np.mean(residual[inliers] ** 2))
    else:
        u_min = u_max = 0.0
        mse = float(np.mean(residual**2))
    return PolyModel(coefficients=coefficients, frame=frame, u_min=u_min, u_max=u_max,
                     inlier_ratio=float(np.mean(inliers)), support=u_max - u_min, mse=mse,
                     n_points=len(points))


def curve_from_cluster(points, degree: int = 2, delta: float = HUBER_DELTA, iters: int = 20,
                       inlier_tolerance: float | None = None,
                       min_inlier_ratio: float = MIN_INLIER_RATIO,
                       min_support: float = MIN_SUPPORT) -> PolyModel | None:
    """The thesis' ``curve_from_cluster``: a robust polynomial, or None for a rejected cluster.

    Parameters
    ----------
    points : array_like
        (n, 2) cluster points [m].
    degree : int, default 2
        Polynomial degree (>= 1).
    delta : float, default HUBER_DELTA
        [m] Huber threshold of the IRLS fit.
    iters : int, default 20
        Most IRLS passes.
    inlier_tolerance : float or None, default None
        [m] Largest inlier residual; None: ``delta``.
    min_inlier_ratio : float, default MIN_INLIER_RATIO
        Rejected below this inlier ratio (thesis: 0.5).
    min_support : float, default MIN_SUPPORT
        [m] Rejected below this support (thesis: 0.3 m).

    Returns
    -------
    PolyModel or None
        The curve, or None when the cluster is too small or fails a rejection rule.

    Raises
    ------
    OptionError
        For a malformed cluster or a bad option.
    """
    points = _checked_points(points)
    if len(points) < int(degree) + 2:
        return None
    model = fit_polynomial(points, degree, delta, iters, inlier_tolerance)
    return model if model.accepted(min_inlier_ratio, min_support) else None


def order_by_angle(points) -> np.ndarray:
    """Indices ordering sensor-frame points by bearing, starting after the widest angular gap
    (so a cluster that straddles the -pi/pi seam stays one chain)."""
    points = _checked_points(points)
    if len(points) < 2:
        return np.arange(len(points))
    bearing = np.arctan2(points[:, 1], points[:, 0])
    order = np.argsort(bearing, kind="stable")
    sorted_bearing = bearing[order]
    gaps = np.diff(np.concatenate((sorted_bearing, sorted_bearing[:1] + 2.0 * np.pi)))
    start = (int(np.argmax(gaps)) + 1) % len(points)
    return np.roll(order, -start)


def split_chain(points, degree: int = 2, tolerance: float = 0.05, min_points: int = 8,
                delta: float = HUBER_DELTA) -> list[np.ndarray]:
    """Cut an ordered chain of points into pieces that one polynomial each fits.

    A piece is kept when 95 % of its IRLS residuals lie within ``tolerance``;
    otherwise it is cut at the point farthest from the chord between its ends
    (its corner), or at its largest residual when that point lies too close to
    an end, and both halves are tried again.  Pieces shorter than
    ``min_points`` are dropped.

    Parameters
    ----------
    points : array_like
        (n, 2) points in chain order (:func:`order_by_angle`).
    degree : int, default 2
        Polynomial degree.
    tolerance : float, default 0.05
        [m] Residual bound a kept piece meets (95th percentile).
    min_points : int, default 8
        Fewest points of a piece (>= degree + 2).
    delta : float, default HUBER_DELTA
        [m] Huber threshold of the trial fits.

    Returns
    -------
    list of ndarray
        Index arrays (into ``points``) of the pieces, in chain order.

    Raises
    ------
    OptionError
        For a malformed chain or a bad option.
    """
    points = _checked_points(points)
    min_points = max(int(min_points), int(degree) + 2)
    pieces: list[np.ndarray] = []
    stack = [np.arange(len(points))]
    while stack:
        index = stack.pop()
        if len(index) < min_points:
            continue
        chain = points[index]
        model = fit_polynomial(chain, degree, delta, 10)
        residual = np.abs(model.frame.local[:, 1] - model.value(model.frame.local[:, 0]))
        if np.quantile(residual, 0.95) <= tolerance or len(index) < 2 * min_points:
            pieces.append(index)
            continue
        chord = chain[-1] - chain[0]
        length = float(np.hypot(*chord))
        if length > 1e-6:
            distance = np.abs(chord[0] * (chain[:, 1] - chain[0, 1])
                              - chord[1] * (chain[:, 0] - chain[0, 0])) / length
        else:
            distance = np.hypot(*(chain - chain[0]).T)
        cut = int(np.argmax(distance))
        if cut < min_points // 2 or cut > len(index) - min_points // 2:
            cut = int(np.argmax(residual))
        cut = min(max(cut, 1), len(index) - 1)
        stack.append(index[cut:])
        stack.append(index[:cut])
    pieces.sort(key=lambda piece: int(piece[0]))
    return pieces


def curves_from_labels(points, labels, degree: int = 2, min_cluster_points: int = 10,
                       split: bool = True, split_tolerance: float = 0.05,
                       delta: float = HUBER_DELTA,
                       min_inlier_ratio: float = MIN_INLIER_RATIO,
                       min_support: float = MIN_SUPPORT) -> list[PolyModel]:
    """Accepted curves of every labelled cluster of a sensor-frame scan.

    Parameters
    ----------
    points : array_like
        (n, 2) sensor-frame points.
    labels : array_like
        (n,) integer cluster labels, -1 for noise.
    degree : int, default 2
        Polynomial degree.
    min_cluster_points : int, default 10
        Smallest cluster (and piece) that is fitted.
    split : bool, default True
        Cut each cluster at its corners first (:func:`split_chain`).
    split_tolerance : float, default 0.05
        [m] Residual bound of :func:`split_chain`.
    delta : float, default HUBER_DELTA
        [m] Huber threshold.
    min_inlier_ratio : float, default MIN_INLIER_RATIO
        Rejection rule on the inlier ratio.
    min_support : float, default MIN_SUPPORT
        [m] Rejection rule on the support.

    Returns
    -------
    list of PolyModel
        The accepted curves, in label order.
    """
    points = _checked_points(points)
    labels = np.asarray(labels)
    if labels.shape != (len(points),):
        raise OptionError(f"labels must be ({len(points)},), got {labels.shape}")
    curves: list[PolyModel] = []
    for label in np.unique(labels):
        if label < 0:
            continue
        cluster = points[labels == label]
        if len(cluster) < min_cluster_points:
            continue
        cluster = cluster[order_by_angle(cluster)]
        pieces = (split_chain(cluster, degree, split_tolerance, min_cluster_points, delta)
                  if split else [np.arange(len(cluster))])
        for piece in pieces:
            curve = curve_from_cluster(cluster[piece], degree, delta,
                                       min_inlier_ratio=min_inlier_ratio,
                                       min_support=min_support)
            if curve is not None:
                curves.append(curve)
    return curves
