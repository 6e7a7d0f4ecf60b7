"""Driving resistance: aero drag and rolling resistance (thesis sec. 2.4), written once.

``F_resist(v_x) = drag_factor v_x |v_x| + c_rr m g tanh(v_x / ROLLING_RESISTANCE_SPEED)``
with ``drag_factor = 0.5 rho C_d A`` (:attr:`forceinv.params.VehicleParams.drag_factor`).
The tanh smooths the rolling resistance through standstill.  It opposes the motion: it is
subtracted from the longitudinal force balance of every model and plant.

:func:`resistance_force_packed` is the compiled kernel the models call;
:func:`resistance_force` is the same law for Python callers (controllers' feedforward,
the MuJoCo plant), on a scalar or an array of speeds.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.params import VehicleParams
from forceinv.vehicle import parameter_vector as pv

ROLLING_RESISTANCE_SPEED = 0.2
"""Speed scale [m/s] of tanh(v_x / scale) that smooths rolling resistance through 0."""


@njit(cache=True, error_model="numpy")
def resistance_force_packed(v_x, p):
    """Aero drag 0.5 rho C_d A v_x|v_x| (when the aero layer is on) + rolling resistance."""
    force = 0.0
    if p[pv.P_AERO] > 0.5:
        force += p[pv.P_DRAG_FACTOR] * v_x * abs(v_x)
    if p[pv.P_ROLLING_RESISTANCE] > 0.0:
        force += (p[pv.P_ROLLING_RESISTANCE] * p[pv.P_MASS] * p[pv.P_GRAVITY]
                  * math.tanh(v_x / ROLLING_RESISTANCE_SPEED))
    return force


def aero_drag_force(v_x: float, params: VehicleParams) -> float:
    """Aero drag alone, drag_factor v_x |v_x| [N]: what a speed loop feeds forward."""
    return params.drag_factor * v_x * abs(v_x)


def resistance_force(v_x, params):
    """Driving resistance F_resist(v_x) [N] (positive against forward motion).

    Parameters
    ----------
    v_x : float or numpy.ndarray
        Longitudinal body speed(s) [m/s].
    params : VehicleParams or numpy.ndarray
        The car (drag always on), or a packed parameter vector
        (:mod:`forceinv.vehicle.parameter_vector`), whose aero switch is honoured.

    Returns
    -------
    float or numpy.ndarray
        The resistance force, shaped like ``v_x``.
    """
    if isinstance(params, VehicleParams):
        drag = params.drag_factor
        rolling = params.rolling_resistance_force
    else:
        p = pv.as_vector(params)
        drag = p[pv.P_DRAG_FACTOR] if p[pv.P_AERO] > 0.5 else 0.0
        rolling = p[pv.P_ROLLING_RESISTANCE] * p[pv.P_MASS] * p[pv.P_GRAVITY]
    if np.ndim(v_x) == 0:
        force = drag * v_x * abs(v_x)
        if rolling > 0.0:
            force += rolling * math.tanh(v_x / ROLLING_RESISTANCE_SPEED)
        return force
    v_x = np.asarray(v_x, float)
    force = drag * v_x * np.abs(v_x)
    if rolling > 0.0:
        force += rolling * np.tanh(v_x / ROLLING_RESISTANCE_SPEED)
    return force
