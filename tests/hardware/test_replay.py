"""Replay of session logs in MuJoCo (thesis C.3.2): the same simulator gives ~zero IMU error,
a perturbed car does not; thesis raw_stream_log CSVs load and replay."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("mcap")

from forceinv import params as parameters  # noqa: E402
from forceinv.cli import main  # noqa: E402
from forceinv.errors import PathError  # noqa: E402
from forceinv.hardware import lines  # noqa: E402
from forceinv.hardware.pwm import PwmMap  # noqa: E402
from forceinv.hardware.replay import (  # noqa: E402
    IMU_CHANNELS,
    load_log,
    replay,
    simulate_session,
)

DURATION = 4.0


def program(t: float) -> tuple[float, float]:
    """Stand, accelerate, then weave: a known pulse-width programme."""
    if t < 0.3:
        return 1500.0, 1500.0
    throttle = 1580.0 if t < 2.0 else 1550.0
    steering = 1500.0 if t < 1.2 else 1500.0 + 120.0 * math.sin(2 * math.pi * 0.7 * (t - 1.2))
    return throttle, round(steering)


def make_session(path, params=None):
    from forceinv.plants.mujoco import MujocoPlant
    from forceinv.plants.mujoco.sensors import ImuConfig, SensorConfig

    params = params or parameters.resolve("f1tenth")
    plant = MujocoPlant(params, dt=0.004, sensors=SensorConfig(imu=ImuConfig.ideal(),
                                                               wheel_speeds=None, lidar=None))
    return simulate_session(path, plant, PwmMap.from_preset("f1tenth"), program, DURATION)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "session.mcap"
    counts = make_session(path)
    return path, counts


@pytest.fixture(scope="module")
def nominal(session):
    path, _ = session
    log = load_log(path)
    return log, replay(log, parameters.resolve("f1tenth"), PwmMap.from_preset("f1tenth"))


def test_session_holds_the_programme(session):
    path, counts = session
    log = load_log(path)
    assert log.command_time.size == counts["/commands"] == round(DURATION / 0.02)
    assert np.allclose(np.diff(log.command_time), 0.02, atol=1e-9)
    expected = np.array([program(t) for t in log.command_time])
    assert np.array_equal(log.throttle_us, expected[:, 0])
    assert np.array_equal(log.steering_us, expected[:, 1])
    # 104 Hz IMU on the 4 ms step grid, at rest the accelerometers read +g on z
    assert abs(log.imu_time.size - 104 * DURATION) <= 2
    assert np.allclose(log.imu[:5, 2], 9.81, atol=0.05)
    assert log.mocap_time.size == counts["/mocap"] and log.body_id == 1


def test_replay_of_the_same_simulator_is_near_zero(nominal):
    log, result = nominal
    assert set(result.rmse) == set(IMU_CHANNELS)
    assert result.time.size >= log.imu_time.size - 2
    for index, name in enumerate(IMU_CHANNELS):
        scale = float(np.sqrt(np.mean(result.logged[:, index] ** 2)))
        # float32 telemetry is the only difference
        assert result.rmse[name] <= 1e-5 * max(scale, 1.0), name
    # the run moved: yaw rate and lateral acceleration are far from zero
    assert np.max(np.abs(result.logged[:, IMU_CHANNELS.index("front_gyro_z")])) > 0.3
    assert np.max(np.abs(result.logged[:, IMU_CHANNELS.index("front_accel_y")])) > 1.0


def test_replay_on_a_perturbed_car_has_larger_error(nominal):
    log, result = nominal
    base = parameters.resolve("f1tenth")
    heavier = base.replace(mass=1.3 * base.mass, yaw_inertia=1.3 * base.yaw_inertia)
    perturbed = replay(log, heavier, PwmMap.from_preset("f1tenth"))
    for name in ("front_accel_x", "front_accel_y", "front_gyro_z", "rear_gyro_z"):
        assert perturbed.rmse[name] > 1e3 * max(result.rmse[name], 1e-9), name
        assert perturbed.rmse[name] > 0.02, name


def test_replay_command_writes_table_json_and_figure(session, tmp_path, capsys):
    path, _ = session
    out = tmp_path / "out"
    assert main(["-q", "hardware", "replay", str(path), "--preset", "f1tenth", "--out",
                 str(out)]) == 0
    text = capsys.readouterr().out
    assert "front_gyro_z" in text and "RMSE" in text
    report = json.loads((out / "replay.json").read_text())
    assert set(report["rmse"]) == set(IMU_CHANNELS)
    assert max(report["rmse"].values()) < 1e-4
    assert report["samples"] > 300 and report["settings"]["preset"] == "f1tenth"
    assert (out / "replay.png").stat().st_size > 10_000
    header = (out / "replay.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and len(header) == 25


def test_thesis_raw_stream_log_loads_and_replays(nominal, tmp_path):
    """The synthetic session written in the thesis' raw_stream_log layout replays as well."""
    log, result = nominal
    rows = []
    for t, imu in zip(log.imu_time, log.imu, strict=True):
        index = np.searchsorted(log.command_time, t + 1e-6, side="right") - 1
        throttle, steering = log.throttle_us[index], log.steering_us[index]
        front_accel, front_gyro, rear_accel, rear_gyro = imu.reshape(4, 3)
        values = [*front_accel, *rear_accel, *front_gyro, *rear_gyro, *[math.nan] * 6, 0.0,
                  throttle, steering, 1 / 104, 0.0, 0.0]
        rows.append([int(round(t * 1e9)) + 5_000_000_000] + [float(v) for v in values])
    csv_path = lines.write_log(tmp_path / "raw_stream_log-20240101.csv",
                               lines.RAW_STREAM_LOG, rows)
    loaded = load_log(csv_path)
    assert loaded.kind == "raw_stream_log" and loaded.command_time.size == len(rows)
    assert np.allclose(loaded.imu, log.imu[: len(rows)], equal_nan=True)
    replayed = replay(loaded, parameters.resolve("f1tenth"), PwmMap.from_preset("f1tenth"))
    # the CSV's commands are the IMU-rate samples of the held commands: the run is the
    # same up to the command timing (one IMU period at most), far below a perturbed car
    gyro = IMU_CHANNELS.index("front_gyro_z")
    scale = float(np.sqrt(np.mean(result.logged[:, gyro] ** 2)))
    assert replayed.rmse["front_gyro_z"] < 0.05 * scale


def test_replay_needs_imu_samples(tmp_path):
    from forceinv.hardware.recorder import Recorder

    path = tmp_path / "commands_only.mcap"
    with Recorder(path) as recorder:
        for k in range(10):
            recorder.command(1550, 1500, time_ns=10**9 + k * 20_000_000)
    with pytest.raises(PathError, match="no IMU samples"):
        replay(load_log(path), parameters.resolve("f1tenth"), PwmMap.from_preset("f1tenth"))
    assert main(["-q", "hardware", "replay", str(path), "--out", str(tmp_path / "o")]) == 2
