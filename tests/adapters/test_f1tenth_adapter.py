"""The F1TENTH gym adapter: parameter dicts both ways, observation dicts, actions."""

import inspect
import math

import numpy as np
import pytest

from forceinv import adapters, params
from forceinv.adapters import (
    F1TENTH_DEFAULTS,
    F1TENTH_KEYS,
    f1tenth_action,
    observation_from_f1tenth,
    params_from_f1tenth,
    params_to_f1tenth,
)
from forceinv.adapters.mjcf import parse_patch
from forceinv.errors import CommandError, ObservationError, OptionError, ParameterError
from forceinv.interfaces import Command, Observation
from forceinv.params import GRAVITY, VehicleParams
from forceinv.vehicle import limit_drive_force, resistance_force

F1TENTH = params.load_preset("f1tenth")


def test_the_preset_is_the_gym_defaults_within_its_rounding():
    gym = F1TENTH.to_f1tenth()
    assert list(gym) == list(F1TENTH_KEYS)
    for key in F1TENTH_KEYS:
        # the preset stores the axle stiffnesses rounded to 4 digits (94.27, 100.95 N/rad)
        assert gym[key] == pytest.approx(F1TENTH_DEFAULTS[key], rel=1e-4, abs=0), key
    exact = set(F1TENTH_KEYS) - {"C_Sf", "C_Sr"}
    assert {key: gym[key] for key in exact} == {key: F1TENTH_DEFAULTS[key] for key in exact}


def test_round_trip_gives_the_preset_back_exactly():
    assert VehicleParams.from_f1tenth(F1TENTH.to_f1tenth()) == F1TENTH
    assert params_from_f1tenth(params_to_f1tenth(F1TENTH), base=F1TENTH) == F1TENTH


def test_the_cornering_coefficients_follow_the_commonroad_product():
    car = VehicleParams.from_f1tenth(F1TENTH_DEFAULTS)
    load_front = 3.74 * GRAVITY * 0.17145 / (0.15875 + 0.17145)
    load_rear = 3.74 * GRAVITY * 0.15875 / (0.15875 + 0.17145)
    assert car.tire.cornering_stiffness_front == pytest.approx(4.718 * 1.0489 * load_front)
    assert car.tire.cornering_stiffness_rear == pytest.approx(5.4562 * 1.0489 * load_rear)
    assert car.tire.cornering_stiffness_front == pytest.approx(94.27, abs=0.005)
    assert (car.accel_min, car.accel_max, car.steer_max) == (-9.51, 9.51, 0.4189)
    assert car.to_f1tenth() == pytest.approx(F1TENTH_DEFAULTS)


def test_changed_gym_values_reach_the_parameters_and_base_fills_the_rest():
    sedan = params.load_preset("thesis_sedan")
    gym = {**F1TENTH_DEFAULTS, "mu": 0.7, "m": 4.2, "v_switch": 5.0}
    car = params_from_f1tenth(gym, base=sedan, name="heavy")
    assert (car.mu, car.mass, car.accel_switch_speed, car.name) == (0.7, 4.2, 5.0, "heavy")
    assert car.tire.cornering_stiffness_front / (0.7 * car.static_load_front) == pytest.approx(
        4.718)
    assert (car.drag_coefficient, car.steer_lag) == (sedan.drag_coefficient, sedan.steer_lag)


def test_an_unset_limit_exports_as_never_reached():
    gym = params.load_preset("thesis_sedan").to_f1tenth()
    assert gym["v_switch"] == math.inf
    assert (gym["v_min"], gym["v_max"]) == (-params.MAX_SPEED, params.MAX_SPEED)
    assert (gym["width"], gym["length"]) == (1.4, 2.5)


@pytest.mark.parametrize("change,message", [
    ({"C_Sf": None}, "missing"),
    ({"extra": 1.0}, "unknown"),
    ({"m": "heavy"}, "m='heavy' must be a number"),
    ({"s_min": -0.3}, "symmetric"),
    ({"sv_min": -1.0}, "symmetric"),
    ({"m": -1.0}, "m=-1.0: must be > 0"),
    ({"I": 1e-9}, "yaw_inertia=.*the gym's I"),
    ({"v_switch": -2.0}, "accel_switch_speed=-2.0.*the gym's v_switch"),
])
def test_bad_gym_parameters_are_parameter_errors(change, message):
    gym = {**F1TENTH_DEFAULTS, **change}
    gym = {key: value for key, value in gym.items() if value is not None}
    with pytest.raises(ParameterError, match=message):
        VehicleParams.from_f1tenth(gym)


