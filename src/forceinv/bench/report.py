"""`forceinv report DIR`: a self-contained HTML report of a results folder.

Reads ``metrics.csv`` (and ``trajectories/`` when the sweep kept them) and
writes ``DIR/report.html``, one file with its figures embedded as PNG and no
link outside it.  From the top: a few sentences (runs, diverged and failed
runs, the best controllers), grouped bars of mean RMS CTE per controller and
internal-model level with the divergence count on each bar (thesis Fig. 29
style), a groups x cells heat map of RMS CTE with diverged cells marked, for
the circuits suite its per-circuit tables, then per reference the best few
paths driven (Fig. 30 style), their cross-track error and the speed of the
best run against distance beside the achievable profile the front end
planned; last the summary and per-cell tables as HTML tables.  A folder
whose sweep is still running, or with unreadable trajectory files, gives a
report of what is there, with a note.
"""

from __future__ import annotations

import argparse
import fcntl
import html
from pathlib import Path

from forceinv.bench import report_data, report_figures
from forceinv.bench.circuits_table import circuit_rows, circuits_table
from forceinv.bench.sweep import LOCK_NAME, is_error_row, markdown_table, read_metrics, summarize
from forceinv.errors import OptionError
from forceinv.files import atomic_write_text

BEST_COUNT = 3
"""How many runs each reference's figures show (the best by RMS CTE)."""

STYLE = """
body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1400px;padding:0 1em;
     color:#222;line-height:1.4}
h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.8em}
table{border-collapse:collapse;margin:1em 0}
td,th{border:1px solid #bbb;padding:3px 6px;font-size:12px;text-align:right}
td:first-child,th:first-child,.t{text-align:left}
th{background:#eee;position:sticky;top:0}
td.div{background:#3b3b3b;color:#fff} td.fail{background:#8e5ea2;color:#fff}
img{max-width:100%;height:auto;display:block;margin:.5em 0}
.summary{background:#f4f7fb;border-left:4px solid #4a78b5;padding:.6em 1em}
.note{color:#8a4b00} nav a{margin-right:1em} small{color:#555}
"""


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return text in ("N/A", "-", "")
    return True


