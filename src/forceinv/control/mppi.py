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
by knot, to the rate bounds (|ddelta/dt| <=
steer_rate_max, optional ``accel_rate_max``).  The update uses the projected
perturbations, so the new nominal is a convex combination of feasible
sequences and is feasible itself.  Sample 0 is the nominal sequence.

Temperature on normalised costs
-------------------------------
The weights are ``w_i ∝ exp(-s_i / lambda)`` with the normalised cost
``s_i = 100 (S_i - min S) / (max S - min S)``: the batch's cost range mapped
onto [0, 100].  ``lambda`` is therefore a temperature in percent of the cost
range, the same on every path, speed and weight set: a sample lambda % of the
range above the best gets 1/e of the best's weight.  The default lambda = 5
is the thesis value; the effective sample size ESS = 1 / sum w^2 (in
``info``) then measured a median of 6 (1 m/s), ~40 (4 m/s) and 250-290 (7-10
m/s) of K = 500 on the benchmark references: near the optimum the samples'
costs bunch up at the low end of the range, far from it a few win.

Rollouts
--------
:func:`rollout_costs` integrates every sample with semi-implicit Euler at
``dt_mppi / substeps`` (velocities first, then the pose with the new
velocities at the mid-step heading); ``substeps`` follows the fastest
tire / lag time constant of the model at the current speed (|lambda| h <=
1.5).  The enhanced and dynamic models go through :func:`planar_accelerations`,
the planar force balance of :func:`forceinv.vehicle.planar.planar_forces`
without its Jacobian (the same tire kernels, and for Fiala tires the same law
evaluated from tan(alpha) without the atan2/tan round trip; tested against
it), the kinematic models through ``kinematic_body``'s own kernel.  The
internal model defaults to the MPC's (``"dynamic"`` with the steering lag):
a plan with K = 500, H = 25 takes 3.1-3.4 ms (median, 4-10 m/s, one thread)
with it and 10-12 ms of CPU with the enhanced model's four Pacejka tires.

The kernel is compiled once (``cache=True``, ``prange`` over the samples),
but runs on one thread by default (``threads=1``): on this project's shared
2-core machine a second thread was slower, not faster (8.0 ms vs 5.2 ms per
plan at load 1.6, the other core being busy); ``threads=None`` uses all of
numba's threads where cores are free.

The reference is the MPC's: the path sampled at the arc lengths the nominal
trajectory predicts (projected on the path tangent), CTE measured from the
tangent line there.  The planner re-plans every ``solve_period`` seconds
(default ``dt_mppi``) and the 4 ms loop applies the nominal plan interpolated
in time; every command is rate-limited against the previous one.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np
from numba import njit, prange

from forceinv.control.base import Observation, check_number, register
from forceinv.control.mpc import DEFAULT_CONFIG, RecedingHorizonController, Weights
from forceinv.params import VehicleParams
from forceinv.vehicle import kinematic_body, planar
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.parameter_vector import ModelConfig
from forceinv.vehicle.tires import FIALA, friction_limited_longitudinal, lateral_force

EULER_STABLE_STEP = 1.5
"""Largest |lambda| h of one semi-implicit Euler substep (explicit Euler is stable to 2)."""
RATE_MARGIN = 0.999
KIND_PLANAR, KIND_KINEMATIC = 0, 1
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


