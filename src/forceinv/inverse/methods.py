"""The ten update rules of Table 7, as compiled box-constrained iterations.

All rules minimise ``f(z) = 0.5 sum_i w_i rho_i(z)^2`` (eq. 80 residual,
weights W) over the input box, in the variables ``z = S^-1 u``.  The scaled
rules use ``S = diag(m g, 0.3)``; the two *plain* rules (``lm_plain``,
``newton_plain``) use ``S = I``, i.e. raw units (N, rad).  The weights W
define the problem (which channels must match) and are used by every rule.

Notation: ``g = J^T W rho`` (gradient), ``H = J^T W J`` (Gauss-Newton
matrix), ``P`` the projection onto the box.  Every rule is projected, never
clipped after the fact: a coordinate sitting on a bound with the gradient
pushing outward is *active* and held fixed, the step is computed on the free
coordinates and the trial point is projected.  A model evaluation (which
also gives the exact Jacobian) is one *iteration*; rejected trials count.

==============  ===========================================================
``newton``        Gauss-Newton step ``-H^-1 g`` in scaled variables with a
                  backtracking (Armijo) line search; stops with "singular"
                  when H is numerically singular (Table 6, Newton Scaled;
                  Table 7's "Newton" is the weighted + scaled one).
``broyden``       Gauss-Newton with Good Broyden's rank-1 Jacobian update
                  ``B += (d_rho - B s) s^T / s^T s``; B starts as (and is
                  reset to) the exact Jacobian when a step fails.
``momentum``      heavy ball ``v = beta v - eta g``, ``z += v`` with
                  ``beta = 0.5``, ``eta = 1 / lambda_max(H)``; a step that
                  raises the cost is undone, the velocity zeroed and eta
                  halved.
``lm_scaled``     Levenberg-Marquardt ``-(H + lambda I)^-1 g`` in scaled
                  variables, lambda_0 = 1e-6 max diag(H), Nielsen's
                  gain-ratio update, a rejected step shrinks the next one
                  at least 4x; after a stationary stop on the friction
                  circle, steps along the drive-force kink, then a
                  compass probe, then one restart across the front tire's
                  peak when it stops above tol inside the force bounds
                  (:func:`lm_with_fold_restart`).
                  The default (Table 6 LM Scaled).
``nesterov``      Nesterov accelerated gradient, ``beta_k = k/(k+3)``,
                  ``eta = 1 / lambda_max(H)`` at the look-ahead point, with
                  adaptive restart (momentum reset, then eta halved) when
                  the cost rises.
``secant``        chord (frozen-Jacobian secant) method: Gauss-Newton steps
                  with the Jacobian of the last refresh; refreshed with the
                  exact one when a step fails, then the step is halved.
``lm_plain``      Levenberg-Marquardt in raw units with the textbook start
                  lambda_0 = 1e-3 max diag(H) (Madsen-Nielsen), same update.
``newton_plain``  damped least squares ``-(H + lambda I)^-1 g`` in raw units
                  with a fixed lambda = 1e-6 trace(H_0), full steps, no
                  line search (Table 6, Newton / damped least squares).
``adam``          Adam (beta1 0.9, beta2 0.999, alpha_0 0.05 in z) with the
                  step undone, moments reset and alpha halved on a cost rise.
``rmsprop``       RMSProp (rho 0.9, eta_0 0.05 in z), eta halved on a rise.
==============  ===========================================================

The cost-rise safeguards of the first-order rules are forceinv additions (the
thesis' versions had none and ran into its 900-iteration cap); they keep
every rule except ``newton_plain`` monotone, and every rule returns the best
point it visited, so the result is never worse than the start.

Two more forceinv additions, for demands the car cannot meet: the scaled
Newton-type rules cap a step at ``MAX_STEP`` per scaled coordinate, and all
rules but the plain ones stop as *stationary* when their accepted steps no
longer gain (the best residual norm falls by less than 0.1 % over the last
2 accepted steps; 4 for lm_scaled, 10 for the first-order rules).  Such minima sit on the
friction circle, where the drive-force limit makes the cost non-smooth and
iterates would otherwise crawl along the kink for dozens of iterations.

The rules share their start-up (:func:`_begin`: evaluate the start point,
stop at once if it is singular or already converged), the projection of a
trial point (:func:`_project`, :func:`_step_to`) and the acceptance of a
descent step with its convergence and stall checks (:func:`_descend`), so
each rule's body is its own update.

Each rule returns a status: converged (weighted residual norm <= tol),
stationary (no further decrease possible: projected gradient ~ 0, a stalled
step, stagnation or a failed line search), iteration limit or singular.
The kernel (:mod:`.kernel`) labels a stationary stop above tol "unreachable"
(best point on the input box), "saturated" (tires at their friction limit) or
"stalled" (tires short of it); :mod:`.solver` explains the labels.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.inverse.jacobian import (
    ELLIPSE_TOLERANCE,
    Q_HI0,
    Q_HI1,
    Q_LO0,
    Q_LO1,
    Q_R,
    Q_S0,
    Q_S1,
    Q_TOL,
    Q_VX,
    Q_VY,
    Q_W0,
    evaluate,
    friction_usage,
)
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle import planar

METHODS = ("newton", "broyden", "momentum", "lm_scaled", "nesterov", "secant", "lm_plain",
           "newton_plain", "adam", "rmsprop")
"""Method names in the order of Table 7 (codes 0..9)."""
(NEWTON, BROYDEN, MOMENTUM, LM_SCALED, NESTEROV, SECANT, LM_PLAIN, NEWTON_PLAIN, ADAM,
 RMSPROP) = range(10)
METHOD_CODES = {name: code for code, name in enumerate(METHODS)}
PLAIN_METHODS = (LM_PLAIN, NEWTON_PLAIN)

ST_CONVERGED, ST_STATIONARY, ST_LIMIT, ST_SINGULAR = range(4)

# One solve works in a single flat float64 vector ``w`` (one allocation, one array to pass
# around: handing many arrays between compiled functions costs reference counting):
_N = planar.N_RESPONSE
W_BUF = 0                   # planar response at the current point (R_* layout)
W_BUF_T = _N                # ... at the trial point
W_SCRATCH = 2 * _N          # ... scratch for finite differences
W_RES = 3 * _N              # residual rho (3) at the current point
W_JAC = W_RES + 3           # Jacobian d rho / d z (3 x 2, row-major: W_JAC + 2 i + j)
W_RES_T = W_JAC + 6         # residual at the trial point
W_JAC_T = W_RES_T + 3       # Jacobian at the trial point
W_Z = W_JAC_T + 6           # current point z (2)
W_BOX = W_Z + 2             # box in z: low_0, low_1, high_0, high_1
W_APPROX = W_BOX + 4        # quasi-Newton Jacobian approximation B (3 x 2)
W_TRACK = W_APPROX + 6      # tracker, below
(T_BEST_COST, T_BEST_Z0, T_BEST_Z1, T_BEST_USAGE, T_BEST_RES0, T_BEST_RES1, T_BEST_RES2,
 T_ITER, T_VIOLATIONS, T_ACCEPTED, T_HISTORY) = range(W_TRACK, W_TRACK + 11)
HISTORY = 16
"""Ring buffer of the best cost after each accepted step (for the stagnation test; longer
than the longest stagnation window)."""
N_WORK = T_HISTORY + HISTORY

STATIONARY_GRADIENT = 1e-9
"""Projected gradient below this share of |J| |rho|_W counts as stationary."""
STALL = 1e-14
"""An accepted step that lowers the cost by less than this share counts as stalled."""
SINGULAR_RCOND = 1e-13
"""det(H) below this share of H_00 H_11 counts as singular (Newton)."""

STAGNATION_WINDOW = 2
"""Accepted steps over which the best residual norm must fall by STAGNATION_SHARE ..."""
STAGNATION_WINDOW_LM = 4
"""... the same for lm_scaled (its damped steps gain less per step along a kink, and a
stop there is followed by the restart of :func:`lm_with_fold_restart`) ..."""
STAGNATION_WINDOW_FIRST_ORDER = 10
"""... the same for the first-order rules (slower by nature) ..."""
STAGNATION_SHARE = 1e-3
"""... or the method stops as stationary (a kinked minimum above tol: friction-circle
saturation makes the cost non-smooth there, and the iterates would crawl)."""
MAX_STEP = 0.2
"""Largest step of the scaled Newton-type rules per coordinate, in z = S^-1 u units
(0.2 m g, 0.06 rad): the tire model is only locally linear."""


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
MOMENTUM_BETA = 0.5
ADAM_BETA1 = 0.9
ADAM_BETA2 = 0.999
ADAM_ALPHA = 0.05
RMSPROP_RHO = 0.9
RMSPROP_ETA = 0.05
LINE_SEARCH_STEPS = 12
MIN_STEP_SHARE = 1e-10


@njit(cache=True, inline="always")
def new_work(q):
    """The work vector of one solve: box (from ``q``) set, tracker zeroed (the history ring
    is read only where it was written, see :func:`_stagnated`)."""
    w = np.empty(N_WORK)
    for i in range(W_TRACK, T_HISTORY):
        w[i] = 0.0
    w[W_BOX] = q[Q_LO0] / q[Q_S0]
    w[W_BOX + 1] = q[Q_LO1] / q[Q_S1]
    w[W_BOX + 2] = q[Q_HI0] / q[Q_S0]
    w[W_BOX + 3] = q[Q_HI1] / q[Q_S1]
    return w


@njit(cache=True)
def _clip(value, low, high):
    return min(max(value, low), high)


@njit(cache=True)
def _normal(w, at_jac, at_res, q):
    """Gradient g = J^T W rho and Gauss-Newton matrix H = J^T W J (h00, h01, h11)."""
    g0 = g1 = h00 = h01 = h11 = 0.0
    for i in range(3):
        weight = q[Q_W0 + i]
        j0 = w[at_jac + 2 * i]
        j1 = w[at_jac + 2 * i + 1]
        r = w[at_res + i]
        g0 += weight * j0 * r
        g1 += weight * j1 * r
        h00 += weight * j0 * j0
        h01 += weight * j0 * j1
        h11 += weight * j1 * j1
    return g0, g1, h00, h01, h11


@njit(cache=True)
def _gradient_scale(w, q, cost):
    """|J|_W |rho|_W at the current point: the natural size of the gradient there."""
    jmax = 0.0
    for i in range(3):
        weight = math.sqrt(q[Q_W0 + i])
        jmax = max(jmax, weight * abs(w[W_JAC + 2 * i]), weight * abs(w[W_JAC + 2 * i + 1]))
    return jmax * math.sqrt(2.0 * cost)


@njit(cache=True)
def _stationary(w, g0, g1, scale):
    """First-order optimality on the box: the projected gradient vanishes."""
    z0 = w[W_Z]
    z1 = w[W_Z + 1]
    pg0 = z0 - _clip(z0 - g0, w[W_BOX], w[W_BOX + 2])
    pg1 = z1 - _clip(z1 - g1, w[W_BOX + 1], w[W_BOX + 3])
    return max(abs(pg0), abs(pg1)) <= STATIONARY_GRADIENT * scale


@njit(cache=True)
def _free(w, g0, g1):
    """Which coordinates may move: not on a bound with the gradient pushing outward."""
    z0 = w[W_Z]
    z1 = w[W_Z + 1]
    free0 = not ((z0 <= w[W_BOX] and g0 > 0.0) or (z0 >= w[W_BOX + 2] and g0 < 0.0))
    free1 = not ((z1 <= w[W_BOX + 1] and g1 > 0.0) or (z1 >= w[W_BOX + 3] and g1 < 0.0))
    return free0, free1


@njit(cache=True)
def _solve_free(h00, h01, h11, g0, g1, damping, free0, free1):
    """Solve (H + damping I) d = -g on the free coordinates; returns (d0, d1, ok)."""
    a = h00 + damping
    c = h11 + damping
    if free0 and free1:
        det = a * c - h01 * h01
        if not (det > SINGULAR_RCOND * a * c) or not (a > 0.0 and c > 0.0):
            return 0.0, 0.0, False
        return (-c * g0 + h01 * g1) / det, (h01 * g0 - a * g1) / det, True
    if free0:
        if not a > 0.0:
            return 0.0, 0.0, False
        return -g0 / a, 0.0, True
    if free1:
        if not c > 0.0:
            return 0.0, 0.0, False
        return 0.0, -g1 / c, True
    return 0.0, 0.0, True


@njit(cache=True)
def _largest_eigenvalue(h00, h01, h11):
    half = 0.5 * (h00 - h11)
    return 0.5 * (h00 + h11) + math.sqrt(half * half + h01 * h01)


@njit(cache=True)
def _cap(d0, d1, limit):
    """Scale the step so that no coordinate moves more than ``limit``."""
    size = max(abs(d0), abs(d1))
    if size > limit:
        return d0 * limit / size, d1 * limit / size
    return d0, d1


@njit(cache=True)
def _stagnated(w, window):
    """The best residual norm fell by less than STAGNATION_SHARE over the last ``window``
    accepted steps (ring buffer of the best cost after each accepted step, see _accept).

    Rejected trials do not count: a method still adapting its step (LM damping,
    halving) is not stagnating; one whose accepted steps no longer gain is.
    """
    accepted = int(w[T_ACCEPTED])
    if accepted <= window:
        return False
    past = w[T_HISTORY + (accepted - 1 - window) % HISTORY]
    # cost = 0.5 |rho|^2: a relative norm decrease s is a cost decrease of about 2 s.
    return w[T_BEST_COST] > past * (1.0 - 2.0 * STAGNATION_SHARE)


@njit(cache=True)
def _trial(p, q, w, t0, t1):
    """Evaluate a trial point into the trial slots (one iteration); inf if not finite."""
    w[T_ITER] += 1.0
    cost = evaluate(p, q, t0, t1, w, W_BUF_T, W_RES_T, W_JAC_T, W_SCRATCH)
    if not math.isfinite(cost):
        return math.inf
    for i in range(6):
        if not math.isfinite(w[W_JAC_T + i]):
            return math.inf
    return cost


@njit(cache=True)
def _accept(p, w, t0, t1, cost):
    """Make the trial point the current one; friction-ellipse check, best point, history."""
    w[W_Z] = t0
    w[W_Z + 1] = t1
    for i in range(_N):
        w[W_BUF + i] = w[W_BUF_T + i]
    for i in range(9):  # residual and Jacobian
        w[W_RES + i] = w[W_RES_T + i]
    usage = friction_usage(w, W_BUF, p)
    if usage > 1.0 + ELLIPSE_TOLERANCE:
        w[T_VIOLATIONS] += 1.0
    if cost < w[T_BEST_COST]:
        w[T_BEST_COST] = cost
        w[T_BEST_Z0] = t0
        w[T_BEST_Z1] = t1
        w[T_BEST_USAGE] = usage
        w[T_BEST_RES0] = w[W_RES]
        w[T_BEST_RES1] = w[W_RES + 1]
        w[T_BEST_RES2] = w[W_RES + 2]
    w[T_HISTORY + int(w[T_ACCEPTED]) % HISTORY] = w[T_BEST_COST]
    w[T_ACCEPTED] += 1.0


@njit(cache=True)
def _start(p, q, w):
    """Evaluate the start point ``w[W_Z]`` (not an iteration) and make it the current one."""
    z0 = w[W_Z]
    z1 = w[W_Z + 1]
    w[T_BEST_COST] = math.inf
    w[T_BEST_Z0] = z0
    w[T_BEST_Z1] = z1
    w[T_VIOLATIONS] = 0.0
    w[T_ACCEPTED] = 0.0
    cost = _trial(p, q, w, z0, z1)
    w[T_ITER] = 0.0
    if cost < math.inf:
        _accept(p, w, z0, z1, cost)
    return cost


RUNNING = -1
"""Status of a rule that goes on iterating (the ST_* codes end it)."""


@njit(cache=True, inline="always")
def _begin(p, q, w):
    """Start-up shared by every rule: evaluate the start point ``w[W_Z]``.

    Returns ``(cost, goal, status)``: ``goal`` = 0.5 tol^2 (the cost at the
    tolerance), ``status`` ST_SINGULAR (no finite model value at the start),
    ST_CONVERGED (the start already meets tol) or RUNNING.
    """
    goal = 0.5 * q[Q_TOL] * q[Q_TOL]
    cost = _start(p, q, w)
    if cost == math.inf:
        return cost, goal, ST_SINGULAR
    if cost <= goal:
        return cost, goal, ST_CONVERGED
    return cost, goal, RUNNING


@njit(cache=True, inline="always")
def _descend(p, w, t0, t1, cost_t, cost, goal):
    """Accept a trial that lowered the cost from ``cost`` to ``cost_t`` (shared by the
    monotone rules): ST_CONVERGED at the goal, ST_STATIONARY when the step stalled
    (gain <= STALL share of the cost), else RUNNING."""
    _accept(p, w, t0, t1, cost_t)
    if cost_t <= goal:
        return ST_CONVERGED
    if cost - cost_t <= STALL * cost:
        return ST_STATIONARY
    return RUNNING


@njit(cache=True, inline="always")
def _project(w, x0, x1):
    """The point (x0, x1) projected onto the box in z (the operator P)."""
    return (_clip(x0, w[W_BOX], w[W_BOX + 2]), _clip(x1, w[W_BOX + 1], w[W_BOX + 3]))


@njit(cache=True, inline="always")
def _step_to(w, d0, d1):
    """The trial point P(z + d)."""
    return _project(w, w[W_Z] + d0, w[W_Z + 1] + d1)


@njit(cache=True)
def _copy_jacobian(w):
    """B <- the exact Jacobian at the current point (quasi-Newton refresh)."""
    for i in range(6):
        w[W_APPROX + i] = w[W_JAC + i]


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def _compass_probe(p, q, w, max_iter):
    """Probe a MAX_STEP step along each coordinate from the best point (a compass search
    step); returns (found, z0, z1): the first probe that lowers the best cost."""
    b0 = w[T_BEST_Z0]
    b1 = w[T_BEST_Z1]
    for k in range(4):
        if w[T_ITER] >= max_iter:
            break
        d = MAX_STEP if k % 2 == 0 else -MAX_STEP
        t0, t1 = _project(w, b0 + (d if k < 2 else 0.0), b1 + (d if k >= 2 else 0.0))
        if t0 == b0 and t1 == b1:
            continue
        if _trial(p, q, w, t0, t1) < w[T_BEST_COST]:
            return True, t0, t1
    return False, b0, b1


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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
