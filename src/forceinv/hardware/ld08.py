"""The LD08 LiDAR's serial packets and their assembly into scans (thesis A.2.3).

Packet (47 bytes, little-endian): ``0x54``, ``0x2C``, speed (uint16, deg/s), start angle
(uint16, 0.01 deg), 12 x (distance uint16 [mm], confidence uint8), end angle (uint16,
0.01 deg), timestamp (uint16, ms, wraps at 30000 on the sensor), CRC-8 (poly 0x4D, init 0,
MSB first, no xorout) over the first 46 bytes.

Angle convention: the LD08 spins clockwise seen from above and its angles grow clockwise.
The 12 point angles are interpolated from start to end (the end unwrapped past 360 deg when
it is smaller than the start); :class:`LD08Reader` converts them once, at the scan, to ISO
8855: ``iso = -radians(ld08_angle)`` wrapped to (-pi, pi].
"""

from __future__ import annotations

import math
import struct
import time as _time
from dataclasses import dataclass, field

import numpy as np

from forceinv.hardware.crc import crc8_ld08
from forceinv.hardware.errors import ProtocolError
from forceinv.hardware.scan import Scan

__all__ = ["HEADER", "PACKET_SIZE", "POINTS_PER_PACKET", "LD08Reader", "LD08Settings",
           "Packet", "decode_packet", "encode_packet", "iso_angle", "point_angles"]

HEADER = b"\x54\x2c"
"""The two bytes that start every packet (start byte and the 'version/length' byte)."""

POINTS_PER_PACKET = 12
PACKET_SIZE = 47

_LAYOUT = struct.Struct("<BBHH" + "HB" * POINTS_PER_PACKET + "HHB")


@dataclass(frozen=True)
class Packet:
    """One decoded LD08 packet.

    Attributes
    ----------
    speed : float
        Rotation speed [deg/s].
    start_angle, end_angle : float
        Angles of the first and last point [deg], the sensor's clockwise convention.
    timestamp_ms : int
        The sensor's time stamp [ms].
    distances_mm : numpy.ndarray
        (12,) distances [mm]; 0 means no return.
    confidences : numpy.ndarray
        (12,) confidence (intensity) bytes.
    """

    speed: float
    start_angle: float
    end_angle: float
    timestamp_ms: int
    distances_mm: np.ndarray
    confidences: np.ndarray


def encode_packet(speed, start_angle, end_angle, timestamp_ms, distances_mm,
                  confidences) -> bytes:
    """The 47 bytes of one packet (for the twin and tests).

    Parameters
    ----------
    speed : float
        Rotation speed [deg/s], rounded to an integer in [0, 65535].
    start_angle, end_angle : float
        Angles [deg] in [0, 360), stored in 0.01 deg.
    timestamp_ms : int
        Time stamp [ms], stored modulo 65536.
    distances_mm : sequence of int
        12 distances [mm] in [0, 65535].
    confidences : sequence of int
        12 confidence bytes in [0, 255].

    Returns
    -------
    bytes
        The packet, CRC included.

    Raises
    ------
    ProtocolError
        For a value outside its field.
    """
    distances = [int(round(d)) for d in distances_mm]
    confs = [int(round(c)) for c in confidences]
    if len(distances) != POINTS_PER_PACKET or len(confs) != POINTS_PER_PACKET:
        raise ProtocolError(f"an LD08 packet holds {POINTS_PER_PACKET} points, got "
                            f"{len(distances)} distances and {len(confs)} confidences")
    angles = [int(round(float(angle) * 100.0)) % 36000 for angle in (start_angle, end_angle)]
    speed_int = int(round(float(speed)))
    if not 0 <= speed_int <= 0xFFFF:
        raise ProtocolError(f"LD08 speed {speed} deg/s is outside [0, 65535]")
    if any(not 0 <= d <= 0xFFFF for d in distances):
        raise ProtocolError("LD08 distances must lie in [0, 65535] mm")
    if any(not 0 <= c <= 0xFF for c in confs):
        raise ProtocolError("LD08 confidences must lie in [0, 255]")
    points = [v for pair in zip(distances, confs, strict=True) for v in pair]
    body = _LAYOUT.pack(0x54, 0x2C, speed_int, angles[0], *points, angles[1],
                        int(timestamp_ms) & 0xFFFF, 0)[:-1]
    return body + bytes([crc8_ld08(body)])


