"""What the environments share: the action, the reward weights, option checks, paths, starts.

Action (both environments): a ``Box(4)`` of float32,
``[steer, throttle, brake, handbrake]``:

========== ========= =====================================================
channel    range     applied as
========== ========= =====================================================
steer      [-1, 1]   road-wheel steer command ``steer * steer_max`` [rad], positive left
throttle   [0, 1]    drive force ``throttle * m * accel_max`` [N] (the plant's drive
                     limit lowers it above ``accel_switch_speed``)
brake      [0, 1]    service brake, a fraction of ``brake_force_max`` (``Command.brake``)
handbrake  [0, 1]    rear-axle handbrake, a fraction of ``handbrake_torque``
========== ========= =====================================================

There is no reverse: the brake channel slows the car, and an episode ends
at a wall, so there is nothing to back out of.  An action outside these
ranges, NaN included, raises :class:`~forceinv.errors.CommandError` naming
the channel before anything reaches the plant.

Reward per step (``dt`` the env step, ``a`` the normalised action):

    r = w_progress ds - dt (w_cross_track e^2 + w_heading e_psi^2 + w_effort |a|^2)
        - w_termination [on termination]

``ds`` is the progress along the path in this step [m] (negative when
driving backwards along it), ``e`` the cross-track error [m] and ``e_psi``
the heading error [rad].  Without a path (RaceCar in a polygon arena) ``ds``
is the displacement along the car's heading and the tracking terms are 0.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields

import numpy as np

from forceinv.envs import kernels
from forceinv.errors import CommandError, OptionError

__all__ = ["CHANNELS", "RewardWeights", "action_space", "check_action", "check_options",
           "reset_options", "resolve_path"]

CHANNELS = kernels.CHANNELS
RESET_OPTIONS = ("pose", "speed")


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (module docstring).

    Parameters
    ----------
    progress : float, default 1.0
        [1/m] Per metre of progress along the path.
    cross_track : float, default 1.0
        [1/(m^2 s)] On the squared cross-track error, per second.
    heading : float, default 0.5
        [1/(rad^2 s)] On the squared heading error, per second.
    effort : float, default 0.01
        [1/s] On the squared norm of the normalised action, per second.
    termination : float, default 10.0
        Subtracted once when the episode terminates (wall, off the path, diverged).
    """

    progress: float = 1.0
    cross_track: float = 1.0
    heading: float = 0.5
    effort: float = 0.01
    termination: float = 10.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if (isinstance(value, bool) or not isinstance(value, numbers.Real)
                    or not math.isfinite(value) or value < 0):
                raise OptionError(f"invalid reward weight {f.name}={value!r}: must be a finite "
                                  "number >= 0")
            object.__setattr__(self, f.name, float(value))

    @classmethod
    def coerce(cls, value) -> RewardWeights:
        """A :class:`RewardWeights`, a mapping of its fields or None (the defaults)."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if not hasattr(value, "items"):
            raise OptionError(f"invalid reward={value!r}: expected a mapping of weights")
        return cls(**check_options(value, [f.name for f in fields(cls)], "reward weight"))

    def as_array(self) -> np.ndarray:
        return np.array([self.progress, self.cross_track, self.heading, self.effort,
                         self.termination])


def check_options(options, valid, what: str = "option") -> dict:
    """``options`` as a dict; an unknown key raises :class:`OptionError` listing ``valid``."""
    options = dict(options)
    unknown = sorted(str(key) for key in options if key not in valid)
    if unknown:
        raise OptionError(f"unknown {what}{'s' if len(unknown) > 1 else ''} "
                          f"{', '.join(unknown)}; valid: {', '.join(sorted(valid))}")
    return options


def action_space():
    """The normalised four-channel action space (module docstring)."""
    from gymnasium import spaces

    return spaces.Box(kernels.ACTION_LOW.astype(np.float32), kernels.ACTION_HIGH.astype(np.float32),
                      dtype=np.float32)


def action_array(action) -> np.ndarray:
    """``action`` as a float64 array of 4 (CommandError for another shape)."""
    try:
        values = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise CommandError(f"action {action!r} is not an array of 4 numbers "
                           f"[{', '.join(CHANNELS)}]") from None
    if values.shape != (4,):
        raise CommandError(f"action must have 4 channels [{', '.join(CHANNELS)}], got shape "
                           f"{values.shape}")
    return values


def channel_error(action: np.ndarray, index: int) -> CommandError:
    """The error for channel ``index`` of ``action`` outside its range."""
    low, high = kernels.ACTION_LOW[index], kernels.ACTION_HIGH[index]
    return CommandError(f"action {CHANNELS[index]}={action[index]!r} is outside "
                        f"[{low:g}, {high:g}] (or not a number)")


def check_action(action) -> np.ndarray:
    """``action`` checked against the action space: a float64 array of 4.

    Raises
    ------
    CommandError
        For another shape or a channel outside its range (NaN included), naming it.
    """
    values = action_array(action)
    bad = kernels.check_action(values, kernels.ACTION_LOW, kernels.ACTION_HIGH)
    if bad >= 0:
        raise channel_error(values, bad)
    return values


def finite(name: str, value, low: float = -math.inf, high: float = math.inf) -> float:
    """``value`` as a float in [low, high] (OptionError naming ``name`` otherwise)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (
            math.isfinite(value) and low <= value <= high):
        raise OptionError(f"invalid {name}={value!r}: must be a finite number in [{low:g}, "
                          f"{high:g}]")
    return float(value)


