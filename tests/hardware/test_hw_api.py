"""forceinv.hardware states its surface, and its public callables document their options."""

from __future__ import annotations

import importlib
import inspect
import subprocess
import sys

import pytest

from forceinv import hardware
from forceinv.hardware import (
    commands,
    crc,
    driver,
    ld08,
    lines,
    listener,
    natnet,
    natnet_client,
    pwm,
    recorder,
    telemetry,
)

MODULES = [commands, crc, driver, ld08, lines, listener, natnet, natnet_client, pwm, recorder,
           telemetry, hardware]


def documented_parameters(obj) -> list[str] | None:
    """Names in the numpydoc Parameters section, or None when there is none."""
    lines_ = (inspect.getdoc(obj) or "").splitlines()
    names, inside, seen = [], False, False
    for index, line in enumerate(lines_):
        underline = lines_[index + 1] if index + 1 < len(lines_) else ""
        if underline.strip() and set(underline.strip()) == {"-"}:
            inside = line.strip() == "Parameters"
            seen = seen or inside
            continue
        if set(line.strip()) == {"-"}:
            continue
        if inside and line and not line[0].isspace():
            names.extend(part.strip().lstrip("*") for part in line.split(":")[0].split(","))
    return names if seen else None


def public_callables():
    for module in MODULES[:-1]:
        for name in module.__all__:
            obj = getattr(module, name)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                yield f"{module.__name__}.{name}", obj


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_all_is_stated_and_resolves(module):
    assert module.__all__ and len(set(module.__all__)) == len(module.__all__)
    for name in module.__all__:
        assert getattr(module, name) is not None, f"{module.__name__}.{name}"


@pytest.mark.parametrize("item", list(public_callables()), ids=lambda item: item[0])
def test_every_documented_parameter_exists_and_is_complete(item):
    name, obj = item
    assert inspect.getdoc(obj), f"{name} has no docstring"
    target = obj.__init__ if inspect.isclass(obj) else obj
    if inspect.isclass(obj) and target is object.__init__:
        return
    documented = documented_parameters(obj)
    if documented is None:  # short docstrings say it in prose; dataclasses list Attributes
        return
    signature = [p for p in inspect.signature(target).parameters if p != "self"]
    assert documented == signature, f"{name}: documents {documented}, takes {signature}"


def test_the_main_entry_points_have_a_parameters_section():
    for obj in (telemetry.encode, telemetry.decode, ld08.decode_packet, ld08.encode_packet,
                natnet.parse_frame, natnet.encode_frame, commands.format_command,
                commands.parse_command_line, commands.sign_datagram, commands.verify_datagram,
                commands.load_key, hardware.SerialCarDriver, hardware.TelemetryListener,
                hardware.NatNetClient, hardware.LD08Reader, lines.parse_esp32_line):
        assert documented_parameters(obj) is not None, obj.__qualname__


def test_protocol_error_is_a_value_error_and_a_forceinv_error():
    from forceinv.errors import ForceinvError

    assert issubclass(hardware.ProtocolError, ValueError)
    assert issubclass(hardware.ProtocolError, ForceinvError)


def test_importing_the_package_loads_neither_serial_nor_mcap():
    code = ("import sys, forceinv.hardware; "
            "print(any(m in sys.modules for m in ('serial', 'mcap', 'mujoco')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout.strip()
    assert out == "False"
    importlib.import_module("forceinv.hardware.scan")
