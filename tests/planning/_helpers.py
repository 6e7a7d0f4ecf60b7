"""Shared helpers for the planning tests."""

import math

import numpy as np

from forceinv.params import GRAVITY
from forceinv.paths import Path


def path_from_curvature(
    curvature, spacing=0.1, closed=False, v_ref=5.0, name="synthetic", length=None
):
    """A geometrically consistent path built by integrating ``curvature`` samples along s."""
    curvature = np.asarray(curvature, dtype=float)
    s = np.arange(curvature.size) * spacing
    heading = np.concatenate(([0.0], np.cumsum(0.5 * (curvature[1:] + curvature[:-1]) * spacing)))
    mid = 0.5 * (heading[1:] + heading[:-1])
    x = np.concatenate(([0.0], np.cumsum(spacing * np.cos(mid))))
    y = np.concatenate(([0.0], np.cumsum(spacing * np.sin(mid))))
    return Path.from_samples(
        s, x, y, heading, curvature, closed=closed, v_ref=v_ref, name=name, length=length
    )


def envelope_violation(path, speed, params, margin):
    """Largest discrete excess over the friction circle and the friction ellipse
    (<= 0 means inside).

    a_y = v^2 kappa at each sample, a_x = (v_{i+1}^2 - v_i^2) / (2 ds) on each
    segment, checked with the larger lateral demand of the segment's two ends.
    """
    v = np.asarray(speed, dtype=float)
    kappa = np.abs(path.curvature)
    ds = np.diff(path.s)
    if path.closed:
        ds = np.append(ds, path.length - path.s[-1])
        v_next, k_next = np.roll(v, -1), np.roll(kappa, -1)
        v_this, k_this = v, kappa
    else:
        v_next, k_next, v_this, k_this = v[1:], kappa[1:], v[:-1], kappa[:-1]
    a_x = (v_next**2 - v_this**2) / (2 * ds)
    a_y = np.maximum(v_this**2 * k_this, v_next**2 * k_next)
    grip = margin * params.mu * GRAVITY
    circle = np.hypot(a_x, a_y) / grip - 1.0
    a_x_max = np.where(a_x >= 0, min(params.accel_max, grip), min(-params.accel_min, grip))
    ellipse = (a_x / a_x_max) ** 2 + (a_y / grip) ** 2 - 1.0
    return float(max(circle.max(), ellipse.max()))


def circle_speed_limit(params, margin, radius):
    return math.sqrt(margin * params.mu * GRAVITY * radius)
