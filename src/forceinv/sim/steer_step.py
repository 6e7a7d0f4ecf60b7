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

from forceinv.errors import OptionError
from forceinv.params import VehicleParams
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


def run_steer_step(params: VehicleParams, speed: float, steer: float, duration: float = 6.0,
                   dt: float = 0.004, step_time: float = 0.5,
                   config: ModelConfig | None = None) -> SteerStepResult:
    """Simulate the steer step on the enhanced model with RK4."""
    if not np.isfinite(speed) or speed <= params.kinematic_switch_speed:
        raise OptionError(f"invalid speed={speed!r}: must exceed the kinematic switch speed "
                          f"{params.kinematic_switch_speed} m/s")
    if not np.isfinite(steer) or abs(steer) > params.steer_max:
        raise OptionError(
            f"invalid steer={steer!r} rad: must lie within +-steer_max={params.steer_max:.4f} rad"
        )
    if not (np.isfinite(duration) and duration > step_time + 1.0):
        raise OptionError(f"invalid duration={duration!r}: must exceed step_time + 1 s")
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
