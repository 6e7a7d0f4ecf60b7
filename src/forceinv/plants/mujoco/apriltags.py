"""AprilTags of the tag36h11 family: tag images, detection and the car pose they give.

Tag images.  ``tag_image(tag_id)`` draws a tag from the family's published
code words (``data/tag36h11.txt``, from the AprilTag 3 library, BSD-2-Clause):
a ``total_width`` x ``total_width`` (10 x 10) cell grid with a white outer
ring, a black ring inside it and the 36 data bits at the family's
``bit_x, bit_y`` cells, most significant bit first (white = 1).  The tag
``size`` used everywhere is the AprilTag convention: the side of the black
square (``width_at_border`` = 8 cells), so a board is ``size * 10 / 8`` wide.

Frames.  A board's pose is (x, y, z) of the tag centre and ``yaw``, the
direction its printed face looks at (the face normal, counter-clockwise from
world x).  The tag frame is the AprilTag one: x to the viewer's right, y down,
z into the tag (along minus the normal).  The camera frame of the detector is
OpenCV's: x right, y down, z along the optical axis.

Detection uses the optional ``pupil-apriltags`` package
(``pip install forceinv[vision]``); its pose solver gives the camera->tag
transform (``R``, ``t``).  With the board's known world pose this gives the
camera's and so the car's world pose (:func:`car_pose_from_tag`); two or more
tags are fused by a least-squares fit of their centres (:func:`triangulate`).
"""

from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass
from importlib import resources

import numpy as np

from forceinv.errors import OptionError


@dataclass(frozen=True)
class TagFamily:
    """A tag family's code words and bit layout."""

    name: str
    codes: tuple
    bit_x: tuple
    bit_y: tuple
    width_at_border: int
    total_width: int
    min_hamming: int


@functools.cache
def tag36h11() -> TagFamily:
    """The tag36h11 family, read from the packaged data file."""
    text = resources.files("forceinv.plants.mujoco").joinpath("data/tag36h11.txt").read_text()
    header, codes = {}, []
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith("0x"):
            codes.append(int(line, 16))
        else:
            key, *values = line.split()
            header[key] = [int(v) for v in values]
    return TagFamily("tag36h11", tuple(codes), tuple(header["bit_x"]), tuple(header["bit_y"]),
                     header["width_at_border"][0], header["total_width"][0],
                     header["min_hamming"][0])


def tag_image(tag_id: int, family: TagFamily | None = None) -> np.ndarray:
    """The tag as a (total_width, total_width) uint8 image (255 white, 0 black), row 0 on top.

    Raises
    ------
    OptionError
        When ``tag_id`` is not a code of the family.
    """
    family = family or tag36h11()
    if isinstance(tag_id, bool) or not isinstance(tag_id, int | np.integer) or not (
            0 <= tag_id < len(family.codes)):
        raise OptionError(f"invalid tag id {tag_id!r}: {family.name} has ids "
                          f"0..{len(family.codes) - 1}")
    n, inner = family.total_width, family.width_at_border
    image = np.zeros((n, n), np.uint8)
    white = (n - inner - 2) // 2  # the white ring just outside the black border
    image[white, white:n - white] = image[n - 1 - white, white:n - white] = 255
    image[white:n - white, white] = image[white:n - white, n - 1 - white] = 255
    start = (n - inner) // 2
    code, bits = family.codes[tag_id], len(family.bit_x)
    for i, (bx, by) in enumerate(zip(family.bit_x, family.bit_y, strict=True)):
        if code >> (bits - 1 - i) & 1:
            image[start + by, start + bx] = 255
    return image


