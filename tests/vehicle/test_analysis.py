"""The thesis' analyses: linearisation (eq. 3-4), controllability (eq. 5), slip (eq. 53-56)."""

from __future__ import annotations

import inspect
import math
import re

import numpy as np
import pytest

from forceinv.errors import ModelInputError
from forceinv.params import load_preset
from forceinv.planning.steady_state import steady_state
from forceinv.vehicle import analysis, dynamic, kinematic, planar
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.integrators import simulate

SEDAN = load_preset("thesis_sedan")
F1TENTH = load_preset("f1tenth")


def _relative_error(actual, expected):
    scale = max(float(np.max(np.abs(expected))), 1e-12)
    return float(np.max(np.abs(np.asarray(actual) - np.asarray(expected)))) / scale


# ----------------------------------------------------------------------------- linearisation
def test_kinematic_jacobians_are_eq_4():
    yaw, v, steer = 0.7, 12.0, 0.1
    L = SEDAN.wheelbase
    A, B = analysis.kinematic_linearization(SEDAN, [3.0, -2.0, yaw, v], [0.5, steer])
    expected_a = np.array([[0, 0, -v * math.sin(yaw), math.cos(yaw)],
                           [0, 0, v * math.cos(yaw), math.sin(yaw)],
                           [0, 0, 0, math.tan(steer) / L],
                           [0, 0, 0, 0]])
    # columns in our command order (accel, steer); the thesis writes (psi, a)
    expected_b = np.array([[0, 0], [0, 0], [0, v / (L * math.cos(steer) ** 2)], [1, 0]])
    np.testing.assert_allclose(A, expected_a, atol=1e-15)
    np.testing.assert_allclose(B, expected_b, atol=1e-15)


@pytest.mark.parametrize("car", [SEDAN, F1TENTH], ids=["sedan", "f1tenth"])
def test_kinematic_jacobians_match_central_differences(car):
    rng = np.random.default_rng(3)
    for _ in range(20):
        state = [rng.normal(0, 20), rng.normal(0, 20), rng.uniform(-math.pi, math.pi),
                 rng.uniform(-5, 40)]
        command = [rng.normal(0, 3), rng.uniform(-car.steer_max, car.steer_max)]
        A, B = analysis.kinematic_linearization(car, state, command)
        A_fd, B_fd = analysis.finite_difference_linearization(car, state, command)
        assert _relative_error(A, A_fd) < 1e-6
        assert _relative_error(B, B_fd) < 1e-6


def _steady_point(car, speed, steer):
    solved = steady_state("dynamic", car, speed, steer)
    assert solved.converged
    return ([0.0, 0.0, 0.3, speed, solved.lateral_velocity, solved.yaw_rate],
            [solved.drive_force, steer])


@pytest.mark.parametrize("car,speed,steer", [(SEDAN, 20.0, 0.02), (SEDAN, 8.0, -0.05),
                                             (F1TENTH, 4.0, 0.1), (F1TENTH, 0.3, 0.2)],
                         ids=["sedan_fast", "sedan_right", "f1tenth", "f1tenth_low_speed"])
def test_dynamic_exact_input_partials_match_central_differences(car, speed, steer):
    state, command = _steady_point(car, speed, steer)
    A, B = analysis.kinematic_linearization(car, state, command, "dynamic")
    A_fd, B_fd = analysis.finite_difference_linearization(car, state, command, "dynamic")
    assert _relative_error(B, B_fd) < 1e-6
    np.testing.assert_array_equal(A, A_fd)  # A is the central difference itself
    # the pose rows are the body-to-world rotation: d(x')/d(yaw) = -v_x sin(yaw) - v_y cos(yaw)
    yaw, v_x, v_y = state[2], state[3], state[4]
    assert A[dynamic.X, dynamic.YAW] == pytest.approx(-v_x * math.sin(yaw) - v_y * math.cos(yaw),
                                                      rel=1e-8)
    assert A[dynamic.YAW, dynamic.YAW_RATE] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("car", [SEDAN, F1TENTH], ids=["sedan", "f1tenth"])
