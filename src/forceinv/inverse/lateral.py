"""The 1-D lateral-force inverse of Figs. 12-13: demanded lateral force -> steer.

Pipeline (Fig. 12): reference curvature and speed give a demanded lateral
acceleration ``a_y = v_x^2 kappa``; that becomes a demanded *front axle*
lateral force, and the nonlinear tire model is inverted for the steer angle
that produces it at the current state (Fig. 13).  Curvature-based controllers
use this as their feed-forward.

* :func:`steer_for_front_force` -- the tire inversion proper: find the road
  wheel angle delta whose front axle force ``F_yf(alpha_f)`` (the model's own
  tire law, loads and layers) equals the demand, where
  ``alpha_f = delta - atan2(v_y + a r, v_x)``.  The scalar residual
  ``g(delta) = F_yf(delta) - F_y^ref`` is solved by Newton's method,
  ``delta <- delta - g / g'``, safeguarded by a bracket on the monotone part
  of the tire curve (a bisection step replaces a Newton step that leaves the
  bracket or meets ``g' ~ 0`` -- the singularity guard of Fig. 13).  The
  monotone part ends at the tire's peak slip (found by bisection on the sign
  of ``dF_y/dalpha``) or at the steer limit.
* :func:`steer_for_lateral_accel` -- converts ``a_y`` into the front force
  with the steady-state axle share ``F_yf = m a_y b / L`` (the yaw moment
  balance a F_yf = b F_yr with dr/dt = 0), then inverts.
* :func:`steer_for_curvature` -- ``a_y = v_x^2 kappa``; below the low-speed
  threshold it falls back to the algebraic inverse (eq. 77).
* :func:`algebraic_steer` -- eq. (77), ``delta = atan(L kappa)``.

Reasons: "converged"; "saturated" (the demand exceeds the tire's peak force:
the peak-force steer is returned); "unreachable" (the steer limit comes
before the force: ``+-steer_max`` is returned); "low_speed"; "iteration_limit".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from forceinv.errors import SolverError
from forceinv.inverse.target import (
    MIN_SPEED,
    operating_point,
    packed_params,
    resolve_model,
    state_vector,
)
from forceinv.vehicle import kinematic_body, planar
from forceinv.vehicle import parameter_vector as pv

LATERAL_REASONS = ("converged", "saturated", "unreachable", "low_speed", "iteration_limit")
_CONVERGED, _SATURATED, _UNREACHABLE, _LOW_SPEED, _LIMIT = range(5)
PEAK_SEARCH_STEPS = 48


@dataclass(frozen=True)
class LateralResult:
    """Outcome of a 1-D lateral inverse.

    ``steer`` road-wheel angle [rad] (inside +-steer_max); ``slip`` the front
    slip angle there; ``force`` the front axle lateral force the model gives
    there and ``demanded_force`` the demand [N]; ``iterations`` Newton or
    bisection steps (the peak search is not counted).
    """

    steer: float
    slip: float
    force: float
    demanded_force: float
    iterations: int
    converged: bool
    reason: str


@njit(cache=True, error_model="numpy")
def _front(p, v_x, v_y, yaw_rate, transfer, drive_force, steer, buf):
    planar.planar_response(v_x, v_y, yaw_rate, drive_force, steer, transfer, p, buf)
    return buf[planar.R_FY_FRONT], buf[planar.R_DFYF_DSLIP]


@njit(cache=True, error_model="numpy")
def front_force_steer(p, v_x, v_y, yaw_rate, transfer, drive_force, demand, tol, max_iter,
                      out):
    """Compiled Fig. 13 loop; ``out`` = [steer, slip, force, iterations, reason]."""
    buf = np.empty(planar.N_RESPONSE)
    steer_max = p[pv.P_STEER_MAX]
    flow = math.atan2(v_y + p[pv.P_CG_TO_FRONT] * yaw_rate, v_x)
    # Peak slip on each side: the first slip where dF_y/dalpha stops being positive.
    peak_slip = np.empty(2)
    for k in range(2):
        sign = 1.0 if k == 0 else -1.0
        reach = steer_max - sign * flow  # the largest slip of this sign the steer allows
        if reach <= 0.0:
            peak_slip[k] = 0.0
            continue
        _, slope = _front(p, v_x, v_y, yaw_rate, transfer, drive_force, flow + sign * reach, buf)
        if slope > 0.0:
            peak_slip[k] = reach
            continue
        low = 0.0
        high = reach
        for _ in range(PEAK_SEARCH_STEPS):
            mid = 0.5 * (low + high)
            _, slope = _front(p, v_x, v_y, yaw_rate, transfer, drive_force, flow + sign * mid,
                              buf)
            if slope > 0.0:
                low = mid
            else:
                high = mid
        peak_slip[k] = low
    steer_low = max(flow - peak_slip[1], -steer_max)
    steer_high = min(flow + peak_slip[0], steer_max)
    force_low, _ = _front(p, v_x, v_y, yaw_rate, transfer, drive_force, steer_low, buf)
    force_high, _ = _front(p, v_x, v_y, yaw_rate, transfer, drive_force, steer_high, buf)
    iterations = 0
    reason = _LIMIT
    if demand >= force_high:
        steer = steer_high
        force = force_high
        reason = _UNREACHABLE if steer_high >= steer_max else _SATURATED
        if abs(force - demand) <= tol:
            reason = _CONVERGED
    elif demand <= force_low:
        steer = steer_low
        force = force_low
        reason = _UNREACHABLE if steer_low <= -steer_max else _SATURATED
        if abs(force - demand) <= tol:
            reason = _CONVERGED
    else:
        # Start from the linear-tire guess, inside the bracket.
        stiffness = p[pv.P_STIFFNESS_FRONT]
        steer = min(max(flow + demand / stiffness, steer_low), steer_high)
        low = steer_low
        high = steer_high
        force, slope = _front(p, v_x, v_y, yaw_rate, transfer, drive_force, steer, buf)
        while True:
            miss = force - demand
            if abs(miss) <= tol:
                reason = _CONVERGED
                break
            if iterations >= max_iter:
                reason = _LIMIT
                break
            if miss > 0.0:
                high = steer
            else:
                low = steer
            step_ok = slope > 1e-12 * stiffness
            candidate = steer - miss / slope if step_ok else 0.5 * (low + high)
            if not (low < candidate < high):
                candidate = 0.5 * (low + high)
            steer = candidate
            iterations += 1
            force, slope = _front(p, v_x, v_y, yaw_rate, transfer, drive_force, steer, buf)
    out[0] = steer
    out[1] = steer - flow
    out[2] = force
    out[3] = iterations
    out[4] = reason


def _prepare(model, params, state, config):
    module = resolve_model(model)
    if module is kinematic_body:
        raise SolverError("the kinematic_body model has no tire law to invert; use "
                         "algebraic_steer (eq. 77) or solve()")
    p = packed_params(module, params, config)
    state = state_vector(module, state)
    return module, p, state


def steer_for_front_force(model, params, state, front_force: float, drive_force: float = 0.0,
                          config=None, tol: float = 1e-3, max_iter: int = 50,
                          min_speed: float = MIN_SPEED) -> LateralResult:
    """Steer at which the front axle produces ``front_force`` [N] (+ = left) at ``state``."""
    module, p, state = _prepare(model, params, state, config)
    front_force = float(front_force)
    if not math.isfinite(front_force) or not math.isfinite(float(drive_force)):
        raise SolverError(f"front_force and drive_force must be finite, got {front_force!r}, "
                         f"{drive_force!r}")
    if not tol > 0:
        raise SolverError(f"tol must be > 0, got {tol!r}")
    v_x, v_y, yaw_rate, transfer = operating_point(module, state, p)
    if v_x < min_speed:
        return LateralResult(0.0, 0.0, 0.0, front_force, 0, False, "low_speed")
    out = np.empty(5)
    front_force_steer(p, v_x, v_y, yaw_rate, transfer, float(drive_force), front_force,
                      float(tol), int(max_iter), out)
    reason = LATERAL_REASONS[int(out[4])]
    return LateralResult(float(out[0]), float(out[1]), float(out[2]), front_force, int(out[3]),
                         reason == "converged", reason)


def front_force_for_lateral_accel(params_vector: np.ndarray, lateral_accel: float) -> float:
    """Steady-state front share of the lateral force, ``m a_y b / L`` [N]."""
    p = params_vector
    return float(p[pv.P_MASS] * lateral_accel * p[pv.P_CG_TO_REAR] / p[pv.P_WHEELBASE])


def steer_for_lateral_accel(model, params, state, lateral_accel: float, drive_force: float = 0.0,
                            config=None, tol: float = 1e-3, max_iter: int = 50,
                            min_speed: float = MIN_SPEED) -> LateralResult:
    """Steer for a demanded lateral acceleration [m/s^2] via the front force ``m a_y b / L``."""
    module, p, state = _prepare(model, params, state, config)
    if not math.isfinite(float(lateral_accel)):
        raise SolverError(f"lateral_accel must be finite, got {lateral_accel!r}")
    return steer_for_front_force(module, p, state,
                                 front_force_for_lateral_accel(p, float(lateral_accel)),
                                 drive_force, tol=tol, max_iter=max_iter, min_speed=min_speed)


def algebraic_steer(curvature: float, wheelbase: float) -> float:
    """Eq. (77): the kinematic (algebraic) inverse ``delta = atan(L kappa)``."""
    return math.atan(float(wheelbase) * float(curvature))


def steer_for_curvature(model, params, state, curvature: float, drive_force: float = 0.0,
                        config=None, tol: float = 1e-3, max_iter: int = 50,
                        min_speed: float = MIN_SPEED) -> LateralResult:
    """Steer for path curvature ``kappa`` [1/m] at the current speed (a_y = v_x^2 kappa).

    Below ``min_speed`` the tire inverse is declined (reason "low_speed") and
    the algebraic steer of eq. (77), clipped to the steer limit, is returned.
    """
    module, p, state = _prepare(model, params, state, config)
    curvature = float(curvature)
    if not math.isfinite(curvature):
        raise SolverError(f"curvature must be finite, got {curvature!r}")
    v_x = float(state[module.V_X])
    if v_x < min_speed:
        steer_max = float(p[pv.P_STEER_MAX])
        steer = min(max(algebraic_steer(curvature, p[pv.P_WHEELBASE]), -steer_max), steer_max)
        return LateralResult(steer, 0.0, 0.0, 0.0, 0, False, "low_speed")
    return steer_for_lateral_accel(module, p, state, v_x * v_x * curvature, drive_force,
                                   tol=tol, max_iter=max_iter, min_speed=min_speed)
