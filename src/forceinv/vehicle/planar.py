"""The planar single-track force balance shared by the dynamic and enhanced models.

Given body velocities (v_x, v_y, r), the drive force F_in and the road-wheel
steer angle delta, this kernel computes the tire forces and the body
accelerations of thesis eq. (11)/(32) in ISO axes::

    dv_x/dt = (F_xf cos d - F_yf sin d + F_xr - F_resist) / m + r v_y
    dv_y/dt = (F_xf sin d + F_yf cos d + F_yr) / m - r v_x
    dr/dt   = (a (F_xf sin d + F_yf cos d) - b F_yr) / I_z

with exact slip angles alpha_f = d - atan2(v_y + a r, v_x) (eq. 14) and
alpha_r = -atan2(v_y - b r, v_x), longitudinal load transfer from the
commanded acceleration F_in / m (eq. 16), per-side loads for lateral load
transfer (eq. 49 or the roll state), the friction-circle limit on the drive
force (eq. 19-20) and, on request, the exact Jacobian of the accelerations
with respect to (F_in, delta) by the chain rule through the tire partials.

Each axle is two tires (left/right) sharing one slip angle; with no lateral
transfer both carry half the axle load and the pair equals one axle tire,
because every tire law here is homogeneous in (stiffness, load).

Below ``kinematic_switch_speed`` the tire model is not used (slip angles are
ill-conditioned near standstill): v_y and r relax with time constant
``LOW_SPEED_RELAXATION`` towards the kinematic bicycle values r = v_x tan(d)/L,
v_y = b r, and the drive force accelerates the car within mu m g.
"""

from __future__ import annotations

import math

from numba import njit

from forceinv.vehicle import longitudinal
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.resistance import ROLLING_RESISTANCE_SPEED  # noqa: F401 (re-exported)
from forceinv.vehicle.resistance import resistance_force_packed as resistance_force  # one law
from forceinv.vehicle.tires import friction_limited_longitudinal, lateral_force

LOW_SPEED_RELAXATION = 0.1
"""Time constant [s] of the low-speed kinematic branch."""

# Layout of the response vector.
(R_DVX, R_DVY, R_DR, R_DVX_DF, R_DVX_DSTEER, R_DVY_DF, R_DVY_DSTEER, R_DR_DF, R_DR_DSTEER,
 R_FX_FRONT, R_FY_FRONT, R_FX_REAR, R_FY_REAR, R_FZ_FRONT, R_FZ_REAR, R_SLIP_FRONT,
 R_SLIP_REAR, R_DFYF_DSLIP, R_DFYR_DSLIP, R_LATERAL_ACCEL, R_LOW_SPEED) = range(21)
N_RESPONSE = 21


@njit(cache=True, error_model="numpy")
def side_loads(axle_load, side_transfer):
    """(left, right) tire loads of one axle with per-side transfer (right side gains).

    The transfer is limited to half the axle load: a lifted wheel carries
    nothing and the other one carries the whole axle, so the loads always add
    up to the axle load.
    """
    half = 0.5 * max(axle_load, 0.0)
    transfer = min(max(side_transfer, -half), half)
    return half - transfer, half + transfer


@njit(cache=True, error_model="numpy")
def _axle(slip, axle_load, side_transfer, dload_ddrive, drive_share, demand, stiffness,
          nominal_load, p):
    """Sum of the two tires of one axle with the longitudinal demand ``demand`` [N].

    ``demand`` is the axle's share of the drive force, ``drive_share`` F_in
    (minus its brake force, :mod:`forceinv.vehicle.longitudinal`); the
    partials with respect to F_in take ``drive_share`` as d(demand)/dF_in.

    With no side transfer the two tires are equal and, every tire law here
    being homogeneous in (stiffness, load), their sum is one tire carrying
    the axle's load with the axle's stiffness: evaluated once.
    Returns (F_x, F_y, dF_x/dF_in, dF_y/dF_in, dF_x/dslip, dF_y/dslip).
    """
    model = int(p[pv.P_TIRE_MODEL])
    mu = p[pv.P_MU]
    if side_transfer == 0.0:
        # Equal sides: by homogeneity the pair is one tire with the axle's load and stiffness.
        if axle_load <= 0.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        f_y, fy_slip, fy_load = lateral_force(model, slip, axle_load, stiffness, mu,
                                              nominal_load, p[pv.P_PACEJKA_SHAPE],
                                              p[pv.P_PACEJKA_CURVATURE],
                                              p[pv.P_LOAD_EXPONENT])
        f_x, fx_demand, fx_lat, fx_load = friction_limited_longitudinal(
            demand, f_y, axle_load, mu)
        fy_drive = fy_load * dload_ddrive
        return (f_x, f_y,
                fx_demand * drive_share + fx_lat * fy_drive + fx_load * dload_ddrive,
                fy_drive, fx_lat * fy_slip, fy_slip)
    fx = fy = dfx_ddrive = dfy_ddrive = dfy_dslip = dfx_dslip = 0.0
    lifted = abs(side_transfer) >= 0.5 * max(axle_load, 0.0)
    for load in side_loads(axle_load, side_transfer):
        if load <= 0.0:
            continue
        # the load of each tire moves with half the axle's, or all of it once a wheel lifts
        dload = dload_ddrive if lifted else 0.5 * dload_ddrive
        f_y, fy_slip, fy_load = lateral_force(model, slip, load, 0.5 * stiffness, mu,
                                              0.5 * nominal_load, p[pv.P_PACEJKA_SHAPE],
                                              p[pv.P_PACEJKA_CURVATURE],
                                              p[pv.P_LOAD_EXPONENT])
        f_x, fx_demand, fx_lat, fx_load = friction_limited_longitudinal(
            0.5 * demand, f_y, load, mu)
        fy_drive = fy_load * dload
        fx += f_x
        fy += f_y
        dfy_ddrive += fy_drive
        dfx_ddrive += fx_demand * 0.5 * drive_share + fx_lat * fy_drive + fx_load * dload
        dfy_dslip += fy_slip
        dfx_dslip += fx_lat * fy_slip
    return fx, fy, dfx_ddrive, dfy_ddrive, dfx_dslip, dfy_dslip


