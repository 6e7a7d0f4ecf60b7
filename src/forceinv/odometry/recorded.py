"""Recorded hardware sessions as odometry benchmark sessions (issue 16).

Two recordings of a LiDAR drive under motion capture become a
:class:`~forceinv.odometry.sessions.Session` (scans plus the LiDAR's true pose):

* an MCAP session of :class:`forceinv.hardware.recorder.Recorder`
  (:func:`load_mcap_session`): the revolutions of ``/scan`` (beam offsets kept when
  recorded) and the rigid body poses of ``/mocap``;
* the thesis' CSV pair (:func:`load_thesis_session`): ``lidar_stream_log<TS>.csv`` (one
  row per beam, frames split at time gaps, :data:`forceinv.hardware.lines.LIDAR_STREAM_LOG`)
  with ``Telemetry_<TS>.csv`` (:data:`forceinv.hardware.lines.TELEMETRY_LOG`), beside it
  or in a ``logs/`` folder beside it.

Ground truth.  One rigid body is chosen (``body_id``; default the first one seen), only
its tracking-valid frames are kept, and its yaw is the rotation about +z of its quaternion
(x, y, z, w).  The body is the chassis; the LiDAR sits at ``mount`` = (x [m], y [m],
yaw [rad]) in the body frame, so the truth is ``body pose * mount``.  Without ``mount``
an MCAP session's metadata record :data:`MOUNT_METADATA` (keys ``x``, ``y``, ``yaw``) is
used when present, else no offset.

Clocks.  Every MCAP message carries the host's ``time.time_ns()`` at the moment it was
written; a scan's own ``time`` is the host time at which its revolution's first packet
arrived, on whatever clock the recording program gave :class:`~forceinv.hardware.ld08.
LD08Reader` (``forceinv hardware drive``: ``time.monotonic()``; ``forceinv hardware
record``: ``time.time()``).  The loader expresses the motion capture on the scans' clock:

* when a scan's write time and its ``time`` are within :data:`SAME_CLOCK_S` of each other
  (in the median), the scans are on the write clock and no offset is applied;
* otherwise the offset is measured from the recording itself: the reader completes a
  revolution when the first packet of the next one arrives and that packet's arrival time
  is the next scan's ``time``, so a scan's write time minus the next scan's ``time`` is the
  offset between the clocks (plus the moment spent parsing); the median over the session
  is taken (``scan_clock_offset_s`` overrides it).

A ``/mocap`` message is written when the host loop handled its frame, up to a loop period
after it arrived.  When the NatNet frame numbers increase, the write times are fitted with
a straight line in the frame number (the frame rate); the line is moved down to the
earliest write (a frame is never written before it arrived), and every frame written
within :data:`MOCAP_JITTER_S` of it is stamped from its frame number on that line.  A frame
written later than that (a stall, the end of the recording) keeps its write time, and so
does every frame when fewer than half fit the line or the frame numbers do not increase.
The latency of the motion capture itself (Motive's processing and the network) is not
known from the recording and is not removed.

In the thesis' CSV logs both streams are stamped with the host's ``time.time_ns()`` at parse
time; the scan's time is its frame's first row and its beams carry no offsets (the rows of a
frame arrive together, so their stamps do not tell when each beam was taken).  The thesis
itself aligned the two streams by their first samples (App. C.2.5); here the shared host
clock is used.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from forceinv.errors import OptionError
from forceinv.odometry.scan import Scan, ScanError, check_scans
from forceinv.odometry.trajectory import PoseTrajectory

__all__ = ["MOCAP_JITTER_S", "MOUNT_METADATA", "SAME_CLOCK_S", "load_mcap_session",
           "load_thesis_session", "parse_lidar_offset", "scan_clock_offset",
           "thesis_mocap_file"]

MOUNT_METADATA = "lidar_mount"
"""Name of the MCAP metadata record that gives the LiDAR's mount in the body frame
(string values ``x`` [m], ``y`` [m], ``yaw`` [rad])."""
SAME_CLOCK_S = 3600.0
"""[s] A scan written within this of its ``time`` (in the median) is on the write clock."""
MOCAP_JITTER_S = 0.02
"""[s] Largest delay of a mocap write behind the steady-rate line of its frame numbers for
the frame number to time it."""


def parse_lidar_offset(text: str) -> tuple[float, float, float]:
    """``"x,y,yaw_deg"`` (metres, metres, degrees) -> the mount (x [m], y [m], yaw [rad]).

    Raises
    ------
    OptionError
        When the text is not three finite numbers separated by commas.
    """
    parts = [part.strip() for part in str(text).split(",")]
    try:
        values = [float(part) for part in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise OptionError(f"invalid --lidar-offset {text!r}: expected x,y,yaw as three "
                          "numbers (x and y in m, yaw in deg), e.g. 0.12,0,0")
    return values[0], values[1], math.radians(values[2])


def _check_mount(mount) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in mount)
    except (TypeError, ValueError):
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise OptionError(f"invalid LiDAR mount {mount!r}: expected (x [m], y [m], yaw [rad])")
    return values


def _yaw(qx, qy, qz, qw) -> np.ndarray:
    """[rad] Rotation about +z of quaternions (x, y, z, w); any norm."""
    return np.arctan2(2.0 * (qw * qz + qx * qy), qw * qw + qx * qx - qy * qy - qz * qz)


def _sensor_truth(times, x, y, yaw, mount, source: str) -> PoseTrajectory:
    """The LiDAR's trajectory: each body pose composed with the mount, times made unique."""
    order = np.argsort(times, kind="stable")
    times, x, y, yaw = (np.asarray(a, float)[order] for a in (times, x, y, yaw))
    keep = np.concatenate(([True], np.diff(times) > 0))  # a repeated stamp: the first pose
    times, x, y, yaw = times[keep], x[keep], y[keep], np.unwrap(yaw[keep])
    mx, my, myaw = mount
    c, s = np.cos(yaw), np.sin(yaw)
    try:
        return PoseTrajectory(times, x + c * mx - s * my, y + s * mx + c * my, yaw + myaw)
    except ScanError as error:
        raise ScanError(f"{source}: motion capture: {error}") from None


