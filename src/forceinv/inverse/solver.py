"""The inverse solve: demanded accelerations -> inputs ``u = [F_in, delta]`` (sec. 5).

One Python call of :func:`solve` is one compiled call (:func:`solve_state`
with a warm start, :func:`solve_state_cold` without): argument checks are
Python (cheap fast paths for packed parameters, float64 states,
:class:`Target` and repeated options), the operating point, start point,
iteration, friction-ellipse checks and the classification of the outcome are
compiled, and the :class:`InverseResult` reads its fields from the kernel's
output vector when they are asked for.  Compiled callers (controllers,
rollouts) can call :func:`solve_state` directly.

Outcome (``InverseResult.reason``)
----------------------------------
``"converged"``        weighted residual norm <= ``tol``.
``"saturated"``        no further progress is possible at an *interior*
                       point with the residual above ``tol``: the tires are
                       at their force limit (the demand lies beyond what the
                       tire forces can produce at this state; sec. 5.2,
                       "friction saturation").  ``u`` is the best compromise.
``"unreachable"``      as "saturated", but the best point found lies on the
                       input box (``|F_in| = mu m g`` or
                       ``|delta| = steer_max``): the demand needs more input
                       than the box allows.  ``u`` is the box-bounded best point.
``"iteration_limit"``  ``max_iter`` model evaluations were spent first.
``"singular"``         the update could not be computed (the Newton matrix
                       is numerically singular, which only ``newton``,
                       ``newton_plain`` and the quasi-Newton rules report).
``"low_speed"``        ``v_x < min_speed`` (0.5 m/s): the slip angles are
                       ill-conditioned, the solve is declined and ``u`` is
                       ``u0`` (projected into the box) or zeros.

Whatever the outcome, ``u`` lies in the box, nothing is NaN and at most
``max_iter`` iterations (model evaluations after the start point) are spent;
the returned point is the best one the method visited.
"""

from __future__ import annotations

import math
from types import ModuleType

import numpy as np
from numba import njit

from forceinv.inverse.guess import initial_guess
from forceinv.inverse.jacobian import (ELLIPSE_TOLERANCE, JACOBIAN_MODES, MODEL_DYNAMIC,
                                       MODEL_ENHANCED, MODEL_KINEMATIC_BODY, N_Q, Q_HI0, Q_HI1,
                                       Q_JAC, Q_LO0, Q_LO1, Q_LT, Q_MODEL, Q_R, Q_S0, Q_S1,
                                       Q_TOL, Q_VX, Q_VY, Q_W0, Q_W1, Q_W2, Q_Y0, Q_Y1, Q_Y2,
                                       evaluate, friction_usage)
from forceinv.inverse.methods import (BROYDEN, LM_PLAIN, LM_SCALED, LM_TAU_PLAIN,
                                      METHOD_CODES, METHODS, NEWTON, NEWTON_PLAIN, SECANT,
                                      ST_CONVERGED, ST_SINGULAR, ST_STATIONARY, T_BEST_COST,
                                      T_BEST_RES0, T_BEST_USAGE, T_BEST_Z0, T_BEST_Z1, T_ITER,
                                      T_VIOLATIONS, W_BUF, W_JAC, W_RES, W_SCRATCH, W_Z,
                                      damped_newton_plain, first_order, gauss_newton,
                                      levenberg_marquardt, lm_with_fold_restart, new_work,
                                      quasi_newton)
from forceinv.inverse.target import (_INVERTIBLE, MIN_SPEED, STEER_SCALE, Target,
                                     derivative_target, force_box, operating_point,
                                     packed_params, resolve_model, state_vector, target_values,
                                     weights_vector)
from forceinv.vehicle import dynamic, enhanced, kinematic_body
from forceinv.vehicle import parameter_vector as pv

