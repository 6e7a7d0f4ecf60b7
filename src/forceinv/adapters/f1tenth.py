"""The F1TENTH gym (``f110_gym``): its parameter dict, observation dict and action.

The gym simulates CommonRoad's single-track model with 18 parameters
(:data:`F1TENTH_KEYS`; defaults :data:`F1TENTH_DEFAULTS`).  They map onto
:class:`~forceinv.params.VehicleParams` as

============  =====================================================================
gym           forceinv
============  =====================================================================
mu            ``mu``
C_Sf, C_Sr    axle cornering stiffness ``C_alpha = C_S mu F_z0`` [N/rad] (the product
              the single-track model multiplies the slip angle by; F_z0 the static
              axle load m g l_r / L front, m g l_f / L rear), so ``C_S = C_alpha /
              (mu F_z0)`` exactly as :mod:`forceinv.vehicle.single_track` reads it
lf, lr        ``cg_to_front``, ``cg_to_rear`` (``wheelbase = lf + lr``)
h, m, I       ``cg_height``, ``mass``, ``yaw_inertia``
s_min, s_max  ``-steer_max``, ``steer_max`` (forceinv's steer range is symmetric)
sv_min/max    ``-steer_rate_max``, ``steer_rate_max``
a_max         ``accel_max``; the gym brakes at ``-a_max``, so ``accel_min = -a_max``
v_switch      ``accel_switch_speed`` (:mod:`forceinv.vehicle.drive_limit`)
v_min, v_max  ``speed_min``, ``speed_max``
width, length ``body_width``, ``body_length``
============  =====================================================================

Everything else forceinv models (roll, drag, steering lag, drive split,
Pacejka shape) is not in the gym and comes from a base parameter set (the
``f1tenth`` preset by default).  The gym switches its single-track model to
the kinematic one below 0.5 m/s, as forceinv's ``kinematic_switch_speed``
does by default.

Observations.  The stock gym's dict has lists, one entry per agent:
``poses_x``, ``poses_y`` (the CG), ``poses_theta`` (yaw), ``linear_vels_x``
(the CG speed v of the single-track state), ``linear_vels_y`` (always 0 in the
stock gym: the body slip angle is not observed) and ``ang_vels_z`` (yaw rate).
:func:`observation_from_f1tenth` reads them as forceinv's body-frame v_x, v_y,
which is exact at zero body slip.  The dict has neither the time nor the steer
angle; pass them in.

Actions.  :func:`f1tenth_action` gives ``[steering_angle, acceleration]``, the
action of a gym configured with the ``steering_angle`` and ``accl`` control
inputs (the classic ``f110-v0`` takes ``[steering_angle, speed]`` instead: a
speed target, which a forceinv command does not carry).  What the action drops
of a forceinv :class:`~forceinv.interfaces.Command`: the force becomes an
acceleration F / m (the gym models no drag or rolling resistance: pass
``speed`` to take forceinv's driving resistance off first); the steer is a
target the gym reaches through its own steering-rate controller within
``sv_min``/``sv_max``, not forceinv's first-order ``steer_lag``; the gym
applies its own limits (``s_min``/``s_max``, ``a_max``, the drive limit above
``v_switch``) again.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

import numpy as np

from forceinv.errors import CommandError, ObservationError, OptionError, ParameterError
from forceinv.interfaces import Command, Observation
from forceinv.params import GRAVITY, MAX_SPEED, VehicleParams, resolve

F1TENTH_KEYS = ("mu", "C_Sf", "C_Sr", "lf", "lr", "h", "m", "I", "s_min", "s_max", "sv_min",
                "sv_max", "v_switch", "a_max", "v_min", "v_max", "width", "length")
"""The gym's vehicle parameter names, in the gym's order."""

F1TENTH_DEFAULTS = {"mu": 1.0489, "C_Sf": 4.718, "C_Sr": 5.4562, "lf": 0.15875, "lr": 0.17145,
                    "h": 0.074, "m": 3.74, "I": 0.04712, "s_min": -0.4189, "s_max": 0.4189,
                    "sv_min": -3.2, "sv_max": 3.2, "v_switch": 7.319, "a_max": 9.51,
                    "v_min": -5.0, "v_max": 20.0, "width": 0.31, "length": 0.58}
"""The gym's default parameters (``f110_gym``'s ``F110Env``); the ``f1tenth`` preset is them."""

_GYM_KEY = {"mu": "mu", "cornering_stiffness_front": "C_Sf", "cornering_stiffness_rear": "C_Sr",
            "cg_to_front": "lf", "cg_to_rear": "lr", "wheelbase": "lf + lr", "cg_height": "h",
            "mass": "m", "yaw_inertia": "I", "steer_max": "s_max", "steer_rate_max": "sv_max",
            "accel_max": "a_max", "accel_min": "a_max", "accel_switch_speed": "v_switch",
            "speed_min": "v_min", "speed_max": "v_max", "body_width": "width",
            "body_length": "length"}

OBSERVATION_KEYS = ("poses_x", "poses_y", "poses_theta", "linear_vels_x", "linear_vels_y",
                    "ang_vels_z")
"""The keys of the gym's observation dict :func:`observation_from_f1tenth` reads."""


