"""AprilTags: the tag36h11 images, the camera on the MuJoCo car, detection and the pose.

The rendering tests need offscreen OpenGL (EGL or OSMesa) and the detection
tests ``pupil-apriltags``; each skips with the reason where it is missing.
"""

import math

import numpy as np
import pytest

from forceinv import params
from forceinv.control.base import Command, Observation
from forceinv.errors import OptionError
from forceinv.plants.mujoco import (
    Arena,
    CameraConfig,
    MujocoPlant,
    RenderingUnavailable,
    SensorConfig,
    TagBoard,
)
from forceinv.plants.mujoco.apriltags import (
    TagDetection,
    TagDetector,
    car_pose_from_tag,
    detector_available,
    tag36h11,
    tag_image,
    triangulate,
)
from forceinv.plants.mujoco.camera import offscreen_gl

F1TENTH = params.load_preset("f1tenth")
HAVE_DETECTOR, NO_DETECTOR = detector_available()
GL, GL_REASON = offscreen_gl()
needs_detector = pytest.mark.skipif(not HAVE_DETECTOR, reason=NO_DETECTOR)
needs_gl = pytest.mark.skipif(GL is None, reason=GL_REASON)


def test_tag36h11_family_data():
    family = tag36h11()
    assert len(family.codes) == 587 and family.min_hamming == 11
    assert family.total_width == 10 and family.width_at_border == 8
    assert sorted(zip(family.bit_x, family.bit_y, strict=True)) == [
        (x, y) for x in range(1, 7) for y in range(1, 7)]  # every data cell once
    codes = np.array(family.codes[:60], dtype=np.uint64)
    distances = [bin(int(a) ^ int(b)).count("1") for i, a in enumerate(codes)
                 for b in codes[i + 1:]]
    assert min(distances) >= 11


def test_tag_image_layout():
    image = tag_image(0)
    assert image.shape == (10, 10) and image.dtype == np.uint8
    ring = np.concatenate((image[0], image[-1], image[:, 0], image[:, -1]))
    assert np.all(ring == 255)  # white outer ring
    black = np.concatenate((image[1, 1:9], image[8, 1:9], image[1:9, 1], image[1:9, 8]))
    assert np.all(black == 0)  # black border
    assert not np.array_equal(tag_image(1), image)
    with pytest.raises(OptionError, match="tag id"):
        tag_image(587)


@needs_detector
@pytest.mark.parametrize("tag_id", [0, 1, 42, 586])
def test_the_detector_reads_our_tag_images(tag_id):
    big = np.kron(tag_image(tag_id), np.ones((12, 12), np.uint8))
    big = np.pad(big, 40, constant_values=255)
    found = TagDetector((500.0, 500.0, 100.0, 100.0), 0.1).detect(big)
    assert [f.tag_id for f in found] == [tag_id]
    assert found[0].hamming == 0


@needs_detector
def test_detectors_are_freed_safely():
    import gc

    for _ in range(20):  # the package's own destructor order could crash the process
        detector = TagDetector((500.0, 500.0, 100.0, 100.0), 0.1)
        detector.detect(np.full((64, 64), 255, np.uint8))
        del detector
        gc.collect()


def test_pose_algebra_recovers_a_known_car_pose():
    # synthesise the detection a perfect camera makes, then invert it
    board = TagBoard(5, 3.0, 1.0, math.pi - 0.2, size=0.2, z=0.3)
    camera = CameraConfig(pitch=0.1)
    mount = np.array(camera.mount(F1TENTH), float)
    rotation = camera.mount_rotation()
    x, y, yaw, z_cg = 0.4, 0.7, 0.15, F1TENTH.cg_height
    c, s = math.cos(yaw), math.sin(yaw)
    r_wb = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    r_wc = r_wb @ rotation
    p_wc = np.array([x, y, z_cg]) + r_wb @ mount
    r_ct = r_wc.T @ board.rotation()
    t_ct = r_wc.T @ (np.array([board.x, board.y, board.z]) - p_wc)
    assert t_ct[2] > 0  # in front of the camera
    detection = TagDetection(5, np.zeros((4, 2)), np.zeros(2), r_ct, t_ct, 50.0, 0.0)
    assert car_pose_from_tag(detection, board, rotation, mount) == pytest.approx((x, y, yaw))
    assert np.linalg.det(board.rotation()) == pytest.approx(1.0)
    seen = [[1.0, 0.5], [2.0, -0.5], [1.5, 0.0]]
    world = [(x + c * a - s * b, y + s * a + c * b) for a, b in seen]
    assert triangulate(seen, world) == pytest.approx((x, y, yaw))


