"""Open-loop identification manoeuvres that run on any plant.

A plant is anything with ``reset(Observation) -> Observation`` and
``step(Command) -> Observation`` (:class:`~forceinv.plants.ModelPlant`,
:class:`~forceinv.plants.mujoco.MujocoPlant`).  Each manoeuvre starts the car
straight at its speed, applies a steer programme open loop while a simple
speed PI on the drive force holds the speed (except the coast-down, which
applies no drive at all), and returns a :class:`ManoeuvreLog`: the observed
states and the commands actually applied (clipped to the vehicle limits, as
the plants clip them), one row per control step.

Kinds (:class:`ManoeuvreSpec`):

* ``circle`` -- steady-state circle: the steer ramps to ``steer`` over
  ``RAMP_TIME`` and is held; the log's ``summary`` has the steady yaw rate,
  lateral acceleration v_x r, v_y, speed and drive force (means over the last
  ``STEADY_WINDOW`` seconds).
* ``steer_step`` -- steer step at ``LEAD_TIME`` (steering lag, yaw dynamics).
* ``coast_down`` -- no drive, no steer (aero drag, rolling resistance).
* ``sine_steer`` -- sinusoidal steer of amplitude ``steer`` at ``frequency``.
* ``ramp_steer`` -- steer ramps linearly from 0 to ``steer`` over the run at a
  held speed (the constant-speed test of ISO 4138): it takes the car to its
  lateral friction limit, which is what identifies mu.

States are logged in the enhanced model's convention.  The one place a
plant's observation differs from it is the lateral velocity: the MuJoCo
plant reports the velocity of the CG, which swings sideways about the
ground-level roll axis (v_y,CG = v_y - h dphi/dt, h the CG height: up to
0.3 m/s in a thesis-sedan steer step), while the enhanced model's v_y is the
ground-plane velocity that sets the slip angles.  :func:`run_manoeuvre`
therefore logs v_y = v_y,observed + h_roll dphi/dt with h_roll the height of
the CG above the plant's roll axis (:func:`roll_axis_height`: cg_height for
MuJoCo, 0 for the model plant, whose observation is the model state).

Speeds and steers of the default sets (:func:`default_manoeuvres`) scale
with the vehicle: speeds are multiples of sqrt(g L) and steers are the
kinematic angles atan(a_y L / v^2) for lateral accelerations that are
fractions of the preset's mu g, so one recipe serves the full-size sedan
and the 1/10-scale car.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from forceinv.interfaces import Command, Observation
from forceinv.params import GRAVITY, VehicleParams

KINDS = ("circle", "steer_step", "coast_down", "sine_steer", "ramp_steer")
STATE_FIELDS = ("x", "y", "yaw", "v_x", "v_y", "yaw_rate", "roll", "roll_rate", "steer")
"""Columns of :attr:`ManoeuvreLog.states` (the enhanced model's state order)."""
LEAD_TIME = 0.2
"""Straight running before the steer programme starts [s]."""
RAMP_TIME = 0.5
"""Circles: time over which the steer ramps to its final value [s]."""
STEADY_WINDOW = 1.0
"""Circles: the steady summary is the mean over the last this many seconds."""
SPEED_KP = 2.0
"""Speed PI proportional gain [1/s] (acceleration per m/s of speed error)."""
SPEED_KI = 1.0
"""Speed PI integral gain [1/s^2]."""
SPIN_SLIP_ANGLE = 0.35
"""A manoeuvre stops early when |body slip| exceeds this [rad] (spin-out)."""


@dataclass(frozen=True)
class ManoeuvreSpec:
    """One open-loop manoeuvre: ``kind``, entry ``speed`` [m/s], ``steer`` [rad]
    (final value for circles and steps, amplitude for the sine), ``duration``
    [s] and ``frequency`` [Hz] (sine only)."""

    kind: str
    speed: float
    steer: float = 0.0
    duration: float = 4.0
    frequency: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(
                f"unknown manoeuvre kind {self.kind!r}; choose one of {', '.join(KINDS)}"
            )
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"invalid manoeuvre speed={self.speed!r}: must be > 0 m/s")
        if not math.isfinite(self.steer):
            raise ValueError(f"invalid manoeuvre steer={self.steer!r}: must be finite")
        if not (math.isfinite(self.duration) and self.duration > LEAD_TIME):
            raise ValueError(
                f"invalid manoeuvre duration={self.duration!r}: must be > {LEAD_TIME} s"
            )
        if self.kind == "sine_steer" and not (math.isfinite(self.frequency) and self.frequency > 0):
            raise ValueError(f"invalid sine_steer frequency={self.frequency!r}: must be > 0 Hz")

    @property
    def label(self) -> str:
        text = f"{self.kind} v={self.speed:.2f}m/s"
        if self.kind != "coast_down":
            text += f" steer={math.degrees(self.steer):+.2f}deg"
        if self.kind == "sine_steer":
            text += f" f={self.frequency:.2f}Hz"
        return text

    def steer_command(self, t: float) -> float:
        """The open-loop steer programme at time ``t`` after the start [rad]."""
        if self.kind == "coast_down" or t < LEAD_TIME:
            return 0.0
        s = t - LEAD_TIME
        if self.kind == "circle":
            return self.steer * min(s / RAMP_TIME, 1.0)
        if self.kind == "steer_step":
            return self.steer
        if self.kind == "ramp_steer":
            return self.steer * s / (self.duration - LEAD_TIME)
        return self.steer * math.sin(2.0 * math.pi * self.frequency * s)


