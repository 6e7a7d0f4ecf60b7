"""`Recorder`: one hardware session = one MCAP file, a channel per stream.

Channels (JSON messages, each channel with a JSON schema; log time = host
``time.time_ns()`` unless the caller gives one):

============= ==================================================================
``/commands`` throttle_us, steering_us [us] (and steer [rad], drive_force [N] when known)
``/telemetry`` the 21 telemetry values by field name (:mod:`forceinv.hardware.telemetry`)
``/scan``     a LiDAR revolution: time [s], angles [rad, ISO], ranges [m, null = no return],
              intensities
``/mocap``    a NatNet rigid body: id, frame_number, position [m], orientation (xyzw),
              mean_error [m], tracking_valid
``/tags``     an AprilTag detection: tag_id, rotation (row-major 3x3), translation [m],
              corners (4 x 2 pixels)
============= ==================================================================

Callers put messages in a queue and a writer thread writes them, so parsing threads never
wait on the disk.  The file is finished (summary written, flushed, closed) by
:meth:`Recorder.close`, at the end of a ``with`` block, at interpreter exit -- including
the exit that an unhandled Ctrl-C (KeyboardInterrupt) causes.  NaN and infinities are
stored as JSON null.
"""

from __future__ import annotations

import atexit
import csv
import json
import math
import queue
import threading
import time
import weakref
from pathlib import Path

from forceinv.errors import OptionError, PathError

__all__ = ["CHANNELS", "Recorder", "export_csv", "read_session"]

SCHEMA_PREFIX = "forceinv.hardware."


def _number(description: str) -> dict:
    return {"type": ["number", "null"], "description": description}


def _vector(description: str, length: int | None = None) -> dict:
    schema = {"type": "array", "items": {"type": ["number", "null"]},
              "description": description}
    if length is not None:
        schema["minItems"] = schema["maxItems"] = length
    return schema


_TELEMETRY_FIELDS = {
    "front_accel": _vector("front IMU acceleration [m/s^2]", 3),
    "front_gyro": _vector("front IMU angular rate [rad/s]", 3),
    "rear_accel": _vector("rear IMU acceleration [m/s^2]", 3),
    "rear_gyro": _vector("rear IMU angular rate [rad/s]", 3),
    "steering": _number("steering command [-1, 1]"),
    "throttle": _number("throttle command [-1, 1]"),
    "dt": _number("integration step [s]"),
    "magnetometer": _vector("magnetic field [uT], null when absent", 3),
    "yaw": _number("fused yaw [rad]"),
    "seq": _number("sequence number"),
    "time": _number("firmware time [s]"),
}

CHANNELS = {
    "/commands": {"title": "Command", "properties": {
        "throttle_us": _number("throttle pulse width [us]"),
        "steering_us": _number("steering pulse width [us]"),
        "steer": _number("road-wheel angle [rad], when known"),
        "drive_force": _number("drive force [N], when known")},
        "required": ["throttle_us", "steering_us"]},
    "/telemetry": {"title": "Telemetry", "properties": _TELEMETRY_FIELDS,
                   "required": list(_TELEMETRY_FIELDS)},
    "/scan": {"title": "Scan", "properties": {
        "time": _number("host time of the revolution's first packet [s]"),
        "angles": _vector("beam angles [rad], ISO, ascending"),
        "ranges": _vector("ranges [m], null for no return"),
        "intensities": _vector("return strengths")},
        "required": ["time", "angles", "ranges"]},
    "/mocap": {"title": "RigidBody", "properties": {
        "id": _number("rigid body id"), "frame_number": _number("NatNet frame number"),
        "position": _vector("position [m]", 3), "orientation": _vector("quaternion xyzw", 4),
        "mean_error": _number("mean marker error [m]"),
        "tracking_valid": {"type": "boolean", "description": "tracked in this frame"}},
        "required": ["id", "position", "orientation"]},
    "/tags": {"title": "TagDetection", "properties": {
        "tag_id": _number("tag id"), "rotation": _vector("camera-to-tag rotation, row-major",
                                                         9),
        "translation": _vector("camera-to-tag translation [m]", 3),
        "corners": _vector("corner pixels x1, y1, ..., x4, y4", 8)},
        "required": ["tag_id", "rotation", "translation"]},
}
"""Every channel of a session and the JSON schema of its messages."""


