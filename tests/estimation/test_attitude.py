"""Madgwick and Mahony attitude filters: the ahrs cross-check, tilt, bias, low-pass."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forceinv.errors import OptionError
from forceinv.estimation import AttitudeFilter, AttitudeSettings, quaternion_to_matrix

G = 9.80665


def _tilted_readings(roll, pitch, n, rng, gyro_bias=(0.0, 0.0, 0.0), accel_noise=0.0,
                     gyro_noise=0.0):
    """A car at rest, rolled and pitched: accel = R^T (0, 0, g), gyro = bias + noise."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    rotation = (np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
                @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]]))
    accel = np.tile(rotation.T @ [0.0, 0.0, G], (n, 1)) + accel_noise * rng.standard_normal((n, 3))
    gyro = np.tile(gyro_bias, (n, 1)) + gyro_noise * rng.standard_normal((n, 3))
    return gyro, accel


def _motion(n, rng):
    """A wobbling IMU: smooth rates on all axes, gravity plus noise."""
    t = np.arange(n) * 0.01
    gyro = np.column_stack([0.3 * np.sin(t), 0.2 * np.cos(0.7 * t), 0.5 * np.sin(0.3 * t)])
    accel = np.column_stack([0.5 * np.sin(0.9 * t), 0.4 * np.cos(1.1 * t), np.full(n, G)])
    return gyro + 0.01 * rng.standard_normal((n, 3)), accel + 0.05 * rng.standard_normal((n, 3))


@pytest.mark.parametrize("method", ["madgwick", "mahony"])
def test_matches_the_ahrs_package_with_its_own_features_only(method):
    ahrs = pytest.importorskip("ahrs", reason="the ahrs package (test extra) is not installed")
    rng = np.random.default_rng(4)
    gyro, accel = _motion(2000, rng)
    if method == "madgwick":
        reference = ahrs.filters.Madgwick(gain=0.05, frequency=100.0)
        settings = AttitudeSettings("madgwick", gain=0.05, bias_gain=0.0, accel_cutoff=None)
    else:
        reference = ahrs.filters.Mahony(k_P=1.0, k_I=0.3, frequency=100.0)
        settings = AttitudeSettings("mahony", gain=1.0, bias_gain=0.3, accel_cutoff=None)
    ours, _ = AttitudeFilter(settings).run(gyro, accel, 0.01)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    expected = np.empty_like(ours)
    for k in range(len(gyro)):
        q = reference.updateIMU(q.copy(), gyr=gyro[k], acc=accel[k], dt=0.01)
        expected[k] = q
    np.testing.assert_allclose(ours, expected, atol=1e-9)


@pytest.mark.parametrize("method", ["madgwick", "mahony"])
def test_converges_to_the_tilt_gravity_shows(method):
    rng = np.random.default_rng(0)
    gyro, accel = _tilted_readings(0.2, -0.1, 3000, rng, accel_noise=0.05, gyro_noise=0.002)
    gain = 0.1 if method == "madgwick" else 2.0
    f = AttitudeFilter(AttitudeSettings(method, gain=gain))
    f.run(gyro, accel, 0.01)
    roll, pitch, _ = f.euler
    assert roll == pytest.approx(0.2, abs=0.01) and pitch == pytest.approx(-0.1, abs=0.01)
    # the rotation maps the measured specific force onto the world's up axis
    up = quaternion_to_matrix(f.quaternion) @ accel.mean(axis=0)
    assert up[2] / np.linalg.norm(up) > 0.9999