@dataclass
class ManoeuvreLog:
    """The time series of one manoeuvre.

    ``states`` has one row per observation (N+1 rows, columns
    :data:`STATE_FIELDS`; ``roll_rate`` is the finite difference of the
    observed roll), ``commands`` one row per step (N rows: drive force [N],
    steer command [rad], after clipping), ``time`` the N+1 observation times.
    ``truncated`` says the run stopped early (spin-out or plant failure);
    ``roll_axis_height`` is the h_roll used for v_y (module docstring).
    """

    spec: ManoeuvreSpec
    dt: float
    time: np.ndarray
    states: np.ndarray
    commands: np.ndarray
    truncated: bool = False
    summary: dict = field(default_factory=dict)
    roll_axis_height: float = 0.0

    @property
    def name(self) -> str:
        return self.spec.label

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])

    def column(self, name: str) -> np.ndarray:
        return self.states[:, STATE_FIELDS.index(name)]


class SpeedHold:
    """Drive force m (kp e + ki int e) + resistance feedforward, clipped to the limits."""

    def __init__(self, params: VehicleParams, speed: float, dt: float):
        self.params, self.speed, self.dt = params, speed, dt
        self.integral = 0.0

    def force(self, v_x: float) -> float:
        p = self.params
        error = self.speed - v_x
        self.integral += error * self.dt
        bound = max(abs(p.accel_min), p.accel_max) / SPEED_KI
        self.integral = min(max(self.integral, -bound), bound)
        resistance = p.drag_factor * v_x * abs(v_x) + p.rolling_resistance_force
        accel = SPEED_KP * error + SPEED_KI * self.integral
        return resistance + p.mass * accel


def _clip(params: VehicleParams, steer: float, force: float) -> tuple[float, float]:
    p = params
    return (
        min(max(steer, -p.steer_max), p.steer_max),
        min(max(force, p.mass * p.accel_min), p.mass * p.accel_max),
    )


def _row(observation: Observation) -> list[float]:
    o = observation
    return [o.x, o.y, o.yaw, o.v_x, o.v_y, o.yaw_rate, o.roll, 0.0, o.steer]


def roll_axis_height(plant, params: VehicleParams) -> float:
    """Height above the roll axis of the point whose v_y ``plant`` observes (module docstring).

    Every plant now reports v_y at the roll axis (MujocoPlant adds h * roll_rate
    to the CG's lateral velocity itself), so no correction is left to make here.
    """
    return 0.0


