"""Stand-ins for the odometry core modules (scan, se2, raster) written in parallel.

Used only when ``forceinv.odometry.scan`` cannot be imported (the odothesis branch
before the merge); the lead deletes this file when the core modules land.
"""

from __future__ import annotations

import importlib
import sys
import types
from dataclasses import dataclass

import numpy as np


def _make_scan_module() -> types.ModuleType:
    module = types.ModuleType("forceinv.odometry.scan")

    @dataclass(frozen=True, eq=False)
    class Scan:
        time: float
        angles: np.ndarray
        ranges: np.ndarray
        intensities: np.ndarray | None = None
        offsets: np.ndarray | None = None

        def __post_init__(self):
            ranges = np.array(self.ranges, float)
            ranges[np.isinf(ranges)] = np.nan
            object.__setattr__(self, "angles", np.asarray(self.angles, float))
            object.__setattr__(self, "ranges", ranges)

        def points(self):
            valid = np.isfinite(self.ranges)
            r, a = self.ranges[valid], self.angles[valid]
            return np.column_stack((r * np.cos(a), r * np.sin(a)))

    module.Scan = Scan
    return module


def _make_se2_module() -> types.ModuleType:
    module = types.ModuleType("forceinv.odometry.se2")

    def wrap_angle(angle):
        return (np.asarray(angle, float) + np.pi) % (2.0 * np.pi) - np.pi

    def compose(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
        return np.stack((a[..., 0] + c * b[..., 0] - s * b[..., 1],
                         a[..., 1] + s * b[..., 0] + c * b[..., 1],
                         wrap_angle(a[..., 2] + b[..., 2])), axis=-1)

    def inverse(a):
        a = np.asarray(a, float)
        c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
        return np.stack((-c * a[..., 0] - s * a[..., 1], s * a[..., 0] - c * a[..., 1],
                         wrap_angle(-a[..., 2])), axis=-1)

    def relative(a, b):
        return compose(inverse(a), b)

    def fit_rigid(src, dst, weights=None):
        src, dst = np.asarray(src, float), np.asarray(dst, float)
        w = np.ones(len(src)) if weights is None else np.asarray(weights, float)
        w = w / w.sum()
        mu_s, mu_d = w @ src, w @ dst
        a, b = src - mu_s, dst - mu_d
        h = (a * w[:, None]).T @ b
        yaw = np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array([mu_d[0] - (c * mu_s[0] - s * mu_s[1]),
                         mu_d[1] - (s * mu_s[0] + c * mu_s[1]), yaw])

    for function in (wrap_angle, compose, inverse, relative, fit_rigid):
        setattr(module, function.__name__, function)
    return module


def _make_raster_module() -> types.ModuleType:
    import cv2

    module = types.ModuleType("forceinv.odometry.raster")

    @dataclass(frozen=True, eq=False)
    class Raster:
        image: np.ndarray
        x0: float
        y0: float
        resolution: float

        def to_metric(self, pixels):
            pixels = np.asarray(pixels, float).reshape(-1, 2)
            return np.column_stack((self.x0 + (pixels[:, 0] + 0.5) * self.resolution,
                                    self.y0 + (pixels[:, 1] + 0.5) * self.resolution))

        def to_pixels(self, points):
            points = np.asarray(points, float).reshape(-1, 2)
            return np.column_stack(((points[:, 0] - self.x0) / self.resolution - 0.5,
                                    (points[:, 1] - self.y0) / self.resolution - 0.5))

    def rasterize(points, resolution=0.05, extent=None, blur=1.0):
        points = np.asarray(points, float).reshape(-1, 2)
        if extent is not None:
            lo, hi = np.array([-extent, -extent]), np.array([extent, extent])
        else:
            lo, hi = points.min(axis=0) - 2 * resolution, points.max(axis=0) + 2 * resolution
        size = np.maximum(np.ceil((hi - lo) / resolution).astype(int), 1)
        image = np.zeros((size[1], size[0]), np.float32)
        cols = np.floor((points[:, 0] - lo[0]) / resolution).astype(int)
        rows = np.floor((points[:, 1] - lo[1]) / resolution).astype(int)
        keep = (cols >= 0) & (cols < size[0]) & (rows >= 0) & (rows < size[1])
        depth = np.hypot(points[:, 0], points[:, 1])
        value = 1.0 - 0.75 * depth / max(float(depth.max()), 1e-9)
        np.maximum.at(image, (rows[keep], cols[keep]), value[keep])
        if blur > 0:
            image = cv2.GaussianBlur(image, (0, 0), blur)
        image = image * (255.0 / max(float(image.max()), 1e-9))
        return Raster(image.astype(np.uint8), float(lo[0]), float(lo[1]), float(resolution))

    def shi_tomasi_features(points, *, resolution=0.05, max_corners=48, quality=0.05,
                            min_distance=0.25, block_size=5):
        points = np.asarray(points, float).reshape(-1, 2)
        if len(points) < 3:
            return np.zeros((0, 2))
        raster = rasterize(points, resolution)
        corners = cv2.goodFeaturesToTrack(raster.image, int(max_corners), float(quality),
                                          max(min_distance / resolution, 1.0),
                                          blockSize=int(block_size))
        if corners is None:
            return np.zeros((0, 2))
        return raster.to_metric(corners.reshape(-1, 2))

    module.Raster, module.rasterize = Raster, rasterize
    module.shi_tomasi_features = shi_tomasi_features
    return module


def install() -> None:
    """Put the stand-ins into ``sys.modules`` for every core module that does not import."""
    for name, make in (("scan", _make_scan_module), ("se2", _make_se2_module),
                       ("raster", _make_raster_module)):
        full = f"forceinv.odometry.{name}"
        try:
            importlib.import_module(full)
        except ImportError:
            sys.modules[full] = make()


install()
