"""The forceinv vehicle models written symbolically in CasADi (the MPC's backend).

One set of equations, one transcription per backend: the compiled kernels in
:mod:`forceinv.vehicle` (simulation, inversion), the batch kernels of
:mod:`forceinv.vehicle.sampling` (MPPI) and this CasADi transcription (the
MPC's nonlinear program).  :func:`derivatives_function` is the public entry:
``f(state, command) -> d(state)/dt`` as a ``casadi.Function``.  Every function here mirrors a
kernel line by line and reads the same packed parameter vector
(:mod:`forceinv.vehicle.parameter_vector`), so the layer switches of the
enhanced model (tire law, load transfer, roll, aero drag, steering lag) are
honoured at build time (Python ``if`` on the switches, not symbolic branches).
``tests/vehicle/test_backends.py`` checks the transcription against
``enhanced.derivatives_packed``, ``dynamic.derivatives_packed`` and
``kinematic_body.derivatives_packed`` at random points.

This module imports CasADi; :mod:`forceinv.vehicle` does not import it.

Two variants (``smooth``):

* ``smooth=False`` (exact): the kernels' branches as CasADi ``fmin``/``fmax``/
  ``if_else`` (side-load clamp for a lifted wheel, friction-circle limit of the
  drive force, eq. 19-20, Dugoff/Fiala branches).  Agrees with the compiled
  kernels to rounding everywhere above the kinematic switch speed.
* ``smooth=True`` (what the NLP uses): the two non-smooth limits that can
  become active in a plan are replaced by smooth approximations so that the
  interior-point/SQP Newton steps see continuous second derivatives:

  - friction-circle limit of each tire's drive force,
    ``F_x = clamp(F_demand, -room, room)``, room = sqrt((mu F_z)^2 - F_y^2), becomes
    ``F_demand - sp(F_demand - room) + sp(-F_demand - room)`` with the softplus
    ``sp(z) = w log(1 + exp(z / w))`` of width ``w = 1 %`` of the static tire
    peak force (and ``room^2`` floored by a softplus of width ``(1 % peak)^2``).
    Inside the circle (|F_demand| < room - 10 w) it is the exact law up to
    ~w e^-10; over the operating range (|a_y| <= 6 m/s^2, moderate drive
    force) the body accelerations agree with the kernels to 1e-4 relative
    (tested); at the circle it rounds the corner over +-few w;
  - the lifted-wheel clamp of the per-side loads is dropped (the NLP assumes
    both wheels of an axle keep contact; a softplus floor of 1 % of the static
    tire load keeps the Pacejka load power finite if a plan ever asks for it).

  The smooth Fiala law is ``cubic(clamp(tan(alpha), -3 mu F_z / C, 3 mu F_z / C))``:
  the kernel's law (the cubic reaches the peak with zero slope at the
  threshold), continuous with its first derivative.

The low-speed kinematic branch of the kernels (v_x < kinematic switch speed)
is not transcribed: the MPC hands over to its Stanley fallback below its
``min_speed``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from forceinv.vehicle import dynamic, enhanced, kinematic_body, planar
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.parameter_vector import ModelConfig
from forceinv.vehicle.resistance import ROLLING_RESISTANCE_SPEED
from forceinv.vehicle.tires import DUGOFF, FIALA, LINEAR, PACEJKA

MODELS = {"enhanced": enhanced, "dynamic": dynamic, "kinematic": kinematic_body}
NAMED_MODELS = ("dynamic", "enhanced", "kinematic", "kinematic_friction")
"""Model names :func:`derivatives_function` accepts (the internal-model names)."""
SMOOTH_WIDTH = 0.01
"""Softplus width of the smooth friction-circle limit, as a share of the static tire peak
force."""


def softplus(z, width: float):
    """w log(1 + exp(z / w)), written so it never overflows (exact rewrite, smooth)."""
    return ca.fmax(z, 0.0) + width * ca.log1p(ca.exp(-ca.fabs(z) / width))


def model_kind(module) -> str:
    """``enhanced`` / ``dynamic`` / ``kinematic`` for a model module."""
    for name, candidate in MODELS.items():
        if candidate is module:
            return name
    raise ValueError(f"no CasADi transcription of model {getattr(module, '__name__', module)!r}")


def lateral_force(slip, load, stiffness, nominal_load, p, smooth: bool):
    """One tire's lateral force (tires.lateral_force) for the tire law in ``p``."""
    model = int(p[pv.P_TIRE_MODEL])
    mu = p[pv.P_MU]
    if smooth:
        load_safe = softplus(load, 0.01 * nominal_load)
    else:
        load_safe = ca.fmax(load, 1e-9 * nominal_load)
    peak = mu * load_safe
    if model == PACEJKA:
        shape = p[pv.P_PACEJKA_SHAPE]
        curvature = p[pv.P_PACEJKA_CURVATURE]
        exponent = p[pv.P_LOAD_EXPONENT]
        b_nom = stiffness / (shape * mu * nominal_load)
        b = b_nom * (nominal_load / load_safe) ** exponent
        x = b * slip
        u = x - curvature * (x - ca.atan(x))
        force = peak * ca.sin(shape * ca.atan(u))
    elif model == FIALA:
        c = stiffness
        threshold = 3.0 * peak / c
        tan_slip = ca.tan(slip)
        tau = ca.fmin(ca.fmax(tan_slip, -threshold), threshold)
        force = (c * tau - c * c / (3.0 * peak) * ca.fabs(tau) * tau
                 + c ** 3 / (27.0 * peak * peak) * tau ** 3)
        if not smooth:  # the kernel's slip branch: exactly mu F_z (the cubic reaches it up to
            # rounding, which the friction-circle square root would magnify)
            force = ca.if_else(ca.fabs(tan_slip) >= threshold, peak * ca.sign(slip), force)
    elif model == DUGOFF:
        c = stiffness
        tau = ca.tan(slip)
        linear = 2.0 * c * ca.fabs(tau) <= peak
        tau_safe = ca.if_else(linear, 1.0, tau)
        saturated = peak * ca.sign(tau_safe) - peak * peak / (4.0 * c * tau_safe)
        force = ca.if_else(linear, c * tau, saturated)
    elif model == LINEAR:
        force = stiffness * slip
    else:  # pragma: no cover - pack() validates the tire name
        raise ValueError(f"unknown tire model code {model}")
    if smooth:
        return force
    return ca.if_else(load > 0.0, force, 0.0)


