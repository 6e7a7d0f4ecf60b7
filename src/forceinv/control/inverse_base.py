"""What every inverse-family controller shares: the internal model, the solve, the fallback.

The internal model (thesis Table 12) is resolved by
:func:`forceinv.internal_model.resolve_internal_model`: a name
(``kinematic``, ``kinematic_friction``, ``dynamic``, ``enhanced``,
``enhanced_calibrated``) or an :class:`~forceinv.internal_model.InternalModel`,
with ``internal_params`` for what the controller believes about the car (a
mismatched or calibrated parameter set, an assumed mu; a preset name or a TOML
file work too). The solve is :func:`forceinv.inverse.solve` (scaled LM by
default), warm-started from the previous solution (and, when that solve ends
on the input box without meeting its demand, also from the tire-law guess,
keeping the better point; ``retry_start="zero"`` is the thesis' rule instead,
sec. 5.2: after a failed solve the next step starts from u = 0), with the
drive-force box limited to the vehicle's acceleration range. The yaw channel
is left free (weight 0) unless a controller demands a yaw acceleration of its
own: a zero yaw-acceleration demand in a transient is not achievable together
with the lateral demand (three equations, two inputs), so with the thesis
weight 0.2 the solve trades lateral accuracy for it and reports the step as
infeasible. Below ``fallback_speed`` (default
:data:`forceinv.inverse.MIN_SPEED`) the inverse declines and the controller
falls back to Stanley (sec. 5.2, 8.1).

Options come as settings objects (:class:`InverseSettings`,
:class:`SpeedLoopSettings`, and each controller's own group) or as flat
keywords converted once by :func:`~forceinv.control.settings.settings_from_options`.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from typing import ClassVar

import numpy as np

from forceinv import inverse
from forceinv.control.base import Command, Controller, Observation, SpeedPI, make
from forceinv.control.inverse_settings import InverseSettings, SpeedLoopSettings
from forceinv.control.model_state import ModelStateBuilder
from forceinv.control.settings import Settings, settings_from_options
from forceinv.control.tracking import PathTracker
from forceinv.internal_model import (
    CONTROLLER_OPTIONS,
    InternalModelChoice,
)
from forceinv.inverse.peak_guard import limit_front_slip

SPEED_INTEGRAL_LIMIT = 0.5
"""The speed integrator of the inverse controllers asks for at most 0.5 m/s^2: enough to
cancel resistance the internal model misses, not enough to fight the tires' grip."""

INTEGRATOR_HOLD_USAGE = 0.95
"""The speed integrator does not wind towards more speed while the last solve failed or used
more than this share of the grip ..."""

INTEGRAL_BAND = 0.5
"""... nor while the car is more than this [m/s] below the reference (integral separation):
on a reference over the friction budget (faithful mode) integrating that shortfall would
insist on a speed the tires cannot carry.  Being too fast is always integrated."""


