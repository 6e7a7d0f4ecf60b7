"""Geometric controllers: kinematic inverse, Stanley family, pure pursuit, arc replanning, hybrid.

Closed-loop checks run on the thesis sedan ModelPlant (enhanced model) on a
15 m circle at 4 m/s from a 1 m lateral offset.  CTE is read at the centre
of gravity (what the rollout and the benchmark measure) and at each
controller's own reference point (front axle for the Stanley family, rear
axle for the kinematic inverse and the lookahead laws), both against the
kinematic geometry: a law that holds its reference point on a circle of
radius R leaves the CG at

- rear axle on the path: ``R - sqrt(R^2 + b^2)`` = -5.2 cm (outside),
- front axle on the path: ``R - sqrt(R^2 - L^2 + b^2)`` = +15.7 cm (inside),

before tyre slip shifts it further.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from forceinv.control import Controller, Observation, make, names
from forceinv.params import load_preset
from forceinv.paths import Path, circle, ellipse, figure8, slalom
from forceinv.plants import ModelPlant
from forceinv.sim.rollout import rollout, start_observation

SEDAN = load_preset("thesis_sedan")
F1TENTH = load_preset("f1tenth")
GEOMETRIC = ("kinematic_inverse", "stanley", "stanley_pi", "blended_stanley", "hybrid_ff_stanley",
             "pure_pursuit", "arc_replanning")
RADIUS, SPEED, OFFSET = 15.0, 4.0, 1.0


def straight(length: float = 100.0, speed: float = 5.0) -> Path:
    s = np.arange(0.0, length + 1e-9, 0.1)
    zeros = np.zeros_like(s)
    return Path.from_samples(s, s, zeros, zeros, zeros, closed=False, v_ref=speed, name="straight")


def circle_cte(x, y, radius):
    """Signed CTE to a CCW circle about the origin: positive inside (= left of the path)."""
    return radius - np.hypot(x, y)


def point_offset(controller: Controller, params) -> float:
    return {"cg": 0.0, "front": params.cg_to_front, "rear": -params.cg_to_rear}[controller.point]


# ---------------------------------------------------------------- registry
def test_registry_lists_and_builds_every_geometric_controller():
    registered = names()
    for name in GEOMETRIC:
        assert name in registered
        controller = make(name)
        assert isinstance(controller, Controller)
        assert controller.name == name


@pytest.mark.parametrize(
    "name, options",
    [
        ("stanley", {"k": -1.0}),
        ("stanley", {"k_soft": math.nan}),
        ("stanley_pi", {"k_i": -0.1}),
        ("blended_stanley", {"w_min": 0.9, "w_max": 0.3}),
        ("hybrid_ff_stanley", {"understeer_gradient": math.inf}),
        ("pure_pursuit", {"lookahead_min": 0.0}),
        ("kinematic_inverse", {"preview_time": "fast"}),
        ("stanley", {"no_such_option": 1}),
    ],
)
def test_bad_options_give_a_clear_value_error(name, options):
    with pytest.raises(ValueError, match=next(iter(options))):
        make(name, **options)


def test_non_finite_observation_is_refused_with_a_clear_message():
    controller = make("stanley")
    controller.reset(straight(), SEDAN)
    with pytest.raises(ValueError, match="non-finite observation"):
        controller.step(Observation(0.0, math.nan, 0.0, 0.0, 5.0))


# ---------------------------------------------------------------- signs
@pytest.mark.parametrize("name", GEOMETRIC)
def test_car_left_of_a_straight_path_steers_right_and_vice_versa(name):
    path = straight()
    for lateral, expected_sign in ((0.5, -1.0), (-0.5, 1.0)):
        controller = make(name)
        controller.reset(path, SEDAN)
        command, info = controller.step(Observation(0.0, 20.0, lateral, 0.0, v_x=5.0))
        assert math.copysign(1.0, command.steer) == expected_sign and command.steer != 0.0, (
            lateral,
            info,
        )
    for yaw, expected_sign in (
        (0.2, -1.0),
        (-0.2, 1.0),
    ):  # on the path, pointing left / right of it
        controller = make(name)
        controller.reset(path, SEDAN)
        command, _ = controller.step(Observation(0.0, 20.0, 0.0, yaw, v_x=5.0))
        assert math.copysign(1.0, command.steer) == expected_sign and command.steer != 0.0, yaw


@pytest.mark.parametrize("name", GEOMETRIC)
def test_on_a_left_curve_inside_steers_less_and_outside_steers_more(name):
    path = circle(RADIUS, speed=SPEED)
    steers = {}
    for lateral in (-0.5, 0.0, 0.5):  # start at (R, 0) heading +y: left (inside) is -x
        controller = make(name)
        controller.reset(path, SEDAN)
        command, _ = controller.step(
            Observation(0.0, RADIUS - lateral, 0.0, math.pi / 2, v_x=SPEED)
        )
        steers[lateral] = command.steer
    assert steers[0.5] < steers[0.0] < steers[-0.5]
    assert steers[0.0] > 0.0  # a left curve needs left steer


# ---------------------------------------------------------------- the laws themselves
def test_kinematic_inverse_on_the_path_is_eq_77_and_speed_independent():
    path = circle(RADIUS, speed=SPEED)
    for speed in (0.0, 4.0, 30.0):
        controller = make("kinematic_inverse")
        controller.reset(path, SEDAN)
        # rear axle on the circle, body tangent to it: the CG sits b ahead along the tangent
        rear_x, rear_y = RADIUS, 0.0
        observation = Observation(0.0, rear_x, rear_y + SEDAN.cg_to_rear, math.pi / 2, v_x=speed)
        command, info = controller.step(observation)
        assert abs(info["cte"]) < 1e-2 and abs(info["heading_error"]) < 1e-2
        assert command.steer == pytest.approx(math.atan(SEDAN.wheelbase / RADIUS), abs=2e-3)


def test_stanley_law_matches_eq_64_in_iso_signs():
    controller = make("stanley", k=2.0, k_soft=0.5)
    controller.reset(straight(), SEDAN)
    command, info = controller.step(Observation(0.0, 20.0, 0.3, 0.1, v_x=6.0))
    front_y = 0.3 + SEDAN.cg_to_front * math.sin(0.1)
    assert info["cte"] == pytest.approx(front_y, abs=1e-9)
    assert command.steer == pytest.approx(-0.1 + math.atan(-2.0 * front_y / (0.5 + 6.0)), abs=1e-9)


def test_pure_pursuit_and_arc_use_eq_67_and_eq_68_geometry():
    offset, speed = 0.4, 6.0
    lookahead = 0.5 * speed  # default T = 0.5 s, above the 2.5 m minimum
    rear_x = 20.0
    observation = Observation(0.0, rear_x + SEDAN.cg_to_rear, offset, 0.0, v_x=speed)
    pure = make("pure_pursuit")
    pure.reset(straight(), SEDAN)
    _, info = pure.step(observation)
    assert info["lookahead_distance"] == pytest.approx(lookahead)
    assert math.hypot(info["lookahead_x"], info["lookahead_y"]) == pytest.approx(
        lookahead, abs=1e-3
    )
    assert info["kappa_arc"] == pytest.approx(-2.0 * offset / lookahead**2, rel=1e-3)
    arc = make("arc_replanning")
    arc.reset(straight(), SEDAN)
    _, info = arc.step(observation)
    assert (info["lookahead_x"], info["lookahead_y"]) == pytest.approx(
        (lookahead, -offset), abs=1e-6
    )
    assert info["kappa_arc"] == pytest.approx(-2.0 * offset / (lookahead**2 + offset**2), rel=1e-6)


def test_blend_weights_follow_eq_66_and_hybrid_adds_only_the_understeer_term():
    path = circle(RADIUS, speed=SPEED)
    observation = Observation(0.0, RADIUS, 0.0, math.pi / 2, v_x=8.0)
    blended, hybrid = make("blended_stanley"), make("hybrid_ff_stanley")
    blended.reset(path, SEDAN)
    hybrid.reset(path, SEDAN)
    _, blended_info = blended.step(observation)
    _, hybrid_info = hybrid.step(observation)
    weight = min(max(math.exp(-blended_info["decay"] * abs(blended_info["cte"])), 0.30), 0.90)
    assert blended_info["weight"] == pytest.approx(weight)
    assert blended_info["steer_ff"] == pytest.approx(math.atan(SEDAN.wheelbase / RADIUS), rel=1e-6)
    understeer = SEDAN.understeer_gradient * 8.0**2 / RADIUS
    assert hybrid_info["steer_ff"] - blended_info["steer_ff"] == pytest.approx(understeer, rel=1e-6)
    far = Observation(0.0, RADIUS + 3.0, 0.0, math.pi / 2, v_x=8.0)
    blended.reset(path, SEDAN)
    assert blended.step(far)[1]["weight"] == 0.30


def test_stanley_pi_integral_is_clamped_and_frozen_when_it_should_be():
    controller = make("stanley_pi", k_i=0.5, integral_limit=0.05)
    controller.reset(straight(1000.0), SEDAN)
    info = {}
    for i in range(200):  # 0.3 m left of the path for 20 s: the integral saturates at the clamp
        _, info = controller.step(Observation(0.1 * i, 20.0 + 0.5 * i, 0.3, 0.0, v_x=5.0))
    assert info["steer_integral"] == pytest.approx(-0.05)
    held = controller.cte_integral
    controller.step(Observation(20.0, 120.0, 0.3, 0.0, v_x=0.2))
    assert controller.cte_integral == held  # frozen below 0.5 m/s
    _, info = controller.step(Observation(20.1, 121.0, -2.0, 0.0, v_x=5.0))
    assert info["integral_frozen"] == "far_from_path" and controller.cte_integral == held
    controller = make("stanley_pi", k_i=0.5, integral_limit=1.0)
    controller.reset(straight(1000.0), SEDAN)
    for i in range(
        50
    ):  # pointing far right: the command saturates left, the integral must not push it
        _, info = controller.step(Observation(0.1 * i, 20.0 + 0.5 * i, -0.5, -0.6, v_x=5.0))
    assert info["steer_saturated"] and info["integral_frozen"] == "saturated"


def test_open_path_end_and_figure8_crossing_are_handled():
    end = slalom(speed=5.0)
    tail = end.at(end.length)
    for name in GEOMETRIC:
        controller = make(name)
        controller.reset(end, SEDAN)
        for i in range(20):  # drive 10 m past the last point
            x = float(tail.x) + 0.5 * i * math.cos(tail.heading)
            y = float(tail.y) + 0.5 * i * math.sin(tail.heading)
            command, info = controller.step(
                Observation(0.05 * i, x, y, float(tail.heading), v_x=10.0)
            )
            assert math.isfinite(command.steer) and abs(command.steer) < 0.05, (name, info)
        controller = make(name)
        controller.reset(figure8(speed=5.0), SEDAN)
        for i in range(40):  # through the crossing at the origin, heading +y
            command, _ = controller.step(
                Observation(0.02 * i, 0.0, -2.0 + 0.1 * i, math.pi / 2, v_x=5.0)
            )
            assert math.isfinite(command.steer) and math.isfinite(command.drive_force)


# ---------------------------------------------------------------- closed loop
# Upper bounds on the final-half RMS CTE [m], at the CG and at the controller's reference point.
# Measured (thesis sedan, ModelPlant enhanced, 4 m/s, R 15 m, 1 m start offset), CG / own point:
#   kinematic_inverse 0.045 / rear 0.004    stanley           0.120 / front 0.026
#   stanley_pi        0.002 / front 0.146   blended_stanley   0.094 / front 0.052
#   hybrid_ff_stanley 0.100 / front 0.045   pure_pursuit      0.065 / rear 0.024
#   arc_replanning    0.065 / rear 0.024    (faithful kinematic inverse, no feedback: 1.06)
REAR_ON_PATH_CG = RADIUS - math.hypot(RADIUS, SEDAN.cg_to_rear)  # -0.052 m
FRONT_ON_PATH_CG = RADIUS - math.sqrt(
    RADIUS**2 - SEDAN.wheelbase**2 + SEDAN.cg_to_rear**2
)  # +0.157 m
BOUNDS = {
    "kinematic_inverse": (0.08, 0.03),
    "stanley": (0.15, 0.06),
    "stanley_pi": (
        0.03,
        None,
    ),  # the integral acts on the CG CTE: the front axle is left where it has to be
    "blended_stanley": (0.13, 0.08),
    "hybrid_ff_stanley": (0.13, 0.08),
    "pure_pursuit": (
        abs(REAR_ON_PATH_CG) + 0.05,
        0.05,
    ),  # rear axle on the path puts the CG outside
    "arc_replanning": (abs(REAR_ON_PATH_CG) + 0.05, 0.05),
}


def _circle_run(name, params=SEDAN, radius=RADIUS, speed=SPEED, offset=OFFSET, **options):
    path = circle(radius, speed=speed)
    controller = make(name, **options)
    trajectory = rollout(
        ModelPlant(params),
        controller,
        path,
        params,
        initial=start_observation(path, lateral_offset=offset),
        keep_info=False,
    )
    half = slice(len(trajectory) // 2, None)
    x, y, yaw = trajectory["x"][half], trajectory["y"][half], trajectory["yaw"][half]
    shift = point_offset(controller, params)
    cg_cte = circle_cte(x, y, radius)
    point_cte = circle_cte(x + shift * np.cos(yaw), y + shift * np.sin(yaw), radius)
    rms = lambda values: float(np.sqrt(np.mean(values**2)))  # noqa: E731
    return trajectory, rms(cg_cte), rms(point_cte), float(np.mean(cg_cte))


@pytest.mark.parametrize("name", GEOMETRIC)
def test_converges_onto_the_circle_from_a_one_metre_offset(name):
    trajectory, cg_rms, point_rms, cg_mean = _circle_run(name)
    assert trajectory.completed and not trajectory.diverged, trajectory.stop_reason
    assert np.allclose(
        trajectory["cte"][len(trajectory) // 2 :],
        circle_cte(trajectory["x"], trajectory["y"], RADIUS)[len(trajectory) // 2 :],
        atol=0.01,
    )
    cg_bound, point_bound = BOUNDS[name]
    assert cg_rms < cg_bound, (name, cg_rms)
    assert cg_rms < 0.15
    if point_bound is not None:
        assert point_rms < point_bound, (name, point_rms)
    if name in ("pure_pursuit", "arc_replanning", "kinematic_inverse"):
        assert cg_mean < 0.0  # rear-axle laws run the CG outside, as the geometry says
    if name == "stanley":
        assert 0.0 < cg_mean < FRONT_ON_PATH_CG  # front-axle law: CG inside, slip pulls it back out


def test_faithful_kinematic_inverse_has_no_restoring_action():
    """Sec. 6.1: the bare feedforward "generates no restoring force when the vehicle is
    displaced".
    """
    trajectory, cg_rms, _, _ = _circle_run("kinematic_inverse", feedback=False)
    assert trajectory.completed
    assert cg_rms > 0.5


@pytest.mark.parametrize("name", GEOMETRIC)
def test_converges_on_the_f1tenth_car(name):
    trajectory, cg_rms, _, _ = _circle_run(name, params=F1TENTH, radius=3.0, speed=2.0, offset=0.3)
    assert trajectory.completed and not trajectory.diverged, trajectory.stop_reason
    assert cg_rms < 0.1, (name, cg_rms)


# ---------------------------------------------------------------- never NaN, never out of limits
REFERENCES = {
    "ellipse": ellipse(speed=6.0),
    "circle": circle(speed=6.0),
    "figure8": figure8(speed=6.0),
    "slalom": slalom(speed=6.0),
}

observations = st.fixed_dictionaries(
    {
        "fraction": st.floats(0.0, 1.2),  # > 1: past the end of the open slalom
        "lateral": st.floats(-8.0, 8.0),
        "yaw": st.floats(-math.pi, math.pi),
        "v_x": st.floats(0.0, 40.0),
        "v_y": st.floats(-5.0, 5.0),
        "yaw_rate": st.floats(-3.0, 3.0),
        "steer": st.floats(-0.5, 0.5),
        "dt": st.floats(0.0, 0.5),
    }
)


@pytest.mark.parametrize("reference", list(REFERENCES))
@pytest.mark.parametrize("name", GEOMETRIC)
@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(steps=st.lists(observations, min_size=1, max_size=4))
def test_commands_are_finite_and_within_limits(name, reference, steps):
    path = REFERENCES[reference]
    params = SEDAN
    controller = make(name)
    controller.reset(path, params)
    time = 0.0
    for draw in steps:
        s = draw["fraction"] * path.length
        point = path.at(s)  # wraps on closed paths, clamps to the end of the slalom ...
        heading = float(point.heading)
        beyond = (
            s - float(point.s) if not path.closed else 0.0
        )  # ... from where we go on along the tangent
        x = float(point.x) + beyond * math.cos(heading) - draw["lateral"] * math.sin(heading)
        y = float(point.y) + beyond * math.sin(heading) + draw["lateral"] * math.cos(heading)
        time += draw["dt"]
        observation = Observation(
            time, x, y, draw["yaw"], draw["v_x"], draw["v_y"], draw["yaw_rate"], draw["steer"]
        )
        command, info = controller.step(observation)
        assert math.isfinite(command.steer) and math.isfinite(command.drive_force)
        assert abs(command.steer) <= params.steer_max
        assert (
            params.mass * params.accel_min <= command.drive_force <= params.mass * params.accel_max
        )
        assert not info.get("nonfinite_replaced", False), info
        assert all(math.isfinite(v) for v in info.values() if isinstance(v, float)), info


def test_speed_pi_integral_limit_and_hold():
    from forceinv.control.base import SpeedPI
    from forceinv.params import load_preset

    params = load_preset("thesis_sedan")
    loop = SpeedPI(kp=0.0, ki=1.0, integral_limit=0.5)
    for k in range(100):  # 10 s of a 1 m/s shortfall: the integrator saturates at 0.5 m/s^2
        accel = loop.accel(0.1 * k, 4.0, 5.0, params)
    assert accel == pytest.approx(0.5)
    held = loop.accel(10.0, 0.0, 5.0, params, hold=True)
    assert held == pytest.approx(0.5) and loop.integral == pytest.approx(0.5)
    with pytest.raises(ValueError):
        SpeedPI(integral_limit=0.0)
