"""The estimator on the MuJoCo car and `forceinv run --estimator ekf`."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forceinv.bench.experiment import RunSpec, resolve
from forceinv.errors import OptionError
from forceinv.estimation import (
    EstimatingController,
    EstimatorSettings,
    SensorEstimator,
    wrap_angle,
)
from forceinv.interfaces import Command, Observation

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def ekf_run():
    spec = RunSpec("curvature_feedback_inverse", "figure8", 7.0,
                   internal_model="enhanced_calibrated", plant="mujoco", estimator="ekf",
                   distance=50.0)
    return resolve(spec).execute()


def test_the_controller_drives_from_the_estimate_and_the_log_keeps_the_truth(ekf_run):
    row, trajectory, _ = ekf_run
    assert row["completed"] and not row["diverged"]
    error_x = trajectory.info_series("estimate_error_x")
    error_y = trajectory.info_series("estimate_error_y")
    assert np.all(np.isfinite(error_x)) and np.sqrt(np.mean(error_x ** 2 + error_y ** 2)) < 0.05
    assert np.sqrt(np.mean(trajectory.info_series("estimate_error_yaw") ** 2)) < 0.02
    assert np.sqrt(np.mean(trajectory.info_series("estimate_error_v_x") ** 2)) < 0.2
    # the logged state is the plant's truth: the estimate differs from it by the errors
    assert np.any(error_x != 0.0)
    assert trajectory.info_series("estimate_rejected")[-1] >= 0


def test_estimate_on_the_mujoco_car_without_motion_capture_tracks_the_truth():
    from forceinv.params import load_preset
    from forceinv.plants.mujoco import MujocoPlant, SensorConfig

    params = load_preset("thesis_sedan")
    plant = MujocoPlant(params, sensors=SensorConfig(lidar=None, seed=2))
    truth = plant.reset(Observation(time=0.0, x=1.0, y=2.0, yaw=3.0, v_x=8.0))
    estimator = SensorEstimator(plant.sensors.config.imu.mounts(params),
                                plant.geometry.wheel_radius, params.cg_to_front,
                                EstimatorSettings(mocap_rate=None))
    plant.sensors.pop()
    estimator.reset(truth)
    errors = []
    for k in range(1000):  # 4 s weaving, accelerating: dead reckoning on IMUs and wheels
        truth = plant.step(Command(steer=0.04 * math.sin(0.006 * k), drive_force=600.0))
        estimate = estimator.process(plant.sensors.pop(), truth)
        errors.append((estimate.v_x - truth.v_x, wrap_angle(estimate.yaw - truth.yaw),
                       math.hypot(estimate.x - truth.x, estimate.y - truth.y)))
    errors = np.abs(np.array(errors))
    assert errors[:, 0].max() < 0.1  # the wheel speeds hold v_x
    assert errors[:, 1].max() < 0.02  # the gyros hold the yaw across +-pi
    assert errors[-1, 2] < 0.5


def test_apriltag_poses_from_the_camera_frames_pull_the_estimate():
    from types import SimpleNamespace

    from forceinv.plants.mujoco.sensors import SensorReadings

    estimator = SensorEstimator({"front": (1.0, 0, 0), "rear": (-1.0, 0, 0)}, 0.3, 1.2,
                                EstimatorSettings(mocap_rate=None))
    start = Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=0.0)
    estimator.reset(start)
    tag_fix = SimpleNamespace(time=0.0, pose=(0.08, -0.05, 0.02))
    unseen = SimpleNamespace(time=0.0, pose=None)  # a frame without a known tag
    estimate = estimator.process(SensorReadings(camera=[unseen, tag_fix]), start)
    assert estimator.ekf.stats["apriltag"].accepted == 1
    assert 0.0 < estimate.x < 0.08 and -0.05 < estimate.y < 0.0 and 0.0 < estimate.yaw < 0.02


def test_estimator_needs_the_mujoco_plant_and_a_known_name():
    with pytest.raises(OptionError, match="MuJoCo"):
        RunSpec("stanley", "circle", 5.0, estimator="ekf")
    with pytest.raises(OptionError, match="estimator"):
        RunSpec("stanley", "circle", 5.0, plant="mujoco", estimator="ukf")
    with pytest.raises(OptionError, match="IMU"):
        EstimatingController(object(), object())
    with pytest.raises(OptionError):
        EstimatorSettings(mocap_rate=0.0)


def test_runs_without_an_estimator_keep_their_identity():
    spec = RunSpec("stanley", "circle", 5.0)
    assert "estimator" not in spec.run_id()
    assert RunSpec("stanley", "circle", 5.0, plant="mujoco", estimator="ekf").run_id() != \
        RunSpec("stanley", "circle", 5.0, plant="mujoco").run_id()


def test_the_cli_refuses_the_estimator_on_the_model_plant(tmp_path, capsys):
    from forceinv.cli import main

    code = main(["run", "--controller", "stanley", "--path", "circle", "--speed", "5",
                 "--estimator", "ekf", "--out", str(tmp_path / "out")])
    assert code != 0 and "MuJoCo" in capsys.readouterr().err


def test_forceinv_run_with_the_ekf_writes_the_errors_beside_the_true_state(tmp_path):
    pyarrow_parquet = pytest.importorskip("pyarrow.parquet")
    from forceinv.cli import main

    out = tmp_path / "ekf"
    code = main(["-q", "run", "--controller", "curvature_feedback_inverse", "--path",
                 "circle(radius=15)", "--speed", "5", "--plant", "mujoco", "--estimator", "ekf",
                 "--out", str(out)])
    assert code == 0
    table = pyarrow_parquet.read_table(out / "trajectory.parquet")
    metadata = {k.decode(): v.decode() for k, v in table.schema.metadata.items()}
    assert metadata["estimator"] == "ekf" and "--estimator ekf" in metadata["command"]
    columns = table.column_names
    for name in ("x", "y", "yaw", "info.estimate_error_x", "info.estimate_error_yaw",
                 "info.estimate_rejected"):
        assert name in columns
    radius = np.hypot(np.asarray(table["x"]), np.asarray(table["y"]))  # about the origin
    assert np.sqrt(np.mean((radius - 15.0) ** 2)) < 0.3  # the true car stays on the circle
