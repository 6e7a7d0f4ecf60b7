import math

import numpy as np
import pytest

from forceinv import params
from forceinv.bench.metrics import METRIC_COLUMNS, compute_metrics
from forceinv.control.base import Command, Controller, Observation, SpeedPI
from forceinv.control.tracking import PathTracker
from forceinv.paths import circle, figure8, slalom
from forceinv.plants import ModelPlant
from forceinv.sim.rollout import rollout, start_observation
from forceinv.sim.trajectory import COLUMNS, Trajectory

SEDAN = params.load_preset("thesis_sedan")


class _Stanley(Controller):
    """A minimal Stanley law used to exercise the rollout machinery."""

    name = "test_stanley"

    def reset(self, path, params):
        super().reset(path, params)
        self.front = PathTracker(path, params, "front")
        self.cg = PathTracker(path, params, "cg")
        self.speed = SpeedPI()

    def _step(self, observation):
        front = self.front.update(observation)
        cg = self.cg.update(observation)
        steer = -front.heading_error + math.atan2(-front.cross_track_error, 1.0 + observation.v_x)
        accel = self.speed.accel(observation.time, observation.v_x, cg.v_ref, self.params)
        return Command(steer, self.params.mass * accel), {"feasible": 1.0, "iterations": 2.0}


def test_plant_sign_smoke_test():
    for model in ("enhanced", "dynamic"):
        plant = ModelPlant(SEDAN, model=model)
        plant.reset(Observation(0.0, 0, 0, 0, v_x=10.0, steer=0.1))
        after = plant.step(Command(steer=0.1, drive_force=0.0))
        assert after.v_y > 0 and after.yaw_rate > 0, model


def test_plant_saturates_actuators_and_lags_the_steer():
    plant = ModelPlant(SEDAN, model="dynamic")
    plant.reset(Observation(0.0, 0, 0, 0, v_x=10.0))
    assert plant.saturate(Command(steer=1.0, drive_force=1e6)) == (
        SEDAN.steer_max,
        SEDAN.mass * SEDAN.accel_max,
    )
    first = plant.step(Command(steer=0.2, drive_force=0.0))
    assert first.steer == pytest.approx(0.2 * (1 - math.exp(-0.004 / SEDAN.steer_lag)))
    enhanced = ModelPlant(SEDAN, model="enhanced")
    enhanced.reset(Observation(0.0, 0, 0, 0, v_x=10.0))
    assert 0 < enhanced.step(Command(steer=0.2, drive_force=0.0)).steer < 0.02


def test_process_noise_is_seeded():
    runs = []
    for _ in range(2):
        plant = ModelPlant(SEDAN, process_noise=0.5, seed=3)
        plant.reset(Observation(0.0, 0, 0, 0, v_x=10.0))
        runs.append([plant.step(Command(0.01, 0.0)).v_y for _ in range(50)])
    assert runs[0] == runs[1]
    quiet = ModelPlant(SEDAN)
    quiet.reset(Observation(0.0, 0, 0, 0, v_x=10.0))
    assert [quiet.step(Command(0.01, 0.0)).v_y for _ in range(50)] != runs[0]


def test_bad_plant_arguments():
    with pytest.raises(ValueError, match="unknown plant model"):
        ModelPlant(SEDAN, model="warp")
    with pytest.raises(ValueError, match="dt"):
        ModelPlant(SEDAN, dt=-1.0)
    with pytest.raises(ValueError, match="non-finite"):
        ModelPlant(SEDAN).reset(Observation(0.0, float("nan"), 0, 0, 1.0))


def test_rollout_completes_a_lap_and_logs_everything(tmp_path):
    path = circle(15.0, speed=5.0)
    trajectory = rollout(
        ModelPlant(SEDAN),
        _Stanley(),
        path,
        SEDAN,
        initial=start_observation(path, lateral_offset=0.5),
    )
    assert trajectory.completed and not trajectory.diverged
    assert trajectory["progress"][-1] == pytest.approx(path.length, abs=0.1)
    assert trajectory.duration == pytest.approx(path.length / 5.0, rel=0.05)
    assert abs(trajectory["cte"][0]) == pytest.approx(0.5, abs=1e-3)
    csv = trajectory.to_csv(tmp_path / "run.csv")
    again = Trajectory.from_csv(csv)
    np.testing.assert_allclose(again["cte"], trajectory["cte"], rtol=1e-8, atol=1e-9)
    trajectory.to_parquet(tmp_path / "run.parquet")
    assert (tmp_path / "run.parquet").stat().st_size > 0
    row = compute_metrics(
        trajectory,
        path,
        minimum_time=path.length / 5.0,
        labels={"controller": "test_stanley", "path": "circle", "speed": 5.0},
    )
    assert set(row) == set(METRIC_COLUMNS)
    assert row["rms_cte"] == pytest.approx(row["rms_cte_tracked"], rel=1e-6)
    assert row["rms_cte"] < 0.3 and not row["diverged"]
    assert row["feasibility_rate"] == 1.0 and row["mean_iters"] == 2.0
    assert 0.98 <= row["time_ratio_to_limit"] < 1.1  # starts 0.5 m inside the circle


def test_rollout_stops_on_divergence():
    class Straight(_Stanley):
        def _step(self, observation):
            return Command(0.0, 0.0), {}

    path = circle(15.0, speed=8.0)
    trajectory = rollout(ModelPlant(SEDAN), Straight(), path, SEDAN)
    assert trajectory.diverged and not trajectory.completed and trajectory.stop_reason == "diverged"
    row = compute_metrics(trajectory, path)
    assert row["diverged"] and math.isnan(row["traverse_time"])


def test_rollout_on_open_and_crossing_paths():
    for path in (slalom(speed=5.0), figure8(speed=4.0)):
        trajectory = rollout(ModelPlant(SEDAN), _Stanley(), path, SEDAN)
        assert trajectory.completed, path.name
        assert np.all(np.diff(trajectory["progress"]) > -0.2)


def test_column_layout():
    assert COLUMNS[:9] == ("time", "x", "y", "yaw", "v_x", "v_y", "yaw_rate", "steer", "roll")
