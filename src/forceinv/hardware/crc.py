"""The two checksums of the hardware protocols, table-driven.

* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0) protects the
  telemetry packet; its check value (the CRC of ASCII ``"123456789"``) is 0x29B1.
* The LD08 LiDAR's CRC-8 (poly 0x4D, init 0, MSB first, no reflection, xorout 0) protects
  each 47-byte LiDAR packet (over its first 46 bytes).
"""

from __future__ import annotations

__all__ = ["crc16_ccitt_false", "crc8_ld08", "CRC16_TABLE", "CRC8_TABLE"]


def _table16(poly: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ poly) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
        table.append(crc)
    return tuple(table)


def _table8(poly: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) if crc & 0x80 else (crc << 1)
            crc &= 0xFF
        table.append(crc)
    return tuple(table)


CRC16_TABLE = _table16(0x1021)
"""The 256-entry table of CRC-16/CCITT (poly 0x1021, MSB first)."""

CRC8_TABLE = _table8(0x4D)
"""The 256-entry table of the LD08 CRC-8 (poly 0x4D, MSB first)."""


def crc16_ccitt_false(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE of ``data``.

    Parameters
    ----------
    data : bytes
        The bytes to check (any bytes-like object).
    crc : int, optional
        Start value (0xFFFF, the variant's init); pass a previous result to continue a CRC
        over several chunks.

    Returns
    -------
    int
        The 16-bit CRC (``crc16_ccitt_false(b"123456789") == 0x29B1``).
    """
    table = CRC16_TABLE
    for byte in bytes(data):
        crc = ((crc << 8) & 0xFFFF) ^ table[((crc >> 8) ^ byte) & 0xFF]
    return crc


def crc8_ld08(data: bytes, crc: int = 0) -> int:
    """The LD08 LiDAR's CRC-8 (poly 0x4D, init 0, MSB first, no xorout) of ``data``.

    Parameters
    ----------
    data : bytes
        The bytes to check (for a packet: its first 46 bytes).
    crc : int, optional
        Start value (0, the sensor's init); pass a previous result to continue.

    Returns
    -------
    int
        The 8-bit CRC.
    """
    table = CRC8_TABLE
    for byte in bytes(data):
        crc = table[(crc ^ byte) & 0xFF]
    return crc