@pytest.mark.parametrize("method", ["madgwick", "mahony"])
def test_bias_compensation_removes_a_roll_gyro_bias(method):
    rng = np.random.default_rng(1)
    bias = (0.02, -0.01, 0.0)
    gyro, accel = _tilted_readings(0.0, 0.0, 30000, rng, gyro_bias=bias, gyro_noise=0.002)
    gain = 0.01 if method == "madgwick" else 0.5
    compensated = AttitudeFilter(AttitudeSettings(method, gain=gain,
                                                  bias_gain=0.01 if method == "madgwick"
                                                  else 0.05))
    plain = AttitudeFilter(AttitudeSettings(method, gain=gain, bias_gain=0.0))
    _, biases = compensated.run(gyro, accel, 0.01)
    plain.run(gyro, accel, 0.01)
    np.testing.assert_allclose(biases[-1, :2], bias[:2], atol=2e-3)
    tilt = math.hypot(*compensated.euler[:2])
    assert tilt < 0.2 * math.hypot(*plain.euler[:2])  # the uncompensated filter leans


def test_the_accelerometer_low_pass_rejects_vibration():
    rng = np.random.default_rng(2)
    n = 4000
    gyro, accel = _tilted_readings(0.1, 0.0, n, rng)
    t = np.arange(n) * 0.001
    accel[:, 1] += 3.0 * np.sin(2 * math.pi * 150.0 * t)  # motor vibration at 150 Hz

    def roll_spread(cutoff):
        f = AttitudeFilter(AttitudeSettings("mahony", gain=5.0, bias_gain=0.0,
                                            accel_cutoff=cutoff), [1.0, 0.0, 0.0, 0.0])
        q, _ = f.run(gyro, accel, 0.001)
        rolls = [math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)) for w, x, y, z in q]
        return np.std(rolls[n // 2:])

    assert roll_spread(5.0) < 0.2 * roll_spread(None)


def test_sample_by_sample_equals_the_array_run():
    rng = np.random.default_rng(3)
    gyro, accel = _motion(200, rng)
    batch = AttitudeFilter().run(gyro, accel, 0.01)[0]
    single = AttitudeFilter()
    for k in range(200):
        q = single.update(gyro[k], accel[k], 0.01)
    np.testing.assert_allclose(q, batch[-1], atol=1e-12)


def test_from_yaw_and_the_yaw_integrates_the_compensated_rate():
    f = AttitudeFilter.from_yaw(3.0, AttitudeSettings("mahony", bias_gain=0.0))
    gyro = np.tile([0.0, 0.0, 0.5], (100, 1))
    accel = np.tile([0.0, 0.0, G], (100, 1))
    f.run(gyro, accel, 0.01)
    assert f.euler[2] == pytest.approx(3.5 - 2 * math.pi, abs=1e-5)  # wrapped past +pi


def test_the_accel_gate_skips_corrections_under_hard_acceleration():
    gyro = np.zeros((500, 3))
    accel = np.tile([5.0, 0.0, G], (500, 1))  # 5 m/s^2 braking: not a tilt
    gated = AttitudeFilter(AttitudeSettings(gain=0.5, accel_gate=0.5))
    free = AttitudeFilter(AttitudeSettings(gain=0.5))
    gated.run(gyro, accel, 0.01)
    free.run(gyro, accel, 0.01)
    assert abs(gated.euler[1]) < 1e-9 < abs(free.euler[1])


@pytest.mark.parametrize("bad", [dict(method="kalman"), dict(gain=-1.0), dict(bias_gain=math.nan),
                                 dict(accel_cutoff=0.0), dict(accel_gate=0.0)])
def test_settings_are_validated(bad):
    with pytest.raises(OptionError):
        AttitudeSettings(**bad)


def test_bad_samples_are_refused():
    f = AttitudeFilter()
    with pytest.raises(OptionError):
        f.run(np.zeros((3, 3)), np.zeros((2, 3)), 0.01)
    with pytest.raises(OptionError):
        f.run(np.full((1, 3), math.nan), np.zeros((1, 3)), 0.01)
    with pytest.raises(OptionError):
        f.run(np.zeros((1, 3)), np.zeros((1, 3)), 0.0)
    with pytest.raises(OptionError):
        AttitudeFilter(quaternion=[0.0, 0.0, 0.0, 0.0])
