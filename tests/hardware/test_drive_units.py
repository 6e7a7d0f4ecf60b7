"""The host control loop (forceinv.hardware.drive) and the hardware CLI, without the twin."""

from __future__ import annotations

import json
import math
import threading

import pytest

from forceinv import cli
from forceinv.errors import OptionError
from forceinv.hardware import drive
from forceinv.hardware.driver import WriteRecord
from forceinv.paths import make


def test_mocap_velocity_is_the_slope_of_the_positions():
    filter_ = drive.MocapVelocity(window=4)
    assert filter_.velocity() == (0.0, 0.0)
    for k in range(10):
        t = k / 120
        filter_.add(t, 1.0 + 2.0 * t, -3.0 * t)
    filter_.add(5 / 120, 99.0, 99.0)  # not after the last pose: ignored
    v_x, v_y = filter_.velocity()
    assert v_x == pytest.approx(2.0) and v_y == pytest.approx(-3.0)
    with pytest.raises(OptionError):
        drive.MocapVelocity(window=1)


def test_mocap_body_velocity_on_a_circle_has_no_lag_bias():
    radius, speed, slip = 2.0, 2.0, 0.05  # nose turned in by the body slip angle
    rate = speed / radius
    filter_ = drive.MocapVelocity(window=6)
    for k in range(12):
        t = k / 120
        angle = rate * t
        filter_.add(t, radius * math.cos(angle), radius * math.sin(angle),
                    angle + math.pi / 2 - slip)
    v_x, v_y = filter_.body_velocity()
    assert v_x == pytest.approx(speed * math.cos(slip), rel=1e-3)
    assert v_y == pytest.approx(speed * math.sin(slip), rel=2e-2)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5, math.pi - 1e-3])
def test_yaw_of_quaternion(yaw):
    q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    assert drive.yaw_of_quaternion(*q) == pytest.approx(yaw)


def test_latency_pairs_each_step_with_its_first_write():
    ms = 1_000_000
    steps = [(0, 1 * ms, 1 * ms + 50), (10 * ms, 11 * ms, 11 * ms + 50),
             (20 * ms, 21 * ms, 21 * ms + 50)]
    writes = [WriteRecord(0, 5 * ms, 1500, 1500),  # keep-alive before the first step
              WriteRecord(1 * ms + 10, 2 * ms, 1600, 1500),
              WriteRecord(1 * ms + 10, 9 * ms, 1600, 1500),  # its keep-alive repeat
              WriteRecord(11 * ms + 20, 13 * ms, 1650, 1500),
              WriteRecord(25 * ms, 26 * ms, 1500, 1500)]  # a watchdog neutral, not a step
    stats = drive.latency_stats(steps, writes)  # the third step was never written
    assert stats["latency_samples"] == 2
    assert stats["latency_ms_median"] == pytest.approx(2.5)
    assert stats["latency_ms_max"] == pytest.approx(3.0)
    assert math.isnan(drive.latency_stats([], [])["latency_ms_median"])


def test_drive_settings_are_checked():
    with pytest.raises(OptionError, match="stale_s"):
        drive.DriveSettings(serial="loop://", stale_s=0)
    with pytest.raises(OptionError, match="laps"):
        drive.DriveSettings(serial="loop://", laps=-1)


def test_drive_gives_up_without_telemetry_and_still_writes_neutral_and_summary(tmp_path):
    from forceinv import control, params

    vehicle = params.load_preset("f1tenth")
    path = make("circle", radius=2.0, speed=2.0)
    settings = drive.DriveSettings(serial="loop://", telemetry_port=0, natnet_port=0,
                                   start_timeout=0.3)
    with pytest.raises(OptionError, match="no telemetry on UDP port"):
        drive.drive(control.make("pure_pursuit"), vehicle, path, settings, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stop_reason"] == "error" and summary["control_steps"] == 0
    assert summary["lines_written"] >= 1 and summary["write_errors"] == 0
    assert (tmp_path / "session.mcap").is_file()


def test_drive_stops_on_its_event(tmp_path):
    from forceinv import control, params

    stop = threading.Event()
    stop.set()
    settings = drive.DriveSettings(serial="loop://", telemetry_port=0, natnet_port=0)
    summary = drive.drive(control.make("pure_pursuit"), params.load_preset("f1tenth"),
                          make("circle", radius=2.0, speed=2.0), settings, tmp_path, stop=stop)
    assert summary["stop_reason"] == "stopped" and summary["packets_lost"] == 0


def test_build_host_controller_matches_forceinv_run():
    controller, vehicle, tracked, original = drive.build_host_controller(
        "curvature_feedback_inverse", "circle(radius=2)", 2.0)
    assert vehicle.name == "f1tenth" or vehicle.wheelbase < 1.0
    assert original.length == pytest.approx(2 * math.pi * 2.0, rel=1e-3)
    assert tracked.length == pytest.approx(original.length, rel=1e-3)
    assert controller.internal_model_name == "enhanced_calibrated"  # as on --plant mujoco


def test_hardware_group_lists_twin_and_drive(capsys):
    assert cli.main(["hardware", "--help"]) == 0
    text = capsys.readouterr().out
    assert "twin" in text and "drive" in text
    assert cli.main(["hardware", "drive", "--help"]) == 0
    assert "--serial" in capsys.readouterr().out


def test_hardware_drive_user_errors_exit_2(tmp_path, capsys):
    base = ["hardware", "drive", "--path", "circle(radius=2)", "--speed", "2",
            "--serial", "loop://", "--out", str(tmp_path)]
    assert cli.main([*base, "--controller", "no_such_controller"]) == 2
    assert "no_such_controller" in capsys.readouterr().err
    assert cli.main([*base, "--controller", "pure_pursuit", "--natnet-version", "four"]) == 2
    assert "NatNet version" in capsys.readouterr().err
