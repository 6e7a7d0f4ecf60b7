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

With ``feedforward="newton"`` the feedforward is the Newton inverse itself
(:class:`forceinv.inverse.Solver`, method ``newton`` on the enhanced internal
model with the car's parameters): the steer that gives the steady demand
a_x = 0, a_y = v_x^2 kappa (yaw channel free) at the measured state, warm-started
from the previous step.  It keeps the tires' saturation that the linear
understeer gradient misses, so the two differ at high lateral acceleration.

For the thesis sedan the term is small (a few mrad at the benchmark speeds
and curvatures), so the blend tracks like blended_stanley: at these speeds
the error of both is set by other things, on the circle by where the
Stanley term measures (the front axle), on the transient references by the
small feedback share ``1 - w_max`` near the path.
"""

from __future__ import annotations

import math

import numpy as np

from forceinv.control.base import check_number, register
from forceinv.control.geometric import curvature_to_steer
from forceinv.control.model_state import ModelStateBuilder
from forceinv.control.stanley import BlendedStanley
from forceinv.errors import OptionError

FEEDFORWARDS = ("steady_state", "newton")
"""The hybrid's feedforward laws: the linear-understeer steady state (default) or the Newton
inverse of the steady demand."""


@register("hybrid_ff_stanley")
class HybridFeedforwardStanley(BlendedStanley):
    """Hybrid control, eqs. (70)-(71): w (atan(L kappa) + K_us v_x^2 kappa) + (1 - w) Stanley.

    Options as :class:`~forceinv.control.stanley.BlendedStanley` (k = 2.0,
    k_soft = 1.0 m/s, w_min = 0.30, w_max = 0.90, decay = 12/L) plus
    ``understeer_gradient`` [rad/(m/s^2)], default ``None``: the vehicle's
    linear-tire value :attr:`VehicleParams.understeer_gradient`, and
    ``feedforward``: ``"steady_state"`` (default, the linear-understeer steady
    state above) or ``"newton"`` (sec. 4.6's "model-based inverse": the Newton
    solve of the steady demand a_y = v_x^2 kappa on the enhanced model, see
    :meth:`newton_feedforward`).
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
        feedforward: str = "steady_state",
    ):
        super().__init__(k, k_soft, w_min, w_max, decay, speed_kp, speed_ki)
        if feedforward not in FEEDFORWARDS:
            raise OptionError(f"invalid feedforward={feedforward!r}; choose one of "
                              f"{', '.join(FEEDFORWARDS)}")
        self.feedforward_law = feedforward
        if understeer_gradient is not None:  # may be negative (an oversteering car), must be finite
            understeer_gradient = check_number(
                "understeer_gradient", understeer_gradient, minimum=-math.inf
            )
        self.understeer_gradient = understeer_gradient

    def reset(self, path, params) -> None:
        super().reset(path, params)
        self._solver = None
        if self.feedforward_law == "newton":
            from forceinv import inverse
            from forceinv.internal_model import resolve_internal_model

            internal = resolve_internal_model("enhanced", params)
            self._model = internal.module
            self._solver = inverse.Solver(internal.module, internal.packed, "newton",
                                          weights=(1.0, 1.0, 0.0), accel_limits=True)
            self._state_builder = ModelStateBuilder(internal.module)
        self._u_previous = None

    def newton_feedforward(self, observation, curvature: float):
        """The Newton inverse of the steady demand (a_x, a_y, yaw accel) = (0, v_x^2 kappa, 0)
        at the measured state (yaw channel free), warm-started from the previous solve.

        Returns
        -------
        InverseResult
            The solve; its ``steer`` is the feedforward.
        """
        state = self._state_builder(observation)
        result = self._solver.solve(state, [0.0, observation.v_x ** 2 * curvature, 0.0],
                                    warm_start=self._u_previous)
        self._u_previous = np.array(result.u) if result.reason != "low_speed" else None
        return result

    def feedforward(self, observation, state):
        if self._solver is not None:
            result = self.newton_feedforward(observation, state.curvature)
            steer, feasible = result.steer, float(result.feasible)
            if result.reason == "low_speed":  # no inverse below MIN_SPEED: the kinematic steer
                steer = curvature_to_steer(state.curvature, self.params.wheelbase)
                feasible = math.nan
            return steer, {"kappa_ref": state.curvature, "steer_ff_newton": steer,
                           "feedforward_feasible": feasible}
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
