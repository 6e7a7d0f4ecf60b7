"""`forceinv calibrate --log`: the fit recovers a known parameter change from a recorded
session (motion capture from the true pose, PWM commands)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mcap")

from forceinv import params as parameters  # noqa: E402
from forceinv.cli import main  # noqa: E402
from forceinv.errors import OptionError  # noqa: E402
from forceinv.hardware.log_calibration import (  # noqa: E402
    calibrate_from_log,
    session_manoeuvres,
)
from forceinv.hardware.pwm import PwmMap  # noqa: E402
from forceinv.hardware.replay import load_log, simulate_session  # noqa: E402

STIFFNESS_SCALE = 0.7
DURATION = 14.0


def program(t: float) -> tuple[float, float]:
    """Stand, then 7 s cycles: accelerate, weave, a steer step, coast straight."""
    if t < 0.3:
        return 1500.0, 1500.0
    u = t % 7.0
    if u < 1.5:
        return 1620.0, 1500.0
    if u < 4.0:
        return 1560.0, round(1500.0 + 150.0 * math.sin(2 * math.pi * 0.8 * (u - 1.5)))
    if u < 4.6:
        return 1560.0, 1600.0
    return 1500.0, 1500.0


@pytest.fixture(scope="module")
def truth():
    base = parameters.resolve("f1tenth")
    return base.replace(
        tire_cornering_stiffness_front=STIFFNESS_SCALE * base.tire.cornering_stiffness_front,
        tire_cornering_stiffness_rear=STIFFNESS_SCALE * base.tire.cornering_stiffness_rear)


@pytest.fixture(scope="module")
def session(tmp_path_factory, truth):
    from forceinv.plants import ModelPlant

    path = tmp_path_factory.mktemp("calibrate") / "session.mcap"
    simulate_session(path, ModelPlant(truth, dt=0.004), PwmMap.from_preset("f1tenth"),
                     program, DURATION)
    return path


def test_mocap_states_match_the_true_motion(session, truth):
    """Smoothing and differencing the 120 Hz poses gives the body-frame velocities."""
    from forceinv.interfaces import Command, Observation
    from forceinv.plants import ModelPlant

    pwm = PwmMap.from_preset("f1tenth")
    plant = ModelPlant(truth, dt=0.004)
    plant.reset(Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=0.0))
    rows = []
    for k in range(int(DURATION / 0.004)):
        held = 0.02 * math.floor(k * 0.004 / 0.02 + 1e-9)  # the 50 Hz command in force
        observation = plant.step(Command(*pwm.to_command(*program(held))), 0.004)
        rows.append((observation.time, observation.v_x, observation.v_y, observation.yaw_rate))
    rows = np.array(rows)
    segments = session_manoeuvres(load_log(session), parameters.resolve("f1tenth"), pwm)
    kinds = [s.spec.kind for s in segments]
    assert kinds.count("coast_down") == 2 and kinds.count("steer_step") >= 2
    for segment in segments:
        time = segment.time + segment.summary["log_start"]
        assert segment.column("v_x").min() >= 0.5
        for name, column, tolerance in (("v_x", 1, 0.01), ("v_y", 2, 0.01),
                                        ("yaw_rate", 3, 0.05)):
            reference = np.interp(time, rows[:, 0], rows[:, column])
            error = np.sqrt(np.mean((segment.column(name) - reference) ** 2))
            assert error < tolerance, (segment.spec.kind, name, error)


def test_calibration_recovers_the_stiffness_change(session, truth):
    result = calibrate_from_log(session, "f1tenth",
                                fitted=("cornering_stiffness_front", "cornering_stiffness_rear",
                                        "drag_coefficient"))
    for axle in ("front", "rear"):
        name = f"cornering_stiffness_{axle}"
        true = getattr(truth.tire, name)
        assert result.after[name] == pytest.approx(true, rel=0.03), name
        assert result.before[name] == pytest.approx(true / STIFFNESS_SCALE)
    assert result.after["drag_coefficient"] == pytest.approx(0.8, rel=0.25)
    assert result.train_after.normalized < 0.2 * result.train_before.normalized
    assert result.heldout_after is not None


def test_calibrate_log_command_writes_the_parameter_file(session, truth, tmp_path, capsys):
    out = tmp_path / "car.toml"
    assert main(["calibrate", "--log", str(session), "--out", str(out), "-q"]) == 0
    text = capsys.readouterr().out
    assert "cornering_stiffness_front" in text and f"wrote {out}" in text
    fitted = parameters.load(out)
    assert fitted.tire.cornering_stiffness_front == pytest.approx(
        truth.tire.cornering_stiffness_front, rel=0.05)
    assert fitted.tire.cornering_stiffness_rear == pytest.approx(
        truth.tire.cornering_stiffness_rear, rel=0.05)
    assert fitted.steer_lag == truth.steer_lag  # not observable from a log: kept
    assert "calibrated from the recorded session session.mcap" in out.read_text()


def test_calibrate_log_rejects_plant_options(session, tmp_path, capsys):
    assert main(["calibrate", "--log", str(session), "--tire", "contact", "--out",
                 str(tmp_path / "x.toml")]) == 2
    assert "--tire applies to a plant" in capsys.readouterr().err
    with pytest.raises(OptionError, match="steer_lag"):
        calibrate_from_log(session, fitted=("steer_lag",))
