"""MPC (thesis sec. 4.7, eq. 72-73): tracking, bounds, budgets, failures and settings.

The CasADi model is checked against the compiled kernels in tests/vehicle/test_backends.py.

Closed-loop runs use the thesis sedan on the ModelPlant (enhanced model,
4 ms).  "Perfect model" means the MPC's internal model is the plant's own
(enhanced, every layer on).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forceinv.control import Observation, make, mpc, names
from forceinv.params import load_preset
from forceinv.paths import circle, ellipse
from forceinv.plants import ModelPlant
from forceinv.sim.rollout import rollout, start_observation
from forceinv.vehicle.parameter_vector import ModelConfig

SEDAN = load_preset("thesis_sedan")
FULL = ModelConfig()


def test_registered_with_its_options_documented():
    assert "mpc" in names()
    doc = mpc.MPC.__doc__
    for option in (
        "horizon",
        "dt_mpc",
        "solve_period",
        "internal_model",
        "solver",
        "max_iter",
        "friction_constraint",
        "q_cte",
        "r_steer_rate",
        "actuator_lag",
        "min_speed",
    ):
        assert option in doc, option
    with pytest.raises(ValueError, match="solver"):
        make("mpc", solver="snopt")
    with pytest.raises(ValueError, match="internal model"):
        make("mpc", internal_model="bicycle")
    with pytest.raises(ValueError, match="horizon"):
        make("mpc", horizon=0)


def test_every_option_is_documented():
    """Each flat option (a field of Weights or MpcSettings) is named in MPC's docstring."""
    for cls in (mpc.Weights, mpc.MpcSettings):
        for option in cls.option_names():
            assert f"``{option}``" in mpc.MPC.__doc__, option


def test_settings_objects_and_flat_options_are_the_same_controller():
    """Settings are frozen dataclasses validated once; flat options convert into them."""
    flat = make("mpc", horizon=25, q_cte=5.0, solver="ipopt")
    explicit = mpc.MPC(
        weights=mpc.Weights(cte=5.0), settings=mpc.MpcSettings(horizon=25, solver="ipopt")
    )
    assert flat.weights == explicit.weights and flat.settings == explicit.settings
    assert flat.horizon == 25 and flat.solver_name == "ipopt" and flat.weights.cte == 5.0
    on_top = mpc.MPC(settings=mpc.MpcSettings(horizon=25), max_iter=2)  # a flat option overrides
    assert on_top.settings == mpc.MpcSettings(horizon=25, max_iter=2)
    with pytest.raises(ValueError, match="q_cte"):
        mpc.Weights(cte=-1.0)
    with pytest.raises(ValueError, match="friction_margin"):
        mpc.MpcSettings(friction_margin=0.0)
    with pytest.raises(ValueError, match="input_reference"):
        make("mpc", input_reference="previous")
    with pytest.raises(ValueError, match="unknown option.*horizn"):
        make("mpc", horizn=5)
    with pytest.raises(TypeError, match="MpcSettings"):
        mpc.MPC(settings=mpc.Weights())
    with pytest.raises(AttributeError):
        explicit.settings.horizon = 3  # frozen


def _check_commands(trajectory, params, tolerance: float = 1e-9) -> None:
    steer = trajectory["steer_command"]
    force = trajectory["drive_force"]
    assert np.all(np.isfinite(steer)) and np.all(np.isfinite(force))
    assert np.all(np.abs(steer) <= params.steer_max + tolerance)
    assert np.all(force >= params.mass * params.accel_min - tolerance)
    assert np.all(force <= params.mass * params.accel_max + tolerance)
    rate = np.abs(np.diff(steer)) / np.diff(trajectory["time"])
    assert np.all(rate <= params.steer_rate_max * (1.0 + 1e-9) + tolerance), rate.max()


