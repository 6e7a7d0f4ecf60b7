"""State estimation (thesis A.3): AHRS filters, dual-IMU yaw fusion and the planar EKF.

* :class:`AttitudeFilter` (:class:`AttitudeSettings`): Madgwick or Mahony per
  IMU, with gyroscope-bias compensation and an accelerometer low-pass (A.3.1);
* :class:`DualImuYaw` (:class:`FusionSettings`), :func:`circular_mean`: the
  confidence-weighted yaw of the two IMUs on the unit circle (A.3.1);
* :class:`PlanarEkf` (:class:`EkfSettings` with :class:`PoseNoise`,
  :class:`OdometryNoise`, :class:`WheelSpeedNoise`): the EKF on
  ``[x, y, psi, v_x, v_y, b_g]`` with gated pose, odometry and wheel-speed
  updates (A.3.2); :func:`chi2_bounds` for its consistency checks;
* :class:`SensorEstimator`, :class:`EstimatingController`
  (:class:`EstimatorSettings`): all of it on the MuJoCo car's sensors, and a
  controller driven from the estimate (``forceinv run --estimator ekf``).

See docs/estimation.md.
"""

from forceinv.estimation.attitude import (
    METHODS,
    AttitudeFilter,
    AttitudeSettings,
    quaternion_to_euler,
    quaternion_to_matrix,
)
from forceinv.estimation.ekf import (
    STATE_NAMES,
    EkfSettings,
    OdometryNoise,
    PlanarEkf,
    PoseNoise,
    UpdateStats,
    WheelSpeedNoise,
    chi2_bounds,
    level_acceleration,
)
from forceinv.estimation.fusion import DualImuYaw, FusionSettings, circular_mean, wrap_angle
from forceinv.estimation.pipeline import EstimatingController, EstimatorSettings, SensorEstimator

ESTIMATORS = ("none", "ekf")
"""What ``forceinv run --estimator`` accepts: the true state, or the EKF's estimate."""

__all__ = ["ESTIMATORS", "METHODS", "STATE_NAMES", "AttitudeFilter", "AttitudeSettings",
           "DualImuYaw", "EkfSettings", "EstimatingController", "EstimatorSettings",
           "FusionSettings", "OdometryNoise", "PlanarEkf", "PoseNoise", "SensorEstimator",
           "UpdateStats", "WheelSpeedNoise", "chi2_bounds", "circular_mean",
           "level_acceleration", "quaternion_to_euler", "quaternion_to_matrix", "wrap_angle"]
