"""forceinv.internal_model: one registry and one resolver for every model-based consumer."""

import subprocess
import sys

import numpy as np
import pytest

from forceinv import control, params
from forceinv.bench.experiment import ResolvedRun, RunSpec, resolve
from forceinv.calibration import store
from forceinv.control.inverse_settings import (
    CurvatureFeedbackSettings,
    InverseSettings,
    SpeedLoopSettings,
)
from forceinv.control.kapania_gerdes import KapaniaGerdesSettings
from forceinv.control.map_pursuit import MAPSettings
from forceinv.errors import OptionError, ParameterError, PathError
from forceinv.internal_model import (
    INTERNAL_MODELS,
    InternalModel,
    internal_model_names,
    resolve_internal_model,
)
from forceinv.vehicle import dynamic, enhanced, kinematic_body
from forceinv.vehicle.parameter_vector import ModelConfig

SEDAN = params.load_preset("thesis_sedan")
LINEAR = ModelConfig.all_off("linear")


@pytest.fixture
def isolated_store(monkeypatch, tmp_path):
    monkeypatch.setenv(store.CACHE_ENV, str(tmp_path / "cache"))
    store.clear_memo()
    yield
    store.clear_memo()


def test_the_registry_is_one_table_of_every_name():
    assert internal_model_names() == (
        "kinematic",
        "kinematic_friction",
        "dynamic",
        "enhanced",
        "enhanced_calibrated",
    )
    assert set(INTERNAL_MODELS) == set(internal_model_names())


@pytest.mark.parametrize("name, module, packed", [
    ("kinematic", kinematic_body, lambda: kinematic_body.pack(SEDAN, friction_limited=False)),
    ("kinematic_friction", kinematic_body,
     lambda: kinematic_body.pack(SEDAN, friction_limited=True)),
    ("dynamic", dynamic, lambda: dynamic.pack(SEDAN)),
    ("enhanced", enhanced, lambda: enhanced.pack(SEDAN)),
    ("enhanced_calibrated", enhanced, lambda: enhanced.pack(SEDAN)),  # model plant: the preset
])
def test_each_name_resolves_to_its_module_and_packed_vector(name, module, packed):
    model = resolve_internal_model(name, SEDAN)
    assert isinstance(model, InternalModel) and model.name == name and model.module is module
    np.testing.assert_array_equal(model.packed, packed())
    assert resolve_internal_model(model) is model
    assert model.friction_limited == (name != "kinematic")
    assert (model.tire is None) == (module is kinematic_body)


def test_parameters_may_be_a_preset_name_or_a_file_and_mu_is_replaced(tmp_path):
    assert resolve_internal_model("dynamic", "thesis_sedan").params == SEDAN
    own = params.save(SEDAN.replace(mass=1600.0), tmp_path / "car.toml")
    assert resolve_internal_model("enhanced", own).params.mass == 1600.0
    assert resolve_internal_model("enhanced", SEDAN, mu=0.6).params == SEDAN.replace(mu=0.6)
    linear = resolve_internal_model("enhanced", SEDAN, LINEAR)
    assert linear.config == LINEAR and linear.tire == "linear"
    assert linear.controller_options() == {"internal_model": "enhanced", "internal_params": SEDAN,
                                           "internal_config": LINEAR}


@pytest.mark.parametrize("call, error, message", [
    (lambda: resolve_internal_model("warp", SEDAN), OptionError, "unknown internal model"),
    (lambda: resolve_internal_model("dynamic", SEDAN, LINEAR), OptionError, "ModelConfig"),
    (lambda: resolve_internal_model("enhanced"), ParameterError, "needs vehicle parameters"),
    (lambda: resolve_internal_model("enhanced", 3.0), ParameterError, "VehicleParams"),
    (lambda: resolve_internal_model("enhanced", SEDAN, plant="gazebo"), OptionError, "plant"),
    (lambda: resolve_internal_model("enhanced", SEDAN, mu=-1.0), OptionError, "mu"),
    (lambda: resolve_internal_model(resolve_internal_model("dynamic", SEDAN), SEDAN), OptionError,
     "already resolved"),
])
def test_resolution_errors_are_clear(call, error, message):
    with pytest.raises(error, match=message):
        call()


def test_the_calibrated_model_uses_the_shipped_mujoco_file(isolated_store, monkeypatch):
    monkeypatch.setattr(store, "_calibrate", lambda *args: pytest.fail("must not calibrate"))
    model = resolve_internal_model("enhanced_calibrated", "thesis_sedan", plant="mujoco")
    assert model.params == store.calibrated_params("thesis_sedan", "mujoco")
    assert model.params != SEDAN and model.family == "enhanced"
    by_value = resolve_internal_model("enhanced_calibrated", SEDAN, plant="mujoco")
    assert by_value.params == model.params  # the parameters find their shipped file by name


def test_a_missing_calibration_is_an_error_naming_the_command_not_a_silent_fit(
        isolated_store, monkeypatch, tmp_path):
    monkeypatch.setattr(store, "_calibrate", lambda *args: pytest.fail("must not calibrate"))
    own = params.save(SEDAN.replace(mass=1600.0, name="my_car"), tmp_path / "my_car.toml")
    with pytest.raises(ParameterError, match="forceinv calibrate --plant mujoco --preset my_car"):
        resolve_internal_model("enhanced_calibrated", own, plant="mujoco")


