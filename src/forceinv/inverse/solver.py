"""The inverse solve: demanded accelerations -> inputs ``u = [F_in, delta]`` (sec. 5).

Two entry points for the same job:

* :class:`Solver` -- a *prepared* solver: model, parameters, update rule and
  options are validated and packed once; each :meth:`Solver.solve` is then a
  few type checks, one compiled call (:mod:`.kernel`) and a result object that
  reads its fields from the kernel's output vector when they are asked for.
  :meth:`Solver.solve_batch` solves many demands in one compiled loop.
* :func:`solve` -- the one-shot call, built over :class:`Solver` (for
  scripts and tests; repeated callers should hold a :class:`Solver`).

The problem (eq. 80): minimise ``0.5 sum_i w_i rho_i(u)^2`` over the input
box, ``rho = y_hat(u) - y*``, in the scaled variables ``z = S^-1 u``; the
update rules are those of Table 7 (:mod:`.methods`), the start point the
tire-law guess (:mod:`.guess`) or a warm start, the Jacobian exact or by
eq. (81) finite differences.

Outcome (``InverseResult.reason``)
----------------------------------
``REASONS`` lists the names in code order (new ones are appended, so a code
keeps its number).  A solve that *stops making progress* (stationary: the
projected gradient vanishes, a step or line search fails, or the best
residual no longer falls, see :mod:`.methods`) with the residual above
``tol`` gets one of three labels, by where it stopped:

``"converged"``        weighted residual norm <= ``tol``.
``"saturated"``        stopped at an *interior* point with the tires at their
                       force limit: the best point's friction usage (largest
                       axle sqrt(F_x^2 + F_y^2) / (mu F_z)) is at least
                       ``result.SATURATION_USAGE``.  The demand lies beyond
                       what the tire forces can produce at this state
                       (sec. 5.2, "friction saturation"); ``u`` is the best
                       compromise.
``"stalled"``          stopped at an *interior* point with the tires *short*
                       of their limit (friction usage below
                       ``SATURATION_USAGE``): no nearby input does better,
                       but grip is not what is missing.  Typically the
                       weighted channels cannot all be met by two inputs (the
                       three-channel form, e.g. a lateral demand without the
                       yaw acceleration that goes with it), or an update rule
                       stopped short of the minimum (``newton_plain``, the
                       first-order rules).  ``u`` is the best point found.
``"unreachable"``      stopped with the best point on the input box
                       (``|F_in| = mu m g`` or ``|delta| = steer_max``, or
                       the acceleration range with ``accel_limits``),
                       whatever the friction usage: the demand needs more
                       input than the box allows.  ``u`` is the box-bounded
                       best point.
``"iteration_limit"``  ``max_iter`` model evaluations were spent first.
``"singular"``         the update could not be computed (the Newton matrix
                       is numerically singular, which only ``newton``,
                       ``newton_plain`` and the quasi-Newton rules report), or
                       the cost was not finite even at the start point (a
                       demand so large that 0.5 sum w rho^2 overflows).
``"low_speed"``        ``v_x < min_speed`` (0.5 m/s): the slip angles are
                       ill-conditioned, the solve is declined and ``u`` is
                       ``u0`` (projected into the box) or zeros.

Whatever the outcome, ``u`` lies in the box, nothing is NaN and at most
``max_iter`` iterations (model evaluations after the start point) are spent;
the returned point is the best one the method visited, and ``residual`` and
``residual_norm`` are the residual and its weighted norm at that point (a
channel that is not finite reads +-``result.RESIDUAL_CAP``).

Errors
------
Bad settings (in :class:`Solver` or :func:`solve`) and malformed or
non-finite states, targets, warm starts or weights raise
``forceinv.errors.SolverError``; an already packed parameter vector is checked
once, when a solver is built around it (:func:`forceinv.vehicle.parameter_vector.validate`:
finite, the right length, positive masses, inertias and lengths, a plausible
mu, ...), and a bad one raises ``forceinv.errors.ParameterError``.  Both
subclass ``ValueError`` and name the bad field.  The compiled kernels
themselves check nothing per step.
"""