def friction_limited_longitudinal(demand, lateral, load, p, peak_scale: float, smooth: bool):
    """tires.friction_limited_longitudinal: F_x = clamp(demand, -room, room)."""
    mu = p[pv.P_MU]
    if smooth:
        peak = mu * load
        width = SMOOTH_WIDTH * peak_scale
        room = ca.sqrt(softplus(peak * peak - lateral * lateral, width * width) + 1e-12)
        return demand - softplus(demand - room, width) + softplus(-demand - room, width)
    peak = mu * ca.fmax(load, 0.0)
    room = ca.sqrt(ca.fmax(peak * peak - lateral * lateral, 0.0))
    return ca.fmin(ca.fmax(demand, -room), room)


def _axle(slip, axle_load, side_transfer, share, drive_force, stiffness, nominal_load, p, smooth):
    """planar._axle without the Jacobian: (F_x, F_y) summed over the axle's two tires.

    With no lateral transfer the two tires are identical and, every tire law
    being homogeneous in (stiffness, load), their sum is one tire with the
    axle's stiffness and load: evaluated once (half the expression).
    """
    if isinstance(side_transfer, (int, float)) and side_transfer == 0.0:
        axle_peak = p[pv.P_MU] * nominal_load
        load = axle_load if smooth else ca.fmax(axle_load, 0.0)
        f_y = lateral_force(slip, load, stiffness, nominal_load, p, smooth)
        f_x = friction_limited_longitudinal(share * drive_force, f_y, load, p, axle_peak, smooth)
        if not smooth:
            f_x = ca.if_else(load > 0.0, f_x, 0.0)
        return f_x, f_y
    if smooth:
        half = 0.5 * axle_load
        transfer = side_transfer
    else:
        half = 0.5 * ca.fmax(axle_load, 0.0)
        transfer = ca.fmin(ca.fmax(side_transfer, -half), half)
    fx = fy = 0.0
    tire_peak = p[pv.P_MU] * 0.5 * nominal_load
    for load in (half - transfer, half + transfer):
        f_y = lateral_force(slip, load, 0.5 * stiffness, 0.5 * nominal_load, p, smooth)
        f_x = friction_limited_longitudinal(0.5 * share * drive_force, f_y, load, p, tire_peak,
                                            smooth)
        if not smooth:
            f_x = ca.if_else(load > 0.0, f_x, 0.0)
        fx += f_x
        fy += f_y
    return fx, fy


def resistance_force(v_x, p):
    """vehicle.resistance.resistance_force_packed: aero drag (when on) plus rolling resistance."""
    force = 0.0
    if p[pv.P_AERO] > 0.5:
        force += p[pv.P_DRAG_FACTOR] * v_x * ca.fabs(v_x)
    if p[pv.P_ROLLING_RESISTANCE] > 0.0:
        force += (p[pv.P_ROLLING_RESISTANCE] * p[pv.P_MASS] * p[pv.P_GRAVITY]
                  * ca.tanh(v_x / ROLLING_RESISTANCE_SPEED))
    return force


