"""`forceinv report DIR`: a self-contained HTML report of a results folder.

Reads ``metrics.csv`` and ``summary.json`` (and ``trajectories/`` when the
sweep kept them), and writes ``DIR/report.html`` with the figures embedded:
tables with divergence counts beside the non-diverged means, per-cell tables
that mark infeasible cells with the reason (friction or steering limit),
RMS CTE against internal-model level (Fig. 33), XY overlays (Fig. 30) and CTE
time series (Fig. 31); for the circuits suite the per-circuit table and, per
circuit, the laps overlaid on the track and their speed against distance
beside the achievable profile the front end planned.
"""

from __future__ import annotations

import argparse
import base64
import html
import io
import math
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from forceinv.bench.circuits_table import circuit_rows, circuits_table  # noqa: E402
from forceinv.bench.sweep import markdown_table, read_metrics, summarize  # noqa: E402
from forceinv.errors import OptionError
from forceinv.files import atomic_write_text


def _png(fig) -> str:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    return "<img src='data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode() + "'/>"


def _markdown_to_html(table: str) -> str:
    lines = [line for line in table.strip().splitlines() if not line.startswith("|---")]
    out = ["<table>"]
    for i, line in enumerate(lines):
        cells = [c.strip() for c in line.strip("|").split("|")]
        tag = "th" if i == 0 else "td"
        out.append("<tr>" + "".join(f"<{tag}>{html.escape(c)}</{tag}>" for c in cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _markdown_tables_to_html(text: str) -> str:
    """Several markdown tables separated by blank lines."""
    return "\n".join(_markdown_to_html(block) for block in text.strip().split("\n\n") if block)


def _cell_table(rows: list[dict]) -> str:
    """RMS CTE per (path, speed) cell for each controller/model/mode, infeasible cells marked."""
    cells = sorted({(r["path"], r["speed"]) for r in rows})
    keys = sorted({(r["controller"], r["internal_model"], r["mode"]) for r in rows})
    head = "<tr><th>controller</th><th>model</th><th>mode</th>" + "".join(
        f"<th>{html.escape(p)} {v:g}</th>" for p, v in cells) + "</tr>"
    body = []
    for key in keys:
        tds = []
        for cell in cells:
            match = [r for r in rows if (r["controller"], r["internal_model"], r["mode"]) == key
                     and (r["path"], r["speed"]) == cell]
            if not match:
                tds.append("<td></td>")
                continue
            r = match[0]
            text = (
                "div."
                if r["diverged"]
                else ("fail" if not r["completed"] else f"{r['rms_cte']:.3f}")
            )
            mark = (
                f" <small>({html.escape(r['infeasible'])})</small>" if r.get("infeasible") else ""
            )
            tds.append(f"<td>{text}{mark}</td>")
        body.append(f"<tr><td>{html.escape(key[0])}</td><td>{html.escape(key[1] or '-')}</td>"
                    f"<td>{key[2]}</td>" + "".join(tds) + "</tr>")
    return "<table>" + head + "".join(body) + "</table>"


def _fidelity_figure(summary: list[dict]) -> str:
    levels = [
        m
        for m in ("kinematic", "kinematic_friction", "dynamic", "enhanced", "enhanced_calibrated")
        if any(e["internal_model"] == m for e in summary)
    ]
    if not levels:
        return ""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for name in sorted({e["controller"] for e in summary}):
        mine = [e for e in summary if e["controller"] == name and e["mode"] == "default"] or \
               [e for e in summary if e["controller"] == name]
        by_level = {e["internal_model"]: e for e in mine}
        if "" in by_level:
            values = [by_level[""]["mean_rms_cte"]] * len(levels)
        else:
            values = [by_level.get(level, {}).get("mean_rms_cte", math.nan) for level in levels]
        values = [math.nan if v is None else v for v in values]
        ax.plot(range(len(levels)), values, marker="o", label=name)
    ax.set_xticks(range(len(levels)), levels, rotation=15)
    ax.set_ylabel("mean RMS CTE of non-diverged runs [m]")
    ax.set_title("RMS CTE vs internal-model level (Fig. 33)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return _png(fig)


def _read_trajectory(file: Path, skipped: list[str]):
    """A kept trajectory's columns, or None (its name added to ``skipped``) when the file
    is empty, cut short or not a trajectory CSV."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = np.genfromtxt(file, delimiter=",", names=True)
        if data.size < 2 or not {"x", "y", "time", "cte"} <= set(data.dtype.names or ()):
            raise ValueError("no trajectory rows")
    except (OSError, ValueError, IndexError, TypeError) as exc:
        skipped.append(f"{file.relative_to(file.parents[1])} ({exc})")
        return None
    return data


def _skipped_note(skipped: list[str]) -> str:
    if not skipped:
        return ""
    return ("<p><b>Skipped unreadable trajectory files:</b> "
            + html.escape("; ".join(skipped)) + "</p>")


def _trajectory_figures(folder: Path) -> str:
    files = (
        sorted((folder / "trajectories").glob("*.csv"))
        if (folder / "trajectories").is_dir()
        else []
    )
    skipped: list[str] = []
    loaded = [(file, _read_trajectory(file, skipped)) for file in files]
    loaded = [(file, data) for file, data in loaded if data is not None]
    if not loaded:
        return "<p>No trajectories kept in this folder.</p>" + _skipped_note(skipped)
    fig_xy, ax_xy = plt.subplots(figsize=(7, 5))
    fig_cte, ax_cte = plt.subplots(figsize=(9, 4))
    for file, data in loaded:
        label = file.stem.replace("__", " / ")
        ax_xy.plot(data["x"], data["y"], lw=1, label=label)
        ax_cte.plot(data["time"], data["cte"], lw=1, label=label)
    ax_xy.set_aspect("equal")
    ax_xy.set_title("XY overlay, ellipse at 7 m/s (Fig. 30)")
    ax_xy.legend(fontsize=6)
    ax_cte.set_title("CTE time series (Fig. 31)")
    ax_cte.set_xlabel("time [s]")
    ax_cte.set_ylabel("CTE [m]")
    ax_cte.legend(fontsize=6, ncol=2)
    fig_xy.tight_layout()
    fig_cte.tight_layout()
    return _png(fig_xy) + _png(fig_cte) + _skipped_note(skipped)


def _circuit_figures(folder: Path) -> str:
    root = folder / "trajectories" / "circuits"
    circuits = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    parts, skipped = [], []
    for circuit in circuits:
        loaded = [(file, _read_trajectory(file, skipped)) for file in sorted(circuit.glob("*.csv"))]
        loaded = [(file, data) for file, data in loaded if data is not None]
        if not loaded:
            continue
        fig, (ax_xy, ax_v) = plt.subplots(1, 2, figsize=(13, 5),
                                         gridspec_kw={"width_ratios": [1, 1.4]})
        profile_drawn = False
        for file, data in loaded:
            label = file.stem.replace("__", " / ")
            ax_xy.plot(data["x"], data["y"], lw=1, label=label)
            if not profile_drawn:
                ax_v.plot(data["progress"], data["speed_ref"], "k--", lw=1,
                          label="achievable profile (tracked reference)")
                profile_drawn = True
            ax_v.plot(data["progress"], data["v_x"], lw=1, label=label)
        ax_xy.set_aspect("equal")
        ax_xy.set_title(f"{circuit.name}: laps (CG)")
        ax_xy.legend(fontsize=6)
        ax_v.set_xlabel("distance along the lap [m]")
        ax_v.set_ylabel("speed v_x [m/s]")
        ax_v.set_title("speed profile")
        ax_v.legend(fontsize=6)
        fig.tight_layout()
        parts.append(f"<h3>{html.escape(circuit.name)}</h3>" + _png(fig))
    return "".join(parts) + _skipped_note(skipped)


def write_report(folder) -> Path:
    folder = Path(folder)
    metrics = folder / "metrics.csv"
    if not metrics.is_file():
        raise OptionError(
            f"{folder} has no metrics.csv (run a forceinv bench command with --out {folder})"
        )
    rows = read_metrics(metrics)
    summary = summarize(rows)
    modes = sorted({r["mode"] for r in rows})
    command = (
        (folder / "command.txt").read_text().strip()
        if (folder / "command.txt").is_file()
        else "(unknown)"
    )
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>forceinv report</title>",
        "<style>body{font-family:sans-serif;margin:2em}"
        " table{border-collapse:collapse;margin:1em 0}"
        " td,th{border:1px solid #bbb;padding:3px 6px;font-size:12px} th{background:#eee}"
        "</style></head><body>",
        f"<h1>forceinv benchmark report: {html.escape(folder.name)}</h1>",
        f"<p>Produced by: <code>{html.escape(command)}</code>. Modes: {', '.join(modes)} "
        "(default = feasibility front end on; faithful = thesis protocol as written). "
        "Means are over non-diverged, completed runs; read the divergence count beside them.</p>",
        "<h2>Summary</h2>",
        _markdown_to_html(markdown_table(summary)),
        "<h2>RMS CTE per cell</h2><p>div. = |e| &gt; 2 m; (friction)/(steering) marks "
        "cells whose demand exceeds the friction budget or the steering limit.</p>",
        _cell_table(rows),
    ]
    laps = circuit_rows(rows)
    if laps:
        parts += ["<h2>Circuits</h2><p>One lap per circuit and controller at the "
                  "friction-limited speed; RMS speed error against the achievable profile; "
                  "lap time against the point-mass bound on the original centre line.</p>",
                  _markdown_tables_to_html(circuits_table(laps)), _circuit_figures(folder)]
    if len(laps) < len(rows):
        parts += ["<h2>Model fidelity</h2>", _fidelity_figure(summary),
                  "<h2>Trajectories</h2>", _trajectory_figures(folder)]
    parts.append("</body></html>")
    out = folder / "report.html"
    atomic_write_text(out, "\n".join(parts))
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", type=Path, help="a results folder with metrics.csv")


def run(args) -> int:
    print(f"wrote {write_report(args.folder)}")
    return 0
