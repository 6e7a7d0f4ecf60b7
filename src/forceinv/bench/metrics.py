"""Tracking metrics of one run (thesis sec. 8.1), with the column names used everywhere.

CTE, heading and speed errors skip the first ``IGNORE_TIME`` (0.5 s).  CTE is
measured at the centre of gravity against the *original* reference
(``rms_cte``, ``max_cte``: comparable with the thesis) and against the path
actually tracked (``rms_cte_tracked``: the reshaped one in default mode).
Speed errors use the body-frame longitudinal speed v_x against the demanded
profile (``rms_speed_error``) and the reshaped, achievable one
(``rms_speed_error_reshaped``).  ``feasibility_rate`` and ``mean_iters`` come
from the inverse solver's diagnostics and are NaN for controllers without an
inverse (N/A, not zero).  ``time_ratio_to_limit`` divides the traverse time by
the point-mass minimum time on the original path under the demanded speed cap
and the full friction budget.  A diverged run (|e| > 2 m after 0.5 s) keeps
its numbers but is flagged; summaries must count it, not average it.
``solve_time_us_median`` and ``solve_time_us_p95`` are the median and 95th
percentile of the wall time of the controller's re-plans (the ``solve_time_us``
of MPC and MPPI's ``info``, over every re-plan of the run, the first included),
NaN for controllers that do not plan; like ``step_time_us_*`` they measure the
machine, not the run.
"""

from __future__ import annotations

import math

import numpy as np

from forceinv.paths import FrenetProjector, Path
from forceinv.sim.rollout import DIVERGENCE_THRESHOLD, IGNORE_TIME
from forceinv.sim.trajectory import Trajectory

METRIC_COLUMNS = ("controller", "internal_model", "path", "speed", "mu_assumed", "mode", "diverged",
                  "rms_cte", "max_cte", "rms_cte_tracked", "heading_rmse_deg", "rms_speed_error",
                  "rms_speed_error_reshaped", "feasibility_rate", "mean_iters", "traverse_time",
                  "time_ratio_to_limit", "solve_time_us_median", "solve_time_us_p95")


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values ** 2))) if values.size else math.nan


def solve_time_stats(trajectory: Trajectory) -> tuple[float, float]:
    """Median and 95th percentile [us] of the re-plan wall times ``info["solve_time_us"]``
    (the steps that re-planned; NaN, NaN when none did)."""
    solve_us = trajectory.info_series("solve_time_us") if trajectory.info else np.zeros(0)
    solve_us = solve_us[np.isfinite(solve_us)]
    if not solve_us.size:
        return math.nan, math.nan
    return float(np.median(solve_us)), float(np.percentile(solve_us, 95))


def project_on(path: Path, x: np.ndarray, y: np.ndarray, yaw: np.ndarray):
    """Sequential monotone projection of a trajectory: (cte, heading_error, v_ref) arrays."""
    projector = FrenetProjector(path)
    cte = np.empty(x.size)
    heading = np.empty(x.size)
    v_ref = np.empty(x.size)
    for i in range(x.size):
        step = projector.reset_from_start if i == 0 else projector.project
        projection = step(x[i], y[i], yaw[i])
        cte[i] = projection.cross_track_error
        heading[i] = projection.heading_error
        v_ref[i] = projection.v_ref
    return cte, heading, v_ref


def compute_metrics(trajectory: Trajectory, original: Path, *, minimum_time: float = math.nan,
                    labels: dict | None = None) -> dict:
    """All metric columns for one run; ``labels`` fills controller, path, speed, ... ."""
    t = trajectory["time"]
    evaluated = t >= t[0] + IGNORE_TIME if len(trajectory) else np.zeros(0, bool)
    cte, heading, v_demand = project_on(
        original, trajectory["x"], trajectory["y"], trajectory["yaw"]
    )
    cte_e, heading_e = cte[evaluated], heading[evaluated]
    v_x = trajectory["v_x"][evaluated]
    tracked_cte = trajectory["cte"][evaluated]
    diverged = bool(
        trajectory.diverged
        or (cte_e.size and np.max(np.abs(cte_e)) > DIVERGENCE_THRESHOLD)
        or (tracked_cte.size and np.max(np.abs(tracked_cte)) > DIVERGENCE_THRESHOLD)
    )
    feasible = trajectory.info_series("feasible") if trajectory.info else np.zeros(0)
    iterations = trajectory.info_series("iterations") if trajectory.info else np.zeros(0)
    feasible = feasible[evaluated[: feasible.size]] if feasible.size else feasible
    iterations = iterations[evaluated[: iterations.size]] if iterations.size else iterations
    traverse = (
        float(trajectory.duration + (t[1] - t[0] if len(t) > 1 else 0.0))
        if trajectory.completed
        else math.nan
    )
    solve_median, solve_p95 = solve_time_stats(trajectory)
    row = {name: None for name in METRIC_COLUMNS}
    row.update(labels or {})
    row.update(
        {
            "diverged": diverged,
            "rms_cte": _rms(cte_e),
            "max_cte": float(np.max(np.abs(cte_e))) if cte_e.size else math.nan,
            "rms_cte_tracked": _rms(tracked_cte),
            "heading_rmse_deg": math.degrees(_rms(heading_e)),
            "rms_speed_error": _rms(v_x - v_demand[evaluated]),
            "rms_speed_error_reshaped": _rms(v_x - trajectory["speed_ref"][evaluated]),
            "feasibility_rate": float(np.nanmean(feasible))
            if np.any(np.isfinite(feasible))
            else math.nan,
            "mean_iters": float(np.nanmean(iterations))
            if np.any(np.isfinite(iterations))
            else math.nan,
            "traverse_time": traverse,
            "time_ratio_to_limit": traverse / minimum_time if minimum_time > 0 else math.nan,
            "solve_time_us_median": solve_median,
            "solve_time_us_p95": solve_p95,
        }
    )
    return row
