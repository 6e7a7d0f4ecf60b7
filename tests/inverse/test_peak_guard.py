"""The peak guard keeps a compromise steer on the rising branch of the front axle's force."""

import numpy as np
import pytest

from forceinv import params as parameters
from forceinv.inverse.peak_guard import limit_front_slip
from forceinv.vehicle import enhanced, kinematic_body
from forceinv.vehicle.planar import R_DFYF_DSLIP, R_FY_FRONT, R_SLIP_FRONT


@pytest.fixture(scope="module")
def sedan():
    return enhanced.pack(parameters.resolve("thesis_sedan"))


def _state(v_x=20.0, v_y=-0.3, yaw_rate=-0.3):
    state = np.zeros(9)
    state[enhanced.V_X], state[enhanced.V_Y], state[enhanced.YAW_RATE] = v_x, v_y, yaw_rate
    return state


def _front(p, state, steer, force=0.0):
    response = enhanced.response_packed(state, force, steer, p)
    return response[R_FY_FRONT], response[R_DFYF_DSLIP], response[R_SLIP_FRONT]


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_steer_past_the_peak_is_pulled_back_to_it(sedan, sign):
    state = _state(v_y=sign * -0.3, yaw_rate=sign * -0.3)
    steer = sign * -0.4  # ~0.37 rad of front slip: far past the Pacejka peak
    force_far, slope_far, _ = _front(sedan, state, steer)
    assert slope_far < 0.0
    limited = limit_front_slip(enhanced, sedan, state, 0.0, steer)
    assert abs(limited) < abs(steer)
    force_peak, slope_peak, _ = _front(sedan, state, limited)
    assert abs(force_peak) > abs(force_far)  # the peak carries more lateral force
    assert abs(slope_peak) < 1e-3 * abs(slope_far) or slope_peak >= 0.0
    # it is the largest force between straight rolling and the asked steer
    zero_slip = steer - _front(sedan, state, steer)[2]
    grid = np.linspace(zero_slip, steer, 400)
    best = max(abs(_front(sedan, state, d)[0]) for d in grid)
    assert abs(force_peak) >= best - 1e-6 * best


@pytest.mark.parametrize("steer", [-0.04, -0.01, 0.0, 0.02])
def test_a_steer_on_the_rising_branch_passes_unchanged(sedan, steer):
    state = _state()
    assert _front(sedan, state, steer)[1] > 0.0
    assert limit_front_slip(enhanced, sedan, state, 0.0, steer) == steer


def test_models_without_tire_slip_pass_the_steer_through():
    p = kinematic_body.pack(parameters.resolve("thesis_sedan"))
    state = np.zeros(kinematic_body.STATE.__len__())
    state[kinematic_body.V_X] = 20.0
    assert limit_front_slip(kinematic_body, p, state, 0.0, 0.3) == 0.3
