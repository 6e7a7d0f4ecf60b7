"""The thesis pieces of ch. 4-6 as controller options (all off by default): eq. (82), the
zero restart of sec. 5.2, the Newton feedforward of sec. 4.6, the step-index lookahead of
sec. 6.2 and the yaw-rate anticipation of eq. (96)."""

import math

import numpy as np
import pytest

from forceinv import control, inverse, params
from forceinv.cli_options import parse_set_options
from forceinv.control.base import Observation
from forceinv.paths import circle
from forceinv.paths.path import Path

SEDAN = params.load_preset("thesis_sedan")


def _straight_then_arc(step_at=20.0, radius=20.0, length=60.0, spacing=0.05, speed=6.0):
    """A straight along +x up to ``step_at`` metres, then a left arc: a curvature step."""
    s = np.arange(0.0, length + spacing / 2, spacing)
    curvature = np.where(s < step_at, 0.0, 1.0 / radius)
    heading = np.where(s < step_at, 0.0, (s - step_at) / radius)
    x = np.where(s < step_at, s, step_at + radius * np.sin(heading))
    y = np.where(s < step_at, 0.0, radius * (1.0 - np.cos(heading)))
    return Path.from_samples(s, x, y, heading, curvature, closed=False, v_ref=speed)


def _straight(length=80.0, spacing=0.25, speed=6.0):
    s = np.arange(0.0, length + spacing / 2, spacing)
    zeros = np.zeros_like(s)
    return Path.from_samples(s, s.copy(), zeros, zeros, zeros, closed=False, v_ref=speed)


# --- eq. (82): the acceleration-level lookahead correction -----------------------------------

@pytest.mark.parametrize(("gain", "t_look"), [(1.0, 1.0), (2.0, 0.5)])
def test_eq82_raises_the_lateral_demand_by_gain_error_over_t_look_squared(gain, t_look):
    offset = 0.3  # the car 0.3 m right of a straight path, heading along it
    observation = Observation(time=0.0, x=10.0, y=-offset, yaw=0.0, v_x=6.0)
    path = _straight()
    demands = {}
    for k_la in (0.0, gain):
        controller = control.make("lookahead_inverse", accel_lookahead_gain=k_la, t_look=t_look)
        controller.reset(path, SEDAN)
        controller.cg.update(observation)
        assert controller.lookahead_error(10.0, -offset, 0.0, 6.0) == pytest.approx(offset)
        _, info = controller.step(observation)
        demands[k_la] = info.get("demand_a_y", 0.0)
    assert demands[gain] == pytest.approx(gain * offset / t_look**2, rel=1e-9, abs=1e-9)
    assert demands[gain] > 0.0  # right of the path: pushed left (+y in ISO axes)


def test_eq82_is_zero_for_a_car_on_a_curved_path_with_debias():
    path = circle(20.0, speed=6.0)
    point = path.at(5.0)
    controller = control.make("lookahead_inverse", accel_lookahead_gain=1.0)
    controller.reset(path, SEDAN)
    observation = Observation(time=0.0, x=float(point.x), y=float(point.y),
                              yaw=float(point.heading), v_x=6.0)
    controller.cg.update(observation)
    correction, error = controller.accel_correction(observation)
    assert abs(error) < 1e-3 and abs(correction) < 1e-3


def test_eq82_is_off_by_default():
    controller = control.make("lookahead_inverse")
    assert controller.lookahead.accel_lookahead_gain == 0.0
    controller.reset(_straight(), SEDAN)
    _, info = controller.step(Observation(time=0.0, x=10.0, y=-0.3, yaw=0.0, v_x=6.0))
    assert "lookahead_error" not in info


# --- sec. 5.2: reinitialise from zero after a failed solve -----------------------------------

class _CountingSolver:
    """The controller's prepared solver, recording the start point of every call."""

    def __init__(self, solver):
        self.solver, self.calls = solver, []

    def solve(self, state, target, warm_start=None, weights=None):
        self.calls.append(None if warm_start is None else np.array(warm_start))
        return self.solver.solve(state, target, warm_start=warm_start, weights=weights)


def _counting(controller):
    controller._solver = _CountingSolver(controller._solver)
    return controller._solver.calls


