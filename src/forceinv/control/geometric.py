"""What every geometric controller shares (thesis sec. 4): the trackers and the speed loop.

:class:`GeometricController` is the base of Stanley, pure pursuit, arc
replanning, the blends and the kinematic inverse: a
:class:`~forceinv.control.tracking.PathTracker` at the controller's reference
point, a second one at the centre of gravity for the speed reference, and the
PI speed loop ("velocity is set by a PI controller", sec. 4) with the speed
profile's along-path acceleration and the aero drag as feedforward.
"""

from __future__ import annotations

import math
from abc import abstractmethod

from forceinv.control.base import Command, Controller, Observation, SpeedPI, check_number
from forceinv.control.tracking import REFERENCE_POINTS, PathTracker, TrackingState


def curvature_to_steer(curvature: float, wheelbase: float) -> float:
    """Road-wheel steer of a kinematic bicycle driving ``curvature`` at its rear axle:
    atan(L kappa) (eq. 77)."""
    return math.atan(wheelbase * curvature)


class GeometricController(Controller):
    """Shared skeleton: tracking at ``point``, a CG tracker for the speed reference, a speed PI.

    Subclasses set ``point`` (``"cg"``, ``"front"`` or ``"rear"``) and
    implement :meth:`steer_command`; :meth:`_step` projects the car, asks for
    the steer, adds the drive force ``m * SpeedPI.accel(v_x, v_ref, a_ref) + drag``
    (speed reference ``v_ref`` at the CG projection, thesis sec. 4: "velocity
    is set by a PI controller") and returns the raw command (the base class's ``step`` clips it).
    """

    point = "cg"

    def __init__(self, speed_kp: float = 1.0, speed_ki: float = 0.2):
        self.speed_kp = check_number("speed_kp", speed_kp)
        self.speed_ki = check_number("speed_ki", speed_ki)
        self.speed_loop = SpeedPI(self.speed_kp, self.speed_ki)

    def reset(self, path, params) -> None:
        super().reset(path, params)
        if self.point not in REFERENCE_POINTS:
            raise ValueError(
                f"unknown reference point {self.point!r}; "
                f"choose one of {', '.join(REFERENCE_POINTS)}"
            )
        self.tracker = PathTracker(path, params, self.point)
        self.speed_tracker = self.tracker if self.point == "cg" else PathTracker(path, params, "cg")
        self.speed_loop.reset()
        self.reset_state()

    def reset_state(self) -> None:
        """Hook for subclasses with internal state (integrators)."""

    def _step(self, observation: Observation):
        state = self.tracker.update(observation)
        speed_state = (
            state if self.speed_tracker is self.tracker else self.speed_tracker.update(observation)
        )
        steer, info = self.steer_command(observation, state)
        drive_force, speed_info = self.drive_force(
            observation, speed_state.v_ref, speed_state.accel_ref
        )
        info.update(speed_info)
        info.setdefault("cte", state.cross_track_error)
        info.setdefault("heading_error", state.heading_error)
        info["cte_cg"] = speed_state.cross_track_error
        info["reference_point"] = self.point
        return Command(steer, drive_force), info

    @abstractmethod
    def steer_command(self, observation: Observation, state: TrackingState) -> tuple[float, dict]:
        """Road-wheel steer [rad] and diagnostics for the tracked state at ``point``."""

    def drive_force(self, observation: Observation, speed_ref: float,
                    accel_ref: float = 0.0) -> tuple[float, dict]:
        """PI speed loop on v_x with the profile's acceleration and aero drag as feedforward [N]."""
        return self.speed_loop.drive_force(observation, speed_ref, self.params, accel_ref)