def planar_forces(v_x, v_y, yaw_rate, drive_force, steer, lateral_transfer, p,
                  smooth: bool = True) -> dict:
    """planar.planar_forces (tire branch, v_x above the switch speed) as a dict of expressions.

    Keys: ``dv_x, dv_y, dyaw_rate, lateral_accel`` and the axle forces
    ``fx_front, fy_front, fx_rear, fy_rear, fz_front, fz_rear`` (tire frame,
    friction-limited drive force) and ``fx_front_demand, fx_rear_demand``.
    """
    m, a, b = p[pv.P_MASS], p[pv.P_CG_TO_FRONT], p[pv.P_CG_TO_REAR]
    wheelbase, iz = p[pv.P_WHEELBASE], p[pv.P_YAW_INERTIA]
    resist = resistance_force(v_x, p)
    dload = p[pv.P_CG_HEIGHT] / wheelbase if p[pv.P_LONGITUDINAL_TRANSFER] > 0.5 else 0.0
    load_front = p[pv.P_LOAD_FRONT] - dload * drive_force
    load_rear = p[pv.P_LOAD_REAR] + dload * drive_force
    cos_d, sin_d = ca.cos(steer), ca.sin(steer)
    slip_front = steer - ca.atan2(v_y + a * yaw_rate, v_x)
    slip_rear = -ca.atan2(v_y - b * yaw_rate, v_x)
    split = p[pv.P_DRIVE_SPLIT]
    fxf, fyf = _axle(slip_front, load_front, lateral_transfer * b / wheelbase, split, drive_force,
                     p[pv.P_STIFFNESS_FRONT], p[pv.P_LOAD_FRONT], p, smooth)
    fxr, fyr = _axle(slip_rear, load_rear, lateral_transfer * a / wheelbase, 1.0 - split,
                     drive_force, p[pv.P_STIFFNESS_REAR], p[pv.P_LOAD_REAR], p, smooth)
    fx_body = fxf * cos_d - fyf * sin_d
    fy_body = fxf * sin_d + fyf * cos_d
    return {"dv_x": (fx_body + fxr - resist) / m + yaw_rate * v_y,
            "dv_y": (fy_body + fyr) / m - yaw_rate * v_x,
            "dyaw_rate": (a * fy_body - b * fyr) / iz,
            "lateral_accel": (fy_body + fyr) / m,
            "fx_front": fxf, "fy_front": fyf, "fx_rear": fxr, "fy_rear": fyr,
            "fz_front": load_front, "fz_rear": load_rear,
            "fx_front_demand": split * drive_force, "fx_rear_demand": (1.0 - split) * drive_force}


def _enhanced_lateral_transfer(state, p):
    """enhanced.lateral_transfer: Delta F_z from the roll moment or eq. (49)."""
    if p[pv.P_LATERAL_TRANSFER] < 0.5:
        return 0.0
    if p[pv.P_ROLL] > 0.5:
        return (p[pv.P_ROLL_STIFFNESS] * state[enhanced.ROLL]
                + p[pv.P_ROLL_DAMPING] * state[enhanced.ROLL_RATE]) / p[pv.P_TRACK_WIDTH]
    return (p[pv.P_MASS] * p[pv.P_CG_HEIGHT] * state[enhanced.V_X] * state[enhanced.YAW_RATE]
            / p[pv.P_TRACK_WIDTH])


def _kinematic_derivatives(state, command, p, smooth):
    """kinematic_body.derivatives_packed."""
    m, wheelbase = p[pv.P_MASS], p[pv.P_WHEELBASE]
    v_x, v_y, yaw_rate = state[3], state[4], state[5]
    drive_force, steer = command[0], command[1]
    tan_d = ca.tan(steer)
    lateral = v_x * v_x * tan_d / wheelbase
    force = drive_force
    if p[pv.P_FRICTION_LIMITED] > 0.5:
        limit = p[pv.P_MU] * p[pv.P_GRAVITY]
        lateral = limit * ca.tanh(lateral / limit)
        grip = limit * m
        if smooth:
            width = SMOOTH_WIDTH * grip
            force = force - softplus(force - grip, width) + softplus(-force - grip, width)
        else:
            force = ca.fmin(ca.fmax(force, -grip), grip)
    resist = resistance_force(v_x, p)
    yaw = state[2]
    return ca.vertcat(v_x * ca.cos(yaw) - v_y * ca.sin(yaw),
                      v_x * ca.sin(yaw) + v_y * ca.cos(yaw), yaw_rate,
                      (force - resist) / m + yaw_rate * v_y, lateral - yaw_rate * v_x,
                      (v_x * tan_d / wheelbase - yaw_rate) / planar.LOW_SPEED_RELAXATION)


