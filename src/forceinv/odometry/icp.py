"""The ICP family of thesis App. C.2.4: SVD-ICP, Shi-Tomasi ICP and Curvature ICP.

All three register each scan onto a local map of the last keyframes (a
keyframe every ``keyframe_distance`` or ``keyframe_angle``; ``map_keyframes=1,
keyframe_distance=0`` is the thesis' scan-to-scan form) with point-to-point
ICP: nearest neighbours by ``scipy.spatial.cKDTree``, pairs farther apart than
``max_correspondence`` dropped, the closest ``trim`` fraction of the rest kept
(trimmed ICP), and the SE(2) least squares of
:func:`~forceinv.odometry.se2.fit_rigid` (the SVD step) solved again until the
update is below ``tolerance``.  They differ in the source points:

* :class:`SvdIcp` ("SVD-ICP (plain)"): every return, equal weights;
* :class:`ShiTomasiIcp`: the returns within ``feature_radius`` of the
  Shi-Tomasi corners of the rasterised scan (A.5.1, :mod:`.raster`), so the
  salient structure (corners, wall ends, clutter) drives the fit; all returns
  when too few corners are found;
* :class:`CurvatureIcp`: every return weighted by its local curvature, the
  smallest-eigenvalue share ``lambda_min / (lambda_min + lambda_max)`` of its
  ``neighbours`` nearest points (0 on a straight wall, large at corners), so
  the points that constrain sliding along walls count more; isolated returns
  (no neighbour within ``isolation_radius``) are dropped.

Motion prior and de-skew.  The initial guess is the constant-velocity
prediction (the previous increment, scaled to this scan's time step).  With
``deskew=True`` (the default) and beams that carry ``offsets`` (see
:class:`~forceinv.odometry.Scan`), each return is moved to the scan-start
frame along that prediction before matching (a revolution's points are taken
at different poses); once the increment is estimated, the scan is de-skewed
again with it before it joins the map as a keyframe.  Scans with fewer than
``min_points`` returns (or too few matches) keep the prediction and are
counted in ``skipped``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from forceinv.errors import OptionError
from forceinv.odometry import se2
from forceinv.odometry.methods import OdometryAlgorithm

__all__ = ["CurvatureIcp", "IcpResult", "IcpSettings", "ShiTomasiIcp", "SvdIcp", "densify",
           "deskew", "icp", "icp_line", "line_normals", "local_curvature"]


def _check(label: str, name: str, value, low: float, high: float = math.inf, *,
           low_open: bool = False, integer: bool = False):
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise OptionError(f"invalid {label} setting {name}={value!r}: must be a number")
    if integer and int(value) != value:
        raise OptionError(f"invalid {label} setting {name}={value!r}: must be an integer")
    ok = math.isfinite(value) or high == math.inf and value == math.inf
    ok = ok and (value > low if low_open else value >= low) and value <= high
    if not ok:
        bound = f"> {low:g}" if low_open else f">= {low:g}"
        raise OptionError(f"invalid {label} setting {name}={value!r}: must be {bound}"
                          + (f" and <= {high:g}" if high < math.inf else ""))
    return int(value) if integer else float(value)


@dataclass(frozen=True)
class IcpSettings:
    """Settings shared by the ICP family.

    Parameters
    ----------
    max_iterations : int, default 20
        Most ICP iterations per scan.
    tolerance : float, default 1e-4
        [m, rad] Stop when an iteration changes the pose by less than this.
    max_correspondence : float, default 0.5
        [m] Pairs farther apart than this are not matched.
    trim : float, default 0.9
        Fraction of the matched pairs kept (the closest ones).
    min_points : int, default 10
        Fewest returns (and matches) to register a scan.
    deskew : bool, default True
        Correct the motion during the revolution (needs per-beam offsets).
    accelerate : bool, default True
        Extrapolate consistent ICP steps (:func:`icp`).
    densify : float, default 0.05
        [m] Spacing of the points added on the target between neighbouring
        returns (by angle) less than ``max_gap`` apart, so that a source point
        finds the surface rather than the nearest beam; 0: the raw returns only.
    max_gap : float, default 0.3
        [m] Neighbouring returns farther apart than this are not joined.
    keyframe_distance : float, default 0.5
        [m] Register onto the last keyframe until the sensor has moved this
        far from it (or turned ``keyframe_angle``); 0: onto the previous scan
        (the thesis' frame-to-frame form).
    keyframe_angle : float, default 0.2
        [rad] Turn that starts a new keyframe.
    map_keyframes : int, default 6
        Keyframes that form the target (a local map, as KISS-ICP keeps one);
        1: the last keyframe only.
    metric : str, default "point"
        ``"point"``: point-to-point, the SVD step of :func:`icp` (the thesis'
        ICP); ``"line"``: point-to-line Gauss-Newton (:func:`icp_line`), the
        distance to the target's wall through the matched point, which keeps
        the information of weakly constrained geometry (curved corridors).
    """

    max_iterations: int = 20
    tolerance: float = 1e-4
    max_correspondence: float = 0.5
    trim: float = 0.9
    min_points: int = 10
    deskew: bool = True
    accelerate: bool = True
    densify: float = 0.05
    max_gap: float = 0.3
    keyframe_distance: float = 0.5
    keyframe_angle: float = 0.2
    map_keyframes: int = 6
    metric: str = "point"

    def __post_init__(self) -> None:
        self._validate("icp")

    def _validate(self, label: str) -> None:
        set_ = object.__setattr__
        set_(self, "max_iterations", _check(label, "max_iterations", self.max_iterations, 1,
                                            integer=True))
        set_(self, "tolerance", _check(label, "tolerance", self.tolerance, 0.0, low_open=True))
        set_(self, "max_correspondence", _check(label, "max_correspondence",
                                                self.max_correspondence, 0.0, low_open=True))
        set_(self, "trim", _check(label, "trim", self.trim, 0.0, 1.0, low_open=True))
        set_(self, "min_points", _check(label, "min_points", self.min_points, 3, integer=True))
        if not isinstance(self.deskew, bool | np.bool_):
            raise OptionError(f"invalid {label} setting deskew={self.deskew!r}: must be a bool")
        set_(self, "deskew", bool(self.deskew))
        if not isinstance(self.accelerate, bool | np.bool_):
            raise OptionError(f"invalid {label} setting accelerate={self.accelerate!r}: "
                              "must be a bool")
        set_(self, "accelerate", bool(self.accelerate))
        set_(self, "densify", _check(label, "densify", self.densify, 0.0))
        set_(self, "max_gap", _check(label, "max_gap", self.max_gap, 0.0, low_open=True))
        set_(self, "keyframe_distance", _check(label, "keyframe_distance",
                                               self.keyframe_distance, 0.0))
        set_(self, "keyframe_angle", _check(label, "keyframe_angle", self.keyframe_angle, 0.0))
        set_(self, "map_keyframes", _check(label, "map_keyframes", self.map_keyframes, 1,
                                           integer=True))
        if self.metric not in ("point", "line"):
            raise OptionError(f"invalid {label} setting metric={self.metric!r}: choose 'point' "
                              "or 'line'")


@dataclass(frozen=True)
class IcpResult:
    """The outcome of :func:`icp`: ``pose`` (3,), ``iterations``, ``matches``, ``rmse`` [m]."""

    pose: np.ndarray
    iterations: int
    matches: int
    rmse: float
    converged: bool


def _transform(pose, points) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return points @ np.array([[c, s], [-s, c]]) + pose[:2]


def _fit(src, dst, w) -> np.ndarray:
    """:func:`~forceinv.odometry.se2.fit_rigid` without the checks (the ICP inner loop)."""
    if w is None:
        mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
        h = (src - mu_s).T @ (dst - mu_d)
    else:
        w = w / w.sum()
        mu_s, mu_d = w @ src, w @ dst
        h = ((src - mu_s) * w[:, None]).T @ (dst - mu_d)
    yaw = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([mu_d[0] - (c * mu_s[0] - s * mu_s[1]),
                     mu_d[1] - (s * mu_s[0] + c * mu_s[1]), yaw])


def _step(a, b) -> np.ndarray:
    """``relative(a, b)`` for single poses (the ICP inner loop)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy,
                     (b[2] - a[2] + math.pi) % (2 * math.pi) - math.pi])