class InverseController(Controller):
    """Base class: subclasses compute a demand and turn the solve into a command.

    Parameters
    ----------
    inverse : InverseSettings, optional
        The solve (method, iterations, tolerance, channel weights, fallback speed).
    speed : SpeedLoopSettings, optional
        The PI speed loop's gains.
    internal_model : str or InternalModel
        The internal model's name (default ``"enhanced"``) or a resolved one.
    internal_params : VehicleParams, str or pathlib.Path, optional
        What the model believes about the car (default: the parameters given
        to ``reset``).
    internal_config : ModelConfig, optional
        The enhanced model's layers and tire law.
    **options
        Flat options: any field of the controller's settings groups
        (``max_iter=5``), overriding that field of its group.

    Raises
    ------
    OptionError
        An unknown option or internal model, or an invalid value.
    ParameterError
        Internal parameters that do not resolve.
    """

    uses_internal_model = True
    settings_groups: ClassVar[dict[str, Settings]] = {"inverse": InverseSettings(),
                                                      "speed": SpeedLoopSettings()}
    """Constructor keyword -> default settings object, for every settings group."""

    def __init__(self, *, internal_model="enhanced", internal_params=None, internal_config=None,
                 **options):
        self.internal_choice = InternalModelChoice.from_options(internal_model, internal_params,
                                                                internal_config)
        self.internal_model_name = self.internal_choice.name
        for key, settings in settings_from_options(self.settings_groups, options, self.name,
                                                   CONTROLLER_OPTIONS).items():
            setattr(self, key, settings)
        self.weights = self.inverse.weights
        self.speed_loop = SpeedPI(kp=self.speed.speed_gain, ki=self.speed.speed_integral_gain,
                                  integral_limit=SPEED_INTEGRAL_LIMIT)

    def reset(self, path, params) -> None:
        super().reset(path, params)
        self.internal = self.internal_choice.resolve(params)
        self.model, self.model_params = self.internal.module, self.internal.packed
        self._solver = inverse.Solver(self.model, self.model_params, self.inverse.method,
                                      max_iter=self.inverse.max_iter, tol=self.inverse.tol,
                                      weights=self.weights, accel_limits=True)
        self.cg = PathTracker(path, params, "cg")
        self.fallback = make("stanley")
        self._in_fallback = False
        self._u_previous: np.ndarray | None = None
        self._restart_from_zero = False
        self.last_warm_start: np.ndarray | None = None
        """The start point the last solve was given (None: the tire-law guess)."""
        self._state_builder = ModelStateBuilder(self.model)
        self.speed_loop.reset()
        self._hold_integral = False

    def model_state(self, observation: Observation) -> np.ndarray:
        """The internal model's state vector from an observation."""
        return self._state_builder(observation)

    def longitudinal_demand(self, observation: Observation, v_ref: float,
                            accel_ref: float | None = None) -> float:
        """Along-path acceleration demand: the profile's acceleration plus PI speed
        tracking (:class:`SpeedLoopSettings`; the integrator asks for
        at most ``SPEED_INTEGRAL_LIMIT`` and winds up only as described at
        ``INTEGRATOR_HOLD_USAGE``/``INTEGRAL_BAND``), inside the acceleration
        range (speed = |v| with slip compensation, v_x as in the thesis
        without).  The integral removes the steady speed error a longitudinal
        model mismatch leaves (rolling and scrub resistance the internal model
        does not know)."""
        feedforward = (
            self.cg.state.accel_ref if accel_ref is None and self.cg.state else (accel_ref or 0.0)
        )
        speed = observation.speed if self.inverse.slip_compensation else observation.v_x
        # The integrator never winds towards more speed while the last solve could not meet
        # its demand, had the tires at their limit, or the car is far below the reference
        # (more speed cannot be afforded there, and a wound-up integrator would push the car
        # off the path); towards less speed it always integrates.
        shortfall = v_ref - speed
        hold = shortfall > 0.0 and (self._hold_integral or shortfall > INTEGRAL_BAND)
        return self.speed_loop.accel(observation.time, speed, v_ref, self.params, feedforward,
                                     hold=hold)

    def path_demand(self, observation: Observation, curvature: float, v_ref: float,
                    accel_ref: float | None = None) -> tuple[float, float]:
        """Body-frame CG accelerations (a_x, a_y) for following ``curvature`` at ``v_ref``.

        The path asks for a tangential acceleration a_t (speed loop) and a
        normal one a_n = |v|^2 kappa, both relative to the direction of travel.
        With ``slip_compensation`` (:class:`InverseSettings`, default) they
        are rotated into the body frame by the body slip angle beta:
        a_x = a_t cos(beta) - a_n sin(beta), a_y = a_t sin(beta) + a_n cos(beta).
        Without it (the thesis' form) a_x = a_t and a_y = v_x^2 kappa: at the
        sideslip of hard cornering the share a_n sin(beta) of the lateral
        demand then reads as forward acceleration and the car speeds up in
        the corner.
        """
        tangential = self.longitudinal_demand(observation, v_ref, accel_ref)
        if not self.inverse.slip_compensation:
            return tangential, observation.v_x ** 2 * curvature
        normal = observation.speed ** 2 * curvature
        beta = observation.slip_angle
        cos_b, sin_b = math.cos(beta), math.sin(beta)
        return tangential * cos_b - normal * sin_b, tangential * sin_b + normal * cos_b

    def solve(self, observation: Observation, a_x: float, a_y: float, yaw_accel: float = 0.0,
              weights=None):
        """Solve the internal model for the inputs giving (a_x, a_y, yaw_accel), warm-started.

        The one place the family calls the inverse solver: the prepared
        :class:`~forceinv.inverse.Solver` of :meth:`reset` (the controller's
        method, iteration budget, tolerance and weights, drive force within the
        acceleration range); ``weights`` overrides the weights for this solve.
        Where a failed solve restarts is ``InverseSettings.retry_start``: the
        tire-law guess in the same step (default) or, the thesis' rule (sec. 5.2),
        u = 0 on the next step.
        """
        state = self.model_state(observation)
        target = [a_x, a_y, yaw_accel]
        thesis_restart = self.inverse.retry_start == "zero"
        warm_start = self._u_previous
        if thesis_restart and self._restart_from_zero:
            warm_start = np.zeros(2)  # the thesis: reinitialise from zero after a failed solve
        self.last_warm_start = None if warm_start is None else np.array(warm_start)
        result = self._solver.solve(state, target, warm_start=warm_start, weights=weights)
        if not thesis_restart and self._u_previous is not None and result.reason == "unreachable":
            # A warm start left past the front tire's peak (e.g. at full lock after a
            # curvature flip) can hold LM in a local minimum on the input box for good:
            # try the tire-law guess too and keep the better point.  Only then: the
            # weighted three-channel solves rarely converge and must not pay twice.
            # "saturated" and "stalled" stops lie inside the box and are not retried (most
            # three-channel compromises end "stalled": retrying them would pay twice).
            cold = self._solver.solve(state, target, weights=weights)
            if cold.residual_norm < result.residual_norm:
                result = cold
        if self.inverse.peak_guard and not result.converged and result.reason != "low_speed":
            steer = limit_front_slip(self.model, self.model_params, state, result.drive_force,
                                     result.steer)
            if steer != result.steer:
                result = result.with_steer(steer)
        self._u_previous = np.array(result.u) if result.reason != "low_speed" else None
        self._restart_from_zero = not result.feasible and result.reason != "low_speed"
        self._hold_integral = (not result.feasible) or result.friction_usage > INTEGRATOR_HOLD_USAGE
        return result

    @staticmethod
    def solver_info(result) -> dict:
        """The solve's diagnostics for ``info``."""
        return {"feasible": float(result.feasible), "iterations": float(result.iterations),
                "residual_norm": result.residual_norm, "reason": result.reason,
                "friction_usage": result.friction_usage, "inverse_steer": result.steer,
                "inverse_force": result.drive_force}

    def _step(self, observation: Observation):
        if observation.v_x < self.inverse.fallback_speed:
            if not self._in_fallback:  # (re)start Stanley from a global projection
                self.fallback.reset(self.path, self.params)
                self._in_fallback = True
            self.cg.update(observation)
            self._u_previous = None
            command, info = self.fallback.step(observation)
            info = dict(info, fallback=True, feasible=math.nan, iterations=math.nan)
            return command, info
        self._in_fallback = False
        return self.inverse_step(observation)

    @abstractmethod
    def inverse_step(self, observation: Observation) -> tuple[Command, dict]:
        """The raw command and diagnostics of the inverse (above the fallback speed)."""