def run_manoeuvre(
    plant,
    params: VehicleParams,
    spec: ManoeuvreSpec,
    dt: float | None = None,
    roll_height: float | None = None,
) -> ManoeuvreLog:
    """Run ``spec`` on ``plant`` (reset here) with ``params`` for the speed loop and limits.

    ``roll_height`` overrides :func:`roll_axis_height` (the v_y convention).
    """
    dt = float(getattr(plant, "dt", 0.004) if dt is None else dt)
    height = roll_axis_height(plant, params) if roll_height is None else float(roll_height)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"invalid dt={dt!r}: must be > 0 s")
    observation = plant.reset(Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=spec.speed))
    hold = SpeedHold(params, spec.speed, dt)
    n = int(round(spec.duration / dt))
    rows = [_row(observation)]
    times = [observation.time]
    commands = []
    truncated = False
    for k in range(n):
        t = k * dt
        force = 0.0 if spec.kind == "coast_down" else hold.force(observation.v_x)
        steer, force = _clip(params, spec.steer_command(t), force)
        try:
            observation = plant.step(Command(steer, force), dt)
        except FloatingPointError:
            truncated = True
            break
        commands.append((force, steer))
        rows.append(_row(observation))
        times.append(observation.time)
        if abs(observation.slip_angle) > SPIN_SLIP_ANGLE or observation.v_x < 0.5 * spec.speed:
            truncated = True
            break
    states = np.array(rows, float)
    time = np.array(times, float) - times[0]
    roll = states[:, STATE_FIELDS.index("roll")]
    if len(roll) > 1:
        states[:, STATE_FIELDS.index("roll_rate")] = np.gradient(roll, time)
    states[:, STATE_FIELDS.index("v_y")] += height * states[:, STATE_FIELDS.index("roll_rate")]
    log = ManoeuvreLog(
        spec=spec,
        dt=dt,
        time=time,
        states=states,
        commands=np.array(commands, float).reshape(-1, 2),
        truncated=truncated,
        roll_axis_height=height,
    )
    log.summary = summarize(log)
    return log


def summarize(log: ManoeuvreLog) -> dict:
    """Steady values (circles), speed loss and mean deceleration (coast-downs)."""
    spec = log.spec
    summary: dict = {"truncated": log.truncated, "duration": log.duration}
    if spec.kind == "circle" and not log.truncated:
        tail = log.time >= log.time[-1] - STEADY_WINDOW
        v_x = log.column("v_x")[tail]
        yaw_rate = log.column("yaw_rate")[tail]
        summary.update(
            speed=float(np.mean(v_x)),
            yaw_rate=float(np.mean(yaw_rate)),
            v_y=float(np.mean(log.column("v_y")[tail])),
            lateral_accel=float(np.mean(v_x * yaw_rate)),
            steer=float(np.mean(log.column("steer")[tail])),
            drive_force=float(np.mean(log.commands[tail[1:], 0])),
        )
    if spec.kind == "coast_down":
        v_x = log.column("v_x")
        summary.update(
            start_speed=float(v_x[0]),
            end_speed=float(v_x[-1]),
            mean_decel=float((v_x[0] - v_x[-1]) / max(log.duration, 1e-9)),
        )
    return summary


def run_all(plant, params: VehicleParams, specs, dt: float | None = None) -> list[ManoeuvreLog]:
    return [run_manoeuvre(plant, params, spec, dt) for spec in specs]


# ------------------------------------------------------------- default sets
def characteristic_speed(params: VehicleParams) -> float:
    """sqrt(g L) [m/s]: 4.95 m/s for the thesis sedan, 1.80 m/s for the F1TENTH car."""
    return math.sqrt(GRAVITY * params.wheelbase)


def kinematic_steer(params: VehicleParams, speed: float, lateral_accel: float) -> float:
    """atan(a_y L / v^2), limited to 95 % of steer_max [rad]."""
    steer = math.atan(lateral_accel * params.wheelbase / speed**2)
    limit = 0.95 * params.steer_max
    return min(max(steer, -limit), limit)


