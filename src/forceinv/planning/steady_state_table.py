"""The lateral-acceleration lookup table: steady-state a_y over a (speed x steer) grid.

:func:`lateral_accel_table` solves :func:`forceinv.planning.steady_state.steady_state`
over the grid, :class:`LateralAccelTable` holds and inverts it, :func:`table_grid` is a
controller's grid and :func:`cached_lateral_accel_table` the memoised build.

**Beyond the grip limit** a tire model may have no steady state (a rear axle
at its peak: the car spins).  :func:`lateral_accel_table` then stores NaN in
every output array for that entry and for every larger |steer| on the same
side at that speed (the branch has ended), and marks it in ``reachable``
(False).  ``saturated`` is True where there is no steady state *or* where
the steer is past the peak of |a_y| at that speed (more steer gives no more
lateral acceleration: the understeering front axle is at its peak).  The
inverse :meth:`LateralAccelTable.steer_for` uses only the rising branch up to
the peak and clips demands above it to the peak steer.

Tables are memoised per process (:func:`cached_lateral_accel_table`, keyed on
model, parameters, configuration and grids), so only the first controller
reset with a given internal model and grid solves the grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from forceinv.errors import OptionError
from forceinv.internal_model import InternalModel, resolve_internal_model
from forceinv.params import VehicleParams
from forceinv.planning.steady_state import steady_state
from forceinv.vehicle.parameter_vector import ModelConfig

__all__ = ["LateralAccelTable", "cached_lateral_accel_table", "lateral_accel_table", "table_grid"]


@dataclass(frozen=True, eq=False)
class LateralAccelTable:
    """Steady-state lateral acceleration a_y(v_x, delta) of one internal model.

    Arrays are (len(speeds), len(steers)).  ``lateral_accel``,
    ``yaw_rate``, ``lateral_velocity``, ``drive_force`` are NaN where
    ``reachable`` is False (no steady state; see the module docstring).
    ``saturated``: no steady state, or past the peak |a_y| at that speed.
    """

    model: str
    speeds: np.ndarray
    steers: np.ndarray
    lateral_accel: np.ndarray
    yaw_rate: np.ndarray
    lateral_velocity: np.ndarray
    drive_force: np.ndarray
    reachable: np.ndarray
    saturated: np.ndarray

    @property
    def peak_lateral_accel(self) -> np.ndarray:
        """Largest reachable a_y at each speed over steer >= 0 (the left-turn limit) [m/s^2]."""
        return np.array([row[1][-1] for row in self._branches])

    @property
    def peak_steer(self) -> np.ndarray:
        """Steer of the largest reachable a_y at each speed (steer >= 0) [rad]."""
        return np.array([row[0][-1] for row in self._branches])

    @cached_property
    def _branches(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per speed: (steers, a_y) of the rising branch 0 <= delta <= delta_peak (a_y
        non-decreasing)."""
        positive = self.steers >= 0.0
        if not np.any(positive):
            raise ValueError(
                "the table has no steer >= 0; steer_for needs the left-turn half (odd symmetry)"
            )
        steers = self.steers[positive]
        branches = []
        for i in range(len(self.speeds)):
            accel = self.lateral_accel[i, positive]
            ok = self.reachable[i, positive]
            # Contiguous reachable run from the smallest steer.
            end = len(steers) if np.all(ok) else int(np.argmin(ok))
            s_row, a_row = steers[:end], accel[:end]
            if len(s_row) == 0 or s_row[0] > 0.0:
                s_row, a_row = np.concatenate([[0.0], s_row]), np.concatenate([[0.0], a_row])
            peak = int(np.argmax(a_row))
            s_row, a_row = (
                s_row[: peak + 1],
                np.maximum.accumulate(np.maximum(a_row[: peak + 1], 0.0)),
            )
            branches.append((s_row, a_row))
        return branches

    def _row_steer(self, i: int, lateral_accel: float) -> tuple[float, bool]:
        steers, accel = self._branches[i]
        magnitude = abs(lateral_accel)
        if len(steers) < 2 or magnitude >= accel[-1]:
            return math.copysign(float(steers[-1]), lateral_accel), magnitude > accel[-1] * (
                1.0 + 1e-9
            )
        return math.copysign(float(np.interp(magnitude, accel, steers)), lateral_accel), False

    def steer_for(self, speed: float, lateral_accel: float) -> tuple[float, bool]:
        """Steer giving steady ``lateral_accel`` at ``speed``: (steer, clipped_at_peak).

        Bilinear: each bracketing speed row is inverted on its rising branch
        (demands above the row's peak give the peak steer, ``clipped`` True),
        then the two steers are blended linearly in speed; the speed is
        clamped to the table's range.  Negative demands use odd symmetry
        a_y(-delta) = -a_y(delta) (every internal model here is left-right
        symmetric).
        """
        speeds = self.speeds
        v = min(max(float(speed), float(speeds[0])), float(speeds[-1]))
        if len(speeds) == 1:
            return self._row_steer(0, lateral_accel)
        j = int(np.clip(np.searchsorted(speeds, v) - 1, 0, len(speeds) - 2))
        w = (v - speeds[j]) / (speeds[j + 1] - speeds[j])
        low, clipped_low = self._row_steer(j, lateral_accel)
        high, clipped_high = self._row_steer(j + 1, lateral_accel)
        return (1.0 - w) * low + w * high, (clipped_low if w < 0.5 else clipped_high)

    def side_slip_at(self, speed: float, steer: float) -> float:
        """Steady body slip angle atan(v_y / v_x) at (speed, steer), bilinear, odd in steer [rad].

        Uses the steer >= 0 half (odd symmetry); past a row's reachable range
        the last reachable value is held.  Speed is clamped to the table's range.
        """
        speeds = self.speeds
        v = min(max(float(speed), float(speeds[0])), float(speeds[-1]))
        slips = self._slip_rows
        magnitude = abs(float(steer))
        if len(speeds) == 1:
            values = [np.interp(magnitude, *slips[0])]
            w = 0.0
        else:
            j = int(np.clip(np.searchsorted(speeds, v) - 1, 0, len(speeds) - 2))
            w = (v - speeds[j]) / (speeds[j + 1] - speeds[j])
            values = [np.interp(magnitude, *slips[j]), np.interp(magnitude, *slips[j + 1])]
        value = values[0] if len(values) == 1 else (1.0 - w) * values[0] + w * values[1]
        return float(value) if steer >= 0.0 else -float(value)

    @cached_property
    def _slip_rows(self) -> list[tuple[np.ndarray, np.ndarray]]:
        positive = self.steers >= 0.0
        steers = self.steers[positive]
        rows = []
        for i, speed in enumerate(self.speeds):
            ok = self.reachable[i, positive]
            end = len(steers) if np.all(ok) else int(np.argmin(ok))
            s_row = steers[:end]
            b_row = np.arctan2(self.lateral_velocity[i, positive][:end], speed)
            if len(s_row) == 0 or s_row[0] > 0.0:
                s_row, b_row = np.concatenate([[0.0], s_row]), np.concatenate([[0.0], b_row])
            rows.append((s_row, b_row))
        return rows

    def peak_at(self, speed: float) -> float:
        """The peak reachable a_y interpolated at ``speed`` (clamped to the table's range)."""
        return float(np.interp(speed, self.speeds, self.peak_lateral_accel))


