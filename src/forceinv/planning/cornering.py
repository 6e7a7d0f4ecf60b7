"""How tight the vehicle can turn at each speed: its steady-state cornering envelope.

The friction budget of :mod:`.speed_profile` treats the car as a point mass
with ``mu g`` of grip.  A real car has two more limits in a corner:

* **steering**: in steady cornering the front wheels must be steered by the
  kinematic angle plus the slip angles the tires need,
  ``delta = atan(L kappa) + alpha_f - alpha_r`` (an understeering car needs
  more the faster it goes), and ``|delta| <= steer_max``.  On a corner
  reshaped to the kinematic limit ``tan(steer_max) / L`` any speed above a
  crawl asks for more steer than the car has;
* **balance**: load transfer, the load sensitivity of the tires and the
  front/rear balance cap the steady lateral acceleration below ``mu g``.

The envelope is computed from the vehicle's own enhanced model
(:func:`forceinv.planning.steady_state_table.lateral_accel_table`): per speed
``v`` the steady curvature ``kappa = a_y / v^2`` reachable with at most
``steer_share * steer_max`` of steer on the rising branch of a_y(delta),
and, where the grip rather than the steering range limits a_y (a_y(delta)
peaks inside the range, or the steady states end there), at most ``margin``
of the largest steady lateral acceleration at that speed::

    kappa_reach(v) = min(kappa_ss(v, steer_share * steer_max),
                         margin * a_y,peak(v) / v^2)

:meth:`CorneringEnvelope.speed_limit` inverts it: the largest speed at which
a curvature can be held.  The front end caps the speed profile with it, so
the tracked reference asks only for corners the car can take with
``1 - steer_share`` of its steering left for feedback.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.params import VehicleParams
from forceinv.planning.steady_state_table import lateral_accel_table

DEFAULT_STEER_SHARE = 0.93
"""Share of ``steer_max`` the planned steady cornering may use (the rest is for feedback)."""

DEFAULT_CORNERING_MARGIN = 0.95
"""Share of the car's largest steady lateral acceleration a planned corner may use.

It applies to the model's own grip-limited peak (already below mu g), so it
is finer than the friction budget's margin on mu g."""

SPEED_STEP = 0.25
"""Speed grid spacing of the envelope [m/s] up to GEOMETRIC_FROM ..."""

GEOMETRIC_FROM = 10.0
GEOMETRIC_RATIO = 1.05
"""... and relative spacing above it."""

STEER_STEPS = 16
"""Steer grid points from 0 to ``steer_share * steer_max``."""

LOWEST_SPEED = 0.5
"""First speed of the grid [m/s]: below it every model here is kinematic."""


@dataclass(frozen=True, eq=False)
class CorneringEnvelope:
    """``max_curvature[i]``: tightest steady curvature [1/m] at ``speeds[i]`` (non-increasing).

    ``peak_lateral_accel[i]``: the largest steady a_y [m/s^2] at that speed
    (any steer up to ``steer_max``); ``steer_share`` and ``margin`` as used.
    """

    speeds: np.ndarray
    max_curvature: np.ndarray
    peak_lateral_accel: np.ndarray
    steer_share: float
    margin: float

    def speed_limit(self, curvature) -> np.ndarray:
        """Largest speed [m/s] at which ``|curvature|`` can be held (inf above the grid's reach).

        Interpolated on the envelope; a curvature tighter than the envelope
        at its lowest speed gets that speed (the car crawls through).
        """
        kappa = np.abs(np.asarray(curvature, dtype=float))
        reach = self.max_curvature
        limit = np.interp(kappa, reach[::-1], self.speeds[::-1])
        limit = np.where(kappa <= reach[-1], math.inf, limit)
        return np.where(kappa >= reach[0], self.speeds[0], limit)


_CACHE: dict = {}


def speed_grid(top_speed: float) -> np.ndarray:
    """Speeds of the envelope: ``SPEED_STEP`` apart up to ``GEOMETRIC_FROM``, then
    ``GEOMETRIC_RATIO`` apart, one point past ``top_speed`` (every cap in the same
    grid cell shares one cached envelope)."""
    linear = np.arange(LOWEST_SPEED, GEOMETRIC_FROM + 0.5 * SPEED_STEP, SPEED_STEP)
    if top_speed < linear[-1]:
        return linear[: int(np.searchsorted(linear, top_speed)) + 2]
    count = math.ceil(math.log(top_speed / GEOMETRIC_FROM) / math.log(GEOMETRIC_RATIO)) + 1
    return np.concatenate([linear, GEOMETRIC_FROM * GEOMETRIC_RATIO ** np.arange(1, count + 1)])


def cornering_envelope(params: VehicleParams, top_speed: float,
                       steer_share: float = DEFAULT_STEER_SHARE,
                       margin: float = DEFAULT_CORNERING_MARGIN) -> CorneringEnvelope:
    """The envelope of ``params`` (enhanced model, every layer on) up to ``top_speed``.

    Memoised on (params, grid, shares): a sweep computes it once per vehicle
    and speed cap.  ValueError for a non-positive or non-finite speed or a
    share outside (0, 1].
    """
    if not isinstance(params, VehicleParams):
        raise ValueError(f"params must be a VehicleParams, got {type(params).__name__}")
    top_speed = float(top_speed)
    if not (math.isfinite(top_speed) and top_speed > 0.0):
        raise ValueError(f"invalid top_speed={top_speed!r}: must be a finite speed > 0 m/s")
    for name, value in (("steer_share", steer_share), ("margin", margin)):
        if not (math.isfinite(value) and 0.0 < value <= 1.0):
            raise ValueError(f"invalid {name}={value!r}: must lie in (0, 1]")
    speeds = speed_grid(top_speed)
    key = (params, speeds.size, float(steer_share), float(margin))
    cached = _CACHE.get(key)
    if cached is not None:
        return cached
    available = steer_share * params.steer_max
    steers = np.linspace(0.0, params.steer_max, STEER_STEPS + 1)
    steers = np.unique(np.append(steers, available))
    table = lateral_accel_table("enhanced", params, speeds=speeds, steers=steers)
    peak = table.peak_lateral_accel
    # Grip-limited where a_y(delta) turns over inside the steering range (or the
    # steady states end there); otherwise the steering range itself is the limit.
    grip_limited = (table.peak_steer < params.steer_max - 1e-9) | ~table.reachable[:, -1]
    reach = np.empty(speeds.size)
    for i, speed in enumerate(speeds):
        usable = table.reachable[i] & (steers <= available + 1e-12)
        accel = np.where(usable, table.lateral_accel[i], -np.inf)
        best = max(float(np.max(accel)), 0.0) if np.any(usable) else 0.0
        if grip_limited[i]:
            best = min(best, margin * peak[i])
        reach[i] = best / (speed * speed)
    reach = np.minimum.accumulate(reach)  # a curvature held at speed v is held below it too
    for array in (speeds, reach, peak):
        array.setflags(write=False)
    envelope = CorneringEnvelope(speeds=speeds, max_curvature=reach, peak_lateral_accel=peak,
                                 steer_share=float(steer_share), margin=float(margin))
    if len(_CACHE) >= 16:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = envelope
    return envelope


__all__ = ["CorneringEnvelope", "DEFAULT_CORNERING_MARGIN", "DEFAULT_STEER_SHARE",
           "cornering_envelope"]
