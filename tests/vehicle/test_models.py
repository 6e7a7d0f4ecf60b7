import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.optimize import fsolve

from forceinv import params
from forceinv.params import GRAVITY
from forceinv.vehicle import (
    ModelConfig,
    dynamic,
    enhanced,
    integrators,
    kinematic,
    planar,
    single_track,
)

SEDAN = params.load_preset("thesis_sedan")


def _initial(model, speed):
    state = np.zeros(len(model.STATE))
    if model is single_track:
        state[single_track.V] = speed
    elif model is kinematic:
        state[kinematic.V] = speed
    else:
        state[3] = speed  # v_x
    return state


def _steer_command(model, steer):
    if model is single_track:
        return np.array([0.0, 0.0])
    if model is kinematic:
        return np.array([0.0, steer])
    return np.array([0.0, steer])


@pytest.mark.parametrize("preset", ["thesis_sedan", "f1tenth", "cr_bmw_320i"])
@pytest.mark.parametrize("tire", ["linear", "fiala", "pacejka", "dugoff"])
def test_sign_smoke_test_planar_models(preset, tire):
    """Positive steer at v_y = r = 0 gives positive lateral and yaw acceleration (ISO)."""
    p = params.load_preset(preset)
    config = ModelConfig(tire=tire, steering_lag=False)
    for model, cfg in ((dynamic, None), (enhanced, config)):
        state = _initial(model, 5.0)
        rates = (
            model.derivatives(state, [0.0, 0.05], p)
            if cfg is None
            else model.derivatives(state, [0.0, 0.05], p, cfg)
        )
        assert rates[4] > 0.0 and rates[5] > 0.0, model.__name__
        mirrored = (
            model.derivatives(state, [0.0, -0.05], p)
            if cfg is None
            else model.derivatives(state, [0.0, -0.05], p, cfg)
        )
        assert mirrored[4] == pytest.approx(-rates[4]) and mirrored[5] == pytest.approx(-rates[5])


def test_sign_smoke_test_kinematic_and_single_track():
    rates = kinematic.derivatives([0, 0, 0, 5.0], [0.0, 0.05], SEDAN)
    assert rates[kinematic.YAW] > 0 and rates[kinematic.Y] == 0.0
    state = np.array([0, 0, 0.05, 5.0, 0, 0, 0])  # steer is a state here
    rates = single_track.derivatives(state, [0.0, 0.0], SEDAN)
    assert rates[single_track.YAW_RATE] > 0 and rates[single_track.SLIP] > 0


def _steady_state(model, p, speed, steer, config=None):
    """(v_y, r, F_in) with dv_x = dv_y = dr = 0 at fixed v_x."""

    def residual(z):
        state = _initial(model, speed)
        state[4], state[5] = z[0], z[1]
        args = (state, [z[2], steer], p) + ((config,) if config else ())
        rates = model.derivatives(*args)
        return [rates[3], rates[4], rates[5]]

    return fsolve(residual, [0.0, speed * steer / p.wheelbase, 0.0], xtol=1e-13)


@pytest.mark.parametrize("speed", [5.0, 15.0, 25.0])
def test_linear_tire_steady_state_cornering_matches_closed_form(speed):
    config = ModelConfig(
        tire="linear",
        longitudinal_load_transfer=False,
        lateral_load_transfer=False,
        roll=False,
        aero=False,
        steering_lag=False,
    )
    steer = 0.002
    _, yaw_rate, _ = _steady_state(enhanced, SEDAN, speed, steer, config)
    gradient = SEDAN.understeer_gradient
    expected = speed * steer / (SEDAN.wheelbase + gradient * speed**2)
    assert yaw_rate == pytest.approx(expected, rel=2e-4)
    # understeer gradient: delta - L r / v = K a_y
    lateral = speed * yaw_rate
    assert (steer - SEDAN.wheelbase * yaw_rate / speed) / lateral == pytest.approx(
        gradient, rel=2e-3
    )


def test_enhanced_with_layers_off_equals_dynamic():
    """The enhanced bicycle with only eq. (16) load transfer and Fiala tires is the dynamic
    model."""
    config = ModelConfig(
        tire="fiala",
        longitudinal_load_transfer=True,
        lateral_load_transfer=False,
        roll=False,
        aero=False,
        steering_lag=False,
    )
    rng = np.random.default_rng(1)
    for _ in range(200):
        base = np.array(
            [
                *rng.uniform(-10, 10, 2),
                rng.uniform(-3, 3),
                rng.uniform(0.6, 40),
                rng.uniform(-2, 2),
                rng.uniform(-1, 1),
            ]
        )
        command = np.array([rng.uniform(-2e4, 2e4), rng.uniform(-0.4, 0.4)])
        full = np.concatenate([base, [0.0, 0.0, 0.0]])
        np.testing.assert_allclose(
            enhanced.derivatives(full, command, SEDAN, config)[:6],
            dynamic.derivatives(base, command, SEDAN),
            rtol=1e-12,
            atol=1e-12,
        )


