"""Polynomial-curve odometry: Poly-RANSAC and PolyFit-Shi (thesis App. C.2.2, C.2.4, A.5).

Both algorithms follow the thesis' ``cluster_chain_methods`` pipeline: cluster
a scan, fit each cluster with a robust polynomial in its PCA frame
(:func:`~forceinv.odometry.curves.curve_from_cluster`, after cutting clusters
at their corners), match the curves to the previous scan's and solve the
SE(2) rigid-body least squares between the matched curves
(``ego_delta_from_reports``).

Matching (C.2.2: "nearest-centroid + orientation guard").  The current
curves are moved into the previous frame by the motion prior; each is paired
with the previous curve nearest to its centroid (distance from the centroid
to the previous curve, within ``max_match_distance``) whose axis direction
differs by less than ``max_match_angle`` (modulo pi).

SE(2) least squares (:func:`align_curves`).  Points sampled along each
current curve are projected onto their partner (closest curve point, inside
its support); Gauss-Newton steps on the point-to-curve distances converge
in a few passes, and :func:`forceinv.odometry.se2.fit_rigid` then solves the
weighted rigid fit on the converged pairs (whose solution it is: alternating
projection and ``fit_rigid`` alone reaches the same pose, only in many more
passes).  A direction no curve constrains (along a straight corridor) keeps
the prior's motion.

The motion prior is the previous increment scaled to the new time step
(constant velocity).  ``deskew`` removes the sensor's motion during the
revolution when the scan carries per-beam time offsets: the new scan under
the prior, and, once its increment is estimated, the scan again under that
estimate for its role as the next pair's reference (so both scans of a pair
are corrected with nearly the same motion; correcting only the new one lets
an error in the prior feed back).  When a scan yields too few curves or matches, the increment is
the prior (``last_status`` says why).

Reading of the two names (the thesis lists them in C.2.4 without details):

- **Poly-RANSAC**: DBSCAN clusters (A.5.2), then RANSAC over the matched
  curve pairs: each hypothesis is the fit on two non-parallel pairs, its
  consensus the pairs whose residual stays within ``ransac_tolerance``, and
  the best consensus is refitted.  RANSAC guards the step the thesis leaves
  weakest, the nearest-centroid match.
- **PolyFit-Shi**: clusters from Shi-Tomasi features (A.5.1): corners of the
  rasterised scan (:func:`forceinv.odometry.raster.shi_tomasi_features`) are
  tracked into the new scan by pyramidal Lucas-Kanade, whose trimmed rigid
  motion is a second starting guess beside the constant-velocity prior (it
  wins when its curve fit has clearly more samples at a lower residual); the scan
  points near the features form the clusters; one weighted least-squares fit
  over all matched pairs (no RANSAC).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError
from forceinv.odometry.curves import HUBER_DELTA, PolyModel, curves_from_labels
from forceinv.odometry.methods import OdometryAlgorithm
from forceinv.odometry.se2 import compose, fit_rigid, wrap_angle

__all__ = ["AlignResult", "PolyFitShi", "PolyRansac", "align_curves", "match_curves"]


# ----------------------------------------------------------------------------- shared helpers

def transform(pose, points) -> np.ndarray:
    """(n, 2) points of frame ``pose`` in its parent frame (``R(yaw) p + (x, y)``)."""
    points = np.asarray(points, float).reshape(-1, 2)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack((pose[0] + c * points[:, 0] - s * points[:, 1],
                            pose[1] + s * points[:, 0] + c * points[:, 1]))


MAX_STEP = (0.25, 0.25, 0.15)
"""Largest Gauss-Newton step [m, m, rad]: a longer one is shortened to this (trust region)."""
DEGENERACY = 1e-3
"""Directions whose information is below this fraction of the strongest are not updated."""


def degeneracy_aware_step(hessian, gradient, relative: float = DEGENERACY) -> np.ndarray:
    """The Gauss-Newton step ``-H^-1 g`` restricted to the well-constrained directions.

    ``H`` is split into eigen-directions; those whose eigenvalue is below
    ``relative`` times the largest (the axis of a straight corridor, say) get no
    step, so the estimate keeps its starting value there instead of following
    noise, and the step is scaled down to fit :data:`MAX_STEP`.
    """
    values, vectors = np.linalg.eigh(np.asarray(hessian, float))
    top = float(values[-1])
    if not top > 0:
        return np.zeros(3)
    kept = values > relative * top
    coordinates = vectors.T @ np.asarray(gradient, float)
    step = -vectors[:, kept] @ (coordinates[kept] / values[kept])
    scale = max(1.0, *(abs(step[k]) / MAX_STEP[k] for k in range(3)))
    return step / scale


def _v_factors(angle: float) -> tuple[float, float]:
    """``(sin a / a, (1 - cos a) / a)``, by their series near zero."""
    if abs(angle) < 1e-6:
        return 1.0 - angle * angle / 6.0, 0.5 * angle
    return math.sin(angle) / angle, (1.0 - math.cos(angle)) / angle


def scale_increment(increment, fraction: float) -> np.ndarray:
    """The pose after ``fraction`` of the constant-twist motion ``increment`` (SE(2) exp/log)."""
    x, y, yaw = (float(v) for v in increment)
    a, b = _v_factors(yaw)
    det = a * a + b * b
    vx, vy = (a * x + b * y) / det, (-b * x + a * y) / det
    turn = fraction * yaw
    a, b = _v_factors(turn)
    return np.array([fraction * (a * vx - b * vy), fraction * (b * vx + a * vy), turn])


def deskew_points(points, offsets, increment, dt: float) -> np.ndarray:
    """Points taken at ``offsets`` [s] after the scan start, moved into the start frame under
    the constant-velocity motion ``increment`` over ``dt`` [s]."""
    points = np.asarray(points, float)
    if offsets is None or not dt or len(points) == 0:
        return points
    offsets = np.asarray(offsets, float)
    out = np.empty_like(points)
    fractions = offsets / dt
    twist_yaw = float(increment[2])
    if abs(twist_yaw) < 1e-9:
        poses = np.outer(fractions, np.asarray(increment, float))
    else:
        poses = np.array([scale_increment(increment, f) for f in fractions])
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    out[:, 0] = poses[:, 0] + c * points[:, 0] - s * points[:, 1]
    out[:, 1] = poses[:, 1] + s * points[:, 0] + c * points[:, 1]
    return out


def scan_points(scan) -> tuple[np.ndarray, np.ndarray | None]:
    """A scan's valid sensor-frame points and their time offsets (None without offsets)."""
    points = np.asarray(scan.points(), float)
    offsets = getattr(scan, "offsets", None)
    if offsets is not None:
        offsets = np.asarray(offsets, float)[np.isfinite(np.asarray(scan.ranges, float))]
    return points, offsets


