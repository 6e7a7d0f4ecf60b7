"""The simulator side of the twin (forceinv.hardware.twin) without the firmware executable."""

from __future__ import annotations

import math
import shutil
import stat
import threading
import time

import numpy as np
import pytest

from forceinv.bench.mcap_export import MissingDependencyError
from forceinv.errors import OptionError
from forceinv.hardware import twin
from forceinv.hardware.listener import TelemetryListener
from forceinv.hardware.natnet_client import NatNetClient
from forceinv.hardware.pwm import PwmMap
from forceinv.interfaces import Observation

PWM = PwmMap.from_preset("f1tenth")


def test_esc_forward_brake_then_reverse_after_a_neutral_frame():
    esc = twin.Esc(PWM, brake_force_max=35.57)
    forward = esc.command(1800, 2000)
    assert forward.drive_force > 0 and forward.brake == 0
    assert forward.steer == pytest.approx(PWM.steering.to_value(2000)) and forward.steer > 0
    brake = esc.command(1200, 1500)  # below the band after forward: the ESC brakes
    assert brake.drive_force == 0
    assert brake.brake == pytest.approx(-PWM.throttle.to_value(1200) / 35.57)
    assert esc.command(1000, 1500).brake == pytest.approx(17.78 / 35.57)
    assert esc.command(1300, 1500).brake > 0  # still braking: no neutral frame yet
    neutral = esc.command(1500, 1500)  # the receiver's neutral gap arms reverse
    assert neutral.drive_force == 0 and neutral.brake == 0 and esc.reverse_armed
    reverse = esc.command(1200, 1500)
    assert reverse.brake == 0 and reverse.drive_force == pytest.approx(PWM.throttle.to_value(1200))
    assert reverse.drive_force < 0
    assert esc.command(1490, 1500).drive_force == 0  # inside the band: motor off
    assert esc.command(1510, 1500).drive_force == 0  # in the band, reverse still armed
    esc.command(1600, 1500)  # forward disarms reverse
    # forward follows the table down to neutral (its calibrated soft start)
    assert esc.command(1510, 1500).drive_force == pytest.approx(PWM.throttle.to_value(1510))
    assert esc.command(1490, 1500).drive_force == 0
    assert not esc.reverse_armed and esc.command(1200, 1500).brake > 0


def test_synthesised_imu_reads_gravity_at_rest_and_accelerations_in_body_axes():
    level = (1.0, 0.0, 0.0, 0.0)
    accel, gyro = twin.synthesised_imu(level, np.zeros(3), np.zeros(3), 0.01, np.zeros(3))
    np.testing.assert_allclose(accel, [0.0, 0.0, twin.GRAVITY], atol=1e-12)
    np.testing.assert_allclose(gyro, 0.0)
    # yawed 90 deg left, speeding up along world +y: forward in the body axes
    yaw90 = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))
    accel, gyro = twin.synthesised_imu(yaw90, [0.0, 1.02, 0.0], [0.0, 1.0, 0.0], 0.01,
                                       [0.0, 0.0, 0.5])
    np.testing.assert_allclose(accel, [2.0, 0.0, twin.GRAVITY], atol=1e-9)
    np.testing.assert_allclose(gyro, [0.0, 0.0, 0.5])
    # rolled 90 deg about x: body +y points up, so the support force reads on +y
    roll90 = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)
    accel, _ = twin.synthesised_imu(roll90, np.zeros(3), np.zeros(3), 0.01, np.zeros(3))
    np.testing.assert_allclose(accel, [0.0, twin.GRAVITY, 0.0], atol=1e-9)


def test_write_key_is_private_and_fresh(tmp_path):
    first = twin.write_key(tmp_path)
    text = first.read_text()
    assert stat.S_IMODE(first.stat().st_mode) == 0o600
    assert len(text.strip()) == 64 and int(text, 16) >= 0 and text.endswith("\n")
    assert twin.write_key(tmp_path).read_text() != text


