"""The compiled inverse solve (thesis sec. 5): one demand, or many in one loop.

:func:`solve_state` builds the problem of eq. (80) at a model state (operating
point, target, weights, scaling S, box), takes the start point (warm start or
the tire-law guess of :mod:`.guess`), runs one update rule of
:mod:`.methods`, and classifies the outcome into the output vector (layout
``O_*`` of :mod:`.result`).  The settings vector (layout ``C_*``) is what
:class:`~forceinv.inverse.Solver` validates once.  Compiled callers
(controllers, rollouts) can call these kernels directly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange, types

from forceinv.inverse.guess import initial_guess
from forceinv.inverse.jacobian import (
    ELLIPSE_TOLERANCE,
    MODEL_DYNAMIC,
    MODEL_ENHANCED,
    MODEL_KINEMATIC_BODY,
    N_Q,
    Q_FLOW_FRONT,
    Q_HI0,
    Q_HI1,
    Q_JAC,
    Q_LO0,
    Q_LO1,
    Q_LT,
    Q_MODEL,
    Q_R,
    Q_RESIST,
    Q_S0,
    Q_S1,
    Q_SLIP_REAR,
    Q_TOL,
    Q_VX,
    Q_VY,
    Q_W0,
    Q_W1,
    Q_W2,
    Q_Y0,
    Q_Y1,
    Q_Y2,
    evaluate,
    friction_usage,
)
from forceinv.inverse.methods import (
    BROYDEN,
    LM_PLAIN,
    LM_SCALED,
    LM_TAU_PLAIN,
    N_WORK,
    NEWTON,
    NEWTON_PLAIN,
    SECANT,
    ST_CONVERGED,
    ST_SINGULAR,
    ST_STATIONARY,
    T_BEST_COST,
    T_BEST_RES0,
    T_BEST_USAGE,
    T_BEST_Z0,
    T_BEST_Z1,
    T_ITER,
    T_VIOLATIONS,
    W_BUF,
    W_JAC,
    W_RES,
    W_SCRATCH,
    W_Z,
    damped_newton_plain,
    first_order,
    gauss_newton,
    levenberg_marquardt,
    lm_with_fold_restart,
    quasi_newton,
    reset_work,
)
from forceinv.inverse.result import (
    O_FORCE,
    O_FORCE_OK,
    O_ITER,
    O_NORM,
    O_ON_FORCE_BOUND,
    O_ON_STEER_BOUND,
    O_REASON,
    O_RES0,
    O_STEER,
    O_STEER_OK,
    O_USAGE,
    O_VIOLATIONS,
    R_CONVERGED,
    R_ITERATION_LIMIT,
    R_LOW_SPEED,
    R_SATURATED,
    R_SINGULAR,
    R_STALLED,
    R_UNREACHABLE,
    RESIDUAL_CAP,
    SATURATION_USAGE,
)
from forceinv.inverse.target import STEER_SCALE, derivative_target, force_box
from forceinv.vehicle import dynamic, enhanced, kinematic_body, planar
from forceinv.vehicle import parameter_vector as pv

BOUND_SHARE = 1e-9
"""A coordinate within this share of the box width from a bound counts as on it."""


@njit(cache=True, error_model="numpy", inline="always")
def build_problem(p, v_x, v_y, yaw_rate, transfer, a_x, a_y, yaw_accel, w0, w1, w2, s0, s1,
                  tol, jac_mode, accel_limits, plain, model):
    """The flat problem description ``q`` (layout ``Q_*`` of :mod:`.jacobian`)."""
    q = np.empty(N_Q)
    fill_problem(q, p, v_x, v_y, yaw_rate, transfer, a_x, a_y, yaw_accel, w0, w1, w2, s0, s1,
                 tol, jac_mode, accel_limits, plain, model)
    return q


@njit(cache=True, error_model="numpy", inline="always")
def fill_problem(q, p, v_x, v_y, yaw_rate, transfer, a_x, a_y, yaw_accel, w0, w1, w2, s0, s1,
                 tol, jac_mode, accel_limits, plain, model):
    """:func:`build_problem` into ``q`` (length N_Q; a batch reuses one vector)."""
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
    # The planar model's state-only terms, as planar.planar_forces4 computes them.
    q[Q_RESIST] = planar.resistance_force(v_x, p)
    q[Q_FLOW_FRONT] = math.atan2(v_y + p[pv.P_CG_TO_FRONT] * yaw_rate, v_x)
    q[Q_SLIP_REAR] = -math.atan2(v_y - p[pv.P_CG_TO_REAR] * yaw_rate, v_x)


@njit(cache=True, error_model="numpy")
def report_point(p, q, force, steer, w, out):
    """Residual, weighted norm and friction usage at ``(force, steer)`` into ``out``.

    For a point whose cost 0.5 sum w_i rho_i^2 is not finite (it overflows
    for demands beyond ~1e154 m/s^2, though the residual itself may be
    finite): the model is evaluated there once more, each channel of the
    residual is reported as it is (+-RESIDUAL_CAP where not finite) and the
    norm is computed from those channels by scaling with the largest one, so
    it overflows only past RESIDUAL_CAP.
    """
    evaluate(p, q, force / q[Q_S0], steer / q[Q_S1], w, W_BUF, W_RES, W_JAC, W_SCRATCH)
    largest = 0.0
    for i in range(3):
        r = w[W_RES + i]
        if not math.isfinite(r):
            r = -RESIDUAL_CAP if r < 0.0 else RESIDUAL_CAP  # NaN reads +RESIDUAL_CAP
        out[O_RES0 + i] = r
        largest = max(largest, math.sqrt(q[Q_W0 + i]) * abs(r))
    total = 0.0
    if largest > 0.0:
        for i in range(3):
            share = math.sqrt(q[Q_W0 + i]) * out[O_RES0 + i] / largest
            total += share * share
    norm = largest * math.sqrt(total)
    out[O_NORM] = norm if norm <= RESIDUAL_CAP else RESIDUAL_CAP
    usage = friction_usage(w, W_BUF, p)
    out[O_USAGE] = usage if usage <= RESIDUAL_CAP else RESIDUAL_CAP  # NaN too


# Settings vector of solve_state (one cached array per distinct option set).
(C_METHOD, C_MAX_ITER, C_TOL, C_JAC, C_W0, C_W1, C_W2, C_S0, C_S1, C_ACCEL_LIMITS,
 C_MIN_SPEED, C_MODEL, C_N_STATE) = range(13)
N_SETTINGS = 13
MODEL_CODES = {dynamic: MODEL_DYNAMIC, enhanced: MODEL_ENHANCED,
                kinematic_body: MODEL_KINEMATIC_BODY}
BAD_INPUT = -1.0


@njit(cache=True, error_model="numpy")
def solve_state(p, state, settings, a_x, a_y, yaw_accel, force0, steer0, start, out):
    """Compiled solve from a model state; fills ``out`` (layout ``O_*``).

    :func:`solve_state_in` with its own problem and work vectors.
    """
    return solve_state_in(p, state, settings, a_x, a_y, yaw_accel, force0, steer0, start, out,
                          np.empty(N_Q), np.empty(N_WORK))


@njit(cache=True, error_model="numpy")
def solve_state_in(p, state, settings, a_x, a_y, yaw_accel, force0, steer0, start, out, q, w):
    """The solve of :func:`solve_state` in the given problem vector ``q`` (length N_Q) and
    work vector ``w`` (length N_WORK), both overwritten (a batch reuses them: no allocation
    per demand).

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
    fill_problem(q, p, v_x, v_y, yaw_rate, transfer, a_x, a_y, yaw_accel, settings[C_W0],
                 settings[C_W1], settings[C_W2], settings[C_S0], settings[C_S1], tol,
                 settings[C_JAC], settings[C_ACCEL_LIMITS] > 0.5, plain, settings[C_MODEL])
    if start > 0.5:
        force = min(max(force0, q[Q_LO0]), q[Q_HI0])
        steer = min(max(steer0, q[Q_LO1]), q[Q_HI1])
    elif v_x < min_speed:
        force = min(max(0.0, q[Q_LO0]), q[Q_HI0])
        steer = 0.0
    else:
        force, steer = initial_guess(p, q)
    reset_work(w, q)
    if v_x < min_speed:
        cost = evaluate(p, q, force / q[Q_S0], steer / q[Q_S1], w, W_BUF, W_RES, W_JAC,
                        W_SCRATCH)
        out[O_FORCE] = force
        out[O_STEER] = steer
        if math.isfinite(cost):
            usage = friction_usage(w, W_BUF, p)
            out[O_NORM] = math.sqrt(2.0 * cost)
            out[O_USAGE] = usage
            for i in range(3):
                out[O_RES0 + i] = w[W_RES + i]
        else:
            report_point(p, q, force, steer, w, out)
        out[O_ITER] = 0.0
        out[O_REASON] = R_LOW_SPEED
        out[O_VIOLATIONS] = 1.0 if out[O_USAGE] > 1.0 + ELLIPSE_TOLERANCE else 0.0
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
        if best_cost == math.inf:  # the cost was never finite (overflow, or model failure)
            out[O_FORCE] = force
            out[O_STEER] = steer
            report_point(p, q, force, steer, w, out)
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
                # No more progress: at the friction limit, or short of it (a compromise
                # between channels, or the update rule's own stop).
                out[O_REASON] = (R_SATURATED if w[T_BEST_USAGE] >= SATURATION_USAGE
                                 else R_STALLED)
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
    if (out[O_REASON] == R_SATURATED or out[O_REASON] == R_STALLED) and (on_force or on_steer):
        out[O_REASON] = R_UNREACHABLE  # held by the input box, whatever the tires do
    # Feasibility checks (b) and (c) of sec. 5.2 (the thesis' box, whatever box was used).
    grip = p[pv.P_MU] * p[pv.P_MASS] * p[pv.P_GRAVITY]
    out[O_FORCE_OK] = 1.0 if abs(out[O_FORCE]) <= grip * (1.0 + 1e-12) else 0.0
    out[O_STEER_OK] = 1.0 if abs(out[O_STEER]) <= p[pv.P_STEER_MAX] * (1.0 + 1e-12) else 0.0
    return int(out[O_REASON])


