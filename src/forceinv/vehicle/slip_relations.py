"""Body slip and course rate of a planar rigid body (thesis sec. 3.4, eq. 53-56).

With body velocities (v_x, v_y), yaw rate r and the CG's acceleration in body
axes (a_x, a_y) = (sum of forces) / m::

    beta       = atan2(v_y, v_x)                                   (53)
    beta_dot   = (v_x dv_y/dt - v_y dv_x/dt) / (v_x^2 + v_y^2)      (54)
    dv_x/dt    = a_x + r v_y,   dv_y/dt = a_y - r v_x               (substitution of 55)
    beta_dot   = (v_x a_y - v_y a_x) / (v_x^2 + v_y^2) - r          (55)
    course     = yaw + beta,  course_dot = (v_x a_y - v_y a_x) / (v_x^2 + v_y^2)   (56)

Conventions.  ISO 8855 here (y left, yaw, r and beta positive counter-
clockwise); the thesis has +y right.  Going from its frame to ours flips the
sign of v_y, a_y, r, beta and the course together, and each relation above is
odd in exactly those quantities, so the formulas read the same in both
frames: what changed sign is the meaning of a positive value (a positive
beta is a velocity pointing left of the heading).  The substitution rows are
the body-frame rates of :mod:`forceinv.vehicle.planar` (dv_y/dt = F_y/m - r v_x).

Every function takes scalars or arrays (broadcast together) and refuses a
speed sqrt(v_x^2 + v_y^2) below ``min_speed`` (default :data:`MIN_SLIP_SPEED`):
the slip angle has no meaning at standstill and its rate grows as 1/speed.
"""

from __future__ import annotations

import math

import numpy as np

from forceinv.errors import ModelInputError

__all__ = ["MIN_SLIP_SPEED", "body_accelerations", "body_slip", "body_slip_rate",
           "body_slip_rate_from_accel", "course_rate"]

MIN_SLIP_SPEED = 0.1
"""Speed [m/s] below which the slip relations refuse to answer (beta is undefined at rest)."""


def _arrays(names: tuple[str, ...], values: tuple) -> tuple[list[np.ndarray], bool]:
    """The inputs as broadcast float64 arrays, and whether all were scalars."""
    try:
        arrays = np.broadcast_arrays(*[np.asarray(v, dtype=np.float64) for v in values])
    except (TypeError, ValueError):
        raise ModelInputError(f"slip relations: {', '.join(names)} must be numbers or arrays of "
                              "one broadcastable shape") from None
    for name, array in zip(names, arrays, strict=True):
        if not np.all(np.isfinite(array)):
            raise ModelInputError(f"slip relations: {name} must be finite")
    return arrays, arrays[0].ndim == 0


def _guard_speed(v_x: np.ndarray, v_y: np.ndarray, min_speed) -> np.ndarray:
    """v_x^2 + v_y^2, after refusing any speed below ``min_speed``."""
    if not (isinstance(min_speed, (int, float)) and math.isfinite(min_speed) and min_speed > 0):
        raise ModelInputError(f"invalid min_speed={min_speed!r}: must be a finite speed > 0 m/s")
    speed_sq = v_x * v_x + v_y * v_y
    if np.any(speed_sq < min_speed * min_speed):
        slowest = float(np.sqrt(np.min(speed_sq)))
        raise ModelInputError(f"slip relations: speed {slowest:.4g} m/s is below "
                              f"min_speed={min_speed:g} m/s; the body slip angle is undefined "
                              "at standstill")
    return speed_sq


def _out(value: np.ndarray, scalar: bool):
    return float(value) if scalar else value


def body_slip(v_x, v_y, min_speed: float = MIN_SLIP_SPEED):
    """Body slip angle beta = atan2(v_y, v_x) at the CG (eq. 53).

    Parameters
    ----------
    v_x : float or array_like
        Body-frame longitudinal velocity [m/s].
    v_y : float or array_like
        Body-frame lateral velocity [m/s], positive to the left.
    min_speed : float
        The speed [m/s] below which the angle is refused.

    Returns
    -------
    float or numpy.ndarray
        beta [rad], positive when the velocity points left of the heading.

    Raises
    ------
    ModelInputError
        A non-finite input, a speed below ``min_speed`` or a bad ``min_speed``.
    """
    (v_x, v_y), scalar = _arrays(("v_x", "v_y"), (v_x, v_y))
    _guard_speed(v_x, v_y, min_speed)
    return _out(np.arctan2(v_y, v_x), scalar)


def body_slip_rate(v_x, v_y, dv_x, dv_y, min_speed: float = MIN_SLIP_SPEED):
    """d(beta)/dt from the body-frame velocity rates (eq. 54).

    beta_dot = (v_x dv_y - v_y dv_x) / (v_x^2 + v_y^2).

    Parameters
    ----------
    v_x : float or array_like
        Body-frame longitudinal velocity [m/s].
    v_y : float or array_like
        Body-frame lateral velocity [m/s].
    dv_x : float or array_like
        d(v_x)/dt [m/s^2] (a model's ``derivatives``, not the CG acceleration).
    dv_y : float or array_like
        d(v_y)/dt [m/s^2].
    min_speed : float
        The speed [m/s] below which the rate is refused.

    Returns
    -------
    float or numpy.ndarray
        d(beta)/dt [rad/s].

    Raises
    ------
    ModelInputError
        A non-finite input, a speed below ``min_speed`` or a bad ``min_speed``.
    """
    (v_x, v_y, dv_x, dv_y), scalar = _arrays(("v_x", "v_y", "dv_x", "dv_y"),
                                             (v_x, v_y, dv_x, dv_y))
    speed_sq = _guard_speed(v_x, v_y, min_speed)
    return _out((v_x * dv_y - v_y * dv_x) / speed_sq, scalar)


