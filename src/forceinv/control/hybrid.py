"""Hybrid feedforward + Stanley feedback (thesis sec. 4.6, eqs. 70-71).

``steer = w steer_ff + (1 - w) steer_stanley`` with
``w = max(w_min, min(w_max, exp(-a |CTE|)))``: the same blend as the Blended
Stanley controller (eqs. 65-66), with a model-based feedforward instead of
the kinematic one.  Sec. 4.6 asks for "the steering angle predicted from the
desired curvature" by a model-based inverse; the simplest model that
predicts more than geometry is the linear single-track model, whose steady
state on a curve of curvature kappa at speed v is

    steer = L kappa + K_us a_y = L kappa + K_us v^2 kappa,

``K_us = m/L (b/C_f - a/C_r)`` the understeer gradient
(:attr:`VehicleParams.understeer_gradient`).  The geometric part is taken as
the exact ``atan(L kappa)`` of eq. (86), so the two blends agree at v = 0
and differ by exactly the understeer term ``K_us v_x^2 kappa`` (the speed is
the measured v_x: the steady state of the car as it is driving now).

For the thesis sedan the term is small (a few mrad at the benchmark speeds
and curvatures), so the blend tracks like blended_stanley: at these speeds
the error of both is set by other things, on the circle by where the
Stanley term measures (the front axle), on the transient references by the
small feedback share ``1 - w_max`` near the path.
"""

from __future__ import annotations

import math

from forceinv.control.base import check_number, register
from forceinv.control.geometric import curvature_to_steer
from forceinv.control.stanley import BlendedStanley


@register("hybrid_ff_stanley")
class HybridFeedforwardStanley(BlendedStanley):
    """Hybrid control, eqs. (70)-(71): w (atan(L kappa) + K_us v_x^2 kappa) + (1 - w) Stanley.

    Options as :class:`~forceinv.control.stanley.BlendedStanley` (k = 2.0,
    k_soft = 1.0 m/s, w_min = 0.30, w_max = 0.90, decay = 12/L) plus
    ``understeer_gradient`` [rad/(m/s^2)], default ``None``: the vehicle's
    linear-tire value :attr:`VehicleParams.understeer_gradient`.
    """

    def __init__(
        self,
        k: float = 2.0,
        k_soft: float = 1.0,
        w_min: float = 0.30,
        w_max: float = 0.90,
        decay: float | None = None,
        understeer_gradient: float | None = None,
        speed_kp: float = 1.0,
        speed_ki: float = 0.2,
    ):
        super().__init__(k, k_soft, w_min, w_max, decay, speed_kp, speed_ki)
        if understeer_gradient is not None:  # may be negative (an oversteering car), must be finite
            understeer_gradient = check_number(
                "understeer_gradient", understeer_gradient, minimum=-math.inf
            )
        self.understeer_gradient = understeer_gradient

    def feedforward(self, observation, state):
        gradient = (
            self.params.understeer_gradient
            if self.understeer_gradient is None
            else self.understeer_gradient
        )
        kappa = state.curvature
        steer_kinematic = curvature_to_steer(kappa, self.params.wheelbase)
        steer_understeer = gradient * observation.v_x ** 2 * kappa
        return steer_kinematic + steer_understeer, {
            "kappa_ref": kappa,
            "steer_ff_kinematic": steer_kinematic,
            "steer_ff_understeer": steer_understeer,
            "understeer_gradient": gradient,
        }
