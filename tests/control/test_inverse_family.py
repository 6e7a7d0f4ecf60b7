import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forceinv import control, params
from forceinv.control.base import Observation
from forceinv.paths import circle, ellipse, figure8, slalom
from forceinv.plants import ModelPlant
from forceinv.sim.rollout import rollout, start_observation

SEDAN = params.load_preset("thesis_sedan")
FAMILY = ["body_accel_inverse", "lookahead_inverse", "predictive_lookahead_inverse",
          "curvature_feedback_inverse", "full_state_lm_inverse"]
WITH_FEEDBACK = ["lookahead_inverse", "predictive_lookahead_inverse", "curvature_feedback_inverse"]


def _final_rms(trajectory):
    cte = trajectory["cte"]
    return float(np.sqrt(np.mean(cte[len(cte) // 2:] ** 2)))


@pytest.mark.parametrize("name", WITH_FEEDBACK)
def test_feedback_inverses_converge_onto_a_circle_from_an_offset(name):
    path = circle(15.0, speed=5.0)
    trajectory = rollout(ModelPlant(SEDAN), control.make(name), path, SEDAN,
                         initial=start_observation(path, lateral_offset=1.0))
    assert trajectory.completed and not trajectory.diverged
    assert _final_rms(trajectory) < 0.05
    assert np.nanmean(trajectory.info_series("feasible")) > 0.9


def test_curvature_feedback_tracks_every_reference_tightly_with_a_matched_model():
    for path in (figure8(speed=5.5), slalom(speed=7.0)):
        trajectory = rollout(
            ModelPlant(SEDAN),
            control.make("curvature_feedback_inverse"),
            path,
            SEDAN,
            initial=start_observation(path, speed=0.0),
        )
        assert trajectory.completed and not trajectory.diverged, path.name
        cte = trajectory["cte"][trajectory["time"] > 0.5]
        assert np.sqrt(np.mean(cte**2)) < 0.05, path.name


def test_stiffness_mismatch_feedback_holds_feedforward_drifts():
    """Thesis sec. 5.2: a 20 % cornering-stiffness error makes the pure inverse drift;
    the curvature-feedback inverse with the same wrong model keeps tracking."""
    believed = SEDAN.replace(
        tire_cornering_stiffness_front=0.8 * SEDAN.tire.cornering_stiffness_front,
        tire_cornering_stiffness_rear=0.8 * SEDAN.tire.cornering_stiffness_rear,
    )
    path = ellipse(speed=4.0)
    results = {}
    for name in ("body_accel_inverse", "curvature_feedback_inverse"):
        controller = control.make(name, internal_params=believed)
        results[name] = rollout(
            ModelPlant(SEDAN), controller, path, SEDAN, initial=start_observation(path, speed=0.0)
        )
    feedback, feedforward = results["curvature_feedback_inverse"], results["body_accel_inverse"]
    assert feedback.completed and not feedback.diverged
    assert np.max(np.abs(feedback["cte"][feedback["time"] > 0.5])) < 0.5
    assert np.max(np.abs(feedforward["cte"])) > 4 * np.max(
        np.abs(feedback["cte"][feedback["time"] > 0.5])
    )


def test_low_speed_falls_back_to_stanley():
    controller = control.make("curvature_feedback_inverse")
    path = circle(15.0, speed=5.0)
    controller.reset(path, SEDAN)
    start = start_observation(path, speed=0.2)
    command, info = controller.step(start)
    assert info["fallback"] is True and math.isnan(info["feasible"])
    fast = Observation(0.1, start.x, start.y, start.yaw, v_x=5.0)
    command, info = controller.step(fast)
    assert "fallback" not in info
    assert info["reason"] in ("converged", "unreachable", "saturated", "stalled")


@pytest.mark.parametrize("model", ["kinematic", "kinematic_friction", "dynamic", "enhanced"])
def test_every_internal_model_runs(model):
    controller = control.make("curvature_feedback_inverse", internal_model=model)
    path = circle(15.0, speed=4.0)
    trajectory = rollout(
        ModelPlant(SEDAN), controller, path, SEDAN, initial=start_observation(path), max_time=3.0
    )
    assert np.all(np.isfinite(trajectory["steer_command"]))
    assert np.max(np.abs(trajectory["cte"])) < 1.0


def test_unknown_internal_model_is_rejected():
    with pytest.raises(ValueError, match="unknown internal model"):
        control.make("body_accel_inverse", internal_model="oracle")


PATHS = [circle(15.0, speed=6.0), ellipse(speed=6.0), figure8(speed=6.0), slalom(speed=6.0)]


@settings(max_examples=25, deadline=None)
@given(
    st.sampled_from(FAMILY),
    st.integers(0, 3),
    st.floats(0.0, 1.0),
    st.floats(-3.0, 3.0),
    st.floats(-math.pi, math.pi),
    st.floats(0.0, 40.0),
    st.floats(-3.0, 3.0),
    st.floats(-2.0, 2.0),
    st.floats(-0.4, 0.4),
)
def test_no_nan_or_out_of_limit_commands(
    name, path_index, fraction, offset, yaw, v_x, v_y, yaw_rate, steer
):
    path = PATHS[path_index]
    controller = control.make(name)
    controller.reset(path, SEDAN)
    point = path.at(fraction * path.length)
    observation = Observation(
        0.0, float(point.x) + offset, float(point.y) - offset, yaw, v_x, v_y, yaw_rate, steer
    )
    for k in range(2):
        command, info = controller.step(
            Observation(0.004 * k, *list(observation.__dict__.values())[1:])
        )
        assert math.isfinite(command.steer) and math.isfinite(command.drive_force)
        assert abs(command.steer) <= SEDAN.steer_max
        assert SEDAN.mass * SEDAN.accel_min <= command.drive_force <= SEDAN.mass * SEDAN.accel_max


def test_path_demand_rotates_tangential_and_normal_into_the_body_frame():
    controller = control.make("curvature_feedback_inverse")
    path = circle(15.0, speed=6.0)
    controller.reset(path, SEDAN)
    observation = Observation(
        time=0.0, x=15.0, y=0.0, yaw=math.pi / 2, v_x=6.0, v_y=0.5, yaw_rate=0.4
    )
    controller.cg.update(observation)
    curvature, v_ref = 1.0 / 15.0, 6.2
    a_x, a_y = controller.path_demand(observation, curvature, v_ref)
    beta = math.atan2(0.5, 6.0)
    tangential = a_x * math.cos(beta) + a_y * math.sin(beta)  # along the velocity
    normal = -a_x * math.sin(beta) + a_y * math.cos(beta)  # across it
    assert normal == pytest.approx(observation.speed**2 * curvature)
    assert tangential == pytest.approx(controller.longitudinal_demand(observation, v_ref))
    assert a_x < tangential  # part of the centripetal demand points backwards along the body
    thesis = control.make("curvature_feedback_inverse", slip_compensation=False)
    thesis.reset(path, SEDAN)
    thesis.cg.update(observation)
    assert thesis.path_demand(observation, curvature, v_ref)[1] == pytest.approx(6.0**2 * curvature)


def test_yaw_damping_weight_is_off_at_benchmark_speeds_and_ramps_above():
    controller = control.make("curvature_feedback_inverse")
    assert [controller.yaw_weight_at(v) for v in (4.0, 8.5, 10.0)] == [0.0, 0.0, 0.0]
    assert controller.yaw_weight_at(15.0) == pytest.approx(0.5)
    assert controller.yaw_weight_at(40.0) == pytest.approx(1.0)
    assert control.make("curvature_feedback_inverse", yaw_damping=0.0).yaw_weight_at(40.0) == 0.0
    assert (
        control.make("curvature_feedback_inverse", schedule_speed=math.inf).yaw_weight_at(90.0)
        == 0.0
    )
    with pytest.raises(ValueError):
        control.make("curvature_feedback_inverse", yaw_time=0.0)


def test_yaw_damping_steadies_the_inverse_at_high_speed():
    """At 35 m/s the lateral-acceleration inverse alone (yaw channel free) lets the yaw
    mode ring up until the car leaves the path; pulling the yaw rate towards the path's
    keeps it within centimetres."""
    path = slalom(amplitude=10.0, pitch=300.0, speed=35.0)
    runs = {}
    for damping in (0.0, 1.0):
        runs[damping] = rollout(
            ModelPlant(SEDAN),
            control.make("curvature_feedback_inverse", yaw_damping=damping),
            path,
            SEDAN,
            initial=start_observation(path, speed=35.0),
        )
    damped, free = runs[1.0], runs[0.0]
    assert damped.completed and not damped.diverged
    damped_rms = float(np.sqrt(np.mean(damped["cte"][damped["time"] > 0.5] ** 2)))
    assert damped_rms < 0.05
    assert free.diverged or _final_rms(free) > 4 * damped_rms


def test_curvature_feedback_laps_monza_at_the_friction_limited_speed(tracks_dir):
    from forceinv.paths import load_tumftm
    from forceinv.planning import FrontEnd

    monza = load_tumftm(tracks_dir / "Monza.csv").with_speed(100.0)
    prepared = FrontEnd(SEDAN).prepare(monza, start_speed=0.0)
    trajectory = rollout(
        ModelPlant(SEDAN),
        control.make("curvature_feedback_inverse"),
        prepared.tracked,
        SEDAN,
        initial=start_observation(prepared.tracked, speed=0.0),
    )
    assert trajectory.completed and not trajectory.diverged
    assert np.max(np.abs(trajectory["cte"][trajectory["time"] > 0.5])) < 0.3


def test_speed_integral_removes_the_steady_speed_error_of_a_longitudinal_mismatch():
    """The plant has rolling resistance the internal model does not know about: a
    proportional speed loop settles below the reference, the PI loop does not."""
    plant_params = SEDAN.replace(rolling_resistance=0.03)
    path = circle(40.0, speed=5.0)  # one lap: 50 s
    errors = {}
    for ki in (0.0, 0.2):
        controller = control.make(
            "curvature_feedback_inverse",
            speed_integral_gain=ki,
            internal_params=SEDAN.replace(rolling_resistance=0.0),
        )
        trajectory = rollout(
            ModelPlant(plant_params),
            controller,
            path,
            SEDAN,
            initial=start_observation(path, speed=5.0),
            max_time=40.0,
        )
        late = trajectory["time"] > 30.0
        speed = np.hypot(trajectory["v_x"][late], trajectory["v_y"][late])
        errors[ki] = float(np.mean(5.0 - speed))
    assert errors[0.0] > 0.1  # P only: a steady shortfall of (resistance / m) / k_p
    assert abs(errors[0.2]) < 0.02


def test_speed_integrator_only_integrates_small_errors():
    controller = control.make("curvature_feedback_inverse")
    path = circle(40.0, speed=5.0)
    controller.reset(path, SEDAN)
    for time, v_x in ((0.0, 3.0), (1.0, 3.0)):  # 2 m/s short: proportional action only
        observation = Observation(time=time, x=40.0, y=0.0, yaw=math.pi / 2, v_x=v_x)
        controller.cg.update(observation)
        controller.longitudinal_demand(observation, 5.0)
    assert controller.speed_loop.integral == 0.0
    for time in (2.0, 3.0):  # 0.3 m/s short for two more seconds: integrated
        observation = Observation(time=time, x=40.0, y=0.0, yaw=math.pi / 2, v_x=4.7)
        controller.cg.update(observation)
        controller.longitudinal_demand(observation, 5.0)
    assert controller.speed_loop.integral == pytest.approx(0.6)


def test_speed_integrator_always_integrates_being_too_fast():
    controller = control.make("curvature_feedback_inverse")
    controller.reset(circle(40.0, speed=5.0), SEDAN)
    for time in (0.0, 1.0):  # 1 m/s too fast: integrated towards braking
        observation = Observation(time=time, x=40.0, y=0.0, yaw=math.pi / 2, v_x=6.0)
        controller.cg.update(observation)
        controller.longitudinal_demand(observation, 5.0)
    assert controller.speed_loop.integral == pytest.approx(-1.0)


def test_a_warm_start_stuck_past_the_tire_peak_falls_back_to_the_tire_law_guess():
    """Full lock after a curvature flip: LM from that warm start stays on the steer bound
    (unreachable, residual > 1 m/s^2); the controller's solve retries from the guess."""
    from forceinv import inverse
    from forceinv.vehicle import enhanced

    observation = Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=6.0, v_y=-0.3, yaw_rate=-0.5)
    warm_start = np.array([0.0, -SEDAN.steer_max])
    controller = control.make("curvature_feedback_inverse")
    controller.reset(circle(15.0, speed=6.0), SEDAN)
    stuck = inverse.solve(
        enhanced,
        controller.model_params,
        controller.model_state(observation),
        [0.0, -5.4, 0.0],
        u0=warm_start,
        max_iter=controller.inverse.max_iter,
        tol=controller.inverse.tol,
        weights=controller.weights,
        accel_limits=True,
    )
    assert not stuck.converged and stuck.steer == pytest.approx(-SEDAN.steer_max)
    controller._u_previous = warm_start
    result = controller.solve(observation, 0.0, -5.4)
    assert result.converged and abs(result.steer) < 0.3


def _front_slope(controller, observation, result):
    from forceinv.vehicle.planar import R_DFYF_DSLIP

    response = controller.model.response_packed(controller.model_state(observation),
                                                result.drive_force, result.steer,
                                                controller.model_params)
    return response[R_DFYF_DSLIP]


@pytest.mark.parametrize("guard", [True, False])
def test_a_compromise_near_the_grip_limit_does_not_steer_past_the_front_peak(guard):
    """Failure mode of the Monza lap on MuJoCo (t = 98.47 s, 22.4 m/s, 0.73 g, roll 0.24 rad):
    the calibrated model cannot meet the weighted lateral + yaw-damping demand at the
    measured state and its least-squares compromise lies at -0.156 rad of steer, four times
    the -0.04 rad the car needed, past the front axle's peak; the car then slid and rocked
    off the track.  The peak guard keeps the compromise on the rising branch."""
    from forceinv.internal_model import resolve_internal_model

    internal = resolve_internal_model("enhanced_calibrated", SEDAN, plant="mujoco")
    controller = control.make("curvature_feedback_inverse", internal_model=internal,
                              peak_guard=guard)
    controller.reset(circle(70.0, speed=22.4), SEDAN)
    observation = Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=22.42, v_y=-0.345,
                              yaw_rate=-0.306, steer=-0.0367, roll=-0.237)
    controller._u_previous = np.array([1856.5, -0.0429])
    result = controller.solve(observation, 0.532, -7.136, -0.061, weights=(1.0, 1.0, 1.0))
    assert not result.converged
    if guard:
        assert abs(result.steer) < 0.08 and _front_slope(controller, observation, result) >= 0.0
    else:
        assert abs(result.steer) > 0.12 and _front_slope(controller, observation, result) < 0.0


def _reset_feedback_inverse(internal_model, speed=60.0, **options):
    controller = control.make("curvature_feedback_inverse", internal_model=internal_model,
                              **options)
    controller.reset(circle(200.0, speed=speed), SEDAN)
    return controller


def test_the_steady_feedforward_share_follows_the_steering_lag_over_the_slip_time():
    """Scheduled: none up to schedule_speed; above it the share grows with
    x = tau C_f / (m_f v_x): small for the preset's soft tires, large for the MuJoCo
    calibration's stiff ones."""
    from forceinv.internal_model import resolve_internal_model

    soft = _reset_feedback_inverse("enhanced")
    stiff = _reset_feedback_inverse(resolve_internal_model("enhanced_calibrated", SEDAN,
                                                           plant="mujoco"))
    for controller in (soft, stiff):
        assert controller.steady_share_at(5.0) == 0.0
        assert controller.steady_share_at(10.0) == 0.0
    x = SEDAN.steer_lag * SEDAN.tire.cornering_stiffness_front / (0.5 * SEDAN.mass * 30.0)
    assert soft.steady_share_at(30.0) == pytest.approx(x**2 / (1 + x**2))
    assert soft.steady_share_at(30.0) < 0.05 < 0.8 < stiff.steady_share_at(30.0) <= 1.0
    assert stiff.steady_share_at(15.0) < stiff.steady_share_at(20.0)  # the speed ramp
    assert _reset_feedback_inverse("enhanced", feedforward_state="steady").steady_share_at(
        5.0) == 1.0
    assert _reset_feedback_inverse(
        "enhanced", feedforward_state="measured").steady_share_at(40.0) == 0.0


def test_the_steady_feedforward_state_is_the_models_steady_cornering_state():
    """With the steady share 1 the feedforward solve sees (v_y, r) of steady cornering on the
    previewed curvature at the measured speed, whatever the car's transient (v_y, r); the
    solve then meets its lateral demand with the steady-state steer of that corner."""
    from forceinv.planning.steady_state import steady_state

    controller = _reset_feedback_inverse("enhanced", feedforward_state="steady")
    curvature, speed = 1.0 / 200.0, 25.0
    rocking = Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=speed, v_y=0.8, yaw_rate=-0.3)
    seen = controller.feedforward_observation(rocking, curvature)
    assert seen.yaw_rate == pytest.approx(rocking.speed * curvature)
    steer, _ = controller._table.steer_for(speed, rocking.speed**2 * curvature)
    exact = steady_state("enhanced", SEDAN, speed=speed, steer=steer)
    assert exact.converged
    assert seen.v_y == pytest.approx(exact.lateral_velocity, rel=0.02)  # table interpolation
    assert (seen.x, seen.y, seen.v_x, seen.time) == (0.0, 0.0, speed, 0.0)
    measured = _reset_feedback_inverse("enhanced", feedforward_state="measured")
    assert measured.feedforward_observation(rocking, curvature) is rocking
