"""Nonlinear model predictive control with CasADi (thesis sec. 4.7, eq. 72-73).

The optimal control problem
---------------------------
Direct multiple shooting over ``horizon`` intervals of ``dt_mpc`` seconds.
The stage state is the internal model's state (the model's ``STATE`` layout,
layers that are switched off dropped; plus the road-wheel steer angle behind
the actuator's first-order lag when the model has no lag layer of its own)
augmented with the two inputs ``u = [a, delta]`` (drive acceleration F / m
[m/s^2], steer command [rad]); the stage control is the input rate ``du/dt``.
The inputs are therefore continuous and piecewise linear in time
(first-order hold): the rate bounds of eq. (73) are simple bounds on the
controls and hold at every instant, not only between knots, which is what
lets the 4 ms control loop apply the plan without ever exceeding
``steer_rate_max``.  Each interval is integrated with RK4 (``substeps`` per
interval, chosen from the fastest tire / lag time constant at the lowest
speed expected on the path unless given).

Cost (eq. 72), summed over the knots k = 1..H (knot 0 is the measured state
and the input being applied now; the last knot weighted ``terminal_weight``
times)::

    q_cte e_k^2 + q_heading (psi_k + beta_k - psi_ref,k)^2 + q_speed (v_x,k - v_ref,k)^2
      + r_accel (a_k - a_ff,k)^2 + r_steer (delta_k - delta_ff,k)^2
      + r_accel_rate (da/dt)_k^2 + r_steer_rate (ddelta/dt)_k^2

The heading term is the *course* error (beta = atan2(v_y, v_x), the body slip
angle): in steady cornering the body points beta away from the tangent, so a
yaw-error term would fight the CTE term and leave a steady offset (1 cm on a
25 m circle at 5 m/s, measured; 0.3 mm with the course error).

The path frame: the reference is sampled along the path at the *predicted*
arc lengths s_k, obtained from the warm-start trajectory (the previous plan
shifted in time, or the path itself at the first solve) by projecting each
predicted position onto the path tangent; e_k is the signed lateral offset of
the predicted CG from the tangent line at s_k (positive left, as the
benchmark's CTE) and psi_ref,k the unwrapped path heading there.  The input
terms are measured from the steady-state feedforward (a_ff = the speed
profile's acceleration + drag / m, delta_ff = atan(L kappa) + K_us v_ref^2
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
load transfer (:mod:`forceinv.vehicle.dynamic`) plus the steering lag state
(9 NLP states with the inputs).  It is the cheapest model with tire
saturation, and MPPI must roll the same model out 12 500 times per plan (see
:mod:`forceinv.control.mppi`).  ``internal_model="enhanced"`` uses the
enhanced bicycle with :data:`DEFAULT_CONFIG` (Pacejka, both load transfers,
drag, lag; roll off), or any ``internal_config``.  Measured on the enhanced
plant (H = 10, circle R 16.3 m at 7 m/s): RMS CTE 6.1 mm with "dynamic" and
0.8 mm with "enhanced" (the difference is the model mismatch: Fiala vs
Pacejka, no lateral load transfer, no drag), median solve 1.5-1.9 ms vs
2.0-2.5 ms.
The model inside the NLP is :mod:`forceinv.control.mpc_model` with
``smooth=True`` (smooth friction-circle limit; see that module).

Solver
------
``solver="sqp"`` (default): CasADi's ``sqpmethod`` with a Gauss-Newton
Hessian (2 J_r^T W J_r of the weighted residuals, supplied as ``hess_lag``)
and the structure-exploiting interior-point QP solver ``hpipm``,
warm-started with the shifted primal and dual solution; ``"sqp_qrqp"`` is
the same with CasADi's active-set ``qrqp``.  Why: the exact Hessian of the
Lagrangian (second derivatives through four RK4 stages of the tire model) is
~90 % of the work per iteration of an exact-Hessian solver; without it one
SQP iteration costs one Jacobian evaluation and one small QP, and from the
shifted warm start one or two iterations reach the tolerance.  Measured on
this 2-core machine (circle at 7 m/s, H = 10, 193 solves, machine shared with
other jobs; two runs): Gauss-Newton SQP 1.4-1.7 ms median per solve with
hpipm, 1.7-2.0 ms with qrqp (1 iteration); exact-Hessian ``fatrop``
(CasADi's structure-exploiting OCP interior point,
``structure_detection="auto"``) 5.5-5.7 ms (3 iterations) and ``ipopt``
7.1-8.0 ms (2 iterations), all four converging to the same trajectory.
H = 25 doubles to triples the Gauss-Newton solve (2.5-3.9 ms median).
``benchmarks/bench_mpc_mppi.py --solvers`` reproduces the comparison.
``max_iter`` (default 5) caps a solve; an iterate that used the
budget without meeting the tolerance is still applied when it is finite and
its dynamics gaps are below :data:`GAP_TOLERANCE` (the real-time-iteration
idea: one Gauss-Newton step from the shifted solution is a good plan).  The
NLP is built once per (model, parameters, options) and cached for the
process (0.2-0.6 s per build).

Real-time loop
--------------
The controller re-solves every ``solve_period`` seconds (default
``dt_mpc``) and in between applies the plan's input interpolated linearly at
the current time, so it runs at the plant's 4 ms step without solving at
every step.  Warm start: the previous plan shifted by the elapsed time.

Failures: when the solver's iterate is not finite or does not satisfy the
dynamics (gaps above :data:`GAP_TOLERANCE`), the controller keeps applying the previous plan (shifted) while
at least ``fallback_horizon`` seconds of it are left (``fallback_reason=
"previous_plan"``), and otherwise hands over to a Stanley law
(``"stanley"``), as it does below ``min_speed`` (``"low_speed"``: the tire
model is ill-posed at walking pace).  Every emitted command is rate-limited
against the previous one, so fallbacks respect the steer-rate bound too.
``info`` carries ``solver_status``, ``solve_time_us`` / ``solve_cpu_us``
(NaN on steps without a solve), ``iterations``, ``solved``, ``fallback``
(bool), ``fallback_reason``, ``cost`` and ``step_time_us``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from forceinv.control import mpc_model
from forceinv.control.base import Command, Controller, Observation, check_number, make, register
from forceinv.control.model_state import ModelStateBuilder
from forceinv.control.inverse_base import INTERNAL_MODELS
from forceinv.control.inverse_base import internal_model as internal_model_pair
from forceinv.control.tracking import PathTracker
from forceinv.params import VehicleParams
from forceinv.vehicle import enhanced, kinematic_body, planar
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.parameter_vector import ModelConfig

SOLVERS = ("sqp", "sqp_qrqp", "fatrop", "ipopt")
INPUT_REFERENCES = ("feedforward", "zero")
DEFAULT_CONFIG = ModelConfig(roll=False)
"""The MPC's enhanced model: Pacejka tires, longitudinal and quasi-static lateral load transfer
(eq. 16, 49), aero drag and the steering lag; the roll layer off (its two states cost ~30 % of
the solve time and act only through the load transfer, whose steady state eq. 49 keeps)."""
RK4_STABLE_STEP = 2.0
"""Largest |lambda| h kept inside one RK4 step when ``substeps`` is chosen (RK4 is stable to 2.78)."""
RATE_MARGIN = 0.999
"""The NLP's rate bound is this share of the vehicle's, so rounding never puts a command over it."""
GAP_TOLERANCE = 0.05
"""An unconverged iterate (iteration budget spent) is still applied when it is finite and its
dynamics gaps stay below this (state units: m, rad, m/s, rad/s): the real-time-iteration idea."""
_CACHE: dict = {}


def resolve_internal_model(name: str, params: VehicleParams, config: ModelConfig | None = None):
    """(model module, packed parameters) for an internal-model name (``config`` for ``enhanced``)."""
    if name not in INTERNAL_MODELS:
        raise ValueError(f"unknown internal model {name!r}; choose one of {', '.join(INTERNAL_MODELS)}")
    if name == "enhanced" and config is not None:
        return enhanced, enhanced.pack(params, config)
    return internal_model_pair(name, params)


def active_states(module, p) -> list[int]:
    """Indices of the model's states the NLP keeps (roll and lag states only when those layers are on)."""
    states = list(range(6))
    if module is enhanced:
        if p[pv.P_ROLL] > 0.5:
            states += [enhanced.ROLL, enhanced.ROLL_RATE]
        if p[pv.P_LAG] > 0.5:
            states.append(enhanced.STEER)
    return states


