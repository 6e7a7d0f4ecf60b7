"""LD08 packets, the resynchronising reader and scans of a synthetic rotating sensor."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from forceinv.hardware import LD08Reader, LD08Settings, ProtocolError
from forceinv.hardware.crc import crc8_ld08
from forceinv.hardware.ld08 import (
    PACKET_SIZE,
    decode_packet,
    encode_packet,
    iso_angle,
    point_angles,
)

DISTANCES = [1000 + 10 * i for i in range(12)]


def test_packet_fields_and_known_bytes():
    packet = encode_packet(3600, 359.0, 8.9, 1234, DISTANCES, [200] * 12)
    assert len(packet) == PACKET_SIZE == 47
    assert packet[:2] == b"\x54\x2c"
    assert packet[2:4] == (3600).to_bytes(2, "little")
    assert packet[4:6] == (35900).to_bytes(2, "little")
    assert packet[6:9] == bytes([0xE8, 0x03, 200])  # 1000 mm, confidence 200
    assert packet[42:44] == (890).to_bytes(2, "little")
    assert packet[44:46] == (1234).to_bytes(2, "little")
    assert packet[46] == crc8_ld08(packet[:46])
    decoded = decode_packet(packet)
    assert decoded.speed == 3600 and decoded.start_angle == 359.0
    assert decoded.end_angle == 8.9 and decoded.timestamp_ms == 1234
    assert list(decoded.distances_mm) == DISTANCES and list(decoded.confidences) == [200] * 12


def test_point_angles_unwrap_across_360_and_convert_to_iso():
    decoded = decode_packet(encode_packet(3600, 359.0, 8.9, 0, DISTANCES, [200] * 12))
    angles = point_angles(decoded)
    np.testing.assert_allclose(angles, 359.0 + 0.9 * np.arange(12))
    assert np.all(np.diff(angles) > 0)
    # clockwise 90 deg (the sensor's right) is ISO -pi/2; 180 maps to +pi, inside (-pi, pi]
    np.testing.assert_allclose(iso_angle([0.0, 90.0, 270.0, 180.0]),
                               [0.0, -np.pi / 2, np.pi / 2, np.pi])


def test_decode_rejects_length_header_crc_and_angles():
    packet = encode_packet(3600, 10.0, 20.0, 0, DISTANCES, [200] * 12)
    with pytest.raises(ProtocolError, match="46 bytes"):
        decode_packet(packet[:-1])
    with pytest.raises(ProtocolError, match="header"):
        decode_packet(b"\x55" + packet[1:])
    with pytest.raises(ProtocolError, match="CRC"):
        decode_packet(packet[:10] + bytes([packet[10] ^ 1]) + packet[11:])
    body = bytearray(packet[:46])
    body[4:6] = (36000).to_bytes(2, "little")
    with pytest.raises(ProtocolError, match="360"):
        decode_packet(bytes(body) + bytes([crc8_ld08(body)]))


@given(st.binary(max_size=120))
def test_random_bytes_only_raise_protocol_error(data):
    for candidate in (data, b"\x54\x2c" + data[:45]):
        try:
            decode_packet(candidate)
        except ProtocolError:
            continue
        # accepted: only a whole packet with its header and a matching CRC-8
        assert len(candidate) == 47 and candidate[:2] == b"\x54\x2c"
        assert crc8_ld08(candidate[:46]) == candidate[46]


def rotating_stream(packets: int, step: float = 0.8, start: float = 0.0):
    """Packets of a sensor turning at 12 * step deg per packet; distance encodes the index."""
    out = []
    for k in range(packets):
        first = (start + k * 12 * step) % 360.0
        last = (first + 11 * step) % 360.0
        out.append(encode_packet(3600, first, last, (k * 3) % 30000,
                                 [500 + (k * 12 + i) % 4000 for i in range(12)], [100] * 12))
    return out


@given(st.lists(st.binary(max_size=60), min_size=30, max_size=30), st.integers(1, 97),
       st.data())
def test_garbage_between_packets_loses_no_packet(garbage, chunk, data):
    packets = rotating_stream(30)
    pieces = []
    for packet, junk in zip(packets, garbage, strict=True):
        if data.draw(st.booleans()):  # a corrupt copy: a header whose CRC fails
            broken = bytearray(packet)
            broken[data.draw(st.integers(2, 46))] ^= 0xFF
            junk = junk + bytes(broken[: data.draw(st.integers(2, 47))])
        pieces += [junk, packet]
    # the sensor keeps streaming: one more packet lets the reader settle the last one
    stream = b"".join(pieces) + rotating_stream(31)[-1]
    reader = LD08Reader()
    found = []
    for offset in range(0, len(stream), chunk):
        found += reader.read_packets(stream[offset:offset + chunk])
    expected = [decode_packet(p) for p in packets]
    # every real packet comes out, in order; garbage could only add a (CRC-valid) extra
    keys = [(p.start_angle, tuple(p.distances_mm)) for p in found]
    wanted = [(p.start_angle, tuple(p.distances_mm)) for p in expected]
    iterator = iter(keys)
    assert all(any(key == want for key in iterator) for want in wanted)


def test_reader_builds_full_revolutions_of_a_rotating_sensor():
    step = 0.8  # 450 points per revolution, 37.5 packets
    packets = rotating_stream(160, step=step, start=123.4)
    reader = LD08Reader()
    scans = []
    for k, packet in enumerate(packets):
        scans += reader.feed(packet, time=0.01 * k)
    # the first (partial) revolution is dropped; each later one is complete
    assert len(scans) >= 3
    for scan in scans:
        assert scan.angles.size == pytest.approx(450, abs=12)
        assert np.all(np.diff(scan.angles) >= 0)
        assert np.all((scan.angles > -np.pi) & (scan.angles <= np.pi))
        assert scan.angles[-1] - scan.angles[0] > 2 * np.pi - 2 * np.radians(step) - 1e-9
        assert np.all(np.isfinite(scan.ranges)) and np.all(scan.intensities == 100)
        # beam delays from the sweep at 3600 deg/s: 0 for the first beam, ~0.1 s for the last
        assert scan.offsets.min() == 0.0
        assert scan.offsets.max() == pytest.approx((360.0 - step) / 3600.0, abs=2 * step / 3600)
        # the LD08 turns clockwise: later beams have smaller ISO angles (away from the wrap)
        later = np.argsort(scan.offsets)
        assert np.mean(np.diff(scan.angles[later]) < 0) > 0.99
    assert [s.time for s in scans] == sorted(s.time for s in scans)
    assert reader.scans == len(scans) and reader.crc_failures == 0


def test_invalid_returns_are_nan_or_removed():
    packet = encode_packet(3600, 350.0, 358.8, 0, [0, 5, 1000, 13000] + [2000] * 8,
                           [200, 200, 3, 200] + [200] * 8)
    wrap = encode_packet(3600, 359.6, 8.4, 0, [1500] * 12, [200] * 12)
    for keep in (True, False):
        reader = LD08Reader(LD08Settings(min_range=0.02, max_range=12.0, min_confidence=10,
                                         keep_invalid=keep))
        reader.feed(wrap, 0.0)  # starts the first full revolution at the wrap
        reader.feed(packet, 0.1)
        (scan,) = reader.feed(wrap, 0.2)
        ranges = scan.ranges
        if keep:
            assert np.isnan(ranges).sum() == 4  # distance 0, too near, low confidence, too far
        else:
            assert not np.isnan(ranges).any() and ranges.size == scan.angles.size
    with pytest.raises(ProtocolError):
        LD08Settings(min_range=2.0, max_range=1.0)


def test_a_revolution_with_no_valid_beam_is_dropped_and_counted():
    blind = encode_packet(3600, 350.0, 358.8, 0, [0] * 12, [200] * 12)
    wrap = encode_packet(3600, 359.6, 8.4, 0, [0] * 12, [200] * 12)
    reader = LD08Reader(LD08Settings(keep_invalid=False))
    reader.feed(wrap, 0.0)
    reader.feed(blind, 0.1)
    assert reader.feed(wrap, 0.2) == []
    assert reader.empty_scans == 1 and reader.scans == 0
