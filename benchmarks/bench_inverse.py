"""Time ``forceinv.inverse.solve`` per update rule (medians; never asserted in tests).

Usage::

    python benchmarks/bench_inverse.py [--n 500] [--repeat 5] [--model dynamic]

Demands are drawn inside 0.8 mu g (mostly achievable) and beyond it, from the
straight-running state at 7 m/s, yaw channel free (W = diag(1, 1, 0)).  Each
solve is timed as the fastest of ``--repeat`` calls (wall clock and CPU time
of this thread) to filter out interference from other processes.  Reported:
median and p95 per solve in microseconds, mean iterations, the median of a
prepared ``Solver.solve`` and ``Solver.solve_batch`` per demand, and the
compiled kernel alone (no Python wrapper) for lm_scaled.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from forceinv.inverse import METHODS, Solver, Target, solve
from forceinv.params import load_preset
from forceinv.vehicle import get_model


def _time(call, repeat):
    wall = cpu = math.inf
    for _ in range(repeat):
        w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        call()
        c1, w1 = time.thread_time_ns(), time.perf_counter_ns()
        wall = min(wall, (w1 - w0) / 1e3)
        cpu = min(cpu, (c1 - c0) / 1e3)
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=500)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--model", default="dynamic", choices=("dynamic", "enhanced"))
    parser.add_argument("--preset", default="thesis_sedan")
    parser.add_argument("--methods", default=",".join(METHODS))
    args = parser.parse_args()

    params = load_preset(args.preset)
    model = get_model(args.model)
    p = model.pack(params)
    state = np.zeros(len(model.STATE))
    state[model.V_X] = 7.0
    rng = np.random.default_rng(1)
    mu_g = params.mu * 9.81
    groups = {}
    for label, radius in (("inside 0.8 mu g", 0.8), ("up to 1.25 mu g", 1.25)):
        r = radius * mu_g * np.sqrt(rng.uniform(0, 1, args.n))
        angle = rng.uniform(-math.pi, math.pi, args.n)
        groups[label] = [Target(float(x), float(y), 0.0)
                         for x, y in zip(r * np.cos(angle), r * np.sin(angle), strict=True)]
    weights = (1.0, 1.0, 0.0)
    print(f"model {args.model}, preset {args.preset}, v_x 7 m/s, n {args.n} per group, "
          f"fastest of {args.repeat}")
    print(f"{'method':<13} {'group':<16} {'wall_med_us':>11} {'wall_p95_us':>11} "
          f"{'cpu_med_us':>10} {'iters_mean':>10} {'converged%':>10} {'solver_us':>10} "
          f"{'batch_us':>9}")
    for name in args.methods.split(","):
        solve(model, p, state, groups["inside 0.8 mu g"][0], method=name, weights=weights)
        prepared = Solver(model, p, name, weights=weights)
        for label, targets in groups.items():
            walls, cpus, iterations, converged, prepared_walls = [], [], [], [], []
            matrix = np.array([target.as_array() for target in targets])
            prepared.solve_batch(state, matrix[:1])
            batch, _ = _time(lambda: prepared.solve_batch(state, matrix), args.repeat)
            for target in targets:
                result = solve(model, p, state, target, method=name, weights=weights)
                wall, cpu = _time(lambda: solve(model, p, state, target, method=name,
                                                weights=weights), args.repeat)
                walls.append(wall)
                cpus.append(cpu)
                prepared_walls.append(_time(lambda: prepared.solve(state, target),
                                            args.repeat)[0])
                iterations.append(result.iterations)
                converged.append(result.converged)
            print(f"{name:<13} {label:<16} {np.median(walls):11.2f} "
                  f"{np.percentile(walls, 95):11.2f} {np.median(cpus):10.2f} "
                  f"{np.mean(iterations):10.2f} {100 * np.mean(converged):10.1f} "
                  f"{np.median(prepared_walls):10.2f} {batch / len(targets):9.3f}")
    # The compiled kernel alone (what a compiled controller pays per solve).
    from forceinv.inverse.kernel import solve_state_cold
    from forceinv.inverse.result import N_OUT

    solver = Solver(model, p, weights=weights)
    out = np.empty(N_OUT)
    walls = []
    for target in groups["inside 0.8 mu g"]:
        wall, _ = _time(lambda: solve_state_cold(p, state, solver._settings, target.a_x,
                                                 target.a_y, target.yaw_accel, out),
                        args.repeat)
        walls.append(wall)
    print(f"lm_scaled compiled kernel only (inside 0.8 mu g): median {np.median(walls):.2f} us")


if __name__ == "__main__":
    main()
