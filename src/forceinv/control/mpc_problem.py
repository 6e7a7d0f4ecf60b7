"""The MPC's multiple-shooting nonlinear program (thesis sec. 4.7, eq. 72-73) in CasADi.

:class:`MpcProblem` transcribes one (internal model, parameters, options) once: the
augmented dynamics (model states + inputs, the input rates as controls) integrated by
RK4, the Gauss-Newton-friendly least-squares cost of eq. (72), the bounds and
constraints of eq. (73), and the solver (options per solver in :func:`solver_options`).
The vehicle model is the CasADi twin :mod:`forceinv.vehicle.symbolic` (smooth variant).

CasADi is imported when a problem is built, not with this module, so listing the
controllers does not load it.
"""

from __future__ import annotations

import time

import numpy as np

from forceinv.control.mpc_settings import SOLVERS, Weights
from forceinv.control.receding_horizon import RATE_MARGIN
from forceinv.vehicle import enhanced, kinematic_body
from forceinv.vehicle import parameter_vector as pv

SQP_QP_SOLVERS = {"sqp": "hpipm", "sqp_qrqp": "qrqp"}
"""The QP solver inside CasADi's ``sqpmethod`` for each SQP variant."""


def active_states(module, p) -> list[int]:
    """Indices of the model's states the NLP keeps (roll and lag states only when those
    layers are on)."""
    states = list(range(6))
    if module is enhanced:
        if p[pv.P_ROLL] > 0.5:
            states += [enhanced.ROLL, enhanced.ROLL_RATE]
        if p[pv.P_LAG] > 0.5:
            states.append(enhanced.STEER)
    return states


