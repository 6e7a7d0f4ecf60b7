"""Dual-IMU yaw fusion: the weighted mean on the unit circle and the confidence weights."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forceinv.errors import OptionError
from forceinv.estimation import DualImuYaw, FusionSettings, circular_mean, wrap_angle


def test_the_mean_across_the_wrap_is_pi_not_zero():
    mean = circular_mean([math.radians(179.0), math.radians(-179.0)])
    assert abs(abs(mean) - math.pi) < 1e-12


def test_close_angles_give_the_thesis_weighted_sum():
    assert circular_mean([0.30, 0.32], [0.25, 0.75]) == pytest.approx(0.25 * 0.30 + 0.75 * 0.32,
                                                                      abs=1e-5)


def test_the_fused_yaw_has_no_jump_while_both_imus_turn_through_pi():
    fusion = DualImuYaw()
    rng = np.random.default_rng(0)
    for _ in range(60):
        fusion.add("front", 0.01 * rng.standard_normal(3), [0, 0, 9.8] + rng.standard_normal(3))
        fusion.add("rear", 0.001 * rng.standard_normal(3), [0, 0, 9.8])
    true = np.linspace(2.5, 4.0, 301)  # through +pi; the rear IMU reads 0.05 rad more
    fused = np.array([fusion.fuse(wrap_angle(y), wrap_angle(y + 0.05)) for y in true])
    steps = np.abs(wrap_angle(np.diff(fused)))
    assert steps.max() < 0.01  # no 2 pi jump
    assert np.max(np.abs(np.diff(fused))) > 6.0  # the output itself wraps to -pi
    w_f, w_r = fusion.weights()
    np.testing.assert_allclose(wrap_angle(fused - true), w_r * 0.05, atol=1e-6)


def test_the_quieter_imu_weighs_more():
    fusion = DualImuYaw(FusionSettings(window=40))
    assert fusion.weights() == (0.5, 0.5)  # nothing known yet
    rng = np.random.default_rng(1)
    up = np.array([0.0, 0.0, 9.8])

    def shake(scale):
        return up + scale * rng.standard_normal(3)

    for _ in range(40):
        fusion.add("front", 0.002 * rng.standard_normal(3), shake(0.05))
        fusion.add("rear", 0.02 * rng.standard_normal(3), shake(1.0))
    w_f, w_r = fusion.weights()
    assert w_f + w_r == pytest.approx(1.0) and w_f > 0.9
    # the window forgets: the rear IMU quietens, the front one starts to shake
    for _ in range(40):
        fusion.add("front", 0.02 * rng.standard_normal(3), shake(1.0))
        fusion.add("rear", 0.002 * rng.standard_normal(3), shake(0.05))
    assert fusion.weights()[1] > 0.9


def test_bad_input_is_refused():
    with pytest.raises(OptionError):
        circular_mean([0.0, 1.0], [0.0, 0.0])
    with pytest.raises(OptionError):
        circular_mean([0.0, 1.0], [1.0, -1.0])
    with pytest.raises(OptionError):
        DualImuYaw().add("middle", [0, 0, 0], [0, 0, 9.8])
    with pytest.raises(OptionError):
        FusionSettings(window=1)
    with pytest.raises(OptionError):
        FusionSettings(gyro_scale=0.0)
