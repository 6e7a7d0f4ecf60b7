"""Nonlinear model predictive control with CasADi (thesis sec. 4.7, eq. 72-73).

The optimal control problem
---------------------------
Direct multiple shooting over ``horizon`` intervals of ``dt_mpc`` seconds
(:class:`~forceinv.control.mpc_problem.MpcProblem`).  The stage state is the
internal model's state (the model's ``STATE`` layout, layers that are switched
off dropped; plus the road-wheel steer angle behind the actuator's first-order
lag when the model has no lag layer of its own) augmented with the two inputs
``u = [a, delta]`` (drive acceleration F / m [m/s^2], steer command [rad]); the
stage control is the input rate ``du/dt``.  The inputs are therefore continuous
and piecewise linear in time (first-order hold): the rate bounds of eq. (73) are
simple bounds on the controls and hold at every instant, not only between knots,
so the plant-rate control loop can apply the plan without ever exceeding
``steer_rate_max``.  Each interval is integrated with RK4 (``substeps`` per
interval, chosen from the fastest tire / lag time constant at the lowest speed
expected on the path unless given).

Cost (eq. 72), summed over the knots k = 1..H (knot 0 is the measured state
and the input being applied now; the last knot weighted ``terminal_weight``
times)::

    q_cte e_k^2 + q_heading (psi_k + beta_k - psi_ref,k)^2 + q_speed (v_x,k - v_ref,k)^2
      + r_accel (a_k - a_ff,k)^2 + r_steer (delta_k - delta_ff,k)^2
      + r_accel_rate (da/dt)_k^2 + r_steer_rate (ddelta/dt)_k^2

The heading term is the *course* error (beta = atan2(v_y, v_x), the body slip
angle): in steady cornering the body points beta away from the tangent, so a
yaw-error term would fight the CTE term and leave a steady offset.

The path frame: the reference is sampled along the path at the *predicted*
arc lengths s_k, obtained from the warm-start trajectory (the previous plan
shifted in time, or the path itself at the first solve) by projecting each
predicted position onto the path tangent; e_k is the signed lateral offset of
the predicted CG from the tangent line at s_k (positive left, as the
benchmark's CTE) and psi_ref,k the unwrapped path heading there.  The input
terms are measured from the steady-state feedforward (a_ff = the speed
profile's acceleration + resistance / m, delta_ff = atan(L kappa) + K_us v_ref^2
kappa with the linear understeer gradient), so ``r_steer`` smooths without
pulling the car off a circle; ``input_reference="zero"`` penalises u itself,
as the thesis writes eq. (72).  The rate terms are per second (Delta u_k / dt_mpc).

Constraints (eq. 73): accel_min <= a <= accel_max (so the drive force stays in
m [accel_min, accel_max]), |delta| <= steer_max, |ddelta/dt| <= steer_rate_max,
optionally |da/dt| <= ``accel_rate_max``, and with ``friction_constraint=True``
a friction ellipse on each axle, (F_x,demand^2 + F_y^2) <= (friction_margin mu F_z)^2,
evaluated from the internal model's tire forces at every knot.

Internal model
--------------
Default ``"dynamic"``: the single track with Fiala tires and longitudinal
load transfer (:mod:`forceinv.vehicle.dynamic`) plus the steering lag state.
It is the cheapest model with tire saturation, and MPPI rolls the same model
out (:mod:`forceinv.control.mppi`).  ``internal_model="enhanced"`` uses the
enhanced bicycle with :data:`DEFAULT_CONFIG` (Pacejka, both load transfers,
drag, lag; roll off), or any ``internal_config``; the remaining mismatch to
an enhanced plant is then only in the parameters.  The model inside the NLP
is the CasADi twin :mod:`forceinv.vehicle.symbolic` with ``smooth=True``
(smooth friction-circle limit; see that module).

Solver
------
``solver="sqp"`` (default): CasADi's ``sqpmethod`` with a Gauss-Newton
Hessian (2 J_r^T W J_r of the weighted residuals, supplied as ``hess_lag``)
and the structure-exploiting interior-point QP solver ``hpipm``,
warm-started with the shifted primal and dual solution; ``"sqp_qrqp"`` is
the same with CasADi's active-set ``qrqp``.  Why: the exact Hessian of the
Lagrangian (second derivatives through four RK4 stages of the tire model) is
most of the work per iteration of an exact-Hessian solver; without it one
SQP iteration costs one Jacobian evaluation and one small QP, and from the
shifted warm start one or two iterations reach the tolerance.  The
exact-Hessian solvers ``fatrop`` (CasADi's structure-exploiting OCP interior
point, ``structure_detection="auto"``) and ``ipopt`` converge to the same
trajectory; ``benchmarks/bench_mpc_mppi.py --solvers`` compares their solve
times.  ``max_iter`` (default 5) caps a solve; an iterate that used the
budget without meeting the tolerance is still applied when it is finite and
its dynamics gaps are below :data:`GAP_TOLERANCE` (the real-time-iteration
idea: one Gauss-Newton step from the shifted solution is a good plan).  The
NLP is built once per (model, parameters, options) and cached for the
process.

Real-time loop
--------------
The controller re-solves every ``solve_period`` seconds (default
``dt_mpc``) and in between applies the plan's input interpolated linearly at
the current time, so it runs at the plant's step without solving at every
step.  Warm start: the previous plan shifted by the elapsed time.

Failures: when the solver's iterate is not finite or does not satisfy the
dynamics (gaps above :data:`GAP_TOLERANCE`), the controller keeps applying
the previous plan (shifted) while at least ``fallback_horizon`` seconds of it
are left (``fallback_reason="previous_plan"``), and otherwise hands over to a
Stanley law (``"stanley"``), as it does below ``min_speed`` (``"low_speed"``:
the tire model is ill-posed at walking pace).  Every emitted command is
rate-limited against the previous one, so fallbacks respect the steer-rate
bound too.  ``info`` carries ``solver_status``, ``solve_time_us`` (the wall
time of the whole re-plan: warm start, reference, NLP solve and unpacking),
``nlp_time_us`` / ``solve_cpu_us`` (wall and CPU time of the NLP solve alone;
all three NaN on steps without a re-plan), ``iterations``, ``solved`` (a
re-plan this step), ``fallback`` (bool), ``fallback_reason``, ``cost`` and
``step_time_us``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from forceinv.control.base import Observation, register
from forceinv.control.mpc_problem import MpcProblem
from forceinv.control.mpc_settings import INPUT_REFERENCES, SOLVERS, MpcSettings, Weights
from forceinv.control.receding_horizon import (
    DEFAULT_CONFIG,
    RecedingHorizonController,
    unwrap_to,
)
from forceinv.control.settings import Settings
from forceinv.params import VehicleParams
from forceinv.vehicle.parameter_vector import ModelConfig

RK4_STABLE_STEP = 2.0
"""Largest |lambda| h kept inside one RK4 step when ``substeps`` is chosen (RK4 is stable to
2.78)."""
GAP_TOLERANCE = 0.05
"""An unconverged iterate (iteration budget spent) is still applied when it is finite and its
dynamics gaps stay below this (state units: m, rad, m/s, rad/s): the real-time-iteration idea."""
_CACHE: dict = {}


@register("mpc")
class MPC(RecedingHorizonController):
    """Nonlinear MPC (eq. 72-73), CasADi multiple shooting + RK4; see the module docstring.

    Options (fields of :class:`MpcSettings` and :class:`Weights`, also accepted as flat
    keywords, e.g. ``make("mpc", horizon=25, q_cte=5.0)``):

    - ``horizon`` (10) knots, ``dt_mpc`` (0.05 s) between them;
      ``solve_period`` (None = ``dt_mpc``) seconds between re-solves
      (the plan's inputs are interpolated in between);
    - ``internal_model`` (``"dynamic"``; also ``"enhanced"``, ``"kinematic"``,
      ``"kinematic_friction"``), ``internal_params`` (VehicleParams the
      controller believes, default the plant's), ``internal_config``
      (ModelConfig of the enhanced model, default :data:`DEFAULT_CONFIG`:
      all layers but roll), ``actuator_lag`` (None: the believed
      ``steer_lag`` as a first-order state for models without a lag layer;
      0 disables);
    - ``solver`` (``"sqp"`` Gauss-Newton SQP + hpipm, ``"sqp_qrqp"`` the
      same with qrqp, ``"fatrop"`` and ``"ipopt"`` with the exact Hessian),
      ``max_iter`` (5), ``tol`` (1e-4);
    - weights ``q_cte`` (20 1/m^2), ``q_heading`` (10 1/rad^2, on the course
      error), ``q_speed`` (2 s^2/m^2), ``r_accel`` (0.01 s^4/m^2), ``r_steer``
      (1 1/rad^2), ``r_accel_rate`` (0.01), ``r_steer_rate`` (1 s^2/rad^2),
      ``terminal_weight`` (5); ``input_reference`` (``"feedforward"`` or
      ``"zero"``);
    - ``friction_constraint`` (False), ``friction_margin`` (1.0 = full mu),
      ``accel_rate_max`` (None: unbounded jerk);
    - ``substeps`` (None: from the tire time constant at the path's lowest
      reference speed), ``min_speed`` (0.7 m/s: Stanley below it),
      ``fallback_horizon`` (0.15 s).

    Parameters
    ----------
    weights : Weights, optional
        Cost weights of eq. (72) (default: ``Weights()``).
    settings : MpcSettings, optional
        Horizon, solver and fallback options (default: ``MpcSettings()``).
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
                                                      "settings": MpcSettings()}
    """Constructor keyword -> default settings object (their flat options are accepted too)."""

    def __init__(self, weights: Weights | None = None, settings: MpcSettings | None = None,
                 internal_model: str = "dynamic", internal_params: VehicleParams | None = None,
                 internal_config: ModelConfig | None = DEFAULT_CONFIG, **options):
        settings = self._setup_common({"weights": weights, "settings": settings, **options},
                                      internal_model, internal_params, internal_config,
                                      "dt_mpc")
        self.horizon = settings.horizon
        self.dt_mpc = settings.dt_mpc
        self.solver_name = settings.solver
        self.max_iter = settings.max_iter
        self.tol = settings.tol
        self.friction_constraint = settings.friction_constraint
        self.friction_margin = settings.friction_margin
        self.fallback_horizon = settings.fallback_horizon

    def reset(self, path, params) -> None:
        super().reset(path, params)
        substeps = self.substeps
        if substeps is None:
            design_speed = max(self.min_speed, 0.8 * float(np.min(path.v_ref)), 0.5)
            stiffest = self.stiffest_rate(design_speed)
            substeps = max(1, math.ceil(self.dt_mpc * stiffest / RK4_STABLE_STEP))
        self.substeps_used = substeps
        # The NLP bounds are the car's actuator limits.
        limits = {"accel_min": params.accel_min, "accel_max": params.accel_max,
                  "steer_max": params.steer_max, "steer_rate_max": params.steer_rate_max}
        self.problem: MpcProblem = self._problem(limits, substeps)
        self.plan: _Plan | None = None
        self._solve_failed = False
        self._last_status = "not_solved"

    def _problem(self, limits: dict, substeps: int) -> MpcProblem:
        """The NLP for these options, built once per process and cached."""
        key = (self.internal_model_name, self.model_params.tobytes(),
               tuple(sorted(limits.items())), self.horizon, self.dt_mpc, substeps, self.weights,
               self.solver_name, self.max_iter, self.tol, self.friction_constraint,
               self.friction_margin, self.accel_rate_max, self.lag_used)
        if key not in _CACHE:
            start = time.perf_counter()
            problem = MpcProblem(self.model, self.model_params, limits, self.horizon, self.dt_mpc,
                                 substeps, self.weights, self.solver_name, self.max_iter, self.tol,
                                 self.friction_constraint, self.friction_margin,
                                 self.accel_rate_max, self.lag_used)
            problem.build_time = time.perf_counter() - start
            _CACHE[key] = problem
        return _CACHE[key]

    def drop_plan(self) -> None:
        self.plan = None

    def base_info(self) -> dict:
        return {"solved": False, "solve_time_us": math.nan, "nlp_time_us": math.nan,
                "solve_cpu_us": math.nan, "iterations": math.nan,
                "solver_status": self._last_status, "cost": math.nan,
                "substeps": float(self.substeps_used)}

    def _plan_input(self, time_now: float):
        if self.plan is None:
            return None
        return self.interpolate_knots(self.plan.Z[:, -2:], self.plan.time, self.problem.dt,
                                      time_now)

    def plan_step(self, observation: Observation, s0: float, info: dict):
        due = self.plan is None or observation.time - self.plan.time >= self.solve_period - 1e-9
        if due:
            start = time.perf_counter()
            self._solve(observation, s0, info)
            info["solve_time_us"] = (time.perf_counter() - start) * 1e6
        if self.plan is not None:
            age = observation.time - self.plan.time
            length = self.problem.dt * self.problem.horizon
            # A plan is used to its end while re-solves succeed; after a failed re-solve only
            # while at least fallback_horizon of it is left.
            if age > length or (self._solve_failed and age > length - self.fallback_horizon):
                self.plan = None
        if self.plan is None:
            info.update(fallback=True, fallback_reason="stanley")
            return None
        return self._plan_input(observation.time)

    def _guess(self, time_now: float, z0: np.ndarray, s0: float) -> tuple[np.ndarray, np.ndarray]:
        """Warm start: the previous plan shifted to the new knot times, or the path at the
        first solve."""
        problem = self.problem
        H, nz, n_model = problem.horizon, problem.nz, problem.n_model
        if self.plan is None:
            Z = np.tile(z0, (H + 1, 1))
            xy = self.path_track(s0, z0[3], H)
            Z[:, 0], Z[:, 1] = xy[:, 0], xy[:, 1]
            ahead = s0 + max(z0[3], 0.5) * problem.dt * np.arange(H + 1)
            Z[:, 2] = unwrap_to(self.path.at(ahead).heading, z0[2])
            Z[0] = z0
            return Z, np.zeros((H, 2))
        old = self.plan.Z
        Z = self.shift_knots(old, self.plan.time, problem.dt, time_now)
        old_t_end = self.plan.time + problem.dt * H
        new_t = time_now + problem.dt * np.arange(H + 1)
        beyond = new_t > old_t_end
        if np.any(beyond):  # states continue at the plan's last rate, inputs are held
            slope = (old[H] - old[H - 1]) / problem.dt if H >= 1 else np.zeros(nz)
            extra = (new_t[beyond] - old_t_end)[:, None]
            Z[beyond, :n_model] = old[H, :n_model] + extra * slope[:n_model]
        # Re-anchor on the measurement: move the guess by the prediction error at knot 0,
        # fading out.
        fade = np.linspace(1.0, 0.0, H + 1)[:, None]
        Z[:, :n_model] += (z0[:n_model] - Z[0, :n_model])[None, :] * fade
        Z[0] = z0
        return Z, np.diff(Z[:, n_model:], axis=0) / problem.dt

    def _solve(self, observation: Observation, s0: float, info: dict) -> None:
        problem = self.problem
        applied = self.applied_input(observation, self._plan_input(observation.time))
        measured = self.model_state(observation)[problem.states]
        if problem.actuator_lag > 0:
            measured = np.append(measured, observation.steer)
        z0 = np.concatenate([measured, applied])
        Z, V = self._guess(observation.time, z0, s0)
        lam_x = lam_g = None
        warm_duals = self.plan is not None and self.plan.lam_x is not None
        if self.solver_name.startswith("sqp") and warm_duals:
            shift = int(round((observation.time - self.plan.time) / problem.dt))
            lam_x = np.roll(self.plan.lam_x, -shift * problem.stride)
            lam_g = np.roll(self.plan.lam_g, -shift * (len(self.plan.lam_g) // problem.horizon))
        reference = self.reference(Z[:, :2], z0[2], s0)
        try:
            result = problem.solve(z0, reference, problem.pack(Z, V), lam_x, lam_g)
        except RuntimeError as exc:  # pragma: no cover - CasADi raises only on internal errors
            result = {"w": np.full(problem.n_w, np.nan), "success": False,
                      "status": f"error: {exc}", "iterations": -1, "time": 0.0, "gap": math.inf,
                      "cost": math.nan, "lam_x": None, "lam_g": None}
        w = result["w"]
        usable = bool(np.all(np.isfinite(w))) and (result["success"]
                                                   or result["gap"] < GAP_TOLERANCE)
        self._last_status = result["status"]
        info.update(solved=True, nlp_time_us=result["time"] * 1e6,
                    solve_cpu_us=result.get("cpu_time", math.nan) * 1e6,
                    iterations=float(result["iterations"]),
                    solver_status=result["status"], cost=result["cost"], gap=result["gap"],
                    solver_success=result["success"])
        self._solve_failed = not usable
        if not usable:
            info["fallback_reason"] = "previous_plan"  # keep applying the old plan while it lasts
            info["fallback"] = True
            return
        Z_new, _ = problem.unpack(w)
        Z_new[:, -2:] = np.array([self.clip_input(a, d) for a, d in Z_new[:, -2:]])
        Z_new[0, -2:] = z0[-2:]
        self.plan = _Plan(observation.time, Z_new, result["lam_x"], result["lam_g"])
        info["predicted_cte"] = float(-math.sin(reference[2, 0]) * (Z_new[1, 0] - reference[0, 0])
                                      + math.cos(reference[2, 0]) * (Z_new[1, 1] - reference[1, 0]))


@dataclass
class _Plan:
    """A solved plan: when it starts, its knots (H+1, nz: model states then accel, steer)
    and the multipliers for the next warm start."""

    time: float
    Z: np.ndarray
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None


__all__ = ["DEFAULT_CONFIG", "GAP_TOLERANCE", "INPUT_REFERENCES", "MPC", "MpcProblem",
           "MpcSettings", "SOLVERS", "Weights", "unwrap_to"]
