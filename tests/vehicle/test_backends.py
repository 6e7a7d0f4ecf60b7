"""Every backend of the vehicle equations against the compiled kernels.

One set of equations, three transcriptions: the compiled kernels (``derivatives_packed``,
``planar.planar_forces``: the reference here), the batch kernels of
:mod:`forceinv.vehicle.sampling` (MPPI) and the CasADi twin :mod:`forceinv.vehicle.symbolic`
(MPC; exact and smooth variants).  Where the formulas are the same the backends agree to
1e-9 relative; where they differ the test says why and checks where the difference is
inactive or bounds it.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from forceinv.params import load_preset
from forceinv.vehicle import (
    dynamic,
    enhanced,
    kinematic_body,
    planar,
    resistance_force,
    sampling,
    symbolic,
)
from forceinv.vehicle import parameter_vector as pv
from forceinv.vehicle.parameter_vector import ModelConfig
from forceinv.vehicle.resistance import resistance_force_packed

SEDAN = load_preset("thesis_sedan")


def _relative_error(got, reference) -> float:
    got, reference = np.asarray(got, float), np.asarray(reference, float)
    return float(np.max(np.abs(got - reference) / (1.0 + np.abs(reference))))


def _random_state(rng, n_states: int, physical: bool) -> tuple[np.ndarray, np.ndarray]:
    """A state/command pair above the kinematic switch speed.

    ``physical`` keeps the point inside the normal operating range (moderate
    slip, |v_x r| below the friction limit, drive force inside the friction
    circle), where the smooth NLP model must agree with the kernels too.
    """
    state = np.zeros(n_states)
    state[:3] = rng.uniform(-50.0, 50.0, 3)
    if physical:
        v_x = rng.uniform(2.0, 20.0)
        steer = rng.uniform(-0.1, 0.1) * min(
            1.0, 6.0 * SEDAN.wheelbase / v_x**2
        )  # slip well below the peak
        yaw_rate = v_x * math.tan(steer) / SEDAN.wheelbase
        state[3:6] = v_x, rng.uniform(-0.02, 0.02) * v_x, yaw_rate
        command = np.array([rng.uniform(-1500.0, 1500.0), steer + rng.uniform(-0.01, 0.01)])
    else:
        state[3:6] = rng.uniform(0.6, 30.0), rng.uniform(-3.0, 3.0), rng.uniform(-1.5, 1.5)
        command = np.array([rng.uniform(-6000.0, 6000.0), rng.uniform(-0.45, 0.45)])
    if n_states == 9:
        state[6:] = rng.uniform(-0.05, 0.05), rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.4)
        if physical:
            state[8] = command[1]
    return state, command


MODELS = [
    ("enhanced full", enhanced, enhanced.pack(SEDAN)),
    ("enhanced no roll", enhanced, enhanced.pack(SEDAN, ModelConfig(roll=False))),
    (
        "enhanced no roll, no lag",
        enhanced,
        enhanced.pack(SEDAN, ModelConfig(roll=False, steering_lag=False)),
    ),
    ("enhanced fiala", enhanced, enhanced.pack(SEDAN, ModelConfig(tire="fiala"))),
    ("enhanced dugoff", enhanced, enhanced.pack(SEDAN, ModelConfig(tire="dugoff", aero=False))),
    (
        "enhanced linear",
        enhanced,
        enhanced.pack(SEDAN.replace(rolling_resistance=0.01), ModelConfig(tire="linear")),
    ),
    ("dynamic", dynamic, dynamic.pack(SEDAN)),
    ("kinematic", kinematic_body, kinematic_body.pack(SEDAN)),
    ("kinematic friction", kinematic_body, kinematic_body.pack(SEDAN, friction_limited=True)),
]


# ------------------------------------------------------------------ CasADi twin
@pytest.mark.parametrize("label, module, p", MODELS, ids=[m[0] for m in MODELS])
def test_casadi_model_matches_the_compiled_kernels(label, module, p):
    """The exact transcription agrees with derivatives_packed to ~1e-9 everywhere above the
    switch speed (saturated tires, lifted wheels, friction-limited drive force included).
    The low-speed kinematic branch is not transcribed (the MPC hands over below min_speed)."""
    exact = symbolic.dynamics_function(module, p, smooth=False)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(400):
        state, command = _random_state(rng, len(module.STATE), physical=False)
        reference = module.derivatives_packed(state, command, p)
        got = np.asarray(exact(state, command)).ravel()
        worst = max(worst, _relative_error(got, reference))
    assert worst < 1e-9, worst


@pytest.mark.parametrize("label, module, p", MODELS[:7], ids=[m[0] for m in MODELS[:7]])
def test_smooth_nlp_model_agrees_inside_the_friction_circle(label, module, p):
    """The NLP's smooth variant replaces the friction-circle clamp by softplus corners (width
    1 % of the peak force) and drops the lifted-wheel clamp, so it differs from the kernels
    only near the circle: inside the operating range the difference is bounded by 1e-4."""
    smooth = symbolic.dynamics_function(module, p, smooth=True)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(300):
        state, command = _random_state(rng, len(module.STATE), physical=True)
        reference = module.derivatives_packed(state, command, p)
        got = np.asarray(smooth(state, command)).ravel()
        worst = max(worst, _relative_error(got, reference))
    assert worst < 1e-4, worst


def test_smooth_friction_limit_saturates_like_the_kernel():
    """Far outside the circle the smooth limit gives the kernel's sqrt((mu Fz)^2 - Fy^2)."""
    p = dynamic.pack(SEDAN)
    demand, lateral, load = ca.SX.sym("d"), ca.SX.sym("fy"), ca.SX.sym("fz")
    limit = ca.Function(
        "limit",
        [demand, lateral, load],
        [symbolic.friction_limited_longitudinal(demand, lateral, load, p, 3000.0, True)],
    )
    room = math.sqrt((0.9 * 3000.0) ** 2 - 1500.0**2)
    assert float(limit(1.0e4, 1500.0, 3000.0)) == pytest.approx(room, rel=1e-3)
    assert float(limit(-1.0e4, 1500.0, 3000.0)) == pytest.approx(-room, rel=1e-3)
    assert float(limit(100.0, 1500.0, 3000.0)) == pytest.approx(100.0, rel=1e-9)


