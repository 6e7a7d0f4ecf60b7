"""Steer-step manoeuvre on a vehicle model, compared with linear theory.

The car drives straight at ``speed``; at ``step_time`` the steer command
jumps to ``steer``.  A PI loop on the drive force holds the speed.  The
steady state is compared with the linear single-track (bicycle) theory:
yaw rate r = v delta / (L + K v^2) with the understeer gradient
K = m/L (b/C_f - a/C_r), and lateral acceleration a_y = v r.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError, SimulationError
from forceinv.params import MAX_SPEED, VehicleParams
from forceinv.vehicle import enhanced, integrators
from forceinv.vehicle.parameter_vector import ModelConfig


@dataclass(frozen=True)
class SteerStepResult:
    time: np.ndarray
    states: np.ndarray
    commands: np.ndarray
    speed: float
    steer: float
    yaw_rate: float
    lateral_accel: float
    roll: float
    yaw_rate_linear: float
    lateral_accel_linear: float
    yaw_rate_kinematic: float
    rise_time: float

    def summary_rows(self) -> list[tuple[str, float, float, str]]:
        return [
            (
                "yaw rate [rad/s]",
                self.yaw_rate,
                self.yaw_rate_linear,
                f"kinematic {self.yaw_rate_kinematic:.4f}",
            ),
            ("lateral accel [m/s^2]", self.lateral_accel, self.lateral_accel_linear, ""),
        ]


MAX_DURATION = 600.0
"""The longest steer step [s] :func:`run_steer_step` simulates."""

MAX_STEPS = 1_000_000
"""The most RK4 steps (duration / dt) of one steer step."""


def run_steer_step(params: VehicleParams, speed: float, steer: float, duration: float = 6.0,
                   dt: float = 0.004, step_time: float = 0.5,
                   config: ModelConfig | None = None) -> SteerStepResult:
    """Simulate the steer step on the enhanced model with RK4.

    Parameters
    ----------
    params : VehicleParams
        The car.
    speed : float
        The speed held by the PI loop [m/s], above the kinematic switch speed
        and at most :data:`forceinv.params.MAX_SPEED`.
    steer : float
        The steer step [rad], within +-steer_max.
    duration : float, default 6.0
        Simulated time [s], longer than ``step_time`` + 1 s and at most
        :data:`MAX_DURATION`.
    dt : float, default 0.004
        RK4 step [s]; ``duration / dt`` at most :data:`MAX_STEPS`.
    step_time : float, default 0.5
        When the steer jumps [s].
    config : ModelConfig, optional
        The enhanced model's layers (default all on, Pacejka).

    Returns
    -------
    SteerStepResult
        The time series and the steady state next to linear theory.

    Raises
    ------
    OptionError
        A speed, steer, duration, step time or step out of its range.
    SimulationError
        The simulated state stopped being finite (it blew up); the message
        gives the time.
    """
    if not (np.isfinite(speed) and params.kinematic_switch_speed < speed <= MAX_SPEED):
        raise OptionError(f"invalid speed={speed!r}: must exceed the kinematic switch speed "
                          f"{params.kinematic_switch_speed} m/s and be at most {MAX_SPEED:g} m/s")
    if not np.isfinite(steer) or abs(steer) > params.steer_max:
        raise OptionError(
            f"invalid steer={steer!r} rad: must lie within +-steer_max={params.steer_max:.4f} rad"
        )
    if not (np.isfinite(step_time) and step_time >= 0.0):
        raise OptionError(f"invalid step_time={step_time!r}: must be a finite time >= 0 s")
    if not (np.isfinite(duration) and step_time + 1.0 < duration <= MAX_DURATION):
        raise OptionError(f"invalid duration={duration!r}: must exceed step_time + 1 s and be "
                          f"at most {MAX_DURATION:g} s")
    if not (np.isfinite(dt) and dt > 0.0 and duration / dt <= MAX_STEPS):
        raise OptionError(f"invalid dt={dt!r}: must be a positive step with duration / dt at "
                          f"most {MAX_STEPS} steps")
    p = enhanced.pack(params, config)
    n = int(round(duration / dt))
    state = np.zeros(len(enhanced.STATE))
    state[enhanced.V_X] = speed
    states = np.empty((n + 1, state.size))
    commands = np.empty((n, 2))
    states[0] = state
    integral = 0.0
    gain = 2.0 * params.mass  # proportional speed gain [N/(m/s)]
    for i in range(n):
        t = i * dt
        error = speed - state[enhanced.V_X]
        integral += error * dt
        force = gain * error + 1.0 * gain * integral
        command = np.array([force, steer if t >= step_time else 0.0])
        commands[i] = command
        state = integrators.rk4_step(enhanced.derivatives_packed, state, command, p, dt)
        if not np.all(np.isfinite(state)):
            raise SimulationError(f"the steer-step simulation blew up: non-finite state at "
                                  f"t={t + dt:.3f} s (RK4 step {dt:g} s too long for the "
                                  "model's fastest mode, or implausible parameters)")
        states[i + 1] = state
    time = np.arange(n + 1) * dt
    tail = time >= duration - 1.0
    yaw_rate = float(np.mean(states[tail, enhanced.YAW_RATE]))
    v_x = float(np.mean(states[tail, enhanced.V_X]))
    yaw_rate_linear = speed * steer / (params.wheelbase + params.understeer_gradient * speed ** 2)
    after = time >= step_time
    reached = np.nonzero(after & (np.abs(states[:, enhanced.YAW_RATE]) >= 0.9 * abs(yaw_rate)))[0]
    rise_time = float(time[reached[0]] - step_time) if reached.size else float("nan")
    return SteerStepResult(time=time, states=states, commands=commands, speed=speed, steer=steer,
                           yaw_rate=yaw_rate, lateral_accel=v_x * yaw_rate,
                           roll=float(np.mean(states[tail, enhanced.ROLL])),
                           yaw_rate_linear=yaw_rate_linear,
                           lateral_accel_linear=speed * yaw_rate_linear,
                           yaw_rate_kinematic=speed * np.tan(steer) / params.wheelbase,
                           rise_time=rise_time)