def test_each_layer_changes_the_response():
    state = np.array([0, 0, 0, 20.0, 0.3, 0.4, 0.05, 0.0, 0.02])
    command = np.array([3000.0, 0.08])
    on = enhanced.derivatives(state, command, SEDAN)
    for layer in (
        "longitudinal_load_transfer",
        "lateral_load_transfer",
        "roll",
        "aero",
        "steering_lag",
    ):
        off = enhanced.derivatives(
            state, command, SEDAN, ModelConfig(**{**ModelConfig().__dict__, layer: False})
        )
        assert not np.allclose(on, off), layer


def test_longitudinal_and_lateral_load_transfer_conserve_total_load():
    response = enhanced.response_packed(
        np.array([0, 0, 0, 15.0, 0, 0.5, 0.05, 0.1, 0]), 4000.0, 0.05, enhanced.pack(SEDAN)
    )
    assert response[planar.R_FZ_FRONT] + response[planar.R_FZ_REAR] == pytest.approx(SEDAN.weight)
    # braking loads the front axle, eq. (16)
    braking = enhanced.response_packed(
        np.array([0, 0, 0, 15.0, 0, 0, 0, 0, 0]), -4000.0, 0.0, enhanced.pack(SEDAN)
    )
    assert braking[planar.R_FZ_FRONT] == pytest.approx(SEDAN.static_load_front + 4000.0 * 0.5 / 2.5)


@given(st.floats(0.0, 2e4), st.floats(-3e4, 3e4))
def test_side_loads_conserve_the_axle_load(axle_load, transfer):
    left, right = planar.side_loads(axle_load, transfer)
    assert left >= 0.0 and right >= 0.0
    assert left + right == pytest.approx(axle_load)


