"""The Newton / Levenberg-Marquardt family of :mod:`.methods` (thesis Table 7).

``lm_scaled`` (:func:`lm_with_fold_restart`: projected LM, then the kink-sliding
steps along the drive-force kink of eq. (19-20), a compass probe and one restart
across the front tire's peak), ``lm_plain`` (:func:`levenberg_marquardt` in raw
units), ``newton`` (:func:`gauss_newton` with Armijo backtracking) and
``newton_plain`` (:func:`damped_newton_plain`).  :mod:`.methods` describes each rule.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.inverse.jacobian import (
    Q_R,
    Q_S1,
    Q_VX,
    Q_VY,
    Q_W0,
)
from forceinv.inverse.method_common import (
    LINE_SEARCH_STEPS,
    MAX_STEP,
    MIN_STEP_SHARE,
    N_WORK,
    RUNNING,
    ST_CONVERGED,
    ST_LIMIT,
    ST_SINGULAR,
    ST_STATIONARY,
    STAGNATION_WINDOW,
    STAGNATION_WINDOW_LM,
    T_BEST_COST,
    T_BEST_RES2,
    T_BEST_USAGE,
    T_BEST_Z0,
    T_BEST_Z1,
    T_ITER,
    T_VIOLATIONS,
    W_BOX,
    W_BUF,
    W_JAC,
    W_JAC_T,
    W_RES,
    W_RES_T,
    W_TRACK,
    W_Z,
    _accept,
    _begin,
    _cap,
    _clip,
    _compass_probe,
    _descend,
    _free,
    _gradient_scale,
    _normal,
    _project,
    _solve_free,
    _stagnated,
    _stationary,
    _step_to,
    _trial,
)
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle import planar

FOLD_RESTART_RESIDUAL = 0.2
"""lm_scaled restarts across the front tire's peak only when it stops stationary with a
weighted residual below this [m/s^2]: a near miss next to the fold of the force map (a
farther demand is a compromise, and the far side of the peak is no better place for it)."""

COMPASS_ROUNDS = 1
"""lm_scaled: compass probes (and LM resumed from a better probe) after a stagnation stop;
0 turns them off."""

KINK_STEPS = 2
"""lm_scaled: most kink-sliding steps (:func:`_kink_step`) after its stationary stops on the
friction circle; 0 turns them off."""
KINK_USAGE = 1.0 - 1e-3
"""... tried only where the best point's friction usage is at least this (the drive-force
limit of eq. 19-20 puts a kink into the cost exactly on an axle's friction circle) ..."""
KINK_PROBE = 1e-3
"""... from two probes this far (in z) on either side of the best point along the force
axis, then the steer axis: a Jacobian that jumps between them marks the kink ..."""
KINK_JUMP = 0.05
"""... a jump of at least this share of |J| (a smooth cost changes its Jacobian by about
KINK_PROBE times its curvature between them) ..."""
KINK_RANK_ONE = 0.1
"""... that is rank one to within this share (one kink line: the Jacobians of its two sides
differ by v n^T, n the line's normal) ..."""
KINK_GAIN = 1e-4
"""... and the sliding stops once a step lowers the best residual norm by less than this
share."""

BOX_SHARE = 1e-9
"""A coordinate within this share of the box width from a bound counts as on it."""

LM_TAU_SCALED = 1e-6
LM_TAU_PLAIN = 1e-3
NEWTON_PLAIN_DAMPING = 1e-6


