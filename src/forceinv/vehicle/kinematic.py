"""Kinematic bicycle (thesis eq. 1-2) and its algebraic inverse (eq. 60-63).

Reference point: the rear axle centre, as in eq. (1).  The forward model is
augmented with dv/dt = a (sec. 2.2) so it has the same command layout as the
other models: acceleration and steer.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.vehicle import inputs
from forceinv.vehicle import parameter_vector as pv

STATE = ("x", "y", "yaw", "v")
COMMAND = ("accel", "steer")
X, Y, YAW, V = range(4)


def pack(params, config=None) -> np.ndarray:
    return pv.as_vector(params, config)


@njit(cache=True)
def derivatives_packed(state, command, p):
    """Eq. (1)-(2): x' = v cos(yaw), y' = v sin(yaw), yaw' = v tan(delta)/L, v' = a."""
    out = np.empty(4)
    v = state[V]
    out[X] = v * math.cos(state[YAW])
    out[Y] = v * math.sin(state[YAW])
    out[YAW] = v * math.tan(command[1]) / p[pv.P_WHEELBASE]
    out[V] = command[0]
    return out


def derivatives(state, command, params) -> np.ndarray:
    """d(state)/dt of eq. (1)-(2).

    The checked wrapper of :func:`derivatives_packed` (which reads its arguments
    without bounds checks and is what the controllers and plants call).

    Parameters
    ----------
    state : array_like
        ``STATE`` = (x, y, yaw, v).
    command : array_like
        ``COMMAND`` = (accel, steer).
    params : VehicleParams or numpy.ndarray
        The car, or an already packed vector.

    Returns
    -------
    numpy.ndarray
        d(state)/dt, one rate per state entry.

    Raises
    ------
    ModelInputError
        A state or command of the wrong length, or with a non-finite entry
        (the message names the expected entries).
    ParameterError
        A packed parameter vector of the wrong shape or with a bad entry.
    """
    state, command = inputs.model_inputs("kinematic", state, command, STATE, COMMAND)
    return derivatives_packed(state, command, inputs.checked_params(pack(params), params))


@njit(cache=True)
def inverse_packed(x_rate, y_rate, yaw_rate, yaw, wheelbase):
    """Eq. (60)-(63): body-frame speed v = x' cos + y' sin, steer = atan(L yaw'/v).

    At standstill the steer that realises a yaw rate does not exist; the
    inverse then returns steer 0 (the caller decides what to do).
    """
    speed = x_rate * math.cos(yaw) + y_rate * math.sin(yaw)
    if abs(speed) < 1e-9:
        return speed, 0.0
    return speed, math.atan(wheelbase * yaw_rate / speed)


def inverse(x_rate, y_rate, yaw_rate, yaw, params) -> tuple[float, float]:
    """(speed, steer) that produce the given pose rates (eq. 63).

    Parameters
    ----------
    x_rate : float
        World-frame x velocity of the rear axle centre [m/s].
    y_rate : float
        World-frame y velocity of the rear axle centre [m/s].
    yaw_rate : float
        Yaw rate [rad/s].
    yaw : float
        Heading [rad].
    params : VehicleParams or numpy.ndarray
        The car, or an already packed vector (checked).

    Returns
    -------
    tuple of float
        ``(speed, steer)``; steer 0 at standstill.

    Raises
    ------
    ModelInputError
        A non-finite or non-numeric rate or heading.
    ParameterError
        A bad packed parameter vector.
    """
    values = inputs.checked_vector("kinematic", "pose rates", [x_rate, y_rate, yaw_rate, yaw],
                                   ("x_rate", "y_rate", "yaw_rate", "yaw"))
    p = inputs.checked_params(pack(params), params)
    return inverse_packed(*values.tolist(), float(p[pv.P_WHEELBASE]))
