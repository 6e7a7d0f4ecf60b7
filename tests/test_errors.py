"""The exception hierarchy and the CLI's error boundary: user errors exit 2 with one line."""

from __future__ import annotations

import re

import pytest

from forceinv import cli, control, errors, params, paths

USER_ERRORS = [errors.ParameterError, errors.OptionError, errors.PathError, errors.SolverError,
               errors.ObservationError, errors.CommandError, errors.ModelInputError]


@pytest.mark.parametrize("error", USER_ERRORS)
def test_user_errors_are_forceinv_errors_and_value_errors(error):
    assert issubclass(error, errors.ForceinvError) and issubclass(error, ValueError)


def test_simulation_error_is_a_floating_point_error():
    assert issubclass(errors.SimulationError, errors.ForceinvError)
    assert issubclass(errors.SimulationError, FloatingPointError)


def test_contract_error_is_a_runtime_error():
    assert issubclass(errors.ContractError, errors.ForceinvError)
    assert issubclass(errors.ContractError, RuntimeError)
    assert not issubclass(errors.ContractError, ValueError)


def test_library_raises_the_specific_classes(tmp_path):
    with pytest.raises(errors.ParameterError, match="unknown preset"):
        params.load_preset("warp_drive")
    with pytest.raises(errors.ParameterError, match="mass"):
        params.load_preset("thesis_sedan").replace(mass=float("nan"))
    with pytest.raises(errors.PathError, match="unknown reference path"):
        paths.make("moon")
    bad = tmp_path / "bad.csv"
    bad.write_text("# x_m,y_m\n0,0\n1,abc\n")
    with pytest.raises(errors.PathError, match="line 3"):
        paths.load_path(bad)
    with pytest.raises(errors.OptionError, match="unknown controller"):
        control.make("warp_drive")


def _run_cli(argv, capsys) -> tuple[int, list[str]]:
    status = cli.main(argv)
    return status, capsys.readouterr().err.strip().splitlines()


def _sedan_toml_with(tmp_path, field: str, value: str):
    sedan = params.load_preset("thesis_sedan")
    file = tmp_path / "car.toml"
    params.save(sedan, file)
    lines = [f"{field} = {value}" if line.split("=")[0].strip() == field else line
             for line in file.read_text().splitlines()]
    file.write_text("\n".join(lines) + "\n")
    return file


@pytest.mark.parametrize("case", ["unknown_controller", "unknown_path_option", "no_internal_model",
                                  "unknown_internal_model", "malformed_track", "nan_parameter",
                                  "unknown_preset"])
def test_user_mistakes_exit_2_with_one_error_line(case, tmp_path, capsys):
    out = str(tmp_path / "out")
    run = ["run", "--path", "ellipse", "--speed", "5", "--out", out]
    if case == "unknown_controller":
        argv = ["run", "--controller", "warp_drive", *run[1:]]
        needle = "unknown controller 'warp_drive'"
    elif case == "unknown_path_option":
        argv = ["run", "--controller", "stanley", "--path", "circle(warp=1)", "--speed", "5",
                "--out", out]
        needle = "bad option for path 'circle'"
    elif case == "no_internal_model":
        argv, needle = [*run, "--controller", "stanley", "--mu-assumed", "0.5"], "no internal model"
    elif case == "unknown_internal_model":
        argv = [*run, "--controller", "map", "--internal-model", "warp"]
        needle = "unknown internal model 'warp'"
    elif case == "malformed_track":
        track = tmp_path / "track.csv"
        track.write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n0,0,1,1\n1,0,1\n")
        argv = ["run", "--controller", "stanley", "--path", str(track), "--speed", "5",
                "--out", out]
        needle = "line 3"
    elif case == "nan_parameter":
        argv = ["params", "show", str(_sedan_toml_with(tmp_path, "mass", "nan"))]
        needle = "mass"
    else:
        argv, needle = ["simulate", "--preset", "warp_drive"], "neither a preset"
    status, err = _run_cli(argv, capsys)
    assert status == 2
    assert len(err) == 1 and err[0].startswith("forceinv: error:"), err
    assert needle in err[0]
    assert not (tmp_path / "out").exists()


def test_a_programming_error_keeps_its_traceback_with_forceinv_debug(monkeypatch, capsys):
    def broken(args):
        raise ValueError("a bug, not a user mistake")

    monkeypatch.setattr(cli, "_cmd_controllers", broken)
    monkeypatch.setenv("FORCEINV_DEBUG", "1")
    with pytest.raises(ValueError, match="a bug"):
        cli.main(["controllers"])
    monkeypatch.delenv("FORCEINV_DEBUG")
    assert cli.main(["controllers"]) == 3
    assert capsys.readouterr().err.startswith("forceinv: internal error: ValueError: a bug")


@pytest.mark.parametrize("field,value", [("speed", 1e300), ("speed", 201.0),
                                         ("start_speed", 1e300)])
def test_run_spec_bounds_the_speeds(field, value):
    from forceinv.bench.experiment import RunSpec

    changes = {"speed": 5.0, field: value}
    with pytest.raises(errors.OptionError, match=re.escape(f"invalid {field}={value!r}") + ".*200"):
        RunSpec(controller="stanley", path="ellipse", **changes)


def test_controllers_lists_every_name_with_its_kind(capsys):
    assert cli.main(["controllers"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == control.names()
    kinds = dict(line.split()[:2] for line in lines)
    assert kinds["stanley"] == "geometric" and kinds["mpc"] == "model-based"
