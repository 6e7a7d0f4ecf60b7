"""Lookahead controllers: pure pursuit (sec. 4.4, eq. 67), arc replanning (sec. 4.5, eqs. 68-69).

Both fit a circular arc from the rear axle, tangent to the car's heading, to
a point ahead on the reference, and steer the kinematic bicycle onto that
arc: ``steer = atan(L kappa)``.  With the point at ``(x, y)`` in the vehicle
frame (x forward, y LEFT: ISO axes, so a point to the left gives a positive,
left, steer) the arc through it has curvature ``2 y / (x^2 + y^2)``.

- ``pure_pursuit`` picks the path point at *Euclidean* distance ``L_d`` from
  the rear axle (the first one ahead of the rear axle's projection), so
  ``x^2 + y^2 = L_d^2`` and eq. (67) ``kappa = 2 y / L_d^2`` holds;
- ``arc_replanning`` picks the point ``L_d`` of *arc length* ahead of the
  projection and uses its true distance, eq. (68).

The lookahead distance has the form of eq. (87): ``L_d = max(L_d_min, |v_x|
T)``.  The thesis gives T = 1.0 s and L_d_min = 0.5 m for its lookahead
*correction* (sec. 6.2), not for pure pursuit; here the defaults are
``T = 0.5 s`` and ``L_d_min`` = one wheelbase (2.5 m sedan, 0.33 m F1TENTH),
so the minimum scales with the car; the shorter time constant cuts corners
less on the transient references (figure-8, slalom, ellipse).  Past the end
of an open path (the slalom) the reference is continued along its last
tangent, so a lookahead point always exists.

On a circle both laws are exact for the kinematic bicycle: the rear axle
settles on the path (the arc through the lookahead point of a concentric
circle of radius r has curvature 1/r only for r = R).  The centre of
gravity, ``b`` ahead of the rear axle, then runs ``sqrt(R^2 + b^2) - R``
outside the path.  Corner cutting appears where the curvature changes
(ellipse, figure-8, slalom), and there is no CTE integral, so a slip-induced
offset (understeer) is not removed.
"""

from __future__ import annotations

import math

import numpy as np

from forceinv.control.base import check_number, register
from forceinv.control.geometric import GeometricController, curvature_to_steer
from forceinv.control.tracking import to_vehicle_frame
from forceinv.paths import Path

MIN_CHORD = 1e-6  # m: a lookahead point closer than this to the rear axle gives zero curvature


