"""`forceinv calibrate` (``python -m forceinv.calibration.command``): output file and bad input."""

import argparse
import subprocess
import sys
import tomllib

import pytest

from forceinv import params
from forceinv.calibration import command, pipeline


def _main(argv):
    return command.main([str(a) for a in argv])


def test_a_model_plant_calibration_writes_a_loadable_parameter_file(tmp_path, capsys):
    out = tmp_path / "sub" / "f1tenth_model.toml"
    assert (
        _main(["--plant", "model", "--preset", "f1tenth", "--reduced", "--quiet", "--out", out])
        == 0
    )
    written = params.load(out)
    preset = params.load_preset("f1tenth")
    assert written.tire.cornering_stiffness_front == pytest.approx(
        preset.tire.cornering_stiffness_front, rel=1e-3
    )
    assert written.steer_lag == pytest.approx(preset.steer_lag, rel=1e-3)
    assert written.name == "f1tenth_model_calibrated"
    description = tomllib.loads(out.read_text())["description"]
    assert "ModelPlant" in description and "preset f1tenth" in description
    assert pipeline.stored_fingerprint(description) == pipeline.fingerprint(preset, "model")
    assert "held-out" in description and "--plant model --preset f1tenth" in description
    stdout = capsys.readouterr().out
    assert "cornering_stiffness_front" in stdout and "held-out normalised RMSE" in stdout
    assert f"wrote {out}" in stdout


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--preset", "no_such_car", "--out", "x.toml"], "neither a preset"),
        (["--out", "params.json"], "must end in .toml"),
        (
            ["--plant", "model", "--tire", "calibrated", "--out", "x.toml"],
            "only to the mujoco plant",
        ),
        (["--plant", "model", "--plant-mu", "0.8", "--out", "x.toml"], "only to the mujoco plant"),
        (["--plant-mu", "-1", "--out", "x.toml"], "invalid plant_mu"),
        (["--plant-mu", "nan", "--out", "x.toml"], "invalid plant_mu"),
    ],
)
def test_bad_input_exits_2_with_one_clear_message(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("forceinv calibrate: error:") and message in err
    assert "Traceback" not in err
    assert not list(tmp_path.iterdir())  # nothing written


def test_a_folder_as_out_is_refused(tmp_path, capsys):
    folder = tmp_path / "out.toml"
    folder.mkdir()
    assert _main(["--plant", "model", "--out", folder]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_argparse_rejects_unknown_choices(capsys):
    with pytest.raises(SystemExit) as exit_info:
        _main(["--plant", "gazebo", "--out", "x.toml"])
    assert exit_info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_add_arguments_and_run_are_the_cli_contract(tmp_path):
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(["--preset", "thesis_sedan", "--out", str(tmp_path / "a.json")])
    assert args.plant == "mujoco" and args.tire is None and args.plant_mu is None
    with pytest.raises(ValueError, match=r"\.toml"):
        command.run(args)


def test_the_module_runs_as_a_script(tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "forceinv.calibration.command",
            "--preset",
            "nope",
            "--out",
            str(tmp_path / "x.toml"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert "forceinv calibrate: error:" in done.stderr and "nope" in done.stderr
