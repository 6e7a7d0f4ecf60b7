"""OptiTrack NatNet frame-of-data messages (message id 7), versions 3.x and 4.x (thesis A.2.4).

What is read (all little-endian; "[4.1+]" marks the int32 byte count NatNet 4.1 and later
put after each list's count, which this parser checks against the list it skips):

* header: message id (uint16, 7 = frame of data), payload size in bytes (uint16);
* frame number (int32);
* marker sets: count (int32) [4.1+ size], each a NUL-terminated name, a marker count
  (int32) and that many 3 x float32 positions -- skipped;
* unlabelled ("other") markers: count (int32) [4.1+ size], 3 x float32 each -- skipped;
* rigid bodies: count (int32) [4.1+ size], each: id (int32), position x, y, z (3 x
  float32, m), orientation qx, qy, qz, qw (4 x float32), mean marker error (float32, m),
  parameters (int16; bit 0 = tracking valid).

Skeletons, assets, labelled markers, force plates, devices and the time codes follow the
rigid bodies; this parser stops after the rigid bodies and ignores the rest of the payload
(its poses do not depend on it).  Versions 3.x and 4.x share the rigid-body layout (3.0
moved the per-body marker lists into the data descriptions); 2.x and unknown majors are
rejected.  The layout follows the NatNet SDK's own depacketiser (``NatNetClient.py`` of
SDK 4.x, ``PacketClient.cpp``), as ``docs/protocol.md`` says.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from forceinv.hardware.errors import ProtocolError

__all__ = ["COMMAND_PORT", "DATA_PORT", "MESSAGE_FRAME_OF_DATA", "MULTICAST_ADDRESS",
           "SUPPORTED_MAJORS", "Frame", "RigidBody", "encode_frame", "parse_frame"]

MESSAGE_FRAME_OF_DATA = 7
COMMAND_PORT = 1510
DATA_PORT = 1511
MULTICAST_ADDRESS = "239.255.42.99"
SUPPORTED_MAJORS = (3, 4)

_HEADER = struct.Struct("<HH")
_INT = struct.Struct("<i")
_BODY = struct.Struct("<i3f4ffh")


@dataclass(frozen=True)
class RigidBody:
    """One rigid body of a frame.

    Attributes
    ----------
    id : int
        Motive's streaming id.
    position : tuple of float
        x, y, z [m] in Motive's streaming frame (Y-up or Z-up, as Motive is set).
    orientation : tuple of float
        Unit quaternion qx, qy, qz, qw.
    mean_error : float
        Mean marker error [m].
    tracking_valid : bool
        Bit 0 of the parameters: Motive tracked the body in this frame.
    """

    id: int
    position: tuple
    orientation: tuple
    mean_error: float = 0.0
    tracking_valid: bool = True


@dataclass(frozen=True)
class Frame:
    """The parts of a frame-of-data message this package uses.

    Attributes
    ----------
    frame_number : int
        Motive's frame counter.
    rigid_bodies : tuple of RigidBody
        The rigid bodies in message order.
    """

    frame_number: int
    rigid_bodies: tuple


def _has_sizes(version) -> bool:
    major, minor = version[0], version[1]
    return major > 4 or (major == 4 and minor >= 1)


def _check_version(version) -> tuple[int, int]:
    try:
        major, minor = int(version[0]), int(version[1])
    except (TypeError, ValueError, IndexError):
        raise ProtocolError(f"NatNet version must be (major, minor), got {version!r}") from None
    if major not in SUPPORTED_MAJORS:
        raise ProtocolError(f"unsupported NatNet version {major}.{minor} (this parser reads "
                            "3.x and 4.x)")
    return major, minor


class _Cursor:
    def __init__(self, data: bytes, start: int, end: int):
        self.data, self.offset, self.end = data, start, end

    def take(self, size: int, what: str) -> int:
        if size < 0 or self.offset + size > self.end:
            raise ProtocolError(f"NatNet frame truncated in {what} (needs {size} bytes at "
                                f"offset {self.offset}, payload ends at {self.end})")
        start = self.offset
        self.offset += size
        return start

    def int32(self, what: str) -> int:
        return _INT.unpack_from(self.data, self.take(4, what))[0]

    def count(self, what: str) -> int:
        value = self.int32(what)
        if value < 0:
            raise ProtocolError(f"NatNet {what} is negative ({value})")
        return value

    def name(self, what: str) -> None:
        end = self.data.find(b"\x00", self.offset, self.end)
        if end < 0:
            raise ProtocolError(f"NatNet {what} has no terminating NUL")
        self.offset = end + 1


def parse_frame(data: bytes, version=(4, 1)) -> Frame:
    """Parse one frame-of-data message (header included).

    Parameters
    ----------
    data : bytes
        A datagram from the data port.
    version : tuple of int, optional
        The server's NatNet version (major, minor): 3.x or 4.x.

    Returns
    -------
    Frame
        Frame number and rigid bodies.

    Raises
    ------
    ProtocolError
        For another message id, a size field that disagrees with the datagram, a
        truncated or inconsistent list, or an unsupported version (named in the message).
    """
    major, minor = _check_version(version)
    sizes = _has_sizes((major, minor))
    data = bytes(data)
    if len(data) < _HEADER.size:
        raise ProtocolError(f"NatNet message has {len(data)} bytes, shorter than its header")
    message_id, size = _HEADER.unpack_from(data)
    if message_id != MESSAGE_FRAME_OF_DATA:
        raise ProtocolError(f"NatNet message id {message_id} is not a frame of data (7)")
    if _HEADER.size + size > len(data):
        raise ProtocolError(f"NatNet header says {size} payload bytes, datagram holds "
                            f"{len(data) - _HEADER.size}")
    cursor = _Cursor(data, _HEADER.size, _HEADER.size + size)
    frame_number = cursor.int32("frame number")

    def sized_list(what: str) -> tuple[int, int | None]:
        count = cursor.count(f"{what} count")
        byte_count = cursor.count(f"{what} byte count") if sizes else None
        return count, byte_count

    def check_size(what: str, start: int, byte_count: int | None) -> None:
        if byte_count is not None and cursor.offset - start != byte_count:
            raise ProtocolError(f"NatNet {what} byte count says {byte_count}, the list "
                                f"holds {cursor.offset - start}")

    count, byte_count = sized_list("marker set")
    start = cursor.offset
    for _ in range(count):
        cursor.name("marker set name")
        markers = cursor.count("marker set marker count")
        cursor.take(12 * markers, "marker set markers")
    check_size("marker set", start, byte_count)

    count, byte_count = sized_list("unlabelled marker")
    start = cursor.offset
    cursor.take(12 * count, "unlabelled markers")
    check_size("unlabelled marker", start, byte_count)

    count, byte_count = sized_list("rigid body")
    start = cursor.offset
    bodies = []
    for _ in range(count):
        values = _BODY.unpack_from(data, cursor.take(_BODY.size, "rigid body"))
        bodies.append(RigidBody(id=values[0], position=tuple(values[1:4]),
                                orientation=tuple(values[4:8]), mean_error=values[8],
                                tracking_valid=bool(values[9] & 1)))
    check_size("rigid body", start, byte_count)
    return Frame(frame_number=frame_number, rigid_bodies=tuple(bodies))


def encode_frame(frame_number: int, rigid_bodies, version=(4, 1)) -> bytes:
    """A frame-of-data message that :func:`parse_frame` reads (for the twin and tests).

    No marker sets, no unlabelled markers, the rigid bodies, then empty skeleton,
    labelled-marker, force-plate and device lists ([4.1+] an empty asset list too) and zero
    time codes, so a full NatNet parser reads it as well.

    Parameters
    ----------
    frame_number : int
        Frame counter.
    rigid_bodies : sequence of RigidBody
        The bodies to stream.
    version : tuple of int, optional
        NatNet version to write (3.x or 4.x).

    Returns
    -------
    bytes
        Header and payload.

    Raises
    ------
    ProtocolError
        For an unsupported version or a payload beyond the 16-bit size field.
    """
    major, minor = _check_version(version)
    sizes = _has_sizes((major, minor))

    def sized(count: int, body: bytes) -> bytes:
        return _INT.pack(count) + (_INT.pack(len(body)) if sizes else b"") + body

    bodies = b"".join(
        _BODY.pack(int(b.id), *map(float, b.position), *map(float, b.orientation),
                   float(b.mean_error), 1 if b.tracking_valid else 0)
        for b in rigid_bodies)
    payload = _INT.pack(int(frame_number)) + sized(0, b"") + sized(0, b"")
    payload += sized(len(rigid_bodies), bodies)
    payload += sized(0, b"")  # skeletons
    if sizes:
        payload += sized(0, b"")  # assets
    payload += sized(0, b"") + sized(0, b"") + sized(0, b"")  # labelled, plates, devices
    payload += struct.pack("<IIdQQQ", 0, 0, 0.0, 0, 0, 0)  # timecode, timestamp, hi-res
    if major >= 4:
        payload += struct.pack("<II", 0, 0)  # precision timestamp
    payload += struct.pack("<h", 0)  # parameters
    if len(payload) > 0xFFFF:
        raise ProtocolError(f"NatNet payload of {len(payload)} bytes exceeds the 16-bit size")
    return _HEADER.pack(MESSAGE_FRAME_OF_DATA, len(payload)) + payload
