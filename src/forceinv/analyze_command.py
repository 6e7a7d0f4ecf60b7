"""`forceinv analyze`: linearisation, controllability and slip relations at an operating point.

For a preset, a speed and a steer the operating point is the model's steady
cornering (:func:`forceinv.planning.steady_state.steady_state`; standstill at
speed 0), at yaw 0.  Printed: the Jacobians A, B of eq. (3)-(4)
(:func:`forceinv.vehicle.analysis.kinematic_linearization`), the controllability
matrix's rank, singular values and lost directions (eq. 5), and the body slip,
its rate and the course rate at the CG (eq. 53-56).  ``--json`` prints the same
as one JSON object for tools.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass

import numpy as np

from forceinv import params as parameters
from forceinv.errors import OptionError
from forceinv.params import MAX_SPEED, VehicleParams
from forceinv.vehicle import analysis, dynamic

__all__ = ["OperatingPoint", "add_arguments", "analyze", "format_text", "operating_point", "run"]

HOW = {"kinematic": ("eq. 3-4", "eq. 3-4"),
       "dynamic": ("eq. 3, central differences", "eq. 3, the exact input partials")}
"""How A and B are obtained, per model, for the text."""
MODEL_TITLES = {"kinematic": "kinematic bicycle at the rear axle (eq. 1-2, dv/dt = a)",
                "dynamic": "dynamic single track with Fiala tires (eq. 11-32)"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="thesis_sedan", help="preset name or TOML file")
    parser.add_argument("--speed", type=float, required=True,
                        help="body speed v_x [m/s] (0 = standstill)")
    parser.add_argument("--steer-deg", type=float, default=0.0,
                        help="road-wheel steer [deg], positive = left turn")
    parser.add_argument("--model", default="kinematic", choices=list(analysis.LINEARIZED_MODELS),
                        help="the model to linearise")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")


@dataclass(frozen=True)
class OperatingPoint:
    """A model's state and command at steady cornering, with its CG velocities and rates.

    ``state`` and ``command`` follow the model's ``STATE`` / ``COMMAND``;
    ``v_x``, ``v_y``, ``yaw_rate``, ``dv_x``, ``dv_y`` are the CG's body velocities
    and their rates (for the kinematic model at the rear axle, v_y = b r at the
    CG); ``steady`` says whether a steady state was solved (False at standstill).
    """

    state: np.ndarray
    command: np.ndarray
    v_x: float
    v_y: float
    yaw_rate: float
    dv_x: float
    dv_y: float
    steady: bool


def operating_point(params: VehicleParams, model: str, speed: float,
                    steer: float) -> OperatingPoint:
    """The steady cornering of ``model`` at body speed ``speed`` and steer ``steer`` (yaw 0).

    Parameters
    ----------
    params : VehicleParams
        The car.
    model : str
        ``"kinematic"`` or ``"dynamic"``.
    speed : float
        Body speed v_x [m/s], in [0, MAX_SPEED]; 0 is standstill.
    steer : float
        Road-wheel steer [rad], within +-steer_max.

    Returns
    -------
    OperatingPoint
        The model's state and command and the CG's velocities and rates.

    Raises
    ------
    OptionError
        An unknown model, a speed or steer out of range, or no steady state
        (the demand lies beyond the grip).
    """
    if model not in analysis.LINEARIZED_MODELS:
        raise OptionError(f"unknown model {model!r}; choose one of "
                          f"{', '.join(analysis.LINEARIZED_MODELS)}")
    if not (math.isfinite(speed) and 0.0 <= speed <= MAX_SPEED):
        raise OptionError(f"invalid speed={speed!r}: must be a finite speed in "
                          f"[0, {MAX_SPEED:g}] m/s")
    if not (math.isfinite(steer) and abs(steer) <= params.steer_max):
        raise OptionError(f"invalid steer={steer!r} rad: must lie within "
                          f"+-steer_max={params.steer_max:.4f} rad")
    if speed == 0.0:
        size = len(analysis.LINEARIZED_MODELS[model].STATE)
        return OperatingPoint(state=np.zeros(size), command=np.array([0.0, steer]), v_x=0.0,
                              v_y=0.0, yaw_rate=0.0, dv_x=0.0, dv_y=0.0, steady=False)
    from forceinv.planning.steady_state import steady_state

    solved = steady_state(model, params, speed, steer)
    if not solved.converged:
        raise OptionError(f"no steady cornering of the {model} model at speed {speed:g} m/s, "
                          f"steer {math.degrees(steer):g} deg: the demand lies beyond the grip "
                          "(try a smaller steer or speed)")
    if model == "kinematic":
        # The rear-axle model rides its circle at constant speed: accel 0, no velocity rates.
        return OperatingPoint(state=np.array([0.0, 0.0, 0.0, speed]),
                              command=np.array([0.0, steer]), v_x=speed,
                              v_y=solved.lateral_velocity, yaw_rate=solved.yaw_rate, dv_x=0.0,
                              dv_y=0.0, steady=True)
    state = np.array([0.0, 0.0, 0.0, speed, solved.lateral_velocity, solved.yaw_rate])
    command = np.array([solved.drive_force, steer])
    rates = dynamic.derivatives(state, command, params)
    return OperatingPoint(state=state, command=command, v_x=speed, v_y=solved.lateral_velocity,
                          yaw_rate=solved.yaw_rate, dv_x=float(rates[dynamic.V_X]),
                          dv_y=float(rates[dynamic.V_Y]), steady=True)


def _slip_relations(point: OperatingPoint) -> dict:
    speed = math.hypot(point.v_x, point.v_y)
    if speed < analysis.MIN_SLIP_SPEED:
        return {"defined": False, "min_speed": analysis.MIN_SLIP_SPEED}
    a_x, a_y = analysis.body_accelerations(point.v_x, point.v_y, point.yaw_rate, point.dv_x,
                                           point.dv_y)
    return {"defined": True, "v_x": point.v_x, "v_y": point.v_y, "yaw_rate": point.yaw_rate,
            "a_x": a_x, "a_y": a_y,
            "body_slip": analysis.body_slip(point.v_x, point.v_y),
            "body_slip_rate": analysis.body_slip_rate(point.v_x, point.v_y, point.dv_x,
                                                      point.dv_y),
            "body_slip_rate_from_accel": analysis.body_slip_rate_from_accel(
                point.v_x, point.v_y, a_x, a_y, point.yaw_rate),
            "course_rate": analysis.course_rate(point.v_x, point.v_y, a_x, a_y)}


def analyze(preset, speed: float, steer: float, model: str = "kinematic") -> dict:
    """Everything ``forceinv analyze`` prints, as plain data (lists, floats, strings).

    Parameters
    ----------
    preset : str, pathlib.Path or VehicleParams
        A preset name, a parameter file or the car.
    speed : float
        Body speed v_x [m/s], in [0, MAX_SPEED]; 0 is standstill.
    steer : float
        Road-wheel steer [rad], within +-steer_max.
    model : str
        ``"kinematic"`` or ``"dynamic"``.

    Returns
    -------
    dict
        ``preset``, ``model``, ``operating_point`` (state, command, names),
        ``A``, ``B``, ``controllability`` (rank, singular values, lost
        directions and per-state lost shares) and ``slip`` (eq. 53-56 at the
        CG; ``defined`` False below the slip relations' minimum speed).

    Raises
    ------
    ParameterError
        An unknown preset or a bad parameter file.
    OptionError
        A bad model, speed or steer, or no steady state.
    ModelInputError
        An operating point where the model has no derivative (the dynamic
        model's kinematic switch speed).
    """
    car = parameters.resolve(preset)
    speed, steer = float(speed), float(steer)
    point = operating_point(car, model, speed, steer)
    module = analysis.LINEARIZED_MODELS[model]
    a_matrix, b_matrix = analysis.kinematic_linearization(car, point.state, point.command, model)
    report = analysis.controllability(a_matrix, b_matrix, module.STATE)
    return {
        "preset": car.name,
        "model": model,
        "operating_point": {"speed": speed, "steer": steer, "steady": point.steady,
                            "switch_speed": car.kinematic_switch_speed,
                            "state_names": list(module.STATE),
                            "command_names": list(module.COMMAND),
                            "state": point.state.tolist(), "command": point.command.tolist()},
        "A": a_matrix.tolist(),
        "B": b_matrix.tolist(),
        "controllability": {"rank": report.rank, "states": len(module.STATE),
                            "rtol": report.rtol,
                            "singular_values": report.singular_values.tolist(),
                            "scaled_singular_values": report.scaled_singular_values.tolist(),
                            "lost_directions": report.lost_directions.tolist(),
                            "lost_share": report.lost_share()},
        "slip": _slip_relations(point),
    }


def _matrix_lines(matrix, rows, columns) -> list[str]:
    lines = [" " * 10 + "".join(f"{name:>13}" for name in columns)]
    for name, row in zip(rows, matrix, strict=True):
        lines.append(f"{name:<10}" + "".join(f"{value + 0.0:>13.6g}" for value in row))
    return lines


def _numbers(values) -> str:
    return ", ".join(f"{value + 0.0:.4g}" for value in values)  # + 0.0: no "-0"


def format_text(result: dict) -> list[str]:
    """The readable form of :func:`analyze`'s result, one string per line.

    Parameters
    ----------
    result : dict
        What :func:`analyze` returned.

    Returns
    -------
    list of str
        The lines ``forceinv analyze`` prints.
    """
    point = result["operating_point"]
    states, commands = point["state_names"], point["command_names"]
    ctrl = result["controllability"]
    where = "steady cornering" if point["steady"] else "standstill"
    lines = [f"preset {result['preset']}: {MODEL_TITLES[result['model']]}; ISO 8855 axes "
             "(y left, positive steer = left turn), SI units",
             f"operating point ({where}, yaw 0): speed {point['speed']:.4g} m/s, "
             f"steer {math.degrees(point['steer']):.4g} deg",
             f"  state   ({', '.join(states)}) = ({_numbers(point['state'])})",
             f"  command ({', '.join(commands)}) = ({_numbers(point['command'])})",
             *([f"  below the kinematic switch speed {point['switch_speed']:g} m/s: the dynamic "
                "model runs its kinematic relaxation branch, not the tire model"]
               if result["model"] == "dynamic" and point["speed"] < point["switch_speed"]
               else []),
             "", f"A = df/dx ({HOW[result['model']][0]}):"]
    lines += _matrix_lines(result["A"], states, states)
    lines += ["", f"B = df/du ({HOW[result['model']][1]}; columns in command order):"]
    lines += _matrix_lines(result["B"], states, commands)
    lines += ["", f"controllability matrix C = [B, AB, ..., A^{ctrl['states'] - 1}B] (eq. 5): "
              f"rank {ctrl['rank']} of {ctrl['states']} "
              f"({'controllable' if ctrl['rank'] == ctrl['states'] else 'rank loss'})",
              f"  singular values of C: {_numbers(ctrl['singular_values'])}",
              f"  of the rescaled C (rank counts those > {ctrl['rtol']:g}): "
              f"{_numbers(ctrl['scaled_singular_values'])}"]
    if ctrl["rank"] < ctrl["states"]:
        shares = ", ".join(f"{name} {share:.3f}" for name, share in ctrl["lost_share"].items())
        lines.append(f"  unreachable share of each state: {shares}")
        for direction in ctrl["lost_directions"]:
            lines.append(f"  lost direction: ({_numbers(direction)})")
    slip = result["slip"]
    lines += ["", "body slip and course at the CG (eq. 53-56):"]
    if not slip["defined"]:
        lines.append(f"  undefined below {slip['min_speed']:g} m/s (the car is at rest)")
        return lines
    lines += [f"  v_x {slip['v_x']:.6g} m/s, v_y {slip['v_y']:.6g} m/s, yaw rate "
              f"{slip['yaw_rate']:.6g} rad/s, a_x {slip['a_x']:.6g} m/s^2, "
              f"a_y {slip['a_y']:.6g} m/s^2",
              f"  body slip beta = atan2(v_y, v_x) (eq. 53): {slip['body_slip']:.6g} rad "
              f"({math.degrees(slip['body_slip']):.4g} deg)",
              f"  d(beta)/dt from dv/dt (eq. 54): {slip['body_slip_rate']:.6g} rad/s",
              f"  d(beta)/dt from a_x, a_y and yaw rate (eq. 55): "
              f"{slip['body_slip_rate_from_accel']:.6g} rad/s",
              f"  course rate d(yaw + beta)/dt (eq. 56): {slip['course_rate']:.6g} rad/s"]
    return lines


def run(args) -> int:
    result = analyze(args.preset, args.speed, math.radians(args.steer_deg), args.model)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print("\n".join(format_text(result)))
    return 0