@njit(cache=True, error_model="numpy")
def planar_forces(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, p):
    """The response as a tuple in ``R_*`` order (no heap allocation).

    ``lateral_transfer`` is the per-side load change Delta F_z (right side
    gains, eq. 49), split over the axles by static load share.  The
    two-channel kernel: :func:`planar_forces4` with brake = handbrake = 0.
    """
    return planar_forces4(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, 0.0, 0.0, p)


@njit(cache=True, error_model="numpy")
def planar_forces4(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, brake, handbrake,
                   p):
    """:func:`planar_forces` with the brake and handbrake channels (fractions 0..1).

    The longitudinal layer of :mod:`forceinv.vehicle.longitudinal`: brake forces split
    by ``brake_bias`` that oppose each axle's rolling direction, and an axle braked
    past its grip locks and slides.  The Jacobian entries are the exact partials with
    respect to (F_in, delta) with the brakes held (a lock switches pieces; no solver
    differentiates through the brakes).  With brake = handbrake = 0 (or the brakes
    layer off) every operation is the two-channel kernel's.
    """
    a = p[pv.P_CG_TO_FRONT]
    b = p[pv.P_CG_TO_REAR]
    return planar_forces_from(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, brake,
                              handbrake, resistance_force(v_x, p),
                              math.atan2(v_y + a * yaw_rate, v_x),
                              -math.atan2(v_y - b * yaw_rate, v_x), p)


