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
  (reference or any method), i.e. it also found the best compromise.

``scipy_reference`` compares ``scipy.optimize.least_squares`` (trf, same
start, same bounds, exact Jacobian) with the reference method: solution
agreement on achievable demands (inputs within 1e-6 in scaled units),
residual agreement everywhere (within 1e-6), the share of unachievable
demands where the reference method's compromise is no worse than scipy's
(within 0.1 %), and the speed ratio of the median times.

Errors: bad options raise ``ValueError`` with a clear message from
:func:`run` (the CLI turns it into ``forceinv: error: ...`` and exit code 2;
``python -m forceinv.bench.solvers`` does the same).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

from forceinv.inverse import METHODS, Target, initial_input, solve
from forceinv.inverse.target import input_box, input_scale, resolve_model
from forceinv.params import load_preset
from forceinv.vehicle import planar

MODEL_CHOICES = ("dynamic", "enhanced")
THESIS_TABLE5 = {"method": "Levenberg-Marquardt Scaled", "feasible_rate_percent": 39.44,
                 "iters_mean": 121.72, "iters_median": 9, "residual_median": 6.25,
                 "residual_mean": 6.16, "runtime_s": 0.0071}
SUMMARY_KEYS = ("solved_rate", "flagged_rate", "iters_mean", "iters_median", "residual_median",
                "residual_mean", "time_us_median", "time_us_p95")
AGREE_TOL = 1e-6
OPTIMAL_SHARE = 1e-3
LOCAL_MINIMA = 6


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


def _parse_methods(text: str) -> list[str]:
    names = [name.strip() for name in str(text).split(",") if name.strip()]
    if not names:
        raise ValueError("--methods is empty; choose from " + ", ".join(METHODS))
    unknown = [name for name in names if name not in METHODS]
    if unknown:
        raise ValueError(f"unknown method(s) {', '.join(unknown)}; choose from "
                         f"{', '.join(METHODS)}")
    return list(dict.fromkeys(names))


def _validate(args) -> dict:
    def number(name, value, ok, requirement):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"--{name} must be a number, got {value!r}") from None
        if not math.isfinite(value) or not ok(value):
            raise ValueError(f"--{name} {requirement}, got {value!r}")
        return value

    if isinstance(args.n, bool) or not isinstance(args.n, (int, np.integer)) or args.n <= 0:
        raise ValueError(f"--n must be a positive integer, got {args.n!r}")
    if isinstance(args.max_iter, bool) or not isinstance(args.max_iter, (int, np.integer)) \
            or args.max_iter < 1:
        raise ValueError(f"--max-iter must be a positive integer, got {args.max_iter!r}")
    if isinstance(args.repeat, bool) or not isinstance(args.repeat, (int, np.integer)) \
            or args.repeat < 1:
        raise ValueError(f"--repeat must be a positive integer, got {args.repeat!r}")
    if not isinstance(args.grid, (int, np.integer)) or args.grid < 11:
        raise ValueError(f"--grid must be an integer >= 11, got {args.grid!r}")
    if args.model not in MODEL_CHOICES:
        raise ValueError(f"unknown model {args.model!r}; choose one of {', '.join(MODEL_CHOICES)}")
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
# Achievability reference (independent of the solvers under test)


@njit(cache=True)
def _grid_accelerations(response, state, p, forces, steers, out):
    """out[i * n_steer + j] = y_hat(forces[i], steers[j]) (first three response rows)."""
    n_steer = steers.shape[0]
    for i in range(forces.shape[0]):
        for j in range(n_steer):
            r = response(state, forces[i], steers[j], p)
            k = i * n_steer + j
            out[k, 0] = r[0]
            out[k, 1] = r[1]
            out[k, 2] = r[2]