def _choose_body(ids, body_id, source: str) -> int:
    seen = list(dict.fromkeys(int(i) for i in ids))
    if not seen:
        raise ScanError(f"{source}: no motion capture frames: the ground truth needs the "
                        "rigid body poses")
    if body_id is None:
        return seen[0]
    if int(body_id) not in seen:
        raise OptionError(f"{source}: no rigid body {int(body_id)} in the motion capture; "
                          f"bodies seen: {', '.join(str(i) for i in seen)}")
    return int(body_id)


def _check_overlap(scans, truth: PoseTrajectory, source: str) -> None:
    times = np.array([s.time for s in scans])
    inside = (times >= truth.times[0]) & (times <= truth.times[-1])
    if np.count_nonzero(inside) < 2:
        raise ScanError(
            f"{source}: the scans ({times[0]:.3f} .. {times[-1]:.3f} s) and the motion "
            f"capture ({truth.times[0]:.3f} .. {truth.times[-1]:.3f} s, on the scans' clock) "
            f"share {int(np.count_nonzero(inside))} scan times: no time overlap to evaluate")


def _mocap_frame_times(log_seconds: np.ndarray, frames):
    """Frame times from the frame numbers on a steady-rate line (module docstring), or None.

    Returns the times and the number of frames stamped from the line (the others keep
    their write time), or None when the frame numbers cannot time the stream.
    """
    if len(log_seconds) < 10:
        return None
    frames = np.asarray(frames, float)
    if not np.all(np.isfinite(frames)) or np.any(np.diff(frames) <= 0):
        return None
    origin, count = log_seconds[0], frames - frames[0]
    inliers = np.ones(count.size, bool)
    for _ in range(3):  # fit, drop the frames written late, refit
        slope, intercept = np.polyfit(count[inliers], log_seconds[inliers] - origin, 1)
        if not slope > 0:
            return None
        residual = (log_seconds - origin) - (intercept + slope * count)
        inliers = residual - residual[inliers].min() <= MOCAP_JITTER_S
        if np.count_nonzero(inliers) < 0.5 * count.size:
            return None
    line = origin + intercept + slope * count + residual[inliers].min()
    return np.where(inliers, line, log_seconds), int(np.count_nonzero(inliers))