def test_lateral_transfer_lowers_cornering_force_with_load_sensitive_tires():
    state = np.array([0, 0, 0, 15.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    with_transfer = ModelConfig(
        tire="pacejka", roll=False, steering_lag=False, aero=False, longitudinal_load_transfer=False
    )
    without = ModelConfig(
        tire="pacejka",
        roll=False,
        steering_lag=False,
        aero=False,
        longitudinal_load_transfer=False,
        lateral_load_transfer=False,
    )
    a = enhanced.response_packed(state, 0.0, 0.05, enhanced.pack(SEDAN, with_transfer))
    b = enhanced.response_packed(state, 0.0, 0.05, enhanced.pack(SEDAN, without))
    assert abs(a[planar.R_FY_FRONT]) < abs(b[planar.R_FY_FRONT])
    linear = ModelConfig(tire="linear", roll=False, steering_lag=False, aero=False)
    c = enhanced.response_packed(state, 0.0, 0.05, enhanced.pack(SEDAN, linear))
    d = enhanced.response_packed(
        state,
        0.0,
        0.05,
        enhanced.pack(
            SEDAN,
            ModelConfig(
                tire="linear",
                roll=False,
                steering_lag=False,
                aero=False,
                lateral_load_transfer=False,
            ),
        ),
    )
    assert c[planar.R_FY_FRONT] == pytest.approx(d[planar.R_FY_FRONT])  # linear tires: no effect


def test_coasting_with_aero_drag():
    config = ModelConfig(
        tire="pacejka",
        longitudinal_load_transfer=False,
        lateral_load_transfer=False,
        roll=False,
        aero=True,
        steering_lag=False,
    )
    for speed in (10.0, 30.0):
        rates = enhanced.derivatives([0, 0, 0, speed, 0, 0, 0, 0, 0], [0.0, 0.0], SEDAN, config)
        expected = (
            -0.5
            * SEDAN.drag_coefficient
            * SEDAN.frontal_area
            * SEDAN.air_density
            * speed**2
            / SEDAN.mass
        )
        assert rates[3] == pytest.approx(expected, rel=1e-12)


def test_roll_settles_at_the_quasi_static_angle():
    p = SEDAN
    config = ModelConfig(
        tire="linear", longitudinal_load_transfer=False, aero=False, steering_lag=False
    )
    pk = enhanced.pack(p, config)
    state = np.array([0, 0, 0, 15.0, 0, 0, 0, 0, 0.0])
    command = np.array([0.0, 0.03])
    for _ in range(5000):
        state = integrators.rk4_step(enhanced.derivatives_packed, state, command, pk, 0.004)
    lateral = state[3] * state[5]
    m_h = p.mass * p.cg_height
    # K phi = m h a_y + m g h phi at rest in roll
    expected_roll = m_h * lateral / (p.roll_stiffness - m_h * GRAVITY)
    assert state[enhanced.ROLL] == pytest.approx(expected_roll, rel=1e-2)
    assert state[enhanced.ROLL] > 0  # left turn rolls the body onto the right side


def test_steering_lag_is_first_order():
    rates = enhanced.derivatives([0, 0, 0, 10.0, 0, 0, 0, 0, 0.0], [0.0, 0.1], SEDAN)
    assert rates[enhanced.STEER] == pytest.approx(0.1 / SEDAN.steer_lag)


def test_rk4_is_fourth_order():
    config = ModelConfig(tire="pacejka", steering_lag=True)
    pk = enhanced.pack(SEDAN, config)
    x0 = np.array([0, 0, 0, 15.0, 0, 0, 0, 0, 0.0])
    command = np.array([800.0, 0.06])
    horizon = 1.0

    def run(dt):
        return integrators.simulate(
            enhanced.derivatives_packed, x0, np.tile(command, (round(horizon / dt), 1)), pk, dt
        )[-1]

    reference = run(horizon / 1024)
    errors = [np.linalg.norm(run(horizon / n) - reference) for n in (16, 32, 64)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.7), orders


def test_semi_implicit_euler_is_first_order_and_consistent():
    pk = dynamic.pack(SEDAN)
    x0 = np.array([0, 0, 0, 15.0, 0, 0.0])
    command = np.array([500.0, 0.04])
    reference = integrators.simulate(
        dynamic.derivatives_packed, x0, np.tile(command, (4000, 1)), pk, 1.0 / 4000
    )[-1]
    errors = []
    for n in (100, 200):
        x = x0.copy()
        for _ in range(n):
            x = integrators.semi_implicit_euler_step(
                dynamic.derivatives_packed, x, command, pk, 1.0 / n, 3
            )
        errors.append(np.linalg.norm(x - reference))
    assert 1.6 < errors[0] / errors[1] < 2.5


def test_kinematic_inverse_recovers_the_inputs():
    p = SEDAN
    pk = kinematic.pack(p)
    rng = np.random.default_rng(4)
    state = np.array([0.0, 0.0, 0.3, 4.0])
    for _ in range(50):
        command = np.array([rng.uniform(-1, 1), rng.uniform(-0.4, 0.4)])
        rates = kinematic.derivatives_packed(state, command, pk)
        speed, steer = kinematic.inverse(rates[0], rates[1], rates[2], state[2], p)
        assert speed == pytest.approx(state[3]) and steer == pytest.approx(command[1])
        state = integrators.rk4_step(kinematic.derivatives_packed, state, command, pk, 0.05)
        state[3] = max(state[3], 0.5)


def test_single_track_low_speed_switch():
    p = SEDAN
    # below the switch: the kinematic relations, no division by the speed
    state = np.array([0, 0, 0.1, 0.0, 0, 0, 0.0])
    rates = single_track.derivatives(state, [0.2, 1.0], p)
    assert np.all(np.isfinite(rates))
    assert rates[single_track.YAW_RATE] == pytest.approx(
        1.0 * math.cos(math.atan(0.5 * math.tan(0.1))) * math.tan(0.1) / p.wheelbase
    )
    # above it: eq. (7) with neutral commands at zero steer keeps straight running
    rates = single_track.derivatives([0, 0, 0, 10.0, 0, 0, 0], [0.0, 0.0], p)
    assert rates[single_track.YAW_RATE] == 0.0 and rates[single_track.SLIP] == 0.0
    # steering-rate limit
    rates = single_track.derivatives([0, 0, 0, 10.0, 0, 0, 0], [50.0, 0.0], p)
    assert rates[single_track.STEER] == p.steer_rate_max


def test_single_track_matches_commonroad_linear_gains():
    """At a = 0 and beta = r = 0, eq. (7) gives dr/dt = mu m lf C_Sf g lr delta / (I L)."""
    p = params.load_preset("cr_bmw_320i")
    delta = 0.01
    rates = single_track.derivatives([0, 0, delta, 15.0, 0, 0, 0], [0.0, 0.0], p)
    c_sf = 21.92 / 1.0489
    expected = (
        p.mu
        * p.mass
        / (p.yaw_inertia * p.wheelbase)
        * p.cg_to_front
        * c_sf
        * GRAVITY
        * p.cg_to_rear
        * delta
    )
    assert rates[single_track.YAW_RATE] == pytest.approx(expected, rel=1e-9)


def test_low_speed_branch_of_planar_models_is_finite_and_kinematic():
    for speed in (0.0, 0.2, 0.49):
        rates = enhanced.derivatives([0, 0, 0, speed, 0.0, 0.0, 0, 0, 0.2], [100.0, 0.2], SEDAN)
        assert np.all(np.isfinite(rates))
        assert rates[5] == pytest.approx(
            speed * math.tan(0.2) / SEDAN.wheelbase / planar.LOW_SPEED_RELAXATION
        )


finite = st.floats(-50.0, 50.0, allow_nan=False)


@given(
    st.floats(0.0, 60.0),
    finite,
    st.floats(-5.0, 5.0),
    st.floats(-0.5, 0.5),
    st.floats(-2.0, 2.0),
    st.floats(-0.5, 0.5),
    st.floats(-5e4, 5e4),
    st.floats(-1.0, 1.0),
    st.sampled_from(["linear", "fiala", "pacejka", "dugoff"]),
)
def test_no_model_returns_nan_for_finite_inputs(
    v_x, v_y, yaw_rate, roll, roll_rate, steer, force, steer_cmd, tire
):
    config = ModelConfig(tire=tire)
    outs = [
        enhanced.derivatives(
            [1.0, 2.0, 0.3, v_x, v_y, yaw_rate, roll, roll_rate, steer],
            [force, steer_cmd],
            SEDAN,
            config,
        ),
        dynamic.derivatives([1.0, 2.0, 0.3, v_x, v_y, yaw_rate], [force, steer_cmd], SEDAN),
        kinematic.derivatives([1.0, 2.0, 0.3, v_x], [force / 1e4, steer], SEDAN),
        single_track.derivatives(
            [1.0, 2.0, steer, v_x, 0.3, yaw_rate, v_y / 100], [steer_cmd, force / 1e4], SEDAN
        ),
    ]
    for out in outs:
        assert np.all(np.isfinite(out))


def test_batch_api_equals_single_calls():
    rng = np.random.default_rng(0)
    states = np.column_stack(
        [np.zeros((64, 3)), rng.uniform(1, 30, 64), rng.uniform(-1, 1, (64, 2)), np.zeros((64, 3))]
    )
    commands = np.column_stack([rng.uniform(-5e3, 5e3, 64), rng.uniform(-0.3, 0.3, 64)])
    pk = enhanced.pack(SEDAN)
    batch = integrators.batch_derivatives(enhanced.derivatives_packed, states, commands, pk)
    for i in range(64):
        np.testing.assert_array_equal(
            batch[i], enhanced.derivatives_packed(states[i], commands[i], pk)
        )
    stepped = integrators.batch_rk4(enhanced.derivatives_packed, states, commands, pk, 0.004)
    np.testing.assert_array_equal(
        stepped[5],
        integrators.rk4_step(enhanced.derivatives_packed, states[5], commands[5], pk, 0.004),
    )


@pytest.mark.parametrize("tire", ["linear", "fiala", "pacejka", "dugoff"])
def test_response_jacobian_matches_finite_differences(tire):
    config = ModelConfig(tire=tire, steering_lag=False)
    pk = enhanced.pack(SEDAN, config)
    state = np.array([0, 0, 0, 12.0, 0.4, 0.3, 0.02, 0.05, 0.0])
    for force, steer in ((1500.0, 0.03), (-2500.0, -0.05), (800.0, 0.12)):
        base = enhanced.response_packed(state, force, steer, pk)
        h_f, h_s = 1e-2, 1e-7
        d_f = (
            enhanced.response_packed(state, force + h_f, steer, pk)[:3]
            - enhanced.response_packed(state, force - h_f, steer, pk)[:3]
        ) / (2 * h_f)
        d_s = (
            enhanced.response_packed(state, force, steer + h_s, pk)[:3]
            - enhanced.response_packed(state, force, steer - h_s, pk)[:3]
        ) / (2 * h_s)
        exact_f = base[[planar.R_DVX_DF, planar.R_DVY_DF, planar.R_DR_DF]]
        exact_s = base[[planar.R_DVX_DSTEER, planar.R_DVY_DSTEER, planar.R_DR_DSTEER]]
        np.testing.assert_allclose(exact_f, d_f, rtol=1e-5, atol=1e-9)
        np.testing.assert_allclose(exact_s, d_s, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("tire", ["linear", "fiala", "pacejka", "dugoff"])
@pytest.mark.parametrize("drive_force", [-9000.0, 0.0, 2500.0, 12000.0])
def test_equal_sides_shortcut_equals_the_two_tire_sum(tire, drive_force):
    """With no side transfer an axle is evaluated as one tire (homogeneity); a
    vanishing transfer goes through the per-tire sum and must agree, partials
    included."""
    p = enhanced.pack(SEDAN, ModelConfig(tire=tire))
    for steer in (-0.3, 0.02, 0.12):
        shortcut = planar.planar_forces(12.0, 0.3, 0.2, drive_force, steer, 0.0, p)
        summed = planar.planar_forces(12.0, 0.3, 0.2, drive_force, steer, 1e-9, p)
        np.testing.assert_allclose(shortcut, summed, rtol=1e-9, atol=1e-9)


# Issue 12, finding 7: the Python wrappers of the compiled kernels check what they are given
# (a wrong-length state used to be read out of bounds and return garbage like 1.6e-322).
from forceinv import errors  # noqa: E402
from forceinv.vehicle import kinematic_body  # noqa: E402

WRAPPED = [kinematic, kinematic_body, single_track, dynamic, enhanced]


@pytest.mark.parametrize("model", WRAPPED, ids=lambda m: m.__name__.rsplit(".", 1)[-1])
@pytest.mark.parametrize("which", ["short_state", "long_state", "short_command", "long_command",
                                   "matrix_state"])
def test_derivatives_reject_a_wrong_length_state_or_command(model, which):
    state = np.zeros(len(model.STATE))
    command = np.zeros(len(model.COMMAND))
    if which == "short_state":
        state = state[:1]
    elif which == "long_state":
        state = np.zeros(len(model.STATE) + 1)
    elif which == "short_command":
        command = command[:1]
    elif which == "long_command":
        command = np.zeros(3)
    else:
        state = np.zeros((2, len(model.STATE)))
    kind, names = (("state", model.STATE) if "state" in which else ("command", model.COMMAND))
    with pytest.raises(errors.ModelInputError) as info:
        model.derivatives(state, command, SEDAN)
    message = str(info.value)
    assert "\n" not in message
    assert f"{kind} must have {len(names)} entries" in message
    assert ", ".join(names) in message


@pytest.mark.parametrize("model", WRAPPED, ids=lambda m: m.__name__.rsplit(".", 1)[-1])
def test_derivatives_reject_a_non_finite_or_non_numeric_state(model):
    state = np.zeros(len(model.STATE))
    state[-1] = np.nan
    with pytest.raises(errors.ModelInputError, match="state must be finite"):
        model.derivatives(state, np.zeros(len(model.COMMAND)), SEDAN)
    with pytest.raises(errors.ModelInputError, match="command must be finite"):
        model.derivatives(np.zeros(len(model.STATE)), [np.inf, 0.0], SEDAN)
    with pytest.raises(errors.ModelInputError, match="state must be numbers"):
        model.derivatives(["a"] * len(model.STATE), np.zeros(len(model.COMMAND)), SEDAN)


@pytest.mark.parametrize("model", WRAPPED, ids=lambda m: m.__name__.rsplit(".", 1)[-1])
def test_derivatives_reject_a_bad_packed_parameter_vector(model):
    state, command = np.zeros(len(model.STATE)), np.zeros(len(model.COMMAND))
    with pytest.raises(errors.ParameterError, match="shape"):
        model.derivatives(state, command, np.zeros(3))
    with pytest.raises(errors.ParameterError, match="finite"):
        model.derivatives(state, command, np.full(model.pack(SEDAN).shape, np.nan))
    bad = model.pack(SEDAN).copy()
    bad[0] = -1.0  # the mass
    with pytest.raises(errors.ParameterError, match="mass"):
        model.derivatives(state, command, bad)


def test_kinematic_inverse_rejects_non_finite_rates():
    with pytest.raises(errors.ModelInputError, match="yaw_rate"):
        kinematic.inverse(1.0, 0.0, math.nan, 0.0, SEDAN)
