"""What MPC and MPPI share: internal model, path-frame reference, fallback, rate-limited output.

:class:`RecedingHorizonController` is the base of :class:`forceinv.control.mpc.MPC` and
:class:`forceinv.control.mppi.MPPI`.  Both plan over a horizon of input knots (u = [a,
delta]: drive acceleration F / m, steer command) against the reference of
:meth:`RecedingHorizonController.reference` (the path sampled at the arc lengths a
predicted track reaches, with the steady-state feedforward inputs), re-plan every
``solve_period`` seconds, apply the plan interpolated in time at the plant's step, fall
back to Stanley below ``min_speed`` or without a usable plan, and rate-limit every
command against the previous one.  Both record in ``info`` the wall time of each re-plan,
``solve_time_us`` (NaN on the steps that apply a plan without re-planning), beside the
whole step's ``step_time_us``: a step that re-plans costs far more than one that
interpolates, so the per-step median alone hides the re-plan cost.
"""

from __future__ import annotations

import math
import time

import numpy as np

from forceinv.control.base import Command, Controller, Observation, make
from forceinv.control.model_state import ModelStateBuilder
from forceinv.control.settings import settings_from_options
from forceinv.control.tracking import PathTracker
from forceinv.internal_model import (
    CONTROLLER_OPTIONS,
    INTERNAL_MODELS,
    InternalModelChoice,
    check_model_name,
)
from forceinv.params import VehicleParams
from forceinv.vehicle import enhanced
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.parameter_vector import ModelConfig
from forceinv.vehicle.resistance import resistance_force
from forceinv.vehicle.time_scales import fastest_rate

RATE_MARGIN = 0.999
"""Plans keep their input rates within this share of the vehicle's bounds, so rounding never
puts a command over them."""
DEFAULT_CONFIG = ModelConfig(roll=False)
"""The enhanced internal model of MPC and MPPI: Pacejka tires, longitudinal and quasi-static
lateral load transfer (eq. 16, 49), aero drag and the steering lag; the roll layer off (it
acts only through the load transfer, whose steady state eq. 49 keeps)."""


def unwrap_to(heading, anchor: float) -> np.ndarray:
    """Unwrapped headings whose first value lies within pi of ``anchor``."""
    heading = np.unwrap(np.asarray(heading, float))
    return heading + 2.0 * math.pi * np.round((anchor - heading[0]) / (2.0 * math.pi))