def icp(source, target, initial=(0.0, 0.0, 0.0), *, tree=None, weights=None,
        max_iterations: int = 30, tolerance: float = 1e-5, max_correspondence: float = 0.5,
        trim: float = 0.9, min_matches: int = 3, accelerate: bool = True) -> IcpResult:
    """Trimmed point-to-point ICP: the pose T with ``T source ~ target``.

    Each iteration matches every source point to its nearest target point,
    keeps the pairs closer than ``max_correspondence`` and of those the
    closest ``trim`` fraction, and solves the SE(2) least squares
    (:func:`~forceinv.odometry.se2.fit_rigid`).  With ``accelerate``, the
    step is extrapolated along its direction while successive steps agree
    (Besl and McKay's accelerated ICP, with a doubling gain), and the
    extrapolation is undone as soon as it raises the trimmed error; this
    matters along weakly constrained directions (a curved corridor), where
    plain ICP creeps.

    Parameters
    ----------
    source, target : array_like
        (n, 2) and (m, 2) points [m]; ``target`` may be None when ``tree`` is given.
    initial : array_like, default (0, 0, 0)
        (3,) starting pose.
    tree : cKDTree or None, default None
        A prebuilt tree of ``target`` (built here when None).
    weights : array_like or None, default None
        (n,) weights of the source points.
    max_iterations : int, default 30
        Most iterations.
    tolerance : float, default 1e-5
        [m, rad] Convergence threshold on the pose update.
    max_correspondence : float, default 0.5
        [m] Largest matched distance.
    trim : float, default 0.9
        Fraction of matches kept, closest first.
    min_matches : int, default 3
        Fewest matches for an update; with fewer the pose stays and
        ``matches`` tells it.
    accelerate : bool, default True
        Extrapolate consistent steps (see above).

    Returns
    -------
    IcpResult
        The pose and the last iteration's statistics.
    """
    source = np.asarray(source, float).reshape(-1, 2)
    if tree is None:
        tree = cKDTree(np.asarray(target, float).reshape(-1, 2))
    target = tree.data
    pose = np.asarray(initial, float).copy()
    w_all = None if weights is None else np.asarray(weights, float)
    matches, rmse, converged, iterations = 0, math.nan, False, 0
    keep_count = max(int(math.ceil(trim * len(source))), 1)
    previous_step, gain, fallback, last_cost = None, 1.0, None, math.inf
    while iterations < max_iterations:
        iterations += 1
        dist, index = tree.query(_transform(pose, source),
                                 distance_upper_bound=max_correspondence)
        if accelerate:
            capped = np.minimum(dist, max_correspondence)
            cost = float(np.mean(np.partition(capped, keep_count - 1)[:keep_count] ** 2))
            if fallback is not None and cost > last_cost:
                pose, fallback, gain, previous_step = fallback, None, 1.0, None
                dist, index = tree.query(_transform(pose, source),
                                         distance_upper_bound=max_correspondence)
                capped = np.minimum(dist, max_correspondence)
                cost = float(np.mean(np.partition(capped, keep_count - 1)[:keep_count] ** 2))
            last_cost, fallback = cost, None
        ok = np.flatnonzero(np.isfinite(dist))
        if ok.size < max(min_matches, 2):
            matches = int(ok.size)
            break
        if trim < 1.0 and ok.size > min_matches:
            keep = max(int(math.ceil(trim * ok.size)), min_matches)
            ok = ok[np.argpartition(dist[ok], keep - 1)[:keep]]
        w = None if w_all is None else w_all[ok]
        if w is not None and not w.sum() > 0:
            w = None
        new = _fit(source[ok], target[index[ok]], w)
        step = _step(pose, new)
        matches = int(ok.size)
        if math.hypot(step[0], step[1]) < tolerance and abs(step[2]) < tolerance:
            pose = new
            converged = True
            break
        pose = new
        if accelerate:
            if previous_step is not None:
                norm = np.linalg.norm(step) * np.linalg.norm(previous_step)
                agree = norm > 0 and float(step @ previous_step) / norm > 0.95
                gain = min(2.0 * gain, 32.0) if agree else 1.0
            if gain > 1.0:
                fallback = new
                pose = se2.compose(new, (gain - 1.0) * step)
            previous_step = step
    if matches:
        dist, _ = tree.query(_transform(pose, source), distance_upper_bound=max_correspondence)
        finite = dist[np.isfinite(dist)]
        rmse = float(np.sqrt(np.mean(finite**2))) if finite.size else math.nan
    return IcpResult(pose, iterations, matches, rmse, converged)


