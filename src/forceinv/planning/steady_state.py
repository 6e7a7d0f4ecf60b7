"""Steady-state cornering of a vehicle model, and the lateral-acceleration lookup table.

This is vehicle analysis, not control: the planner's cornering envelope
(:mod:`forceinv.planning.cornering`) and the model-based published
controllers (MAP's lookup table) both use it.  The model is an internal
model (:mod:`forceinv.internal_model`): a name with its parameters, or a
resolved :class:`~forceinv.internal_model.InternalModel`.

**Steady-state cornering** (:func:`steady_state`): at a fixed body speed v_x
and road-wheel steer delta, find the lateral velocity v_y, the yaw rate r and
the drive force F_in with dv_x/dt = dv_y/dt = dr/dt = 0 (the planar model of
eq. 11-32; for the enhanced model with the roll layer also the roll angle
with d(roll rate)/dt = 0; the lagged steer state sits at the command).  Then
the body lateral acceleration is a_y = v_x r (the ``R_LATERAL_ACCEL`` of the
planar kernel: sum of lateral forces / m, which equals v_x r when
dv_y/dt = 0).  The solve is a damped Newton iteration with a
forward-difference Jacobian on the model's compiled ``derivatives_packed``
(scaled unknowns, backtracking line search, bounded steps), warm-started by
the linear-tire solution or by a neighbouring solution (the table marches
outwards from delta = 0 at each speed).

The kinematic models have a closed form: r = v_x tan(delta) / L (dr/dt = 0),
v_y = b r (the kinematic body slip), F_in from dv_x/dt = 0, and a_y is the
model's lateral acceleration.  For ``kinematic_friction`` that is the
friction-capped mu g tanh(v_x^2 tan(delta) / (L mu g)); the model is then not
in an exact steady state (its yaw rate stays kinematic while a_y is capped,
so dv_y/dt < 0: the car slides outwards), and the reported yaw rate is that of
circular motion at the capped acceleration, a_y / v_x.  ``residual`` says so.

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
from forceinv.params import GRAVITY, VehicleParams
from forceinv.vehicle import enhanced, kinematic_body
from forceinv.vehicle.parameter_vector import ModelConfig

__all__ = ["LateralAccelTable", "SteadyState", "cached_lateral_accel_table", "lateral_accel_table",
           "linear_guess", "steady_state", "table_grid"]

# Body-velocity slots shared by all three model state layouts.
_VX, _VY, _R = 3, 4, 5

NEWTON_TOLERANCE = 1e-9
"""Max-norm of the scaled residual [m/s^2] at which the Newton solve stops."""
NEWTON_MAX_ITER = 60
"""Newton iterations before a steady-state solve gives up."""
MAX_STEADY_SLIP = 1.0
"""A 'steady state' with |beta| above this [rad] is rejected as a spurious (spinning) root."""

# ---------------------------------------------------------------------------
# One steady state
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class SteadyState:
    """Steady cornering at body speed ``speed`` and road-wheel steer ``steer``.

    ``lateral_accel`` = v_x r [m/s^2] (body frame); ``residual`` is the max-norm
    of the scaled state derivatives left (m/s^2; for ``kinematic_friction`` the
    outward slide rate dv_y/dt beyond its grip); ``converged`` is False when no
    steady state was found (beyond the grip limit), and then the other fields
    hold the last iterate.
    """

    speed: float
    steer: float
    lateral_velocity: float
    yaw_rate: float
    drive_force: float
    roll: float
    lateral_accel: float
    converged: bool
    residual: float
    iterations: int

    @property
    def side_slip(self) -> float:
        """Body slip angle beta = atan2(v_y, v_x) [rad]."""
        return math.atan2(self.lateral_velocity, self.speed)

    @property
    def unknowns(self) -> np.ndarray:
        return np.array([self.lateral_velocity, self.yaw_rate, self.drive_force, self.roll])


def linear_guess(params: VehicleParams, speed: float, steer: float) -> np.ndarray:
    """Linear-tire steady state [v_y, r, F_in, roll]: r = v delta / (L + K v^2) and friends."""
    L = params.wheelbase
    denominator = L + params.understeer_gradient * speed * speed
    denominator = max(denominator, 0.2 * L)  # beyond the critical speed of an oversteering car
    yaw_rate = speed * math.tan(steer) / denominator
    lateral = speed * yaw_rate
    rear_slip = (
        params.mass * params.cg_to_front / L * lateral / params.tire.cornering_stiffness_rear
    )
    lateral_velocity = params.cg_to_rear * yaw_rate - speed * math.tan(rear_slip)
    drag = params.drag_factor * speed * speed
    tire_drag = params.mass * params.cg_to_rear / L * lateral * math.sin(steer)
    roll_stiffness = params.roll_stiffness - params.mass * GRAVITY * params.cg_height
    roll = params.mass * params.cg_height * lateral / roll_stiffness if roll_stiffness > 0 else 0.0
    return np.array([lateral_velocity, yaw_rate, drag + tire_drag, roll])


class _Problem:
    """Residual of the steady-state equations of one internal model at (speed, steer)."""

    def __init__(self, model: InternalModel, speed: float, steer: float):
        self.model = model
        self.speed = float(speed)
        self.steer = float(steer)
        p = model.params
        self.n = 4 if model.has_roll else 3
        self.state = np.zeros(len(model.module.STATE))
        self.state[_VX] = self.speed
        if model.module is enhanced:
            self.state[enhanced.STEER] = self.steer
        self.command = np.array([0.0, self.steer])
        v = max(abs(self.speed), 1.0)
        # Unknown scales (v_y, r, F_in, roll) and residual scales (-> m/s^2).
        self.z_scale = np.array([0.1 * v, 0.1 * v / p.wheelbase, 0.1 * p.mass * GRAVITY, 0.02])[
            : self.n
        ]
        self.r_scale = np.array([1.0, 1.0, p.yaw_inertia / (p.mass * p.wheelbase),
                                 p.roll_inertia / (p.mass * max(p.cg_height, 1e-3))])[: self.n]

    def residual(self, z: np.ndarray) -> np.ndarray:
        state, command = self.state, self.command
        state[_VY], state[_R] = z[0], z[1]
        command[0] = z[2]
        if self.n == 4:
            state[enhanced.ROLL] = z[3]
        d = self.model.module.derivatives_packed(state, command, self.model.packed)
        out = np.empty(self.n)
        out[0], out[1], out[2] = d[_VX], d[_VY], d[_R]
        if self.n == 4:
            out[3] = d[enhanced.ROLL_RATE]
        return out * self.r_scale

    def lateral_accel(self, z: np.ndarray) -> float:
        return self.speed * float(z[1])


def _newton(problem: _Problem, z0: np.ndarray, tol: float, max_iter: int):
    """Damped Newton on the scaled residual; returns (z, converged, residual norm, iterations)."""
    n = problem.n
    z = np.array(z0[:n], dtype=float)
    f = problem.residual(z)
    norm = float(np.max(np.abs(f))) if np.all(np.isfinite(f)) else math.inf
    h = 1e-7 * problem.z_scale
    jac = np.empty((n, n))
    for iteration in range(max_iter):
        if norm < tol:
            return z, True, norm, iteration
        for j in range(n):
            zj = z.copy()
            zj[j] += h[j]
            jac[:, j] = (problem.residual(zj) - f) / h[j]
        try:
            step = np.linalg.solve(jac, -f)
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(jac, -f, rcond=None)[0]
        if not np.all(np.isfinite(step)):
            break
        # Bounded steps: at most 5 scale units per unknown.
        biggest = float(np.max(np.abs(step) / problem.z_scale))
        if biggest > 5.0:
            step *= 5.0 / biggest
        t = 1.0
        merit = float(f @ f)
        while t > 1e-6:
            trial = z + t * step
            f_trial = problem.residual(trial)
            if (
                np.all(np.isfinite(f_trial))
                and float(f_trial @ f_trial) <= (1.0 - 1e-4 * t) * merit
            ):
                break
            t *= 0.5
        else:
            return z, False, norm, iteration + 1
        z, f = trial, f_trial
        norm = float(np.max(np.abs(f)))
    return z, norm < tol, norm, max_iter


def _pad(z: np.ndarray) -> np.ndarray:
    out = np.zeros(4)
    out[: len(z)] = z
    return out


def _kinematic_steady_state(model: InternalModel, speed: float, steer: float) -> SteadyState:
    p = model.packed
    wheelbase = model.params.wheelbase
    yaw_rate_kin = speed * math.tan(steer) / wheelbase
    state = np.zeros(6)
    state[_VX] = speed
    state[_R] = yaw_rate_kin
    response = kinematic_body.response_packed(state, 0.0, steer, p)
    lateral = float(response[kinematic_body.planar.R_LATERAL_ACCEL])
    yaw_rate = lateral / speed if abs(speed) > 1e-9 else yaw_rate_kin
    lateral_velocity = model.params.cg_to_rear * yaw_rate
    # dv_x = (F - resist)/m + r v_y = 0 (inside the grip the force is not clipped).
    resist = float(kinematic_body.planar.resistance_force(speed, p))
    drive_force = resist - model.params.mass * yaw_rate * lateral_velocity
    return SteadyState(speed=float(speed), steer=float(steer), lateral_velocity=lateral_velocity,
                       yaw_rate=yaw_rate, drive_force=drive_force, roll=0.0, lateral_accel=lateral,
                       converged=True, residual=abs(lateral - speed * yaw_rate_kin), iterations=0)


def steady_state(model, params=None, speed: float = 10.0, steer: float = 0.0, *,
                 config: ModelConfig | None = None, guess=None, tol: float = NEWTON_TOLERANCE,
                 max_iter: int = NEWTON_MAX_ITER) -> SteadyState:
    """Steady cornering (v_y, r, F_in[, roll]) of a model at body speed ``speed``, steer ``steer``.

    Parameters
    ----------
    model : str or InternalModel
        An internal-model name (with ``params`` and, for the enhanced models,
        ``config``) or a resolved :class:`~forceinv.internal_model.InternalModel`.
    params : VehicleParams, str or pathlib.Path, optional
        The model's parameters (a parameter set, a preset name or a TOML file).
    speed : float
        Body speed v_x [m/s], finite and > 0 (above the kinematic switch speed
        the tire model acts; below it the planar model's kinematic branch
        gives r = v tan(delta) / L).
    steer : float
        Road-wheel steer [rad], |steer| < pi/2.
    config : ModelConfig, optional
        The enhanced model's layers and tire law.
    guess : SteadyState or array_like, optional
        A warm start ([v_y, r, F_in, roll]); default the linear-tire solution.
    tol : float
        Max-norm of the scaled residual [m/s^2] at which Newton stops.
    max_iter : int
        Newton iterations before giving up.

    Returns
    -------
    SteadyState
        ``converged`` is False where no steady state was found.

    Raises
    ------
    OptionError
        A non-positive or non-finite speed, or a steer outside (-pi/2, pi/2);
        the resolver's errors for a bad model.
    """
    model = resolve_internal_model(model, params, config)
    speed, steer = float(speed), float(steer)
    if not (math.isfinite(speed) and speed > 0.0):
        raise OptionError(f"invalid speed={speed!r}: steady cornering needs a finite speed > 0")
    if not (math.isfinite(steer) and abs(steer) < math.pi / 2):
        raise OptionError(f"invalid steer={steer!r}: must be finite with |steer| < pi/2")
    if model.is_kinematic:
        return _kinematic_steady_state(model, speed, steer)
    if guess is None:
        z0 = linear_guess(model.params, speed, steer)
    elif isinstance(guess, SteadyState):
        z0 = guess.unknowns
    else:
        z0 = _pad(np.asarray(guess, dtype=float).ravel()[:4])
    if not np.all(np.isfinite(z0)):
        z0 = linear_guess(model.params, speed, steer)
    problem = _Problem(model, speed, steer)
    z, converged, norm, iterations = _newton(problem, z0, tol, max_iter)
    if converged and abs(math.atan2(z[0], speed)) > MAX_STEADY_SLIP:
        converged = False
    if not converged and guess is not None:
        # A poor warm start: one more try from the linear solution.
        z_lin, ok, norm_lin, it_lin = _newton(
            problem, linear_guess(model.params, speed, steer), tol, max_iter
        )
        if ok and abs(math.atan2(z_lin[0], speed)) <= MAX_STEADY_SLIP:
            z, converged, norm, iterations = z_lin, ok, norm_lin, iterations + it_lin
    z = _pad(z)
    return SteadyState(speed=speed, steer=steer, lateral_velocity=float(z[0]), yaw_rate=float(z[1]),
                       drive_force=float(z[2]), roll=float(z[3]), lateral_accel=speed * float(z[1]),
                       converged=bool(converged), residual=norm, iterations=iterations)


# ---------------------------------------------------------------------------
# The lookup table
# ---------------------------------------------------------------------------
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