def lateral_accel_table(model, params=None, speeds=None, steers=None,
                        config: ModelConfig | None = None) -> LateralAccelTable:
    """Steady-state a_y over a (speed x steer) grid; see :class:`LateralAccelTable`.

    At each speed the solve marches outwards from the steer nearest zero in
    each direction, each solution warm-starting the next; the first steer
    without a steady state ends that direction.

    Parameters
    ----------
    model : str or InternalModel
        As for :func:`steady_state`.
    params : VehicleParams, str or pathlib.Path, optional
        As for :func:`steady_state`.
    speeds : array_like
        Body speeds [m/s], > 0 and strictly increasing.
    steers : array_like
        Road-wheel steers [rad], strictly increasing, |steer| < pi/2.
    config : ModelConfig, optional
        The enhanced model's layers and tire law.

    Returns
    -------
    LateralAccelTable

    Raises
    ------
    OptionError
        An empty, non-finite or non-increasing grid, a speed <= 0 or a steer
        with |steer| >= pi/2.
    """
    model = resolve_internal_model(model, params, config)
    speeds = np.asarray(speeds, dtype=float).ravel()
    steers = np.asarray(steers, dtype=float).ravel()
    for name, grid in (("speeds", speeds), ("steers", steers)):
        if grid.size == 0 or not np.all(np.isfinite(grid)):
            raise OptionError(f"{name} must be a non-empty finite 1-D grid")
        if grid.size > 1 and np.any(np.diff(grid) <= 0.0):
            raise OptionError(f"{name} must be strictly increasing")
    if speeds[0] <= 0.0:
        raise OptionError(f"speeds must be > 0, got {speeds[0]!r}")
    if np.max(np.abs(steers)) >= math.pi / 2:
        raise OptionError("steers must satisfy |steer| < pi/2")
    shape = (speeds.size, steers.size)
    accel, yaw_rate, lateral_velocity, drive_force = (np.full(shape, np.nan) for _ in range(4))
    reachable = np.zeros(shape, dtype=bool)
    start = int(np.argmin(np.abs(steers)))
    previous_speed_start = None
    for i, speed in enumerate(speeds):
        first = steady_state(model, speed=speed, steer=steers[start], guess=previous_speed_start)
        previous_speed_start = first if first.converged else None
        for direction in (range(start, steers.size), range(start - 1, -1, -1)):
            guess = first if first.converged else None
            for j in direction:
                result = (
                    first
                    if j == start
                    else steady_state(model, speed=speed, steer=steers[j], guess=guess)
                )
                if not result.converged:
                    break
                accel[i, j] = result.lateral_accel
                yaw_rate[i, j] = result.yaw_rate
                lateral_velocity[i, j] = result.lateral_velocity
                drive_force[i, j] = result.drive_force
                reachable[i, j] = True
                guess = result
    saturated = ~reachable
    for i in range(speeds.size):
        row = np.where(reachable[i], accel[i], np.nan)
        for side in (steers >= 0.0, steers <= 0.0):
            values = np.abs(row[side])
            if np.all(np.isnan(values)):
                continue
            peak_steer = np.abs(steers[side])[int(np.nanargmax(values))]
            saturated[i, side] |= np.abs(steers[side]) > peak_steer
    for array in (accel, yaw_rate, lateral_velocity, drive_force, reachable, saturated):
        array.setflags(write=False)
    return LateralAccelTable(model=model.name, speeds=speeds, steers=steers, lateral_accel=accel,
                             yaw_rate=yaw_rate, lateral_velocity=lateral_velocity,
                             drive_force=drive_force, reachable=reachable, saturated=saturated)