class RecedingHorizonController(Controller):
    """What MPC and MPPI share: internal model, path-frame reference, fallback, rate-limited output.

    Subclasses implement :meth:`plan_step` (re-plan when due and return the
    (accel, steer) to apply now, or None to fall back) and :meth:`base_info` (the
    diagnostics of a step, ``solve_time_us`` NaN until a re-plan sets it).
    """

    uses_internal_model = True

    def _setup_common(self, options: dict, internal_model, internal_params: VehicleParams | None,
                      internal_config: ModelConfig | None, knot_spacing: str):
        """Convert the options to the controller's settings objects, check the internal-model
        choice and keep the shared settings; returns the controller's settings object.

        ``options``: the ``weights`` and ``settings`` keywords and the flat options
        (:func:`~forceinv.control.settings.settings_from_options` with
        ``settings_groups``); ``knot_spacing``: the settings field holding the knot spacing
        [s].  ``internal_model`` is a name of
        :data:`forceinv.internal_model.INTERNAL_MODELS` or a resolved
        :class:`~forceinv.internal_model.InternalModel`; ``internal_config`` applies to the
        enhanced models only (the default one is ignored for the others).
        """
        chosen = settings_from_options(self.settings_groups, options, self.name,
                                       CONTROLLER_OPTIONS)
        weights, settings = chosen["weights"], chosen["settings"]
        dt = getattr(settings, knot_spacing)
        if (isinstance(internal_model, str) and internal_config is DEFAULT_CONFIG
                and not INTERNAL_MODELS[check_model_name(internal_model)].takes_config):
            internal_config = None
        self.internal_choice = InternalModelChoice.from_options(internal_model, internal_params,
                                                                internal_config)
        self.internal_model_name = self.internal_choice.name
        self.weights = weights
        self.settings = settings
        self.input_reference = settings.input_reference
        self.accel_rate_max = settings.accel_rate_max
        self.actuator_lag = settings.actuator_lag
        self.min_speed = settings.min_speed
        self.substeps = settings.substeps
        self.dt = dt
        self.solve_period = dt if settings.solve_period is None else settings.solve_period
        return settings

    def reset(self, path, params) -> None:
        super().reset(path, params)
        self.internal = self.internal_choice.resolve(params)
        believed = self.believed = self.internal.params
        self.model, self.model_params = self.internal.module, self.internal.packed
        own_lag = self.model is enhanced and self.model_params[pv.P_LAG] > 0.5
        self.own_lag = own_lag
        requested = believed.steer_lag if self.actuator_lag is None else self.actuator_lag
        self.lag_used = 0.0 if own_lag else requested
        self.tracker = PathTracker(path, params, "cg")
        self.fallback = make("stanley")
        self.fallback.reset(path, params)
        self._state_builder = ModelStateBuilder(self.model)
        self._last_time: float | None = None
        self._mass = believed.mass

    # ------------------------------------------------------------------ shared helpers
    def model_state(self, observation: Observation) -> np.ndarray:
        """The full internal-model state (its ``STATE`` layout) from an observation."""
        return self._state_builder(observation)

    def resistance(self, v_x: np.ndarray) -> np.ndarray:
        """Driving resistance [N] the internal model sees at the speeds ``v_x``."""
        return resistance_force(v_x, self.model_params)

    def stiffest_rate(self, speed: float) -> float:
        """Fastest eigenvalue magnitude [1/s] of the internal model (with its lag) at ``speed``."""
        rate = fastest_rate(self.model, self.model_params, speed)
        if self.lag_used > 0:
            rate = max(rate, 1.0 / self.lag_used)
        return rate

    def clip_input(self, accel: float, steer: float) -> np.ndarray:
        p = self.params
        return np.array([min(max(accel, p.accel_min), p.accel_max),
                         min(max(steer, -p.steer_max), p.steer_max)])

    def applied_input(self, observation: Observation, planned) -> np.ndarray:
        """The (accel, steer) being applied now: the plan's, else the last command, else a
        coasting guess."""
        if planned is not None:
            return self.clip_input(*planned)
        if self._last_time is None:
            drag = resistance_force(observation.v_x, self.model_params) / self._mass
            return self.clip_input(drag, observation.steer)
        return self.clip_input(self._last_command.drive_force / self._mass,
                               self._last_command.steer)

    def reference(self, xy: np.ndarray, yaw0: float, s0: float) -> np.ndarray:
        """Reference (6, H) at the arc lengths a predicted CG track ``xy`` (H+1, 2) reaches.

        Rows: x, y, heading (unwrapped near yaw0), v_ref, a_ff, steer_ff at
        knots 1..H.  Arc lengths: s0 plus the distance travelled along the
        prediction, then one projection of each predicted point on the path
        tangent there (the Frenet s of the prediction).
        """
        path = self.path
        line = path.polyline
        steps = np.hypot(*np.diff(xy, axis=0).T)
        s = self._wrap_s(s0 + np.concatenate(([0.0], np.cumsum(steps))))
        heading = np.interp(s, line.s, line.heading)
        along = (np.cos(heading) * (xy[:, 0] - np.interp(s, line.s, line.x))
                 + np.sin(heading) * (xy[:, 1] - np.interp(s, line.s, line.y)))
        along[0] = 0.0
        s = self._wrap_s(s + along)
        x_ref, y_ref = np.interp(s, line.s, line.x), np.interp(s, line.s, line.y)
        heading = unwrap_to(np.interp(s, line.s, line.heading), yaw0)
        v_ref = np.interp(s, line.s, line.v_ref)
        curvature = np.interp(s, line.s, line.curvature)
        n = len(s)
        if self.input_reference == "feedforward":
            spacing = path.spacing
            ahead = np.interp(self._wrap_s(s + spacing), line.s, line.v_ref)
            if not path.closed:
                ahead = np.where(s + spacing > path.length, v_ref, ahead)
            profile_accel = (ahead ** 2 - v_ref ** 2) / (2.0 * spacing)
            drag = self.resistance(v_ref) / self._mass
            accel_ff = np.clip(profile_accel + drag, self.params.accel_min, self.params.accel_max)
            steer_ff = np.clip(np.arctan(self.believed.wheelbase * curvature)
                               + self.believed.understeer_gradient * v_ref ** 2 * curvature,
                               -self.params.steer_max, self.params.steer_max)
        else:
            accel_ff = np.zeros(n)
            steer_ff = np.zeros(n)
        return np.vstack([x_ref, y_ref, heading, v_ref, accel_ff, steer_ff])[:, 1:]

    def _wrap_s(self, s: np.ndarray) -> np.ndarray:
        """Arc lengths wrapped onto a closed path / clamped onto an open one (as Path.at does)."""
        if self.path.closed:
            return np.mod(s, self.path.length)
        return np.clip(s, 0.0, self.path.length)

    def path_track(self, s0: float, speed: float, horizon: int) -> np.ndarray:
        """(H+1, 2) CG positions driving the path from s0 at ``speed`` (first-plan guess)."""
        s = s0 + max(speed, 0.5) * self.dt * np.arange(horizon + 1)
        point = self.path.at(s)
        return np.column_stack([point.x, point.y])

    @staticmethod
    def interpolate_knots(knots: np.ndarray, plan_time: float, dt: float,
                          time_now: float) -> np.ndarray:
        """Inputs (2,) of a knot sequence (H+1, 2) starting at ``plan_time`` (linear, held
        after the end)."""
        tau = (time_now - plan_time) / dt
        last = knots.shape[0] - 1
        if tau >= last:
            return knots[last].copy()
        k = int(max(math.floor(tau), 0))
        frac = max(tau - k, 0.0)
        return (1.0 - frac) * knots[k] + frac * knots[k + 1]

    @staticmethod
    def shift_knots(knots: np.ndarray, plan_time: float, dt: float, time_now: float) -> np.ndarray:
        """The knot sequence resampled at time_now + k dt (held after its end)."""
        n = knots.shape[0]
        old_t = plan_time + dt * np.arange(n)
        new_t = time_now + dt * np.arange(n)
        return np.column_stack([np.interp(new_t, old_t, knots[:, j])
                                for j in range(knots.shape[1])])

    def _rate_limited(self, steer: float, time_now: float) -> float:
        """Clip the steer command's change since the previous command to steer_rate_max * dt."""
        if self._last_time is None:
            return steer
        bound = self.params.steer_rate_max * max(time_now - self._last_time, 0.0)
        previous = self._last_command.steer
        return min(max(steer, previous - bound), previous + bound)

    def _emit(self, observation: Observation, accel: float, steer: float, info: dict, start: float):
        steer = self._rate_limited(steer, observation.time)
        self._last_time = observation.time
        info["step_time_us"] = (time.perf_counter() - start) * 1e6
        return Command(steer, self._mass * accel), info

    # ------------------------------------------------------------------ step
    def base_info(self) -> dict:
        return {"solve_time_us": math.nan}

    def _step(self, observation: Observation):
        start = time.perf_counter()
        state = self.tracker.update(observation)
        # Stepping the fallback every time keeps Stanley's trackers and speed loop current.
        fallback_command, _ = self.fallback.step(observation)
        info = self.base_info()
        info.update(fallback=False, fallback_reason="none")
        planned = None
        if observation.v_x < self.min_speed:
            self.drop_plan()
            info.update(fallback=True, fallback_reason="low_speed")
        else:
            planned = self.plan_step(observation, state.s, info)
            if planned is None:
                info["fallback"] = True
                if info["fallback_reason"] == "none":
                    info["fallback_reason"] = "stanley"
        if planned is None:
            return self._emit(observation, fallback_command.drive_force / self._mass,
                              fallback_command.steer, info, start)
        return self._emit(observation, float(planned[0]), float(planned[1]), info, start)

    def drop_plan(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def plan_step(self, observation: Observation, s0: float,
                  info: dict):  # pragma: no cover - abstract
        """Re-plan when due; the (accel, steer) to apply now, or None to fall back."""
        raise NotImplementedError


