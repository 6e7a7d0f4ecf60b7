"""The circuits suite's tables: one row per circuit and controller, and a per-controller summary.

Written by ``forceinv bench circuits`` as ``circuits.md`` beside the other
results and embedded in the HTML report.  A diverged lap shows where it left
the path (|e| > 2 m) instead of its means; RMS speed error is against the
front end's achievable profile.
"""

from __future__ import annotations

import math
from pathlib import Path as FilePath

from forceinv import paths
from forceinv.files import atomic_write_text

__all__ = ["circuit_label", "circuit_rows", "circuits_table", "is_circuit_path",
           "write_circuits_table"]


def is_circuit_path(path: str) -> bool:
    """True for a bundled or synthetic circuit's name and for a track file (``.csv``)."""
    return paths.is_circuit(path) or str(path).lower().endswith(".csv")


def circuit_label(path: str) -> str:
    """The circuit's name: a bundled or synthetic circuit's own, a track file's stem."""
    if paths.is_circuit(path) and not FilePath(path).exists():
        return path
    return FilePath(path).stem if str(path).lower().endswith(".csv") else path


def circuit_rows(rows: list[dict]) -> list[dict]:
    """The rows of a sweep that ran on circuits (bundled, synthetic or track files)."""
    return [r for r in rows if is_circuit_path(r["path"])]


def _number(value, digits: int) -> str:
    if not (isinstance(value, float) and math.isfinite(value)):
        return "N/A"
    return f"{value:.{digits}f}"


def _outcome(row: dict) -> str:
    if row["diverged"]:
        return "diverged"
    if not row["completed"]:
        return str(row.get("stop_reason") or "failed")
    return "lap"


def circuits_table(rows: list[dict]) -> str:
    """Markdown: per (circuit, controller) the outcome, RMS/max CTE, lap time, ratio, speed error;
    then per controller the divergences and the mean RMS CTE of the completed laps."""
    rows = circuit_rows(rows)
    lines = ["| circuit | controller | internal model | mode | result | RMS CTE [m] | max CTE [m] "
             "| lap time [s] | / point-mass bound | RMS speed error [m/s] |",
             "|" + "---|" * 10]
    for row in sorted(rows, key=lambda r: (circuit_label(r["path"]), r["mode"])):
        done = not row["diverged"] and row["completed"]
        lines.append("| " + " | ".join([
            circuit_label(row["path"]), row["controller"], row["internal_model"] or "-",
            row["mode"], _outcome(row),
            _number(row["rms_cte"], 3) if done else "-",
            _number(row["max_cte"], 3) if done else "-",
            _number(row["traverse_time"], 1), _number(row["time_ratio_to_limit"], 3),
            _number(row["rms_speed_error_reshaped"], 3) if done else "-",
        ]) + " |")
    lines += ["", "| controller | internal model | mode | laps | diverged | failed "
              "| mean RMS CTE [m] | worst RMS CTE [m] | mean ratio to the bound |",
              "|" + "---|" * 9]
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault((row["controller"], row["internal_model"] or "-", row["mode"]),
                          []).append(row)
    for (controller, model, mode), members in groups.items():
        done = [r for r in members if not r["diverged"] and r["completed"]]
        diverged = sum(bool(r["diverged"]) for r in members)
        rms = [r["rms_cte"] for r in done if math.isfinite(r["rms_cte"])]
        ratio = [r["time_ratio_to_limit"] for r in done
                 if math.isfinite(r["time_ratio_to_limit"])]
        lines.append("| " + " | ".join([
            controller, model, mode, str(len(members)), str(diverged),
            str(len(members) - len(done) - diverged),
            _number(sum(rms) / len(rms), 3) if rms else "N/A",
            _number(max(rms), 3) if rms else "N/A",
            _number(sum(ratio) / len(ratio), 3) if ratio else "N/A",
        ]) + " |")
    return "\n".join(lines) + "\n"


def write_circuits_table(rows: list[dict], out_dir) -> str:
    """Write ``circuits.md`` into ``out_dir`` and return its text."""
    text = circuits_table(rows)
    atomic_write_text(FilePath(out_dir) / "circuits.md", text)
    return text