def _gym_observation():
    # two agents, as the gym's Simulator fills the dict (lists per key, other keys ignored)
    return {"ego_idx": 0, "scans": [np.zeros(3), np.zeros(3)],
            "poses_x": [1.0, -2.0], "poses_y": [2.0, 0.5], "poses_theta": [0.3, -1.2],
            "linear_vels_x": [4.0, 6.5], "linear_vels_y": [0.0, 0.1],
            "ang_vels_z": [0.2, -0.4], "collisions": np.zeros(2)}


def test_observation_of_each_agent():
    obs = _gym_observation()
    ego = observation_from_f1tenth(obs, time=1.5, steer=0.05)
    assert ego == Observation(time=1.5, x=1.0, y=2.0, yaw=0.3, v_x=4.0, v_y=0.0, yaw_rate=0.2,
                              steer=0.05, roll=0.0)
    other = observation_from_f1tenth({k: np.asarray(v) for k, v in obs.items()}, agent=1)
    assert (other.x, other.y, other.yaw, other.v_x, other.v_y, other.yaw_rate) == (
        -2.0, 0.5, -1.2, 6.5, 0.1, -0.4)
    assert other.time == 0.0 and other.steer == 0.0


def test_bad_observations_are_errors():
    obs = _gym_observation()
    with pytest.raises(ObservationError, match="no agent 2"):
        observation_from_f1tenth(obs, agent=2)
    with pytest.raises(OptionError, match="agent"):
        observation_from_f1tenth(obs, agent=-1)
    missing = dict(obs)
    del missing["ang_vels_z"]
    with pytest.raises(ObservationError, match="ang_vels_z"):
        observation_from_f1tenth(missing)
    with pytest.raises(ObservationError, match="not finite"):
        observation_from_f1tenth({**obs, "poses_x": [math.nan, 0.0]})


def test_action_is_steer_and_force_over_mass():
    action = f1tenth_action(Command(steer=0.1, drive_force=7.48), F1TENTH)
    assert action.shape == (2,)
    np.testing.assert_array_equal(action, [0.1, 2.0])
    with_resistance = f1tenth_action(Command(0.1, 7.48), F1TENTH, speed=5.0)
    assert with_resistance[1] == pytest.approx(
        (7.48 - resistance_force(5.0, F1TENTH)) / F1TENTH.mass)
    assert with_resistance[1] < 2.0
    rows = np.stack([f1tenth_action(Command(0.0, 0.0), F1TENTH), action])
    assert rows.shape == (2, 2)  # one row per agent for env.step
    with pytest.raises(CommandError):
        f1tenth_action(Command(math.nan, 0.0), F1TENTH)


def _documented(function):
    doc = inspect.getdoc(function)
    section = doc.split("Parameters\n----------\n", 1)[1].split("\n\n")[0]
    return [line.split(" : ")[0] for line in section.splitlines() if line and line[0] != " "]


@pytest.mark.parametrize("function", [params_from_f1tenth, params_to_f1tenth,
                                      observation_from_f1tenth, f1tenth_action,
                                      adapters.export_mjcf, parse_patch, limit_drive_force])
def test_public_functions_document_every_parameter(function):
    signature = [name for name in inspect.signature(function).parameters]
    assert sorted(_documented(function)) == sorted(signature)


def test_the_package_states_its_surface_and_imports_no_simulator():
    import subprocess
    import sys

    for name in adapters.__all__:
        assert getattr(adapters, name) is not None and name in dir(adapters)
    code = ("import sys, forceinv.adapters; "
            "print(any(m in sys.modules for m in ('mujoco', 'f110_gym', 'vehiclemodels')))")
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True, timeout=300).stdout.strip()
    assert output == "False"
