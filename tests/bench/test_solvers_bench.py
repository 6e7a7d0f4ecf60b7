"""`forceinv bench solvers`: a tiny run writes the documented outputs; bad options fail clearly."""

import argparse
import csv
import json

import pytest

from forceinv.bench import solvers
from forceinv.inverse import METHODS


def _args(tmp_path, *extra):
    parser = argparse.ArgumentParser()
    solvers.add_arguments(parser)
    return parser.parse_args(["--out", str(tmp_path), *extra])


def test_tiny_run_writes_metrics_summary_and_figures(tmp_path, capsys):
    args = _args(tmp_path, "--n", "50", "--seed", "4", "--grid", "81", "--repeat", "1")
    assert solvers.run(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["methods"]) == set(METHODS)
    for stats in summary["methods"].values():
        for key in solvers.SUMMARY_KEYS:
            assert key in stats
    assert summary["n_achievable"] + summary["n_unachievable"] == 50
    assert summary["n_achievable"] > 5 and summary["n_unachievable"] > 5
    lm = summary["methods"]["lm_scaled"]
    assert lm["solved_rate"] == 1.0 and lm["flagged_rate"] == 1.0
    assert lm["iters_median"] <= 4
    assert summary["config"]["weights"] == [1.0, 1.0, 0.0]
    reference = summary["scipy_reference"]
    assert reference["solution_agreement_rate"] == 1.0 and reference["speed_ratio"] > 1.0
    assert summary["reference"]["n_unachievable_solved_by_a_method"] == 0
    with open(tmp_path / "metrics.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 50 * (len(METHODS) + 1)  # + the scipy rows
    assert {"index", "method", "achievable", "converged", "residual", "iterations",
            "time_us"} <= set(rows[0])
    assert (tmp_path / "residual_envelope.png").stat().st_size > 0
    assert (tmp_path / "iterations.png").stat().st_size > 0
    printed = capsys.readouterr().out
    assert "lm_scaled" in printed and "scipy least_squares" in printed


def test_thesis_three_channel_form_runs(tmp_path):
    args = _args(tmp_path, "--n", "20", "--grid", "41", "--methods", "lm_scaled,newton",
                 "--yaw-weight", "0.2", "--no-scipy", "--no-figures", "--repeat", "1")
    assert solvers.run(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert list(summary["methods"]) == ["lm_scaled", "newton"]
    assert summary["config"]["weights"] == [1.0, 1.0, 0.2]


def test_reasons_are_counted_and_printed_with_stalled(tmp_path, capsys):
    """The weighted three-channel form's compromises below the friction limit count as
    "stalled", not "saturated", in summary.json and in the printed reasons table."""
    from forceinv.inverse import REASONS

    args = _args(tmp_path, "--n", "30", "--grid", "41", "--methods", "lm_scaled,newton",
                 "--yaw-weight", "0.2", "--no-scipy", "--no-figures", "--repeat", "1")
    assert solvers.run(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    for stats in summary["methods"].values():
        assert sum(stats["reasons"].values()) == 30
        assert set(stats["reasons"]) <= set(REASONS)
        assert stats["reasons"].get("stalled", 0) > 0
    printed = capsys.readouterr().out
    header = next(line for line in printed.splitlines() if line.startswith("reasons"))
    assert all(reason in header for reason in REASONS)
    row = next(line for line in printed.splitlines()
               if line.startswith("lm_scaled") and line.split()[-1].isdigit())
    assert sum(int(count) for count in row.split()[1:]) == 30


@pytest.mark.parametrize("extra,match", [
    (["--methods", "lm_scaled,gauss"], "unknown method"),
    (["--n", "0"], "--n"),
    (["--speed", "-1"], "--speed"),
    (["--preset", "no_such_car"], "unknown preset"),
    (["--tol", "0"], "--tol"),
])
def test_bad_options_raise_a_clear_error(tmp_path, extra, match):
    with pytest.raises(ValueError, match=match):
        solvers.run(_args(tmp_path, *extra))


def test_module_entry_point_exits_2_with_one_message(tmp_path, capsys):
    assert solvers.main(["--out", str(tmp_path), "--n", "-5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("forceinv: error: --n must be a positive integer")
    assert "Traceback" not in err


def test_compute_writes_nothing_and_times_the_prepared_solver(tmp_path):
    out = tmp_path / "not_written"
    args = _args(out, "--n", "20", "--grid", "41", "--methods", "lm_scaled", "--no-scipy",
                 "--no-figures", "--repeat", "1")
    bench = solvers.compute(args)
    assert not out.exists()
    assert len(bench.results["lm_scaled"]) == 20 and bench.scipy_rows == []
    stats = bench.summary["methods"]["lm_scaled"]
    for key in ("time_us_median_prepared", "time_us_mean_prepared",
                "time_us_per_demand_batch"):
        assert stats[key] > 0.0


def test_progress_goes_to_stderr_and_quiet_silences_it(tmp_path, capsys):
    """Progress on stderr counts every stage's demands (reference, each method's two timings,
    scipy: 4 x 12 here); the tables stay on stdout; --quiet leaves stderr empty and restores
    the setting after."""
    from forceinv.progress import is_quiet

    base = ["--n", "12", "--grid", "31", "--methods", "lm_scaled", "--no-figures",
            "--repeat", "1"]
    assert solvers.run(_args(tmp_path / "loud", *base)) == 0
    captured = capsys.readouterr()
    assert "bench solvers" in captured.err and "48/48 demand (100 %)" in captured.err
    assert "demand/s" not in captured.out
    assert "lm_scaled" in captured.out
    assert solvers.run(_args(tmp_path / "quiet", *base, "--quiet")) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and "lm_scaled" in captured.out
    assert not is_quiet()