def test_every_model_based_controller_takes_an_internal_model_object():
    model = resolve_internal_model("dynamic", SEDAN.replace(mu=0.7))
    for name in ("curvature_feedback_inverse", "body_accel_inverse", "map", "kapania_gerdes"):
        controller = control.make(name, internal_model=model)
        controller.reset(_circle(), SEDAN)
        assert controller.internal is model and controller.internal_model_name == "dynamic"
    with pytest.raises(OptionError, match="already resolved"):
        control.make("map", internal_model=model, internal_params=SEDAN)


def test_preset_names_for_internal_parameters_work_for_every_controller():
    for name in ("curvature_feedback_inverse", "map", "kapania_gerdes"):
        controller = control.make(name, internal_model="dynamic", internal_params="f1tenth")
        controller.reset(_circle(), SEDAN)
        assert controller.internal.params == params.load_preset("f1tenth")


def _circle():
    from forceinv.paths import circle
    return circle(15.0, speed=5.0)


# --- settings objects -------------------------------------------------------------------------
def test_flat_options_and_settings_objects_build_the_same_controller():
    flat = control.make("curvature_feedback_inverse", kp_heading=0.9, max_iter=5, speed_gain=2.0)
    grouped = control.make("curvature_feedback_inverse", inverse=InverseSettings(max_iter=5),
                           speed=SpeedLoopSettings(speed_gain=2.0),
                           feedback=CurvatureFeedbackSettings(kp_heading=0.9))
    for group in ("inverse", "speed", "feedback"):
        assert getattr(flat, group) == getattr(grouped, group)
    assert control.make("full_state_lm_inverse").inverse.yaw_weight == 0.2  # its own default
    assert control.make("map", direction="heading").pursuit == MAPSettings(direction="heading")
    assert control.make("kapania_gerdes", k_p=0.1).steering == KapaniaGerdesSettings(k_p=0.1)


@pytest.mark.parametrize("name, options, message", [
    ("curvature_feedback_inverse", {"kp_heding": 0.9}, "kp_heding"),
    ("lookahead_inverse", {"kp_heading": 0.9}, "kp_heading"),
    ("curvature_feedback_inverse", {"max_iter": 0}, "max_iter"),
    ("curvature_feedback_inverse", {"alpha": 1.0}, "alpha"),
    ("curvature_feedback_inverse", {"schedule_speed": 0.0}, "schedule_speed"),
    ("curvature_feedback_inverse", {"method": "magic"}, "method"),
    ("curvature_feedback_inverse", {"inverse": SpeedLoopSettings()}, "inverse"),
    ("lookahead_inverse", {"debias": "no"}, "debias"),
    ("map", {"lookahead_min": 2.0, "lookahead_max": 1.0}, "lookahead_max"),
    ("map", {"speed_gain": 1.0}, "speed_gain"),
    ("kapania_gerdes", {"k_p": -1.0}, "k_p"),
])
def test_bad_options_are_option_errors_naming_the_option(name, options, message):
    with pytest.raises(OptionError, match=message):
        control.make(name, **options)


# --- one run spec, resolved once ---------------------------------------------------------------
def test_a_spec_resolves_once_into_the_objects_of_its_run():
    run = resolve(RunSpec("map", "circle", 4.0, internal_model="kinematic", mu_assumed=0.8))
    assert isinstance(run, ResolvedRun)
    assert run.vehicle == SEDAN and run.internal_model.name == "kinematic"
    assert (
        run.internal_model.params.mu == 0.8
        and run.controller.internal_choice.model is run.internal_model
    )
    assert run.prepared.original is run.original


def test_a_parameter_file_as_internal_model_is_the_enhanced_model_with_the_assumed_mu(tmp_path):
    own = params.save(SEDAN.replace(mass=1600.0), tmp_path / "car.toml")
    run = resolve(RunSpec("kapania_gerdes", "circle", 4.0, internal_model=str(own),
                          mu_assumed=0.7))
    assert run.internal_model.name == "enhanced"
    assert run.internal_model.params == SEDAN.replace(mass=1600.0, mu=0.7)


@pytest.mark.parametrize("spec, error, message", [
    (dict(controller="map", path="circle", speed=-1.0), OptionError, "invalid speed"),
    (dict(controller="map", path="moon", speed=4.0), PathError, "unknown path"),
    (dict(controller="map", path="circle", speed=4.0, preset="nope"), ParameterError,
     "neither a preset"),
    (dict(controller="stanley", path="circle", speed=4.0, internal_model="dynamic"), OptionError,
     "has no internal model"),
    (dict(controller="map", path="circle", speed=4.0, internal_model="warp"), OptionError,
     "unknown internal model"),
])
def test_spec_errors_are_typed(spec, error, message):
    with pytest.raises(error, match=message):
        resolve(RunSpec(**spec))


def test_planning_does_not_import_control():
    code = ("import sys, forceinv.planning.cornering, forceinv.planning.steady_state; "
            "sys.exit(any(m.startswith('forceinv.control') for m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
