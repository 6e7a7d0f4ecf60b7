"""Re-plan wall times: recorded per re-plan by MPC / MPPI, summarised in the metrics and sweeps."""

import csv
import math

import numpy as np
import pytest

from forceinv.bench import sweep
from forceinv.bench.experiment import RunSpec, execute
from forceinv.bench.metrics import METRIC_COLUMNS
from forceinv.bench.sweep import CSV_COLUMNS, LATER_COLUMNS, markdown_table, read_metrics, run_sweep

SHORT = dict(distance=15.0, start_speed=5.0)


def test_new_metric_columns_come_last():
    assert METRIC_COLUMNS[-2:] == ("solve_time_us_median", "solve_time_us_p95")
    assert METRIC_COLUMNS.index("time_ratio_to_limit") == len(METRIC_COLUMNS) - 3


@pytest.mark.parametrize("name,flag,period", [("mpc", "solved", 0.05),
                                              ("mppi", "planned", 0.04)])
def test_receding_horizon_runs_give_finite_solve_times(name, flag, period):
    row, trajectory, _ = execute(RunSpec(name, "circle(radius=10)", 5.0, **SHORT))
    assert row["completed"] and not row["diverged"]
    median, p95 = row["solve_time_us_median"], row["solve_time_us_p95"]
    assert math.isfinite(median) and math.isfinite(p95) and 0 < median <= p95
    solve = trajectory.info_series("solve_time_us")
    planned = trajectory.info_series(flag).astype(bool)
    # recorded exactly on the steps that re-planned, at the re-plan period
    assert np.array_equal(np.isfinite(solve), planned)
    plan_times = trajectory["time"][planned]
    assert plan_times.size >= 0.8 * trajectory.duration / period
    assert np.min(np.diff(plan_times)) >= period - 1e-9
    # the re-plan is timed inside the step that makes it
    step_us = trajectory.step_times * 1e6
    assert np.all(step_us[planned] >= solve[planned])
    assert median == pytest.approx(np.median(solve[planned]))
    assert p95 == pytest.approx(np.percentile(solve[planned], 95))
    if name == "mppi":
        np.testing.assert_array_equal(solve, trajectory.info_series("plan_time_us"))


def test_controllers_that_do_not_plan_give_nan():
    row, trajectory, _ = execute(RunSpec("stanley", "circle(radius=10)", 5.0, **SHORT))
    assert math.isnan(row["solve_time_us_median"]) and math.isnan(row["solve_time_us_p95"])
    assert math.isfinite(row["step_time_us_median"])


def _strip_columns(file, drop):
    with open(file, newline="") as handle:
        rows = list(csv.DictReader(handle))
    header = [c for c in rows[0] if c not in drop]
    with open(file, "w", newline="") as handle:
        writer = csv.DictWriter(handle, header, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def test_resume_of_a_metrics_csv_without_solve_time_columns(tmp_path, monkeypatch):
    specs = [RunSpec("stanley", "circle(radius=10)", 5.0, **SHORT),
             RunSpec("pure_pursuit", "circle(radius=10)", 5.0, **SHORT)]
    run_sweep(specs[:1], tmp_path, workers=1, progress=False)
    _strip_columns(tmp_path / "metrics.csv", LATER_COLUMNS)  # as an older forceinv wrote it
    old = read_metrics(tmp_path / "metrics.csv")
    assert all(math.isnan(row[c]) for row in old for c in LATER_COLUMNS)
    executed = []
    original = sweep.execute
    monkeypatch.setattr(sweep, "execute", lambda spec: executed.append(spec) or original(spec))
    rows = run_sweep(specs, tmp_path, workers=1, resume=True, progress=False)
    assert executed == specs[1:]  # the old row is kept, not re-run
    with open(tmp_path / "metrics.csv", newline="") as handle:
        assert tuple(next(csv.reader(handle))) == CSV_COLUMNS
    back = read_metrics(tmp_path / "metrics.csv")
    assert [r["controller"] for r in back] == ["stanley", "pure_pursuit"]
    assert all(math.isnan(r["solve_time_us_median"]) for r in back + rows)
    assert (tmp_path / "table.md").read_text().count("N/A") >= 4


def test_table_shows_solve_times_beside_step_times():
    entry = {"controller": "mpc", "internal_model": "", "mode": "default", "mu_assumed": "nan",
             "n_runs": 2, "n_diverged": 0, "n_failed": 0, "mean_rms_cte": 0.1,
             "mean_rms_cte_tracked": 0.05, "mean_rms_speed_error": 0.2,
             "mean_rms_speed_error_reshaped": 0.1, "mean_time_ratio_to_limit": 1.1,
             "mean_step_time_us_median": 95.4, "mean_step_time_us_p95": 17000.2,
             "mean_solve_time_us_median": 21000.0, "mean_solve_time_us_p95": 37800.6}
    header, rule, line = markdown_table([entry]).splitlines()
    cells = [c.strip() for c in line.strip("|").split("|")]
    names = [c.strip() for c in header.strip("|").split("|")]
    assert len(names) == len(cells) == rule.count("---")
    values = dict(zip(names, cells, strict=True))
    assert values["step time median [us]"] == "95"
    assert values["step time p95 [us]"] == "17000"
    assert values["solve time median [us]"] == "21000"
    assert values["solve time p95 [us]"] == "37801"
