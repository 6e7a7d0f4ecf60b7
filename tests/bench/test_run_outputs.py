"""What `forceinv run` leaves behind: trajectory.parquet, the speed panel, the MCAP export."""

import json
import math
import sys

import matplotlib.pyplot as plt
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from forceinv import __version__, cli
from forceinv.bench import plots
from forceinv.bench.experiment import RunSpec, execute
from forceinv.sim.trajectory import COLUMNS, STEP_TIME_COLUMN, Trajectory

RUN = ["run", "--controller", "mpc", "--path", "circle(radius=10)", "--speed", "5"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("mpc_run")
    assert cli.main([*RUN, "--out", str(out)]) == 0
    return out


def test_run_writes_parquet_with_csv_columns_and_info(run_dir):
    assert {p.name for p in run_dir.iterdir()} >= {"trajectory.csv", "trajectory.parquet",
                                                    "metrics.json", "xy_cte.png"}
    table = pq.read_table(run_dir / "trajectory.parquet")
    csv = np.loadtxt(run_dir / "trajectory.csv", delimiter=",", skiprows=1)
    assert table.num_rows == csv.shape[0]
    for index, name in enumerate(COLUMNS):  # every CSV column, at full precision
        np.testing.assert_allclose(table.column(name).to_numpy(), csv[:, index], rtol=1e-8,
                                   atol=1e-12)
    types = {field.name: field.type for field in table.schema}
    assert types[STEP_TIME_COLUMN] == pa.float64()
    assert np.all(table.column(STEP_TIME_COLUMN).to_numpy() > 0)
    assert types["info.fallback"] == pa.bool_() and types["info.solved"] == pa.bool_()
    assert types["info.solver_status"] == pa.string()
    assert types["info.fallback_reason"] == pa.string()
    assert types["info.solve_time_us"] == pa.float64()
    assert types["info.iterations"] == pa.float64()
    solved = np.array(table.column("info.solved").to_pylist())
    # keys only re-planning steps have are null on the others
    gap = table.column("info.gap").to_pylist()
    assert all((value is None) != flag for value, flag in zip(gap, solved, strict=True))
    reasons = set(table.column("info.fallback_reason").to_pylist())
    assert "low_speed" in reasons and "none" in reasons  # standing start, then planning
    metadata = {k.decode(): v.decode() for k, v in table.schema.metadata.items()}
    assert metadata["controller"] == "mpc" and metadata["path"] == "circle(radius=10)"
    assert metadata["preset"] == "thesis_sedan" and metadata["plant"] == "model"
    assert metadata["mode"] == "default" and metadata["forceinv_version"] == __version__
    assert metadata["command"].startswith("forceinv run --controller mpc --path "
                                          "'circle(radius=10)' --speed 5.0")
    assert metadata["completed"] == "true"


def test_run_parquet_loads_back_as_the_run(run_dir):
    trajectory = Trajectory.from_parquet(run_dir / "trajectory.parquet")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert trajectory.controller == "mpc" and trajectory.completed
    solve = trajectory.info_series("solve_time_us")
    assert np.all(np.isfinite(solve) == trajectory.info_series("solved").astype(bool))
    finite = solve[np.isfinite(solve)]
    assert metrics["solve_time_us_median"] == pytest.approx(np.median(finite))
    assert metrics["solve_time_us_p95"] == pytest.approx(np.percentile(finite, 95))


def test_speed_panel_shows_reference_profile_and_driven_speed(monkeypatch, tmp_path):
    spec = RunSpec("stanley", "ellipse", 7.0)
    _, trajectory, prepared = execute(spec)
    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, file: figures.append(fig))
    plots.xy_and_cte(trajectory, prepared.original, prepared.tracked, tmp_path / "f.png")
    (fig,) = figures
    assert len(fig.axes) == 3
    speed_axes = fig.axes[2]
    lines = {line.get_label(): line for line in speed_axes.get_lines()}
    assert set(lines) == set(plots.SPEED_LABELS)
    driven = lines["driven v_x"]
    np.testing.assert_array_equal(driven.get_xdata(), trajectory["progress"])
    np.testing.assert_array_equal(driven.get_ydata(), trajectory["v_x"])
    achievable = lines["achievable profile (tracked)"]
    np.testing.assert_array_equal(achievable.get_ydata(), prepared.tracked.v_ref)
    # the original demand is the 7 m/s cap everywhere; the achievable profile is below it
    # where the ellipse's ends exceed the friction budget, and starts from rest
    reference = lines["reference speed"].get_ydata()
    np.testing.assert_allclose(reference, 7.0)
    assert achievable.get_ydata()[0] == 0.0 and np.min(achievable.get_ydata()[100:]) < 6.9
    assert trajectory["progress"][-1] == pytest.approx(prepared.tracked.length, abs=0.5)
    # no legend covers data: every legend lies outside every axes
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [ax.get_window_extent(renderer) for ax in fig.axes]
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert len(legends) == 2
    for legend in legends:
        extent = legend.get_window_extent(renderer)
        assert not any(extent.overlaps(box) for box in boxes)
    plt.close(fig)


