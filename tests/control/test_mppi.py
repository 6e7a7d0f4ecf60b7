"""MPPI (thesis sec. 4.8, eq. 74-76): integrator, determinism, improvement, budgets, tracking.

The batch kernel's accelerations are checked against the compiled kernels in
tests/vehicle/test_backends.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forceinv.control import Observation, make, mppi, names
from forceinv.params import load_preset
from forceinv.paths import circle, ellipse
from forceinv.plants import ModelPlant
from forceinv.sim.rollout import rollout, start_observation
from forceinv.vehicle import dynamic, sampling

SEDAN = load_preset("thesis_sedan")


def test_rollout_integrator_converges_to_the_model():
    """With many substeps the rollout integrator reproduces an RK4 simulation of
    derivatives_packed."""
    p = dynamic.pack(SEDAN)
    state = np.array([0.0, 0.0, 0.3, 6.0, 0.1, 0.2])
    knots = np.array([[0.2, 0.05], [0.2, 0.05]])  # constant input over one 0.5 s interval
    kernel_state = np.zeros(9)
    kernel_state[:6] = state
    out = sampling.simulate_knots(
        kernel_state, knots, p, sampling.KIND_PLANAR, 0.5, 2000, SEDAN.mass, 0.0
    )
    command, h, reference = np.array([0.2 * SEDAN.mass, 0.05]), 0.001, state.copy()
    for _ in range(500):  # classical RK4 on the model's own kernel
        k1 = dynamic.derivatives_packed(reference, command, p)
        k2 = dynamic.derivatives_packed(reference + 0.5 * h * k1, command, p)
        k3 = dynamic.derivatives_packed(reference + 0.5 * h * k2, command, p)
        k4 = dynamic.derivatives_packed(reference + h * k3, command, p)
        reference = reference + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    assert np.allclose(out[-1, :6], reference, rtol=1e-3, atol=1e-3)


def test_normalised_temperature_means_percent_of_the_cost_range():
    costs = np.array([10.0, 15.0, 110.0])  # range 100
    weights, normalized = mppi.normalized_weights(costs, temperature=5.0)
    assert np.allclose(normalized, [0.0, 5.0, 100.0])
    assert weights[1] / weights[0] == pytest.approx(math.exp(-1.0))
    same, _ = mppi.normalized_weights(1000.0 * costs + 7.0, temperature=5.0)  # scale-free
    assert np.allclose(same, weights)
    flat, _ = mppi.normalized_weights(np.full(4, 3.0), temperature=5.0)
    assert np.allclose(flat, 0.25)


def test_registered_with_its_options_documented():
    assert "mppi" in names()
    doc = mppi.MPPI.__doc__
    for option in (
        "samples",
        "horizon",
        "dt_mppi",
        "temperature",
        "sigma_steer",
        "sigma_force",
        "seed",
        "noise_correlation",
        "internal_model",
        "iterations",
    ):
        assert option in doc, option
    with pytest.raises(ValueError, match="temperature"):
        make("mppi", temperature=0.0)
    with pytest.raises(ValueError, match="noise_correlation"):
        make("mppi", noise_correlation=1.0)


def test_every_option_is_documented():
    """Each flat option (a field of Weights or MppiSettings) is named in MPPI's docstring or,
    for the weights, in MPC's (which MPPI's refers to)."""
    from forceinv.control.mpc import MPC

    for option in mppi.MppiSettings.option_names():
        assert f"``{option}``" in mppi.MPPI.__doc__, option
    for option in mppi.Weights.option_names():
        assert f"``{option}``" in MPC.__doc__, option


def test_settings_objects_and_flat_options_are_the_same_controller():
    flat = make("mppi", samples=200, horizon=15, r_steer=2.0)
    explicit = mppi.MPPI(
        weights=mppi.Weights(steer=2.0), settings=mppi.MppiSettings(samples=200, horizon=15)
    )
    assert flat.weights == explicit.weights and flat.settings == explicit.settings
    assert flat.samples == 200 and flat.horizon == 15
    with pytest.raises(ValueError, match="samples"):
        mppi.MppiSettings(samples=0)
    with pytest.raises(ValueError, match="threads"):
        make("mppi", threads=0.5)


def _check_commands(trajectory, params, tolerance: float = 1e-9) -> None:
    steer, force = trajectory["steer_command"], trajectory["drive_force"]
    assert np.all(np.isfinite(steer)) and np.all(np.isfinite(force))
    assert np.all(np.abs(steer) <= params.steer_max + tolerance)
    assert np.all(
        (force >= params.mass * params.accel_min - tolerance)
        & (force <= params.mass * params.accel_max + tolerance)
    )
    rate = np.abs(np.diff(steer)) / np.diff(trajectory["time"])
    assert np.all(rate <= params.steer_rate_max * (1.0 + 1e-9) + tolerance)


def test_fixed_seed_is_deterministic_and_seeds_differ():
    path = circle(20.0, speed=6.0)
    initial = start_observation(path, lateral_offset=0.5)
    runs = [
        rollout(
            ModelPlant(SEDAN), make("mppi", seed=seed), path, SEDAN, initial=initial, max_time=1.5
        )
        for seed in (0, 0, 1)
    ]
    for column in ("steer_command", "drive_force", "x", "y"):
        assert np.array_equal(runs[0][column], runs[1][column]), column
    assert not np.array_equal(runs[0]["steer_command"], runs[2]["steer_command"])


def test_mppi_lowers_its_cost_over_iterations():
    """From 0.6 m off a circle with the feedforward as the first nominal, repeated updates at the
    same state drive the nominal sequence's cost down."""
    path = circle(20.0, speed=6.0)
    controller = make("mppi", samples=200, horizon=15)
    controller.reset(path, SEDAN)
    observation = start_observation(path, lateral_offset=0.6)
    costs = controller.optimize(observation, iterations=12)
    assert len(costs) == 13
    assert costs[-1] < 0.5 * costs[0]
    assert np.min(costs[:4]) > np.min(costs[-4:])


