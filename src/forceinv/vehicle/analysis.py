"""The thesis' analyses of the vehicle models, in one import.

* linearisation and controllability (sec. 2.2, eq. 3-5):
  :func:`kinematic_linearization`, :func:`finite_difference_linearization`,
  :func:`controllability` (:mod:`forceinv.vehicle.linearization`);
* body slip and course rate (sec. 3.4, eq. 53-56): :func:`body_slip`,
  :func:`body_slip_rate`, :func:`body_slip_rate_from_accel`, :func:`course_rate`,
  :func:`body_accelerations` (:mod:`forceinv.vehicle.slip_relations`).

Both modules state which signs the ISO 8855 axes change against the thesis.
``forceinv analyze`` prints them for a preset and an operating point.
"""

from __future__ import annotations

from forceinv.vehicle.linearization import (
    FD_STEP,
    LINEARIZED_MODELS,
    RANK_RTOL,
    ControllabilityReport,
    controllability,
    finite_difference_linearization,
    kinematic_linearization,
)
from forceinv.vehicle.slip_relations import (
    MIN_SLIP_SPEED,
    body_accelerations,
    body_slip,
    body_slip_rate,
    body_slip_rate_from_accel,
    course_rate,
)

__all__ = ["FD_STEP", "LINEARIZED_MODELS", "MIN_SLIP_SPEED", "RANK_RTOL",
           "ControllabilityReport", "body_accelerations", "body_slip", "body_slip_rate",
           "body_slip_rate_from_accel", "controllability", "course_rate",
           "finite_difference_linearization", "kinematic_linearization"]
