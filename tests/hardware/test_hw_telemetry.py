"""CRC known answers, the telemetry codec, and its error detection (every 1-, 2-, 3-bit
corruption and every burst of up to 16 bits, by syndromes and on real packets)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from forceinv.hardware import ProtocolError, crc, telemetry
from forceinv.hardware.crc import crc8_ld08, crc16_ccitt_false

VALUES = [0.1, -0.2, 9.81, 0.01, 0.02, -0.03, 0.0, 0.0, 9.81, 0.0, 0.0, 0.5, 0.25, -0.5,
          0.01, math.nan, math.nan, math.nan, 1.5708, 42.0, 12.5]
BITS = 8 * telemetry.PACKET_SIZE  # 688


def bitwise_crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE the slow way (no table), to check the table."""
    value = 0xFFFF
    for byte in data:
        value ^= byte << 8
        for _ in range(8):
            value = ((value << 1) ^ 0x1021) if value & 0x8000 else value << 1
            value &= 0xFFFF
    return value


def bitwise_crc8(data: bytes) -> int:
    value = 0
    for byte in data:
        value ^= byte
        for _ in range(8):
            value = ((value << 1) ^ 0x4D) if value & 0x80 else value << 1
            value &= 0xFF
    return value


def test_crc_known_answers():
    assert crc16_ccitt_false(b"123456789") == 0x29B1  # the variant's check value
    assert crc16_ccitt_false(b"") == 0xFFFF
    assert crc8_ld08(b"") == 0
    assert crc.CRC8_TABLE[1] == 0x4D and crc.CRC16_TABLE[1] == 0x1021


@given(st.binary(max_size=200))
def test_tables_agree_with_the_bitwise_definitions(data):
    assert crc16_ccitt_false(data) == bitwise_crc16(data)
    assert crc8_ld08(data) == bitwise_crc8(data)
    half = len(data) // 2
    assert crc16_ccitt_false(data[half:], crc16_ccitt_false(data[:half])) == \
        crc16_ccitt_false(data)


def test_packet_layout_and_round_trip():
    packet = telemetry.encode(VALUES)
    assert len(packet) == 86
    assert struct.unpack("<21f", packet[:84])[20] == 12.5
    assert struct.unpack(">H", packet[84:])[0] == crc16_ccitt_false(packet[:84])
    decoded = telemetry.decode(packet)
    assert decoded.seq == 42 and decoded.time == 12.5 and decoded.dt == pytest.approx(0.01)
    np.testing.assert_allclose(decoded.front_accel, [0.1, -0.2, 9.81], rtol=1e-6)
    np.testing.assert_allclose(decoded.rear_gyro, [0.0, 0.0, 0.5])
    assert decoded.steering == 0.25 and decoded.throttle == -0.5
    assert np.all(np.isnan(decoded.magnetometer))
    assert decoded.yaw == pytest.approx(1.5708, rel=1e-6)
    assert len(decoded.values) == 21
    assert telemetry.encode(decoded.values) == packet  # float32 values re-encode exactly


def test_decode_says_what_is_wrong():
    packet = telemetry.encode(VALUES)
    with pytest.raises(ProtocolError, match="85 bytes, expected 86"):
        telemetry.decode(packet[:-1])
    corrupt = bytearray(packet)
    corrupt[3] ^= 0x10
    with pytest.raises(ProtocolError, match="CRC mismatch"):
        telemetry.decode(bytes(corrupt))
    with pytest.raises(ProtocolError, match="21 values"):
        telemetry.encode(VALUES[:20])
    assert isinstance(ProtocolError("x"), ValueError)


@given(st.binary(max_size=200))
def test_random_bytes_only_raise_protocol_error(data):
    try:
        decoded = telemetry.decode(data)
    except ProtocolError:
        return
    assert telemetry.encode(decoded.values)[84:] == data[84:]  # accepted only with its CRC


@given(st.lists(st.floats(width=32), min_size=21, max_size=21),
       st.integers(0, BITS - 1))
