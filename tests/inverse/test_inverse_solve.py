"""solve(): inverse of forward, the ten rules, feasibility flags, box, warm start, low speed."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forceinv.inverse import (
    METHODS,
    REASONS,
    InverseResult,
    Target,
    forward_target,
    initial_input,
    input_box,
    residual,
    solve,
)
from forceinv.vehicle import dynamic, enhanced, kinematic_body
from forceinv.vehicle.parameter_vector import N_PARAMS, ModelConfig

from .conftest import ENHANCED_CONFIGS, FREE_YAW, SEDAN, dynamic_state, enhanced_state

GRIP = SEDAN.mu * SEDAN.mass * 9.81


def _check_sane(result: InverseResult, p_low, p_high, max_iter):
    assert isinstance(result, InverseResult)
    assert result.reason in REASONS
    assert np.all(np.isfinite(result.u)) and np.all(np.isfinite(result.residual))
    assert math.isfinite(result.residual_norm) and math.isfinite(result.friction_usage)
    assert np.all(result.u >= p_low) and np.all(result.u <= p_high)
    assert 0 <= result.iterations <= max_iter
    assert result.converged == (result.reason == "converged")


# Inputs on the rising part of the tire curves (a unique inverse there) at a moderate state.
inputs = st.tuples(st.floats(5.0, 30.0), st.floats(-0.3, 0.3), st.floats(-0.2, 0.2),
                   st.floats(-0.35, 0.35), st.floats(-0.6, 0.6))


def _case(which, v_x, v_y, yaw_rate, force_share, steer_share):
    if which == "dynamic":
        model, p = dynamic, dynamic.pack(SEDAN)
        state = dynamic_state(v_x, v_y, yaw_rate)
    else:
        model, p = enhanced, enhanced.pack(SEDAN, ENHANCED_CONFIGS[which])
        state = enhanced_state(v_x, v_y, yaw_rate, roll=0.01, roll_rate=0.02)
    # Keep the front slip well below the Fiala saturation slip of ~0.14 rad.
    flow = math.atan2(v_y + SEDAN.cg_to_front * yaw_rate, v_x)
    steer = float(np.clip(flow + 0.1 * steer_share, -SEDAN.steer_max, SEDAN.steer_max))
    return model, p, state, (force_share * GRIP, steer)


@settings(max_examples=40)
@given(inputs, st.sampled_from(["dynamic", "pacejka_all", "fiala_off"]))
def test_inverse_of_forward_is_the_identity(values, which):
    v_x, v_y, yaw_rate, force_share, steer_share = values
    model, p, state, u_true = _case(which, v_x, v_y, yaw_rate, force_share, steer_share)
    if forward_target(model, p, state, u_true) is None:  # pragma: no cover
        return
    # The rear axle must not be saturated either (else F_in has several solutions).
    response = model.response_packed(state, *u_true, p)
    if abs(response[15]) > 0.1 or abs(response[16]) > 0.1:
        return
    target = forward_target(model, p, state, u_true)
    # Default W = diag(1, 1, 0.2): all three channels; a tight tol to compare the inputs.
    result = solve(model, p, state, target, tol=1e-10)
    assert result.converged, result
    assert result.residual_norm <= 1e-10
    assert result.u[0] == pytest.approx(u_true[0], rel=1e-7, abs=1e-4)  # N
    assert result.u[1] == pytest.approx(u_true[1], rel=1e-7, abs=1e-10)  # rad
    assert result.feasible and result.friction_ellipse_ok and result.ellipse_violations == 0
    # ... and the forward map of the solution reproduces the demand.
    again = forward_target(model, p, state, result.u)
    np.testing.assert_allclose(again.as_array(), target.as_array(), atol=1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_reduces_the_residual(method, p_dynamic):
    state = dynamic_state(10.0, 0.1, 0.1)
    target = Target(1.5, 3.0, 0.0)
    start = (0.0, 0.0)  # a poor start point, the same for every rule
    initial = np.linalg.norm(residual(dynamic, p_dynamic, state, target, start)[:2])
    result = solve(dynamic, p_dynamic, state, target, method=method, u0=start, max_iter=200,
                   weights=FREE_YAW)
    low, high = input_box(dynamic, p_dynamic)
    _check_sane(result, low, high, 200)
    assert result.residual_norm < 0.5 * initial
    if method in ("lm_scaled", "newton", "broyden", "secant"):
        assert result.converged and result.iterations <= 20
    if method == "lm_plain":  # converges, but slowly: no input scaling
        assert result.converged


def test_default_lm_converges_in_few_iterations_and_agrees_with_scipy(p_dynamic):
    from scipy.optimize import least_squares

    state = dynamic_state(7.0)
    low, high = input_box(dynamic, p_dynamic)
    scale = np.array([SEDAN.mass * 9.81, 0.3])
    rng = np.random.default_rng(3)
    for a_x, a_y in rng.uniform(-3.0, 3.0, size=(8, 2)):
        target = Target(a_x, a_y, 0.0)
        result = solve(dynamic, p_dynamic, state, target, weights=FREE_YAW)
        assert result.converged and result.iterations <= 4

        def fun(z):
            return residual(dynamic, p_dynamic, state, target, z * scale)[:2]  # noqa: B023

        u0 = initial_input(dynamic, p_dynamic, state, target, weights=FREE_YAW)
        fit = least_squares(fun, u0 / scale, bounds=(low / scale, high / scale), xtol=1e-14,
                            ftol=1e-14, gtol=1e-14)
        np.testing.assert_allclose(result.u, fit.x * scale, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("target,reasons", [
    (Target(12.0, 0.0, 0.0), ("saturated", "unreachable")),   # beyond mu g
    (Target(0.0, -9.0, 0.0), ("saturated", "unreachable")),   # front axle cannot do it alone
    (Target(-8.0, 6.0, 0.0), ("saturated", "unreachable")),
])
@pytest.mark.parametrize("method", ["lm_scaled", "newton", "adam"])
def test_unreachable_demand_is_flagged_inside_the_box(target, reasons, method, p_dynamic):
    state = dynamic_state(7.0)
    result = solve(dynamic, p_dynamic, state, target, method=method, weights=FREE_YAW)
    low, high = input_box(dynamic, p_dynamic)
    _check_sane(result, low, high, 50)
    assert not result.converged and not result.residual_ok and not result.feasible
    assert result.reason in reasons + ("iteration_limit",)
    if method == "lm_scaled":
        assert result.reason in reasons
    assert result.force_ok and result.steer_ok
    assert result.residual_norm > 0.1


def test_box_bounded_best_point_is_unreachable(p_dynamic):
    # Hard braking plus a left turn at speed: the best point sits on the force bound.
    result = solve(dynamic, p_dynamic, dynamic_state(7.0), Target(-20.0, 0.0, 0.0),
                   weights=FREE_YAW)
    assert result.reason == "unreachable"
    assert result.u[0] == pytest.approx(-GRIP)
    # The thesis' check (b): |F_in| <= mu m g holds, the residual check (a) fails.
    assert result.force_ok and not result.residual_ok


def test_accel_limits_shrink_the_force_box(p_dynamic):
    result = solve(dynamic, p_dynamic, dynamic_state(7.0), Target(6.0, 0.0, 0.0),
                   weights=FREE_YAW, accel_limits=True)
    assert result.u[0] == pytest.approx(SEDAN.accel_max * SEDAN.mass)
    assert result.reason == "unreachable"
    # A start outside the box is projected into it.
    result = solve(dynamic, p_dynamic, dynamic_state(7.0), Target(1.0, 0.0, 0.0),
                   u0=(1e6, 0.0), weights=FREE_YAW)
    assert result.converged and abs(result.u[1]) < 0.05


def test_warm_start_reduces_iterations_along_a_smooth_sequence(p_enhanced):
    """Starting from the previous solution beats starting from rest (sec. 5.1).

    The tire-law guess inverts the Magic Formula itself, so on smooth
    achievable sequences it is as good a start as the previous solution
    (often better: it already accounts for the new state); the thesis'
    point - a start near the solution saves iterations - is checked against
    a start that knows nothing, the car at rest (u0 = 0).
    """
    times = np.linspace(0.0, 4.0, 80)
    rest_iterations = warm_iterations = guess_iterations = 0
    previous = None
    for t in times:
        state = enhanced_state(15.0 + t, 0.05 * math.sin(t), 0.2 * math.sin(t))
        target = Target(0.8 * math.cos(t), 4.0 * math.sin(t), 0.0)
        guess = solve(enhanced, p_enhanced, state, target, weights=FREE_YAW)
        rest = solve(enhanced, p_enhanced, state, target, weights=FREE_YAW, u0=(0.0, 0.0))
        warm = solve(enhanced, p_enhanced, state, target, weights=FREE_YAW,
                     u0=previous if previous is not None else (0.0, 0.0))
        assert guess.converged and rest.converged and warm.converged
        np.testing.assert_allclose(warm.u, guess.u, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(rest.u, guess.u, rtol=1e-5, atol=1e-5)
        rest_iterations += rest.iterations
        warm_iterations += warm.iterations
        guess_iterations += guess.iterations
        previous = warm.u.copy()
    assert warm_iterations < rest_iterations
    # the guess needs about one iteration per demand on this sequence
    assert guess_iterations <= 1.5 * len(times)


@pytest.mark.parametrize("v_x", [0.3, 0.0, -2.0])
def test_low_speed_is_declined(v_x, p_dynamic):
    state = dynamic_state(v_x)
    result = solve(dynamic, p_dynamic, state, Target(1.0, 1.0, 0.0))
    assert result.reason == "low_speed" and not result.converged
    np.testing.assert_array_equal(result.u, [0.0, 0.0])
    assert result.iterations == 0 and math.isfinite(result.residual_norm)
    result = solve(dynamic, p_dynamic, state, Target(1.0, 1.0, 0.0), u0=(500.0, 9.0))
    assert result.reason == "low_speed"
    np.testing.assert_allclose(result.u, [500.0, SEDAN.steer_max])


@pytest.mark.parametrize("method", METHODS)
def test_iteration_budget_is_respected(method, p_dynamic):
    result = solve(dynamic, p_dynamic, dynamic_state(7.0), Target(5.0, 7.0, 3.0), method=method,
                   u0=(0.0, 0.0), max_iter=3)
    assert result.iterations <= 3
    low, high = input_box(dynamic, p_dynamic)
    _check_sane(result, low, high, 3)


@settings(max_examples=60)
@given(st.floats(-5.0, 60.0), st.floats(-5.0, 5.0), st.floats(-2.0, 2.0),
       st.floats(-50.0, 50.0), st.floats(-50.0, 50.0), st.floats(-50.0, 50.0),
       st.sampled_from(METHODS), st.sampled_from(["dynamic", "enhanced", "linear"]))
def test_never_nan_never_out_of_the_box(v_x, v_y, yaw_rate, a_x, a_y, yaw_accel, method, which):
    if which == "dynamic":
        model, p, state = dynamic, dynamic.pack(SEDAN), dynamic_state(v_x, v_y, yaw_rate)
    else:
        config = ModelConfig() if which == "enhanced" else ModelConfig.all_off("linear")
        model, p = enhanced, enhanced.pack(SEDAN, config)
        state = enhanced_state(v_x, v_y, yaw_rate, roll=0.05, roll_rate=-0.3)
    result = solve(model, p, state, Target(a_x, a_y, yaw_accel), method=method, max_iter=30)
    low, high = input_box(model, p)
    _check_sane(result, low, high, 30)


def test_friction_ellipse_violation_is_reported_for_the_linear_tire():
    p = enhanced.pack(SEDAN, ModelConfig.all_off("linear"))
    # A linear tire never saturates: a big lateral demand is met beyond mu F_z.
    result = solve(enhanced, p, enhanced_state(20.0), Target(0.0, 12.0, 0.0), weights=FREE_YAW)
    assert result.converged and result.residual_ok
    assert not result.friction_ellipse_ok and result.friction_usage > 1.0
    assert result.ellipse_violations >= 1 and not result.feasible
    # The Fiala model keeps every accepted step inside the ellipse.
    result = solve(dynamic, dynamic.pack(SEDAN), dynamic_state(20.0), Target(0.0, 12.0, 0.0),
                   weights=FREE_YAW)
    assert result.friction_ellipse_ok and result.ellipse_violations == 0


def test_three_channel_thesis_form_trades_the_yaw_channel(p_dynamic):
    # Straight running: the rear axle has no slip, so a lateral demand with zero yaw
    # acceleration cannot be met exactly; W = diag(1, 1, 0.2) finds the compromise (a
    # stationary point with the tires short of their limit: "stalled").
    result = solve(dynamic, p_dynamic, dynamic_state(7.0), Target(0.0, 2.0, 0.0))
    assert not result.converged and result.reason == "stalled"
    free = solve(dynamic, p_dynamic, dynamic_state(7.0), Target(0.0, 2.0, 0.0),
                 weights=FREE_YAW)
    assert free.converged
    assert abs(result.residual[1]) > abs(free.residual[1])
    assert abs(result.residual[2]) < abs(free.residual[2])


def test_kinematic_body_model_inverts():
    p = kinematic_body.pack(SEDAN, friction_limited=True)
    state = dynamic_state(8.0, 0.0, 0.1)
    target = forward_target(kinematic_body, p, state, (1200.0, 0.06))
    result = solve(kinematic_body, p, state, target)
    assert result.converged
    np.testing.assert_allclose(result.u, [1200.0, 0.06], rtol=1e-6)


def test_options_as_arrays_give_the_same_result(p_dynamic):
    state, target = dynamic_state(9.0), (1.0, 2.0, 0.5)
    reference = solve(dynamic, p_dynamic, state, target)
    for weights in (np.array([1.0, 1.0, 0.2]), [1, 1, 0.2], np.diag([1.0, 1.0, 0.2])):
        again = solve(dynamic, p_dynamic, state, target, weights=weights,
                      scale=np.array([SEDAN.mass * 9.81, 0.3]))
        np.testing.assert_array_equal(again.u, reference.u)


def test_params_as_dataclass_and_model_by_name(sedan):
    result = solve("dynamic", sedan, dynamic_state(9.0), [1.0, 2.0, 0.0], weights=FREE_YAW)
    assert result.converged
    packed = solve(dynamic, dynamic.pack(sedan), dynamic_state(9.0), (1.0, 2.0, 0.0),
                   weights=FREE_YAW)
    np.testing.assert_array_equal(result.u, packed.u)


@pytest.mark.parametrize("kwargs,match", [
    ({"method": "gradient"}, "unknown inverse method"),
    ({"max_iter": -1}, "max_iter"),
    ({"tol": 0.0}, "tol"),
    ({"weights": (1.0, 1.0)}, "weights"),
    ({"scale": (1.0, -1.0)}, "scale"),
    ({"u0": (math.nan, 0.0)}, "finite"),
    ({"u0": (1.0,)}, "u0"),
    ({"target": (math.inf, 0.0, 0.0)}, "finite"),
    ({"target": (1.0, 2.0)}, "3 values"),
    ({"state": [0, 0, 0, math.nan, 0, 0]}, "finite"),
    ({"state": [0, 0, 0, 7.0]}, "6 entries"),
])
def test_bad_input_gives_a_clear_error(kwargs, match, p_dynamic):
    call = {"state": dynamic_state(7.0), "target": (1.0, 1.0, 0.0), **kwargs}
    state, target = call.pop("state"), call.pop("target")
    with pytest.raises(ValueError, match=match):
        solve(dynamic, p_dynamic, state, target, **call)


def _bench_demands(n, seed, radius):
    """The demand disc of ``forceinv bench solvers`` (uniform over radius x mu g)."""
    rng = np.random.default_rng(seed)
    magnitude = radius * SEDAN.mu * 9.81 * np.sqrt(rng.uniform(0.0, 1.0, n))
    angle = rng.uniform(-math.pi, math.pi, n)
    return magnitude * np.cos(angle), magnitude * np.sin(angle)


def test_lm_scaled_solves_the_demand_behind_the_force_kink(p_enhanced):
    """``bench solvers --n 600 --seed 11``, demand 473 (a_x -4.84, a_y -5.65 m/s^2, achievable:
    scipy and newton reach residual 1e-11 at F_in = -13153 N, delta = -0.260 rad).  LM used to
    crawl along the friction-circle kink of the braking force and stop "saturated" at
    delta = -0.30 rad with residual 0.34; after a stationary stop above tol lm_scaled now
    probes past the kink and restarts across the front tire's peak, and reaches the
    solution."""
    a_x, a_y = _bench_demands(600, 11, 1.25)
    state = enhanced_state(7.0)
    target = Target(float(a_x[473]), float(a_y[473]), 0.0)
    assert target.a_x == pytest.approx(-4.8358, abs=1e-3)
    result = solve(enhanced, p_enhanced, state, target, max_iter=200, weights=FREE_YAW)
    assert result.converged, result
    assert result.u[0] == pytest.approx(-13152.95, abs=0.1)
    assert result.u[1] == pytest.approx(-0.260091, abs=1e-5)


def test_lm_scaled_compromise_is_no_worse_than_scipy(p_enhanced):
    """On unachievable demands (beyond the friction limit) the best compromise of lm_scaled
    is within 0.1 % of scipy's bounded trust-region least squares from the same start, on a
    fixed sample of the bench's demand disc (the two may end in different local minima:
    the test asserts the share, as the bench reports it)."""
    from scipy.optimize import least_squares

    from forceinv.inverse import input_box, input_scale

    a_x, a_y = _bench_demands(120, 7, 1.25)
    state = enhanced_state(7.0)
    low, high = input_box(enhanced, p_enhanced)
    scale = input_scale(enhanced, p_enhanced)
    no_worse = compared = 0
    for x, y in zip(a_x, a_y, strict=True):
        target = Target(float(x), float(y), 0.0)
        result = solve(enhanced, p_enhanced, state, target, max_iter=200, weights=FREE_YAW)
        if result.converged:
            continue

        def fun(z, target=target):
            return residual(enhanced, p_enhanced, state, target, z * scale)[:2]

        u0 = initial_input(enhanced, p_enhanced, state, target, weights=FREE_YAW)
        fit = least_squares(fun, np.clip(u0 / scale, low / scale, high / scale),
                            bounds=(low / scale, high / scale), xtol=1e-12, ftol=1e-12,
                            gtol=1e-12, max_nfev=200)
        scipy_norm = float(np.linalg.norm(fit.fun))
        compared += 1
        no_worse += result.residual_norm <= scipy_norm * (1.0 + 1e-3) + 1e-6
    assert compared >= 40
    assert no_worse >= 0.97 * compared, (no_worse, compared)


def test_existing_reason_codes_keep_their_numbers_and_stalled_is_appended():
    assert REASONS[:6] == ("converged", "saturated", "unreachable", "low_speed",
                           "iteration_limit", "singular")
    assert REASONS[6:] == ("stalled",)


def test_compromise_below_the_friction_limit_is_stalled_not_saturated(p_dynamic):
    """The three-channel thesis form at straight running (W = diag(1, 1, 0.2)): the lateral
    demand of 2 m/s^2 with zero yaw acceleration has no exact solution, and the least-squares
    compromise is a stationary point with the tires far from their limit. It used to be
    labelled "saturated" ("tires at their force limit") at friction usage 0.41."""
    from forceinv.inverse.result import SATURATION_USAGE

    result = solve(dynamic, p_dynamic, dynamic_state(7.0), Target(0.0, 2.0, 0.0))
    assert result.friction_usage < 0.5 < SATURATION_USAGE
    assert not result.converged and result.reason == "stalled"
    low, high = input_box(dynamic, p_dynamic)
    assert np.all(result.u > low) and np.all(result.u < high)


@pytest.mark.parametrize("method", ["lm_scaled", "newton", "newton_plain", "adam"])
@pytest.mark.parametrize("yaw_weight", [0.0, 0.2])
def test_stall_labels_follow_the_friction_usage(method, yaw_weight, p_enhanced):
    """On the bench's demand disc every stationary stop inside the box is "saturated" when
    an axle is at its friction limit (usage >= SATURATION_USAGE) and "stalled" otherwise."""
    from forceinv.inverse import Solver
    from forceinv.inverse.result import SATURATION_USAGE

    a_x, a_y = _bench_demands(120, 11, 1.25)
    solver = Solver(enhanced, p_enhanced, method, max_iter=200, weights=(1.0, 1.0, yaw_weight))
    batch = solver.solve_batch(enhanced_state(7.0),
                               np.column_stack([a_x, a_y, np.zeros_like(a_x)]))
    reasons, usage = batch.reasons, batch.friction_usage
    low, high = input_box(enhanced, p_enhanced)
    width = high - low
    inside = np.all((batch.u > low + 1e-9 * width) & (batch.u < high - 1e-9 * width), axis=1)
    assert np.all(usage[reasons == "saturated"] >= SATURATION_USAGE)
    assert np.all(inside[reasons == "saturated"])
    assert np.all(usage[reasons == "stalled"] < SATURATION_USAGE)
    assert np.all(inside[reasons == "stalled"])
    assert np.all(~inside[reasons == "unreachable"])


@pytest.mark.parametrize("target", [(1e200, 0.0, 0.0), (1e160, -1e160, 0.0), (0.0, 0.0, 1e300)])
@pytest.mark.parametrize("v_x", [7.0, 0.2])  # solved, and declined at low speed
def test_overflowing_residual_is_reported_as_it_is(target, v_x, p_dynamic):
    """A demand so large that the cost 0.5 sum w rho^2 overflows: the reported residual is
    the residual at the returned point (it used to read [0, 0, 0] with a norm of 1e300),
    and residual_norm is its weighted norm."""
    state = dynamic_state(v_x)
    result = solve(dynamic, p_dynamic, state, target)
    expected = residual(dynamic, p_dynamic, state, Target(*target), result.u)
    np.testing.assert_allclose(result.residual, expected, rtol=1e-12)
    weights = np.array([1.0, 1.0, 0.2])  # the default W
    scaled = np.sqrt(weights) * expected
    largest = np.max(np.abs(scaled))
    norm = largest * math.sqrt(np.sum((scaled / largest) ** 2))
    assert result.residual_norm == pytest.approx(norm, rel=1e-12)
    assert math.isfinite(result.friction_usage) and not result.feasible


def _packed_with(index, value):
    p = dynamic.pack(SEDAN).copy()
    p[index] = value
    return p


# Issue 12, finding 8: a packed parameter vector is validated once, when a solver is built
# (all-NaN parameters used to give u = NaN, all-zero ones a ZeroDivisionError).
@pytest.mark.parametrize("params,match", [
    (np.full(N_PARAMS, math.nan), "must be finite"),
    (np.zeros(N_PARAMS), "mass"),
    (np.zeros(N_PARAMS - 1), "shape"),
    (np.zeros(N_PARAMS, dtype=np.float32), "float64"),
    (_packed_with(0, -1500.0), "mass=-1500.0"),
    (_packed_with(1, 1e-12), "yaw_inertia"),
    (_packed_with(8, 5.0), "mu=5.0"),
    (_packed_with(5, 0.0), "wheelbase"),
    (_packed_with(28, 7.0), "tire model"),
], ids=["nan", "zeros", "short", "float32", "negative_mass", "tiny_inertia", "mu", "wheelbase",
        "tire_code"])
def test_a_bad_packed_parameter_vector_is_a_parameter_error(params, match):
    from forceinv.errors import ParameterError
    from forceinv.inverse import Solver

    state = dynamic_state(7.0)
    with pytest.raises(ParameterError, match=match):
        solve(dynamic, params, state, (1.0, 1.0, 0.0))
    with pytest.raises(ParameterError, match=match):
        solve(dynamic, params, state, (1.0, 1.0, 0.0), method="newton")  # a fresh memo key
    with pytest.raises(ParameterError, match=match):
        Solver(dynamic, params)


def test_a_valid_packed_vector_still_solves(p_dynamic):
    result = solve(dynamic, p_dynamic, dynamic_state(7.0), (1.0, 1.0, 0.0), weights=FREE_YAW)
    assert result.converged and np.all(np.isfinite(result.u))


def test_lm_scaled_slides_along_the_drive_force_kink(p_enhanced):
    """Demands of the bench disc (2000 demands, seed 0) whose best compromise lies on the
    line where the front axle's drive force reaches its friction-circle limit (eq. 19-20):
    the cost has a kink there that LM's one-sided model could only crawl along (it stopped
    0.1-0.5 % short of scipy's compromise).  The kink-sliding steps reach scipy's
    compromise, on the friction circle, without more than a few extra iterations."""
    from scipy.optimize import least_squares

    from forceinv.inverse import Solver, input_box, input_scale
    from forceinv.inverse.methods import KINK_USAGE

    a_x, a_y = _bench_demands(2000, 0, 1.25)
    state = enhanced_state(7.0)
    low, high = input_box(enhanced, p_enhanced)
    scale = input_scale(enhanced, p_enhanced)
    solver = Solver(enhanced, p_enhanced, max_iter=200, weights=FREE_YAW)
    for k in (206, 415, 475, 605, 731, 794, 815, 1280, 1633, 1670, 1681, 1850, 1867):
        target = Target(float(a_x[k]), float(a_y[k]), 0.0)
        result = solver.solve(state, target)

        def fun(z, target=target):
            return residual(enhanced, p_enhanced, state, target, z * scale)[:2]

        u0 = initial_input(enhanced, p_enhanced, state, target, weights=FREE_YAW)
        fit = least_squares(fun, np.clip(u0 / scale, low / scale, high / scale),
                            bounds=(low / scale, high / scale), xtol=1e-12, ftol=1e-12,
                            gtol=1e-12, max_nfev=200)
        scipy_norm = float(np.linalg.norm(fit.fun))
        assert result.reason == "saturated" and result.friction_usage >= KINK_USAGE - 1e-3
        assert result.residual_norm <= scipy_norm * (1.0 + 1e-3), (k, result, scipy_norm)
        assert result.iterations <= 40