def test_mpc_with_a_perfect_model_tracks_a_circle():
    path = circle(20.0, speed=6.0)
    controller = make("mpc", internal_model="enhanced", internal_config=FULL)
    trajectory = rollout(ModelPlant(SEDAN), controller, path, SEDAN)
    assert trajectory.completed and not trajectory.diverged
    settled = trajectory["time"] > 2.0
    assert np.sqrt(np.mean(trajectory["cte"][settled] ** 2)) < 0.05
    assert np.sqrt(np.mean((trajectory["v_x"] - trajectory["speed_ref"])[settled] ** 2)) < 0.1
    solved = trajectory.info_series("solved") > 0.5
    assert solved.sum() > 100
    assert np.mean(trajectory.info_series("fallback")) < 0.01
    assert np.all(np.isfinite(trajectory.info_series("solve_time_us")[solved]))
    _check_commands(trajectory, SEDAN)


def test_mpc_default_model_tracks_an_ellipse_at_speed():
    path = ellipse(65.0, 32.5, speed=7.0)
    trajectory = rollout(ModelPlant(SEDAN), make("mpc"), path, SEDAN, max_time=12.0)
    assert not trajectory.diverged
    settled = trajectory["time"] > 2.0
    assert np.sqrt(np.mean(trajectory["cte"][settled] ** 2)) < 0.05
    assert np.sqrt(np.mean((trajectory["v_x"] - trajectory["speed_ref"])[settled] ** 2)) < 0.1


def test_mpc_respects_input_and_rate_bounds_when_they_bind():
    """Started 3 m/s below the reference speed and 1.5 m off a tight circle (H = 25: inside;
    H = 10: outside, pointing 0.3 rad inwards) the plans saturate the drive force and the
    steer rate; every command in the trajectory stays inside the limits."""
    path = circle(15.0, speed=8.0)
    cases = (
        (25, start_observation(path, speed=5.0, lateral_offset=1.5)),
        (10, start_observation(path, speed=5.0, lateral_offset=-1.5, heading_offset=0.3)),
    )
    max_rate = max_force = 0.0
    for horizon, initial in cases:
        trajectory = rollout(
            ModelPlant(SEDAN),
            make("mpc", horizon=horizon),
            path,
            SEDAN,
            initial=initial,
            max_time=4.0,
        )
        assert not trajectory.diverged
        _check_commands(trajectory, SEDAN)
        rate = np.abs(np.diff(trajectory["steer_command"])) / np.diff(trajectory["time"])
        max_rate = max(max_rate, rate.max())
        max_force = max(max_force, trajectory["drive_force"].max())
        assert np.abs(trajectory["cte"][trajectory["time"] > 3.0]).max() < 0.05
    assert max_force == pytest.approx(
        SEDAN.mass * SEDAN.accel_max, rel=1e-6
    )  # the force bound binds
    assert max_rate > 0.99 * SEDAN.steer_rate_max  # the rate bound binds


def test_mpc_starts_from_standstill_through_its_fallback():
    path = circle(20.0, speed=5.0)
    trajectory = rollout(
        ModelPlant(SEDAN),
        make("mpc"),
        path,
        SEDAN,
        initial=start_observation(path, speed=0.0),
        max_time=6.0,
    )
    reasons = [step["fallback_reason"] for step in trajectory.info]
    assert reasons[0] == "low_speed" and reasons[-1] == "none"
    _check_commands(trajectory, SEDAN)
    assert trajectory["v_x"][-1] > 4.0


def test_mpc_with_one_iteration_stays_finite_and_in_limits():
    path = circle(20.0, speed=6.0)
    controller = make("mpc", max_iter=1, horizon=3, friction_constraint=True)
    trajectory = rollout(
        ModelPlant(SEDAN),
        controller,
        path,
        SEDAN,
        initial=start_observation(path, lateral_offset=0.5),
        max_time=3.0,
    )
    _check_commands(trajectory, SEDAN)
    assert not trajectory.diverged
    iterations = trajectory.info_series("iterations")
    assert np.nanmax(iterations) <= 1


