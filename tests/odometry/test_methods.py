"""The odometry registry: names, settings, and every method on a small known motion."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from forceinv.errors import OptionError
from forceinv.odometry import METHODS, estimate, make, method_class, methods, se2

from .synthetic import room_scan

THESIS = {"poly_ransac", "polyfit_shi", "fused", "temporal_cluster", "circulation_flux"}
PACKAGES = {"kiss_icp": "kiss_icp", "small_gicp": "small_gicp"}


def test_the_registry_names_the_thesis_eight_and_two_anchors():
    assert len(METHODS) == 10 and len(set(METHODS)) == 10
    assert METHODS[:2] == ("svd_icp", "shi_tomasi_icp") and METHODS[-2:] == ("kiss_icp",
                                                                              "small_gicp")
    assert set(methods._REGISTRY) == set(METHODS)


def test_unknown_method_and_unknown_setting_raise_option_errors_naming_them():
    with pytest.raises(OptionError, match="unknown odometry method 'warp'"):
        make("warp")
    with pytest.raises(OptionError, match="unknown setting 'max_iteratons'"):
        make("svd_icp", max_iteratons=3)
    with pytest.raises(OptionError, match="unknown odometry method"):
        estimate([room_scan([0, 0, 0])], method="warp")


@pytest.mark.parametrize("name, value", [("max_iterations", 0), ("trim", 1.5),
                                         ("max_correspondence", -1.0), ("deskew", "yes"),
                                         ("min_points", 2.5)])
def test_invalid_setting_values_raise(name, value):
    with pytest.raises(OptionError, match=name):
        make("svd_icp", **{name: value})


def _available(name: str) -> None:
    module = methods._REGISTRY[name].split(":")[0]
    if importlib.util.find_spec(module) is None:
        if name in THESIS:
            pytest.skip("module written by the odothesis helper")
        pytest.fail(f"{module} is missing")
    if name in PACKAGES and importlib.util.find_spec(PACKAGES[name]) is None:
        pytest.skip(f"the {PACKAGES[name]} package is not installed")


@pytest.mark.parametrize("name", METHODS)
def test_every_method_recovers_a_small_known_motion(name):
    _available(name)
    motion = np.array([0.08, 0.03, 0.04])
    scans = [room_scan(se2.compose(np.zeros(3), motion) if k else np.zeros(3), 0.1 * k)
             for k in range(2)]
    algorithm = method_class(name)()
    assert isinstance(algorithm.deskews, bool)
    assert np.allclose(algorithm.update(scans[0]), 0.0)
    increment = np.asarray(algorithm.update(scans[1]), float)
    assert increment.shape == (3,)
    assert np.linalg.norm(increment[:2] - motion[:2]) < 0.02
    assert abs(increment[2] - motion[2]) < 0.01
    algorithm.reset()
    assert np.allclose(algorithm.update(scans[1]), 0.0)  # reset forgets the previous scan


def test_estimate_composes_the_increments_from_the_identity():
    motion = np.array([0.1, 0.0, 0.05])
    poses = [np.zeros(3)]
    for _ in range(4):
        poses.append(se2.compose(poses[-1], motion))
    start = np.array([-1.0, 0.5, 0.2])
    scans = [room_scan(se2.compose(start, p), 0.1 * k) for k, p in enumerate(poses)]
    trajectory = estimate(scans, "svd_icp")
    assert np.allclose(trajectory.times, [0.0, 0.1, 0.2, 0.3, 0.4])
    assert np.allclose(trajectory.poses[0], 0.0)
    assert np.allclose(trajectory.poses[-1][:2], poses[-1][:2], atol=0.01)
    assert abs(trajectory.poses[-1][2] - poses[-1][2]) < 0.005
