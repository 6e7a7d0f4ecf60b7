"""The solver benchmark's timed passes: the one-shot ``solve()``, the prepared
:class:`~forceinv.inverse.Solver` (one demand and a batch) and the scipy comparison."""

from __future__ import annotations

import math
import time

import numpy as np

from forceinv.bench.solvers_reference import _least_squares, _Problem
from forceinv.bench.solvers_stats import AGREE_TOL, OPTIMAL_SHARE, rate, stat
from forceinv.inverse import Solver, initial_input, solve
from forceinv.inverse.target import input_box, input_scale

PROGRESS_EVERY = 100
"""Demands between two progress updates (outside the timed calls)."""


def tick(progress, k: int, n: int, note: str) -> None:
    """Report demand ``k`` (0-based) of ``n`` done, every PROGRESS_EVERY and at the end."""
    if progress is not None and ((k + 1) % PROGRESS_EVERY == 0 or k + 1 == n):
        progress.update(k + 1 - (k // PROGRESS_EVERY) * PROGRESS_EVERY, note=note)


def time_one_shot(model, p, state, targets, reference, name, max_iter, tol, weights, repeat,
                  progress=None):
    """One row per demand: the one-shot ``solve()`` from Python plus reading ``u`` and
    ``converged`` (the fastest of ``repeat`` calls), and this thread's mean CPU time."""
    solve(model, p, state, targets[0], method=name, max_iter=max_iter, tol=tol,
          weights=weights)  # compile / warm caches outside the timing
    rows = []
    for k, target in enumerate(targets):
        elapsed = math.inf
        for _ in range(repeat):
            start = time.perf_counter_ns()
            res = solve(model, p, state, target, method=name, max_iter=max_iter, tol=tol,
                        weights=weights)
            _ = res.u, res.converged  # what every caller reads, inside the timing
            elapsed = min(elapsed, (time.perf_counter_ns() - start) / 1e3)
        rows.append({"index": k, "method": name, "converged": res.converged,
                     "reason": res.reason, "residual": res.residual_norm,
                     "iterations": res.iterations, "time_us": elapsed,
                     "u": (float(res.u[0]), float(res.u[1])),
                     "friction_usage": res.friction_usage,
                     "friction_ellipse_ok": res.friction_ellipse_ok,
                     "reference_residual": float(reference[k])})
        tick(progress, k, len(targets), f"{name}: solve()")
    # Mean CPU time of this thread per solve, over one more pass (unaffected by
    # preemption, unlike the wall times above).
    started_cpu = time.thread_time_ns()
    for target in targets:
        solve(model, p, state, target, method=name, max_iter=max_iter, tol=tol,
              weights=weights)
    return rows, (time.thread_time_ns() - started_cpu) / 1e3 / len(targets)


def time_prepared(model, p, state, targets, achievable, name, max_iter, tol, weights,
                  repeat, progress=None) -> dict:
    """The prepared :class:`~forceinv.inverse.Solver`: median over the demands of one
    ``Solver.solve`` (+ reading ``u`` and ``converged``, fastest of ``repeat``), and one
    ``solve_batch`` over every demand (fastest of ``repeat``) per demand."""
    solver = Solver(model, p, name, max_iter=max_iter, tol=tol, weights=weights)
    matrix = np.array([target.as_array() for target in targets])
    solver.solve(state, targets[0])
    solver.solve_batch(state, matrix[:1])
    times = []
    for k, target in enumerate(targets):
        elapsed = math.inf
        for _ in range(repeat):
            start = time.perf_counter_ns()
            res = solver.solve(state, target)
            _ = res.u, res.converged
            elapsed = min(elapsed, (time.perf_counter_ns() - start) / 1e3)
        times.append(elapsed)
        tick(progress, k, len(targets), f"{name}: Solver.solve")
    batch = math.inf
    for _ in range(repeat):
        start = time.perf_counter_ns()
        solver.solve_batch(state, matrix)
        batch = min(batch, (time.perf_counter_ns() - start) / 1e3)
    return {"time_us_median_prepared": float(np.median(times)),
            "time_us_median_prepared_achievable": stat(np.array(times)[achievable],
                                                        np.median),
            "time_us_mean_prepared": float(np.mean(times)),
            "time_us_per_demand_batch": batch / len(targets)}


def scipy_reference(model, p, state, targets, y_stars, weights, achievable, reference_rows,
                    reference_name, tol, repeat, progress=None) -> dict:
    """``scipy.optimize.least_squares`` on every demand, compared with ``reference_rows``."""
    lower, upper = input_box(model, p)
    scale = input_scale(model, p)
    lower_z, upper_z = lower / scale, upper / scale
    times, solutions, residuals = [], [], []
    for target, y_star in zip(targets, y_stars, strict=True):
        u0 = initial_input(model, p, state, target, weights=weights)
        problem = _Problem(model, p, state, y_star, weights, scale)
        elapsed = math.inf
        for _ in range(repeat):
            start = time.perf_counter_ns()
            z, value = _least_squares(problem, u0 / scale, lower_z, upper_z)
            elapsed = min(elapsed, (time.perf_counter_ns() - start) / 1e3)
        times.append(elapsed)
        solutions.append(z * scale)
        residuals.append(value)
        tick(progress, len(times) - 1, len(targets), "scipy least_squares")
    solutions = np.array(solutions)
    residuals = np.array(residuals)
    ours_u = np.array([r["u"] for r in reference_rows])
    ours_res = np.array([r["residual"] for r in reference_rows])
    ours_ok = np.array([r["converged"] for r in reference_rows], bool)
    scipy_ok = residuals <= tol
    both = achievable & ours_ok & scipy_ok
    diff = np.abs(ours_u - solutions) / scale
    same_solution = both & (diff.max(axis=1) <= AGREE_TOL)
    same_residual = np.abs(ours_res - residuals) <= AGREE_TOL * (1.0 + np.maximum(ours_res,
                                                                                   residuals))
    no_worse = ours_res <= residuals * (1.0 + OPTIMAL_SHARE) + AGREE_TOL
    ours_time = float(np.median([r["time_us"] for r in reference_rows]))
    scipy_time = float(np.median(times))
    return {
        "method": "scipy.optimize.least_squares(method='trf', bounds, exact jac, "
                  "xtol=ftol=gtol=1e-12), same start point",
        "compared_with": reference_name,
        "n": int(len(targets)),
        "solved_rate": rate(scipy_ok[achievable]),
        "flagged_rate": rate(~scipy_ok[~achievable]),
        "solution_agreement_rate": rate(same_solution[both]) if both.any() else None,
        "residual_agreement_rate": rate(same_residual),
        "unachievable_no_worse_rate": rate(no_worse[~achievable]),
        "max_abs_force_diff_N": float(np.abs(ours_u - solutions)[both, 0].max())
        if both.any() else None,
        "max_abs_steer_diff_rad": float(np.abs(ours_u - solutions)[both, 1].max())
        if both.any() else None,
        "time_us_median": scipy_time,
        "time_us_p95": float(np.percentile(times, 95)),
        "speed_ratio": scipy_time / ours_time if ours_time > 0 else None,
        "_solutions": solutions, "_residuals": residuals, "_times": times,
    }


__all__ = ["PROGRESS_EVERY", "scipy_reference", "tick", "time_one_shot", "time_prepared"]
