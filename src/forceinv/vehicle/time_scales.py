"""The fastest time scale of a model: how small an integration step must be.

Used to size the substeps of the controllers' internal integrators (MPC's RK4, MPPI's
semi-implicit Euler) from |lambda| h.
"""

from __future__ import annotations

import math

from forceinv.vehicle import enhanced, kinematic_body, planar
from forceinv.vehicle import parameter_vector as pv


def fastest_rate(module, p, speed: float) -> float:
    """The largest eigenvalue magnitude [1/s] of a model (module, packed ``p``) at ``speed``.

    The low-speed relaxation 1 / LOW_SPEED_RELAXATION; for tire models the lateral and
    yaw modes of the linear single track, (C_f + C_r) / (m v) and
    (a^2 C_f + b^2 C_r) / (I_z v); the steering lag 1 / tau and the roll mode
    sqrt(|K_phi - m g h| / I_x) + D_phi / I_x when those layers are on.
    """
    speed = max(speed, 0.1)
    rates = [1.0 / planar.LOW_SPEED_RELAXATION]
    if module is not kinematic_body:
        m, iz = p[pv.P_MASS], p[pv.P_YAW_INERTIA]
        cf, cr = p[pv.P_STIFFNESS_FRONT], p[pv.P_STIFFNESS_REAR]
        a, b = p[pv.P_CG_TO_FRONT], p[pv.P_CG_TO_REAR]
        rates += [(cf + cr) / (m * speed), (a * a * cf + b * b * cr) / (iz * speed)]
    if module is enhanced and p[pv.P_LAG] > 0.5:
        rates.append(1.0 / p[pv.P_STEER_LAG])
    if module is enhanced and p[pv.P_ROLL] > 0.5:
        stiffness = abs(p[pv.P_ROLL_STIFFNESS] - p[pv.P_MASS] * p[pv.P_GRAVITY] * p[pv.P_CG_HEIGHT])
        rates.append(math.sqrt(stiffness / p[pv.P_ROLL_INERTIA])
                     + p[pv.P_ROLL_DAMPING] / p[pv.P_ROLL_INERTIA])
    return max(rates)
