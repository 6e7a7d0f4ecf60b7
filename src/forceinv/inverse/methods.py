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

The rules share their start-up (``_begin``: evaluate the start point,
stop at once if it is singular or already converged), the projection of a
trial point (``_project``, ``_step_to``) and the acceptance of a
descent step with its convergence and stall checks (``_descend``), so
each rule's body is its own update.  They live in four modules, and this one
re-exports their public names (codes, work-vector layout, tolerances, rules):
:mod:`.method_common` (the codes, the work vector and the shared helpers),
:mod:`.method_newton` (newton, newton_plain, lm_scaled with its kink-sliding
steps, lm_plain), :mod:`.method_quasi_newton` (broyden, secant) and
:mod:`.method_gradient` (momentum, nesterov, adam, rmsprop).

Each rule returns a status: converged (weighted residual norm <= tol),
stationary (no further decrease possible: projected gradient ~ 0, a stalled
step, stagnation or a failed line search), iteration limit or singular.
The kernel (:mod:`.kernel`) labels a stationary stop above tol "unreachable"
(best point on the input box), "saturated" (tires at their friction limit) or
"stalled" (tires short of it); :mod:`.solver` explains the labels.
"""

from __future__ import annotations

from forceinv.inverse.method_common import (
    ADAM,
    BROYDEN,
    HISTORY,
    LINE_SEARCH_STEPS,
    LM_PLAIN,
    LM_SCALED,
    MAX_STEP,
    METHOD_CODES,
    METHODS,
    MIN_STEP_SHARE,
    MOMENTUM,
    N_WORK,
    NESTEROV,
    NEWTON,
    NEWTON_PLAIN,
    PLAIN_METHODS,
    RMSPROP,
    RUNNING,
    SECANT,
    SINGULAR_RCOND,
    ST_CONVERGED,
    ST_LIMIT,
    ST_SINGULAR,
    ST_STATIONARY,
    STAGNATION_SHARE,
    STAGNATION_WINDOW,
    STAGNATION_WINDOW_FIRST_ORDER,
    STAGNATION_WINDOW_LM,
    STALL,
    STATIONARY_GRADIENT,
    T_ACCEPTED,
    T_BEST_COST,
    T_BEST_RES0,
    T_BEST_RES1,
    T_BEST_RES2,
    T_BEST_USAGE,
    T_BEST_Z0,
    T_BEST_Z1,
    T_HISTORY,
    T_ITER,
    T_VIOLATIONS,
    W_APPROX,
    W_BOX,
    W_BUF,
    W_BUF_T,
    W_JAC,
    W_JAC_T,
    W_RES,
    W_RES_T,
    W_SCRATCH,
    W_TRACK,
    W_Z,
    new_work,
    reset_work,
)
from forceinv.inverse.method_gradient import (
    ADAM_ALPHA,
    ADAM_BETA1,
    ADAM_BETA2,
    MOMENTUM_BETA,
    RMSPROP_ETA,
    RMSPROP_RHO,
    first_order,
)
from forceinv.inverse.method_newton import (
    BOX_SHARE,
    COMPASS_ROUNDS,
    FOLD_RESTART_RESIDUAL,
    KINK_GAIN,
    KINK_JUMP,
    KINK_PROBE,
    KINK_RANK_ONE,
    KINK_STEPS,
    KINK_USAGE,
    LM_TAU_PLAIN,
    LM_TAU_SCALED,
    NEWTON_PLAIN_DAMPING,
    damped_newton_plain,
    gauss_newton,
    levenberg_marquardt,
    lm_with_fold_restart,
)
from forceinv.inverse.method_quasi_newton import (
    quasi_newton,
)

__all__ = [
    "METHODS",
    "NEWTON",
    "BROYDEN",
    "MOMENTUM",
    "LM_SCALED",
    "NESTEROV",
    "SECANT",
    "LM_PLAIN",
    "NEWTON_PLAIN",
    "ADAM",
    "RMSPROP",
    "METHOD_CODES",
    "PLAIN_METHODS",
    "ST_CONVERGED",
    "ST_STATIONARY",
    "ST_LIMIT",
    "ST_SINGULAR",
    "W_BUF",
    "W_BUF_T",
    "W_SCRATCH",
    "W_RES",
    "W_JAC",
    "W_RES_T",
    "W_JAC_T",
    "W_Z",
    "W_BOX",
    "W_APPROX",
    "W_TRACK",
    "T_BEST_COST",
    "T_BEST_Z0",
    "T_BEST_Z1",
    "T_BEST_USAGE",
    "T_BEST_RES0",
    "T_BEST_RES1",
    "T_BEST_RES2",
    "T_ITER",
    "T_VIOLATIONS",
    "T_ACCEPTED",
    "T_HISTORY",
    "HISTORY",
    "N_WORK",
    "STATIONARY_GRADIENT",
    "STALL",
    "SINGULAR_RCOND",
    "STAGNATION_WINDOW",
    "STAGNATION_WINDOW_LM",
    "STAGNATION_WINDOW_FIRST_ORDER",
    "STAGNATION_SHARE",
    "MAX_STEP",
    "FOLD_RESTART_RESIDUAL",
    "COMPASS_ROUNDS",
    "KINK_STEPS",
    "KINK_USAGE",
    "KINK_PROBE",
    "KINK_JUMP",
    "KINK_RANK_ONE",
    "KINK_GAIN",
    "BOX_SHARE",
    "LM_TAU_SCALED",
    "LM_TAU_PLAIN",
    "NEWTON_PLAIN_DAMPING",
    "MOMENTUM_BETA",
    "ADAM_BETA1",
    "ADAM_BETA2",
    "ADAM_ALPHA",
    "RMSPROP_RHO",
    "RMSPROP_ETA",
    "LINE_SEARCH_STEPS",
    "MIN_STEP_SHARE",
    "new_work",
    "reset_work",
    "RUNNING",
    "levenberg_marquardt",
    "lm_with_fold_restart",
    "gauss_newton",
    "damped_newton_plain",
    "quasi_newton",
    "first_order",
]
