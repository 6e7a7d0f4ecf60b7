"""Compiled pieces of the environments' step: action check, Frenet update, reward, model step.

Everything a :class:`~forceinv.envs.PathTrackingEnv` step computes runs in
one compiled call (:func:`model_stepper`): the action check, the model
plant's RK4 step over the packed parameter vector (as
:class:`~forceinv.plants.ModelPlant` integrates it), the ideal IMU readings,
the Frenet update on the path and the reward.  :func:`frenet_update` and
:func:`reward` are shared with :class:`~forceinv.envs.RaceCarEnv`, so both
environments score a step with one implementation.

Array layouts (float64):

* ``action``: ``[steer, throttle, brake, handbrake]``, normalised (:data:`ACTION_LOW`,
  :data:`ACTION_HIGH`);
* ``table``: the path's polyline, rows ``s, x, y, heading, curvature, v_ref``;
* ``geometry``: ``[closed, length, segments, window_ahead, window_back]``;
* ``memory``: ``[segment, s, progress, plant_steer]``: the projection's last segment and arc
  length, the progress since reset [m] and the plant-side steering-lag state;
* ``weights``: :class:`~forceinv.envs.options.RewardWeights` as an array
  (``progress, cross_track, heading, effort, termination``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.paths.frenet import _windowed_match
from forceinv.vehicle.drive_limit import limit_drive_force_packed
from forceinv.vehicle.integrators import rk4_step

ACTION_LOW = np.array([-1.0, 0.0, 0.0, 0.0])
ACTION_HIGH = np.array([1.0, 1.0, 1.0, 1.0])
CHANNELS = ("steer", "throttle", "brake", "handbrake")

OK, DIVERGED, OFF_PATH = -1, -2, -3
"""Status codes of :func:`model_stepper`'s step (0..3: the index of an invalid action channel)."""

# model_stepper's config array
(C_STEER_MAX, C_FORCE_MAX, C_DT, C_SUBSTEPS, C_LAG_BLEND, C_LAG_IN_MODEL, C_GRAVITY,
 C_IMU_FRONT, C_IMU_REAR, C_ROLL, C_ROLL_RATE, C_STEER, C_CTE_LIMIT) = range(13)
N_CONFIG = 13
# model_stepper's output array
O_BODY, O_IMU_FRONT, O_IMU_REAR, O_FRENET = 0, 5, 11, 17
O_REWARD, O_PROGRESS_TERM, O_TRACKING_TERM, O_EFFORT_TERM, O_PROGRESS_STEP = 21, 22, 23, 24, 25
N_OUT = 26


@njit(cache=True)
def check_action(action, low, high):
    """Index of the first channel outside [low, high] (NaN included), or -1."""
    for k in range(action.shape[0]):
        value = action[k]
        if not (low[k] <= value <= high[k]):
            return k
    return -1


@njit(cache=True)
def _wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def frenet_update(table, geometry, memory, x, y, yaw, out, at):
    """Project (x, y) on the path from the last match (sec. 6.1 window search).

    Writes ``[cross_track_error, heading_error, curvature, v_ref]`` to
    ``out[at:at + 4]`` and returns the progress of this step [m] (the change
    of the foot point's arc length, wrapped over the closing point of a
    closed path); ``memory`` is updated.  Signs as
    :class:`~forceinv.paths.FrenetProjector` (ISO: error positive left of
    the path, heading error positive when the car points left of it).
    """
    closed = geometry[0] > 0.5
    length = geometry[1]
    segments = int(geometry[2])
    ahead = int(geometry[3])
    back = int(geometry[4])
    previous = int(memory[0])
    if not closed:
        ahead = min(ahead, segments - 1 - previous)
        back = min(back, previous)
    segment, _, fraction, offset = _windowed_match(table[1], table[2], x, y, previous, ahead,
                                                   back, segments, closed)
    s = table[0, segment] + fraction * (table[0, segment + 1] - table[0, segment])
    heading = table[3, segment] + fraction * _wrap(table[3, segment + 1] - table[3, segment])
    curvature = table[4, segment] + fraction * (table[4, segment + 1] - table[4, segment])
    v_ref = table[5, segment] + fraction * (table[5, segment + 1] - table[5, segment])
    step = s - memory[1]
    if closed:
        step = (step + 0.5 * length) % length - 0.5 * length
    memory[0] = segment
    memory[1] = s
    memory[2] += step
    out[at] = offset
    out[at + 1] = _wrap(yaw - heading)
    out[at + 2] = curvature
    out[at + 3] = v_ref
    return step


