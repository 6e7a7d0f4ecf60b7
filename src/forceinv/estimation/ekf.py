"""Planar EKF on ``[x, y, psi, v_x, v_y, b_g]`` (thesis A.3.2).

State: the CG's world position ``x, y`` [m], the yaw ``psi`` [rad], the CG
velocity ``v_x, v_y`` [m/s] in the heading (yaw-only) frame and the yaw-rate
gyroscope bias ``b_g`` [rad/s] (ISO 8855 axes).

Prediction (A.3.2: ``psi_dot = omega_z - b_g``, ``v += R a_imu dt``), driven
by an IMU sample: the yaw rate ``omega_z`` and the specific force with gravity
removed and rotated into the heading frame (``a_x, a_y``; see
:func:`level_acceleration`).  In the rotating heading frame, with
``r = omega_z - b_g``::

    x'   = x + (v_x cos psi - v_y sin psi) dt      psi' = psi + r dt
    y'   = y + (v_x sin psi + v_y cos psi) dt      b_g' = b_g
    v_x' = v_x + (a_x + r v_y) dt                  v_y' = v_y + (a_y - r v_x) dt

The input noise (accelerometer ``accel_noise``, gyroscope ``gyro_noise``, per
sample) enters through the input Jacobian; ``velocity_walk`` (unmodelled
acceleration) and ``bias_walk`` are random walks per sqrt(s).

Updates, each optional and each with its noise model:

* :meth:`PlanarEkf.update_pose`: an absolute pose ``(x, y, psi)`` (motion
  capture, :class:`PoseNoise`; AprilTags, the same model with its own values);
* :meth:`PlanarEkf.update_odometry`: a LiDAR-odometry increment, the relative
  pose ``(dx, dy, dpsi)`` in the frame of the pose at the previous increment
  (stochastic cloning: the filter keeps a copy of that pose and its
  cross-covariance; :class:`OdometryNoise`);
* :meth:`PlanarEkf.update_wheel_speeds`: axle-mean wheel speeds
  (:class:`WheelSpeedNoise`).

Each update is gated: the squared Mahalanobis distance of the innovation,
``d^2 = nu^T S^-1 nu``, is compared with the chi-square quantile of the
update's dimension (``EkfSettings.gate``); a larger one is rejected and
counted (:attr:`PlanarEkf.rejected`).  Angle residuals are wrapped to
[-pi, pi).  Accepted updates use the Joseph form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numba import njit
from scipy.stats import chi2

from forceinv.errors import OptionError
from forceinv.estimation.fusion import wrap_angle

STATE_NAMES = ("x", "y", "yaw", "v_x", "v_y", "gyro_bias")
"""The EKF state, in order (units: m, m, rad, m/s, m/s, rad/s)."""
GRAVITY = 9.80665
_N = 6  # filter state; the odometry clone (x, y, psi) takes entries 6..8


@lru_cache(maxsize=64)
def _chi2_quantile(probability: float, dimension: int) -> float:
    return float(chi2.ppf(probability, dimension))


@njit(cache=True)
def _wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _predict(s, P, ax, ay, omega, dt, accel_noise, gyro_noise, velocity_walk, bias_walk):
    """The prediction of the module docstring, in place on ``s`` and ``P`` (9 x 9 with the
    odometry clone, which the motion leaves where it is); returns the corrected yaw rate."""
    x, y, psi, vx, vy, b = s[0], s[1], s[2], s[3], s[4], s[5]
    r = omega - b
    c, sn = math.cos(psi), math.sin(psi)
    s[0] = x + (vx * c - vy * sn) * dt
    s[1] = y + (vx * sn + vy * c) * dt
    s[2] = _wrap(psi + r * dt)
    s[3] = vx + (ax + r * vy) * dt
    s[4] = vy + (ay - r * vx) * dt
    n = s.shape[0]
    F = np.eye(n)
    F[0, 2] = (-vx * sn - vy * c) * dt
    F[0, 3], F[0, 4] = c * dt, -sn * dt
    F[1, 2] = (vx * c - vy * sn) * dt
    F[1, 3], F[1, 4] = sn * dt, c * dt
    F[2, 5] = -dt
    F[3, 4], F[3, 5] = r * dt, -vy * dt
    F[4, 3], F[4, 5] = -r * dt, vx * dt
    G = np.zeros((n, 3))  # input noise: a_x, a_y, omega_z
    G[3, 0] = dt
    G[4, 1] = dt
    G[2, 2], G[3, 2], G[4, 2] = dt, vy * dt, -vx * dt
    noise = np.array([accel_noise ** 2, accel_noise ** 2, gyro_noise ** 2])
    Q = (G * noise) @ G.T
    Q[3, 3] += velocity_walk ** 2 * dt
    Q[4, 4] += velocity_walk ** 2 * dt
    Q[5, 5] += bias_walk ** 2 * dt
    P[:, :] = F @ P @ F.T + Q
    return r


@njit(cache=True)
def _innovation(P, H, R, residual):
    """The innovation covariance ``S = H P H^T + R`` and ``d^2 = nu^T S^-1 nu``."""
    S = H @ P @ H.T + R
    return S, float(residual @ np.linalg.solve(S, residual))


@njit(cache=True)
def _correct(s, P, residual, H, R, S):
    """Apply an accepted update in place on ``s``; returns the Joseph-form covariance."""
    K = np.linalg.solve(S, H @ P).T  # P H^T S^-1 (S symmetric)
    s += K @ residual
    s[2] = _wrap(s[2])
    s[8] = _wrap(s[8])
    A = np.eye(s.shape[0]) - K @ H
    return A @ P @ A.T + K @ R @ K.T


def _number(owner: str, name: str, value, *, positive: bool = False) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"invalid {owner}.{name}={value!r}: must be a number") from None
    if not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
        raise OptionError(f"invalid {owner}.{name}={value!r}: must be "
                          f"{'> 0' if positive else '>= 0'} and finite")
    return value


def _check(owner: str, obj, positive=(), non_negative=()) -> None:
    for name in positive:
        object.__setattr__(obj, name, _number(owner, name, getattr(obj, name), positive=True))
    for name in non_negative:
        object.__setattr__(obj, name, _number(owner, name, getattr(obj, name)))


@dataclass(frozen=True)
class PoseNoise:
    """Noise of an absolute pose measurement (motion capture or an AprilTag fix).

    White and Gaussian, independent per component.

    Parameters
    ----------
    position : float, default 0.01
        [m] Standard deviation of x and y.
    yaw : float, default 0.01
        [rad] Standard deviation of the yaw.
    """

    position: float = 0.01
    yaw: float = 0.01

    def __post_init__(self) -> None:
        _check("pose_noise", self, positive=("position", "yaw"))

    def covariance(self) -> np.ndarray:
        return np.diag([self.position ** 2, self.position ** 2, self.yaw ** 2])


@dataclass(frozen=True)
class OdometryNoise:
    """Noise of a LiDAR-odometry increment ``(dx, dy, dpsi)``.

    Standard deviations grow with the increment:
    ``sigma_t = translation + translation_fraction |(dx, dy)|`` for each of
    dx, dy and ``sigma_r = rotation + rotation_fraction |dpsi|``.

    Parameters
    ----------
    translation : float, default 0.02
        [m] Floor of the translation standard deviation.
    rotation : float, default 0.01
        [rad] Floor of the rotation standard deviation.
    translation_fraction : float, default 0.02
        Translation standard deviation per metre travelled.
    rotation_fraction : float, default 0.02
        Rotation standard deviation per radian turned.
    """

    translation: float = 0.02
    rotation: float = 0.01
    translation_fraction: float = 0.02
    rotation_fraction: float = 0.02

    def __post_init__(self) -> None:
        _check("odometry_noise", self, positive=("translation", "rotation"),
               non_negative=("translation_fraction", "rotation_fraction"))

    def covariance(self, increment) -> np.ndarray:
        dx, dy, dpsi = increment
        s_t = self.translation + self.translation_fraction * math.hypot(dx, dy)
        s_r = self.rotation + self.rotation_fraction * abs(dpsi)
        return np.diag([s_t ** 2, s_t ** 2, s_r ** 2])


@dataclass(frozen=True)
class WheelSpeedNoise:
    """Noise of an axle-mean wheel speed, as a ground speed ``radius * spin`` [m/s].

    ``sigma = noise + slip_fraction |speed|``: the white sensor noise plus the
    longitudinal slip a free-rolling model does not know.

    Parameters
    ----------
    noise : float, default 0.05
        [m/s] Floor of the standard deviation.
    slip_fraction : float, default 0.03
        Standard deviation per m/s of speed (tyre slip, radius error).
    """

    noise: float = 0.05
    slip_fraction: float = 0.03

    def __post_init__(self) -> None:
        _check("wheel_noise", self, positive=("noise",), non_negative=("slip_fraction",))

    def variance(self, speed: float) -> float:
        return (self.noise + self.slip_fraction * abs(speed)) ** 2


@dataclass(frozen=True)
class EkfSettings:
    """Process noise, initial uncertainty and gating of :class:`PlanarEkf`.

    Parameters
    ----------
    accel_noise : float, default 0.05
        [m/s^2] Standard deviation of one horizontal specific-force sample
        (after gravity removal; tilt errors included).
    gyro_noise : float, default 0.002
        [rad/s] Standard deviation of one yaw-rate sample.
    velocity_walk : float, default 0.1
        [m/s/sqrt(s)] Random walk of the velocity (unmodelled acceleration).
    bias_walk : float, default 1e-4
        [rad/s/sqrt(s)] Random walk of the gyroscope bias.
    initial_std : tuple of 6 floats, default (0.05, 0.05, 0.02, 0.1, 0.1, 0.01)
        Initial standard deviations of the state (:data:`STATE_NAMES` order).
    gate : float or None, default 0.999
        Probability of the chi-square gate (None: no gating).
    mocap : PoseNoise, default PoseNoise(0.005, 0.005)
        Motion-capture pose noise.
    apriltag : PoseNoise, default PoseNoise(0.05, 0.03)
        AprilTag pose-fix noise.
    odometry : OdometryNoise, default OdometryNoise()
        LiDAR-odometry increment noise.
    wheels : WheelSpeedNoise, default WheelSpeedNoise()
        Wheel-speed noise.
    recover_after : int or None, default 10
        After this many consecutive rejections of one kind of update the
        next one is applied after scaling the covariance up until it just
        passes the gate (counted in ``UpdateStats.forced``): a filter that has
        lost track takes the measurements back instead of rejecting them for
        ever.  None: never.
    """

    accel_noise: float = 0.05
    gyro_noise: float = 0.002
    velocity_walk: float = 0.1
    bias_walk: float = 1e-4
    initial_std: tuple = (0.05, 0.05, 0.02, 0.1, 0.1, 0.01)
    gate: float | None = 0.999
    mocap: PoseNoise = field(default_factory=lambda: PoseNoise(0.005, 0.005))
    apriltag: PoseNoise = field(default_factory=lambda: PoseNoise(0.05, 0.03))
    odometry: OdometryNoise = field(default_factory=OdometryNoise)
    wheels: WheelSpeedNoise = field(default_factory=WheelSpeedNoise)
    recover_after: int | None = 10

    def __post_init__(self) -> None:
        _check("ekf", self, positive=("accel_noise", "gyro_noise"),
               non_negative=("velocity_walk", "bias_walk"))
        try:
            std = tuple(float(v) for v in self.initial_std)
        except (TypeError, ValueError):
            raise OptionError(f"invalid ekf.initial_std={self.initial_std!r}: expected 6 "
                              "numbers") from None
        if len(std) != _N or not all(math.isfinite(v) and v > 0 for v in std):
            raise OptionError(f"invalid ekf.initial_std={self.initial_std!r}: expected 6 "
                              "positive, finite standard deviations")
        object.__setattr__(self, "initial_std", std)
        if self.gate is not None:
            gate = _number("ekf", "gate", self.gate)
            if not 0.0 < gate < 1.0:
                raise OptionError(f"invalid ekf.gate={self.gate!r}: a probability in (0, 1) "
                                  "or None")
            object.__setattr__(self, "gate", gate)
        after = self.recover_after
        if after is not None and (isinstance(after, bool) or not isinstance(after, int)
                                  or after < 1):
            raise OptionError(f"invalid ekf.recover_after={after!r}: an integer >= 1 or None")
        for name, cls in (("mocap", PoseNoise), ("apriltag", PoseNoise),
                          ("odometry", OdometryNoise), ("wheels", WheelSpeedNoise)):
            value = getattr(self, name)
            if isinstance(value, dict):
                value = cls(**value)
            if not isinstance(value, cls):
                raise OptionError(f"invalid ekf.{name}={value!r}: expected a {cls.__name__}")
            object.__setattr__(self, name, value)

    def threshold(self, dimension: int) -> float:
        """The gate's squared Mahalanobis distance for an update of ``dimension`` (inf: none)."""
        return math.inf if self.gate is None else _chi2_quantile(self.gate, dimension)