@njit(cache=True, error_model="numpy")
def levenberg_marquardt(p, q, w, max_iter, tau, limit, window):
    """Projected LM with Nielsen's damping update (lm_scaled, lm_plain).

    Steps are capped at ``limit`` per coordinate; ``window`` > 0 enables the
    stagnation stop over that many accepted steps.
    """
    cost, goal, status = _begin(p, q, w)
    if status != RUNNING:
        return status
    g0, g1, h00, h01, h11 = _normal(w, W_JAC, W_RES, q)
    damping = tau * max(h00, h11)
    nu = 2.0
    while w[T_ITER] < max_iter:
        if window > 0 and _stagnated(w, window):
            return ST_STATIONARY
        if _stationary(w, g0, g1, _gradient_scale(w, q, cost)):
            return ST_STATIONARY
        free0, free1 = _free(w, g0, g1)
        d0, d1, ok = _solve_free(h00, h01, h11, g0, g1, damping, free0, free1)
        d0, d1 = _cap(d0, d1, limit)
        t0, t1 = _step_to(w, d0, d1)
        s0 = t0 - w[W_Z]
        s1 = t1 - w[W_Z + 1]
        predicted = -(g0 * s0 + g1 * s1) - 0.5 * (h00 * s0 * s0 + 2.0 * h01 * s0 * s1
                                                  + h11 * s1 * s1)
        if not ok or not predicted > 0.0:
            if damping <= 0.0:
                damping = tau * (h00 + h11) + 1e-300
            damping *= nu
            nu *= 2.0
            if damping > 1e30 * (h00 + h11 + 1e-300) or nu > 1e300:
                return ST_STATIONARY
            continue
        cost_t = _trial(p, q, w, t0, t1)
        gain = (cost - cost_t) / predicted
        if gain > 1e-4:
            status = _descend(p, w, t0, t1, cost_t, cost, goal)
            if status != RUNNING:
                return status
            cost = cost_t
            g0, g1, h00, h01, h11 = _normal(w, W_JAC, W_RES, q)
            damping *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
            nu = 2.0
        else:
            # Rejected: raise the damping so that the next step is at most a quarter of
            # this one (|d| <= |g| / damping for H >= 0), and at least by Nielsen's factor.
            step = math.sqrt(s0 * s0 + s1 * s1)
            gradient = math.sqrt(g0 * g0 + g1 * g1)
            damping = max(damping * nu, 4.0 * gradient / step if step > 0.0 else 0.0)
            nu *= 2.0
    return ST_LIMIT


@njit(cache=True, error_model="numpy")
def _lm_from(p, q, w, max_iter, z0, z1, status):
    """Run lm_scaled's LM again from (z0, z1) on the budget left; the tracker keeps the
    better of the two runs (best point and its status), iterations and violations add up."""
    keep = np.empty(N_WORK - W_TRACK)
    for i in range(N_WORK - W_TRACK):
        keep[i] = w[W_TRACK + i]
    w[W_Z] = z0
    w[W_Z + 1] = z1
    used = keep[T_ITER - W_TRACK]
    again = levenberg_marquardt(p, q, w, max_iter - used, LM_TAU_SCALED, MAX_STEP,
                                STAGNATION_WINDOW_LM)
    w[T_ITER] += used
    w[T_VIOLATIONS] += keep[T_VIOLATIONS - W_TRACK]
    if w[T_BEST_COST] < keep[T_BEST_COST - W_TRACK]:
        return again
    for k in range(T_BEST_COST, T_BEST_RES2 + 1):  # the earlier run's best point stands
        w[k] = keep[k - W_TRACK]
    return status


@njit(cache=True, error_model="numpy")
def _weighted_model(q, w, at_res, at_jac, r, jac):
    """The weighted residual W^1/2 rho and Jacobian W^1/2 J (row-major) from the slots
    ``at_res``/``at_jac`` into ``r`` (3) and ``jac`` (6); returns |W^1/2 J|_F."""
    size = 0.0
    for i in range(3):
        root = math.sqrt(q[Q_W0 + i])
        r[i] = root * w[at_res + i]
        jac[2 * i] = root * w[at_jac + 2 * i]
        jac[2 * i + 1] = root * w[at_jac + 2 * i + 1]
        size += jac[2 * i] * jac[2 * i] + jac[2 * i + 1] * jac[2 * i + 1]
    return math.sqrt(size)