@njit(cache=True)
def reward(progress, cross_track_error, heading_error, action, dt, weights, out, at):
    """The step reward (documented in :mod:`forceinv.envs.options`) and its three terms.

    ``out[at:at + 3]`` receives (progress term, tracking term, effort term);
    the return value is their sum (the termination penalty is added by the caller).
    """
    effort = 0.0
    for k in range(action.shape[0]):
        effort += action[k] * action[k]
    gain = weights[0] * progress
    tracking = -dt * (weights[1] * cross_track_error * cross_track_error
                      + weights[2] * heading_error * heading_error)
    cost = -dt * weights[3] * effort
    out[at] = gain
    out[at + 1] = tracking
    out[at + 2] = cost
    return gain + tracking + cost


@njit(cache=True)
def imu(rates, state, config, x_mount, out, at):
    """Ideal IMU at ``x_mount`` on the centre line: specific force and angular rate, chassis axes.

    Planar rigid-body kinematics (a = a_cg + r_dot x k - r^2 x), rotated into the
    chassis by the roll angle; gravity reads +g on z at rest (as the MuJoCo IMUs).
    """
    v_x, v_y, yaw_rate = state[3], state[4], state[5]
    roll = state[int(config[C_ROLL])] if config[C_ROLL] >= 0 else 0.0
    roll_rate = state[int(config[C_ROLL_RATE])] if config[C_ROLL_RATE] >= 0 else 0.0
    a_x = rates[3] - yaw_rate * v_y - yaw_rate * yaw_rate * x_mount
    a_y = rates[4] + yaw_rate * v_x + rates[5] * x_mount
    g = config[C_GRAVITY]
    c, s = math.cos(roll), math.sin(roll)
    out[at] = a_x
    out[at + 1] = c * a_y + s * g
    out[at + 2] = -s * a_y + c * g
    out[at + 3] = roll_rate
    out[at + 4] = s * yaw_rate
    out[at + 5] = c * yaw_rate


def model_stepper(kernel2, kernel4):
    """A compiled env step for one model: ``step(state, action, p, config, table, geometry,
    memory, weights, out) -> status`` (:data:`OK`, :data:`DIVERGED`, :data:`OFF_PATH` or the
    index of an invalid action channel, in which case nothing changed).

    ``kernel2`` / ``kernel4`` are the model's two- and four-channel
    ``derivatives_packed``; the step saturates and integrates exactly as
    :meth:`forceinv.plants.ModelPlant.step` does (drive limit at the start
    speed, the two-channel kernel while both brakes are 0, ``substeps`` RK4
    steps, the steering lag in the model or kept by the plant).
    """

    @njit
    def step(state, action, p, config, table, geometry, memory, weights, out):
        bad = check_action(action, ACTION_LOW, ACTION_HIGH)
        if bad >= 0:
            return bad
        steer_command = action[0] * config[C_STEER_MAX]
        force = limit_drive_force_packed(state[3], action[1] * config[C_FORCE_MAX], p)
        brake, handbrake = action[2], action[3]
        braked = brake > 0.0 or handbrake > 0.0
        substeps = int(config[C_SUBSTEPS])
        h = config[C_DT] / substeps
        lag_in_model = config[C_LAG_IN_MODEL] > 0.5
        plant_steer = memory[3]
        new = state.copy()
        road_steer = steer_command
        for _ in range(substeps):
            if not lag_in_model:
                plant_steer += (steer_command - plant_steer) * config[C_LAG_BLEND]
                road_steer = plant_steer
            if braked:
                new = rk4_step(kernel4, new, np.array([force, road_steer, brake, handbrake]), p,
                               h)
            else:
                new = rk4_step(kernel2, new, np.array([force, road_steer]), p, h)
        for value in new:
            if not math.isfinite(value):
                return DIVERGED
        state[:] = new
        memory[3] = plant_steer
        if braked:
            rates = kernel4(state, np.array([force, road_steer, brake, handbrake]), p)
        else:
            rates = kernel2(state, np.array([force, road_steer]), p)
        out[O_BODY] = state[3]
        out[O_BODY + 1] = state[4]
        out[O_BODY + 2] = state[5]
        out[O_BODY + 3] = state[int(config[C_STEER])] if lag_in_model else plant_steer
        out[O_BODY + 4] = state[int(config[C_ROLL])] if config[C_ROLL] >= 0 else 0.0
        imu(rates, state, config, config[C_IMU_FRONT], out, O_IMU_FRONT)
        imu(rates, state, config, config[C_IMU_REAR], out, O_IMU_REAR)
        progress = frenet_update(table, geometry, memory, state[0], state[1], state[2], out,
                                 O_FRENET)
        out[O_PROGRESS_STEP] = progress
        out[O_REWARD] = reward(progress, out[O_FRENET], out[O_FRENET + 1], action, config[C_DT],
                               weights, out, O_PROGRESS_TERM)
        if abs(out[O_FRENET]) > config[C_CTE_LIMIT]:
            return OFF_PATH
        return OK

    return step
