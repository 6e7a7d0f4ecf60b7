"""Residual and Jacobian evaluation: exact (chain rule) or finite differences, eq. (81).

The compiled solvers describe one inverse problem by a flat float64 array
``q`` (layout ``Q_*`` below: operating point, eq. (80) target, weights, input
scaling, box, tolerance, Jacobian mode, model) and evaluate it with
:func:`evaluate`, which fills the raw residual ``rho`` (3) and the Jacobian
``d rho / d z`` (3 x 2) with respect to the *scaled* inputs ``z = S^-1 u``
into slots of the solver's work vector.

Jacobian modes:

* exact (``JAC_EXACT``): the analytic partials the planar kernel returns
  (``R_DVX_DF`` ... ``R_DR_DSTEER``), one model evaluation per point;
* finite differences (``JAC_FD``): eq. (81), forward differences with
  ``eps_F = max(1, |F_in|) 1e-6`` N and ``eps_delta = 1e-6`` rad, three model
  evaluations per point (what the thesis' MATLAB scripts did).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.errors import SolverError
from forceinv.inverse.target import packed_params, resolve_model, state_vector
from forceinv.vehicle import kinematic_body, planar
from forceinv.vehicle import parameter_vector as pv

(Q_VX, Q_VY, Q_R, Q_LT, Q_Y0, Q_Y1, Q_Y2, Q_W0, Q_W1, Q_W2, Q_S0, Q_S1, Q_LO0, Q_LO1,
 Q_HI0, Q_HI1, Q_TOL, Q_JAC, Q_MODEL, Q_RESIST, Q_FLOW_FRONT, Q_SLIP_REAR) = range(22)
N_Q = 22
"""``Q_RESIST``, ``Q_FLOW_FRONT``, ``Q_SLIP_REAR``: the state-only terms of the planar
model (F_resist(v_x), atan2(v_y + a r, v_x), -atan2(v_y - b r, v_x)), computed once per
solve and handed to :func:`forceinv.vehicle.planar.planar_forces_from`."""

MODEL_DYNAMIC, MODEL_ENHANCED, MODEL_KINEMATIC_BODY = 0, 1, 2
"""Model codes (``q[Q_MODEL]``): which force kernel :func:`response_into` evaluates."""

JAC_EXACT, JAC_FD = 0, 1
JACOBIAN_MODES = {"exact": JAC_EXACT, "fd": JAC_FD}

FD_STEP_FORCE = 1e-6
"""Relative force step of eq. (81): eps_F = max(1, |F_in|) * 1e-6 [N]."""
FD_STEP_STEER = 1e-6
"""Steer step of eq. (81) [rad]."""

ELLIPSE_TOLERANCE = 1e-6
"""Relative slack of the friction-ellipse check sqrt(F_x^2 + F_y^2) <= mu F_z (1 + tol)."""

_RESPONSE_ROWS = (planar.R_DVX, planar.R_DVY, planar.R_DR)
assert planar.N_RESPONSE == 21, "response_into() copies 21 response entries"
assert _RESPONSE_ROWS == (0, 1, 2), "evaluate() reads the accelerations as rows 0..2"


@njit(cache=True, error_model="numpy", inline="always")
def response_into(p, q, force, steer, w, at):
    """The model's planar response at ``u = (force, steer)`` into ``w[at:at + N_RESPONSE]``."""
    if q[Q_MODEL] == MODEL_KINEMATIC_BODY:
        values = kinematic_body._forces(q[Q_VX], q[Q_VY], q[Q_R], force, steer, p)
    else:
        values = planar.planar_forces_from(q[Q_VX], q[Q_VY], q[Q_R], force, steer, q[Q_LT],
                                           0.0, 0.0, q[Q_RESIST], q[Q_FLOW_FRONT],
                                           q[Q_SLIP_REAR], p)
    # Constant indices: a tuple indexed by a loop variable compiles to a branch per element.
    w[at + 0] = values[0]
    w[at + 1] = values[1]
    w[at + 2] = values[2]
    w[at + 3] = values[3]
    w[at + 4] = values[4]
    w[at + 5] = values[5]
    w[at + 6] = values[6]
    w[at + 7] = values[7]
    w[at + 8] = values[8]
    w[at + 9] = values[9]
    w[at + 10] = values[10]
    w[at + 11] = values[11]
    w[at + 12] = values[12]
    w[at + 13] = values[13]
    w[at + 14] = values[14]
    w[at + 15] = values[15]
    w[at + 16] = values[16]
    w[at + 17] = values[17]
    w[at + 18] = values[18]
    w[at + 19] = values[19]
    w[at + 20] = values[20]