def icp_line(source, tree, normals, initial=(0.0, 0.0, 0.0), *, weights=None,
             max_iterations: int = 20, tolerance: float = 1e-4,
             max_correspondence: float = 0.5, trim: float = 0.9,
             min_matches: int = 3) -> IcpResult:
    """Trimmed point-to-line ICP: Gauss-Newton on the distances ``n_j . (T p_i - q_j)``.

    The correspondences are found as in :func:`icp`; each residual is the
    distance of the moved source point to the line through its match ``q_j``
    with the target's normal ``n_j`` there.  A direction the geometry does not
    constrain (along a straight corridor) gets no update and keeps the
    initial guess.

    Parameters
    ----------
    source : array_like
        (n, 2) points [m].
    tree : cKDTree
        Tree of the (m, 2) target points.
    normals : array_like
        (m, 2) unit normals of the target points.
    initial : array_like, default (0, 0, 0)
        (3,) starting pose.
    weights : array_like or None, default None
        (n,) weights of the source points.
    max_iterations : int, default 20
        Most iterations.
    tolerance : float, default 1e-4
        [m, rad] Convergence threshold on the pose update.
    max_correspondence : float, default 0.5
        [m] Largest matched distance.
    trim : float, default 0.9
        Fraction of matches kept, closest first.
    min_matches : int, default 3
        Fewest matches for an update.

    Returns
    -------
    IcpResult
        The pose and the last iteration's statistics (``rmse``: of the line distances).
    """
    source = np.asarray(source, float).reshape(-1, 2)
    target, normals = tree.data, np.asarray(normals, float)
    pose = np.asarray(initial, float).copy()
    w_all = None if weights is None else np.asarray(weights, float)
    matches, rmse, converged, iterations = 0, math.nan, False, 0
    while iterations < max_iterations:
        iterations += 1
        c, s = math.cos(pose[2]), math.sin(pose[2])
        moved = source @ np.array([[c, s], [-s, c]]) + pose[:2]
        dist, index = tree.query(moved, distance_upper_bound=max_correspondence)
        ok = np.flatnonzero(np.isfinite(dist))
        if ok.size < max(min_matches, 3):
            matches = int(ok.size)
            break
        if trim < 1.0 and ok.size > min_matches:
            keep = max(int(math.ceil(trim * ok.size)), min_matches)
            ok = ok[np.argpartition(dist[ok], keep - 1)[:keep]]
        n, p = normals[index[ok]], source[ok]
        residual = np.einsum("ij,ij->i", n, moved[ok] - target[index[ok]])
        turn = np.column_stack((-s * p[:, 0] - c * p[:, 1], c * p[:, 0] - s * p[:, 1]))
        jacobian = np.column_stack((n, np.einsum("ij,ij->i", n, turn)))
        w = np.ones(ok.size) if w_all is None else w_all[ok]
        hessian = (jacobian * w[:, None]).T @ jacobian
        hessian += 1e-9 * max(np.trace(hessian), 1e-12) * np.eye(3)
        delta = -np.linalg.solve(hessian, (jacobian * w[:, None]).T @ residual)
        pose = pose + delta
        pose[2] = (pose[2] + math.pi) % (2 * math.pi) - math.pi
        matches = int(ok.size)
        rmse = float(np.sqrt(np.mean(residual**2)))
        if math.hypot(delta[0], delta[1]) < tolerance and abs(delta[2]) < tolerance:
            converged = True
            break
    return IcpResult(pose, iterations, matches, rmse, converged)