NAMED = [
    ("dynamic", None, dynamic, dynamic.pack(SEDAN)),
    ("enhanced", None, enhanced, enhanced.pack(SEDAN)),
    (
        "enhanced",
        ModelConfig(roll=False, tire="fiala"),
        enhanced,
        enhanced.pack(SEDAN, ModelConfig(roll=False, tire="fiala")),
    ),
    ("kinematic_friction", None, kinematic_body, kinematic_body.pack(SEDAN, friction_limited=True)),
]


@pytest.mark.parametrize(
    "name, config, module, p", NAMED, ids=["dynamic", "enhanced", "enhanced fiala", "kinematic"]
)
def test_derivatives_function_by_name_is_the_compiled_model(name, config, module, p):
    """The public ``derivatives_function(model, params, config)`` is the kernel's twin."""
    function = symbolic.derivatives_function(name, SEDAN, config)
    assert function.name_in() == ["state", "command"] and function.name_out() == ["state_dot"]
    rng = np.random.default_rng(5)
    for _ in range(100):
        state, command = _random_state(rng, len(module.STATE), physical=False)
        got = np.asarray(function(state, command)).ravel()
        assert _relative_error(got, module.derivatives_packed(state, command, p)) < 1e-9
    with pytest.raises(ValueError, match="bicycle"):
        symbolic.derivatives_function("bicycle", SEDAN)


# ------------------------------------------------------------------ batch kernel
CONFIGS = [
    ModelConfig(),
    ModelConfig(roll=False, tire="fiala"),
    ModelConfig(tire="dugoff", lateral_load_transfer=False),
    ModelConfig(tire="linear", aero=False),
]


