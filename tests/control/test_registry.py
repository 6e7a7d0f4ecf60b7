"""The lazy controller registry: a static name -> module table, imports on demand, clear errors."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

from forceinv import control
from forceinv.control import base
from forceinv.errors import OptionError


def run_python(code: str) -> str:
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True, timeout=300)
    return result.stdout.strip()


@pytest.mark.parametrize("name", sorted(base.CONTROLLER_MODULES))
def test_every_table_entry_imports_and_registers_its_class_under_that_name(name):
    module = importlib.import_module(base.CONTROLLER_MODULES[name])
    cls = control.controller_class(name)
    assert cls.name == name
    assert cls.__module__ == module.__name__
    assert issubclass(cls, control.Controller)


def test_names_are_the_table_and_need_no_import():
    assert control.names() == sorted(base.CONTROLLER_MODULES)
    imported = run_python("import sys, forceinv.control as c; c.names(); "
                          "print(sorted(m for m in sys.modules "
                          "if m.startswith('forceinv.control.')))")
    assert "stanley" not in imported and "mpc" not in imported


def test_make_stanley_does_not_import_casadi():
    output = run_python("import sys, forceinv.control; forceinv.control.make('stanley'); "
                        "print('casadi' in sys.modules, 'forceinv.control.mpc' in sys.modules)")
    assert output == "False False"


def test_lazy_mpc_attribute_imports_only_on_access():
    output = run_python("import sys, forceinv.control as c; before = 'casadi' in sys.modules; "
                        "from forceinv.control import MPC; "
                        "print(before, MPC is c.controller_class('mpc'))")
    assert output == "False True"


def test_every_public_name_resolves_and_none_but_mpc_may_bring_casadi():
    output = run_python(
        "import sys, forceinv.control as c; "
        "light = [n for n in c.__all__ if n != 'MPC' and getattr(c, n) is not None]; "
        "print(len(light) == len(c.__all__) - 1, 'casadi' in sys.modules, "
        "c.MPC is c.controller_class('mpc'))")
    assert output == "True False True"
    weights_only = run_python("import sys; from forceinv.control import Weights, MpcSettings; "
                              "print('casadi' in sys.modules)")
    assert weights_only == "False"


def test_register_refuses_a_name_missing_from_the_table():
    with pytest.raises(RuntimeError, match="CONTROLLER_MODULES"):
        base.register("warp_drive")


def test_unknown_name_lists_the_controllers():
    with pytest.raises(OptionError,
                       match="unknown controller 'warp_drive'; choose one of .*stanley"):
        control.make("warp_drive")
    with pytest.raises(OptionError):
        control.controller_class("warp_drive")


def test_unknown_option_is_named_with_the_accepted_ones():
    with pytest.raises(OptionError, match=r"unknown option kk for controller 'stanley'; "
                                          r"accepted: k, k_soft, speed_ki, speed_kp"):
        control.make("stanley", kk=1.0)


def test_unknown_option_is_found_through_kw_chains():
    accepted, any_keyword = base.accepted_options(control.controller_class("lookahead_inverse"))
    assert not any_keyword
    assert {"t_look", "internal_model", "max_iter"} <= set(accepted)
    with pytest.raises(OptionError, match="no_such_option.*accepted: .*t_look"):
        control.make("lookahead_inverse", no_such_option=1)


def test_type_error_inside_a_constructor_propagates(monkeypatch):
    stanley = control.controller_class("stanley")

    def broken_init(self, k: float = 2.0, k_soft: float = 1.0, speed_kp: float = 1.0,
                    speed_ki: float = 0.2):
        raise TypeError("a bug inside the constructor")

    monkeypatch.setattr(stanley, "__init__", broken_init)
    with pytest.raises(TypeError, match="a bug inside"):
        control.make("stanley", k=1.0)


def test_ill_typed_option_is_an_option_error():
    with pytest.raises(OptionError, match="invalid k='fast'"):
        control.make("stanley", k="fast")


def test_check_number_bounds():
    assert base.check_number("gain", "2") == 2.0
    assert base.check_number("offset", -3.0, minimum=-float("inf")) == -3.0
    assert base.check_number("count", 3.0, 1, integer=True) == 3
    for value, kwargs in [(-1.0, {}), (0.0, {"strict": True}), (float("nan"), {"minimum": -1e9}),
                          (float("inf"), {"minimum": -float("inf")}), (1.5, {"integer": True}),
                          ("x", {})]:
        with pytest.raises(OptionError, match="invalid gain"):
            base.check_number("gain", value, **kwargs)


def test_public_surface_is_stated():
    assert set(control.__all__) >= {"Command", "Controller", "Observation", "SpeedPI", "make",
                                    "names", "controller_class", "register", "check_number"}
    for name in control.__all__:
        assert getattr(control, name) is not None
