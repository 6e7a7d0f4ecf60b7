"""``render_mode="rgb_array"`` for the environments.

:class:`ChaseCamera` renders the MuJoCo scene offscreen (EGL or OSMesa, the
backend :func:`forceinv.plants.mujoco.camera.offscreen_gl` finds) from a
camera that follows the car; where no offscreen OpenGL exists it raises
:class:`~forceinv.plants.mujoco.RenderingUnavailable` with the reason, at
construction.  :class:`BirdsEye` draws the model plant's car over its path
with matplotlib (works everywhere).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["BirdsEye", "ChaseCamera"]


class ChaseCamera:
    """Offscreen MuJoCo frames of ``plant`` from a camera tracking the chassis.

    Parameters
    ----------
    plant : MujocoPlant
        The plant whose scene is drawn.
    width, height : int, default 480, 360
        [px] Frame size (at most the model's 1280 x 720 offscreen buffer).
    distance : float or None, default None
        [m] Camera distance from the car; None: eight wheelbases.

    Raises
    ------
    RenderingUnavailable
        When no offscreen OpenGL (EGL or OSMesa) can be created.
    """

    def __init__(self, plant, width: int = 480, height: int = 360,
                 distance: float | None = None):
        from forceinv.plants.mujoco.camera import RenderingUnavailable, offscreen_gl

        context_class, why = offscreen_gl()
        if context_class is None:
            raise RenderingUnavailable(why)
        self.plant = plant
        self.width, self.height = width, height
        self.distance = 8.0 * plant.params.wheelbase if distance is None else distance
        self._context_class = context_class
        self._context = None

    def _setup(self) -> None:
        import mujoco

        model = self.plant.model
        self._context = self._context_class(self.width, self.height)
        self._context.make_current()
        self._scene = mujoco.MjvScene(model, maxgeom=10000)
        self._option = mujoco.MjvOption()
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        camera.trackbodyid = self.plant.chassis_id
        camera.distance = self.distance
        camera.elevation = -35.0
        camera.azimuth = 180.0
        self._camera = camera
        self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self._viewport = mujoco.MjrRect(0, 0, self.width, self.height)
        self._pixels = np.empty((self.height, self.width, 3), np.uint8)

    def frame(self) -> np.ndarray:
        """The current scene, (height, width, 3) uint8, row 0 on top."""
        import mujoco

        if self._context is None:
            self._setup()
        self._context.make_current()
        plant = self.plant
        # behind the car: MuJoCo's azimuth is measured from +x, looking along it
        self._camera.azimuth = math.degrees(plant.observe().yaw)
        mujoco.mjv_updateScene(plant.model, plant.data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._viewport, self._scene, self._mjr)
        mujoco.mjr_readPixels(self._pixels, None, self._viewport, self._mjr)
        return np.flipud(self._pixels).copy()

    def close(self) -> None:
        if self._context is not None:
            self._mjr.free()
            self._context.free()
            self._context = None


class BirdsEye:
    """Bird's-eye frames of a car on ``path`` (matplotlib, Agg): path, trail and car outline.

    Parameters
    ----------
    path : Path
        The reference drawn.
    params : VehicleParams
        The car (its body length and width set the outline).
    size : int, default 400
        [px] Side of the square frame.
    """

    def __init__(self, path, params, size: int = 400):
        from matplotlib.figure import Figure

        self.params = params
        self.figure = Figure(figsize=(size / 100.0, size / 100.0), dpi=100)
        self.axes = self.figure.add_axes((0.0, 0.0, 1.0, 1.0))
        self.axes.plot(path.x, path.y, color="0.6", lw=1.0)
        margin = 0.1 * max(np.ptp(path.x), np.ptp(path.y), 1.0)
        self.axes.set_xlim(path.x.min() - margin, path.x.max() + margin)
        self.axes.set_ylim(path.y.min() - margin, path.y.max() + margin)
        self.axes.set_aspect("equal", adjustable="box")
        self.axes.set_axis_off()
        (self._trail,) = self.axes.plot([], [], color="tab:blue", lw=1.0)
        (self._car,) = self.axes.plot([], [], color="tab:red", lw=1.5)
        self._time = self.axes.text(0.02, 0.96, "", transform=self.axes.transAxes)

    def frame(self, trail, pose, time: float) -> np.ndarray:
        """The frame for ``trail`` [(x, y), ...], the car at ``pose`` (x, y, yaw), ``time`` [s]."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        if trail:
            xs, ys = zip(*trail, strict=True)
            self._trail.set_data(xs, ys)
        p = self.params
        length = p.body_length or 1.3 * p.wheelbase
        width = p.body_width or p.track_width
        corners = np.array([[0.5, 0.5], [0.5, -0.5], [-0.5, -0.5], [-0.5, 0.5], [0.5, 0.5]])
        corners *= (length, width)
        c, s = math.cos(pose[2]), math.sin(pose[2])
        self._car.set_data(pose[0] + c * corners[:, 0] - s * corners[:, 1],
                           pose[1] + s * corners[:, 0] + c * corners[:, 1])
        self._time.set_text(f"t = {time:.2f} s")
        canvas = FigureCanvasAgg(self.figure)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    def close(self) -> None:
        self.figure.clear()
