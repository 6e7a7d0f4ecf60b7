"""Initial input guess from a tire-law approximation (sec. 5.1, Fig. 13: "u(0)").

The thesis starts the Newton iteration "either from a linearized tire
approximation or from the converged solution at the previous time step".
Without a warm start forceinv uses a slightly better approximation that costs
no model evaluation:

1. the body forces the demand needs: ``X = m (y*_x - r v_y) + F_resist``
   longitudinally and ``Y = m (y*_y + r v_x)`` laterally (eq. 80 inverted
   through the force balance of :mod:`forceinv.vehicle.planar`);
2. the rear axle's lateral force at its current slip (the actual tire law at
   the load-transferred axle load);
3. the front lateral force ``F_yf = (Y - F_yr - F_xf sin d) / cos d``, capped
   at 98 % of ``mu F_zf``, turned into a slip angle with the inverse of the
   axle's tire law: for Pacejka tires the rising branch of the Magic Formula
   (:func:`pacejka_slip`), otherwise the closed-form Fiala inverse
   ``tan(alpha) = 3 P / C (1 - (1 - |F|/P)^(1/3))`` (``P = mu F_zf``; exact
   for the Fiala tire, close for the linear and Dugoff ones) and
   ``delta = alpha_f + atan2(v_y + a r, v_x)``;
4. the drive force from ``F_xf cos d - F_yf sin d + F_xr = X`` with the
   per-axle friction-circle limits of the drive force (eq. 19-20) taken into
   account;

repeated twice (steps 2-4 depend on each other through the load
transfer and the steer angle), and projected into the input box.  For the
kinematic body model (no tires) the steer inverts a_y = v_x^2 tan(delta) / L.
"""

from __future__ import annotations

import math

from numba import njit

from forceinv.inverse.jacobian import (
    MODEL_KINEMATIC_BODY,
    Q_FLOW_FRONT,
    Q_HI0,
    Q_HI1,
    Q_LO0,
    Q_LO1,
    Q_MODEL,
    Q_R,
    Q_RESIST,
    Q_SLIP_REAR,
    Q_VX,
    Q_VY,
    Q_Y0,
    Q_Y1,
)
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.tires import PACEJKA, lateral_force

PEAK_SHARE = 0.98
"""Share of the front peak force mu F_zf the guess asks for at most."""


@njit(cache=True, error_model="numpy")
def fiala_slip(force, stiffness, peak):
    """Slip angle at which the Fiala tire (stiffness C, peak P = mu F_z) gives ``force``.

    Closed-form inverse of eq. (17): the stick-branch cubic is
    P (1 - (1 - C tan(a) / (3 P))^3).  Forces at or beyond the peak give the
    saturation slip atan(3 P / C).
    """
    if peak <= 0.0 or stiffness <= 0.0:
        return 0.0
    share = min(abs(force) / peak, 1.0)
    tan_slip = 3.0 * peak / stiffness * (1.0 - (1.0 - share) ** (1.0 / 3.0))
    slip = math.atan(tan_slip)
    return slip if force >= 0.0 else -slip


GUESS_PASSES = 2
"""Passes of steps 2-4 (they depend on each other through the load transfer and the steer)."""

PACEJKA_NEWTON_STEPS = 8
"""Most Newton steps of the Magic Formula inverse (it converges monotonically from below and
stops once converged; near the peak of a flat curve, E close to 1, it needs more than four)."""


@njit(cache=True, error_model="numpy")
def pacejka_slip(force, load, stiffness, mu, nominal_load, shape, curvature, load_exponent):
    """Pre-peak slip angle at which the Magic Formula (eq. 33-34) gives ``force``.

    With D = mu F_z and B(F_z) as in :func:`forceinv.vehicle.tires.pacejka_lateral`:
    phi = asin(|F| / D) on the rising branch, u = tan(phi / C), then
    x - E (x - atan x) = u is solved for x = B alpha by Newton's method (the
    left side is increasing and concave for 0 <= E <= 1, so the iteration
    started at x = u approaches the root from below).  Forces at or beyond
    the peak give the peak slip; E outside [0, 1] falls back to x = u.
    """
    if load <= 0.0 or stiffness <= 0.0 or mu <= 0.0 or shape <= 0.0:
        return 0.0
    peak = mu * load
    top = math.pi / 2.0 if shape >= 1.0 else shape * math.pi / 2.0
    phi = min(math.asin(min(abs(force) / peak, 1.0)), top)
    u = math.tan(phi / shape)
    x = u
    if 0.0 <= curvature <= 1.0:
        for _ in range(PACEJKA_NEWTON_STEPS):
            h = (1.0 - curvature) * x + curvature * math.atan(x) - u
            if h >= -1e-12 * (1.0 + u):
                break
            x -= h / ((1.0 - curvature) + curvature / (1.0 + x * x))
    b = stiffness / (shape * mu * nominal_load) * (nominal_load / load) ** load_exponent
    slip = x / b
    return slip if force >= 0.0 else -slip