def points_ahead(path: Path, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y) of the path at arc lengths ``s``; an open path is continued along its end
    tangents."""
    s = np.asarray(s, dtype=np.float64)
    polyline = path.polyline
    if path.closed:
        wrapped = np.mod(s, path.length)
        return np.interp(wrapped, polyline.s, polyline.x), np.interp(
            wrapped, polyline.s, polyline.y
        )
    clipped = np.clip(s, 0.0, path.length)
    x = np.interp(clipped, polyline.s, polyline.x)
    y = np.interp(clipped, polyline.s, polyline.y)
    beyond = s - clipped  # > 0 past the end, < 0 before the start
    if np.any(beyond != 0.0):
        heading = np.interp(clipped, polyline.s, polyline.heading)
        x = x + beyond * np.cos(heading)
        y = y + beyond * np.sin(heading)
    return x, y


class _LookaheadController(GeometricController):
    point = "rear"

    def __init__(self, lookahead_time: float = 0.5, lookahead_min: float | None = None,
                 speed_kp: float = 1.0, speed_ki: float = 0.2):
        super().__init__(speed_kp, speed_ki)
        self.lookahead_time = check_number("lookahead_time", lookahead_time)
        self.lookahead_min = (
            None
            if lookahead_min is None
            else check_number("lookahead_min", lookahead_min, strict=True)
        )

    def lookahead_distance(self, speed: float) -> float:
        """Eq. (87): L_d = max(L_d_min, |v_x| T)."""
        minimum = self.params.wheelbase if self.lookahead_min is None else self.lookahead_min
        return max(minimum, abs(speed) * self.lookahead_time)

    def arc_steer(self, observation, state, target_x: float, target_y: float, chord_squared: float):
        local_x, local_y = to_vehicle_frame(target_x, target_y, state.x, state.y, observation.yaw)
        kappa = 2.0 * local_y / chord_squared if chord_squared > MIN_CHORD ** 2 else 0.0
        steer = curvature_to_steer(kappa, self.params.wheelbase)
        return steer, {"lookahead_x": local_x, "lookahead_y": local_y, "kappa_arc": kappa,
                       "kappa_ref": state.curvature, "steer_unclipped": steer}


@register("pure_pursuit")
class PurePursuit(_LookaheadController):
    """Pure pursuit, eq. (67): kappa = 2 y_la / L_d^2, steer = atan(L kappa), from the rear axle.

    The lookahead point is the first path point ahead of the rear axle's
    projection at Euclidean distance ``L_d = max(L_d_min, |v_x| T)`` (eq. 87;
    defaults T = 0.5 s, L_d_min = wheelbase) from the rear axle.  When the car
    is farther than ``L_d`` from the path (no such point), the point ``L_d``
    of arc length ahead is used with its true distance (eq. 68) and
    ``info["lookahead_fallback"]`` is True.
    """

    def steer_command(self, observation, state):
        distance = self.lookahead_distance(observation.v_x)
        offset = abs(state.cross_track_error)
        span = 2.0 * distance + offset
        if self.path.closed:
            span = min(span, self.path.length)
        step = min(self.path.spacing, distance / 20.0)
        count = max(int(math.ceil(span / step)), 2) + 1
        s = state.s + np.linspace(0.0, span, count)
        xs, ys = points_ahead(self.path, s)
        chord = np.hypot(xs - state.x, ys - state.y)
        reached = np.flatnonzero(chord >= distance)
        fallback = reached.size == 0 or reached[0] == 0
        if fallback:
            (target_x,), (target_y,) = points_ahead(self.path, np.array([state.s + distance]))
            chord_squared = (target_x - state.x) ** 2 + (target_y - state.y) ** 2
        else:
            i = int(reached[0])
            fraction = (distance - chord[i - 1]) / (
                chord[i] - chord[i - 1]
            )  # chord[i] >= L_d > chord[i-1]
            target_x = xs[i - 1] + fraction * (xs[i] - xs[i - 1])
            target_y = ys[i - 1] + fraction * (ys[i] - ys[i - 1])
            chord_squared = distance ** 2
        steer, info = self.arc_steer(
            observation, state, float(target_x), float(target_y), float(chord_squared)
        )
        info.update(lookahead_distance=distance, lookahead_fallback=bool(fallback))
        return steer, info


@register("arc_replanning")
class ArcReplanning(_LookaheadController):
    """Geometric replanning with circular arcs, eqs. (68)-(69): kappa = 2 y / (x^2 + y^2).

    The steer is ``atan(L kappa)``, as in pure pursuit.

    ``(x, y)`` is, in the rear-axle vehicle frame, the path point ``L_d =
    max(L_d_min, |v_x| T)`` metres of arc length ahead of the rear axle's
    projection (defaults T = 0.5 s, L_d_min = wheelbase, as pure pursuit).
    Unlike pure pursuit the chord is whatever the geometry gives, so the
    point is found without a search; near the path, where the chord and the
    arc length agree, the two laws give the same steer.
    """

    def steer_command(self, observation, state):
        distance = self.lookahead_distance(observation.v_x)
        (target_x,), (target_y,) = points_ahead(self.path, np.array([state.s + distance]))
        chord_squared = (target_x - state.x) ** 2 + (target_y - state.y) ** 2
        steer, info = self.arc_steer(
            observation, state, float(target_x), float(target_y), float(chord_squared)
        )
        info.update(lookahead_distance=distance)
        return steer, info
