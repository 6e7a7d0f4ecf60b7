"""The ESP32 firmware core on the host (``firmware/``, docs/firmware.md).

Builds the C++ core with CMake when needed, runs its unit tests, checks that C++ and Python
produce identical bytes (telemetry packets, CRCs, HMAC tags, datagrams, command parsing), and
drives the twin executable as a black box over its pseudo-terminal and loopback UDP.

The reference CRCs and codecs below are written in this file; where the host package's
``forceinv.hardware`` modules are importable the C++ output is compared with them too.
"""

from __future__ import annotations

import hashlib
import hmac
import importlib
import math
import os
import random
import re
import select
import shutil
import signal
import socket
import struct
import subprocess
import sys
import termios
import time
import tty
from decimal import ROUND_HALF_UP, Decimal
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build" / "firmware"
TESTS_EXE = BUILD / "forceinv_fw_tests"
TWIN_EXE = BUILD / "forceinv_twin"

# Generous bounds: the twin shares a loaded 2-core machine with the test suite.
SLACK_S = 0.25
PWM_FRAME_S = 0.02
SEND_PERIOD_S = 0.01
# The core counts whole milliseconds, so a timeout can end up to 1 ms before its real length.
CLOCK_RESOLUTION_S = 0.002


@pytest.fixture(scope="module")
def firmware_build() -> Path:
    """Configure (once) and build ``build/firmware``; skip when cmake or g++ is missing."""
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not installed: the firmware core cannot be built")
    if shutil.which("g++") is None and shutil.which("c++") is None:
        pytest.skip("no C++ compiler (g++) is installed: the firmware core cannot be built")
    steps = [["cmake", "--build", str(BUILD), "-j2"]]
    if not (BUILD / "CMakeCache.txt").exists():
        steps.insert(
            0,
            ["cmake", "-S", str(ROOT / "firmware"), "-B", str(BUILD),
             "-DCMAKE_BUILD_TYPE=Release"],
        )
    for step in steps:
        done = subprocess.run(step, capture_output=True, text=True, timeout=600)
        if done.returncode != 0:
            pytest.fail(f"{' '.join(step)} failed:\n{done.stdout}\n{done.stderr}")
    return BUILD


