"""The planar EKF: consistency (NEES/NIS within chi-square bounds), gating, bias, updates."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forceinv.errors import OptionError
from forceinv.estimation import (
    EkfSettings,
    OdometryNoise,
    PlanarEkf,
    PoseNoise,
    chi2_bounds,
    level_acceleration,
)

from . import synthetic


@pytest.fixture(scope="module")
def mocap_run():
    return synthetic.run(duration=150.0, seed=1)


def _within(value, bounds):
    low, high = bounds
    return low <= value <= high


def test_nees_and_nis_lie_within_their_chi_square_bounds(mocap_run):
    ekf, nees, _ = mocap_run
    # NEES every 5 s (errors decorrelate within that under 10 Hz mocap), NIS of every update
    assert _within(nees.mean(), chi2_bounds(6, nees.size)), nees.mean()
    for kind in ("mocap", "wheel_speeds"):
        stats = ekf.stats[kind]
        assert stats.accepted > 1000
        assert _within(stats.mean_nis, chi2_bounds(stats.dimension, stats.accepted)), kind


def test_an_overconfident_filter_fails_the_same_bounds():
    truth = synthetic.settings()
    overconfident = synthetic.settings(accel_noise=0.03, gyro_noise=0.001, velocity_walk=0.015)
    ekf, nees, _ = synthetic.run(duration=150.0, seed=1, truth_settings=truth,
                                 filter_settings=overconfident)
    assert nees.mean() > chi2_bounds(6, nees.size)[1]
    stats = ekf.stats["mocap"]
    assert stats.mean_nis > chi2_bounds(3, stats.accepted)[1]


def test_lidar_odometry_increments_alone_keep_the_filter_consistent():
    ekf, nees, _ = synthetic.run(duration=150.0, seed=2, mocap_every=None, odometry_every=10)
    stats = ekf.stats["lidar_odometry"]
    assert stats.accepted > 1000
    assert _within(stats.mean_nis, chi2_bounds(3, stats.accepted))
    # position and yaw drift without absolute fixes (a random walk: NEES samples of one run
    # are correlated, so only overconfidence is tested); the covariance must say so
    assert nees.mean() < chi2_bounds(6, nees.size)[1], nees.mean()
    assert ekf.covariance[0, 0] > 1e-3


def test_the_gyro_bias_converges_to_the_injected_one(mocap_run):
    ekf, _, truth = mocap_run
    bias, std = ekf.state[5], math.sqrt(ekf.covariance[5, 5])
    assert abs(bias - truth[5]) < 3.0 * std
    assert abs(bias - truth[5]) < 0.1 * abs(truth[5])  # from a zero-ish start to 10 %


def test_gating_rejects_exactly_the_injected_outliers():
    outliers = range(100, 1100, 50)  # 20 mocap fixes moved by 3 m
    clean, _, _ = synthetic.run(duration=120.0, seed=3)
    dirty, _, _ = synthetic.run(duration=120.0, seed=3, outliers=outliers)
    assert dirty.stats["mocap"].rejected == clean.stats["mocap"].rejected + len(outliers)
    # a rejected fix leaves no trace (beyond the rounding of BLAS kernels)
    np.testing.assert_allclose(dirty.state, clean.state, rtol=1e-6, atol=1e-6)


def test_without_the_gate_the_outliers_pull_the_estimate():
    outliers = range(100, 1100, 50)
    ungated = synthetic.settings(gate=None)
    clean, _, _ = synthetic.run(duration=120.0, seed=3, filter_settings=ungated)
    dirty, _, _ = synthetic.run(duration=120.0, seed=3, filter_settings=ungated,
                                outliers=outliers)
    assert dirty.stats["mocap"].rejected == 0
    assert not np.allclose(dirty.state, clean.state)


def test_a_lost_filter_takes_the_measurements_back_after_recover_after_rejections():
    settings = EkfSettings(initial_std=(0.01, 0.01, 0.01, 0.1, 0.1, 0.01), recover_after=5)
    ekf = PlanarEkf([10.0, 0.0, 0.0, 0.0, 0.0, 0.0], settings)
    accepted = [ekf.update_pose([0.0, 0.0, 0.0]) for _ in range(8)]
    assert accepted[:5] == [False] * 5 and all(accepted[5:])
    assert ekf.stats["mocap"].forced == 1 and ekf.rejected == 5
    assert abs(ekf.state[0]) < 0.1


def test_angle_residuals_are_wrapped():
    ekf = PlanarEkf([0.0, 0.0, math.pi - 0.01, 0.0, 0.0, 0.0])
    assert ekf.update_pose([0.0, 0.0, -math.pi + 0.01], PoseNoise(0.01, 0.01))
    yaw = ekf.state[2]
    assert abs(abs(yaw) - math.pi) < 0.011  # moved across the wrap, not through zero


def test_wheel_speed_update_corrects_v_x_and_the_front_axle_sees_the_steer():
    ekf = PlanarEkf([0.0, 0.0, 0.0, 4.0, 0.0, 0.0])
    ekf.update_wheel_speeds(rear=4.2)
    assert 4.0 < ekf.state[3] <= 4.2
    # the front axle with 90 deg of steer measures v_y (+ a r), not v_x
    ekf = PlanarEkf([0.0, 0.0, 0.0, 4.0, 0.0, 0.0])
    ekf.update_wheel_speeds(front=0.2, steer=math.pi / 2, cg_to_front=1.2)
    assert ekf.state[4] > 0.05 and abs(ekf.state[3] - 4.0) < 1e-6


def test_prediction_follows_the_body_frame_kinematics():
    ekf = PlanarEkf([0.0, 0.0, 0.0, 10.0, 0.0, 0.0])
    radius = 20.0
    for _ in range(1000):  # a steady circle: centripetal accel v^2/R, yaw rate v/R
        ekf.predict([0.0, 10.0 ** 2 / radius], 10.0 / radius, 0.001)
    x, y, yaw, v_x, v_y, _ = ekf.state
    assert yaw == pytest.approx(0.5, abs=1e-9)
    assert math.hypot(x, y - radius) == pytest.approx(radius, rel=1e-3)
    assert v_x == pytest.approx(10.0, rel=1e-3) and abs(v_y) < 1e-2


def test_level_acceleration_removes_gravity_with_the_attitude():
    roll = 0.1  # chassis rolled; at rest the accelerometer reads g along world up
    c, s = math.cos(roll), math.sin(roll)
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    reading = rotation.T @ np.array([0.0, 0.0, 9.80665])
    np.testing.assert_allclose(level_acceleration(reading, rotation), [0.0, 0.0], atol=1e-12)
    assert abs(level_acceleration(reading, np.eye(3))[1]) > 0.9  # unlevelled: roll reads as a_y


@pytest.mark.parametrize("bad", [
    dict(accel_noise=0.0), dict(gyro_noise=-1.0), dict(bias_walk=math.nan),
    dict(initial_std=(1.0, 1.0)), dict(initial_std=(1, 1, 1, 1, 1, 0)), dict(gate=1.5),
    dict(recover_after=0), dict(mocap="loud")])
def test_settings_are_validated(bad):
    with pytest.raises(OptionError):
        EkfSettings(**bad)


def test_noise_models_are_validated_and_increments_scale_the_odometry_noise():
    with pytest.raises(OptionError, match="position"):
        PoseNoise(position=0.0)
    noise = OdometryNoise(translation=0.01, rotation=0.01, translation_fraction=0.1,
                          rotation_fraction=0.0)
    assert noise.covariance((1.0, 0.0, 0.0))[0, 0] == pytest.approx(0.11 ** 2)
    with pytest.raises(OptionError):
        PlanarEkf([0.0] * 5)
    with pytest.raises(OptionError):
        PlanarEkf([0.0] * 6).predict([0.0, 0.0], 0.0, 0.0)
    with pytest.raises(OptionError):
        PlanarEkf([0.0] * 6).update_pose([0.0, math.nan, 0.0])
    with pytest.raises(OptionError):
        PlanarEkf([0.0] * 6).update_wheel_speeds()


def test_chi2_bounds_bracket_the_dimension():
    low, high = chi2_bounds(3, 100)
    assert low < 3.0 < high
    narrower = chi2_bounds(3, 10000)
    assert low < narrower[0] < 3.0 < narrower[1] < high
