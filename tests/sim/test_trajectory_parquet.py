"""The parquet log of a run: every CSV column, the step wall times and the flattened info."""

import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from forceinv import __version__
from forceinv.sim.trajectory import (
    COLUMNS,
    STEP_TIME_COLUMN,
    Trajectory,
    TrajectoryFileError,
    flatten_info,
)


def _trajectory(rows: int = 4) -> Trajectory:
    columns = {name: np.arange(rows, dtype=float) + 0.25 * i for i, name in enumerate(COLUMNS)}
    info = [
        {"solved": True, "solve_time_us": 1500.0, "status": "Solve_Succeeded",
         "iterations": 3, "solver": {"gap": 1e-6, "ok": True}},
        {"solved": False, "solve_time_us": math.nan, "status": "not_solved"},
        {"solved": False, "solve_time_us": math.nan, "status": "not_solved",
         "mixed": 2.0},
        {"solved": True, "solve_time_us": 900.0, "status": "Maximum_Iterations_Exceeded",
         "iterations": np.int64(5), "solver": {"gap": 0.01, "ok": False}, "mixed": True},
    ][:rows]
    return Trajectory(columns=columns, info=info, step_times=np.linspace(1e-4, 4e-4, rows),
                      path_name="ellipse (reshaped)", controller="mpc", completed=True,
                      diverged=False, stop_reason="completed")


def _nan_as_none(info: dict) -> dict:
    return {k: _nan_as_none(v) if isinstance(v, dict)
            else (None if isinstance(v, float) and math.isnan(v) else v)
            for k, v in info.items()}


def test_flatten_info_joins_nested_keys_with_dots():
    assert flatten_info({"a": 1.0, "b": {"c": True, "d": {"e": "x"}}}, "info.") == {
        "info.a": 1.0, "info.b.c": True, "info.b.d.e": "x"}


def test_parquet_holds_csv_columns_step_times_and_typed_info(tmp_path):
    trajectory = _trajectory()
    file = trajectory.to_parquet(tmp_path / "run.parquet", metadata={"plant": "model",
                                                                     "speed": 7.0})
    table = pq.read_table(file)
    assert table.column_names[: len(COLUMNS)] == list(COLUMNS)
    types = {field.name: field.type for field in table.schema}
    assert all(types[name] == pa.float64() for name in COLUMNS)
    assert types[STEP_TIME_COLUMN] == pa.float64()
    assert types["info.solved"] == pa.bool_()
    assert types["info.solve_time_us"] == pa.float64()
    assert types["info.iterations"] == pa.float64()  # ints and numpy ints are float64
    assert types["info.status"] == pa.string()
    assert types["info.solver.gap"] == pa.float64() and types["info.solver.ok"] == pa.bool_()
    assert types["info.mixed"] == pa.float64()  # a number and a bool: float64 (True = 1)
    # a key a step did not have is null there; a NaN the controller wrote stays NaN
    assert table.column("info.iterations").to_pylist() == [3.0, None, None, 5.0]
    assert table.column("info.mixed").to_pylist() == [None, None, 2.0, 1.0]
    solve = table.column("info.solve_time_us").to_pylist()
    assert solve[0] == 1500.0 and math.isnan(solve[1]) and solve[1] is not None
    assert table.column("info.solve_time_us").null_count == 0
    np.testing.assert_array_equal(table.column(STEP_TIME_COLUMN).to_numpy(),
                                  trajectory.step_times)
    metadata = {k.decode(): v.decode() for k, v in table.schema.metadata.items()}
    assert metadata["forceinv_version"] == __version__
    assert metadata["controller"] == "mpc" and metadata["plant"] == "model"
    assert metadata["speed"] == "7.0" and metadata["completed"] == "true"
    assert metadata["diverged"] == "false" and metadata["stop_reason"] == "completed"


def test_parquet_round_trip(tmp_path):
    trajectory = _trajectory()
    trajectory.columns["extra"] = np.array([1.0, 2.0, 3.0, 4.0])
    back = Trajectory.from_parquet(trajectory.to_parquet(tmp_path / "run.parquet",
                                                         metadata={"preset": "f1tenth"}))
    assert list(back.columns) == list(trajectory.columns)
    for name, values in trajectory.columns.items():
        np.testing.assert_array_equal(back[name], values)
    np.testing.assert_array_equal(back.step_times, trajectory.step_times)
    assert (back.path_name, back.controller, back.completed, back.diverged, back.stop_reason) \
        == ("ellipse (reshaped)", "mpc", True, False, "completed")
    assert back.metadata["preset"] == "f1tenth"
    assert back.info[0] == {"solved": True, "solve_time_us": 1500.0, "status": "Solve_Succeeded",
                            "iterations": 3.0, "solver": {"gap": 1e-6, "ok": True}}
    assert set(back.info[1]) == {"solved", "solve_time_us", "status"}  # missing keys stay out
    assert back.info[1]["solved"] is False and math.isnan(back.info[1]["solve_time_us"])
    assert back.info[3]["mixed"] == 1.0
    np.testing.assert_array_equal(back.info_series("iterations"), [3.0, np.nan, np.nan, 5.0])
    # the loaded log writes the same file again
    again = Trajectory.from_parquet(back.to_parquet(tmp_path / "again.parquet"))
    assert [_nan_as_none(step) for step in again.info] == [_nan_as_none(s) for s in back.info]
    assert again.metadata["preset"] == "f1tenth"


def test_parquet_without_info_or_step_times(tmp_path):
    trajectory = _trajectory()
    trajectory.info, trajectory.step_times = [], np.zeros(0)
    back = Trajectory.from_parquet(trajectory.to_parquet(tmp_path / "bare.parquet"))
    assert back.info == [] and back.step_times.size == 0
    np.testing.assert_array_equal(back["x"], trajectory["x"])


def test_parquet_errors(tmp_path):
    trajectory = _trajectory()
    trajectory.step_times = trajectory.step_times[:2]
    with pytest.raises(ValueError, match="step_times has 2 entries for 4 rows"):
        trajectory.to_parquet(tmp_path / "bad.parquet")
    assert not (tmp_path / "bad.parquet").exists()
    pq.write_table(pa.table({"time": [0.0, 1.0]}), tmp_path / "other.parquet")
    with pytest.raises(TrajectoryFileError, match="missing columns x, y"):
        Trajectory.from_parquet(tmp_path / "other.parquet")
    (tmp_path / "text.parquet").write_text("not parquet")
    with pytest.raises(TrajectoryFileError, match="not a parquet file"):
        Trajectory.from_parquet(tmp_path / "text.parquet")
    with pytest.raises(FileNotFoundError):
        Trajectory.from_parquet(tmp_path / "missing.parquet")