def _clean(value):
    """A message as JSON holds it: arrays to lists, NaN/inf to null."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"recorder messages hold numbers, lists and strings, not "
                          f"{type(value).__name__}") from None
    return number if math.isfinite(number) else None


def _mcap():
    try:
        from mcap.reader import make_reader
        from mcap.writer import CompressionType, Writer
    except ImportError:
        from forceinv.bench.mcap_export import MissingDependencyError

        raise MissingDependencyError("the hardware recorder needs the mcap package: "
                                     "pip install 'forceinv[mcap]'") from None
    return Writer, CompressionType, make_reader


_STOP = object()


class Recorder:
    """Record one session to an MCAP file.

    Parameters
    ----------
    path : str or pathlib.Path
        The MCAP file to create (its folder is created; an existing file is replaced).

    Attributes
    ----------
    path : pathlib.Path
        The file.
    queued, written : int
        Messages accepted and messages written.

    Raises
    ------
    MissingDependencyError
        When the ``mcap`` package is not installed.
    PathError
        When the file cannot be created.
    """

    def __init__(self, path):
        writer_class, compression, _ = _mcap()
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = self.path.open("wb")
        except OSError as exc:
            raise PathError(f"cannot create recording {self.path}: {exc}") from None
        self._writer = writer_class(self._file, chunk_size=64 * 1024,
                                    compression=compression.NONE)
        self._writer.start(profile="", library="forceinv")
        self._channels = {}
        for topic, spec in CHANNELS.items():
            schema = {"title": SCHEMA_PREFIX + spec["title"], "type": "object",
                      "properties": spec["properties"], "required": spec["required"]}
            schema_id = self._writer.register_schema(SCHEMA_PREFIX + spec["title"],
                                                     "jsonschema",
                                                     json.dumps(schema).encode())
            self._channels[topic] = self._writer.register_channel(topic, "json", schema_id)
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._sequence = dict.fromkeys(CHANNELS, 0)
        self._lock = threading.Lock()
        self.queued = 0
        self.written = 0
        self.error: BaseException | None = None
        self._closed = False
        self._metadata: dict[str, dict[str, str]] = {}
        self._thread = threading.Thread(target=self._run, name="Recorder", daemon=True)
        self._thread.start()
        atexit.register(_close_at_exit, weakref.ref(self))

    def write(self, channel: str, message: dict, time_ns: int | None = None) -> None:
        """Queue one message (returns at once).

        Parameters
        ----------
        channel : str
            One of :data:`CHANNELS`.
        message : dict
            The message (numbers, lists, arrays, strings, booleans).
        time_ns : int, optional
            Log time (default ``time.time_ns()`` now).

        Raises
        ------
        OptionError
            For an unknown channel, a message that is not a dict, or a closed recorder.
        """
        if channel not in self._channels:
            raise OptionError(f"unknown recorder channel {channel!r}; channels: "
                              f"{', '.join(CHANNELS)}")
        if not isinstance(message, dict):
            raise OptionError("a recorder message must be a dict")
        if self._closed:
            raise OptionError(f"recorder {self.path} is closed")
        stamp = time.time_ns() if time_ns is None else int(time_ns)
        with self._lock:
            self.queued += 1
        self._queue.put((channel, _clean(message), stamp))

    def command(self, throttle_us, steering_us, steer=None, drive_force=None,
                time_ns=None) -> None:
        """Record a command on ``/commands``."""
        self.write("/commands", {"throttle_us": throttle_us, "steering_us": steering_us,
                                 "steer": steer, "drive_force": drive_force}, time_ns)

    def telemetry(self, packet, time_ns=None) -> None:
        """Record a :class:`~forceinv.hardware.telemetry.Telemetry` on ``/telemetry``."""
        self.write("/telemetry", {name: getattr(packet, name) for name in _TELEMETRY_FIELDS},
                   time_ns)

    def scan(self, scan, time_ns=None) -> None:
        """Record a :class:`~forceinv.hardware.scan.Scan` on ``/scan``."""
        self.write("/scan", {"time": scan.time, "angles": scan.angles, "ranges": scan.ranges,
                             "intensities": scan.intensities, "offsets": scan.offsets},
                   time_ns)

    def mocap(self, body, frame_number: int = 0, time_ns=None) -> None:
        """Record a :class:`~forceinv.hardware.natnet.RigidBody` on ``/mocap``."""
        self.write("/mocap", {"id": body.id, "frame_number": frame_number,
                              "position": body.position, "orientation": body.orientation,
                              "mean_error": body.mean_error,
                              "tracking_valid": body.tracking_valid}, time_ns)

    def tag(self, detection, time_ns=None) -> None:
        """Record a :class:`~forceinv.hardware.lines.TagDetection` on ``/tags``."""
        self.write("/tags", {"tag_id": detection.tag_id,
                             "rotation": list(detection.rotation.ravel()),
                             "translation": detection.translation,
                             "corners": list(detection.corners.ravel())}, time_ns)

    def metadata(self, name: str, values: dict) -> None:
        """Attach a named MCAP metadata record (string values), written at :meth:`close`
        (a later call with the same name replaces it); ``forceinv hardware record`` stores its
        stream counters as ``counters``."""
        self._metadata[str(name)] = {str(k): str(v) for k, v in values.items()}

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            channel, message, stamp = item
            if self.error is not None:
                continue
            try:
                sequence = self._sequence[channel]
                self._sequence[channel] = sequence + 1
                self._writer.add_message(self._channels[channel], log_time=stamp,
                                         data=json.dumps(message).encode(),
                                         publish_time=stamp, sequence=sequence)
                self.written += 1
            except Exception as exc:  # a full disk: kept, reported by close()
                self.error = exc

    def close(self) -> None:
        """Write what is queued, finish the MCAP file and close it (idempotent).

        Raises
        ------
        PathError
            When writing failed (a full disk); the file holds what was written before.
        """
        if self._closed:
            return
        self._closed = True
        self._queue.put(_STOP)
        if threading.current_thread() is not self._thread:
            self._thread.join()
        try:
            for name, values in self._metadata.items():
                self._writer.add_metadata(name, values)
            self._writer.finish()
        finally:
            self._file.close()
        if self.error is not None:
            raise PathError(f"recording {self.path} failed: {self.error}")

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _close_at_exit(ref) -> None:
    recorder = ref()
    if recorder is not None:
        recorder.close()


def read_session(path) -> dict[str, list[tuple[int, dict]]]:
    """Read a session back: channel -> list of (log_time_ns, message), in file order.

    Raises
    ------
    PathError
        When the file is missing or not an MCAP recording.
    """
    _, _, make_reader = _mcap()
    path = Path(path)
    if not path.is_file():
        raise PathError(f"recording not found: {path}")
    session: dict[str, list] = {topic: [] for topic in CHANNELS}
    try:
        with path.open("rb") as handle:
            for _schema, channel, message in make_reader(handle).iter_messages():
                session.setdefault(channel.topic, []).append(
                    (message.log_time, json.loads(message.data)))
    except Exception as exc:  # the mcap package raises its own types for damaged files
        if isinstance(exc, PathError):
            raise
        raise PathError(f"{path}: not a readable MCAP recording ({exc})") from None
    return session


def _flat(message: dict) -> dict:
    row = {}
    for key, value in message.items():
        if isinstance(value, list):
            for index, item in enumerate(value):
                row[f"{key}_{index}"] = item
        else:
            row[key] = value
    return row


def export_csv(path, out_dir) -> list[Path]:
    """Write one CSV per channel of a session (``commands.csv``, ``telemetry.csv``, ...).

    Columns: ``time_ns`` then the message's fields (lists spread over ``name_0``, ...);
    ``scan.csv`` has one row per beam (``time_ns, scan, angle, range, intensity``).  A
    channel without messages gives a file with the header only.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    PathError
        When the recording cannot be read or the folder written.
    """
    session = read_session(path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for topic, messages in session.items():
        name = topic.strip("/").replace("/", "_") or "root"
        file = out_dir / f"{name}.csv"
        if topic == "/scan":
            header = ["time_ns", "scan", "angle", "range", "intensity"]
            rows = []
            for number, (stamp, message) in enumerate(messages):
                intensities = message.get("intensities") or [None] * len(message["angles"])
                for angle, rng, strength in zip(message["angles"], message["ranges"],
                                                intensities, strict=False):
                    rows.append([stamp, number, angle, rng, strength])
        else:
            flats = [(stamp, _flat(message)) for stamp, message in messages]
            header = ["time_ns"]
            for _, flat in flats:
                header.extend(k for k in flat if k not in header)
            if not flats:
                header += list(CHANNELS.get(topic, {}).get("properties", {}))
            rows = [[stamp] + [flat.get(k) for k in header[1:]] for stamp, flat in flats]
        try:
            with file.open("w", newline="") as handle:
                out = csv.writer(handle)
                out.writerow(header)
                out.writerows([["" if v is None else v for v in row] for row in rows])
        except OSError as exc:
            raise PathError(f"cannot write {file}: {exc}") from None
        written.append(file)
    return written
