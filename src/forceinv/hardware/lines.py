"""The thesis' text line formats and CSV log layouts, both ways (thesis A.2.2, C.2.4).

Users with logs in the thesis' format load them here.  The thesis names the streams and
their columns but not every detail; where it leaves one open, the choice made here is
marked "(our choice)" and ``docs/protocol.md`` lists them.

* :func:`parse_esp32_line` / :func:`format_esp32_line`: the receiver's 24-column raw
  stream line (comma-separated numbers; column order below, our choice: the thesis says
  "interleaved front and rear IMU readings (accelerometer, gyroscope, magnetometer), the
  fused yaw, received throttle and steering, and dt", with the computed PWM values
  appended).
* :func:`parse_lidar_line` / :func:`format_lidar_line`: one ``(angle_deg, distance_mm)``
  tuple per beam, as ``ld08_parser.py`` prints it.
* :func:`parse_tag_line` / :func:`format_tag_line`: a ``[TAG]`` AprilTag detection line
  (id, 3x3 rotation, translation, four corners; the field syntax is our choice).
* :data:`RAW_STREAM_LOG`, :data:`LIDAR_STREAM_LOG`, :data:`TELEMETRY_LOG`,
  :data:`APRILTAG_LOG`: the CSV layouts of ``raw_stream_log<TS>.csv``,
  ``lidar_stream_log<TS>.csv``, ``Telemetry_<TS>.csv`` and ``apriltag_log<TS>.csv``, read
  with :func:`read_log` and written with :func:`write_log`.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forceinv.errors import PathError
from forceinv.files import atomic_write_text
from forceinv.hardware.errors import ProtocolError

__all__ = ["APRILTAG_LOG", "ESP32_COLUMNS", "LIDAR_STREAM_LOG", "RAW_STREAM_LOG",
           "TELEMETRY_LOG", "Esp32Row", "LogLayout", "TagDetection", "format_esp32_line",
           "format_lidar_line", "format_tag_line", "lidar_xy", "parse_esp32_line",
           "parse_lidar_line", "parse_tag_line", "read_log", "split_lidar_frames",
           "write_log"]


def _axes(prefix: str) -> list[str]:
    return [f"{prefix}_{axis}" for axis in "xyz"]


ESP32_COLUMNS = tuple(
    _axes("accel1") + _axes("accel2") + _axes("gyro1") + _axes("gyro2") + _axes("mag1")
    + _axes("mag2") + ["avg_yaw", "throttle", "steering", "dt", "throttle_duty",
                       "steering_duty"])
"""The 24 columns of the raw stream line, in order (index 0-23).

