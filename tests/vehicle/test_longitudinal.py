"""The longitudinal layer (brake, handbrake, wheel lock) of the planar models.

The two-channel kernels must give what they gave before the layer existed (``GOLDEN`` was
computed with the kernels of the commit before it: repr-exact values, compared exactly), the
four-channel twins must equal them with brake = handbrake = 0, and the brakes must obey
the physics the layer documents.
"""

import json
import math
import pathlib

import numpy as np
import pytest

from forceinv.errors import ModelInputError, ParameterError
from forceinv.interfaces import Command, Observation
from forceinv.params import GRAVITY, load_preset
from forceinv.plants import ModelPlant
from forceinv.vehicle import dynamic, enhanced, planar
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.longitudinal import BRAKE_REGULARISATION_SPEED
from forceinv.vehicle.parameter_vector import ModelConfig

SEDAN = load_preset("thesis_sedan")
CONFIGS = {"pacejka": ModelConfig(), "fiala_off": ModelConfig.all_off("fiala"),
           "dugoff_no_roll": ModelConfig(tire="dugoff", roll=False)}

GOLDEN = json.loads((pathlib.Path(__file__).parent / "longitudinal_golden.json").read_text())
"""(config, state, command, derivatives, response[:9]) of the two-channel enhanced kernels,
computed before the longitudinal layer existed (thesis_sedan, seeded random states)."""


@pytest.mark.parametrize("index", range(len(GOLDEN)))
def test_two_channel_kernels_unchanged_bit_for_bit(index):
    name, state, command, rates, jacobian = GOLDEN[index]
    p = enhanced.pack(SEDAN, CONFIGS[name])
    state, command = np.array(state), np.array(command)
    assert enhanced.derivatives_packed(state, command, p).tolist() == rates
    assert enhanced.response_packed(state, command[0], command[1], p)[:9].tolist() == jacobian


def _random_states(rng, n):
    for _ in range(n):
        yield (np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3, 3),
                         rng.uniform(-1.0, 30.0), rng.uniform(-3, 3), rng.uniform(-1.5, 1.5),
                         rng.uniform(-0.05, 0.05), rng.uniform(-0.3, 0.3),
                         rng.uniform(-0.4, 0.4)]),
               rng.uniform(-8000, 5000), rng.uniform(-0.4, 0.4))


@pytest.mark.parametrize("config", list(CONFIGS))
def test_four_channel_kernels_with_zero_brakes_are_the_two_channel_ones(config):
    rng = np.random.default_rng(7)
    p = enhanced.pack(SEDAN, CONFIGS[config])
    p_dynamic = dynamic.pack(SEDAN)
    for state, force, steer in _random_states(rng, 200):
        two = enhanced.derivatives_packed(state, np.array([force, steer]), p)
        four = enhanced.derivatives4_packed(state, np.array([force, steer, 0.0, 0.0]), p)
        assert np.array_equal(two, four)
        assert np.array_equal(enhanced.response_packed(state, force, steer, p),
                              enhanced.response4_packed(state, force, steer, 0.0, 0.0, p))
        assert np.array_equal(
            dynamic.derivatives_packed(state[:6], np.array([force, steer]), p_dynamic),
            dynamic.derivatives4_packed(state[:6], np.array([force, steer, 0.0, 0.0]),
                                        p_dynamic))


def test_brakes_layer_off_ignores_the_channels():
    p = enhanced.pack(SEDAN, ModelConfig(brakes=False))
    state = np.array([0, 0, 0, 15.0, 0.2, 0.3, 0.0, 0.0, 0.05])
    two = enhanced.derivatives_packed(state, np.array([500.0, 0.05]), p)
    four = enhanced.derivatives4_packed(state, np.array([500.0, 0.05, 0.7, 1.0]), p)
    assert np.array_equal(two, four)


def _straight(v_x):
    return np.array([0, 0, 0, v_x, 0.0, 0.0, 0.0, 0.0, 0.0])


