"""Trajectory error metrics of thesis App. C.2.4-C.2.5: ATE, RTE, HDG (and drift).

``evaluate(estimate, ground_truth)`` interpolates the ground truth onto the
estimate's times (estimate poses outside the ground truth's span are left
out, C.2.5), then

* **ATE** [m]: RMSE of the positions after the SE(2) Umeyama alignment of the
  estimate onto the ground truth (rotation and translation, no scale);
* **RTE** [m]: mean over consecutive frames of the norm of the difference of
  the frame-to-frame translations, each expressed in its previous frame
  (``relative(p_{k-1}, p_k)``), so it does not depend on any alignment;
* **HDG** [rad]: mean absolute heading error after unwrapping both heading
  traces and zeroing them at frame 0 (so a full-turn error counts as one);
* **drift** [-]: the final position error of the estimate anchored at the
  ground truth's first pose, divided by the ground-truth distance travelled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.odometry import se2
from forceinv.odometry.scan import ScanError
from forceinv.odometry.trajectory import PoseTrajectory

__all__ = ["OdometryMetrics", "align_se2", "evaluate"]


@dataclass(frozen=True, eq=False)
class OdometryMetrics:
    """The errors of one estimate against its ground truth (module docstring).

    Attributes
    ----------
    ate, rte : float
        [m] Absolute (after alignment) and relative trajectory errors.
    hdg : float
        [rad] Mean absolute heading error (``hdg_deg`` in degrees).
    drift : float
        Final position error (anchored at frame 0) over the distance travelled.
    distance : float
        [m] Ground-truth distance over the compared frames.
    frames : int
        Number of compared frames.
    times : ndarray
        [s] Times of the compared frames.
    aligned : ndarray
        (n, 3) estimate after the SE(2) alignment.
    anchored : ndarray
        (n, 3) estimate moved so that its first pose is the ground truth's.
    truth : ndarray
        (n, 3) ground truth at ``times``.
    position_error : ndarray
        [m] Per-frame position error of ``aligned``.
    heading_error : ndarray
        [rad] Per-frame signed heading error (unwrapped, zeroed at frame 0).
    """

    ate: float
    rte: float
    hdg: float
    drift: float
    distance: float
    frames: int
    times: np.ndarray
    aligned: np.ndarray
    anchored: np.ndarray
    truth: np.ndarray
    position_error: np.ndarray
    heading_error: np.ndarray

    @property
    def hdg_deg(self) -> float:
        """[deg] :attr:`hdg` in degrees."""
        return math.degrees(self.hdg)

    def as_dict(self) -> dict:
        """The scalar metrics (``hdg_deg`` in degrees, drift as a fraction)."""
        return {"ate": self.ate, "rte": self.rte, "hdg_deg": self.hdg_deg,
                "drift": self.drift, "distance": self.distance, "frames": self.frames}


def align_se2(estimate_xy, truth_xy) -> np.ndarray:
    """The pose that maps the estimate's positions onto the truth's (SE(2) Umeyama, C.2.5)."""
    return se2.fit_rigid(estimate_xy, truth_xy)


def evaluate(estimate: PoseTrajectory, ground_truth: PoseTrajectory) -> OdometryMetrics:
    """ATE, RTE, HDG and drift of ``estimate`` against ``ground_truth``.

    Parameters
    ----------
    estimate : PoseTrajectory
        The odometry's poses (any world frame: the alignment removes it).
    ground_truth : PoseTrajectory
        The true poses of the same sensor, interpolated onto the estimate's times.

    Returns
    -------
    OdometryMetrics
        The metrics and the per-frame series behind them.

    Raises
    ------
    ScanError
        When the two trajectories share fewer than two frames in time (no
        overlap, or the estimate lies outside the ground truth's span).
    """
    for name, value in (("estimate", estimate), ("ground_truth", ground_truth)):
        if not isinstance(value, PoseTrajectory):
            raise ScanError(f"{name} must be a PoseTrajectory, got {type(value).__name__}")
    t0, t1 = float(ground_truth.times[0]), float(ground_truth.times[-1])
    inside = (estimate.times >= t0) & (estimate.times <= t1)
    if np.count_nonzero(inside) < 2:
        raise ScanError(
            f"the estimate ({estimate.times[0]:.6g}..{estimate.times[-1]:.6g} s) and the ground "
            f"truth ({t0:.6g}..{t1:.6g} s) share {int(np.count_nonzero(inside))} frame(s) in "
            "time; at least 2 are needed (are both on the same clock?)")
    times = estimate.times[inside]
    est = estimate.poses[inside]
    truth = ground_truth.interpolate(times).poses
    transform = align_se2(est[:, :2], truth[:, :2])
    aligned = se2.compose(transform, est)
    position_error = np.hypot(*(aligned[:, :2] - truth[:, :2]).T)
    ate = float(np.sqrt(np.mean(position_error**2)))
    step_est = se2.relative(est[:-1], est[1:])
    step_true = se2.relative(truth[:-1], truth[1:])
    rte = float(np.mean(np.hypot(*(step_est[:, :2] - step_true[:, :2]).T)))
    heading_est = np.unwrap(est[:, 2])
    heading_true = np.unwrap(truth[:, 2])
    heading_error = (heading_est - heading_est[0]) - (heading_true - heading_true[0])
    hdg = float(np.mean(np.abs(heading_error)))
    anchored = se2.compose(se2.compose(truth[0], se2.inverse(est[0])), est)
    distance = float(np.sum(np.hypot(*np.diff(truth[:, :2], axis=0).T)))
    final = float(np.hypot(*(anchored[-1, :2] - truth[-1, :2])))
    drift = final / distance if distance > 0 else math.nan
    return OdometryMetrics(ate, rte, hdg, drift, distance, int(times.size), times, aligned,
                           anchored, truth, position_error, heading_error)
