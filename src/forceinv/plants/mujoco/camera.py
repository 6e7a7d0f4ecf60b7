"""The forward camera, rendered offscreen by MuJoCo, and its AprilTag pipeline.

Offscreen OpenGL.  Rendering needs an EGL or OSMesa context (no display).
:func:`offscreen_gl` tries ``MUJOCO_GL`` if it names one of them, else EGL
and then OSMesa, once per process, and caches the answer; it creates the
context itself, so it works whatever backend ``mujoco`` picked at import.
Where neither works the camera says so once (a ``RuntimeWarning``) and stays
off: ``Camera.available`` is False and a scheduled capture is skipped, while
an explicit :meth:`Camera.render` raises :class:`RenderingUnavailable`.
On Debian, EGL needs ``libegl1`` and Mesa's ``libegl-mesa0`` and
``libgl1-mesa-dri`` (software rendering on a machine without a GPU);
OSMesa needs ``libosmesa6``.

Camera frame.  The MJCF camera ``front_camera`` sits on the chassis at
``CameraConfig.position`` looking along chassis +x (tilted down by
``pitch``).  Images are (height, width, 3) uint8, row 0 on top; the pinhole
intrinsics are ``fy = (height / 2) / tan(fovy / 2)``, ``fx = fy`` (square
pixels) and the principal point at the image centre.  Tag poses follow the
OpenCV camera frame (x right, y down, z forward; see :mod:`.apriltags`).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass

import numpy as np

from forceinv.errors import ForceinvError, OptionError
from forceinv.plants.mujoco.apriltags import (
    TagDetector,
    car_pose,
    detector_available,
)
from forceinv.plants.mujoco.options import check_options
from forceinv.plants.mujoco.options import finite_option as _finite
from forceinv.plants.mujoco.options import position_option as _position

MAX_WIDTH, MAX_HEIGHT = 1280, 720
"""The offscreen buffer of the generated MJCF (``<visual><global offwidth offheight>``)."""


class RenderingUnavailable(ForceinvError, RuntimeError):
    """Offscreen OpenGL (EGL or OSMesa) cannot be created in this process."""


_GL_STATE: dict = {}


def offscreen_gl() -> tuple[type | None, str]:
    """(GLContext class, backend name) of a working offscreen backend, or (None, why)."""
    if "result" in _GL_STATE:
        return _GL_STATE["result"]
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    candidates = [requested] if requested in ("egl", "osmesa") else ["egl", "osmesa"]
    reasons = []
    for name in candidates:
        try:
            if name == "egl":
                from mujoco.egl import GLContext
            else:
                from mujoco.osmesa import GLContext
            context = GLContext(16, 16)
            context.make_current()
            context.free()
        except Exception as error:  # any import or driver failure means "not here"
            reasons.append(f"{name}: {type(error).__name__}: {error}".strip())
            continue
        _GL_STATE["result"] = (GLContext, name)
        return _GL_STATE["result"]
    why = ("no offscreen OpenGL (" + "; ".join(reasons) + "); install libegl1 libegl-mesa0 "
           "libgl1-mesa-dri (EGL) or libosmesa6 (OSMesa, with MUJOCO_GL=osmesa)")
    _GL_STATE["result"] = (None, why)
    return _GL_STATE["result"]


@dataclass(frozen=True)
class CameraConfig:
    """The forward camera.

    Parameters
    ----------
    width, height : int, default 640, 480
        [px] Image size (at most 1280 x 720).
    fovy : float, default 60 degrees
        [rad] Vertical field of view.
    rate : float, default 10.0
        [Hz] Capture rate when the camera runs on the plant's schedule.
    position : (x, y, z) or None, default None
        [m] Mount in the chassis frame from the CG; None: at the front axle,
        half a CG height above the CG.
    pitch : float, default 0.0
        [rad] Downward tilt of the optical axis.
    detect_tags : bool, default True
        Run the AprilTag detector on every capture (needs ``pupil-apriltags``).
    """

    width: int = 640
    height: int = 480
    fovy: float = math.radians(60.0)
    rate: float = 10.0
    position: tuple | None = None
    pitch: float = 0.0
    detect_tags: bool = True

    def __post_init__(self) -> None:
        for name, limit in (("width", MAX_WIDTH), ("height", MAX_HEIGHT)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or not (
                    8 <= value <= limit):
                raise OptionError(f"invalid camera.{name}={value!r}: must be an integer in "
                                  f"8..{limit}")
        object.__setattr__(self, "fovy", _finite("camera", "fovy", self.fovy, 0.0, math.pi,
                                                 low_open=True))
        object.__setattr__(self, "rate", _finite("camera", "rate", self.rate, 0.0,
                                                 low_open=True))
        object.__setattr__(self, "position", _position("camera", "position", self.position))
        object.__setattr__(self, "pitch", _finite("camera", "pitch", self.pitch))

    @classmethod
    def from_options(cls, options) -> CameraConfig:
        return cls(**check_options(cls, options, "camera"))

    def mount(self, params) -> tuple[float, float, float]:
        return self.position or (params.cg_to_front, 0.0, 0.5 * params.cg_height)

    def intrinsics(self) -> tuple[float, float, float, float]:
        """(fx, fy, cx, cy) [px] of the pinhole model (module docstring)."""
        f = 0.5 * self.height / math.tan(0.5 * self.fovy)
        return f, f, 0.5 * self.width, 0.5 * self.height

    def mount_rotation(self) -> np.ndarray:
        """Chassis <- OpenCV-camera rotation (columns: image right, image down, optical axis)."""
        c, s = math.cos(self.pitch), math.sin(self.pitch)
        forward = np.array([c, 0.0, -s])
        down = np.array([-s, 0.0, -c])
        return np.column_stack((np.cross(down, forward), down, forward))

    def mjcf_xyaxes(self) -> tuple:
        """MuJoCo camera x (image right) and y (image up) axes in the chassis frame."""
        r = self.mount_rotation()
        return tuple(r[:, 0]) + tuple(-r[:, 1])


@dataclass(frozen=True, eq=False)
class CameraFrame:
    """One capture: the image, the detected tags and the car pose they triangulate."""

    time: float
    image: np.ndarray
    detections: tuple
    pose: tuple | None
    truth: object = None


class Camera:
    """Offscreen renderer of the plant's ``front_camera`` (module docstring)."""

    _warned = False

    def __init__(self, plant, config: CameraConfig):
        import mujoco

        self.config = config
        self.model, self.data = plant.model, plant.data
        self.params = plant.params
        arena = getattr(plant, "arena", None)
        self.boards = {} if arena is None else {
            t.tag_id: t for t in arena.resolved_tags(plant.tag_height)}
        self.camera_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "front_camera")
        self._context = None
        self._detector = None
        context_class, why = offscreen_gl()
        self.reason = "" if context_class is not None else why
        self._context_class = context_class
        if context_class is None and not Camera._warned:
            Camera._warned = True
            warnings.warn(f"forceinv camera disabled: {why}", RuntimeWarning, stacklevel=3)
        if config.detect_tags and self.boards:
            ok, why = detector_available()
            if ok:
                sizes = {i: b.size for i, b in self.boards.items()}
                self._detector = TagDetector(config.intrinsics(), sizes)
            else:
                self.detector_reason = why

    @property
    def available(self) -> bool:
        return self._context_class is not None

    def _setup(self) -> None:
        import mujoco

        c = self.config
        self._context = self._context_class(c.width, c.height)
        self._context.make_current()
        self._scene = mujoco.MjvScene(self.model, maxgeom=10000)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = self.camera_id
        self._mjr = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self._viewport = mujoco.MjrRect(0, 0, c.width, c.height)
        self._pixels = np.empty((c.height, c.width, 3), np.uint8)

    def render(self) -> np.ndarray:
        """The camera image of the current state, (height, width, 3) uint8, row 0 on top.

        Raises
        ------
        RenderingUnavailable
            When no offscreen OpenGL (EGL or OSMesa) can be created.
        """
        import mujoco

        if not self.available:
            raise RenderingUnavailable(self.reason)
        if self._context is None:
            self._setup()
        self._context.make_current()
        mujoco.mjv_updateScene(self.model, self.data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._viewport, self._scene, self._mjr)
        mujoco.mjr_readPixels(self._pixels, None, self._viewport, self._mjr)
        return np.flipud(self._pixels).copy()

    def detect(self, image: np.ndarray):
        """(detections of known boards, triangulated car pose or None) in ``image``."""
        if self._detector is None:
            return (), None
        found = [d for d in self._detector.detect(image) if d.tag_id in self.boards]
        mount = np.asarray(self.config.mount(self.params), float)
        return tuple(found), car_pose(found, self.boards, self.config.mount_rotation(), mount)

    def capture(self, time: float, truth=None) -> CameraFrame:
        """Render, detect and triangulate at ``time`` (the current state)."""
        image = self.render()
        detections, pose = self.detect(image)
        return CameraFrame(time, image, detections, pose, truth)

    def close(self) -> None:
        if self._context is not None:
            self._mjr.free()
            self._context.free()
            self._context = None