def scan_clock_offset(scan_times, write_seconds) -> float:
    """[s] The write clock minus the scans' clock (module docstring).

    Parameters
    ----------
    scan_times : array_like
        [s] The scans' ``time``, in recording order.
    write_seconds : array_like
        [s] Their MCAP log times.

    Returns
    -------
    float
        0 when the scans are on the write clock, else the median of each scan's write time
        minus the next scan's ``time``.
    """
    scan_times = np.asarray(scan_times, float)
    write_seconds = np.asarray(write_seconds, float)
    if abs(float(np.median(write_seconds - scan_times))) < SAME_CLOCK_S:
        return 0.0
    if scan_times.size >= 2:
        return float(np.median(write_seconds[:-1] - scan_times[1:]))
    return float(write_seconds[0] - scan_times[0])


def _array(values, what: str) -> np.ndarray:
    try:
        return np.array([math.nan if v is None else v for v in values], dtype=float)
    except (TypeError, ValueError):
        raise ScanError(f"{what} must be a list of numbers") from None


def _mcap_metadata(path: Path) -> dict:
    try:
        from mcap.reader import make_reader

        with path.open("rb") as handle:
            return {record.name: dict(record.metadata)
                    for record in make_reader(handle).iter_metadata()}
    except Exception:  # a file cut short has no summary to index its metadata: none then
        return {}


def _mount_from_metadata(metadata: dict, source: str):
    record = metadata.get(MOUNT_METADATA)
    if record is None:
        return None
    try:
        return _check_mount([record["x"], record["y"], record["yaw"]])
    except (KeyError, OptionError):
        raise ScanError(f"{source}: metadata {MOUNT_METADATA!r} must hold numbers x, y "
                        f"[m] and yaw [rad], got {record!r}") from None