def line_normals(points, angles, max_gap: float) -> np.ndarray:
    """Unit normals of returns ordered by ``angles``: across the line to their neighbours.

    The tangent runs from the previous to the next return (by bearing), or to
    the only neighbour closer than ``max_gap``; the normal is the tangent
    turned by 90 degrees.  Returned in the order of ``densify`` (bearing order).
    """
    points = np.asarray(points, float).reshape(-1, 2)
    ordered = points[np.argsort(np.asarray(angles, float), kind="stable")]
    following, preceding = np.roll(ordered, -1, axis=0), np.roll(ordered, 1, axis=0)
    ahead = np.hypot(*(following - ordered).T)
    behind = np.hypot(*(ordered - preceding).T)
    both = ((ahead < max_gap) & (behind < max_gap))[:, None]
    tangent = np.where(both, following - preceding,
                       np.where((ahead <= behind)[:, None], following - ordered,
                                ordered - preceding))
    normal = np.column_stack((-tangent[:, 1], tangent[:, 0]))
    return normal / np.maximum(np.hypot(*normal.T), 1e-12)[:, None]


def deskew(points, offsets, increment, dt: float) -> np.ndarray:
    """Points taken at ``offsets`` [s] moved into the frame of offset 0.

    The sensor is assumed to move at the constant velocity ``increment / dt``
    (SE(2) exponential), so a point taken at offset ``tau`` is seen from the
    pose ``interpolate(increment, tau / dt)``.

    Parameters
    ----------
    points : array_like
        (n, 2) returns [m], each in the sensor frame of its own instant.
    offsets : array_like
        (n,) [s] each return's delay after the scan's start.
    increment : array_like
        (3,) the sensor's motion over ``dt`` (x, y, yaw).
    dt : float
        [s] The time ``increment`` takes; <= 0 leaves the points as they are.

    Returns
    -------
    ndarray
        (n, 2) the returns in the scan-start frame.
    """
    points = np.asarray(points, float).reshape(-1, 2)
    offsets = np.asarray(offsets, float)
    if dt <= 0 or not np.any(offsets):
        return points
    poses = se2.interpolate(increment, offsets / dt)
    return se2.transform_points(poses, points)