def _number(table: Mapping, key: str) -> float:
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ParameterError(f"F1TENTH parameter {key}={value!r} must be a number")
    value = float(value)
    if math.isnan(value):
        raise ParameterError(f"F1TENTH parameter {key}={value!r} must be a number")
    return value


def _symmetric(gym: dict, low: str, high: str, what: str) -> float:
    if gym[low] != -gym[high]:
        raise ParameterError(f"F1TENTH parameters {low}={gym[low]!r}, {high}={gym[high]!r}: "
                             f"forceinv's {what} range is symmetric, so {low} must be -{high}")
    return gym[high]


def params_from_f1tenth(gym_params: Mapping, base="f1tenth", name: str | None = None
                        ) -> VehicleParams:
    """Parameters from an F1TENTH gym parameter dict (the module docstring has the mapping).

    Parameters
    ----------
    gym_params : mapping
        The gym's ``params`` dict with every key of :data:`F1TENTH_KEYS`
        (start from ``{**F1TENTH_DEFAULTS, ...}`` to change a few).
    base : str, path or VehicleParams, default "f1tenth"
        A preset name, TOML file or parameters giving the fields the gym does
        not have (roll, drag, steering lag, drive split, Pacejka shape, ...; its
        brake force scaled by the weight and its handbrake torque by the rear
        axle's lock torque mu F_zr0 R_w).
    name : str or None, default None
        The name of the result; None keeps the base's name.

    Returns
    -------
    VehicleParams
        The car.  ``params_from_f1tenth(params_to_f1tenth(p), base=p)`` is
        ``p`` again when ``p`` sets every gym field (the ``f1tenth`` preset
        does) and brakes at ``-accel_max``.

    Raises
    ------
    ParameterError
        A missing or unknown key, a value that is not a number, an asymmetric
        steer or steer-rate range, or a value the parameters reject (the
        message names the gym key where it can).
    """
    if not isinstance(gym_params, Mapping):
        raise ParameterError(f"F1TENTH parameters must be a dict, got {type(gym_params).__name__}")
    missing = [key for key in F1TENTH_KEYS if key not in gym_params]
    unknown = sorted(set(gym_params) - set(F1TENTH_KEYS))
    if missing or unknown:
        raise ParameterError(f"F1TENTH parameters: missing {missing or 'none'}, unknown "
                             f"{unknown or 'none'}; the gym's keys are {', '.join(F1TENTH_KEYS)}")
    gym = {key: _number(gym_params, key) for key in F1TENTH_KEYS}
    base_params = resolve(base)
    steer_max = _symmetric(gym, "s_min", "s_max", "steer")
    steer_rate_max = _symmetric(gym, "sv_min", "sv_max", "steer-rate")
    for key in ("m", "lf", "lr", "mu"):  # the axle loads below divide by them
        if not gym[key] > 0:
            raise ParameterError(f"F1TENTH parameter {key}={gym[key]!r}: must be > 0")
    wheelbase = gym["lf"] + gym["lr"]
    # Static axle loads m g l_r / L and m g l_f / L, as VehicleParams computes them.
    load_front = gym["m"] * GRAVITY * gym["lr"] / wheelbase
    load_rear = gym["m"] * GRAVITY * gym["lf"] / wheelbase
    tire = dict(cornering_stiffness_front=gym["C_Sf"] * (gym["mu"] * load_front),
                cornering_stiffness_rear=gym["C_Sr"] * (gym["mu"] * load_rear))
    # The gym has no brakes: keep the base's brake force per weight and handbrake per lock torque.
    weight_ratio = gym["m"] / base_params.mass
    lock_ratio = (gym["mu"] * load_rear * gym["h"]) / (
        base_params.mu * base_params.static_load_rear * base_params.cg_height)
    brakes = dict(
        brake_force_max=base_params.brake_force_limit * weight_ratio if weight_ratio != 1.0
        else base_params.brake_force_max,
        handbrake_torque=base_params.handbrake_torque_limit * lock_ratio if lock_ratio != 1.0
        else base_params.handbrake_torque)
    try:
        return base_params.replace(
            **brakes, mass=gym["m"], yaw_inertia=gym["I"], cg_to_front=gym["lf"],
            cg_to_rear=gym["lr"],
            wheelbase=wheelbase, cg_height=gym["h"], mu=gym["mu"], steer_max=steer_max,
            steer_rate_max=steer_rate_max, accel_max=gym["a_max"], accel_min=-gym["a_max"],
            accel_switch_speed=gym["v_switch"], speed_min=gym["v_min"], speed_max=gym["v_max"],
            body_width=gym["width"], body_length=gym["length"],
            name=base_params.name if name is None else str(name),
            **{f"tire_{key}": value for key, value in tire.items()})
    except (ParameterError, ValueError) as exc:
        field = re.search(r"invalid parameter (\w+)=", str(exc))
        key = _GYM_KEY.get(field.group(1)) if field else None
        raise ParameterError(f"F1TENTH parameters: {exc}"
                             + (f" (the gym's {key})" if key else "")) from None