@njit(cache=True, error_model="numpy")
def planar_forces_from(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, brake,
                       handbrake, resist, flow_front, slip_rear, p):
    """:func:`planar_forces4` with the quantities that depend on the state alone given.

    ``resist`` = F_resist(v_x), ``flow_front`` = atan2(v_y + a r, v_x) (the front
    slip is ``steer - flow_front``, eq. 14) and ``slip_rear`` =
    -atan2(v_y - b r, v_x): a caller that evaluates many inputs at one state
    (the inverse) computes them once; the results are those of
    :func:`planar_forces4` bit for bit.
    """
    m = p[pv.P_MASS]
    a = p[pv.P_CG_TO_FRONT]
    b = p[pv.P_CG_TO_REAR]
    wheelbase = p[pv.P_WHEELBASE]
    iz = p[pv.P_YAW_INERTIA]

    brake_front = brake_rear = 0.0
    if brake > 0.0 or handbrake > 0.0:
        brake_front, brake_rear = longitudinal.axle_brake_forces(brake, handbrake, p)
    braked = brake_front > 0.0 or brake_rear > 0.0

    # Longitudinal force behind the load transfer: the drive, less what the brakes deliver.
    longitudinal_force = drive_force
    if braked:
        longitudinal_force = drive_force - longitudinal.braking_transfer_force(
            v_x, brake_front, brake_rear, p)
    dload = 0.0
    if p[pv.P_LONGITUDINAL_TRANSFER] > 0.5:
        dload = p[pv.P_CG_HEIGHT] / wheelbase  # d(Delta F_z)/dF_in, eq. (16) with a_x = F_in/m
    load_front = p[pv.P_LOAD_FRONT] - dload * longitudinal_force
    load_rear = p[pv.P_LOAD_REAR] + dload * longitudinal_force

    if v_x < p[pv.P_SWITCH_SPEED]:
        net_force = drive_force
        if braked:
            net_force = drive_force - (brake_front + brake_rear) * longitudinal.smooth_sign(v_x)
        return _low_speed(v_x, v_y, yaw_rate, net_force, steer, resist, load_front, load_rear, p)

    cos_d = math.cos(steer)
    sin_d = math.sin(steer)
    slip_front = steer - flow_front
    split = p[pv.P_DRIVE_SPLIT]
    mu = p[pv.P_MU]
    # Contact velocities in each wheel frame: the rolling speed, and the sliding of a locked wheel.
    v_front_long = v_x * cos_d + (v_y + a * yaw_rate) * sin_d
    demand_front = split * drive_force
    if brake_front > 0.0:
        demand_front -= brake_front * longitudinal.smooth_sign(v_front_long)
    fxf, fyf, dfxf_df, dfyf_df, dfxf_dslip, dfyf_dslip = _axle(
        slip_front, load_front, lateral_transfer * b / wheelbase, -dload, split, demand_front,
        p[pv.P_STIFFNESS_FRONT], p[pv.P_LOAD_FRONT], p)
    if braked and longitudinal.locks(demand_front, fxf, brake_front, v_front_long, p):
        v_front_lat = (v_y + a * yaw_rate) * cos_d - v_x * sin_d
        fxf, fyf, dfxf_df, dfyf_df, dfxf_dslip, dfyf_dslip = longitudinal.locked_axle(
            v_front_long, v_front_lat, load_front, -dload, mu)
    demand_rear = (1.0 - split) * drive_force
    if brake_rear > 0.0:
        demand_rear -= brake_rear * longitudinal.smooth_sign(v_x)
    fxr, fyr, dfxr_df, dfyr_df, _, dfyr_dslip = _axle(
        slip_rear, load_rear, lateral_transfer * a / wheelbase, dload, 1.0 - split, demand_rear,
        p[pv.P_STIFFNESS_REAR], p[pv.P_LOAD_REAR], p)
    if braked and longitudinal.locks(demand_rear, fxr, brake_rear, v_x, p):
        fxr, fyr, dfxr_df, dfyr_df, _, dfyr_dslip = longitudinal.locked_axle(
            v_x, v_y - b * yaw_rate, load_rear, dload, mu)

    # Front axle forces in the body frame and their partials.
    fx_body = fxf * cos_d - fyf * sin_d
    fy_body = fxf * sin_d + fyf * cos_d
    dfx_body_df = dfxf_df * cos_d - dfyf_df * sin_d
    dfy_body_df = dfxf_df * sin_d + dfyf_df * cos_d
    # d/d(delta): slip_front moves one-for-one with delta, and the axle rotates.
    dfx_body_ds = dfxf_dslip * cos_d - dfyf_dslip * sin_d - fy_body
    dfy_body_ds = dfxf_dslip * sin_d + dfyf_dslip * cos_d + fx_body

    return ((fx_body + fxr - resist) / m + yaw_rate * v_y,
            (fy_body + fyr) / m - yaw_rate * v_x,
            (a * fy_body - b * fyr) / iz,
            (dfx_body_df + dfxr_df) / m,
            dfx_body_ds / m,
            (dfy_body_df + dfyr_df) / m,
            dfy_body_ds / m,
            (a * dfy_body_df - b * dfyr_df) / iz,
            a * dfy_body_ds / iz,
            fxf, fyf, fxr, fyr, load_front, load_rear, slip_front, slip_rear,
            dfyf_dslip, dfyr_dslip, (fy_body + fyr) / m, 0.0)


@njit(cache=True, error_model="numpy")
def planar_response(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, p, out):
    """Fill ``out`` (length N_RESPONSE) with accelerations, Jacobian and tire forces."""
    values = planar_forces(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, p)
    for i in range(N_RESPONSE):
        out[i] = values[i]


@njit(cache=True, error_model="numpy")
def planar_response4(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, brake, handbrake,
                     p, out):
    """:func:`planar_response` of :func:`planar_forces4` (brake and handbrake channels)."""
    values = planar_forces4(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, brake,
                            handbrake, p)
    for i in range(N_RESPONSE):
        out[i] = values[i]


@njit(cache=True, error_model="numpy")
def _low_speed(v_x, v_y, yaw_rate, drive_force, steer, resist, load_front, load_rear, p):
    """Kinematic relaxation branch used below the switch speed (sec. 2.2.3)."""
    m = p[pv.P_MASS]
    b = p[pv.P_CG_TO_REAR]
    wheelbase = p[pv.P_WHEELBASE]
    grip = p[pv.P_MU] * m * p[pv.P_GRAVITY]
    force = min(max(drive_force, -grip), grip)
    tan_d = math.tan(steer)
    sec_sq = 1.0 + tan_d * tan_d
    yaw_rate_kin = v_x * tan_d / wheelbase
    tau = LOW_SPEED_RELAXATION
    split = p[pv.P_DRIVE_SPLIT]
    return ((force - resist) / m,
            (b * yaw_rate_kin - v_y) / tau,
            (yaw_rate_kin - yaw_rate) / tau,
            1.0 / m if abs(drive_force) < grip else 0.0,
            0.0,
            0.0,
            b * v_x * sec_sq / (wheelbase * tau),
            0.0,
            v_x * sec_sq / (wheelbase * tau),
            split * force, 0.0, (1.0 - split) * force, 0.0, load_front, load_rear, 0.0, 0.0,
            0.0, 0.0, v_x * yaw_rate, 1.0)


@njit(cache=True, error_model="numpy")
def world_velocity(yaw, v_x, v_y):
    """Body-frame velocity rotated into the world frame (eq. 11, first two rows)."""
    return (v_x * math.cos(yaw) - v_y * math.sin(yaw),
            v_x * math.sin(yaw) + v_y * math.cos(yaw))
