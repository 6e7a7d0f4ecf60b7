"""Sensors on the MuJoCo car: IMUs, magnetometer, wheel speeds, the error model, ground truth."""

import dataclasses
import math

import numpy as np
import pytest

from forceinv import params
from forceinv.control.base import Command, Observation
from forceinv.errors import OptionError
from forceinv.params import GRAVITY
from forceinv.plants.mujoco import (
    ChannelNoise,
    ImuConfig,
    MagnetometerConfig,
    MujocoPlant,
    SensorConfig,
    WheelSpeedConfig,
)
from forceinv.plants.mujoco.sensors import NoiseStack

SEDAN = params.load_preset("thesis_sedan")
IDEAL_IMU = SensorConfig(imu=ImuConfig.ideal(), lidar=None, seed=0)


def _at_rest(config, steps=100, **state):
    plant = MujocoPlant(SEDAN, sensors=config)
    plant.reset(Observation(time=0.0, x=state.get("x", 0.0), y=state.get("y", 0.0),
                            yaw=state.get("yaw", 0.0), v_x=state.get("v_x", 0.0)))
    for _ in range(steps):
        plant.step(Command(0.0, 0.0))
    return plant, plant.sensors.pop()


def test_imu_at_rest_reads_plus_g_up_and_no_rotation():
    _, readings = _at_rest(IDEAL_IMU)
    assert {r.name for r in readings.imu} == {"front", "rear"}
    for reading in readings.imu[-10:]:
        np.testing.assert_allclose(reading.accel, [0.0, 0.0, GRAVITY], atol=1e-3)
        np.testing.assert_allclose(reading.gyro, 0.0, atol=1e-6)


def test_imu_runs_at_its_own_rate_stamped_with_simulation_time():
    plant, readings = _at_rest(IDEAL_IMU, steps=250)  # 1 s at 4 ms
    front = [r for r in readings.imu if r.name == "front"]
    times = np.array([r.time for r in front])
    assert len(front) == 104  # nominal times k / 104 s in [0, 1) s
    nominal = np.arange(len(front)) / 104.0
    assert np.all(times >= nominal - 1e-9) and np.all(times < nominal + plant.timestep)
    assert np.allclose(times / plant.timestep, np.round(times / plant.timestep))  # on the grid
    assert all(r.truth.time == r.time for r in front)
    assert len(readings.wheel_speeds) == 100 and len(readings.lidar) == 0


def test_ground_truth_is_the_state_at_the_reading_time():
    plant = MujocoPlant(SEDAN, sensors=IDEAL_IMU)
    observations = {0.0: plant.reset(Observation(time=0.0, x=1.0, y=-2.0, yaw=0.4, v_x=6.0))}
    for _ in range(60):
        observation = plant.step(Command(0.02, 300.0))
        observations[round(observation.time, 9)] = observation
    readings = plant.sensors.pop()
    assert readings.imu[0].time == 0.0
    for reading in readings.imu:
        observed = observations[round(reading.time, 9)]
        truth = reading.truth
        assert (truth.x, truth.y, truth.yaw) == pytest.approx(
            (observed.x, observed.y, observed.yaw), abs=1e-9)
        assert truth.v_x == pytest.approx(observed.v_x, abs=1e-6)
        assert truth.yaw_rate == pytest.approx(observed.yaw_rate, abs=1e-4)  # world z vs Euler


def test_steady_circle_gyro_is_the_yaw_rate_and_accel_the_centripetal_acceleration():
    plant = MujocoPlant(SEDAN, sensors=IDEAL_IMU)
    speed, steer = 8.0, 0.06
    observation = plant.reset(Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=speed))
    for _ in range(1500):  # 6 s: the transient has died out
        drag = 0.5 * SEDAN.air_density * SEDAN.drag_coefficient * SEDAN.frontal_area * speed**2
        observation = plant.step(
            Command(steer, SEDAN.mass * 2.0 * (speed - observation.v_x) + drag))
    plant.sensors.pop()
    for _ in range(50):
        observation = plant.step(Command(steer, SEDAN.mass * 2.0 * (speed - observation.v_x)))
    readings = plant.sensors.pop()
    yaw_rate = observation.yaw_rate
    assert yaw_rate > 0.1  # a real left-hand circle
    v = math.hypot(observation.v_x, observation.v_y)
    centripetal = v * yaw_rate  # = v^2 / R on a steady circle
    site = plant.model.site("imu_front").id
    for reading in readings.imu[-6:]:
        # Body axes roll with the chassis: gyro z is r cos(roll), accel y takes a share of
        # gravity; in world axes the rotation is about z only, the horizontal specific force
        # is the centripetal acceleration and the vertical one g.
        rotation = plant.data.site_xmat[site].reshape(3, 3)  # the roll barely changes
        assert reading.gyro[2] == pytest.approx(reading.truth.yaw_rate, rel=0.01)
        np.testing.assert_allclose(rotation @ reading.gyro, [0, 0, reading.truth.yaw_rate],
                                   atol=0.01 * yaw_rate)
        roll = math.atan2(rotation[2, 1], rotation[2, 2])
        expected_y = centripetal * math.cos(roll) + GRAVITY * math.sin(roll)
        assert reading.accel[1] == pytest.approx(expected_y, rel=0.03)
        world = rotation @ reading.accel
        assert math.hypot(world[0], world[1]) == pytest.approx(centripetal, rel=0.03)
        assert world[2] == pytest.approx(GRAVITY, rel=0.01)


