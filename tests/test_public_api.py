"""Every subpackage states its public surface, and the heavy parts load lazily."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

PACKAGES = ["forceinv", "forceinv.control", "forceinv.plants", "forceinv.plants.mujoco",
            "forceinv.planning", "forceinv.paths", "forceinv.sim", "forceinv.calibration",
            "forceinv.bench", "forceinv.params", "forceinv.interfaces", "forceinv.errors",
            "forceinv.adapters", "forceinv.envs", "forceinv.inverse", "forceinv.vehicle",
            "forceinv.progress", "forceinv.files", "forceinv.hardware", "forceinv.odometry"]


@pytest.mark.parametrize("name", PACKAGES)
def test_all_is_stated_and_every_name_resolves(name):
    module = importlib.import_module(name)
    assert isinstance(module.__all__, list) and module.__all__
    assert len(set(module.__all__)) == len(module.__all__)
    for public in module.__all__:
        assert getattr(module, public) is not None, f"{name}.{public}"
        assert public in dir(module)


def test_users_find_the_main_classes_without_knowing_the_module():
    import forceinv
    from forceinv.paths import Path
    from forceinv.planning import FrontEnd
    from forceinv.plants import ModelPlant, MujocoPlant
    from forceinv.sim import rollout

    assert Path.__module__ == "forceinv.paths.path"
    assert FrontEnd.__module__ == "forceinv.planning.frontend"
    assert ModelPlant.__module__ == "forceinv.plants.model_plant"
    assert MujocoPlant.__module__ == "forceinv.plants.mujoco.plant"
    assert rollout.__module__ == "forceinv.sim.rollout"
    assert forceinv.control.make is not None  # subpackages load on attribute access


def test_version_comes_from_the_package_metadata():
    import forceinv

    assert isinstance(forceinv.__version__, str) and forceinv.__version__[0].isdigit()


def test_lazy_imports():
    code = ("import sys, forceinv, forceinv.plants, forceinv.plants.mujoco, forceinv.bench; "
            "light = not any(m in sys.modules for m in ('mujoco', 'casadi', 'matplotlib')); "
            "forceinv.plants.MujocoPlant; "
            "print(light, 'mujoco' in sys.modules)")
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True, timeout=300).stdout.strip()
    assert output == "True True"
