"""The host side of the hardware pipeline (thesis App. A.2): protocols, drivers, recorder.

Byte-exact codecs (``docs/protocol.md`` documents every byte): :mod:`.telemetry` (the
86-byte car packet), :mod:`.ld08` (LiDAR packets and scans), :mod:`.natnet` (OptiTrack
frames), :mod:`.commands` (serial lines and authenticated datagrams), :mod:`.crc` and the
thesis' text formats in :mod:`.lines`.  Live I/O: :class:`SerialCarDriver`,
:class:`TelemetryListener`, :class:`NatNetClient`, :class:`LD08Reader`; :class:`PwmMap`
converts pulse widths to steer angle and drive force; :class:`Recorder` writes a session to
MCAP.  Every parser raises :class:`ProtocolError` for bytes it cannot accept.
"""

from __future__ import annotations

from forceinv.hardware import commands, crc, ld08, lines, natnet, telemetry
from forceinv.hardware.commands import (
    format_command,
    load_key,
    parse_command_line,
    sign_datagram,
    verify_datagram,
)
from forceinv.hardware.crc import crc8_ld08, crc16_ccitt_false
from forceinv.hardware.driver import SerialCarDriver
from forceinv.hardware.errors import ProtocolError
from forceinv.hardware.ld08 import LD08Reader, LD08Settings, Packet
from forceinv.hardware.lines import parse_esp32_line
from forceinv.hardware.listener import TelemetryListener
from forceinv.hardware.natnet import Frame, RigidBody, encode_frame, parse_frame
from forceinv.hardware.natnet_client import NatNetClient
from forceinv.hardware.pwm import PwmMap, PwmTable
from forceinv.hardware.recorder import Recorder, export_csv, read_session
from forceinv.hardware.scan import Scan
from forceinv.hardware.telemetry import Telemetry

__all__ = ["Frame", "LD08Reader", "LD08Settings", "NatNetClient", "Packet", "ProtocolError",
           "PwmMap", "PwmTable", "Recorder", "RigidBody", "Scan", "SerialCarDriver",
           "Telemetry", "TelemetryListener", "commands", "crc", "crc16_ccitt_false",
           "crc8_ld08", "encode_frame", "export_csv", "format_command", "ld08", "lines",
           "load_key", "natnet", "parse_command_line", "parse_esp32_line", "parse_frame",
           "read_session", "sign_datagram", "telemetry", "verify_datagram"]