def decode_packet(data: bytes) -> Packet:
    """Check and decode one 47-byte packet.

    Parameters
    ----------
    data : bytes
        Exactly one packet.

    Returns
    -------
    Packet
        The decoded packet.

    Raises
    ------
    ProtocolError
        For a wrong length, header, CRC, or an angle field at or beyond 360 deg.
    """
    data = bytes(data)
    if len(data) != PACKET_SIZE:
        raise ProtocolError(f"LD08 packet has {len(data)} bytes, expected {PACKET_SIZE}")
    if data[:2] != HEADER:
        raise ProtocolError(f"LD08 packet header is {data[:2].hex()}, expected 542c")
    computed = crc8_ld08(data[:-1])
    if computed != data[-1]:
        raise ProtocolError(f"LD08 CRC mismatch: packet says 0x{data[-1]:02X}, "
                            f"bytes give 0x{computed:02X}")
    fields = _LAYOUT.unpack(data)
    start, end = fields[3], fields[4 + 2 * POINTS_PER_PACKET]
    if start >= 36000 or end >= 36000:
        raise ProtocolError(f"LD08 angle field beyond 360 deg (start {start / 100} deg, "
                            f"end {end / 100} deg)")
    points = fields[4:4 + 2 * POINTS_PER_PACKET]
    distances = np.array(points[0::2], dtype=np.int64)
    confidences = np.array(points[1::2], dtype=np.int64)
    distances.setflags(write=False)
    confidences.setflags(write=False)
    return Packet(speed=float(fields[2]), start_angle=start / 100.0, end_angle=end / 100.0,
                  timestamp_ms=int(fields[-2]), distances_mm=distances,
                  confidences=confidences)


def point_angles(packet: Packet) -> np.ndarray:
    """(12,) angles of a packet's points [deg, clockwise, sensor convention], unwrapped.

    Linear interpolation from the start to the end angle; an end angle smaller than the
    start means the packet crossed 360 deg, and the end is taken as ``end + 360``.  The
    result may exceed 360 (reduce modulo 360 for the sensor's angle).
    """
    start, end = packet.start_angle, packet.end_angle
    if end < start:
        end += 360.0
    return start + (end - start) * np.arange(POINTS_PER_PACKET) / (POINTS_PER_PACKET - 1)


def iso_angle(ld08_degrees):
    """LD08 angles [deg, clockwise] -> ISO 8855 angles [rad, counter-clockwise] in (-pi, pi]."""
    radians = -np.radians(np.asarray(ld08_degrees, dtype=float))
    wrapped = np.pi - np.mod(np.pi - radians, 2.0 * np.pi)  # (-pi, pi]
    return wrapped


_WAIT = object()


def _overlapping_packet(buffer: bytearray, position: int):
    """A valid packet that starts inside the valid candidate at ``position`` and is the
    better explanation of the bytes, its offset; None; or _WAIT for more bytes.

    A CRC-8 passes random bytes one time in 256, so garbage that holds a header can look
    like a packet and swallow the start of a real one.  When a second header inside the
    candidate also starts a valid packet, the one followed by another header wins (a
    continuous stream); on a tie, the later one (garbage precedes packets, not the reverse).
    """
    end = position + PACKET_SIZE
    last = end + 1  # a header may start at the candidate's last byte
    inner = buffer.find(HEADER, position + 1, last)
    while inner >= 0:
        if len(buffer) < inner + PACKET_SIZE + 2:
            return _WAIT
        try:
            decode_packet(buffer[inner:inner + PACKET_SIZE])
        except ProtocolError:
            inner = buffer.find(HEADER, inner + 1, last)
            continue
        here_chained = buffer[end:end + 2] == HEADER
        inner_chained = buffer[inner + PACKET_SIZE:inner + PACKET_SIZE + 2] == HEADER
        if inner_chained or not here_chained:
            return inner
        inner = buffer.find(HEADER, inner + 1, last)
    return None


@dataclass(frozen=True)
class LD08Settings:
    """Filtering of :class:`LD08Reader`'s returns.

    Attributes
    ----------
    min_range : float
        Shortest valid range [m]; nearer returns (including the distance-0 "no return") are
        invalid.
    max_range : float
        Longest valid range [m].
    min_confidence : int
        Lowest confidence byte of a valid return.
    keep_invalid : bool
        True: an invalid return stays in the scan with range NaN (one beam per point);
        False: it is removed.
    """

    min_range: float = 0.02
    max_range: float = 12.0
    min_confidence: int = 10
    keep_invalid: bool = True

    def __post_init__(self):
        if not (math.isfinite(self.min_range) and math.isfinite(self.max_range)
                and 0.0 <= self.min_range < self.max_range):
            raise ProtocolError(f"LD08 range limits need 0 <= min_range < max_range, got "
                                f"{self.min_range} and {self.max_range}")
        if not 0 <= int(self.min_confidence) <= 255:
            raise ProtocolError(f"LD08 min_confidence {self.min_confidence} is outside "
                                "[0, 255]")


@dataclass
class _Revolution:
    time: float
    angles: list = field(default_factory=list)
    distances: list = field(default_factory=list)
    confidences: list = field(default_factory=list)
    speeds: list = field(default_factory=list)


