"""Circulation-Flux odometry: Green's theorem on the scan contour (thesis App. C.2.4, alg. 7).

The thesis names the algorithm ("Circulation-Flux, Stokes / Green's theorem",
``Curl_script_lidar.py``) and reports it best in ATE (Table 16) but gives no
formulas.  This module's reading:

1. **The contour.** The valid returns of a scan, in bearing order, are the
   vertices of a closed polygon around the sensor: the boundary of the free
   space it sees.  Consecutive returns farther apart than ``max_edge`` (a
   doorway, a range dropout, an occlusion edge) are joined by a straight edge
   as well, so the polygon always closes.
2. **Green's theorem (circulation form).** The area, centroid and second
   moments of the enclosed region are boundary integrals: ``A = 1/2 circ(x dy -
   y dx)``, ``A c = 1/2 circ(...)`` etc. (:func:`contour_moments`, the standard
   polygon forms).  The free space seen from two nearby poses is nearly the
   same region of the world, so its centroid moves with the sensor and its
   principal axes turn with it: ``yaw = theta_prev - theta_curr`` (modulo pi,
   the candidate nearest the motion prior; the prior when the region is nearly
   isotropic) and ``t = c_prev - R(yaw) c_curr``.  This needs no
   correspondences, so it holds for motions far larger than a nearest-neighbour
   match can follow.
3. **Flux refinement.** The region moments drift when occlusions change, so
   the estimate is refined on the contour: the normal displacement of each
   current vertex across the previous contour (the flux density of the
   displacement field through the boundary; the closest-point displacement
   carries no tangential part) is driven to zero by Gauss-Newton in SE(2), with
   Huber weights; a direction the contour does not constrain (a corridor's
   axis) is not updated.  The refinement starts from both the moment estimate
   and the constant-velocity prior; the moment start wins when its residual is
   clearly smaller (:data:`MOMENT_MARGIN`), as after a motion the prior cannot
   follow.

``deskew`` corrects the new scan with the prior and, once its increment is
estimated, rebuilds it as the next reference with that estimate (both scans
of a pair corrected with nearly the same motion).  ``last_moments`` keeps the
moment estimate and ``last_status`` which start won.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from forceinv.odometry.polynomial import (
    ThesisAlgorithm,
    check_flag,
    check_settings,
    degeneracy_aware_step,
    deskew_points,
    transform,
)
from forceinv.odometry.se2 import compose, wrap_angle

__all__ = ["CirculationFlux", "CirculationFluxSettings", "ContourMoments", "contour_moments"]

MOMENT_MARGIN = 0.5
"""The refinement from the moment start replaces the one from the prior only when its mean
squared residual is below this fraction of the prior's."""


@dataclass(frozen=True)
class ContourMoments:
    """Area moments of a closed polygon by Green's theorem.

    Attributes
    ----------
    area : float
        [m^2] Signed area (> 0 for counter-clockwise vertices).
    centroid : ndarray
        (2,) [m] Centroid of the enclosed region.
    second : ndarray
        (3,) [m^4] Central second moments ``(J_xx, J_yy, J_xy)`` = integrals of
        ``(x - c_x)^2``, ``(y - c_y)^2``, ``(x - c_x)(y - c_y)`` over the region.
    """

    area: float
    centroid: np.ndarray
    second: np.ndarray

    @property
    def axis(self) -> float:
        """[rad] Direction of the region's major principal axis, in (-pi/2, pi/2]."""
        jxx, jyy, jxy = self.second
        return float(0.5 * math.atan2(2.0 * jxy, jxx - jyy))

    @property
    def anisotropy(self) -> float:
        """``(lambda_1 - lambda_2) / (lambda_1 + lambda_2)`` of the second moments, in [0, 1]."""
        jxx, jyy, jxy = self.second
        spread = math.hypot(jxx - jyy, 2.0 * jxy)
        total = jxx + jyy
        return float(spread / total) if total > 0 else 0.0


