"""SE(2) algebra: group laws, exp/log, the rigid fit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from forceinv.errors import OptionError
from forceinv.odometry import se2

coordinate = st.floats(-20, 20, allow_nan=False)
angle = st.floats(-3.1, 3.1, allow_nan=False)
pose = st.tuples(coordinate, coordinate, angle).map(np.array)


def close(a, b, tol=1e-9):
    a, b = np.asarray(a), np.asarray(b)
    return (np.allclose(a[..., :2], b[..., :2], atol=tol)
            and np.allclose(se2.wrap_angle(a[..., 2] - b[..., 2]), 0.0, atol=tol))


@given(pose, pose, pose)
def test_composition_is_associative(a, b, c):
    assert close(se2.compose(se2.compose(a, b), c), se2.compose(a, se2.compose(b, c)), 1e-7)


@given(pose)
def test_inverse_gives_the_identity_both_ways(a):
    assert close(se2.compose(a, se2.inverse(a)), np.zeros(3))
    assert close(se2.compose(se2.inverse(a), a), np.zeros(3))


@given(pose, pose)
def test_relative_undoes_compose(a, b):
    assert close(se2.compose(a, se2.relative(a, b)), b, 1e-7)


@given(pose)
def test_exp_inverts_log(a):
    assert close(se2.exp(se2.log(a)), a, 1e-7)


def test_interpolate_runs_along_the_arc_of_a_constant_twist():
    # a quarter circle of radius 1 turning left: half of it ends at 45 degrees on the circle
    quarter = np.array([1.0, 1.0, np.pi / 2])
    half = se2.interpolate(quarter, 0.5)
    assert np.allclose(half, [np.sin(np.pi / 4), 1 - np.cos(np.pi / 4), np.pi / 4])
    assert np.allclose(se2.interpolate(quarter, [0.0, 1.0]), [[0, 0, 0], quarter])


def test_wrap_angle_range():
    wrapped = se2.wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 7.0]))
    assert np.all(wrapped >= -np.pi) and np.all(wrapped < np.pi)
    assert np.allclose(np.cos(wrapped), np.cos([np.pi, -np.pi, 3 * np.pi, 7.0]))


@given(pose, st.integers(0, 10_000))
def test_fit_rigid_is_exact_on_noiseless_points(transform, seed):
    src = np.random.default_rng(seed).uniform(-5, 5, (30, 2))
    dst = se2.transform_points(transform, src)
    assert close(se2.fit_rigid(src, dst), transform, 1e-7)


def test_fit_rigid_weights_select_the_points_that_count():
    rng = np.random.default_rng(1)
    src = rng.uniform(-3, 3, (40, 2))
    truth = np.array([0.3, -0.2, 0.4])
    dst = se2.transform_points(truth, src)
    dst[:10] += 5.0  # outliers, given zero weight
    weights = np.r_[np.zeros(10), np.ones(30)]
    assert close(se2.fit_rigid(src, dst, weights), truth, 1e-9)
    assert not close(se2.fit_rigid(src, dst), truth, 1e-3)


def test_fit_rigid_never_reflects():
    src = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [2.0, 0.5]])
    mirrored = src * [1.0, -1.0]  # a reflection is not a rotation
    fitted = se2.fit_rigid(src, mirrored)
    assert np.isfinite(fitted).all() and fitted.shape == (3,)


@pytest.mark.parametrize("src, dst, weights, match", [
    (np.zeros((3, 2)), np.zeros((4, 2)), None, "same shape"),
    (np.zeros((1, 2)), np.zeros((1, 2)), None, "at least 2"),
    (np.zeros((3, 2)), np.zeros((3, 2)), [1, -1, 1], "finite and >= 0"),
    (np.zeros((3, 2)), np.zeros((3, 2)), [0, 0, 0], "sum to zero"),
])
def test_fit_rigid_rejects_bad_input(src, dst, weights, match):
    with pytest.raises(OptionError, match=match):
        se2.fit_rigid(src, dst, weights)


def test_a_pose_must_have_three_components():
    with pytest.raises(OptionError, match="x, y, yaw"):
        se2.compose([1.0, 2.0], [0.0, 0.0, 0.0])