def test_brake_force_is_split_by_the_bias_and_opposes_motion():
    p = enhanced.pack(SEDAN)
    brake = 0.3
    forward = enhanced.response4_packed(_straight(15.0), 0.0, 0.0, brake, 0.0, p)
    demand = brake * SEDAN.brake_force_max
    assert forward[planar.R_FX_FRONT] == pytest.approx(-SEDAN.brake_bias * demand, rel=1e-4)
    assert forward[planar.R_FX_REAR] == pytest.approx(-(1 - SEDAN.brake_bias) * demand, rel=1e-4)
    backward = enhanced.response4_packed(_straight(-0.3), 0.0, 0.0, brake, 0.0, p)
    assert backward[planar.R_DVX] > 0.0  # reversing: the brake pushes forward, against motion
    standing = enhanced.response4_packed(_straight(0.0), 0.0, 0.0, 1.0, 1.0, p)
    assert standing[planar.R_DVX] == 0.0  # a brake never moves a stopped car


def test_braking_loads_the_front_axle():
    p = enhanced.pack(SEDAN)
    braked = enhanced.response4_packed(_straight(15.0), 0.0, 0.0, 0.3, 0.0, p)
    transfer = 0.3 * SEDAN.brake_force_max * SEDAN.cg_height / SEDAN.wheelbase
    s = 15.0 / math.hypot(15.0, BRAKE_REGULARISATION_SPEED)
    assert braked[planar.R_FZ_FRONT] == pytest.approx(SEDAN.static_load_front + transfer * s)
    assert braked[planar.R_FZ_FRONT] + braked[planar.R_FZ_REAR] == pytest.approx(SEDAN.weight)


def test_a_locked_rear_axle_slides_with_mu_fz_against_the_contact_velocity():
    p = enhanced.pack(SEDAN)
    state = np.array([0, 0, 0, 10.0, -0.4, 0.3, 0.0, 0.0, 0.0])
    rolling = enhanced.response_packed(state, 0.0, 0.0, p)
    locked = enhanced.response4_packed(state, 0.0, 0.0, 0.0, 1.0, p)
    v_long, v_lat = 10.0, -0.4 - SEDAN.cg_to_rear * 0.3
    norm = math.sqrt(v_long**2 + v_lat**2 + BRAKE_REGULARISATION_SPEED**2)
    grip = SEDAN.mu * locked[planar.R_FZ_REAR]
    assert locked[planar.R_FX_REAR] == pytest.approx(-grip * v_long / norm, rel=1e-12)
    assert locked[planar.R_FY_REAR] == pytest.approx(-grip * v_lat / norm, rel=1e-12)
    assert math.hypot(locked[planar.R_FX_REAR], locked[planar.R_FY_REAR]) < grip
    # the locked axle keeps only the sideways share of its grip: far less lateral force
    assert abs(locked[planar.R_FY_REAR]) < 0.3 * abs(rolling[planar.R_FY_REAR])


def test_without_the_wheel_lock_layer_the_braking_demand_is_friction_limited():
    p = enhanced.pack(SEDAN, ModelConfig(wheel_lock=False))
    state = np.array([0, 0, 0, 10.0, -0.4, 0.3, 0.0, 0.0, 0.0])
    clipped = enhanced.response4_packed(state, 0.0, 0.0, 0.0, 1.0, p)
    fz, fy = clipped[planar.R_FZ_REAR], clipped[planar.R_FY_REAR]
    room = math.sqrt((SEDAN.mu * fz) ** 2 - fy**2)
    assert clipped[planar.R_FX_REAR] == pytest.approx(-room)
    rolling = enhanced.response_packed(state, 0.0, 0.0, p)
    # the lateral force is kept (less only by the braking load transfer off the rear axle)
    assert fy > 0.7 * rolling[planar.R_FY_REAR] > 0.0


def test_a_small_handbrake_does_not_lock():
    p = enhanced.pack(SEDAN)
    handbrake = 0.2  # 0.2 * 4000 N m / 0.3 m = 2667 N, well below mu F_zr
    response = enhanced.response4_packed(_straight(10.0), 0.0, 0.0, 0.0, handbrake, p)
    demand = handbrake * SEDAN.handbrake_torque / SEDAN.wheel_radius
    assert response[planar.R_FX_REAR] == pytest.approx(-demand, rel=1e-3)