def solver_options(solver: str, max_iter: int, tol: float) -> tuple[str, dict]:
    """(CasADi nlpsol plugin, its options) for one of :data:`SOLVERS`.

    The problem adds what depends on it: fatrop's ``equality`` flags and the SQP's
    Gauss-Newton ``hess_lag``.
    """
    common = {"expand": True, "print_time": False, "error_on_fail": False}
    sqp_common = {**common, "max_iter": max_iter, "tol_pr": tol, "tol_du": tol,
                  "print_header": False, "print_iteration": False, "print_status": False}
    table = {
        "fatrop": ("fatrop", {"structure_detection": "auto", **common,
                              "fatrop": {"print_level": 0, "max_iter": max_iter, "tol": tol,
                                         "mu_init": 1e-2}}),
        "ipopt": ("ipopt", {**common,
                            "ipopt": {"print_level": 0, "sb": "yes", "max_iter": max_iter,
                                      "tol": tol, "warm_start_init_point": "yes",
                                      "mu_init": 1e-3, "warm_start_bound_push": 1e-6,
                                      "warm_start_mult_bound_push": 1e-6}}),
        "sqp": ("sqpmethod", {**sqp_common, "qpsol": "hpipm",
                              "qpsol_options": {"error_on_fail": False,
                                                "hpipm": {"iter_max": 50, "warm_start": 1}}}),
        "sqp_qrqp": ("sqpmethod", {**sqp_common, "qpsol": "qrqp",
                                   "qpsol_options": {"error_on_fail": False,
                                                     "print_iter": False,
                                                     "print_header": False,
                                                     "print_info": False}}),
    }
    if solver not in table:
        raise ValueError(f"unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    return table[solver]


class MpcProblem:
    """The multiple-shooting NLP for one (model, parameters, options), built once.

    Decision vector w = [z_0, v_0, z_1, v_1, ..., z_H] (stage-wise, as fatrop wants):
    z the model states (the NLP's active ones, plus the road-wheel steer behind the
    actuator lag) and the inputs (a, delta), v the input rates.

    Parameters
    ----------
    module : module
        The internal model (:mod:`forceinv.vehicle.dynamic`, ``enhanced`` or
        ``kinematic_body``).
    p : numpy.ndarray
        Its packed parameter vector.
    limits : dict
        ``accel_min``, ``accel_max``, ``steer_max``, ``steer_rate_max`` of the car.
    horizon, dt, substeps : int, float, int
        Knots H, seconds between them, RK4 steps per interval.
    weights : Weights
        Cost weights of eq. (72).
    solver : str
        One of :data:`~forceinv.control.mpc_settings.SOLVERS`.
    max_iter, tol : int, float
        Iteration budget and tolerance of one solve.
    friction_constraint : bool
        Constrain each axle to its friction ellipse (tire models only).
    friction_margin : float
        Share of mu the ellipse allows.
    accel_rate_max : float or None
        Bound on |da/dt| [m/s^3].
    actuator_lag : float
        First-order steering lag [s] added as a state (0: none).

    Raises
    ------
    ValueError
        For an unknown solver.
    """

    def __init__(self, module, p: np.ndarray, limits: dict, horizon: int, dt: float,
                 substeps: int, weights: Weights, solver: str, max_iter: int, tol: float,
                 friction_constraint: bool, friction_margin: float,
                 accel_rate_max: float | None, actuator_lag: float = 0.0):
        plugin, options = solver_options(solver, max_iter, tol)
        self.module, self.p = module, p
        self.horizon, self.dt, self.substeps = horizon, dt, substeps
        self.solver_name = solver
        self.states = active_states(module, p)
        self.actuator_lag = actuator_lag
        # model states (+ the road-wheel steer state behind the lag), then (accel, steer)
        self.n_model = len(self.states) + (1 if actuator_lag > 0 else 0)
        self.nz = self.n_model + 2
        self.nv = 2
        self.friction = friction_constraint and module is not kinematic_body

        augmented, full_state, command = self._augmented_dynamics()
        self.step_function = self._rk4_step(augmented)
        if self.friction:
            self.friction_usage = self._friction_usage(full_state, command, friction_margin)
        nlp, residual, residual_weight = self._transcribe(limits, weights, accel_rate_max)
        if plugin == "fatrop":
            options["equality"] = [bool(e) for e in self.equality]
        elif plugin == "sqpmethod":
            options["hess_lag"] = self._gauss_newton_hessian(nlp, residual, residual_weight)
        import casadi as ca

        self.solver = ca.nlpsol("mpc", plugin, nlp, options)

    # ------------------------------------------------------------------ transcription
    def _augmented_dynamics(self):
        """dz/dt = [f(x, [m a, delta]); da/dt; ddelta/dt] as a CasADi function of (z, v),
        with the model's full state and command expressions in z."""
        import casadi as ca

        from forceinv.vehicle import symbolic

        z = ca.SX.sym("z", self.nz)
        v = ca.SX.sym("v", self.nv)
        full = [0.0] * len(self.module.STATE)
        for slot, index in enumerate(self.states):
            full[index] = z[slot]
        full_state = ca.vertcat(*full)
        steer_command = z[self.n_model + 1]
        road_steer = z[self.n_model - 1] if self.actuator_lag > 0 else steer_command
        command = ca.vertcat(self.p[pv.P_MASS] * z[self.n_model], road_steer)
        rates = symbolic.derivatives(self.module, full_state, command, self.p, smooth=True)
        rows = [rates[i] for i in self.states]
        if self.actuator_lag > 0:
            rows.append((steer_command - road_steer) / self.actuator_lag)
        z_dot = ca.vertcat(*rows, v[0], v[1])
        self._z, self._v = z, v
        return ca.Function("f_aug", [z, v], [z_dot]), full_state, command

    def _rk4_step(self, augmented):
        """z at the end of one interval: ``substeps`` classical RK4 steps, v held."""
        import casadi as ca

        z, v = self._z, self._v
        h = self.dt / self.substeps
        z_end = z
        for _ in range(self.substeps):
            k1 = augmented(z_end, v)
            k2 = augmented(z_end + 0.5 * h * k1, v)
            k3 = augmented(z_end + 0.5 * h * k2, v)
            k4 = augmented(z_end + h * k3, v)
            z_end = z_end + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function("step", [z, v], [z_end])

    def _friction_usage(self, full_state, command, friction_margin: float):
        """(z) -> (front, rear) usage of each axle's friction ellipse,
        (F_x,demand^2 + F_y^2) / (margin mu F_z)^2."""
        import casadi as ca

        from forceinv.vehicle import symbolic

        forces = symbolic.axle_forces(self.module, full_state, command, self.p, smooth=True)
        mu = self.p[pv.P_MU] * friction_margin
        usage = ca.vertcat(
            (forces["fx_front_demand"] ** 2 + forces["fy_front"] ** 2)
            / (mu * forces["fz_front"]) ** 2,
            (forces["fx_rear_demand"] ** 2 + forces["fy_rear"] ** 2)
            / (mu * forces["fz_rear"]) ** 2)
        return ca.Function("friction_usage", [self._z], [usage])

    def _stage_residuals(self, z, column, scale: float, weights: Weights) -> list[tuple]:
        """(residual, weight) pairs of the state and input terms of eq. (72) at one knot."""
        import casadi as ca

        x_ref, y_ref, heading_ref, v_ref, a_ff, steer_ff = (column[i] for i in range(6))
        cte = -ca.sin(heading_ref) * (z[0] - x_ref) + ca.cos(heading_ref) * (z[1] - y_ref)
        # Course (velocity direction) error: in steady cornering the body points
        # beta = atan(v_y / v_x) away from the tangent, so a yaw error would fight the CTE.
        course = z[2] + ca.atan2(z[4], z[3])
        return [(cte, scale * weights.cte), (course - heading_ref, scale * weights.heading),
                (z[3] - v_ref, scale * weights.speed),
                (z[self.n_model] - a_ff, scale * weights.accel),
                (z[self.n_model + 1] - steer_ff, scale * weights.steer)]

    def _transcribe(self, limits: dict, weights: Weights, accel_rate_max: float | None):
        """The NLP dict, the cost residuals and their weights; sets the bounds.

        Stage k: variables z_k, v_k; constraints gap_k (z_{k+1} - F(z_k, v_k) = 0), then
        the friction ellipse at z_k (the order fatrop's structure detection expects).
        """
        import casadi as ca

        H = self.horizon
        Z = [ca.SX.sym(f"z{k}", self.nz) for k in range(H + 1)]
        V = [ca.SX.sym(f"v{k}", self.nv) for k in range(H)]
        ref = ca.SX.sym("ref", 6, H)  # x, y, heading, v_ref, a_ff, steer_ff at knots 1..H
        w, g, equality = [], [], []
        lbw, ubw, lbg, ubg = [], [], [], []
        inf = np.inf
        steer_max = limits["steer_max"]
        rate_steer = RATE_MARGIN * limits["steer_rate_max"]
        rate_accel = inf if accel_rate_max is None else RATE_MARGIN * accel_rate_max
        terms = []  # cost = sum weight residual^2
        for k in range(H + 1):
            w.append(Z[k])
            if k == 0:  # fixed to the measurement by equal bounds (set per solve)
                lbw += [0.0] * self.nz
                ubw += [0.0] * self.nz
            else:
                lbw += [-inf] * self.n_model + [limits["accel_min"], -steer_max]
                ubw += [inf] * self.n_model + [limits["accel_max"], steer_max]
                scale = weights.terminal if k == H else 1.0
                terms += self._stage_residuals(Z[k], ref[:, k - 1], scale, weights)
            if k < H:
                w.append(V[k])
                lbw += [-rate_accel, -rate_steer]
                ubw += [rate_accel, rate_steer]
                terms += [(V[k][0], weights.accel_rate), (V[k][1], weights.steer_rate)]
                g.append(Z[k + 1] - self.step_function(Z[k], V[k]))
                lbg += [0.0] * self.nz
                ubg += [0.0] * self.nz
                equality += [True] * self.nz
            if self.friction and k > 0:
                g.append(self.friction_usage(Z[k]))
                lbg += [-inf, -inf]
                ubg += [1.0, 1.0]
                equality += [False, False]
        self.lbw, self.ubw = np.array(lbw, float), np.array(ubw, float)
        self.lbg, self.ubg = np.array(lbg, float), np.array(ubg, float)
        self.equality = np.array(equality, bool)
        self.n_w = self.lbw.size
        self.stride = self.nz + self.nv
        residual = ca.vertcat(*(term[0] for term in terms))
        residual_weight = ca.DM([term[1] for term in terms])
        cost = ca.sum1(residual_weight * residual ** 2)
        nlp = {"x": ca.vertcat(*w), "p": ca.vec(ref), "f": cost, "g": ca.vertcat(*g)}
        return nlp, residual, residual_weight

    @staticmethod
    def _gauss_newton_hessian(nlp: dict, residual, residual_weight):
        """``hess_lag`` of the SQP: 2 J_r^T W J_r of the weighted residuals.

        The cost is a weighted sum of squared residuals r(w), so this is a positive
        semidefinite Hessian that needs first derivatives only; the constraints' curvature
        (second derivatives of the RK4 dynamics) is left out.
        """
        import casadi as ca

        w_all, p_all, g_all = nlp["x"], nlp["p"], nlp["g"]
        lam_f = ca.SX.sym("lam_f")
        lam_g = ca.SX.sym("lam_g", g_all.numel())
        jacobian = ca.jacobian(residual, w_all)
        hessian = 2.0 * ca.mtimes(jacobian.T, ca.mtimes(ca.diag(residual_weight), jacobian))
        return ca.Function("nlp_hess_l", [w_all, p_all, lam_f, lam_g], [lam_f * hessian],
                           ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])

    # ------------------------------------------------------------------ decision vector
    def z_slice(self, k: int) -> slice:
        """Where z_k lies in w."""
        start = k * self.stride
        return slice(start, start + self.nz)

    def v_slice(self, k: int) -> slice:
        """Where v_k lies in w."""
        start = k * self.stride + self.nz
        return slice(start, start + self.nv)

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Z (H+1, nz), V (H, nv)) from a decision vector."""
        Z = np.stack([w[self.z_slice(k)] for k in range(self.horizon + 1)])
        V = np.stack([w[self.v_slice(k)] for k in range(self.horizon)])
        return Z, V

    def pack(self, Z: np.ndarray, V: np.ndarray) -> np.ndarray:
        """The decision vector of knots Z (H+1, nz) and rates V (H, nv)."""
        w = np.empty(self.n_w)
        for k in range(self.horizon + 1):
            w[self.z_slice(k)] = Z[k]
            if k < self.horizon:
                w[self.v_slice(k)] = V[k]
        return w

    # ------------------------------------------------------------------ solve
    def solve(self, z0: np.ndarray, reference: np.ndarray, w_guess: np.ndarray,
              lam_x: np.ndarray | None = None, lam_g: np.ndarray | None = None) -> dict:
        """One solve from the measured z0 with the reference (6, H) and a warm start.

        Returns the iterate ``w``, multipliers, ``cost``, ``success``, ``status``,
        ``iterations``, wall and CPU ``time``/``cpu_time`` and the largest dynamics
        ``gap``.
        """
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
        return {"w": w, "lam_x": np.asarray(result["lam_x"]).ravel(),
                "lam_g": np.asarray(result["lam_g"]).ravel(), "cost": float(result["f"]),
                "success": bool(stats.get("success", False)),
                "status": str(stats.get("return_status", "unknown")),
                "iterations": int(stats.get("iter_count", -1)), "time": elapsed,
                "cpu_time": cpu, "gap": gap}