def tire_time_constant_rate(module, p, speed: float) -> float:
    """The fastest eigenvalue magnitude [1/s] of the internal model at ``speed`` (for RK4 step sizing)."""
    speed = max(speed, 0.1)
    rates = [1.0 / planar.LOW_SPEED_RELAXATION]
    if module is not kinematic_body:
        m, iz = p[pv.P_MASS], p[pv.P_YAW_INERTIA]
        cf, cr = p[pv.P_STIFFNESS_FRONT], p[pv.P_STIFFNESS_REAR]
        a, b = p[pv.P_CG_TO_FRONT], p[pv.P_CG_TO_REAR]
        rates += [(cf + cr) / (m * speed), (a * a * cf + b * b * cr) / (iz * speed)]
    if module is enhanced and p[pv.P_LAG] > 0.5:
        rates.append(1.0 / p[pv.P_STEER_LAG])
    if module is enhanced and p[pv.P_ROLL] > 0.5:
        rates.append(math.sqrt(abs(p[pv.P_ROLL_STIFFNESS] - p[pv.P_MASS] * p[pv.P_GRAVITY] * p[pv.P_CG_HEIGHT])
                               / p[pv.P_ROLL_INERTIA]) + p[pv.P_ROLL_DAMPING] / p[pv.P_ROLL_INERTIA])
    return max(rates)