@njit(cache=True)
def _local_minima(grid, n_force, n_steer, targets, weights, keep, best_value, best_index):
    """Per target, the ``keep`` best local minima of the weighted residual over the grid.

    A node is a local minimum when no 4-neighbour is smaller; every basin of
    the residual contains one (up to the grid resolution), so polishing them
    all is a multi-start global search.  Unused slots hold (inf, -1).
    """
    distance = np.empty(n_force * n_steer)
    for t in range(targets.shape[0]):
        for g in range(grid.shape[0]):
            d0 = grid[g, 0] - targets[t, 0]
            d1 = grid[g, 1] - targets[t, 1]
            d2 = grid[g, 2] - targets[t, 2]
            distance[g] = math.sqrt(weights[0] * d0 * d0 + weights[1] * d1 * d1
                                    + weights[2] * d2 * d2)
        for k in range(keep):
            best_value[t, k] = np.inf
            best_index[t, k] = -1
        for i in range(n_force):
            for j in range(n_steer):
                g = i * n_steer + j
                value = distance[g]
                if ((i > 0 and distance[g - n_steer] < value)
                        or (i < n_force - 1 and distance[g + n_steer] < value)
                        or (j > 0 and distance[g - 1] < value)
                        or (j < n_steer - 1 and distance[g + 1] < value)):
                    continue
                if value >= best_value[t, keep - 1]:
                    continue
                k = keep - 1
                while k > 0 and best_value[t, k - 1] > value:
                    best_value[t, k] = best_value[t, k - 1]
                    best_index[t, k] = best_index[t, k - 1]
                    k -= 1
                best_value[t, k] = value
                best_index[t, k] = g


class _Problem:
    """The weighted, scaled least-squares residual of one demand, for scipy."""

    def __init__(self, model, p, state, y_star, weights, scale):
        self.model = model
        self.p = p
        self.state = state
        self.y_star = np.asarray(y_star, float)
        self.root_w = np.sqrt(np.asarray(weights, float))
        self.scale = np.asarray(scale, float)

    def _response(self, z):
        u = z * self.scale
        return self.model.response_packed(self.state, float(u[0]), float(u[1]), self.p)

    def fun(self, z):
        r = self._response(z)
        return self.root_w * (r[:3] - self.y_star)

    def jac(self, z):
        r = self._response(z)
        j = np.array([[r[planar.R_DVX_DF], r[planar.R_DVX_DSTEER]],
                      [r[planar.R_DVY_DF], r[planar.R_DVY_DSTEER]],
                      [r[planar.R_DR_DF], r[planar.R_DR_DSTEER]]])
        return self.root_w[:, None] * j * self.scale[None, :]


def _least_squares(problem, z0, lower, upper):
    from scipy.optimize import least_squares

    z0 = np.clip(z0, lower, upper)
    fit = least_squares(problem.fun, z0, jac=problem.jac, bounds=(lower, upper), method="trf",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200)
    return fit.x, float(np.sqrt(np.sum(fit.fun ** 2)))


