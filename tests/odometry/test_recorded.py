"""Recorded sessions (recorder MCAP, thesis CSV pair) as odometry benchmark sessions."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from forceinv import cli
from forceinv.errors import OptionError
from forceinv.odometry import ScanError, recorded, se2, sessions

from .synthetic import room_scan

pytest.importorskip("mcap")

WALL0_NS = 1_750_000_000 * 10**9  # the recorder's time.time_ns() at t = 0
MONOTONIC0 = 4321.0  # the LD08 reader's time.monotonic() at t = 0
MOUNT = (0.15, 0.05, 0.1)  # the LiDAR on the chassis body: x, y [m], yaw [rad]
RATE, DURATION, MOCAP_HZ = 10.0, 5.0, 120.0


def body_pose(t):
    """The chassis' pose at ``t`` [s]: a gentle slalom through the synthetic room."""
    t = np.asarray(t, float)
    x, y = -2.8 + 0.9 * t, 0.35 * np.sin(1.3 * t)
    return np.stack((x, y, np.arctan2(0.35 * 1.3 * np.cos(1.3 * t), 0.9)), axis=-1)


def sensor_pose(t):
    return se2.compose(body_pose(t), np.asarray(MOUNT))


def quaternion(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def scan_times():
    return 0.05 + np.arange(int(DURATION * RATE)) / RATE


def write_mcap(file, *, scans=True, mocap=True, mocap_shift_s=0.0, mount_metadata=True,
               all_invalid=False):
    """A recording as ``forceinv hardware drive`` writes one: scans on the monotonic clock,
    each written when its successor's first packet arrives; mocap frames at 120 Hz written
    0-8 ms after they arrive, a second rigid body, every 25th frame of body 1 untracked."""
    from forceinv.hardware.natnet import RigidBody
    from forceinv.hardware.recorder import Recorder

    rng = np.random.default_rng(3)
    period = 1.0 / RATE
    with Recorder(file) as recorder:
        if scans:
            for t in scan_times():
                motion = se2.relative(sensor_pose(t), sensor_pose(t + period))
                scan = room_scan(sensor_pose(t), MONOTONIC0 + t, motion=motion, period=period,
                                 noise=0.005, rng=rng)
                written = WALL0_NS + int(round((t + period + 0.0005) * 1e9))
                recorder.scan(scan, time_ns=written)
        if mocap:
            for frame in range(int((DURATION + 0.3) * MOCAP_HZ)):
                t = frame / MOCAP_HZ
                x, y, yaw = body_pose(t)
                valid = not all_invalid and frame % 25 != 7
                body = RigidBody(1, (x, y, 0.07) if valid else (0.0, 0.0, 0.0),
                                 quaternion(yaw), 0.0, valid)
                stamp = WALL0_NS + int(round((t + mocap_shift_s + rng.uniform(0, 0.008)) * 1e9))
                recorder.mocap(body, frame, time_ns=stamp)
                if frame % 4 == 0:  # another tracked object, seen after the car
                    recorder.mocap(RigidBody(7, (3.0, 2.0, 0.5), quaternion(0.0)), frame,
                                   time_ns=stamp)
        if mount_metadata:
            recorder.metadata(recorded.MOUNT_METADATA,
                              {"x": MOUNT[0], "y": MOUNT[1], "yaw": MOUNT[2]})
    return file


def write_thesis_pair(folder, stamp="2026-03-01_10-20-30"):
    """``lidar_stream_log_<TS>.csv`` beside ``logs/Telemetry_<TS>.csv``, on time.time_ns()."""
    from forceinv.hardware import lines

    rows = []
    for t in scan_times():
        scan = room_scan(sensor_pose(t), t)
        raw = np.degrees(-scan.angles) % 360.0  # the LD08's clockwise angle
        emission = np.argsort(raw, kind="stable")
        for j, k in enumerate(emission):
            distance = scan.ranges[k] * 1000.0 if np.isfinite(scan.ranges[k]) else 0.0
            ns = WALL0_NS + int(round(t * 1e9)) + 10_000 * j  # a frame's rows arrive together
            x, y = lines.lidar_xy(raw[k], distance)
            rows.append([ns, ns * 1e-9, float(raw[k]), round(distance), float(x), float(y)])
    lines.write_log(folder / f"lidar_stream_log_{stamp}.csv", lines.LIDAR_STREAM_LOG, rows)
    mocap = []
    for frame in range(int((DURATION + 0.3) * MOCAP_HZ)):
        t = frame / MOCAP_HZ
        x, y, yaw = body_pose(t)
        mocap.append([WALL0_NS + int(round(t * 1e9)), frame, 1, float(x), float(y), 0.07,
                      *quaternion(float(yaw)), 0.0, 1])
    lines.write_log(folder / "logs" / f"Telemetry_{stamp}.csv", lines.TELEMETRY_LOG, mocap)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    folder = tmp_path_factory.mktemp("recorded")
    write_mcap(folder / "slalom.mcap")
    write_thesis_pair(folder)
    return folder


def test_an_mcap_session_gives_the_scans_and_the_lidar_pose_on_the_scans_clock(recording):
    session = recorded.load_mcap_session(recording / "slalom.mcap")
    times = np.array([s.time for s in session.scans])
    assert session.name == "slalom" and len(session.scans) == len(scan_times())
    np.testing.assert_allclose(times, MONOTONIC0 + scan_times(), atol=1e-9)
    assert all(s.offsets is not None and s.offsets.max() > 0.09 for s in session.scans)
    meta = session.meta
    assert meta["body_id"] == 1 and meta["lidar_mount_from"] == "metadata"
    assert meta["lidar_mount"] == pytest.approx(list(MOUNT))
    # the clocks differ by the recorder's epoch; the parse delay (0.5 ms) is all that is left
    assert meta["scan_clock_offset_s"] == pytest.approx(WALL0_NS * 1e-9 - MONOTONIC0 + 5e-4,
                                                        abs=1e-6)
    frames = int((DURATION + 0.3) * MOCAP_HZ)
    assert meta["mocap_invalid_frames"] == len([f for f in range(frames) if f % 25 == 7])
    # the truth at the scan times is the LiDAR's pose (the untracked frames at the origin
    # are left out, the write delays of the frames are undone by their frame numbers)
    truth = session.truth.interpolate(times).poses
    expected = sensor_pose(scan_times())
    assert np.abs(truth[:, :2] - expected[:, :2]).max() < 1.5e-3
    assert np.abs(se2.wrap_angle(truth[:, 2] - expected[:, 2])).max() < 2e-3


def test_the_mount_option_replaces_the_recorded_one_and_a_body_is_chosen(recording):
    file = recording / "slalom.mcap"
    chassis = recorded.load_mcap_session(file, mount=(0.0, 0.0, 0.0))
    assert chassis.meta["lidar_mount_from"] == "option"
    times = np.array([s.time for s in chassis.scans])
    np.testing.assert_allclose(chassis.truth.interpolate(times).poses[:, :2],
                               body_pose(scan_times())[:, :2], atol=1.5e-3)
    bare = recorded.load_mcap_session(file, beam_offsets=False)
    assert all(s.offsets is None for s in bare.scans) and bare.meta["beam_offsets"] is False
    other = recorded.load_mcap_session(file, body_id=7, mount=(0.0, 0.0, 0.0))
    assert other.meta["body_id"] == 7
    np.testing.assert_allclose(other.truth.x, 3.0)
    with pytest.raises(OptionError, match=r"no rigid body 3 .*bodies seen: 1, 7"):
        recorded.load_mcap_session(file, body_id=3)
    assert recorded.parse_lidar_offset("0.1, -0.02, 90") == pytest.approx(
        (0.1, -0.02, math.pi / 2))
    with pytest.raises(OptionError, match="--lidar-offset"):
        recorded.parse_lidar_offset("0.1,0")


def test_the_thesis_csv_pair_gives_iso_scans_and_the_lidar_pose(recording):
    lidar_log = next(recording.glob("lidar_stream_log*.csv"))
    assert recorded.thesis_mocap_file(lidar_log) == (
        recording / "logs" / lidar_log.name.replace("lidar_stream_log_", "Telemetry_"))
    session = recorded.load_thesis_session(lidar_log, recorded.thesis_mocap_file(lidar_log),
                                           mount=MOUNT)
    assert len(session.scans) == len(scan_times())
    times = np.array([s.time for s in session.scans])
    np.testing.assert_allclose(times - WALL0_NS * 1e-9, scan_times(), atol=1e-6)
    first = session.scans[0]
    original = room_scan(sensor_pose(scan_times()[0]), 0.0)  # ISO, in emission order
    order = np.argsort(original.angles)
    np.testing.assert_allclose(first.angles, original.angles[order], atol=1e-6)
    np.testing.assert_allclose(first.ranges, original.ranges[order], atol=6e-4, equal_nan=True)
    assert first.offsets is None
    truth = session.truth.interpolate(times).poses
    assert np.abs(truth[:, :2] - sensor_pose(scan_times())[:, :2]).max() < 1e-6


def test_bench_odometry_runs_on_a_folder_of_recordings(recording, tmp_path):
    def bench(out, *options):
        status = cli.main(["bench", "odometry", "--sessions", str(recording), "--methods",
                           "svd_icp", "--no-figures", "--out", str(out), "--quiet", *options])
        assert status == 0
        return {r["session"]: r for r in csv.DictReader((out / "metrics.csv").open())}

    thesis = "lidar_stream_log_2026-03-01_10-20-30"
    rows = bench(tmp_path / "plain")
    assert set(rows) == {"slalom", thesis}
    for row in rows.values():
        assert row["status"] == "ok" and row["method"] == "svd_icp"
        assert float(row["distance"]) > 3.5 and int(row["frames"]) == len(scan_times())
        assert float(row["hdg_deg"]) < 1.0
    assert float(rows["slalom"]["ate"]) < 0.03  # the mount is in the MCAP's metadata
    assert float(rows[thesis]["ate"]) > 0.04  # the chassis' path is not the LiDAR's
    # the thesis pair carries no mount: given on the command line (yaw in degrees), the
    # truth is the LiDAR's pose again
    mount = f"{MOUNT[0]},{MOUNT[1]},{math.degrees(MOUNT[2])}"
    rows = bench(tmp_path / "mounted", "--lidar-offset", mount)
    assert float(rows[thesis]["ate"]) < 0.005 and float(rows["slalom"]["ate"]) < 0.03
    assert f"--lidar-offset {mount}" in (tmp_path / "mounted" / "table.md").read_text()


@pytest.mark.parametrize("case, message", [
    ({"scans": False}, "no scans on /scan"),
    ({"mocap": False}, "no motion capture frames"),
    ({"all_invalid": True}, "rigid body 1 has no tracking-valid"),
    ({"mocap_shift_s": -60.0}, "no time overlap"),
])
def test_a_recording_that_cannot_be_evaluated_is_a_clear_error(tmp_path, case, message):
    file = write_mcap(tmp_path / "bad.mcap", **case)
    with pytest.raises(ScanError, match=message):
        recorded.load_mcap_session(file)


def test_the_cli_exits_2_naming_the_problem(tmp_path, capsys):
    write_mcap(tmp_path / "s.mcap", scans=False)
    argv = ["bench", "odometry", "--sessions", str(tmp_path), "--methods", "svd_icp",
            "--no-figures", "--out", str(tmp_path / "out"), "--quiet"]
    assert cli.main(argv) == 2
    assert "no scans on /scan" in capsys.readouterr().err
    (tmp_path / "s.mcap").unlink()
    write_mcap(tmp_path / "s.mcap", scans=True, mocap=True)
    assert cli.main([*argv, "--body-id", "9"]) == 2
    assert "no rigid body 9" in capsys.readouterr().err
    assert cli.main([*argv, "--lidar-offset", "1,2"]) == 2
    assert "--lidar-offset" in capsys.readouterr().err
    assert cli.main(["bench", "odometry", "--body-id", "1", "--out", str(tmp_path / "o"),
                     "--quiet"]) == 2
    assert "--sessions" in capsys.readouterr().err
    assert cli.main(["bench", "odometry", "--no-beam-offsets", "--out", str(tmp_path / "o"),
                     "--quiet"]) == 2
    assert "--sessions" in capsys.readouterr().err
    (tmp_path / "lidar_stream_log_x.csv").write_text(
        "time_ns,unix_time,angle_deg,distance_mm,x,y\n1,0,0,1000,1,0\n")
    assert cli.main(argv) == 2
    assert "no motion capture log Telemetry_x.csv" in capsys.readouterr().err


def test_the_scan_clock_offset_follows_the_recording_program():
    times = 100.0 + 0.1 * np.arange(20)
    # hardware record: scans stamped with time.time(), written as the next one starts
    assert recorded.scan_clock_offset(times, times + 0.1 + 2e-4) == 0.0
    # hardware drive: time.monotonic() stamps, a dropped revolution does not move the median
    written = 1.7e9 + times[1:] + 3e-4
    written = np.append(written, written[-1] + 0.1)
    written[5] -= 0.1
    assert recorded.scan_clock_offset(times, written) == pytest.approx(1.7e9 + 3e-4, abs=1e-6)


def test_an_empty_session_folder_names_every_layout_it_reads(tmp_path):
    with pytest.raises(ScanError, match=r"\*\.npz files, .*_scans\.csv.*\*\.mcap recordings or "
                       r"lidar_stream_log<TS>\.csv with Telemetry_<TS>\.csv"):
        sessions.load_sessions(tmp_path)
