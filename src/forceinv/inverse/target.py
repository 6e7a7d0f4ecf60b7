"""What the inverse solves for: the demanded accelerations, weights and input scaling.

Target (thesis eq. 80, ISO 8855 axes, y to the left)
----------------------------------------------------
A :class:`Target` holds the demanded **body-frame accelerations of the centre
of gravity** and the yaw acceleration::

    a_x = dv_x/dt - r v_y        (longitudinal, along the body x axis)
    a_y = dv_y/dt + r v_x        (lateral, along the body y axis, + = left)
    dr/dt                        (yaw acceleration, + = counter-clockwise)

These are the accelerations an IMU at the CG would read (the Coriolis-corrected
"a_long, a_lat" of the thesis' MuJoCo sweep).  The model predicts the state
derivatives ``y_hat(u) = [dv_x/dt, dv_y/dt, dr/dt]``, so the demand is turned
into a state-derivative target (eq. 80)::

    y* = [a_x + r v_y,  a_y - r v_x,  dr/dt]

and the residual is ``rho(u) = y_hat(u) - y*``.  Because the conversion only
depends on the state, minimising ``rho`` over u is the same problem in either
form; the residual norm has the units of an acceleration [m/s^2].

Weights and scaling
-------------------
The solvers minimise ``0.5 * sum_i w_i rho_i^2`` with ``W = diag(1, 1, 0.2)``
by default (sec. 5.2: the yaw channel is de-emphasised).  ``weights=(1, 1, 0)``
leaves the yaw channel free, which makes the problem square (two equations,
two inputs).  The *residual norm* reported everywhere is the weighted norm
``sqrt(sum_i w_i rho_i^2)``.

The inputs are ``u = [F_in, delta]``: the total drive force [N] (split over the
axles by ``drive_split``, friction-limited per tire) and the road-wheel steer
angle [rad].  Scaled solvers work in ``z = S^-1 u`` with
``S = diag(m g, 0.3)`` (sec. 5.2, "input preconditioning").

Input box
---------
``|F_in| <= mu m g`` (the thesis' feasibility check (b)) and
``|delta| <= steer_max`` (check (c)).  With ``accel_limits=True`` the force
range is further intersected with ``[accel_min, accel_max] * m`` (the
actuator limits of the parameter set); the default is the thesis box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType

import numpy as np
from numba import njit

from forceinv.errors import SolverError
from forceinv.vehicle import dynamic, enhanced, kinematic_body, planar
from forceinv.vehicle import parameter_vector as pv

DEFAULT_WEIGHTS = (1.0, 1.0, 0.2)
"""W = diag(1, 1, 0.2) of sec. 5.2."""

STEER_SCALE = 0.3
"""Steer part of the input scaling S = diag(m g, 0.3) [rad] (sec. 5.2)."""

MIN_SPEED = 0.5
"""Below this forward speed [m/s] the inverse declines (sec. 5.2, low-speed singularity)."""

# Models with ``response_packed`` in the planar response layout and the (F_in, delta) command.
_INVERTIBLE = {"dynamic": dynamic, "enhanced": enhanced, "kinematic_body": kinematic_body}


@dataclass(frozen=True)
class Target:
    """Demanded body-frame CG accelerations and yaw acceleration (see module docstring).

    ``a_x`` and ``a_y`` in m/s^2 (a_y positive to the left), ``yaw_accel`` in
    rad/s^2 (positive counter-clockwise).
    """

    a_x: float = 0.0
    a_y: float = 0.0
    yaw_accel: float = 0.0

    def __post_init__(self) -> None:
        for name in ("a_x", "a_y", "yaw_accel"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating,
                                                                 np.integer)):
                raise SolverError(f"invalid target {name}={value!r}: must be a number")
            if not math.isfinite(value):
                raise SolverError(f"invalid target {name}={value!r}: must be finite")
            object.__setattr__(self, name, float(value))  # one compiled signature

    def as_array(self) -> np.ndarray:
        return np.array([self.a_x, self.a_y, self.yaw_accel], dtype=float)

    @classmethod
    def from_array(cls, values) -> Target:
        values = np.asarray(values, dtype=float).ravel()
        if values.shape != (3,):
            raise SolverError(f"a target needs 3 values [a_x, a_y, yaw_accel], got {values.shape}")
        return cls(float(values[0]), float(values[1]), float(values[2]))


def target_values(target) -> tuple[float, float, float]:
    """``(a_x, a_y, yaw_accel)`` from a :class:`Target` or a length-3 sequence."""
    if isinstance(target, Target):
        return target.a_x, target.a_y, target.yaw_accel
    if (type(target) in (list, tuple) and len(target) == 3
            and all(isinstance(v, float) for v in target)):
        # plain floats (what controllers pass every step): no array round trip
        if not (math.isfinite(target[0]) and math.isfinite(target[1]) and math.isfinite(target[2])):
            raise SolverError(f"target must be finite, got {list(target)}")
        return target[0], target[1], target[2]
    try:
        values = np.asarray(target, dtype=float).ravel()
    except (TypeError, ValueError):
        raise SolverError(f"target must be a Target or [a_x, a_y, yaw_accel], "
                         f"got {target!r}") from None
    if values.shape != (3,):
        raise SolverError(f"target must have 3 values [a_x, a_y, yaw_accel], got "
                         f"{values.shape[0]}")
    if not np.all(np.isfinite(values)):
        raise SolverError(f"target must be finite, got {values.tolist()}")
    return float(values[0]), float(values[1]), float(values[2])


def resolve_model(model) -> ModuleType:
    """The model module for ``model`` (a module or its name); only invertible models pass."""
    if isinstance(model, str):
        if model in _INVERTIBLE:
            return _INVERTIBLE[model]
        name = model
    elif isinstance(model, ModuleType):
        for module in _INVERTIBLE.values():
            if model is module:
                return module
        name = model.__name__.rsplit(".", 1)[-1]
    else:
        raise SolverError(f"model must be a model module or name, got {type(model).__name__}")
    hint = ""
    if name in ("kinematic", "single_track"):
        hint = (f"; the {name} model has a different command layout and no tire forces "
                "(for the kinematic bicycle use the algebraic inverse, "
                "forceinv.inverse.lateral.algebraic_steer, eq. 77)")
    raise SolverError(f"model {name!r} cannot be inverted: the inverse needs a model with "
                     f"response_packed (one of {', '.join(_INVERTIBLE)}){hint}")


_PACK_CACHE: dict = {}


def packed_params(model: ModuleType, params, config=None) -> np.ndarray:
    """The model's packed parameter vector (VehicleParams are packed once and cached).

    An already packed vector is checked (:func:`forceinv.vehicle.parameter_vector.validate`,
    a ``ParameterError`` naming the bad entry) and returned as is.
    """
    if isinstance(params, np.ndarray):
        return pv.validate(params)
    key = (model.__name__, id(params), config)
    hit = _PACK_CACHE.get(key)
    if hit is not None and hit[0] is params:
        return hit[1]
    p = model.pack(params, config)
    if len(_PACK_CACHE) > 64:
        _PACK_CACHE.clear()
    _PACK_CACHE[key] = (params, p)
    return p


def state_vector(model: ModuleType, state) -> np.ndarray:
    """The state as a finite float64 vector of the model's length (ValueError otherwise)."""
    state = np.asarray(state, dtype=np.float64)
    n = len(model.STATE)
    if state.shape != (n,):
        raise SolverError(f"state for the {model.__name__.rsplit('.', 1)[-1]} model must have "
                         f"{n} entries {model.STATE}, got shape {state.shape}")
    if not np.all(np.isfinite(state)):
        raise SolverError(f"state must be finite, got {state.tolist()}")
    return state


