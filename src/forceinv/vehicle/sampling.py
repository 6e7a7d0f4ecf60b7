"""Batch rollouts for sampling controllers: the planar force balance without Jacobians.

The same equations as :mod:`forceinv.vehicle.planar` (thesis eq. 11/32 in ISO axes, exact
slip angles eq. 14, load transfer eq. 16/49, friction circle eq. 19-20) and the layers of
:mod:`forceinv.vehicle.enhanced` (roll, steering lag), compiled for the inner loop of a
sampling controller (MPPI, thesis sec. 4.8): no partial derivatives, no heap allocation,
and for Fiala tires the law evaluated from tan(alpha) without the atan2/tan round trip
(eq. 17/18/38).  ``tests/vehicle/test_backends.py`` holds :func:`planar_accelerations`
against :func:`forceinv.vehicle.planar.planar_forces`.

:func:`advance` integrates one interval between two input knots (inputs linear in
time) with semi-implicit Euler substeps: the velocities first, then the pose with the
new velocities at the mid-step heading.  The state is the enhanced layout (9 slots:
x, y, yaw, v_x, v_y, yaw_rate, roll, roll_rate, road-wheel steer); slots a model does
not use stay put.  ``kind`` selects the tire models (:data:`KIND_PLANAR`: dynamic and
enhanced) or the kinematic body-frame model (:data:`KIND_KINEMATIC`).

The kernels are compiled with ``fastmath`` (:data:`FASTMATH`, no ``nnan``/``ninf``: a
diverging sample must stay visible as inf/NaN), so they agree with the exact kernels
to rounding, not bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.vehicle import kinematic_body, planar
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.tires import FIALA, friction_limited_longitudinal, lateral_force

KIND_PLANAR, KIND_KINEMATIC = 0, 1
"""``kind`` codes of :func:`advance`: a tire model (dynamic, enhanced) or the kinematic body."""
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
"""numba fastmath flags of the batch kernels (and of the controllers' kernels calling them)."""
N_STATE = 9
"""Slots of the batch state (the enhanced model's layout)."""


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def axle_forces(slip, axle_load, side_transfer, share, drive_force, stiffness, nominal_load, p):
    """(F_x, F_y) of one axle: planar._axle without the partial derivatives."""
    model = int(p[pv.P_TIRE_MODEL])
    mu = p[pv.P_MU]
    shape = p[pv.P_PACEJKA_SHAPE]
    curvature = p[pv.P_PACEJKA_CURVATURE]
    exponent = p[pv.P_LOAD_EXPONENT]
    if side_transfer == 0.0:
        # Both tires identical: one tire with the axle's stiffness and load (the laws are
        # homogeneous).
        if axle_load <= 0.0:
            return 0.0, 0.0
        f_y = lateral_force(model, slip, axle_load, stiffness, mu, nominal_load, shape, curvature,
                            exponent)[0]
        f_x = friction_limited_longitudinal(share * drive_force, f_y, axle_load, mu)[0]
        return f_x, f_y
    fx = 0.0
    fy = 0.0
    for load in planar.side_loads(axle_load, side_transfer):
        if load <= 0.0:
            continue
        f_y = lateral_force(model, slip, load, 0.5 * stiffness, mu, 0.5 * nominal_load, shape,
                            curvature, exponent)[0]
        fx += friction_limited_longitudinal(0.5 * share * drive_force, f_y, load, mu)[0]
        fy += f_y
    return fx, fy


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def fiala_from_tan(tan_slip, slip_positive, load, stiffness, mu):
    """tires.fiala_lateral's force from tan(alpha) and the sign of alpha (eq. 17/18/38).

    The sign is passed separately because beyond |alpha| = pi/2 (a car sliding
    sideways at walking pace) tan(alpha) and alpha differ in sign; the kernel
    saturates with the sign of alpha.
    """
    if load <= 0.0:
        return 0.0
    peak = mu * load
    if abs(tan_slip) >= 3.0 * peak / stiffness:
        return peak if slip_positive else -peak
    c = stiffness
    return (c * tan_slip - c * c / (3.0 * peak) * abs(tan_slip) * tan_slip
            + c * c * c / (27.0 * peak * peak) * tan_slip * tan_slip * tan_slip)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def fiala_axle_forces(tan_slip, slip_positive, axle_load, side_transfer, share, drive_force,
                      stiffness, p):
    """:func:`axle_forces` for Fiala tires, from tan(alpha)."""
    mu = p[pv.P_MU]
    if side_transfer == 0.0:
        if axle_load <= 0.0:
            return 0.0, 0.0
        f_y = fiala_from_tan(tan_slip, slip_positive, axle_load, stiffness, mu)
        return friction_limited_longitudinal(share * drive_force, f_y, axle_load, mu)[0], f_y
    fx = 0.0
    fy = 0.0
    for load in planar.side_loads(axle_load, side_transfer):
        if load <= 0.0:
            continue
        f_y = fiala_from_tan(tan_slip, slip_positive, load, 0.5 * stiffness, mu)
        fx += friction_limited_longitudinal(0.5 * share * drive_force, f_y, load, mu)[0]
        fy += f_y
    return fx, fy


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def planar_accelerations(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, p):
    """(dv_x/dt, dv_y/dt, dr/dt, lateral acceleration) of planar.planar_forces, eq. (11)/(32)."""
    m = p[pv.P_MASS]
    a = p[pv.P_CG_TO_FRONT]
    b = p[pv.P_CG_TO_REAR]
    wheelbase = p[pv.P_WHEELBASE]
    resist = planar.resistance_force(v_x, p)
    dload = 0.0
    if p[pv.P_LONGITUDINAL_TRANSFER] > 0.5:
        dload = p[pv.P_CG_HEIGHT] / wheelbase
    load_front = p[pv.P_LOAD_FRONT] - dload * drive_force
    load_rear = p[pv.P_LOAD_REAR] + dload * drive_force
    if v_x < p[pv.P_SWITCH_SPEED]:
        low = planar._low_speed(v_x, v_y, yaw_rate, drive_force, steer, resist, load_front,
                                load_rear, p)
        return low[planar.R_DVX], low[planar.R_DVY], low[planar.R_DR], low[planar.R_LATERAL_ACCEL]
    split = p[pv.P_DRIVE_SPLIT]
    if int(p[pv.P_TIRE_MODEL]) == FIALA:
        # Fiala reads tan(alpha) only: tan(delta - atan(q)) = (tan delta - q) / (1 + q tan delta)
        # with q = (v_y + a r) / v_x (v_x > 0 here), and cos/sin(delta) from tan(delta): one
        # tangent and a square root instead of two atan2, two tan, a sine and a cosine.
        tan_d = math.tan(steer)
        cos_d = 1.0 / math.sqrt(1.0 + tan_d * tan_d)
        sin_d = tan_d * cos_d
        q_front = (v_y + a * yaw_rate) / v_x
        tan_front = (tan_d - q_front) / (1.0 + q_front * tan_d)
        tan_rear = -(v_y - b * yaw_rate) / v_x
        # alpha_f > 0 <=> delta > atan(q_front) <=> tan(delta) > q_front (both angles in
        # (-pi/2, pi/2)).
        fxf, fyf = fiala_axle_forces(tan_front, tan_d > q_front, load_front,
                                     lateral_transfer * b / wheelbase, split, drive_force,
                                     p[pv.P_STIFFNESS_FRONT], p)
        fxr, fyr = fiala_axle_forces(tan_rear, tan_rear > 0.0, load_rear,
                                     lateral_transfer * a / wheelbase, 1.0 - split, drive_force,
                                     p[pv.P_STIFFNESS_REAR], p)
    else:
        cos_d = math.cos(steer)
        sin_d = math.sin(steer)
        slip_front = steer - math.atan2(v_y + a * yaw_rate, v_x)
        slip_rear = -math.atan2(v_y - b * yaw_rate, v_x)
        fxf, fyf = axle_forces(slip_front, load_front, lateral_transfer * b / wheelbase, split,
                               drive_force, p[pv.P_STIFFNESS_FRONT], p[pv.P_LOAD_FRONT], p)
        fxr, fyr = axle_forces(slip_rear, load_rear, lateral_transfer * a / wheelbase,
                               1.0 - split, drive_force, p[pv.P_STIFFNESS_REAR],
                               p[pv.P_LOAD_REAR], p)
    fx_body = fxf * cos_d - fyf * sin_d
    fy_body = fxf * sin_d + fyf * cos_d
    lateral = (fy_body + fyr) / m
    return ((fx_body + fxr - resist) / m + yaw_rate * v_y, lateral - yaw_rate * v_x,
            (a * fy_body - b * fyr) / p[pv.P_YAW_INERTIA], lateral)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def advance(state, a0, d0, a1, d1, p, kind, dt, substeps, mass, lag):
    """Integrate ``state`` (9,: the enhanced layout; unused slots 0) over one knot interval,
    in place.

    Inputs linear from (a0, d0) to (a1, d1) (drive acceleration F / m, steer command);
    semi-implicit Euler with ``substeps`` substeps, each using the input at its midpoint.
    ``lag`` > 0 is the first-order steering lag tau [s] between the steer command and the
    road-wheel angle ``state[8]`` (the enhanced model's own lag layer, or the actuator lag
    added to a model without one); 0 applies the command directly.  Lateral load transfer
    (eq. 49 or the roll moment) and roll dynamics as in :mod:`forceinv.vehicle.enhanced`.
    """
    x, y, yaw = state[0], state[1], state[2]
    v_x, v_y, yaw_rate = state[3], state[4], state[5]
    roll, roll_rate, road_steer = state[6], state[7], state[8]
    roll_on = p[pv.P_ROLL] > 0.5
    lag_on = lag > 0.0
    transfer_on = p[pv.P_LATERAL_TRANSFER] > 0.5
    m_h = p[pv.P_MASS] * p[pv.P_CG_HEIGHT]
    h = dt / substeps
    for sub in range(substeps):
        frac = (sub + 0.5) / substeps
        force = mass * (a0 + (a1 - a0) * frac)
        steer_cmd = d0 + (d1 - d0) * frac
        steer = road_steer if lag_on else steer_cmd
        if lag_on:
            road_steer += h * (steer_cmd - road_steer) / lag
        if kind == KIND_KINEMATIC:
            values = kinematic_body._forces(v_x, v_y, yaw_rate, force, steer, p)
            v_x += h * values[0]
            v_y += h * values[1]
            yaw_rate += h * values[2]
        else:
            transfer = 0.0
            if transfer_on:
                if roll_on:
                    transfer = (p[pv.P_ROLL_STIFFNESS] * roll + p[pv.P_ROLL_DAMPING] * roll_rate) \
                        / p[pv.P_TRACK_WIDTH]
                else:
                    transfer = m_h * v_x * yaw_rate / p[pv.P_TRACK_WIDTH]
            dvx, dvy, dr, lateral = planar_accelerations(v_x, v_y, yaw_rate, force, steer,
                                                         transfer, p)
            if roll_on:
                moment = (m_h * lateral + m_h * p[pv.P_GRAVITY] * math.sin(roll)
                          - p[pv.P_ROLL_STIFFNESS] * roll - p[pv.P_ROLL_DAMPING] * roll_rate)
                roll_rate += h * moment / p[pv.P_ROLL_INERTIA]
                roll += h * roll_rate
            v_x += h * dvx
            v_y += h * dvy
            yaw_rate += h * dr
        # Pose with the new velocities at the mid-step heading (second order on arcs: the
        # heading at the step's start would turn every predicted circle outwards).
        yaw_mid = yaw + 0.5 * h * yaw_rate
        cos_yaw = math.cos(yaw_mid)
        sin_yaw = math.sin(yaw_mid)
        x += h * (v_x * cos_yaw - v_y * sin_yaw)
        y += h * (v_x * sin_yaw + v_y * cos_yaw)
        yaw += h * yaw_rate
    state[0], state[1], state[2], state[3], state[4], state[5] = x, y, yaw, v_x, v_y, yaw_rate
    state[6], state[7], state[8] = roll, roll_rate, road_steer


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def simulate_knots(state0, knots, p, kind, dt, substeps, mass, lag):
    """States (H+1, 9) at the knots of one input sequence ``knots`` (H+1, 2)."""
    horizon = knots.shape[0] - 1
    out = np.empty((horizon + 1, N_STATE))
    out[0] = state0
    state = state0.copy()
    for k in range(horizon):
        advance(state, knots[k, 0], knots[k, 1], knots[k + 1, 0], knots[k + 1, 1], p, kind, dt,
                substeps, mass, lag)
        out[k + 1] = state
    return out