@njit(cache=True, error_model="numpy", inline="always")
def evaluate(p, q, z0, z1, w, at_buf, at_res, at_jac, at_scratch):
    """Residual and Jacobian (w.r.t. the scaled inputs) at ``z``; returns the cost.

    Writes the planar response at ``u = S z`` to ``w[at_buf:]`` (tire forces and
    loads for the friction-ellipse check), the residual rho to ``w[at_res:at_res + 3]``
    and d rho / d z, row-major 3 x 2, to ``w[at_jac:at_jac + 6]``; the
    finite-difference mode uses ``w[at_scratch:]``.  Cost = 0.5 sum_i w_i rho_i^2.
    (One call site of the model kernel, looped over the difference points,
    keeps the compiled code small; both are inlined into their callers at the
    numba level, which saves the call overhead on the hot path.)
    """
    s0 = q[Q_S0]
    s1 = q[Q_S1]
    force = z0 * s0
    steer = z1 * s1
    eps_force = max(1.0, abs(force)) * FD_STEP_FORCE
    points = 1 if q[Q_JAC] < 0.5 else 3
    for k in range(points):
        if k == 0:
            response_into(p, q, force, steer, w, at_buf)
            continue
        d_force = eps_force if k == 1 else 0.0
        d_steer = FD_STEP_STEER if k == 2 else 0.0
        response_into(p, q, force + d_force, steer + d_steer, w, at_scratch)
        column = k - 1
        step = (d_force + d_steer) / (s0 if k == 1 else s1)  # the step in z units
        for row in range(3):
            w[at_jac + 2 * row + column] = (w[at_scratch + row] - w[at_buf + row]) / step
    # Rows R_DVX, R_DVY, R_DR are 0, 1, 2 of the response.
    for row in range(3):
        w[at_res + row] = w[at_buf + row] - q[Q_Y0 + row]
    if points == 1:
        w[at_jac] = w[at_buf + planar.R_DVX_DF] * s0
        w[at_jac + 1] = w[at_buf + planar.R_DVX_DSTEER] * s1
        w[at_jac + 2] = w[at_buf + planar.R_DVY_DF] * s0
        w[at_jac + 3] = w[at_buf + planar.R_DVY_DSTEER] * s1
        w[at_jac + 4] = w[at_buf + planar.R_DR_DF] * s0
        w[at_jac + 5] = w[at_buf + planar.R_DR_DSTEER] * s1
    r0 = w[at_res]
    r1 = w[at_res + 1]
    r2 = w[at_res + 2]
    return 0.5 * (q[Q_W0] * r0 * r0 + q[Q_W1] * r1 * r1 + q[Q_W2] * r2 * r2)


@njit(cache=True, error_model="numpy")
def friction_usage(w, at, p):
    """max over axles of sqrt(F_x^2 + F_y^2) / (mu F_z) of the response at ``w[at:]`` (Table 4).

    An unloaded axle that still carries force counts as 1e9 (violated); an
    unloaded, force-free axle as 0.
    """
    mu = p[pv.P_MU]
    usage = 0.0
    for fx_i, fy_i, fz_i in ((planar.R_FX_FRONT, planar.R_FY_FRONT, planar.R_FZ_FRONT),
                             (planar.R_FX_REAR, planar.R_FY_REAR, planar.R_FZ_REAR)):
        fx = w[at + fx_i]
        fy = w[at + fy_i]
        force = math.sqrt(fx * fx + fy * fy)
        peak = mu * w[at + fz_i]
        if peak > 0.0:
            usage = max(usage, force / peak)
        elif force > 1e-9:
            usage = 1e9
    return usage


def _setup(model, params, state, u, config):
    model = resolve_model(model)
    p = packed_params(model, params, config)
    state = state_vector(model, state)
    u = np.asarray(u, dtype=float).ravel()
    if u.shape != (2,) or not np.all(np.isfinite(u)):
        raise SolverError(f"inputs u must be 2 finite values [drive_force, steer], got {u!r}")
    return model, p, state, float(u[0]), float(u[1])


def exact_jacobian(model, params, state, u, config=None) -> np.ndarray:
    """Analytic ``d y_hat / d u`` (3 x 2; rows dv_x/dt, dv_y/dt, dr/dt; columns F_in, delta)."""
    model, p, state, force, steer = _setup(model, params, state, u, config)
    r = model.response_packed(state, force, steer, p)
    return np.array([[r[planar.R_DVX_DF], r[planar.R_DVX_DSTEER]],
                     [r[planar.R_DVY_DF], r[planar.R_DVY_DSTEER]],
                     [r[planar.R_DR_DF], r[planar.R_DR_DSTEER]]])


def fd_jacobian(model, params, state, u, config=None, central: bool = False) -> np.ndarray:
    """Finite-difference ``d y_hat / d u``: eq. (81) forward differences (or central ones).

    Evaluated through the model's own ``response_packed``, independently of
    the analytic partials.
    """
    model, p, state, force, steer = _setup(model, params, state, u, config)
    rows = list(_RESPONSE_ROWS)
    eps = (max(1.0, abs(force)) * FD_STEP_FORCE, FD_STEP_STEER)
    if central:  # O(h^2), and O(h) only at a C1 kink such as the Fiala |tan a| tan a at a = 0;
        # the force step (>= 0.1 N) keeps the model's internal round-off negligible.
        eps = (max(1000.0, abs(force)) * 1e-4, 1e-7)
    jac = np.empty((3, 2))
    for column, (d_force, d_steer) in enumerate(((eps[0], 0.0), (0.0, eps[1]))):
        plus = model.response_packed(state, force + d_force, steer + d_steer, p)[rows]
        if central:
            minus = model.response_packed(state, force - d_force, steer - d_steer, p)[rows]
            jac[:, column] = (plus - minus) / (2.0 * eps[column])
        else:
            base = model.response_packed(state, force, steer, p)[rows]
            jac[:, column] = (plus - base) / eps[column]
    return jac


def friction_ellipse(model, params, state, u, config=None) -> float:
    """Friction usage max_axle sqrt(F_x^2 + F_y^2) / (mu F_z) at inputs ``u`` (<= 1: inside)."""
    model, p, state, force, steer = _setup(model, params, state, u, config)
    return float(friction_usage(model.response_packed(state, force, steer, p), 0, p))
