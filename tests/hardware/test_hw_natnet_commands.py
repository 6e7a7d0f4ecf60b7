"""NatNet frames, the command line and datagram formats, PWM maps and the thesis' lines."""

from __future__ import annotations

import hashlib
import hmac
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from forceinv.errors import ParameterError, PathError
from forceinv.hardware import ProtocolError, PwmMap, lines
from forceinv.hardware.commands import (
    format_command,
    format_plain_datagram,
    load_key,
    parse_command_line,
    parse_plain_datagram,
    sign_datagram,
    verify_datagram,
)
from forceinv.hardware.natnet import RigidBody, encode_frame, parse_frame

BODIES = [RigidBody(1, (1.0, 2.0, 0.1), (0.0, 0.0, 0.0, 1.0), 0.0005, True),
          RigidBody(42, (-3.0, 0.5, 0.0), (0.0, 0.0, 0.70710677, 0.70710677), 0.001, False)]


def hand_built_frame_3_1() -> bytes:
    """A NatNet 3.1 frame built field by field: one marker set, two unlabelled markers."""
    payload = struct.pack("<i", 7)  # frame number
    payload += struct.pack("<i", 1) + b"car\x00" + struct.pack("<i", 2) + bytes(24)
    payload += struct.pack("<i", 2) + bytes(24)
    payload += struct.pack("<i", 1) + struct.pack("<i3f4ffh", 5, 1.0, 2.0, 3.0, 0.0, 0.0,
                                                   0.0, 1.0, 0.002, 1)
    payload += b"\xaa" * 40  # skeletons, labelled markers, ... (not read)
    return struct.pack("<HH", 7, len(payload)) + payload


def test_natnet_round_trip_for_3x_and_4x():
    for version in ((3, 0), (3, 1), (4, 0), (4, 1), (4, 2)):
        frame = parse_frame(encode_frame(100, BODIES, version), version)
        assert frame.frame_number == 100
        assert [b.id for b in frame.rigid_bodies] == [1, 42]
        assert frame.rigid_bodies[0].position == pytest.approx((1.0, 2.0, 0.1))
        assert frame.rigid_bodies[1].orientation == pytest.approx(BODIES[1].orientation)
        assert [b.tracking_valid for b in frame.rigid_bodies] == [True, False]
        assert frame.rigid_bodies[1].mean_error == pytest.approx(0.001)


def test_natnet_reads_a_hand_built_3_1_frame_skipping_markers():
    frame = parse_frame(hand_built_frame_3_1(), (3, 1))
    assert frame.frame_number == 7
    (body,) = frame.rigid_bodies
    assert body.id == 5 and body.position == (1.0, 2.0, 3.0) and body.tracking_valid


def test_natnet_4_1_byte_counts_are_checked():
    data = bytearray(encode_frame(1, BODIES, (4, 1)))
    # rigid body list byte count sits after frame, marker set (count, size), others
    offset = 4 + 4 + 8 + 8 + 4
    assert struct.unpack_from("<i", data, offset)[0] == 2 * 38
    struct.pack_into("<i", data, offset, 2 * 38 + 1)
    with pytest.raises(ProtocolError, match="byte count"):
        parse_frame(bytes(data), (4, 1))


def test_natnet_rejects_versions_ids_and_truncation():
    data = encode_frame(1, BODIES, (4, 1))
    with pytest.raises(ProtocolError, match="2.9"):
        parse_frame(data, (2, 9))
    with pytest.raises(ProtocolError, match="5.0"):
        parse_frame(data, (5, 0))
    with pytest.raises(ProtocolError, match="not a frame of data"):
        parse_frame(struct.pack("<HH", 5, 0), (4, 1))
    with pytest.raises(ProtocolError, match="payload bytes"):
        parse_frame(data[:-1], (4, 1))
    short = hand_built_frame_3_1()[:40]
    with pytest.raises(ProtocolError):
        parse_frame(struct.pack("<HH", 7, len(short) - 4) + short[4:], (3, 1))


@given(st.binary(max_size=300), st.sampled_from([(3, 0), (3, 1), (4, 0), (4, 1)]))
def test_natnet_random_bytes_only_raise_protocol_error(data, version):
    for candidate in (data, struct.pack("<HH", 7, len(data)) + data):
        try:
            parse_frame(candidate, version)
        except ProtocolError:
            pass