def operating_point(model: ModuleType, state: np.ndarray, p: np.ndarray):
    """``(v_x, v_y, yaw_rate, lateral_transfer)``: what the planar kernel needs from the state."""
    transfer = 0.0
    if model is enhanced:
        transfer = float(enhanced.lateral_transfer(state, p))
    return (float(state[model.V_X]), float(state[model.V_Y]), float(state[model.YAW_RATE]),
            transfer)


@njit(cache=True, error_model="numpy")
def derivative_target(v_x, v_y, yaw_rate, a_x, a_y, yaw_accel):
    """Eq. (80): body-frame accelerations -> targets for (dv_x/dt, dv_y/dt, dr/dt)."""
    return a_x + yaw_rate * v_y, a_y - yaw_rate * v_x, yaw_accel


@njit(cache=True, error_model="numpy")
def force_box(p, accel_limits):
    """``(F_min, F_max, steer_max)`` of the input box (see module docstring)."""
    grip = p[pv.P_MU] * p[pv.P_MASS] * p[pv.P_GRAVITY]
    force_min = -grip
    force_max = grip
    if accel_limits:
        force_min = max(force_min, p[pv.P_ACCEL_MIN] * p[pv.P_MASS])
        force_max = min(force_max, p[pv.P_ACCEL_MAX] * p[pv.P_MASS])
    return force_min, force_max, p[pv.P_STEER_MAX]


