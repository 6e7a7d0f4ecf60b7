"""The shared machinery of the update rules of :mod:`.methods` (thesis Table 7).

Method and status codes, the layout of the one flat work vector a solve runs in,
the tolerances every rule shares, and the helpers each rule is built from: the
normal equations on the free coordinates (:func:`_normal`, :func:`_free`,
:func:`_solve_free`), the start-up (:func:`_begin`: evaluate the start point, stop at
once if it is singular or already converged), the projection of a trial point
(:func:`_project`, :func:`_step_to`), the acceptance of a descent step with its
convergence and stall checks (:func:`_descend`, :func:`_stagnated`) and the compass
probe of lm_scaled (:func:`_compass_probe`).  The names without an underscore are
re-exported by :mod:`.methods`; the underscored helpers are private to the rule modules.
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
    Q_S0,
    Q_S1,
    Q_TOL,
    Q_W0,
    evaluate,
    friction_usage,
)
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

LINE_SEARCH_STEPS = 12
MIN_STEP_SHARE = 1e-10


@njit(cache=True, error_model="numpy", inline="always")
def new_work(q):
    """The work vector of one solve: box (from ``q``) set, tracker zeroed (the history ring
    is read only where it was written, see :func:`_stagnated`)."""
    w = np.empty(N_WORK)
    reset_work(w, q)
    return w


@njit(cache=True, error_model="numpy", inline="always")
def reset_work(w, q):
    """Prepare the work vector ``w`` (length N_WORK) for a solve of ``q``: what
    :func:`new_work` does, in a vector that a batch reuses from one demand to the next."""
    for i in range(W_TRACK, T_HISTORY):
        w[i] = 0.0
    w[W_BOX] = q[Q_LO0] / q[Q_S0]
    w[W_BOX + 1] = q[Q_LO1] / q[Q_S1]
    w[W_BOX + 2] = q[Q_HI0] / q[Q_S0]
    w[W_BOX + 3] = q[Q_HI1] / q[Q_S1]


@njit(cache=True, error_model="numpy")
def _clip(value, low, high):
    return min(max(value, low), high)


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _gradient_scale(w, q, cost):
    """|J|_W |rho|_W at the current point: the natural size of the gradient there."""
    jmax = 0.0
    for i in range(3):
        weight = math.sqrt(q[Q_W0 + i])
        jmax = max(jmax, weight * abs(w[W_JAC + 2 * i]), weight * abs(w[W_JAC + 2 * i + 1]))
    return jmax * math.sqrt(2.0 * cost)


@njit(cache=True, error_model="numpy")
def _stationary(w, g0, g1, scale):
    """First-order optimality on the box: the projected gradient vanishes."""
    z0 = w[W_Z]
    z1 = w[W_Z + 1]
    pg0 = z0 - _clip(z0 - g0, w[W_BOX], w[W_BOX + 2])
    pg1 = z1 - _clip(z1 - g1, w[W_BOX + 1], w[W_BOX + 3])
    return max(abs(pg0), abs(pg1)) <= STATIONARY_GRADIENT * scale


@njit(cache=True, error_model="numpy")
def _free(w, g0, g1):
    """Which coordinates may move: not on a bound with the gradient pushing outward."""
    z0 = w[W_Z]
    z1 = w[W_Z + 1]
    free0 = not ((z0 <= w[W_BOX] and g0 > 0.0) or (z0 >= w[W_BOX + 2] and g0 < 0.0))
    free1 = not ((z1 <= w[W_BOX + 1] and g1 > 0.0) or (z1 >= w[W_BOX + 3] and g1 < 0.0))
    return free0, free1


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _largest_eigenvalue(h00, h01, h11):
    half = 0.5 * (h00 - h11)
    return 0.5 * (h00 + h11) + math.sqrt(half * half + h01 * h01)


@njit(cache=True, error_model="numpy")
def _cap(d0, d1, limit):
    """Scale the step so that no coordinate moves more than ``limit``."""
    size = max(abs(d0), abs(d1))
    if size > limit:
        return d0 * limit / size, d1 * limit / size
    return d0, d1


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy", inline="always")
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


@njit(cache=True, error_model="numpy", inline="always")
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


@njit(cache=True, error_model="numpy", inline="always")
def _project(w, x0, x1):
    """The point (x0, x1) projected onto the box in z (the operator P)."""
    return (_clip(x0, w[W_BOX], w[W_BOX + 2]), _clip(x1, w[W_BOX + 1], w[W_BOX + 3]))


@njit(cache=True, error_model="numpy", inline="always")
def _step_to(w, d0, d1):
    """The trial point P(z + d)."""
    return _project(w, w[W_Z] + d0, w[W_Z + 1] + d1)


@njit(cache=True, error_model="numpy")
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