def test_dynamic_linearisation_in_straight_running_is_the_linear_bicycle(car):
    """At v_y = r = steer = 0 the Fiala tires act with their cornering stiffness: the classic
    two-state bicycle (ISO signs) must appear in the v_y and yaw-rate rows."""
    v = 15.0
    A, B = analysis.kinematic_linearization(car, [0, 0, 0, v, 0, 0], [0.0, 0.0], "dynamic")
    c_f, c_r = car.tire.cornering_stiffness_front, car.tire.cornering_stiffness_rear
    m, iz, a, b = car.mass, car.yaw_inertia, car.cg_to_front, car.cg_to_rear
    lateral = A[np.ix_([dynamic.V_Y, dynamic.YAW_RATE], [dynamic.V_Y, dynamic.YAW_RATE])]
    theory = np.array([[-(c_f + c_r) / (m * v), -(a * c_f - b * c_r) / (m * v) - v],
                       [-(a * c_f - b * c_r) / (iz * v), -(a * a * c_f + b * b * c_r) / (iz * v)]])
    np.testing.assert_allclose(lateral, theory, rtol=1e-5)
    np.testing.assert_allclose(B[[dynamic.V_Y, dynamic.YAW_RATE], 1], [c_f / m, a * c_f / iz],
                               rtol=1e-9)
    # sign smoke test: a positive (left) steer accelerates v_y and the yaw rate positively
    assert B[dynamic.V_Y, 1] > 0 and B[dynamic.YAW_RATE, 1] > 0


def test_linearisation_refuses_bad_input():
    with pytest.raises(ModelInputError, match="unknown model 'enhanced'"):
        analysis.kinematic_linearization(SEDAN, [0, 0, 0, 1], [0, 0], "enhanced")
    with pytest.raises(ModelInputError, match="4 entries"):
        analysis.kinematic_linearization(SEDAN, [0, 0, 1], [0, 0])
    with pytest.raises(ModelInputError, match="finite"):
        analysis.kinematic_linearization(SEDAN, [0, 0, 0, math.nan], [0, 0])
    switch = SEDAN.kinematic_switch_speed
    with pytest.raises(ModelInputError, match="switch speed"):
        analysis.kinematic_linearization(SEDAN, [0, 0, 0, switch, 0, 0], [0, 0], "dynamic")
    with pytest.raises(ModelInputError, match="step"):
        analysis.finite_difference_linearization(SEDAN, [0, 0, 0, 1], [0, 0], step=0.0)


# ----------------------------------------------------------------------------- controllability
@pytest.mark.parametrize("yaw,steer", [(0.0, 0.0), (0.4, 0.1), (-2.0, -0.3)])
def test_kinematic_model_is_controllable_while_moving(yaw, steer):
    for v in (0.5, 5.0, 40.0, -3.0):
        A, B = analysis.kinematic_linearization(SEDAN, [0, 0, yaw, v], [0.0, steer])
        report = analysis.controllability(A, B, kinematic.STATE)
        assert report.full_rank and report.rank == 4
        assert report.lost_directions.shape == (0, 4)
        assert all(share == 0.0 for share in report.lost_share().values())


def test_kinematic_rank_drops_to_two_at_standstill_losing_heading_and_lateral_position():
    """Eq. (5) discussion: at v = 0 steering cannot move the pose."""
    A, B = analysis.kinematic_linearization(SEDAN, [0, 0, 0.0, 0.0], [0.0, 0.0])
    report = analysis.controllability(A, B, kinematic.STATE)
    assert report.rank == 2 and not report.full_rank
    share = report.lost_share()
    assert share["y"] == pytest.approx(1.0) and share["yaw"] == pytest.approx(1.0)
    assert share["x"] == pytest.approx(0.0, abs=1e-12) and share["v"] == pytest.approx(0.0)
    # at a heading the lost position direction is the one normal to it
    yaw = 0.6
    A, B = analysis.kinematic_linearization(SEDAN, [0, 0, yaw, 0.0], [0.0, 0.0])
    lost = analysis.controllability(A, B, kinematic.STATE).lost_directions
    normal = np.array([-math.sin(yaw), math.cos(yaw), 0.0, 0.0])
    assert np.linalg.norm(lost @ normal) == pytest.approx(1.0)  # inside the lost subspace


