"""The enhanced bicycle (thesis sec. 2.4, Fig. 5): every layer switchable.

Layers on top of the planar single track, chosen by
:class:`~forceinv.vehicle.parameter_vector.ModelConfig`:

* tire law: linear, Fiala, Pacejka MF (eq. 33-34) or Dugoff (eq. 35);
* longitudinal load transfer m h a_x / L (eq. 16/48);
* lateral load transfer through per-side tire loads: quasi-static
  Delta F_z = m h v_x r / W (eq. 49) or, with the roll layer, the
  suspension moment (K_phi phi + D_phi dphi/dt) / W;
* roll dynamics I_x ddphi = m h a_y + m g h phi - K_phi phi - D_phi dphi/dt
  (roll axis at the ground, a_y the body lateral acceleration; positive roll
  about +x lowers the right side, as in a left turn);
* aero drag 0.5 C_d A rho v_x^2 (plus optional rolling resistance);
* first-order steering lag d(delta)/dt = (delta_cmd - delta) / tau;
* the longitudinal layer (:mod:`forceinv.vehicle.longitudinal`): service brake
  split by ``brake_bias`` and a rear handbrake, with wheel lock.

The two-channel kernels (``derivatives_packed``, ``response_packed``; command
``COMMAND``) are what the inverse, the MPC and the calibration use; their
four-channel twins (``derivatives4_packed``, ``response4_packed``; command
``COMMAND4``) add ``brake`` and ``handbrake`` (fractions 0..1) and give the
two-channel results bit for bit when both are 0.

With the lag off the road-wheel angle is the commanded one and the ``steer``
state is left unchanged; with the roll layer off the roll states stay put.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from forceinv.vehicle import inputs, planar
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.parameter_vector import ModelConfig

STATE = ("x", "y", "yaw", "v_x", "v_y", "yaw_rate", "roll", "roll_rate", "steer")
COMMAND = ("drive_force", "steer_command")
COMMAND4 = ("drive_force", "steer_command", "brake", "handbrake")
X, Y, YAW, V_X, V_Y, YAW_RATE, ROLL, ROLL_RATE, STEER = range(9)
DEFAULT_CONFIG = ModelConfig()


def pack(params, config: ModelConfig | None = None) -> np.ndarray:
    """Parameter vector with the layer switches of ``config`` (default: all on, Pacejka)."""
    return pv.as_vector(params, config or DEFAULT_CONFIG)


@njit(cache=True, error_model="numpy")
def lateral_transfer(state, p):
    """Per-side lateral load change Delta F_z [N] (right side gains)."""
    if p[pv.P_LATERAL_TRANSFER] < 0.5:
        return 0.0
    if p[pv.P_ROLL] > 0.5:
        return (p[pv.P_ROLL_STIFFNESS] * state[ROLL]
                + p[pv.P_ROLL_DAMPING] * state[ROLL_RATE]) / p[pv.P_TRACK_WIDTH]
    return p[pv.P_MASS] * p[pv.P_CG_HEIGHT] * state[V_X] * state[YAW_RATE] / p[pv.P_TRACK_WIDTH]


@njit(cache=True, error_model="numpy")
def road_wheel_steer(state, command, p):
    """The steer angle the tires see: the lagged state, or the command without lag."""
    return state[STEER] if p[pv.P_LAG] > 0.5 else command[1]


@njit(cache=True, error_model="numpy")
def response_packed(state, drive_force, steer, p):
    """Accelerations, Jacobian and tire forces at road-wheel steer ``steer``."""
    out = np.empty(planar.N_RESPONSE)
    planar.planar_response(state[V_X], state[V_Y], state[YAW_RATE], drive_force, steer,
                           lateral_transfer(state, p), p, out)
    return out


@njit(cache=True, error_model="numpy")
def response4_packed(state, drive_force, steer, brake, handbrake, p):
    """:func:`response_packed` with the brake and handbrake channels (fractions 0..1); the
    Jacobian is with respect to (F_in, delta) with the brakes held."""
    out = np.empty(planar.N_RESPONSE)
    planar.planar_response4(state[V_X], state[V_Y], state[YAW_RATE], drive_force, steer,
                            lateral_transfer(state, p), brake, handbrake, p, out)
    return out


@njit(cache=True, error_model="numpy")
def _rates(state, drive_force, steer_command, brake, handbrake, p):
    """d(state)/dt for the four channels (the two-channel kernel passes brake = handbrake = 0)."""
    steer = state[STEER] if p[pv.P_LAG] > 0.5 else steer_command
    response = planar.planar_forces4(state[V_X], state[V_Y], state[YAW_RATE], drive_force,
                                     steer, lateral_transfer(state, p), brake, handbrake, p)
    out = np.zeros(9)
    out[X], out[Y] = planar.world_velocity(state[YAW], state[V_X], state[V_Y])
    out[YAW] = state[YAW_RATE]
    out[V_X] = response[planar.R_DVX]
    out[V_Y] = response[planar.R_DVY]
    out[YAW_RATE] = response[planar.R_DR]
    if p[pv.P_ROLL] > 0.5:
        roll = state[ROLL]
        m_h = p[pv.P_MASS] * p[pv.P_CG_HEIGHT]
        moment = (m_h * response[planar.R_LATERAL_ACCEL] + m_h * p[pv.P_GRAVITY] * np.sin(roll)
                  - p[pv.P_ROLL_STIFFNESS] * roll - p[pv.P_ROLL_DAMPING] * state[ROLL_RATE])
        out[ROLL] = state[ROLL_RATE]
        out[ROLL_RATE] = moment / p[pv.P_ROLL_INERTIA]
    if p[pv.P_LAG] > 0.5:
        out[STEER] = (steer_command - state[STEER]) / p[pv.P_STEER_LAG]
    return out


@njit(cache=True, error_model="numpy")
def derivatives_packed(state, command, p):
    """d(state)/dt for the packed parameter vector ``p`` (command ``COMMAND``)."""
    return _rates(state, command[0], command[1], 0.0, 0.0, p)


@njit(cache=True, error_model="numpy")
def derivatives4_packed(state, command, p):
    """d(state)/dt with the four channels ``COMMAND4`` (brake, handbrake in 0..1)."""
    return _rates(state, command[0], command[1], command[2], command[3], p)


def derivatives(state, command, params, config: ModelConfig | None = None) -> np.ndarray:
    """d(state)/dt of the enhanced bicycle with the layers of ``config``.

    The checked wrapper of :func:`derivatives_packed` (which reads its arguments
    without bounds checks and is what the controllers and plants call).

    Parameters
    ----------
    state : array_like
        ``STATE`` = (x, y, yaw, v_x, v_y, yaw_rate, roll, roll_rate, steer).
    command : array_like
        ``COMMAND`` = (drive_force, steer_command), or ``COMMAND4`` = (drive_force,
        steer_command, brake, handbrake) with brake and handbrake in [0, 1].
    params : VehicleParams or numpy.ndarray
        The car (packed with ``config``), or an already packed vector.
    config : ModelConfig, optional
        The layers (default: all on, Pacejka); ignored for a packed vector.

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
        "enhanced", state, command, STATE, COMMAND, COMMAND4, pack(params, config), params)
    if four_channel:
        return derivatives4_packed(state, command, p)
    return derivatives_packed(state, command, p)