REASONS = ("converged", "saturated", "unreachable", "low_speed", "iteration_limit", "singular")
(R_CONVERGED, R_SATURATED, R_UNREACHABLE, R_LOW_SPEED, R_ITERATION_LIMIT,
 R_SINGULAR) = range(6)

DEFAULT_MAX_ITER = 50
DEFAULT_TOL = 1e-6
"""Default tolerance on the weighted residual norm [m/s^2]."""

_MODULES = {**_INVERTIBLE, **{module: module for module in _INVERTIBLE.values()}}

_F64 = np.dtype(np.float64)

BOUND_SHARE = 1e-9
"""A coordinate within this share of the box width from a bound counts as on it."""

# Output layout of solve_state.
(O_FORCE, O_STEER, O_NORM, O_ITER, O_REASON, O_USAGE, O_VIOLATIONS, O_RES0, O_RES1, O_RES2,
 O_ON_FORCE_BOUND, O_ON_STEER_BOUND, O_FORCE_OK, O_STEER_OK) = range(14)
N_OUT = 14


class InverseResult:
    """Outcome of one inverse solve (see the module docstring for ``reason``).

    ``u`` = [F_in (N), road-wheel steer (rad)].  ``residual`` is
    the unweighted eq. (80) residual y_hat(u) - y* at ``u``;
    ``residual_norm`` its weighted norm sqrt(sum w_i rho_i^2) [m/s^2].
    Feasibility flags (sec. 5.2 (a)-(c) and Table 4): ``residual_ok``
    (norm <= tol), ``force_ok`` (|F_in| <= mu m g), ``steer_ok``
    (|delta| <= steer_max), ``friction_ellipse_ok`` (every axle's
    sqrt(F_x^2 + F_y^2) <= mu F_z at ``u``, relative slack 1e-6).
    ``friction_usage`` is the largest axle ratio sqrt(F_x^2 + F_y^2)/(mu F_z)
    at ``u``; ``ellipse_violations`` counts the accepted iterates (the start
    point included) that violated the ellipse.

    The result wraps the compiled solver's output vector (layout ``O_*``):
    building it costs one object, and each field is a read-only property
    read from that vector when asked for (``u`` and ``residual`` are views
    of it; copy them before changing them).
    """

    __slots__ = ("_out", "_tol", "_method")

    def __init__(self, out, tol: float, method: str):
        values = np.array(out, dtype=float).ravel()
        if values.shape != (N_OUT,):
            raise ValueError(f"an InverseResult wraps the {N_OUT} solver outputs, "
                             f"got shape {values.shape}")
        self._out = values
        self._tol = float(tol)
        self._method = method

    @property
    def method(self) -> str:
        return self._method

    @property
    def u(self) -> np.ndarray:
        """[F_in, delta]: a view of this result's output vector (copy it to modify it)."""
        return self._out[:2]

    @property
    def drive_force(self) -> float:
        return float(self._out[O_FORCE])

    @property
    def steer(self) -> float:
        return float(self._out[O_STEER])

    @property
    def residual(self) -> np.ndarray:
        """The unweighted residual (3 values): a view of this result's output vector."""
        return self._out[O_RES0:O_RES2 + 1]

    @property
    def residual_norm(self) -> float:
        return float(self._out[O_NORM])

    @property
    def iterations(self) -> int:
        return int(self._out[O_ITER])

    @property
    def reason(self) -> str:
        return REASONS[int(self._out[O_REASON])]

    @property
    def converged(self) -> bool:
        return int(self._out[O_REASON]) == R_CONVERGED

    @property
    def residual_ok(self) -> bool:
        return float(self._out[O_NORM]) <= self._tol

    @property
    def force_ok(self) -> bool:
        return bool(self._out[O_FORCE_OK] > 0.5)

    @property
    def steer_ok(self) -> bool:
        return bool(self._out[O_STEER_OK] > 0.5)

    @property
    def friction_usage(self) -> float:
        return float(self._out[O_USAGE])

    @property
    def friction_ellipse_ok(self) -> bool:
        return float(self._out[O_USAGE]) <= _ELLIPSE_LIMIT

    @property
    def ellipse_violations(self) -> int:
        return int(self._out[O_VIOLATIONS])

    @property
    def feasible(self) -> bool:
        """All four checks hold: the inputs realise the demand within the limits."""
        return (self.residual_ok and self.force_ok and self.steer_ok
                and self.friction_ellipse_ok)

    def as_dict(self) -> dict:
        """Every field as plain Python values (``u`` and ``residual`` as lists)."""
        return {"u": self.u.tolist(), "residual_norm": self.residual_norm,
                "iterations": self.iterations, "converged": self.converged,
                "reason": self.reason, "residual_ok": self.residual_ok,
                "force_ok": self.force_ok, "steer_ok": self.steer_ok,
                "friction_ellipse_ok": self.friction_ellipse_ok,
                "friction_usage": self.friction_usage,
                "ellipse_violations": self.ellipse_violations,
                "residual": self.residual.tolist(), "method": self.method}

    def __repr__(self) -> str:
        force, steer = self._out[:2].tolist()
        return (f"InverseResult(u=[{force:.6g}, {steer:.6g}], reason={self.reason!r}, "
                f"residual_norm={self.residual_norm:.3g}, iterations={self.iterations}, "
                f"feasible={self.feasible}, method={self.method!r})")


