"""`forceinv mjcf`: the preset's MuJoCo car as a standalone file that MuJoCo loads."""

import re
import xml.etree.ElementTree as ElementTree

import pytest

from forceinv import cli, params
from forceinv.adapters import export_mjcf
from forceinv.adapters.mjcf import parse_patch
from forceinv.errors import OptionError

mujoco = pytest.importorskip("mujoco")

CAR_BODIES = {"chassis", "wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"}
ACTUATORS = {"steer_servo_fl", "steer_servo_fr", "drive_fl", "drive_fr", "drive_rl", "drive_rr"}


def _names(model, kind, count):
    return {mujoco.mj_id2name(model, kind, i) for i in range(count)}


@pytest.mark.parametrize("name", params.preset_names())
def test_every_preset_exports_a_model_mujoco_loads_with_the_cars_parts(name):
    xml = export_mjcf(name)
    model = mujoco.MjModel.from_xml_string(xml)
    assert CAR_BODIES <= _names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
    assert _names(model, mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu) == ACTUATORS
    preset = params.load_preset(name)
    assert sum(model.body_mass) == pytest.approx(preset.mass, rel=1e-9)
    # standalone: nothing is read from a file (meshes, textures, includes)
    root = ElementTree.fromstring(xml)
    assert not [element.tag for element in root.iter() if "file" in element.attrib]
    assert root.find("include") is None


def test_the_cli_prints_the_model_with_patches(capsys):
    assert cli.main(["mjcf", "--preset", "f1tenth", "--patches", "ice,2,0,1,1,0.3",
                     "oil,4,1,2,1,0.5", "--mu", "0.9"]) == 0
    xml = capsys.readouterr().out
    model = mujoco.MjModel.from_xml_string(xml)
    geoms = _names(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom)
    assert {"patch_ice", "patch_oil"} <= geoms
    assert model.pair_friction[0][0] == pytest.approx(0.9)
    assert xml == export_mjcf("f1tenth", mu=0.9, patches=[("ice", 2, 0, 1, 1, 0.3),
                                                           ("oil", 4, 1, 2, 1, 0.5)])


def test_the_cli_writes_a_file_that_loads_from_its_path(tmp_path, capsys):
    out = tmp_path / "models" / "car.xml"
    assert cli.main(["mjcf", "--preset", "thesis_sedan", "--out", str(out)]) == 0
    assert capsys.readouterr().out == ""
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nu == len(ACTUATORS)


def test_a_parameter_file_works_like_a_preset(tmp_path):
    path = params.save(params.load_preset("f1tenth").replace(mass=4.0), tmp_path / "car.toml")
    model = mujoco.MjModel.from_xml_string(export_mjcf(str(path)))
    assert sum(model.body_mass) == pytest.approx(4.0)


@pytest.mark.parametrize("argv,message", [
    (["--patches", "ice,2,0"], "expected NAME,X,Y,SIZE_X,SIZE_Y,MU"),
    (["--patches", "ice,2,0,a,1,0.3"], "must be numbers"),
    (["--patches", "ice,2,0,1,1,7"], "mu=7.0"),
    (["--preset", "nope"], "neither a preset"),
    (["--mu", "0"], "invalid mu"),
])
def test_mistakes_are_one_line_errors(argv, message, capsys):
    assert cli.main(["mjcf", *argv]) == 2
    err = capsys.readouterr().err
    assert re.search(re.escape(message), err) and err.count("\n") == 1


def test_parse_patch():
    patch = parse_patch(" ice , 1, -2, 3, 4, 0.25")
    assert (patch.name, patch.x, patch.y, patch.size_x, patch.size_y, patch.mu) == (
        "ice", 1.0, -2.0, 3.0, 4.0, 0.25)
    with pytest.raises(OptionError):
        parse_patch("bad name,0,0,1,1,0.3")