def _tag_scene(camera=None):
    tags = [TagBoard(3, 2.0, 0.25, math.pi, size=0.16), TagBoard(11, 2.0, -0.35, math.pi,
                                                                 size=0.16)]
    camera = camera or CameraConfig(rate=10.0)
    config = SensorConfig(imu=None, wheel_speeds=None, lidar=None, camera=camera, seed=0)
    return MujocoPlant(F1TENTH, sensors=config, arena=Arena.room(6.0, 4.0, tags=tags))


@needs_gl
def test_the_camera_renders_the_scene():
    plant = _tag_scene()
    plant.reset(Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=0.0))
    image = plant.sensors.camera.render()
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    assert image.std() > 10  # not a blank frame: walls, floor and tags
    for _ in range(30):
        plant.step(Command(0.0, 0.0))
    frames = plant.sensors.pop().camera
    assert [f.time for f in frames] == pytest.approx([0.0, 0.1])


@needs_gl
@needs_detector
def test_apriltag_detection_recovers_tag_and_car_pose():
    plant = _tag_scene()
    x, y, yaw = 0.3, 0.1, 0.1
    plant.reset(Observation(time=0.0, x=x, y=y, yaw=yaw, v_x=0.0))
    for _ in range(30):
        plant.step(Command(0.0, 0.0))
    frame = plant.sensors.pop().camera[-1]
    assert sorted(d.tag_id for d in frame.detections) == [3, 11]
    truth = frame.truth
    camera = plant.sensors.camera.config
    mount = np.array(camera.mount(F1TENTH))
    c, s = math.cos(truth.yaw), math.sin(truth.yaw)
    for detection in frame.detections:
        board = plant.sensors.camera.boards[detection.tag_id]
        # the tag centre in the chassis frame: from the detector and from the known geometry
        seen = camera.mount_rotation() @ detection.t + mount
        dx, dy = board.x - truth.x, board.y - truth.y
        expected = (c * dx + s * dy, -s * dx + c * dy, board.z - F1TENTH.cg_height)
        np.testing.assert_allclose(seen, expected, atol=0.02)
        # its orientation: the tag faces the car (tag z points away from the camera)
        r_wc = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ camera.mount_rotation()
        relative = (r_wc @ detection.R).T @ board.rotation()
        angle = math.acos(min(1.0, (np.trace(relative) - 1) / 2))
        assert angle < 0.1
    px, py, pyaw = frame.pose
    assert math.hypot(px - truth.x, py - truth.y) < 0.05
    assert abs(pyaw - truth.yaw) < 0.03


def test_without_gl_the_camera_reports_once_and_skips(monkeypatch):
    from forceinv.plants.mujoco import camera as camera_module

    monkeypatch.setitem(camera_module._GL_STATE, "result", (None, "no offscreen OpenGL (test)"))
    monkeypatch.setattr(camera_module.Camera, "_warned", False)
    with pytest.warns(RuntimeWarning, match="camera disabled: no offscreen OpenGL"):
        plant = _tag_scene()
    assert not plant.sensors.camera.available
    plant.reset(Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=0.0))
    for _ in range(30):
        plant.step(Command(0.0, 0.0))
    assert plant.sensors.pop().camera == []
    with pytest.raises(RenderingUnavailable, match="no offscreen OpenGL"):
        plant.sensors.camera.render()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _tag_scene()  # said once per process: no second warning


@pytest.mark.parametrize("board, field", [
    ((600, 0.0, 0.0, 0.0), "tag id"),
    ((1, float("nan"), 0.0, 0.0), "x="),
    ((1, 0.0, 0.0, 0.0, -0.1), "size"),
])
def test_bad_tag_boards(board, field):
    with pytest.raises(OptionError, match=field):
        Arena.room(4.0, 4.0, tags=[board])
