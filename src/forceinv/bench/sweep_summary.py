"""A sweep's summary: per controller / internal model / mode / assumed mu, the counts of
runs, diverged and failed runs and the means of the completed ones (``summary.json``,
``table.md``)."""

from __future__ import annotations

import json
import math
from pathlib import Path as FilePath

from forceinv.bench.metrics_file import format_value
from forceinv.files import atomic_write_text

GROUP_KEYS = ("controller", "internal_model", "mode", "mu_assumed")
MEAN_KEYS = (
    "rms_cte",
    "max_cte",
    "rms_cte_tracked",
    "heading_rmse_deg",
    "rms_speed_error",
    "rms_speed_error_reshaped",
    "feasibility_rate",
    "mean_iters",
    "time_ratio_to_limit",
    "step_time_us_median",
    "step_time_us_p95",
    "solve_time_us_median",
    "solve_time_us_p95",
)


def _mean(values) -> float:
    finite = [v for v in values if isinstance(v, float) and math.isfinite(v)]
    return sum(finite) / len(finite) if finite else math.nan


def summarize(rows: list[dict]) -> list[dict]:
    """One entry per (controller, internal model, mode, assumed mu): counts and
    non-diverged means.
    """
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        key = tuple(format_value(row.get(k)) for k in GROUP_KEYS)
        groups.setdefault(key, []).append(row)
    summary = []
    for key, members in groups.items():
        kept = [r for r in members if not r["diverged"] and r["completed"]]
        entry = dict(zip(GROUP_KEYS, key, strict=True))
        entry.update(
            {
                "n_runs": len(members),
                "n_diverged": sum(bool(r["diverged"]) for r in members),
                "n_failed": sum(not r["completed"] and not r["diverged"] for r in members),
                "n_completed": len(kept),
            }
        )
        for name in MEAN_KEYS:
            entry[f"mean_{name}"] = _mean([r[name] for r in kept])
        summary.append(entry)
    return summary


def write_summary(rows: list[dict], out_dir) -> dict:
    out = FilePath(out_dir)
    summary = summarize(rows)
    clean = json.loads(json.dumps(summary, default=str).replace("NaN", "null"))
    document = {"groups": clean, "n_runs": len(rows)}
    atomic_write_text(out / "summary.json", json.dumps(document, indent=2))
    atomic_write_text(out / "table.md", markdown_table(summary))
    return document


def markdown_table(summary: list[dict]) -> str:
    header = (
        "| controller | internal model | mode | mu | runs | diverged | failed | mean RMS CTE [m] "
        "| mean RMS CTE tracked [m] | mean RMS speed err. [m/s] | mean speed err. reshaped [m/s] "
        "| time ratio | step time median [us] | step time p95 [us] | solve time median [us] "
        "| solve time p95 [us] |"
    )
    lines = [header, "|" + "---|" * 16]
    for e in summary:
        cells = [
            e["controller"],
            e["internal_model"] or "-",
            e["mode"],
            "-" if e["mu_assumed"] in ("nan", "") else e["mu_assumed"],
            str(e["n_runs"]),
            str(e["n_diverged"]),
            str(e["n_failed"]),
        ]
        for name in (
            "rms_cte",
            "rms_cte_tracked",
            "rms_speed_error",
            "rms_speed_error_reshaped",
            "time_ratio_to_limit",
            "step_time_us_median",
            "step_time_us_p95",
            "solve_time_us_median",
            "solve_time_us_p95",
        ):
            value = e[f"mean_{name}"]
            digits = 0 if name.endswith(("_median", "_p95")) else 3
            cells.append("N/A" if not math.isfinite(value) else f"{value:.{digits}f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


__all__ = ["GROUP_KEYS", "MEAN_KEYS", "markdown_table", "summarize", "write_summary"]