def test_mpc_solver_failure_falls_back_and_says_so(monkeypatch):
    path = circle(20.0, speed=6.0)
    controller = make("mpc")
    controller.reset(path, SEDAN)
    problem = controller.problem
    original = problem.solve
    calls = {"n": 0}

    def failing(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] <= 3:
            return original(*args, **kwargs)
        result = original(*args, **kwargs)
        return dict(
            result, w=np.full_like(result["w"], np.nan), success=False, status="forced_failure"
        )

    monkeypatch.setattr(problem, "solve", failing)
    plant = ModelPlant(SEDAN)
    observation = plant.reset(start_observation(path))
    reasons = []
    for _ in range(200):
        command, info = controller.step(observation)
        assert math.isfinite(command.steer) and math.isfinite(command.drive_force)
        assert abs(command.steer) <= SEDAN.steer_max
        reasons.append(info["fallback_reason"])
        observation = plant.step(command)
    assert "previous_plan" in reasons and reasons[-1] == "stanley"
    assert info["solver_status"] == "forced_failure" and info["fallback"]


def test_mpc_horizon_25_and_the_other_solvers_run():
    path = circle(20.0, speed=6.0)
    for options in (
        {"horizon": 25},
        {"solver": "sqp_qrqp"},
        {"solver": "fatrop"},
        {"solver": "ipopt"},
    ):
        trajectory = rollout(ModelPlant(SEDAN), make("mpc", **options), path, SEDAN, max_time=1.5)
        assert not trajectory.diverged, options
        assert np.mean(trajectory.info_series("fallback")) < 0.05, options
        assert np.abs(trajectory["cte"]).max() < 0.1, options


def test_friction_constraint_keeps_the_plan_inside_the_ellipse():
    """At 0.8 mu the ellipse constraint binds on a circle driven near the limit; the plan
    obeys it."""
    path = circle(20.0, speed=11.0)  # a_lat = 6 m/s^2, mu g = 8.8 m/s^2
    controller = make("mpc", friction_constraint=True, friction_margin=0.75)
    trajectory = rollout(ModelPlant(SEDAN), controller, path, SEDAN, max_time=2.0)
    _check_commands(trajectory, SEDAN)
    problem = controller.problem
    assert problem.friction
    assert controller.plan is not None
    usage = np.array([np.asarray(problem.friction_usage(z)).ravel() for z in controller.plan.Z[1:]])
    assert usage.max() <= 1.0 + 1e-3
    assert usage.max() > 0.9  # it binds


@settings(max_examples=25, deadline=None)
@given(
    offset=st.floats(-3.0, 3.0),
    heading=st.floats(-0.8, 0.8),
    speed=st.floats(0.0, 20.0),
    v_y=st.floats(-1.5, 1.5),
    yaw_rate=st.floats(-1.0, 1.0),
    steer=st.floats(-0.4, 0.4),
)
def test_mpc_commands_are_finite_and_in_limits_from_any_state(
    offset, heading, speed, v_y, yaw_rate, steer
):
    path = circle(20.0, speed=8.0)
    controller = _PROPERTY_MPC
    controller.reset(path, SEDAN)
    start = start_observation(path, speed=speed, lateral_offset=offset, heading_offset=heading)
    previous = None
    for step in range(3):
        command, info = controller.step(
            Observation(0.004 * step, start.x, start.y, start.yaw, speed, v_y, yaw_rate, steer)
        )
        assert math.isfinite(command.steer) and math.isfinite(command.drive_force)
        assert abs(command.steer) <= SEDAN.steer_max
        assert SEDAN.mass * SEDAN.accel_min <= command.drive_force <= SEDAN.mass * SEDAN.accel_max
        if previous is not None:
            assert abs(command.steer - previous) <= SEDAN.steer_rate_max * 0.004 + 1e-12
        previous = command.steer


_PROPERTY_MPC = make("mpc")
