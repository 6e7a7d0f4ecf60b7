"""Tire force laws as compiled kernels (thesis sec. 2.3, 2.4 and 3).

ISO 8855 signs: a tire's lateral force has the sign of its slip angle in the
linear range (the thesis writes these laws with +y to the right, hence its
leading minus signs; here they are dropped consistently).

Every lateral law returns ``(force, dforce_dslip, dforce_dload)`` so that the
inverse can build exact Jacobians by the chain rule.  A tire with no normal
load (``load <= 0``) produces no force.
"""

from __future__ import annotations

import math

from numba import njit

LINEAR, FIALA, PACEJKA, DUGOFF = 0, 1, 2, 3
TIRE_MODELS = {"linear": LINEAR, "fiala": FIALA, "pacejka": PACEJKA, "dugoff": DUGOFF}


@njit(cache=True, error_model="numpy")
def linear_lateral(slip, load, stiffness, mu):
    """Linear tire F_y = C_alpha * alpha (sec. 2.4); never saturates."""
    if load <= 0.0:
        return 0.0, 0.0, 0.0
    return stiffness * slip, stiffness, 0.0


@njit(cache=True, error_model="numpy")
def fiala_lateral(slip, load, stiffness, mu):
    """Fiala brush tire, eq. (17)/(18)/(38) in ISO signs.

    Stick branch for |tan(alpha)| < 3 mu F_z / C_alpha, cubic in tan(alpha);
    slip branch mu F_z sgn(alpha).  Continuous (with zero slope) at the
    threshold, so |F_y| <= mu F_z everywhere.
    """
    if load <= 0.0:
        return 0.0, 0.0, 0.0
    peak = mu * load
    tau = math.tan(slip)
    if abs(tau) >= 3.0 * peak / stiffness:
        sign = 1.0 if slip > 0.0 else -1.0
        return peak * sign, 0.0, mu * sign
    c = stiffness
    force = (c * tau - c * c / (3.0 * peak) * abs(tau) * tau
             + c ** 3 / (27.0 * peak * peak) * tau ** 3)
    dforce_dtau = (c - 2.0 * c * c / (3.0 * peak) * abs(tau)
                   + c ** 3 / (9.0 * peak * peak) * tau * tau)
    dforce_dslip = dforce_dtau * (1.0 + tau * tau)
    # d/dF_z through peak = mu F_z
    dforce_dpeak = (c * c / (3.0 * peak * peak) * abs(tau) * tau
                    - 2.0 * c ** 3 / (27.0 * peak ** 3) * tau ** 3)
    return force, dforce_dslip, dforce_dpeak * mu


@njit(cache=True, error_model="numpy")
def pacejka_lateral(slip, load, stiffness, mu, nominal_load, shape, curvature, load_exponent):
    """Pacejka Magic Formula, eq. (33), with load-dependent B, eq. (34).

    D = mu F_z; B(F_z) = B_nom (F_z,nom / F_z)^p with B_nom chosen so that
    B C D equals ``stiffness`` at ``nominal_load``.
    """
    if load <= 0.0:
        return 0.0, 0.0, 0.0
    peak = mu * load
    b_nom = stiffness / (shape * mu * nominal_load)
    b = b_nom * (nominal_load / load) ** load_exponent
    x = b * slip
    atan_x = math.atan(x)
    u = x - curvature * (x - atan_x)
    phi = shape * math.atan(u)
    force = peak * math.sin(phi)
    dphi_dx = shape / (1.0 + u * u) * (1.0 - curvature + curvature / (1.0 + x * x))
    dforce_dx = peak * math.cos(phi) * dphi_dx
    db_dload = -load_exponent * b / load
    dforce_dload = mu * math.sin(phi) + dforce_dx * slip * db_dload
    return force, dforce_dx * b, dforce_dload


@njit(cache=True, error_model="numpy")
def dugoff_lateral(slip, load, stiffness, mu):
    """Dugoff tire, eq. (35) in ISO signs: F_y = C tan(alpha) f(lambda).

    lambda = mu F_z / (2 C |tan alpha|); f = (2 - lambda) lambda for lambda < 1,
    else 1.  In the saturated branch F_y = mu F_z sgn - (mu F_z)^2 / (4 C tan alpha).
    """
    if load <= 0.0:
        return 0.0, 0.0, 0.0
    peak = mu * load
    tau = math.tan(slip)
    if 2.0 * stiffness * abs(tau) <= peak:
        return stiffness * tau, stiffness * (1.0 + tau * tau), 0.0
    sign = 1.0 if tau > 0.0 else -1.0
    force = peak * sign - peak * peak / (4.0 * stiffness * tau)
    dforce_dtau = peak * peak / (4.0 * stiffness * tau * tau)
    dforce_dload = mu * sign - mu * peak / (2.0 * stiffness * tau)
    return force, dforce_dtau * (1.0 + tau * tau), dforce_dload


@njit(cache=True, error_model="numpy")
def lateral_force(model, slip, load, stiffness, mu, nominal_load, shape, curvature, load_exponent):
    """Dispatch on the tire model code (LINEAR, FIALA, PACEJKA, DUGOFF)."""
    if model == FIALA:
        return fiala_lateral(slip, load, stiffness, mu)
    if model == PACEJKA:
        return pacejka_lateral(slip, load, stiffness, mu, nominal_load, shape, curvature,
                               load_exponent)
    if model == DUGOFF:
        return dugoff_lateral(slip, load, stiffness, mu)
    return linear_lateral(slip, load, stiffness, mu)


@njit(cache=True, error_model="numpy")
def friction_limited_longitudinal(demand, lateral, load, mu):
    """Friction-circle limit on the longitudinal force, eq. (19)-(20), (50).

    F_x = sgn(F_in) min(|F_in|, sqrt(max((mu F_z)^2 - F_y^2, 0))).
    Returns ``(force, dforce_ddemand, dforce_dlateral, dforce_dload)``.
    """
    peak = mu * max(load, 0.0)
    room_sq = peak * peak - lateral * lateral
    room = math.sqrt(room_sq) if room_sq > 0.0 else 0.0
    if room <= 0.0:  # the lateral force uses the whole circle: no longitudinal force at all
        return 0.0, 0.0, 0.0, 0.0
    if abs(demand) <= room:
        return demand, 1.0, 0.0, 0.0
    sign = 1.0 if demand > 0.0 else -1.0
    return sign * room, 0.0, -sign * lateral / room, sign * mu * peak / room
