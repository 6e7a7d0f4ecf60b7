"""The contract checks (Gymnasium's check_env is the model) over every controller and plant."""

from __future__ import annotations

import math

import pytest

from forceinv import control
from forceinv.errors import ContractError, ObservationError
from forceinv.interfaces import Command, Controller, Observation, check_controller, check_plant
from forceinv.params import load_preset
from forceinv.paths import circle
from forceinv.plants import ModelPlant

SEDAN = load_preset("thesis_sedan")
OPTIMISATION = ("mpc", "mppi")
FAST = [name for name in control.names() if name not in OPTIMISATION]


@pytest.fixture(scope="module")
def path():
    return circle(15.0, speed=5.0)


@pytest.mark.parametrize("name", FAST)
def test_every_controller_keeps_the_contract(name, path):
    check_controller(control.make(name), path, SEDAN)


@pytest.mark.slow
@pytest.mark.parametrize("name", OPTIMISATION)
def test_the_optimisation_controllers_keep_the_contract(name, path):
    check_controller(control.make(name), path, SEDAN, steps=2)


def test_model_plant_keeps_the_contract():
    check_plant(ModelPlant(SEDAN))
    check_plant(ModelPlant(SEDAN, model="dynamic", substeps=2))


def test_mujoco_plant_keeps_the_contract():
    pytest.importorskip("mujoco")
    from forceinv.plants import MujocoPlant

    check_plant(MujocoPlant(SEDAN, substeps=2))


def test_model_plant_refuses_step_before_reset():
    with pytest.raises(ContractError, match="reset"):
        ModelPlant(SEDAN).step(Command(0.0, 0.0))


class _Constant(Controller):
    """A controller whose raw command is whatever it is told (for the checks themselves)."""

    name = "constant"

    def __init__(self, steer: float, force: float = 0.0):
        self.command = Command(steer, force)

    def _step(self, observation):
        return self.command, {}


def test_the_base_class_enforces_order_finiteness_and_limits(path):
    controller = _Constant(10.0, 1e9)
    with pytest.raises(ContractError, match="reset"):
        controller.step(Observation(0.0, 0.0, 0.0, 0.0, 1.0))
    controller.reset(path, SEDAN)
    with pytest.raises(ObservationError, match="non-finite"):
        controller.step(Observation(0.0, math.nan, 0.0, 0.0, 1.0))
    command, info = controller.step(Observation(0.0, 0.0, 0.0, 0.0, 1.0))
    assert command == Command(SEDAN.steer_max, SEDAN.mass * SEDAN.accel_max)
    assert info["steer_saturated"] and info["force_saturated"]
    check_controller(_Constant(math.nan), path, SEDAN)  # NaN is replaced by a safe command


def test_check_controller_names_the_broken_rule(path):
    class SkipsTheChecks(_Constant):
        def step(self, observation):  # overrides the contract: no checks, no limits
            return self._step(observation)

    with pytest.raises(ContractError, match="step\\(\\) before reset\\(\\) must raise"):
        check_controller(SkipsTheChecks(0.0), path, SEDAN)
    ready = SkipsTheChecks(1.0)
    ready.reset(path, SEDAN)
    with pytest.raises(ContractError, match="exceeds steer_max"):
        check_controller(ready, path, SEDAN)


def test_check_plant_names_the_broken_rule():
    class SlowClock(ModelPlant):
        def step(self, command, dt=None):
            observation = super().step(command, dt)
            return Observation(observation.time * 0.5, observation.x, observation.y,
                               observation.yaw, observation.v_x)

    with pytest.raises(ContractError, match="advanced time"):
        check_plant(SlowClock(SEDAN))
