import math
import re
import subprocess
import sys

import pytest

from forceinv import params
from forceinv.errors import ParameterError


def test_thesis_sedan_is_table_1():
    p = params.load_preset("thesis_sedan")
    assert (p.mass, p.yaw_inertia, p.roll_inertia) == (1500.0, 2500.0, 500.0)
    assert (p.wheelbase, p.cg_to_front, p.cg_to_rear, p.track_width, p.cg_height) == (
        2.5, 1.25, 1.25, 1.4, 0.5)
    assert p.tire.cornering_stiffness_front == 80000.0
    assert p.tire.cornering_stiffness_rear == 90000.0
    assert (p.tire.pacejka_shape, p.tire.pacejka_curvature, p.tire.load_exponent) == (
        1.9,
        0.97,
        0.3,
    )
    assert p.mu == 0.9
    assert (p.roll_stiffness, p.roll_damping) == (25000.0, 2000.0)
    assert (p.drag_coefficient, p.frontal_area, p.air_density, p.steer_lag) == (
        0.35,
        2.2,
        1.225,
        0.05,
    )
    assert math.degrees(p.steer_max) == pytest.approx(24.0, abs=1e-12)
    assert (p.accel_min, p.accel_max) == (-3.0, 2.5)
    # The 5.6 m kinematic minimum radius the closed-loop issue relies on.
    assert p.min_turn_radius == pytest.approx(5.615, abs=1e-3)


def test_f1tenth_matches_the_gym():
    p = params.load_preset("f1tenth")
    assert (p.mass, p.cg_to_front, p.cg_to_rear, p.yaw_inertia, p.cg_height) == (
        3.74,
        0.15875,
        0.17145,
        0.04712,
        0.074,
    )
    assert p.mu == 1.0489 and p.steer_max == 0.4189
    # C_alpha = mu C_S F_z0 with the gym's C_Sf = 4.718, C_Sr = 5.4562
    assert p.tire.cornering_stiffness_front / (p.mu * p.static_load_front) == pytest.approx(
        4.718, rel=1e-3
    )
    assert p.tire.cornering_stiffness_rear / (p.mu * p.static_load_rear) == pytest.approx(
        5.4562, rel=1e-3
    )


@pytest.mark.parametrize("name", ["cr_ford_escort", "cr_bmw_320i", "cr_vw_vanagon"])
def test_commonroad_presets_recover_cornering_coefficients(name):
    p = params.load_preset(name)
    c_s = 21.92 / 1.0489
    assert p.tire.cornering_stiffness_front / (p.mu * p.static_load_front) == pytest.approx(
        c_s, rel=1e-9
    )
    assert p.tire.cornering_stiffness_rear / (p.mu * p.static_load_rear) == pytest.approx(
        c_s, rel=1e-9
    )


def test_bmw_320i_values():
    p = params.load_preset("cr_bmw_320i")
    assert p.mass == pytest.approx(1093.3, abs=0.1)
    assert p.cg_to_front == pytest.approx(1.156, abs=1e-3)
    assert p.cg_to_rear == pytest.approx(1.422, abs=1e-3)
    assert p.steer_max == 1.066


def test_every_preset_loads_and_is_listed():
    names = params.preset_names()
    assert {"thesis_sedan", "f1tenth", "cr_ford_escort", "cr_bmw_320i", "cr_vw_vanagon"} <= set(
        names
    )
    for name in names:
        assert params.load_preset(name).name == name
        assert params.preset_description(name)


@pytest.mark.parametrize(
    "field,value,needle",
    [
        ("mass", -1.0, "mass=-1.0"),
        ("yaw_inertia", 0.0, "yaw_inertia=0.0"),
        ("mu", 0.0, "mu=0.0"),
        ("wheelbase", 3.0, "wheelbase=3.0"),
        ("accel_min", 1.0, "accel_min=1.0"),
        ("drive_split", 1.5, "drive_split=1.5"),
        ("mass", float("nan"), "mass=nan"),
    ],
)
def test_invalid_values_name_the_field(field, value, needle):
    p = params.load_preset("thesis_sedan")
    with pytest.raises(ValueError, match=needle.replace("(", r"\(")):
        p.replace(**{field: value})


def test_invalid_tire_value():
    p = params.load_preset("thesis_sedan")
    with pytest.raises(ValueError, match="cornering_stiffness_rear"):
        p.replace(tire_cornering_stiffness_rear=-5.0)


