"""The odometry registry: algorithms by name, imported lazily, and ``estimate``.

An algorithm is a class with a frozen ``Settings`` dataclass (validated in its
``__post_init__``), built as ``Cls(**settings)`` (an unknown setting raises
:class:`~forceinv.errors.OptionError` naming it), with ``reset()`` and
``update(scan) -> ndarray (3,)``: the sensor's motion from the previous scan
to this one, expressed in the previous sensor frame (zeros for the first
scan), and a class attribute ``deskews`` (True when it corrects the motion
during a revolution, see :class:`~forceinv.odometry.Scan`).

:func:`estimate` feeds the scans one by one and composes the increments from
the identity, so the trajectory is the sensor's pose in the frame of its
first scan, stamped with the scan times.
"""

from __future__ import annotations

import dataclasses
import importlib

import numpy as np

from forceinv.errors import OptionError
from forceinv.odometry import se2
from forceinv.odometry.scan import check_scans
from forceinv.odometry.trajectory import PoseTrajectory

__all__ = ["METHODS", "OdometryAlgorithm", "estimate", "make", "method_class", "settings_of"]

_REGISTRY = {
    "svd_icp": "forceinv.odometry.icp:SvdIcp",
    "shi_tomasi_icp": "forceinv.odometry.icp:ShiTomasiIcp",
    "poly_ransac": "forceinv.odometry.polynomial:PolyRansac",
    "polyfit_shi": "forceinv.odometry.polynomial:PolyFitShi",
    "fused": "forceinv.odometry.fused:Fused",
    "temporal_cluster": "forceinv.odometry.temporal_cluster:TemporalCluster",
    "circulation_flux": "forceinv.odometry.circulation:CirculationFlux",
    "curvature_icp": "forceinv.odometry.icp:CurvatureIcp",
    "kiss_icp": "forceinv.odometry.anchors:KissIcp",
    "small_gicp": "forceinv.odometry.anchors:SmallGicp",
}
METHODS = tuple(_REGISTRY)
"""The algorithm names: the thesis' eight (App. C.2.4 order), then the two anchors."""


def method_class(name: str) -> type:
    """The class registered as ``name`` (its module is imported now).

    Parameters
    ----------
    name : str
        One of :data:`METHODS`.

    Returns
    -------
    type
        The algorithm class.

    Raises
    ------
    OptionError
        For an unknown name, or when the algorithm's module or its
        dependency is not installed (the message says which).
    """
    target = _REGISTRY.get(name)
    if target is None:
        raise OptionError(f"unknown odometry method {name!r}; choose one of {', '.join(METHODS)}")
    module_name, class_name = target.split(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise OptionError(f"odometry method {name!r} is not available: {error}") from None
    return getattr(module, class_name)


def make(name: str, **settings):
    """A fresh algorithm ``name`` with ``settings`` (see its ``Settings``).

    Parameters
    ----------
    name : str
        One of :data:`METHODS`.
    **settings
        Fields of the algorithm's ``Settings``.

    Returns
    -------
    object
        The algorithm, reset.

    Raises
    ------
    OptionError
        For an unknown name or setting, or an invalid value.
    """
    return method_class(name)(**settings)


def settings_of(cls, options: dict, label: str):
    """``cls.Settings(**options)``, an unknown key raising OptionError that names it."""
    known = {f.name for f in dataclasses.fields(cls.Settings)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise OptionError(f"unknown setting {unknown[0]!r} of odometry method {label!r}; "
                          f"known: {', '.join(sorted(known)) or 'none'}")
    return cls.Settings(**options)


class OdometryAlgorithm:
    """Base class of the registered algorithms: settings handling and the update contract.

    Subclasses define ``Settings`` (a frozen dataclass), ``name``, ``deskews``
    and ``_update(scan) -> (3,)``; ``reset()`` forgets the previous scans.  A
    ``deskew`` field of the settings sets ``deskews``.
    """

    Settings: type = None
    name: str = "odometry"
    deskews: bool = False

    def __init__(self, **settings):
        self.settings = settings_of(type(self), settings, self.name)
        # an algorithm with a ``deskew`` setting de-skews exactly when it is on
        self.deskews = bool(getattr(self.settings, "deskew", type(self).deskews))
        self.reset()

    def reset(self) -> None:
        """Forget every scan seen so far."""
        self._previous_time = None

    def update(self, scan) -> np.ndarray:
        """The motion (x, y, yaw) from the previous scan to ``scan``, in the previous frame.

        Parameters
        ----------
        scan : Scan
            The next revolution (its time later than the previous one's).

        Returns
        -------
        ndarray
            (3,) increment; zeros for the first scan after :meth:`reset`.
        """
        increment = np.asarray(self._update(scan), float)
        self._previous_time = scan.time
        return increment

    def _update(self, scan) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


def estimate(scans, method: str = "svd_icp", **settings) -> PoseTrajectory:
    """The sensor's trajectory from a sequence of scans by odometry ``method``.

    The first scan's pose is the identity; every later pose composes the
    algorithm's increments.  Scans without returns are handled by each
    algorithm as it documents (the ICP family keeps the constant-velocity
    prediction for them).

    Parameters
    ----------
    scans : iterable of Scan
        Revolutions with strictly increasing times.
    method : str, default "svd_icp"
        One of :data:`METHODS`.
    **settings
        Settings of the algorithm.

    Returns
    -------
    PoseTrajectory
        One pose per scan, at the scan times.

    Raises
    ------
    ScanError
        When there are no scans, an item is not a Scan, or the times do not increase.
    OptionError
        For an unknown method or setting.
    """
    scans = check_scans(scans)
    algorithm = make(method, **settings)
    poses = np.zeros((len(scans), 3))
    pose = np.zeros(3)
    for k, scan in enumerate(scans):
        increment = algorithm.update(scan)
        if k:
            pose = se2.compose(pose, increment)
        poses[k] = pose
    return PoseTrajectory.from_poses([s.time for s in scans], poses)
