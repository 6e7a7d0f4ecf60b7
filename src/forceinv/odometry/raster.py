"""Scans as images, and Shi-Tomasi corner features on them (thesis A.4, A.5.1).

:func:`rasterize` draws the points of a scan into a fixed-resolution grid whose
intensity is the normalised depth (near returns bright), as the thesis' range
image; a small Gaussian blur joins the beams of one wall into a line so that
its gradients are those of the structure, not of single pixels.
:func:`shi_tomasi_features` runs OpenCV's ``goodFeaturesToTrack`` (the
min-eigenvalue criterion of eqs. (98)-(99)) on that image and returns the
corners in the scan's metric frame.  Needs ``opencv-python-headless``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError

__all__ = ["Raster", "rasterize", "shi_tomasi_features"]


@dataclass(frozen=True, eq=False)
class Raster:
    """An image of a scan: ``image[row, col]`` covers x = x0 + (col + 0.5) res, y likewise."""

    image: np.ndarray
    x0: float
    y0: float
    resolution: float

    def to_metric(self, pixels) -> np.ndarray:
        """(n, 2) metric (x, y) of (n, 2) pixel coordinates (col, row)."""
        pixels = np.asarray(pixels, float).reshape(-1, 2)
        return np.column_stack((self.x0 + (pixels[:, 0] + 0.5) * self.resolution,
                                self.y0 + (pixels[:, 1] + 0.5) * self.resolution))

    def to_pixels(self, points) -> np.ndarray:
        """(n, 2) float pixel coordinates (col, row) of (n, 2) metric points."""
        points = np.asarray(points, float).reshape(-1, 2)
        return np.column_stack(((points[:, 0] - self.x0) / self.resolution - 0.5,
                                (points[:, 1] - self.y0) / self.resolution - 0.5))


def _cv2():
    try:
        import cv2
    except ImportError:
        raise OptionError("Shi-Tomasi features need OpenCV: pip install "
                          "'forceinv[odometry]' (opencv-python-headless)") from None
    return cv2


def rasterize(points, resolution: float = 0.05, extent: float | None = None,
              blur: float = 1.0) -> Raster:
    """The normalised-depth image of (n, 2) sensor-frame points.

    Parameters
    ----------
    points : array_like
        (n, 2) points [m] in the sensor frame.
    resolution : float, default 0.05
        [m] Pixel size.
    extent : float or None, default None
        [m] Half-width of the square image around the sensor; None: the
        bounding box of the points plus two pixels.
    blur : float, default 1.0
        [px] Standard deviation of the Gaussian blur (0: none).

    Returns
    -------
    Raster
        The 8-bit image and its placement.

    Raises
    ------
    OptionError
        For a resolution or extent that is not > 0, or a negative blur.
    """
    if not resolution > 0:
        raise OptionError(f"invalid raster resolution={resolution!r}: must be > 0 m")
    if blur < 0:
        raise OptionError(f"invalid raster blur={blur!r}: must be >= 0 px")
    points = np.asarray(points, float).reshape(-1, 2)
    if extent is not None:
        if not extent > 0:
            raise OptionError(f"invalid raster extent={extent!r}: must be > 0 m")
        lo, hi = np.array([-extent, -extent]), np.array([extent, extent])
    elif len(points):
        lo, hi = points.min(axis=0) - 2 * resolution, points.max(axis=0) + 2 * resolution
    else:
        lo, hi = np.zeros(2), np.full(2, resolution)
    size = np.maximum(np.ceil((hi - lo) / resolution).astype(int), 1)
    image = np.zeros((size[1], size[0]), np.float32)
    if len(points):
        cols = np.floor((points[:, 0] - lo[0]) / resolution).astype(int)
        rows = np.floor((points[:, 1] - lo[1]) / resolution).astype(int)
        keep = (cols >= 0) & (cols < size[0]) & (rows >= 0) & (rows < size[1])
        depth = np.hypot(points[:, 0], points[:, 1])
        scale = max(float(depth.max()), 1e-9)
        value = 1.0 - 0.75 * depth / scale  # near returns bright, far ones still visible
        np.maximum.at(image, (rows[keep], cols[keep]), value[keep])
    if blur > 0:
        cv2 = _cv2()
        image = cv2.GaussianBlur(image, (0, 0), blur)
    peak = float(image.max())
    if peak > 0:
        image = image * (255.0 / peak)
    return Raster(image.astype(np.uint8), float(lo[0]), float(lo[1]), float(resolution))


def shi_tomasi_features(points, *, resolution: float = 0.05, max_corners: int = 48,
                        quality: float = 0.05, min_distance: float = 0.25,
                        block_size: int = 5) -> np.ndarray:
    """Shi-Tomasi corners (eq. (98): ``min(lambda_1, lambda_2)`` above a threshold) of a scan.

    Parameters
    ----------
    points : array_like
        (n, 2) scan points [m] in the sensor frame.
    resolution : float, default 0.05
        [m] Pixel size of the raster.
    max_corners : int, default 48
        Most corners returned (strongest first).
    quality : float, default 0.05
        Threshold as a fraction of the strongest corner's score.
    min_distance : float, default 0.25
        [m] Smallest distance between two returned corners.
    block_size : int, default 5
        [px] Window of the second-moment matrix (eq. (99)).

    Returns
    -------
    ndarray
        (m, 2) corner positions [m] in the sensor frame (m may be 0).

    Raises
    ------
    OptionError
        For a non-positive count, quality outside (0, 1], or OpenCV missing.
    """
    if int(max_corners) < 1:
        raise OptionError(f"invalid max_corners={max_corners!r}: must be >= 1")
    if not 0 < quality <= 1:
        raise OptionError(f"invalid quality={quality!r}: must be in (0, 1]")
    points = np.asarray(points, float).reshape(-1, 2)
    if len(points) < 3:
        return np.zeros((0, 2))
    cv2 = _cv2()
    raster = rasterize(points, resolution)
    corners = cv2.goodFeaturesToTrack(raster.image, int(max_corners), float(quality),
                                      max(float(min_distance) / resolution, 1.0),
                                      blockSize=int(block_size))
    if corners is None:
        return np.zeros((0, 2))
    return raster.to_metric(corners.reshape(-1, 2))