@njit(cache=True, inline="always")
def build_problem(p, v_x, v_y, yaw_rate, transfer, a_x, a_y, yaw_accel, w0, w1, w2, s0, s1,
                  tol, jac_mode, accel_limits, plain, model):
    """The flat problem description ``q`` (layout ``Q_*`` of :mod:`.jacobian`)."""
    q = np.empty(N_Q)
    q[Q_VX] = v_x
    q[Q_VY] = v_y
    q[Q_R] = yaw_rate
    q[Q_LT] = transfer
    q[Q_Y0], q[Q_Y1], q[Q_Y2] = derivative_target(v_x, v_y, yaw_rate, a_x, a_y, yaw_accel)
    q[Q_W0] = w0
    q[Q_W1] = w1
    q[Q_W2] = w2
    if plain:
        q[Q_S0] = 1.0
        q[Q_S1] = 1.0
    else:
        q[Q_S0] = s0 if s0 > 0.0 else p[pv.P_MASS] * p[pv.P_GRAVITY]
        q[Q_S1] = s1 if s1 > 0.0 else STEER_SCALE
    force_min, force_max, steer_max = force_box(p, accel_limits)
    q[Q_LO0] = force_min
    q[Q_HI0] = force_max
    q[Q_LO1] = -steer_max
    q[Q_HI1] = steer_max
    q[Q_TOL] = tol
    q[Q_JAC] = jac_mode
    q[Q_MODEL] = model
    return q


# Settings vector of solve_state (one cached array per distinct option set).
(C_METHOD, C_MAX_ITER, C_TOL, C_JAC, C_W0, C_W1, C_W2, C_S0, C_S1, C_ACCEL_LIMITS,
 C_MIN_SPEED, C_MODEL) = range(12)
N_SETTINGS = 12
_MODEL_CODES = {dynamic: MODEL_DYNAMIC, enhanced: MODEL_ENHANCED,
                kinematic_body: MODEL_KINEMATIC_BODY}
BAD_INPUT = -1.0


