"""The car's telemetry packet: 21 little-endian float32 and a CRC-16, 86 bytes (thesis A.2.1).

Layout (index: content [unit]):

====== ===================================================
0-2    front IMU acceleration a_x, a_y, a_z [m/s^2]
3-5    front IMU angular rate g_x, g_y, g_z [rad/s]
6-8    rear IMU acceleration [m/s^2]
9-11   rear IMU angular rate [rad/s]
12     steering command, normalised [-1, 1]
13     throttle command, normalised [-1, 1]
14     integration step dt [s]
15-17  magnetometer m_x, m_y, m_z [uT] (NaN when not fitted)
18     fused yaw [rad]
19     sequence number (a float32: exact up to 2**24)
20     firmware time [s]
====== ===================================================

The 84 float bytes are followed by their CRC-16/CCITT-FALSE
(:func:`forceinv.hardware.crc.crc16_ccitt_false`), high byte first: the CRC's own bit
order, in which every burst error of up to 16 bits is detected (stored low byte first, some
bursts straddling the data and the CRC would escape).  ``docs/protocol.md`` gives the byte
offsets and a worked example.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from forceinv.hardware.crc import crc16_ccitt_false
from forceinv.hardware.errors import ProtocolError

__all__ = ["FIELDS", "N_VALUES", "PACKET_SIZE", "Telemetry", "decode", "encode"]

N_VALUES = 21
"""Number of float32 values in a packet."""

PACKET_SIZE = 4 * N_VALUES + 2
"""Bytes in a packet: 84 float bytes and the 2-byte CRC."""

FIELDS = (
    ("front_accel", 0, 3), ("front_gyro", 3, 6), ("rear_accel", 6, 9), ("rear_gyro", 9, 12),
    ("steering", 12, None), ("throttle", 13, None), ("dt", 14, None),
    ("magnetometer", 15, 18), ("yaw", 18, None), ("seq", 19, None), ("time", 20, None),
)
"""(name, first index, end index or None for a scalar) of every :class:`Telemetry` field."""

_FLOATS = struct.Struct("<21f")
_CRC = struct.Struct(">H")


@dataclass(frozen=True)
class Telemetry:
    """One decoded telemetry packet (fields as in the module's layout table).

    Attributes
    ----------
    front_accel, front_gyro, rear_accel, rear_gyro : numpy.ndarray
        (3,) IMU readings [m/s^2] and [rad/s].
    steering, throttle : float
        Commands normalised to [-1, 1].
    dt : float
        Integration step [s].
    magnetometer : numpy.ndarray
        (3,) field [uT], NaN when not fitted.
    yaw : float
        Fused yaw [rad].
    seq : int
        Sequence number.
    time : float
        Firmware time [s].
    values : tuple of float
        The 21 float32 values in packet order.
    """

    front_accel: np.ndarray
    front_gyro: np.ndarray
    rear_accel: np.ndarray
    rear_gyro: np.ndarray
    steering: float
    throttle: float
    dt: float
    magnetometer: np.ndarray
    yaw: float
    seq: int
    time: float
    values: tuple

    @classmethod
    def from_values(cls, values) -> Telemetry:
        """Build a packet's fields from its 21 values (in packet order)."""
        values = tuple(float(v) for v in values)
        if len(values) != N_VALUES:
            raise ProtocolError(f"telemetry needs {N_VALUES} values, got {len(values)}")
        fields = {}
        for name, start, end in FIELDS:
            if end is None:
                fields[name] = values[start]
            else:
                array = np.array(values[start:end])
                array.setflags(write=False)
                fields[name] = array
        seq = fields["seq"]
        fields["seq"] = int(seq) if np.isfinite(seq) else -1
        return cls(values=values, **fields)


def encode(values) -> bytes:
    """The 86-byte packet of 21 values.

    Parameters
    ----------
    values : sequence of float
        The 21 values in packet order (rounded to float32).

    Returns
    -------
    bytes
        84 little-endian float32 bytes and their CRC-16/CCITT-FALSE, high byte first.

    Raises
    ------
    ProtocolError
        When ``values`` does not hold exactly 21 numbers.
    """
    try:
        floats = [float(v) for v in values]
    except (TypeError, ValueError) as exc:
        raise ProtocolError(f"telemetry values must be numbers ({exc})") from None
    if len(floats) != N_VALUES:
        raise ProtocolError(f"telemetry needs {N_VALUES} values, got {len(floats)}")
    try:
        body = _FLOATS.pack(*floats)
    except OverflowError:
        # beyond the float32 range: store as infinities, as a float32 cast would
        body = np.asarray(floats, dtype="<f4").tobytes()
    return body + _CRC.pack(crc16_ccitt_false(body))


def decode(data: bytes) -> Telemetry:
    """Check and decode one 86-byte packet.

    Parameters
    ----------
    data : bytes
        A received datagram.

    Returns
    -------
    Telemetry
        The decoded packet.

    Raises
    ------
    ProtocolError
        For a length other than 86 bytes or a CRC mismatch (the message says which).
    """
    data = bytes(data)
    if len(data) != PACKET_SIZE:
        raise ProtocolError(f"telemetry packet has {len(data)} bytes, expected {PACKET_SIZE}")
    body = data[:-2]
    (received,) = _CRC.unpack(data[-2:])
    computed = crc16_ccitt_false(body)
    if received != computed:
        raise ProtocolError(f"telemetry CRC mismatch: packet says 0x{received:04X}, "
                            f"bytes give 0x{computed:04X}")
    return Telemetry.from_values(_FLOATS.unpack(body))
