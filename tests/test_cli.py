import math

import numpy as np
import pytest

from forceinv import cli, params
from forceinv.errors import SimulationError
from forceinv.params import load_preset
from forceinv.sim.steer_step import run_steer_step
from forceinv.vehicle.parameter_vector import ModelConfig


def test_simulate_linear_tires_matches_theory(capsys):
    assert cli.main(["simulate", "--tire", "linear", "--no-load-transfer", "--no-roll", "--no-aero",
                     "--steer-deg", "0.5", "--duration", "5"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("yaw rate"))
    assert float(row.split()[-3]) == pytest.approx(1.0, abs=2e-3)  # ratio column


def test_steer_step_pacejka_understeers_a_little_more_than_linear():
    p = load_preset("thesis_sedan")
    result = run_steer_step(p, speed=15.0, steer=math.radians(2.0))
    assert 0.9 < result.yaw_rate / result.yaw_rate_linear < 1.0
    assert result.yaw_rate > 0 and result.lateral_accel > 0 and result.roll > 0
    assert result.rise_time < 1.0


def test_steer_step_writes_csv(tmp_path, capsys):
    assert cli.main(["simulate", "--duration", "2", "--out", str(tmp_path)]) == 0
    lines = (tmp_path / "steer_step.csv").read_text().splitlines()
    assert lines[0].startswith("time,x,y,yaw,v_x") and len(lines) == 502


def test_params_list_and_show(capsys):
    assert cli.main(["params", "list"]) == 0
    assert "thesis_sedan" in capsys.readouterr().out
    assert cli.main(["params", "show", "thesis_sedan"]) == 0
    out = capsys.readouterr().out
    assert "steer_max_deg                = 24.000 deg" in out


@pytest.mark.parametrize("argv,needle", [
    (["params", "show", "nope"], "neither a preset"),
    (["simulate", "--speed", "nan"], "invalid speed=nan"),
    (["simulate", "--steer-deg", "40"], "invalid steer"),
    (["simulate", "--preset", "missing.toml"], "parameter file not found"),
    (["bench", "models", "--models", "warp"], "unknown model"),
])
def test_user_errors_exit_2_with_one_line(argv, needle, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("forceinv: error:") and needle in err[0]


def test_bench_models_small_run(capsys, tmp_path):
    assert cli.main(["bench", "models", "--models", "enhanced", "--n", "2000", "--repeats", "1",
                     "--out", str(tmp_path)]) == 0
    assert (tmp_path / "model_speed.json").is_file()
    assert "enhanced" in capsys.readouterr().out


def test_invalid_config_rejected():
    with pytest.raises(ValueError, match="tire='magic'"):
        ModelConfig(tire="magic")


def _sedan_file_with(tmp_path, field: str, value: str):
    """The thesis sedan as a TOML file with one ``[vehicle]`` field's text replaced."""
    file = tmp_path / "car.toml"
    params.save(load_preset("thesis_sedan"), file)
    lines = [f"{field} = {value}" if line.split("=")[0].strip() == field else line
             for line in file.read_text().splitlines()]
    file.write_text("\n".join(lines) + "\n")
    return file


def _one_error_line(capsys) -> str:
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("forceinv: error:"), err
    return err[0]


# Issue 12, finding 10: an absurd parameter file used to print a NaN table with exit 0.
@pytest.mark.parametrize("field,value", [("yaw_inertia", "1e-12"), ("mass", "1e308")])
def test_simulate_with_an_absurd_parameter_file_exits_2(field, value, tmp_path, capsys):
    file = _sedan_file_with(tmp_path, field, value)
    assert cli.main(["simulate", "--preset", str(file)]) == 2
    assert f"{field}={float(value)!r}" in _one_error_line(capsys)


def test_simulate_reports_a_blown_up_simulation_instead_of_numbers(monkeypatch, capsys):
    from forceinv.sim import steer_step

    class BlowingUp:
        @staticmethod
        def rk4_step(kernel, state, command, p, dt):
            return np.full_like(state, np.nan)

    monkeypatch.setattr(steer_step, "integrators", BlowingUp)
    assert cli.main(["simulate", "--duration", "2"]) == 2
    assert "non-finite" in _one_error_line(capsys)
    assert capsys.readouterr().out == ""
    with pytest.raises(SimulationError, match="non-finite"):
        run_steer_step(load_preset("thesis_sedan"), speed=15.0, steer=0.01, duration=2.0)


# Issue 12, finding 11: absurd sizes are refused before anything is allocated.
@pytest.mark.parametrize("argv,needle", [
    (["simulate", "--duration", "1e7"], "invalid duration=10000000.0"),
    (["simulate", "--speed", "1e300"], "invalid speed=1e+300"),
    (["run", "--controller", "stanley", "--path", "ellipse", "--speed", "1e300"],
     "invalid speed=1e+300"),
    (["run", "--controller", "stanley", "--path", "ellipse", "--speed", "5",
      "--start-speed", "1e300"], "invalid start_speed=1e+300"),
    (["run", "--controller", "stanley", "--path", "circle(radius=1e9)", "--speed", "5"],
     "samples"),
], ids=["duration", "simulate_speed", "run_speed", "start_speed", "huge_path"])
def test_absurd_sizes_exit_2_with_one_line(argv, needle, tmp_path, capsys):
    if argv[0] == "run":
        argv = [*argv, "--out", str(tmp_path / "out")]
    assert cli.main(argv) == 2
    assert needle in _one_error_line(capsys)
    assert not (tmp_path / "out").exists()


def test_an_internal_error_exits_3_with_one_line_and_a_hint(monkeypatch, capsys):
    def broken(args):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(cli, "_cmd_controllers", broken)
    monkeypatch.delenv("FORCEINV_DEBUG", raising=False)
    assert cli.main(["controllers"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("forceinv: internal error: ZeroDivisionError: float division by zero")
    assert "report" in err[0] and "FORCEINV_DEBUG=1" in err[0]
    monkeypatch.setenv("FORCEINV_DEBUG", "1")
    with pytest.raises(ZeroDivisionError):
        cli.main(["controllers"])
