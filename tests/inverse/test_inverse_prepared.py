"""Solver: the prepared solver equals the one-shot solve; batch, per-call weights, bad settings."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forceinv.inverse import METHODS, BatchResult, InverseResult, Solver, Target, solve
from forceinv.vehicle import dynamic, enhanced

from .conftest import FREE_YAW, SEDAN, dynamic_state, enhanced_state

GRIP_ACCEL = SEDAN.mu * 9.81
P_DYNAMIC = dynamic.pack(SEDAN)
P_ENHANCED = enhanced.pack(SEDAN)

states = st.tuples(st.floats(0.0, 40.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
demands = st.tuples(st.floats(-1.3 * GRIP_ACCEL, 1.3 * GRIP_ACCEL),
                    st.floats(-1.3 * GRIP_ACCEL, 1.3 * GRIP_ACCEL), st.floats(-5.0, 5.0))
starts = st.one_of(st.none(), st.tuples(st.floats(-2e4, 2e4), st.floats(-0.6, 0.6)))


def _same(a: InverseResult, b: InverseResult) -> None:
    """Bit-for-bit equal outputs (every field is read from the same output vector)."""
    np.testing.assert_array_equal(a._out, b._out)
    assert a.as_dict() == b.as_dict()


@settings(max_examples=60, deadline=None)
@given(states, demands, starts, st.sampled_from(METHODS), st.sampled_from(["dynamic",
                                                                          "enhanced"]))
def test_solver_solve_equals_the_one_shot_solve(state, demand, start, method, which):
    model, p = (dynamic, P_DYNAMIC) if which == "dynamic" else (enhanced, P_ENHANCED)
    x = dynamic_state(*state) if which == "dynamic" else enhanced_state(*state, roll=0.01)
    solver = Solver(model, p, method, max_iter=40, weights=FREE_YAW)
    prepared = solver.solve(x, Target(*demand), warm_start=start)
    one_shot = solve(model, p, x, Target(*demand), method=method, u0=start, max_iter=40,
                     weights=FREE_YAW)
    _same(prepared, one_shot)


@pytest.mark.parametrize("method", METHODS)
def test_batch_equals_a_loop_of_solves(method, p_enhanced):
    rng = np.random.default_rng(5)
    n = 40
    targets = rng.uniform(-1.2 * GRIP_ACCEL, 1.2 * GRIP_ACCEL, size=(n, 3))
    targets[:, 2] = rng.uniform(-2.0, 2.0, n)
    x = np.array([enhanced_state(rng.uniform(3.0, 30.0), rng.uniform(-0.5, 0.5),
                                 rng.uniform(-0.5, 0.5)) for _ in range(n)])
    x[3, 3] = 0.2  # one low-speed demand
    solver = Solver(enhanced, p_enhanced, method, max_iter=60)
    batch = solver.solve_batch(x, targets)
    assert isinstance(batch, BatchResult) and len(batch) == n
    for i in range(n):
        single = solver.solve(x[i], targets[i])
        _same(batch[i], single)
        assert batch.reasons[i] == single.reason
        assert batch.converged[i] == single.converged
        assert batch.feasible[i] == single.feasible
        assert batch.iterations[i] == single.iterations
    assert batch.u.shape == (n, 2) and batch.residual.shape == (n, 3)
    # A shared state, per-demand warm starts and per-demand weights.
    starts = rng.uniform(-1.0, 1.0, size=(n, 2)) * [5000.0, 0.3]
    weights = np.column_stack([np.ones(n), np.ones(n), np.linspace(0.0, 1.0, n)])
    batch = solver.solve_batch(x[0], targets, warm_starts=starts, weights=weights)
    for i in range(n):
        _same(batch[i], solver.solve(x[0], targets[i], warm_start=starts[i],
                                     weights=tuple(weights[i])))


def test_per_call_weights_equal_a_solver_built_with_them(p_enhanced):
    rng = np.random.default_rng(8)
    solver = Solver(enhanced, p_enhanced)
    for yaw_weight in np.linspace(0.0, 1.0, 11):
        weights = (1.0, 1.0, float(yaw_weight))
        built = Solver(enhanced, p_enhanced, weights=weights)
        x = enhanced_state(rng.uniform(5.0, 25.0), 0.1, 0.2)
        target = Target(*rng.uniform(-6.0, 6.0, 3))
        _same(solver.solve(x, target, weights=weights), built.solve(x, target))
        _same(solver.solve(x, target, weights=list(weights)), built.solve(x, target))
        _same(solver.solve(x, target, warm_start=(100.0, 0.02), weights=weights),
              built.solve(x, target, warm_start=(100.0, 0.02)))
    # The prepared weights are untouched by per-call weights.
    assert solver.weights == (1.0, 1.0, 0.2)


def test_prepared_solver_copies_its_parameters(p_dynamic):
    p = p_dynamic.copy()
    solver = Solver(dynamic, p, weights=FREE_YAW)
    before = solver.solve(dynamic_state(9.0), (1.0, 2.0, 0.0))
    p[:] = 0.0
    _same(solver.solve(dynamic_state(9.0), (1.0, 2.0, 0.0)), before)
    assert solver.method == "lm_scaled" and solver.tol == 1e-6 and solver.max_iter == 50
    assert "lm_scaled" in repr(solver)


def test_solver_from_vehicle_params_and_model_name(sedan):
    solver = Solver("dynamic", sedan, "newton", weights=FREE_YAW)
    result = solver.solve(dynamic_state(9.0), [1.0, 2.0, 0.0])
    assert result.converged
    _same(result, solve("dynamic", sedan, dynamic_state(9.0), [1.0, 2.0, 0.0],
                        method="newton", weights=FREE_YAW))


@pytest.mark.parametrize("kwargs,match", [
    ({"method": "gradient"}, "unknown inverse method"),
    ({"model": "bicycle"}, "model"),
    ({"max_iter": -1}, "max_iter"),
    ({"max_iter": 2.5}, "max_iter"),
    ({"max_iter": True}, "max_iter"),
    ({"tol": 0.0}, "tol"),
    ({"tol": "small"}, "tol"),
    ({"weights": (1.0, 1.0)}, "weights"),
    ({"weights": (0.0, 0.0, 0.0)}, "weights"),
    ({"weights": (1.0, math.nan, 0.0)}, "weights"),
    ({"scale": (1.0, -1.0)}, "scale"),
    ({"scale": "big"}, "scale"),
    ({"jacobian": "numeric"}, "jacobian"),
    ({"min_speed": -1.0}, "min_speed"),
])
def test_bad_settings_raise_a_value_error_naming_the_field(kwargs, match, p_dynamic):
    call = {"model": dynamic, **kwargs}
    model = call.pop("model")
    with pytest.raises(ValueError, match=match):
        Solver(model, p_dynamic, **call)


@pytest.mark.parametrize("call,match", [
    (lambda s: s.solve(dynamic_state(7.0), (1.0, 2.0, 0.0), weights=(1.0, -1.0, 0.0)),
     "weights"),
    (lambda s: s.solve(dynamic_state(7.0), (1.0, 2.0, 0.0), warm_start=(1.0,)), "u0"),
    (lambda s: s.solve(dynamic_state(7.0), (math.nan, 2.0, 0.0)), "finite"),
    (lambda s: s.solve_batch(dynamic_state(7.0), np.zeros((4, 2))), "targets"),
    (lambda s: s.solve_batch(np.zeros((3, 6)), np.zeros((4, 3))), "states"),
    (lambda s: s.solve_batch(dynamic_state(7.0), np.zeros((4, 3)), warm_starts=np.zeros(3)),
     "warm_starts"),
    (lambda s: s.solve_batch(dynamic_state(7.0), np.zeros((4, 3)),
                             weights=[[1.0, 1.0, 0.0]] * 3 + [[0.0, 0.0, 0.0]]), "weights"),
    (lambda s: s.solve_batch(dynamic_state(7.0), [[1.0, 0.0, 0.0], [math.inf, 0.0, 0.0]]),
     "demand 1"),
])
def test_bad_calls_raise_a_value_error(call, match, p_dynamic):
    with pytest.raises(ValueError, match=match):
        call(Solver(dynamic, p_dynamic))


def test_batch_accepts_targets_as_objects(p_dynamic):
    solver = Solver(dynamic, p_dynamic, weights=FREE_YAW)
    targets = [Target(1.0, 2.0, 0.0), Target(-2.0, 1.0, 0.0)]
    batch = solver.solve_batch(dynamic_state(8.0), targets)
    assert batch.converged.all() and batch.reasons.tolist() == ["converged", "converged"]
    assert batch.feasible.all() and batch.residual_norm.max() <= 1e-6


def test_any_array_layout_gives_the_same_result(p_enhanced):
    """The compiled entry point is taken for exact types only; strided, read-only or
    listed inputs go through numba's dispatcher (or are converted) and agree bit for bit."""
    solver = Solver(enhanced, p_enhanced, weights=FREE_YAW)
    x = enhanced_state(12.0, 0.2, 0.1, roll=0.02)
    target = Target(1.0, 4.0, 0.0)
    reference = solver.solve(x, target)
    strided = np.repeat(x, 2)[::2]
    frozen = x.copy()
    frozen.flags.writeable = False
    for state in (strided, frozen, x.tolist()):
        _same(solver.solve(state, target), reference)
        _same(solver.solve(state, target, warm_start=(10.0, 0.0)),
              solver.solve(x, target, warm_start=(10.0, 0.0)))
    p_frozen = p_enhanced.copy()
    p_frozen.flags.writeable = False
    _same(solve(enhanced, p_frozen, x, target, weights=FREE_YAW), reference)


