"""The package's trust boundaries (docs/security.md): no code from data, no shell.

forceinv reads parameters from TOML, paths from CSV and writes JSON/CSV/NPZ; nothing it
loads is executed.  This test fails as soon as a module in ``src/forceinv`` mentions one of
the ways Python runs code or starts processes from data, so a new one is a reviewed change
of docs/security.md, not an accident.
"""

from __future__ import annotations

import re
from pathlib import Path

import forceinv

FORBIDDEN = {
    "pickle": re.compile(r"pickle"),
    "marshal/shelve": re.compile(r"\b(marshal|shelve)\b"),
    "eval(": re.compile(r"\beval\s*\("),
    "exec(": re.compile(r"\bexec\s*\("),
    "__import__(": re.compile(r"\b__import__\s*\("),
    "subprocess": re.compile(r"subprocess"),
    "os.system/os.popen/os.exec*/os.spawn*": re.compile(r"\bos\.(system|popen|exec\w*|spawn\w*)"),
    "shell=True": re.compile(r"shell\s*=\s*True"),
}

ALLOWED: set[tuple[str, str]] = {
    ("hardware/twin.py", "subprocess"),  # cmake on firmware/, then build/firmware/forceinv_twin
    ("hardware/command.py", "subprocess"),  # the host loop: sys.executable -m forceinv.cli
}
"""(module path relative to src/forceinv, token) pairs reviewed in docs/security.md."""


def test_the_package_runs_no_code_from_data_and_starts_no_shell():
    root = Path(forceinv.__file__).parent
    sources = sorted(root.rglob("*.py"))
    assert len(sources) > 20
    found = []
    for source in sources:
        text = source.read_text(encoding="utf-8")
        for token, pattern in FORBIDDEN.items():
            for match in pattern.finditer(text):
                line = text.count("\n", 0, match.start()) + 1
                where = str(source.relative_to(root))
                if (where, token) not in ALLOWED:
                    found.append(f"{where}:{line}: {token}")
    assert not found, "see docs/security.md before adding: " + ", ".join(found)


def test_the_check_sees_a_forbidden_token():
    assert FORBIDDEN["pickle"].search("import pickle")
    assert FORBIDDEN["eval("].search("x = eval (text)")
    assert not FORBIDDEN["eval("].search("evaluate(x); model.evaluation")
    assert not FORBIDDEN["exec("].search("execute(plan)")
    assert FORBIDDEN["shell=True"].search("run(cmd, shell = True)")
