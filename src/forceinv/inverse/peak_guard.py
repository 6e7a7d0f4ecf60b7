"""Keep a compromise steer on the rising branch of the front axle's force curve.

A demand the internal model cannot meet has no exact inverse; the solve then
returns the least-squares compromise.  With a tire law that falls off past
its peak (Pacejka, shape > 1) that compromise can lie past the front axle's
peak slip angle: the extra steer buys yaw moment or longitudinal force in
the weighted objective while the lateral force drops.  On a car whose tires
are stiffer than the model believes (the MuJoCo contact tire) a corner taken
near the grip limit then reads as unachievable, the compromise jumps to many
times the needed steer, the front axle slides and the car starts to rock.
Envelope controllers bound the front slip to the peak for that reason (the
front axle's lateral force is largest there; beyond it more steer only
scrubs speed): :func:`limit_front_slip` pulls a steer past the peak back to
it, searching only along the model's own response (any tire law, the loads
and transfers of the state).
"""

from __future__ import annotations

import math

import numpy as np

from forceinv.vehicle.planar import R_DFYF_DSLIP, R_LOW_SPEED, R_SLIP_FRONT

BISECTION_STEPS = 24
"""Halvings of the steer interval: the peak is located to ~1e-8 of the search span."""


def _past_peak(model, state, drive_force, steer, p) -> tuple[bool, float]:
    response = model.response_packed(state, drive_force, steer, p)
    if response[R_LOW_SPEED] > 0.5:
        return False, 0.0
    slip = float(response[R_SLIP_FRONT])
    return float(response[R_DFYF_DSLIP]) < 0.0, slip


def limit_front_slip(model, p: np.ndarray, state: np.ndarray, drive_force: float,
                     steer: float) -> float:
    """``steer``, or the steer of the front axle's force peak when ``steer`` lies past it.

    Past the peak means the front axle's lateral force falls as its slip
    angle grows in magnitude (``dF_yf/dslip < 0``: the force is odd in the
    slip, its slope even).  The search runs between the
    steer of zero front slip (rising branch) and ``steer``; the front slip
    moves one-for-one with the steer, so the result is the steer at which the
    axle's force is largest on the way from straight rolling to ``steer``.
    Models without tire slip (kinematic) and the low-speed branch pass
    ``steer`` through unchanged.
    """
    if not hasattr(model, "response_packed"):
        return steer
    past, slip = _past_peak(model, state, drive_force, steer, p)
    if not past or not math.isfinite(slip):
        return steer
    rising, falling = steer - slip, steer
    for _ in range(BISECTION_STEPS):
        middle = 0.5 * (rising + falling)
        if _past_peak(model, state, drive_force, middle, p)[0]:
            falling = middle
        else:
            rising = middle
    return rising