def test_kinematic_rank_loss_is_approached_continuously_as_speed_goes_to_zero():
    """The steer column v sec^2 / L fades with v: the raw singular values of heading and
    lateral position shrink in proportion to v; the rescaled test normalises the steer
    column, so there only the lateral direction (reached through A's v entries) fades."""
    raw, scaled = [], []
    for v in (1e-2, 1e-3, 1e-4):
        A, B = analysis.kinematic_linearization(SEDAN, [0, 0, 0.2, v], [0.0, 0.1])
        report = analysis.controllability(A, B)
        raw.append(report.singular_values[-2:])
        scaled.append(report.scaled_singular_values[-2:])
    for finer, coarser in zip(raw[1:], raw[:-1], strict=True):
        np.testing.assert_allclose(finer / coarser, [0.1, 0.1], rtol=1e-2)
    for finer, coarser in zip(scaled[1:], scaled[:-1], strict=True):
        np.testing.assert_allclose(finer / coarser, [1.0, 0.1], rtol=1e-2)


def test_controllability_of_small_known_systems():
    double_integrator = analysis.controllability([[0, 1], [0, 0]], [0, 1])
    assert double_integrator.rank == 2
    np.testing.assert_allclose(double_integrator.matrix, [[0, 1], [1, 0]])
    # a mode the input never reaches: x2' = -x2
    report = analysis.controllability([[0, 1, 0], [0, 0, 0], [0, 0, -1]], [[0], [1], [0]],
                                      ("p", "v", "q"))
    assert report.rank == 2
    assert report.lost_share() == pytest.approx({"p": 0.0, "v": 0.0, "q": 1.0})
    assert analysis.controllability(np.zeros((2, 2)), np.zeros((2, 1))).rank == 0


def test_rank_does_not_depend_on_time_or_input_units():
    """The dynamic model at walking pace: fast modes and newtons beside radians spread the raw
    singular values of C far beyond double precision, the rescaled test still finds all six,
    and the PBH test agrees (every eigenvalue's [lambda I - A, B] has full rank)."""
    state, command = _steady_point(SEDAN, 1.0, 0.02)
    A, B = analysis.kinematic_linearization(SEDAN, state, command, "dynamic")
    report = analysis.controllability(A, B, dynamic.STATE)
    assert report.rank == 6
    raw = report.singular_values
    assert raw[-1] / raw[0] < 1e-15  # numpy's default matrix_rank would drop directions
    for eigenvalue in np.linalg.eigvals(A):
        pbh = np.hstack([eigenvalue * np.eye(6) - A, B])
        values = np.linalg.svd(pbh, compute_uv=False)
        assert values[-1] > 1e-8 * values[0]
    scaled = analysis.controllability(A * 1e3, B * np.array([1e6, 1e-3]), dynamic.STATE)
    assert scaled.rank == 6
    np.testing.assert_allclose(scaled.scaled_singular_values, report.scaled_singular_values,
                               rtol=1e-6)


@pytest.mark.parametrize("car,speed", [(SEDAN, 20.0), (F1TENTH, 5.0)], ids=["sedan", "f1tenth"])
def test_dynamic_model_is_controllable_in_steady_cornering(car, speed):
    state, command = _steady_point(car, speed, 0.03)
    report = analysis.controllability(*analysis.kinematic_linearization(car, state, command,
                                                                        "dynamic"))
    assert report.full_rank


def test_dynamic_low_speed_branch_cannot_steer_the_kinematic_constraint():
    """Below the switch speed v_y and r relax to the kinematic bicycle's (v_y = b r): their
    mismatch v_y - b r decays on its own, one direction the inputs never reach."""
    state, command = _steady_point(F1TENTH, 0.3, 0.1)
    A, B = analysis.kinematic_linearization(F1TENTH, state, command, "dynamic")
    report = analysis.controllability(A, B, dynamic.STATE)
    assert report.rank == 5
    b = F1TENTH.cg_to_rear
    mismatch = np.zeros(6)
    mismatch[dynamic.V_Y], mismatch[dynamic.YAW_RATE] = 1.0, -b
    mismatch /= np.linalg.norm(mismatch)
    assert abs(float(report.lost_directions[0] @ mismatch)) == pytest.approx(1.0, abs=1e-9)