def test_public_surface():
    import forceinv.inverse as inverse

    assert {"Solver", "BatchResult", "InverseResult", "solve"} <= set(inverse.__all__)
    assert all(hasattr(inverse, name) for name in inverse.__all__)


@pytest.mark.parametrize("method", ["lm_scaled", "newton", "adam"])
def test_a_large_batch_runs_in_parallel_and_equals_a_loop_of_solves(method, p_enhanced):
    """From PARALLEL_MIN_DEMANDS demands on the rows are spread over numba's threads; every
    row is still exactly the solve of that demand alone."""
    from forceinv.inverse.kernel import PARALLEL_MIN_DEMANDS

    rng = np.random.default_rng(12)
    n = 3 * PARALLEL_MIN_DEMANDS
    targets = rng.uniform(-1.3 * GRIP_ACCEL, 1.3 * GRIP_ACCEL, size=(n, 3))
    targets[:, 2] = 0.0
    x = enhanced_state(9.0, 0.1, 0.2, roll=0.01)
    solver = Solver(enhanced, p_enhanced, method, max_iter=80, weights=FREE_YAW)
    batch = solver.solve_batch(x, targets)
    for i in range(n):
        _same(batch[i], solver.solve(x, Target(*targets[i])))
    assert 0 < batch.converged.sum() < n  # both kinds of demand are in the batch
    starts = rng.uniform(-1.0, 1.0, size=(n, 2)) * [5000.0, 0.3]
    weights = np.column_stack([np.ones(n), np.ones(n), np.linspace(0.0, 1.0, n)])
    batch = solver.solve_batch(x, targets, warm_starts=starts, weights=weights)
    for i in range(0, n, 7):
        _same(batch[i], solver.solve(x, targets[i], warm_start=starts[i],
                                     weights=tuple(weights[i])))
    # The first bad demand is named, as in the serial loop.
    targets[n - 5, 1] = math.nan
    targets[n - 2, 0] = math.inf
    with pytest.raises(ValueError, match=f"demand {n - 5} "):
        solver.solve_batch(x, targets)