def reset_options(options) -> tuple[tuple[float, float, float] | None, float | None]:
    """``reset(options=...)``: (pose or None, speed or None), checked.

    Raises
    ------
    OptionError
        For an unknown key (listing ``pose`` and ``speed``), a pose that is not
        three finite numbers or a non-finite speed.
    """
    if options is None:
        return None, None
    if not hasattr(options, "items"):
        raise OptionError(f"invalid reset options {options!r}: expected a mapping")
    options = check_options(options, RESET_OPTIONS, "reset option")
    pose = options.get("pose")
    if pose is not None:
        try:
            x, y, yaw = pose
        except (TypeError, ValueError):
            raise OptionError(f"invalid reset option pose={pose!r}: expected (x, y, yaw)") from None
        pose = (finite("pose x", x), finite("pose y", y), finite("pose yaw", yaw))
    speed = options.get("speed")
    if speed is not None:
        speed = finite("reset option speed", speed, -100.0, 200.0)
    return pose, speed


def default_path(speed: float):
    """The default reference: a 3 m x 2 m ellipse (a 1/10-scale car's test loop)."""
    from forceinv.paths import ellipse

    return ellipse(3.0, 2.0, speed=speed)


def resolve_path(path, speed: float | None):
    """``path`` (a Path, a generator name, a circuit name or a track file) with its speed.

    ``speed`` None keeps the path's own reference speed (2 m/s for the
    default ellipse and the generators).

    Raises
    ------
    PathError
        For an unknown name or an unreadable track file.
    """
    from forceinv import paths

    if speed is not None:
        speed = finite("speed", speed, 0.0, 200.0)
    if path is None:
        return default_path(2.0 if speed is None else speed)
    if isinstance(path, paths.Path):
        return path if speed is None else path.with_speed(speed)
    name = str(path)
    if name in paths.names():
        return paths.make(name, speed=2.0 if speed is None else speed)
    if paths.is_circuit(name):
        return paths.load_circuit(name, speed)
    loaded = paths.load_path(path)
    return loaded if speed is None else loaded.with_speed(speed)


def path_arrays(path) -> tuple[np.ndarray, np.ndarray]:
    """The compiled Frenet update's ``table`` and ``geometry`` for ``path`` (see kernels)."""
    from forceinv.paths import FrenetProjector

    table = np.ascontiguousarray(np.vstack(path.polyline), dtype=np.float64)
    projector = FrenetProjector(path)
    geometry = np.array([1.0 if path.closed else 0.0, path.length, table.shape[1] - 1,
                         projector.window_ahead, projector.window_back])
    return table, geometry


def start_on_path(path, projector, rng, random_start: bool, pose, speed):
    """Where an episode starts: ((x, y, yaw), speed, projection) on ``path``.

    The path start (or, with ``random_start``, a uniformly drawn arc length)
    at the path heading and reference speed, unless ``pose`` / ``speed`` say otherwise.
    """
    s0 = float(rng.uniform(0.0, path.length)) if random_start else 0.0
    if pose is None:
        point = path.at(s0)
        pose = (float(point.x), float(point.y), float(point.heading))
        projection = projector.reset(pose[0], pose[1], pose[2], near_s=s0)
    else:
        projection = projector.reset(pose[0], pose[1], pose[2])
    if speed is None:
        speed = float(projection.v_ref)
    return pose, speed, projection
