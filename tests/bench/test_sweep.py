import csv
import math

import pytest

from forceinv import cli
from forceinv.bench.experiment import RunSpec, execute
from forceinv.bench.sweep import CSV_COLUMNS, read_metrics, run_sweep

SPECS = [RunSpec("map", "slalom", 5.5, internal_model="kinematic"),
         RunSpec("map", "circle", 4.0, internal_model="kinematic"),
         RunSpec("kapania_gerdes", "circle", 4.0, internal_model="dynamic")]


def test_execute_gives_every_metric_and_uses_the_front_end():
    row, trajectory, prepared = execute(RunSpec("map", "ellipse", 7.0, internal_model="enhanced"))
    assert prepared.reshape_report.changed and prepared.mode == "default"
    assert row["infeasible"] == "friction+steering"
    assert not row["diverged"] and row["completed"]
    assert row["rms_cte_tracked"] < row["rms_cte"]  # the reshaped path is what it tracked
    assert math.isnan(row["feasibility_rate"])  # no inverse solve: N/A, not zero
    assert trajectory["speed_ref"][0] == 0.0  # standing start, the profile launches from rest


def test_sweep_writes_the_documented_schema(tmp_path):
    rows = run_sweep(SPECS[:2], tmp_path, workers=1, progress=False)
    with open(tmp_path / "metrics.csv") as handle:
        header = next(csv.reader(handle))
    assert tuple(header) == CSV_COLUMNS
    assert len(read_metrics(tmp_path / "metrics.csv")) == 2 == len(rows)
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "table.md").is_file()
    with pytest.raises(ValueError, match="--resume"):
        run_sweep(SPECS[:2], tmp_path, workers=1, progress=False)


def test_resume_skips_finished_runs_and_matches_an_uninterrupted_sweep(tmp_path, monkeypatch):
    full = tmp_path / "full"
    run_sweep(SPECS, full, workers=1, progress=False)
    interrupted = tmp_path / "interrupted"
    run_sweep(SPECS[:1], interrupted, workers=1, progress=False)
    # a kill in the middle of writing leaves a partial last line
    with open(interrupted / "metrics.csv", "a") as handle:
        handle.write("map,kinematic,circ")
    executed = []
    import forceinv.bench.sweep as sweep
    original = sweep.execute
    monkeypatch.setattr(sweep, "execute", lambda spec: executed.append(spec) or original(spec))
    run_sweep(SPECS, interrupted, workers=1, resume=True, progress=False)
    assert executed == SPECS[1:]
    # identical apart from the two wall-clock columns (compute time is a measurement, not a result)
    timing = {"step_time_us_median", "step_time_us_p95"}

    def deterministic(folder):
        return [{k: v for k, v in row.items() if k not in timing} for row in
                csv.DictReader(open(folder / "metrics.csv"))]

    assert deterministic(interrupted) == deterministic(full)


@pytest.mark.parametrize(
    "argv,needle",
    [
        (
            ["bench", "single", "--controllers", "warp_drive", "--out", "{tmp}"],
            "unknown controller",
        ),
        (["bench", "fidelity", "--speeds", "-4", "--out", "{tmp}"], "must be positive"),
        (
            ["bench", "fidelity", "--preset", "nope", "--quick", "--out", "{tmp}"],
            "neither a preset",
        ),
        (
            ["run", "--controller", "map", "--path", "ellipse", "--speed", "-3", "--out", "{tmp}"],
            "invalid speed",
        ),
        (
            ["run", "--controller", "map", "--path", "moon", "--speed", "3", "--out", "{tmp}"],
            "unknown path",
        ),
    ],
)
def test_bad_configuration_exits_with_a_clear_message(argv, needle, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path / "out")) for a in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_run_command_writes_trajectory_metrics_and_plot(tmp_path, capsys):
    assert (
        cli.main(
            [
                "run",
                "--controller",
                "map",
                "--path",
                "circle",
                "--speed",
                "5",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    for name in ("trajectory.csv", "metrics.json", "xy_cte.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert "rms_cte" in capsys.readouterr().out


def test_report_renders_html(tmp_path):
    run_sweep(SPECS[:1], tmp_path, workers=1, progress=False)
    assert cli.main(["report", str(tmp_path)]) == 0
    text = (tmp_path / "report.html").read_text()
    assert "<table>" in text and "map" in text