@njit(cache=True, error_model="numpy")
def solve_state_cold(p, state, settings, a_x, a_y, yaw_accel, out):
    """:func:`solve_state` from the tire-law guess (no warm start): three fewer
    arguments to type-check on every call from Python."""
    return solve_state(p, state, settings, a_x, a_y, yaw_accel, 0.0, 0.0, 0.0, out)


@njit(cache=True, error_model="numpy")
def solve_state_weighted(p, state, settings, a_x, a_y, yaw_accel, w0, w1, w2, force0, steer0,
                         start, out):
    """:func:`solve_state` with the weights diag(W) = (w0, w1, w2) in place of the
    settings' ones (the settings vector itself is left unchanged)."""
    local = settings.copy()
    local[C_W0] = w0
    local[C_W1] = w1
    local[C_W2] = w2
    return solve_state(p, state, local, a_x, a_y, yaw_accel, force0, steer0, start, out)


@njit(cache=True, error_model="numpy")
def solve_prepared(prepared, state, a_x, a_y, yaw_accel, out):
    """:func:`solve_state` from the tire-law guess, with the settings and the parameters in
    one vector ``prepared = [settings (N_SETTINGS), p]``: the fast path of
    :meth:`~forceinv.inverse.Solver.solve` (one array fewer to hand over from Python).

    Also returns -1 (``BAD_INPUT``) for a state whose length is not
    ``settings[C_N_STATE]``; compiled for a state of any memory layout
    (:data:`PREPARED_SIGNATURE`).
    """
    settings = prepared[:N_SETTINGS]
    if state.shape[0] != settings[C_N_STATE]:
        out[O_REASON] = BAD_INPUT
        return -1
    return solve_state(prepared[N_SETTINGS:], state, settings, a_x, a_y, yaw_accel, 0.0, 0.0,
                       0.0, out)


