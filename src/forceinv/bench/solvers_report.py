"""Writers of ``forceinv bench solvers``: ``metrics.csv``, ``summary.json``, the two
figures and the printed tables, all from the result of
:func:`forceinv.bench.solvers.compute` (file names, CSV columns and JSON keys
are fixed: tools outside rely on them).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from forceinv.files import atomic_write, atomic_write_text
from forceinv.inverse import REASONS

CSV_FIELDS = ["index", "a_x", "a_y", "yaw_accel", "demand_mu_g", "achievable",
              "reference_residual", "method", "reason", "converged", "flagged", "residual",
              "iterations", "time_us", "drive_force", "steer", "friction_usage",
              "friction_ellipse_ok"]
"""Columns of ``metrics.csv``, in order."""


def _fmt(value, spec, scale=1.0):
    if value is None:
        width = spec.split(".")[0]
        return format("-", ">" + width) if width else "-"
    return format(value * scale, spec)


def method_table(summary: dict) -> str:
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


def reasons_table(summary: dict) -> str:
    """Per method, how many demands ended with each ``InverseResult.reason`` (one column
    per name of :data:`forceinv.inverse.REASONS`, then any other name that occurred)."""
    seen = {name for m in summary["methods"].values() for name in m.get("reasons", {})}
    names = list(REASONS) + sorted(seen - set(REASONS))
    widths = [max(len(name), 5) for name in names]
    header = f"{'reasons':<13} " + " ".join(f"{n:>{w}}" for n, w in zip(names, widths,
                                                                          strict=True))
    lines = [header, "-" * len(header)]
    for name, m in summary["methods"].items():
        counts = m.get("reasons", {})
        lines.append(f"{name:<13} " + " ".join(f"{counts.get(n, 0):>{w}d}"
                                               for n, w in zip(names, widths, strict=True)))
    return "\n".join(lines)


def write_figures(out: Path, demand_g, reference, results, achievable,
                  command: str) -> list[str]:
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
    with atomic_write(path, "wb") as handle:
        fig.savefig(handle, format=Path(path).suffix.lstrip(".") or "png", dpi=120)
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
    with atomic_write(path, "wb") as handle:
        fig.savefig(handle, format=Path(path).suffix.lstrip(".") or "png", dpi=120)
    written.append(path.name)
    return written

def prepared_table(summary: dict) -> str:
    """The prepared-Solver timings [us]: one ``Solver.solve`` from Python (median and mean
    over the demands) and ``solve_batch`` per demand (a mean), next to the one-shot
    ``solve()`` median."""
    header = (f"{'method':<13} {'solve()_med':>11} {'Solver_med':>10} {'ratio':>6} "
              f"{'Solver_mean':>11} {'batch_mean':>10}")
    lines = [header, "-" * len(header)]
    for name, m in summary["methods"].items():
        one_shot = m.get("time_us_median")
        prepared = m.get("time_us_median_prepared")
        ratio = one_shot / prepared if one_shot and prepared else None
        lines.append(f"{name:<13} {_fmt(one_shot, '11.2f')} {_fmt(prepared, '10.2f')} "
                     f"{_fmt(ratio, '6.2f')} {_fmt(m.get('time_us_mean_prepared'), '11.2f')} "
                     f"{_fmt(m.get('time_us_per_demand_batch'), '10.3f')}")
    return "\n".join(lines)


def write_metrics_csv(path: Path, bench) -> None:
    """One row per (method, demand), the scipy rows last (columns :data:`CSV_FIELDS`)."""
    demand_g = bench.demand_mu_g
    with atomic_write(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=CSV_FIELDS)
        writer.writeheader()
        for rows in list(bench.results.values()) + [bench.scipy_rows]:
            for row in rows:
                k = row["index"]
                writer.writerow({
                    "index": k, "a_x": f"{bench.a_x[k]:.6g}", "a_y": f"{bench.a_y[k]:.6g}",
                    "yaw_accel": bench.yaw_accel, "demand_mu_g": f"{demand_g[k]:.6g}",
                    "achievable": bool(bench.achievable[k]),
                    "reference_residual": f"{bench.reference[k]:.6g}", "method": row["method"],
                    "reason": row["reason"], "converged": row["converged"],
                    "flagged": not row["converged"], "residual": f"{row['residual']:.6g}",
                    "iterations": row["iterations"], "time_us": f"{row['time_us']:.3f}",
                    "drive_force": f"{row['u'][0]:.9g}", "steer": f"{row['u'][1]:.9g}",
                    "friction_usage": (f"{row['friction_usage']:.6g}"
                                       if row["friction_usage"] != "" else ""),
                    "friction_ellipse_ok": row["friction_ellipse_ok"]})


def write_summary(path: Path, summary: dict) -> None:
    atomic_write_text(path, json.dumps(summary, indent=2, default=_json_default))


def print_report(bench, figures: list[str]) -> None:
    """The command, the method and reasons tables, the scipy comparison, the
    prepared-Solver table."""
    summary = bench.summary
    out = bench.out
    print(f"{bench.command}\n{summary['n_achievable']} achievable / "
          f"{summary['n_unachievable']} unachievable demands (reference: grid "
          f"{bench.grid}^2 + polish, {bench.reference_seconds:.1f} s)")
    print(method_table(summary))
    print(reasons_table(summary))
    if summary["n_achievable"] == 0:
        print("no demand is achievable within --tol at this state (with a weighted yaw "
              "channel the three equations rarely have an exact solution); pass the thesis' "
              "feasibility threshold rho_max as --tol to count near-solutions as achievable")
    if "scipy_reference" in summary:
        ref = summary["scipy_reference"]
        print(f"scipy least_squares vs {bench.reference_name}: solved "
              f"{_fmt(ref['solved_rate'], '.2f', 100)} %, same solution "
              f"{_fmt(ref['solution_agreement_rate'], '.2f', 100)} % (max |dF| "
              f"{_fmt(ref['max_abs_force_diff_N'], '.2e')} N, max |d delta| "
              f"{_fmt(ref['max_abs_steer_diff_rad'], '.2e')} rad), same residual "
              f"{_fmt(ref['residual_agreement_rate'], '.2f', 100)} % (unachievable: no worse "
              f"than scipy {_fmt(ref['unachievable_no_worse_rate'], '.2f', 100)} %), median "
              f"{_fmt(ref['time_us_median'], '.1f')} us = "
              f"{_fmt(ref['speed_ratio'], '.0f')} x slower")
    print("prepared inverse.Solver [us]: one Solver.solve from Python reading u and converged "
          "(median, mean over the demands); Solver.solve_batch (all demands in one call) per "
          "demand:")
    print(prepared_table(summary))
    print(f"wrote {out / 'metrics.csv'}, {out / 'summary.json'}"
          + "".join(f", {out / f}" for f in figures))


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