def test_export_mcap_reads_back(run_dir, tmp_path):
    reader_module = pytest.importorskip("mcap.reader")
    out = tmp_path / "copy.mcap"
    assert cli.main(["export-mcap", str(run_dir), "--out", str(out)]) == 0
    assert cli.main(["export-mcap", str(run_dir)]) == 0
    assert (run_dir / "run.mcap").is_file()
    trajectory = Trajectory.from_parquet(run_dir / "trajectory.parquet")
    rows = len(trajectory)
    with open(out, "rb") as handle:
        reader = reader_module.make_reader(handle)
        summary = reader.get_summary()
        counts = {channel.topic: summary.statistics.channel_message_counts[channel_id]
                  for channel_id, channel in summary.channels.items()}
        assert counts == {"/pose": rows, "/velocity": rows, "/command": rows, "/tracking": rows,
                          "/controller": rows, "/metrics": 1}
        for channel in summary.channels.values():
            assert channel.message_encoding == "json"
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "jsonschema"
            assert json.loads(schema.data)["type"] == "object"
        pose_schema = json.loads(next(s.data for s in summary.schemas.values()
                                      if s.name == "forceinv.Pose"))
        assert set(pose_schema["properties"]) == {"time", "x", "y", "yaw", "roll"}
        controller_schema = json.loads(next(s.data for s in summary.schemas.values()
                                            if s.name == "forceinv.Controller"))
        assert controller_schema["properties"]["solved"]["type"] == ["boolean", "null"]
        assert controller_schema["properties"]["solver_status"]["type"] == ["string", "null"]
        row = rows // 2
        seen = {}
        for _, channel, message in reader.iter_messages(topics=["/pose", "/controller",
                                                                "/metrics"]):
            if message.sequence == row or channel.topic == "/metrics":
                seen[channel.topic] = (message.log_time, json.loads(message.data))
        metadata = {record.name: record.metadata for record in reader.iter_metadata()}
    log_time, pose = seen["/pose"]
    assert log_time == round(trajectory["time"][row] * 1e9)
    assert pose["x"] == trajectory["x"][row] and pose["yaw"] == trajectory["yaw"][row]
    _, controller = seen["/controller"]
    assert controller["solver_status"] == trajectory.info[row]["solver_status"]
    assert controller[STEP_TIME_COLUMN] == trajectory.step_times[row]
    solve = trajectory.info[row]["solve_time_us"]
    assert controller["solve_time_us"] == (None if math.isnan(solve) else solve)
    metrics_time, metrics = seen["/metrics"]
    assert metrics == json.loads((run_dir / "metrics.json").read_text())
    assert metrics_time == round(trajectory["time"][-1] * 1e9)
    assert metadata["forceinv"]["controller"] == "mpc"
    assert metadata["forceinv"]["command"].startswith("forceinv run")


def test_export_mcap_errors(tmp_path, capsys, monkeypatch):
    assert cli.main(["export-mcap", str(tmp_path)]) == 2
    assert "has no trajectory.parquet" in capsys.readouterr().err
    assert cli.main(["export-mcap", str(tmp_path / "nowhere")]) == 2
    assert "is not a folder" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "mcap.writer", None)  # as if mcap were not installed
    assert cli.main(["export-mcap", str(tmp_path)]) == 2
    assert "pip install 'forceinv[mcap]'" in capsys.readouterr().err
