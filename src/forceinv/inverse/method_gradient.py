"""The gradient rules of :mod:`.methods` (thesis Table 7): ``momentum``, ``nesterov``,
``adam`` and ``rmsprop``, in one projected iteration (:func:`first_order`) with the
cost-rise safeguards described in :mod:`.methods`.
"""

from __future__ import annotations

import math

from numba import njit

from forceinv.inverse.method_common import (
    ADAM,
    MIN_STEP_SHARE,
    MOMENTUM,
    NESTEROV,
    RMSPROP,
    RUNNING,
    ST_LIMIT,
    ST_STATIONARY,
    STAGNATION_WINDOW_FIRST_ORDER,
    T_ITER,
    W_JAC,
    W_RES,
    W_Z,
    _begin,
    _descend,
    _free,
    _gradient_scale,
    _largest_eigenvalue,
    _normal,
    _project,
    _stagnated,
    _stationary,
    _trial,
)

MOMENTUM_BETA = 0.5
ADAM_BETA1 = 0.9
ADAM_BETA2 = 0.999
ADAM_ALPHA = 0.05
RMSPROP_RHO = 0.9
RMSPROP_ETA = 0.05


@njit(cache=True, error_model="numpy")
def first_order(p, q, w, max_iter, rule):
    """Gradient rules: heavy-ball momentum, Nesterov, Adam, RMSProp (see module docstring)."""
    cost, goal, status = _begin(p, q, w)
    if status != RUNNING:
        return status
    z = w[W_Z:W_Z + 2]
    velocity0 = velocity1 = 0.0        # momentum velocity / Adam first moment
    second0 = second1 = 0.0            # Adam / RMSProp second moment
    previous0 = z[0]                   # Nesterov: previous gradient-step point
    previous1 = z[1]
    count = 0                          # Nesterov momentum counter / Adam step counter
    rate = 1.0
    if rule == ADAM:
        rate = ADAM_ALPHA
    elif rule == RMSPROP:
        rate = RMSPROP_ETA
    g0, g1, h00, h01, h11 = _normal(w, W_JAC, W_RES, q)
    second0 = g0 * g0
    second1 = g1 * g1
    while w[T_ITER] < max_iter:
        if _stagnated(w, STAGNATION_WINDOW_FIRST_ORDER):
            return ST_STATIONARY
        g0, g1, h00, h01, h11 = _normal(w, W_JAC, W_RES, q)
        if _stationary(w, g0, g1, _gradient_scale(w, q, cost)):
            return ST_STATIONARY
        free0, free1 = _free(w, g0, g1)
        if not free0:
            g0 = 0.0
        if not free1:
            g1 = 0.0
        if rule == MOMENTUM or rule == NESTEROV:
            curvature = _largest_eigenvalue(h00, h01, h11)
            if not curvature > 0.0:
                return ST_STATIONARY
            eta = rate / curvature
            if rule == MOMENTUM:
                t0, t1 = _project(w, z[0] + MOMENTUM_BETA * velocity0 - eta * g0,
                                  z[1] + MOMENTUM_BETA * velocity1 - eta * g1)
                next0 = next1 = 0.0
            else:
                next0, next1 = _project(w, z[0] - eta * g0, z[1] - eta * g1)
                beta = count / (count + 3.0)
                t0, t1 = _project(w, next0 + beta * (next0 - previous0),
                                  next1 + beta * (next1 - previous1))
        elif rule == ADAM:
            count += 1
            velocity0 = ADAM_BETA1 * velocity0 + (1.0 - ADAM_BETA1) * g0
            velocity1 = ADAM_BETA1 * velocity1 + (1.0 - ADAM_BETA1) * g1
            if count == 1:
                second0 = g0 * g0
                second1 = g1 * g1
            else:
                second0 = ADAM_BETA2 * second0 + (1.0 - ADAM_BETA2) * g0 * g0
                second1 = ADAM_BETA2 * second1 + (1.0 - ADAM_BETA2) * g1 * g1
            # Bias correction; the second moment starts at g^2 (no 1 - beta2^t division).
            m0 = velocity0 / (1.0 - ADAM_BETA1 ** count)
            m1 = velocity1 / (1.0 - ADAM_BETA1 ** count)
            t0, t1 = _project(w, z[0] - rate * m0 / (math.sqrt(second0) + 1e-300),
                              z[1] - rate * m1 / (math.sqrt(second1) + 1e-300))
            next0 = next1 = 0.0
        else:  # RMSPROP
            second0 = RMSPROP_RHO * second0 + (1.0 - RMSPROP_RHO) * g0 * g0
            second1 = RMSPROP_RHO * second1 + (1.0 - RMSPROP_RHO) * g1 * g1
            t0, t1 = _project(w, z[0] - rate * g0 / (math.sqrt(second0) + 1e-300),
                              z[1] - rate * g1 / (math.sqrt(second1) + 1e-300))
            next0 = next1 = 0.0
        if t0 == z[0] and t1 == z[1]:
            rate *= 0.5
            if rate < MIN_STEP_SHARE:
                return ST_STATIONARY
            continue
        old0 = z[0]
        old1 = z[1]
        cost_t = _trial(p, q, w, t0, t1)
        if cost_t < cost:
            status = _descend(p, w, t0, t1, cost_t, cost, goal)
            if status != RUNNING:
                return status
            cost = cost_t
            if rule == MOMENTUM:
                velocity0 = t0 - old0
                velocity1 = t1 - old1
            elif rule == NESTEROV:
                previous0 = next0
                previous1 = next1
                count += 1
        else:
            # Undo: restart the momentum; halve the rate unless only the momentum was at fault.
            restart_only = False
            if rule == MOMENTUM:
                restart_only = velocity0 != 0.0 or velocity1 != 0.0
                velocity0 = velocity1 = 0.0
            elif rule == NESTEROV:
                restart_only = count > 0
                count = 0
                previous0 = z[0]
                previous1 = z[1]
            elif rule == ADAM:
                restart_only = False
                velocity0 = velocity1 = 0.0
                count = 0
            if not restart_only:
                rate *= 0.5
                if rate < MIN_STEP_SHARE:
                    return ST_STATIONARY
    return ST_LIMIT
