"""Every command in the README runs as written (the quick ones; the rest are tagged "minutes").

The shell blocks' ``forceinv`` lines run in order in one scratch folder (later
lines read what earlier ones wrote, as a reader's would); ``make`` lines and
lines whose comment says they take minutes are left out.  The Python blocks run
as scripts.
"""

from __future__ import annotations

import os
import re
import shlex
import stat
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
FENCE = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)


def _blocks(language: str) -> list[str]:
    return [body for lang, body in FENCE.findall(README.read_text()) if lang == language]


def _commands() -> list[str]:
    """The README's shell commands: continuation lines joined, comments stripped."""
    commands = []
    for block in _blocks("sh"):
        for line in block.replace("\\\n", " ").splitlines():
            code, _, comment = line.partition("  #")
            code = code.strip()
            if not code or code.startswith("#") or code.startswith("make "):
                continue
            if "minutes" in comment:
                continue
            commands.append(code)
    return commands


def test_the_readme_has_commands_and_python():
    commands = _commands()
    assert any(c.startswith("forceinv run") for c in commands)
    assert any(c.startswith(".venv/bin/forceinv") for c in commands)
    assert _blocks("python")


def _shim(folder: Path) -> dict:
    """An environment whose ``forceinv`` and ``.venv/bin/forceinv`` run this checkout."""
    script = f"#!/bin/sh\nexec {shlex.quote(sys.executable)} -m forceinv.cli \"$@\"\n"
    for target in (folder / "bin" / "forceinv", folder / ".venv" / "bin" / "forceinv"):
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(script)
        target.chmod(target.stat().st_mode | stat.S_IEXEC)
    env = dict(os.environ)
    env["PATH"] = f"{folder / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    source = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = source + os.pathsep + env.get("PYTHONPATH", "")
    env["FORCEINV_DEBUG"] = "1"  # a bug shows its traceback in the test log
    return env


def test_readme_shell_commands_run(tmp_path):
    env = _shim(tmp_path)
    for command in _commands():
        done = subprocess.run(["bash", "-c", command], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"{command}\n{done.stdout[-2000:]}\n{done.stderr[-4000:]}"
    # what the quickstart tells a reader to open exists
    assert (tmp_path / "results" / "quickstart" / "xy_cte.png").is_file()


@pytest.mark.parametrize("index", range(len(_blocks("python"))))
def test_readme_python_runs(tmp_path, index):
    code = _blocks("python")[index]
    env = _shim(tmp_path)
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-4000:]