def load_mcap_session(path, *, body_id: int | None = None, mount=None,
                      beam_offsets: bool = True, scan_clock_offset_s: float | None = None,
                      name: str | None = None):
    """A :class:`~forceinv.odometry.sessions.Session` from a recorder's MCAP file.

    Parameters
    ----------
    path : str or pathlib.Path
        The MCAP session (:class:`forceinv.hardware.recorder.Recorder`).
    body_id : int, optional
        The rigid body whose poses are the ground truth (default: the first one seen).
    mount : (x, y, yaw), optional
        The LiDAR's pose in the body frame [m, m, rad] (default: the session's
        :data:`MOUNT_METADATA` record, else none).
    beam_offsets : bool, default True
        Keep the beams' recorded ``offsets``; False drops them, for a recording whose
        revolutions were taken at one instant although the stream reports a rotation (the
        twin's LD08, see ``docs/twin.md``).
    scan_clock_offset_s : float, optional
        [s] The write clock minus the scans' clock (default: measured, module docstring).
    name : str, optional
        Session name (default: the file's stem).

    Returns
    -------
    Session
        The scans in time order and the LiDAR's true pose on the scans' clock; ``meta``
        records the body, the mount and where it came from, the clock offset and how the
        motion capture frames were timed.

    Raises
    ------
    PathError
        When the file is missing or not an MCAP recording.
    MissingDependencyError
        When the ``mcap`` package is not installed.
    ScanError
        When the session has no scans, no (tracking-valid) motion capture, no time
        overlap between the two, or a malformed scan (the message names the file).
    OptionError
        For a ``body_id`` that is not in the session (the message lists those seen) or a
        malformed ``mount``.
    """
    from forceinv.hardware.recorder import read_session
    from forceinv.odometry.sessions import Session

    path = Path(path)
    source = str(path)
    channels = read_session(path)
    scans, write_s = [], []
    for k, (stamp, message) in enumerate(channels.get("/scan", [])):
        try:
            angles = _array(message["angles"], "angles")
            ranges = _array(message["ranges"], "ranges")
            intensities = message.get("intensities")
            intensities = (_array(intensities, "intensities")
                           if intensities is not None and len(intensities) == len(angles)
                           else None)
            offsets = message.get("offsets") if beam_offsets else None
            offsets = (_array(offsets, "offsets") if offsets is not None else None)
            if offsets is not None and np.isnan(offsets).any():
                offsets = None
            scans.append(Scan(message["time"], angles, ranges, intensities=intensities,
                              offsets=offsets))
        except (KeyError, TypeError, ScanError) as error:
            detail = f"missing field {error}" if isinstance(error, KeyError) else error
            raise ScanError(f"{source}: /scan message {k}: {detail}") from None
        write_s.append(stamp * 1e-9)
    if not scans:
        raise ScanError(f"{source}: no scans on /scan (was the LiDAR recorded?)")
    try:
        check_scans(scans)
    except ScanError as error:
        raise ScanError(f"{source}: {error}") from None
    offset = (scan_clock_offset([s.time for s in scans], write_s)
              if scan_clock_offset_s is None else float(scan_clock_offset_s))

    mocap = channels.get("/mocap", [])
    ids = [None if m.get("id") is None else int(m["id"]) for _, m in mocap]
    chosen = _choose_body([i for i in ids if i is not None], body_id, source)
    rows = [row for row, i in zip(mocap, ids, strict=True) if i == chosen]
    valid = []
    for stamp, m in rows:
        position = _array(m.get("position") or [math.nan] * 3, "position")
        quaternion = _array(m.get("orientation") or [math.nan] * 4, "orientation")
        if (m.get("tracking_valid", True) is False or position.size != 3
                or quaternion.size != 4 or not np.all(np.isfinite(position))
                or not np.all(np.isfinite(quaternion)) or np.linalg.norm(quaternion) < 1e-9):
            continue
        valid.append((stamp * 1e-9, m.get("frame_number"), position, quaternion))
    if not valid:
        raise ScanError(f"{source}: rigid body {chosen} has no tracking-valid motion "
                        f"capture frame (of {len(rows)})")
    log_s = np.array([v[0] for v in valid])
    frames = [v[1] for v in valid]
    timed = None if any(f is None for f in frames) else _mocap_frame_times(log_s, frames)
    times = (log_s if timed is None else timed[0]) - offset
    position = np.array([v[2] for v in valid])
    q = np.array([v[3] for v in valid])
    metadata = _mcap_metadata(path)
    if mount is not None:
        mount, mount_from = _check_mount(mount), "option"
    else:
        mount = _mount_from_metadata(metadata, source)
        mount_from = "metadata" if mount is not None else "none"
        mount = mount or (0.0, 0.0, 0.0)
    truth = _sensor_truth(times, position[:, 0], position[:, 1],
                          _yaw(q[:, 0], q[:, 1], q[:, 2], q[:, 3]), mount, source)
    _check_overlap(scans, truth, source)
    meta = {"source": source, "format": "mcap", "body_id": chosen,
            "lidar_mount": list(mount), "lidar_mount_from": mount_from,
            "scan_clock_offset_s": offset, "beam_offsets": bool(beam_offsets),
            "mocap_frames_timed_by_number": 0 if timed is None else timed[1],
            "mocap_frames": len(valid), "mocap_invalid_frames": len(rows) - len(valid)}
    return Session(name or path.stem, scans, truth, False, meta)


_THESIS_LIDAR = re.compile(r"^lidar_stream_log_?(?P<stamp>.*)\.csv$")


def thesis_mocap_file(lidar_log) -> Path:
    """The ``Telemetry_<TS>.csv`` of a ``lidar_stream_log<TS>.csv``: beside it or in ``logs/``
    beside it (the thesis' folder layout).

    Raises
    ------
    ScanError
        When the name is not ``lidar_stream_log<TS>.csv`` or neither file exists.
    """
    lidar_log = Path(lidar_log)
    match = _THESIS_LIDAR.match(lidar_log.name)
    if match is None:
        raise ScanError(f"{lidar_log}: not a lidar_stream_log<TS>.csv name")
    name = f"Telemetry_{match.group('stamp')}.csv"
    for candidate in (lidar_log.with_name(name), lidar_log.parent / "logs" / name):
        if candidate.is_file():
            return candidate
    raise ScanError(f"{lidar_log} has no motion capture log {name} beside it (or in logs/ "
                    "beside it)")


