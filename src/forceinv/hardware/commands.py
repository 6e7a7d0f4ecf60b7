"""The command path's text formats (thesis A.2.2, with the authenticated form added).

* Host -> transmitter serial line: ``"<throttle_us>,<steering_us>\\n"``.  The transmitter
  reads two numbers (integers or decimals, optional sign, spaces around them, a CR before
  the LF tolerated), rounds half away from zero and clamps to [1000, 2000] us; a line that
  is not two finite numbers, or longer than 64 bytes before its LF, is rejected.
* Transmitter -> receiver UDP datagram, plain: ``"<throttle_us>,<steering_us>"``;
  authenticated: ``"<seq>,<throttle_us>,<steering_us>,<tag>"`` with ``tag`` the first 16
  lowercase hex digits of HMAC-SHA256(key, ``b"<seq>,<throttle_us>,<steering_us>"``) and
  ``seq`` counting from 1.  The receiver accepts a valid tag only with ``seq`` greater than
  the last accepted one; with authentication on, the plain form is rejected.
"""

from __future__ import annotations

import hashlib
import hmac
import re
from decimal import ROUND_HALF_UP, Decimal, InvalidOperation
from pathlib import Path

from forceinv.errors import PathError
from forceinv.hardware.errors import ProtocolError

__all__ = ["MAX_LINE_BYTES", "NEUTRAL_US", "PULSE_MAX_US", "PULSE_MIN_US", "TAG_HEX_DIGITS",
           "clamp_us", "format_command", "format_plain_datagram", "load_key",
           "parse_command_line", "parse_plain_datagram", "sign_datagram", "verify_datagram"]

PULSE_MIN_US = 1000
PULSE_MAX_US = 2000
NEUTRAL_US = 1500
MAX_LINE_BYTES = 64
"""Longest accepted serial line, in bytes before its LF."""
TAG_HEX_DIGITS = 16

_NUMBER = re.compile(r"^\s*[+-]?(\d+(\.\d*)?|\.\d+)\s*$")
_INTEGER = re.compile(r"^[0-9]+$")
_SIGNED_INTEGER = re.compile(r"^-?[0-9]+$")
_TAG = re.compile(r"^[0-9a-f]{16}$")


def clamp_us(value) -> int:
    """A pulse width rounded half away from zero and clamped to [1000, 2000] us.

    Raises
    ------
    ProtocolError
        When ``value`` is not a finite number.
    """
    try:
        number = Decimal(str(value)) if not isinstance(value, Decimal) else value
    except InvalidOperation:
        raise ProtocolError(f"pulse width {value!r} is not a number") from None
    if not number.is_finite():
        raise ProtocolError(f"pulse width {value!r} is not finite")
    rounded = int(number.to_integral_value(rounding=ROUND_HALF_UP))  # half away from zero
    return max(PULSE_MIN_US, min(PULSE_MAX_US, rounded))


def format_command(throttle_us, steering_us) -> bytes:
    """The serial line for one command: clamped integers, ``b"<throttle>,<steering>\\n"``.

    Parameters
    ----------
    throttle_us, steering_us : float
        Pulse widths [us]; rounded half away from zero and clamped to [1000, 2000].

    Returns
    -------
    bytes
        The ASCII line, LF-terminated.

    Raises
    ------
    ProtocolError
        When a value is not a finite number.
    """
    return f"{clamp_us(throttle_us):d},{clamp_us(steering_us):d}\n".encode("ascii")


def parse_command_line(line) -> tuple[int, int]:
    """The transmitter's reading of one serial line (the LF may be present or not).

    Parameters
    ----------
    line : bytes or str
        One line; a trailing LF and a CR before it are removed.

    Returns
    -------
    tuple of int
        (throttle_us, steering_us), rounded half away from zero and clamped.

    Raises
    ------
    ProtocolError
        For a line longer than 64 bytes before its LF, or one that is not two finite
        numbers separated by a comma.
    """
    if isinstance(line, str):
        try:
            line = line.encode("ascii")
        except UnicodeEncodeError:
            raise ProtocolError("command line is not ASCII") from None
    line = bytes(line)
    if line.endswith(b"\n"):
        line = line[:-1]
    if len(line) > MAX_LINE_BYTES:
        raise ProtocolError(f"command line has {len(line)} bytes before its LF, more than "
                            f"{MAX_LINE_BYTES}")
    if line.endswith(b"\r"):
        line = line[:-1]
    try:
        text = line.decode("ascii")
    except UnicodeDecodeError:
        raise ProtocolError("command line is not ASCII") from None
    parts = text.split(",")
    if len(parts) != 2 or not all(_NUMBER.match(part) for part in parts):
        raise ProtocolError(f"command line {text!r} is not two numbers "
                            "'<throttle_us>,<steering_us>'")
    return clamp_us(Decimal(parts[0].strip())), clamp_us(Decimal(parts[1].strip()))


def format_plain_datagram(throttle_us, steering_us) -> bytes:
    """The unauthenticated datagram ``b"<throttle_us>,<steering_us>"`` (clamped integers)."""
    return f"{clamp_us(throttle_us):d},{clamp_us(steering_us):d}".encode("ascii")


