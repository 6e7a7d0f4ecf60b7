"""Model predictive path integral control (thesis sec. 4.8, eq. 74-76).

Each planning iteration perturbs the nominal input sequence with Gaussian
noise, rolls K sampled sequences through the internal model in one compiled
kernel, scores them with the MPC's cost (eq. 72 / 74: CTE, course
error, speed error, input deviation from the steady-state feedforward, input
rate) and moves the nominal sequence to the cost-weighted mean (eq. 75-76).

Inputs and constraints
----------------------
As in :mod:`forceinv.control.mpc`, the input sequence is a set of knots
``u_0 .. u_H`` (u = [a, delta]: drive acceleration F / m, steer command)
``dt_mppi`` apart, linear in between; ``u_0`` is the command being applied
now and is not perturbed.  A sample is ``u_k + eps_k``: Gaussian per channel
with stationary standard deviations (sigma_force / m, sigma_steer), correlated
along the horizon as an AR(1) sequence, eps_k = rho eps_(k-1) + sqrt(1 - rho^2)
sigma xi_k with rho = ``noise_correlation`` (white noise per knot would make
every sample far costlier than the nominal through the input-rate terms, and
the update would stall).  It is clipped to the input bounds and then, knot
by knot, to the rate bounds (|ddelta/dt| <= steer_rate_max, optional
``accel_rate_max``).  The update uses the projected perturbations, so the new
nominal is a convex combination of feasible sequences and is feasible itself.
Sample 0 is the nominal sequence.

Temperature on normalised costs
-------------------------------
The weights are ``w_i ∝ exp(-s_i / lambda)`` (eq. 75) with the normalised cost
``s_i = 100 (S_i - min S) / (max S - min S)``: the batch's cost range mapped
onto [0, 100].  ``lambda`` is therefore a temperature in percent of the cost
range, the same on every path, speed and weight set: a sample lambda % of the
range above the best gets 1/e of the best's weight.  The default lambda = 5
is the thesis value.  ``info`` reports the effective sample size
ESS = 1 / sum w^2: near the optimum the samples' costs bunch up at the low end
of the range and many share the weight, far from it a few win.

Rollouts
--------
The samples are integrated by :func:`forceinv.vehicle.sampling.advance`
(semi-implicit Euler at ``dt_mppi / substeps``; ``substeps`` follows the
fastest tire / lag time constant of the model at the current speed, |lambda| h
<= :data:`EULER_STABLE_STEP`), the planar force balance of
:mod:`forceinv.vehicle` without its Jacobian.  The internal model defaults to
the MPC's (``"dynamic"`` with the steering lag).

The kernel is compiled once (``cache=True``, ``prange`` over the samples) and
runs on ``threads`` numba threads (default one: on a machine whose cores are
busy with other work a second thread does not pay; ``threads=None`` uses all
of numba's threads).

The reference is the MPC's: the path sampled at the arc lengths the nominal
trajectory predicts (projected on the path tangent), CTE measured from the
tangent line there.  The planner re-plans every ``solve_period`` seconds
(default ``dt_mppi``) and the control loop applies the nominal plan
interpolated in time; every command is rate-limited against the previous one.
"""

from __future__ import annotations

import math
import time
from typing import ClassVar

import numba
import numpy as np
from numba import njit, prange

from forceinv.control.base import Observation, register
from forceinv.control.mpc_settings import MppiSettings, Weights
from forceinv.control.receding_horizon import DEFAULT_CONFIG, RATE_MARGIN, RecedingHorizonController
from forceinv.control.settings import Settings
from forceinv.params import VehicleParams
from forceinv.vehicle import kinematic_body
from forceinv.vehicle.parameter_vector import ModelConfig
from forceinv.vehicle.sampling import (
    FASTMATH,
    KIND_KINEMATIC,
    KIND_PLANAR,
    N_STATE,
    advance,
    simulate_knots,
)

EULER_STABLE_STEP = 1.5
"""Largest |lambda| h of one semi-implicit Euler substep (explicit Euler is stable to 2)."""