from __future__ import annotations

import math
from types import ModuleType

import numpy as np
from numba import typeof

from forceinv.errors import SolverError
from forceinv.inverse.guess import initial_guess
from forceinv.inverse.jacobian import JACOBIAN_MODES
from forceinv.inverse.kernel import (
    C_ACCEL_LIMITS,
    C_JAC,
    C_MAX_ITER,
    C_METHOD,
    C_MIN_SPEED,
    C_MODEL,
    C_N_STATE,
    C_S0,
    C_S1,
    C_TOL,
    C_W0,
    C_W2,
    MODEL_CODES,
    N_SETTINGS,
    PARALLEL_MIN_DEMANDS,
    PREPARED_SIGNATURE,
    build_problem,
    solve_batch_kernel,
    solve_batch_parallel,
    solve_prepared,
    solve_state,
    solve_state_cold,
    solve_state_weighted,
)
from forceinv.inverse.methods import METHOD_CODES, METHODS
from forceinv.inverse.result import N_OUT, REASONS, BatchResult, InverseResult, wrap_result
from forceinv.inverse.target import (
    _INVERTIBLE,
    MIN_SPEED,
    Target,
    operating_point,
    packed_params,
    resolve_model,
    state_vector,
    target_values,
    weights_vector,
)

DEFAULT_MAX_ITER = 50
DEFAULT_TOL = 1e-6
"""Default tolerance on the weighted residual norm [m/s^2]."""

_MODULES = {**_INVERTIBLE, **{module: module for module in _INVERTIBLE.values()}}
_F64 = np.dtype(np.float64)
_ndarray = np.ndarray
_empty = np.empty
_INF = math.inf
_NO_ROWS = np.empty((0, 3))
_NO_STARTS = np.empty((0, 2))
_new_result = object.__new__


def _method_code(method) -> int:
    code = METHOD_CODES.get(method) if isinstance(method, str) else None
    if code is None:
        raise SolverError(f"unknown inverse method {method!r}; choose one of {', '.join(METHODS)}")
    return code


def _positive_finite(name: str, value) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not (number > 0.0 and math.isfinite(number)):
        raise SolverError(f"{name} must be a positive finite number, got {value!r}")
    return number


def _prepare(model, method, max_iter, tol, weights, scale, jacobian, accel_limits,
             min_speed) -> tuple:
    """Validate the options once: ``(module, settings vector, state shape, tol)``.

    Raises ``ValueError`` naming the bad option.  The settings vector (layout
    ``C_*`` of :mod:`.kernel`) is read-only.
    """
    module = _MODULES.get(model) if isinstance(model, (str, ModuleType)) else None
    if module is None:
        module = resolve_model(model)  # ValueError naming the choices
    settings = np.empty(N_SETTINGS)
    settings[C_METHOD] = _method_code(method)
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise SolverError(f"max_iter must be a non-negative integer, got {max_iter!r}")
    settings[C_MAX_ITER] = int(max_iter)
    tol_value = _positive_finite("tol", tol)
    settings[C_TOL] = tol_value
    jac_mode = JACOBIAN_MODES.get(jacobian) if isinstance(jacobian, str) else None
    if jac_mode is None:
        raise SolverError(f"unknown jacobian {jacobian!r}; choose one of "
                         f"{', '.join(JACOBIAN_MODES)}")
    settings[C_JAC] = jac_mode
    settings[C_W0:C_W2 + 1] = weights_vector(weights)
    settings[C_S0] = settings[C_S1] = 0.0
    if scale is not None:
        try:
            values = np.asarray(scale, dtype=float).ravel()
        except (TypeError, ValueError):
            values = np.full(1, math.nan)
        if values.shape != (2,) or not np.all(np.isfinite(values)) or not np.all(values > 0):
            raise SolverError(f"scale must be two positive numbers (force N, steer rad), "
                             f"got {scale!r}")
        settings[C_S0], settings[C_S1] = values
    settings[C_ACCEL_LIMITS] = 1.0 if accel_limits else 0.0
    try:
        speed = float(min_speed)
    except (TypeError, ValueError):
        speed = math.nan
    if not (speed >= 0.0 and math.isfinite(speed)):
        raise SolverError(f"min_speed must be a finite number >= 0, got {min_speed!r}")
    settings[C_MIN_SPEED] = speed
    settings[C_MODEL] = MODEL_CODES[module]
    settings[C_N_STATE] = len(module.STATE)
    settings.flags.writeable = False
    return module, settings, (len(module.STATE),), tol_value


