"""Projection of the vehicle onto the reference: monotone nearest-point search (thesis sec. 6.1).

Every controller starts by projecting the vehicle position onto the path.
Searching only the window ``[i - 5, i + 500]`` (samples) around the previous
match ``i`` keeps the match from retreating or jumping to another part of
the path that passes close by (the figure-8 crossing, neighbouring
straights), while still allowing a small backward correction. The window
wraps for closed paths and is clamped for open ones.

Improvement over a plain arg-min inside the window: the match is the
nearest *local* minimum of the distance reached by walking from ``i``
(forward up to 500, backward up to 5 segments). The thesis' arg-min jumps
to the other figure-8 loop once 500 samples span a loop (spacing >= 0.13 m
for 10 m circles); the walk does not, at any spacing, and usually stops
after a few segments.

The match is the nearest point on the polyline segment between samples (not
just the nearest sample), so cross-track error, arc length, heading,
curvature and speed are interpolated along the segment.

Signs (ISO 8855): ``cross_track_error`` is positive when the point lies LEFT
of the path tangent (thesis eq. (89) uses the opposite sign); ``heading_error``
is positive when the vehicle points left of the tangent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from forceinv.paths.path import Path


@dataclass(frozen=True)
class Projection:
    """The vehicle's position relative to the path.

    ``index``: sample starting the matched segment; ``s``: arc length of the
    foot point in ``[0, length)`` (closed) or ``[0, length]`` (open);
    ``progress``: arc length travelled along the path since ``reset``,
    counting completed laps (grows with forward motion, may dip by at most the
    back window when the vehicle really moves backwards); ``heading_error``:
    None when no vehicle heading was given. All SI units and radians.
    """

    index: int
    s: float
    progress: float
    cross_track_error: float
    heading_error: float | None
    curvature: float
    heading: float
    v_ref: float


def heading_error(vehicle_heading, path_heading):
    """``vehicle_heading - path_heading`` wrapped to ``[-pi, pi)``; positive = car points left."""
    wrapped = (
        np.mod(np.asarray(vehicle_heading, dtype=np.float64) - path_heading + math.pi, 2 * math.pi)
        - math.pi
    )
    return float(wrapped) if wrapped.ndim == 0 else wrapped


@njit(cache=True)
def _segment_distance(knot_x, knot_y, segment, px, py):
    """Squared distance from (px, py) to segment ``segment`` (knots j -> j+1), the
    fraction along it of the foot point, and the signed perpendicular offset
    (positive left of the segment)."""
    ax, ay = knot_x[segment], knot_y[segment]
    dx, dy = knot_x[segment + 1] - ax, knot_y[segment + 1] - ay
    squared_length = dx * dx + dy * dy
    if squared_length == 0.0:
        return (px - ax) ** 2 + (py - ay) ** 2, 0.0, 0.0
    fraction = min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / squared_length))
    ex, ey = ax + fraction * dx - px, ay + fraction * dy - py
    offset = (dx * (py - ay) - dy * (px - ax)) / np.sqrt(squared_length)
    return ex * ex + ey * ey, fraction, offset


@njit(cache=True)
def _nearest_segment(knot_x, knot_y, px, py, segment_count):
    """Global search: the segment nearest (px, py); ties go to the lowest index.
    Returns ``(segment, fraction, signed offset)``."""
    best_distance, best_segment, best_fraction, best_offset = np.inf, 0, 0.0, 0.0
    for segment in range(segment_count):
        distance, fraction, offset = _segment_distance(knot_x, knot_y, segment, px, py)
        if distance < best_distance:
            best_distance, best_segment, best_fraction, best_offset = (
                distance,
                segment,
                fraction,
                offset,
            )
    return best_segment, best_fraction, best_offset


@njit(cache=True)
def _walk_to_local_minimum(
    knot_x, knot_y, px, py, start, direction, max_steps, segment_count, closed
):
    """Walk from segment ``start`` in ``direction`` (+1 / -1) while the distance to
    (px, py) does not grow, for at most ``max_steps`` segments (wrapping when closed).
    Returns ``(steps taken, fraction, signed offset, squared distance)``."""
    best_distance, best_fraction, best_offset = _segment_distance(knot_x, knot_y, start, px, py)
    best_step = 0
    for step in range(1, max_steps + 1):
        segment = start + direction * step
        if closed:
            segment %= segment_count
        distance, fraction, offset = _segment_distance(knot_x, knot_y, segment, px, py)
        if distance > best_distance:
            break
        best_distance, best_fraction, best_offset, best_step = distance, fraction, offset, step
    return best_step, best_fraction, best_offset, best_distance


def nearest_index(path: Path, x, y) -> np.ndarray | int:
    """Index of the path sample nearest each query point (global, stateless; ties -> lowest)."""
    qx = np.asarray(x, dtype=np.float64)
    qy = np.asarray(y, dtype=np.float64)
    if qx.shape != qy.shape:
        raise ValueError(f"x and y must have the same shape, got {qx.shape} and {qy.shape}")
    flat_x, flat_y = qx.reshape(-1), qy.reshape(-1)
    result = np.empty(flat_x.size, dtype=np.intp)
    chunk = max(1, 4_000_000 // len(path))
    for start in range(0, flat_x.size, chunk):
        stop = start + chunk
        squared = (flat_x[start:stop, None] - path.x[None, :]) ** 2 + (
            flat_y[start:stop, None] - path.y[None, :]
        ) ** 2
        result[start:stop] = np.argmin(squared, axis=1)
    return int(result[0]) if qx.ndim == 0 else result.reshape(qx.shape)


START_RADIUS = 5.0
"""Distance [m] from the path start within which :meth:`FrenetProjector.reset_from_start`
searches locally."""


@njit(cache=True)
def _windowed_match(knot_x, knot_y, px, py, previous, ahead, back, segment_count, closed):
    """Both local walks of :meth:`FrenetProjector.project` in one compiled call.

    Returns ``(segment, laps crossed, fraction, signed offset)``.
    """
    forward = _walk_to_local_minimum(
        knot_x, knot_y, px, py, previous, 1, ahead, segment_count, closed
    )
    backward = _walk_to_local_minimum(
        knot_x, knot_y, px, py, previous, -1, back, segment_count, closed
    )
    if forward[3] <= backward[3]:
        moved, fraction, offset = forward[0], forward[1], forward[2]
    else:
        moved, fraction, offset = -backward[0], backward[1], backward[2]
    unwrapped = previous + moved
    laps = 0
    if closed:  # crossed the closing segment, forward or back
        laps = unwrapped // segment_count
        unwrapped = unwrapped % segment_count
    return unwrapped, laps, fraction, offset


class FrenetProjector:
    """Stateful monotone nearest-point search of sec. 6.1 on one path.

    ``reset(x, y)`` searches the whole path once; each ``project(x, y)`` then
    looks only at segments ``[i - window_back, i + window_ahead]`` around the
    previous match ``i`` (in samples: 500 ahead is 50 m at the default 0.1 m
    spacing), so the match can never jump more than one window. On a closed
    path the window is capped at one lap and ``window_back`` at a quarter lap.
    """

    def __init__(self, path: Path, window_back: int = 5, window_ahead: int = 500):
        if not isinstance(path, Path):
            raise TypeError(f"path must be a forceinv.paths.Path, got {type(path).__name__}")
        if int(window_back) != window_back or window_back < 0:
            raise ValueError(f"window_back must be a non-negative integer, got {window_back!r}")
        if int(window_ahead) != window_ahead or window_ahead < 1:
            raise ValueError(f"window_ahead must be a positive integer, got {window_ahead!r}")
        self.path = path
        (
            self._knot_s,
            self._knot_x,
            self._knot_y,
            self._knot_heading,
            self._knot_curvature,
            self._knot_v,
        ) = path.polyline
        self._segment_count = len(self._knot_s) - 1
        if path.closed:  # a window longer than the lap would scan segments twice
            window_back = min(int(window_back), self._segment_count // 4)
            window_ahead = min(int(window_ahead), self._segment_count - 1 - window_back)
        self.window_back = int(window_back)
        self.window_ahead = int(window_ahead)
        self._index: int | None = None  # last matched segment
        self._laps = 0  # completed laps of a closed path
        self._start_s = 0.0

    @property
    def index(self) -> int | None:
        """Segment matched by the last call (None before ``reset``)."""
        return self._index

    def reset(self, x: float, y: float, vehicle_heading: float | None = None,
              near_s: float | None = None) -> Projection:
        """Search the whole path for the nearest point; progress restarts at 0 there.

        With ``near_s`` the search starts from that arc length and keeps to the
        local minimum around it instead: the way to start unambiguously where
        two parts of a path touch (the figure-8 junction).
        """
        if near_s is not None:
            px, py = self._checked(x, y)
            knots = self._knot_s
            start = int(np.searchsorted(knots, float(near_s) % self.path.length
                                        if self.path.closed else float(near_s), side="right")) - 1
            start = min(max(start, 0), self._segment_count - 1)
            # walk both ways far enough to cover START_RADIUS around the hint
            reach = int(math.ceil(2.0 * START_RADIUS / max(self.path.spacing, 1e-9))) + 1
            ahead, back = reach, reach
            if self.path.closed:
                ahead = back = min(reach, self._segment_count // 2)
            else:
                ahead = min(ahead, self._segment_count - 1 - start)
                back = min(back, start)
            segment, _, fraction, offset = _windowed_match(
                self._knot_x,
                self._knot_y,
                px,
                py,
                start,
                ahead,
                back,
                self._segment_count,
                self.path.closed,
            )
            segment, fraction, offset = int(segment), float(fraction), float(offset)
            self._laps = 0
            self._index = segment
            self._start_s = self._along(self._knot_s, segment, fraction)
            self._last_fraction_offset = (fraction, offset)
            return self._projection(segment, fraction, offset, vehicle_heading)
        px, py = self._checked(x, y)
        segment, fraction, offset = _nearest_segment(
            self._knot_x, self._knot_y, px, py, self._segment_count
        )
        segment, fraction = int(segment), float(fraction)
        self._laps = 0
        self._index = segment
        self._start_s = self._along(self._knot_s, segment, fraction)
        return self._projection(segment, fraction, float(offset), vehicle_heading)

    def reset_from_start(self, x: float, y: float, vehicle_heading: float | None = None,
                         radius: float = START_RADIUS) -> Projection:
        """Reset searching from s = 0 when (x, y) is within ``radius`` of the path start.

        Runs start cars on the path start; searching from there matches the
        right branch where a path touches itself at its start (figure-8).
        Elsewhere this is the plain global :meth:`reset`.
        """
        near = math.hypot(x - float(self.path.x[0]), y - float(self.path.y[0])) < radius
        return self.reset(x, y, vehicle_heading, near_s=0.0 if near else None)

    def project(self, x: float, y: float, vehicle_heading: float | None = None) -> Projection:
        """Project (x, y) searching only the window around the previous match (resets on first use).

        Within the window the match is the nearest *local* minimum of the
        distance, found by walking forward and backward from the previous
        match: a closer part of the path further along the window (the other
        figure-8 loop when samples are coarse) cannot capture it.
        """
        if self._index is None:
            return self.reset(x, y, vehicle_heading)
        px, py = self._checked(x, y)
        previous = self._index
        ahead, back = self.window_ahead, self.window_back
        if not self.path.closed:
            ahead = min(ahead, self._segment_count - 1 - previous)
            back = min(back, previous)
        index, laps, fraction, offset = _windowed_match(
            self._knot_x,
            self._knot_y,
            px,
            py,
            previous,
            ahead,
            back,
            self._segment_count,
            self.path.closed,
        )
        self._laps += laps
        self._index = index
        self._last_fraction_offset = (fraction, offset)
        return self._projection(index, fraction, offset, vehicle_heading)

    # ------------------------------------------------------------------ internals
    @staticmethod
    def _checked(x, y) -> tuple[float, float]:
        px, py = float(x), float(y)
        if not (math.isfinite(px) and math.isfinite(py)):
            raise ValueError(f"position must be finite, got ({x}, {y})")
        return px, py

    @staticmethod
    def _along(table: np.ndarray, segment: int, fraction: float) -> float:
        """Linear interpolation of a knot table along ``segment``."""
        start = float(table[segment])
        return start + fraction * (float(table[segment + 1]) - start)

    def _projection(self, segment, fraction, offset, vehicle_heading) -> Projection:
        segment, fraction, offset = int(segment), float(fraction), float(offset)
        s_along = self._along(self._knot_s, segment, fraction)
        path_heading = self._along(self._knot_heading, segment, fraction)
        if vehicle_heading is None:
            error = None
        else:
            error = (float(vehicle_heading) - path_heading + math.pi) % (2 * math.pi) - math.pi
        length = self.path.length
        return Projection(
            index=segment,
            s=s_along % length if self.path.closed else s_along,
            progress=s_along + self._laps * length - self._start_s,
            cross_track_error=offset,
            heading_error=error,
            curvature=self._along(self._knot_curvature, segment, fraction),
            heading=path_heading,
            v_ref=self._along(self._knot_v, segment, fraction),
        )