def derivatives(model, state, command, p, smooth: bool = True):
    """d(state)/dt of ``model`` (module or name) as a CasADi expression.

    ``state`` has the model's ``STATE`` layout, ``command`` is
    ``[drive_force, steer]`` (the enhanced model's steer command).
    """
    kind = model if isinstance(model, str) else model_kind(model)
    p = np.asarray(p, float)
    if kind == "kinematic":
        return _kinematic_derivatives(state, command, p, smooth)
    if kind == "dynamic":
        transfer, steer = 0.0, command[1]
    elif kind == "enhanced":
        transfer = _enhanced_lateral_transfer(state, p)
        steer = state[enhanced.STEER] if p[pv.P_LAG] > 0.5 else command[1]
    else:
        raise ValueError(f"no CasADi transcription of model {kind!r}; "
                         f"choose one of {', '.join(MODELS)}")
    forces = planar_forces(state[3], state[4], state[5], command[0], steer, transfer, p, smooth)
    yaw, v_x, v_y = state[2], state[3], state[4]
    rows = [v_x * ca.cos(yaw) - v_y * ca.sin(yaw), v_x * ca.sin(yaw) + v_y * ca.cos(yaw),
            state[5], forces["dv_x"], forces["dv_y"], forces["dyaw_rate"]]
    if kind == "enhanced":
        if p[pv.P_ROLL] > 0.5:
            roll = state[enhanced.ROLL]
            m_h = p[pv.P_MASS] * p[pv.P_CG_HEIGHT]
            moment = (m_h * forces["lateral_accel"] + m_h * p[pv.P_GRAVITY] * ca.sin(roll)
                      - p[pv.P_ROLL_STIFFNESS] * roll
                      - p[pv.P_ROLL_DAMPING] * state[enhanced.ROLL_RATE])
            rows += [state[enhanced.ROLL_RATE], moment / p[pv.P_ROLL_INERTIA]]
        else:
            rows += [0.0, 0.0]
        lag_on = p[pv.P_LAG] > 0.5
        rows.append((command[1] - state[enhanced.STEER]) / p[pv.P_STEER_LAG] if lag_on else 0.0)
    return ca.vertcat(*rows)


def axle_forces(model, state, command, p, smooth: bool = True) -> dict:
    """The axle forces of :func:`planar_forces` at this state (tire models only)."""
    kind = model if isinstance(model, str) else model_kind(model)
    p = np.asarray(p, float)
    if kind == "dynamic":
        transfer, steer = 0.0, command[1]
    elif kind == "enhanced":
        transfer = _enhanced_lateral_transfer(state, p)
        steer = state[enhanced.STEER] if p[pv.P_LAG] > 0.5 else command[1]
    else:
        raise ValueError(f"model {kind!r} has no tire forces")
    return planar_forces(state[3], state[4], state[5], command[0], steer, transfer, p, smooth)


def dynamics_function(model, p, smooth: bool = True) -> ca.Function:
    """``f(state, command) -> d(state)/dt`` as a CasADi SX function."""
    module = MODELS[model] if isinstance(model, str) else model
    state = ca.SX.sym("state", len(module.STATE))
    command = ca.SX.sym("command", 2)
    return ca.Function("vehicle_dynamics", [state, command],
                       [derivatives(module, state, command, p, smooth)],
                       ["state", "command"], ["state_dot"])


def derivatives_function(model: str, params, config: ModelConfig | None = None, *,
                         smooth: bool = False) -> ca.Function:
    """The state derivative of a named model as ``f(state, command) -> state_dot``.

    The CasADi twin of ``derivatives_packed`` of the compiled model (above its
    kinematic switch speed; see the module docstring for ``smooth``).

    Parameters
    ----------
    model : str
        ``"dynamic"``, ``"enhanced"``, ``"kinematic"`` or ``"kinematic_friction"``.
    params : VehicleParams or numpy.ndarray
        The car, or an already packed parameter vector (then ``config`` is ignored).
    config : ModelConfig, optional
        Layers of the enhanced model (default: all on, Pacejka); the other models
        have a fixed configuration.
    smooth : bool
        The NLP's smoothed variant instead of the kernels' exact branches.

    Returns
    -------
    casadi.Function
        Inputs ``state`` (the model's ``STATE`` layout) and ``command``
        (``[drive_force, steer]``), output ``state_dot``.

    Raises
    ------
    ValueError
        For an unknown model name.
    """
    if model not in NAMED_MODELS:
        raise ValueError(f"no CasADi transcription of model {model!r}; "
                         f"choose one of {', '.join(NAMED_MODELS)}")
    if model == "enhanced":
        module, p = enhanced, enhanced.pack(params, config)
    elif model == "dynamic":
        module, p = dynamic, dynamic.pack(params)
    else:
        module = kinematic_body
        p = kinematic_body.pack(params, friction_limited=model == "kinematic_friction")
    return dynamics_function(module, p, smooth)
