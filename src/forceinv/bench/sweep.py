"""Sweeps: many independent runs on a local process pool, saved as they finish.

Each finished run is appended to ``DIR/metrics.csv`` at once (and flushed),
so an interrupted sweep loses nothing; ``resume=True`` skips the runs whose
``run_id`` is already there.  When the sweep completes the file is rewritten
in spec order, so a resumed sweep ends with the same ``metrics.csv`` as an
uninterrupted one (all but the two wall-clock columns ``step_time_us_*``,
which are measurements of the machine, not results of the run).
``summary.json`` and ``table.md`` aggregate per controller / internal model /
mode / assumed mu, counting diverged runs instead of averaging them.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path as FilePath

import numpy as np

from forceinv import params as parameters
from forceinv.bench.circuits_table import circuit_label, is_circuit_path
from forceinv.bench.experiment import RunSpec, build_path, execute, make_controller
from forceinv.bench.metrics import METRIC_COLUMNS
from forceinv.errors import OptionError

EXTRA_COLUMNS = (
    "step_time_us_median",
    "step_time_us_p95",
    "plant",
    "preset",
    "seed",
    "completed",
    "stop_reason",
    "infeasible",
    "run_id",
)
CSV_COLUMNS = METRIC_COLUMNS + EXTRA_COLUMNS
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
)


def _format(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return "nan" if math.isnan(value) else repr(float(value))
    return "" if value is None else str(value)


def _parse(name: str, text: str):
    if name in ("diverged", "completed"):
        return text == "true"
    if name in (
        "controller",
        "internal_model",
        "path",
        "mode",
        "plant",
        "preset",
        "stop_reason",
        "infeasible",
        "run_id",
    ):
        return text
    if name == "seed":
        return int(text)
    return float(text) if text else math.nan


def read_metrics(file, *, skip_partial: bool = False) -> list[dict]:
    """Rows of a metrics.csv; ``skip_partial`` drops a last row cut short by a kill."""
    with open(file, newline="") as handle:
        text = handle.read()
    if skip_partial and text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.DictReader(text.splitlines())
    if reader.fieldnames is None:
        return []
    missing = [c for c in ("run_id", "controller", "rms_cte") if c not in reader.fieldnames]
    if missing:
        raise OptionError(f"{file}: not a forceinv metrics file (missing columns {missing})")
    rows = []
    for number, row in enumerate(reader, start=2):
        if None in row or any(v is None for v in row.values()):
            raise OptionError(f"{file}, line {number}: wrong number of fields")
        rows.append({k: _parse(k, v) for k, v in row.items()})
    return rows


def keep_trajectory(spec: RunSpec) -> bool:
    """Trajectories kept for the report: the Table 11 condition (ellipse at 7 m/s) and
    every circuit lap (the lap plots with their speed profiles)."""
    return (spec.path == "ellipse" and spec.speed == 7.0) or is_circuit_path(spec.path)


def _trajectory_file(spec: RunSpec, folder: FilePath) -> FilePath:
    parts = [spec.controller, spec.internal_model or "geometric", spec.mode,
             "" if spec.mu_assumed is None else f"mu{spec.mu_assumed:g}"]
    if is_circuit_path(spec.path):  # one lap per circuit: the circuit names its own sub-folder
        name = "__".join(p for p in parts if p)
        return folder / "trajectories" / "circuits" / circuit_label(spec.path) / f"{name}.csv"
    name = "__".join(parts).rstrip("_")
    return folder / "trajectories" / f"{name}.csv"


def _run_one(spec: RunSpec, out_dir: str | None = None) -> dict:
    try:
        row, trajectory, _ = execute(spec)
        if out_dir is not None and keep_trajectory(spec):
            trajectory.downsampled(5).to_csv(_trajectory_file(spec, FilePath(out_dir)))
    except Exception as exc:  # a crashing run is recorded and counted, not fatal to the sweep
        row = {name: math.nan for name in METRIC_COLUMNS}
        row.update(spec.labels())
        row.update(
            {
                "diverged": False,
                "completed": False,
                "stop_reason": f"error: {exc}",
                "plant": spec.plant,
                "preset": spec.preset,
                "seed": spec.seed,
                "infeasible": "",
            }
        )
    row["run_id"] = spec.run_id()
    return row


def validate(specs: list[RunSpec]) -> None:
    """Catch configuration mistakes before any run starts (one clear error)."""
    if not specs:
        raise OptionError("the sweep has no runs (check the filters)")
    checked = set()
    for spec in specs:
        key = (
            spec.controller,
            spec.internal_model,
            spec.preset,
            spec.path,
            spec.options,
            spec.distance,
        )
        if key in checked:
            continue
        checked.add(key)
        vehicle = parameters.resolve(spec.preset)
        make_controller(spec, vehicle)
        build_path(spec.path, spec.speed, spec.distance)


def run_sweep(
    specs: list[RunSpec],
    out_dir,
    *,
    workers: int | None = None,
    resume: bool = False,
    progress: bool = True,
) -> list[dict]:
    """Run every spec (skipping finished ones with ``resume``); returns rows in spec order."""
    validate(specs)
    out = FilePath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "command.txt").write_text(
        "forceinv " + " ".join(sys.argv[1:]) + "\n"
        if FilePath(sys.argv[0]).name == "forceinv"
        else "run_sweep(...) from Python\n"
    )
    metrics_file = out / "metrics.csv"
    done: dict[str, dict] = {}
    if metrics_file.exists():
        if not resume:
            raise OptionError(
                f"{metrics_file} already exists: pass --resume to continue that sweep "
                "or choose another --out"
            )
        done = {row["run_id"]: row for row in read_metrics(metrics_file, skip_partial=True)}
        _rewrite_in_order(metrics_file, list(done.values()))  # drop a cut-off last line
    todo = [spec for spec in specs if spec.run_id() not in done]
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    start = time.perf_counter()
    new_file = not metrics_file.exists()
    with open(metrics_file, "a", newline="") as handle:
        writer = csv.writer(handle)
        if new_file:
            writer.writerow(CSV_COLUMNS)
            handle.flush()

        def record(row: dict, count: int) -> None:
            writer.writerow([_format(row.get(c)) for c in CSV_COLUMNS])
            handle.flush()
            os.fsync(handle.fileno())
            done[row["run_id"]] = row
            if progress:
                elapsed = time.perf_counter() - start
                status = "DIVERGED" if row["diverged"] else row["stop_reason"]
                print(
                    f"[{count}/{len(todo)}] {elapsed:6.1f}s {row['controller']:<30} "
                    f"{row['internal_model'] or '-':<20} {row['path']:<8} {row['speed']:>4} "
                    f"{row['mode']:<8} rms_cte={row['rms_cte']:.3f} {status}",
                    file=sys.stderr,
                    flush=True,
                )

        if workers == 1:
            for count, spec in enumerate(todo, start=1):
                record(_run_one(spec, str(out)), count)
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = [pool.submit(_run_one, spec, str(out)) for spec in todo]
                for count, future in enumerate(as_completed(futures), start=1):
                    record(future.result(), count)
    rows = [done[spec.run_id()] for spec in specs]
    _rewrite_in_order(metrics_file, rows)
    write_summary(rows, out)
    return rows


def _rewrite_in_order(metrics_file: FilePath, rows: list[dict]) -> None:
    temporary = metrics_file.with_suffix(".csv.tmp")
    with open(temporary, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_COLUMNS)
        for row in rows:
            writer.writerow([_format(row.get(c)) for c in CSV_COLUMNS])
    os.replace(temporary, metrics_file)


def _mean(values) -> float:
    finite = [v for v in values if isinstance(v, float) and math.isfinite(v)]
    return sum(finite) / len(finite) if finite else math.nan


def summarize(rows: list[dict]) -> list[dict]:
    """One entry per (controller, internal model, mode, assumed mu): counts and
    non-diverged means.
    """
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        key = tuple(_format(row.get(k)) for k in GROUP_KEYS)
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
    (out / "summary.json").write_text(json.dumps(document, indent=2))
    (out / "table.md").write_text(markdown_table(summary))
    return document


def markdown_table(summary: list[dict]) -> str:
    header = (
        "| controller | internal model | mode | mu | runs | diverged | failed | mean RMS CTE [m] "
        "| mean RMS CTE tracked [m] | mean RMS speed err. [m/s] | mean speed err. reshaped [m/s] "
        "| time ratio | step time median [us] |"
    )
    lines = [header, "|" + "---|" * 13]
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
        ):
            value = e[f"mean_{name}"]
            digits = 0 if name.startswith("step_time") else 3
            cells.append("N/A" if not math.isfinite(value) else f"{value:.{digits}f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