# (speed / sqrt(g L), lateral accel / (mu g), sign) per manoeuvre; durations in seconds.
_TRAINING = {
    "circle": [
        (1.6, 0.25, 1),
        (1.6, 0.55, -1),
        (1.6, 0.8, 1),
        (2.4, 0.25, -1),
        (2.4, 0.55, 1),
        (2.4, 0.8, -1),
        (3.2, 0.25, 1),
        (3.2, 0.55, -1),
        (3.2, 0.8, 1),
        (4.0, 0.25, -1),
        (4.0, 0.55, 1),
        (4.0, 0.8, -1),
        (1.6, 1.0, -1),
        (2.4, 1.0, 1),
    ],
    "steer_step": [(2.0, 0.4, 1), (3.0, 0.3, -1), (4.0, 0.5, 1), (2.6, 0.7, -1)],
    "coast_down": [(2.0,), (3.0,), (4.0,), (5.0,)],
    "sine_steer": [(3.0, 0.4, 1, 0.7)],
    "ramp_steer": [(2.4, 1.5, 1), (3.2, 1.5, -1)],
}
_HELD_OUT = {
    "circle": [(2.0, 0.4, -1), (2.0, 0.7, 1), (2.0, 0.95, -1), (3.6, 0.35, 1), (3.6, 0.65, -1)],
    "steer_step": [(2.5, 0.6, 1), (3.5, 0.45, -1)],
    "coast_down": [(2.5,), (4.5,)],
    "sine_steer": [(2.2, 0.5, 1, 0.5), (3.4, 0.35, -1, 1.0)],
    "ramp_steer": [(2.8, 1.5, -1)],
}
_REDUCED_TRAINING = {
    "circle": [(1.6, 0.3, 1), (1.6, 0.75, -1), (3.2, 0.3, -1), (3.2, 0.75, 1)],
    "steer_step": [(2.4, 0.5, 1)],
    "coast_down": [(2.0,), (4.5,)],
    "sine_steer": [],
    "ramp_steer": [(2.8, 1.5, 1)],
}
_REDUCED_HELD_OUT = {
    "circle": [(2.4, 0.5, -1)],
    "steer_step": [(3.5, 0.45, -1)],
    "coast_down": [(3.0,)],
    "sine_steer": [(2.8, 0.4, 1, 0.8)],
    "ramp_steer": [],
}
DURATIONS = {
    "circle": 4.0,
    "steer_step": 2.0,
    "coast_down": 6.0,
    "sine_steer": 4.0,
    "ramp_steer": 5.0,
}
REDUCED_DURATIONS = {
    "circle": 3.0,
    "steer_step": 1.5,
    "coast_down": 4.0,
    "sine_steer": 2.5,
    "ramp_steer": 4.0,
}


def default_manoeuvres(
    params: VehicleParams, split: str = "train", reduced: bool = False
) -> list[ManoeuvreSpec]:
    """The default training (``split="train"``) or held-out (``"heldout"``) set.

    The held-out set uses other speeds, steers and frequencies than the
    training set.  ``reduced`` is a smaller, shorter set (tests).
    """
    if split not in ("train", "heldout"):
        raise ValueError(f"unknown split {split!r}; choose train or heldout")
    table = {
        ("train", False): _TRAINING,
        ("heldout", False): _HELD_OUT,
        ("train", True): _REDUCED_TRAINING,
        ("heldout", True): _REDUCED_HELD_OUT,
    }[(split, reduced)]
    durations = REDUCED_DURATIONS if reduced else DURATIONS
    v_c = characteristic_speed(params)
    grip = params.mu * GRAVITY
    specs = []
    for kind, rows in table.items():
        for row in rows:
            speed = row[0] * v_c
            if kind == "coast_down":
                specs.append(ManoeuvreSpec(kind, speed, duration=durations[kind]))
                continue
            steer = row[2] * kinematic_steer(params, speed, row[1] * grip)
            frequency = row[3] if kind == "sine_steer" else 0.0
            specs.append(ManoeuvreSpec(kind, speed, steer, durations[kind], frequency))
    return specs


__all__ = [
    "KINDS",
    "STATE_FIELDS",
    "ManoeuvreSpec",
    "ManoeuvreLog",
    "SpeedHold",
    "roll_axis_height",
    "run_manoeuvre",
    "run_all",
    "summarize",
    "characteristic_speed",
    "kinematic_steer",
    "default_manoeuvres",
]