@njit(cache=True, error_model="numpy")
def _drive_for(need, cos_d, split, room_front, room_rear):
    """Drive force F with cos_d clip(split F, room_f) + clip((1-split) F, room_r) = need."""
    sign = 1.0 if need >= 0.0 else -1.0
    target = abs(need)
    inf = math.inf
    knee_front = room_front / split if split > 0.0 else inf
    knee_rear = room_rear / (1.0 - split) if split < 1.0 else inf
    first = min(knee_front, knee_rear)
    second = max(knee_front, knee_rear)
    slope = cos_d * split + (1.0 - split)
    if slope <= 0.0:
        return 0.0
    if first == inf or target <= slope * first:
        return sign * target / slope
    reached = slope * first
    slope_after = (1.0 - split) if knee_front < knee_rear else cos_d * split
    if slope_after > 0.0 and (second == inf or target <= reached + slope_after * (second - first)):
        return sign * (first + (target - reached) / slope_after)
    return sign * second


@njit(cache=True, error_model="numpy")
def _kinematic_steer(p, v_x, lateral_accel):
    """Kinematic body model: invert a_y = v_x^2 tan(delta) / L (tanh-limited at mu g)."""
    if p[pv.P_FRICTION_LIMITED] > 0.5:
        limit = p[pv.P_MU] * p[pv.P_GRAVITY]
        share = min(max(lateral_accel / limit, -0.999), 0.999)
        lateral_accel = limit * math.atanh(share)
    steer = math.atan(p[pv.P_WHEELBASE] * lateral_accel / (v_x * v_x))
    return min(max(steer, -p[pv.P_STEER_MAX]), p[pv.P_STEER_MAX])


@njit(cache=True, error_model="numpy", inline="always")
def initial_guess(p, q):
    """``(F_in, delta)`` from the tire-law approximation above, inside the box of ``q``."""
    m = p[pv.P_MASS]
    mu = p[pv.P_MU]
    split = p[pv.P_DRIVE_SPLIT]
    tire = int(p[pv.P_TIRE_MODEL])
    v_x = q[Q_VX]
    v_y = q[Q_VY]
    yaw_rate = q[Q_R]
    dload = 0.0
    if p[pv.P_LONGITUDINAL_TRANSFER] > 0.5:
        dload = p[pv.P_CG_HEIGHT] / p[pv.P_WHEELBASE]
    need_x = m * (q[Q_Y0] - yaw_rate * v_y) + q[Q_RESIST]
    need_y = m * (q[Q_Y1] + yaw_rate * v_x)
    flow_front = q[Q_FLOW_FRONT]
    slip_rear = q[Q_SLIP_REAR]
    force = min(max(need_x, q[Q_LO0]), q[Q_HI0])
    steer = 0.0
    if q[Q_MODEL] == MODEL_KINEMATIC_BODY:
        return force, _kinematic_steer(p, v_x, need_y / m)
    for _ in range(GUESS_PASSES):
        load_front = p[pv.P_LOAD_FRONT] - dload * force
        load_rear = p[pv.P_LOAD_REAR] + dload * force
        fy_rear = lateral_force(tire, slip_rear, load_rear, p[pv.P_STIFFNESS_REAR], mu,
                                p[pv.P_LOAD_REAR], p[pv.P_PACEJKA_SHAPE],
                                p[pv.P_PACEJKA_CURVATURE], p[pv.P_LOAD_EXPONENT])[0]
        peak_front = mu * max(load_front, 0.0)
        peak_rear = mu * max(load_rear, 0.0)
        fx_front = min(max(split * force, -peak_front), peak_front)
        fy_front = (need_y - fy_rear - fx_front * math.sin(steer)) / math.cos(steer)
        cap = PEAK_SHARE * peak_front
        fy_front = min(max(fy_front, -cap), cap)
        if tire == PACEJKA:
            slip_front = pacejka_slip(fy_front, load_front, p[pv.P_STIFFNESS_FRONT], mu,
                                      p[pv.P_LOAD_FRONT], p[pv.P_PACEJKA_SHAPE],
                                      p[pv.P_PACEJKA_CURVATURE], p[pv.P_LOAD_EXPONENT])
        else:
            slip_front = fiala_slip(fy_front, p[pv.P_STIFFNESS_FRONT], peak_front)
        steer = min(max(slip_front + flow_front, q[Q_LO1]), q[Q_HI1])
        room_front = math.sqrt(max(peak_front * peak_front - fy_front * fy_front, 0.0))
        room_rear = math.sqrt(max(peak_rear * peak_rear - fy_rear * fy_rear, 0.0))
        force = _drive_for(need_x + fy_front * math.sin(steer), math.cos(steer), split,
                           room_front, room_rear)
        force = min(max(force, q[Q_LO0]), q[Q_HI0])
    return force, steer
