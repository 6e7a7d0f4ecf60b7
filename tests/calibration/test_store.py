"""forceinv.calibration.store.calibrated_params.

Preset for the model plant, shipped file, cache, staleness.
"""

import pytest

from forceinv import params
from forceinv.calibration import pipeline, store

SEDAN = params.load_preset("thesis_sedan")


@pytest.fixture(autouse=True)
def isolated(monkeypatch, tmp_path):
    monkeypatch.setenv(store.CACHE_ENV, str(tmp_path / "cache"))
    store.clear_memo()
    yield
    store.clear_memo()


def _stub(monkeypatch, value):
    calls = []

    def calibrate(preset, name, tire, plant_mu):
        calls.append((name, tire, plant_mu))
        return value, f"stub [fingerprint {'0' * 16}]"

    monkeypatch.setattr(store, "_calibrate", calibrate)
    return calls


def test_the_model_plant_calibration_is_the_preset_itself(monkeypatch):
    """The model plant is the enhanced model with the preset: nothing to fit (test_fit checks
    that a fit against it recovers the preset)."""
    calls = _stub(monkeypatch, None)
    assert store.calibrated_params("thesis_sedan", "model") == SEDAN
    assert store.calibrated_params("f1tenth", "model") == params.load_preset("f1tenth")
    assert not calls


@pytest.mark.parametrize("name", ["thesis_sedan", "f1tenth"])
def test_mujoco_uses_the_shipped_file_without_calibrating(monkeypatch, capsys, name):
    calls = _stub(monkeypatch, None)
    result = store.calibrated_params(name, "mujoco")
    shipped = params.from_dict(__import__("tomllib").loads(store.shipped_path(name).read_text()))
    assert result == shipped and not calls
    assert capsys.readouterr().err == ""
    assert store.calibrated_params(name, "mujoco") is result  # memoised


def test_calibrated_files_do_not_show_up_as_presets():
    names = params.preset_names()
    assert "thesis_sedan" in names and "f1tenth" in names
    assert not [n for n in names if "calibrated" in n or n.endswith("_mujoco")]
    with pytest.raises(ValueError, match="unknown preset"):
        params.load_preset("thesis_sedan_mujoco")


def test_an_unshipped_preset_is_calibrated_once_and_cached(monkeypatch, capsys, tmp_path):
    own = tmp_path / "my_car.toml"
    params.save(SEDAN.replace(mass=1600.0, name="my_car"), own)
    fitted = SEDAN.replace(mass=1600.0, mu=0.97, name="my_car_mujoco_calibrated")
    calls = _stub(monkeypatch, fitted)
    assert store.calibrated_params(str(own), "mujoco") == fitted
    err = capsys.readouterr().err
    assert "calibrating once" in err and "my_car" in err and str(tmp_path / "cache") in err
    assert calls == [("my_car", "contact", 1.0)]
    cached = list((tmp_path / "cache" / "calibrated").glob("my_car_mujoco_contact_*.toml"))
    assert len(cached) == 1
    # a new process (memo cleared) reads the cache and does not calibrate again
    store.clear_memo()
    assert store.calibrated_params(str(own), "mujoco") == fitted
    assert len(calls) == 1 and capsys.readouterr().err == ""
    # another tire mode or plant friction is another calibration
    store.calibrated_params(str(own), "mujoco", tire="calibrated", plant_mu=0.8)
    assert calls[-1] == ("my_car", "calibrated", 0.8)


def test_a_stale_shipped_file_is_not_used(monkeypatch, capsys, tmp_path):
    stale = tmp_path / "thesis_sedan_mujoco.toml"
    params.save(SEDAN.replace(mu=0.5), stale, description="old [fingerprint 0123456789abcdef]")
    monkeypatch.setattr(store, "shipped_path", lambda *args: stale)
    fresh = SEDAN.replace(mu=0.99)
    calls = _stub(monkeypatch, fresh)
    assert store.calibrated_params("thesis_sedan", "mujoco") == fresh
    assert len(calls) == 1
    assert "recalibrating" in capsys.readouterr().err


def test_the_fingerprint_follows_the_preset_and_the_plant():
    base = pipeline.fingerprint(SEDAN, "mujoco")
    assert base == pipeline.fingerprint(SEDAN.replace(name="renamed"), "mujoco")
    assert base != pipeline.fingerprint(SEDAN.replace(yaw_inertia=2600.0), "mujoco")
    assert base != pipeline.fingerprint(SEDAN, "mujoco", tire="calibrated")
    assert base != pipeline.fingerprint(SEDAN, "mujoco", plant_mu=0.9)
    assert pipeline.stored_fingerprint(f"text [fingerprint {base}, recipe v1]") == base
    assert pipeline.stored_fingerprint("no fingerprint here") is None


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(preset="thesis_sedan", plant="gazebo"), "unknown plant"),
        (dict(preset="no_such_car", plant="mujoco"), "neither a preset"),
        (dict(preset="thesis_sedan", plant="mujoco", tire="slick"), "unknown tire mode"),
        (dict(preset="thesis_sedan", plant="mujoco", plant_mu=-1.0), "plant_mu"),
    ],
)
def test_bad_store_requests_are_clear_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        store.calibrated_params(**kwargs)
