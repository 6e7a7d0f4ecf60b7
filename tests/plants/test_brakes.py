"""Brake and handbrake channels: Command, presets, and both plants (issue 14, sections 1, 4).

The numbers these tests measure (handbrake deceleration against mu g times the rear axle's
share of the load, brake stopping distance against the model) are printed with ``-s``.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from forceinv import params
from forceinv.errors import CommandError, ParameterError
from forceinv.interfaces import Command, Observation
from forceinv.params import GRAVITY
from forceinv.plants import ModelPlant
from forceinv.plants.mujoco import MujocoPlant

SEDAN = params.load_preset("thesis_sedan")
START = Observation(0.0, 0.0, 0.0, 0.0, v_x=10.0)


# ------------------------------------------------------------------ Command and presets
@pytest.mark.parametrize("field", ["brake", "handbrake"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -0.1, 1.5, "0.5", True, None])
def test_command_refuses_a_bad_brake_channel(field, value):
    with pytest.raises(CommandError, match=field):
        Command(0.0, 0.0, **{field: value})


def test_two_channel_command_has_brakes_released():
    command = Command(0.1, 200.0)
    assert (command.brake, command.handbrake) == (0.0, 0.0)
    assert Command(0.1, 200.0, 0.0, 0.0) == command
    assert Command(0.0, 0.0, brake=1, handbrake=0.25).brake == 1


@pytest.mark.parametrize("name", params.preset_names())
def test_every_preset_sets_the_brake_fields(name):
    preset = params.load_preset(name)
    assert preset.brake_force_max is not None and preset.handbrake_torque is not None
    assert 0.5 * preset.weight <= preset.brake_force_max <= 1.5 * preset.weight
    assert 0.4 <= preset.brake_bias <= 0.8
    # the handbrake locks the rear axle on dry road (mu F_zr0 R_w), with margin
    lock = preset.mu * preset.static_load_rear * preset.wheel_radius
    assert 1.5 * lock <= preset.handbrake_torque <= 3.0 * lock


def test_brake_fields_round_trip_and_are_validated(tmp_path):
    custom = SEDAN.replace(brake_force_max=12000.0, brake_bias=0.7, handbrake_torque=3000.0)
    loaded = params.load(params.save(custom, tmp_path / "car.toml"))
    assert (loaded.brake_force_max, loaded.brake_bias, loaded.handbrake_torque) == (
        12000.0, 0.7, 3000.0)
    bare = SEDAN.replace(brake_force_max=None, handbrake_torque=None)
    assert bare.brake_force_limit == pytest.approx(bare.weight)
    assert bare.handbrake_torque_limit == pytest.approx(
        2.0 * bare.mu * bare.static_load_rear * bare.wheel_radius)
    assert "brake_force_max" not in bare.to_dict()["vehicle"]
    for change, field in (({"brake_bias": 1.2}, "brake_bias"),
                          ({"brake_force_max": -1.0}, "brake_force_max"),
                          ({"brake_force_max": 10 * SEDAN.weight}, "brake_force_max"),
                          ({"handbrake_torque": 1e7}, "handbrake_torque")):
        with pytest.raises(ParameterError, match=field):
            SEDAN.replace(**change)


# ------------------------------------------------------------------ bad commands, both plants
@pytest.mark.parametrize("make", [lambda: ModelPlant(SEDAN), lambda: MujocoPlant(SEDAN)],
                         ids=["model", "mujoco"])
def test_a_bad_brake_never_reaches_the_plant(make):
    plant = make()
    plant.reset(START)
    before = plant.observe()
    mujoco_state = None
    if isinstance(plant, MujocoPlant):
        mujoco_state = (plant.data.qpos.copy(), plant.data.qvel.copy(),
                        plant.model.dof_frictionloss.copy())
    for value in (math.nan, 2.0, -1.0):
        for field in ("brake", "handbrake"):
            # a duck-typed command (a real Command refuses these values when it is made)
            fields = {"steer": 0.0, "drive_force": 0.0, "brake": 0.0, "handbrake": 0.0}
            fields[field] = value
            with pytest.raises(CommandError, match=field):
                plant.step(SimpleNamespace(**fields))
    assert plant.observe() == before
    if mujoco_state is not None:
        for saved, now in zip(mujoco_state, (plant.data.qpos, plant.data.qvel,
                                             plant.model.dof_frictionloss), strict=True):
            assert np.array_equal(saved, now)


def test_mujoco_zero_brakes_step_exactly_as_two_channels():
    runs = []
    for command in (Command(0.05, 800.0), Command(0.05, 800.0, 0.0, 0.0),
                    SimpleNamespace(steer=0.05, drive_force=800.0)):
        plant = MujocoPlant(SEDAN)
        plant.reset(START)
        runs.append([plant.step(command) for _ in range(50)])
    assert runs[0] == runs[1] == runs[2]


def test_mujoco_brakes_release():
    plant = MujocoPlant(SEDAN)
    plant.reset(START)
    for _ in range(10):
        plant.step(Command(0.0, 0.0, brake=0.5, handbrake=0.5))
    assert np.all(plant.model.dof_frictionloss[plant._spin_qvel] > 0.0)
    plant.step(Command(0.0, 0.0))
    assert np.all(plant.model.dof_frictionloss[plant._spin_qvel] == 0.0)
    plant.reset(START)
    assert np.all(plant.model.dof_frictionloss == 0.0)


# ------------------------------------------------------------------ physics (issue 14, sec. 1)
def _stop(plant, brake):
    observation = plant.reset(START)
    while observation.v_x > 0.01 and observation.time < 10.0:
        observation = plant.step(Command(0.0, 0.0, brake=brake))
    return observation


def test_mujoco_brake_stops_within_ten_percent_of_the_model_distance():
    model = _stop(ModelPlant(SEDAN), 0.5)
    plant = MujocoPlant(SEDAN)
    mujoco_stop = _stop(plant, 0.5)
    print(f"\nbrake 0.5 from 10 m/s: MuJoCo {mujoco_stop.x:.3f} m, model {model.x:.3f} m "
          f"({mujoco_stop.x / model.x - 1:+.1%})")
    assert mujoco_stop.x == pytest.approx(model.x, rel=0.10)
    # held at rest: the brake does not reverse the car (the body only rocks on its springs)
    spins = []
    for _ in range(250):
        observation = plant.step(Command(0.0, 0.0, brake=0.5))
        spins.append(plant.wheel_spin_rates() * plant.rolling_radius)
    assert np.max(np.abs(spins)) < 0.01  # the wheels stay held [m/s at the rim]
    assert observation.x == pytest.approx(mujoco_stop.x, abs=0.05)


def test_mujoco_handbrake_locks_the_rear_wheels_and_decelerates_at_mu_g_rear_share():
    plant = MujocoPlant(SEDAN)
    plant.reset(START)
    speeds, rear_surface, front_surface, contacts = [], [], [], []
    for _ in range(150):
        observation = plant.step(Command(0.0, 0.0, handbrake=1.0))
        contacts.append(int(np.count_nonzero(plant.wheel_loads() > 0.0)))
        speeds.append(observation.v_x)
        spin = plant.wheel_spin_rates() * plant.rolling_radius
        rear_surface.append(spin[2:].max() / observation.v_x)
        front_surface.append(spin[:2].min() / observation.v_x)
    window = slice(30, 130)
    # rear wheels locked (their surface speed ~ 0), front wheels still rolling
    assert max(rear_surface[window]) < 0.01
    assert min(front_surface[window]) > 0.95
    # a locked tire slides on the ground most of the time (MuJoCo's soft contact still lets it
    # hop now and then: see the plant's module docstring)
    assert np.mean(contacts[window]) > 3.0
    decel = (speeds[30] - speeds[130]) / (100 * plant.dt)
    mu = plant.mu
    static_share = SEDAN.cg_to_front / SEDAN.wheelbase
    braking_share = SEDAN.cg_to_front / (SEDAN.wheelbase + mu * SEDAN.cg_height)
    print(f"\nhandbrake at 10 m/s: MuJoCo {decel:.3f} m/s^2; mu g x rear share "
          f"{mu * GRAVITY * braking_share:.3f} (share under braking, {braking_share:.3f}), "
          f"{mu * GRAVITY * static_share:.3f} (static share {static_share:.3f})")
    assert decel == pytest.approx(mu * GRAVITY * braking_share, rel=0.15)


def _steady_corner_then_handbrake(plant, params, steer=0.08, speed=10.0):
    yaw_rate = speed * math.tan(steer) / params.wheelbase
    observation = plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=speed, yaw_rate=yaw_rate,
                                          steer=steer))
    for _ in range(500):
        force = params.mass * 2.0 * (speed - observation.v_x) + params.drag_factor * speed**2
        observation = plant.step(Command(steer, force))
    steady = observation
    rates, slips = [], []
    for _ in range(100):
        observation = plant.step(Command(steer, 0.0, handbrake=1.0))
        rates.append(observation.yaw_rate)
        slips.append(observation.slip_angle)
    return steady, np.array(rates), np.array(slips)


@pytest.mark.parametrize("make, rise, slip", [(ModelPlant, 1.5, 0.05), (MujocoPlant, 1.3, 0.03)],
                         ids=["model", "mujoco"])
def test_handbrake_in_a_steady_corner_oversteers(make, rise, slip):
    steady, rates, slips = _steady_corner_then_handbrake(make(SEDAN), SEDAN)
    assert steady.yaw_rate > 0.0
    assert rates.max() > rise * steady.yaw_rate  # yaw rate rises
    assert slips[-1] < steady.slip_angle - slip  # the rear steps out: body slip grows outwards
