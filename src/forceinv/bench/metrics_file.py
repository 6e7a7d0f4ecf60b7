"""The sweep's ``metrics.csv``: its columns and how a row is written and read back.

Values are written as text that reads back to the same value (floats by
``repr``, booleans as ``true``/``false``, NaN as ``nan``); :func:`read_metrics`
parses them by column and gives NaN for the :data:`LATER_COLUMNS` an older
file lacks; :func:`write_metrics` rewrites a whole file atomically.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path as FilePath

import numpy as np

from forceinv.bench.metrics import METRIC_COLUMNS
from forceinv.errors import OptionError
from forceinv.files import atomic_write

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


LATER_COLUMNS = ("solve_time_us_median", "solve_time_us_p95")
"""Columns an older ``metrics.csv`` may lack: its rows read NaN there (not re-run)."""


def format_value(value) -> str:
    """``value`` as its ``metrics.csv`` text."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (float, np.floating)):
        return "nan" if math.isnan(value) else repr(float(value))
    return "" if value is None else str(value)


def parse_value(name: str, text: str):
    """The value of column ``name`` from its ``metrics.csv`` text."""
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


def csv_fields(row: dict) -> list[str]:
    """The ``metrics.csv`` fields of ``row``, in :data:`CSV_COLUMNS` order (missing: empty)."""
    return [format_value(row.get(c)) for c in CSV_COLUMNS]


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
    later = {c: math.nan for c in LATER_COLUMNS if c not in reader.fieldnames}
    rows = []
    for number, row in enumerate(reader, start=2):
        if None in row or any(v is None for v in row.values()):
            raise OptionError(f"{file}, line {number}: wrong number of fields")
        rows.append({**later, **{k: parse_value(k, v) for k, v in row.items()}})
    return rows


def write_metrics(metrics_file: FilePath, rows: list[dict]) -> None:
    """Write ``rows`` as a complete ``metrics.csv`` (atomically: complete or absent)."""
    with atomic_write(metrics_file, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_COLUMNS)
        for row in rows:
            writer.writerow(csv_fields(row))


__all__ = ["CSV_COLUMNS", "EXTRA_COLUMNS", "LATER_COLUMNS", "csv_fields", "format_value",
           "parse_value", "read_metrics", "write_metrics"]
