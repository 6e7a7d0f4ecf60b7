"""`forceinv analyze`: the linearisation, controllability and slip relations of a preset."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from forceinv import analyze_command, cli
from forceinv.params import load_preset
from forceinv.planning.steady_state import steady_state
from forceinv.vehicle import analysis


def _json(capsys, *argv):
    assert cli.main(["analyze", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_kinematic_text_shows_eq_4_full_rank_and_the_steady_slip(capsys):
    assert cli.main(["analyze", "--preset", "thesis_sedan", "--speed", "10",
                     "--steer-deg", "2"]) == 0
    out = capsys.readouterr().out
    car = load_preset("thesis_sedan")
    steer = math.radians(2.0)
    yaw_row = next(line for line in out.splitlines() if line.startswith("yaw "))
    assert float(yaw_row.split()[-1]) == pytest.approx(math.tan(steer) / car.wheelbase, rel=1e-5)
    assert "rank 4 of 4 (controllable)" in out
    assert "eq. 56" in out and "lost direction" not in out


def test_standstill_shows_the_rank_loss_of_eq_5(capsys):
    assert cli.main(["analyze", "--speed", "0"]) == 0
    out = capsys.readouterr().out
    assert "rank 2 of 4 (rank loss)" in out
    assert "y 1.000, yaw 1.000" in out and out.count("lost direction:") == 2
    assert f"undefined below {analysis.MIN_SLIP_SPEED:g} m/s" in out


def test_json_holds_the_same_numbers_as_the_library(capsys):
    result = _json(capsys, "--speed", "12", "--steer-deg", "-3")
    car = load_preset("thesis_sedan")
    steer = math.radians(-3.0)
    point = result["operating_point"]
    assert point["state_names"] == ["x", "y", "yaw", "v"]
    assert point["command_names"] == ["accel", "steer"]
    A, B = analysis.kinematic_linearization(car, [0, 0, 0, 12.0], [0.0, steer])
    np.testing.assert_allclose(result["A"], A)
    np.testing.assert_allclose(result["B"], B)
    assert result["controllability"]["rank"] == 4
    slip = result["slip"]
    # steady circle: slip constant, course turning with the yaw rate (a right turn here)
    yaw_rate = 12.0 * math.tan(steer) / car.wheelbase
    assert slip["yaw_rate"] == pytest.approx(yaw_rate)
    assert slip["course_rate"] == pytest.approx(yaw_rate) and yaw_rate < 0
    assert slip["body_slip_rate"] == pytest.approx(0.0, abs=1e-12)
    assert slip["body_slip_rate_from_accel"] == pytest.approx(0.0, abs=1e-12)
    # the kinematic body slip at the CG: tan(beta) = b tan(steer) / L
    assert math.tan(slip["body_slip"]) == pytest.approx(car.cg_to_rear * math.tan(steer)
                                                        / car.wheelbase)


def test_dynamic_model_at_steady_cornering(capsys):
    result = _json(capsys, "--preset", "f1tenth", "--model", "dynamic", "--speed", "5",
                   "--steer-deg", "4")
    solved = steady_state("dynamic", load_preset("f1tenth"), 5.0, math.radians(4.0))
    slip = result["slip"]
    assert slip["body_slip"] == pytest.approx(solved.side_slip, rel=1e-9)
    assert slip["course_rate"] == pytest.approx(solved.yaw_rate, rel=1e-6)
    assert slip["a_y"] == pytest.approx(solved.lateral_accel, rel=1e-6)
    assert result["controllability"]["rank"] == 6
    assert np.shape(result["A"]) == (6, 6) and np.shape(result["B"]) == (6, 2)


def test_dynamic_low_speed_branch_is_named_in_the_text(capsys):
    assert cli.main(["analyze", "--preset", "f1tenth", "--model", "dynamic", "--speed", "0.3",
                     "--steer-deg", "3"]) == 0
    out = capsys.readouterr().out
    assert "kinematic relaxation branch" in out and "rank 5 of 6" in out


def test_analyze_is_listed_in_the_help(capsys):
    assert cli.main(["--help"]) == 0
    assert "analyze" in capsys.readouterr().out


@pytest.mark.parametrize("argv,needle", [
    (["--speed", "nan"], "invalid speed=nan"),
    (["--speed", "-1"], "invalid speed=-1.0"),
    (["--speed", "10", "--steer-deg", "40"], "invalid steer"),
    (["--speed", "10", "--preset", "nope"], "neither a preset"),
    (["--speed", "10", "--model", "warp"], "invalid choice"),
    (["--steer-deg", "1"], "--speed"),
    (["--preset", "f1tenth", "--model", "dynamic", "--speed", "20", "--steer-deg", "20"],
     "beyond the grip"),
    (["--model", "dynamic", "--speed", "0.5"], "switch speed"),
])
def test_user_errors_exit_2_with_one_line(argv, needle, capsys):
    assert cli.main(["analyze", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("forceinv: error:") and needle in err[0], err


def test_operating_point_refuses_an_unknown_model():
    with pytest.raises(ValueError, match="unknown model"):
        analyze_command.operating_point(load_preset("f1tenth"), "enhanced", 3.0, 0.0)