def reference_minimum(model, p, state, y_stars, weights, grid_size):
    """Reference minimum weighted residual per demand (grid + polished multi-start)."""
    lower, upper = input_box(model, p)
    scale = input_scale(model, p)
    forces = np.linspace(lower[0], upper[0], grid_size)
    steers = np.linspace(lower[1], upper[1], grid_size)
    grid = np.empty((grid_size * grid_size, 3))
    _grid_accelerations(model.response_packed, state, p, forces, steers, grid)
    force_of = np.repeat(forces, grid_size)
    steer_of = np.tile(steers, grid_size)
    w = np.asarray(weights, float)
    # Largest residual change between neighbouring nodes: a bound on the grid's resolution.
    cube = grid.reshape(grid_size, grid_size, 3)
    root_w = np.sqrt(w)
    step_f = np.sqrt(np.sum((np.diff(cube, axis=0) * root_w) ** 2, axis=2)).max()
    step_s = np.sqrt(np.sum((np.diff(cube, axis=1) * root_w) ** 2, axis=2)).max()
    resolution = float(step_f + step_s)
    best_value = np.empty((len(y_stars), LOCAL_MINIMA))
    best_index = np.empty((len(y_stars), LOCAL_MINIMA), dtype=np.int64)
    _local_minima(grid, grid_size, grid_size, np.ascontiguousarray(y_stars), w, LOCAL_MINIMA,
                  best_value, best_index)
    minimum = best_value[:, 0].copy()
    arg = np.empty((len(y_stars), 2))
    lower_z, upper_z = lower / scale, upper / scale
    polished = 0
    for t, y_star in enumerate(y_stars):
        g = best_index[t, 0]
        arg[t] = force_of[g], steer_of[g]
        if minimum[t] > 2.0 * resolution + 1e-6:
            continue  # no point of the box can come within tol of this demand
        problem = _Problem(model, p, state, y_star, w, scale)
        for k in range(LOCAL_MINIMA):
            if best_index[t, k] < 0 or best_value[t, k] > best_value[t, 0] + 2.0 * resolution:
                continue
            g = best_index[t, k]
            z, value = _least_squares(problem, np.array([force_of[g], steer_of[g]]) / scale,
                                      lower_z, upper_z)
            polished += 1
            if value < minimum[t]:
                minimum[t] = value
                arg[t] = z * scale
    return minimum, arg, {"grid": grid_size, "resolution": resolution, "n_polished": polished}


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
    reference = np.array([r["reference_residual"] for r in rows], float)
    unach = ~achievable
    reasons: dict[str, int] = {}
    for r in rows:
        reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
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


def _fmt(value, spec, scale=1.0):
    if value is None:
        width = spec.split(".")[0]
        return format("-", ">" + width) if width else "-"
    return format(value * scale, spec)


def _table(summary: dict) -> str:
    header = (f"{'method':<13} {'solved%':>8} {'flagged%':>9} {'it_mean':>8} {'it_med':>7} "
              f"{'res_med':>9} {'res_mean':>9} {'t_med_us':>9} {'t_p95_us':>9} {'cpu_us':>7}")
    lines = [header, "-" * len(header)]
    for name, m in summary["methods"].items():
        lines.append(f"{name:<13} {_fmt(m['solved_rate'], '8.2f', 100)} "
                     f"{_fmt(m['flagged_rate'], '9.2f', 100)} {_fmt(m['iters_mean'], '8.2f')} "
                     f"{_fmt(m['iters_median'], '7.1f')} {_fmt(m['residual_median'], '9.2e')} "
                     f"{_fmt(m['residual_mean'], '9.2e')} {_fmt(m['time_us_median'], '9.2f')} "
                     f"{_fmt(m['time_us_p95'], '9.2f')} {_fmt(m.get('cpu_us_mean'), '7.2f')}")
    return "\n".join(lines)