_VECTOR = types.Array(types.float64, 1, "C")
PREPARED_SIGNATURE = (types.Array(types.float64, 1, "C", readonly=True),
                      types.Array(types.float64, 1, "A"), types.float64, types.float64,
                      types.float64, _VECTOR)
"""Argument types :class:`~forceinv.inverse.Solver` compiles :func:`solve_prepared` for:
the read-only prepared vector, a float64 state of any strides (so no layout check is
needed from Python), the target and the output vector."""


@njit(cache=True, error_model="numpy")
def _solve_rows(p, states, settings, targets, starts, weights, out, first, stop, codes):
    """Demands ``first`` to ``stop - 1`` of a batch (see :func:`solve_batch_kernel`) in one
    problem and one work vector; their codes into ``codes``."""
    local = settings.copy()  # per call: the rows of a parallel batch run on several threads
    q = np.empty(N_Q)
    w = np.empty(N_WORK)
    for i in range(first, stop):
        state = states[i if states.shape[0] > 1 else 0]
        if weights.shape[0] > 0:
            row = i if weights.shape[0] > 1 else 0
            local[C_W0] = weights[row, 0]
            local[C_W1] = weights[row, 1]
            local[C_W2] = weights[row, 2]
        if starts.shape[0] > 0:
            row = i if starts.shape[0] > 1 else 0
            codes[i] = solve_state_in(p, state, local, targets[i, 0], targets[i, 1],
                                      targets[i, 2], starts[row, 0], starts[row, 1], 1.0, out[i],
                                      q, w)
        else:
            codes[i] = solve_state_in(p, state, local, targets[i, 0], targets[i, 1],
                                      targets[i, 2], 0.0, 0.0, 0.0, out[i], q, w)