def densify(points, angles, spacing: float, max_gap: float) -> np.ndarray:
    """``points`` plus points every ``spacing`` [m] between angular neighbours < ``max_gap`` apart.

    Parameters
    ----------
    points : array_like
        (n, 2) returns [m].
    angles : array_like
        (n,) [rad] their bearing, which orders them around the sensor (the
        wrap-around pair, last to first, is joined too).
    spacing : float
        [m] Spacing of the added points (<= 0: none are added).
    max_gap : float
        [m] Neighbours farther apart than this are not joined.

    Returns
    -------
    ndarray
        (m, 2) the returns in bearing order, then the added points.
    """
    points = np.asarray(points, float).reshape(-1, 2)
    ordered = points[np.argsort(np.asarray(angles, float), kind="stable")]
    if spacing <= 0 or len(points) < 2:
        return ordered
    following = np.roll(ordered, -1, axis=0)
    gap = np.hypot(*(following - ordered).T)
    inner = np.maximum(np.ceil(gap / spacing - 1e-9).astype(int) - 1, 0)  # points per gap
    count = np.where(gap < max_gap, inner, 0)
    if not count.any():
        return ordered
    start = np.repeat(np.arange(len(ordered)), count)
    offsets = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    fraction = (offsets + 1) / (np.repeat(count, count) + 1)
    extra = ordered[start] + fraction[:, None] * (following[start] - ordered[start])
    return np.vstack((ordered, extra))


def _segment_starts(points, angles, spacing: float, max_gap: float) -> np.ndarray:
    """For each point :func:`densify` adds, the index (bearing order) of its segment's start."""
    ordered = np.asarray(points, float)[np.argsort(np.asarray(angles, float), kind="stable")]
    if spacing <= 0 or len(ordered) < 2:
        return np.zeros(0, int)
    gap = np.hypot(*(np.roll(ordered, -1, axis=0) - ordered).T)
    inner = np.maximum(np.ceil(gap / spacing - 1e-9).astype(int) - 1, 0)
    count = np.where(gap < max_gap, inner, 0)
    return np.repeat(np.arange(len(ordered)), count)


def local_curvature(points, neighbours: int = 7, tree=None) -> np.ndarray:
    """Each point's curvature ``lambda_min / (lambda_min + lambda_max)`` of its neighbourhood.

    The eigenvalues are those of the covariance of the point's ``neighbours``
    nearest points (itself included): 0 on a straight line, 0.5 for an
    isotropic blob.
    """
    points = np.asarray(points, float).reshape(-1, 2)
    n = len(points)
    if n < 3:
        return np.zeros(n)
    k = min(int(neighbours), n)
    tree = cKDTree(points) if tree is None else tree
    _, index = tree.query(points, k=k)
    local = points[index]  # (n, k, 2)
    centred = local - local.mean(axis=1, keepdims=True)
    sxx = np.mean(centred[..., 0] ** 2, axis=1)
    syy = np.mean(centred[..., 1] ** 2, axis=1)
    sxy = np.mean(centred[..., 0] * centred[..., 1], axis=1)
    half_trace = 0.5 * (sxx + syy)
    root = np.sqrt(np.maximum(0.25 * (sxx - syy) ** 2 + sxy**2, 0.0))
    low, high = half_trace - root, half_trace + root
    total = low + high
    return np.where(total > 0, np.maximum(low, 0.0) / np.where(total > 0, total, 1.0), 0.0)


