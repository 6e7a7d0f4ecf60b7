"""The inverse solve: demanded accelerations -> inputs ``u = [F_in, delta]`` (sec. 5).

Two entry points for the same job:

* :class:`Solver` -- a *prepared* solver: model, parameters, update rule and
  options are validated and packed once; each :meth:`Solver.solve` is then a
  few type checks, one compiled call (:mod:`.kernel`) and a result object that
  reads its fields from the kernel's output vector when they are asked for.
  :meth:`Solver.solve_batch` solves many demands in one compiled loop.
* :func:`solve` -- the one-shot call, built over :class:`Solver` (for
  scripts and tests; repeated callers should hold a :class:`Solver`), in
  :mod:`.one_shot`; the options' validation is :mod:`.solver_options`.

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

from types import ModuleType

import numpy as np
from numba import typeof

from forceinv.errors import SolverError
from forceinv.inverse.kernel import (
    C_MAX_ITER,
    C_W0,
    C_W2,
    PARALLEL_MIN_DEMANDS,
    PREPARED_SIGNATURE,
    solve_batch_kernel,
    solve_batch_parallel,
    solve_prepared,
    solve_state,
    solve_state_cold,
    solve_state_weighted,
)
from forceinv.inverse.result import N_OUT, REASONS, BatchResult, InverseResult, wrap_result
from forceinv.inverse.solver_options import DEFAULT_MAX_ITER, DEFAULT_TOL
from forceinv.inverse.solver_options import prepare as _prepare
from forceinv.inverse.solver_options import rows as _rows
from forceinv.inverse.solver_options import start_values as _start_values
from forceinv.inverse.solver_options import target_matrix as _target_matrix
from forceinv.inverse.solver_options import weights_triple as _weights_triple
from forceinv.inverse.target import (
    MIN_SPEED,
    Target,
    packed_params,
    state_vector,
    target_values,
)

_F64 = np.dtype(np.float64)
_ndarray = np.ndarray
_empty = np.empty
_NO_ROWS = np.empty((0, 3))
_NO_STARTS = np.empty((0, 2))
_new_result = object.__new__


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


__all__ = ["DEFAULT_MAX_ITER", "DEFAULT_TOL", "BatchResult", "InverseResult", "REASONS",
           "Solver", "initial_input", "solve", "solve_state", "solve_state_cold"]  # noqa: F822


def __getattr__(name):
    """``solve`` and ``initial_input`` live in :mod:`.one_shot` (built over :class:`Solver`);
    served from here on first use for code that imports them from this module."""
    if name in ("solve", "initial_input"):
        from forceinv.inverse import one_shot

        return getattr(one_shot, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
