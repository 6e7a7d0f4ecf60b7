"""forceinv/PathTracking-v0: gymnasium API, determinism, starts, reward, termination, speed path."""

import math

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import forceinv.envs  # noqa: E402,F401  (registers the environments)
from forceinv.envs import ControllerPolicy, PathTrackingEnv  # noqa: E402
from forceinv.errors import CommandError, OptionError  # noqa: E402
from forceinv.interfaces import Command, Observation  # noqa: E402
from forceinv.paths import circle  # noqa: E402
from forceinv.plants import ModelPlant  # noqa: E402


def make(**options):
    return gymnasium.make("forceinv/PathTracking-v0", **options)


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = make()
    check_env(env.unwrapped)  # includes the rgb_array render mode (matplotlib)
    env.close()


def test_registered_on_import_and_module_form():
    assert "forceinv/PathTracking-v0" in gymnasium.registry
    env = gymnasium.make("forceinv.envs:forceinv/PathTracking-v0")
    assert isinstance(env.unwrapped, PathTrackingEnv)


def test_same_seed_same_episode_and_random_start_depends_on_seed():
    def episode(seed):
        env = make(random_start=True)
        obs, info = env.reset(seed=seed)
        env.action_space.seed(seed)
        rows = [info["pose_true"]]
        for _ in range(50):
            obs, reward, *_ = env.step(env.action_space.sample())
            rows.append((*obs["body"], reward))
        return np.array(rows[0]), np.array(rows[1:])

    start_a, run_a = episode(7)
    start_b, run_b = episode(7)
    start_c, _ = episode(8)
    np.testing.assert_array_equal(start_a, start_b)
    np.testing.assert_array_equal(run_a, run_b)
    assert not np.allclose(start_a, start_c)


def test_reset_options_place_the_car():
    env = make()
    obs, info = env.reset(seed=0, options={"pose": (2.5, -0.4, 0.3), "speed": 1.5})
    assert info["pose_true"] == pytest.approx((2.5, -0.4, 0.3))
    assert obs["body"][0] == pytest.approx(1.5)
    with pytest.raises(OptionError, match="pose.*speed"):
        env.reset(options={"heading": 1.0})
    with pytest.raises(OptionError, match="pose"):
        env.reset(options={"pose": (1.0, 2.0)})


def test_compiled_step_equals_the_model_plant():
    """The env's one-call step integrates exactly as ModelPlant.step (brakes included)."""
    env = make().unwrapped
    env.reset(seed=0)
    p = env.params
    plant = ModelPlant(p)
    plant.reset(Observation(0.0, 3.0, 0.0, math.pi / 2, v_x=2.0))
    actions = [(0.3, 0.4, 0.0, 0.0), (-0.2, 0.1, 0.5, 0.0), (0.5, 0.0, 0.0, 0.8)] * 20
    for action in actions:
        env.step(np.array(action, np.float32))
        a = np.float32(action).astype(float)
        plant.step(Command(a[0] * p.steer_max, a[1] * p.mass * p.accel_max, a[2], a[3]))
    np.testing.assert_allclose(env.plant.state, plant.state, rtol=0, atol=1e-12)


def test_progress_reward_is_positive_forward_and_negative_backward():
    env = make()
    env.reset(seed=0)  # on the path start, along it at 2 m/s
    _, reward, terminated, _, info = env.step(np.zeros(4, np.float32))
    assert not terminated and reward > 0 and info["reward_terms"]["progress"] > 0
    assert info["progress"] == pytest.approx(2.0 * env.unwrapped.dt, rel=0.05)
    env.reset(options={"pose": (3.0, 0.0, -math.pi / 2), "speed": 2.0})  # against the path
    _, reward, _, _, info = env.step(np.zeros(4, np.float32))
    assert reward < 0 and info["progress"] < 0


