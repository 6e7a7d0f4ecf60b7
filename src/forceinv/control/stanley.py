"""Stanley family: Stanley (eq. 64), Stanley PI (Table 2), Blended Stanley (eqs. 65-66, 86, 95).

Thesis eq. (64), written with +y right, is ``psi = theta_e + atan(k CTE /
(k_soft + v))`` with ``theta_e = phi_ref - theta``.  In ISO axes (y left,
positive steer = left turn) with this package's signs (CTE positive when the
front axle is LEFT of the path, heading error = car heading - path heading,
positive when the car points left) the same law reads::

    steer = -heading_error + atan2(-k CTE_front, k_soft + |v_x|)

so a car left of the path, or pointing left of it, steers right.  The CTE is
measured at the front axle (Fig. 9).  On a circle the kinematic bicycle whose
front axle is on the path needs exactly ``-heading_error`` of steer, so
Stanley has no steady offset at its front axle (tyre slip moves it
slightly); its centre of gravity then runs ``R - sqrt(R^2 - L^2 + b^2)``
inside the path, a geometric fact of where the law measures the error, not a
tracking fault.

Default gains k = 2.0 1/s, k_soft = 1.0 m/s (the thesis gives none).  Near
the path the CTE term gives ``e' ~= -k v/(k_soft + v) e``: a time constant of
about 1/k above walking speed, whatever the size of the car (k is per
second, not per metre), so one set of gains suits both the thesis sedan and
the F1TENTH car, with a margin over the steering lag plus the yaw build-up.
A larger k tightens the front axle on the path, which on a slow, tight
circle moves the CG towards its geometric offset; the default takes most of
the gain on the dynamic references and keeps margin for lag and noise.
``k_soft`` bounds the CTE term at standstill: without it any error asks for
+-90 deg; with 1 m/s, 0.25 m of error at rest asks for atan(0.5) = 27 deg.
"""

from __future__ import annotations

import math

from forceinv.control.base import check_number, register
from forceinv.control.geometric import GeometricController, curvature_to_steer
from forceinv.errors import OptionError

# Stanley PI integrates only above this speed (the thesis' low-speed threshold, sec. 8.1) ...
INTEGRATION_MIN_SPEED = 0.5
# ... and no longer than this per step (a jump in observation time must not dump into the integral).
MAX_INTEGRATION_STEP = 0.1
# Blend decay a = DEFAULT_DECAY_WHEELBASES / L when not given (see BlendedStanley).
DEFAULT_DECAY_WHEELBASES = 12.0


def stanley_law(
    heading_error: float, cte: float, speed: float, k: float, k_soft: float
) -> tuple[float, float, float]:
    """Eq. (64) in ISO signs: (steer, heading term, CTE term).

    ``atan2`` with a non-negative denominator ``k_soft + |speed|`` is finite
    everywhere, including ``k_soft = 0`` at standstill (+-pi/2, clipped later).
    """
    heading_term = -heading_error
    cte_term = math.atan2(-k * cte, k_soft + abs(speed))
    return heading_term + cte_term, heading_term, cte_term


def blend_weight(cte: float, decay: float, w_min: float, w_max: float) -> float:
    """Eq. (66)/(71)/(95): w = clamp(exp(-a |CTE|), w_min, w_max)."""
    return min(max(math.exp(-decay * abs(cte)), w_min), w_max)


class _StanleyBase(GeometricController):
    point = "front"

    def __init__(
        self, k: float = 2.0, k_soft: float = 1.0, speed_kp: float = 1.0, speed_ki: float = 0.2
    ):
        super().__init__(speed_kp, speed_ki)
        self.k = check_number("k", k)
        self.k_soft = check_number("k_soft", k_soft)

    def stanley(self, observation, state) -> tuple[float, dict]:
        steer, heading_term, cte_term = stanley_law(state.heading_error, state.cross_track_error,
                                                    observation.v_x, self.k, self.k_soft)
        return steer, {"steer_heading": heading_term, "steer_cte": cte_term, "steer_stanley": steer}


@register("stanley")
class Stanley(_StanleyBase):
    """Stanley controller, eq. (64): steer = -heading_error + atan2(-k CTE_front, k_soft + |v_x|).

    Options: ``k`` [1/s] (default 2.0), ``k_soft`` [m/s] (default 1.0), and
    the speed loop gains ``speed_kp``, ``speed_ki``.  See the module
    docstring for the sign conversion and the choice of gains.
    """

    def steer_command(self, observation, state):
        return self.stanley(observation, state)