def input_box(model, params, config=None, accel_limits: bool = False):
    """``(lower, upper)`` arrays of the input box for ``u = [F_in, delta]``."""
    model = resolve_model(model)
    p = packed_params(model, params, config)
    force_min, force_max, steer_max = force_box(p, bool(accel_limits))
    return np.array([force_min, -steer_max]), np.array([force_max, steer_max])


def input_scale(model, params, config=None) -> np.ndarray:
    """The default input scaling ``S = diag(m g, 0.3)`` as a vector."""
    model = resolve_model(model)
    p = packed_params(model, params, config)
    return np.array([p[pv.P_MASS] * p[pv.P_GRAVITY], STEER_SCALE])


def _check_u(u) -> tuple[float, float]:
    u = np.asarray(u, dtype=float).ravel()
    if u.shape != (2,) or not np.all(np.isfinite(u)):
        raise SolverError(f"inputs u must be 2 finite values [drive_force, steer], got {u!r}")
    return float(u[0]), float(u[1])


def forward_target(model, params, state, u, config=None) -> Target:
    """The :class:`Target` that inputs ``u = [F_in, delta]`` produce at ``state``.

    Uses the model's own ``response_packed`` (road-wheel steer, bypassing any
    steering lag), so ``solve(..., forward_target(..., u))`` recovering ``u``
    tests the whole chain.
    """
    model = resolve_model(model)
    p = packed_params(model, params, config)
    state = state_vector(model, state)
    force, steer = _check_u(u)
    response = model.response_packed(state, force, steer, p)
    v_x, v_y, yaw_rate = state[model.V_X], state[model.V_Y], state[model.YAW_RATE]
    return Target(float(response[planar.R_DVX] - yaw_rate * v_y),
                  float(response[planar.R_DVY] + yaw_rate * v_x),
                  float(response[planar.R_DR]))


def residual(model, params, state, target, u, config=None) -> np.ndarray:
    """The unweighted residual ``rho(u) = y_hat(u) - y*`` (eq. 80), shape (3,)."""
    model = resolve_model(model)
    p = packed_params(model, params, config)
    state = state_vector(model, state)
    force, steer = _check_u(u)
    a_x, a_y, yaw_accel = target_values(target)
    v_x, v_y, yaw_rate = state[model.V_X], state[model.V_Y], state[model.YAW_RATE]
    y_star = derivative_target(v_x, v_y, yaw_rate, a_x, a_y, yaw_accel)
    response = model.response_packed(state, force, steer, p)
    return np.array([response[planar.R_DVX] - y_star[0], response[planar.R_DVY] - y_star[1],
                     response[planar.R_DR] - y_star[2]])


def weights_vector(weights) -> tuple[float, float, float]:
    """Validated ``(w_ax, w_ay, w_yaw)``; None gives :data:`DEFAULT_WEIGHTS`."""
    if weights is None:
        return DEFAULT_WEIGHTS
    try:
        values = np.asarray(weights, dtype=float)
    except (TypeError, ValueError):
        raise SolverError(f"weights must be 3 numbers, got {weights!r}") from None
    if values.shape == (3, 3):
        values = np.diag(values).copy()
    values = values.ravel()
    if values.shape != (3,):
        raise SolverError(f"weights must be 3 numbers (the diagonal of W), got {weights!r}")
    if not np.all(np.isfinite(values)) or np.any(values < 0) or not np.any(values > 0):
        raise SolverError(f"weights must be finite, >= 0 and not all zero, got {values.tolist()}")
    return float(values[0]), float(values[1]), float(values[2])