PARALLEL_MIN_DEMANDS = 64
"""Batches of at least this many demands are spread over numba's threads
(:func:`solve_batch_parallel`); smaller ones run in one loop (starting threads costs more
than it saves there)."""

BATCH_BLOCKS = 64
"""Most blocks of rows :func:`solve_batch_parallel` hands to the threads (each block
allocates its problem and work vectors once)."""


@njit(cache=True, error_model="numpy", parallel=True)
def solve_batch_parallel(p, states, settings, targets, starts, weights, out):
    """:func:`solve_batch_kernel` with the demands spread over numba's threads (``prange``).

    The rows are cut into up to ``BATCH_BLOCKS`` contiguous blocks, each solved in
    its own problem and work vectors; every demand is solved independently,
    exactly as the serial loop solves it, so the results are identical.
    """
    n = targets.shape[0]
    codes = np.empty(n, dtype=np.int64)
    blocks = min(n, BATCH_BLOCKS)
    for k in prange(blocks):
        _solve_rows(p, states, settings, targets, starts, weights, out, k * n // blocks,
                    (k + 1) * n // blocks, codes)
    for i in range(n):
        if codes[i] < 0:
            return i
    return -1


@njit(cache=True, error_model="numpy")
def solve_batch_kernel(p, states, settings, targets, starts, weights, out):
    """:func:`solve_state` for every row of ``targets`` (n, 3) into ``out`` (n, N_OUT).

    ``states``, ``starts`` (warm starts) and ``weights`` hold one row per
    demand, or a single row shared by every demand; ``starts`` and ``weights``
    with zero rows mean "the tire-law guess" and "the settings' weights".
    Returns -1, or the index of the first demand with a non-finite state,
    target or start (its row of ``out`` is left unfilled, the rest are solved).
    """
    n = targets.shape[0]
    codes = np.empty(n, dtype=np.int64)
    _solve_rows(p, states, settings, targets, starts, weights, out, 0, n, codes)
    for i in range(n):
        if codes[i] < 0:
            return i
    return -1
