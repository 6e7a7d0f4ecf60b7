"""Temporal Cluster odometry (thesis App. C.2.3, C.2.4 algorithm 6).

The thesis' ``cluster_chain_temporal`` has three parts, each a class here:

- :class:`ClusterKalmanFilter`, a constant-velocity Kalman filter on a
  cluster centroid in the odometry (world) frame;
- :class:`ClusterTracker`, which assigns the clusters of a new scan to the
  tracks by the Hungarian algorithm (``scipy.optimize.linear_sum_assignment``)
  on centroid distance, keeps persistent ids and runs one filter per track;
- :class:`SlidingWindowOdometry`, which takes the raw per-frame SE(2) deltas,
  applies the filters' velocity correction and returns the median of the last
  five corrected deltas.

Clusters are radius connected components (single linkage, r = 0.12 m), which
the thesis prefers to DBSCAN here because their identities are stable from
frame to frame.  The raw delta is the polynomial-curve SE(2) least squares of
:mod:`forceinv.odometry.polynomial` on those clusters.

Reading of the velocity correction ("under zero ego-motion the environment
should be stationary, so any estimated cluster velocity indicates estimator
drift").  A static object placed in the world by a drifting pose estimate
appears to move with the drift, so the median filtered velocity of the
mature tracks, times the time step and a gain below one, is taken off the
delta's translation.  Only compact clusters (extent up to
``max_track_extent``: posts, furniture, cones) are tracked for it: the
centroid of a wall slides along the wall as its visible part changes, which
would read as drift.  The median window is taken component-wise over the
deltas (which are in each previous sensor frame), so it rejects a single bad
frame but lags a change of speed by about half the window.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from forceinv.odometry.clustering import filter_small, radius_components
from forceinv.odometry.polynomial import (
    CurveOdometry,
    _check_curve_settings,
    align_curves,
    check_settings,
    transform,
)
from forceinv.odometry.se2 import compose

__all__ = ["ClusterKalmanFilter", "ClusterTracker", "SlidingWindowOdometry", "TemporalCluster",
           "TemporalClusterSettings"]


class ClusterKalmanFilter:
    """Constant-velocity Kalman filter on a cluster centroid, state ``(x, y, v_x, v_y)``.

    Parameters
    ----------
    position : array_like
        (2,) first measured centroid [m].
    measurement_noise : float, default 0.05
        [m] Standard deviation of a centroid measurement.
    acceleration_noise : float, default 0.5
        [m/s^2] Standard deviation of the white acceleration driving the velocity.
    initial_speed : float, default 1.0
        [m/s] Standard deviation of the initial velocity.
    """

    def __init__(self, position, measurement_noise: float = 0.05,
                 acceleration_noise: float = 0.5, initial_speed: float = 1.0):
        self.state = np.array([position[0], position[1], 0.0, 0.0], float)
        self.covariance = np.diag([measurement_noise**2] * 2 + [initial_speed**2] * 2)
        self._r = measurement_noise**2
        self._q = acceleration_noise**2

    @property
    def position(self) -> np.ndarray:
        """(2,) filtered centroid [m]."""
        return self.state[:2].copy()

    @property
    def velocity(self) -> np.ndarray:
        """(2,) filtered centroid velocity [m/s]."""
        return self.state[2:].copy()

    def predict(self, dt: float) -> np.ndarray:
        """Propagate by ``dt`` [s]; returns the predicted centroid."""
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        g = np.array([[0.5 * dt * dt, 0.0], [0.0, 0.5 * dt * dt], [dt, 0.0], [0.0, dt]])
        self.state = f @ self.state
        self.covariance = f @ self.covariance @ f.T + self._q * g @ g.T
        return self.position

    def update(self, measurement) -> None:
        """Fuse one measured centroid (2,) [m]."""
        h = np.zeros((2, 4))
        h[0, 0] = h[1, 1] = 1.0
        innovation = np.asarray(measurement, float) - h @ self.state
        s = h @ self.covariance @ h.T + self._r * np.eye(2)
        gain = self.covariance @ h.T @ np.linalg.inv(s)
        self.state = self.state + gain @ innovation
        self.covariance = (np.eye(4) - gain @ h) @ self.covariance


@dataclass
class Track:
    """One tracked cluster: persistent ``id``, its filter, ``hits`` and consecutive ``misses``."""

    id: int
    filter: ClusterKalmanFilter
    hits: int = 1
    misses: int = 0


class ClusterTracker:
    """Multi-cluster tracker with Hungarian assignment (thesis App. C.2.3).

    Parameters
    ----------
    gate : float, default 0.5
        [m] Largest distance between a predicted track and an assigned centroid.
    max_misses : int, default 3
        A track unseen this many scans in a row is dropped.
    measurement_noise, acceleration_noise : float
        Passed to each :class:`ClusterKalmanFilter`.
    """

    def __init__(self, gate: float = 0.5, max_misses: int = 3, measurement_noise: float = 0.05,
                 acceleration_noise: float = 0.5):
        self.gate = gate
        self.max_misses = max_misses
        self._noise = (measurement_noise, acceleration_noise)
        self.tracks: list[Track] = []
        self._next_id = 0

    def step(self, centroids, dt: float) -> list[int]:
        """Predict every track by ``dt`` [s], assign the (m, 2) world centroids, update.

        Returns the track id given to each centroid (new tracks for unassigned ones).
        """
        centroids = np.asarray(centroids, float).reshape(-1, 2)
        predicted = np.array([track.filter.predict(dt) for track in self.tracks]).reshape(-1, 2)
        ids = [-1] * len(centroids)
        assigned_tracks = set()
        if len(self.tracks) and len(centroids):
            cost = np.hypot(*(predicted[:, None, :] - centroids[None, :, :]).transpose(2, 0, 1))
            rows, cols = linear_sum_assignment(cost)
            for row, col in zip(rows, cols, strict=True):
                if cost[row, col] <= self.gate:
                    track = self.tracks[row]
                    track.filter.update(centroids[col])
                    track.hits += 1
                    track.misses = 0
                    ids[col] = track.id
                    assigned_tracks.add(row)
        for row, track in enumerate(self.tracks):
            if row not in assigned_tracks:
                track.misses += 1
        self.tracks = [track for track in self.tracks if track.misses < self.max_misses]
        for col, centroid in enumerate(centroids):
            if ids[col] < 0:
                track = Track(self._next_id, ClusterKalmanFilter(centroid, *self._noise))
                self.tracks.append(track)
                ids[col] = track.id
                self._next_id += 1
        return ids

    def drift_velocity(self, min_hits: int = 3) -> np.ndarray | None:
        """(2,) median filtered velocity of the tracks seen at least ``min_hits`` times and not
        missed in the last scan [m/s]; None when there are none."""
        mature = [track.filter.velocity for track in self.tracks
                  if track.hits >= min_hits and track.misses == 0]
        if not mature:
            return None
        return np.median(np.array(mature), axis=0)


class SlidingWindowOdometry:
    """The median of the last ``window`` per-frame SE(2) deltas (thesis App. C.2.3).

    Parameters
    ----------
    window : int, default 5
        Deltas in the median (the thesis' tuned length; 3 to 7 are sensible).
    """

    def __init__(self, window: int = 5):
        self.window = window
        self._deltas: deque = deque(maxlen=window)

    def reset(self) -> None:
        """Forget the deltas."""
        self._deltas.clear()

    def push(self, delta) -> np.ndarray:
        """Add one (3,) delta; returns the component-wise median of the window."""
        self._deltas.append(np.asarray(delta, float))
        return np.median(np.array(self._deltas), axis=0)


@dataclass(frozen=True)
class TemporalClusterSettings:
    """Settings of :class:`TemporalCluster`.

    Parameters
    ----------
    radius : float, default 0.12
        [m] Single-linkage radius of the clusters (thesis App. C.2.3).
    min_cluster_points : int, default 10
        Smallest cluster or corner-free piece that is fitted.
    degree : int, default 2
        Polynomial degree of the curves.
    split_tolerance : float, default 0.05
        [m] A cluster is cut at corners until 95 % of its residuals are within this.
    max_match_distance : float, default 0.5
        [m] Curve match gate (centroid to partner curve, after the prior).
    max_match_angle : float, default 0.35
        [rad] Orientation guard of the curve match.
    spacing : float, default 0.05
        [m] Sample spacing along the curves in the SE(2) fit.
    max_iterations : int, default 40
        Most Gauss-Newton passes of the SE(2) fit.
    min_pairs : int, default 2
        Fewest matched curves to estimate; fewer: the prior is the raw delta.
    window : int, default 5
        Length of the sliding median (thesis: 5).
    max_track_extent : float, default 0.35
        [m] Only clusters at most this large are tracked for the drift correction.
    min_track_points : int, default 4
        Fewest points of a tracked cluster.
    track_gate : float, default 0.5
        [m] Hungarian assignment gate.
    min_hits : int, default 3
        Scans a track must have been seen before its velocity counts.
    correction_gain : float, default 0.2
        Fraction of the drift velocity taken off each delta (0: no correction).
    max_points : int, default 4000
        Scans with more returns are randomly subsampled.
    deskew : bool, default True
        Remove the motion during the revolution (scans with per-beam offsets only).
    """

    radius: float = 0.12
    min_cluster_points: int = 10
    degree: int = 2
    split_tolerance: float = 0.05
    max_match_distance: float = 0.5
    max_match_angle: float = 0.35
    spacing: float = 0.05
    max_iterations: int = 40
    min_pairs: int = 2
    window: int = 5
    max_track_extent: float = 0.35
    min_track_points: int = 4
    track_gate: float = 0.5
    min_hits: int = 3
    correction_gain: float = 0.2
    max_points: int = 4000
    deskew: bool = True

    def __post_init__(self) -> None:
        label = "temporal_cluster"
        _check_curve_settings(self, label)
        check_settings(self, label, (
            ("radius", 0.0, math.inf, False, True), ("window", 1, math.inf, True, False),
            ("max_track_extent", 0.0, math.inf, False, True),
            ("min_track_points", 1, math.inf, True, False),
            ("track_gate", 0.0, math.inf, False, True), ("min_hits", 1, math.inf, True, False),
            ("correction_gain", 0.0, 1.0, False, False)))


class TemporalCluster(CurveOdometry):
    """Temporal Cluster odometry (thesis App. C.2.3; reading in the module docstring).

    Parameters
    ----------
    **settings
        Fields of :class:`TemporalClusterSettings`.
    """

    Settings = TemporalClusterSettings
    name = "temporal_cluster"

    def reset(self) -> None:
        super().reset()
        s = self.settings
        self.tracker = ClusterTracker(s.track_gate)
        self.smoother = SlidingWindowOdometry(s.window)
        self._pose = np.zeros(3)
        self._compact: np.ndarray = np.zeros((0, 2))
        self.raw_delta = np.zeros(3)
        self.correction = np.zeros(2)

    def _labels(self, points):
        s = self.settings
        labels = radius_components(points, s.radius)
        compact = []
        for label in np.unique(labels):
            members = points[labels == label]
            extent = float(np.max(np.ptp(members, axis=0))) if len(members) > 1 else 0.0
            if len(members) >= s.min_track_points and extent <= s.max_track_extent:
                compact.append(members.mean(axis=0))
        self._compact = np.array(compact).reshape(-1, 2)
        return filter_small(labels, s.min_cluster_points)

    def _solve(self, previous, current, pairs, prior):
        s = self.settings
        return align_curves(previous, current, pairs, prior, s.max_iterations,
                            spacing=s.spacing, max_distance=max(s.max_match_distance, 0.1))

    def _estimate(self, points, offsets, dt):
        self._compact = np.zeros((0, 2))
        raw = np.asarray(super()._estimate(points, offsets, dt), float)
        if dt is None:
            self.tracker.step(self._compact, 0.0)
            return np.zeros(3)
        self.raw_delta = raw.copy()
        s = self.settings
        world = transform(compose(self._pose, raw), self._compact)
        self.tracker.step(world, dt)
        drift = self.tracker.drift_velocity(s.min_hits)
        corrected = raw.copy()
        self.correction = np.zeros(2)
        if drift is not None and s.correction_gain > 0:
            # the drift is in the world frame; the delta's translation is in the previous frame
            c, sn = math.cos(self._pose[2]), math.sin(self._pose[2])
            shift = s.correction_gain * drift * dt
            self.correction = np.array([c * shift[0] + sn * shift[1],
                                        -sn * shift[0] + c * shift[1]])
            corrected[:2] -= self.correction
        increment = self.smoother.push(corrected)
        self._pose = compose(self._pose, increment)
        return increment
