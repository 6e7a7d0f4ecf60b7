"""Steady-state cornering of a vehicle model.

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

The lateral-acceleration lookup table built from these solves is
:mod:`forceinv.planning.steady_state_table` (its names still import from here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError
from forceinv.internal_model import InternalModel, resolve_internal_model
from forceinv.params import GRAVITY, VehicleParams
from forceinv.vehicle import enhanced, kinematic_body
from forceinv.vehicle.parameter_vector import ModelConfig

# The table's names are served by the module __getattr__ at the end.
__all__ = ["LateralAccelTable", "SteadyState", "cached_lateral_accel_table",  # noqa: F822
           "lateral_accel_table", "linear_guess", "steady_state", "table_grid"]  # noqa: F822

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


_TABLE_NAMES = ("TABLE_FINE_SPEED_LIMIT", "TABLE_SPEED_STEP", "TABLE_STEERS", "LateralAccelTable",
                "cached_lateral_accel_table", "lateral_accel_table", "table_grid")


def __getattr__(name: str):
    """The lookup table's names, from :mod:`forceinv.planning.steady_state_table`.

    Resolved on first use: that module imports this one, so importing it here at
    load time would be circular.
    """
    if name in _TABLE_NAMES:
        from forceinv.planning import steady_state_table

        return getattr(steady_state_table, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