@given(st.integers(0, 60 * 8 - 1), st.sampled_from([(3, 1), (4, 1)]))
def test_natnet_bit_flips_and_truncations_only_raise_protocol_error(bit, version):
    data = bytearray(encode_frame(9, BODIES, version))
    data[bit // 8] ^= 1 << (bit % 8)
    for candidate in (bytes(data), bytes(data[: bit // 8])):
        try:
            parse_frame(candidate, version)
        except ProtocolError:
            pass


def test_serial_line_format_and_parse_rules():
    assert format_command(1600, 1450) == b"1600,1450\n"
    assert format_command(2500.2, 999) == b"2000,1000\n"
    assert format_command(1499.5, 1500.49) == b"1500,1500\n"
    assert parse_command_line(b"1600,1450\n") == (1600, 1450)
    assert parse_command_line(b" +1499.5 ,  1450.4 \r\n") == (1500, 1450)
    assert parse_command_line("-5,3000") == (1000, 2000)
    assert parse_command_line(".5e0".replace("e0", "") + ",1500") == (1000, 1500)
    for bad in (b"1500\n", b"1500,1500,1500\n", b"abc,1500\n", b"nan,1500\n", b"inf,1500",
                b"1e3,1500\n", b",\n", b"1500;1500\n", b"\xff,1\n"):
        with pytest.raises(ProtocolError):
            parse_command_line(bad)
    with pytest.raises(ProtocolError, match="64"):
        parse_command_line(b"1500," + b" " * 60 + b"1500\n")
    with pytest.raises(ProtocolError):
        format_command(float("nan"), 1500)


@given(st.binary(max_size=80))
def test_command_line_parser_only_raises_protocol_error(data):
    try:
        throttle, steering = parse_command_line(data)
    except ProtocolError:
        return
    assert 1000 <= throttle <= 2000 and 1000 <= steering <= 2000


def test_datagrams_sign_verify_and_reject(tmp_path):
    key = b"example-key"
    datagram = sign_datagram(1, 1600, 1450, key)
    expected = hmac.new(key, b"1,1600,1450", hashlib.sha256).hexdigest()[:16]
    assert datagram == b"1,1600,1450," + expected.encode()
    assert verify_datagram(datagram, key, 0) == (1, 1600, 1450)
    with pytest.raises(ProtocolError, match="replay"):
        verify_datagram(datagram, key, 1)
    with pytest.raises(ProtocolError, match="bad tag"):
        verify_datagram(datagram, b"other-key", 0)
    with pytest.raises(ProtocolError, match="bad tag"):
        verify_datagram(datagram.replace(b"1600", b"1601"), key, 0)
    with pytest.raises(ProtocolError, match="plain"):
        verify_datagram(b"1600,1450", key, 0)
    assert format_plain_datagram(1600, 1450) == b"1600,1450"
    assert parse_plain_datagram(b"1600,1450") == (1600, 1450)
    file = tmp_path / "key"
    file.write_bytes(b"secret\r\n")
    assert load_key(file) == b"secret"
    file.write_bytes(b"\n")
    with pytest.raises(ProtocolError, match="empty"):
        load_key(file)
    with pytest.raises(PathError):
        load_key(tmp_path / "missing")


def test_ten_thousand_forged_and_replayed_datagrams_are_all_rejected():
    key = b"k" * 32
    rng = np.random.default_rng(3)
    last = 0
    accepted = 0
    genuine = [sign_datagram(seq, 1500 + seq % 400, 1500, key) for seq in range(1, 101)]
    for datagram in genuine:
        last = verify_datagram(datagram, key, last)[0]
    for n in range(10_000):
        if n % 2:
            forged = genuine[n % 100]  # replay
        else:
            tag = "".join("0123456789abcdef"[v] for v in rng.integers(0, 16, 16))
            forged = f"{last + 1 + n},1600,1500,{tag}".encode()
        try:
            verify_datagram(forged, key, last)
            accepted += 1
        except ProtocolError:
            pass
    assert accepted == 0


@given(st.binary(max_size=60))
def test_datagram_parsers_only_raise_protocol_error(data):
    for parse in (lambda d: verify_datagram(d, b"key", 0), parse_plain_datagram):
        try:
            parse(data)
        except ProtocolError:
            pass


def test_pwm_map_from_the_preset_both_ways():
    pwm = PwmMap.from_preset("f1tenth")
    assert pwm.to_pulses(0.0, 0.0) == (1500.0, 1500.0)
    throttle, steering = pwm.to_pulses(0.2, 10.0)
    assert steering > 1500 and throttle > 1540  # left steer and forward force
    steer, force = pwm.to_command(throttle, steering)
    assert steer == pytest.approx(0.2) and force == pytest.approx(10.0)
    assert pwm.to_pulses(10.0, 1e6) == (2000.0, 2000.0)  # clamped at the table ends
    assert pwm.to_command(1000, 1000)[1] < 0  # reverse
    with pytest.raises(ParameterError, match="strictly"):
        PwmMap.from_dict({"steering_us": [1000, 1500, 1400], "steering_angle": [0, 1, 2],
                          "throttle_us": [1000, 2000], "drive_force": [0, 1]})
    with pytest.raises(ParameterError, match="1000, 2000"):
        PwmMap.from_dict({"steering_us": [900, 1500], "steering_angle": [0, 1],
                          "throttle_us": [1000, 2000], "drive_force": [0, 1]})
    with pytest.raises(ParameterError, match="monotone"):
        PwmMap.from_dict({"steering_us": [1000, 1500, 2000], "steering_angle": [0, 1, 0],
                          "throttle_us": [1000, 2000], "drive_force": [0, 1]})
    with pytest.raises(ParameterError, match="no \\[hardware.pwm\\]"):
        PwmMap.from_preset("thesis_sedan")


def test_the_hardware_table_leaves_vehicle_params_unchanged():
    from forceinv.params import load_preset

    params = load_preset("f1tenth")
    assert params.mass == 3.74 and params.steer_max == 0.4189
    assert "hardware" not in params.to_dict()


def test_esp32_lidar_and_tag_lines_both_ways():
    values = [float(i) / 7 for i in range(24)]
    row = lines.parse_esp32_line(",".join(repr(v) for v in values))
    assert row.values() == tuple(values)
    np.testing.assert_allclose(row.gyro2, values[9:12])
    assert row.avg_yaw == values[18] and row.dt == values[21]
    assert lines.parse_esp32_line(lines.format_esp32_line(row)).values() == row.values()
    with pytest.raises(ProtocolError, match="24"):
        lines.parse_esp32_line("1,2,3")
    assert lines.parse_lidar_line("(12.50, 1500)") == (12.5, 1500.0)
    assert lines.parse_lidar_line(lines.format_lidar_line(271.25, 812)) == (271.25, 812.0)
    with pytest.raises(ProtocolError):
        lines.parse_lidar_line("12.5, 1500")
    np.testing.assert_allclose(lines.lidar_xy(90.0, 2000.0), [0.0, 2.0], atol=1e-12)
    yaw = 0.3
    rotation = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0],
                         [0, 0, 1]])
    tag = lines.TagDetection(7, rotation, np.array([0.1, -0.2, 1.5]),
                             np.arange(8.0).reshape(4, 2))
    back = lines.parse_tag_line(lines.format_tag_line(tag))
    assert back.tag_id == 7 and np.array_equal(back.rotation, rotation)
    assert back.euler_zyx() == pytest.approx((0.0, 0.0, yaw))
    with pytest.raises(ProtocolError):
        lines.parse_tag_line("[TAG] id=1 R=1,2 t=1,2,3 corners=1,2,3,4,5,6,7,8")


@given(st.text(max_size=120))
def test_line_parsers_only_raise_protocol_error(text):
    for parse in (lines.parse_esp32_line, lines.parse_lidar_line, lines.parse_tag_line):
        try:
            parse(text)
        except ProtocolError:
            pass


def test_csv_logs_round_trip_and_frames_split(tmp_path):
    rows = [{"time_ns": 1_000_000_000 + k * 10_000_000 + (k >= 3) * 100_000_000,
             "unix_time": 1.5e9 + k, "angle_deg": 10.0 * k, "distance_mm": 1000.0,
             "x": 1.0, "y": 0.0} for k in range(6)]
    file = lines.write_log(tmp_path / "lidar_stream_log_x.csv", lines.LIDAR_STREAM_LOG, rows)
    data = lines.read_log(file, lines.LIDAR_STREAM_LOG)
    np.testing.assert_allclose(data["angle_deg"], [10.0 * k for k in range(6)])
    assert lines.split_lidar_frames(data["time_ns"]) == [slice(0, 3), slice(3, 6)]
    with pytest.raises(PathError, match="missing columns"):
        lines.read_log(file, lines.RAW_STREAM_LOG)
    with pytest.raises(ProtocolError):
        lines.write_log(tmp_path / "t.csv", lines.TELEMETRY_LOG, [[1, 2]])