class _FrameToFrameIcp(OdometryAlgorithm):
    """Frame-to-frame ICP with the constant-velocity prior and de-skew (module docstring)."""

    Settings = IcpSettings
    deskews = True

    def reset(self) -> None:
        super().reset()
        self._tree = None  # the local map: the last keyframes, in the odometry frame
        self._map = []
        self._key = np.zeros(3)  # the last keyframe's pose in the odometry frame
        self._pose = np.zeros(3)  # the latest scan's pose in the odometry frame
        self._increment = np.zeros(3)
        self._dt = None
        self.skipped = 0
        self.keyframes = 0
        self.last_result = None

    def _source(self, points):
        """The source points and their weights (None: equal)."""
        return points, None

    def _set_keyframe(self, scan, points, offsets, increment, dt) -> None:
        s = self.settings
        if s.deskew and dt:
            points = deskew(points, offsets, increment, dt)
        if len(points) < s.min_points:
            return
        angles = np.arctan2(points[:, 1], points[:, 0])
        dense = densify(points, angles, s.densify, s.max_gap)
        normals = None
        if s.metric == "line":
            raw = line_normals(points, angles, s.max_gap)
            tangent = dense[len(points):] - dense[:len(points)][_segment_starts(
                points, angles, s.densify, s.max_gap)]
            extra = np.column_stack((-tangent[:, 1], tangent[:, 0]))
            extra /= np.maximum(np.hypot(*extra.T), 1e-12)[:, None]
            c, s_ = math.cos(self._pose[2]), math.sin(self._pose[2])
            normals = np.vstack((raw, extra)) @ np.array([[c, s_], [-s_, c]])
        self._map.append((se2.transform_points(self._pose, dense), normals))
        del self._map[: -s.map_keyframes]
        self._tree = cKDTree(np.vstack([m for m, _ in self._map]))
        self._normals = (np.vstack([n for _, n in self._map]) if s.metric == "line" else None)
        self._key = self._pose.copy()
        self.keyframes += 1

    def _update(self, scan) -> np.ndarray:
        s = self.settings
        points, offsets = scan.points(), scan.valid_offsets()
        if self._previous_time is None:
            self._set_keyframe(scan, points, offsets, np.zeros(3), None)
            return np.zeros(3)
        dt = scan.time - self._previous_time
        guess = (se2.interpolate(self._increment, dt / self._dt) if self._dt
                 else np.zeros(3))
        previous = self._pose
        increment = guess
        if self._tree is None or len(points) < s.min_points:
            self.skipped += 1
        else:
            moved = deskew(points, offsets, guess, dt) if s.deskew else points
            source, weights = self._source(moved)
            initial = se2.compose(previous, guess)
            if s.metric == "line":
                result = icp_line(source, self._tree, self._normals, initial, weights=weights,
                                  max_iterations=s.max_iterations, tolerance=s.tolerance,
                                  max_correspondence=s.max_correspondence, trim=s.trim,
                                  min_matches=s.min_points)
            else:
                result = icp(source, None, initial, tree=self._tree, weights=weights,
                             max_iterations=s.max_iterations, tolerance=s.tolerance,
                             max_correspondence=s.max_correspondence, trim=s.trim,
                             min_matches=s.min_points, accelerate=s.accelerate)
            self.last_result = result
            if result.matches < s.min_points:
                self.skipped += 1
            else:
                increment = se2.relative(previous, result.pose)
        self._pose = se2.compose(previous, increment)
        self._increment, self._dt = np.asarray(increment, float), dt
        from_key = se2.relative(self._key, self._pose)
        if (self._tree is None or math.hypot(from_key[0], from_key[1]) >= s.keyframe_distance
                or abs(from_key[2]) >= s.keyframe_angle):
            self._set_keyframe(scan, points, offsets, self._increment, dt)
        return self._increment.copy()