@njit(cache=True, error_model="numpy")
def _kink_line(q, w, r, jac, jac_size, h0, h1):
    """The step from a point ``b`` (weighted model ``r``, ``jac``) to the minimiser of its
    linear model on the kink line between ``b`` and ``b + h``, whose evaluation is in the
    trial slots; returns ``(ok, d0, d1)``, ok False where the Jacobians show no kink.

    A kink: the trial's weighted Jacobian differs from ``jac`` by a jump of at
    least KINK_JUMP |jac| that is rank one, ``D = v n^T`` to within
    KINK_RANK_ONE (``n`` the line's unit normal).  The line ``n . d = c``
    follows from the continuity of the residual across it,
    ``v c = r + J_t h - r_t``; on it both sides' linear models agree, and the
    step minimises ``|r + J (c n + s t)|`` over ``s`` (``t`` the line's
    direction).
    """
    d_size = 0.0
    row_size = 0.0
    n0 = n1 = 0.0
    for i in range(3):
        root = math.sqrt(q[Q_W0 + i])
        e0 = root * w[W_JAC_T + 2 * i] - jac[2 * i]
        e1 = root * w[W_JAC_T + 2 * i + 1] - jac[2 * i + 1]
        size = e0 * e0 + e1 * e1
        d_size += size
        if size > row_size:
            row_size = size
            n0 = e0
            n1 = e1
    if not math.sqrt(d_size) > KINK_JUMP * jac_size:
        return False, 0.0, 0.0  # smooth between the two points: no kink
    length = math.sqrt(row_size)
    n0 /= length
    n1 /= length
    vv = 0.0
    vc = 0.0
    misfit = 0.0
    for i in range(3):
        root = math.sqrt(q[Q_W0 + i])
        p0 = root * w[W_JAC_T + 2 * i]
        p1 = root * w[W_JAC_T + 2 * i + 1]
        e0 = p0 - jac[2 * i]
        e1 = p1 - jac[2 * i + 1]
        v = e0 * n0 + e1 * n1
        misfit += (e0 - v * n0) ** 2 + (e1 - v * n1) ** 2
        vv += v * v
        vc += v * (r[i] + p0 * h0 + p1 * h1 - root * w[W_RES_T + i])
    if misfit > (KINK_RANK_ONE * KINK_RANK_ONE) * d_size or not vv > 0.0:
        return False, 0.0, 0.0
    c = vc / vv
    tan0 = -n1
    tan1 = n0
    jr = 0.0
    jj = 0.0
    for i in range(3):
        along = jac[2 * i] * tan0 + jac[2 * i + 1] * tan1
        rest = r[i] + c * (jac[2 * i] * n0 + jac[2 * i + 1] * n1)
        jr += along * rest
        jj += along * along
    if not jj > 0.0:
        return False, 0.0, 0.0
    s = -jr / jj
    return True, c * n0 + s * tan0, c * n1 + s * tan1


@njit(cache=True, error_model="numpy")
def _kink_step(p, q, w, max_iter):
    """One Gauss-Newton step along the kink line through the best point (lm_scaled).

    Where an axle's drive force is at its friction-circle limit (eq. 19-20)
    the cost is piecewise smooth with a kink along the line where the limit
    starts to bind; its constrained minimum often lies on that line, which
    LM's one-sided linear model cannot follow (it crawls, then stops by
    stagnation).  Probes ``KINK_PROBE`` either side of the best point (force
    axis, then steer axis) give the other side's Jacobian; the first that
    shows a kink (:func:`_kink_line`) gives the step, capped at MAX_STEP and
    halved up to three times.

    Returns ``(found, z0, z1, cost)``: whether a trial point lowered the best
    cost, that point and its cost (its evaluation is in the trial slots).
    """
    b0 = w[T_BEST_Z0]
    b1 = w[T_BEST_Z1]
    if w[W_Z] != b0 or w[W_Z + 1] != b1:  # the current point is not the best one
        if w[T_ITER] >= max_iter or _trial(p, q, w, b0, b1) == math.inf:
            return False, b0, b1, math.inf
        at_res = W_RES_T
        at_jac = W_JAC_T
    else:
        at_res = W_RES
        at_jac = W_JAC
    r = np.empty(3)
    jac = np.empty(6)
    jac_size = _weighted_model(q, w, at_res, at_jac, r, jac)
    best = w[T_BEST_COST]
    for k in range(4):
        if w[T_ITER] >= max_iter:
            break
        h = KINK_PROBE if k % 2 == 0 else -KINK_PROBE
        t0, t1 = _project(w, b0 + (h if k < 2 else 0.0), b1 + (h if k >= 2 else 0.0))
        if t0 == b0 and t1 == b1:
            continue
        cost_t = _trial(p, q, w, t0, t1)
        if cost_t == math.inf:
            continue
        if cost_t < best:
            return True, t0, t1, cost_t  # the probe is better: the stop was short of the line
        ok, d0, d1 = _kink_line(q, w, r, jac, jac_size, t0 - b0, t1 - b1)
        if not ok:
            continue
        d0, d1 = _cap(d0, d1, MAX_STEP)
        for _ in range(4):
            if w[T_ITER] >= max_iter:
                break
            t0, t1 = _project(w, b0 + d0, b1 + d1)
            cost_t = _trial(p, q, w, t0, t1)
            if cost_t < best:
                return True, t0, t1, cost_t
            d0 *= 0.5
            d1 *= 0.5
        return False, b0, b1, math.inf
    return False, b0, b1, math.inf


