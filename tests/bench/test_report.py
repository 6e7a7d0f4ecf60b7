"""The HTML report on synthetic results folders (no sweep run, no browser)."""

from __future__ import annotations

import base64
import csv
import math
import re

import numpy as np
import pytest

from forceinv import cli
from forceinv.bench.experiment import RunSpec, build_path
from forceinv.bench.report import write_report
from forceinv.bench.report_data import bar_data, heat_map_data, kept_runs
from forceinv.bench.sweep import CSV_COLUMNS, folder_lock, read_metrics, summarize, trajectory_file
from forceinv.errors import OptionError
from forceinv.sim.trajectory import COLUMNS, Trajectory

ELLIPSE = ("ellipse", 7.0)
SLALOM = ("slalom", 5.5)

# (controller, internal model, (path, speed), RMS CTE, diverged, completed)
RUNS = [
    ("stanley", None, ELLIPSE, 0.20, False, True),
    ("stanley", None, SLALOM, 0.10, False, True),
    ("map", "kinematic", ELLIPSE, 0.15, False, True),
    ("map", "kinematic", SLALOM, 0.05, False, True),
    ("map", "enhanced", ELLIPSE, 0.12, False, True),
    ("map", "enhanced", SLALOM, 0.04, False, True),
    ("curvature_feedback_inverse", "enhanced", ELLIPSE, 2.6, True, False),
    ("curvature_feedback_inverse", "enhanced", SLALOM, 0.02, False, True),
]


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return "" if value is None else str(value)


def _row(spec: RunSpec, rms: float, diverged: bool, completed: bool) -> dict:
    row = {name: math.nan for name in CSV_COLUMNS}
    row.update(spec.labels())
    row.update({"diverged": diverged, "completed": completed, "rms_cte": rms,
                "max_cte": 2 * rms, "plant": spec.plant, "preset": spec.preset,
                "seed": spec.seed, "stop_reason": "diverged" if diverged else "lap complete",
                "infeasible": "friction" if spec.path == "ellipse" else "",
                "run_id": spec.run_id()})
    return row


def _trajectory(spec: RunSpec, offset: float, fraction: float = 1.0) -> Trajectory:
    """The spec's reference driven at a constant lateral ``offset`` over ``fraction`` of it."""
    path = build_path(spec.path, spec.speed)
    n = max(3, int(path.s.size * fraction))
    s = path.s[:n]
    normal = np.column_stack([-np.sin(path.heading[:n]), np.cos(path.heading[:n])])
    columns = {name: np.zeros(n) for name in COLUMNS}
    columns.update({"time": s / spec.speed, "x": path.x[:n] + offset * normal[:, 0],
                    "y": path.y[:n] + offset * normal[:, 1], "yaw": path.heading[:n],
                    "v_x": np.full(n, 0.95 * spec.speed), "progress": s,
                    "cte": np.full(n, offset), "speed_ref": path.v_ref[:n]})
    return Trajectory(columns=columns, completed=fraction == 1.0, diverged=fraction < 1.0)


