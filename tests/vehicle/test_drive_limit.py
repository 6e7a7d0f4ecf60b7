"""The CommonRoad / F1TENTH drive limit: above v_switch a_max v_switch / v, speed limits, off
by default (every other preset unchanged), in the single-track model and both plants."""

import math

import numpy as np
import pytest

from forceinv import params
from forceinv.control.base import Command, Observation
from forceinv.errors import CommandError, ParameterError
from forceinv.plants import ModelPlant
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle import resistance_force, single_track
from forceinv.vehicle.drive_limit import (
    limit_acceleration_packed,
    limit_drive_force,
    limit_drive_force_packed,
)

F1TENTH = params.load_preset("f1tenth")
OTHERS = [name for name in params.preset_names() if name != "f1tenth"]


def _single_track_accel(p, speed, demand):
    state = np.zeros(7)
    state[single_track.V] = speed
    return single_track.derivatives(state, [0.0, demand], p)[single_track.V]


def test_the_f1tenth_preset_carries_the_gym_limits():
    assert F1TENTH.accel_switch_speed == 7.319
    assert (F1TENTH.speed_min, F1TENTH.speed_max) == (-5.0, 20.0)


@pytest.mark.parametrize("factor", [0.3, 0.99, 1.0])
def test_below_v_switch_the_full_acceleration_is_available(factor):
    speed = factor * F1TENTH.accel_switch_speed
    assert _single_track_accel(F1TENTH, speed, 100.0) == F1TENTH.accel_max
    assert _single_track_accel(F1TENTH, speed, 3.0) == 3.0
    assert limit_drive_force(speed, 1e4, F1TENTH) == F1TENTH.mass * F1TENTH.accel_max


def test_at_twice_v_switch_the_achievable_acceleration_is_halved():
    speed = 2.0 * F1TENTH.accel_switch_speed
    assert _single_track_accel(F1TENTH, speed, 100.0) == pytest.approx(0.5 * F1TENTH.accel_max)
    assert limit_drive_force(speed, 1e4, F1TENTH) == pytest.approx(
        0.5 * F1TENTH.mass * F1TENTH.accel_max)
    # a demand inside the lowered limit and braking are untouched
    assert _single_track_accel(F1TENTH, speed, 2.0) == 2.0
    assert _single_track_accel(F1TENTH, speed, -100.0) == F1TENTH.accel_min
    # constant power above v_switch: a v is the same at every speed
    for speed in (8.0, 11.0, 19.0):
        assert _single_track_accel(F1TENTH, speed, 100.0) * speed == pytest.approx(
            F1TENTH.accel_max * F1TENTH.accel_switch_speed)


def test_past_a_speed_limit_the_drive_stops_pushing():
    assert _single_track_accel(F1TENTH, 20.0, 1.0) == 0.0
    assert _single_track_accel(F1TENTH, 20.0, -1.0) == -1.0  # braking still works
    assert _single_track_accel(F1TENTH, -5.0, -1.0) == 0.0
    assert _single_track_accel(F1TENTH, -5.0, 1.0) == 1.0


@pytest.mark.parametrize("name", OTHERS)
def test_other_presets_keep_the_plain_clip_bit_for_bit(name):
    preset = params.load_preset(name)
    assert (preset.accel_switch_speed, preset.speed_min, preset.speed_max) == (None, None, None)
    p = pv.pack(preset)
    rng = np.random.default_rng(3)
    for speed, demand in zip(rng.uniform(-60, 200, 200), rng.uniform(-30, 30, 200), strict=True):
        force = demand * preset.mass
        old = min(max(force, preset.mass * preset.accel_min), preset.mass * preset.accel_max)
        assert limit_drive_force_packed(speed, force, p) == old
        old_accel = min(max(demand, preset.accel_min), preset.accel_max)
        assert limit_acceleration_packed(speed, demand, p) == old_accel
    assert limit_drive_force_packed(150.0, math.inf, p) == preset.mass * preset.accel_max


def test_the_limit_can_be_switched_off_and_on():
    off = F1TENTH.replace(accel_switch_speed=None, speed_max=math.inf)
    assert off.accel_switch_speed is None and off.speed_max is None  # inf means off
    assert _single_track_accel(off, 30.0, 100.0) == F1TENTH.accel_max
    sedan = params.load_preset("thesis_sedan").replace(accel_switch_speed=10.0)
    assert _single_track_accel(sedan, 20.0, 100.0) == pytest.approx(0.5 * sedan.accel_max)