def body_slip_rate_from_accel(v_x, v_y, a_x, a_y, yaw_rate, min_speed: float = MIN_SLIP_SPEED):
    """d(beta)/dt from the CG acceleration and the yaw rate (eq. 55).

    beta_dot = (v_x a_y - v_y a_x) / (v_x^2 + v_y^2) - yaw_rate, with (a_x, a_y)
    the CG's acceleration in body axes (the forces over the mass), what an
    accelerometer at the CG reads.

    Parameters
    ----------
    v_x : float or array_like
        Body-frame longitudinal velocity [m/s].
    v_y : float or array_like
        Body-frame lateral velocity [m/s].
    a_x : float or array_like
        Longitudinal CG acceleration [m/s^2] (sum of x forces / m).
    a_y : float or array_like
        Lateral CG acceleration [m/s^2] (sum of y forces / m), positive to the left.
    yaw_rate : float or array_like
        Yaw rate [rad/s], positive counter-clockwise.
    min_speed : float
        The speed [m/s] below which the rate is refused.

    Returns
    -------
    float or numpy.ndarray
        d(beta)/dt [rad/s].

    Raises
    ------
    ModelInputError
        A non-finite input, a speed below ``min_speed`` or a bad ``min_speed``.
    """
    (v_x, v_y, a_x, a_y, yaw_rate), scalar = _arrays(
        ("v_x", "v_y", "a_x", "a_y", "yaw_rate"), (v_x, v_y, a_x, a_y, yaw_rate))
    speed_sq = _guard_speed(v_x, v_y, min_speed)
    return _out((v_x * a_y - v_y * a_x) / speed_sq - yaw_rate, scalar)


def course_rate(v_x, v_y, a_x, a_y, min_speed: float = MIN_SLIP_SPEED):
    """Rate of the course angle (direction of travel) yaw + beta (eq. 56).

    course_dot = yaw_rate + beta_dot = (v_x a_y - v_y a_x) / (v_x^2 + v_y^2):
    the acceleration normal to the velocity over the speed, whatever the yaw
    rate (the path curvature times the speed).

    Parameters
    ----------
    v_x : float or array_like
        Body-frame longitudinal velocity [m/s].
    v_y : float or array_like
        Body-frame lateral velocity [m/s].
    a_x : float or array_like
        Longitudinal CG acceleration [m/s^2] (sum of x forces / m).
    a_y : float or array_like
        Lateral CG acceleration [m/s^2] (sum of y forces / m).
    min_speed : float
        The speed [m/s] below which the rate is refused.

    Returns
    -------
    float or numpy.ndarray
        d(course)/dt [rad/s], positive when the path turns left.

    Raises
    ------
    ModelInputError
        A non-finite input, a speed below ``min_speed`` or a bad ``min_speed``.
    """
    (v_x, v_y, a_x, a_y), scalar = _arrays(("v_x", "v_y", "a_x", "a_y"), (v_x, v_y, a_x, a_y))
    speed_sq = _guard_speed(v_x, v_y, min_speed)
    return _out((v_x * a_y - v_y * a_x) / speed_sq, scalar)


def body_accelerations(v_x, v_y, yaw_rate, dv_x, dv_y):
    """The CG acceleration in body axes from the body-frame velocity rates.

    a_x = dv_x/dt - r v_y and a_y = dv_y/dt + r v_x: the substitution of
    eq. (55) solved for (a_x, a_y).  It turns a model's ``derivatives`` into
    the accelerations eq. (55)-(56) take; no speed guard (it holds at rest).

    Parameters
    ----------
    v_x : float or array_like
        Body-frame longitudinal velocity [m/s].
    v_y : float or array_like
        Body-frame lateral velocity [m/s].
    yaw_rate : float or array_like
        Yaw rate [rad/s].
    dv_x : float or array_like
        d(v_x)/dt [m/s^2].
    dv_y : float or array_like
        d(v_y)/dt [m/s^2].

    Returns
    -------
    tuple
        ``(a_x, a_y)`` [m/s^2], floats for scalar inputs, else arrays.

    Raises
    ------
    ModelInputError
        A non-finite input or inputs of shapes that do not broadcast.
    """
    (v_x, v_y, yaw_rate, dv_x, dv_y), scalar = _arrays(
        ("v_x", "v_y", "yaw_rate", "dv_x", "dv_y"), (v_x, v_y, yaw_rate, dv_x, dv_y))
    return _out(dv_x - yaw_rate * v_y, scalar), _out(dv_y + yaw_rate * v_x, scalar)
