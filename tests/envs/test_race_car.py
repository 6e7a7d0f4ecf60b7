"""forceinv/RaceCar-v0: gymnasium API, LiDAR info and observation, walls, friction, bad actions."""

import math

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import forceinv.envs  # noqa: E402,F401  (registers the environments)
from forceinv.envs import RaceCarEnv  # noqa: E402
from forceinv.errors import CommandError, OptionError  # noqa: E402
from forceinv.plants.mujoco import Arena, RenderingUnavailable, TagBoard  # noqa: E402
from forceinv.plants.mujoco.apriltags import detector_available  # noqa: E402
from forceinv.plants.mujoco.camera import offscreen_gl  # noqa: E402

GL, GL_REASON = offscreen_gl()
needs_gl = pytest.mark.skipif(GL is None, reason=GL_REASON)
ZERO = np.zeros(4, np.float32)


def make(**options):
    return gymnasium.make("forceinv/RaceCar-v0", **options)


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = make(preset="f1tenth", arena=("room", 8.0, 6.0))
    check_env(env.unwrapped, skip_render_check=GL is None)


def test_lidar_info_and_observation_in_iso_angles():
    env = make(arena=("room", 8.0, 6.0))
    obs, info = env.reset(seed=0, options={"pose": (0.0, 1.0, 0.0), "speed": 0.0})
    scan = info["lidar"]
    assert set(scan) == {"time", "angles", "ranges", "origin"}
    angles, ranges = scan["angles"], scan["ranges"]
    assert angles.shape == ranges.shape == (360,)
    assert np.all(np.diff(angles) > 0) and -math.pi <= angles[0] and angles[-1] < math.pi
    assert scan["origin"][:2] == pytest.approx(info["pose_true"][:2], abs=1e-6)

    def beam(angle):
        return ranges[np.argmin(np.abs(angles - angle))]

    # walls' inner faces at x = +-4, y = +-3; the car at y = 1 looks along +x
    assert beam(0.0) == pytest.approx(4.0, abs=0.01)
    assert beam(math.pi / 2) == pytest.approx(2.0, abs=0.01)  # counter-clockwise = left
    assert beam(-math.pi / 2) == pytest.approx(4.0, abs=0.01)
    np.testing.assert_allclose(obs["lidar"], np.where(np.isfinite(ranges), ranges, 8.0),
                               rtol=1e-6)
    np.testing.assert_array_equal(obs["lidar_valid"], np.isfinite(ranges))


def test_no_return_is_nan_in_info_and_range_max_in_the_observation():
    env = make(arena=("room", 20.0, 4.0))
    obs, info = env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0), "speed": 0.0})
    ranges = info["lidar"]["ranges"]
    missing = ~np.isfinite(ranges)
    assert missing.any() and np.isfinite(ranges).any()
    assert np.all(obs["lidar"][missing] == np.float32(8.0))
    assert np.all(obs["lidar_valid"][missing] == 0)


def test_reset_places_the_car_and_info_has_the_truth():
    env = make()
    obs, info = env.reset(seed=0, options={"pose": (1.0, -0.5, 0.7), "speed": 1.2})
    assert info["pose_true"] == pytest.approx((1.0, -0.5, 0.7), abs=1e-6)
    assert obs["body"][0] == pytest.approx(1.2, abs=1e-3)
    for key in ("time", "progress", "cross_track_error", "speed", "wheel_friction",
                "boundary_contact", "reward_terms"):
        assert key in info
    obs, _, _, _, info = env.step(np.array([0.0, 0.2, 0.0, 0.0], np.float32))
    assert info["time"] == pytest.approx(0.004)
    assert obs["imu_front"][2] == pytest.approx(9.81, abs=0.5)  # gravity on z


def test_terminates_on_a_wall():
    env = make(arena=("room", 4.0, 3.0), max_cross_track=50.0)
    env.reset(seed=0, options={"pose": (0.0, 0.0, 0.0), "speed": 2.0})
    steps, terminated = 0, False
    while not terminated and steps < 400:
        _, _, terminated, truncated, info = env.step(np.array([0.0, 0.3, 0, 0], np.float32))
        steps += 1
    assert terminated and not truncated and steps < 300
    assert info["stop_reason"] == "boundary_contact" and info["boundary_contact"]
    assert info["pose_true"][0] > 1.0  # at the wall ahead (inner face at x = 2)