@njit(cache=True, error_model="numpy")
def _kink_slide(p, q, w, max_iter):
    """Up to KINK_STEPS :func:`_kink_step` from the best point while they gain (lm_scaled);
    each better trial point becomes the current and best one."""
    for _ in range(KINK_STEPS):
        if w[T_BEST_USAGE] < KINK_USAGE or w[T_ITER] >= max_iter:
            return
        before = w[T_BEST_COST]
        found, z0, z1, cost = _kink_step(p, q, w, max_iter)
        if not found:
            return
        _accept(p, w, z0, z1, cost)
        if cost > before * (1.0 - 2.0 * KINK_GAIN):
            return


@njit(cache=True, error_model="numpy")
def lm_with_fold_restart(p, q, w, max_iter):
    """lm_scaled: projected LM with compass probes at kinks, plus one restart on the far
    side of the front tire's peak.

    Near the boundary of what the car can do the cost has kinks (an axle at its
    friction circle: the exact Jacobian is one-sided there) that LM's linear
    model cannot see past, so LM crawls along them until the stagnation stop.
    Where the best point is on the friction circle, where the drive-force limit
    of eq. (19-20) starts to bind along a line, up to KINK_STEPS Gauss-Newton
    steps along that line follow (:func:`_kink_step`).  Then LM probes a
    MAX_STEP step along each coordinate from its best point and resumes from
    the first probe that lowers the cost (at most COMPASS_ROUNDS times).  And
    the force map folds over the tire peak: a
    demand can be met (or best approached) only past the peak slip while the
    start (the tire-law guess, pre-peak) leads LM into a local minimum at the
    friction limit.  When LM still stops stationary above tol but close to the
    demand (weighted residual <= FOLD_RESTART_RESIDUAL: a near miss by the
    fold) with its best drive force inside the box (a best point on the force
    bound is held by the box, not by the fold), it restarts once from the steer mirrored
    about the front peak slip (Fiala estimate atan(3 mu F_zf / C_f)) and keeps
    the better result.  All runs share the ``max_iter`` budget; demands LM
    meets are unaffected.
    """
    status = levenberg_marquardt(p, q, w, max_iter, LM_TAU_SCALED, MAX_STEP,
                                 STAGNATION_WINDOW_LM)
    if status != ST_STATIONARY or not w[T_BEST_COST] < math.inf:
        return status
    if KINK_STEPS > 0:
        _kink_slide(p, q, w, max_iter)
    for _ in range(COMPASS_ROUNDS):
        if status != ST_STATIONARY or w[T_ITER] >= max_iter:
            break
        found, z0, z1 = _compass_probe(p, q, w, max_iter)
        if not found:
            break
        status = _lm_from(p, q, w, max_iter, z0, z1, status)
    if (status != ST_STATIONARY or w[T_ITER] >= max_iter
            or w[T_BEST_COST] > 0.5 * FOLD_RESTART_RESIDUAL * FOLD_RESTART_RESIDUAL):
        return status
    force_width = w[W_BOX + 2] - w[W_BOX]
    if (w[T_BEST_Z0] <= w[W_BOX] + BOX_SHARE * force_width
            or w[T_BEST_Z0] >= w[W_BOX + 2] - BOX_SHARE * force_width):
        return status  # held by the drive-force bound, not by the fold
    # Mirror the front slip of the best point about the peak slip.
    s1 = q[Q_S1]
    flow = math.atan2(q[Q_VY] + p[pv.P_CG_TO_FRONT] * q[Q_R], q[Q_VX])
    slip = w[T_BEST_Z1] * s1 - flow
    load = w[W_BUF + planar.R_FZ_FRONT]
    peak_slip = math.atan(3.0 * p[pv.P_MU] * max(load, 0.0) / p[pv.P_STIFFNESS_FRONT])
    sign = 1.0 if slip >= 0.0 else -1.0
    mirrored = flow + sign * (2.0 * peak_slip - abs(slip))
    return _lm_from(p, q, w, max_iter, w[T_BEST_Z0],
                    _clip(mirrored / s1, w[W_BOX + 1], w[W_BOX + 3]), status)