@pytest.mark.parametrize("config", CONFIGS, ids=["pacejka", "fiala", "dugoff", "linear"])
def test_rollout_accelerations_are_the_planar_kernel(config):
    """planar_accelerations (no Jacobian; Fiala evaluated from tan(alpha), fastmath) returns
    planar_forces' accelerations, the low-speed branch and tires sliding beyond 90 degrees
    included."""
    p = enhanced.pack(SEDAN.replace(rolling_resistance=0.01), config)
    rng = np.random.default_rng(11)
    for _ in range(500):
        v_x, v_y, yaw_rate = rng.uniform(0.0, 25.0), rng.uniform(-2.0, 2.0), rng.uniform(-1.0, 1.0)
        force, steer, transfer = (
            rng.uniform(-6000, 6000),
            rng.uniform(-0.45, 0.45),
            rng.uniform(-4000, 4000),
        )
        reference = planar.planar_forces(v_x, v_y, yaw_rate, force, steer, transfer, p)
        got = sampling.planar_accelerations(v_x, v_y, yaw_rate, force, steer, transfer, p)
        expected = (
            reference[planar.R_DVX],
            reference[planar.R_DVY],
            reference[planar.R_DR],
            reference[planar.R_LATERAL_ACCEL],
        )
        assert np.allclose(got, expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("label, module, p", MODELS, ids=[m[0] for m in MODELS])
def test_batch_step_rates_are_the_compiled_derivatives(label, module, p):
    """One semi-implicit Euler substep of ``sampling.advance`` with a constant input moves the
    velocities (and roll rate, road-wheel steer) by h times derivatives_packed at the start:
    the batch kernel's load transfer, roll moment, lag and kinematic branch are the models'.
    (The pose uses the updated velocities, so it is left out.)"""
    kind = sampling.KIND_KINEMATIC if module is kinematic_body else sampling.KIND_PLANAR
    lag = p[pv.P_STEER_LAG] if module is enhanced and p[pv.P_LAG] > 0.5 else 0.0
    rng = np.random.default_rng(13)
    h = 1e-3
    slots = [3, 4, 5]
    if module is enhanced:
        slots += [7] if p[pv.P_ROLL] > 0.5 else []
        slots += [8] if lag > 0.0 else []
    for _ in range(200):
        state, command = _random_state(rng, len(module.STATE), physical=False)
        batch_state = np.zeros(sampling.N_STATE)
        batch_state[: state.size] = state
        start = batch_state.copy()
        accel = command[0] / SEDAN.mass
        sampling.advance(
            batch_state, accel, command[1], accel, command[1], p, kind, h, 1, SEDAN.mass, lag
        )
        reference = module.derivatives_packed(state, np.array([accel * SEDAN.mass, command[1]]), p)
        rates = (batch_state - start) / h
        for slot in slots:
            scale = 1.0 + abs(reference[slot]) + abs(start[slot]) / h * 1e-12
            assert abs(rates[slot] - reference[slot]) / scale < 1e-9, (
                slot,
                rates[slot],
                reference[slot],
            )


# ------------------------------------------------------------------ resistance
def test_one_resistance_law_for_every_backend():
    """resistance_force (VehicleParams: drag always on; packed: the aero switch), the compiled
    kernel and the CasADi twin give the same force, scalar or array."""
    params = SEDAN.replace(rolling_resistance=0.012)
    speeds = np.array([-3.0, 0.0, 0.05, 1.0, 12.0, 40.0])
    assert (
        params.drag_factor
        == 0.5 * params.air_density * params.drag_coefficient * params.frontal_area
    )
    expected = params.drag_factor * speeds * np.abs(
        speeds
    ) + params.rolling_resistance_force * np.tanh(speeds / 0.2)
    assert np.allclose(resistance_force(speeds, params), expected, rtol=1e-12, atol=1e-12)
    v = ca.SX.sym("v")
    for config in (ModelConfig(), ModelConfig(aero=False)):
        p = enhanced.pack(params, config)
        twin = ca.Function("resist", [v], [symbolic.resistance_force(v, p)])
        for speed in speeds:
            kernel = resistance_force_packed(speed, p)
            assert resistance_force(float(speed), p) == pytest.approx(kernel, rel=1e-12, abs=1e-12)
            assert float(twin(speed)) == pytest.approx(kernel, rel=1e-12, abs=1e-12)
        assert np.allclose(
            resistance_force(speeds, p),
            [resistance_force_packed(s, p) for s in speeds],
            rtol=1e-12,
            atol=1e-12,
        )
    assert resistance_force(12.0, params) == pytest.approx(
        resistance_force_packed(12.0, enhanced.pack(params))
    )


def test_vehicle_import_does_not_load_casadi():
    """The CasADi twin is imported explicitly; forceinv.vehicle and the controller registry
    do not need it."""
    import subprocess
    import sys

    code = (
        "import sys, forceinv.vehicle; from forceinv.control import make; make('stanley'); "
        "print('casadi' in sys.modules)"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "False"