accel1/accel2 front/rear acceleration [m/s^2], gyro1/gyro2 angular rate [rad/s],
mag1/mag2 magnetic field [uT], avg_yaw the fused yaw [rad], throttle and steering the
received pulse widths [us], dt the integration step [s], throttle_duty and steering_duty the
computed 16-bit LEDC duty counts.  Order and units are our choice (see the module text).
"""


@dataclass(frozen=True)
class Esp32Row:
    """One de-interleaved raw stream line.

    Attributes
    ----------
    accel1, accel2 : numpy.ndarray
        (3,) front and rear acceleration [m/s^2].
    gyro1, gyro2 : numpy.ndarray
        (3,) front and rear angular rate [rad/s].
    mag1, mag2 : numpy.ndarray
        (3,) front and rear magnetic field [uT] (NaN where not fitted).
    avg_yaw : float
        Fused yaw [rad].
    throttle, steering : float
        Received pulse widths [us].
    dt : float
        Integration step [s].
    throttle_duty, steering_duty : float
        Computed LEDC duty counts.
    """

    accel1: np.ndarray
    accel2: np.ndarray
    gyro1: np.ndarray
    gyro2: np.ndarray
    mag1: np.ndarray
    mag2: np.ndarray
    avg_yaw: float
    throttle: float
    steering: float
    dt: float
    throttle_duty: float
    steering_duty: float

    def values(self) -> tuple:
        """The 24 values in line order."""
        out = []
        for name in ("accel1", "accel2", "gyro1", "gyro2", "mag1", "mag2"):
            out.extend(float(v) for v in getattr(self, name))
        out.extend(float(getattr(self, name)) for name in ESP32_COLUMNS[18:])
        return tuple(out)

    def as_dict(self) -> dict:
        """The 24 values by column name (:data:`ESP32_COLUMNS`)."""
        return dict(zip(ESP32_COLUMNS, self.values(), strict=True))


def _numbers(text: str, count: int | None, what: str) -> list[float]:
    parts = [part.strip() for part in text.split(",")]
    if count is not None and len(parts) != count:
        raise ProtocolError(f"{what} has {len(parts)} fields, expected {count}")
    try:
        return [float(part) for part in parts]
    except ValueError:
        raise ProtocolError(f"{what} holds a field that is not a number: {text!r}") from None


def parse_esp32_line(line) -> Esp32Row:
    """De-interleave one 24-column raw stream line.

    Parameters
    ----------
    line : str or bytes
        Comma-separated numbers (``nan`` allowed); surrounding whitespace is ignored.

    Returns
    -------
    Esp32Row
        The fields.

    Raises
    ------
    ProtocolError
        When the line does not hold exactly 24 numbers.
    """
    if isinstance(line, bytes):
        line = line.decode("ascii", errors="replace")
    values = _numbers(line.strip(), len(ESP32_COLUMNS), "ESP32 raw stream line")
    vectors = {}
    for index, name in enumerate(("accel1", "accel2", "gyro1", "gyro2", "mag1", "mag2")):
        array = np.array(values[3 * index:3 * index + 3])
        array.setflags(write=False)
        vectors[name] = array
    scalars = dict(zip(ESP32_COLUMNS[18:], values[18:], strict=True))
    return Esp32Row(**vectors, **scalars)


def format_esp32_line(row: Esp32Row) -> str:
    """The raw stream line of a row (``repr`` floats, so parsing gives the row back)."""
    return ",".join(repr(v) if math.isfinite(v) else "nan" for v in row.values())


_LIDAR_TUPLE = re.compile(
    r"^\s*\(\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*,"
    r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*\)\s*$")


def parse_lidar_line(line) -> tuple[float, float]:
    """One LiDAR tuple line ``(angle_deg, distance_mm)`` -> (angle [deg], distance [mm]).

    The angle is the LD08's own (clockwise seen from above); see :func:`lidar_xy`.

    Raises
    ------
    ProtocolError
        When the line is not one tuple of two numbers.
    """
    if isinstance(line, bytes):
        line = line.decode("ascii", errors="replace")
    match = _LIDAR_TUPLE.match(line)
    if match is None:
        raise ProtocolError(f"LiDAR line {line!r} is not '(angle_deg, distance_mm)'")
    return float(match.group(1)), float(match.group(2))


def format_lidar_line(angle_deg: float, distance_mm: float) -> str:
    """The tuple line of one beam, ``"(12.34, 1500)"`` (angle 2 decimals, distance an int)."""
    return f"({float(angle_deg):.2f}, {int(round(distance_mm))})"


def lidar_xy(angle_deg, distance_mm) -> np.ndarray:
    """The thesis' Cartesian point, ``(x, y) = (d cos(theta), d sin(theta))`` [m].

    This is the thesis' host-side formula with the sensor's clockwise angle as written; its
    y axis therefore points to the sensor's right.  Scans from
    :class:`forceinv.hardware.ld08.LD08Reader` are ISO instead (y to the left).
    """
    theta = np.radians(np.asarray(angle_deg, dtype=float))
    d = np.asarray(distance_mm, dtype=float) / 1000.0
    return np.stack([d * np.cos(theta), d * np.sin(theta)], axis=-1)


@dataclass(frozen=True)
class TagDetection:
    """One AprilTag detection.

    Attributes
    ----------
    tag_id : int
        The tag's id.
    rotation : numpy.ndarray
        (3, 3) camera-to-tag rotation.
    translation : numpy.ndarray
        (3,) camera-to-tag translation [m].
    corners : numpy.ndarray
        (4, 2) corner pixel coordinates.
    """

    tag_id: int
    rotation: np.ndarray
    translation: np.ndarray
    corners: np.ndarray

    def euler_zyx(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) [rad] of the rotation, ZYX convention (the 6-DoF pose's
        angles, with :attr:`translation` its position)."""
        r = self.rotation
        yaw = math.atan2(r[1, 0], r[0, 0])
        pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
        roll = math.atan2(r[2, 1], r[2, 2])
        return roll, pitch, yaw


_TAG_LINE = re.compile(r"^\s*\[TAG\]\s+id=(\d+)\s+R=(\S+)\s+t=(\S+)\s+corners=(\S+)\s*$")


def parse_tag_line(line) -> TagDetection:
    """Parse ``[TAG] id=<id> R=<r11,...,r33> t=<tx,ty,tz> corners=<x1,y1,...,x4,y4>``.

    Raises
    ------
    ProtocolError
        When the line is not a ``[TAG]`` line of that shape (9 rotation entries, 3
        translation entries, 8 corner coordinates).
    """
    if isinstance(line, bytes):
        line = line.decode("ascii", errors="replace")
    match = _TAG_LINE.match(line)
    if match is None:
        raise ProtocolError(f"not a [TAG] line: {line!r}")
    rotation = np.array(_numbers(match.group(2), 9, "[TAG] rotation")).reshape(3, 3)
    translation = np.array(_numbers(match.group(3), 3, "[TAG] translation"))
    corners = np.array(_numbers(match.group(4), 8, "[TAG] corners")).reshape(4, 2)
    return TagDetection(int(match.group(1)), rotation, translation, corners)