@pytest.mark.parametrize("brake, handbrake, state", [
    (0.2, 0.0, [0, 0, 0, 12.0, 0.3, 0.2, 0.01, 0.0, 0.05]),   # rolling, braked
    (0.0, 1.0, [0, 0, 0, 12.0, 0.3, 0.2, 0.01, 0.0, 0.05]),   # rear locked
    (1.0, 0.0, [0, 0, 0, 12.0, 0.3, 0.2, 0.01, 0.0, 0.05]),   # front (and rear) locked
])
def test_four_channel_jacobian_is_exact_with_the_brakes_held(brake, handbrake, state):
    p = enhanced.pack(SEDAN, ModelConfig(tire="pacejka", lateral_load_transfer=False))
    state = np.array(state)
    force, steer, h = 300.0, 0.04, 1e-6
    base = enhanced.response4_packed(state, force, steer, brake, handbrake, p)
    rows = (planar.R_DVX, planar.R_DVY, planar.R_DR)
    for column, (d_force, d_steer) in enumerate(((h * 1e3, 0.0), (0.0, h))):
        plus = enhanced.response4_packed(state, force + d_force, steer + d_steer, brake,
                                         handbrake, p)
        minus = enhanced.response4_packed(state, force - d_force, steer - d_steer, brake,
                                          handbrake, p)
        numeric = (plus[list(rows)] - minus[list(rows)]) / (2 * (d_force + d_steer))
        exact = base[[planar.R_DVX_DF + column, planar.R_DVY_DF + column,
                      planar.R_DR_DF + column]]
        np.testing.assert_allclose(exact, numeric, rtol=1e-5, atol=1e-7)


def test_model_plant_brake_stops_at_the_constant_deceleration_distance():
    plant = ModelPlant(SEDAN)
    observation = plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=10.0))
    while observation.v_x > 0.01:
        observation = plant.step(Command(0.0, 0.0, brake=0.5))
    decel = 0.5 * SEDAN.brake_force_max / SEDAN.mass
    assert observation.x == pytest.approx(10.0**2 / (2 * decel), rel=0.02)  # drag helps a bit
    stopped_at = observation.x
    for _ in range(500):  # held: the brake does not push the car backwards
        observation = plant.step(Command(0.0, 0.0, brake=0.5))
        assert observation.v_x >= -1e-9
    assert observation.x == pytest.approx(stopped_at, abs=1e-3)


def test_model_plant_handbrake_decelerates_at_mu_g_times_the_rear_share():
    plant = ModelPlant(SEDAN)
    observation = plant.reset(Observation(0.0, 0.0, 0.0, 0.0, v_x=10.0))
    speeds = []
    for _ in range(150):
        observation = plant.step(Command(0.0, 0.0, handbrake=1.0))
        speeds.append(observation.v_x)
    decel = (speeds[30] - speeds[130]) / (100 * plant.dt)
    rear_share = SEDAN.cg_to_front / (SEDAN.wheelbase + SEDAN.mu * SEDAN.cg_height)
    assert decel == pytest.approx(SEDAN.mu * GRAVITY * rear_share, rel=0.05)


def test_the_checked_wrappers_take_four_channels_and_refuse_bad_brakes():
    state = _straight(10.0)
    four = enhanced.derivatives(state, [0.0, 0.0, 0.5, 0.0], SEDAN)
    assert four[enhanced.V_X] < -4.0
    two = enhanced.derivatives(state, [0.0, 0.0], SEDAN)
    assert np.array_equal(two, enhanced.derivatives(state, [0.0, 0.0, 0.0, 0.0], SEDAN))
    for bad in (1.5, -0.1):
        with pytest.raises(ModelInputError, match="brake"):
            enhanced.derivatives(state, [0.0, 0.0, bad, 0.0], SEDAN)
        with pytest.raises(ModelInputError, match="handbrake"):
            dynamic.derivatives(state[:6], [0.0, 0.0, 0.0, bad], SEDAN)
    with pytest.raises(ModelInputError, match="finite"):
        enhanced.derivatives(state, [0.0, 0.0, math.nan, 0.0], SEDAN)


def test_packed_vector_validates_the_brake_entries():
    p = enhanced.pack(SEDAN)
    assert p[pv.P_BRAKE_FORCE_MAX] == SEDAN.brake_force_max
    assert p[pv.P_HANDBRAKE_TORQUE] == SEDAN.handbrake_torque
    assert p[pv.P_WHEEL_RADIUS] == SEDAN.wheel_radius
    for index, value, message in ((pv.P_BRAKE_BIAS, 1.2, "brake_bias"),
                                  (pv.P_BRAKE_FORCE_MAX, -1.0, "brake_force_max"),
                                  (pv.P_BRAKE_FORCE_MAX, 1e9, "brake_force_max"),
                                  (pv.P_WHEEL_LOCK, 0.5, "wheel_lock")):
        bad = p.copy()
        bad[index] = value
        with pytest.raises(ParameterError, match=message):
            pv.validate(bad)
