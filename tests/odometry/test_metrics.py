"""ATE, RTE, HDG and drift (thesis C.2.4-C.2.5), and the cross-check against evo."""

from __future__ import annotations

import numpy as np
import pytest

from forceinv.odometry import PoseTrajectory, ScanError, evaluate, se2


def _wiggly(n=200, seed=0):
    t = np.linspace(0.0, 20.0, n)
    x, y = 3 * np.cos(0.3 * t), 2 * np.sin(0.6 * t)
    yaw = np.arctan2(np.gradient(y), np.gradient(x))
    truth = PoseTrajectory(t, x, y, yaw)
    rng = np.random.default_rng(seed)
    noisy = truth.poses + np.cumsum(rng.normal(0, [0.01, 0.01, 0.003], (n, 3)), axis=0)
    return truth, noisy


def test_a_perfect_estimate_in_another_frame_has_zero_error():
    truth, _ = _wiggly()
    moved = se2.compose(np.array([5.0, -2.0, 1.2]), truth.poses)
    metrics = evaluate(PoseTrajectory.from_poses(truth.times, moved), truth)
    assert metrics.ate < 1e-9 and metrics.rte < 1e-9 and metrics.hdg < 1e-9
    assert metrics.drift < 1e-9


def test_a_constant_heading_bias_is_hdg_not_ate_after_zeroing():
    truth, _ = _wiggly()
    turned = truth.poses.copy()
    turned[:, 2] += np.linspace(0.0, 0.2, len(turned))  # heading drifting to 0.2 rad
    metrics = evaluate(PoseTrajectory.from_poses(truth.times, turned), truth)
    assert metrics.ate < 1e-9
    assert metrics.hdg == pytest.approx(0.1, rel=1e-6)  # the mean of a ramp from 0 to 0.2
    assert metrics.hdg_deg == pytest.approx(np.degrees(0.1), rel=1e-6)


def test_ground_truth_is_interpolated_onto_the_estimate_times_and_clipped_to_its_span():
    truth, _ = _wiggly()
    times = np.linspace(-1.0, 25.0, 131)  # starts before and ends after the ground truth
    inside = (times >= 0.0) & (times <= 20.0)
    poses = np.zeros((len(times), 3))
    poses[inside] = truth.interpolate(times[inside]).poses
    poses[~inside] = 99.0  # never compared: no ground truth there
    metrics = evaluate(PoseTrajectory.from_poses(times, poses), truth)
    assert metrics.frames == np.count_nonzero(inside)
    assert metrics.ate < 1e-9 and np.allclose(metrics.times, times[inside])


def test_no_time_overlap_is_a_clear_error():
    truth, noisy = _wiggly()
    later = PoseTrajectory.from_poses(truth.times + 100.0, noisy)
    with pytest.raises(ScanError, match="share 0 frame"):
        evaluate(later, truth)


def test_drift_is_the_final_error_over_the_distance():
    t = np.linspace(0.0, 10.0, 11)
    truth = PoseTrajectory(t, t, np.zeros(11), np.zeros(11))
    short = PoseTrajectory(t, 0.9 * t, np.zeros(11), np.zeros(11))  # 10 % scale error
    metrics = evaluate(short, truth)
    assert metrics.distance == pytest.approx(10.0)
    assert metrics.drift == pytest.approx(0.1)
    assert metrics.rte == pytest.approx(0.1)


def test_ate_and_rte_agree_with_evo():
    evo = pytest.importorskip("evo")  # GPL-3: a test dependency only
    del evo
    from evo.core import metrics as evo_metrics
    from evo.core.trajectory import PoseTrajectory3D

    truth, noisy = _wiggly(seed=3)
    ours = evaluate(PoseTrajectory.from_poses(truth.times, noisy), truth)

    def to_evo(poses):
        xyz = np.column_stack((poses[:, 0], poses[:, 1], np.zeros(len(poses))))
        half = 0.5 * poses[:, 2]
        zeros = np.zeros(len(poses))
        quat = np.column_stack((np.cos(half), zeros, zeros, np.sin(half)))  # w, x, y, z
        return PoseTrajectory3D(xyz, quat, truth.times)

    reference, estimate = to_evo(truth.poses), to_evo(noisy)
    aligned = to_evo(noisy)
    aligned.align(reference, correct_scale=False)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((reference, aligned))
    assert ours.ate == pytest.approx(ape.get_statistic(evo_metrics.StatisticsType.rmse),
                                     rel=1e-6)
    rpe = evo_metrics.RPE(evo_metrics.PoseRelation.translation_part, delta=1,
                          delta_unit=evo_metrics.Unit.frames, all_pairs=False)
    rpe.process_data((reference, estimate))
    assert ours.rte == pytest.approx(rpe.get_statistic(evo_metrics.StatisticsType.mean),
                                     rel=1e-6)