def format_tag_line(detection: TagDetection) -> str:
    """The ``[TAG]`` line of a detection (``repr`` floats: parsing gives it back)."""
    def join(values):
        return ",".join(repr(float(v)) for v in np.ravel(values))

    return (f"[TAG] id={int(detection.tag_id)} R={join(detection.rotation)} "
            f"t={join(detection.translation)} corners={join(detection.corners)}")


@dataclass(frozen=True)
class LogLayout:
    """The columns of one CSV log.

    Attributes
    ----------
    name : str
        The file name's stem before the time stamp (``raw_stream_log``).
    columns : tuple of str
        Header, in order.
    """

    name: str
    columns: tuple


RAW_STREAM_LOG = LogLayout("raw_stream_log", ("time_ns",) + ESP32_COLUMNS)
"""``raw_stream_log<TS>.csv``: host ``time.time_ns()`` at parse time, then the 24 columns."""

LIDAR_STREAM_LOG = LogLayout("lidar_stream_log", ("time_ns", "unix_time", "angle_deg",
                                                  "distance_mm", "x", "y"))
"""``lidar_stream_log<TS>.csv``: one row per beam: host ``time_ns``, the line's arrival
``time.time()`` [s], the tuple, and the thesis' Cartesian point [m] (:func:`lidar_xy`);
frames are the runs between time gaps > 50 ms (:func:`split_lidar_frames`)."""

TELEMETRY_LOG = LogLayout("Telemetry", ("time_ns", "frame_number", "rigid_body_id", "x", "y",
                                        "z", "qx", "qy", "qz", "qw", "mean_error",
                                        "tracking_valid"))
"""``Telemetry_<TS>.csv``: one row per NatNet rigid body and frame (columns our choice)."""

APRILTAG_LOG = LogLayout("apriltag_log", ("time_ns", "tag_id", "x", "y", "z", "roll",
                                          "pitch", "yaw"))
"""``apriltag_log<TS>.csv``: one row per detection: the recovered 6-DoF pose."""


def write_log(path, layout: LogLayout, rows) -> Path:
    """Write rows (dicts keyed by the layout's columns, or sequences in its order) as CSV.

    Raises
    ------
    ProtocolError
        When a row misses a column or has the wrong length.
    """
    path = Path(path)
    lines = [",".join(layout.columns)]
    for number, row in enumerate(rows):
        if isinstance(row, dict):
            missing = [c for c in layout.columns if c not in row]
            if missing:
                raise ProtocolError(f"{layout.name} row {number} misses {missing}")
            values = [row[c] for c in layout.columns]
        else:
            values = list(row)
            if len(values) != len(layout.columns):
                raise ProtocolError(f"{layout.name} row {number} has {len(values)} values, "
                                    f"expected {len(layout.columns)}")
        lines.append(",".join(repr(v) if isinstance(v, float) else str(v) for v in values))
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path


def read_log(path, layout: LogLayout) -> dict[str, np.ndarray]:
    """Read a CSV log of a layout into one float array per column.

    Raises
    ------
    PathError
        When the file is missing, its header lacks a layout column, or a value is not a
        number.
    """
    path = Path(path)
    if not path.is_file():
        raise PathError(f"log not found: {path}")
    with path.open(newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None:
            raise PathError(f"{path}: empty log")
        header = [h.strip() for h in header]
        missing = [c for c in layout.columns if c not in header]
        if missing:
            raise PathError(f"{path}: not a {layout.name} log (missing columns {missing})")
        index = [header.index(c) for c in layout.columns]
        data = [[] for _ in layout.columns]
        for line_number, row in enumerate(reader, start=2):
            if not row:
                continue
            try:
                for slot, column in zip(data, index, strict=True):
                    slot.append(float(row[column]))
            except (ValueError, IndexError):
                raise PathError(f"{path}:{line_number}: not {len(header)} numbers") from None
    return {c: np.asarray(d, dtype=float) for c, d in zip(layout.columns, data, strict=True)}


def split_lidar_frames(time_ns, gap: float = 0.05) -> list[slice]:
    """Frames of a LiDAR log: the runs of rows between time gaps longer than ``gap`` [s]."""
    t = np.asarray(time_ns, dtype=float) * 1e-9
    if t.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(t) > gap) + 1
    edges = [0, *breaks.tolist(), t.size]
    return [slice(a, b) for a, b in zip(edges, edges[1:], strict=False)]
