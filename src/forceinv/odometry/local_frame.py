"""The PCA local frame of a 2-D point cluster, with the thesis' sign fix (App. C.2.2).

``_pca_local_frame(P)`` of the thesis returns a rotation, the centroid and the
cluster's coordinates in the frame of its principal axes.  The eigenvectors
of a covariance matrix are defined only up to sign, so two scans of the same
wall may get opposite axes; the thesis forces the first principal axis into
the +x half-plane of the parent frame, which keeps the frame (and the
polynomial fitted in it) from flipping between frames.  Here the major axis
``e1`` has ``e1[0] > 0`` (``e1[1] > 0`` for an axis along y) and the
minor axis is ``e1`` turned by +90 degrees, so the rotation is proper
(determinant +1).  Nothing depends on the order of the points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError

__all__ = ["LocalFrame", "pca_local_frame"]

_AXIS_TIE = 1e-12
"""An axis whose x component is within this of zero lies along y: the +y half-plane decides."""


@dataclass(frozen=True, eq=False)
class LocalFrame:
    """A cluster's principal-axes frame.

    Attributes
    ----------
    rotation : ndarray
        (2, 2) proper rotation whose columns are the major and minor axes in the parent frame.
    centroid : ndarray
        (2,) mean of the points [m].
    variances : ndarray
        (2,) variances along the major and minor axes [m^2] (major first).
    local : ndarray
        (n, 2) the points in the local frame: ``local = (points - centroid) @ rotation``.
    """

    rotation: np.ndarray
    centroid: np.ndarray
    variances: np.ndarray
    local: np.ndarray

    @property
    def angle(self) -> float:
        """[rad] Direction of the major axis in the parent frame, in (-pi/2, pi/2]."""
        return float(np.arctan2(self.rotation[1, 0], self.rotation[0, 0]))

    def to_local(self, points) -> np.ndarray:
        """(n, 2) parent-frame points in this frame."""
        return (np.asarray(points, float) - self.centroid) @ self.rotation

    def to_parent(self, local) -> np.ndarray:
        """(n, 2) points of this frame in the parent frame."""
        return np.asarray(local, float) @ self.rotation.T + self.centroid


def pca_local_frame(points) -> LocalFrame:
    """The principal-axes frame of a point cluster, sign-fixed (thesis App. C.2.2).

    Parameters
    ----------
    points : array_like
        (n, 2) points [m], n >= 2, finite.

    Returns
    -------
    LocalFrame
        Rotation (major axis in the +x half-plane), centroid, variances and local coordinates.

    Raises
    ------
    OptionError
        For a malformed or non-finite array, or fewer than two points.
    """
    points = np.asarray(points, float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise OptionError(f"a cluster is an (n, 2) array of points, got shape {points.shape}")
    if len(points) < 2:
        raise OptionError(f"a PCA frame needs at least 2 points, got {len(points)}")
    if not np.all(np.isfinite(points)):
        raise OptionError("a cluster's points must be finite")
    centroid = points.mean(axis=0)
    centred = points - centroid
    covariance = centred.T @ centred / len(points)
    variances, vectors = np.linalg.eigh(covariance)  # ascending
    major = vectors[:, 1]
    if major[0] < -_AXIS_TIE or (abs(major[0]) <= _AXIS_TIE and major[1] < 0.0):
        major = -major
    rotation = np.array([[major[0], -major[1]], [major[1], major[0]]])
    return LocalFrame(rotation=rotation, centroid=centroid,
                      variances=np.array([variances[1], variances[0]]),
                      local=centred @ rotation)
