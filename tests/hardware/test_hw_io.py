"""Live I/O on this machine: the serial driver on loop:// and a pty, the telemetry listener
and the NatNet client over loopback UDP, the recorder (round trip, CSV, Ctrl-C)."""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from forceinv.hardware import (
    LD08Reader,
    NatNetClient,
    Recorder,
    SerialCarDriver,
    TelemetryListener,
    export_csv,
    read_session,
    telemetry,
)
from forceinv.hardware.commands import parse_command_line
from forceinv.hardware.ld08 import encode_packet
from forceinv.hardware.lines import TagDetection
from forceinv.hardware.natnet import RigidBody, encode_frame

SRC = str(Path(__file__).resolve().parents[2] / "src")


def wait_for(condition, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.005)
    return condition()


def read_lines(fd, until, timeout=5.0) -> list[bytes]:
    """Lines read from a file descriptor until ``until(lines)`` or the timeout."""
    buffer, lines = b"", []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not until(lines):
        ready, _, _ = select.select([fd], [], [], 0.05)
        if not ready:
            continue
        try:
            chunk = os.read(fd, 4096)
        except OSError:  # the other end closed
            break
        if not chunk:
            break
        buffer += chunk
        *complete, buffer = buffer.split(b"\n")
        lines += [line + b"\n" for line in complete]
    return lines


def test_driver_on_loop_url_writes_commands_and_neutral_at_exit():
    with SerialCarDriver("loop://", rate_hz=200) as driver:
        driver.set_us(1600.4, 1399.5)
        assert wait_for(lambda: driver.lines_written >= 5)
        received = driver.port.read(100_000)
        driver.set(0.0, 0.0)  # through the PWM map: straight, zero force
        assert wait_for(lambda: driver.command_us == (1500, 1500))
    commands = [parse_command_line(line) for line in received.split(b"\n") if line]
    assert (1600, 1400) in commands  # 1399.5 rounds half away from zero
    assert driver.writes[-1].throttle_us == 1500 and driver.writes[-1].steering_us == 1500
    record = next(w for w in driver.writes if w.throttle_us == 1600)
    assert record.write_ns >= record.set_ns


def test_driver_on_a_pty_keeps_alive_clamps_and_sends_neutral_on_an_exception():
    master, slave = os.openpty()
    try:
        path = os.ttyname(slave)
        with pytest.raises(RuntimeError), SerialCarDriver(path, rate_hz=100) as driver:
            driver.set_us(2600, 900)
            lines = read_lines(master, lambda got: len(got) >= 10)
            raise RuntimeError("controller crashed")
        assert all(parse_command_line(line) == (2000, 1000) for line in lines[1:])
        assert b"2000,1000\n" in lines
        tail = read_lines(master, lambda got: b"1500,1500\n" in got, timeout=2.0)
        assert tail and tail[-1] == b"1500,1500\n"
        assert driver.lines_written >= 10 and driver.write_errors == 0
    finally:
        os.close(master)
        os.close(slave)


def test_driver_sends_neutral_at_interpreter_exit():
    master, slave = os.openpty()
    try:
        code = textwrap.dedent(f"""
            import time
            from forceinv.hardware import SerialCarDriver
            driver = SerialCarDriver({os.ttyname(slave)!r})
            driver.set_us(1700, 1600)
            time.sleep(0.2)
            # no close(): atexit must send neutral
        """)
        process = subprocess.Popen([sys.executable, "-c", code],
                                   env={**os.environ, "PYTHONPATH": SRC})
        lines = read_lines(master, lambda got: process.poll() is not None and
                           bool(got) and got[-1] == b"1500,1500\n", timeout=20.0)
        assert process.wait(timeout=20) == 0
        assert b"1700,1600\n" in lines and lines[-1] == b"1500,1500\n"
    finally:
        os.close(master)
        os.close(slave)


def test_listener_counts_and_never_blocks():
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    seen = []
    with TelemetryListener(port=0, host="127.0.0.1", queue_size=3,
                           callback=seen.append) as listener:
        assert listener.latest is None and listener.get() is None  # returns at once
        target = ("127.0.0.1", listener.port)

        def packet(seq):
            return telemetry.encode([0.0] * 19 + [float(seq), seq * 0.01])

        for seq in (1, 2, 2, 5, 6):
            sender.sendto(packet(seq), target)
        corrupt = bytearray(packet(7))
        corrupt[0] ^= 1
        sender.sendto(bytes(corrupt), target)
        sender.sendto(b"short", target)
        assert wait_for(lambda: listener.malformed == 1)
        counters = listener.counters()
        assert counters["received"] == 4 and counters["duplicates"] == 1
        assert counters["gaps"] == 2 and counters["crc_failures"] == 1
        assert counters["dropped"] == 1  # queue of 3, 4 packets
        assert listener.latest.telemetry.seq == 6
        assert [r.telemetry.seq for r in listener.drain()] == [2, 5, 6]
        assert [r.telemetry.seq for r in seen] == [1, 2, 5, 6]
        assert listener.latest.arrival_ns <= time.monotonic_ns()
    sender.close()