@dataclass(frozen=True)
class Weights:
    """Cost weights of eq. (72) (see the module docstring for the terms)."""

    cte: float = 20.0
    heading: float = 10.0
    speed: float = 2.0
    accel: float = 0.01
    steer: float = 1.0
    accel_rate: float = 0.01
    steer_rate: float = 1.0
    terminal: float = 5.0

    @classmethod
    def checked(cls, q_cte, q_heading, q_speed, r_accel, r_steer, r_accel_rate, r_steer_rate,
                terminal_weight) -> "Weights":
        """Weights from the controllers' option names, each checked finite and >= 0."""
        values = {"q_cte": q_cte, "q_heading": q_heading, "q_speed": q_speed, "r_accel": r_accel,
                  "r_steer": r_steer, "r_accel_rate": r_accel_rate, "r_steer_rate": r_steer_rate,
                  "terminal_weight": terminal_weight}
        return cls(*(check_number(name, value) for name, value in values.items()))


class MpcProblem:
    """The multiple-shooting NLP for one (model, parameters, options), built once."""

    def __init__(self, module, p: np.ndarray, limits: dict, horizon: int, dt: float, substeps: int,
                 weights: Weights, solver: str, max_iter: int, tol: float, friction_constraint: bool,
                 friction_margin: float, accel_rate_max: float | None, actuator_lag: float = 0.0):
        self.module, self.p = module, p
        self.horizon, self.dt, self.substeps = horizon, dt, substeps
        self.solver_name = solver
        self.states = active_states(module, p)
        self.actuator_lag = actuator_lag
        self.n_model = len(self.states) + (1 if actuator_lag > 0 else 0)  # + the road-wheel steer state
        self.nz = self.n_model + 2  # model states + (accel, steer command)
        self.nv = 2
        self.friction = friction_constraint and module is not kinematic_body
        n_full = len(module.STATE)
        mass = p[pv.P_MASS]

        # Augmented continuous dynamics dz/dt = [f(x, [m a, delta]); da/dt; ddelta/dt].
        z = ca.SX.sym("z", self.nz)
        v = ca.SX.sym("v", self.nv)
        full = [0.0] * n_full
        for slot, index in enumerate(self.states):
            full[index] = z[slot]
        full_state = ca.vertcat(*full)
        steer_command = z[self.n_model + 1]
        road_steer = z[self.n_model - 1] if actuator_lag > 0 else steer_command
        command = ca.vertcat(mass * z[self.n_model], road_steer)
        rates = mpc_model.derivatives(module, full_state, command, p, smooth=True)
        rows = [rates[i] for i in self.states]
        if actuator_lag > 0:
            rows.append((steer_command - road_steer) / actuator_lag)
        z_dot = ca.vertcat(*rows, v[0], v[1])
        f_aug = ca.Function("f_aug", [z, v], [z_dot])
        h = dt / substeps
        z_end = z
        for _ in range(substeps):
            k1 = f_aug(z_end, v)
            k2 = f_aug(z_end + 0.5 * h * k1, v)
            k3 = f_aug(z_end + 0.5 * h * k2, v)
            k4 = f_aug(z_end + h * k3, v)
            z_end = z_end + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        step = ca.Function("step", [z, v], [z_end])
        if self.friction:
            forces = mpc_model.axle_forces(module, full_state, command, p, smooth=True)
            mu = p[pv.P_MU] * friction_margin
            usage = ca.vertcat(
                (forces["fx_front_demand"] ** 2 + forces["fy_front"] ** 2) / (mu * forces["fz_front"]) ** 2,
                (forces["fx_rear_demand"] ** 2 + forces["fy_rear"] ** 2) / (mu * forces["fz_rear"]) ** 2)
            friction_usage = ca.Function("friction_usage", [z], [usage])
            self.friction_usage = friction_usage  # (z) -> (front, rear) usage of the friction ellipse

        # Decision vector w = [z_0, v_0, z_1, v_1, ..., z_H] (stage-wise, as fatrop wants).
        H = horizon
        Z = [ca.SX.sym(f"z{k}", self.nz) for k in range(H + 1)]
        V = [ca.SX.sym(f"v{k}", self.nv) for k in range(H)]
        ref = ca.SX.sym("ref", 6, H)  # x, y, heading, v_ref, a_ff, steer_ff at knots 1..H
        w, g, equality = [], [], []
        lbw, ubw, lbg, ubg = [], [], [], []
        inf = np.inf
        accel_bounds = (limits["accel_min"], limits["accel_max"])
        steer_max = limits["steer_max"]
        rate_steer = RATE_MARGIN * limits["steer_rate_max"]
        rate_accel = inf if accel_rate_max is None else RATE_MARGIN * accel_rate_max
        residuals, residual_weights = [], []  # cost = sum_i weight_i residual_i^2

        def add(residual, weight):
            residuals.append(residual)
            residual_weights.append(weight)

        ix, iy, iyaw, ivx = 0, 1, 2, 3
        ia, isteer = self.n_model, self.n_model + 1
        # Stage k: variables z_k, v_k; constraints gap_k (z_{k+1} - F(z_k, v_k) = 0), then the
        # friction ellipse at z_k (the order fatrop's structure detection expects).
        for k in range(H + 1):
            w.append(Z[k])
            if k == 0:  # fixed to the measurement by equal bounds (set per solve)
                lbw += [0.0] * self.nz
                ubw += [0.0] * self.nz
            else:
                lbw += [-inf] * self.n_model + [accel_bounds[0], -steer_max]
                ubw += [inf] * self.n_model + [accel_bounds[1], steer_max]
                column = ref[:, k - 1]
                x_ref, y_ref, heading_ref, v_ref, a_ff, steer_ff = (column[i] for i in range(6))
                cte = -ca.sin(heading_ref) * (Z[k][ix] - x_ref) + ca.cos(heading_ref) * (Z[k][iy] - y_ref)
                # Course (velocity direction) error: in steady cornering the body points
                # beta = atan(v_y / v_x) away from the tangent, so a yaw error would fight the CTE.
                course = Z[k][iyaw] + ca.atan2(Z[k][ivx + 1], Z[k][ivx])
                scale = weights.terminal if k == H else 1.0
                add(cte, scale * weights.cte)
                add(course - heading_ref, scale * weights.heading)
                add(Z[k][ivx] - v_ref, scale * weights.speed)
                add(Z[k][ia] - a_ff, scale * weights.accel)
                add(Z[k][isteer] - steer_ff, scale * weights.steer)
            if k < H:
                w.append(V[k])
                lbw += [-rate_accel, -rate_steer]
                ubw += [rate_accel, rate_steer]
                add(V[k][0], weights.accel_rate)
                add(V[k][1], weights.steer_rate)
                g.append(Z[k + 1] - step(Z[k], V[k]))
                lbg += [0.0] * self.nz
                ubg += [0.0] * self.nz
                equality += [True] * self.nz
            if self.friction and k > 0:
                g.append(friction_usage(Z[k]))
                lbg += [-inf, -inf]
                ubg += [1.0, 1.0]
                equality += [False, False]
        self.lbw, self.ubw = np.array(lbw, float), np.array(ubw, float)
        self.lbg, self.ubg = np.array(lbg, float), np.array(ubg, float)
        self.equality = np.array(equality, bool)
        self.n_w = self.lbw.size
        self.stride = self.nz + self.nv
        w_all, g_all, p_all = ca.vertcat(*w), ca.vertcat(*g), ca.vec(ref)
        residual = ca.vertcat(*residuals)
        residual_weight = ca.DM(residual_weights)
        cost = ca.sum1(residual_weight * residual ** 2)
        nlp = {"x": w_all, "p": p_all, "f": cost, "g": g_all}
        if solver == "fatrop":
            options = {"structure_detection": "auto", "equality": [bool(e) for e in equality],
                       "expand": True, "print_time": False, "error_on_fail": False,
                       "fatrop": {"print_level": 0, "max_iter": max_iter, "tol": tol, "mu_init": 1e-2}}
            self.solver = ca.nlpsol("mpc", "fatrop", nlp, options)
        elif solver == "ipopt":
            options = {"expand": True, "print_time": False, "error_on_fail": False,
                       "ipopt": {"print_level": 0, "sb": "yes", "max_iter": max_iter, "tol": tol,
                                 "warm_start_init_point": "yes", "mu_init": 1e-3,
                                 "warm_start_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6}}
            self.solver = ca.nlpsol("mpc", "ipopt", nlp, options)
        elif solver in ("sqp", "sqp_qrqp"):
            # Gauss-Newton SQP: the cost is a weighted sum of squared residuals r(w), so
            # 2 J_r^T W J_r is a positive semidefinite Hessian that needs first derivatives
            # only; the constraints' curvature (second derivatives of the RK4 dynamics, 90 %
            # of an exact-Hessian evaluation) is left out.
            lam_f = ca.SX.sym("lam_f")
            lam_g = ca.SX.sym("lam_g", g_all.numel())
            jacobian = ca.jacobian(residual, w_all)
            hessian = 2.0 * ca.mtimes(jacobian.T, ca.mtimes(ca.diag(residual_weight), jacobian))
            hess_lag = ca.Function("nlp_hess_l", [w_all, p_all, lam_f, lam_g], [lam_f * hessian],
                                   ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
            qp = {"sqp": "hpipm", "sqp_qrqp": "qrqp"}[solver]
            qp_options = {"error_on_fail": False}
            if qp == "qrqp":
                qp_options.update(print_iter=False, print_header=False, print_info=False)
            elif qp == "hpipm":
                qp_options.update(hpipm={"iter_max": 50, "warm_start": 1})
            options = {"expand": True, "print_time": False, "error_on_fail": False, "qpsol": qp,
                       "qpsol_options": qp_options, "max_iter": max_iter, "tol_pr": tol, "tol_du": tol,
                       "print_header": False, "print_iteration": False, "print_status": False,
                       "hess_lag": hess_lag}
            self.solver = ca.nlpsol("mpc", "sqpmethod", nlp, options)
        else:
            raise ValueError(f"unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}")
        self.step_function = step

    # Index helpers into w.
    def z_slice(self, k: int) -> slice:
        start = k * self.stride
        return slice(start, start + self.nz)

    def v_slice(self, k: int) -> slice:
        start = k * self.stride + self.nz
        return slice(start, start + self.nv)

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Z (H+1, nz), V (H, nv)) from a decision vector."""
        Z = np.stack([w[self.z_slice(k)] for k in range(self.horizon + 1)])
        V = np.stack([w[self.v_slice(k)] for k in range(self.horizon)])
        return Z, V

    def pack(self, Z: np.ndarray, V: np.ndarray) -> np.ndarray:
        w = np.empty(self.n_w)
        for k in range(self.horizon + 1):
            w[self.z_slice(k)] = Z[k]
            if k < self.horizon:
                w[self.v_slice(k)] = V[k]
        return w

    def solve(self, z0: np.ndarray, reference: np.ndarray, w_guess: np.ndarray,
              lam_x: np.ndarray | None = None, lam_g: np.ndarray | None = None) -> dict:
        lbw, ubw = self.lbw.copy(), self.ubw.copy()
        lbw[: self.nz] = z0
        ubw[: self.nz] = z0
        w_guess = np.clip(w_guess, lbw, ubw)
        args = {"x0": w_guess, "p": reference.reshape(-1, order="F"), "lbx": lbw, "ubx": ubw,
                "lbg": self.lbg, "ubg": self.ubg}
        if lam_x is not None and lam_g is not None:
            args["lam_x0"], args["lam_g0"] = lam_x, lam_g
        start, cpu_start = time.perf_counter(), time.process_time()
        result = self.solver(**args)
        elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        stats = self.solver.stats()
        w = np.asarray(result["x"]).ravel()
        g = np.asarray(result["g"]).ravel()
        gap = float(np.max(np.abs(g[self.equality]))) if g.size else 0.0
        return {"w": w, "lam_x": np.asarray(result["lam_x"]).ravel(), "lam_g": np.asarray(result["lam_g"]).ravel(),
                "cost": float(result["f"]), "success": bool(stats.get("success", False)),
                "status": str(stats.get("return_status", "unknown")), "iterations": int(stats.get("iter_count", -1)),
                "time": elapsed, "cpu_time": cpu, "gap": gap}


@dataclass
class _Plan:
    time: float
    Z: np.ndarray  # (H+1, nz) knots: model states then (accel, steer)
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None


def unwrap_to(heading, anchor: float) -> np.ndarray:
    """Unwrapped headings whose first value lies within pi of ``anchor``."""
    heading = np.unwrap(np.asarray(heading, float))
    return heading + 2.0 * math.pi * np.round((anchor - heading[0]) / (2.0 * math.pi))


class RecedingHorizonController(Controller):
    """What MPC and MPPI share: internal model, path-frame reference, fallback, rate-limited output.

    Subclasses implement :meth:`plan_step` (re-plan when due and return the
    (accel, steer) to apply now, or None to fall back).
    """

    uses_internal_model = True

    def _setup_common(self, internal_model, internal_params, internal_config, weights: Weights, input_reference,
                      accel_rate_max, actuator_lag, min_speed, solve_period, dt):
        if internal_model not in INTERNAL_MODELS:
            raise ValueError(f"unknown internal model {internal_model!r}; choose one of {', '.join(INTERNAL_MODELS)}")
        if internal_params is not None and not isinstance(internal_params, VehicleParams):
            raise ValueError("internal_params must be VehicleParams")
        if internal_config is not None and not isinstance(internal_config, ModelConfig):
            raise ValueError("internal_config must be a ModelConfig")
        if input_reference not in INPUT_REFERENCES:
            raise ValueError(f"invalid input_reference={input_reference!r}: choose one of "
                             f"{', '.join(INPUT_REFERENCES)}")
        self.internal_model_name = internal_model
        self.internal_params = internal_params
        self.internal_config = internal_config
        self.weights = weights
        self.input_reference = input_reference
        self.accel_rate_max = None if accel_rate_max is None else check_number("accel_rate_max", accel_rate_max, 0.0,
                                                                         strict=True)
        self.actuator_lag = None if actuator_lag is None else check_number("actuator_lag", actuator_lag)
        self.min_speed = check_number("min_speed", min_speed)
        self.dt = check_number("dt", dt, 0.0, strict=True)
        self.solve_period = self.dt if solve_period is None else check_number("solve_period", solve_period, 0.0)

    def reset(self, path, params) -> None:
        super().reset(path, params)
        believed = self.internal_params or params
        self.believed = believed
        self.model, self.model_params = resolve_internal_model(self.internal_model_name, believed,
                                                               self.internal_config)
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
        """planar.resistance_force of the internal model, vectorised."""
        p = self.model_params
        force = np.zeros_like(v_x)
        if p[pv.P_AERO] > 0.5:
            force += p[pv.P_DRAG_FACTOR] * v_x * np.abs(v_x)
        if p[pv.P_ROLLING_RESISTANCE] > 0.0:
            force += (p[pv.P_ROLLING_RESISTANCE] * p[pv.P_MASS] * p[pv.P_GRAVITY]
                      * np.tanh(v_x / planar.ROLLING_RESISTANCE_SPEED))
        return force

    def stiffest_rate(self, speed: float) -> float:
        """Fastest eigenvalue magnitude [1/s] of the internal model (with its lag) at ``speed``."""
        rate = tire_time_constant_rate(self.model, self.model_params, speed)
        if self.lag_used > 0:
            rate = max(rate, 1.0 / self.lag_used)
        return rate

    def clip_input(self, accel: float, steer: float) -> np.ndarray:
        p = self.params
        return np.array([min(max(accel, p.accel_min), p.accel_max), min(max(steer, -p.steer_max), p.steer_max)])

    def applied_input(self, observation: Observation, planned) -> np.ndarray:
        """The (accel, steer) being applied now: the plan's, else the last command, else a coasting guess."""
        if planned is not None:
            return self.clip_input(*planned)
        if self._last_time is None:
            drag = planar.resistance_force(observation.v_x, self.model_params) / self._mass
            return self.clip_input(drag, observation.steer)
        return self.clip_input(self._last_command.drive_force / self._mass, self._last_command.steer)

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
        return np.mod(s, self.path.length) if self.path.closed else np.clip(s, 0.0, self.path.length)

    def path_track(self, s0: float, speed: float, horizon: int) -> np.ndarray:
        """(H+1, 2) CG positions driving the path from s0 at ``speed`` (first-plan guess)."""
        s = s0 + max(speed, 0.5) * self.dt * np.arange(horizon + 1)
        point = self.path.at(s)
        return np.column_stack([point.x, point.y])

    @staticmethod
    def interpolate_knots(knots: np.ndarray, plan_time: float, dt: float, time_now: float) -> np.ndarray:
        """Inputs (2,) of a knot sequence (H+1, 2) starting at ``plan_time`` (linear, held after the end)."""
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
        return np.column_stack([np.interp(new_t, old_t, knots[:, j]) for j in range(knots.shape[1])])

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
        return {}

    def _step(self, observation: Observation):
        start = time.perf_counter()
        state = self.tracker.update(observation)
        fallback_command, _ = self.fallback.step(observation)  # keeps Stanley's trackers and speed loop current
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
            return self._emit(observation, fallback_command.drive_force / self._mass, fallback_command.steer, info,
                              start)
        return self._emit(observation, float(planned[0]), float(planned[1]), info, start)

    def drop_plan(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def plan_step(self, observation: Observation, s0: float, info: dict):  # pragma: no cover - abstract
        raise NotImplementedError


@register("mpc")
class MPC(RecedingHorizonController):
    """Nonlinear MPC (eq. 72-73), CasADi multiple shooting + RK4; see the module docstring.

    Options:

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
    """

    def __init__(self, horizon: int = 10, dt_mpc: float = 0.05, solve_period: float | None = None,
                 internal_model: str = "dynamic", internal_params: VehicleParams | None = None,
                 internal_config: ModelConfig | None = DEFAULT_CONFIG, solver: str = "sqp", max_iter: int = 5,
                 tol: float = 1e-4, q_cte: float = 20.0, q_heading: float = 10.0, q_speed: float = 2.0,
                 r_accel: float = 0.01, r_steer: float = 1.0, r_accel_rate: float = 0.01,
                 r_steer_rate: float = 1.0, terminal_weight: float = 5.0, input_reference: str = "feedforward",
                 friction_constraint: bool = False, friction_margin: float = 1.0,
                 accel_rate_max: float | None = None, actuator_lag: float | None = None,
                 substeps: int | None = None, min_speed: float = 0.7, fallback_horizon: float = 0.15):
        if solver not in SOLVERS:
            raise ValueError(f"unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}")
        weights = Weights.checked(q_cte, q_heading, q_speed, r_accel, r_steer, r_accel_rate, r_steer_rate,
                                  terminal_weight)
        self.horizon = check_number("horizon", horizon, 1, integer=True)
        self.dt_mpc = check_number("dt_mpc", dt_mpc, 0.0, strict=True)
        self._setup_common(internal_model, internal_params, internal_config, weights, input_reference,
                           accel_rate_max, actuator_lag, min_speed, solve_period, self.dt_mpc)
        self.solver_name = solver
        self.max_iter = check_number("max_iter", max_iter, 1, integer=True)
        self.tol = check_number("tol", tol, 0.0, strict=True)
        self.friction_constraint = bool(friction_constraint)
        self.friction_margin = check_number("friction_margin", friction_margin, 0.0, strict=True)
        self.substeps = None if substeps is None else check_number("substeps", substeps, 1, integer=True)
        self.fallback_horizon = check_number("fallback_horizon", fallback_horizon)

    def reset(self, path, params) -> None:
        super().reset(path, params)
        substeps = self.substeps
        if substeps is None:
            design_speed = max(self.min_speed, 0.8 * float(np.min(path.v_ref)), 0.5)
            substeps = max(1, math.ceil(self.dt_mpc * self.stiffest_rate(design_speed) / RK4_STABLE_STEP))
        self.substeps_used = substeps
        # The NLP bounds are the car's actuator limits.
        limits = {"accel_min": params.accel_min, "accel_max": params.accel_max, "steer_max": params.steer_max,
                  "steer_rate_max": params.steer_rate_max}
        key = (self.internal_model_name, self.model_params.tobytes(), tuple(sorted(limits.items())), self.horizon,
               self.dt_mpc, substeps, self.weights, self.solver_name, self.max_iter, self.tol,
               self.friction_constraint, self.friction_margin, self.accel_rate_max, self.lag_used)
        if key not in _CACHE:
            start = time.perf_counter()
            problem = MpcProblem(self.model, self.model_params, limits, self.horizon, self.dt_mpc, substeps,
                                 self.weights, self.solver_name, self.max_iter, self.tol, self.friction_constraint,
                                 self.friction_margin, self.accel_rate_max, self.lag_used)
            problem.build_time = time.perf_counter() - start
            _CACHE[key] = problem
        self.problem: MpcProblem = _CACHE[key]
        self.plan: _Plan | None = None
        self._solve_failed = False
        self._last_status = "not_solved"

    def drop_plan(self) -> None:
        self.plan = None

    def base_info(self) -> dict:
        return {"solved": False, "solve_time_us": math.nan, "iterations": math.nan,
                "solver_status": self._last_status, "cost": math.nan, "substeps": float(self.substeps_used)}

    def _plan_input(self, time_now: float):
        if self.plan is None:
            return None
        return self.interpolate_knots(self.plan.Z[:, -2:], self.plan.time, self.problem.dt, time_now)

    def plan_step(self, observation: Observation, s0: float, info: dict):
        due = self.plan is None or observation.time - self.plan.time >= self.solve_period - 1e-9
        if due:
            self._solve(observation, s0, info)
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
        """Warm start: the previous plan shifted to the new knot times, or the path at the first solve."""
        problem = self.problem
        H, nz, n_model = problem.horizon, problem.nz, problem.n_model
        if self.plan is None:
            Z = np.tile(z0, (H + 1, 1))
            xy = self.path_track(s0, z0[3], H)
            Z[:, 0], Z[:, 1] = xy[:, 0], xy[:, 1]
            Z[:, 2] = unwrap_to(self.path.at(s0 + max(z0[3], 0.5) * problem.dt * np.arange(H + 1)).heading, z0[2])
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
        # Re-anchor on the measurement: move the guess by the prediction error at knot 0, fading out.
        Z[:, :n_model] += (z0[:n_model] - Z[0, :n_model])[None, :] * np.linspace(1.0, 0.0, H + 1)[:, None]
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
        if self.solver_name.startswith("sqp") and self.plan is not None and self.plan.lam_x is not None:
            shift = int(round((observation.time - self.plan.time) / problem.dt))
            lam_x = np.roll(self.plan.lam_x, -shift * problem.stride)
            lam_g = np.roll(self.plan.lam_g, -shift * (len(self.plan.lam_g) // problem.horizon))
        reference = self.reference(Z[:, :2], z0[2], s0)
        try:
            result = problem.solve(z0, reference, problem.pack(Z, V), lam_x, lam_g)
        except RuntimeError as exc:  # pragma: no cover - CasADi raises only on internal errors
            result = {"w": np.full(problem.n_w, np.nan), "success": False, "status": f"error: {exc}",
                      "iterations": -1, "time": 0.0, "gap": math.inf, "cost": math.nan, "lam_x": None,
                      "lam_g": None}
        w = result["w"]
        usable = bool(np.all(np.isfinite(w))) and (result["success"] or result["gap"] < GAP_TOLERANCE)
        self._last_status = result["status"]
        info.update(solved=True, solve_time_us=result["time"] * 1e6,
                    solve_cpu_us=result.get("cpu_time", math.nan) * 1e6, iterations=float(result["iterations"]),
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
