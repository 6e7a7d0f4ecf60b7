"""The options of ``forceinv bench solvers``: the argument parser and their validation."""

from __future__ import annotations

import argparse
import math

import numpy as np

from forceinv.errors import OptionError
from forceinv.inverse import METHODS

MODEL_CHOICES = ("dynamic", "enhanced")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``forceinv bench solvers``."""
    parser.add_argument("--preset", default="thesis_sedan",
                        help="vehicle preset (default %(default)s)")
    parser.add_argument("--model", default="enhanced", choices=MODEL_CHOICES,
                        help="internal model (default %(default)s: the enhanced bicycle with "
                             "Pacejka tires, as in the thesis; dynamic: Fiala tires)")
    parser.add_argument("--speed", type=float, default=7.0,
                        help="forward speed v_x of the fixed state [m/s] (default %(default)s)")
    parser.add_argument("--yaw-rate", type=float, default=0.0,
                        help="yaw rate r of the fixed state [rad/s] (default %(default)s)")
    parser.add_argument("--lateral-velocity", type=float, default=0.0,
                        help="lateral velocity v_y of the fixed state [m/s] (default %(default)s)")
    parser.add_argument("--n", type=int, default=2000,
                        help="number of demands (default %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default %(default)s)")
    parser.add_argument("--methods", default=",".join(METHODS),
                        help="comma-separated update rules (default: all ten of Table 7)")
    parser.add_argument("--yaw-weight", type=float, default=0.0,
                        help="weight of the yaw-acceleration channel; 0 (default) solves the "
                             "(a_x, a_y) plane with yaw free, 0.2 is the thesis' W = diag(1,1,0.2)")
    parser.add_argument("--yaw-accel", type=float, default=0.0,
                        help="demanded yaw acceleration [rad/s^2] (default %(default)s)")
    parser.add_argument("--radius", type=float, default=1.25,
                        help="demand disc radius in units of mu g (default %(default)s)")
    parser.add_argument("--max-iter", type=int, default=200,
                        help="iteration budget per solve (default %(default)s)")
    parser.add_argument("--tol", type=float, default=1e-6,
                        help="residual tolerance [m/s^2] for solved and achievable "
                             "(default %(default)s)")
    parser.add_argument("--grid", type=int, default=301,
                        help="grid nodes per input for the achievability reference "
                             "(default %(default)s)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="time each solve as the fastest of this many calls, which filters "
                             "out interference from other processes (default %(default)s)")
    parser.add_argument("--no-scipy", action="store_true",
                        help="skip the scipy.optimize.least_squares comparison")
    parser.add_argument("--no-figures", action="store_true", help="do not write figures")
    parser.add_argument("--out", default="results/bench_solvers",
                        help="output folder (default %(default)s)")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="no progress on stderr (the tables are still printed)")


def parse_methods(text: str) -> list[str]:
    """The method names of a comma-separated ``--methods`` value, each once, checked."""
    names = [name.strip() for name in str(text).split(",") if name.strip()]
    if not names:
        raise OptionError("--methods is empty; choose from " + ", ".join(METHODS))
    unknown = [name for name in names if name not in METHODS]
    if unknown:
        raise OptionError(f"unknown method(s) {', '.join(unknown)}; choose from "
                         f"{', '.join(METHODS)}")
    return list(dict.fromkeys(names))


def validate_options(args) -> dict:
    """The checked numbers and methods of ``args``; an :class:`OptionError` names a bad one."""
    def number(name, value, ok, requirement):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise OptionError(f"--{name} must be a number, got {value!r}") from None
        if not math.isfinite(value) or not ok(value):
            raise OptionError(f"--{name} {requirement}, got {value!r}")
        return value

    if isinstance(args.n, bool) or not isinstance(args.n, (int, np.integer)) or args.n <= 0:
        raise OptionError(f"--n must be a positive integer, got {args.n!r}")
    if isinstance(args.max_iter, bool) or not isinstance(args.max_iter, (int, np.integer)) \
            or args.max_iter < 1:
        raise OptionError(f"--max-iter must be a positive integer, got {args.max_iter!r}")
    if isinstance(args.repeat, bool) or not isinstance(args.repeat, (int, np.integer)) \
            or args.repeat < 1:
        raise OptionError(f"--repeat must be a positive integer, got {args.repeat!r}")
    if not isinstance(args.grid, (int, np.integer)) or args.grid < 11:
        raise OptionError(f"--grid must be an integer >= 11, got {args.grid!r}")
    if args.model not in MODEL_CHOICES:
        raise OptionError(f"unknown model {args.model!r}; choose one of {', '.join(MODEL_CHOICES)}")
    return {
        "speed": number("speed", args.speed, lambda v: v >= 0.0, "must be >= 0 m/s"),
        "yaw_rate": number("yaw-rate", args.yaw_rate, lambda v: True, "must be finite"),
        "lateral_velocity": number("lateral-velocity", args.lateral_velocity, lambda v: True,
                                   "must be finite"),
        "yaw_weight": number("yaw-weight", args.yaw_weight, lambda v: v >= 0.0, "must be >= 0"),
        "yaw_accel": number("yaw-accel", args.yaw_accel, lambda v: True, "must be finite"),
        "radius": number("radius", args.radius, lambda v: v > 0.0, "must be > 0"),
        "tol": number("tol", args.tol, lambda v: v > 0.0, "must be > 0"),
        "methods": parse_methods(args.methods),
    }


__all__ = ["MODEL_CHOICES", "add_arguments", "parse_methods", "validate_options"]
