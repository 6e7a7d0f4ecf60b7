"""The prepared solver's options and inputs, validated and packed once (sec. 5).

:func:`prepare` turns the options of :class:`~forceinv.inverse.Solver` (and of the one-shot
:func:`~forceinv.inverse.solve`) into the read-only settings vector of :mod:`.kernel`; the
other helpers check per-call inputs (weights, warm starts, batch rows) and raise
:class:`~forceinv.errors.SolverError` naming the bad one.
"""

from __future__ import annotations

import math
from types import ModuleType

import numpy as np

from forceinv.errors import SolverError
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
)
from forceinv.inverse.methods import METHOD_CODES, METHODS
from forceinv.inverse.target import _INVERTIBLE, Target, resolve_model, weights_vector

DEFAULT_MAX_ITER = 50
DEFAULT_TOL = 1e-6
"""Default tolerance on the weighted residual norm [m/s^2]."""

_MODULES = {**_INVERTIBLE, **{module: module for module in _INVERTIBLE.values()}}
_INF = math.inf
_ndarray = np.ndarray


def method_code(method) -> int:
    code = METHOD_CODES.get(method) if isinstance(method, str) else None
    if code is None:
        raise SolverError(f"unknown inverse method {method!r}; choose one of {', '.join(METHODS)}")
    return code


def positive_finite(name: str, value) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not (number > 0.0 and math.isfinite(number)):
        raise SolverError(f"{name} must be a positive finite number, got {value!r}")
    return number


def prepare(model, method, max_iter, tol, weights, scale, jacobian, accel_limits,
             min_speed) -> tuple:
    """Validate the options once: ``(module, settings vector, state shape, tol)``.

    Raises ``ValueError`` naming the bad option.  The settings vector (layout
    ``C_*`` of :mod:`.kernel`) is read-only.
    """
    module = _MODULES.get(model) if isinstance(model, (str, ModuleType)) else None
    if module is None:
        module = resolve_model(model)  # ValueError naming the choices
    settings = np.empty(N_SETTINGS)
    settings[C_METHOD] = method_code(method)
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 0:
        raise SolverError(f"max_iter must be a non-negative integer, got {max_iter!r}")
    settings[C_MAX_ITER] = int(max_iter)
    tol_value = positive_finite("tol", tol)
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


def weights_triple(weights) -> tuple[float, float, float]:
    """Per-call weights: a tuple of three floats passes a few comparisons; anything else
    goes through :func:`~forceinv.inverse.target.weights_vector`."""
    if type(weights) is tuple and len(weights) == 3:
        w0, w1, w2 = weights
        if (type(w0) is float and type(w1) is float and type(w2) is float
                and 0.0 <= w0 < _INF and 0.0 <= w1 < _INF and 0.0 <= w2 < _INF
                and (w0 > 0.0 or w1 > 0.0 or w2 > 0.0)):
            return w0, w1, w2
    return weights_vector(weights)


def start_values(u0) -> tuple[float, float]:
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


def target_matrix(targets):
    if isinstance(targets, (list, tuple)) and targets and type(targets[0]) is Target:
        return [target.as_array() for target in targets]
    return targets


def rows(name: str, values, width: int, n: int | None = None) -> np.ndarray:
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


__all__ = ["DEFAULT_MAX_ITER", "DEFAULT_TOL", "method_code", "positive_finite", "prepare",
           "rows", "start_values", "target_matrix", "weights_triple"]
