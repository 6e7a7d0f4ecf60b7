"""ControllerPolicy: observation and action mapping, episode resets, bad input."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import forceinv.envs  # noqa: E402,F401  (registers the environments)
from forceinv import control  # noqa: E402
from forceinv.envs import ControllerPolicy  # noqa: E402
from forceinv.errors import OptionError  # noqa: E402
from forceinv.interfaces import Command  # noqa: E402


@pytest.fixture(scope="module")
def env():
    return gymnasium.make("forceinv/PathTracking-v0")


def test_command_to_normalised_action(env):
    policy = ControllerPolicy("stanley", env)
    p = env.unwrapped.params
    action = policy.action(Command(0.5 * p.steer_max, 0.25 * p.mass * p.accel_max))
    np.testing.assert_allclose(action, [0.5, 0.25, 0.0, 0.0], rtol=1e-6)
    braking = policy.action(Command(-2.0 * p.steer_max, -0.5 * p.brake_force_limit, brake=0.2,
                                    handbrake=0.7))
    np.testing.assert_allclose(braking, [-1.0, 0.0, 0.7, 0.7], rtol=1e-6)
    assert braking in env.action_space
    assert policy.action(Command(0.0, 0.0, brake=0.9, handbrake=0.0))[2] == pytest.approx(0.9)


def test_observation_from_obs_and_info(env):
    policy = ControllerPolicy("stanley", env)
    obs, info = env.reset(seed=0, options={"pose": (2.9, 0.1, 1.5), "speed": 1.7})
    observation = policy.observation(obs, info)
    assert (observation.x, observation.y, observation.yaw) == pytest.approx((2.9, 0.1, 1.5))
    assert observation.v_x == pytest.approx(1.7) and observation.time == 0.0


def test_controller_is_reset_at_each_episode(env):
    controller = control.make("pure_pursuit")
    policy = ControllerPolicy(controller, env)
    for _ in range(2):
        obs, info = env.reset(seed=1)
        for _ in range(20):
            action = policy(obs, info)
            assert action in env.action_space
            obs, _, terminated, _, info = env.step(action)
            assert not terminated
    assert controller.path is env.unwrapped.path


def test_bad_policy_input():
    square = [(-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)]
    free = gymnasium.make("forceinv/RaceCar-v0", arena=[square])
    with pytest.raises(OptionError, match="path"):
        ControllerPolicy("stanley", free)
    with pytest.raises(OptionError, match="name"):
        ControllerPolicy(control.make("stanley"), free, gain=1.0)
    with pytest.raises(OptionError):
        ControllerPolicy("no_such_controller", free)


def test_without_gymnasium_the_import_names_the_extra():
    import subprocess
    import sys

    code = ("import sys; sys.modules['gymnasium'] = None\n"
            "try:\n    import forceinv.envs\nexcept ImportError as error:\n    print(error)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300).stdout
    assert "forceinv[envs]" in out and "gymnasium" in out
