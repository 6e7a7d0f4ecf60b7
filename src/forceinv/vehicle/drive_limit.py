"""The CommonRoad / F1TENTH gym acceleration limits, written once.

CommonRoad's ``acceleration_constraints`` (the ``vehiclemodels`` package,
Althoff and Wuersching, "CommonRoad: Vehicle Models"), which the F1TENTH gym
copies as ``accl_constraints``: above the switching speed ``v_switch`` the engine can
no longer deliver ``a_max`` and the positive limit falls as a constant-power
limit, ``a <= a_max v_switch / v``; at or past ``v_min`` / ``v_max`` the
acceleration that would go further is zero.  forceinv keeps its own braking
limit ``accel_min`` (CommonRoad and the gym brake at ``-a_max``).

The limits are optional fields of :class:`~forceinv.params.VehicleParams`
(``accel_switch_speed``, ``speed_min``, ``speed_max``); unset, their packed
entries are infinite and the law reduces to the plain clip to
``[accel_min, accel_max]`` (bit for bit), so presets without them behave as
before.  ``v`` is the speed in the driving direction: the single-track
model's CG speed, the longitudinal body speed ``v_x`` in the plants.

:func:`limit_acceleration_packed` serves the single-track model,
:func:`limit_drive_force_packed` (the same law on a drive force, ``m a``) the
plants; :func:`limit_drive_force` is the checked call for Python users.
"""

from __future__ import annotations

import math

from numba import njit

from forceinv.errors import CommandError
from forceinv.vehicle import parameter_vector as pv


@njit(cache=True)
def _limited(speed, demand, lower, upper, p):
    """``demand`` in [lower, upper], the upper bound scaled by v_switch / v above v_switch."""
    switch = p[pv.P_ACCEL_SWITCH_SPEED]
    if speed > switch:
        upper = upper * switch / speed
    if (speed <= p[pv.P_SPEED_MIN] and demand <= 0.0) or (
            speed >= p[pv.P_SPEED_MAX] and demand >= 0.0):
        return 0.0
    return min(max(demand, lower), upper)


@njit(cache=True)
def limit_acceleration_packed(speed, accel, p):
    """The achievable longitudinal acceleration [m/s^2] for the demand ``accel`` at ``speed``."""
    return _limited(speed, accel, p[pv.P_ACCEL_MIN], p[pv.P_ACCEL_MAX], p)


@njit(cache=True)
def limit_drive_force_packed(speed, force, p):
    """The achievable drive force [N] for the demand ``force`` at ``speed``: m times the
    acceleration limits (the same products ``m accel_min``, ``m accel_max`` as before)."""
    mass = p[pv.P_MASS]
    return _limited(speed, force, mass * p[pv.P_ACCEL_MIN], mass * p[pv.P_ACCEL_MAX], p)


def limit_drive_force(speed: float, force: float, params) -> float:
    """The drive force the car can deliver at ``speed`` for the demand ``force``.

    Parameters
    ----------
    speed : float
        [m/s] Speed in the driving direction (the longitudinal body speed).
    force : float
        [N] Demanded drive force (negative brakes).
    params : VehicleParams or numpy.ndarray
        The car, or its packed parameter vector.

    Returns
    -------
    float
        The force clipped to ``m [accel_min, accel_max]``, the upper bound
        lowered above ``accel_switch_speed`` and zero past a speed limit.

    Raises
    ------
    CommandError
        When ``speed`` or ``force`` is NaN.
    """
    speed, force = float(speed), float(force)
    if math.isnan(speed) or math.isnan(force):
        raise CommandError(f"drive limit of a NaN speed or force (speed={speed}, force={force})")
    return float(limit_drive_force_packed(speed, force, pv.as_vector(params)))


__all__ = ["limit_acceleration_packed", "limit_drive_force", "limit_drive_force_packed"]
