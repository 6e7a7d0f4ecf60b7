"""Feasibility front end: does the demanded motion fit the friction budget, and if not, what does?

Thesis sec. 6.6 / 8.4 treat planning as a feasibility layer in front of the
inverse controller. This package provides it for any :class:`~forceinv.paths.Path`:

- :func:`friction_report` (budget.py): per-sample lateral/longitudinal demand,
  friction utilisation and steering-limit flags, with a one-line ``describe()``;
- :func:`achievable_speed_profile`, :func:`minimum_lap_time` (speed_profile.py):
  forward-backward pass under the friction ellipse and the point-mass lap-time bound;
- :func:`reshape_path` (reshape.py): curvature-limited reshaping where the
  path is tighter than the kinematic minimum radius;
- :class:`FrontEnd` (frontend.py): all three in order, or a faithful pass-through.

ISO 8855 signs (lateral acceleration positive to the left), SI units.
"""

from forceinv.planning.budget import (
    DEFAULT_MARGIN,
    FrictionReport,
    curvature_limit,
    friction_report,
    longitudinal_demand,
    segment_lengths,
)
from forceinv.planning.frontend import MODES, FrontEnd, PreparedReference
from forceinv.planning.reshape import (
    DEFAULT_CURVATURE_MARGIN,
    ReshapeReport,
    project_near,
    reshape_path,
)
from forceinv.planning.speed_profile import (
    ENVELOPES,
    achievable_speed_profile,
    minimum_lap_time,
    segment_accelerations,
    traverse_time,
)

__all__ = [
    "DEFAULT_CURVATURE_MARGIN",
    "DEFAULT_MARGIN",
    "ENVELOPES",
    "FrictionReport",
    "FrontEnd",
    "MODES",
    "PreparedReference",
    "ReshapeReport",
    "achievable_speed_profile",
    "curvature_limit",
    "friction_report",
    "longitudinal_demand",
    "minimum_lap_time",
    "project_near",
    "reshape_path",
    "segment_accelerations",
    "segment_lengths",
    "traverse_time",
]