@njit(cache=True)
def solve_state(p, state, settings, a_x, a_y, yaw_accel, force0, steer0, start, out):
    """Compiled solve from a model state; fills ``out`` (layout ``O_*``).

    ``start`` > 0.5 starts from ``(force0, steer0)`` (warm start, projected
    into the box), otherwise from the tire-law guess (a float flag: a literal
    bool argument would make numba compile a second specialisation).

    ``settings`` (layout ``C_*``) holds the method code, iteration budget,
    tolerance, Jacobian mode, weights, scaling (<= 0: the default S), box
    mode, low-speed threshold and model code.  Returns the reason code
    (``out[O_REASON]``); a non-finite state, target or start returns -1
    (``BAD_INPUT``) with the rest of ``out`` unfilled.
    """
    for i in range(state.shape[0]):
        if not math.isfinite(state[i]):
            out[O_REASON] = BAD_INPUT
            return -1
    if not (math.isfinite(a_x) and math.isfinite(a_y) and math.isfinite(yaw_accel)
            and math.isfinite(force0) and math.isfinite(steer0)):
        out[O_REASON] = BAD_INPUT
        return -1
    method = int(settings[C_METHOD])
    max_iter = settings[C_MAX_ITER]
    tol = settings[C_TOL]
    min_speed = settings[C_MIN_SPEED]
    v_x = state[dynamic.V_X]
    v_y = state[dynamic.V_Y]
    yaw_rate = state[dynamic.YAW_RATE]
    transfer = 0.0
    if settings[C_MODEL] == MODEL_ENHANCED:
        transfer = enhanced.lateral_transfer(state, p)
    plain = method == LM_PLAIN or method == NEWTON_PLAIN
    q = build_problem(p, v_x, v_y, yaw_rate, transfer, a_x, a_y, yaw_accel, settings[C_W0],
                      settings[C_W1], settings[C_W2], settings[C_S0], settings[C_S1], tol,
                      settings[C_JAC], settings[C_ACCEL_LIMITS] > 0.5, plain,
                      settings[C_MODEL])
    if start > 0.5:
        force = min(max(force0, q[Q_LO0]), q[Q_HI0])
        steer = min(max(steer0, q[Q_LO1]), q[Q_HI1])
    elif v_x < min_speed:
        force = min(max(0.0, q[Q_LO0]), q[Q_HI0])
        steer = 0.0
    else:
        force, steer = initial_guess(p, q)
    w = new_work(q)
    if v_x < min_speed:
        cost = evaluate(p, q, force / q[Q_S0], steer / q[Q_S1], w, W_BUF, W_RES, W_JAC,
                        W_SCRATCH)
        usage = friction_usage(w, W_BUF, p)
        out[O_FORCE] = force
        out[O_STEER] = steer
        out[O_NORM] = math.sqrt(2.0 * cost) if math.isfinite(cost) else 1e300
        out[O_ITER] = 0.0
        out[O_REASON] = R_LOW_SPEED
        out[O_USAGE] = usage
        out[O_VIOLATIONS] = 1.0 if usage > 1.0 + ELLIPSE_TOLERANCE else 0.0
        for i in range(3):
            out[O_RES0 + i] = w[W_RES + i] if math.isfinite(w[W_RES + i]) else 0.0
    else:
        w[W_Z] = force / q[Q_S0]
        w[W_Z + 1] = steer / q[Q_S1]
        if method == LM_SCALED:
            status = lm_with_fold_restart(p, q, w, max_iter)
        elif method == LM_PLAIN:
            status = levenberg_marquardt(p, q, w, max_iter, LM_TAU_PLAIN, math.inf, 0)
        elif method == NEWTON:
            status = gauss_newton(p, q, w, max_iter)
        elif method == NEWTON_PLAIN:
            status = damped_newton_plain(p, q, w, max_iter)
        elif method == BROYDEN:
            status = quasi_newton(p, q, w, max_iter, True)
        elif method == SECANT:
            status = quasi_newton(p, q, w, max_iter, False)
        else:
            status = first_order(p, q, w, max_iter, method)
        best_cost = w[T_BEST_COST]
        if best_cost == math.inf:  # the model never produced a finite value
            out[O_FORCE] = force
            out[O_STEER] = steer
            out[O_NORM] = 1e300
            out[O_USAGE] = 0.0
            for i in range(3):
                out[O_RES0 + i] = 0.0
            out[O_REASON] = R_SINGULAR
        else:
            out[O_FORCE] = min(max(w[T_BEST_Z0] * q[Q_S0], q[Q_LO0]), q[Q_HI0])
            out[O_STEER] = min(max(w[T_BEST_Z1] * q[Q_S1], q[Q_LO1]), q[Q_HI1])
            out[O_NORM] = math.sqrt(2.0 * best_cost)
            out[O_USAGE] = w[T_BEST_USAGE]
            for i in range(3):
                out[O_RES0 + i] = w[T_BEST_RES0 + i]
            if best_cost <= 0.5 * tol * tol or status == ST_CONVERGED:
                out[O_REASON] = R_CONVERGED
            elif status == ST_STATIONARY:
                out[O_REASON] = R_SATURATED
            elif status == ST_SINGULAR:
                out[O_REASON] = R_SINGULAR
            else:
                out[O_REASON] = R_ITERATION_LIMIT
        out[O_ITER] = w[T_ITER]
        out[O_VIOLATIONS] = w[T_VIOLATIONS]
    width_force = q[Q_HI0] - q[Q_LO0]
    width_steer = q[Q_HI1] - q[Q_LO1]
    on_force = (out[O_FORCE] <= q[Q_LO0] + BOUND_SHARE * width_force
                or out[O_FORCE] >= q[Q_HI0] - BOUND_SHARE * width_force)
    on_steer = (out[O_STEER] <= q[Q_LO1] + BOUND_SHARE * width_steer
                or out[O_STEER] >= q[Q_HI1] - BOUND_SHARE * width_steer)
    out[O_ON_FORCE_BOUND] = 1.0 if on_force else 0.0
    out[O_ON_STEER_BOUND] = 1.0 if on_steer else 0.0
    if out[O_REASON] == R_SATURATED and (on_force or on_steer):
        out[O_REASON] = R_UNREACHABLE
    # Feasibility checks (b) and (c) of sec. 5.2 (the thesis' box, whatever box was used).
    grip = p[pv.P_MU] * p[pv.P_MASS] * p[pv.P_GRAVITY]
    out[O_FORCE_OK] = 1.0 if abs(out[O_FORCE]) <= grip * (1.0 + 1e-12) else 0.0
    out[O_STEER_OK] = 1.0 if abs(out[O_STEER]) <= p[pv.P_STEER_MAX] * (1.0 + 1e-12) else 0.0
    return int(out[O_REASON])