def test_controllability_refuses_bad_matrices():
    with pytest.raises(ModelInputError, match="square"):
        analysis.controllability(np.zeros((2, 3)), np.zeros((2, 1)))
    with pytest.raises(ModelInputError, match="B must be 2 x m"):
        analysis.controllability(np.zeros((2, 2)), np.zeros((3, 1)))
    with pytest.raises(ModelInputError, match="finite"):
        analysis.controllability([[math.inf, 0], [0, 0]], [1, 0])
    with pytest.raises(ModelInputError, match="rtol"):
        analysis.controllability(np.eye(2), [1, 0], rtol=1.0)
    with pytest.raises(ModelInputError, match="3 state names for 2 states"):
        analysis.controllability(np.eye(2), [1, 0], ("a", "b", "c"))
    with pytest.raises(ModelInputError, match="numeric"):
        analysis.controllability([["a", 0], [0, 0]], [1, 0])


# ----------------------------------------------------------------------------- slip relations
def _transient(car, speed, steer, dt, steps):
    """The dynamic model rolled forward (RK4) from straight running into a steer step."""
    p = dynamic.pack(car)
    start = np.array([0.0, 0.0, 0.0, speed, 0.0, 0.0])
    commands = np.tile([0.05 * car.mass, steer], (steps, 1))
    return simulate(dynamic.derivatives_packed, start, commands, p, dt), commands, p


def _forces_over_mass(state, command, p):
    """(a_x, a_y) from the tire forces (the planar response), independent of dv/dt."""
    response = dynamic.response_packed(state, command[0], command[1], p)
    steer = command[1]
    fx_body = (response[planar.R_FX_FRONT] * math.cos(steer)
               - response[planar.R_FY_FRONT] * math.sin(steer) + response[planar.R_FX_REAR]
               - planar.resistance_force(state[dynamic.V_X], p))
    return fx_body / p[pv.P_MASS], response[planar.R_LATERAL_ACCEL]


@pytest.mark.parametrize("car,speed,steer,dt", [(SEDAN, 15.0, 0.04, 1e-3),
                                                (F1TENTH, 4.0, -0.25, 2e-4)],
                         ids=["sedan_left", "f1tenth_right_nonlinear"])
def test_slip_relations_match_finite_differences_of_a_simulated_trajectory(car, speed, steer, dt):
    """0.6 s of a steer step; the small car's faster modes take the shorter step."""
    history, commands, p = _transient(car, speed, steer, dt, round(0.6 / dt))
    v_x, v_y = history[:, dynamic.V_X], history[:, dynamic.V_Y]
    beta = np.arctan2(v_y, v_x)
    course = history[:, dynamic.YAW] + beta
    beta_fd = (beta[2:] - beta[:-2]) / (2 * dt)
    course_fd = (course[2:] - course[:-2]) / (2 * dt)
    inner, held = history[1:-1], commands[1:]  # the states inside and the commands held there
    rates = np.array([dynamic.derivatives_packed(s, c, p)
                      for s, c in zip(inner, held, strict=True)])
    accel = np.array([_forces_over_mass(s, c, p) for s, c in zip(inner, held, strict=True)])
    vx, vy, r = inner[:, dynamic.V_X], inner[:, dynamic.V_Y], inner[:, dynamic.YAW_RATE]
    eq54 = analysis.body_slip_rate(vx, vy, rates[:, dynamic.V_X], rates[:, dynamic.V_Y])
    eq55 = analysis.body_slip_rate_from_accel(vx, vy, accel[:, 0], accel[:, 1], r)
    eq56 = analysis.course_rate(vx, vy, accel[:, 0], accel[:, 1])
    assert float(np.max(np.abs(beta_fd))) > 0.01  # a real transient, not a steady state
    for relation, reference in ((eq54, beta_fd), (eq55, beta_fd), (eq56, course_fd)):
        assert _relative_error(relation, reference) < 1e-4
    np.testing.assert_allclose(analysis.body_slip(vx, vy), beta[1:-1], atol=1e-15)
    # eq. (56) is yaw rate + eq. (55)
    np.testing.assert_allclose(eq56, r + eq55, rtol=1e-9, atol=1e-12)