_ONE_SHOT_SOLVERS: dict = {}
"""Memo of :func:`solve`: prepared :class:`Solver` per option set (hashable options only,
at most 64).  A hit is used only with the very parameter vector it was built around, so it
changes no result, only the cost of validating the options again."""


def _weights_triple(weights) -> tuple[float, float, float]:
    """Per-call weights: a tuple of three floats passes a few comparisons; anything else
    goes through :func:`~forceinv.inverse.target.weights_vector`."""
    if type(weights) is tuple and len(weights) == 3:
        w0, w1, w2 = weights
        if (type(w0) is float and type(w1) is float and type(w2) is float
                and 0.0 <= w0 < _INF and 0.0 <= w1 < _INF and 0.0 <= w2 < _INF
                and (w0 > 0.0 or w1 > 0.0 or w2 > 0.0)):
            return w0, w1, w2
    return weights_vector(weights)


_ENTRY_POINTS: dict = {}
"""Compiled entry points of the kernels (see :func:`_entry_point`), filled on first use."""


def _entry_point(kernel, args):
    """Call ``kernel(*args)``; remember its compiled entry point for these argument types.

    The entry point is the machine-code wrapper numba's dispatcher calls after
    resolving the argument types; calling it directly skips that resolution
    (a sizeable share of a microsecond-scale solve).  It is used only for calls
    whose types are known to match: float64 C-contiguous aligned writable
    vectors for ``p``, ``state`` and ``out``, the read-only settings vector and
    floats; anything else goes through the dispatcher.
    """
    code = kernel(*args)
    try:
        signature = tuple(typeof(value) for value in args)
        _ENTRY_POINTS[kernel] = kernel.overloads[signature].entry_point
    except (AttributeError, KeyError):  # pragma: no cover - numba internals changed
        _ENTRY_POINTS[kernel] = kernel
    return code


def _call(kernel, args: tuple, exact_types: bool):
    """``kernel(*args)``, through its compiled entry point when the types are exact."""
    if exact_types:
        entry = _ENTRY_POINTS.get(kernel)
        return entry(*args) if entry is not None else _entry_point(kernel, args)
    return kernel(*args)


_PREPARED_ENTRY: list = []


def _prepared_entry():
    """The compiled entry point of :func:`~forceinv.inverse.kernel.solve_prepared` for
    :data:`~forceinv.inverse.kernel.PREPARED_SIGNATURE` (compiled, or loaded from numba's
    cache, on first use).  Calling it skips the dispatcher's type resolution; the argument
    types are guaranteed by :meth:`Solver.solve`'s fast path (its own prepared vector and
    output vector, floats from a :class:`Target`, a 1-d float64 state)."""
    if not _PREPARED_ENTRY:
        _PREPARED_ENTRY.append(solve_prepared.compile(PREPARED_SIGNATURE))
    return _PREPARED_ENTRY[0]


def _start_values(u0) -> tuple[float, float]:
    """``u0`` as two floats (ValueError unless it is two numbers)."""
    if type(u0) is _ndarray and u0.shape == (2,):
        force0, steer0 = u0.tolist()
    else:
        try:
            start = np.asarray(u0, dtype=float).ravel()
        except (TypeError, ValueError):
            start = np.empty(0)
        if start.shape != (2,):
            raise SolverError(f"u0 must be 2 values [drive_force, steer], got {u0!r}")
        force0, steer0 = start.tolist()
    return float(force0), float(steer0)


