"""The shipped MuJoCo calibrations: current, physical, and better than the preset on MuJoCo.

These tests evaluate the shipped files on fresh MuJoCo runs (a reduced
held-out set, a coast-down and steady circles at conditions the calibration
was not trained on); the full calibration itself is exercised by
``forceinv calibrate`` and, reduced, by the slow test at the end.
"""

import tomllib

import pytest

from forceinv import params
from forceinv.calibration import fit as fitting
from forceinv.calibration import pipeline
from forceinv.calibration.manoeuvres import (
    ManoeuvreSpec,
    characteristic_speed,
    default_manoeuvres,
    kinematic_steer,
    run_all,
    run_manoeuvre,
)
from forceinv.calibration.store import shipped_path
from forceinv.params import GRAVITY
from forceinv.plants import ModelPlant
from forceinv.plants.mujoco import MujocoPlant

PRESETS = ("thesis_sedan", "f1tenth")
PLANT_MU = 1.0


def _shipped(name):
    entry = shipped_path(name, "mujoco", "contact")
    assert entry is not None, f"presets/calibrated/{name}_mujoco.toml is missing"
    data = tomllib.loads(entry.read_text())
    return params.from_dict(data, source=entry.name), data.get("description", "")


@pytest.mark.parametrize("name", PRESETS)
def test_the_shipped_calibration_is_current_and_physical(name):
    preset = params.load_preset(name)
    calibrated, description = _shipped(name)
    expected = pipeline.fingerprint(preset, "mujoco", "contact", PLANT_MU)
    assert pipeline.stored_fingerprint(description) == expected, (
        f"{name}_mujoco.toml is stale (preset, MuJoCo model or recipe changed): regenerate it with "
        f"forceinv calibrate --plant mujoco --preset {name} "
        f"--out src/forceinv/presets/calibrated/{name}_mujoco.toml"
    )
    assert "held-out" in description and "forceinv calibrate" in description
    # only the fitted fields differ from the preset
    changed = {
        k for k, v in calibrated.to_dict()["vehicle"].items() if preset.to_dict()["vehicle"][k] != v
    }
    changed |= {
        f"tire_{k}"
        for k, v in calibrated.to_dict()["tire"].items()
        if preset.to_dict()["tire"][k] != v
    }
    assert changed <= {
        "mu",
        "steer_lag",
        "drag_coefficient",
        "rolling_resistance",
        "tire_cornering_stiffness_front",
        "tire_cornering_stiffness_rear",
    }
    # MuJoCo's contact tires are ~10x stiffer than the preset (plant docstring)
    assert calibrated.tire.cornering_stiffness_front > 5 * preset.tire.cornering_stiffness_front
    assert calibrated.tire.cornering_stiffness_rear > 5 * preset.tire.cornering_stiffness_rear
    assert 0.85 * PLANT_MU < calibrated.mu < 1.1 * PLANT_MU  # the plant's ground friction
    assert calibrated.steer_lag == pytest.approx(preset.steer_lag, rel=0.15)  # the plant's actuator
    # drag is applied by the plant as the preset's; the wheels' spin inertia (+5 % effective mass)
    # makes the effective coefficient ~5 % lower
    assert 0.9 < calibrated.drag_coefficient / preset.drag_coefficient < 1.0


@pytest.fixture(scope="module", params=PRESETS)
def heldout_runs(request):
    name = request.param
    preset = params.load_preset(name)
    logs = run_all(
        MujocoPlant(preset, mu=PLANT_MU),
        preset,
        default_manoeuvres(preset, "heldout", reduced=True),
    )
    return name, preset, logs


def test_the_calibration_predicts_held_out_mujoco_runs_better_than_the_preset(heldout_runs):
    name, preset, logs = heldout_runs
    calibrated, _ = _shipped(name)
    windows = fitting.make_windows(logs, horizon=fitting.EVAL_HORIZON)
    scales = fitting.channel_scales(windows)
    before = fitting.prediction_error(preset, windows, scales)
    after = fitting.prediction_error(calibrated, windows, scales)
    assert after.normalized < 0.5 * before.normalized, (before.describe(), after.describe())
    assert after.channels["yaw_rate"] < 0.4 * before.channels["yaw_rate"]
    assert after.channels["v_y"] < 0.2 * before.channels["v_y"]
    for kind in after.by_kind:
        if kind != "coast_down":
            assert after.by_kind[kind] < before.by_kind[kind], kind


@pytest.mark.parametrize("name", PRESETS)
def test_a_mujoco_coast_down_matches_the_calibrated_model_within_half_a_percent(name):
    """Speed lost in 5 s from 3.5 sqrt(g L) (sedan 17 m/s, F1TENTH 6.3 m/s): within 0.5 %."""
    preset = params.load_preset(name)
    calibrated, _ = _shipped(name)
    spec = ManoeuvreSpec("coast_down", 3.5 * characteristic_speed(preset), duration=5.0)
    plant = run_manoeuvre(MujocoPlant(preset, mu=PLANT_MU), preset, spec).summary
    model = run_manoeuvre(ModelPlant(calibrated), preset, spec).summary
    loss_plant = plant["start_speed"] - plant["end_speed"]
    loss_model = model["start_speed"] - model["end_speed"]
    assert loss_model == pytest.approx(loss_plant, rel=0.005)
    raw = run_manoeuvre(ModelPlant(preset), preset, spec).summary  # the preset loses ~4-5 % more
    assert abs(raw["start_speed"] - raw["end_speed"] - loss_plant) > 0.03 * loss_plant


@pytest.mark.parametrize("name, tolerance", [("thesis_sedan", 0.03), ("f1tenth", 0.045)])
def test_a_mujoco_steady_circle_matches_the_calibrated_model(name, tolerance):
    """Steady yaw rate and lateral acceleration at 2.8 sqrt(g L), 0.45 mu g (not a training
    condition): within 3 % (sedan) / 4.5 % (F1TENTH); the preset is off by 9-23 %."""
    preset = params.load_preset(name)
    calibrated, _ = _shipped(name)
    speed = 2.8 * characteristic_speed(preset)
    spec = ManoeuvreSpec(
        "circle", speed, kinematic_steer(preset, speed, 0.45 * preset.mu * GRAVITY), 4.0
    )
    plant = run_manoeuvre(MujocoPlant(preset, mu=PLANT_MU), preset, spec).summary
    model = run_manoeuvre(ModelPlant(calibrated), preset, spec).summary
    raw = run_manoeuvre(ModelPlant(preset), preset, spec).summary
    for quantity in ("yaw_rate", "lateral_accel"):
        assert model[quantity] == pytest.approx(plant[quantity], rel=tolerance), quantity
        assert abs(raw[quantity] / plant[quantity] - 1) > 2 * tolerance, quantity
    assert model["v_y"] == pytest.approx(plant["v_y"], abs=0.15 * abs(plant["v_y"]))


@pytest.mark.slow
def test_a_reduced_mujoco_calibration_beats_the_preset_on_held_out_runs():
    result = pipeline.calibrate("f1tenth", "mujoco", reduced=True)
    assert result.heldout_after.normalized < 0.5 * result.heldout_before.normalized
    assert (
        result.params.tire.cornering_stiffness_front
        > 5 * result.preset.tire.cornering_stiffness_front
    )
