"""Attitude (AHRS) filters of one IMU: Madgwick and Mahony with gyroscope-bias compensation.

Thesis A.3.1: each IMU is filtered on its own by a Madgwick or a Mahony filter,
with bias-compensated gyroscope integration and a low-pass filter on the
accelerometer against motor vibration.

Frames.  The quaternion ``q = (w, x, y, z)`` rotates chassis-frame vectors
into the world frame (ISO 8855, z up).  The accelerometer reads the specific
force, +g on the chassis z axis at rest (as the MuJoCo IMUs and the
``ahrs`` package expect), so the filters pull the chassis z axis onto the
measured specific force.  Without a magnetometer the yaw is the integral of
the bias-compensated yaw rate; gravity only observes roll, pitch and the x/y
gyroscope biases.

* Madgwick (gradient descent, Madgwick 2010, eqs. 12-13, 25-26, 33-34; bias
  compensation eqs. 47-48): ``q_dot = q (x) (0, w - b) / 2 - beta grad/|grad|``
  with ``grad = J^T f`` the gradient of the gravity objective and
  ``b_dot = zeta * 2 q* (x) grad/|grad|``.
* Mahony (explicit complementary filter, Mahony et al. 2008, eqs. 32, 48):
  ``e = a/|a| x R^T e_z``, ``b_dot = -k_I e``, ``q_dot = q (x) (0, w - b + k_P e) / 2``.

Both reduce to the ``ahrs`` package's ``updateIMU`` when the low-pass and the
Madgwick bias gain are off (a test holds them to it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from forceinv.errors import OptionError

METHODS = ("madgwick", "mahony")
"""The attitude filters :class:`AttitudeFilter` implements."""


@njit(cache=True)
def _normalise(q):
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    q /= n


@njit(cache=True)
def _lowpass(state, accel, alpha):
    for i in range(3):
        state[i] += alpha * (accel[i] - state[i])


@njit(cache=True)
def madgwick_step(q, bias, accel_state, gyro, accel, dt, beta, zeta, alpha, accel_gate):
    """One Madgwick update in place (module docstring): ``q``, ``bias``, ``accel_state``.

    ``alpha`` is the accelerometer low-pass coefficient (1: off); the
    correction is skipped when ``| |a| - g | > accel_gate`` (m/s^2) or the
    accelerometer reads zero.
    """
    _lowpass(accel_state, accel, alpha)
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    gx, gy, gz = gyro[0] - bias[0], gyro[1] - bias[1], gyro[2] - bias[2]
    # eq. (12): q_dot = 0.5 q (x) (0, w)
    dw = 0.5 * (-qx * gx - qy * gy - qz * gz)
    dx = 0.5 * (qw * gx + qy * gz - qz * gy)
    dy = 0.5 * (qw * gy - qx * gz + qz * gx)
    dz = 0.5 * (qw * gz + qx * gy - qy * gx)
    ax, ay, az = accel_state[0], accel_state[1], accel_state[2]
    norm = math.sqrt(ax * ax + ay * ay + az * az)
    if norm > 0.0 and abs(norm - 9.80665) <= accel_gate:
        ax, ay, az = ax / norm, ay / norm, az / norm
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        w, x, y, z = qw / n, qx / n, qy / n, qz / n
        # eq. (25): objective, eq. (26): Jacobian, eq. (34): gradient J^T f
        f0 = 2.0 * (x * z - w * y) - ax
        f1 = 2.0 * (w * x + y * z) - ay
        f2 = 2.0 * (0.5 - x * x - y * y) - az
        s0 = -2.0 * y * f0 + 2.0 * x * f1
        s1 = 2.0 * z * f0 + 2.0 * w * f1 - 4.0 * x * f2
        s2 = -2.0 * w * f0 + 2.0 * z * f1 - 4.0 * y * f2
        s3 = 2.0 * x * f0 + 2.0 * y * f1
        g = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3)
        if g > 0.0:
            s0, s1, s2, s3 = s0 / g, s1 / g, s2 / g, s3 / g
            if zeta > 0.0:
                # eqs. (47)-(48): gyro error 2 q* (x) grad, integrated into the bias
                ex = 2.0 * (w * s1 - x * s0 - y * s3 + z * s2)
                ey = 2.0 * (w * s2 + x * s3 - y * s0 - z * s1)
                ez = 2.0 * (w * s3 - x * s2 + y * s1 - z * s0)
                bias[0] += zeta * ex * dt
                bias[1] += zeta * ey * dt
                bias[2] += zeta * ez * dt
            # eq. (33)
            dw -= beta * s0
            dx -= beta * s1
            dy -= beta * s2
            dz -= beta * s3
    # eq. (13)
    q[0] = qw + dw * dt
    q[1] = qx + dx * dt
    q[2] = qy + dy * dt
    q[3] = qz + dz * dt
    _normalise(q)


@njit(cache=True)
def mahony_step(q, bias, accel_state, gyro, accel, dt, k_p, k_i, alpha, accel_gate):
    """One Mahony update in place (module docstring): ``q``, ``bias``, ``accel_state``."""
    _lowpass(accel_state, accel, alpha)
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    ox, oy, oz = gyro[0], gyro[1], gyro[2]
    ax, ay, az = accel_state[0], accel_state[1], accel_state[2]
    norm = math.sqrt(ax * ax + ay * ay + az * az)
    if norm > 0.0 and abs(norm - 9.80665) <= accel_gate:
        ax, ay, az = ax / norm, ay / norm, az / norm
        # R^T e_z: the world z axis in the chassis frame (the last row of R)
        vx = 2.0 * (qx * qz - qw * qy)
        vy = 2.0 * (qw * qx + qy * qz)
        vz = 1.0 - 2.0 * (qx * qx + qy * qy)
        # eq. (32c): e = a x v
        ex = ay * vz - az * vy
        ey = az * vx - ax * vz
        ez = ax * vy - ay * vx
        # eq. (32b): b_dot = -k_I e
        bias[0] -= k_i * ex * dt
        bias[1] -= k_i * ey * dt
        bias[2] -= k_i * ez * dt
        ox += k_p * ex
        oy += k_p * ey
        oz += k_p * ez
    ox -= bias[0]
    oy -= bias[1]
    oz -= bias[2]
    q[0] = qw + 0.5 * (-qx * ox - qy * oy - qz * oz) * dt
    q[1] = qx + 0.5 * (qw * ox + qy * oz - qz * oy) * dt
    q[2] = qy + 0.5 * (qw * oy - qx * oz + qz * ox) * dt
    q[3] = qz + 0.5 * (qw * oz + qx * oy - qy * ox) * dt
    _normalise(q)


@njit(cache=True)
def _run(method, q, bias, accel_state, gyro, accel, dt, gain, bias_gain, alpha, accel_gate):
    n = gyro.shape[0]
    out = np.empty((n, 4))
    biases = np.empty((n, 3))
    for k in range(n):
        if method == 0:
            madgwick_step(q, bias, accel_state, gyro[k], accel[k], dt[k], gain, bias_gain,
                          alpha[k], accel_gate)
        else:
            mahony_step(q, bias, accel_state, gyro[k], accel[k], dt[k], gain, bias_gain,
                        alpha[k], accel_gate)
        out[k] = q
        biases[k] = bias
    return out, biases


def quaternion_to_euler(q) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad] of a chassis-to-world quaternion (w, x, y, z), Z-Y-X order."""
    w, x, y, z = (float(v) for v in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quaternion_to_matrix(q) -> np.ndarray:
    """The 3 x 3 rotation matrix (chassis to world) of a quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _positive(name: str, value, *, allow_zero: bool = True, allow_inf: bool = False) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"invalid attitude.{name}={value!r}: must be a number") from None
    bad = math.isnan(value) or (math.isinf(value) and not allow_inf) or value < 0.0
    if bad or (value == 0.0 and not allow_zero):
        raise OptionError(f"invalid attitude.{name}={value!r}: must be "
                          f"{'>= 0' if allow_zero else '> 0'}{'' if allow_inf else ' and finite'}")
    return value


@dataclass(frozen=True)
class AttitudeSettings:
    """Settings of one IMU's attitude filter.

    Parameters
    ----------
    method : {"madgwick", "mahony"}, default "madgwick"
        The filter (module docstring).
    gain : float or None, default None
        Madgwick ``beta`` [rad/s] or Mahony ``k_P`` [1/s]; None: 0.033 for
        Madgwick (the ``ahrs`` package's IMU default), 1.0 for Mahony.
    bias_gain : float or None, default None
        Madgwick ``zeta`` [rad/s^2] or Mahony ``k_I`` [1/s^2] of the gyroscope
        bias estimate (0: no bias compensation); None: 0.002 for Madgwick,
        0.3 for Mahony.
    accel_cutoff : float or None, default 20.0
        [Hz] Cut-off of the first-order accelerometer low-pass (None: off).
    accel_gate : float, default inf
        [m/s^2] Skip the gravity correction when the specific-force magnitude
        differs from g by more than this (hard braking, kerbs); inf: never skip.
    """

    method: str = "madgwick"
    gain: float | None = None
    bias_gain: float | None = None
    accel_cutoff: float | None = 20.0
    accel_gate: float = math.inf

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise OptionError(f"invalid attitude.method={self.method!r}: choose "
                              f"{' or '.join(METHODS)}")
        madgwick = self.method == "madgwick"
        gain = (0.033 if madgwick else 1.0) if self.gain is None else self.gain
        bias_gain = (0.002 if madgwick else 0.3) if self.bias_gain is None else self.bias_gain
        object.__setattr__(self, "gain", _positive("gain", gain))
        object.__setattr__(self, "bias_gain", _positive("bias_gain", bias_gain))
        if self.accel_cutoff is not None:
            object.__setattr__(self, "accel_cutoff",
                               _positive("accel_cutoff", self.accel_cutoff, allow_zero=False))
        object.__setattr__(self, "accel_gate",
                           _positive("accel_gate", self.accel_gate, allow_zero=False,
                                     allow_inf=True))

    def lowpass_alpha(self, dt):
        """The low-pass coefficient ``dt / (tau + dt)``, ``tau = 1 / (2 pi f_c)`` (1: off)."""
        if self.accel_cutoff is None:
            return np.ones_like(np.asarray(dt, float))
        tau = 1.0 / (2.0 * math.pi * self.accel_cutoff)
        dt = np.asarray(dt, float)
        return dt / (tau + dt)


class AttitudeFilter:
    """The attitude of one IMU, updated sample by sample or over arrays.

    Parameters
    ----------
    settings : AttitudeSettings or None, default None
        The filter and its gains (None: the defaults).
    quaternion : array_like or None, default None
        Initial chassis-to-world quaternion (w, x, y, z); None: identity.
    bias : array_like or None, default None
        [rad/s] Initial gyroscope bias estimate; None: zero.
    """

    def __init__(self, settings: AttitudeSettings | None = None, quaternion=None, bias=None):
        self.settings = settings or AttitudeSettings()
        self._method = METHODS.index(self.settings.method)
        self.reset(quaternion, bias)

    def reset(self, quaternion=None, bias=None) -> None:
        """Restart from ``quaternion`` (None: identity) and ``bias`` (None: zero)."""
        q = np.array([1.0, 0.0, 0.0, 0.0] if quaternion is None else quaternion, float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) == 0.0:
            raise OptionError(f"invalid initial quaternion {quaternion!r}: expected 4 finite "
                              "numbers, not all zero")
        self.quaternion = q / np.linalg.norm(q)
        self.bias = np.zeros(3) if bias is None else np.array(bias, float).reshape(3)
        self._accel = None
        self._alpha_dt = self._alpha = math.nan

    @classmethod
    def from_yaw(cls, yaw: float, settings: AttitudeSettings | None = None) -> AttitudeFilter:
        """A level filter heading ``yaw`` [rad]."""
        return cls(settings, [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])

    def update(self, gyro, accel, dt: float) -> np.ndarray:
        """Take one sample: gyroscope [rad/s] and accelerometer [m/s^2] over ``dt`` [s].

        Returns the new quaternion (a copy).

        Raises
        ------
        OptionError
            When a sample is not three finite numbers or ``dt`` is not positive.
        """
        gyro = np.asarray(gyro, float).reshape(3)
        accel = np.asarray(accel, float).reshape(3)
        if not (dt > 0.0 and math.isfinite(dt) and math.isfinite(gyro.sum() + accel.sum())):
            raise OptionError(f"an IMU sample needs finite readings and dt > 0 (dt={dt!r})")
        if self._accel is None:
            self._accel = accel.copy()
        if dt != self._alpha_dt:
            self._alpha_dt, self._alpha = dt, float(self.settings.lowpass_alpha(dt))
        s = self.settings
        step = madgwick_step if self._method == 0 else mahony_step
        step(self.quaternion, self.bias, self._accel, gyro, accel, dt, s.gain, s.bias_gain,
             self._alpha, s.accel_gate)
        return self.quaternion.copy()

    def run(self, gyro, accel, dt) -> tuple[np.ndarray, np.ndarray]:
        """Filter arrays of samples (N x 3 each, ``dt`` a scalar or N steps) in one compiled loop.

        Returns
        -------
        quaternions : ndarray, shape (N, 4)
            The quaternion after each sample.
        biases : ndarray, shape (N, 3)
            The gyroscope bias estimate after each sample [rad/s].

        Raises
        ------
        OptionError
            When the arrays are not N x 3, not finite, or a step is not positive.
        """
        gyro = np.ascontiguousarray(gyro, float)
        accel = np.ascontiguousarray(accel, float)
        if gyro.ndim != 2 or gyro.shape[1] != 3 or accel.shape != gyro.shape:
            raise OptionError(f"gyro and accel must both be N x 3 arrays, got {gyro.shape} and "
                              f"{accel.shape}")
        steps = np.broadcast_to(np.asarray(dt, float), (gyro.shape[0],)).copy()
        if not (np.all(np.isfinite(gyro)) and np.all(np.isfinite(accel))):
            raise OptionError("gyro and accel samples must be finite")
        if not np.all((steps > 0.0) & np.isfinite(steps)):
            raise OptionError("every dt must be a positive, finite time step [s]")
        if self._accel is None:
            self._accel = accel[0].copy() if gyro.shape[0] else np.zeros(3)
        s = self.settings
        return _run(self._method, self.quaternion, self.bias, self._accel, gyro, accel, steps,
                    s.gain, s.bias_gain, s.lowpass_alpha(steps), s.accel_gate)

    @property
    def euler(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) [rad]."""
        return quaternion_to_euler(self.quaternion)

    @property
    def matrix(self) -> np.ndarray:
        """The chassis-to-world rotation matrix."""
        return quaternion_to_matrix(self.quaternion)

    @property
    def filtered_accel(self) -> np.ndarray:
        """The low-passed accelerometer reading [m/s^2] (zeros before the first sample)."""
        return np.zeros(3) if self._accel is None else self._accel.copy()
