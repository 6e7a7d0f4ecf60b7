"""Identification manoeuvres: specs, logs, the v_y convention, the default sets."""

import math

import numpy as np
import pytest

from forceinv import params
from forceinv.calibration.manoeuvres import (
    LEAD_TIME,
    STATE_FIELDS,
    ManoeuvreSpec,
    characteristic_speed,
    default_manoeuvres,
    roll_axis_height,
    run_manoeuvre,
)
from forceinv.plants import ModelPlant
from forceinv.plants.mujoco import MujocoPlant

SEDAN = params.load_preset("thesis_sedan")
F1TENTH = params.load_preset("f1tenth")


@pytest.mark.parametrize("kwargs, message", [
    (dict(kind="slalom", speed=5.0), "unknown manoeuvre kind"),
    (dict(kind="circle", speed=0.0), "speed"),
    (dict(kind="circle", speed=math.nan), "speed"),
    (dict(kind="circle", speed=5.0, steer=math.inf), "steer"),
    (dict(kind="circle", speed=5.0, duration=0.1), "duration"),
    (dict(kind="sine_steer", speed=5.0, steer=0.1, frequency=0.0), "frequency"),
])
def test_bad_specs_are_rejected_with_the_field_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ManoeuvreSpec(**kwargs)


def test_steer_programmes():
    circle = ManoeuvreSpec("circle", 10.0, 0.1, 4.0)
    assert circle.steer_command(0.0) == 0.0
    assert circle.steer_command(LEAD_TIME + 0.25) == pytest.approx(0.05)
    assert circle.steer_command(3.0) == pytest.approx(0.1)
    step = ManoeuvreSpec("steer_step", 10.0, -0.05, 2.0)
    assert step.steer_command(LEAD_TIME - 1e-9) == 0.0 and step.steer_command(LEAD_TIME) == -0.05
    sine = ManoeuvreSpec("sine_steer", 10.0, 0.02, 4.0, frequency=0.5)
    assert sine.steer_command(LEAD_TIME + 0.5) == pytest.approx(0.02)
    ramp = ManoeuvreSpec("ramp_steer", 10.0, 0.2, 4.2)
    assert ramp.steer_command(4.2) == pytest.approx(0.2)
    assert ManoeuvreSpec("coast_down", 10.0, 0.3, 4.0).steer_command(2.0) == 0.0


def test_a_circle_on_the_model_plant_logs_states_commands_and_a_steady_summary():
    spec = ManoeuvreSpec("circle", 12.0, 0.03, 4.0)
    log = run_manoeuvre(ModelPlant(SEDAN), SEDAN, spec)
    n = int(round(4.0 / 0.004))
    assert log.states.shape == (n + 1, len(STATE_FIELDS)) and log.commands.shape == (n, 2)
    assert not log.truncated and log.roll_axis_height == 0.0
    assert log.time[-1] == pytest.approx(4.0)
    # the speed loop holds the speed; steady yaw rate and lateral acceleration are consistent
    s = log.summary
    assert s["speed"] == pytest.approx(12.0, rel=2e-3)
    assert s["lateral_accel"] == pytest.approx(s["speed"] * s["yaw_rate"], rel=1e-3)
    assert s["yaw_rate"] > 0 and s["steer"] == pytest.approx(0.03, rel=1e-3)
    # a positive steer turns left (ISO), and commands stay inside the vehicle limits
    assert np.all(np.abs(log.commands[:, 1]) <= SEDAN.steer_max)
    assert np.all(log.commands[:, 0] <= SEDAN.mass * SEDAN.accel_max)


def test_commands_are_clipped_to_the_vehicle_limits():
    spec = ManoeuvreSpec("steer_step", 8.0, 2.0, 0.6)  # far beyond steer_max
    log = run_manoeuvre(ModelPlant(SEDAN), SEDAN, spec)
    assert np.max(np.abs(log.commands[:, 1])) == pytest.approx(SEDAN.steer_max)


def test_a_coast_down_applies_no_drive_and_slows_down():
    log = run_manoeuvre(ModelPlant(SEDAN), SEDAN, ManoeuvreSpec("coast_down", 20.0, duration=2.0))
    assert np.all(log.commands == 0.0)
    assert log.summary["end_speed"] < log.summary["start_speed"]
    drag = 0.5 * SEDAN.air_density * SEDAN.drag_coefficient * SEDAN.frontal_area
    assert log.summary["mean_decel"] == pytest.approx(drag * 20.0 ** 2 / SEDAN.mass, rel=0.03)


def test_mujoco_observes_the_ground_level_lateral_velocity():
    """The CG swings sideways with roll; MujocoPlant reports v_y at the roll axis (the ground),
    v_y = v_y,CG + h droll/dt, the model's convention, so the logs need no correction."""
    plant = MujocoPlant(SEDAN)
    assert roll_axis_height(plant, SEDAN) == 0.0 == roll_axis_height(ModelPlant(SEDAN), SEDAN)
    spec = ManoeuvreSpec("steer_step", 10.0, 0.06, 0.5)
    log = run_manoeuvre(plant, SEDAN, spec)
    roll_rate = log.column("roll_rate")
    assert np.max(np.abs(roll_rate)) > 0.1  # the sedan rolls visibly in a step
    # the CG's own lateral velocity, straight from the sensors, differs by h * roll_rate
    observation = plant.observe()
    sd = plant.data.sensordata
    w_body = sd[plant._s_gyro]
    from forceinv.plants.mujoco.plant import _quat_to_matrix
    rot = _quat_to_matrix(*sd[plant._s_quat])
    v_world = [sum(rot[i][j] * sd[plant._s_vel][j] for j in range(3)) for i in range(2)]
    c, s_ = math.cos(observation.yaw), math.sin(observation.yaw)
    v_y_cg = -s_ * v_world[0] + c * v_world[1]
    pitch = -math.asin(max(-1.0, min(1.0, rot[2][0])))
    rate = w_body[0] + (
        w_body[1] * math.sin(observation.roll) + w_body[2] * math.cos(observation.roll)
    ) * math.tan(pitch)
    assert observation.v_y == pytest.approx(v_y_cg + SEDAN.cg_height * rate, abs=1e-9)


@pytest.mark.parametrize("preset", [SEDAN, F1TENTH], ids=["thesis_sedan", "f1tenth"])
def test_default_sets_scale_with_the_car_and_hold_out_other_conditions(preset):
    train = default_manoeuvres(preset, "train")
    heldout = default_manoeuvres(preset, "heldout")
    kinds = {s.kind for s in train}
    assert kinds == {"circle", "steer_step", "coast_down", "sine_steer", "ramp_steer"}
    assert not set(train) & set(heldout)
    # every kind is held out at speeds it is not trained at
    assert not {(s.kind, round(s.speed, 6)) for s in heldout} & {
        (s.kind, round(s.speed, 6)) for s in train
    }
    v_c = characteristic_speed(preset)
    for spec in train + heldout:
        assert 1.5 * v_c <= spec.speed <= 5.0 * v_c
        assert abs(spec.steer) <= 0.95 * preset.steer_max + 1e-12
    total = sum(s.duration for s in train + heldout)
    assert total < 200.0
    reduced = default_manoeuvres(preset, "train", reduced=True)
    assert sum(s.duration for s in reduced) < sum(s.duration for s in train) / 2
    with pytest.raises(ValueError, match="split"):
        default_manoeuvres(preset, "validation")
