"""`forceinv bench models`: how fast the compiled model kernels are.

Three numbers per model, each the median of ``repeats`` timed runs:

* ``compiled_ns``: one derivative evaluation called from compiled code (a
  compiled loop calling the kernel, as RK4, MPPI and the inverse do);
* ``batch_per_s``: states per second through the batch API
  (:func:`forceinv.vehicle.integrators.batch_derivatives`) on random states;
* ``python_call_us``: one call of the compiled kernel from Python.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from numba import njit

from forceinv import params as parameters
from forceinv.errors import OptionError
from forceinv.files import atomic_write_text
from forceinv.vehicle import MODELS, integrators


@njit
def _repeat(kernel, state, command, p, n):
    total = 0.0
    probe = state.copy()
    for i in range(n):
        probe[3] = state[3] + 1e-9 * i  # defeat hoisting of the loop-invariant call
        total += kernel(probe, command, p)[3]
    return total


def _random_states(model, n, rng):
    states = np.zeros((n, len(model.STATE)))
    speed_index = model.STATE.index("v_x") if "v_x" in model.STATE else model.STATE.index("v")
    states[:, speed_index] = rng.uniform(1.0, 30.0, n)
    for name, spread in (("v_y", 1.0), ("yaw_rate", 0.5), ("steer", 0.3), ("roll", 0.05)):
        if name in model.STATE:
            states[:, model.STATE.index(name)] = rng.uniform(-spread, spread, n)
    return states


def _random_commands(model, n, params, rng):
    commands = np.zeros((n, 2))
    for i, name in enumerate(model.COMMAND):
        if name == "drive_force":
            commands[:, i] = rng.uniform(-0.3, 0.3, n) * params.weight
        elif name in ("steer", "steer_command"):
            commands[:, i] = rng.uniform(-params.steer_max, params.steer_max, n)
        elif name == "accel":
            commands[:, i] = rng.uniform(params.accel_min, params.accel_max, n)
        elif name == "steer_rate":
            commands[:, i] = rng.uniform(-1.0, 1.0, n) * params.steer_rate_max
    return commands


def _median_seconds(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def measure(model_name: str, params, n: int = 200_000, repeats: int = 7, seed: int = 0) -> dict:
    model = MODELS[model_name]
    p = model.pack(params)
    rng = np.random.default_rng(seed)
    states = _random_states(model, n, rng)
    commands = _random_commands(model, n, params, rng)
    kernel = model.derivatives_packed
    state, command = states[0].copy(), commands[0].copy()
    # compile and warm up
    _repeat(kernel, state, command, p, 10)
    integrators.batch_derivatives(kernel, states[:10], commands[:10], p)
    compiled = _median_seconds(lambda: _repeat(kernel, state, command, p, n), repeats) / n
    batch = _median_seconds(
        lambda: integrators.batch_derivatives(kernel, states, commands, p), repeats
    )
    calls = 2000
    python = (
        _median_seconds(lambda: [kernel(state, command, p) for _ in range(calls)], repeats) / calls
    )
    return {
        "model": model_name,
        "compiled_ns": compiled * 1e9,
        "batch_per_s": n / batch,
        "python_call_us": python * 1e6,
        "n": n,
        "repeats": repeats,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="thesis_sedan", help="parameter preset or TOML file")
    parser.add_argument(
        "--models",
        default=",".join(MODELS),
        help=f"comma-separated models (default: {','.join(MODELS)})",
    )
    parser.add_argument("--n", type=int, default=200_000, help="states per timed run")
    parser.add_argument("--repeats", type=int, default=7, help="timed runs; the median is reported")
    parser.add_argument("--out", type=Path, default=None, help="write DIR/model_speed.json")


def run(args) -> int:
    params = parameters.resolve(args.preset)
    names = [m.strip() for m in args.models.split(",") if m.strip()]
    unknown = [m for m in names if m not in MODELS]
    if unknown:
        raise OptionError(f"unknown model(s) {', '.join(unknown)}; choose from {', '.join(MODELS)}")
    if args.n <= 0 or args.repeats <= 0:
        raise OptionError("--n and --repeats must be positive")
    rows = [measure(name, params, args.n, args.repeats) for name in names]
    print(
        f"model kernel speed ({params.name}; median of {args.repeats} runs, {args.n} states each)"
    )
    print(
        f"{'model':<14}{'compiled [ns/eval]':>20}"
        f"{'batch [states/s]':>20}{'from Python [us/call]':>24}"
    )
    for row in rows:
        print(
            f"{row['model']:<14}{row['compiled_ns']:>20.0f}{row['batch_per_s']:>20.3e}"
            f"{row['python_call_us']:>24.2f}"
        )
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out / "model_speed.json",
                          json.dumps({"preset": params.name, "rows": rows}, indent=2))
    return 0
