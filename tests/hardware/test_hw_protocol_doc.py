"""docs/protocol.md's worked examples are the bytes the encoders produce."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from forceinv.hardware import commands, ld08, natnet, telemetry

DOC = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"

TELEMETRY_VALUES = [0.1, -0.2, 9.81, 0.01, 0.02, -0.03, 0.0, 0.0, 9.81, 0.0, 0.0, 0.5, 0.25,
                    -0.5, 0.01, math.nan, math.nan, math.nan, 1.5708, 42.0, 12.5]

EXAMPLES = {
    "serial": lambda: commands.format_command(1600, 1450),
    "plain": lambda: commands.format_plain_datagram(1600, 1450),
    "signed": lambda: commands.sign_datagram(1, 1600, 1450, b"example-key"),
    "telemetry": lambda: telemetry.encode(TELEMETRY_VALUES),
    "ld08": lambda: ld08.encode_packet(3600, 359.0, 8.9, 1234,
                                       [1000 + 10 * i for i in range(12)], [200] * 12),
    "natnet": lambda: natnet.encode_frame(
        100, [natnet.RigidBody(1, (1.0, 2.0, 0.1), (0.0, 0.0, 0.0, 1.0), 0.0005, True)],
        (4, 1)),
}


def hex_dump(data: bytes) -> str:
    """16 bytes a line, lowercase hex separated by spaces (the doc's format)."""
    return "\n".join(data[i:i + 16].hex(" ") for i in range(0, len(data), 16))


def doc_examples() -> dict[str, str]:
    text = DOC.read_text()
    found = re.findall(r"<!-- example: (\w+) -->\n```\n(.*?)\n```", text, flags=re.S)
    return {name: body.strip() for name, body in found}


def test_the_doc_shows_every_example():
    assert set(doc_examples()) == set(EXAMPLES)


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_each_hex_example_is_what_the_encoder_writes(name):
    assert doc_examples()[name] == hex_dump(EXAMPLES[name]())


def test_the_doc_states_the_duty_table_and_crc_check_value():
    text = DOC.read_text()
    for us in (1000, 1500, 2000):
        assert f"| {us} | {math.floor(us / 20000 * 65535)} " in text
    assert "0x29B1" in text