def helper(*args: str) -> str:
    """One helper computation of the test executable, its stdout stripped."""
    done = subprocess.run([str(TESTS_EXE), *args], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


# ---- references written here (forceinv.hardware.crc replaces them once merged) ----


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE, bit by bit: poly 0x1021, init 0xFFFF, no reflection, xorout 0."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def crc8_ld08(data: bytes) -> int:
    """The LD08 CRC-8, bit by bit: poly 0x4D, init 0, MSB first, no xorout."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x4D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def telemetry_reference(values: list[float]) -> bytes:
    body = struct.pack("<21f", *values)
    return body + struct.pack(">H", crc16_ccitt_false(body))


def optional_module(name: str):
    try:
        return importlib.import_module(name)
    except ImportError:
        return None


_NUMBER = re.compile(r"[ \t]*([+-]?)([0-9]*)(?:\.([0-9]*))?[ \t]*\Z")


def parse_line_reference(line: str) -> tuple[int, int] | None:
    """Contract item 1: two decimal numbers, rounded half away from zero, clamped."""
    if line.endswith("\r"):
        line = line[:-1]
    fields = line.split(",")
    if len(fields) != 2:
        return None
    values = []
    for field in fields:
        match = _NUMBER.match(field)
        if match is None or not (match.group(2) or match.group(3)):
            return None
        number = Decimal(match.group(1) + (match.group(2) or "0") + "." + (match.group(3) or "0"))
        rounded = int(number.to_integral_value(rounding=ROUND_HALF_UP))  # half away from zero
        values.append(min(2000, max(1000, rounded)))
    return values[0], values[1]


def map_voltage_reference(count: int) -> int:
    """mapVoltage with the defaults of docs/firmware.md: 0 -> 1000, 1850 -> 1500, 4095 -> 2000."""
    count = min(4095, max(0, count))
    if count >= 1850:
        offset = Decimal((count - 1850) * 500) / Decimal(4095 - 1850)
    else:
        offset = Decimal((count - 1850) * 500) / Decimal(1850)
    offset = int(offset.to_integral_value(rounding=ROUND_HALF_UP))
    if abs(offset) <= 20:
        offset = 0
    return min(2000, max(1000, 1500 + offset))


def sign(seq: int, throttle: int, steering: int, key: bytes) -> bytes:
    message = f"{seq},{throttle},{steering}".encode()
    return message + b"," + hmac.new(key, message, hashlib.sha256).hexdigest()[:16].encode()


# ---- the core's own tests and the Python/C++ identity ----


def test_core_unit_tests_pass(firmware_build):
    done = subprocess.run([str(TESTS_EXE)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert re.search(r"(\d+) of \1 tests passed", done.stdout)


def test_ctest_runs_the_core_tests(firmware_build):
    done = subprocess.run(["ctest", "--test-dir", str(BUILD), "--output-on-failure"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout
    assert "100% tests passed" in done.stdout


def telemetry_vectors() -> list[list[float]]:
    rng = random.Random(15)
    vectors = [
        [float(i + 1) for i in range(21)],
        [0.0] * 15 + [math.nan] * 3 + [-0.0, 16777215.0, 1e-45],
        [math.inf, -math.inf, 3.4e38, -3.4e38, 1.17549435e-38, 5e-324, 0.1, -0.1, 1 / 3]
        + [9.81, -9.81, 2 * math.pi] * 4,
    ]
    for _ in range(20):
        vectors.append([rng.uniform(-50.0, 50.0) for _ in range(21)])
        vectors.append([rng.gauss(0.0, 1.0) * 10.0 ** rng.randint(-30, 30) for _ in range(21)])
    return vectors


def test_telemetry_packets_are_byte_identical_to_python(firmware_build):
    telemetry = optional_module("forceinv.hardware.telemetry")
    for values in telemetry_vectors():
        packet = bytes.fromhex(helper("--pack-telemetry", ",".join(repr(v) for v in values)))
        assert len(packet) == 86
        assert packet == telemetry_reference(values), values
        if telemetry is not None:
            assert packet == telemetry.encode(values)


def test_crc16_known_answer_and_random_data(firmware_build):
    assert helper("--crc16", b"123456789".hex()) == "29b1"
    assert crc16_ccitt_false(b"123456789") == 0x29B1
    rng = random.Random(1)
    for length in (1, 2, 84, 200):
        data = bytes(rng.randrange(256) for _ in range(length))
        assert int(helper("--crc16", data.hex()), 16) == crc16_ccitt_false(data)


def ld08_packet(speed: int, start: int, distances, confidences, end: int, stamp: int) -> bytes:
    """An LD08 packet's first 46 bytes (issue 15's layout), without its CRC."""
    body = struct.pack("<BBHH", 0x54, 0x2C, speed, start)
    for distance, confidence in zip(distances, confidences, strict=True):
        body += struct.pack("<HB", distance, confidence)
    return body + struct.pack("<HH", end, stamp)


def test_ld08_crc8_matches_python(firmware_build):
    body = ld08_packet(3600, 35990, range(1000, 1012), range(200, 212), 1090, 12345)
    assert len(body) == 46
    expected = crc8_ld08(body)
    assert int(helper("--crc8", body.hex()), 16) == expected
    crc_module = optional_module("forceinv.hardware.crc")
    if crc_module is not None:
        assert crc_module.crc8_ld08(body) == expected
        assert crc_module.crc16_ccitt_false(b"123456789") == 0x29B1
    rng = random.Random(8)
    for _ in range(20):
        data = bytes(rng.randrange(256) for _ in range(46))
        assert int(helper("--crc8", data.hex()), 16) == crc8_ld08(data)


def test_hmac_and_signed_datagrams_match_python(firmware_build):
    rng = random.Random(4231)
    for key_length in (1, 16, 32, 64, 65, 200):
        key = bytes(rng.randrange(256) for _ in range(key_length))
        message = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 150)))
        assert helper("--hmac", key.hex(), message.hex()) == hmac.new(
            key, message, hashlib.sha256).hexdigest()
        seq = rng.randrange(1, 2**64)
        throttle, steering = rng.randrange(1000, 2001), rng.randrange(1000, 2001)
        datagram = helper("--sign", str(seq), str(throttle), str(steering), key.hex())
        assert datagram.encode() == sign(seq, throttle, steering, key)
    assert helper("--sign", "0", "1600", "1400", "00") == "1600,1400"


PARSE_LINES = [
    "1500,1500", "1600,1400\r", " 1600 , 1400 ", "+1600.0,\t1400.", "1700.4,1299.6",
    "1500.5,1499.5", "-2.5,2.5", ".5,1500", "2500,500", "-1500,999.4", "999.5,2000.4",
    "1500.49999999999999999999,1500", "99999999999999999999999,-9999999999999", "", "\r",
    "1500", "1500,", ",1500", "1,2,3", "abc,1500", "1e3,1500", "inf,1500", "nan,1500",
    "0x10,1500", "1500,1500x", "15 00,1500", "+,1500", ".,1500", "--1500,1500", "1_500,1500",
    "1500,1500\r\r", "+-1,1", "1500 ,  -0.5", "0001500,0002000",
]


def test_command_parsing_matches_the_contract_reference(firmware_build):
    rng = random.Random(3)
    alphabet = "0123456789.,+- \t\re"
    lines = list(PARSE_LINES)
    lines += ["".join(rng.choice(alphabet) for _ in range(rng.randrange(1, 14)))
              for _ in range(80)]
    commands = optional_module("forceinv.hardware.commands")
    for line in lines:
        expected = parse_line_reference(line)
        got = helper("--parse-line", line)
        assert got == ("reject" if expected is None else f"{expected[0]},{expected[1]}"), line
        # The package may parse through float, exact up to about 15 significant digits; the
        # core rounds on the decimal digits themselves, so only shorter numbers are compared.
        if commands is not None and expected is not None and len(re.findall("[0-9]", line)) <= 15:
            assert tuple(commands.parse_command_line(line)) == expected, line


def test_map_voltage_matches_its_documented_definition(firmware_build):
    for count in (-10, 0, 1, 500, 925, 1776, 1777, 1850, 1939, 1942, 1944, 3000, 4094, 4095, 5000):
        assert int(helper("--map-voltage", str(count))) == map_voltage_reference(count), count


# ---- the twin as a black box ----


class Twin:
    """A running forceinv_twin: its pty slave, its rx port, its log and PWM datagrams."""

    def __init__(self, tmp_path: Path, *args: str):
        self.log_path = tmp_path / "twin_log.csv"
        self.pwm = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.pwm.bind(("127.0.0.1", 0))
        self.pwm.setblocking(False)
        command = [str(TWIN_EXE), "--log", str(self.log_path),
                   "--pwm-port", str(self.pwm.getsockname()[1]), *args]
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        bufsize=0)  # unbuffered: select() sees each line
        lines = [self._read_line() for _ in range(3)]
        assert lines[0].startswith("serial /dev/"), lines
        assert lines[1].startswith("udp "), lines
        assert lines[2] == "ready", lines
        self.serial_path = lines[0].split(" ", 1)[1]
        self.rx_port = int(lines[1].split()[1])
        self.fd: int | None = None

    def _read_line(self) -> str:
        ready, _, _ = select.select([self.process.stdout], [], [], 10.0)
        assert ready, "the twin printed nothing for 10 s"
        return self.process.stdout.readline().decode().strip()

    def open_serial(self) -> int:
        self.fd = os.open(self.serial_path, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.fd, termios.TCSANOW)
        return self.fd

    def write(self, line: str) -> None:
        os.write(self.fd, line.encode())

    def stop(self) -> int:
        """SIGTERM; returns the exit status."""
        self.process.send_signal(signal.SIGTERM)
        status = self.process.wait(timeout=10)
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        return status

    def pwm_frames(self) -> list[tuple[float, int, int]]:
        frames = []
        while True:
            try:
                data = self.pwm.recv(256)
            except BlockingIOError:
                return frames
            t, throttle, steering = data.decode().split(",")
            frames.append((float(t), int(throttle), int(steering)))

    def log(self) -> list[tuple[float, str, str, str, str]]:
        lines = self.log_path.read_text().splitlines()
        assert lines[0] == "t,event,a,b,c"
        rows = []
        for line in lines[1:]:
            t, event, a, b, c = line.split(",")
            rows.append((float(t), event, a, b, c))
        return rows

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)
        if self.fd is not None:
            os.close(self.fd)
        self.pwm.close()
        self.process.stdout.close()
        self.process.stderr.close()


@pytest.fixture
def twin_factory(firmware_build, tmp_path):
    started: list[Twin] = []

    def start(*args: str) -> Twin:
        twin = Twin(tmp_path, *args)
        started.append(twin)
        return twin

    yield start
    for twin in started:
        twin.close()


def write_key(tmp_path: Path, key: bytes, ending: bytes) -> Path:
    path = tmp_path / "key.bin"
    path.write_bytes(key + ending)
    return path


def pace(period: float, count: int):
    """Yield count times, once every period seconds (absolute schedule)."""
    start = time.monotonic()
    for i in range(count):
        delay = start + i * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        yield i


HOST_SCRIPT = """
import os, sys, termios, time, tty
fd = os.open(sys.argv[1], os.O_RDWR | os.O_NOCTTY)
tty.setraw(fd, termios.TCSANOW)
print("open", flush=True)
while True:
    os.write(fd, b"1650,1450\\n")
    time.sleep(0.01)