@pytest.mark.parametrize("retry_start", ["guess", "zero"])
def test_a_failed_solve_restarts_from_the_guess_or_from_zero(retry_start):
    observation = Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=6.0, v_y=-0.3, yaw_rate=-0.5)
    warm_start = np.array([0.0, -SEDAN.steer_max])  # stuck on the steer bound (see family tests)
    controller = control.make("curvature_feedback_inverse", retry_start=retry_start)
    controller.reset(circle(15.0, speed=6.0), SEDAN)
    calls = _counting(controller)
    controller._u_previous = warm_start
    first = controller.solve(observation, 0.0, -5.4)
    if retry_start == "guess":  # ours: a second solve from the tire-law guess in the same step
        assert len(calls) == 2 and calls[1] is None and first.converged
        return
    assert len(calls) == 1 and not first.feasible  # the thesis: no retry in the step ...
    controller.solve(observation, 0.0, -5.4)
    np.testing.assert_array_equal(calls[1], [0.0, 0.0])  # ... the next one starts from u = 0
    np.testing.assert_array_equal(controller.last_warm_start, [0.0, 0.0])


def test_a_feasible_solve_keeps_the_warm_start_under_the_zero_rule():
    observation = Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=6.0)
    controller = control.make("body_accel_inverse", retry_start="zero")
    controller.reset(circle(15.0, speed=6.0), SEDAN)
    first = controller.solve(observation, 0.0, 1.0)
    assert first.feasible
    controller.solve(observation, 0.0, 1.0)
    np.testing.assert_array_equal(controller.last_warm_start, first.u)


# --- sec. 4.6: the hybrid's Newton feedforward -----------------------------------------------

def _hybrid_feedforward(feedforward, speed, radius=15.0):
    """The feedforward on a circle, the car in the linear model's steady cornering state
    (body slip b kappa - m a v^2 kappa / (L C_r), r = v kappa)."""
    path = circle(radius, speed=speed)
    point = path.at(0.0)
    curvature = 1.0 / radius
    beta = (SEDAN.cg_to_rear * curvature - SEDAN.mass * SEDAN.cg_to_front * speed**2 * curvature
            / (SEDAN.wheelbase * SEDAN.tire.cornering_stiffness_rear))
    observation = Observation(time=0.0, x=float(point.x), y=float(point.y),
                              yaw=float(point.heading), v_x=speed, v_y=speed * math.tan(beta),
                              yaw_rate=speed * curvature)
    controller = control.make("hybrid_ff_stanley", feedforward=feedforward)
    controller.reset(path, SEDAN)
    state = controller.tracker.update(observation)
    steer, info = controller.feedforward(observation, state)
    return controller, observation, state, steer, info


def test_the_newton_feedforward_is_the_inverse_of_the_steady_demand():
    controller, observation, state, steer, _ = _hybrid_feedforward("newton", 9.0)
    from forceinv.internal_model import resolve_internal_model

    internal = resolve_internal_model("enhanced", SEDAN)
    expected = inverse.solve(internal.module, internal.packed,
                             controller._state_builder(observation),
                             [0.0, observation.v_x**2 * state.curvature, 0.0], method="newton",
                             weights=(1.0, 1.0, 0.0), accel_limits=True)
    assert steer == pytest.approx(expected.steer, abs=1e-12)


def test_the_newton_feedforward_departs_from_the_linear_understeer_one_at_high_lateral_accel():
    differences = {}
    for speed in (3.0, 10.0):  # a_y = 0.6 and 6.7 m/s^2 on the 15 m circle
        *_, newton, _ = _hybrid_feedforward("newton", speed)
        *_, linear, _ = _hybrid_feedforward("steady_state", speed)
        differences[speed] = abs(newton - linear)
    assert differences[10.0] > 0.01  # the saturating tires ask for more steer than K_us
    assert differences[3.0] < 0.002  # in the linear range the two agree
    assert differences[10.0] > 5.0 * differences[3.0]


def test_the_hybrid_feedforward_defaults_to_the_steady_state():
    *_, info = _hybrid_feedforward("steady_state", 6.0)
    assert "steer_ff_understeer" in info
    assert control.make("hybrid_ff_stanley").feedforward_law == "steady_state"


# --- sec. 6.2: the predictive lookahead's step index ----------------------------------------