def params_to_f1tenth(params: VehicleParams) -> dict[str, float]:
    """The F1TENTH gym parameter dict of ``params`` (the module docstring has the mapping).

    Parameters
    ----------
    params : VehicleParams
        The car.

    Returns
    -------
    dict
        Every key of :data:`F1TENTH_KEYS`.  ``a_max`` is ``accel_max`` (the
        gym brakes at ``-a_max``; an ``accel_min`` other than ``-accel_max``
        is not carried).  An unset limit becomes ``v_switch = inf`` (never
        reached) and ``v_min, v_max = -/+ MAX_SPEED`` (the gym's speed
        controller divides by ``v_max``); an unset outline becomes the
        wheels' footprint, ``width = track_width`` and ``length = wheelbase``.
    """
    if not isinstance(params, VehicleParams):
        raise TypeError(f"expected VehicleParams, got {type(params).__name__}")
    p = params

    def unset(value, default):
        return default if value is None else value

    return {
        "mu": p.mu,
        "C_Sf": p.tire.cornering_stiffness_front / (p.mu * p.static_load_front),
        "C_Sr": p.tire.cornering_stiffness_rear / (p.mu * p.static_load_rear),
        "lf": p.cg_to_front, "lr": p.cg_to_rear, "h": p.cg_height, "m": p.mass,
        "I": p.yaw_inertia, "s_min": -p.steer_max, "s_max": p.steer_max,
        "sv_min": -p.steer_rate_max, "sv_max": p.steer_rate_max,
        "v_switch": unset(p.accel_switch_speed, math.inf), "a_max": p.accel_max,
        "v_min": unset(p.speed_min, -MAX_SPEED), "v_max": unset(p.speed_max, MAX_SPEED),
        "width": unset(p.body_width, p.track_width), "length": unset(p.body_length, p.wheelbase),
    }