def write_folder(folder, runs=RUNS, keep=True, modes=("default",)) -> list[dict]:
    """A results folder: metrics.csv for ``runs`` and the trajectories a sweep keeps."""
    folder.mkdir(exist_ok=True)
    rows = []
    for mode, (controller, model, (path, speed), rms, diverged, completed) in (
            (mode, run) for mode in modes for run in runs):
        spec = RunSpec(controller, path, speed, internal_model=model, mode=mode)
        rows.append(_row(spec, rms, diverged, completed))
        if keep and path in ("ellipse", "chicane_circuit") and speed in (7.0, 60.0):
            _trajectory(spec, rms, 0.4 if diverged else 1.0).to_csv(
                trajectory_file(spec, folder))
    with open(folder / "metrics.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_COLUMNS)
        for row in rows:
            writer.writerow([_text(row[name]) for name in CSV_COLUMNS])
    (folder / "command.txt").write_text("forceinv bench fidelity --quick\n")
    return rows


def _images(text: str) -> list[bytes]:
    return [base64.b64decode(data) for data in
            re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", text)]


def test_report_is_one_self_contained_file_with_figures_and_tables(tmp_path):
    write_folder(tmp_path)
    assert cli.main(["report", str(tmp_path)]) == 0
    text = (tmp_path / "report.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*['"]?\s*(https?:)?//""", text, re.I)
    assert "<link" not in text and "<script" not in text
    images = _images(text)
    # bars, heat map, paths driven, and the ellipse's error and speed panels
    assert len(images) == 4 and all(image.startswith(b"\x89PNG") for image in images)
    for heading in ("Mean RMS CTE per controller", "RMS CTE per cell", "Paths driven",
                    "<h3>ellipse @ 7 m/s</h3>", "Summary per controller group"):
        assert heading in text
    assert text.count("<table>") == 2
    # the text summary: runs, divergences, the best controller (no divergence, lowest mean)
    summary = text[text.index("class='summary'"):text.index("<nav>")]
    assert "8 runs" in summary and "1 diverged" in summary
    assert re.search(r"The best is <b>map / enhanced</b> \(mean RMS CTE 0\.080 m", summary)


def test_a_geometric_controller_gets_one_bar_and_divergences_are_counted_not_averaged(tmp_path):
    rows = write_folder(tmp_path, keep=False)
    bars = bar_data(summarize(rows), "default")
    assert [b.series for b in bars if b.controller == "stanley"] == [""]
    assert [b.series for b in bars if b.controller == "map"] == ["kinematic", "enhanced"]
    cfi = [b for b in bars if b.controller == "curvature_feedback_inverse"]
    assert len(cfi) == 1 and cfi[0].n_diverged == 1 and cfi[0].n_runs == 2
    assert cfi[0].mean_rms_cte == pytest.approx(0.02)  # the diverged 2.6 m is not in the mean
    # controllers best first: the one with a divergence last, despite its low mean
    assert [b.controller for b in bars][-1] == "curvature_feedback_inverse"
    assert bar_data(summarize(rows), "faithful") == []


def test_a_diverged_cell_is_marked_in_the_grid_and_the_table(tmp_path):
    rows = write_folder(tmp_path, keep=False)
    grid = heat_map_data(rows, summarize(rows))
    assert grid.cells == ["ellipse @ 7 m/s", "slalom @ 5.5 m/s"]
    i = grid.groups.index("curvature_feedback_inverse / enhanced")
    assert grid.status[i, 0] == "diverged" and math.isnan(grid.values[i, 0])
    assert grid.status[i, 1] == "ok" and grid.values[i, 1] == pytest.approx(0.02)
    assert grid.infeasible[i, 0] == "friction" and grid.infeasible[i, 1] == ""
    text = write_report(tmp_path).read_text()
    table = text[text.index("RMS CTE per cell [m]"):]
    assert table.count("<td class='div'>div.") == 1


def test_best_runs_per_reference_one_per_controller_diverged_last(tmp_path):
    rows = write_folder(tmp_path)
    skipped: list[str] = []
    (reference,) = kept_runs(tmp_path, rows, skipped)
    assert not skipped and reference.name == "ellipse @ 7 m/s" and len(reference.runs) == 4
    best = reference.best(3)
    assert [run.label for run in best] == ["map / enhanced", "stanley",
                                           "curvature_feedback_inverse / enhanced"]
    assert best[-1].status == "diverged"
    assert reference.path is not None and reference.tracked is not None  # reshaped ellipse


def test_missing_and_unreadable_trajectories_are_skipped_with_a_note(tmp_path):
    write_folder(tmp_path)
    folder = tmp_path / "trajectories"
    (folder / "stanley__geometric__default.csv").unlink()
    (folder / "map__kinematic__default.csv").write_text("time,x,y\n0,1,")
    text = write_report(tmp_path).read_text()
    note = text[text.index("Skipped unreadable trajectory files"):]
    assert "stanley__geometric__default.csv (missing)" in note
    assert "map__kinematic__default.csv (no trajectory rows)" in note
    assert "Paths driven" in text and len(_images(text)) == 4  # the two others still drawn


def test_a_partial_folder_reports_what_is_there(tmp_path):
    write_folder(tmp_path, keep=False)
    metrics = tmp_path / "metrics.csv"
    metrics.write_text(metrics.read_text() + "stanley,circle,4.0,")  # a row being appended
    with folder_lock(tmp_path):
        text = write_report(tmp_path).read_text()
    assert "A sweep is still writing this folder" in text and "8 runs" in text
    assert "No trajectories kept in this folder" in text
    assert "still writing" not in write_report(tmp_path).read_text()


def test_a_folder_without_runs_or_metrics(tmp_path):
    write_folder(tmp_path, runs=[])
    assert "no finished run yet" in write_report(tmp_path).read_text()
    with pytest.raises(OptionError, match="no metrics.csv"):
        write_report(tmp_path / "nothing")


def test_circuit_laps_get_their_section_and_one_reference_each(tmp_path):
    circuit = ("chicane_circuit", 60.0)
    write_folder(tmp_path, runs=[("stanley", None, circuit, 0.3, False, True),
                                 ("map", "enhanced", circuit, 0.05, False, True)])
    text = write_report(tmp_path).read_text()
    assert "<h2>Circuits</h2>" in text and "<h3>chicane_circuit</h3>" in text
    assert "One cell only" in text  # no heat map of a single column
    assert len(_images(text)) == 3  # bars, paths, error and speed


def test_a_trajectory_no_row_names_is_shown_under_its_folder(tmp_path):
    rows = write_folder(tmp_path)
    old = _trajectory(RunSpec("stanley", "ellipse", 7.0), 0.3)
    old.to_csv(tmp_path / "trajectories" / "stanley_from_an_older_version.csv")
    references = kept_runs(tmp_path, rows, [])
    unmatched = [r for r in references if r.name.startswith("unmatched")]
    assert len(unmatched) == 1 and unmatched[0].runs[0].row is None
    assert unmatched[0].runs[0].rms_cte == pytest.approx(0.3)
    assert "unmatched: trajectories" in write_report(tmp_path).read_text()
    with folder_lock(tmp_path):  # a sweep running: the file of a run whose row is not yet in
        text = write_report(tmp_path).read_text()
    assert "unmatched" not in text
    assert "stanley_from_an_older_version.csv (no row in metrics.csv yet)" in text


def test_both_modes_get_their_own_bars_heat_map_and_references(tmp_path):
    rows = write_folder(tmp_path, modes=("default", "faithful"))
    references = kept_runs(tmp_path, rows, [])
    assert [r.name for r in references] == ["ellipse @ 7 m/s, default mode",
                                            "ellipse @ 7 m/s, faithful mode"]
    assert references[0].tracked is not None and references[1].tracked is None
    assert {run.row["mode"] for run in references[1].runs} == {"faithful"}
    text = write_report(tmp_path).read_text()
    for mode in ("default", "faithful"):
        assert f"In {mode} mode the best is <b>map / enhanced</b>" in text
        assert f"<h3>RMS CTE per cell [m], {mode} mode</h3>" in text
    assert len(_images(text)) == 2 + 2 + 1 + 2  # bars and heat map per mode, paths, profiles


def test_a_row_from_another_version_still_shows_its_trajectory(tmp_path):
    """A run_id this version cannot rebuild a spec from: the file is shown, unmatched."""
    write_folder(tmp_path)
    metrics = tmp_path / "metrics.csv"
    legacy = metrics.read_text().replace('{""controller""', '{""legacy"": 1, ""controller""')
    metrics.write_text(legacy)
    rows = read_metrics(metrics)
    references = kept_runs(tmp_path, rows, [])
    assert [r.name for r in references] == ["unmatched: trajectories"]
    assert len(references[0].runs) == 4 and references[0].path is None
    assert "unmatched: trajectories" in write_report(tmp_path).read_text()


def test_every_reference_at_the_kept_speed_gets_its_own_paths_panel(tmp_path):
    from forceinv.bench.sweep import keep_trajectory

    circle = RunSpec("stanley", "circle", 7.0)
    assert keep_trajectory(circle) and not keep_trajectory(RunSpec("stanley", "circle", 5.5))
    # the ellipse keeps the top-level name it always had; the other references a folder each
    assert trajectory_file(circle, tmp_path).parent.name == "circle"
    assert trajectory_file(RunSpec("stanley", "ellipse", 7.0), tmp_path).parent.name == \
        "trajectories"
    runs = RUNS + [("stanley", None, ("circle", 7.0), 0.03, False, True)]
    rows = write_folder(tmp_path, runs=runs)
    _trajectory(circle, 0.03).to_csv(trajectory_file(circle, tmp_path))
    names = [reference.name for reference in kept_runs(tmp_path, rows, [])]
    assert names.count("circle @ 7 m/s") == 1 and "ellipse @ 7 m/s" in names