def check_setting(label: str, name: str, value, low: float, high: float = math.inf, *,
                  integer: bool = False, low_open: bool = False):
    """One numeric setting checked into [low, high] (``(low, high]`` with ``low_open``)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise OptionError(f"invalid {label} setting {name}={value!r}: must be a number")
    if integer and int(value) != value:
        raise OptionError(f"invalid {label} setting {name}={value!r}: must be an integer")
    number = int(value) if integer else float(value)
    below = number <= low if low_open else number < low
    if not math.isfinite(number) or below or number > high:
        bracket = "(" if low_open else "["
        raise OptionError(f"invalid {label} setting {name}={value!r}: must lie in "
                          f"{bracket}{low}, {high}]")
    return number


def check_settings(settings, label: str, rules) -> None:
    """Check the numeric fields of a frozen settings object and store them normalised.

    Each rule is ``(name, low, high, integer, low_open)`` for :func:`check_setting`.
    """
    for name, low, high, integer, low_open in rules:
        object.__setattr__(settings, name, check_setting(label, name, getattr(settings, name),
                                                         low, high, integer=integer,
                                                         low_open=low_open))


def check_flag(label: str, name: str, value) -> bool:
    """One boolean setting."""
    if not isinstance(value, bool | np.bool_):
        raise OptionError(f"invalid {label} setting {name}={value!r}: must be True or False")
    return bool(value)


class ThesisAlgorithm(OdometryAlgorithm):
    """Common part of the thesis algorithms: the motion prior and the time check.

    Subclasses set ``Settings``, ``name`` and implement ``_estimate(points, offsets, dt)
    -> (3,)`` (:meth:`prior` gives the constant-velocity start); settings and the update
    contract are :class:`~forceinv.odometry.methods.OdometryAlgorithm`'s.
    """

    def reset(self) -> None:
        """Forget every scan seen so far."""
        super().reset()
        self._increment = np.zeros(3)
        self._dt = None
        self.last_status = "first scan"

    def prior(self, dt: float) -> np.ndarray:
        """The constant-velocity prediction of the next increment over ``dt`` [s]."""
        if not self._dt:
            return np.zeros(3)
        return scale_increment(self._increment, dt / self._dt)

    def _update(self, scan) -> np.ndarray:
        """The increment to ``scan`` (an OptionError when its time is not later than the
        previous scan's)."""
        time = float(scan.time)
        if self._previous_time is not None and not time > self._previous_time:
            raise OptionError(f"scan times must increase: t={time:.6g} s follows "
                              f"t={self._previous_time:.6g} s")
        dt = None if self._previous_time is None else time - self._previous_time
        points, offsets = scan_points(scan)
        increment = np.asarray(self._estimate(points, offsets, dt), float)
        if dt is not None:
            self._increment, self._dt = increment.copy(), dt
        return increment

    def _estimate(self, points, offsets, dt):  # pragma: no cover - abstract
        raise NotImplementedError


# ----------------------------------------------------------------------------- curve matching

@dataclass(frozen=True)
class AlignResult:
    """The SE(2) least squares between matched curves.

    Attributes
    ----------
    pose : ndarray
        (3,) the current frame in the previous one (the increment).
    rms : float
        [m] RMS distance of the current curves' samples to their partners.
    pair_rms : ndarray
        (pairs,) the same per matched pair (inf for a pair with no sample inside its partner).
    samples : int
        Samples used in the last fit.
    information : ndarray
        (3, 3) ``sum w J^T J`` of the point-to-curve normals (x, y, yaw), a measure of how
        well the curves constrain each direction.
    iterations : int
        Projection-fit passes done.
    """

    pose: np.ndarray
    rms: float
    pair_rms: np.ndarray
    samples: int
    information: np.ndarray
    iterations: int


def match_curves(previous: list[PolyModel], current: list[PolyModel], prior,
                 max_distance: float = 0.5, max_angle: float = 0.35) -> list[tuple[int, int]]:
    """Pairs (previous index, current index): nearest centroid with an orientation guard.

    Parameters
    ----------
    previous, current : list of PolyModel
        The curves of the previous and current scans, each in its own sensor frame.
    prior : array_like
        (3,) predicted increment (current frame in the previous one).
    max_distance : float, default 0.5
        [m] Largest distance from a current centroid (moved by the prior) to its partner curve.
    max_angle : float, default 0.35
        [rad] Largest difference of axis directions (modulo pi).

    Returns
    -------
    list of tuple of int
        One pair per matched current curve (a previous curve may take several).
    """
    prior = np.asarray(prior, float)
    pairs = []
    for j, curve in enumerate(current):
        centre = transform(prior, curve.centroid[None, :])
        direction = curve.angle + prior[2]
        best, best_distance = None, max_distance
        for i, other in enumerate(previous):
            turn = abs(wrap_angle(2.0 * (direction - other.angle))) / 2.0
            if turn > max_angle:
                continue
            foot = other.closest(centre)[0]
            distance = float(np.hypot(*(foot[0] - centre[0])))
            if distance <= best_distance:
                best, best_distance = i, distance
        if best is not None:
            pairs.append((best, j))
    return pairs


def align_curves(previous: list[PolyModel], current: list[PolyModel], pairs, initial,
                 max_iterations: int = 40, tolerance: float = 1e-5, spacing: float = 0.05,
                 max_distance: float = 0.3) -> AlignResult | None:
    """The SE(2) least squares between matched curves (thesis App. C.2.2).

    Parameters
    ----------
    previous, current : list of PolyModel
        Curves of the two scans, each in its own sensor frame.
    pairs : list of (int, int)
        Matched (previous, current) indices.
    initial : array_like
        (3,) starting increment.
    max_iterations : int, default 40
        Most Gauss-Newton passes (0: only evaluate the fit at ``initial``).
    tolerance : float, default 1e-5
        [m, rad] Stop when a pass changes the pose by less than this.
    spacing : float, default 0.05
        [m] Spacing of the samples along the current curves.
    max_distance : float, default 0.3
        [m] Samples farther than this from their partner are left out.

    Returns
    -------
    AlignResult or None
        The fit; None when fewer than three samples project inside their partners.
    """
    pose = np.asarray(initial, float).copy()
    samples = [current[j].sample(spacing) for _, j in pairs]
    counts = [len(points) for points in samples]
    points_all = np.concatenate(samples)
    owner = np.repeat(np.arange(len(pairs)), counts)
    partner = np.repeat([i for i, _ in pairs], counts)
    weight_all = np.repeat([1.0 / (previous[i].mse + current[j].mse + 1e-4) for i, j in pairs],
                           counts)
    bank = _CurveBank(previous)

    def project(pose):
        moved = transform(pose, points_all)
        feet, normal, inside = bank.closest(moved, partner)
        gap = np.hypot(*(feet - moved).T)
        keep = inside & (gap <= max_distance)
        squared = np.bincount(owner[keep], gap[keep] ** 2, minlength=len(pairs))
        number = np.bincount(owner[keep], minlength=len(pairs))
        with np.errstate(invalid="ignore", divide="ignore"):
            pair_rms = np.where(number > 0, np.sqrt(squared / np.maximum(number, 1)), math.inf)
        return (points_all[keep], feet[keep], weight_all[keep], normal[keep], moved[keep],
                pair_rms)

    def information_of(normals, moved, w):
        jacobian = np.column_stack((normals, normals[:, 1] * moved[:, 0]
                                    - normals[:, 0] * moved[:, 1]))
        return jacobian, (jacobian * w[:, None]).T @ jacobian

    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007 - the count is reported
        source, target, w, normals, moved, _ = project(pose)
        if len(source) < 3:
            return None
        jacobian, hessian = information_of(normals, moved, w)
        residual = np.sum(normals * (moved - target), axis=1)
        step = degeneracy_aware_step(hessian, (jacobian * w[:, None]).T @ residual)
        pose = compose(step, pose)
        if max(abs(step[0]), abs(step[1]), abs(step[2])) < tolerance:
            break
    source, target, w, normals, moved, pair_rms = project(pose)
    if len(source) < 3:
        return None
    if max_iterations > 0:
        # the SE(2) least squares on the converged point-to-curve pairs (a fixed point of it)
        pose = fit_rigid(source, target, w)
        source, target, w, normals, moved, pair_rms = project(pose)
        if len(source) < 3:
            return None
    rms = float(np.sqrt(np.mean(np.sum((moved - target) ** 2, axis=1))))
    _, information = information_of(normals, moved, w)
    return AlignResult(pose=pose, rms=rms, pair_rms=pair_rms, samples=len(source),
                       information=information, iterations=iterations)


class _CurveBank:
    """Several curves evaluated at once: ``closest(points, index)`` projects point k onto
    curve ``index[k]`` (the vectorised :meth:`PolyModel.closest`)."""

    def __init__(self, curves: list[PolyModel]):
        degree = max(curve.degree for curve in curves)
        self.coefficients = np.zeros((len(curves), degree + 1))
        for k, curve in enumerate(curves):
            self.coefficients[k, :curve.degree + 1] = curve.coefficients
        self.first = self.coefficients[:, 1:] * np.arange(1, degree + 1)
        self.second = self.first[:, 1:] * np.arange(1, degree)
        self.rotation = np.array([curve.frame.rotation for curve in curves])
        self.centroid = np.array([curve.centroid for curve in curves])
        self.u_min = np.array([curve.u_min for curve in curves])
        self.u_max = np.array([curve.u_max for curve in curves])
        self.slack = 1e-9 * (1.0 + self.u_max - self.u_min)

    @staticmethod
    def _horner(coefficients, u):
        result = np.zeros_like(u)
        for column in range(coefficients.shape[1] - 1, -1, -1):
            result = result * u + coefficients[:, column]
        return result

    def closest(self, points, index):
        rotation, centroid = self.rotation[index], self.centroid[index]
        local = np.einsum("nij,ni->nj", rotation, points - centroid)
        coefficients = self.coefficients[index]
        first, second = self.first[index], self.second[index]
        u = local[:, 0].copy()
        for _ in range(3):
            value, slope = self._horner(coefficients, u), self._horner(first, u)
            curvature = self._horner(second, u)
            gradient = (u - local[:, 0]) + (value - local[:, 1]) * slope
            hessian = 1.0 + slope * slope + (value - local[:, 1]) * curvature
            u = u - gradient / np.where(hessian > 0.1, hessian, 1.0)
        low, high = self.u_min[index], self.u_max[index]
        inside = (u >= low - self.slack[index]) & (u <= high + self.slack[index])
        u = np.clip(u, low, high)
        value, slope = self._horner(coefficients, u), self._horner(first, u)
        feet = np.einsum("nij,nj->ni", rotation, np.column_stack((u, value))) + centroid
        norm = np.sqrt(1.0 + slope * slope)
        normals = np.einsum("nij,nj->ni", rotation, np.column_stack((-slope / norm, 1.0 / norm)))
        return feet, normals, inside


def _axis_gap(a: PolyModel, b: PolyModel) -> float:
    return abs(float(wrap_angle(2.0 * (a.angle - b.angle)))) / 2.0


# ----------------------------------------------------------------------------- Poly-RANSAC

def _check_curve_settings(s, label: str) -> None:
    check_settings(s, label, (
        ("degree", 1, math.inf, True, False), ("min_cluster_points", 4, math.inf, True, False),
        ("split_tolerance", 0.0, math.inf, False, True),
        ("max_match_distance", 0.0, math.inf, False, True),
        ("max_match_angle", 0.0, math.inf, False, True), ("spacing", 0.0, math.inf, False, True),
        ("max_iterations", 1, math.inf, True, False), ("min_pairs", 1, math.inf, True, False),
        ("max_points", 10, math.inf, True, False)))
    object.__setattr__(s, "deskew", check_flag(label, "deskew", s.deskew))


@dataclass(frozen=True)
class PolyRansacSettings:
    """Settings of :class:`PolyRansac`.

    Parameters
    ----------
    eps : float, default 0.2
        [m] DBSCAN neighbourhood radius (thesis nominal 0.12 m for its denser scans).
    min_samples : int, default 3
        DBSCAN core-point count (thesis nominal 10 for 2000-8000 points per scan).
    min_cluster_points : int, default 10
        Smallest cluster or corner-free piece that is fitted.
    degree : int, default 2
        Polynomial degree of the curves.
    split_tolerance : float, default 0.05
        [m] A cluster is cut at corners until 95 % of its residuals are within this.
    max_match_distance : float, default 0.5
        [m] Match gate (centroid to partner curve, after the prior).
    max_match_angle : float, default 0.35
        [rad] Orientation guard of the match.
    spacing : float, default 0.05
        [m] Sample spacing along the curves in the SE(2) fit.
    max_iterations : int, default 40
        Most Gauss-Newton passes of one SE(2) fit.
    min_pairs : int, default 2
        Fewest matched pairs to estimate; fewer: the prior is returned.
    ransac_iterations : int, default 60
        Most hypotheses (all pairs of pairs are tried when there are fewer).
    ransac_tolerance : float, default 0.05
        [m] A pair whose RMS residual under a hypothesis is within this is in its consensus.
    seed : int, default 0
        Seed of the hypothesis sampling.
    max_points : int, default 4000
        Scans with more returns are randomly subsampled (thesis A.5.2).
    deskew : bool, default True
        Remove the motion during the revolution (scans with per-beam offsets only).
    """

    eps: float = 0.2
    min_samples: int = 3
    min_cluster_points: int = 10
    degree: int = 2
    split_tolerance: float = 0.05
    max_match_distance: float = 0.5
    max_match_angle: float = 0.35
    spacing: float = 0.05
    max_iterations: int = 40
    min_pairs: int = 2
    ransac_iterations: int = 60
    ransac_tolerance: float = 0.05
    seed: int = 0
    max_points: int = 4000
    deskew: bool = True

    def __post_init__(self) -> None:
        label = "poly_ransac"
        _check_curve_settings(self, label)
        check_settings(self, label, (
            ("eps", 0.0, math.inf, False, True), ("min_samples", 1, math.inf, True, False),
            ("ransac_iterations", 1, math.inf, True, False),
            ("ransac_tolerance", 0.0, math.inf, False, True), ("seed", 0, math.inf, True, False)))


class CurveOdometry(ThesisAlgorithm):
    """Shared pipeline of the polynomial algorithms: curves per scan, match, SE(2) fit."""

    deskews = True

    def reset(self) -> None:
        super().reset()
        self._curves = None
        self.curves = []
        self.last_result = None

    def _labels(self, points) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _prepare(self, points, offsets, dt):
        """The (subsampled) points of the current scan de-skewed under the prior."""
        s = self.settings
        if len(points) > s.max_points:
            from forceinv.odometry.clustering import subsample

            keep = subsample(points, s.max_points)
            points = points[keep]
            offsets = None if offsets is None else offsets[keep]
        self._raw = (points, offsets if s.deskew else None)
        prior = self.prior(dt) if dt else np.zeros(3)
        if s.deskew and dt:
            points = deskew_points(points, offsets, prior, dt)
        return points, prior

    def _rebuild_reference(self, increment, dt) -> None:
        """Rebuild this scan's curves de-skewed with the estimated increment: the reference of
        the next pair, whose new scan is de-skewed with (nearly) the same motion."""
        points, offsets = self._raw
        if offsets is None or not dt:
            return
        self._curves = self._curves_of(self._reference(deskew_points(points, offsets,
                                                                     increment, dt)))

    def _reference(self, points):
        return points

    def _curves_of(self, points) -> list[PolyModel]:
        s = self.settings
        if len(points) < s.min_cluster_points:
            return []
        labels = self._labels(points)
        return curves_from_labels(points, labels, s.degree, s.min_cluster_points, True,
                                  s.split_tolerance, HUBER_DELTA)

    def _solve(self, previous, current, pairs, prior):  # pragma: no cover - abstract
        raise NotImplementedError

    def _estimate(self, points, offsets, dt):
        increment = self._pair_estimate(points, offsets, dt)
        self._rebuild_reference(increment, dt)
        return increment

    def _pair_estimate(self, points, offsets, dt):
        self.last_result = None
        points, prior = self._prepare(points, offsets, dt)
        curves = self._curves_of(points)
        self.curves = curves
        previous, self._curves = self._curves, curves
        if dt is None:
            self.last_status = "first scan"
            return np.zeros(3)
        priors = self._motion_priors(prior)
        if not previous or not curves:
            self.last_status = "no curves: constant-velocity prior"
            return prior
        s = self.settings
        best, best_score, best_pairs = None, -math.inf, []
        for number, start in enumerate(priors):
            pairs = match_curves(previous, curves, start, s.max_match_distance, s.max_match_angle)
            if len(pairs) < s.min_pairs:
                continue
            result = self._solve(previous, curves, pairs, start)
            if result is None:
                continue
            score = result.samples / (1.0 + (result.rms / 0.01) ** 2)
            # another start must be clearly better than the prior: where the scans look
            # alike (a corridor) every start fits equally and the prior is the better guess
            if score > (best_score if best is None or number == 0 else 1.5 * best_score):
                best, best_score, best_pairs = result, score, pairs
        if best is None:
            self.last_status = "too few matched curves: constant-velocity prior"
            return prior
        self.last_status = f"{len(best_pairs)} matched curves, rms {best.rms:.3g} m"
        self.last_result = best
        return best.pose

    def _motion_priors(self, prior) -> list[np.ndarray]:
        """The starting increments tried for the match (the best fit wins)."""
        return [prior]


class PolyRansac(CurveOdometry):
    """Poly-RANSAC (thesis App. C.2.4 algorithm 3; reading in the module docstring).

    Parameters
    ----------
    **settings
        Fields of :class:`PolyRansacSettings`.
    """

    Settings = PolyRansacSettings
    name = "poly_ransac"

    def _labels(self, points):
        from forceinv.odometry.clustering import cluster_points

        s = self.settings
        return cluster_points(points, "dbscan", s.min_cluster_points, eps=s.eps,
                              min_samples=s.min_samples)

    def _fit(self, previous, current, pairs, initial, iterations=None, spacing=None):
        s = self.settings
        return align_curves(previous, current, pairs, initial,
                            s.max_iterations if iterations is None else iterations,
                            tolerance=1e-4 if iterations is not None else 1e-5,
                            spacing=s.spacing if spacing is None else spacing,
                            max_distance=max(s.max_match_distance, 0.1))

    def _solve(self, previous, current, pairs, prior):
        s = self.settings
        candidates = [(a, b) for a, b in itertools.combinations(range(len(pairs)), 2)
                      if _axis_gap(current[pairs[a][1]], current[pairs[b][1]]) > 0.35]
        if len(pairs) <= 2 or not candidates:
            return self._fit(previous, current, pairs, prior)
        if len(candidates) > s.ransac_iterations:
            rng = np.random.default_rng(s.seed)
            chosen = rng.choice(len(candidates), s.ransac_iterations, replace=False)
            candidates = [candidates[k] for k in sorted(chosen)]
        sizes = np.array([current[j].support for _, j in pairs])
        best_support, best_set, best_pose = -1.0, None, prior
        for a, b in candidates:
            # a rough hypothesis is enough to count its consensus
            hypothesis = self._fit(previous, current, [pairs[a], pairs[b]], prior, 8,
                                   2.0 * s.spacing)
            if hypothesis is None:
                continue
            check = align_curves(previous, current, pairs, hypothesis.pose, 0,
                                 spacing=2.0 * s.spacing,
                                 max_distance=max(s.max_match_distance, 0.1))
            if check is None:
                continue
            consensus = np.flatnonzero(check.pair_rms <= s.ransac_tolerance)
            support = float(sizes[consensus].sum())
            if support > best_support:
                best_support, best_set, best_pose = support, consensus, hypothesis.pose
        if best_set is None or len(best_set) < 2:
            return self._fit(previous, current, pairs, prior)
        return self._fit(previous, current, [pairs[k] for k in best_set], best_pose)


# ----------------------------------------------------------------------------- PolyFit-Shi

@dataclass(frozen=True)
class PolyFitShiSettings:
    """Settings of :class:`PolyFitShi`.

    Parameters
    ----------
    resolution : float, default 0.05
        [m] Pixel size of the scan raster.
    max_corners : int, default 48
        Most Shi-Tomasi features per scan.
    quality : float, default 0.05
        Feature threshold as a fraction of the strongest score (eq. 98).
    min_feature_distance : float, default 0.25
        [m] Smallest distance between two features.
    feature_radius : float, default 0.8
        [m] Scan points this close to a feature belong to its cluster.
    link_radius : float, default 0.2
        [m] Radius of the connected components that group those points.
    min_tracks : int, default 4
        Fewest Lucas-Kanade tracks for the tracked start (else the prior alone).
    min_cluster_points : int, default 10
        Smallest cluster or corner-free piece that is fitted.
    degree : int, default 2
        Polynomial degree of the curves.
    split_tolerance : float, default 0.05
        [m] A cluster is cut at corners until 95 % of its residuals are within this.
    max_match_distance : float, default 0.5
        [m] Match gate (centroid to partner curve, after the prior).
    max_match_angle : float, default 0.35
        [rad] Orientation guard of the match.
    spacing : float, default 0.05
        [m] Sample spacing along the curves in the SE(2) fit.
    max_iterations : int, default 40
        Most Gauss-Newton passes of the SE(2) fit.
    min_pairs : int, default 2
        Fewest matched pairs to estimate; fewer: the prior is returned.
    max_points : int, default 4000
        Scans with more returns are randomly subsampled (thesis A.5.2).
    deskew : bool, default True
        Remove the motion during the revolution (scans with per-beam offsets only).
    """

    resolution: float = 0.05
    max_corners: int = 48
    quality: float = 0.05
    min_feature_distance: float = 0.25
    feature_radius: float = 0.8
    link_radius: float = 0.2
    min_tracks: int = 4
    min_cluster_points: int = 10
    degree: int = 2
    split_tolerance: float = 0.05
    max_match_distance: float = 0.5
    max_match_angle: float = 0.35
    spacing: float = 0.05
    max_iterations: int = 40
    min_pairs: int = 2
    max_points: int = 4000
    deskew: bool = True

    def __post_init__(self) -> None:
        label = "polyfit_shi"
        _check_curve_settings(self, label)
        check_settings(self, label, (
            ("resolution", 0.0, math.inf, False, True), ("max_corners", 1, math.inf, True, False),
            ("quality", 0.0, 1.0, False, True),
            ("min_feature_distance", 0.0, math.inf, False, False),
            ("feature_radius", 0.0, math.inf, False, True),
            ("link_radius", 0.0, math.inf, False, True), ("min_tracks", 2, math.inf, True, False)))


class PolyFitShi(CurveOdometry):
    """PolyFit-Shi (thesis App. C.2.4 algorithm 4; reading in the module docstring).

    Parameters
    ----------
    **settings
        Fields of :class:`PolyFitShiSettings`.
    """

    Settings = PolyFitShiSettings
    name = "polyfit_shi"

    def reset(self) -> None:
        super().reset()
        self._previous_points = None
        self._previous_features = None
        self.tracks = 0

    def _labels(self, points):
        from forceinv.odometry.clustering import feature_clusters
        from forceinv.odometry.raster import shi_tomasi_features

        s = self.settings
        features = shi_tomasi_features(points, resolution=s.resolution,
                                       max_corners=s.max_corners, quality=s.quality,
                                       min_distance=s.min_feature_distance)
        self._features = features
        return feature_clusters(points, features, s.feature_radius, s.link_radius,
                                s.min_cluster_points)

    def _estimate(self, points, offsets, dt):
        self._features = np.zeros((0, 2))
        increment = super()._estimate(points, offsets, dt)
        self._previous_points, self._previous_features = self._current_points, self._features
        return increment

    def _prepare(self, points, offsets, dt):
        points, prior = super()._prepare(points, offsets, dt)
        self._current_points = points
        return points, prior

    def _reference(self, points):
        self._current_points = points
        return points

    def _motion_priors(self, prior) -> list[np.ndarray]:
        from forceinv.odometry.clustering import track_features

        s = self.settings
        self.tracks = 0
        if self._previous_points is None or self._previous_features is None:
            return [prior]
        if len(self._previous_features) < s.min_tracks:
            return [prior]
        start, end = track_features(self._previous_points, self._current_points,
                                    self._previous_features, s.resolution, prior)
        if len(start) < s.min_tracks:
            return [prior]
        # a feature tracked from ``start`` (previous frame) to ``end`` (current frame): the
        # increment maps end onto start; two trimming passes drop the tracks that slipped
        keep = np.arange(len(start))
        for _ in range(2):
            tracked = fit_rigid(end[keep], start[keep])
            error = np.hypot(*(transform(tracked, end) - start).T)
            keep = np.flatnonzero(error <= max(3.0 * s.resolution, np.median(error[keep])))
            if len(keep) < s.min_tracks:
                return [prior]
        self.tracks = len(keep)
        return [prior, fit_rigid(end[keep], start[keep])]

    def _solve(self, previous, current, pairs, prior):
        s = self.settings
        return align_curves(previous, current, pairs, prior, s.max_iterations,
                            spacing=s.spacing, max_distance=max(s.max_match_distance, 0.1))