@dataclass(frozen=True)
class TagBoard:
    """A flat board carrying one tag at a known world pose (module docstring: frames).

    Parameters
    ----------
    tag_id : int
        The tag36h11 id printed on it.
    x, y : float
        [m] World position of the tag centre.
    yaw : float
        [rad] Direction the printed face looks at.
    size : float, default 0.16
        [m] Side of the tag's black square.
    z : float or None, default None
        [m] Height of the tag centre; None: the camera's height.
    """

    tag_id: int
    x: float
    y: float
    yaw: float
    size: float = 0.16
    z: float | None = None

    def __post_init__(self) -> None:
        tag_image(self.tag_id)  # validates the id
        for name in ("x", "y", "yaw", "size") + (("z",) if self.z is not None else ()):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise OptionError(f"invalid tag board {name}={value!r}: must be a number") from None
            if not math.isfinite(value):
                raise OptionError(f"invalid tag board {name}={value!r}: must be finite")
            object.__setattr__(self, name, value)
        if self.size <= 0:
            raise OptionError(f"invalid tag board size={self.size!r}: must be > 0 m")

    @classmethod
    def coerce(cls, value) -> TagBoard:
        """A TagBoard, or ``(tag_id, x, y, yaw[, size[, z]])``, or a mapping of its fields."""
        if isinstance(value, cls):
            return value
        if hasattr(value, "items"):
            return cls(**value)
        try:
            return cls(*value)
        except TypeError:
            raise OptionError(f"invalid tag board {value!r}: expected (tag_id, x, y, yaw[, size"
                              "[, z]])") from None

    def rotation(self) -> np.ndarray:
        """World <- tag-frame rotation (columns: tag x right, y down, z into the tag)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[-s, 0.0, -c], [c, 0.0, -s], [0.0, -1.0, 0.0]])


def detector_available() -> tuple[bool, str]:
    """(True, "") when ``pupil_apriltags`` imports, else (False, why)."""
    try:
        import pupil_apriltags  # noqa: F401
    except ImportError as error:
        return False, (f"pupil-apriltags is not installed ({error}); "
                       "install it with: pip install 'forceinv[vision]'")
    return True, ""


@dataclass(frozen=True, eq=False)
class TagDetection:
    """One detected tag: ``R``, ``t`` map tag-frame points into the camera (OpenCV) frame."""

    tag_id: int
    corners: np.ndarray
    center: np.ndarray
    R: np.ndarray
    t: np.ndarray
    decision_margin: float
    pose_error: float
    hamming: int = 0

    @property
    def distance(self) -> float:
        return float(np.linalg.norm(self.t))


class TagDetector:
    """``pupil_apriltags`` for tag36h11 with a pinhole camera ``(fx, fy, cx, cy)`` [px]."""

    def __init__(self, intrinsics, tag_size: float | dict = 0.16, *, decimate: float = 1.0):
        ok, why = detector_available()
        if not ok:
            raise OptionError(why)
        import pupil_apriltags

        self.intrinsics = tuple(float(v) for v in intrinsics)
        self.tag_size = tag_size
        self._detector = pupil_apriltags.Detector(families="tag36h11", quad_decimate=decimate)
        weakref.finalize(self, _release, self._detector)

    def detect(self, image: np.ndarray) -> list[TagDetection]:
        """Detect tags in an RGB or grey uint8 image, with a pose for each tag of known size."""
        grey = image if image.ndim == 2 else (
            0.299 * image[..., 0] + 0.587 * image[..., 1] + 0.114 * image[..., 2])
        grey = np.ascontiguousarray(np.clip(grey, 0, 255).astype(np.uint8))
        if isinstance(self.tag_size, dict):
            found = self._detector.detect(grey)
            sizes = {self.tag_size[f.tag_id] for f in found if f.tag_id in self.tag_size}
        else:
            sizes = {float(self.tag_size)}
        detections = []
        for size in sizes:  # the detector's pose solver takes one tag size per call
            for f in self._detector.detect(grey, True, self.intrinsics, size):
                known = (self.tag_size.get(f.tag_id) if isinstance(self.tag_size, dict)
                         else size)
                if known != size:
                    continue
                detections.append(TagDetection(
                    int(f.tag_id), np.asarray(f.corners), np.asarray(f.center),
                    np.asarray(f.pose_R), np.asarray(f.pose_t).ravel(),
                    float(f.decision_margin), float(f.pose_err), int(f.hamming)))
        return detections


def _release(detector) -> None:
    """Free a ``pupil_apriltags.Detector``: the detector first, then its families.

    The package's own ``__del__`` frees the families first, after which the
    detector's destructor still reads them (a use-after-free that can crash
    the process); freeing in this order and clearing the pointer avoids it.
    """
    libc, pointer = detector.libc, detector.tag_detector_ptr
    if pointer is None:
        return
    detector.tag_detector_ptr = None  # the package's __del__ then does nothing
    libc.apriltag_detector_destroy.restype = None
    libc.apriltag_detector_destroy(pointer)
    for name, family in detector.tag_families.items():
        destroy = getattr(libc, f"{name}_destroy")
        destroy.restype = None
        destroy(family)


def camera_world_pose(detection: TagDetection, board: TagBoard):
    """(R_world_cam, p_world_cam) of the OpenCV camera frame from one detection of ``board``."""
    r_wt = board.rotation()
    z = board.z if board.z is not None else 0.0
    p_wt = np.array([board.x, board.y, z])
    r_ct, t_ct = detection.R, detection.t
    r_wc = r_wt @ r_ct.T
    return r_wc, p_wt - r_wc @ t_ct


def car_pose_from_tag(detection: TagDetection, board: TagBoard, r_car_cam: np.ndarray,
                      p_car_cam: np.ndarray) -> tuple[float, float, float]:
    """The car's CG pose (x, y, yaw) from one detection, given the camera's mount on the car.

    ``r_car_cam``, ``p_car_cam``: chassis <- OpenCV-camera rotation and the
    camera position in the chassis frame (from the CG).  The car is assumed
    level (roll and pitch are dropped from the result).
    """
    r_wc, p_wc = camera_world_pose(detection, board)
    r_wb = r_wc @ r_car_cam.T
    p_wb = p_wc - r_wb @ p_car_cam
    return float(p_wb[0]), float(p_wb[1]), math.atan2(r_wb[1, 0], r_wb[0, 0])


def triangulate(points_car, points_world) -> tuple[float, float, float]:
    """The planar car pose (x, y, yaw) that maps tag centres seen from the car onto the map.

    Least squares over the rigid 2-D transforms (Procrustes): ``points_car``
    are the tag centres in the chassis frame (from the camera's translation
    estimates, which are far more accurate than a small tag's orientation),
    ``points_world`` the boards' known centres; needs at least two tags.
    """
    a = np.asarray(points_car, float)[:, :2]
    b = np.asarray(points_world, float)[:, :2]
    if len(a) < 2:
        raise OptionError("triangulate needs at least two tags")
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, v = a - ca, b - cb
    yaw = math.atan2(np.sum(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]),
                     np.sum(u[:, 0] * v[:, 0] + u[:, 1] * v[:, 1]))
    c, s = math.cos(yaw), math.sin(yaw)
    x = cb[0] - (c * ca[0] - s * ca[1])
    y = cb[1] - (s * ca[0] + c * ca[1])
    return float(x), float(y), yaw


def car_pose(detections, boards, r_car_cam: np.ndarray, p_car_cam: np.ndarray):
    """The car pose from the detections of known ``boards`` (a dict id -> TagBoard), or None.

    Two or more tags: :func:`triangulate` on their centres; one tag: its full
    pose (:func:`car_pose_from_tag`).
    """
    found = [d for d in detections if d.tag_id in boards]
    if not found:
        return None
    if len(found) == 1:
        return car_pose_from_tag(found[0], boards[found[0].tag_id], r_car_cam, p_car_cam)
    seen = [r_car_cam @ d.t + p_car_cam for d in found]
    known = [(boards[d.tag_id].x, boards[d.tag_id].y) for d in found]
    return triangulate(seen, known)
