"""docs/envs.md runs as written and documents every option; `forceinv bench env` works."""

import json
import re
from pathlib import Path

import pytest

gymnasium = pytest.importorskip("gymnasium")

from forceinv import cli  # noqa: E402
from forceinv.envs import PathTrackingEnv, RaceCarEnv  # noqa: E402

DOC = Path(__file__).resolve().parents[2] / "docs" / "envs.md"


def test_the_documented_example_runs():
    block = re.search(r"```python\n(.*?)```", DOC.read_text(), re.S).group(1)
    exec(compile(block, str(DOC), "exec"), {})


@pytest.mark.parametrize("env_class", [PathTrackingEnv, RaceCarEnv])
def test_every_option_is_documented(env_class):
    text = DOC.read_text()
    for option in env_class.OPTIONS:
        assert option in env_class.__doc__, f"{env_class.__name__} docstring lacks {option}"
        assert f"`{option}`" in text, f"docs/envs.md lacks {option}"


def test_bench_env_writes_its_table(tmp_path, capsys):
    status = cli.main(["bench", "env", "--envs", "PathTracking-v0", "--steps", "300",
                       "--repeats", "2", "--actions", "drive", "--out", str(tmp_path),
                       "--quiet"])
    assert status == 0
    rows = json.loads((tmp_path / "env_speed.json").read_text())["rows"]
    assert [(r["env"], r["actions"], r["repeats"]) for r in rows] == [
        ("forceinv/PathTracking-v0", "drive", 2)]
    assert rows[0]["steps_per_s"] > 0
    assert "forceinv/PathTracking-v0" in capsys.readouterr().out


def test_bench_env_refuses_an_unknown_environment(capsys):
    assert cli.main(["bench", "env", "--envs", "CartPole-v1"]) == 2
    assert "unknown environment" in capsys.readouterr().err