def _datagram_fields(data, count: int, what: str) -> list[str]:
    try:
        text = bytes(data).decode("ascii")
    except UnicodeDecodeError:
        raise ProtocolError(f"{what} is not ASCII") from None
    parts = text.split(",")
    if len(parts) != count:
        raise ProtocolError(f"{what} {text!r} has {len(parts)} fields, expected {count}")
    return parts


def _pulse(text: str, what: str) -> int:
    if not _SIGNED_INTEGER.match(text) or len(text) > 6:
        raise ProtocolError(f"{what} {text!r} is not an integer pulse width")
    return max(PULSE_MIN_US, min(PULSE_MAX_US, int(text)))


def parse_plain_datagram(data) -> tuple[int, int]:
    """The receiver's reading of a plain datagram (authentication off).

    Returns
    -------
    tuple of int
        (throttle_us, steering_us), clamped.

    Raises
    ------
    ProtocolError
        When the datagram is not two integers separated by a comma.
    """
    throttle, steering = _datagram_fields(data, 2, "plain datagram")
    return _pulse(throttle, "throttle"), _pulse(steering, "steering")


def load_key(path) -> bytes:
    """The shared HMAC key: the file's raw bytes, one trailing LF (or CR LF) removed.

    Parameters
    ----------
    path : str or pathlib.Path
        The key file (kept out of the repository).

    Returns
    -------
    bytes
        The key.

    Raises
    ------
    PathError
        When the file does not exist.
    ProtocolError
        When the key is empty.
    """
    path = Path(path)
    if not path.is_file():
        raise PathError(f"key file not found: {path}")
    key = path.read_bytes()
    if key.endswith(b"\r\n"):
        key = key[:-2]
    elif key.endswith(b"\n"):
        key = key[:-1]
    if not key:
        raise ProtocolError(f"key file {path} is empty")
    return key


def _tag(key: bytes, message: bytes) -> str:
    return hmac.new(key, message, hashlib.sha256).hexdigest()[:TAG_HEX_DIGITS]


def sign_datagram(seq: int, throttle_us, steering_us, key: bytes) -> bytes:
    """The authenticated datagram ``b"<seq>,<throttle>,<steering>,<tag>"``.

    Parameters
    ----------
    seq : int
        Sequence number (from 1, +1 per datagram), a uint64.
    throttle_us, steering_us : float
        Pulse widths [us] (clamped integers are sent).
    key : bytes
        The shared key (:func:`load_key`).

    Returns
    -------
    bytes
        The datagram.

    Raises
    ------
    ProtocolError
        For a sequence number outside [1, 2**64 - 1] or an empty key.
    """
    seq = int(seq)
    if not 1 <= seq < 2**64:
        raise ProtocolError(f"sequence number {seq} is outside [1, 2**64 - 1]")
    if not key:
        raise ProtocolError("the HMAC key is empty")
    message = f"{seq:d},{clamp_us(throttle_us):d},{clamp_us(steering_us):d}".encode("ascii")
    return message + b"," + _tag(bytes(key), message).encode("ascii")


def verify_datagram(data, key: bytes, last_seq: int = 0) -> tuple[int, int, int]:
    """The receiver's check of an authenticated datagram.

    Parameters
    ----------
    data : bytes
        The datagram.
    key : bytes
        The shared key.
    last_seq : int, optional
        The last accepted sequence number (0 before the first).

    Returns
    -------
    tuple of int
        (seq, throttle_us, steering_us), the pulse widths clamped.

    Raises
    ------
    ProtocolError
        For the plain form (authentication is on), a malformed datagram, a bad tag, or a
        sequence number not greater than ``last_seq`` (a replay); the message says which.
    """
    data = bytes(data)
    try:
        fields = data.decode("ascii").split(",")
    except UnicodeDecodeError:
        raise ProtocolError("datagram is not ASCII") from None
    if len(fields) == 2:
        raise ProtocolError("plain datagram rejected: authentication is on")
    seq_text, throttle_text, steering_text, tag = _datagram_fields(data, 4,
                                                                   "authenticated datagram")
    if not _INTEGER.match(seq_text) or len(seq_text) > 20 or int(seq_text) >= 2**64:
        raise ProtocolError(f"sequence number {seq_text!r} is not a uint64")
    if not _TAG.match(tag):
        raise ProtocolError(f"tag {tag!r} is not 16 lowercase hex digits")
    throttle, steering = _pulse(throttle_text, "throttle"), _pulse(steering_text, "steering")
    message = data[: len(data) - len(tag) - 1]
    if not key or not hmac.compare_digest(_tag(bytes(key), message), tag):
        raise ProtocolError("bad tag: the datagram was not signed with this key")
    seq = int(seq_text)
    if seq <= int(last_seq):
        raise ProtocolError(f"replay: sequence number {seq} is not greater than the last "
                            f"accepted {last_seq}")
    return seq, throttle, steering