"""


def test_twin_serial_commands_clamping_host_failsafe_and_sigterm(twin_factory, tmp_path):
    key = b"twin test key"
    twin = twin_factory("--key", str(write_key(tmp_path, key, b"\n")))
    twin.open_serial()
    for _ in pace(SEND_PERIOD_S, 30):
        twin.write("1700,1350\n")
    for _ in pace(SEND_PERIOD_S, 30):
        twin.write("2500.4, 500\r\n")
    twin.write("garbage\n")
    twin.write("9" * 80 + "\n")  # over 64 bytes: discarded
    # A host process writing at 100 Hz, killed with SIGKILL mid-stream.
    host = subprocess.Popen([sys.executable, "-c", HOST_SCRIPT, twin.serial_path],
                            stdout=subprocess.PIPE)
    assert host.stdout.readline().strip() == b"open"
    time.sleep(0.5)
    host.send_signal(signal.SIGKILL)
    host.wait(timeout=10)
    host.stdout.close()
    time.sleep(0.2 + 0.4)
    assert twin.stop() == 0  # SIGTERM: exit 0 after flushing the log

    frames = twin.pwm_frames()
    assert frames, "no PWM datagrams"
    pairs = {(throttle, steering) for _, throttle, steering in frames}
    assert {(1700, 1350), (2000, 1000), (1650, 1450), (1500, 1500)} <= pairs
    assert all(1000 <= thr <= 2000 and 1000 <= st <= 2000 for _, thr, st in frames)

    rows = twin.log()
    lines = [(a, b) for _, event, a, b, _ in rows if event == "serial_line"]
    assert ("1700", "1350") in lines and ("2000", "1000") in lines and ("1650", "1450") in lines
    assert sum(event == "serial_reject" for _, event, *_ in rows) == 2
    assert any(event == "rx_accept" for _, event, *_ in rows)
    assert all(c == "" for _, event, _, _, c in rows if event == "serial_line")
    pwm_rows = [(t, int(a), int(b), int(c)) for t, event, a, b, c in rows if event == "pwm"]
    assert all(duty == math.floor(thr / 20000 * 65535) for _, thr, _, duty in pwm_rows)
    seqs = [int(a) for _, event, a, _, _ in rows if event == "tx_send"]
    assert seqs == list(range(1, len(seqs) + 1))  # +1 per datagram from 1

    # Failsafe after the killed host's last byte.
    last_line = max(t for t, event, *_ in rows if event == "serial_line")
    sends_after = [(t, a, b) for t, event, _, a, b in rows if event == "tx_send" and t > last_line]
    neutral_send = next(t for t, a, b in sends_after if (a, b) == ("1500", "1500"))
    # the failsafe does not fire early: the last command is sent on until 200 ms have passed
    before_timeout = last_line + 0.2 - CLOCK_RESOLUTION_S
    assert all((a, b) == ("1650", "1450") for t, a, b in sends_after if t < before_timeout)
    neutral_pwm = next(t for t, thr, st, _ in pwm_rows
                       if t > last_line and (thr, st) == (1500, 1500))
    failsafe = [t for t, event, *_ in rows if event == "tx_failsafe" and t > last_line]
    assert failsafe and abs(failsafe[0] - neutral_send) < 1e-3
    tx_delay = neutral_send - last_line
    pwm_delay = neutral_pwm - last_line
    print(f"\ntransmitter neutral {tx_delay * 1e3:.1f} ms, PWM neutral {pwm_delay * 1e3:.1f} ms "
          "after the last host line")
    assert 0.2 - CLOCK_RESOLUTION_S <= tx_delay <= 0.2 + SEND_PERIOD_S + SLACK_S
    assert 0.2 - CLOCK_RESOLUTION_S <= pwm_delay <= 0.2 + SEND_PERIOD_S + 2 * PWM_FRAME_S + SLACK_S


def test_twin_receiver_failsafe_and_reverse_arming(twin_factory, tmp_path):
    key = b"\x00\x01binary key\xff"
    # --drop-every 1: the twin's transmitter sends nothing, the test is the only sender.
    twin = twin_factory("--key", str(write_key(tmp_path, key, b"\r\n")), "--drop-every", "1",
                        "--rx-timeout-ms", "100")
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    target = ("127.0.0.1", twin.rx_port)
    seq = 0
    for throttle, count in ((1700, 30), (1300, 60)):
        for _ in pace(SEND_PERIOD_S, count):
            seq += 1
            sender.sendto(sign(seq, throttle, 1500, key), target)
    time.sleep(0.4)
    assert twin.stop() == 0
    sender.close()
    rows = twin.log()
    accepts = [(t, int(a), int(b)) for t, event, a, b, _ in rows if event == "rx_accept"]
    assert [s for _, s, _ in accepts] == list(range(1, seq + 1))
    assert not any(event == "rx_reject" for _, event, *_ in rows)
    pwm_rows = [(t, int(a)) for t, event, a, _, _ in rows if event == "pwm"]

    # reverse arming: the brake pulse (the command) for 300 ms, one neutral frame, reverse
    first_reverse = next(t for t, _, thr in accepts if thr == 1300)
    last_accept = accepts[-1][0]
    phase = [(t, thr) for t, thr in pwm_rows if first_reverse < t <= last_accept]
    brake_start = phase[0][0]
    neutral = [t for t, thr in phase if thr == 1500]
    assert len(neutral) == 1, phase
    assert all(thr == 1300 for t, thr in phase if t != neutral[0])
    brake = neutral[0] - brake_start
    assert 0.3 - CLOCK_RESOLUTION_S <= brake <= 0.3 + PWM_FRAME_S + SLACK_S

    # receiver failsafe: neutral once no valid datagram arrived for 100 ms
    neutral_pwm = next(t for t, thr in pwm_rows if t > last_accept and thr == 1500)
    failsafe = [t for t, event, *_ in rows if event == "rx_failsafe" and t > last_accept]
    assert failsafe and abs(failsafe[0] - neutral_pwm) < 1e-3
    rx_delay = neutral_pwm - last_accept
    print(f"\nreceiver neutral {rx_delay * 1e3:.1f} ms after the last datagram, "
          f"brake pulse {brake * 1e3:.1f} ms")
    assert 0.1 - CLOCK_RESOLUTION_S <= rx_delay <= 0.1 + 2 * PWM_FRAME_S + SLACK_S


def test_twin_rejects_forged_and_replayed_datagrams(twin_factory, tmp_path):
    key = b"flood key"
    twin = twin_factory("--key", str(write_key(tmp_path, key, b"\n")), "--drop-every", "1")
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    target = ("127.0.0.1", twin.rx_port)
    legit_seq = 1_000_000
    sender.sendto(sign(legit_seq, 1600, 1500, key), target)
    rng = random.Random(10000)
    forged = []
    for i in range(5000):
        seq = legit_seq + 1 + rng.randrange(10**12)
        if i % 2 == 0:  # a random tag
            tag = "".join(rng.choice("0123456789abcdef") for _ in range(16))
            forged.append(f"{seq},2000,2000,{tag}".encode())
        else:  # a valid tag under another key
            forged.append(sign(seq, 2000, 2000, b"not the key"))
    replayed = [sign(legit_seq if i % 2 else rng.randrange(legit_seq), 2000, 2000, key)
                for i in range(5000)]
    extra = [b"2000,2000"] * 50 + [b"2000,2000,nonsense"] * 50
    datagrams = forged + replayed
    rng.shuffle(datagrams)
    time.sleep(0.05)
    for start in range(0, len(datagrams), 250):
        for datagram in datagrams[start:start + 250]:
            sender.sendto(datagram, target)
        time.sleep(0.01)
    for datagram in extra:
        sender.sendto(datagram, target)
    time.sleep(0.3)
    assert twin.stop() == 0
    sender.close()
    rows = twin.log()
    accepts = [(a, b, c) for _, event, a, b, c in rows if event == "rx_accept"]
    assert accepts == [(str(legit_seq), "1600", "1500")]  # 0 of 10 000 forged/replayed
    reasons = [a for _, event, a, _, _ in rows if event == "rx_reject"]
    assert reasons.count("tag") == 5000
    assert reasons.count("replay") == 5000
    assert reasons.count("plain") == 50
    assert reasons.count("malformed") == 50
    assert all(int(a) != 2000 for _, event, a, _, _ in rows if event == "pwm")


def test_twin_plain_mode_and_bad_options(twin_factory, tmp_path):
    twin = twin_factory("--no-auth", "--drop-every", "1")
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sender.sendto(b"1550,1450", ("127.0.0.1", twin.rx_port))
    sender.sendto(sign(1, 1600, 1500, b"k"), ("127.0.0.1", twin.rx_port))  # no key: malformed
    time.sleep(0.2)
    assert twin.stop() == 0
    sender.close()
    rows = twin.log()
    assert [(a, b, c) for _, e, a, b, c in rows if e == "rx_accept"] == [("", "1550", "1450")]
    assert [a for _, e, a, _, _ in rows if e == "rx_reject"] == ["malformed"]

    empty_key = tmp_path / "empty.key"
    empty_key.write_bytes(b"\n")
    for args in (["--bogus"], ["--send-hz", "0"], ["--rx-port", "70000"], ["--key"],
                 ["--key", str(empty_key)], ["--key", str(tmp_path / "missing")],
                 ["--key", str(empty_key), "--no-auth"], ["--duration", "nan"]):
        done = subprocess.run([str(TWIN_EXE), *args], capture_output=True, text=True, timeout=10)
        assert done.returncode == 2, args
        assert done.stdout == ""
        assert len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert done.stderr.startswith("forceinv_twin: error: ")


def test_twin_duration_exits_zero(firmware_build, tmp_path):
    log = tmp_path / "log.csv"
    done = subprocess.run([str(TWIN_EXE), "--duration", "0.3", "--log", str(log)],
                          capture_output=True, text=True, timeout=20)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[2] == "ready"
    rows = log.read_text().splitlines()
    pwm = [row for row in rows if ",pwm," in row]
    assert len(pwm) >= 5  # 50 Hz for 0.3 s, however loaded the machine
    assert all(row.endswith(",pwm,1500,1500,4915") for row in pwm)  # nothing sent: neutral