def _markdown_to_html(table: str) -> str:
    """A markdown table as an HTML table; columns of numbers right-aligned, others left."""
    lines = [line for line in table.strip().splitlines() if not line.startswith("|---")]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in lines]
    text_columns = {j for j in range(len(rows[0]))
                    if not all(_is_number(row[j]) for row in rows[1:] if j < len(row))}
    out = ["<table>"]
    for i, cells in enumerate(rows):
        tag = "th" if i == 0 else "td"
        out.append("<tr>" + "".join(
            f"<{tag}{' class=t' if j in text_columns else ''}>{html.escape(c)}</{tag}>"
            for j, c in enumerate(cells)) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _markdown_tables_to_html(text: str) -> str:
    """Several markdown tables separated by blank lines."""
    return "\n".join(_markdown_to_html(block) for block in text.strip().split("\n\n") if block)


def _cell_table(grid: report_data.HeatMap) -> str:
    """The heat map as a table: RMS CTE per group and cell, diverged and failed cells marked,
    infeasible cells with their reason."""
    head = "<tr><th>controller / internal model</th>" + "".join(
        f"<th>{html.escape(c)}</th>" for c in grid.cells) + "</tr>"
    body = []
    for i, group in enumerate(grid.groups):
        tds = []
        for j in range(len(grid.cells)):
            status, reason = grid.status[i, j], grid.infeasible[i, j]
            mark = f" <small>({html.escape(reason)})</small>" if reason else ""
            if status == "diverged":
                tds.append(f"<td class='div'>div.{mark}</td>")
            elif status == "failed":
                tds.append(f"<td class='fail'>fail{mark}</td>")
            elif status == "ok":
                tds.append(f"<td>{report_data.metres(grid.values[i, j])}{mark}</td>")
            else:
                tds.append("<td></td>")
        body.append(f"<tr><td>{html.escape(group)}</td>" + "".join(tds) + "</tr>")
    return "<table>" + head + "".join(body) + "</table>"


def _sweep_running(folder: Path) -> bool:
    """True while a sweep holds the folder's lock (its metrics.csv is still growing)."""
    lock = folder / LOCK_NAME
    if not lock.is_file():
        return False
    try:
        with open(lock) as handle:
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
    except OSError:
        return False
    return False


def _count(number: int, what: str) -> str:
    return f"{number} {what}" + ("" if number == 1 else "s")


def _best_sentence(summary: list[dict], mode: str, with_mode: bool) -> str:
    ranked = [e for e in report_data.ranking(summary) if e["mode"] == mode]
    if not ranked:
        return ""

    def describe(entry: dict) -> str:
        mean = report_data.finite_or_nan(entry.get("mean_rms_cte"))
        mean_text = ("no completed run" if mean != mean
                     else f"mean RMS CTE {report_data.metres(mean)} m")
        return (f"<b>{html.escape(report_data.group_label(entry))}</b> ({mean_text}, "
                f"{entry['n_diverged']}/{entry['n_runs']} diverged"
                + (f", {entry['n_failed']} failed" if entry["n_failed"] else "") + ")")

    head = f"In {mode} mode the best" if with_mode else "The best"
    runners_up: dict[str, dict] = {}  # each other controller at its best internal model
    for entry in ranked[1:]:
        if entry["controller"] != ranked[0]["controller"]:
            runners_up.setdefault(entry["controller"], entry)
    runners_up = list(runners_up.values())
    others = ("; the next controllers are " + "; ".join(
        describe(e) for e in runners_up[:BEST_COUNT - 1])) if runners_up else ""
    return f"<li>{head} is {describe(ranked[0])}{others}.</li>"


def _summary_block(rows: list[dict], summary: list[dict], running: bool) -> str:
    modes = sorted({r["mode"] for r in rows})
    diverged = sum(bool(r["diverged"]) for r in rows)
    failed = sum(not r["diverged"] and not r.get("completed", True) for r in rows)
    errors = sum(is_error_row(r) for r in rows)
    cells = {report_data.cell_label(r) for r in rows}
    plants = sorted({str(r.get("plant") or "?") for r in rows})
    presets = sorted({str(r.get("preset") or "?") for r in rows})
    items = [
        f"<li>{_count(len(rows), 'run')}: {_count(len(summary), 'controller group')} on "
        f"{_count(len(cells), 'cell')} (reference and speed, or circuit), plant "
        f"{html.escape(', '.join(plants))}, preset {html.escape(', '.join(presets))}, "
        f"mode {', '.join(modes)}.</li>",
        f"<li><b>{diverged} diverged</b> (|e| &gt; 2 m after 0.5 s) and {failed} failed"
        + (f" ({errors} raised an error)" if errors else "")
        + "; means are over the completed runs only, never over diverged ones.</li>",
    ]
    items += [_best_sentence(summary, mode, len(modes) > 1) for mode in modes]
    note = ("<p class='note'><b>A sweep is still writing this folder:</b> this report shows "
            "the runs finished so far.</p>" if running else "")
    return ("<div class='summary'><ul>" + "".join(items) + "</ul><p><small>Best = fewest "
            "diverged or failed runs, then the lowest mean RMS CTE.</small></p></div>" + note)


def _bars_section(summary: list[dict], modes: list[str]) -> str:
    parts = ["<h2 id='bars'>Mean RMS CTE per controller</h2><p>One bar per controller and "
             "internal-model level (a controller without an internal model has one grey bar); "
             "the count of diverged runs out of all is written above each bar.</p>"]
    for mode in modes:
        bars = report_data.bar_data(summary, mode)
        if bars:
            parts.append(report_figures.bars_figure(bars, f"Mean RMS CTE, {mode} mode"))
    return "".join(parts)


def _trajectory_section(folder: Path, rows: list[dict], running: bool) -> str:
    skipped: list[str] = []
    references = report_data.kept_runs(folder, rows, skipped, unmatched=not running)
    parts = ["<h2 id='paths'>Paths driven</h2>"]
    if not references:
        parts.append("<p>No trajectories kept in this folder (the sweep keeps the ellipse at "
                     "7 m/s and every circuit lap).</p>")
    else:
        parts.append(f"<p>Per reference the {BEST_COUNT} best of the kept runs by RMS CTE "
                     "(completed runs first; one run per controller, at its best internal "
                     "model; the RMS CTE against the original reference is in each legend). "
                     "On a long circuit the paths overlap at this scale: read the "
                     "cross-track error below.</p>")
        parts.append(report_figures.paths_figure(references, BEST_COUNT))
        for reference in references:
            parts.append(f"<h3>{html.escape(reference.name)}</h3>")
            if reference.note:
                parts.append(f"<p class='note'>{html.escape(reference.note)}</p>")
            parts.append(report_figures.profiles_figure(reference, BEST_COUNT)
                         or "<p>These trajectories have no distance column.</p>")
    if skipped:
        parts.append("<p class='note'><b>Skipped unreadable trajectory files:</b> "
                     + html.escape("; ".join(skipped)) + "</p>")
    return "".join(parts)


def _cells_section(grids: dict[str, report_data.HeatMap]) -> str:
    parts = ["<h2 id='cells'>RMS CTE per cell</h2>"]
    if all(len(grid.cells) < 2 for grid in grids.values()):
        return parts[0] + "<p>One cell only: the bars above show it (table below).</p>"
    parts.append("<p>Rows best first; a dark hatched cell diverged (|e| &gt; 2 m), a purple "
                 "one failed; (friction)/(steering) under a column marks a demand beyond the "
                 "friction budget or the steering limit.</p>")
    for mode, grid in grids.items():
        title = "RMS CTE per controller and cell" + (f", {mode} mode" if len(grids) > 1 else "")
        parts.append(report_figures.heat_map_figure(grid, title))
    return "".join(parts)


def write_report(folder) -> Path:
    """Render ``folder/report.html`` from the results in ``folder``.

    Parameters
    ----------
    folder : path-like
        A results folder of a ``forceinv bench`` suite (``metrics.csv``, and
        ``trajectories/`` where the sweep kept them); it may still be written
        by a running sweep.

    Returns
    -------
    pathlib.Path
        The report written (atomically).

    Raises
    ------
    OptionError
        When ``folder`` has no ``metrics.csv`` or it is not a metrics file.
    """
    folder = Path(folder)
    metrics = folder / "metrics.csv"
    if not metrics.is_file():
        raise OptionError(
            f"{folder} has no metrics.csv (run a forceinv bench command with --out {folder})"
        )
    running = _sweep_running(folder)
    rows = read_metrics(metrics, skip_partial=True)
    command = (
        (folder / "command.txt").read_text().strip()
        if (folder / "command.txt").is_file()
        else "(unknown)"
    )
    title = f"forceinv benchmark report: {html.escape(folder.name)}"
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>{title}</title>",
        f"<style>{STYLE}</style></head><body>", f"<h1>{title}</h1>",
        f"<p>Produced by: <code>{html.escape(command)}</code>. Default mode = feasibility "
        "front end on; faithful = the thesis protocol as written.</p>",
    ]
    out = folder / "report.html"
    if not rows:
        parts += ["<p class='note'>metrics.csv has no finished run yet.</p>", "</body></html>"]
        atomic_write_text(out, "\n".join(parts))
        return out
    summary = summarize(rows)
    modes = sorted({r["mode"] for r in rows})
    grids = {mode: report_data.heat_map_data(rows, summary, mode) for mode in modes}
    laps = circuit_rows(rows)
    nav = [("bars", "bars"), ("cells", "heat map"), ("circuits", "circuits"),
           ("paths", "paths driven"), ("tables", "tables")]
    parts += [
        _summary_block(rows, summary, running),
        "<nav>" + "".join(f"<a href='#{a}'>{t}</a>" for a, t in nav
                          if a != "circuits" or laps) + "</nav>",
        _bars_section(summary, modes),
        _cells_section(grids),
    ]
    if laps:
        parts += ["<a id='circuits'></a><h2>Circuits</h2><p>One lap per circuit and controller at "
                  "the friction-limited speed; RMS speed error against the achievable "
                  "profile; lap time against the point-mass bound on the original centre "
                  "line.</p>", _markdown_tables_to_html(circuits_table(laps))]
    parts += [
        _trajectory_section(folder, rows, running),
        "<h2 id='tables'>Tables</h2><h3>Summary per controller group</h3><p>Means over "
        "completed, non-diverged runs; read the divergence count beside them.</p>",
        _markdown_to_html(markdown_table(report_data.ranking(summary))),
    ]
    for mode, grid in grids.items():
        parts += [f"<h3>RMS CTE per cell [m]{f', {mode} mode' if len(modes) > 1 else ''}</h3>",
                  _cell_table(grid)]
    parts.append("</body></html>")
    atomic_write_text(out, "\n".join(parts))
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", type=Path, help="a results folder with metrics.csv")


def run(args) -> int:
    print(f"wrote {write_report(args.folder)}")
    return 0