@njit(cache=True, error_model="numpy")
def gauss_newton(p, q, w, max_iter):
    """Projected Gauss-Newton with Armijo backtracking (newton)."""
    cost, goal, status = _begin(p, q, w)
    if status != RUNNING:
        return status
    while w[T_ITER] < max_iter:
        if _stagnated(w, STAGNATION_WINDOW):
            return ST_STATIONARY
        g0, g1, h00, h01, h11 = _normal(w, W_JAC, W_RES, q)
        if _stationary(w, g0, g1, _gradient_scale(w, q, cost)):
            return ST_STATIONARY
        free0, free1 = _free(w, g0, g1)
        d0, d1, ok = _solve_free(h00, h01, h11, g0, g1, 0.0, free0, free1)
        if not ok:
            return ST_SINGULAR
        d0, d1 = _cap(d0, d1, MAX_STEP)
        step = 1.0
        accepted = False
        for _ in range(LINE_SEARCH_STEPS):
            if w[T_ITER] >= max_iter:
                return ST_LIMIT
            t0, t1 = _step_to(w, step * d0, step * d1)
            slope = g0 * (t0 - w[W_Z]) + g1 * (t1 - w[W_Z + 1])
            cost_t = _trial(p, q, w, t0, t1)
            if cost_t < cost and cost_t <= cost + 1e-4 * slope:
                status = _descend(p, w, t0, t1, cost_t, cost, goal)
                if status != RUNNING:
                    return status
                cost = cost_t
                accepted = True
                break
            step *= 0.5
        if not accepted:
            return ST_STATIONARY
    return ST_LIMIT


@njit(cache=True, error_model="numpy")
def damped_newton_plain(p, q, w, max_iter):
    """Damped least squares with fixed damping and full steps (newton_plain)."""
    cost, goal, status = _begin(p, q, w)
    if status != RUNNING:
        return status
    g0, g1, h00, h01, h11 = _normal(w, W_JAC, W_RES, q)
    damping = NEWTON_PLAIN_DAMPING * (h00 + h11)
    while w[T_ITER] < max_iter:
        g0, g1, h00, h01, h11 = _normal(w, W_JAC, W_RES, q)
        if _stationary(w, g0, g1, _gradient_scale(w, q, cost)):
            return ST_STATIONARY
        free0, free1 = _free(w, g0, g1)
        d0, d1, ok = _solve_free(h00, h01, h11, g0, g1, damping, free0, free1)
        if not ok:
            return ST_SINGULAR
        t0, t1 = _step_to(w, d0, d1)
        z0 = w[W_Z]
        z1 = w[W_Z + 1]
        if abs(t0 - z0) + abs(t1 - z1) <= MIN_STEP_SHARE * (1e-300 + abs(z0) + abs(z1)):
            return ST_STATIONARY
        cost_t = _trial(p, q, w, t0, t1)
        if cost_t == math.inf:
            return ST_SINGULAR
        _accept(p, w, t0, t1, cost_t)
        cost = cost_t
        if cost <= goal:
            return ST_CONVERGED
    return ST_LIMIT
