"""Published model-based controllers.

Steady-state cornering, MAP (Becker et al. 2023), Kapania & Gerdes (2015).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forceinv.control import Observation, make, names
from forceinv.control.kapania_gerdes import fiala_slip_for_force
from forceinv.internal_model import INTERNAL_MODELS
from forceinv.internal_model import resolve_internal_model as internal_model
from forceinv.params import GRAVITY, load_preset
from forceinv.paths import Path, circle, ellipse
from forceinv.planning.steady_state import lateral_accel_table, steady_state
from forceinv.plants import ModelPlant
from forceinv.sim.rollout import rollout, start_observation
from forceinv.vehicle.parameter_vector import ModelConfig
from forceinv.vehicle.tires import fiala_lateral

SEDAN = load_preset("thesis_sedan")
F1TENTH = load_preset("f1tenth")
LINEAR = ModelConfig.all_off("linear")
CONTROLLERS = ("map", "kapania_gerdes")


def straight(speed=5.0, length=200.0):
    s = np.linspace(0.0, length, 401)
    return Path.from_samples(
        s,
        s,
        np.zeros_like(s),
        np.zeros_like(s),
        np.zeros_like(s),
        closed=False,
        v_ref=speed,
        name="straight",
    )


def final_half_rms(trajectory):
    cte = trajectory["cte"]
    return float(np.sqrt(np.mean(cte[len(cte) // 2 :] ** 2)))


# --- steady-state cornering ------------------------------------------------------------------
@pytest.mark.parametrize("speed", [5.0, 15.0, 25.0])
@pytest.mark.parametrize(
    "steer, tolerance", [(0.002, 2e-5), (0.02, 3e-3)]
)  # small-angle closed form
def test_linear_tire_steady_state_matches_understeer_gradient(speed, steer, tolerance):
    result = steady_state("enhanced", SEDAN, speed, steer, config=LINEAR)
    assert result.converged and result.residual < 1e-8
    expected = speed * steer / (SEDAN.wheelbase + SEDAN.understeer_gradient * speed**2)
    assert result.yaw_rate == pytest.approx(expected, rel=tolerance)
    assert result.lateral_accel == pytest.approx(speed * result.yaw_rate)


def test_steady_state_of_the_tire_models_is_a_true_equilibrium():
    from forceinv.vehicle import dynamic, enhanced

    for model, module in (("dynamic", dynamic), ("enhanced", enhanced)):
        result = steady_state(model, SEDAN, 12.0, 0.08)
        assert result.converged
        state = np.zeros(len(module.STATE))
        state[3:6] = 12.0, result.lateral_velocity, result.yaw_rate
        if module is enhanced:
            state[enhanced.ROLL], state[enhanced.STEER] = result.roll, 0.08
        rates = module.derivatives(state, [result.drive_force, 0.08], SEDAN)
        np.testing.assert_allclose(rates[3:6], 0.0, atol=1e-7)
        assert result.lateral_accel > 0 and result.yaw_rate > 0  # left steer, left turn
        if module is enhanced:
            assert rates[enhanced.ROLL_RATE] == pytest.approx(0.0, abs=1e-7)
            assert result.roll > 0  # ISO: positive roll in a left turn


def test_kinematic_internal_models_are_closed_form():
    speed, steer = 10.0, 0.1
    kinematic = steady_state("kinematic", SEDAN, speed, steer)
    assert kinematic.yaw_rate == pytest.approx(speed * math.tan(steer) / SEDAN.wheelbase)
    assert kinematic.residual == pytest.approx(0.0, abs=1e-12)
    limited = steady_state("kinematic_friction", SEDAN, speed, steer)
    limit = SEDAN.mu * GRAVITY
    assert limited.lateral_accel == pytest.approx(
        limit * math.tanh(kinematic.lateral_accel / limit)
    )
    assert limited.lateral_accel < limit


@pytest.mark.parametrize("model", ["dynamic", "enhanced"])
def test_table_is_monotone_below_the_limit_and_saturates_near_mu_g(model):
    speeds = np.array([5.0, 10.0, 20.0, 30.0])
    steers = np.linspace(-SEDAN.steer_max, SEDAN.steer_max, 41)
    table = lateral_accel_table(model, SEDAN, speeds, steers)
    assert table.lateral_accel.shape == (4, 41) and table.reachable.all()
    np.testing.assert_allclose(table.lateral_accel, -table.lateral_accel[:, ::-1], atol=1e-6)  # odd
    limit = SEDAN.mu * GRAVITY
    for i, speed in enumerate(speeds):
        row = table.lateral_accel[i]
        below = ~table.saturated[i]
        assert np.all(np.diff(row[below]) > 0), f"not monotone below the limit at {speed} m/s"
        assert np.all(np.abs(row) <= 1.001 * limit)
        if speed >= 10.0:  # the grip limit comes before the steer limit
            assert 0.85 * limit < table.peak_lateral_accel[i] <= 1.001 * limit
            assert table.peak_steer[i] < SEDAN.steer_max and table.saturated[i].any()
    # The inverse recovers the steer on the rising branch, and clips above the peak.
    for i, speed in enumerate(speeds):
        for j in np.flatnonzero(~table.saturated[i]):
            steer, clipped = table.steer_for(speed, table.lateral_accel[i, j])
            assert steer == pytest.approx(steers[j], abs=1e-9) and not clipped
    steer, clipped = table.steer_for(20.0, 2.0 * limit)
    assert clipped and steer == pytest.approx(table.peak_steer[2])


def test_table_marks_entries_without_a_steady_state():
    # Linear tires never saturate, but the friction circle leaves a front tire beyond mu F_z
    # no drive force: past a point nothing holds the speed, so there is no steady state.
    table = lateral_accel_table("enhanced", SEDAN, [25.0], np.linspace(0.0, 0.1, 11), config=LINEAR)
    assert table.reachable[0, 0] and not table.reachable[0, -1]
    unreachable = ~table.reachable[0]
    assert np.all(np.isnan(table.lateral_accel[0, unreachable])) and np.all(
        table.saturated[0, unreachable]
    )
    assert np.all(np.diff(unreachable.astype(int)) >= 0)  # once lost, larger steers stay marked


def test_internal_model_resolution_and_errors():
    assert set(INTERNAL_MODELS) == {
        "kinematic",
        "kinematic_friction",
        "dynamic",
        "enhanced",
        "enhanced_calibrated",
    }
    assert internal_model("dynamic", "thesis_sedan").params == SEDAN  # preset name resolves
    assert internal_model("enhanced", SEDAN).tire == "pacejka"
    assert internal_model("kinematic", SEDAN).tire is None
    with pytest.raises(ValueError, match="unknown internal model"):
        internal_model("warp", SEDAN)
    with pytest.raises(ValueError, match="ModelConfig"):
        internal_model("dynamic", SEDAN, LINEAR)
    with pytest.raises(ValueError, match="speed"):
        steady_state("enhanced", SEDAN, 0.0, 0.1)
    with pytest.raises(ValueError, match="unknown internal model"):
        make("map", internal_model="warp")
    with pytest.raises(ValueError, match="sideslip"):
        make("kapania_gerdes", sideslip="sometimes")
    with pytest.raises(ValueError, match="direction"):
        make("map", direction="sideways")


# --- Kapania & Gerdes pieces -----------------------------------------------------------------
def test_fiala_inverse_is_exact_on_the_stick_branch_and_clips_at_the_peak():
    stiffness, load, mu = 80000.0, 7357.5, 0.9
    slide = math.atan(3.0 * mu * load / stiffness)
    for slip in np.linspace(-0.99 * slide, 0.99 * slide, 41):
        force = fiala_lateral(slip, load, stiffness, mu)[0]
        recovered, saturated = fiala_slip_for_force(force, stiffness, load, mu)
        assert recovered == pytest.approx(slip, abs=1e-9) and not saturated
    assert fiala_slip_for_force(2.0 * mu * load, stiffness, load, mu) == (
        pytest.approx(slide),
        True,
    )


def test_kapania_gerdes_feedforward_signs_and_understeer():
    controller = make("kapania_gerdes")
    controller.reset(circle(15.0, speed=5.0), SEDAN)
    left = controller.feedforward_terms(1 / 15.0, 10.0)
    right = controller.feedforward_terms(-1 / 15.0, 10.0)
    assert left["steer_ff"] > 0 and right["steer_ff"] == pytest.approx(-left["steer_ff"])
    assert left["slip_front"] > 0 and left["slip_rear"] > 0  # ISO: force and slip share a sign
    # The sedan understeers (K > 0): at small a_y the steer exceeds the kinematic L kappa by K a_y
    # (the linear handling diagram); near the limit the Fiala axles add more (nonlinear).
    radius = 150.0
    for speed, low in ((6.0, True), (30.0, False)):
        lateral = speed**2 / radius
        terms = controller.feedforward_terms(1 / radius, speed)
        paper = (
            SEDAN.wheelbase / radius + terms["slip_front"] - terms["slip_rear"]
        )  # small-angle form
        assert terms["steer_ff"] == pytest.approx(paper, rel=0.005)
        excess = terms["steer_ff"] - SEDAN.wheelbase / radius
        if low:
            assert excess == pytest.approx(SEDAN.understeer_gradient * lateral, rel=0.02)
        else:
            assert excess > 1.3 * SEDAN.understeer_gradient * lateral


# --- closed loop -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", CONTROLLERS)
def test_converges_onto_a_circle_from_a_one_metre_offset(name):
    path = circle(15.0, speed=5.0)
    trajectory = rollout(
        ModelPlant(SEDAN),
        make(name),
        path,
        SEDAN,
        initial=start_observation(path, lateral_offset=1.0),
    )
    assert trajectory.completed and not trajectory.diverged
    assert final_half_rms(trajectory) < 0.05
    assert abs(trajectory["cte"][-1]) < 0.05
    assert np.all(np.isfinite(trajectory["steer_command"]))


@pytest.mark.parametrize("name", CONTROLLERS)
def test_tracks_the_ellipse_without_divergence(name):
    path = ellipse(speed=5.5)
    trajectory = rollout(ModelPlant(SEDAN), make(name), path, SEDAN)
    assert trajectory.completed and not trajectory.diverged
    assert final_half_rms(trajectory) < 0.3  # its 5 m-radius ends are beyond the 24 deg steer limit


def test_kapania_gerdes_without_beta_ss_keeps_the_papers_steady_state_error():
    # Kapania & Gerdes' reason for beta_ss: on the path the car's heading is off the tangent by the
    # body slip, so plain lookahead feedback settles at e ~ x_LA * beta (~0.9 m here).
    path = circle(15.0, speed=5.0)
    trajectory = rollout(ModelPlant(SEDAN), make("kapania_gerdes", sideslip="none"), path, SEDAN)
    assert not trajectory.diverged
    settled = trajectory["cte"][len(trajectory) // 2 :]
    assert np.mean(settled) > 0.5  # left of the path = inside this counter-clockwise circle


@pytest.mark.parametrize("name", CONTROLLERS)
def test_f1tenth_circle(name):
    path = circle(2.0, speed=3.0)
    trajectory = rollout(
        ModelPlant(F1TENTH),
        make(name),
        path,
        F1TENTH,
        initial=start_observation(path, lateral_offset=0.2),
    )
    assert trajectory.completed and not trajectory.diverged
    assert final_half_rms(trajectory) < 0.02


# --- signs -----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", CONTROLLERS)
def test_signs(name):
    controller = make(name)
    path = straight()

    def steer(y=0.0, yaw=0.0, p=path):
        controller.reset(p, SEDAN)
        return controller.step(Observation(0.0, 1.0, y, yaw, v_x=5.0))[0].steer

    assert steer(y=0.5) < 0 < steer(y=-0.5)  # left of the path -> steer right
    assert steer(yaw=0.1) < 0 < steer(yaw=-0.1)  # pointing left -> steer right
    assert steer() == pytest.approx(0.0, abs=1e-9)
    curve = circle(15.0, speed=5.0)
    controller.reset(curve, SEDAN)
    assert controller.step(start_observation(curve))[0].steer > 0  # on a left curve -> steer left


@pytest.mark.parametrize("internal", ["kinematic", "kinematic_friction", "dynamic"])
@pytest.mark.parametrize("name", CONTROLLERS)
def test_other_internal_models_drive(name, internal):
    controller = make(name, internal_model=internal)
    path = circle(15.0, speed=5.0)
    controller.reset(path, SEDAN)
    command, info = controller.step(start_observation(path))
    assert 0 < command.steer <= SEDAN.steer_max and info["internal_model"] == internal


def test_registered():
    assert {"map", "kapania_gerdes"} <= set(names())


# --- never NaN, never out of limits -----------------------------------------------------------
_finite = dict(allow_nan=False, allow_infinity=False)
observations = st.builds(
    Observation,
    time=st.floats(0.0, 1e3, **_finite),
    x=st.floats(-200.0, 200.0, **_finite),
    y=st.floats(-200.0, 200.0, **_finite),
    yaw=st.floats(-20.0, 20.0, **_finite),
    v_x=st.floats(-10.0, 80.0, **_finite),
    v_y=st.floats(-20.0, 20.0, **_finite),
    yaw_rate=st.floats(-5.0, 5.0, **_finite),
    steer=st.floats(-0.5, 0.5, **_finite),
    roll=st.floats(-0.3, 0.3, **_finite),
)
_CONTROLLERS = {}


@pytest.mark.parametrize("name", CONTROLLERS)
@settings(max_examples=50, deadline=None)
@given(observation=observations, use_f1tenth=st.booleans())
def test_never_nan_or_out_of_limits(name, observation, use_f1tenth):
    vehicle = F1TENTH if use_f1tenth else SEDAN
    controller = _CONTROLLERS.setdefault(name, make(name))
    controller.reset(ellipse(speed=5.5), vehicle)
    for _ in range(2):
        command, _info = controller.step(observation)
        assert math.isfinite(command.steer) and math.isfinite(command.drive_force)
        assert abs(command.steer) <= vehicle.steer_max
        assert (
            vehicle.mass * vehicle.accel_min
            <= command.drive_force
            <= vehicle.mass * vehicle.accel_max
        )
