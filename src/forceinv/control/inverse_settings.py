"""Settings of the inverse-controller family (thesis sec. 5.2 and 6).

Each group is a frozen, validated :class:`~forceinv.control.settings.Settings`
dataclass; the controllers in :mod:`forceinv.control.inverse_family` take
them as constructor arguments (``inverse=``, ``speed=``, ``feedback=``,
``lookahead=``, ``prediction=``), and flat keyword options (``max_iter=5``,
``kp_heading=0.9``) are converted into them by
:func:`~forceinv.control.settings.settings_from_options`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from forceinv import inverse
from forceinv.control.settings import Settings, choice, flag, number, positive_or_inf
from forceinv.control.tracking import REFERENCE_POINTS
from forceinv.errors import OptionError

__all__ = ["CurvatureFeedbackSettings", "FullStateSettings", "InverseSettings", "LookaheadSettings",
           "PredictionSettings", "SpeedLoopSettings"]


@dataclass(frozen=True)
class InverseSettings(Settings):
    """The inverse solve (:func:`forceinv.inverse.solve`) and what it is asked."""

    method: str = choice("lm_scaled", inverse.METHODS)
    """Update rule of the solve (Table 7; default the scaled Levenberg-Marquardt)."""
    max_iter: int = number(10, minimum=1, integer=True)
    """Iterations per solve."""
    tol: float = number(1e-3, strict=True)
    """Residual norm [m/s^2] at which a solve has converged."""
    yaw_weight: float = number(0.0)
    """Weight of the yaw-acceleration channel (0: free; the thesis' three-channel form 0.2)."""
    longitudinal_weight: float = number(1.0, strict=True)
    """Weight of the longitudinal-acceleration channel (the lateral one has weight 1)."""
    fallback_speed: float = number(inverse.MIN_SPEED)
    """Below this v_x [m/s] the controller falls back to Stanley (sec. 5.2, 8.1)."""
    slip_compensation: bool = flag(True)
    """Rotate the path's tangential and normal demand into the body frame by the body slip."""
    peak_guard: bool = flag(True)
    """A solve that cannot meet its demand never steers past the front axle's force peak
    (:func:`forceinv.inverse.peak_guard.limit_front_slip`); False: the raw compromise."""
    retry_start: str = choice("guess", ("guess", "zero"))
    """Where a failed solve restarts: ``"guess"`` (ours) retries an ``unreachable`` warm-started
    solve in the same step from the tire-law guess and keeps the better point; ``"zero"`` (the
    thesis, sec. 5.2 "Feasibility") starts the next step's solve from u = 0 after any
    infeasible solve, with no retry in the step."""

    @property
    def weights(self) -> tuple[float, float, float]:
        """Channel weights (longitudinal, lateral, yaw) of the solve."""
        return (float(self.longitudinal_weight), 1.0, float(self.yaw_weight))


@dataclass(frozen=True)
class SpeedLoopSettings(Settings):
    """The PI speed loop of the inverse controllers (the along-path acceleration demand)."""

    speed_gain: float = number(1.0, strict=True)
    """Proportional gain [1/s] on the speed error."""
    speed_integral_gain: float = number(0.2)
    """Integral gain [1/s^2] on the speed error (0: proportional only)."""


@dataclass(frozen=True)
class CurvatureFeedbackSettings(Settings):
    """The curvature-space PD correction of eq. (91)-(94) and its speed schedule."""

    kp_heading: float = number(0.8, minimum=-math.inf)
    """K_p,phi: curvature per heading error [1/(m rad)]."""
    kd_heading: float = number(0.10, minimum=-math.inf)
    """K_d,phi: curvature per heading-error rate [s/(m rad)]."""
    kp_lateral: float = number(0.6, minimum=-math.inf)
    """K_p,e: curvature per lateral error [1/m^2]."""
    kd_lateral: float = number(0.15, minimum=-math.inf)
    """K_d,e: curvature per lateral-error rate [s/m^2]."""
    v_mid: float = number(0.7, minimum=-math.inf)
    """Speed [m/s] at which the sigmoid gate of the correction is one half (eq. 93)."""
    k_sigma: float = number(0.25, strict=True)
    """Width [m/s] of the sigmoid gate."""
    alpha: float = number(0.85)
    """Low-pass coefficient of the correction per step, in [0, 1) (eq. 94)."""
    error_point: str = choice("cg", REFERENCE_POINTS)
    """Where the errors are measured (the thesis: ``"front"`` axle)."""
    heading_reference: str = choice("course", ("course", "yaw"))
    """Heading error against the direction of travel (yaw + beta) or the yaw (the thesis)."""
    preview_time: float | None = number(None, optional=True)
    """Curvature preview [s] of the feedforward (``None``: ``PREVIEW_LAGS`` steering lags)."""
    schedule_speed: float = field(default=10.0, metadata={"check": positive_or_inf})
    """Speed [m/s] above which gains scale with (v_s / v_x)^2 and yaw damping starts (inf: off)."""
    yaw_time: float = number(0.2, strict=True)
    """Time constant [s] of the yaw-rate pull towards the path's above ``schedule_speed``."""
    yaw_damping: float = number(1.0)
    """Weight of that yaw channel at twice ``schedule_speed`` (0: off)."""
    feedforward_state: str = choice("scheduled", ("measured", "steady", "scheduled"))
    """(v_y, r) of the feedforward solve: the measured ones (the thesis), the steady cornering
    state of the previewed curvature at the measured speed, or (``scheduled``) measured up to
    ``schedule_speed`` and blended into the steady state by twice that speed."""

    def check(self) -> None:
        if not self.alpha < 1.0:
            raise OptionError(f"invalid alpha={self.alpha!r}: must lie in [0, 1)")


@dataclass(frozen=True)
class LookaheadSettings(Settings):
    """The lookahead steer correction of eq. (87)-(90)."""

    t_look: float = number(1.0, strict=True)
    """Lookahead time T_look [s]: the lookahead distance is v_x T_look ..."""
    k_la: float = number(1.0)
    """Gain K_la on the lateral error at the lookahead point."""
    lookahead_min: float = number(0.5, strict=True)
    """... but at least L_d,min [m]."""
    debias: bool = flag(True)
    """Subtract the correction a car exactly on the path would get (see ``correction``)."""
    reference: str = choice("course", ("course", "front_axle"))
    """Errors of the CG against its course (ours) or of the front axle and yaw (eq. 89)."""
    accel_lookahead_gain: float = number(0.0, minimum=-math.inf)
    """K_la of the acceleration-level correction of eq. (82), a_y += K_la e_la / T_look^2, with
    e_la the cross-track error [m] of the position projected T_look ahead along the course
    (positive right of the path; ``debias`` applies); 0: off (only the steer-level eq. 90)."""


@dataclass(frozen=True)
class PredictionSettings(Settings):
    """The one-step state prediction of the predictive lookahead inverse (sec. 6.2)."""

    dt: float = number(0.004, strict=True)
    """Prediction step [s] (the control period)."""
    lookahead_index: str = choice("arc_length", ("arc_length", "step"))
    """The lookahead point: ``"arc_length"`` walks L_d metres of arc length ahead (eq. 87);
    ``"step"`` (sec. 6.2) takes reference sample j = min(k + round(T_look / dt), N - 2), k the
    nearest sample: the thesis' form for a reference sampled once per control period."""


@dataclass(frozen=True)
class FullStateSettings(Settings):
    """The next-step body-velocity targets of the full-state inverse, eq. (84)/(96)."""

    dt: float = number(0.004, strict=True)
    """Step [s] over which the reference's yaw rate is anticipated (the control period)."""
    yaw_time_constant: float = number(0.1, strict=True)
    """Time constant [s] of the yaw-rate tracking."""
    anticipation: bool = flag(True)
    """Add the yaw-rate anticipation (v_k+1 kappa_k+1 - v_k kappa_k) / dt of eq. (96) to the
    yaw-acceleration demand; False: yaw-rate tracking only."""