def test_missing_twin_names_make_firmware(tmp_path, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(MissingDependencyError, match="make firmware"):
        twin.twin_executable(tmp_path)


def test_twin_log_and_failsafe_delays(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("t,event,a,b,c\n"
                   "1.000000,serial_line,1600,1500,\n"
                   "1.005000,tx_send,1,1600,1500\n"
                   "1.010000,pwm,1600,1500,5242\n"
                   "1.100000,serial_line,1650,1450,\n"
                   "1.305000,tx_failsafe,,,\n"
                   "1.305000,tx_send,2,1500,1500\n"
                   "1.320000,pwm,1500,1500,4915\n"
                   "1.33")  # a line cut by a kill
    rows = twin.read_twin_log(log)
    assert len(rows) == 7 and rows[0] == twin.TwinLogRow(1.0, "serial_line", "1600", "1500", "")
    delays = twin.failsafe_delays(rows)
    assert delays["last_host_line"] == 1.1
    assert delays["tx_neutral_s"] == pytest.approx(0.205)
    assert delays["pwm_neutral_s"] == pytest.approx(0.22)
    assert delays["tx_failsafe_events"] == 1 and delays["rx_failsafe_events"] == 0
    assert math.isnan(twin.failsafe_delays(rows[1:3])["tx_neutral_s"])
    bad = tmp_path / "bad.csv"
    bad.write_text("time,what\n")
    with pytest.raises(OptionError, match="not a forceinv_twin log"):
        twin.read_twin_log(bad)


@pytest.mark.parametrize("sensors", [False, True])
def test_simulator_streams_telemetry_and_true_pose_at_rest(sensors):
    listener = TelemetryListener(0, host="127.0.0.1")
    mocap = NatNetClient(0, multicast=None, interface="127.0.0.1", version=(4, 1))
    start = Observation(0.0, 1.5, -0.5, 0.3, 0.0)
    simulator = twin.Simulator(listener.port, mocap.port, sensors=sensors, start=start,
                               body_id=7)
    try:
        stats = simulator.run(duration=0.4)
        time.sleep(0.05)
    finally:
        simulator.close()
        listener.close()
        mocap.close()
    assert stats.stop_reason == "duration" and stats.steps == pytest.approx(240, abs=1)
    assert stats.telemetry_sent == pytest.approx(40, abs=2)
    assert stats.mocap_sent == pytest.approx(48, abs=2)
    packets = listener.drain()
    assert len(packets) >= 0.8 * stats.telemetry_sent and listener.gaps == 0
    last = packets[-1].telemetry
    for accel in (last.front_accel, last.rear_accel):  # resting on its wheels
        assert accel[2] == pytest.approx(twin.GRAVITY, abs=0.6)
        assert abs(accel[0]) < 0.6 and abs(accel[1]) < 0.6
    assert abs(last.front_gyro[2]) < 0.05
    assert last.steering == 0 and last.throttle == 0 and last.dt == pytest.approx(0.01)
    assert np.all(np.isnan(last.magnetometer))
    assert last.yaw == pytest.approx(0.3, abs=0.02)
    pose = mocap.pose(7)
    assert pose is not None and pose.body.tracking_valid
    assert pose.body.position[0] == pytest.approx(1.5, abs=1e-3)
    assert pose.body.position[1] == pytest.approx(-0.5, abs=1e-3)
    qx, qy, qz, qw = pose.body.orientation
    assert math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz)) == \
        pytest.approx(0.3, abs=1e-3)


def test_simulator_drives_the_car_from_pwm_datagrams():
    import socket

    listener = TelemetryListener(0, host="127.0.0.1")
    simulator = twin.Simulator(listener.port, 9, sensors=False)  # port 9: nobody listens
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for _ in range(3):
            sender.sendto(b"1.000000,1800,1500", ("127.0.0.1", simulator.pwm_port))
        stats = simulator.run(duration=0.5)
    finally:
        sender.close()
        simulator.close()
        listener.close()
    assert stats.pwm_frames == 3 and simulator.pulses == (1800, 1500)
    assert simulator.command.drive_force == pytest.approx(PWM.throttle.to_value(1800))
    speed = stats.trace[-1][4]
    assert speed > 0.3  # full-ish throttle for 0.5 s
    assert listener.latest.telemetry.throttle == pytest.approx(0.6)


def test_simulator_rejects_bad_rates():
    with pytest.raises(OptionError, match="telemetry_hz"):
        twin.Simulator(1, 2, telemetry_hz=0)
    with pytest.raises(OptionError, match="brake_force_max"):
        twin.Esc(PWM, brake_force_max=0.0)


def test_ld08_packets_round_trip_through_the_reader():
    from forceinv.hardware.ld08 import LD08Reader, decode_packet

    raw = np.radians(np.arange(360.0))
    ranges = np.full(360, 2.5)
    ranges[::7] = np.nan
    packets = twin.ld08_packets(raw, ranges, 10.0, 1.234)
    assert len(packets) == 30 and all(len(p) == 47 for p in packets)
    first = decode_packet(packets[0])
    assert first.speed == 3600 and first.start_angle == 0 and first.end_angle == 11
    assert first.timestamp_ms == 1234
    assert list(first.distances_mm[:2]) == [0, 2500] and list(first.confidences[:2]) == [0, 200]
    reader = LD08Reader()
    scans = []
    for _ in range(3):
        scans += reader.feed(b"".join(packets), time=0.0)
    assert scans and np.nanmax(scans[-1].ranges) == pytest.approx(2.5)


def test_simulator_streams_ld08_packets_of_the_room_through_a_pty():
    import os

    from forceinv.hardware.ld08 import LD08Reader

    simulator = twin.Simulator(9, 9, sensors=False, lidar=True, room=(8.0, 6.0))
    fd = os.open(simulator.lidar_path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
    try:
        reader = LD08Reader()
        scans = []
        runner = threading.Thread(target=simulator.run, kwargs={"duration": 0.45})
        runner.start()
        while runner.is_alive() or not scans:
            try:
                scans += reader.feed(os.read(fd, 4096), time=time.monotonic())
            except BlockingIOError:
                if not runner.is_alive():
                    break
                time.sleep(0.01)
        runner.join()
    finally:
        os.close(fd)
        simulator.close()
    assert simulator.stats.lidar_packets >= 3 * 30 and scans
    scan = scans[-1]
    ahead = scan.ranges[np.argmin(np.abs(scan.angles))]
    left = scan.ranges[np.argmin(np.abs(scan.angles - math.pi / 2))]
    assert ahead == pytest.approx(4.0, abs=0.15)  # the car at the centre, facing +x
    assert left == pytest.approx(3.0, abs=0.15)  # ISO: +90 deg is left (the 6 m side)
