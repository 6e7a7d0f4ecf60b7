"""SE(2) poses as (x, y, yaw) arrays: composition, inverse, exp/log and the rigid fit.

A pose ``a = (x, y, yaw)`` maps a point ``p`` of its own frame to the parent
frame as ``R(yaw) p + (x, y)``.  Every function takes a single pose of shape
(3,) or a stack of shape (n, 3) and broadcasts like numpy.  Angles are in
radians, counter-clockwise (ISO 8855).
"""

from __future__ import annotations

import numpy as np

from forceinv.errors import OptionError

__all__ = ["compose", "exp", "fit_rigid", "interpolate", "inverse", "log", "relative",
           "transform_points", "wrap_angle"]


def wrap_angle(angle):
    """The angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(angle, float) + np.pi) % (2.0 * np.pi) - np.pi


def _pose(a) -> np.ndarray:
    a = np.asarray(a, float)
    if a.shape[-1:] != (3,):
        raise OptionError(f"an SE(2) pose is (x, y, yaw), got shape {a.shape}")
    return a


def compose(a, b) -> np.ndarray:
    """``a * b``: the pose ``b`` (given in frame ``a``) expressed in ``a``'s parent frame."""
    a, b = _pose(a), _pose(b)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack((a[..., 0] + c * b[..., 0] - s * b[..., 1],
                     a[..., 1] + s * b[..., 0] + c * b[..., 1],
                     wrap_angle(a[..., 2] + b[..., 2])), axis=-1)


def inverse(a) -> np.ndarray:
    """``a^-1``, so that ``compose(a, inverse(a))`` is the identity."""
    a = _pose(a)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack((-c * a[..., 0] - s * a[..., 1], s * a[..., 0] - c * a[..., 1],
                     wrap_angle(-a[..., 2])), axis=-1)


def relative(a, b) -> np.ndarray:
    """``a^-1 * b``: pose ``b`` expressed in the frame of pose ``a``."""
    return compose(inverse(a), b)


def _v_factors(theta):
    """The coefficients (sin t / t, (1 - cos t) / t) of SE(2)'s left Jacobian V(t)."""
    theta = np.asarray(theta, float)
    small = np.abs(theta) < 1e-6
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 * theta - theta**3 / 24.0, (1.0 - np.cos(safe)) / safe)
    return a, b


def exp(twist) -> np.ndarray:
    """The pose reached by moving along the constant twist ``(u_x, u_y, theta)`` for unit time."""
    twist = _pose(twist)
    a, b = _v_factors(twist[..., 2])
    ux, uy = twist[..., 0], twist[..., 1]
    return np.stack((a * ux - b * uy, b * ux + a * uy, wrap_angle(twist[..., 2])), axis=-1)


def log(pose) -> np.ndarray:
    """The twist whose :func:`exp` is ``pose`` (yaw taken in [-pi, pi))."""
    pose = _pose(pose)
    theta = wrap_angle(pose[..., 2])
    a, b = _v_factors(theta)
    det = a * a + b * b
    x, y = pose[..., 0], pose[..., 1]
    return np.stack(((a * x + b * y) / det, (-b * x + a * y) / det, theta), axis=-1)


def interpolate(increment, fraction) -> np.ndarray:
    """The pose after ``fraction`` of a constant-velocity motion ``increment``.

    ``fraction`` may be an array (one pose per value): ``exp(fraction * log(increment))``.
    """
    twist = log(increment)
    fraction = np.asarray(fraction, float)[..., None]
    return exp(fraction * twist)


def transform_points(pose, points) -> np.ndarray:
    """(n, 2) points of frame ``pose`` expressed in its parent frame.

    ``pose`` is one pose (3,) or one per point (n, 3).
    """
    pose, points = _pose(pose), np.asarray(points, float)
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    x, y = points[..., 0], points[..., 1]
    return np.stack((pose[..., 0] + c * x - s * y, pose[..., 1] + s * x + c * y), axis=-1)


def fit_rigid(src, dst, weights=None) -> np.ndarray:
    """The pose ``T`` minimising ``sum w_i |T src_i - dst_i|^2`` (no scale).

    The SE(2) least squares of thesis App. C.2.2 (``ego_delta_from_reports``):
    2-D Kabsch/Umeyama on the weighted centroids and cross-covariance, with
    the rotation's determinant kept at +1 (no reflection).

    Parameters
    ----------
    src, dst : array_like
        (n, 2) matched points, ``dst_i`` the image of ``src_i``.
    weights : array_like or None, default None
        (n,) non-negative weights; None: all equal.

    Returns
    -------
    ndarray
        (3,) pose (x, y, yaw) with ``dst ~ R(yaw) src + (x, y)``.

    Raises
    ------
    OptionError
        For mismatched shapes, fewer than two points, negative weights or a
        zero total weight.
    """
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    if src.ndim != 2 or src.shape[1] != 2 or src.shape != dst.shape:
        raise OptionError(f"fit_rigid needs two (n, 2) arrays of the same shape, got "
                          f"{src.shape} and {dst.shape}")
    if len(src) < 2:
        raise OptionError(f"fit_rigid needs at least 2 point pairs, got {len(src)}")
    if weights is None:
        w = np.full(len(src), 1.0 / len(src))
    else:
        w = np.asarray(weights, float)
        if w.shape != (len(src),) or np.any(w < 0) or not np.all(np.isfinite(w)):
            raise OptionError("fit_rigid weights must be (n,) finite and >= 0")
        total = w.sum()
        if total <= 0:
            raise OptionError("fit_rigid weights sum to zero")
        w = w / total
    mu_s, mu_d = w @ src, w @ dst
    a, b = src - mu_s, dst - mu_d
    # H = sum w a b^T; the optimal angle maximises trace(R H): atan2(H01 - H10, H00 + H11)
    h00 = np.sum(w * a[:, 0] * b[:, 0])
    h01 = np.sum(w * a[:, 0] * b[:, 1])
    h10 = np.sum(w * a[:, 1] * b[:, 0])
    h11 = np.sum(w * a[:, 1] * b[:, 1])
    yaw = np.arctan2(h01 - h10, h00 + h11)
    c, s = np.cos(yaw), np.sin(yaw)
    tx = mu_d[0] - (c * mu_s[0] - s * mu_s[1])
    ty = mu_d[1] - (s * mu_s[0] + c * mu_s[1])
    return np.array([tx, ty, yaw])
