"""The quasi-Newton rules of :mod:`.methods` (thesis Table 7): ``broyden`` and ``secant``.

Both are Gauss-Newton steps on an approximate Jacobian B (:func:`quasi_newton`):
Good Broyden's rank-1 update, or the chord method's frozen Jacobian; B is refreshed
with the exact Jacobian when a step fails.
"""

from __future__ import annotations

import math

from numba import njit

from forceinv.inverse.method_common import (
    LINE_SEARCH_STEPS,
    MAX_STEP,
    RUNNING,
    ST_LIMIT,
    ST_SINGULAR,
    ST_STATIONARY,
    STAGNATION_WINDOW,
    T_ITER,
    W_APPROX,
    W_JAC,
    W_RES,
    W_RES_T,
    W_Z,
    _begin,
    _cap,
    _descend,
    _free,
    _gradient_scale,
    _normal,
    _solve_free,
    _stagnated,
    _stationary,
    _step_to,
    _trial,
)


@njit(cache=True, error_model="numpy")
def _copy_jacobian(w):
    """B <- the exact Jacobian at the current point (quasi-Newton refresh)."""
    for i in range(6):
        w[W_APPROX + i] = w[W_JAC + i]


@njit(cache=True, error_model="numpy")
def quasi_newton(p, q, w, max_iter, rank_one):
    """Gauss-Newton on an approximate Jacobian B: Good Broyden (rank_one) or chord (secant)."""
    cost, goal, status = _begin(p, q, w)
    if status != RUNNING:
        return status
    _copy_jacobian(w)
    fresh = True
    step = 1.0
    while w[T_ITER] < max_iter:
        if _stagnated(w, STAGNATION_WINDOW):
            return ST_STATIONARY
        g0, g1, h00, h01, h11 = _normal(w, W_APPROX, W_RES, q)
        if fresh and _stationary(w, g0, g1, _gradient_scale(w, q, cost)):
            return ST_STATIONARY
        free0, free1 = _free(w, g0, g1)
        d0, d1, ok = _solve_free(h00, h01, h11, g0, g1, 1e-12 * (h00 + h11), free0, free1)
        if not ok:
            if fresh:
                return ST_SINGULAR
            _copy_jacobian(w)
            fresh = True
            continue
        d0, d1 = _cap(d0, d1, MAX_STEP)
        t0, t1 = _step_to(w, step * d0, step * d1)
        s0 = t0 - w[W_Z]
        s1 = t1 - w[W_Z + 1]
        was_fresh = fresh
        cost_t = _trial(p, q, w, t0, t1)
        if rank_one and cost_t < math.inf:
            ss = s0 * s0 + s1 * s1
            if ss > 0.0:
                for i in range(3):
                    b0 = W_APPROX + 2 * i
                    miss = ((w[W_RES_T + i] - w[W_RES + i])
                            - (w[b0] * s0 + w[b0 + 1] * s1))
                    w[b0] += miss * s0 / ss
                    w[b0 + 1] += miss * s1 / ss
                fresh = False
        if cost_t < cost:
            status = _descend(p, w, t0, t1, cost_t, cost, goal)
            if status != RUNNING:
                return status
            cost = cost_t
            step = min(1.0, 2.0 * step)
        else:
            # A failed step: first retry with the exact Jacobian, then shorten the step.
            _copy_jacobian(w)
            fresh = True
            if was_fresh:
                step *= 0.5
                if step < 2.0 ** -LINE_SEARCH_STEPS:  # as the Newton line search gives up
                    return ST_STATIONARY
    return ST_LIMIT