@pytest.mark.parametrize("field,value", [("accel_switch_speed", 0.0), ("accel_switch_speed", -1.0),
                                         ("speed_max", -3.0), ("speed_min", 2.0),
                                         ("speed_max", 500.0), ("body_width", 0.0),
                                         ("speed_min", math.nan)])
def test_bad_limits_are_parameter_errors(field, value):
    with pytest.raises(ParameterError, match=field):
        F1TENTH.replace(**{field: value})


def test_new_fields_round_trip_in_toml_and_unset_ones_stay_out(tmp_path):
    path = params.save(F1TENTH, tmp_path / "car.toml")
    assert params.load(path) == F1TENTH
    text = params.save(params.load_preset("thesis_sedan"), tmp_path / "sedan.toml").read_text()
    assert "accel_switch_speed" not in text and "body_width" not in text
    (tmp_path / "inf.toml").write_text(
        path.read_text().replace("accel_switch_speed = 7.319", "accel_switch_speed = inf"))
    assert params.load(tmp_path / "inf.toml").accel_switch_speed is None


def test_the_packed_vector_holds_the_limits_and_validates_them():
    p = pv.pack(F1TENTH)
    assert (p[pv.P_ACCEL_SWITCH_SPEED], p[pv.P_SPEED_MIN], p[pv.P_SPEED_MAX]) == (7.319, -5, 20)
    off = pv.validate(pv.pack(params.load_preset("thesis_sedan")))
    assert (off[pv.P_ACCEL_SWITCH_SPEED], off[pv.P_SPEED_MIN], off[pv.P_SPEED_MAX]) == (
        math.inf, -math.inf, math.inf)
    bad = p.copy()
    bad[pv.P_SPEED_MIN] = math.inf
    with pytest.raises(ParameterError, match="speed_min"):
        pv.validate(bad)
    bad = p.copy()
    bad[pv.P_MASS] = math.inf
    with pytest.raises(ParameterError, match="not finite: mass"):
        pv.validate(bad)


def test_limit_drive_force_refuses_nan():
    with pytest.raises(CommandError):
        limit_drive_force(math.nan, 1.0, F1TENTH)


@pytest.mark.parametrize("model", ["dynamic", "enhanced"])
def test_the_model_plant_applies_the_limit(model):
    plant = ModelPlant(F1TENTH, model=model)
    speed = 2.0 * F1TENTH.accel_switch_speed
    plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=speed))
    steer, force = plant.saturate(Command(0.0, 1e3))
    assert force == pytest.approx(0.5 * F1TENTH.mass * F1TENTH.accel_max)
    slow = ModelPlant(F1TENTH, model=model)
    slow.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=3.0))
    assert slow.saturate(Command(0.0, 1e3))[1] == F1TENTH.mass * F1TENTH.accel_max
    # the car accelerates at the constant-power limit (less the model's resistance) for 0.2 s
    before = plant.observe().v_x
    for _ in range(50):
        after = plant.step(Command(0.0, 1e3))
    mean_speed = 0.5 * (before + after.v_x)
    limit = F1TENTH.accel_max * F1TENTH.accel_switch_speed / mean_speed
    resistance = resistance_force(mean_speed, plant.model.pack(F1TENTH)) / F1TENTH.mass
    assert (after.v_x - before) / 0.2 == pytest.approx(limit - resistance, rel=0.01)
    assert limit < 0.5 * F1TENTH.accel_max
    with pytest.raises(CommandError):
        plant.saturate(Command(0.0, math.nan))


def test_the_mujoco_plant_applies_the_limit():
    pytest.importorskip("mujoco")
    from forceinv.plants import MujocoPlant

    plant = MujocoPlant(F1TENTH)
    plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=2.0 * F1TENTH.accel_switch_speed))
    assert plant.saturate(Command(0.0, 1e3))[1] == pytest.approx(
        0.5 * F1TENTH.mass * F1TENTH.accel_max, rel=1e-3)
    plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=3.0))
    assert plant.saturate(Command(0.0, 1e3))[1] == F1TENTH.mass * F1TENTH.accel_max