def level_acceleration(specific_force, rotation) -> np.ndarray:
    """The horizontal acceleration ``(a_x, a_y)`` [m/s^2] in the heading frame.

    ``specific_force``: the accelerometer reading in the chassis frame (+g
    on z at rest); ``rotation``: the chassis-to-world rotation of the
    attitude filter.  The reading is rotated into the world axes, gravity
    ``(0, 0, g)`` removed, and the result turned by minus the attitude's own
    yaw (only roll and pitch of the attitude are used).
    """
    rotation = np.asarray(rotation, float)
    world = rotation @ np.asarray(specific_force, float) - np.array([0.0, 0.0, GRAVITY])
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * world[0] + s * world[1], -s * world[0] + c * world[1]])


@dataclass
class UpdateStats:
    """Counts and NIS sums of one kind of update."""

    accepted: int = 0
    rejected: int = 0
    forced: int = 0
    consecutive: int = 0
    nis_sum: float = 0.0
    dimension: int = 0
    nis: list = field(default_factory=list)

    @property
    def mean_nis(self) -> float:
        """Mean normalised innovation squared of the accepted updates (NaN: none)."""
        return self.nis_sum / self.accepted if self.accepted else math.nan


class PlanarEkf:
    """The planar EKF of the module docstring.

    Parameters
    ----------
    state : array_like of 6
        Initial state (:data:`STATE_NAMES`).
    settings : EkfSettings or None, default None
        Noise models and gating (None: the defaults).
    time : float, default 0.0
        [s] Time of the initial state.
    """

    def __init__(self, state, settings: EkfSettings | None = None, time: float = 0.0):
        self.settings = settings or EkfSettings()
        state = np.asarray(state, float).ravel()
        if state.shape != (_N,) or not np.all(np.isfinite(state)):
            raise OptionError(f"invalid EKF state {state!r}: expected 6 finite numbers "
                              f"({', '.join(STATE_NAMES)})")
        self._s = np.zeros(_N + 3)
        self._s[:_N] = state
        self._P = np.zeros((_N + 3, _N + 3))
        self._P[:_N, :_N] = np.diag(np.square(self.settings.initial_std))
        self.time = float(time)
        self.yaw_rate = 0.0
        self._clone = False
        self.stats: dict[str, UpdateStats] = {}
        self.keep_nis = False
        self.clone_pose()

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> np.ndarray:
        """The state estimate (a copy, :data:`STATE_NAMES` order)."""
        return self._s[:_N].copy()

    @property
    def covariance(self) -> np.ndarray:
        """The 6 x 6 state covariance (a copy)."""
        return self._P[:_N, :_N].copy()

    @property
    def rejected(self) -> int:
        """Updates rejected by the gate so far, all kinds together."""
        return sum(s.rejected for s in self.stats.values())

    def nees(self, true_state) -> float:
        """Normalised estimation error squared ``e^T P^-1 e`` of ``true_state`` (yaw wrapped)."""
        error = np.asarray(true_state, float) - self._s[:_N]
        error[2] = wrap_angle(error[2])
        return float(error @ np.linalg.solve(self._P[:_N, :_N], error))

    # ------------------------------------------------------------ prediction
    def predict(self, accel_xy, yaw_rate: float, dt: float) -> None:
        """Propagate over ``dt`` [s] with the heading-frame acceleration and the gyro yaw rate.

        Raises
        ------
        OptionError
            When ``dt`` is not positive or an input is not finite.
        """
        ax, ay = (float(v) for v in accel_xy)
        omega = float(yaw_rate)
        if not (dt > 0.0 and math.isfinite(dt)) or not all(map(math.isfinite, (ax, ay, omega))):
            raise OptionError(f"EKF prediction needs finite inputs and dt > 0 (dt={dt!r})")
        st = self.settings
        self.yaw_rate = _predict(self._s, self._P, ax, ay, omega, dt, st.accel_noise,
                                 st.gyro_noise, st.velocity_walk, st.bias_walk)
        self.time += dt

    # --------------------------------------------------------------- updates
    def _update(self, kind: str, residual, H, R, angles=()) -> bool:
        residual = np.asarray(residual, float)
        for i in angles:
            residual[i] = wrap_angle(residual[i])
        P = self._P
        H = np.ascontiguousarray(H, float)
        R = np.ascontiguousarray(R, float)
        S, d2 = _innovation(P, H, R, residual)
        stats = self.stats.setdefault(kind, UpdateStats(dimension=residual.size))
        if not math.isfinite(d2):
            raise OptionError(f"{kind} update: non-finite innovation")
        if d2 > self.settings.threshold(residual.size):
            after = self.settings.recover_after
            if after is None or stats.consecutive < after:
                stats.rejected += 1
                stats.consecutive += 1
                return False
            # lost track: inflate the covariance until the measurement just passes the gate
            P = P * (d2 / self.settings.threshold(residual.size))
            S, _ = _innovation(P, H, R, residual)
            stats.forced += 1
        stats.consecutive = 0
        self._P = _correct(self._s, P, residual, H, R, S)
        stats.accepted += 1
        stats.nis_sum += d2
        if self.keep_nis:
            stats.nis.append(d2)
        return True

    def update_pose(self, pose, noise: PoseNoise | None = None, kind: str = "mocap") -> bool:
        """Update with an absolute pose ``(x, y, psi)`` of the CG.

        Parameters
        ----------
        pose : array_like of 3
            [m, m, rad] The measured pose.
        noise : PoseNoise or None, default None
            Its noise (None: ``settings.mocap``, or ``settings.apriltag`` when
            ``kind == "apriltag"``).
        kind : str, default "mocap"
            Name under which the update is counted in :attr:`stats`.

        Returns
        -------
        bool
            False when the gate rejected it.
        """
        if noise is None:
            noise = self.settings.apriltag if kind == "apriltag" else self.settings.mocap
        z = np.asarray(pose, float).ravel()
        if z.shape != (3,) or not np.all(np.isfinite(z)):
            raise OptionError(f"invalid pose {pose!r}: expected finite (x, y, yaw)")
        H = np.zeros((3, _N + 3))
        H[0, 0] = H[1, 1] = H[2, 2] = 1.0
        return self._update(kind, z - self._s[:3], H, noise.covariance(), angles=(2,))

    def clone_pose(self) -> None:
        """Keep the current pose and its cross-covariance as the anchor of the next increment."""
        self._s[6:9] = self._s[0:3]
        P = self._P
        P[6:9, :] = P[0:3, :]
        P[:, 6:9] = P[:, 0:3]
        P[6:9, 6:9] = P[0:3, 0:3]
        self._clone = True

    def update_odometry(self, increment, noise: OdometryNoise | None = None,
                        kind: str = "lidar_odometry") -> bool:
        """Update with the relative pose since the anchor (the previous increment or reset).

        ``increment``: ``(dx, dy, dpsi)`` of the current pose in the anchor's
        frame, ``h = (R(psi_a)^T (p - p_a), psi - psi_a)``.  The current pose
        becomes the next anchor (whether or not the gate accepts it).
        """
        z = np.asarray(increment, float).ravel()
        if z.shape != (3,) or not np.all(np.isfinite(z)):
            raise OptionError(f"invalid odometry increment {increment!r}: expected finite "
                              "(dx, dy, dyaw)")
        noise = noise or self.settings.odometry
        s = self._s
        xa, ya, pa = s[6], s[7], s[8]
        c, sn = math.cos(pa), math.sin(pa)
        ex, ey = s[0] - xa, s[1] - ya
        h = np.array([c * ex + sn * ey, -sn * ex + c * ey, s[2] - pa])
        H = np.zeros((3, _N + 3))
        H[0, 0], H[0, 1], H[1, 0], H[1, 1] = c, sn, -sn, c
        H[0, 6], H[0, 7], H[1, 6], H[1, 7] = -c, -sn, sn, -c
        H[0, 8] = -sn * ex + c * ey
        H[1, 8] = -c * ex - sn * ey
        H[2, 2], H[2, 8] = 1.0, -1.0
        accepted = self._update(kind, z - h, H, noise.covariance(z), angles=(2,))
        self.clone_pose()
        return accepted

    def update_wheel_speeds(self, rear: float | None = None, front: float | None = None,
                            steer: float = 0.0, cg_to_front: float = 0.0,
                            noise: WheelSpeedNoise | None = None) -> bool:
        """Update with axle-mean wheel ground speeds [m/s] (``radius * spin``).

        The rear axle's mean speed is ``v_x``; the front axle's, its wheels
        steered by ``steer``, is ``v_x cos(steer) + (v_y + a r) sin(steer)``
        with ``r`` the bias-corrected yaw rate of the last prediction and
        ``a = cg_to_front``.  Give either axle or both.
        """
        noise = noise or self.settings.wheels
        s = self._s
        rows, residual, variances = [], [], []
        if rear is not None:
            row = np.zeros(_N + 3)
            row[3] = 1.0
            rows.append(row)
            residual.append(float(rear) - s[3])
            variances.append(noise.variance(rear))
        if front is not None:
            c, sn = math.cos(steer), math.sin(steer)
            r = self.yaw_rate
            row = np.zeros(_N + 3)
            row[3], row[4], row[5] = c, sn, -cg_to_front * sn
            rows.append(row)
            residual.append(float(front) - (s[3] * c + (s[4] + cg_to_front * r) * sn))
            variances.append(noise.variance(front))
        if not rows:
            raise OptionError("update_wheel_speeds needs the rear or the front axle speed")
        if not all(map(math.isfinite, residual)):
            raise OptionError("wheel speeds must be finite")
        return self._update("wheel_speeds", residual, np.array(rows), np.diag(variances))


def chi2_bounds(dimension: int, samples: int, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided bounds of the mean of ``samples`` independent chi-square(``dimension``) values.

    A consistent filter's average NEES (or NIS) over ``samples`` values lies
    inside with ``probability``: ``chi2.ppf((1 -+ p) / 2, n d) / n``.
    """
    if samples < 1 or dimension < 1:
        raise OptionError("chi2_bounds needs at least one sample of dimension >= 1")
    tail = (1.0 - probability) / 2.0
    dof = samples * dimension
    return float(chi2.ppf(tail, dof) / samples), float(chi2.ppf(1.0 - tail, dof) / samples)