def contour_moments(vertices) -> ContourMoments:
    """Area, centroid and central second moments of a closed polygon (Green's theorem).

    With ``k_i = x_i y_(i+1) - x_(i+1) y_i`` over the edges (the last vertex joined
    to the first): ``A = sum k / 2``, ``c_x = sum (x_i + x_(i+1)) k / (6 A)``,
    ``int x^2 dA = sum (x_i^2 + x_i x_(i+1) + x_(i+1)^2) k / 12`` and
    ``int x y dA = sum (x_i y_(i+1) + 2 x_i y_i + 2 x_(i+1) y_(i+1) + x_(i+1) y_i) k / 24``.

    Parameters
    ----------
    vertices : array_like
        (n, 2) polygon vertices in order, n >= 3.

    Returns
    -------
    ContourMoments
        The moments (area signed by the vertex order).

    Raises
    ------
    ValueError
        For fewer than three vertices or a polygon of zero area.
    """
    v = np.asarray(vertices, float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        raise ValueError(f"a contour needs (n >= 3, 2) vertices, got shape {v.shape}")
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    k = x * yn - xn * y
    area = 0.5 * float(k.sum())
    if abs(area) < 1e-12:
        raise ValueError("the contour encloses no area")
    cx = float(np.sum((x + xn) * k)) / (6.0 * area)
    cy = float(np.sum((y + yn) * k)) / (6.0 * area)
    ixx = float(np.sum((x * x + x * xn + xn * xn) * k)) / 12.0
    iyy = float(np.sum((y * y + y * yn + yn * yn) * k)) / 12.0
    ixy = float(np.sum((x * yn + 2.0 * x * y + 2.0 * xn * yn + xn * y) * k)) / 24.0
    second = np.array([ixx - area * cx * cx, iyy - area * cy * cy, ixy - area * cx * cy])
    return ContourMoments(area=area, centroid=np.array([cx, cy]), second=second)


@dataclass(frozen=True)
class CirculationFluxSettings:
    """Settings of :class:`CirculationFlux`.

    Parameters
    ----------
    max_edge : float, default 0.3
        [m] Returns closer than this (in bearing order) are joined by a surface edge
        (densified and used in the flux refinement); farther ones close the polygon only.
    density : float, default 0.02
        [m] Spacing of the points along the previous contour's surface edges.
    min_anisotropy : float, default 0.05
        Below this anisotropy of the region's moments the prior's yaw is used.
    max_correspondence : float, default 0.4
        [m] Vertices farther than this from the previous contour are left out.
    huber : float, default 0.03
        [m] Huber threshold of the refinement's weights.
    max_iterations : int, default 20
        Most Gauss-Newton passes from each start.
    tolerance : float, default 1e-6
        [m, rad] Stop when a pass changes the pose by less than this.
    min_points : int, default 10
        Fewest returns to estimate; fewer: the prior is returned.
    deskew : bool, default True
        Remove the motion during the revolution (scans with per-beam offsets only).
    """

    max_edge: float = 0.3
    density: float = 0.02
    min_anisotropy: float = 0.05
    max_correspondence: float = 0.4
    huber: float = 0.03
    max_iterations: int = 20
    tolerance: float = 1e-6
    min_points: int = 10
    deskew: bool = True

    def __post_init__(self) -> None:
        label = "circulation_flux"
        check_settings(self, label, (
            ("max_edge", 0.0, math.inf, False, True), ("density", 0.0, math.inf, False, True),
            ("min_anisotropy", 0.0, 1.0, False, False),
            ("max_correspondence", 0.0, math.inf, False, True),
            ("huber", 0.0, math.inf, False, True), ("max_iterations", 1, math.inf, True, False),
            ("tolerance", 0.0, math.inf, False, True), ("min_points", 3, math.inf, True, False)))
        object.__setattr__(self, "deskew", check_flag(label, "deskew", self.deskew))


class _Contour:
    """A scan's contour: polygon vertices, and the densified surface with its normals."""

    def __init__(self, points, max_edge: float, density: float):
        order = np.argsort(np.arctan2(points[:, 1], points[:, 0]), kind="stable")
        self.vertices = points[order]
        nxt = np.roll(self.vertices, -1, axis=0)
        edges = nxt - self.vertices
        lengths = np.hypot(edges[:, 0], edges[:, 1])
        surface = (lengths <= max_edge) & (lengths > 1e-9)
        if surface.any():
            starts, edge, length = self.vertices[surface], edges[surface], lengths[surface]
            counts = np.maximum(1, np.ceil(length / density).astype(int))
            owner = np.repeat(np.arange(len(counts)), counts)
            first = np.cumsum(counts) - counts
            fractions = (np.arange(owner.size) - first[owner]) / counts[owner]
            self.surface = starts[owner] + fractions[:, None] * edge[owner]
            unit = np.column_stack((edge[:, 1], -edge[:, 0])) / length[:, None]
            self.normals = unit[owner]
        else:
            self.surface = self.vertices.copy()
            self.normals = np.zeros_like(self.vertices)
        self.tree = cKDTree(self.surface)
        try:
            self.moments = contour_moments(self.vertices)
        except ValueError:
            self.moments = None


class CirculationFlux(ThesisAlgorithm):
    """Circulation-Flux odometry (thesis App. C.2.4 algorithm 7; reading in the module
    docstring).

    Parameters
    ----------
    **settings
        Fields of :class:`CirculationFluxSettings`.
    """

    Settings = CirculationFluxSettings
    name = "circulation_flux"
    deskews = True

    def reset(self) -> None:
        super().reset()
        self._contour = None
        self.last_moments = None

    def _moment_guess(self, previous: _Contour, current: _Contour, prior) -> np.ndarray | None:
        a, b = previous.moments, current.moments
        if a is None or b is None:
            return None
        if min(a.anisotropy, b.anisotropy) < self.settings.min_anisotropy:
            yaw = float(prior[2])
        else:
            turn = a.axis - b.axis
            candidates = [turn, turn + math.pi, turn - math.pi]
            yaw = min(candidates, key=lambda c: abs(float(wrap_angle(c - prior[2]))))
        c, s = math.cos(yaw), math.sin(yaw)
        rotated = np.array([c * b.centroid[0] - s * b.centroid[1],
                            s * b.centroid[0] + c * b.centroid[1]])
        translation = a.centroid - rotated
        return np.array([translation[0], translation[1], float(wrap_angle(yaw))])

    def _refine(self, previous: _Contour, points, start):
        s = self.settings
        pose = np.asarray(start, float).copy()
        cost = math.inf
        for _ in range(s.max_iterations):
            moved = transform(pose, points)
            distance, index = previous.tree.query(moved, distance_upper_bound=s.max_correspondence)
            keep = np.isfinite(distance)
            if np.count_nonzero(keep) < s.min_points:
                return pose, math.inf
            p, q, n = moved[keep], previous.surface[index[keep]], previous.normals[index[keep]]
            residual = np.sum(n * (p - q), axis=1)
            magnitude = np.abs(residual)
            weight = np.where(magnitude <= s.huber, 1.0, s.huber / np.maximum(magnitude, 1e-12))
            jacobian = np.column_stack((n, n[:, 1] * p[:, 0] - n[:, 0] * p[:, 1]))
            hessian = (jacobian * weight[:, None]).T @ jacobian
            step = degeneracy_aware_step(hessian, (jacobian * weight[:, None]).T @ residual)
            cost = float(np.sum(weight * residual**2) / np.sum(weight))
            pose = compose(step, pose)
            if max(abs(step[0]), abs(step[1]), abs(step[2])) < s.tolerance:
                break
        moved = transform(pose, points)
        distance, _ = previous.tree.query(moved, distance_upper_bound=s.max_correspondence)
        keep = np.isfinite(distance)
        if np.count_nonzero(keep) < s.min_points:
            return pose, math.inf
        cost = float(np.mean(np.minimum(distance[keep], 3 * s.huber) ** 2))
        return pose, cost

    def _estimate(self, points, offsets, dt):
        s = self.settings
        prior = self.prior(dt) if dt else np.zeros(3)
        raw = points
        if s.deskew and dt:
            points = deskew_points(points, offsets, prior, dt)
        contour = _Contour(points, s.max_edge, s.density) if len(points) >= s.min_points else None
        previous, self._contour = self._contour, contour
        if dt is None:
            return np.zeros(3)
        if previous is None or contour is None:
            self.last_status = "too few returns: constant-velocity prior"
            return prior
        guess = self._moment_guess(previous, contour, prior)
        self.last_moments = guess
        starts = [("prior", prior)] + ([("moments", guess)] if guess is not None else [])
        best_name, best_pose, best_cost = None, prior, math.inf
        for name, start in starts:
            pose, cost = self._refine(previous, contour.vertices, start)
            # the moment start must be clearly better: along a corridor's axis both fit
            # equally well and the prior is the better guess
            margin = 1.0 if best_name is None else MOMENT_MARGIN
            if cost < margin * best_cost:
                best_name, best_pose, best_cost = name, pose, cost
        if best_name is None:
            self.last_status = "no overlap with the previous contour: constant-velocity prior"
            return prior
        self.last_status = f"refined from the {best_name} start, cost {best_cost:.3g} m^2"
        if s.deskew and offsets is not None:
            # the reference of the next pair, de-skewed with this pair's estimated motion
            self._contour = _Contour(deskew_points(raw, offsets, best_pose, dt), s.max_edge,
                                     s.density)
        return best_pose
