"""End to end on the twin: firmware twin + real-time MuJoCo car + ``forceinv hardware drive``.

Everything goes through the real protocols on loopback (serial lines through the twin's pty,
HMAC-authenticated UDP datagrams, PWM frames, 86-byte telemetry packets, NatNet frames, LD08
packets through a second pty).
The forged/replayed-datagram test (10 000 datagrams, none accepted) and the receiver's own
100 ms failsafe (no valid datagram at all) are black-box tests of the twin executable in
``test_firmware_core.py`` (``test_twin_rejects_forged_and_replayed_datagrams``,
``test_twin_receiver_failsafe_and_reverse_arming``); they are not repeated here.

Timing bounds are generous: the twin shares a loaded machine with the test suite.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import threading
import time

import pytest

from forceinv import cli
from forceinv.bench.experiment import build_path
from forceinv.bench.mcap_export import MissingDependencyError
from forceinv.hardware import command, twin
from forceinv.hardware.recorder import read_session
from forceinv.sim.rollout import start_observation

PATH = "circle(radius=2)"
SPEED = 2.0
SLACK_S = 0.25  # a loaded 2-core machine: scheduling delays of the twin and the host
SEND_PERIOD_S = 0.01
CLOCK_RESOLUTION_S = 0.002  # the core counts whole milliseconds
HOST_START_TIMEOUT_S = 300.0  # a cold numba cache compiles the controller first


@pytest.fixture(scope="module")
def twin_exe():
    try:
        return twin.twin_executable()
    except MissingDependencyError as exc:
        pytest.skip(str(exc))


def test_a_lap_end_to_end_through_the_real_protocols(twin_exe, tmp_path, capsys):
    out = tmp_path / "session"
    status = cli.main(["-q", "hardware", "twin", "--controller", "curvature_feedback_inverse",
                       "--path", PATH, "--speed", str(SPEED), "--out", str(out),
                       "--telemetry-port", "0", "--natnet-port", "0", "--lidar"])
    printed = capsys.readouterr().out
    assert status == 0, (out / "host_output.txt").read_text()
    summary = json.loads((out / "summary.json").read_text())
    print("\n" + printed)
    assert summary["lap_completed"] and summary["stop_reason"] == "completed"
    assert summary["rms_cte_m"] < 0.2  # [m] true pose vs the path, on a 2 m circle
    host = summary["host"]
    assert host["latency_samples"] > 300
    assert 0 < host["latency_ms_median"] < 50 and host["latency_ms_p99"] >= \
        host["latency_ms_median"]
    assert host["command_rate_hz"] > 50  # one step per telemetry packet at ~100 Hz
    assert host["packets_lost"] <= 0.05 * host["telemetry_received"]
    assert host["write_errors"] == 0 and host["telemetry_counters"]["crc_failures"] == 0
    assert summary["rx_rejects"] == 0 and summary["auth"]
    assert "lap_completed" in printed and "latency_ms_median" in printed
    # the twin carried the host's lines: accepted authenticated datagrams drove the PWM
    rows = twin.read_twin_log(out / "twin_log.csv")
    assert sum(r.event == "rx_accept" for r in rows) > 300
    assert any(r.event == "pwm" and int(r.a) > 1520 for r in rows)
    # the recording holds every stream
    session = read_session(host["recording"])
    assert len(session["/telemetry"]) >= host["telemetry_received"] * 0.95
    assert len(session["/commands"]) == host["control_steps"]
    assert len(session["/mocap"]) > 0.5 * host["mocap_frames"]
    # LD08 packets through the second pty, read back into scans of the walled room
    assert summary["lidar_packets_sent"] > 0 and host["lidar_scans"] >= 10
    scans = session["/scan"]
    assert len(scans) == host["lidar_scans"]
    ranges = [r for r in scans[-1][1]["ranges"] if r is not None]
    assert len(ranges) > 100 and max(ranges) < 8.0 * 2 ** 0.5 / 2 + 0.5  # inside the room


def test_sigkill_of_the_host_mid_lap_brings_the_car_to_neutral(twin_exe, tmp_path):
    path = build_path(PATH, SPEED)
    telemetry_port, natnet_port = command._free_port(), command._free_port()
    simulator = twin.Simulator(telemetry_port, natnet_port, path=path, laps=math.inf,
                               start=start_observation(path, speed=0.0))
    host = None
    with twin.FirmwareTwin(tmp_path, simulator.pwm_port) as firmware:
        runner = threading.Thread(target=simulator.run, kwargs={"duration": 600.0},
                                  daemon=True)
        runner.start()
        try:
            host = subprocess.Popen(
                [sys.executable, "-m", "forceinv.cli", "-q", "hardware", "drive",
                 "--controller", "curvature_feedback_inverse", "--path", PATH,
                 "--speed", str(SPEED), "--serial", firmware.serial_path,
                 "--telemetry-port", str(telemetry_port), "--natnet-port", str(natnet_port),
                 "--natnet-multicast", "none", "--laps", "0", "--out", str(tmp_path / "host")],
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=command.host_environment())
            deadline = time.monotonic() + HOST_START_TIMEOUT_S
            while not (simulator.stats.trace and simulator.stats.trace[-1][4] > 1.0):
                assert host.poll() is None, host.stdout.read().decode()
                assert time.monotonic() < deadline, "the host never drove the car"
                time.sleep(0.05)
            time.sleep(0.5)  # mid-lap, driving
            killed_at = time.monotonic()
            host.send_signal(signal.SIGKILL)
            host.wait(timeout=10)
            speed_at_kill = simulator.stats.trace[-1][4]
            time.sleep(1.0)
        finally:
            simulator.stop()
            runner.join(timeout=10)
            simulator.close()
            if host is not None:
                if host.poll() is None:
                    host.kill()
                    host.wait(timeout=10)
                host.stdout.close()
        assert firmware.stop() == 0
        rows = twin.read_twin_log(firmware.log_path)
    delays = twin.failsafe_delays(rows)
    last_line = delays["last_host_line"]
    assert last_line <= killed_at + 0.01
    tx_delay, pwm_delay = delays["tx_neutral_s"], delays["pwm_neutral_s"]
    rx_reaction = pwm_delay - tx_delay
    print(f"\nspeed at the kill {speed_at_kill:.2f} m/s; after the host's last line: "
          f"transmitter neutral {tx_delay * 1e3:.1f} ms, receiver PWM neutral "
          f"{pwm_delay * 1e3:.1f} ms ({rx_reaction * 1e3:.1f} ms after the transmitter's)")
    assert speed_at_kill > 1.0
    # transmitter: neutral once the host has been silent for 200 ms (plus a send tick)
    assert 0.2 - CLOCK_RESOLUTION_S <= tx_delay <= 0.2 + SEND_PERIOD_S + SLACK_S
    # until then it kept sending the host's last (driving) command
    last_command = next(r for r in reversed(rows) if r.event == "serial_line")
    assert (last_command.a, last_command.b) != ("1500", "1500")
    driving = [r for r in rows if r.event == "tx_send" and last_line < r.t < last_line + tx_delay]
    assert driving and all((r.b, r.c) == (last_command.a, last_command.b) for r in driving)
    # receiver: its PWM follows the neutral datagram within 100 ms
    assert 0.0 <= rx_reaction <= 0.1 + SLACK_S
    after = [r for r in rows if r.event == "pwm" and r.t > last_line + pwm_delay]
    assert after and all((r.a, r.b) == ("1500", "1500") for r in after)
    assert delays["tx_failsafe_events"] >= 1