def load_thesis_session(lidar_log, mocap_log, *, body_id: int | None = None, mount=None,
                        name: str | None = None):
    """A :class:`~forceinv.odometry.sessions.Session` from the thesis' CSV pair.

    Parameters
    ----------
    lidar_log : str or pathlib.Path
        ``lidar_stream_log<TS>.csv`` (:data:`forceinv.hardware.lines.LIDAR_STREAM_LOG`):
        one row per beam, the LD08's clockwise angle [deg] and distance [mm] (0: no
        return); frames are split at time gaps (:func:`forceinv.hardware.lines.
        split_lidar_frames`).
    mocap_log : str or pathlib.Path
        ``Telemetry_<TS>.csv`` (:data:`forceinv.hardware.lines.TELEMETRY_LOG`).
    body_id : int, optional
        The rigid body of the ground truth (default: the first one in the file).
    mount : (x, y, yaw), optional
        The LiDAR's pose in the body frame [m, m, rad] (default: none).
    name : str, optional
        Session name (default: the LiDAR log's stem).

    Returns
    -------
    Session
        Scans (ISO angles, no beam offsets) and the LiDAR's true pose, both on the host's
        ``time_ns`` clock in seconds.

    Raises
    ------
    PathError
        When a file is missing or is not a log of its layout.
    ScanError
        When the LiDAR log has no frames, the motion capture no tracking-valid frame of
        the body, or the two do not overlap in time.
    OptionError
        For a ``body_id`` that is not in the motion capture log or a malformed ``mount``.
    """
    from forceinv.hardware import lines
    from forceinv.odometry.sessions import Session

    lidar_log, mocap_log = Path(lidar_log), Path(mocap_log)
    source = str(lidar_log)
    beams = lines.read_log(lidar_log, lines.LIDAR_STREAM_LOG)
    scans = []
    for frame in lines.split_lidar_frames(beams["time_ns"]):
        angles = (-np.radians(beams["angle_deg"][frame]) + np.pi) % (2.0 * np.pi) - np.pi
        ranges = beams["distance_mm"][frame] / 1000.0
        ranges = np.where(np.isfinite(ranges) & (ranges > 0.0), ranges, np.nan)
        order = np.argsort(angles, kind="stable")
        try:
            scans.append(Scan(beams["time_ns"][frame.start] * 1e-9, angles[order],
                              ranges[order]))
        except ScanError as error:
            raise ScanError(f"{source}: rows {frame.start + 2}-{frame.stop + 1}: {error}") \
                from None
    if not scans:
        raise ScanError(f"{source}: no LiDAR frames (the log has no rows)")
    try:
        check_scans(scans)
    except ScanError as error:
        raise ScanError(f"{source}: {error}") from None
    mocap = lines.read_log(mocap_log, lines.TELEMETRY_LOG)
    mocap_source = str(mocap_log)
    chosen = _choose_body(mocap["rigid_body_id"], body_id, mocap_source)
    q = np.column_stack([mocap[c] for c in ("qx", "qy", "qz", "qw")])
    position = np.column_stack([mocap[c] for c in ("x", "y")])
    mine = mocap["rigid_body_id"].astype(int) == chosen
    keep = (mine & (mocap["tracking_valid"] != 0) & np.all(np.isfinite(position), axis=1)
            & np.all(np.isfinite(q), axis=1) & (np.linalg.norm(q, axis=1) > 1e-9)
            & np.isfinite(mocap["time_ns"]))
    if not keep.any():
        raise ScanError(f"{mocap_source}: rigid body {chosen} has no tracking-valid motion "
                        f"capture frame (of {int(np.count_nonzero(mine))})")
    mount_from = "none" if mount is None else "option"
    mount = (0.0, 0.0, 0.0) if mount is None else _check_mount(mount)
    truth = _sensor_truth(mocap["time_ns"][keep] * 1e-9, position[keep, 0], position[keep, 1],
                          _yaw(*q[keep].T), mount, mocap_source)
    _check_overlap(scans, truth, f"{source} with {mocap_log.name}")
    meta = {"source": source, "mocap": mocap_source, "format": "thesis_csv",
            "body_id": chosen, "lidar_mount": list(mount),
            "lidar_mount_from": mount_from,
            "mocap_frames": int(np.count_nonzero(keep)),
            "mocap_invalid_frames": int(np.count_nonzero(mine & ~keep))}
    return Session(name or lidar_log.stem, scans, truth, False, meta)