@njit(cache=True)
def solve_state_cold(p, state, settings, a_x, a_y, yaw_accel, out):
    """:func:`solve_state` from the tire-law guess (no warm start): three fewer
    arguments to type-check on every call from Python."""
    return solve_state(p, state, settings, a_x, a_y, yaw_accel, 0.0, 0.0, 0.0, out)


def _method_code(method) -> int:
    code = METHOD_CODES.get(method) if isinstance(method, str) else None
    if code is None:
        raise ValueError(f"unknown inverse method {method!r}; choose one of {', '.join(METHODS)}")
    return code


_SETTINGS_CACHE: dict = {}
_LAST_SETTINGS: list = [None]


def _settings(key) -> tuple:
    """Validated ``(module, settings vector, state shape)`` for an option tuple.

    ``key`` = (model, method, max_iter, tol, weights, scale, jacobian,
    accel_limits, min_speed) as passed to :func:`solve` (weights and scale
    already tuples or None).  Cached when the options are hashable.
    """
    try:
        entry = _SETTINGS_CACHE[key]
        _LAST_SETTINGS[0] = (key, entry)
        return entry
    except KeyError:
        cacheable = True
    except TypeError:  # unhashable options
        cacheable = False
    model, method, max_iter, tol, weights, scale, jacobian, accel_limits, min_speed = key
    module = _MODULES.get(model) if isinstance(model, (str, ModuleType)) else None
    if module is None:
        module = resolve_model(model)  # ValueError naming the choices
    settings = np.empty(N_SETTINGS)
    settings[C_METHOD] = _method_code(method)
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise ValueError(f"max_iter must be a non-negative integer, got {max_iter!r}")
    settings[C_MAX_ITER] = int(max_iter)
    try:
        tol_value = float(tol)
    except (TypeError, ValueError):
        tol_value = math.nan
    if not (tol_value > 0.0 and math.isfinite(tol_value)):
        raise ValueError(f"tol must be a positive finite number, got {tol!r}")
    settings[C_TOL] = tol_value
    jac_mode = JACOBIAN_MODES.get(jacobian) if isinstance(jacobian, str) else None
    if jac_mode is None:
        raise ValueError(f"unknown jacobian {jacobian!r}; choose one of "
                         f"{', '.join(JACOBIAN_MODES)}")
    settings[C_JAC] = jac_mode
    settings[C_W0:C_W2 + 1] = weights_vector(weights)
    settings[C_S0] = settings[C_S1] = 0.0
    if scale is not None:
        values = np.asarray(scale, dtype=float).ravel()
        if values.shape != (2,) or not np.all(np.isfinite(values)) or not np.all(values > 0):
            raise ValueError(f"scale must be two positive numbers (force N, steer rad), "
                             f"got {scale!r}")
        settings[C_S0], settings[C_S1] = values
    settings[C_ACCEL_LIMITS] = 1.0 if accel_limits else 0.0
    try:
        speed = float(min_speed)
    except (TypeError, ValueError):
        speed = math.nan
    if not (speed >= 0.0 and math.isfinite(speed)):
        raise ValueError(f"min_speed must be a finite number >= 0, got {min_speed!r}")
    settings[C_MIN_SPEED] = speed
    settings[C_MODEL] = _MODEL_CODES[module]
    settings.flags.writeable = False
    entry = (module, settings, (len(module.STATE),), tol_value)
    if cacheable:
        if len(_SETTINGS_CACHE) > 256:
            _SETTINGS_CACHE.clear()
        _SETTINGS_CACHE[key] = entry
        _LAST_SETTINGS[0] = (key, entry)
    return entry


