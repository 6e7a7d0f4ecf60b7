"""Exact Jacobian vs eq. (81) finite differences and vs central differences of the model."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forceinv.inverse import exact_jacobian, fd_jacobian, friction_ellipse, solve
from forceinv.vehicle import dynamic, enhanced, kinematic_body, planar

from .conftest import ENHANCED_CONFIGS, FREE_YAW, SEDAN, dynamic_state, enhanced_state


def _smooth_point(model, p, state, u, rel_step=1e-4):
    """False at kinks (tire branch switches, friction-circle limit) where one-sided
    differences disagree and no Jacobian exists."""
    force, steer = u
    steps = ((max(1.0, abs(force)) * rel_step, 0.0), (0.0, 1e-4))
    base = model.response_packed(state, force, steer, p)[:3]
    for d_force, d_steer in steps:
        plus = (model.response_packed(state, force + d_force, steer + d_steer, p)[:3] - base)
        minus = (base - model.response_packed(state, force - d_force, steer - d_steer, p)[:3])
        if np.max(np.abs(plus - minus)) > 1e-3 * (np.max(np.abs(plus)) + 1e-9):
            return False
    return True


def _wheel_lifted(model, p, state, u):
    """A clamped lateral load transfer: see test_lifted_wheel_drive_partial below."""
    if model is not enhanced:
        return False
    transfer = enhanced.lateral_transfer(state, p)
    response = model.response_packed(state, *u, p)
    share_front = SEDAN.cg_to_rear / SEDAN.wheelbase
    return (abs(transfer * share_front) >= 0.5 * response[planar.R_FZ_FRONT]
            or abs(transfer * (1.0 - share_front)) >= 0.5 * response[planar.R_FZ_REAR])


# F_in = 0 exactly is excluded: see test_saturated_tire_zero_drive_partial below.
points = st.tuples(st.floats(1.0, 35.0), st.floats(-1.5, 1.5), st.floats(-0.6, 0.6),
                   st.floats(-12000.0, 12000.0).filter(lambda f: abs(f) > 1.0),
                   st.floats(-0.4, 0.4))


@settings(max_examples=40)
@given(points, st.sampled_from(["dynamic"] + list(ENHANCED_CONFIGS)))
def test_exact_jacobian_matches_finite_differences(point, which):
    v_x, v_y, yaw_rate, force, steer = point
    if which == "dynamic":
        model, p, state = dynamic, dynamic.pack(SEDAN), dynamic_state(v_x, v_y, yaw_rate)
    else:
        model = enhanced
        p = enhanced.pack(SEDAN, ENHANCED_CONFIGS[which])
        state = enhanced_state(v_x, v_y, yaw_rate, roll=0.02, roll_rate=-0.05)
    u = (force, steer)
    if not _smooth_point(model, p, state, u) or _wheel_lifted(model, p, state, u):
        return
    exact = exact_jacobian(model, p, state, u)
    scale = np.abs(exact).max(axis=0) + 1e-12  # per input column
    central = fd_jacobian(model, p, state, u, central=True)
    np.testing.assert_allclose(exact / scale, central / scale, atol=1e-6)
    forward = fd_jacobian(model, p, state, u)  # eq. (81)
    np.testing.assert_allclose(exact / scale, forward / scale, atol=1e-4)


def test_kinematic_body_jacobian():
    p = kinematic_body.pack(SEDAN, friction_limited=True)
    state = dynamic_state(9.0, 0.1, 0.2)
    exact = exact_jacobian(kinematic_body, p, state, (500.0, 0.04))
    central = fd_jacobian(kinematic_body, p, state, (500.0, 0.04), central=True)
    np.testing.assert_allclose(exact, central, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("model,p,state", [
    (dynamic, dynamic.pack(SEDAN), dynamic_state(9.0)),
    (enhanced, enhanced.pack(SEDAN), enhanced_state(9.0, 0.2, 0.3, roll=0.01)),
])
def test_finite_difference_solver_mode_gives_the_same_solution(model, p, state):
    target = (1.0, 2.5, 0.0)
    exact = solve(model, p, state, target, weights=FREE_YAW)
    finite = solve(model, p, state, target, weights=FREE_YAW, jacobian="fd")
    assert exact.converged and finite.converged
    np.testing.assert_allclose(finite.u, exact.u, rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="jacobian"):
        solve(model, p, state, target, jacobian="complex-step")


def test_friction_ellipse_usage(p_dynamic):
    state = dynamic_state(10.0)
    assert friction_ellipse(dynamic, p_dynamic, state, (0.0, 0.0)) == pytest.approx(0.0)
    # Full braking on a straight uses the whole circle of both axles.
    assert friction_ellipse(dynamic, p_dynamic, state, (-20000.0, 0.0)) == pytest.approx(1.0)


def test_saturated_tire_zero_drive_partial(p_dynamic):
    """A tire whose lateral force uses the whole friction circle passes no drive force
    (dF_x/dF_in = 0)."""
    state = dynamic_state(1.0, 1.0, 0.0)  # both axles at -45 deg slip: Fiala fully sliding
    exact = exact_jacobian(dynamic, p_dynamic, state, (0.0, 0.0))
    central = fd_jacobian(dynamic, p_dynamic, state, (0.0, 0.0), central=True)
    assert exact[0, 0] == pytest.approx(central[0, 0], abs=1e-9)


def test_lifted_wheel_drive_partial():
    """With a lifted wheel the loaded tire carries the whole axle: its load moves with all of
    dF_z/dF_in."""
    from forceinv.vehicle import planar
    from forceinv.vehicle.parameter_vector import ModelConfig

    p = enhanced.pack(SEDAN, ModelConfig(tire="linear", lateral_load_transfer=True, roll=False))
    rng = np.random.default_rng(0)
    checked = 0
    while checked < 50:
        state = enhanced_state(rng.uniform(20, 35), rng.uniform(-1.5, 1.5), rng.uniform(-1.0, 1.0))
        u = (rng.uniform(-12000, 4000), rng.uniform(-0.3, 0.3))
        response = enhanced.response_packed(state, u[0], u[1], p)
        transfer = abs(SEDAN.mass * SEDAN.cg_height * state[3] * state[5] / SEDAN.track_width) / 2
        if transfer < 0.5 * min(response[planar.R_FZ_FRONT], response[planar.R_FZ_REAR]):
            continue  # no wheel lifted
        checked += 1
        exact = exact_jacobian(enhanced, p, state, u)
        central = fd_jacobian(enhanced, p, state, u, central=True)
        np.testing.assert_allclose(exact[:, 0], central[:, 0], rtol=1e-4, atol=1e-8)
