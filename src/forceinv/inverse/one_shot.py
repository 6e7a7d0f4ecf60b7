"""The one-shot inverse solve and the tire-law start point (sec. 5), over :class:`Solver`.

:func:`solve` validates its options into a prepared :class:`~forceinv.inverse.Solver`
(memoised per option set) and solves once; :func:`initial_input` is the start point the
solvers use without a warm start (:mod:`.guess`).
"""

from __future__ import annotations

import numpy as np

from forceinv.inverse.guess import initial_guess
from forceinv.inverse.kernel import MODEL_CODES, build_problem
from forceinv.inverse.result import InverseResult
from forceinv.inverse.solver import Solver
from forceinv.inverse.solver_options import DEFAULT_MAX_ITER, DEFAULT_TOL, prepare
from forceinv.inverse.target import (
    MIN_SPEED,
    operating_point,
    packed_params,
    resolve_model,
    state_vector,
    target_values,
    weights_vector,
)

_ONE_SHOT_SOLVERS: dict = {}
"""Memo of :func:`solve`: prepared :class:`Solver` per option set (hashable options only,
at most 64).  A hit is used only with the very parameter vector it was built around, so it
changes no result, only the cost of validating the options again."""


def solve(model, params, state, target, method: str = "lm_scaled", u0=None,
          max_iter: int = DEFAULT_MAX_ITER, tol: float = DEFAULT_TOL, weights=None, config=None,
          *, scale=None, jacobian: str = "exact", accel_limits: bool = False,
          min_speed: float = MIN_SPEED) -> InverseResult:
    """Find ``u = [F_in, delta]`` whose accelerations match ``target`` at ``state``.

    The one-shot form of :class:`Solver` (same options, same result as
    ``Solver(model, params, method, ...).solve(state, target, u0)``): the
    weighted eq. (80) residual is minimised over the input box with the
    chosen rule of Table 7.  Callers that solve repeatedly should hold a
    :class:`Solver`, which validates the options once.

    Parameters
    ----------
    model : module or str
        :mod:`forceinv.vehicle.dynamic`, :mod:`~forceinv.vehicle.enhanced` or
        :mod:`~forceinv.vehicle.kinematic_body` (or its name).
    params : VehicleParams or numpy.ndarray
        Parameters (packed with ``config`` and cached) or a packed vector.
    state : numpy.ndarray
        The model's state vector.
    target : Target or sequence of 3 floats
        ``[a_x, a_y, yaw_accel]`` (body-frame CG accelerations, eq. 80).
    method : str, default "lm_scaled"
        One of :data:`~forceinv.inverse.methods.METHODS`.
    u0 : sequence of 2 floats, optional
        Warm start (e.g. the previous solution); None starts from the
        tire-law guess of :mod:`forceinv.inverse.guess`.
    max_iter : int, default 50
        The most model evaluations after the start point.
    tol : float, default 1e-6
        Tolerance on the weighted residual norm [m/s^2].
    weights : sequence of 3 floats or (3, 3) array, optional
        diag(W), default (1, 1, 0.2); (1, 1, 0) frees the yaw channel.
    config : ModelConfig, optional
        Model options used to pack ``params``.
    scale : sequence of 2 floats, optional
        S as (force [N], steer [rad]), default (m g, 0.3).
    jacobian : {"exact", "fd"}, default "exact"
        Exact Jacobian or eq. (81) finite differences.
    accel_limits : bool, default False
        Also clip the force range to [accel_min, accel_max] m.
    min_speed : float, default 0.5
        Decline below this v_x [m/s].

    Returns
    -------
    InverseResult
        See the module docstring for ``reason``.

    Raises
    ------
    SolverError
        Unknown method or model, malformed or non-finite state, target or
        u0, or a bad option.
    ParameterError
        A bad packed ``params`` vector (checked the first time this call sees
        the array; a memoised solver reuses that check).
    """
    if weights is not None and type(weights) is not tuple:
        weights = weights_vector(weights)  # arrays and lists -> a hashable tuple
    if scale is not None and type(scale) is not tuple:
        try:
            scale = tuple(np.asarray(scale, dtype=float).ravel().tolist())
        except (TypeError, ValueError):
            pass  # prepare names it
    # type(max_iter): 1 == 1.0 == True as keys, but only an int is a valid max_iter.
    key = (model, method, max_iter, type(max_iter), tol, weights, scale, jacobian,
           accel_limits, min_speed)
    try:
        solver = _ONE_SHOT_SOLVERS.get(key)
    except TypeError:  # unhashable options: no memo
        key = solver = None
    if solver is not None:
        if params is solver._p:  # the very vector this solver was built around (checked then)
            return solver.solve(state, target, warm_start=u0)
        p = packed_params(solver._module, params, config)  # checks a packed vector
        if p is solver._p:
            return solver.solve(state, target, warm_start=u0)
        prepared = (solver._module, solver._settings, solver._state_shape, solver._tol)
    else:
        prepared = prepare(model, method, max_iter, tol, weights, scale, jacobian,
                            accel_limits, min_speed)
        p = packed_params(prepared[0], params, config)
    solver = Solver._from_prepared(prepared, p, method)
    if key is not None:
        if len(_ONE_SHOT_SOLVERS) >= 64:
            _ONE_SHOT_SOLVERS.clear()
        _ONE_SHOT_SOLVERS[key] = solver
    return solver.solve(state, target, warm_start=u0)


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
                      float(MODEL_CODES[module]))
    return np.array(initial_guess(p, q))


__all__ = ["initial_input", "solve"]