def solve(model, params, state, target, method: str = "lm_scaled", u0=None,
          max_iter: int = DEFAULT_MAX_ITER, tol: float = DEFAULT_TOL, weights=None, config=None,
          *, scale=None, jacobian: str = "exact", accel_limits: bool = False,
          min_speed: float = MIN_SPEED) -> InverseResult:
    """Find ``u = [F_in, delta]`` whose accelerations match ``target`` at ``state``.

    ``model``: :mod:`forceinv.vehicle.dynamic`, :mod:`~forceinv.vehicle.enhanced`
    or :mod:`~forceinv.vehicle.kinematic_body` (module or name; ``steer`` is
    the road-wheel angle, any steering lag is bypassed, as in the thesis).  ``params``: VehicleParams (packed with ``config`` and
    cached) or an already packed vector (fastest).  ``state``: the model's
    state vector.  ``target``: a :class:`~forceinv.inverse.target.Target` or
    ``[a_x, a_y, yaw_accel]`` (body-frame CG accelerations, eq. 80).
    ``method``: one of :data:`~forceinv.inverse.methods.METHODS`.
    ``u0``: warm start (e.g. the previous solution); None starts from the
    tire-law guess of :mod:`forceinv.inverse.guess`.  ``max_iter``: the most
    model evaluations after the start point.  ``tol``: tolerance on the
    weighted residual norm [m/s^2].  ``weights``: diag(W), default (1, 1, 0.2);
    (1, 1, 0) frees the yaw channel.  ``scale``: S as (force [N], steer
    [rad]), default (m g, 0.3).  ``jacobian``: "exact" or "fd" (eq. 81).
    ``accel_limits``: also clip the force range to [accel_min, accel_max] m.
    ``min_speed``: decline below this v_x [m/s].

    Bad input (unknown method or model, malformed or non-finite state,
    target or u0, bad options) raises ``ValueError``.

    Cost: with a packed parameter vector, a float64 state, a
    :class:`~forceinv.inverse.target.Target` (or a list of three floats) and
    the same options as the previous call, the Python side is a handful of
    type checks, one cached-options comparison, the compiled call and a
    result object that reads its fields from the kernel output on access.
    """
    if weights is not None and type(weights) is not tuple:
        weights = weights_vector(weights)  # arrays and lists -> a hashable tuple
    if scale is not None and type(scale) is not tuple:
        scale = tuple(np.asarray(scale, dtype=float).ravel().tolist())
    key = (model, method, max_iter, tol, weights, scale, jacobian, accel_limits, min_speed)
    last = _LAST_SETTINGS[0]
    if last is not None and last[0] == key:
        module, settings, state_shape, tol_value = last[1]
    else:
        module, settings, state_shape, tol_value = _settings(key)
    if type(params) is _ndarray and params.dtype is _F64 and params.shape == _P_SHAPE:
        p = params
    else:
        p = packed_params(module, params, config)
    if not (type(state) is _ndarray and state.dtype is _F64 and state.shape == state_shape):
        state = state_vector(module, state)
    if type(target) is Target:
        a_x, a_y, yaw_accel = target.a_x, target.a_y, target.yaw_accel
    else:
        a_x, a_y, yaw_accel = target_values(target)
    out = _empty(N_OUT)
    if u0 is None:
        code = solve_state_cold(p, state, settings, a_x, a_y, yaw_accel, out)
    else:
        force0, steer0 = _start_values(u0)
        code = solve_state(p, state, settings, a_x, a_y, yaw_accel, force0, steer0, 1.0, out)
    if code < 0:
        raise ValueError(f"state, target and u0 must be finite; got state={state.tolist()}, "
                         f"target={(a_x, a_y, yaw_accel)}, u0={u0!r}")
    return _result(out, tol_value, method)