def test_round_trip_through_a_file(tmp_path):
    p = params.load_preset("f1tenth").replace(mu=0.8)
    path = params.save(p, tmp_path / "car.toml", description="test car")
    assert params.load(path) == p


def test_unknown_preset_lists_choices():
    with pytest.raises(ValueError, match="available presets: .*thesis_sedan"):
        params.load_preset("warp_drive")


def test_bad_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle\nmass = 1")
    with pytest.raises(ValueError, match="not a valid TOML"):
        params.load(bad)
    bad.write_text('[vehicle]\nmass = "heavy"\n')
    with pytest.raises(ValueError, match="mass='heavy' must be a number"):
        params.load(bad)
    bad.write_text(
        "[vehicle]\nmass = 1.0\n[tire]\ncornering_stiffness_front = 1.0\n"
        "cornering_stiffness_rear = 1.0\n"
    )
    with pytest.raises(ValueError, match="missing required"):
        params.load(bad)
    bad.write_text("[vehicle]\nmasss = 1.0\n")
    with pytest.raises(ValueError, match="unknown \\[vehicle\\] key"):
        params.load(bad)
    with pytest.raises(ValueError, match="not found"):
        params.load(tmp_path / "missing.toml")


# Issue 12, finding 10: physically absurd but positive parameters are rejected, with the field,
# the value and the accepted range in the message.
@pytest.mark.parametrize(
    "changes,needle",
    [
        ({"yaw_inertia": 1e-12}, "yaw_inertia=1e-12"),
        ({"yaw_inertia": 1e9}, "yaw_inertia=1000000000.0"),
        ({"mass": 1e308}, "mass=1e+308"),
        ({"mass": 0.01}, "mass=0.01"),
        ({"cg_height": 1e-4}, "cg_height=0.0001"),
        ({"track_width": 80.0}, "track_width=80.0"),
        ({"cg_to_front": 60.0, "cg_to_rear": 60.0, "wheelbase": 120.0}, "=60.0"),
        ({"roll_inertia": 1e-12}, "roll_inertia=1e-12"),
        ({"tire_cornering_stiffness_front": 1e-3}, "cornering_stiffness_front=0.001"),
        ({"tire_cornering_stiffness_rear": 1e12}, "cornering_stiffness_rear=1000000000000.0"),
        ({"accel_max": 1e300}, "accel_max=1e+300"),
        ({"accel_min": -1e300}, "accel_min=-1e+300"),
        ({"steer_rate_max": 1e6}, "steer_rate_max=1000000.0"),
        ({"steer_lag": 1e6}, "steer_lag=1000000.0"),
        ({"roll_stiffness": 1e300}, "roll_stiffness=1e+300"),
        ({"drag_coefficient": 1e300}, "drag_coefficient=1e+300"),
        ({"rolling_resistance": 5.0}, "rolling_resistance=5.0"),
    ],
)
def test_absurd_but_positive_values_are_rejected_with_the_range(changes, needle):
    p = params.load_preset("thesis_sedan")
    with pytest.raises(ParameterError) as info:
        p.replace(**changes)
    message = str(info.value)
    assert needle in message and re.search(r"must lie in [\[(]-?[0-9.]+, ", message)
    assert "\n" not in message


def test_every_shipped_and_calibrated_preset_is_plausible():
    from importlib import resources

    folder = resources.files("forceinv") / "presets" / "calibrated"
    files = [entry for entry in folder.iterdir() if entry.name.endswith(".toml")]
    assert files
    for entry in files:
        with resources.as_file(entry) as file:
            params.load(file)
    for name in params.preset_names():
        params.load_preset(name)


def test_bounds_and_files_modules_are_re_exported_from_params():
    from forceinv import param_bounds, param_files, params

    for module in (param_bounds, param_files):
        for name in module.__all__:
            assert getattr(params, name) is getattr(module, name), name
            assert name in params.__all__, name
    # Either module may be imported first (param_files builds the dataclasses lazily).
    for first in ("forceinv.param_files", "forceinv.param_bounds"):
        code = (f"import {first}; from forceinv.params import load_preset; "
                "print(load_preset('f1tenth').name)")
        output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                check=True, timeout=120).stdout.strip()
        assert output == "f1tenth"
