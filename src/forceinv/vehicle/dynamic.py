"""Body-frame dynamic single track with Fiala tires (thesis sec. 2.3, eq. 11-32).

State and command layouts are the module constants ``STATE`` and ``COMMAND``.
Tire forces: Fiala front and rear (the four stick/slip cases of Fig. 4 follow
from each axle's own branch, eq. 21-31), axle normal loads with longitudinal
load transfer from the commanded acceleration F_in/m (eq. 16), drive force
split w to the front (eq. in sec. 3.2) and limited by the friction circle
(eq. 19-20).  No lateral transfer, roll, drag or steering lag: those are the
layers of :mod:`forceinv.vehicle.enhanced`.  The brake and handbrake channels
(:mod:`forceinv.vehicle.longitudinal`) are on: ``derivatives4_packed`` takes
``COMMAND4`` and equals ``derivatives_packed`` bit for bit with both at 0.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from forceinv.vehicle import inputs, planar
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.parameter_vector import ModelConfig

STATE = ("x", "y", "yaw", "v_x", "v_y", "yaw_rate")
COMMAND = ("drive_force", "steer")
COMMAND4 = ("drive_force", "steer", "brake", "handbrake")
CONFIG = ModelConfig(tire="fiala", longitudinal_load_transfer=True, lateral_load_transfer=False,
                     roll=False, aero=False, steering_lag=False)
X, Y, YAW, V_X, V_Y, YAW_RATE = range(6)


def pack(params, config: ModelConfig | None = None) -> np.ndarray:
    """Parameter vector for this model (the layer configuration is fixed)."""
    if config is not None and config != CONFIG:
        raise ValueError("the dynamic model has a fixed configuration; use the enhanced model "
                         "to switch layers")
    return pv.as_vector(params, CONFIG)


@njit(cache=True, error_model="numpy")
def response_packed(state, drive_force, steer, p):
    """Accelerations, Jacobian and tire forces at the road-wheel steer ``steer``."""
    out = np.empty(planar.N_RESPONSE)
    planar.planar_response(state[V_X], state[V_Y], state[YAW_RATE], drive_force, steer, 0.0, p,
                           out)
    return out


@njit(cache=True, error_model="numpy")
def _rates(state, drive_force, steer, brake, handbrake, p):
    """d(state)/dt for the four channels (the two-channel kernel passes brake = handbrake = 0)."""
    response = planar.planar_forces4(state[V_X], state[V_Y], state[YAW_RATE], drive_force,
                                     steer, 0.0, brake, handbrake, p)
    out = np.empty(6)
    out[X], out[Y] = planar.world_velocity(state[YAW], state[V_X], state[V_Y])
    out[YAW] = state[YAW_RATE]
    out[V_X] = response[planar.R_DVX]
    out[V_Y] = response[planar.R_DVY]
    out[YAW_RATE] = response[planar.R_DR]
    return out


@njit(cache=True, error_model="numpy")
def derivatives_packed(state, command, p):
    """d(state)/dt for the packed parameter vector ``p`` (command ``COMMAND``)."""
    return _rates(state, command[0], command[1], 0.0, 0.0, p)


@njit(cache=True, error_model="numpy")
def derivatives4_packed(state, command, p):
    """d(state)/dt with the four channels ``COMMAND4`` (brake, handbrake in 0..1)."""
    return _rates(state, command[0], command[1], command[2], command[3], p)


def derivatives(state, command, params) -> np.ndarray:
    """d(state)/dt of the dynamic single track (eq. 11-32).

    The checked wrapper of :func:`derivatives_packed` (which reads its arguments
    without bounds checks and is what the controllers and plants call).

    Parameters
    ----------
    state : array_like
        ``STATE`` = (x, y, yaw, v_x, v_y, yaw_rate).
    command : array_like
        ``COMMAND`` = (drive_force, steer), or ``COMMAND4`` = (drive_force, steer,
        brake, handbrake) with brake and handbrake in [0, 1].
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
        (the message names the expected entries), or a brake or handbrake
        outside [0, 1].
    ParameterError
        A packed parameter vector of the wrong shape or with a bad entry.
    """
    state, command, p, four_channel = inputs.channel_inputs(
        "dynamic", state, command, STATE, COMMAND, COMMAND4, pack(params), params)
    if four_channel:
        return derivatives4_packed(state, command, p)
    return derivatives_packed(state, command, p)
