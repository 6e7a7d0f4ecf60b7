"""`forceinv bench odometry --quick` on two sessions and two methods, and its failure rows."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from forceinv import cli

SESSIONS = "room_figure8_2ms,corridor_2ms"
METHODS = "svd_icp,curvature_icp"


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("odometry")
    status = cli.main(["bench", "odometry", "--quick", "--names", SESSIONS, "--methods", METHODS,
                       "--out", str(out), "--quiet"])
    return status, out


def test_quick_bench_writes_the_table_rows_and_figures(quick_run, capsys):
    status, out = quick_run
    assert status == 0
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert [(r["session"], r["method"]) for r in rows] == [
        (s, m) for s in SESSIONS.split(",") for m in METHODS.split(",")]
    assert all(r["status"] == "ok" for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert [line["method"] for line in summary["table"]] == METHODS.split(",")
    assert sum(line["wins"] for line in summary["table"]) == 2
    room = next(r for r in rows if r["session"] == "room_figure8_2ms" and
                r["method"] == "svd_icp")
    assert float(room["ate"]) < 0.2 and float(room["median_ms"]) > 0
    assert summary["goals"]["best_method"] in METHODS.split(",")
    for name in SESSIONS.split(","):
        assert (out / "figures" / f"{name}.png").stat().st_size > 10_000
        assert (out / "sessions" / f"{name}_quick.npz").exists()
    assert "svd_icp" in (out / "table.md").read_text()


def test_a_method_that_raises_is_a_failed_row_with_its_reason(quick_run, monkeypatch):
    _, out = quick_run
    import forceinv.odometry as odometry
    from forceinv.bench import odometry as bench

    real_make = odometry.make

    class Exploding:
        deskews = False

        def update(self, scan):
            if scan.time > 1.0:
                raise RuntimeError("lost track")
            return np.zeros(3)

    monkeypatch.setattr(odometry, "make",
                        lambda name, **kw: Exploding() if name == "svd_icp" else real_make(name))
    summary = bench.run_benchmark(["svd_icp", "curvature_icp"], out, quick=True,
                                  names=["corridor_2ms"], figures=False)
    failed = [r for r in summary["rows"] if r["status"] == "failed"]
    assert len(failed) == 1 and "RuntimeError: lost track" in failed[0]["reason"]
    line = summary["table"][0]
    assert line["failed"] == 1 and line["ok"] == 0 and np.isnan(line["ate"])
    assert summary["table"][1]["ok"] == 1


def test_a_missing_package_is_a_skipped_row(quick_run, monkeypatch):
    _, out = quick_run
    from forceinv.bench import odometry as bench
    from forceinv.odometry import methods

    monkeypatch.setitem(methods._REGISTRY, "small_gicp", "forceinv.odometry.no_such:Thing")
    summary = bench.run_benchmark(["small_gicp"], out, quick=True, names=["corridor_2ms"],
                                  figures=False)
    assert summary["rows"][0]["status"] == "skipped"
    assert "not available" in summary["rows"][0]["reason"]


def test_bad_command_lines_exit_with_one_clear_line(tmp_path, capsys):
    assert cli.main(["bench", "odometry", "--methods", "warp", "--out", str(tmp_path)]) == 2
    assert "unknown odometry method 'warp'" in capsys.readouterr().err
    assert cli.main(["bench", "odometry", "--sessions", str(tmp_path / "none"), "--out",
                     str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_recorded_csv_sessions_run_through_the_bench(tmp_path):
    from forceinv.bench import odometry as bench
    from forceinv.odometry import se2

    from .synthetic import room_scan

    motion = np.array([0.1, 0.0, 0.03])
    poses = [np.array([-1.0, 0.0, 0.0])]
    for _ in range(9):
        poses.append(se2.compose(poses[-1], motion))
    rows = ["time,angle,range"]
    for k, pose in enumerate(poses):
        scan = room_scan(pose, 0.1 * k)
        rows += [f"{scan.time},{a},{r}" for a, r in zip(scan.angles, scan.ranges, strict=True)]
    folder = tmp_path / "logs"
    folder.mkdir()
    (folder / "lab_scans.csv").write_text("\n".join(rows) + "\n")
    truth = ["time,x,y,yaw"] + [f"{0.1 * k},{p[0]},{p[1]},{p[2]}" for k, p in enumerate(poses)]
    (folder / "lab_truth.csv").write_text("\n".join(truth) + "\n")
    summary = bench.run_benchmark(["svd_icp"], tmp_path / "out", session_dir=folder,
                                  figures=True)
    row = summary["rows"][0]
    assert row["session"] == "lab" and row["status"] == "ok" and row["ate"] < 0.01
    assert (tmp_path / "out" / "figures" / "lab.png").exists()


def test_method_lists_carry_settings_under_their_label():
    from forceinv.bench.odometry import parse_methods
    from forceinv.errors import OptionError

    assert parse_methods("svd_icp, svd_icp[metric=line,map_keyframes=8,deskew=false]") == [
        ("svd_icp", "svd_icp", {}),
        ("svd_icp[metric=line,map_keyframes=8,deskew=false]", "svd_icp",
         {"metric": "line", "map_keyframes": 8, "deskew": False})]
    for bad in ("svd_icp[metric=line", "svd_icp[metric]", ","):
        with pytest.raises(OptionError):
            parse_methods(bad)
