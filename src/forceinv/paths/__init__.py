"""Reference paths for closed-loop tracking.

- :class:`Path`: immutable path sampled evenly in arc length (heading, curvature, speed);
- :mod:`~forceinv.paths.generators`: the four analytic benchmark references of thesis sec. 8.1;
- :mod:`~forceinv.paths.tracks`: TUMFTM and F1TENTH track files;
- :mod:`~forceinv.paths.circuits`: the bundled real circuits and a synthetic one;
- :class:`FrenetProjector`: the monotone nearest-point search of thesis sec. 6.1.

ISO 8855 throughout: x forward, y left, heading and curvature positive counter-clockwise.
"""

from forceinv.paths.circuits import (
    bundled_circuits,
    chicane_circuit,
    circuit_names,
    is_circuit,
    load_circuit,
)
from forceinv.paths.frenet import FrenetProjector, Projection, heading_error, nearest_index
from forceinv.paths.generators import circle, ellipse, figure8, make, names, slalom
from forceinv.paths.path import DEFAULT_SPACING, DEFAULT_SPEED, Path, PathPoint
from forceinv.paths.tracks import (
    TrackFormatError,
    load_f1tenth_raceline,
    load_path,
    load_tumftm,
    load_tumftm_raceline,
)

__all__ = [
    "DEFAULT_SPACING",
    "DEFAULT_SPEED",
    "FrenetProjector",
    "Path",
    "PathPoint",
    "Projection",
    "TrackFormatError",
    "bundled_circuits",
    "chicane_circuit",
    "circuit_names",
    "is_circuit",
    "load_circuit",
    "circle",
    "ellipse",
    "figure8",
    "heading_error",
    "load_f1tenth_raceline",
    "load_path",
    "load_tumftm",
    "load_tumftm_raceline",
    "make",
    "names",
    "nearest_index",
    "slalom",
]