def test_tracking_and_effort_terms_cost():
    env = make(reward={"effort": 1.0})
    env.reset(seed=0, options={"pose": (3.5, 0.0, math.pi / 2), "speed": 2.0})
    _, _, _, _, info = env.step(np.array([1.0, 1.0, 0.0, 0.0], np.float32))
    terms = info["reward_terms"]
    assert terms["tracking"] < 0 and terms["effort"] == pytest.approx(-2.0 * env.unwrapped.dt)
    with pytest.raises(OptionError, match="progress"):
        make(reward={"speed": 1.0})


def test_terminates_beyond_two_metres_off_the_path():
    env = make()
    env.reset(seed=0, options={"pose": (4.9, 0.0, 0.0), "speed": 3.0})  # 1.9 m out, heading out
    steps, terminated = 0, False
    while not terminated and steps < 200:
        _, reward, terminated, truncated, info = env.step(np.zeros(4, np.float32))
        steps += 1
    assert terminated and not truncated and steps < 100
    assert info["stop_reason"] == "cross_track_error"
    assert abs(info["cross_track_error"]) > 2.0
    assert reward < -env.unwrapped.weights.termination + 1.0


def test_truncates_at_the_time_limit():
    env = make(max_episode_steps=5)
    env.reset(seed=0)
    flags = [env.step(np.zeros(4, np.float32))[2:4] for _ in range(5)]
    assert flags[:4] == [(False, False)] * 4 and flags[4] == (False, True)


@pytest.mark.parametrize("action, channel", [((math.nan, 0, 0, 0), "steer"),
                                             ((0, 1.5, 0, 0), "throttle"),
                                             ((0, 0, -0.1, 0), "brake"),
                                             ((0, 0, 0, math.inf), "handbrake")])
def test_bad_action_names_its_channel_and_changes_nothing(action, channel):
    env = make()
    env.reset(seed=0)
    before = env.unwrapped.plant.state.copy()
    with pytest.raises(CommandError, match=channel):
        env.step(np.array(action, np.float64))
    np.testing.assert_array_equal(env.unwrapped.plant.state, before)
    with pytest.raises(CommandError, match="4 channels"):
        env.step(np.zeros(3))


def test_unknown_option_lists_the_valid_ones():
    with pytest.raises(OptionError, match="unknown .*option presett.*valid: .*preset"):
        make(presett="f1tenth")
    with pytest.raises(OptionError, match="render_mode"):
        PathTrackingEnv(render_mode="human")


def test_imu_reads_the_centripetal_acceleration_on_a_circle():
    env = make(path=circle(2.0, speed=2.0))
    policy = ControllerPolicy("stanley", env)
    obs, info = env.reset(seed=0)
    for _ in range(1000):
        obs, _, terminated, _, info = env.step(policy(obs, info))
        assert not terminated
    v_x, _, yaw_rate, _, roll = obs["body"].astype(float)
    assert v_x * yaw_rate == pytest.approx(v_x**2 / 2.0, rel=0.1)  # settled on the circle
    lateral = math.cos(roll) * v_x * yaw_rate + math.sin(roll) * 9.81  # the chassis is rolled
    for key in ("imu_front", "imu_rear"):
        assert obs[key][1] == pytest.approx(lateral, rel=0.05)
        vertical = -math.sin(roll) * v_x * yaw_rate + math.cos(roll) * 9.81
        assert obs[key][2] == pytest.approx(vertical, rel=0.01)
        assert obs[key][5] == pytest.approx(math.cos(roll) * yaw_rate, rel=0.01)


def test_controller_policy_drives_a_circle_without_terminating():
    path = circle(2.0, speed=2.0)
    env = make(path=path, max_episode_steps=1700)  # a little more than one lap
    policy = ControllerPolicy("curvature_feedback_inverse", env)
    obs, info = env.reset(seed=0)
    errors = []
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs, info))
        errors.append(abs(info["cross_track_error"]))
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert max(errors[200:]) < 0.2
    assert info["progress"] > path.length


def test_rgb_array_frames():
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
    assert make().unwrapped.render() is None
