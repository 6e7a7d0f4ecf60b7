"""Where the car is relative to the path: the shared front end of every controller.

:class:`PathTracker` owns a monotone Frenet projector (thesis sec. 6.1,
window [i-5, i+500]) for one reference point of the car (centre of gravity,
front axle or rear axle) and answers the questions controllers ask: signed
cross-track error (positive = car left of the path), heading error
(positive = car points left of the tangent), reference curvature and speed,
and points ahead along the path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from forceinv.control.base import Observation
from forceinv.params import VehicleParams
from forceinv.paths import FrenetProjector, Path, PathPoint

REFERENCE_POINTS = ("cg", "front", "rear")


@dataclass(frozen=True)
class TrackingState:
    s: float
    index: int
    progress: float
    cross_track_error: float
    heading_error: float
    curvature: float
    heading: float
    v_ref: float
    x: float
    y: float
    accel_ref: float = 0.0
    """Along-path acceleration of the reference speed profile, d(v_ref^2 / 2)/ds [m/s^2]:
    the speed loops' feedforward (it is what gets a car off a standing start, where v_ref = 0)."""


def reference_point(
    observation: Observation, params: VehicleParams, which: str
) -> tuple[float, float]:
    """World position of the CG, the front axle or the rear axle."""
    if which == "cg":
        offset = 0.0
    elif which == "front":
        offset = params.cg_to_front
    elif which == "rear":
        offset = -params.cg_to_rear
    else:
        raise ValueError(
            f"unknown reference point {which!r}; choose one of {', '.join(REFERENCE_POINTS)}"
        )
    return (observation.x + offset * math.cos(observation.yaw),
            observation.y + offset * math.sin(observation.yaw))


def wrap_angle(angle: float) -> float:
    """Wrap to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def lateral_offset(point: PathPoint, x: float, y: float) -> float:
    """Signed distance of (x, y) from the tangent line at ``point`` (positive = left), eq. (89)
    in ISO signs."""
    return -math.sin(point.heading) * (x - point.x) + math.cos(point.heading) * (y - point.y)


def to_vehicle_frame(
    x: float, y: float, origin_x: float, origin_y: float, yaw: float
) -> tuple[float, float]:
    """World point -> coordinates in a frame at ``origin`` rotated by ``yaw`` (x fwd, y left)."""
    dx, dy = x - origin_x, y - origin_y
    c, s = math.cos(yaw), math.sin(yaw)
    return c * dx + s * dy, -s * dx + c * dy


class PathTracker:
    """Monotone projection of one reference point of the car onto ``path``."""

    def __init__(self, path: Path, params: VehicleParams, point: str = "cg"):
        if point not in REFERENCE_POINTS:
            raise ValueError(
                f"unknown reference point {point!r}; choose one of {', '.join(REFERENCE_POINTS)}"
            )
        self.path = path
        self.params = params
        self.point = point
        self._projector = FrenetProjector(path)
        self._started = False
        self.state: TrackingState | None = None

    def update(self, observation: Observation) -> TrackingState:
        x, y = reference_point(observation, self.params, self.point)
        if self._started:
            projection = self._projector.project(x, y, observation.yaw)
        else:
            projection = self._projector.reset_from_start(x, y, observation.yaw)
            self._started = True
        self.state = TrackingState(
            s=projection.s,
            index=projection.index,
            progress=projection.progress,
            cross_track_error=projection.cross_track_error,
            heading_error=float(projection.heading_error),
            curvature=projection.curvature,
            heading=projection.heading,
            v_ref=projection.v_ref,
            x=x,
            y=y,
            accel_ref=self.reference_accel(projection.s),
        )
        return self.state

    def reference_accel(self, s: float) -> float:
        """d(v_ref^2 / 2)/ds at arc length s (one-sample forward difference)."""
        h = self.path.spacing
        here, ahead = self.path.at(s).v_ref, self.path.at(s + h).v_ref
        if not self.path.closed and s + h > self.path.length:
            return 0.0
        return float((ahead * ahead - here * here) / (2.0 * h))

    def ahead(self, distance: float) -> PathPoint:
        """The path point ``distance`` metres of arc length ahead of the current foot point."""
        if self.state is None:
            raise RuntimeError("PathTracker.update must be called before ahead()")
        return self.path.at(self.state.s + distance)
