"""Dual-IMU yaw fusion (thesis A.3.1): ``psi = w_f psi_f + w_r psi_r`` on the unit circle.

The weights are confidences of the two IMUs from a sliding window of their
recent samples: each IMU's score is ``1 / (var_a / s_a^2 + var_g / s_g^2)``,
with ``var_a`` the accelerometer variance (vibration; the trace of the
sample covariance over the window) and ``var_g`` the gyroscope variance, each
made dimensionless by a reference level (``accel_scale``, ``gyro_scale``);
the two scores are normalised to ``w_f + w_r = 1``.

A plain weighted sum of angles jumps where one yaw has wrapped past +-pi and
the other has not (179 deg and -179 deg average to 0).  The weighted sum is
therefore taken on the unit circle, ``atan2(sum w sin psi, sum w cos psi)``
(:func:`circular_mean`), which equals ``w_f psi_f + w_r psi_r`` whenever the
two angles are close and never jumps at the wrap.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError


def wrap_angle(angle):
    """Wrap an angle (or array) to [-pi, pi)."""
    return (np.asarray(angle, float) + math.pi) % (2.0 * math.pi) - math.pi


def circular_mean(angles, weights=None) -> float:
    """Weighted mean of angles on the unit circle [rad], in [-pi, pi].

    Parameters
    ----------
    angles : array_like
        [rad] The angles.
    weights : array_like or None, default None
        Non-negative weights (None: equal), not all zero.

    Returns
    -------
    float
        ``atan2(sum w sin a, sum w cos a)``.

    Raises
    ------
    OptionError
        When the weights are negative, all zero, non-finite or of another length.
    """
    angles = np.asarray(angles, float).ravel()
    weights = np.ones_like(angles) if weights is None else np.asarray(weights, float).ravel()
    if weights.shape != angles.shape or not np.all(np.isfinite(weights)) or np.any(weights < 0):
        raise OptionError("circular_mean needs one finite, non-negative weight per angle")
    if not weights.any():
        raise OptionError("circular_mean weights are all zero")
    return math.atan2(float(weights @ np.sin(angles)), float(weights @ np.cos(angles)))


@dataclass(frozen=True)
class FusionSettings:
    """Settings of :class:`DualImuYaw`.

    Parameters
    ----------
    window : int, default 50
        Samples per IMU in the variance window (at least 2).
    accel_scale : float, default 0.5
        [m/s^2] Reference accelerometer standard deviation (vibration level).
    gyro_scale : float, default 0.05
        [rad/s] Reference gyroscope standard deviation.
    """

    window: int = 50
    accel_scale: float = 0.5
    gyro_scale: float = 0.05

    def __post_init__(self) -> None:
        if isinstance(self.window, bool) or not isinstance(self.window, int) or self.window < 2:
            raise OptionError(f"invalid fusion.window={self.window!r}: must be an integer >= 2")
        for name in ("accel_scale", "gyro_scale"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise OptionError(f"invalid fusion.{name}={value!r}: must be > 0 and finite")


class _Window:
    def __init__(self, size: int):
        self.accel: deque = deque(maxlen=size)
        self.gyro: deque = deque(maxlen=size)

    def variances(self) -> tuple[float, float]:
        if len(self.accel) < 2:
            return 0.0, 0.0
        accel, gyro = np.asarray(self.accel), np.asarray(self.gyro)
        return float(accel.var(axis=0, ddof=1).sum()), float(gyro.var(axis=0, ddof=1).sum())


class DualImuYaw:
    """Confidence-weighted fusion of the front and rear IMU yaw (module docstring).

    Feed each IMU's samples with :meth:`add`, then :meth:`fuse` its two
    filtered yaw angles; :meth:`weights` gives ``(w_f, w_r)``.
    """

    NAMES = ("front", "rear")

    def __init__(self, settings: FusionSettings | None = None):
        self.settings = settings or FusionSettings()
        self._windows = {name: _Window(self.settings.window) for name in self.NAMES}

    def add(self, name: str, gyro, accel) -> None:
        """Add one sample of IMU ``name`` ("front" or "rear") to its window."""
        if name not in self._windows:
            raise OptionError(f"unknown IMU {name!r}: choose front or rear")
        window = self._windows[name]
        window.gyro.append(np.asarray(gyro, float).reshape(3))
        window.accel.append(np.asarray(accel, float).reshape(3))

    def scores(self) -> tuple[float, float]:
        """The unnormalised confidences ``1 / (var_a / s_a^2 + var_g / s_g^2)`` (front, rear)."""
        s = self.settings
        out = []
        for name in self.NAMES:
            var_a, var_g = self._windows[name].variances()
            out.append(1.0 / (var_a / s.accel_scale ** 2 + var_g / s.gyro_scale ** 2 + 1e-9))
        return out[0], out[1]

    def weights(self) -> tuple[float, float]:
        """``(w_f, w_r)``, summing to one (equal before two samples of each IMU)."""
        front, rear = self.scores()
        return front / (front + rear), rear / (front + rear)

    def fuse(self, yaw_front: float, yaw_rear: float) -> float:
        """``psi = w_f psi_f + w_r psi_r`` on the unit circle [rad]."""
        return circular_mean([yaw_front, yaw_rear], self.weights())

    def fuse_vectors(self, front, rear) -> np.ndarray:
        """The same weights applied to two vectors (e.g. the two gyroscope readings)."""
        w_f, w_r = self.weights()
        return w_f * np.asarray(front, float) + w_r * np.asarray(rear, float)