# --------------------------------------------------------------------- cost kernels
@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def sequence_cost(state0, knots, ref, weights, p, kind, dt, substeps, mass, lag, state):
    """Cost (eq. 74, with the MPC's terms) of one knot sequence (H+1, 2) rolled out from
    state0 (9,).

    ``ref`` (H, 8): x, y, heading, v_ref, a_ff, steer_ff, cos(heading), sin(heading) at knots 1..H;
    ``weights``: cte, course, speed, accel, steer, accel rate, steer rate, terminal;
    ``state`` (9,) is work space.
    """
    state[:] = state0
    horizon = knots.shape[0] - 1
    cost = 0.0
    for k in range(horizon):
        a0, d0 = knots[k, 0], knots[k, 1]
        a1, d1 = knots[k + 1, 0], knots[k + 1, 1]
        advance(state, a0, d0, a1, d1, p, kind, dt, substeps, mass, lag)
        cte = -ref[k, 7] * (state[0] - ref[k, 0]) + ref[k, 6] * (state[1] - ref[k, 1])
        course = state[2] + math.atan2(state[4], max(state[3], 1e-3)) - ref[k, 2]
        speed_error = state[3] - ref[k, 3]
        stage = (weights[0] * cte * cte + weights[1] * course * course
                 + weights[2] * speed_error * speed_error
                 + weights[3] * (a1 - ref[k, 4]) ** 2 + weights[4] * (d1 - ref[k, 5]) ** 2)
        if k == horizon - 1:
            stage *= weights[7]
        rate_a = (a1 - a0) / dt
        rate_d = (d1 - d0) / dt
        cost += stage + weights[5] * rate_a * rate_a + weights[6] * rate_d * rate_d
    if not math.isfinite(cost):
        cost = 1e300
    return cost


@njit(parallel=True, cache=True, error_model="numpy", fastmath=FASTMATH)
def rollout_costs(state0, u0, nominal, white, sigma, rho, lower, upper, rate, ref, weights, p,
                  kind, dt, substeps, mass, lag, costs, samples, knots_work, state_work):
    """Perturb, project and score K knot sequences (in parallel over the samples).

    ``nominal`` (H, 2) are knots 1..H.  The perturbation of sample i is the
    AR(1) filter of the white noise ``white[i]`` (H, 2): eps_0 = sigma xi_0,
    eps_k = rho eps_(k-1) + sqrt(1 - rho^2) sigma xi_k (stationary std sigma);
    sample 0 is left unperturbed (the nominal).  The perturbed knots are
    clipped to [lower, upper] and then, knot by knot, to the rate bounds
    ``rate`` [1/s]; they go to ``samples`` (K, H, 2), the costs to ``costs``
    (K,); ``knots_work`` (K, H+1, 2) and ``state_work`` (K, 9) are per-sample
    work space (no allocation in the parallel loop).
    """
    n_samples, horizon = white.shape[0], white.shape[1]
    scale = math.sqrt(1.0 - rho * rho)
    for i in prange(n_samples):
        knots = knots_work[i]
        knots[0, 0] = u0[0]
        knots[0, 1] = u0[1]
        eps0 = 0.0
        eps1 = 0.0
        for k in range(horizon):
            if i > 0:
                if k == 0:
                    eps0 = sigma[0] * white[i, 0, 0]
                    eps1 = sigma[1] * white[i, 0, 1]
                else:
                    eps0 = rho * eps0 + scale * sigma[0] * white[i, k, 0]
                    eps1 = rho * eps1 + scale * sigma[1] * white[i, k, 1]
            for c in range(2):
                value = min(max(nominal[k, c] + (eps0 if c == 0 else eps1), lower[c]), upper[c])
                step = rate[c] * dt
                value = min(max(value, knots[k, c] - step), knots[k, c] + step)
                knots[k + 1, c] = value
                samples[i, k, c] = value
        costs[i] = sequence_cost(state0, knots, ref, weights, p, kind, dt, substeps, mass, lag,
                                 state_work[i])