def _start_values(u0) -> tuple[float, float]:
    """``u0`` as two floats (ValueError unless it is two numbers)."""
    if type(u0) is _ndarray and u0.shape == (2,):
        force0, steer0 = u0.tolist()
    else:
        start = np.asarray(u0, dtype=float).ravel()
        if start.shape != (2,):
            raise ValueError(f"u0 must be 2 values [drive_force, steer], got {u0!r}")
        force0, steer0 = start.tolist()
    return float(force0), float(steer0)


_ndarray = np.ndarray
_empty = np.empty
_P_SHAPE = (pv.N_PARAMS,)


def _result(out: np.ndarray, tol: float, method: str) -> InverseResult:
    """Wrap the kernel output (a fresh array owned by this call) without copying it."""
    result = _new(InverseResult)
    result._out = out
    result._tol = tol
    result._method = method
    return result


_new = object.__new__
_ELLIPSE_LIMIT = 1.0 + ELLIPSE_TOLERANCE


def initial_input(model, params, state, target, weights=None, config=None, *,
                  accel_limits: bool = False) -> np.ndarray:
    """The tire-law start point ``u(0)`` the solvers use without a warm start."""
    module = resolve_model(model)
    p = packed_params(module, params, config)
    state = state_vector(module, state)
    a_x, a_y, yaw_accel = target_values(target)
    w0, w1, w2 = weights_vector(weights)
    v_x, v_y, yaw_rate, transfer = operating_point(module, state, p)
    q = build_problem(p, v_x, v_y, yaw_rate, transfer, a_x, a_y, yaw_accel, w0, w1, w2, 0.0,
                      0.0, DEFAULT_TOL, 0.0, bool(accel_limits), False,
                      float(_MODEL_CODES[module]))
    return np.array(initial_guess(p, q))


__all__ = ["DEFAULT_MAX_ITER", "DEFAULT_TOL", "InverseResult", "REASONS",
           "initial_input", "solve", "solve_state", "solve_state_cold"]