def test_the_step_index_lookahead_picks_sample_k_plus_t_over_dt():
    dt, speed, t_look = 0.05, 5.0, 1.0
    path = circle(40.0, speed=speed)
    path = Path.from_samples(*_resampled(path, speed * dt), closed=True, v_ref=speed)
    results = {}
    for mode in ("arc_length", "step"):
        controller = control.make("predictive_lookahead_inverse", lookahead_index=mode, dt=dt,
                                  t_look=t_look)
        controller.reset(path, SEDAN)
        start = path.at(10.1)  # nearest sample k = 40 (s = 10.0)
        controller.cg.update(Observation(time=0.0, x=float(start.x), y=float(start.y),
                                         yaw=float(start.heading), v_x=speed))
        results[mode] = controller.lookahead_point(speed)
    step_point, _ = results["step"]
    j = 40 + round(t_look / dt)
    assert float(step_point.x) == pytest.approx(path.x[j], abs=1e-9)
    assert float(step_point.y) == pytest.approx(path.y[j], abs=1e-9)
    arc_point, arc_distance = results["arc_length"]
    apart = math.hypot(float(step_point.x - arc_point.x), float(step_point.y - arc_point.y))
    assert apart <= speed * dt  # constant speed: the two agree within a sample
    assert abs(results["step"][1] - arc_distance) <= speed * dt


def _resampled(path, spacing):
    s = np.arange(0.0, path.length - spacing / 2, spacing)
    point = path.at(s)
    return s, point.x, point.y, point.heading, point.curvature


def test_the_step_index_stops_at_n_minus_2_on_an_open_path():
    path = _straight(length=20.0, spacing=0.25)
    controller = control.make("predictive_lookahead_inverse", lookahead_index="step", dt=0.05)
    controller.reset(path, SEDAN)
    controller.cg.update(Observation(time=0.0, x=18.0, y=0.0, yaw=0.0, v_x=5.0))
    point, _ = controller.lookahead_point(5.0)
    assert float(point.x) == pytest.approx(path.x[len(path.s) - 2])


# --- eq. (96): yaw-rate anticipation ------------------------------------------------------

def test_a_curvature_step_ahead_gives_a_yaw_demand_before_the_car_reaches_it():
    speed, dt = 6.0, 0.1
    path = _straight_then_arc(speed=speed)
    commands = {}
    for anticipation in (True, False):
        controller = control.make("full_state_lm_inverse", dt=dt, anticipation=anticipation)
        controller.reset(path, SEDAN)
        far = Observation(time=0.0, x=10.0, y=0.0, yaw=0.0, v_x=speed)
        _, far_info = controller.step(far)
        assert far_info["yaw_accel_demand"] == pytest.approx(0.0, abs=1e-9)  # straight ahead
        near = Observation(time=0.004, x=19.7, y=0.0, yaw=0.0, v_x=speed)  # 0.3 m before it
        command, info = controller.step(near)
        assert controller.cg.state.curvature == pytest.approx(0.0)  # not there yet
        commands[anticipation] = (info["yaw_accel_demand"], command.steer)
    with_demand, with_steer = commands[True]
    without_demand, without_steer = commands[False]
    assert with_demand == pytest.approx(speed / 20.0 / dt, rel=1e-6)  # (v kappa_k+1 - 0) / dt
    assert without_demand == pytest.approx(0.0, abs=1e-9)
    assert with_steer > without_steer  # the car starts turning left before the corner


# --- reachable as flat options and through --set -------------------------------------------

@pytest.mark.parametrize(("name", "items", "expected"), [
    ("lookahead_inverse", ["accel_lookahead_gain=1.5"], {"accel_lookahead_gain": 1.5}),
    ("curvature_feedback_inverse", ["retry_start=zero"], {"retry_start": "zero"}),
    ("predictive_lookahead_inverse", ["lookahead_index=step"], {"lookahead_index": "step"}),
    ("full_state_lm_inverse", ["anticipation=false"], {"anticipation": False}),
    ("hybrid_ff_stanley", ["feedforward=newton"], {"feedforward": "newton"}),
])
def test_each_piece_is_a_set_option(name, items, expected):
    options = parse_set_options(name, items)
    assert options == expected
    control.make(name, **options)


@pytest.mark.parametrize(("name", "options"), [
    ("lookahead_inverse", {"accel_lookahead_gain": math.nan}),
    ("body_accel_inverse", {"retry_start": "random"}),
    ("predictive_lookahead_inverse", {"lookahead_index": "time"}),
    ("hybrid_ff_stanley", {"feedforward": "mpc"}),
])
def test_bad_values_are_option_errors(name, options):
    from forceinv.errors import OptionError

    with pytest.raises(OptionError):
        control.make(name, **options)
