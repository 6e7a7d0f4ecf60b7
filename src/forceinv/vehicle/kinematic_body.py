"""Kinematic bicycle in body-frame velocities: the `kinematic` internal models.

Same state and command layout as :mod:`forceinv.vehicle.dynamic` (x, y, yaw,
v_x, v_y, yaw_rate; drive force, steer), so an inverse controller can swap it
in for a tire model (thesis Table 12, "Kinematic" and "Kinematic+Friction").
The lateral acceleration is the kinematic one, a_y = v_x^2 tan(delta) / L
(eq. 1 at the CG); with ``friction_limited`` it saturates smoothly at mu g
(a_y = mu g tanh(a_y,kin / mu g)) and the drive force at mu m g.  The yaw
rate relaxes towards v_x tan(delta) / L with the time constant
:data:`forceinv.vehicle.planar.LOW_SPEED_RELAXATION`.

``response_packed`` fills the same response layout as the tire models
(:mod:`forceinv.vehicle.planar`), with axle forces that realise a_y in
steady state (F_yf = m a_y b / L, F_yr = m a_y a / L).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.vehicle import inputs, planar
from forceinv.vehicle import parameter_vector as pv

STATE = ("x", "y", "yaw", "v_x", "v_y", "yaw_rate")
COMMAND = ("drive_force", "steer")
X, Y, YAW, V_X, V_Y, YAW_RATE = range(6)


def pack(params, config=None, friction_limited: bool = False) -> np.ndarray:
    """Parameter vector; ``friction_limited`` selects Kinematic+Friction."""
    if isinstance(params, np.ndarray):
        return pv.as_vector(params)
    return pv.pack(params, None, friction_limited=friction_limited)


@njit(cache=True, error_model="numpy")
def _forces(v_x, v_y, yaw_rate, drive_force, steer, p):
    m = p[pv.P_MASS]
    wheelbase = p[pv.P_WHEELBASE]
    tau = planar.LOW_SPEED_RELAXATION
    tan_d = math.tan(steer)
    sec_sq = 1.0 + tan_d * tan_d
    lateral = v_x * v_x * tan_d / wheelbase
    dlateral = v_x * v_x * sec_sq / wheelbase
    force = drive_force
    dforce = 1.0
    if p[pv.P_FRICTION_LIMITED] > 0.5:
        limit = p[pv.P_MU] * p[pv.P_GRAVITY]
        t = math.tanh(lateral / limit)
        dlateral *= 1.0 - t * t
        lateral = limit * t
        grip = limit * m
        if abs(force) > grip:
            force = grip if force > 0 else -grip
            dforce = 0.0
    resist = planar.resistance_force(v_x, p)
    split = p[pv.P_DRIVE_SPLIT]
    a = p[pv.P_CG_TO_FRONT]
    b = p[pv.P_CG_TO_REAR]
    return ((force - resist) / m + yaw_rate * v_y,
            lateral - yaw_rate * v_x,
            (v_x * tan_d / wheelbase - yaw_rate) / tau,
            dforce / m, 0.0, 0.0, dlateral, 0.0, v_x * sec_sq / (wheelbase * tau),
            split * force, m * lateral * b / wheelbase, (1.0 - split) * force,
            m * lateral * a / wheelbase, p[pv.P_LOAD_FRONT], p[pv.P_LOAD_REAR], 0.0, 0.0,
            0.0, 0.0, lateral, 0.0)


@njit(cache=True, error_model="numpy")
def response_packed(state, drive_force, steer, p):
    """Accelerations, Jacobian and equivalent axle forces (planar response layout)."""
    values = _forces(state[V_X], state[V_Y], state[YAW_RATE], drive_force, steer, p)
    out = np.empty(planar.N_RESPONSE)
    for i in range(planar.N_RESPONSE):
        out[i] = values[i]
    return out


@njit(cache=True, error_model="numpy")
def derivatives_packed(state, command, p):
    values = _forces(state[V_X], state[V_Y], state[YAW_RATE], command[0], command[1], p)
    out = np.empty(6)
    out[X], out[Y] = planar.world_velocity(state[YAW], state[V_X], state[V_Y])
    out[YAW] = state[YAW_RATE]
    out[V_X] = values[0]
    out[V_Y] = values[1]
    out[YAW_RATE] = values[2]
    return out


def derivatives(state, command, params, friction_limited: bool = False) -> np.ndarray:
    """d(state)/dt of the body-frame kinematic bicycle.

    The checked wrapper of :func:`derivatives_packed` (which reads its arguments
    without bounds checks and is what the controllers and plants call).

    Parameters
    ----------
    state : array_like
        ``STATE`` = (x, y, yaw, v_x, v_y, yaw_rate).
    command : array_like
        ``COMMAND`` = (drive_force, steer).
    params : VehicleParams or numpy.ndarray
        The car, or an already packed vector.
    friction_limited : bool, default False
        Kinematic+Friction (ignored for a packed vector, which carries its own switch).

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
    state, command = inputs.model_inputs("kinematic_body", state, command, STATE, COMMAND)
    p = pack(params, friction_limited=friction_limited)
    return derivatives_packed(state, command, inputs.checked_params(p, params))