_TABLE_CACHE: dict = {}


TABLE_SPEED_STEP = 0.5
"""Speed spacing [m/s] of a controller's lookup table up to TABLE_FINE_SPEED_LIMIT (twice that
above it)."""
TABLE_FINE_SPEED_LIMIT = 10.0
TABLE_STEERS = 41
"""Steer samples in [0, steer_max] of a controller's lookup table."""


def table_grid(internal: VehicleParams, vehicle: VehicleParams, top_speed: float,
               speed_max: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(speeds, steers) of a controller's steady-state lookup table.

    Speeds from max(1 m/s, 2 v_switch) of the ``internal`` parameters to
    ``speed_max`` (None: 1.5 x ``top_speed``, the path's top reference speed,
    rounded up to 5 m/s, at least 10 m/s), 0.5 m/s apart up to 10 m/s and
    1 m/s above (the table changes slowly with speed there); ``TABLE_STEERS``
    steers over [0, the smaller steer_max of ``internal`` and ``vehicle``].
    """
    low = max(1.0, 2.0 * internal.kinematic_switch_speed)
    if speed_max is None:
        high = max(10.0, 5.0 * math.ceil(1.5 * max(top_speed, 0.0) / 5.0))
    else:
        high = speed_max
    high = max(high, low + TABLE_SPEED_STEP)
    fine = np.arange(low, min(high, TABLE_FINE_SPEED_LIMIT) + 1e-9, TABLE_SPEED_STEP)
    coarse = np.arange(fine[-1] + 2.0 * TABLE_SPEED_STEP, high + 2.0 * TABLE_SPEED_STEP - 1e-9,
                       2.0 * TABLE_SPEED_STEP)
    speeds = np.concatenate([fine, coarse])
    steers = np.linspace(0.0, min(internal.steer_max, vehicle.steer_max), TABLE_STEERS)
    return speeds, steers


def cached_lateral_accel_table(model: InternalModel, speeds, steers) -> LateralAccelTable:
    """:func:`lateral_accel_table` of a resolved model, memoised per process.

    The key is (model name, parameters, configuration, grids), so controllers
    reset again with the same internal model reuse the table.

    Parameters
    ----------
    model : InternalModel
        The resolved internal model.
    speeds, steers : array_like
        The grids, as for :func:`lateral_accel_table`.

    Returns
    -------
    LateralAccelTable
        Shared between callers: its arrays are read-only.
    """
    speeds = np.asarray(speeds, dtype=float).ravel()
    steers = np.asarray(steers, dtype=float).ravel()
    key = (model.key, speeds.tobytes(), steers.tobytes())
    table = _TABLE_CACHE.get(key)
    if table is None:
        table = lateral_accel_table(model, speeds=speeds, steers=steers)
        if len(_TABLE_CACHE) >= 32:
            _TABLE_CACHE.pop(next(iter(_TABLE_CACHE)))
        _TABLE_CACHE[key] = table
    return table