@register("stanley_pi")
class StanleyPI(_StanleyBase):
    """Stanley with an integral of the CTE, Table 2: psi = psi_st + k_I int CTE dt (anti-windup).

    ISO form: ``steer = stanley + steer_i``, ``steer_i = -k_i * int CTE dt``.
    The integral removes the steady offset the proportional law leaves when
    the car does not do what the kinematic bicycle predicts (understeer, body
    slip, a steering bias).

    ``integral_point`` picks the CTE integrated: ``"cg"`` (default) or
    ``"front"`` (the Stanley signal itself).  Integrating the front-axle CTE
    puts the front axle on the path, which by geometry leaves the CG inside a
    circle; integrating the CG CTE removes the offset the benchmark measures.
    Where the geometric offset changes sign faster than the integral follows
    (the slalom), neither choice helps.

    Anti-windup, three ways: the integral term is clamped to ``|steer_i| <=
    integral_limit`` (default 0.1 rad, ~6 deg, well above the understeer term
    ``K_us a_y`` of either preset at its friction limit); the integral is
    frozen while the steer command is saturated in the direction the update
    would push it (conditional integration); and it only runs above
    ``INTEGRATION_MIN_SPEED`` and within ``integral_band`` (default 1 m) of
    the path, so a start far off the path or at standstill does not charge it.

    Default ``k_i = 0.1`` rad/(m s).  Linearised, the CTE obeys
    ``e'' + k' e' + v k_i e = 0`` with ``k' = k v/(k_soft + v)``: damping
    ratio 1.26 at 4 m/s and 0.97 at 8.5 m/s for the sedan's benchmark speeds
    (k = 2), 1.49 at 2 m/s for the F1TENTH car.
    """

    def __init__(
        self,
        k: float = 2.0,
        k_soft: float = 1.0,
        k_i: float = 0.1,
        integral_limit: float = 0.1,
        integral_band: float = 1.0,
        integral_point: str = "cg",
        speed_kp: float = 1.0,
        speed_ki: float = 0.2,
    ):
        super().__init__(k, k_soft, speed_kp, speed_ki)
        if integral_point not in ("cg", "front"):
            raise OptionError(f"invalid integral_point={integral_point!r}: choose 'cg' or 'front'")
        self.integral_point = integral_point
        self.k_i = check_number("k_i", k_i)
        self.integral_limit = check_number("integral_limit", integral_limit)
        self.integral_band = check_number("integral_band", integral_band)

    def reset_state(self) -> None:
        self.cte_integral = 0.0
        self._time = None

    def steer_command(self, observation, state):
        steer_stanley, info = self.stanley(observation, state)
        dt = (
            0.0
            if self._time is None
            else min(max(observation.time - self._time, 0.0), MAX_INTEGRATION_STEP)
        )
        self._time = observation.time
        cte = (
            state.cross_track_error
            if self.integral_point == "front"
            else self.speed_tracker.state.cross_track_error
        )
        integral = self.cte_integral
        frozen = "no"
        if self.k_i > 0.0:
            if abs(observation.v_x) < INTEGRATION_MIN_SPEED:
                frozen = "low_speed"
            elif abs(cte) > self.integral_band:
                frozen = "far_from_path"
            else:
                bound = self.integral_limit / self.k_i
                candidate = min(max(integral + cte * dt, -bound), bound)
                steer_candidate = steer_stanley - self.k_i * candidate
                steer_change = -self.k_i * (candidate - integral)
                steer_max = self.params.steer_max
                if (steer_candidate > steer_max and steer_change > 0) or (
                        steer_candidate < -steer_max and steer_change < 0):
                    frozen = "saturated"
                else:
                    integral = candidate
        self.cte_integral = integral
        steer_integral = -self.k_i * integral
        info.update(steer_integral=steer_integral, cte_integral=integral, integral_frozen=frozen,
                    cte_integrated=cte)
        return steer_stanley + steer_integral, info


@register("blended_stanley")
class BlendedStanley(_StanleyBase):
    """Blended Stanley, eqs. (65)-(66) / (95): steer = w steer_ff + (1 - w) steer_stanley.

    ``w = clamp(exp(-a |CTE|), w_min, w_max)`` with the thesis defaults
    ``w_min = 0.30``, ``w_max = 0.90``; the feedforward is the kinematic
    inverse of the reference curvature at the front axle's projection,
    ``steer_ff = atan(L kappa_ref)`` (eq. 86).  The decay ``a`` [1/m] is not
    given in the thesis; the default (``decay=None``) is ``12 / L``, so w has
    fallen to w_min at |CTE| = 0.1 L and is at w_max within 0.009 L of the
    path.  A slower decay keeps more of the feedforward, which tracks worse
    on every reference but the circle.

    Near the path only ``1 - w_max`` of the Stanley command acts, so the
    lateral loop is an order of magnitude slower and less damped than plain
    Stanley, and the kinematic feedforward does not make up for it on the
    dynamic references (figure-8, slalom, ellipse).
    """

    def __init__(
        self,
        k: float = 2.0,
        k_soft: float = 1.0,
        w_min: float = 0.30,
        w_max: float = 0.90,
        decay: float | None = None,
        speed_kp: float = 1.0,
        speed_ki: float = 0.2,
    ):
        super().__init__(k, k_soft, speed_kp, speed_ki)
        self.w_min = check_number("w_min", w_min)
        self.w_max = check_number("w_max", w_max)
        if not self.w_min <= self.w_max <= 1.0:
            raise OptionError(
                f"invalid weights w_min={w_min!r}, w_max={w_max!r}: need 0 <= w_min <= w_max <= 1"
            )
        self.decay = None if decay is None else check_number("decay", decay, strict=True)

    def feedforward(self, observation, state) -> tuple[float, dict]:
        steer_ff = curvature_to_steer(state.curvature, self.params.wheelbase)
        return steer_ff, {"kappa_ref": state.curvature}

    def steer_command(self, observation, state):
        steer_stanley, info = self.stanley(observation, state)
        steer_ff, ff_info = self.feedforward(observation, state)
        decay = (
            DEFAULT_DECAY_WHEELBASES / self.params.wheelbase if self.decay is None else self.decay
        )
        weight = blend_weight(state.cross_track_error, decay, self.w_min, self.w_max)
        info.update(ff_info)
        info.update(steer_ff=steer_ff, weight=weight, decay=decay)
        return weight * steer_ff + (1.0 - weight) * steer_stanley, info