# --------------------------------------------------------------------- controller
def normalized_weights(costs: np.ndarray, temperature: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (75) weights on normalised costs: (weights summing to 1, normalised costs in
    [0, 100])."""
    low, high = float(np.min(costs)), float(np.max(costs))
    if not high > low:
        normalized = np.zeros_like(costs)
    else:
        normalized = 100.0 * (costs - low) / (high - low)
    weights = np.exp(-normalized / temperature)
    return weights / np.sum(weights), normalized


@register("mppi")
class MPPI(RecedingHorizonController):
    """Model predictive path integral control (eq. 74-76); see the module docstring.

    Options (fields of :class:`MppiSettings` and :class:`Weights`, also accepted as flat
    keywords, e.g. ``make("mppi", samples=200, q_cte=5.0)``):

    - ``samples`` K (500), ``horizon`` H (25) knots ``dt_mppi`` (0.04 s)
      apart, ``iterations`` (1) updates per plan, ``solve_period`` (None =
      ``dt_mppi``) seconds between plans;
    - ``temperature`` lambda (5.0, in percent of the batch's cost range, see
      the module docstring), ``sigma_steer`` (0.02 rad) and ``sigma_force``
      (None = 0.2 m/s^2 times the believed mass, N): stationary noise
      standard deviations, ``noise_correlation`` (0.9: AR(1) coefficient
      between consecutive knots), ``seed`` (0) of the controller's own
      generator (re-seeded at every reset);
    - ``internal_model`` (``"dynamic"``; also ``"enhanced"``, ``"kinematic"``,
      ``"kinematic_friction"``), ``internal_params``, ``internal_config``,
      ``actuator_lag`` as for :class:`~forceinv.control.mpc.MPC`;
    - the cost weights of :class:`~forceinv.control.mpc.MPC` (same names and
      defaults) and ``input_reference``;
    - ``accel_rate_max`` (None), ``substeps`` (None: from the current speed),
      ``min_speed`` (0.7 m/s: Stanley below it), ``threads`` (1: the
      rollouts run in the calling thread; None: all of numba's threads).

    ``info``: ``planned`` (a plan this step), ``solve_time_us`` (wall time of the
    re-plan, NaN on steps without one; ``plan_time_us`` is the same number), ``ess``,
    ``nominal_cost`` (before the update), ``min_cost``, ``substeps``,
    ``fallback``, ``fallback_reason``.

    Parameters
    ----------
    weights : Weights, optional
        Cost weights (default: ``Weights()``).
    settings : MppiSettings, optional
        Horizon, sampling and fallback options (default: ``MppiSettings()``).
    internal_model : str
        Name of the internal model.
    internal_params : VehicleParams, optional
        What the controller believes about the car (default: the plant's parameters).
    internal_config : ModelConfig, optional
        Layers of the enhanced internal model.
    **options
        Flat options (the names above); each replaces the field it names in
        ``weights`` or ``settings``.

    Raises
    ------
    OptionError
        For an unknown option, an option out of its range or an unknown internal model;
        a ``weights`` or ``settings`` object of another type is a
        :class:`~forceinv.control.settings.SettingsTypeError` (also a ``TypeError``).
    """

    settings_groups: ClassVar[dict[str, Settings]] = {"weights": Weights(),
                                                      "settings": MppiSettings()}
    """Constructor keyword -> default settings object (their flat options are accepted too)."""

    def __init__(self, weights: Weights | None = None, settings: MppiSettings | None = None,
                 internal_model: str = "dynamic", internal_params: VehicleParams | None = None,
                 internal_config: ModelConfig | None = DEFAULT_CONFIG, **options):
        settings = self._setup_common({"weights": weights, "settings": settings, **options},
                                      internal_model, internal_params, internal_config,
                                      "dt_mppi")
        self.samples = settings.samples
        self.horizon = settings.horizon
        self.dt_mppi = settings.dt_mppi
        self.temperature = settings.temperature
        self.sigma_steer = settings.sigma_steer
        self.sigma_force = settings.sigma_force
        self.noise_correlation = settings.noise_correlation
        self.seed = settings.seed
        self.iterations = settings.iterations
        self.threads = settings.threads

    def reset(self, path, params) -> None:
        super().reset(path, params)
        self.kind = KIND_KINEMATIC if self.model is kinematic_body else KIND_PLANAR
        # SFC64: the fastest of numpy's bit generators for this use
        self.rng = np.random.Generator(np.random.SFC64(self.seed))
        sigma_force = 0.2 * self._mass if self.sigma_force is None else self.sigma_force
        self.sigma = np.array([sigma_force / self._mass, self.sigma_steer])
        self.lower = np.array([params.accel_min, -params.steer_max])
        self.upper = np.array([params.accel_max, params.steer_max])
        accel_rate = np.inf if self.accel_rate_max is None else RATE_MARGIN * self.accel_rate_max
        self.rate = np.array([accel_rate, RATE_MARGIN * params.steer_rate_max])
        self.weight_vector = np.array(self.weights.as_tuple(), float)
        K, H = self.samples, self.horizon
        self._costs = np.empty(K)
        self._white = np.empty((K, H, 2))
        self._samples = np.empty((K, H, 2))
        self._knots_work = np.empty((K, H + 1, 2))
        self._state_work = np.empty((K, N_STATE))
        self.plan_time: float | None = None
        self.knots: np.ndarray | None = None  # (H+1, 2) nominal knots of the current plan
        self._last_substeps = 1

    def drop_plan(self) -> None:
        self.knots = None
        self.plan_time = None

    def base_info(self) -> dict:
        return {"planned": False, "solve_time_us": math.nan, "plan_time_us": math.nan,
                "ess": math.nan,
                "nominal_cost": math.nan, "min_cost": math.nan,
                "substeps": float(self._last_substeps)}

    def kernel_reference(self, xy: np.ndarray, yaw0: float, s0: float) -> np.ndarray:
        """The reference as the kernel reads it: (H, 8) with cos/sin of the heading appended."""
        reference = self.reference(xy, yaw0, s0)
        return np.ascontiguousarray(
            np.vstack([reference, np.cos(reference[2]), np.sin(reference[2])]).T)

    def kernel_state(self, observation: Observation) -> np.ndarray:
        """The rollout kernel's 9-slot state (enhanced layout) from an observation."""
        full = self.model_state(observation)
        state = np.zeros(N_STATE)
        state[: full.size] = full
        if self.lag_used > 0:
            state[8] = observation.steer
        return state

    def _plan_input(self, time_now: float):
        if self.knots is None:
            return None
        return self.interpolate_knots(self.knots, self.plan_time, self.dt_mppi, time_now)

    def plan_step(self, observation: Observation, s0: float, info: dict):
        due = self.knots is None or observation.time - self.plan_time >= self.solve_period - 1e-9
        if due:
            self.optimize(observation, s0, self.iterations, info)
        return self._plan_input(observation.time)

    def optimize(self, observation: Observation, s0: float | None = None, iterations: int = 1,
                 info: dict | None = None) -> list[float]:
        """Run ``iterations`` MPPI updates from ``observation``; returns the nominal cost
        before each update and, last, the cost of the final nominal (each under that
        iteration's reference)."""
        start, cpu_start = time.perf_counter(), time.process_time()
        info = {} if info is None else info
        if s0 is None:
            s0 = self.tracker.update(observation).s
        H, dt = self.horizon, self.dt_mppi
        state0 = self.kernel_state(observation)
        u0 = self.applied_input(observation, self._plan_input(observation.time))
        speed = max(observation.v_x, 0.1)
        substeps = self.substeps or max(
            1, math.ceil(dt * self.stiffest_rate(speed) / EULER_STABLE_STEP))
        self._last_substeps = substeps
        if self.knots is not None:
            knots = self.shift_knots(self.knots, self.plan_time, dt, observation.time)
            knots[0] = u0
            xy = simulate_knots(state0, knots, self.model_params, self.kind, dt, substeps,
                                self._mass, self.lag_used)[:, :2]
        else:
            xy = self.path_track(s0, observation.v_x, H)
            reference = self.reference(xy, observation.yaw, s0)
            knots = np.vstack([u0, reference[4:6].T])
        history = []
        ess = nominal_cost = min_cost = math.nan
        for _ in range(iterations):
            reference = self.kernel_reference(xy, observation.yaw, s0)
            self.rng.standard_normal(out=self._white)
            previous_threads = numba.get_num_threads()
            if self.threads is not None:
                numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))
            try:
                rollout_costs(state0, u0, np.ascontiguousarray(knots[1:]), self._white, self.sigma,
                              self.noise_correlation, self.lower, self.upper, self.rate, reference,
                              self.weight_vector, self.model_params, self.kind, dt, substeps,
                              self._mass, self.lag_used, self._costs, self._samples,
                              self._knots_work, self._state_work)
            finally:
                numba.set_num_threads(previous_threads)
            weights, _ = normalized_weights(self._costs, self.temperature)
            nominal_cost, min_cost = float(self._costs[0]), float(np.min(self._costs))
            history.append(nominal_cost)
            ess = float(1.0 / np.sum(weights ** 2))
            knots = np.vstack([u0, np.tensordot(weights, self._samples, axes=1)])
            xy = simulate_knots(state0, knots, self.model_params, self.kind, dt, substeps,
                                self._mass, self.lag_used)[:, :2]
        state = np.empty(N_STATE)
        history.append(float(sequence_cost(state0, knots, reference, self.weight_vector,
                                           self.model_params, self.kind, dt, substeps,
                                           self._mass, self.lag_used, state)))
        self.knots = knots
        self.plan_time = observation.time
        elapsed_us = (time.perf_counter() - start) * 1e6
        info.update(planned=True, solve_time_us=elapsed_us, plan_time_us=elapsed_us,
                    plan_cpu_us=(time.process_time() - cpu_start) * 1e6, ess=ess,
                    nominal_cost=nominal_cost, min_cost=min_cost, substeps=float(substeps))
        return history


__all__ = ["EULER_STABLE_STEP", "MPPI", "MppiSettings", "Weights", "normalized_weights",
           "rollout_costs", "sequence_cost"]
