"""The fit: it recovers a model plant's own parameters, and rejects bad input clearly."""

import math

import numpy as np
import pytest

from forceinv import params
from forceinv.calibration import fit as fitting
from forceinv.calibration.manoeuvres import (
    ManoeuvreSpec,
    default_manoeuvres,
    run_all,
    run_manoeuvre,
)
from forceinv.plants import ModelPlant

SEDAN = params.load_preset("thesis_sedan")
F1TENTH = params.load_preset("f1tenth")
# The model plant is the enhanced model; rolling resistance is made non-zero so its
# recovery is tested.
TRUTH = {
    "thesis_sedan": SEDAN.replace(rolling_resistance=0.012),
    "f1tenth": F1TENTH.replace(rolling_resistance=0.02),
}
PERTURBED = {
    "cornering_stiffness_front": 1.4,
    "cornering_stiffness_rear": 0.7,
    "mu": 1.15,
    "steer_lag": 2.0,
    "drag_coefficient": 0.6,
    "rolling_resistance": 0.5,
}


@pytest.fixture(scope="module", params=sorted(TRUTH))
def model_logs(request):
    truth = TRUTH[request.param]
    plant = ModelPlant(truth)
    train = run_all(plant, truth, default_manoeuvres(truth, "train", reduced=True))
    heldout = run_all(plant, truth, default_manoeuvres(truth, "heldout", reduced=True))
    return truth, train, heldout


def _value(p, name):
    return fitting.FIT_PARAMETERS[name].value(p)


def test_calibrating_against_the_model_plant_recovers_its_parameters(model_logs):
    truth, train, heldout = model_logs
    start = {name: _value(truth, name) * factor for name, factor in PERTURBED.items()}
    result = fitting.fit(train, truth, heldout, initial=start)
    assert result.success, result.message
    for name in (
        "cornering_stiffness_front",
        "cornering_stiffness_rear",
        "steer_lag",
        "drag_coefficient",
    ):
        assert result.after[name] == pytest.approx(_value(truth, name), rel=0.02), name
    assert result.after["mu"] == pytest.approx(truth.mu, rel=0.03)
    assert result.after["rolling_resistance"] == pytest.approx(truth.rolling_resistance, rel=0.05)
    # the fitted model predicts the held-out runs essentially exactly; the perturbed start does not
    start_error = fitting.evaluate(
        truth.replace(**{fitting.FIT_PARAMETERS[k].key: v for k, v in start.items()}),
        heldout,
        result.scales,
    )
    assert result.heldout_after.normalized < 1e-2 < start_error.normalized
    assert result.params.mass == truth.mass and result.params.yaw_inertia == truth.yaw_inertia


def test_the_steady_state_guess_is_close_for_the_model_plant(model_logs):
    truth, train, _ = model_logs
    guess = fitting.steady_state_guess(train, truth)
    assert guess["cornering_stiffness_front"] == pytest.approx(
        truth.tire.cornering_stiffness_front, rel=0.2
    )
    assert guess["cornering_stiffness_rear"] == pytest.approx(
        truth.tire.cornering_stiffness_rear, rel=0.2
    )


def test_prediction_errors_are_zero_for_the_truth_and_grow_with_error(model_logs):
    truth, train, _ = model_logs
    windows = fitting.make_windows(train, horizon=1.0)
    scales = fitting.channel_scales(windows)
    exact = fitting.prediction_error(truth, windows, scales)
    assert exact.normalized < 1e-5 and exact.diverged == 0
    wrong = fitting.prediction_error(
        truth.replace(tire_cornering_stiffness_rear=0.5 * truth.tire.cornering_stiffness_rear),
        windows,
        scales,
    )
    assert wrong.normalized > 0.1
    assert set(wrong.by_kind) == {log.spec.kind for log in train}


def test_a_fit_with_no_coast_downs_leaves_the_resistances_alone_and_says_so(model_logs):
    truth, train, _ = model_logs
    lateral = [log for log in train if log.spec.kind != "coast_down"]
    result = fitting.fit(
        lateral,
        truth,
        fitted=("drag_coefficient", "rolling_resistance", "steer_lag"),
        initial={"drag_coefficient": 0.5 * truth.drag_coefficient},
    )
    assert result.after["drag_coefficient"] == pytest.approx(0.5 * truth.drag_coefficient)
    assert any("resistance" in note for note in result.notes)
    assert result.after["steer_lag"] == pytest.approx(truth.steer_lag, rel=1e-3)
    assert result.heldout_after is None and math.isnan(result.heldout_rmse)


def test_bad_fit_input_is_rejected():
    log = run_manoeuvre(ModelPlant(SEDAN), SEDAN, ManoeuvreSpec("circle", 10.0, 0.02, 1.2))
    with pytest.raises(ValueError, match="no manoeuvre logs"):
        fitting.make_windows([])
    with pytest.raises(ValueError, match="shorter than"):
        fitting.make_windows([log], horizon=5.0)
    other = run_manoeuvre(
        ModelPlant(SEDAN, dt=0.002), SEDAN, ManoeuvreSpec("circle", 10.0, 0.02, 1.2)
    )
    with pytest.raises(ValueError, match="one dt"):
        fitting.make_windows([log, other])
    with pytest.raises(ValueError, match="unknown fitted parameter"):
        fitting.fit([log], SEDAN, fitted=("wheelbase",))
    with pytest.raises(ValueError, match="unfitted parameter"):
        fitting.fit([log], SEDAN, fitted=("mu",), initial={"steer_lag": 0.1})
    broken = run_manoeuvre(ModelPlant(SEDAN), SEDAN, ManoeuvreSpec("circle", 10.0, 0.02, 1.2))
    broken.states[5, 4] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        fitting.make_windows([broken])


def test_the_table_lists_every_fitted_parameter_and_both_error_sets(model_logs):
    truth, train, heldout = model_logs
    result = fitting.fit(train, truth, heldout, fitted=("steer_lag",), initial={"steer_lag": 0.1})
    table = result.table()
    assert "steer_lag" in table and "held-out normalised RMSE" in table and "training v_y" in table
    assert result.parameter_rows() == [
        ("steer_lag", truth.steer_lag, result.after["steer_lag"], "s")
    ]