def test_the_fast_path_keeps_every_input_check(p_enhanced):
    """Solver.solve's fast path (a float64 vector and a Target) checks the state's length
    and finiteness in the compiled kernel and raises the same clear errors."""
    solver = Solver(enhanced, p_enhanced, weights=FREE_YAW)
    target = Target(1.0, 3.0, 0.0)
    x = enhanced_state(10.0)
    for bad in (math.nan, math.inf, -math.inf):
        state = x.copy()
        state[4] = bad
        with pytest.raises(ValueError, match="finite"):
            solver.solve(state, target)
    with pytest.raises(ValueError, match="state"):
        solver.solve(x[:-1], target)
    with pytest.raises(ValueError, match="state"):
        solver.solve(np.append(x, 0.0), target)
    with pytest.raises(ValueError, match="state"):
        solver.solve(x.reshape(1, -1).repeat(2, axis=0), target)
    reference = solver.solve(x, target)
    assert reference.converged and reference.reason == "converged"
    _same(solver.solve(x, [1.0, 3.0, 0.0]), reference)  # the checked path agrees
    _same(solver.solve(x.astype(np.float32).astype(np.float64), target), reference)
    assert solver.solve(x, Target(40.0, 0.0, 0.0)).reason == "unreachable"


@pytest.mark.parametrize("method", METHODS)
def test_batch_rows_do_not_depend_on_their_neighbours(method, p_enhanced):
    """A batch reuses one problem and one work vector per block of rows: solving the rows in
    another order (other neighbours, other blocks) gives every row bit for bit."""
    from forceinv.inverse.kernel import BATCH_BLOCKS

    rng = np.random.default_rng(21)
    n = 3 * BATCH_BLOCKS + 5  # several rows per block, blocks of unequal size
    targets = rng.uniform(-1.3 * GRIP_ACCEL, 1.3 * GRIP_ACCEL, size=(n, 3))
    x = np.array([enhanced_state(rng.uniform(0.2, 30.0), rng.uniform(-0.5, 0.5),
                                 rng.uniform(-0.5, 0.5), roll=0.01) for _ in range(n)])
    solver = Solver(enhanced, p_enhanced, method, max_iter=60)
    batch = solver.solve_batch(x, targets)
    order = rng.permutation(n)
    shuffled = solver.solve_batch(x[order], targets[order])
    np.testing.assert_array_equal(shuffled._out, batch._out[order])
    serial = solver.solve_batch(x[:40], targets[:40])  # below PARALLEL_MIN_DEMANDS: one loop
    np.testing.assert_array_equal(serial._out, batch._out[:40])
    assert len(set(batch.reasons)) >= 2
