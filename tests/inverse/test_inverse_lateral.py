"""The 1-D lateral-force inverse of Figs. 12-13."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from forceinv.inverse import (
    algebraic_steer,
    steer_for_curvature,
    steer_for_front_force,
    steer_for_lateral_accel,
)
from forceinv.inverse.guess import fiala_slip, pacejka_slip
from forceinv.vehicle import dynamic, enhanced, kinematic_body, planar, tires

from .conftest import ENHANCED_CONFIGS, SEDAN, dynamic_state, enhanced_state


@settings(max_examples=40)
@given(st.floats(3.0, 40.0), st.floats(-0.5, 0.5), st.floats(-0.3, 0.3), st.floats(-0.1, 0.1),
       st.floats(-5000.0, 5000.0), st.sampled_from(["dynamic"] + list(ENHANCED_CONFIGS)))
def test_front_force_inverse_recovers_the_steer(v_x, v_y, yaw_rate, slip, drive, which):
    if which == "dynamic":
        model, p, state = dynamic, dynamic.pack(SEDAN), dynamic_state(v_x, v_y, yaw_rate)
    else:
        model = enhanced
        p = enhanced.pack(SEDAN, ENHANCED_CONFIGS[which])
        state = enhanced_state(v_x, v_y, yaw_rate, roll=0.02)
    flow = math.atan2(v_y + SEDAN.cg_to_front * yaw_rate, v_x)
    steer = flow + slip
    if abs(steer) > SEDAN.steer_max:
        return
    response = model.response_packed(state, drive, steer, p)
    if response[planar.R_DFYF_DSLIP] <= 1e-3 * SEDAN.tire.cornering_stiffness_front:
        return  # past the tire peak: the force does not identify the steer
    result = steer_for_front_force(model, p, state, response[planar.R_FY_FRONT], drive,
                                   tol=1e-6)
    assert result.converged and result.reason == "converged"
    assert result.steer == pytest.approx(steer, abs=1e-8)
    assert result.force == pytest.approx(response[planar.R_FY_FRONT], abs=1e-6)
    assert result.iterations <= 12


def test_force_beyond_the_peak_is_saturated(p_dynamic):
    state = dynamic_state(15.0)
    peak = SEDAN.mu * SEDAN.static_load_front
    result = steer_for_front_force(dynamic, p_dynamic, state, 1.5 * peak)
    assert result.reason == "saturated" and not result.converged
    assert result.force == pytest.approx(peak, rel=1e-6)
    assert abs(result.steer) < SEDAN.steer_max
    # ... and symmetric to the right.
    right = steer_for_front_force(dynamic, p_dynamic, state, -1.5 * peak)
    assert right.reason == "saturated" and right.steer == pytest.approx(-result.steer, abs=1e-9)


def test_steer_limit_before_the_force_is_unreachable(p_dynamic):
    # Drifting to the left: the flow angle atan(2/5) eats most of the left steer range,
    # the largest front slip is 0.04 rad, far below the peak.
    state = dynamic_state(5.0, 2.0, 0.0)
    result = steer_for_front_force(dynamic, p_dynamic, state, 0.95 * SEDAN.mu
                                   * SEDAN.static_load_front)
    assert result.reason == "unreachable"
    assert result.steer == pytest.approx(SEDAN.steer_max)


def test_lateral_accel_uses_the_steady_state_axle_share(p_dynamic):
    state = dynamic_state(20.0)
    result = steer_for_lateral_accel(dynamic, p_dynamic, state, 3.0)
    assert result.converged
    assert result.demanded_force == pytest.approx(SEDAN.mass * 3.0 * SEDAN.cg_to_rear
                                                  / SEDAN.wheelbase)
    # Fiala, no load transfer at F_in = 0: the closed-form inverse of the tire law.
    expected = fiala_slip(result.demanded_force, SEDAN.tire.cornering_stiffness_front,
                          SEDAN.mu * SEDAN.static_load_front)
    assert result.slip == pytest.approx(expected, rel=1e-6)


def test_curvature_inverse_and_its_low_speed_fallback(p_dynamic):
    # Steady cornering state of the bicycle on a 50 m circle at 10 m/s (a_y = 2 m/s^2):
    # the steer is the kinematic one plus the understeer term K a_y (K > 0 here).
    v, curvature = 10.0, 0.02
    yaw_rate = v * curvature
    rear_force = SEDAN.mass * v * yaw_rate * SEDAN.cg_to_front / SEDAN.wheelbase
    rear_slip = fiala_slip(rear_force, SEDAN.tire.cornering_stiffness_rear,
                           SEDAN.mu * SEDAN.static_load_rear)
    v_y = SEDAN.cg_to_rear * yaw_rate - v * math.tan(rear_slip)
    fast = steer_for_curvature(dynamic, p_dynamic, dynamic_state(v, v_y, yaw_rate), curvature)
    kinematic = algebraic_steer(curvature, SEDAN.wheelbase)
    understeer = SEDAN.understeer_gradient * v * yaw_rate
    assert fast.converged
    assert fast.steer == pytest.approx(kinematic + understeer, rel=0.02)
    slow = steer_for_curvature(dynamic, p_dynamic, dynamic_state(0.2), 0.1)
    assert slow.reason == "low_speed"
    assert slow.steer == pytest.approx(math.atan(SEDAN.wheelbase * 0.1))
    tight = steer_for_curvature(dynamic, p_dynamic, dynamic_state(0.2), 10.0)
    assert tight.steer == pytest.approx(SEDAN.steer_max)


def test_lateral_inverse_input_checks(p_dynamic):
    with pytest.raises(ValueError, match="finite"):
        steer_for_front_force(dynamic, p_dynamic, dynamic_state(9.0), math.nan)
    with pytest.raises(ValueError, match="no tire law"):
        steer_for_front_force(kinematic_body, kinematic_body.pack(SEDAN), dynamic_state(9.0),
                              100.0)
    result = steer_for_front_force(dynamic, p_dynamic, dynamic_state(0.1), 100.0)
    assert result.reason == "low_speed" and np.isfinite(result.steer)


@given(st.floats(0.0, 0.2), st.floats(1000.0, 12000.0), st.floats(0.0, 1.0), st.floats(1.2, 2.2),
       st.floats(0.0, 0.5))
@example(0.1875, 1000.0, 1.0, 1.5, 0.5)  # flat curve (E = 1) near its asymptote (hypothesis)
def test_pacejka_slip_inverts_the_rising_branch(slip, load, curvature, shape, exponent):
    stiffness, mu, nominal = 80000.0, 0.9, 7000.0
    peak_slip = pacejka_slip(mu * load, load, stiffness, mu, nominal, shape, curvature, exponent)
    slip = min(slip, peak_slip)  # the inverse covers the rising branch only
    force = tires.pacejka_lateral(slip, load, stiffness, mu, nominal, shape, curvature,
                                  exponent)[0]
    for sign in (1.0, -1.0):
        recovered = pacejka_slip(sign * force, load, stiffness, mu, nominal, shape, curvature,
                                 exponent)
        again = tires.pacejka_lateral(recovered, load, stiffness, mu, nominal, shape, curvature,
                                      exponent)[0]
        assert again == pytest.approx(sign * force, rel=1e-6, abs=1e-6 * mu * load)
    # beyond the peak force the peak slip comes back
    assert pacejka_slip(2.0 * mu * load, load, stiffness, mu, nominal, shape, curvature,
                        exponent) == pytest.approx(peak_slip)
