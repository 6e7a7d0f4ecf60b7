"""``forceinv bench solvers``: the inverse update rules on random acceleration demands.

Reproduces the experiment behind thesis Figs. 14-15 / Table 5 (sec. 5.1):
from one fixed state (straight running at ``--speed``), demands
``(a_x, a_y)`` are drawn uniformly over a disc of radius ``--radius`` x mu g,
i.e. over *and beyond* the friction disc, and every method of Table 7 solves
each of them from the same start point (the tire-law guess, no warm start).

Achievability is decided independently of the solvers under test: the
forward model is evaluated on a dense grid over the input box, every demand
takes the best local minima of its residual over the grid (up to six; every
basin of the residual holds one) and those are polished with
``scipy.optimize.least_squares`` (bounded, exact model Jacobian).  The
smallest weighted residual found is the demand's *reference minimum*; a
demand is **achievable** when it is <= ``--tol``.  Demands whose nearest grid
node is farther than twice the largest residual change between neighbouring
grid nodes (plus tol) cannot be achievable and are not polished.

Metrics per method (``summary.json`` -> ``methods``):

* ``solved_rate``: share of achievable demands the method reports converged;
* ``flagged_rate``: share of unachievable demands it reports not converged
  (the iterative inverse must say so, Table 4);
* ``iters_mean``/``iters_median``, ``residual_median``/``residual_mean``:
  over achievable demands (``*_all`` variants: over every demand);
* ``time_us_median``/``time_us_p95``: wall time of one ``solve()`` call from
  Python and reading ``u`` and ``converged`` from its result (the fastest of
  ``--repeat`` calls of the same demand), over every
  demand (``time_us_median_achievable``: achievable demands only;
  ``cpu_us_mean``: this thread's CPU time per solve, mean over every demand);
* ``optimal_rate``: share of unachievable demands where the method's final
  residual is within 0.1 % (+ 1e-6) of the best residual known for the demand
  (reference or any method), i.e. it also found the best compromise;
* ``reasons``: how many demands ended with each ``InverseResult.reason``
  (in the order of :data:`forceinv.inverse.REASONS`, reasons that never
  occurred left out; printed as the reasons table, every reason a column).
  A stop short of tol inside the box reads ``saturated`` when the tires are
  at their friction limit and ``stalled`` when they are not.

* ``time_us_median_prepared`` (``_achievable``: achievable demands only) and
  ``time_us_mean_prepared``: the same timing through a prepared
  :class:`~forceinv.inverse.Solver` (``Solver.solve``), and
  ``time_us_per_demand_batch``: one ``Solver.solve_batch`` over every demand
  (fastest of ``--repeat``), divided by the number of demands (a mean: compare it with
  ``time_us_mean_prepared``).

``scipy_reference`` compares ``scipy.optimize.least_squares`` (trf, same
start, same bounds, exact Jacobian) with the reference method: solution
agreement on achievable demands (inputs within 1e-6 in scaled units),
residual agreement everywhere (within 1e-6), the share of unachievable
demands where the reference method's compromise is no worse than scipy's
(within 0.1 %), and the speed ratio of the median times.

Layout: :func:`compute` measures and returns a :class:`SolversBench`;
:mod:`.solvers_report` writes it (CSV, JSON, figures, printed tables);
:mod:`.solvers_reference` holds the achievability reference,
:mod:`.solvers_timing` the timed passes, :mod:`.solvers_stats` the
statistics and :mod:`.solvers_options` the options and their checks.

Progress (per stage: the reference, each method's two timings, scipy) goes to
stderr through :class:`forceinv.progress.Progress`; ``--quiet`` silences it.

Errors: bad options raise ``ValueError`` with a clear message from
:func:`run` (the CLI turns it into ``forceinv: error: ...`` and exit code 2;
``python -m forceinv.bench.solvers`` does the same).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from forceinv.bench.solvers_options import MODEL_CHOICES, add_arguments, validate_options
from forceinv.bench.solvers_reference import LOCAL_MINIMA, reference_minimum
from forceinv.bench.solvers_report import (
    print_report,
    write_figures,
    write_metrics_csv,
    write_summary,
)
from forceinv.bench.solvers_stats import AGREE_TOL, OPTIMAL_SHARE, method_summary
from forceinv.bench.solvers_timing import (
    PROGRESS_EVERY,
    scipy_reference,
    time_one_shot,
    time_prepared,
)
from forceinv.inverse import Target
from forceinv.inverse.target import resolve_model
from forceinv.params import load_preset
from forceinv.progress import Progress, is_quiet, set_quiet

THESIS_TABLE5 = {"method": "Levenberg-Marquardt Scaled", "feasible_rate_percent": 39.44,
                 "iters_mean": 121.72, "iters_median": 9, "residual_median": 6.25,
                 "residual_mean": 6.16, "runtime_s": 0.0071}
SUMMARY_KEYS = ("solved_rate", "flagged_rate", "iters_mean", "iters_median", "residual_median",
                "residual_mean", "time_us_median", "time_us_p95")


def _state(model, speed, lateral_velocity, yaw_rate):
    state = np.zeros(len(model.STATE))
    state[model.V_X] = speed
    state[model.V_Y] = lateral_velocity
    state[model.YAW_RATE] = yaw_rate
    return state


def _demands(n, seed, radius):
    rng = np.random.default_rng(seed)
    magnitude = radius * np.sqrt(rng.uniform(0.0, 1.0, n))
    angle = rng.uniform(-math.pi, math.pi, n)
    return magnitude * np.cos(angle), magnitude * np.sin(angle)


@dataclass
class SolversBench:
    """What :func:`compute` measured; the writers of :mod:`.solvers_report` take it as is.

    ``results`` maps each method to one row (dict) per demand; ``scipy_rows``
    holds the scipy comparison's rows (empty with ``--no-scipy``);
    ``summary`` is the content of ``summary.json`` (less ``figures``).
    """

    command: str
    out: Path
    grid: int
    a_x: np.ndarray
    a_y: np.ndarray
    yaw_accel: float
    demand_mu_g: np.ndarray
    reference: np.ndarray
    achievable: np.ndarray
    reference_seconds: float
    reference_name: str
    results: dict[str, list[dict]]
    summary: dict
    scipy_rows: list[dict] = field(default_factory=list)


def compute(args) -> SolversBench:
    """Run the benchmark's measurements (no file is written).

    Raises ``ValueError`` for bad options.
    """
    options = validate_options(args)
    params = load_preset(args.preset)  # ValueError for an unknown preset
    model = resolve_model(args.model)
    p = model.pack(params)
    methods = options["methods"]
    state = _state(model, options["speed"], options["lateral_velocity"], options["yaw_rate"])
    weights = (1.0, 1.0, options["yaw_weight"])
    tol = options["tol"]
    max_iter = int(args.max_iter)
    repeat = int(args.repeat)
    mu_g = params.mu * 9.81
    a_x, a_y = _demands(int(args.n), int(args.seed), options["radius"] * mu_g)
    yaw_accel = options["yaw_accel"]
    targets = [Target(float(x), float(y), yaw_accel) for x, y in zip(a_x, a_y, strict=True)]
    v_x, v_y, r = options["speed"], options["lateral_velocity"], options["yaw_rate"]
    y_stars = np.column_stack([a_x + r * v_y, a_y - r * v_x, np.full(len(a_x), yaw_accel)])
    command = "forceinv bench solvers " + " ".join(
        f"--{k.replace('_', '-')} {v}" for k, v in (
            ("preset", args.preset), ("model", args.model), ("speed", v_x), ("n", args.n),
            ("seed", args.seed), ("yaw_weight", options["yaw_weight"]),
            ("max_iter", max_iter), ("tol", tol)))

    n = len(targets)
    progress = Progress(n * (1 + 2 * len(methods) + (0 if args.no_scipy else 1)),
                        "bench solvers", unit="demand")
    started = time.perf_counter()
    reference, reference_u, reference_info = reference_minimum(model, p, state, y_stars, weights,
                                                               int(args.grid))
    achievable = reference <= tol
    reference_seconds = time.perf_counter() - started
    progress.update(n, note="achievability reference")

    results: dict[str, list[dict]] = {}
    cpu_us: dict[str, float] = {}
    prepared: dict[str, dict] = {}
    for name in methods:
        results[name], cpu_us[name] = time_one_shot(model, p, state, targets, reference, name,
                                                    max_iter, tol, weights, repeat, progress)
        prepared[name] = time_prepared(model, p, state, targets, achievable, name, max_iter,
                                       tol, weights, repeat, progress)

    best_known = reference.copy()
    for rows in results.values():
        best_known = np.minimum(best_known, [row["residual"] for row in rows])
    summary = {"methods": {name: {**method_summary(rows, achievable, best_known),
                                  "cpu_us_mean": cpu_us[name], **prepared[name]}
                           for name, rows in results.items()},
               "n_achievable": int(achievable.sum()),
               "n_unachievable": int((~achievable).sum())}
    beaten = best_known < reference - np.maximum(tol, OPTIMAL_SHARE * reference)
    conflicts = int(np.sum(~achievable & (best_known <= tol)))
    reference_name = "lm_scaled" if "lm_scaled" in results else methods[0]
    scipy_rows = []
    if not args.no_scipy:
        ref = scipy_reference(model, p, state, targets, y_stars, weights, achievable,
                              results[reference_name], reference_name, tol, repeat, progress)
        solutions = ref.pop("_solutions")
        residuals = ref.pop("_residuals")
        times = ref.pop("_times")
        summary["scipy_reference"] = ref
        for k in range(len(targets)):
            scipy_rows.append({"index": k, "method": "scipy_least_squares",
                               "converged": bool(residuals[k] <= tol),
                               "reason": "converged" if residuals[k] <= tol else "not_converged",
                               "residual": float(residuals[k]), "iterations": "",
                               "time_us": times[k], "u": tuple(solutions[k]),
                               "friction_usage": "", "friction_ellipse_ok": "",
                               "reference_residual": float(reference[k])})
    summary["reference"] = {**reference_info, "seconds": reference_seconds,
                            "n_reference_beaten_by_a_method": int(beaten.sum()),
                            "n_unachievable_solved_by_a_method": conflicts,
                            "definition": "achievable = reference minimum weighted residual "
                                          "<= tol (grid over the input box + polished "
                                          "least_squares multi-start)"}
    summary["config"] = {
        "preset": args.preset, "model": args.model, "speed": v_x, "lateral_velocity": v_y,
        "yaw_rate": r, "n": int(args.n), "seed": int(args.seed), "methods": methods,
        "weights": list(weights), "yaw_accel": yaw_accel, "radius_mu_g": options["radius"],
        "max_iter": max_iter, "tol": tol, "start": "tire-law guess (no warm start)",
        "repeat": repeat,
        "box": {"drive_force_N": [float(-params.mu * params.mass * 9.81),
                                  float(params.mu * params.mass * 9.81)],
                "steer_rad": [-params.steer_max, params.steer_max]},
        "definitions": "solved_rate: converged on achievable demands; flagged_rate: not "
                       "converged on unachievable ones; iters_*/residual_*: achievable "
                       "demands (*_all: every demand); time_us_*: one solve() call from Python, "
                       "every demand",
        "command": command,
        "thesis_table5_lm_scaled": THESIS_TABLE5,
    }
    progress.close()
    return SolversBench(command=command, out=Path(args.out), grid=int(args.grid), a_x=a_x,
                        a_y=a_y, yaw_accel=yaw_accel, demand_mu_g=np.hypot(a_x, a_y) / mu_g,
                        reference=reference, achievable=achievable,
                        reference_seconds=reference_seconds, reference_name=reference_name,
                        results=results, summary=summary, scipy_rows=scipy_rows)


def run(args) -> int:
    """Run the benchmark and write its outputs; returns 0.  Bad options raise ``ValueError``.

    Progress goes to stderr (:class:`~forceinv.progress.Progress`) unless ``args.quiet``.
    """
    quiet_before = is_quiet()
    if getattr(args, "quiet", False):
        set_quiet(True)
    try:
        bench = compute(args)
    finally:
        set_quiet(quiet_before)
    out = bench.out
    out.mkdir(parents=True, exist_ok=True)
    write_metrics_csv(out / "metrics.csv", bench)
    figures = []
    if not args.no_figures:
        figures = write_figures(out, bench.demand_mu_g, bench.reference, bench.results,
                                bench.achievable, bench.command)
    write_summary(out / "summary.json", {**bench.summary, "figures": figures})
    print_report(bench, figures)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="forceinv bench solvers",
                                     description=__doc__.split("\n\n")[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except ValueError as exc:
        print(f"forceinv: error: {exc}", file=sys.stderr)
        return 2


__all__ = ["AGREE_TOL", "LOCAL_MINIMA", "MODEL_CHOICES", "OPTIMAL_SHARE", "PROGRESS_EVERY",
           "SUMMARY_KEYS", "THESIS_TABLE5", "SolversBench", "add_arguments", "compute", "main",
           "reference_minimum", "run"]


if __name__ == "__main__":
    sys.exit(main())