def test_magnetometer_reads_the_world_field_in_the_chassis_axes():
    config = SensorConfig(imu=None, lidar=None, wheel_speeds=None, seed=0,
                          magnetometer=MagnetometerConfig(noise=ChannelNoise()))
    _, readings = _at_rest(config, steps=30, yaw=math.pi / 2)
    field = np.array(config.magnetometer.field)
    for reading in readings.magnetometer[-3:]:
        # heading +y: world x (the field's horizontal part) is the car's -y
        np.testing.assert_allclose(reading.field, [0.0, -field[0], field[2]], atol=2e-7)


def test_wheel_speeds_are_the_rolling_rates():
    plant, readings = _at_rest(SensorConfig(imu=None, lidar=None, seed=0), steps=20, v_x=5.0)
    speeds = readings.wheel_speeds[-1].speeds
    np.testing.assert_allclose(speeds, 5.0 / plant.rolling_radius, rtol=0.02)


def test_quantisation_and_saturation_clip_the_reading():
    stack = NoiseStack([ChannelNoise(full_scale=1.0, resolution=0.25)] * 2)
    out = stack.apply(np.array([-3.0, 0.1, 0.13, 0.9, 5.0, -0.38]), np.random.default_rng(0))
    np.testing.assert_array_equal(out, [-1.0, 0.0, 0.25, 1.0, 1.0, -0.5])
    # in the plant: +-5 m/s^2 full scale saturates gravity, the 16-bit gyro step quantises
    accel = ChannelNoise(full_scale=5.0, resolution=0.01)
    gyro = ChannelNoise(noise=0.01, resolution=0.004)
    config = SensorConfig(imu=ImuConfig(accel=accel, gyro=gyro), lidar=None, seed=1)
    _, readings = _at_rest(config, steps=30)
    for reading in readings.imu:
        assert reading.accel[2] == 5.0
        np.testing.assert_allclose(reading.gyro / 0.004, np.round(reading.gyro / 0.004),
                                   atol=1e-9)


def test_bias_random_walk_variance_grows_linearly_in_time():
    intensity, dt = 0.2, 0.01
    stack = NoiseStack([ChannelNoise(bias_walk=intensity)] * 2000)  # 6000 independent axes
    rng = np.random.default_rng(42)
    stack.reset(rng)
    variances = []
    for step in range(1, 101):
        stack.walk(dt, rng)
        if step in (25, 100):
            variances.append(stack.bias.var())
    assert variances[0] == pytest.approx(intensity**2 * 0.25, rel=0.06)
    assert variances[1] == pytest.approx(intensity**2 * 1.00, rel=0.06)
    # the reading carries the bias: its mean offset follows it
    read = stack.apply(np.zeros(stack.size), rng)
    np.testing.assert_allclose(read, stack.bias)


def test_white_noise_and_initial_bias_statistics():
    stack = NoiseStack([ChannelNoise(noise=0.05, initial_bias=0.3)] * 2000)
    rng = np.random.default_rng(7)
    stack.reset(rng)
    assert stack.bias.std() == pytest.approx(0.3, rel=0.05)
    residual = stack.apply(np.zeros(stack.size), rng) - stack.bias
    assert residual.std() == pytest.approx(0.05, rel=0.05)


def test_same_seed_same_readings_and_default_noise_is_on():
    def run(seed):
        return _at_rest(SensorConfig(lidar=None, seed=seed), steps=40)[1]

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal([r.accel for r in a.imu], [r.accel for r in b.imu])
    assert not np.array_equal([r.accel for r in a.imu], [r.accel for r in c.imu])
    assert not np.array_equal([r.accel for r in a.imu], [r.accel_true for r in a.imu])


def test_reseed_restarts_the_noise_stream():
    plant = MujocoPlant(SEDAN, sensors=SensorConfig(lidar=None, seed=1))
    streams = []
    for _ in range(2):
        plant.sensors.reseed(9)
        plant.reset(Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=0.0))
        for _ in range(20):
            plant.step(Command(0.0, 0.0))
        streams.append([r.gyro for r in plant.sensors.pop().imu])
    np.testing.assert_array_equal(streams[0], streams[1])


@pytest.mark.parametrize("options, field", [
    ({"imu": {"rate": 104.0, "bogus": 1}}, "imu.bogus"),
    ({"lidar": {"beems": 360}}, "lidar.beems"),
    ({"radar": {}}, "sensors.radar"),
    ({"imu": {"accel": {"noise": float("nan")}}}, "noise"),
    ({"imu": {"gyro": {"noize": 0.1}}}, "imu.gyro.noize"),
    ({"lidar": {"range_noise": float("nan")}}, "lidar.range_noise"),
    ({"lidar": {"dropout": 1.5}}, "lidar.dropout"),
    ({"lidar": {"beams": 0}}, "lidar.beams"),
    ({"wheel_speeds": {"noise": float("inf")}}, "wheel_speeds.noise"),
    ({"imu": {"rate": 0.0}}, "imu.rate"),
    ({"seed": 1.5}, "seed"),
    ({"camera": {"width": 4000}}, "camera.width"),
])
def test_bad_sensor_options_raise_one_clear_error_naming_the_field(options, field):
    with pytest.raises(OptionError, match=field.replace(".", r"\.")):
        SensorConfig.from_options(options)
    with pytest.raises(OptionError):
        MujocoPlant(SEDAN, sensors=options)


def test_sensor_config_accepts_objects_mappings_and_true():
    config = SensorConfig.from_options({"imu": {"rate": 200.0}, "lidar": None,
                                        "magnetometer": True, "wheel_speeds": WheelSpeedConfig()})
    assert config.imu.rate == 200.0 and config.lidar is None
    assert isinstance(config.magnetometer, MagnetometerConfig)
    assert SensorConfig.from_options(True) == SensorConfig()
    off = dataclasses.replace(SensorConfig.none(), imu=ImuConfig())
    assert off.lidar is None and off.imu is not None
