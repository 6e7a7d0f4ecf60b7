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
:mod:`.solvers_reference` holds the achievability reference.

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

from forceinv.bench.solvers_reference import (
    LOCAL_MINIMA,
    _least_squares,
    _Problem,
    reference_minimum,
)
from forceinv.bench.solvers_report import (
    print_report,
    write_figures,
    write_metrics_csv,
    write_summary,
)
from forceinv.errors import OptionError
from forceinv.inverse import METHODS, REASONS, Solver, Target, initial_input, solve
from forceinv.inverse.target import input_box, input_scale, resolve_model
from forceinv.params import load_preset
from forceinv.progress import Progress, is_quiet, set_quiet

MODEL_CHOICES = ("dynamic", "enhanced")
THESIS_TABLE5 = {"method": "Levenberg-Marquardt Scaled", "feasible_rate_percent": 39.44,
                 "iters_mean": 121.72, "iters_median": 9, "residual_median": 6.25,
                 "residual_mean": 6.16, "runtime_s": 0.0071}
SUMMARY_KEYS = ("solved_rate", "flagged_rate", "iters_mean", "iters_median", "residual_median",
                "residual_mean", "time_us_median", "time_us_p95")
AGREE_TOL = 1e-6
OPTIMAL_SHARE = 1e-3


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


def _parse_methods(text: str) -> list[str]:
    names = [name.strip() for name in str(text).split(",") if name.strip()]
    if not names:
        raise OptionError("--methods is empty; choose from " + ", ".join(METHODS))
    unknown = [name for name in names if name not in METHODS]
    if unknown:
        raise OptionError(f"unknown method(s) {', '.join(unknown)}; choose from "
                         f"{', '.join(METHODS)}")
    return list(dict.fromkeys(names))


def _validate(args) -> dict:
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
        "methods": _parse_methods(args.methods),
    }


# ----------------------------------------------------------------------------------------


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


def _rate(flags) -> float | None:
    flags = np.asarray(flags, bool)
    return float(flags.mean()) if flags.size else None


def _stat(values, fn) -> float | None:
    values = np.asarray(values, float)
    return float(fn(values)) if values.size else None


def _method_summary(rows, achievable, best_known) -> dict:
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
        "solved_rate": _rate(converged[achievable]),
        "flagged_rate": _rate(~converged[unach]),
        "iters_mean": _stat(iterations[achievable], np.mean),
        "iters_median": _stat(iterations[achievable], np.median),
        "residual_median": _stat(residual[achievable], np.median),
        "residual_mean": _stat(residual[achievable], np.mean),
        "time_us_median": _stat(times, np.median),
        "time_us_p95": _stat(times, lambda v: np.percentile(v, 95)),
        "time_us_median_achievable": _stat(times[achievable], np.median),
        "iters_mean_all": _stat(iterations, np.mean),
        "iters_median_all": _stat(iterations, np.median),
        "residual_median_all": _stat(residual, np.median),
        "residual_mean_all": _stat(residual, np.mean),
        "optimal_rate": _rate(close[unach]),
        "feasible_rate_all": _rate(converged),
        "reasons": reasons,
    }


def _scipy_reference(model, p, state, targets, y_stars, weights, achievable, reference_rows,
                     reference_name, tol, repeat, progress=None) -> dict:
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
        _tick(progress, len(times) - 1, len(targets), "scipy least_squares")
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
        "solved_rate": _rate(scipy_ok[achievable]),
        "flagged_rate": _rate(~scipy_ok[~achievable]),
        "solution_agreement_rate": _rate(same_solution[both]) if both.any() else None,
        "residual_agreement_rate": _rate(same_residual),
        "unachievable_no_worse_rate": _rate(no_worse[~achievable]),
        "max_abs_force_diff_N": float(np.abs(ours_u - solutions)[both, 0].max())
        if both.any() else None,
        "max_abs_steer_diff_rad": float(np.abs(ours_u - solutions)[both, 1].max())
        if both.any() else None,
        "time_us_median": scipy_time,
        "time_us_p95": float(np.percentile(times, 95)),
        "speed_ratio": scipy_time / ours_time if ours_time > 0 else None,
        "_solutions": solutions, "_residuals": residuals, "_times": times,
    }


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


PROGRESS_EVERY = 100
"""Demands between two progress updates (outside the timed calls)."""


def _tick(progress, k: int, n: int, note: str) -> None:
    """Report demand ``k`` (0-based) of ``n`` done, every PROGRESS_EVERY and at the end."""
    if progress is not None and ((k + 1) % PROGRESS_EVERY == 0 or k + 1 == n):
        progress.update(k + 1 - (k // PROGRESS_EVERY) * PROGRESS_EVERY, note=note)


def _time_one_shot(model, p, state, targets, reference, name, max_iter, tol, weights, repeat,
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
        _tick(progress, k, len(targets), f"{name}: solve()")
    # Mean CPU time of this thread per solve, over one more pass (unaffected by
    # preemption, unlike the wall times above).
    started_cpu = time.thread_time_ns()
    for target in targets:
        solve(model, p, state, target, method=name, max_iter=max_iter, tol=tol,
              weights=weights)
    return rows, (time.thread_time_ns() - started_cpu) / 1e3 / len(targets)


def _time_prepared(model, p, state, targets, achievable, name, max_iter, tol, weights,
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
        _tick(progress, k, len(targets), f"{name}: Solver.solve")
    batch = math.inf
    for _ in range(repeat):
        start = time.perf_counter_ns()
        solver.solve_batch(state, matrix)
        batch = min(batch, (time.perf_counter_ns() - start) / 1e3)
    return {"time_us_median_prepared": float(np.median(times)),
            "time_us_median_prepared_achievable": _stat(np.array(times)[achievable],
                                                        np.median),
            "time_us_mean_prepared": float(np.mean(times)),
            "time_us_per_demand_batch": batch / len(targets)}


def compute(args) -> SolversBench:
    """Run the benchmark's measurements (no file is written).

    Raises ``ValueError`` for bad options.
    """
    options = _validate(args)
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
        results[name], cpu_us[name] = _time_one_shot(model, p, state, targets, reference, name,
                                                     max_iter, tol, weights, repeat, progress)
        prepared[name] = _time_prepared(model, p, state, targets, achievable, name, max_iter,
                                        tol, weights, repeat, progress)

    best_known = reference.copy()
    for rows in results.values():
        best_known = np.minimum(best_known, [row["residual"] for row in rows])
    summary = {"methods": {name: {**_method_summary(rows, achievable, best_known),
                                  "cpu_us_mean": cpu_us[name], **prepared[name]}
                           for name, rows in results.items()},
               "n_achievable": int(achievable.sum()),
               "n_unachievable": int((~achievable).sum())}
    beaten = best_known < reference - np.maximum(tol, OPTIMAL_SHARE * reference)
    conflicts = int(np.sum(~achievable & (best_known <= tol)))
    reference_name = "lm_scaled" if "lm_scaled" in results else methods[0]
    scipy_rows = []
    if not args.no_scipy:
        ref = _scipy_reference(model, p, state, targets, y_stars, weights, achievable,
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
    bench.summary["figures"] = figures
    write_summary(out / "summary.json", bench.summary)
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


__all__ = ["LOCAL_MINIMA", "MODEL_CHOICES", "SUMMARY_KEYS", "THESIS_TABLE5", "SolversBench",
           "add_arguments", "compute", "main", "reference_minimum", "run"]


if __name__ == "__main__":
    sys.exit(main())