class LD08Reader:
    """LD08 byte stream -> packets -> full revolutions -> :class:`Scan` objects.

    Feed bytes in any chunking with :meth:`feed`.  The reader searches the header
    ``54 2C``, checks the CRC of the 47 bytes there and, when it fails, moves on by one byte
    only, so a valid packet that follows garbage (or a corrupt packet) is never lost; when
    garbage happens to pass the CRC-8 and overlaps a real packet, the packet that chains
    with the next header is kept.  A packet with a header inside it is held back until two
    bytes past the inner candidate have arrived.  Point
    angles are interpolated per packet; a revolution closes when the sensor's angle wraps
    past 360 deg, and the points past the wrap begin the next one.  The first, partial
    revolution (the reader started mid-turn) is dropped, and so is a revolution with no
    beam left after filtering (counted in ``empty_scans``).  Each scan's ``offsets`` are
    the beams' delays after its first beam, from the angle swept and the packets' rotation
    speed (None when a packet reports no rotation), for de-skewing odometry.

    Parameters
    ----------
    settings : LD08Settings, optional
        Range and confidence filtering (defaults: :class:`LD08Settings`).

    Attributes
    ----------
    packets, crc_failures, bytes_skipped, scans, empty_scans : int
        Counters: valid packets, header candidates with a bad CRC (or angle field), bytes
        discarded while resynchronising, scans emitted, revolutions dropped as empty.
    """

    def __init__(self, settings: LD08Settings | None = None):
        self.settings = settings if settings is not None else LD08Settings()
        self._buffer = bytearray()
        self._revolution: _Revolution | None = None
        self._started = False
        self._last_angle: float | None = None
        self.packets = 0
        self.crc_failures = 0
        self.bytes_skipped = 0
        self.scans = 0
        self.empty_scans = 0

    def read_packets(self, data: bytes) -> list[Packet]:
        """Append bytes and return the complete, valid packets now found (resynchronising)."""
        buffer = self._buffer
        buffer.extend(data)
        packets = []
        position = 0
        while True:
            index = buffer.find(HEADER, position)
            if index < 0:
                keep = 1 if buffer.endswith(b"\x54") else 0
                self.bytes_skipped += len(buffer) - position - keep
                position = len(buffer) - keep
                break
            self.bytes_skipped += index - position
            position = index
            if len(buffer) - position < PACKET_SIZE:
                break
            try:
                packet = decode_packet(buffer[position:position + PACKET_SIZE])
            except ProtocolError:
                self.crc_failures += 1
                self.bytes_skipped += 1
                position += 1
                continue
            rival = _overlapping_packet(buffer, position)
            if rival is _WAIT:
                break
            if rival is not None:  # the candidate here was garbage that passed the CRC-8
                self.bytes_skipped += rival - position
                position = rival
                continue
            packets.append(packet)
            self.packets += 1
            position += PACKET_SIZE
        del buffer[:position]
        return packets

    def add_packet(self, packet: Packet, time: float | None = None) -> list[Scan]:
        """Add one packet's points; return the scans it completes (zero or one)."""
        now = _time.monotonic() if time is None else float(time)
        angles = np.mod(point_angles(packet), 360.0)
        scans = []
        for angle, distance, confidence in zip(angles, packet.distances_mm,
                                               packet.confidences, strict=True):
            if self._last_angle is not None and angle < self._last_angle - 180.0:
                # wrapped past 360 deg: the revolution in progress is complete
                if self._revolution is not None and self._started:
                    scan = self._finish(self._revolution)
                    if scan is not None:
                        scans.append(scan)
                self._started = True
                self._revolution = _Revolution(time=now)
            if self._revolution is None:
                self._revolution = _Revolution(time=now)
            self._revolution.angles.append(angle)
            self._revolution.distances.append(int(distance))
            self._revolution.confidences.append(int(confidence))
            self._revolution.speeds.append(float(packet.speed))
            self._last_angle = angle
        return scans

    def feed(self, data: bytes, time: float | None = None) -> list[Scan]:
        """Append bytes; return the scans completed by them.

        Parameters
        ----------
        data : bytes
            The next bytes from the serial port (any chunking).
        time : float, optional
            Host time of their arrival [s] (default ``time.monotonic()``).

        Returns
        -------
        list of Scan
            The revolutions completed by these bytes, oldest first.
        """
        now = _time.monotonic() if time is None else float(time)
        scans = []
        for packet in self.read_packets(data):
            scans.extend(self.add_packet(packet, now))
        return scans

    def _finish(self, revolution: _Revolution) -> Scan | None:
        settings = self.settings
        swept = np.asarray(revolution.angles, dtype=float)  # clockwise, ascending in a turn
        speeds = np.asarray(revolution.speeds, dtype=float)
        offsets = (np.maximum(swept - swept[0], 0.0) / speeds if np.all(speeds > 0.0)
                   else None)
        angles = iso_angle(revolution.angles)
        ranges = np.asarray(revolution.distances, dtype=float) / 1000.0
        confidences = np.asarray(revolution.confidences, dtype=float)
        valid = ((ranges >= settings.min_range) & (ranges <= settings.max_range)
                 & (ranges > 0.0) & (confidences >= settings.min_confidence))
        if settings.keep_invalid:
            ranges = np.where(valid, ranges, np.nan)
        else:
            angles, ranges, confidences = angles[valid], ranges[valid], confidences[valid]
            offsets = None if offsets is None else offsets[valid]
        if angles.size == 0:
            self.empty_scans += 1
            return None
        order = np.argsort(angles, kind="stable")
        self.scans += 1
        return Scan(time=revolution.time, angles=angles[order], ranges=ranges[order],
                    intensities=confidences[order],
                    offsets=None if offsets is None else offsets[order])
