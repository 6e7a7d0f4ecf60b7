"""Time ``Solver.solve_batch`` per demand class (never asserted in tests).

Usage::

    python benchmarks/bench_batch.py [--n 600] [--seed 11] [--repeat 15] [--save FILE]
                                     [--compare FILE]

The demands of ``forceinv bench solvers`` (uniform over a disc of 1.25 mu g,
straight running at 7 m/s, enhanced model, W = diag(1, 1, 0), max_iter 200,
tol 1e-6), solved by lm_scaled in one shared-state batch.  Reported per
thread count (1 and 2): the whole batch per demand, and the converged and the
unconverged demands solved as batches of their own, per demand, with their mean
iterations (fastest of ``--repeat`` calls; one thread by this thread's CPU time, two
by wall clock).  ``--save`` writes the batch
results (u, residual norm, reason codes, iterations) to an ``.npz``;
``--compare`` reads such a file and prints the largest differences, so that a
change of the kernels can be checked against the results before it.
Also times one model evaluation (``planar_forces``) in a compiled loop.
"""

from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np
from numba import njit

from forceinv.inverse import Solver
from forceinv.params import load_preset
from forceinv.vehicle import enhanced, planar


def _demands(n, seed, radius):
    rng = np.random.default_rng(seed)
    magnitude = radius * np.sqrt(rng.uniform(0.0, 1.0, n))
    angle = rng.uniform(-math.pi, math.pi, n)
    return np.column_stack([magnitude * np.cos(angle), magnitude * np.sin(angle),
                            np.zeros(n)])


def _best(call, repeat, clock=time.perf_counter_ns):
    """The fastest of ``repeat`` calls [us] by ``clock`` (wall, or this thread's CPU time)."""
    best = math.inf
    for _ in range(repeat):
        start = clock()
        call()
        best = min(best, (clock() - start) / 1e3)
    return best


@njit(cache=True)
def _evaluations(p, v_x, forces, steers):
    total = 0.0
    for k in range(forces.shape[0]):
        values = planar.planar_forces(v_x, 0.0, 0.0, forces[k], steers[k], 0.0, p)
        total += values[0] + values[4]
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=600)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--save", default=None)
    parser.add_argument("--compare", default=None)
    args = parser.parse_args()

    params = load_preset("thesis_sedan")
    p = enhanced.pack(params)
    state = np.zeros(len(enhanced.STATE))
    state[enhanced.V_X] = 7.0
    targets = _demands(args.n, args.seed, 1.25 * params.mu * 9.81)
    solver = Solver(enhanced, p, "lm_scaled", max_iter=200, tol=1e-6, weights=(1.0, 1.0, 0.0))
    result = solver.solve_batch(state, targets)
    converged = np.asarray(result.converged, bool)
    iterations = np.asarray(result.iterations, float)
    print(f"{args.n} demands (seed {args.seed}): {int(converged.sum())} converged, "
          f"{int((~converged).sum())} not; iterations mean {iterations.mean():.2f} "
          f"(converged {iterations[converged].mean():.2f}, "
          f"unconverged {iterations[~converged].mean():.2f})")
    for threads in (1, 2):
        numba.set_num_threads(threads)
        # One thread: the CPU time of this thread (robust to other processes on the machine).
        clock = time.thread_time_ns if threads == 1 else time.perf_counter_ns
        whole = _best(lambda: solver.solve_batch(state, targets), args.repeat, clock) / args.n
        parts = []
        for mask in (converged, ~converged):
            rows = np.ascontiguousarray(targets[mask])
            if rows.shape[0] == 0:
                parts.append(math.nan)
                continue
            parts.append(_best(lambda rows=rows: solver.solve_batch(state, rows),
                               args.repeat, clock) / rows.shape[0])
        print(f"{threads} thread(s): batch {whole:.3f} us/demand; converged {parts[0]:.3f}, "
              f"unconverged {parts[1]:.3f} us/demand")
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)

    rng = np.random.default_rng(0)
    forces = rng.uniform(-5000.0, 5000.0, 100_000)
    steers = rng.uniform(-0.3, 0.3, 100_000)
    _evaluations(p, 7.0, forces[:10], steers[:10])
    per = _best(lambda: _evaluations(p, 7.0, forces, steers), args.repeat,
                time.thread_time_ns) / forces.shape[0]
    print(f"one planar_forces evaluation: {per * 1e3:.1f} ns")

    arrays = {"u": np.asarray(result.u), "norm": np.asarray(result.residual_norm),
              "codes": np.asarray(result.reason_codes), "iterations": iterations}
    if args.save:
        np.savez(args.save, **arrays)
    if args.compare:
        before = np.load(args.compare)
        du = np.abs(arrays["u"] - before["u"]).max(axis=0)
        relative = (arrays["norm"] - before["norm"]) / np.maximum(before["norm"], 1e-12)
        print(f"vs {args.compare}: max |dF| {du[0]:.3g} N, max |d delta| {du[1]:.3g} rad, "
              f"norm: worse on {int(np.sum(relative > 1e-9))}, better on "
              f"{int(np.sum(relative < -1e-9))}, largest relative change "
              f"{relative.max():.3g} / {relative.min():.3g}; reasons differ on "
              f"{int(np.sum(arrays['codes'] != before['codes']))}; iterations mean "
              f"{before['iterations'].mean():.2f} -> {iterations.mean():.2f}")


if __name__ == "__main__":
    main()