# --------------------------------------------------------------------- kernels
@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _axle_forces(slip, axle_load, side_transfer, share, drive_force, stiffness, nominal_load, p):
    """(F_x, F_y) of one axle: planar._axle without the partial derivatives."""
    model = int(p[pv.P_TIRE_MODEL])
    mu = p[pv.P_MU]
    shape, curvature, exponent = p[pv.P_PACEJKA_SHAPE], p[pv.P_PACEJKA_CURVATURE], p[pv.P_LOAD_EXPONENT]
    if side_transfer == 0.0:
        # Both tires identical: one tire with the axle's stiffness and load (the laws are homogeneous).
        if axle_load <= 0.0:
            return 0.0, 0.0
        f_y = lateral_force(model, slip, axle_load, stiffness, mu, nominal_load, shape, curvature, exponent)[0]
        f_x = friction_limited_longitudinal(share * drive_force, f_y, axle_load, mu)[0]
        return f_x, f_y
    fx = 0.0
    fy = 0.0
    for load in planar.side_loads(axle_load, side_transfer):
        if load <= 0.0:
            continue
        f_y = lateral_force(model, slip, load, 0.5 * stiffness, mu, 0.5 * nominal_load, shape, curvature,
                            exponent)[0]
        fx += friction_limited_longitudinal(0.5 * share * drive_force, f_y, load, mu)[0]
        fy += f_y
    return fx, fy


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def fiala_from_tan(tan_slip, slip_positive, load, stiffness, mu):
    """tires.fiala_lateral's force from tan(alpha) and the sign of alpha (eq. 17/18/38).

    The sign is passed separately because beyond |alpha| = pi/2 (a car sliding
    sideways at walking pace) tan(alpha) and alpha differ in sign; the kernel
    saturates with the sign of alpha.
    """
    if load <= 0.0:
        return 0.0
    peak = mu * load
    if abs(tan_slip) >= 3.0 * peak / stiffness:
        return peak if slip_positive else -peak
    c = stiffness
    return (c * tan_slip - c * c / (3.0 * peak) * abs(tan_slip) * tan_slip
            + c * c * c / (27.0 * peak * peak) * tan_slip * tan_slip * tan_slip)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _fiala_axle_forces(tan_slip, slip_positive, axle_load, side_transfer, share, drive_force, stiffness, p):
    """_axle_forces for Fiala tires, from tan(alpha)."""
    mu = p[pv.P_MU]
    if side_transfer == 0.0:
        if axle_load <= 0.0:
            return 0.0, 0.0
        f_y = fiala_from_tan(tan_slip, slip_positive, axle_load, stiffness, mu)
        return friction_limited_longitudinal(share * drive_force, f_y, axle_load, mu)[0], f_y
    fx = 0.0
    fy = 0.0
    for load in planar.side_loads(axle_load, side_transfer):
        if load <= 0.0:
            continue
        f_y = fiala_from_tan(tan_slip, slip_positive, load, 0.5 * stiffness, mu)
        fx += friction_limited_longitudinal(0.5 * share * drive_force, f_y, load, mu)[0]
        fy += f_y
    return fx, fy


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def planar_accelerations(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, p):
    """(dv_x/dt, dv_y/dt, dr/dt, lateral acceleration) of planar.planar_forces, eq. (11)/(32)."""
    m = p[pv.P_MASS]
    a = p[pv.P_CG_TO_FRONT]
    b = p[pv.P_CG_TO_REAR]
    wheelbase = p[pv.P_WHEELBASE]
    resist = planar.resistance_force(v_x, p)
    dload = 0.0
    if p[pv.P_LONGITUDINAL_TRANSFER] > 0.5:
        dload = p[pv.P_CG_HEIGHT] / wheelbase
    load_front = p[pv.P_LOAD_FRONT] - dload * drive_force
    load_rear = p[pv.P_LOAD_REAR] + dload * drive_force
    if v_x < p[pv.P_SWITCH_SPEED]:
        low = planar._low_speed(v_x, v_y, yaw_rate, drive_force, steer, resist, load_front, load_rear, p)
        return low[planar.R_DVX], low[planar.R_DVY], low[planar.R_DR], low[planar.R_LATERAL_ACCEL]
    split = p[pv.P_DRIVE_SPLIT]
    if int(p[pv.P_TIRE_MODEL]) == FIALA:
        # Fiala reads tan(alpha) only: tan(delta - atan(q)) = (tan delta - q) / (1 + q tan delta)
        # with q = (v_y + a r) / v_x (v_x > 0 here), and cos/sin(delta) from tan(delta): one
        # tangent and a square root instead of two atan2, two tan, a sine and a cosine.
        tan_d = math.tan(steer)
        cos_d = 1.0 / math.sqrt(1.0 + tan_d * tan_d)
        sin_d = tan_d * cos_d
        q_front = (v_y + a * yaw_rate) / v_x
        tan_front = (tan_d - q_front) / (1.0 + q_front * tan_d)
        tan_rear = -(v_y - b * yaw_rate) / v_x
        # alpha_f > 0 <=> delta > atan(q_front) <=> tan(delta) > q_front (both angles in (-pi/2, pi/2)).
        fxf, fyf = _fiala_axle_forces(tan_front, tan_d > q_front, load_front, lateral_transfer * b / wheelbase,
                                      split, drive_force, p[pv.P_STIFFNESS_FRONT], p)
        fxr, fyr = _fiala_axle_forces(tan_rear, tan_rear > 0.0, load_rear, lateral_transfer * a / wheelbase,
                                      1.0 - split, drive_force, p[pv.P_STIFFNESS_REAR], p)
    else:
        cos_d = math.cos(steer)
        sin_d = math.sin(steer)
        slip_front = steer - math.atan2(v_y + a * yaw_rate, v_x)
        slip_rear = -math.atan2(v_y - b * yaw_rate, v_x)
        fxf, fyf = _axle_forces(slip_front, load_front, lateral_transfer * b / wheelbase, split, drive_force,
                                p[pv.P_STIFFNESS_FRONT], p[pv.P_LOAD_FRONT], p)
        fxr, fyr = _axle_forces(slip_rear, load_rear, lateral_transfer * a / wheelbase, 1.0 - split,
                                drive_force, p[pv.P_STIFFNESS_REAR], p[pv.P_LOAD_REAR], p)
    fx_body = fxf * cos_d - fyf * sin_d
    fy_body = fxf * sin_d + fyf * cos_d
    lateral = (fy_body + fyr) / m
    return ((fx_body + fxr - resist) / m + yaw_rate * v_y, lateral - yaw_rate * v_x,
            (a * fy_body - b * fyr) / p[pv.P_YAW_INERTIA], lateral)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def advance(state, a0, d0, a1, d1, p, kind, dt, substeps, mass, lag):
    """Integrate ``state`` (9,: the enhanced layout; unused slots 0) over one knot interval, in place.

    Inputs linear from (a0, d0) to (a1, d1); semi-implicit Euler with ``substeps``
    substeps, each using the input at its midpoint.  ``lag`` > 0 is the
    first-order steering lag tau [s] between the steer command and the
    road-wheel angle ``state[8]`` (the enhanced model's own lag layer, or the
    actuator lag added to a model without one); 0 applies the command directly.
    """
    x, y, yaw = state[0], state[1], state[2]
    v_x, v_y, yaw_rate = state[3], state[4], state[5]
    roll, roll_rate, road_steer = state[6], state[7], state[8]
    roll_on = p[pv.P_ROLL] > 0.5
    lag_on = lag > 0.0
    transfer_on = p[pv.P_LATERAL_TRANSFER] > 0.5
    m_h = p[pv.P_MASS] * p[pv.P_CG_HEIGHT]
    h = dt / substeps
    for sub in range(substeps):
        frac = (sub + 0.5) / substeps
        force = mass * (a0 + (a1 - a0) * frac)
        steer_cmd = d0 + (d1 - d0) * frac
        steer = road_steer if lag_on else steer_cmd
        if lag_on:
            road_steer += h * (steer_cmd - road_steer) / lag
        if kind == KIND_KINEMATIC:
            values = kinematic_body._forces(v_x, v_y, yaw_rate, force, steer, p)
            v_x += h * values[0]
            v_y += h * values[1]
            yaw_rate += h * values[2]
        else:
            transfer = 0.0
            if transfer_on:
                if roll_on:
                    transfer = (p[pv.P_ROLL_STIFFNESS] * roll + p[pv.P_ROLL_DAMPING] * roll_rate) \
                        / p[pv.P_TRACK_WIDTH]
                else:
                    transfer = m_h * v_x * yaw_rate / p[pv.P_TRACK_WIDTH]
            dvx, dvy, dr, lateral = planar_accelerations(v_x, v_y, yaw_rate, force, steer, transfer, p)
            if roll_on:
                moment = (m_h * lateral + m_h * p[pv.P_GRAVITY] * math.sin(roll)
                          - p[pv.P_ROLL_STIFFNESS] * roll - p[pv.P_ROLL_DAMPING] * roll_rate)
                roll_rate += h * moment / p[pv.P_ROLL_INERTIA]
                roll += h * roll_rate
            v_x += h * dvx
            v_y += h * dvy
            yaw_rate += h * dr
        # Pose with the new velocities at the mid-step heading (second order on arcs: the
        # heading at the step's start would turn every predicted circle outwards).
        yaw_mid = yaw + 0.5 * h * yaw_rate
        cos_yaw = math.cos(yaw_mid)
        sin_yaw = math.sin(yaw_mid)
        x += h * (v_x * cos_yaw - v_y * sin_yaw)
        y += h * (v_x * sin_yaw + v_y * cos_yaw)
        yaw += h * yaw_rate
    state[0], state[1], state[2], state[3], state[4], state[5] = x, y, yaw, v_x, v_y, yaw_rate
    state[6], state[7], state[8] = roll, roll_rate, road_steer


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def sequence_cost(state0, knots, ref, weights, p, kind, dt, substeps, mass, lag, state):
    """Cost (eq. 74, with the MPC's terms) of one knot sequence (H+1, 2) rolled out from state0 (9,).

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
        stage = (weights[0] * cte * cte + weights[1] * course * course + weights[2] * speed_error * speed_error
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
def rollout_costs(state0, u0, nominal, white, sigma, rho, lower, upper, rate, ref, weights, p, kind, dt,
                  substeps, mass, lag, costs, samples, knots_work, state_work):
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
        costs[i] = sequence_cost(state0, knots, ref, weights, p, kind, dt, substeps, mass, lag, state_work[i])


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def simulate_knots(state0, knots, p, kind, dt, substeps, mass, lag):
    """States (H+1, 9) at the knots of one sequence (the nominal prediction)."""
    horizon = knots.shape[0] - 1
    out = np.empty((horizon + 1, 9))
    out[0] = state0
    state = state0.copy()
    for k in range(horizon):
        advance(state, knots[k, 0], knots[k, 1], knots[k + 1, 0], knots[k + 1, 1], p, kind, dt, substeps, mass,
                lag)
        out[k + 1] = state
    return out


# --------------------------------------------------------------------- controller
def normalized_weights(costs: np.ndarray, temperature: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (75) weights on normalised costs: (weights summing to 1, normalised costs in [0, 100])."""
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

    Options:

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
      rollouts run in the calling thread; None: all of numba's threads; see
      the module docstring for why one is the default).

    ``info``: ``planned`` (a plan this step), ``plan_time_us``, ``ess``,
    ``nominal_cost`` (before the update), ``min_cost``, ``substeps``,
    ``fallback``, ``fallback_reason``.
    """

    def __init__(self, samples: int = 500, horizon: int = 25, dt_mppi: float = 0.04, temperature: float = 5.0,
                 sigma_steer: float = 0.02, sigma_force: float | None = None, noise_correlation: float = 0.9,
                 seed: int = 0, iterations: int = 1,
                 solve_period: float | None = None, internal_model: str = "dynamic",
                 internal_params: VehicleParams | None = None, internal_config: ModelConfig | None = DEFAULT_CONFIG,
                 q_cte: float = 20.0, q_heading: float = 10.0, q_speed: float = 2.0, r_accel: float = 0.01,
                 r_steer: float = 1.0, r_accel_rate: float = 0.01, r_steer_rate: float = 1.0,
                 terminal_weight: float = 5.0, input_reference: str = "feedforward",
                 accel_rate_max: float | None = None, actuator_lag: float | None = None,
                 substeps: int | None = None, min_speed: float = 0.7, threads: int | None = 1):
        weights = Weights.checked(q_cte, q_heading, q_speed, r_accel, r_steer, r_accel_rate, r_steer_rate,
                                  terminal_weight)
        self.samples = check_number("samples", samples, 1, integer=True)
        self.horizon = check_number("horizon", horizon, 1, integer=True)
        self.dt_mppi = check_number("dt_mppi", dt_mppi, 0.0, strict=True)
        self._setup_common(internal_model, internal_params, internal_config, weights, input_reference,
                           accel_rate_max, actuator_lag, min_speed, solve_period, self.dt_mppi)
        self.temperature = check_number("temperature", temperature, 0.0, strict=True)
        self.sigma_steer = check_number("sigma_steer", sigma_steer)
        self.sigma_force = None if sigma_force is None else check_number("sigma_force", sigma_force)
        self.noise_correlation = check_number("noise_correlation", noise_correlation)
        if self.noise_correlation >= 1.0:
            raise ValueError(f"invalid noise_correlation={noise_correlation!r}: must lie in [0, 1)")
        self.seed = check_number("seed", seed, 0, integer=True)
        self.iterations = check_number("iterations", iterations, 1, integer=True)
        self.substeps = None if substeps is None else check_number("substeps", substeps, 1, integer=True)
        self.threads = None if threads is None else check_number("threads", threads, 1, integer=True)

    def reset(self, path, params) -> None:
        super().reset(path, params)
        self.kind = KIND_KINEMATIC if self.model is kinematic_body else KIND_PLANAR
        self.rng = np.random.Generator(np.random.SFC64(self.seed))  # the fastest of numpy's bit generators here
        sigma_force = 0.2 * self._mass if self.sigma_force is None else self.sigma_force
        self.sigma = np.array([sigma_force / self._mass, self.sigma_steer])
        self.lower = np.array([params.accel_min, -params.steer_max])
        self.upper = np.array([params.accel_max, params.steer_max])
        self.rate = np.array([np.inf if self.accel_rate_max is None else RATE_MARGIN * self.accel_rate_max,
                              RATE_MARGIN * params.steer_rate_max])
        w = self.weights
        self.weight_vector = np.array([w.cte, w.heading, w.speed, w.accel, w.steer, w.accel_rate, w.steer_rate,
                                       w.terminal], float)
        K, H = self.samples, self.horizon
        self._costs = np.empty(K)
        self._white = np.empty((K, H, 2))
        self._samples = np.empty((K, H, 2))
        self._knots_work = np.empty((K, H + 1, 2))
        self._state_work = np.empty((K, 9))
        self.plan_time: float | None = None
        self.knots: np.ndarray | None = None  # (H+1, 2) nominal knots of the current plan
        self._last_substeps = 1

    def drop_plan(self) -> None:
        self.knots = None
        self.plan_time = None

    def base_info(self) -> dict:
        return {"planned": False, "plan_time_us": math.nan, "ess": math.nan, "nominal_cost": math.nan,
                "min_cost": math.nan, "substeps": float(self._last_substeps)}

    def kernel_reference(self, xy: np.ndarray, yaw0: float, s0: float) -> np.ndarray:
        """The reference as the kernel reads it: (H, 8) with cos/sin of the heading appended."""
        reference = self.reference(xy, yaw0, s0)
        return np.ascontiguousarray(np.vstack([reference, np.cos(reference[2]), np.sin(reference[2])]).T)

    def kernel_state(self, observation: Observation) -> np.ndarray:
        """The rollout kernel's 9-slot state (enhanced layout) from an observation."""
        full = self.model_state(observation)
        state = np.zeros(9)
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
        """Run ``iterations`` MPPI updates from ``observation``; returns the nominal cost before each
        update and, last, the cost of the final nominal (each under that iteration's reference)."""
        start, cpu_start = time.perf_counter(), time.process_time()
        info = {} if info is None else info
        if s0 is None:
            s0 = self.tracker.update(observation).s
        H, dt = self.horizon, self.dt_mppi
        state0 = self.kernel_state(observation)
        u0 = self.applied_input(observation, self._plan_input(observation.time))
        speed = max(observation.v_x, 0.1)
        substeps = self.substeps or max(1, math.ceil(dt * self.stiffest_rate(speed) / EULER_STABLE_STEP))
        self._last_substeps = substeps
        if self.knots is not None:
            knots = self.shift_knots(self.knots, self.plan_time, dt, observation.time)
            knots[0] = u0
            xy = simulate_knots(state0, knots, self.model_params, self.kind, dt, substeps, self._mass,
                                self.lag_used)[:, :2]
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
                              self.weight_vector, self.model_params, self.kind, dt, substeps, self._mass,
                              self.lag_used, self._costs, self._samples, self._knots_work, self._state_work)
            finally:
                numba.set_num_threads(previous_threads)
            weights, _ = normalized_weights(self._costs, self.temperature)
            nominal_cost, min_cost = float(self._costs[0]), float(np.min(self._costs))
            history.append(nominal_cost)
            ess = float(1.0 / np.sum(weights ** 2))
            knots = np.vstack([u0, np.tensordot(weights, self._samples, axes=1)])
            xy = simulate_knots(state0, knots, self.model_params, self.kind, dt, substeps, self._mass,
                                self.lag_used)[:, :2]
        state = np.empty(9)
        history.append(float(sequence_cost(state0, knots, reference, self.weight_vector, self.model_params,
                                           self.kind, dt, substeps, self._mass, self.lag_used, state)))
        self.knots = knots
        self.plan_time = observation.time
        info.update(planned=True, plan_time_us=(time.perf_counter() - start) * 1e6,
                    plan_cpu_us=(time.process_time() - cpu_start) * 1e6, ess=ess,
                    nominal_cost=nominal_cost, min_cost=min_cost, substeps=float(substeps))
        return history
