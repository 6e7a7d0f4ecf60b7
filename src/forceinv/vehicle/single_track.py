"""CommonRoad-style dynamic single track (thesis eq. 6-7, sec. 2.2.2-2.2.3).

State (x, y, steer, v, yaw, yaw_rate, slip_angle) with v the speed at the
centre of gravity and slip_angle beta; command (steer_rate, accel).  The
cornering coefficients are C_S = C_alpha / (mu F_z0), so the model uses the
same axle stiffnesses as the other models (for CommonRoad presets this is
exactly CommonRoad's C_Sf, C_Sr).  Steering-rate and acceleration commands are
limited to the parameter limits (with CommonRoad's acceleration limit above
``accel_switch_speed`` and its speed limits when the parameters set them) and
the steer stops at +-steer_max.

Below ``kinematic_switch_speed`` (thesis 0.5 m/s, as the F1TENTH gym; CommonRoad's
``vehicle_dynamics_st`` switches at 0.1 m/s) the kinematic single track
referenced at the centre of gravity is used: beta = atan(l_r tan(delta)/L),
r = v cos(beta) tan(delta)/L, and the rates of beta and r follow by
differentiating those relations.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.vehicle import inputs
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.drive_limit import limit_acceleration_packed

STATE = ("x", "y", "steer", "v", "yaw", "yaw_rate", "slip_angle")
COMMAND = ("steer_rate", "accel")
X, Y, STEER, V, YAW, YAW_RATE, SLIP = range(7)


def pack(params, config=None) -> np.ndarray:
    return pv.as_vector(params, config)


@njit(cache=True)
def limited_commands(state, command, p):
    """Steering-rate and acceleration limits (CommonRoad's steering/acceleration constraints;
    the acceleration one, with its limit above ``accel_switch_speed``, is
    :func:`forceinv.vehicle.drive_limit.limit_acceleration_packed`)."""
    rate_max = p[pv.P_STEER_RATE_MAX]
    rate = min(max(command[0], -rate_max), rate_max)
    steer_max = p[pv.P_STEER_MAX]
    if (state[STEER] >= steer_max and rate > 0.0) or (state[STEER] <= -steer_max and rate < 0.0):
        rate = 0.0
    accel = limit_acceleration_packed(state[V], command[1], p)
    return rate, accel


@njit(cache=True)
def derivatives_packed(state, command, p):
    """Eq. (6)-(7) above the switch speed, the kinematic relations below it."""
    steer_rate, accel = limited_commands(state, command, p)
    g = p[pv.P_GRAVITY]
    mu = p[pv.P_MU]
    lf = p[pv.P_CG_TO_FRONT]
    lr = p[pv.P_CG_TO_REAR]
    wheelbase = p[pv.P_WHEELBASE]
    h = p[pv.P_CG_HEIGHT]
    m = p[pv.P_MASS]
    inertia = p[pv.P_YAW_INERTIA]
    coeff_front = p[pv.P_STIFFNESS_FRONT] / (mu * p[pv.P_LOAD_FRONT])
    coeff_rear = p[pv.P_STIFFNESS_REAR] / (mu * p[pv.P_LOAD_REAR])
    delta = state[STEER]
    v = state[V]
    yaw = state[YAW]
    r = state[YAW_RATE]
    beta = state[SLIP]
    out = np.empty(7)
    out[X] = v * math.cos(yaw + beta)
    out[Y] = v * math.sin(yaw + beta)
    out[STEER] = steer_rate
    out[V] = accel
    out[YAW] = r
    if abs(v) < p[pv.P_SWITCH_SPEED]:
        tan_d = math.tan(delta)
        sec_sq = 1.0 + tan_d * tan_d
        ratio = lr * tan_d / wheelbase
        beta_rate = lr / wheelbase * sec_sq * steer_rate / (1.0 + ratio * ratio)
        beta_kin = math.atan(ratio)
        out[YAW_RATE] = (accel * math.cos(beta_kin) * tan_d
                         - v * math.sin(beta_kin) * beta_rate * tan_d
                         + v * math.cos(beta_kin) * sec_sq * steer_rate) / wheelbase
        out[SLIP] = beta_rate
        return out
    front = coeff_front * (g * lr - accel * h)
    rear = coeff_rear * (g * lf + accel * h)
    out[YAW_RATE] = (-mu * m / (v * inertia * wheelbase) * (lf * lf * front + lr * lr * rear) * r
                     + mu * m / (inertia * wheelbase) * (lr * rear - lf * front) * beta
                     + mu * m / (inertia * wheelbase) * lf * front * delta)
    out[SLIP] = ((mu / (v * v * wheelbase) * (rear * lr - front * lf) - 1.0) * r
                 - mu / (v * wheelbase) * (rear + front) * beta
                 + mu / (v * wheelbase) * front * delta)
    return out


def derivatives(state, command, params) -> np.ndarray:
    """d(state)/dt of the CommonRoad single track (eq. 6-7).

    The checked wrapper of :func:`derivatives_packed` (which reads its arguments
    without bounds checks and is what the controllers and plants call).

    Parameters
    ----------
    state : array_like
        ``STATE`` = (x, y, steer, v, yaw, yaw_rate, slip_angle).
    command : array_like
        ``COMMAND`` = (steer_rate, accel).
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
    state, command = inputs.model_inputs("single_track", state, command, STATE, COMMAND)
    return derivatives_packed(state, command, inputs.checked_params(pack(params), params))