def _figures(out: Path, demand_g, reference, results, achievable, command: str) -> list[str]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    written = []
    floor = 1e-14
    bins = np.linspace(0.0, max(float(demand_g.max()), 1e-9), 21)
    centers = 0.5 * (bins[1:] + bins[:-1])
    which = np.clip(np.digitize(demand_g, bins) - 1, 0, len(centers) - 1)

    fig = Figure(figsize=(8, 5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for name, rows in results.items():
        residual = np.maximum([r["residual"] for r in rows], floor)
        envelope = [residual[which == b].max() if np.any(which == b) else np.nan
                    for b in range(len(centers))]
        median = [np.median(residual[which == b]) if np.any(which == b) else np.nan
                  for b in range(len(centers))]
        line, = ax.semilogy(centers, envelope, label=name)
        ax.semilogy(centers, median, linestyle=":", color=line.get_color())
    ref = np.maximum(reference, floor)
    ax.semilogy(centers, [np.median(ref[which == b]) if np.any(which == b) else np.nan
                          for b in range(len(centers))], "k--", linewidth=2,
                label="reference minimum (median)")
    ax.axvline(1.0, color="grey", linewidth=0.8)
    ax.set_xlabel("demanded |a| / (mu g)")
    ax.set_ylabel("final weighted residual [m/s^2] (solid: max, dotted: median)")
    ax.set_title("Residual envelope vs demanded acceleration", fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    path = out / "residual_envelope.png"
    fig.savefig(path, dpi=120)
    written.append(path.name)

    fig = Figure(figsize=(8, 5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 2, 1)
    names = list(results)
    data = [np.array([r["iterations"] for r in results[n]])[achievable] for n in names]
    ax.boxplot([d if d.size else [0] for d in data], showfliers=True)
    ax.set_xticks(range(1, len(names) + 1), names, rotation=60, fontsize=7)
    ax.set_yscale("symlog", linthresh=10)
    ax.set_ylim(bottom=0)
    ax.set_ylabel("iterations (achievable demands)")
    ax2 = fig.add_subplot(1, 2, 2)
    solved = [np.mean(np.array([r["converged"] for r in results[n]])[achievable])
              if achievable.any() else 0.0 for n in names]
    flagged = [np.mean(~np.array([r["converged"] for r in results[n]])[~achievable])
               if (~achievable).any() else 0.0 for n in names]
    x = np.arange(len(names))
    ax2.bar(x - 0.2, np.array(solved) * 100, width=0.4, label="solved (achievable)")
    ax2.bar(x + 0.2, np.array(flagged) * 100, width=0.4, label="flagged (unachievable)")
    ax2.set_xticks(x, names, rotation=60, fontsize=7)
    ax2.set_ylabel("%")
    ax2.legend(fontsize=7)
    fig.suptitle("Iteration distribution and feasibility", fontsize=10)
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout(rect=(0, 0.02, 1, 0.97))
    path = out / "iterations.png"
    fig.savefig(path, dpi=120)
    written.append(path.name)
    return written


def _scipy_reference(model, p, state, targets, y_stars, weights, achievable, reference_rows,
                     reference_name, tol, repeat) -> dict:
    lower, upper = input_box(model, p)
    scale = input_scale(model, p)
    lower_z, upper_z = lower / scale, upper / scale
    times, solutions, residuals = [], [], []
    for target, y_star in zip(targets, y_stars):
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


def run(args) -> int:
    """Run the benchmark; returns 0.  Bad options raise ``ValueError``."""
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
    targets = [Target(float(x), float(y), yaw_accel) for x, y in zip(a_x, a_y)]
    v_x, v_y, r = options["speed"], options["lateral_velocity"], options["yaw_rate"]
    y_stars = np.column_stack([a_x + r * v_y, a_y - r * v_x, np.full(len(a_x), yaw_accel)])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    command = "forceinv bench solvers " + " ".join(
        f"--{k.replace('_', '-')} {v}" for k, v in (
            ("preset", args.preset), ("model", args.model), ("speed", v_x), ("n", args.n),
            ("seed", args.seed), ("yaw_weight", options["yaw_weight"]),
            ("max_iter", max_iter), ("tol", tol)))

    started = time.perf_counter()
    reference, reference_u, reference_info = reference_minimum(model, p, state, y_stars, weights,
                                                               int(args.grid))
    achievable = reference <= tol
    reference_seconds = time.perf_counter() - started

    results: dict[str, list[dict]] = {}
    cpu_us: dict[str, float] = {}
    for name in methods:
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
        # Mean CPU time of this thread per solve, over one more pass (unaffected by
        # preemption, unlike the wall times above).
        started_cpu = time.thread_time_ns()
        for target in targets:
            solve(model, p, state, target, method=name, max_iter=max_iter, tol=tol,
                  weights=weights)
        cpu_us[name] = (time.thread_time_ns() - started_cpu) / 1e3 / len(targets)
        results[name] = rows

    best_known = reference.copy()
    for rows in results.values():
        best_known = np.minimum(best_known, [row["residual"] for row in rows])
    summary = {"methods": {name: {**_method_summary(rows, achievable, best_known),
                                  "cpu_us_mean": cpu_us[name]}
                           for name, rows in results.items()},
               "n_achievable": int(achievable.sum()),
               "n_unachievable": int((~achievable).sum())}
    beaten = best_known < reference - np.maximum(tol, OPTIMAL_SHARE * reference)
    conflicts = int(np.sum(~achievable & (best_known <= tol)))
    reference_name = "lm_scaled" if "lm_scaled" in results else methods[0]
    scipy_rows = []
    if not args.no_scipy:
        ref = _scipy_reference(model, p, state, targets, y_stars, weights, achievable,
                               results[reference_name], reference_name, tol, repeat)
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

    fields = ["index", "a_x", "a_y", "yaw_accel", "demand_mu_g", "achievable",
              "reference_residual", "method", "reason", "converged", "flagged", "residual",
              "iterations", "time_us", "drive_force", "steer", "friction_usage",
              "friction_ellipse_ok"]
    demand_g = np.hypot(a_x, a_y) / mu_g
    with open(out / "metrics.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        for rows in list(results.values()) + [scipy_rows]:
            for row in rows:
                k = row["index"]
                writer.writerow({
                    "index": k, "a_x": f"{a_x[k]:.6g}", "a_y": f"{a_y[k]:.6g}",
                    "yaw_accel": yaw_accel, "demand_mu_g": f"{demand_g[k]:.6g}",
                    "achievable": bool(achievable[k]),
                    "reference_residual": f"{reference[k]:.6g}", "method": row["method"],
                    "reason": row["reason"], "converged": row["converged"],
                    "flagged": not row["converged"], "residual": f"{row['residual']:.6g}",
                    "iterations": row["iterations"], "time_us": f"{row['time_us']:.3f}",
                    "drive_force": f"{row['u'][0]:.9g}", "steer": f"{row['u'][1]:.9g}",
                    "friction_usage": (f"{row['friction_usage']:.6g}"
                                       if row["friction_usage"] != "" else ""),
                    "friction_ellipse_ok": row["friction_ellipse_ok"]})
    figures = []
    if not args.no_figures:
        figures = _figures(out, demand_g, reference, results, achievable, command)
    summary["figures"] = figures
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))

    print(f"{command}\n{summary['n_achievable']} achievable / {summary['n_unachievable']} "
          f"unachievable demands (reference: grid {args.grid}^2 + polish, "
          f"{reference_seconds:.1f} s)")
    print(_table(summary))
    if summary["n_achievable"] == 0:
        print("no demand is achievable within --tol at this state (with a weighted yaw "
              "channel the three equations rarely have an exact solution); pass the thesis' "
              "feasibility threshold rho_max as --tol to count near-solutions as achievable")
    if "scipy_reference" in summary:
        ref = summary["scipy_reference"]
        print(f"scipy least_squares vs {reference_name}: solved "
              f"{_fmt(ref['solved_rate'], '.2f', 100)} %, same solution "
              f"{_fmt(ref['solution_agreement_rate'], '.2f', 100)} % (max |dF| "
              f"{_fmt(ref['max_abs_force_diff_N'], '.2e')} N, max |d delta| "
              f"{_fmt(ref['max_abs_steer_diff_rad'], '.2e')} rad), same residual "
              f"{_fmt(ref['residual_agreement_rate'], '.2f', 100)} % (unachievable: no worse "
              f"than scipy {_fmt(ref['unachievable_no_worse_rate'], '.2f', 100)} %), median "
              f"{_fmt(ref['time_us_median'], '.1f')} us = "
              f"{_fmt(ref['speed_ratio'], '.0f')} x slower")
    print(f"wrote {out / 'metrics.csv'}, {out / 'summary.json'}"
          + "".join(f", {out / f}" for f in figures))
    return 0


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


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


if __name__ == "__main__":
    sys.exit(main())
