"""`forceinv hardware record | inspect`: live streams to MCAP, summaries, CSV export, and one
clear error (exit 2) for bad logs."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mcap")

from forceinv.cli import main  # noqa: E402
from forceinv.hardware import lines, telemetry  # noqa: E402
from forceinv.hardware.ld08 import encode_packet  # noqa: E402
from forceinv.hardware.log_tools import inspect_log  # noqa: E402
from forceinv.hardware.natnet import RigidBody, encode_frame  # noqa: E402
from forceinv.hardware.recorder import Recorder, read_session  # noqa: E402

SRC = Path(__file__).resolve().parents[2] / "src"


def small_session(path: Path) -> Path:
    """50 Hz commands for 2 s, 100 Hz telemetry with a 5-packet hole, 120 Hz mocap."""
    start = 10**12
    with Recorder(path) as recorder:
        for k in range(100):
            recorder.command(1550 + k % 3, 1500 - k, time_ns=start + k * 20_000_000)
        seq = 0
        for k in range(200):
            if 100 <= k < 105:
                continue  # lost packets: a gap in time and in the sequence numbers
            seq = k + 1
            values = [0.1, 0.0, 9.81, 0.0, 0.0, 0.2, 0.1, 0.0, 9.81, 0.0, 0.0, 0.2, 0.0, 0.1,
                      0.01, math.nan, math.nan, math.nan, 0.0, seq, k * 0.01]
            recorder.telemetry(telemetry.decode(telemetry.encode(values)),
                               time_ns=start + k * 10_000_000)
        for k in range(240):
            body = RigidBody(1, (0.01 * k, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), 0.0, True)
            recorder.mocap(body, frame_number=k, time_ns=start + round(k * 1e9 / 120))
    return path


def test_inspect_counts_rates_and_gaps(tmp_path):
    report = inspect_log(small_session(tmp_path / "s.mcap"))
    channels = report["channels"]
    assert channels["/commands"]["count"] == 100
    assert channels["/commands"]["rate"] == pytest.approx(50.0, rel=1e-6)
    assert channels["/telemetry"]["count"] == 195
    assert channels["/telemetry"]["gaps"] == 1
    assert channels["/telemetry"]["max_interval"] == pytest.approx(0.06, abs=1e-9)
    assert channels["/mocap"]["count"] == 240
    assert channels["/mocap"]["rate"] == pytest.approx(120.0, rel=1e-3)
    assert channels["/scan"]["count"] == 0
    summary = " ".join(channels["/telemetry"]["summary"])
    assert "5 missing" in summary and "0 repeated" in summary
    assert "path 2.390 m" in " ".join(channels["/mocap"]["summary"])


def test_inspect_command_prints_and_exports(tmp_path, capsys):
    path = small_session(tmp_path / "s.mcap")
    out = tmp_path / "csv"
    assert main(["hardware", "inspect", str(path), "--csv", str(out), "--json",
                 str(tmp_path / "s.json")]) == 0
    text = capsys.readouterr().out
    assert "/telemetry" in text and "195" in text and "time span 1.992 s" in text
    assert json.loads((tmp_path / "s.json").read_text())["channels"]["/commands"]["count"] == 100
    rows = (out / "commands.csv").read_text().splitlines()
    assert rows[0].startswith("time_ns,throttle_us,steering_us") and len(rows) == 101


def test_inspect_reads_thesis_csv_logs(tmp_path, capsys):
    rows = [[10**9 + k * 10_000_000] + [0.0] * 18 + [0.5, 1600.0, 1450.0, 0.01, 0.0, 0.0]
            for k in range(30)]
    raw = lines.write_log(tmp_path / "raw_stream_log1.csv", lines.RAW_STREAM_LOG, rows)
    report = inspect_log(raw)
    assert report["kind"] == "raw_stream_log"
    assert report["channels"]["/telemetry"]["count"] == 30
    assert report["channels"]["/commands"]["rate"] == pytest.approx(100.0)
    lidar = lines.write_log(tmp_path / "lidar_stream_log1.csv", lines.LIDAR_STREAM_LOG,
                            [[10**9 + f * 100_000_000 + b * 100_000, 1.0, b * 10.0, 1000.0,
                              0.0, 0.0] for f in range(3) for b in range(36)])
    assert inspect_log(lidar)["channels"]["/scan"]["count"] == 3
    mocap = lines.write_log(tmp_path / "Telemetry_1.csv", lines.TELEMETRY_LOG,
                            [[10**9 + k * 8_333_333, k, 2, 0.01 * k, 0.0, 0.0, 0.0, 0.0, 0.0,
                              1.0, 0.0, 1] for k in range(12)])
    mocap_report = inspect_log(mocap)["channels"]["/mocap"]
    assert mocap_report["count"] == 12 and "body 2: 12 poses, 12 tracked, path 0.110 m" in \
        mocap_report["summary"]
    tags = lines.write_log(tmp_path / "apriltag_log1.csv", lines.APRILTAG_LOG,
                           [[10**9 + k * 50_000_000, 7 + k % 2, 1.0, 0.0, 0.5, 0.0, 0.0, 0.0]
                            for k in range(6)])
    assert inspect_log(tags)["channels"]["/tags"]["summary"] == ["tag ids [7, 8]"]
    out = tmp_path / "csv"
    assert main(["hardware", "inspect", str(raw), "--csv", str(out)]) == 0
    exported = (out / "commands.csv").read_text().splitlines()
    assert exported[1].endswith("1600.0,1450.0") and len(exported) == 31


@pytest.mark.parametrize("case", ["missing_file", "truncated", "wrong_columns", "not_a_log"])
def test_bad_logs_give_one_error_and_exit_2(tmp_path, capsys, case):
    path = tmp_path / "bad.mcap"
    if case == "truncated":
        good = small_session(tmp_path / "good.mcap").read_bytes()
        path.write_bytes(good[: len(good) // 2])
    elif case == "wrong_columns":
        path = tmp_path / "raw_stream_log1.csv"
        path.write_text("time_ns,accel1_x,accel1_y\n1,2,3\n")
    elif case == "not_a_log":
        path.write_bytes(b"\x00\x01 hello\n")
    assert main(["hardware", "inspect", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("forceinv: error:")
    if case == "truncated":
        assert "truncated" in err[0]


def test_replay_and_calibrate_name_the_missing_channel(tmp_path, capsys):
    path = tmp_path / "mocap_only.mcap"
    with Recorder(path) as recorder:
        recorder.mocap(RigidBody(1, (0, 0, 0), (0, 0, 0, 1)), time_ns=1)
    assert main(["-q", "hardware", "replay", str(path), "--out", str(tmp_path / "r")]) == 2
    assert "no /commands" in capsys.readouterr().err
    commands_only = tmp_path / "commands_only.mcap"
    with Recorder(commands_only) as recorder:
        for k in range(50):
            recorder.command(1550, 1500, time_ns=k * 20_000_000)
    assert main(["calibrate", "--log", str(commands_only), "--out",
                 str(tmp_path / "c.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "motion capture" in err[0]


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _lidar_bytes(revolutions: int) -> bytes:
    data = b""
    for _ in range(revolutions):
        for start in range(0, 360, 30):
            data += encode_packet(3600, start, (start + 27.5) % 360, 0, [1000] * 12, [200] * 12)
    return data + b"\x00garbage\x54"


@pytest.mark.skipif(sys.platform != "linux", reason="pseudo-terminals and signals (Linux)")
def test_record_streams_and_stops_cleanly_on_ctrl_c(tmp_path):
    pytest.importorskip("serial")
    out = tmp_path / "rec.mcap"
    serial_master, serial_slave = os.openpty()
    lidar_master, lidar_slave = os.openpty()
    telemetry_port, natnet_port = _free_udp_port(), _free_udp_port()
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    process = subprocess.Popen(
        [sys.executable, "-m", "forceinv.cli", "hardware", "record", "--out", str(out),
         "--serial", os.ttyname(serial_slave), "--lidar", os.ttyname(lidar_slave),
         "--telemetry-port", str(telemetry_port), "--natnet-port", str(natnet_port),
         "--natnet-multicast", "none"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 60
        seen = ""
        while "recording" not in seen and time.monotonic() < deadline:
            line = process.stderr.readline()
            if not line:
                break
            seen += line
        assert "recording" in seen, seen
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for seq in [1, 2, 3, 6, 7, 7, 8]:  # two lost, one duplicate
            values = [0.0] * 19 + [seq, 0.01 * seq]
            sender.sendto(telemetry.encode(values), ("127.0.0.1", telemetry_port))
        bad = bytearray(telemetry.encode([0.0] * 21))
        bad[5] ^= 0x10
        sender.sendto(bytes(bad), ("127.0.0.1", telemetry_port))  # CRC failure
        sender.sendto(b"short", ("127.0.0.1", telemetry_port))  # malformed
        for frame in range(10):
            body = RigidBody(3, (0.1 * frame, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
            sender.sendto(encode_frame(frame, [body], (4, 1)), ("127.0.0.1", natnet_port))
            time.sleep(0.01)
        sender.close()
        esp32 = ",".join(["0.5"] * 19 + ["1600", "1450", "0.01", "0", "0"])
        os.write(serial_master, ((esp32 + "\n") * 5 + "not,a,line\n").encode())
        os.write(lidar_master, _lidar_bytes(4))
        time.sleep(1.5)
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
        for fd in (serial_master, serial_slave, lidar_master, lidar_slave):
            os.close(fd)
    assert process.returncode == 0, stderr
    assert "stopped by Ctrl-C" in stdout
    session = read_session(out)
    udp = [m for _, m in session["/telemetry"] if m["time"] is not None]
    serial_rows = [m for _, m in session["/telemetry"] if m["time"] is None]
    assert [m["seq"] for m in udp] == [1, 2, 3, 6, 7, 8]
    assert len(serial_rows) == 5 and serial_rows[0]["front_accel"] == [0.5] * 3
    assert len(session["/mocap"]) == 10 and session["/mocap"][0][1]["id"] == 3
    assert len(session["/commands"]) == 5 and session["/commands"][0][1]["throttle_us"] == 1600
    assert len(session["/scan"]) >= 2
    assert all(len(m["angles"]) == 144 for _, m in session["/scan"])
    counters = inspect_log(out)["counters"]["counters"]
    assert counters["telemetry_crc_failures"] == "1"
    assert counters["telemetry_malformed"] == "1"
    assert counters["telemetry_duplicates"] == "1" and counters["telemetry_gaps"] == "2"
    assert counters["serial_lines"] == "5" and counters["serial_malformed"] == "1"
    assert int(counters["lidar_scans"]) == len(session["/scan"])
    assert "telemetry_crc_failures=1" in stdout


def test_record_needs_a_stream_and_a_mcap_name(tmp_path, capsys):
    assert main(["hardware", "record", "--out", str(tmp_path / "x.mcap")]) == 2
    assert "at least one stream" in capsys.readouterr().err
    assert main(["hardware", "record", "--out", str(tmp_path / "x.txt"),
                 "--telemetry-port", "0", "--duration", "0.1"]) == 2
    assert main(["hardware", "record", "--out", str(tmp_path / "y.mcap"),
                 "--telemetry-port", "0", "--duration", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "stopped by duration" in out and "telemetry_received=0" in out
    assert np.isclose(float(inspect_log(tmp_path / "y.mcap")["counters"]["counters"]
                            ["seconds"]), 0.3, atol=0.25)