def test_steady_cornering_holds_slip_and_turns_the_course_with_the_yaw_rate():
    solved = steady_state("dynamic", SEDAN, 18.0, 0.03)
    state = [0.0, 0.0, 0.0, 18.0, solved.lateral_velocity, solved.yaw_rate]
    rates = dynamic.derivatives(state, [solved.drive_force, 0.03], SEDAN)
    a_x, a_y = analysis.body_accelerations(18.0, solved.lateral_velocity, solved.yaw_rate,
                                           rates[3], rates[4])
    assert a_y == pytest.approx(solved.lateral_accel, rel=1e-6) and a_y > 0  # left turn
    beta_rate = analysis.body_slip_rate_from_accel(18.0, solved.lateral_velocity, a_x, a_y,
                                                   solved.yaw_rate)
    assert beta_rate == pytest.approx(0.0, abs=1e-8)
    assert analysis.course_rate(18.0, solved.lateral_velocity, a_x, a_y) == pytest.approx(
        solved.yaw_rate, rel=1e-6)


def test_mirroring_the_lateral_quantities_flips_the_slip_relations():
    """ISO against the thesis' +y right: v_y, a_y, r and beta change sign together and the
    relations are odd in them, so the formulas read the same in both frames."""
    args = dict(v_x=9.0, v_y=0.7, a_x=-1.2, a_y=4.0)
    mirrored = dict(v_x=9.0, v_y=-0.7, a_x=-1.2, a_y=-4.0)
    assert analysis.course_rate(**mirrored) == pytest.approx(-analysis.course_rate(**args))
    assert analysis.body_slip_rate_from_accel(**mirrored, yaw_rate=-0.3) == pytest.approx(
        -analysis.body_slip_rate_from_accel(**args, yaw_rate=0.3))
    assert analysis.body_slip(9.0, -0.7) == pytest.approx(-analysis.body_slip(9.0, 0.7))
    # a car moving left of its heading has positive slip
    assert analysis.body_slip(9.0, 0.7) > 0


def test_slip_relations_take_arrays_and_return_floats_for_scalars():
    value = analysis.course_rate(10.0, 0.0, 0.0, 5.0)
    assert type(value) is float and value == pytest.approx(0.5)
    rates = analysis.body_slip_rate(np.array([10.0, 20.0]), 0.0, 0.0, 2.0)
    assert isinstance(rates, np.ndarray) and rates == pytest.approx([0.2, 0.1])
    a_x, a_y = analysis.body_accelerations(0.0, 0.0, 1.0, 2.0, 3.0)  # valid at rest
    assert (a_x, a_y) == (2.0, 3.0)


def test_the_low_speed_guard():
    slow = 0.5 * analysis.MIN_SLIP_SPEED
    with pytest.raises(ModelInputError, match="below min_speed"):
        analysis.body_slip_rate_from_accel(slow, 0.0, 0.0, 1.0, 0.0)
    with pytest.raises(ModelInputError, match="below min_speed"):
        analysis.course_rate([10.0, 0.0], 0.0, 0.0, 1.0)  # one element at rest is enough
    with pytest.raises(ModelInputError, match="undefined at standstill"):
        analysis.body_slip(0.0, 0.0)
    assert analysis.body_slip_rate(slow, 0.0, 0.0, 1.0, min_speed=0.01) == pytest.approx(1 / slow)
    with pytest.raises(ModelInputError, match="min_speed"):
        analysis.body_slip(10.0, 0.0, min_speed=-1.0)
    with pytest.raises(ModelInputError, match="a_y must be finite"):
        analysis.course_rate(10.0, 0.0, 0.0, math.nan)
    with pytest.raises(ModelInputError, match="broadcastable"):
        analysis.course_rate([1.0, 2.0], [1.0, 2.0, 3.0], 0.0, 0.0)


# ----------------------------------------------------------------------------- documentation
def _documented(function) -> list[str]:
    doc = inspect.getdoc(function) or ""
    section = doc.split("Parameters\n----------\n", 1)[-1].split("\n\n", 1)[0]
    names = []
    for line in section.splitlines():
        if line and not line[0].isspace():
            names.append(line.split(" :", 1)[0])
    return names


@pytest.mark.parametrize("name", [name for name in analysis.__all__
                                  if inspect.isfunction(getattr(analysis, name))])
def test_every_parameter_is_documented(name):
    function = getattr(analysis, name)
    documented = _documented(function)
    documented_sections = re.findall(r"^(\w[\w ]*)\n-+$", inspect.getdoc(function), re.M)
    assert documented == list(inspect.signature(function).parameters), name
    assert documented_sections[:2] == ["Parameters", "Returns"] and "Raises" in documented_sections
