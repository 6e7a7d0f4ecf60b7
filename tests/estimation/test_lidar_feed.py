"""LiDAR odometry feeding the EKF on the MuJoCo car (`forceinv run --odometry`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forceinv import cli
from forceinv.bench.experiment import RunSpec, build_path, corridor_arena, odometry_method, resolve
from forceinv.errors import OptionError
from forceinv.estimation import EstimatorSettings, SensorEstimator
from forceinv.estimation.ekf import OdometryNoise
from forceinv.estimation.pipeline import ScanPairNoise, mount_increment


def _se2(x, y, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def test_mount_increment_is_the_conjugated_sensor_motion():
    rng = np.random.default_rng(4)
    for _ in range(20):
        mount = rng.normal(size=3) * (0.3, 0.2, 1.0)
        sensor = rng.normal(size=3) * (0.5, 0.1, 0.2)
        body = _se2(*mount) @ _se2(*sensor) @ np.linalg.inv(_se2(*mount))
        expected = (body[0, 2], body[1, 2], math.atan2(body[1, 0], body[0, 0]))
        np.testing.assert_allclose(mount_increment(sensor, mount), expected, atol=1e-12)
    # a LiDAR ahead of the CG turning on the spot sees itself move sideways; the CG does not
    np.testing.assert_allclose(mount_increment((0.0, 0.0, 0.1), (0.0, 0.0, 0.0)),
                               (0.0, 0.0, 0.1))
    # the sensor 0.5 m ahead, the car yawing 0.1 rad about the CG: the sensor moved back
    # and sideways along its arc, which the mount takes off again
    sensor_motion = np.linalg.inv(_se2(0.5, 0, 0)) @ _se2(0, 0, 0.1) @ _se2(0.5, 0, 0)
    assert sensor_motion[0, 2] == pytest.approx(-0.5 * (1 - math.cos(0.1)))
    assert sensor_motion[1, 2] == pytest.approx(0.5 * math.sin(0.1))
    np.testing.assert_allclose(
        mount_increment((sensor_motion[0, 2], sensor_motion[1, 2], 0.1), (0.5, 0.0, 0.0)),
        (0.0, 0.0, 0.1), atol=1e-12)


def test_a_straight_corridor_leaves_the_motion_along_it_to_the_other_sensors():
    from forceinv.odometry.fused import icp_information

    x = np.linspace(-6.0, 6.0, 200)
    walls = np.vstack([np.column_stack((x, np.full_like(x, 1.5))),
                       np.column_stack((x, np.full_like(x, -1.5)))])
    information = icp_information(walls, walls, np.zeros(3))
    noise = ScanPairNoise(OdometryNoise(0.01, 0.002, 0.01, 0.01), information, np.eye(3))
    R = noise.covariance((0.5, 0.0, 0.0))
    floor = OdometryNoise(0.01, 0.002, 0.01, 0.01).covariance((0.5, 0.0, 0.0))
    assert R[0, 0] > 1e4 * R[1, 1]        # along the walls: no information
    assert R[1, 1] == pytest.approx(floor[1, 1], rel=0.05)  # across them: the floor
    assert np.all(np.linalg.eigvalsh(R) > 0)
    assert np.allclose(ScanPairNoise(OdometryNoise()).covariance((0.3, 0.0, 0.1)),
                       OdometryNoise().covariance((0.3, 0.0, 0.1)))


def test_corridor_walls_are_cut_open_where_a_figure8_crosses_itself():
    path = build_path("figure8", 7.0, None)
    arena = corridor_arena(path, 3.0)
    centre = np.column_stack((path.x, path.y))
    pieces = [line for line, _ in arena.boundaries]
    assert len(pieces) >= 4 and arena.walls
    for line in pieces:
        distance = np.min(np.hypot(*(line[:, None, :] - centre[None, :, :]).transpose(2, 0, 1)),
                          axis=1)
        assert np.all(distance > 2.8)     # no wall inside the corridor, crossing included
    # a closed path without crossings keeps its two closed rings
    ring = corridor_arena(build_path("ellipse", 7.0, None), 3.0)
    assert [closed for _, closed in ring.boundaries] == [True, True]


@pytest.fixture(scope="module")
def slalom_runs():
    pytest.importorskip("mujoco")
    runs = {}
    for odometry in (None, "svd_icp[metric=line]"):
        spec = RunSpec("curvature_feedback_inverse", "slalom", 7.0,
                       internal_model="enhanced_calibrated", plant="mujoco", estimator="ekf",
                       odometry=odometry, mocap_rate=0, arena_width=3.0, distance=60.0)
        runs[odometry] = resolve(spec).execute()
    return runs


def _position_error(trajectory):
    return np.hypot(trajectory.info_series("estimate_error_x"),
                    trajectory.info_series("estimate_error_y"))


def test_lidar_odometry_bounds_the_drift_without_motion_capture(slalom_runs):
    imu_only = _position_error(slalom_runs[None][1])
    row, trajectory, _ = slalom_runs["svd_icp[metric=line]"]
    lidar = _position_error(trajectory)
    assert not row["diverged"]
    assert np.all(np.isfinite(lidar))
    assert np.max(lidar) < 0.5
    assert np.max(lidar) < 0.4 * np.max(imu_only)
    accepted = trajectory.info_series("estimate_odometry_accepted")[-1]
    rejected = trajectory.info_series("estimate_odometry_rejected")[-1]
    # one increment per 10 Hz revolution, nearly all through the gate
    duration = trajectory.info_series("estimate_odometry_accepted").size * 0.004
    assert accepted >= 0.8 * 10 * duration
    assert rejected <= 0.05 * accepted


@pytest.mark.parametrize("options, match", [
    ({"odometry": "nope"}, "invalid odometry='nope'"),
    ({"odometry": "svd_icp,kiss_icp"}, "invalid odometry"),
    ({"odometry": "svd_icp[metric]"}, "expected key=value"),
    ({"odometry": "svd_icp", "estimator": "none"}, "needs estimator='ekf'"),
    ({"odometry": "svd_icp"}, "needs walls"),
    ({"mocap_rate": -1.0}, "invalid mocap_rate=-1.0"),
    ({"mocap_rate": math.nan}, "invalid mocap_rate"),
    ({"mocap_rate": 5.0, "estimator": "none"}, "needs estimator='ekf'"),
    ({"arena_width": 0.0}, "invalid arena_width=0.0"),
    ({"arena_width": 3.0, "plant": "model", "estimator": "none"}, "needs plant='mujoco'"),
])
def test_bad_option_values_give_one_clear_error(options, match):
    fields = {"estimator": "ekf", "plant": "mujoco", **options}
    with pytest.raises(OptionError, match=match):
        RunSpec("stanley", "ellipse", 5.0, **fields)


def test_an_unknown_odometry_setting_is_named():
    assert odometry_method("svd_icp[metric=line]") == ("svd_icp", {"metric": "line"})
    spec = RunSpec("stanley", "ellipse", 5.0, plant="mujoco", estimator="ekf",
                   odometry="svd_icp[metrik=line]", arena_width=3.0)
    pytest.importorskip("mujoco")
    with pytest.raises(OptionError, match="metrik"):
        resolve(spec)


def test_estimator_settings_and_mount_errors():
    with pytest.raises(OptionError, match="estimator.odometry='nope'"):
        EstimatorSettings(odometry="nope")
    with pytest.raises(OptionError, match="without estimator.odometry"):
        EstimatorSettings(odometry_settings={"metric": "line"})
    with pytest.raises(OptionError, match="odometry_noise"):
        EstimatorSettings(odometry="svd_icp", odometry_noise=0.1)
    mounts = {"front": (1.0, 0.0, 0.0), "rear": (-1.0, 0.0, 0.0)}
    with pytest.raises(OptionError, match="needs a LiDAR"):
        SensorEstimator(mounts, 0.3, 1.2, EstimatorSettings(odometry="svd_icp"))


def test_cli_refuses_a_bad_odometry_method_before_running(tmp_path, capsys):
    code = cli.main(["run", "--plant", "mujoco", "--controller", "stanley", "--path", "ellipse",
                     "--speed", "5", "--estimator", "ekf", "--odometry", "nope",
                     "--out", str(tmp_path / "run")])
    assert code != 0
    err = capsys.readouterr().err
    assert "invalid odometry='nope'" in err and "Traceback" not in err
    assert not (tmp_path / "run" / "trajectory.csv").exists()