def test_mppi_with_a_minimal_sample_budget_stays_finite_and_in_limits():
    path = circle(20.0, speed=6.0)
    controller = make("mppi", samples=2, horizon=2)
    trajectory = rollout(
        ModelPlant(SEDAN),
        controller,
        path,
        SEDAN,
        initial=start_observation(path, lateral_offset=0.5),
        max_time=2.0,
    )
    _check_commands(trajectory, SEDAN)
    ess = trajectory.info_series("ess")
    assert np.all((ess[np.isfinite(ess)] >= 1.0 - 1e-9) & (ess[np.isfinite(ess)] <= 2.0 + 1e-9))


@pytest.mark.parametrize(
    "path", [circle(16.3, speed=7.0), ellipse(65.0, 32.5, speed=7.0)], ids=["circle", "ellipse"]
)
def test_mppi_tracks_circle_and_ellipse_at_speed(path):
    controller = make("mppi")
    trajectory = rollout(ModelPlant(SEDAN), controller, path, SEDAN, max_time=8.0)
    assert not trajectory.diverged
    settled = trajectory["time"] > 2.0
    assert np.sqrt(np.mean(trajectory["cte"][settled] ** 2)) < 0.05
    assert np.sqrt(np.mean((trajectory["v_x"] - trajectory["speed_ref"])[settled] ** 2)) < 0.1
    _check_commands(trajectory, SEDAN)
    ess = trajectory.info_series("ess")
    planned = np.isfinite(ess)
    assert planned.sum() > 100
    assert np.all((ess[planned] >= 1.0) & (ess[planned] <= 500.0))


def test_mppi_starts_from_standstill_and_with_other_models():
    path = circle(20.0, speed=5.0)
    trajectory = rollout(
        ModelPlant(SEDAN),
        make("mppi", samples=100),
        path,
        SEDAN,
        initial=start_observation(path, speed=0.0),
        max_time=5.0,
    )
    _check_commands(trajectory, SEDAN)
    assert trajectory.info[0]["fallback_reason"] == "low_speed" and trajectory["v_x"][-1] > 3.5
    for model in ("enhanced", "kinematic_friction"):
        trajectory = rollout(
            ModelPlant(SEDAN),
            make("mppi", samples=100, internal_model=model),
            path,
            SEDAN,
            max_time=2.0,
        )
        assert not trajectory.diverged, model
        assert np.abs(trajectory["cte"]).max() < 0.3, model


@settings(max_examples=25, deadline=None)
@given(
    offset=st.floats(-3.0, 3.0),
    heading=st.floats(-0.8, 0.8),
    speed=st.floats(0.0, 20.0),
    v_y=st.floats(-1.5, 1.5),
    yaw_rate=st.floats(-1.0, 1.0),
    steer=st.floats(-0.4, 0.4),
)
def test_mppi_commands_are_finite_and_in_limits_from_any_state(
    offset, heading, speed, v_y, yaw_rate, steer
):
    path = circle(20.0, speed=8.0)
    controller = _PROPERTY_MPPI
    controller.reset(path, SEDAN)
    start = start_observation(path, speed=speed, lateral_offset=offset, heading_offset=heading)
    previous = None
    for step in range(3):
        observation = Observation(
            0.004 * step, start.x, start.y, start.yaw, speed, v_y, yaw_rate, steer
        )
        command, info = controller.step(observation)
        assert math.isfinite(command.steer) and math.isfinite(command.drive_force)
        assert abs(command.steer) <= SEDAN.steer_max
        assert SEDAN.mass * SEDAN.accel_min <= command.drive_force <= SEDAN.mass * SEDAN.accel_max
        if previous is not None:
            assert abs(command.steer - previous) <= SEDAN.steer_rate_max * 0.004 + 1e-12
        previous = command.steer


_PROPERTY_MPPI = make("mppi", samples=100)