class SvdIcp(_FrameToFrameIcp):
    """SVD-ICP (plain), thesis App. C.2.4 algorithm 1: every return, equal weights."""

    name = "svd_icp"


@dataclass(frozen=True)
class ShiTomasiSettings(IcpSettings):
    """:class:`IcpSettings` plus the Shi-Tomasi feature selection.

    Parameters
    ----------
    max_corners : int, default 48
        Most corners per scan.
    quality : float, default 0.05
        Corner threshold relative to the strongest corner.
    resolution : float, default 0.05
        [m] Raster pixel size.
    feature_radius : float, default 0.4
        [m] Returns within this distance of a corner form the source.
    """

    max_corners: int = 48
    quality: float = 0.05
    resolution: float = 0.05
    feature_radius: float = 0.4

    def __post_init__(self) -> None:
        self._validate("shi_tomasi_icp")
        set_, label = object.__setattr__, "shi_tomasi_icp"
        set_(self, "max_corners", _check(label, "max_corners", self.max_corners, 1, integer=True))
        set_(self, "quality", _check(label, "quality", self.quality, 0.0, 1.0, low_open=True))
        set_(self, "resolution", _check(label, "resolution", self.resolution, 0.0,
                                        low_open=True))
        set_(self, "feature_radius", _check(label, "feature_radius", self.feature_radius, 0.0,
                                            low_open=True))


class ShiTomasiIcp(_FrameToFrameIcp):
    """Shi-Tomasi ICP, thesis App. C.2.4 algorithm 2: ICP on the returns near image corners."""

    name = "shi_tomasi_icp"
    Settings = ShiTomasiSettings

    def _source(self, points):
        from forceinv.odometry.raster import shi_tomasi_features

        s = self.settings
        corners = shi_tomasi_features(points, resolution=s.resolution, max_corners=s.max_corners,
                                      quality=s.quality)
        self.corners = corners
        if len(corners) == 0:
            return points, None
        dist, _ = cKDTree(corners).query(points, distance_upper_bound=s.feature_radius)
        near = np.isfinite(dist)
        if np.count_nonzero(near) < max(s.min_points, len(points) // 10):
            return points, None
        return points[near], None


@dataclass(frozen=True)
class CurvatureSettings(IcpSettings):
    """:class:`IcpSettings` plus the curvature weighting.

    Parameters
    ----------
    neighbours : int, default 7
        Points (itself included) of each local neighbourhood.
    reference_curvature : float, default 0.1
        Curvature that earns the full weight.
    floor : float, default 0.2
        Weight of a point on a straight wall (curvature 0).
    isolation_radius : float, default 0.3
        [m] A return without a neighbour this close is dropped.
    """

    neighbours: int = 7
    reference_curvature: float = 0.1
    floor: float = 0.2
    isolation_radius: float = 0.3

    def __post_init__(self) -> None:
        self._validate("curvature_icp")
        set_, label = object.__setattr__, "curvature_icp"
        set_(self, "neighbours", _check(label, "neighbours", self.neighbours, 3, integer=True))
        set_(self, "reference_curvature", _check(label, "reference_curvature",
                                                 self.reference_curvature, 0.0, 0.5,
                                                 low_open=True))
        set_(self, "floor", _check(label, "floor", self.floor, 0.0, 1.0))
        set_(self, "isolation_radius", _check(label, "isolation_radius", self.isolation_radius,
                                              0.0, low_open=True))


class CurvatureIcp(_FrameToFrameIcp):
    """Curvature ICP, thesis App. C.2.4 algorithm 8: ICP weighted by local curvature."""

    name = "curvature_icp"
    Settings = CurvatureSettings

    def _source(self, points):
        s = self.settings
        if len(points) < 3:
            return points, None
        tree = cKDTree(points)
        dist, _ = tree.query(points, k=2)
        connected = dist[:, 1] <= s.isolation_radius
        if np.count_nonzero(connected) >= s.min_points:
            points = points[connected]
            tree = cKDTree(points)
        curvature = local_curvature(points, s.neighbours, tree)
        weights = s.floor + (1.0 - s.floor) * np.minimum(curvature / s.reference_curvature, 1.0)
        return points, weights
