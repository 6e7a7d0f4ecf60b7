"""Synthetic runs for the EKF tests: a truth from the filter's own motion model, with sensors
of known noise (so a consistent filter must pass the chi-square tests)."""

from __future__ import annotations

import math

import numpy as np

from forceinv.estimation import EkfSettings, PlanarEkf, PoseNoise, WheelSpeedNoise
from forceinv.estimation.fusion import wrap_angle


def settings(**overrides) -> EkfSettings:
    base = dict(accel_noise=0.1, gyro_noise=0.003, velocity_walk=0.05, bias_walk=1e-3,
                initial_std=(0.1, 0.1, 0.05, 0.2, 0.2, 0.02),
                mocap=PoseNoise(0.02, 0.01), wheels=WheelSpeedNoise(0.05, 0.0))
    base.update(overrides)
    return EkfSettings(**base)


def step_truth(s, accel, yaw_rate, dt):
    """The EKF's motion model (module docstring of forceinv.estimation.ekf), exactly."""
    x, y, psi, vx, vy, b = s
    c, sn = math.cos(psi), math.sin(psi)
    return np.array([x + (vx * c - vy * sn) * dt, y + (vx * sn + vy * c) * dt,
                     float(wrap_angle(psi + yaw_rate * dt)), vx + (accel[0] + yaw_rate * vy) * dt,
                     vy + (accel[1] - yaw_rate * vx) * dt, b])


def run(duration=120.0, dt=0.01, seed=0, truth_settings=None, filter_settings=None,
        gyro_bias=0.02, mocap_every: int | None = 10, wheel_every=2, odometry_every=None,
        outliers=(), nees_every=500, initial_yaw=3.0):
    """Drive a wavy path; returns (ekf, NEES samples, final true state).

    ``outliers``: mocap update indices whose pose is moved by 3 m (injected outliers).
    """
    rng = np.random.default_rng(seed)
    truth_cfg = truth_settings or settings()
    cfg = filter_settings or truth_cfg
    truth = np.array([0.0, 0.0, initial_yaw, 5.0, 0.0, gyro_bias])
    start = truth + rng.standard_normal(6) * np.array(cfg.initial_std)
    ekf = PlanarEkf(start, cfg)
    ekf.keep_nis = True
    nees, mocap_count, anchor = [], 0, None
    outliers = set(outliers)
    steps = int(round(duration / dt))
    for k in range(1, steps + 1):
        t = k * dt
        accel = np.array([0.5 * math.sin(0.3 * t), 2.0 * math.sin(0.7 * t)])
        yaw_rate = 0.4 * math.sin(0.5 * t) + 0.1
        truth = step_truth(truth, accel, yaw_rate, dt)
        truth[3:5] += truth_cfg.velocity_walk * math.sqrt(dt) * rng.standard_normal(2)
        truth[5] += truth_cfg.bias_walk * math.sqrt(dt) * rng.standard_normal()
        # the filter's inputs at the previous state: measured accel and gyro (with the bias)
        measured_accel = accel + truth_cfg.accel_noise * rng.standard_normal(2)
        measured_rate = (yaw_rate + truth[5] + truth_cfg.gyro_noise * rng.standard_normal())
        ekf.predict(measured_accel, measured_rate, dt)
        if k % wheel_every == 0:
            ekf.update_wheel_speeds(rear=truth[3] + truth_cfg.wheels.noise
                                    * rng.standard_normal())
        if mocap_every and k % mocap_every == 0:
            noise = truth_cfg.mocap
            pose = truth[:3] + rng.standard_normal(3) * (noise.position, noise.position,
                                                         noise.yaw)
            if mocap_count in outliers:
                pose[:2] += 3.0
            pose[2] = float(wrap_angle(pose[2]))
            ekf.update_pose(pose)
            mocap_count += 1
        if odometry_every and k % odometry_every == 0:
            if anchor is not None:
                c, sn = math.cos(anchor[2]), math.sin(anchor[2])
                dx, dy = truth[0] - anchor[0], truth[1] - anchor[1]
                increment = np.array([c * dx + sn * dy, -sn * dx + c * dy,
                                      float(wrap_angle(truth[2] - anchor[2]))])
                increment += rng.multivariate_normal(np.zeros(3),
                                                     truth_cfg.odometry.covariance(increment))
                ekf.update_odometry(increment)
            else:
                ekf.clone_pose()
            anchor = truth[:3].copy()
        if k % nees_every == 0:
            nees.append(ekf.nees(truth))
    return ekf, np.array(nees), truth