def test_terminates_off_the_path():
    env = make(arena=("room", 10.0, 10.0))  # default path: an ellipse of 3.75 x 3.75 m
    env.reset(seed=0, options={"pose": (1.9, 0.0, math.pi), "speed": 2.0})
    for _ in range(300):
        _, _, terminated, _, info = env.step(ZERO)
        if terminated:
            break
    assert terminated and info["stop_reason"] == "cross_track_error"


def test_nan_action_never_reaches_mujoco():
    env = make()
    env.reset(seed=0)
    plant = env.unwrapped.plant
    qpos, time = plant.data.qpos.copy(), plant.data.time
    for action, channel in (((math.nan, 0, 0, 0), "steer"), ((0, 0, 2.0, 0), "brake"),
                            ((0, -0.5, 0, 0), "throttle"), ((0, 0, 0, math.nan), "handbrake")):
        with pytest.raises(CommandError, match=channel):
            env.step(np.array(action))
    assert plant.data.time == time
    np.testing.assert_array_equal(plant.data.qpos, qpos)


def test_same_seed_same_noisy_readings():
    def readings(seed):
        env = make()
        obs, _ = env.reset(seed=seed)
        rows = []
        for _ in range(30):
            obs, *_ = env.step(np.array([0.2, 0.3, 0.0, 0.0], np.float32))
            rows.append(np.concatenate((obs["imu_front"], obs["imu_rear"])))
        return np.array(rows)

    first, again, other = readings(3), readings(3), readings(4)
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other)  # the IMU noise follows the seed


def test_friction_under_each_wheel():
    env = make(patches=[("ice", 3.0, 0.0, 1.5, 1.5, 0.2)])
    _, info = env.reset(seed=0)  # the default start (3, 0) is on the patch
    np.testing.assert_allclose(info["wheel_friction"], 0.2)
    _, info = env.reset(seed=0, options={"pose": (-3.0, 0.0, math.pi / 2), "speed": 1.0})
    np.testing.assert_allclose(info["wheel_friction"], 1.0)


def test_polygon_arena_without_a_path():
    square = [(-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)]
    env = make(arena=[square])
    assert "frenet" not in env.observation_space.spaces
    obs, info = env.reset(seed=0, options={"speed": 1.0})
    assert "frenet" not in obs
    _, reward, _, _, info = env.step(ZERO)
    assert reward > 0 and info["progress"] > 0


def test_options_are_checked():
    with pytest.raises(OptionError, match="valid: .*arena"):
        make(arenna=("room", 4, 3))
    with pytest.raises(OptionError, match="lidar.beems"):
        make(sensors={"lidar": {"beems": 10}})
    with pytest.raises(OptionError, match="room"):
        make(arena=("hall", 4, 3))


@needs_gl
def test_rgb_array_frames():
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (360, 480, 3) and frame.dtype == np.uint8 and frame.std() > 0


@pytest.mark.skipif(GL is not None, reason="offscreen OpenGL is available here")
def test_rgb_array_without_gl_is_a_clear_error():
    with pytest.raises(RenderingUnavailable):
        RaceCarEnv(render_mode="rgb_array")


@needs_gl
@pytest.mark.skipif(not detector_available()[0], reason="pupil-apriltags is not installed")
def test_apriltag_detections_and_pose_in_info():
    arena = Arena.room(8.0, 6.0, tags=[TagBoard(3, 3.9, 0.4, math.pi),
                                       TagBoard(5, 3.9, -0.4, math.pi)])
    env = make(arena=arena, sensors={"camera": {"width": 320, "height": 240}})
    _, info = env.reset(seed=0, options={"pose": (2.0, 0.1, 0.05), "speed": 0.0})
    assert sorted(d["id"] for d in info["apriltags"]) == [3, 5]
    assert info["tag_pose"] == pytest.approx((2.0, 0.1, 0.05), abs=0.05)  # two centres