def test_natnet_client_keeps_the_latest_pose_per_body():
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with NatNetClient(port=0, multicast=None, interface="127.0.0.1",
                      version=(3, 1)) as client:
        assert client.pose(1) is None
        target = ("127.0.0.1", client.port)
        for frame in range(5):
            bodies = [RigidBody(1, (0.1 * frame, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
                      RigidBody(2, (0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0), 0.0, False)]
            sender.sendto(encode_frame(frame, bodies, (3, 1)), target)
        sender.sendto(b"\x07\x00\xff\x00", target)  # a frame claiming 255 bytes
        sender.sendto(b"\x05\x00\x00\x00", target)  # another message id
        assert wait_for(lambda: client.frames == 5 and client.malformed == 1
                        and client.other_messages == 1)
        pose = client.pose(1)
        assert pose.frame_number == 4 and pose.body.position[0] == pytest.approx(0.4)
        assert client.pose(2).body.tracking_valid is False
        assert set(client.poses()) == {1, 2}
    sender.close()


def test_recorder_round_trip_and_csv(tmp_path):
    file = tmp_path / "session.mcap"
    reader = LD08Reader()
    scans = []
    for k in range(80):
        first = (k * 9.6) % 360.0
        scans += reader.feed(encode_packet(3600, first, (first + 8.8) % 360.0, k,
                                           [0] + [1200] * 11, [200] * 12), 0.01 * k)
    with Recorder(file) as recorder:
        recorder.command(1600, 1450, steer=0.1, drive_force=float("nan"), time_ns=10)
        recorder.telemetry(telemetry.decode(telemetry.encode(list(range(21)))), time_ns=11)
        recorder.scan(scans[0], time_ns=12)
        recorder.mocap(RigidBody(3, (1.0, 2.0, 0.0), (0.0, 0.0, 0.0, 1.0)), 77, time_ns=13)
        recorder.tag(TagDetection(4, np.eye(3), np.zeros(3), np.zeros((4, 2))), time_ns=14)
    session = read_session(file)
    (stamp, command), = session["/commands"]
    assert stamp == 10 and command["throttle_us"] == 1600 and command["drive_force"] is None
    assert session["/telemetry"][0][1]["front_gyro"] == [3.0, 4.0, 5.0]
    scan = session["/scan"][0][1]
    assert len(scan["angles"]) == scans[0].angles.size and None in scan["ranges"]
    assert session["/mocap"][0][1]["frame_number"] == 77
    assert session["/tags"][0][1]["tag_id"] == 4
    files = {f.name: f for f in export_csv(file, tmp_path / "csv")}
    assert set(files) == {"commands.csv", "telemetry.csv", "scan.csv", "mocap.csv",
                          "tags.csv"}
    header, row = files["commands.csv"].read_text().splitlines()
    assert header.startswith("time_ns,throttle_us,steering_us") and row.startswith("10,1600")
    assert len(files["scan.csv"].read_text().splitlines()) == 1 + scans[0].angles.size


def test_ctrl_c_leaves_a_readable_recording(tmp_path):
    file = tmp_path / "interrupted.mcap"
    code = textwrap.dedent(f"""
        import sys, time
        from forceinv.hardware import Recorder
        recorder = Recorder({str(file)!r})
        n = 0
        while True:
            recorder.command(1500 + n % 500, 1500)
            n += 1
            if n == 200:
                print("ready", flush=True)
            time.sleep(0.0005)
    """)
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": SRC})
    assert process.stdout.readline().strip() == b"ready"
    time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=30)
    assert b"KeyboardInterrupt" in stderr
    session = read_session(file)
    values = [m["throttle_us"] for _, m in session["/commands"]]
    assert len(values) >= 200 and values[:3] == [1500, 1501, 1502]
    from mcap.reader import make_reader

    with file.open("rb") as handle:  # finished: the summary section is there
        assert make_reader(handle).get_summary() is not None
