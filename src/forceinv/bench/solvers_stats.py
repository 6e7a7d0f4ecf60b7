"""The solver benchmark's statistics: rates, guarded statistics and one method's summary."""

from __future__ import annotations

import numpy as np

from forceinv.inverse import REASONS

AGREE_TOL = 1e-6
"""Absolute tolerance of two solutions (scaled inputs) or two residuals agreeing."""
OPTIMAL_SHARE = 1e-3
"""Relative margin within which a residual counts as the best compromise known."""


def rate(flags) -> float | None:
    """The share of True in ``flags``; None when there are none."""
    flags = np.asarray(flags, bool)
    return float(flags.mean()) if flags.size else None


def stat(values, fn) -> float | None:
    """``fn`` of ``values`` as a float; None when there are none."""
    values = np.asarray(values, float)
    return float(fn(values)) if values.size else None


def method_summary(rows, achievable, best_known) -> dict:
    """One method's entry of ``summary.json`` from its rows (see :mod:`.solvers`)."""
    converged = np.array([r["converged"] for r in rows], bool)
    iterations = np.array([r["iterations"] for r in rows], float)
    residual = np.array([r["residual"] for r in rows], float)
    times = np.array([r["time_us"] for r in rows], float)
    unach = ~achievable
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["reason"]] = counts.get(r["reason"], 0) + 1
    order = list(REASONS) + sorted(set(counts) - set(REASONS))
    reasons = {name: counts[name] for name in order if name in counts}
    close = residual <= best_known * (1.0 + OPTIMAL_SHARE) + AGREE_TOL
    return {
        "solved_rate": rate(converged[achievable]),
        "flagged_rate": rate(~converged[unach]),
        "iters_mean": stat(iterations[achievable], np.mean),
        "iters_median": stat(iterations[achievable], np.median),
        "residual_median": stat(residual[achievable], np.median),
        "residual_mean": stat(residual[achievable], np.mean),
        "time_us_median": stat(times, np.median),
        "time_us_p95": stat(times, lambda v: np.percentile(v, 95)),
        "time_us_median_achievable": stat(times[achievable], np.median),
        "iters_mean_all": stat(iterations, np.mean),
        "iters_median_all": stat(iterations, np.median),
        "residual_median_all": stat(residual, np.median),
        "residual_mean_all": stat(residual, np.mean),
        "optimal_rate": rate(close[unach]),
        "feasible_rate_all": rate(converged),
        "reasons": reasons,
    }


__all__ = ["AGREE_TOL", "OPTIMAL_SHARE", "method_summary", "rate", "stat"]