def test_every_float32_packet_round_trips_and_a_flipped_bit_is_caught(values, bit):
    packet = telemetry.encode(values)
    decoded = telemetry.decode(packet)
    assert telemetry.encode(decoded.values) == packet
    corrupt = bytearray(packet)
    corrupt[bit // 8] ^= 0x80 >> (bit % 8)
    with pytest.raises(ProtocolError):
        telemetry.decode(bytes(corrupt))


# --- exhaustive error detection ----------------------------------------------------------
# Bit k of the packet is byte k // 8, bit 7 - k % 8 (MSB first, the CRC's own order).  The
# CRC is affine: a corruption e escapes detection iff the XOR of the "syndromes" of its bits
# is zero, where a data bit's syndrome is the CRC (init 0) of that single bit and a CRC-field
# bit's syndrome is the bit it flips in the 16-bit CRC value (stored high byte first).

def syndromes() -> np.ndarray:
    result = np.zeros(BITS, dtype=np.int64)
    for k in range(BITS):
        byte, mask = k // 8, 0x80 >> (k % 8)
        if byte < 84:
            error = bytearray(84)
            error[byte] = mask
            result[k] = crc16_ccitt_false(bytes(error), 0)
        else:
            result[k] = mask << (8 * (85 - byte))
    return result


def batch_crc16(bodies: np.ndarray) -> np.ndarray:
    """CRC-16/CCITT-FALSE of many 84-byte bodies at once (numpy, table-driven)."""
    table = np.asarray(crc.CRC16_TABLE, dtype=np.int64)
    value = np.full(bodies.shape[0], 0xFFFF, dtype=np.int64)
    for column in range(bodies.shape[1]):
        value = ((value << 8) & 0xFFFF) ^ table[((value >> 8) ^ bodies[:, column]) & 0xFF]
    return value


def burst_syndromes(s: np.ndarray, start: int) -> np.ndarray:
    """Syndromes of every pattern on bits start .. start+15 (index = the pattern's bits)."""
    table = np.zeros(1, dtype=np.int64)
    for offset in range(min(16, BITS - start)):
        table = np.concatenate([table, table ^ s[start + offset]])
    return table


def test_every_one_and_two_bit_corruption_is_detected():
    s = syndromes()
    assert np.all(s != 0)  # every single-bit error
    assert np.unique(s).size == BITS  # s_i ^ s_j != 0 for every pair: every 2-bit error
    # the same on real packets: all 688 single flips and all 236 328 pairs
    packet = np.frombuffer(telemetry.encode(VALUES), dtype=np.uint8).astype(np.int64)
    i, j = np.triu_indices(BITS, 1)
    for flips in ([np.arange(BITS)], [i, j]):
        corrupt = np.repeat(packet[None, :], flips[0].size, axis=0)
        rows = np.arange(flips[0].size)
        for k in flips:
            corrupt[rows, k // 8] ^= 0x80 >> (k % 8)
        stored = (corrupt[:, 84] << 8) | corrupt[:, 85]
        assert not np.any(batch_crc16(corrupt[:, :84]) == stored)


def test_every_three_bit_corruption_is_detected():
    """All C(688, 3) ~ 54 million triples, by syndromes, and 200 000 random triples on
    real packets.

    Exhaustive by syndromes: a triple (i, j, k) escapes iff s_i ^ s_j == s_k; a lookup table
    of the 688 syndromes answers that for all 236 328 pairs at once.  This is the known
    result that the CCITT polynomial 0x1021 = (x + 1) p(x) has Hamming distance 4 for
    codewords up to 32 767 bits (32 751 data bits; Koopman & Chakravarty, "Cyclic
    Redundancy Code (CRC) Polynomial Selection for Embedded Networks", DSN 2004), far above
    the packet's 688 bits.
    """
    s = syndromes()
    lookup = np.zeros(1 << 16, dtype=bool)
    lookup[s] = True
    i, j = np.triu_indices(BITS, 1)
    assert not np.any(lookup[s[i] ^ s[j]])
    rng = np.random.default_rng(15)
    draws = rng.integers(0, BITS, size=(210_000, 3))
    distinct = (draws[:, 0] != draws[:, 1]) & (draws[:, 1] != draws[:, 2]) & \
        (draws[:, 0] != draws[:, 2])
    triples = draws[distinct][:200_000]
    assert triples.shape[0] == 200_000
    packet = np.frombuffer(telemetry.encode(VALUES), dtype=np.uint8).astype(np.int64)
    corrupt = np.repeat(packet[None, :], triples.shape[0], axis=0)
    rows = np.arange(triples.shape[0])
    for column in range(3):
        k = triples[:, column]
        corrupt[rows, k // 8] ^= 0x80 >> (k % 8)
    stored = (corrupt[:, 84] << 8) | corrupt[:, 85]
    assert not np.any(batch_crc16(corrupt[:, :84]) == stored)


def undetected_bursts(s: np.ndarray, starts) -> int:
    """How many bursts of up to 16 bits (first and last bit flipped, any bits between)
    starting at ``starts`` leave the syndrome zero, i.e. escape the CRC."""
    patterns = np.arange(1 << 16)
    escaped = 0
    for start in starts:
        table = burst_syndromes(s, start)
        first_set = (patterns[: table.size] & 1) == 1
        escaped += int(np.sum((table == 0) & first_set))
    return escaped


def test_every_burst_of_up_to_16_bits_is_detected():
    """Every burst of length 1 to 16 anywhere in the 86 bytes (data, CRC field, and the
    bursts straddling the two): about 22 million bursts, none escapes."""
    assert undetected_bursts(syndromes(), range(BITS)) == 0


def test_a_crc_stored_low_byte_first_would_let_bursts_across_the_boundary_escape():
    """Why the CRC is stored high byte first: the polynomial's burst guarantee holds for
    the codeword in the CRC's own bit order.  Stored low byte first, the check bits are
    permuted and bursts that straddle byte 83 / byte 84 escape (docs/protocol.md)."""
    s = syndromes()
    low_first = s.copy()
    for k in range(84 * 8, BITS):
        byte, mask = k // 8, 0x80 >> (k % 8)
        low_first[k] = mask << (8 * (byte - 84))
    assert undetected_bursts(low_first, range(84 * 8 - 15, 84 * 8)) > 0
    assert undetected_bursts(s, range(84 * 8 - 15, 84 * 8)) == 0