class Solver:
    """A prepared inverse solver: find ``u = [F_in, delta]`` whose accelerations match a
    demand, for one model, parameter set, update rule and option set (sec. 5).

    The options are validated and the parameters packed once, here; every
    :meth:`solve` then costs a few type checks and one compiled call.  Each
    solve minimises the weighted eq. (80) residual
    ``0.5 sum_i w_i rho_i(u)^2``, ``rho = y_hat(u) - y*``, over the input box
    with the chosen rule of Table 7, in the scaled variables ``z = S^-1 u``.

    Parameters
    ----------
    model : module or str
        :mod:`forceinv.vehicle.dynamic`, :mod:`~forceinv.vehicle.enhanced` or
        :mod:`~forceinv.vehicle.kinematic_body` (or its name).  ``steer`` is the
        road-wheel angle; any steering lag is bypassed, as in the thesis.
    params : VehicleParams or numpy.ndarray
        The vehicle parameters (packed with ``config``) or an already packed
        vector (copied).
    method : str, default "lm_scaled"
        One of :data:`~forceinv.inverse.methods.METHODS` (Table 7).
    max_iter : int, default 50
        The most model evaluations after the start point.
    tol : float, default 1e-6
        Tolerance on the weighted residual norm [m/s^2].
    weights : sequence of 3 floats or (3, 3) array, optional
        diag(W) = (w_ax, w_ay, w_yaw), default (1, 1, 0.2) (sec. 5.2);
        (1, 1, 0) frees the yaw channel.
    config : ModelConfig, optional
        Model options used to pack ``params`` (ignored for a packed vector).
    scale : sequence of 2 floats, optional
        S as (force [N], steer [rad]), default (m g, 0.3) (sec. 5.2).
    jacobian : {"exact", "fd"}, default "exact"
        Exact Jacobian or the finite differences of eq. (81).
    accel_limits : bool, default False
        Also clip the force range to [accel_min, accel_max] m.
    min_speed : float, default 0.5
        Decline (reason "low_speed") below this v_x [m/s].

    Raises
    ------
    SolverError
        An unknown model, method or jacobian, or a bad option (the message
        names it).
    ParameterError
        A packed ``params`` vector that is not finite, has the wrong shape or
        holds an entry :class:`~forceinv.params.VehicleParams` would refuse.
    """

    __slots__ = ("_module", "_p", "_settings", "_state_shape", "_tol", "_method", "_exact_types",
                 "_prepared", "_fast")

    def __init__(self, model, params, method: str = "lm_scaled", *,
                 max_iter: int = DEFAULT_MAX_ITER, tol: float = DEFAULT_TOL, weights=None,
                 config=None, scale=None, jacobian: str = "exact", accel_limits: bool = False,
                 min_speed: float = MIN_SPEED):
        prepared = _prepare(model, method, max_iter, tol, weights, scale, jacobian,
                            accel_limits, min_speed)
        p = packed_params(prepared[0], params, config)
        self._set(prepared, p.copy() if p is params else p, method)

    def _set(self, prepared: tuple, p: np.ndarray, method: str) -> None:
        self._module, self._settings, self._state_shape, self._tol = prepared
        self._p = p
        self._method = method
        self._exact_types = bool(p.flags.carray)  # the compiled entry points take it as is
        prepared = np.concatenate((self._settings, p))
        prepared.flags.writeable = False
        self._prepared = prepared
        self._fast = _prepared_entry()

    @classmethod
    def _from_prepared(cls, prepared: tuple, p: np.ndarray, method: str) -> Solver:
        """A Solver around already validated options and packed parameters (no copy)."""
        solver = object.__new__(cls)
        solver._set(prepared, p, method)
        return solver

    @property
    def model(self) -> ModuleType:
        return self._module

    @property
    def method(self) -> str:
        return self._method

    @property
    def params(self) -> np.ndarray:
        """The packed parameter vector (a copy)."""
        return self._p.copy()

    @property
    def max_iter(self) -> int:
        return int(self._settings[C_MAX_ITER])

    @property
    def tol(self) -> float:
        return self._tol

    @property
    def weights(self) -> tuple[float, float, float]:
        """The prepared diag(W)."""
        return tuple(self._settings[C_W0:C_W2 + 1].tolist())

    def __repr__(self) -> str:
        name = self._module.__name__.rsplit(".", 1)[-1]
        return (f"Solver(model={name!r}, method={self._method!r}, max_iter={self.max_iter}, "
                f"tol={self._tol:g}, weights={self.weights})")

    def solve(self, state, target, warm_start=None, weights=None) -> InverseResult:
        """Solve one demand: the inputs whose accelerations match ``target`` at ``state``.

        Parameters
        ----------
        state : numpy.ndarray
            The model's state vector (float64 of the model's length is the
            fast path; anything else is converted and checked).
        target : Target or sequence of 3 floats
            ``[a_x, a_y, yaw_accel]``: body-frame CG accelerations [m/s^2]
            and the yaw acceleration [rad/s^2] (eq. 80).
        warm_start : sequence of 2 floats, optional
            Start point ``[F_in, delta]`` (e.g. the previous solution),
            projected into the box; None starts from the tire-law guess.
        weights : sequence of 3 floats, optional
            diag(W) for this call only, in place of the prepared weights
            (a tuple of three floats is the fast path).

        Returns
        -------
        InverseResult
            ``u``, residual, iterations, reason and feasibility flags (its
            fields are read from the kernel output on access).

        Raises
        ------
        ValueError
            A malformed or non-finite state, target, warm start or weights.
        """
        if (warm_start is None and weights is None and type(target) is Target
                and type(state) is _ndarray and state.dtype is _F64 and state.ndim == 1):
            # The fast path: one compiled call (it checks the state's length and that
            # state and target are finite), then the result object.
            out = _empty(N_OUT)
            code = self._fast(self._prepared, state, target.a_x, target.a_y, target.yaw_accel,
                              out)
            if code >= 0:
                result = _new_result(InverseResult)
                result._out = out
                result._tol = self._tol
                result._method = self._method
                result._code = code
                return result
        return self._solve_checked(state, target, warm_start, weights)

    def _solve_checked(self, state, target, warm_start, weights) -> InverseResult:
        """:meth:`solve` for any argument types (converted and checked in Python)."""
        if not (type(state) is _ndarray and state.dtype is _F64
                and state.shape == self._state_shape):
            state = state_vector(self._module, state)
        if type(target) is Target:
            a_x, a_y, yaw_accel = target.a_x, target.a_y, target.yaw_accel
        else:
            a_x, a_y, yaw_accel = target_values(target)
        out = _empty(N_OUT)
        if weights is None:
            if warm_start is None:
                entry = _ENTRY_POINTS.get(solve_state_cold)
                if entry is not None and self._exact_types and state.flags.carray:
                    code = entry(self._p, state, self._settings, a_x, a_y, yaw_accel, out)
                elif entry is None and self._exact_types and state.flags.carray:
                    code = _entry_point(solve_state_cold, (self._p, state, self._settings,
                                                           a_x, a_y, yaw_accel, out))
                else:
                    code = solve_state_cold(self._p, state, self._settings, a_x, a_y,
                                            yaw_accel, out)
            else:
                force0, steer0 = _start_values(warm_start)
                code = _call(solve_state, (self._p, state, self._settings, a_x, a_y, yaw_accel,
                                           force0, steer0, 1.0, out),
                             self._exact_types and state.flags.carray)
        else:
            w0, w1, w2 = _weights_triple(weights)
            if warm_start is None:
                force0 = steer0 = start = 0.0
            else:
                force0, steer0 = _start_values(warm_start)
                start = 1.0
            code = _call(solve_state_weighted, (self._p, state, self._settings, a_x, a_y,
                                                yaw_accel, w0, w1, w2, force0, steer0, start,
                                                out),
                         self._exact_types and state.flags.carray)
        if code < 0:
            raise SolverError(f"state, target and u0 must be finite; got state={state.tolist()}, "
                             f"target={(a_x, a_y, yaw_accel)}, u0={warm_start!r}")
        return wrap_result(out, self._tol, self._method)

    def solve_batch(self, states, targets, warm_starts=None, weights=None) -> BatchResult:
        """Solve many demands in one compiled loop (no Python per demand).

        Each row is solved exactly as :meth:`solve` would solve it; from
        ``PARALLEL_MIN_DEMANDS`` demands on, the rows are spread over numba's
        threads (``numba.set_num_threads`` limits them).

        Parameters
        ----------
        states : numpy.ndarray
            One state (shared by every demand) or one per demand, (n, n_state).
        targets : array_like or sequence of Target
            (n, 3) rows ``[a_x, a_y, yaw_accel]`` (eq. 80).
        warm_starts : array_like, optional
            One start ``[F_in, delta]`` for every demand, or (n, 2); None
            starts each from its tire-law guess.
        weights : array_like, optional
            One diag(W) triple for every demand, or (n, 3); None uses the
            prepared weights.

        Returns
        -------
        BatchResult
            Arrays over the demands (``u`` (n, 2), ``residual_norm``,
            ``iterations``, ``reason_codes``/``reasons``, ``converged``,
            ``feasible``, ``friction_usage``, ...).

        Raises
        ------
        ValueError
            Malformed shapes, bad weights, or a non-finite state, target or
            start (the message names the first such demand).
        """
        target_rows = _rows("targets", _target_matrix(targets), 3)
        n = target_rows.shape[0]
        state_rows = _rows("states", states, self._state_shape[0], n)
        start_rows = _NO_STARTS if warm_starts is None else _rows("warm_starts", warm_starts, 2,
                                                                   n)
        if weights is None:
            weight_rows = _NO_ROWS
        else:
            weight_rows = _rows("weights", weights, 3, n)
            if (not np.all(np.isfinite(weight_rows)) or np.any(weight_rows < 0.0)
                    or not np.all(np.any(weight_rows > 0.0, axis=1))):
                raise SolverError("weights must be finite, >= 0 and not all zero in every row")
        out = np.empty((n, N_OUT))
        kernel = solve_batch_parallel if n >= PARALLEL_MIN_DEMANDS else solve_batch_kernel
        bad = kernel(self._p, state_rows, self._settings, target_rows, start_rows, weight_rows,
                     out)
        if bad >= 0:
            raise SolverError(f"state, target and warm start must be finite; demand {bad} is "
                             f"not (target {target_rows[bad].tolist()})")
        return BatchResult._wrap(out, self._tol, self._method)


def _target_matrix(targets):
    if isinstance(targets, (list, tuple)) and targets and type(targets[0]) is Target:
        return [target.as_array() for target in targets]
    return targets


def _rows(name: str, values, width: int, n: int | None = None) -> np.ndarray:
    """``values`` as a C-contiguous float64 (rows, width) matrix: one row (shared) or n."""
    try:
        matrix = np.ascontiguousarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise SolverError(f"{name} must be numbers, got {values!r}") from None
    if matrix.ndim == 1 and matrix.shape[0] == width:
        matrix = matrix.reshape(1, width)
    if matrix.ndim != 2 or matrix.shape[1] != width or (
            n is not None and matrix.shape[0] not in (1, n)):
        expected = f"({width},) or ({'n' if n is None else n}, {width})"
        raise SolverError(f"{name} must have shape {expected}, got {matrix.shape}")
    return matrix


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
            pass  # _prepare names it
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
        prepared = _prepare(model, method, max_iter, tol, weights, scale, jacobian,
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


__all__ = ["DEFAULT_MAX_ITER", "DEFAULT_TOL", "BatchResult", "InverseResult", "REASONS",
           "Solver", "initial_input", "solve", "solve_state", "solve_state_cold"]