def observation_from_f1tenth(observation: Mapping, agent: int = 0, *, time: float = 0.0,
                             steer: float = 0.0) -> Observation:
    """A forceinv :class:`~forceinv.interfaces.Observation` of one agent of a gym observation.

    Parameters
    ----------
    observation : mapping
        The gym's observation dict (:data:`OBSERVATION_KEYS`, a list or array
        per key with one entry per agent; other keys are ignored).
    agent : int, default 0
        Which agent (the gym's ``ego_idx`` is the ego car).
    time : float, default 0.0
        [s] The time of the observation (the dict has none).
    steer : float, default 0.0
        [rad] The road-wheel steer angle (the dict has none; the gym's
        ``env.sim.agents[agent].state[2]`` is it).

    Returns
    -------
    Observation
        CG pose, v_x = ``linear_vels_x``, v_y = ``linear_vels_y``, yaw rate,
        ``steer``, roll 0.

    Raises
    ------
    ObservationError
        A missing key, an agent the dict has no entry for, or a non-finite value.
    OptionError
        ``agent`` is not a non-negative integer.
    """
    if isinstance(agent, bool) or not isinstance(agent, (int, np.integer)) or agent < 0:
        raise OptionError(f"invalid agent={agent!r}: must be an integer >= 0")
    if not isinstance(observation, Mapping):
        raise ObservationError(f"an F1TENTH observation is a dict, got "
                               f"{type(observation).__name__}")
    missing = [key for key in OBSERVATION_KEYS if key not in observation]
    if missing:
        raise ObservationError(f"F1TENTH observation has no {', '.join(missing)} "
                               f"(expected keys {', '.join(OBSERVATION_KEYS)})")
    values = {}
    for key in OBSERVATION_KEYS:
        entries = np.atleast_1d(np.asarray(observation[key], dtype=float))
        if entries.ndim != 1 or agent >= len(entries):
            raise ObservationError(f"F1TENTH observation {key} has {entries.size} entries; "
                                   f"there is no agent {agent}")
        values[key] = float(entries[agent])
    result = Observation(time=float(time), x=values["poses_x"], y=values["poses_y"],
                         yaw=values["poses_theta"], v_x=values["linear_vels_x"],
                         v_y=values["linear_vels_y"], yaw_rate=values["ang_vels_z"],
                         steer=float(steer))
    if not result.is_finite():
        raise ObservationError(f"F1TENTH observation of agent {agent} is not finite: {result}")
    return result


def f1tenth_action(command: Command, params: VehicleParams, speed: float | None = None
                   ) -> np.ndarray:
    """The gym action ``[steering_angle, acceleration]`` of a forceinv command.

    Parameters
    ----------
    command : Command
        Road-wheel steer [rad] and drive force [N].
    params : VehicleParams
        The car (its mass turns the force into an acceleration).
    speed : float or None, default None
        [m/s] The car's speed; when given, forceinv's driving resistance at
        that speed (:func:`forceinv.vehicle.resistance_force`) is taken off the
        force first, so the gym, which models none, accelerates the car as a
        forceinv plant would.  None: acceleration = drive_force / mass.

    Returns
    -------
    numpy.ndarray
        Shape (2,): ``[steer, acceleration]`` (rad, m/s^2), unclipped (the gym
        clips to its own limits).  Stack one row per agent for ``env.step``.

    Raises
    ------
    CommandError
        A non-finite command or speed.
    """
    if not command.is_finite():
        raise CommandError(f"non-finite command {command}")
    force = command.drive_force
    if speed is not None:
        if not math.isfinite(speed):
            raise CommandError(f"invalid speed={speed!r}: must be finite")
        from forceinv.vehicle.resistance import resistance_force

        force -= resistance_force(float(speed), params)
    return np.array([command.steer, force / params.mass])


__all__ = ["F1TENTH_DEFAULTS", "F1TENTH_KEYS", "OBSERVATION_KEYS", "f1tenth_action",
           "observation_from_f1tenth", "params_from_f1tenth", "params_to_f1tenth"]
