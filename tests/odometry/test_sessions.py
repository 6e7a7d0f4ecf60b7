"""Synthetic MuJoCo sessions (skewed LD08 scans with ground truth) and session files."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from forceinv.errors import OptionError
from forceinv.odometry import ScanError, sessions
from forceinv.odometry.sessions import SessionSpec


@pytest.fixture(scope="module")
def short_session():
    spec = SessionSpec("test_room", "room", "circle", 2.0, 1.2, 2.5, seed=5, dropout=0.1)
    return spec, sessions.generate(spec)


def test_the_benchmark_has_twelve_sessions_over_the_required_variety():
    specs = sessions.session_specs()
    assert len(specs) >= 12 and len({s.name for s in specs}) == len(specs)
    assert {s.path for s in specs} >= {"circle", "figure8", "track", "straight"}
    assert any(s.degenerate for s in specs) and any(s.arena.startswith("track:") for s in specs)
    speeds = [s.speed for s in specs]
    assert min(speeds) <= 1.5 and max(speeds) >= 5.0
    quick = sessions.session_specs(quick=True)
    assert len(quick) < len(specs) and all(s.duration <= sessions.QUICK_DURATION for s in quick)
    with pytest.raises(OptionError, match="unknown session 'moon'"):
        sessions.session_specs(names=["moon"])


def test_a_session_has_skewed_scans_and_the_sensor_pose_as_ground_truth(short_session):
    spec, session = short_session
    assert len(session.scans) == int(spec.duration * spec.rate) + 1
    period = 1.0 / spec.rate
    for scan in session.scans:
        assert len(scan) == spec.beams
        assert scan.offsets is not None
        assert 0.0 <= scan.offsets.min() and scan.offsets.max() < period
        assert np.all(np.diff(scan.angles) > 0)  # ISO order, increasing
    valid = np.mean([np.isfinite(s.ranges).mean() for s in session.scans])
    assert 0.8 < valid < 0.95  # the 10 % dropout (and nothing else) loses returns in a room
    times = np.array([s.time for s in session.scans])
    assert session.truth.times[0] <= times[0] and session.truth.times[-1] >= times[-1]
    assert session.distance > 0.5  # it drove (from rest)
    # the LD08 turns clockwise: forward first, then right (negative angles), straight
    # behind (angle -pi) half a revolution after the start, the beam just left of forward last
    scan = session.scans[3]
    assert scan.offsets[np.argmin(np.abs(scan.angles))] == 0.0
    assert scan.offsets[np.argmin(np.abs(scan.angles + np.pi))] == pytest.approx(0.5 * period)
    last = np.argmin(np.where(scan.angles > 0, scan.angles, np.inf))
    assert scan.offsets[last] == pytest.approx(period * (spec.beams - 1) / spec.beams)


def test_the_walls_seen_match_the_room_within_the_noise(short_session):
    spec, session = short_session
    scan = session.scans[-1]
    pose = session.truth.interpolate([scan.time]).poses[0]
    from forceinv.odometry import se2

    # with the truth pose and each beam's own pose, far returns land on the room's walls
    order = np.argsort(scan.offsets)
    beam_poses = np.empty((len(scan), 3))
    beam_poses[order] = session.truth.interpolate(scan.time + scan.offsets[order]).poses
    valid = scan.valid
    r, a = scan.ranges[valid], scan.angles[valid]
    local = np.column_stack((r * np.cos(a), r * np.sin(a)))
    world = se2.transform_points(beam_poses[valid], local)
    # the room's walls are 0.1 m thick boxes centred on the 12 m x 9 m rectangle's edges
    on_wall = np.minimum(np.abs(np.abs(world[:, 0]) - 5.95),
                         np.abs(np.abs(world[:, 1]) - 4.45))
    far = r > 3.0
    assert np.median(on_wall[far]) < 3 * spec.range_noise
    assert np.isfinite(pose).all()


def test_sessions_round_trip_through_npz(short_session, tmp_path):
    _, session = short_session
    file = tmp_path / "s.npz"
    sessions.save_session(session, file)
    loaded = sessions.load_session(file)
    assert loaded.name == session.name and len(loaded.scans) == len(session.scans)
    assert np.array_equal(loaded.scans[2].ranges, session.scans[2].ranges, equal_nan=True)
    assert np.array_equal(loaded.scans[2].offsets, session.scans[2].offsets)
    assert np.allclose(loaded.truth.poses, session.truth.poses)
    assert loaded.meta == session.meta and len(loaded.boundaries) == len(session.boundaries)
    assert [s.name for s in sessions.load_sessions(tmp_path)] == [session.name]


def test_bad_session_files_are_clear_errors(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ScanError, match="not a forceinv odometry session"):
        sessions.load_session(bad)
    with pytest.raises(ScanError, match="does not exist"):
        sessions.load_sessions(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ScanError, match="no sessions"):
        sessions.load_sessions(empty)


def test_csv_sessions_load_and_report_bad_rows(tmp_path):
    scans = tmp_path / "run_scans.csv"
    truth = tmp_path / "run_truth.csv"
    rows = ["time,angle,range,offset"]
    for t in (0.0, 0.1):
        rows += [f"{t},{a},{2.0 + 0.1 * a},{0.001 * k}" for k, a in enumerate((-1.0, 0.0, 1.0))]
    scans.write_text("\n".join(rows) + "\n")
    truth.write_text("time,x,y,yaw\n0.0,0,0,0\n0.2,0.2,0,0\n")
    session = sessions.load_csv_session(scans, truth)
    assert session.name == "run" and len(session.scans) == 2
    assert np.allclose(session.scans[1].offsets, [0.0, 0.001, 0.002])
    scans.write_text("time,angle,range\n0.0,0.0,1.0\n0.0,0.5,-1.0\n")
    with pytest.raises(ScanError, match="rows 2-3.*range of beam 1"):
        sessions.load_csv_session(scans, truth)
    truth.write_text("time,x,y\n0,0,0\n")
    with pytest.raises(ScanError, match="missing column 'yaw'"):
        sessions.load_csv_session(scans, truth)
    (tmp_path / "lonely_scans.csv").write_text("time,angle,range\n0,0,1\n")
    with pytest.raises(ScanError, match="no ground truth"):
        sessions.load_sessions(tmp_path)


def test_a_spec_that_drives_into_a_wall_is_refused():
    spec = dataclasses.replace(sessions.session_specs(names=["room_circle_walk"])[0],
                               name="too_big", size=5.0, duration=8.0)
    with pytest.raises(ScanError, match="touched a wall"):
        sessions.generate(spec)
