"""Documented options are tested options (python-control's kwargs_test is the model).

For each public callable below, every parameter in its signature appears in
its numpydoc ``Parameters`` section and vice versa, and the section headers
are the numpydoc ones.
"""

from __future__ import annotations

import inspect
import re

import pytest

from forceinv import cli, control, interfaces, params
from forceinv.control import base
from forceinv.paths import path as path_module
from forceinv.planning import FrontEnd
from forceinv.plants import ModelPlant
from forceinv.sim import rollout
from forceinv.vehicle import (
    dynamic,
    enhanced,
    inputs,
    kinematic,
    kinematic_body,
    parameter_vector,
    single_track,
)

SECTIONS = ("Parameters", "Returns", "Yields", "Raises", "Warns", "See Also", "Notes", "Examples")
PARAMETER_LINE = re.compile(r"^(\*{0,2}\w+)(\s*:.*)?$")


def documented_parameters(function) -> list[str]:
    """Names in the numpydoc Parameters section of ``function`` (``**options`` -> ``options``)."""
    doc = inspect.getdoc(function) or ""
    lines = doc.splitlines()
    names: list[str] = []
    inside = False
    for index, line in enumerate(lines):
        underline = lines[index + 1] if index + 1 < len(lines) else ""
        if underline.strip() and set(underline.strip()) == {"-"}:
            inside = line.strip() == "Parameters"
            continue
        if set(line.strip()) == {"-"}:
            continue
        if inside and line and not line[0].isspace():
            match = PARAMETER_LINE.match(line)
            assert match, f"{function.__qualname__}: malformed parameter line {line!r}"
            names.append(match.group(1).lstrip("*"))
    return names


def section_headers(function) -> list[str]:
    lines = (inspect.getdoc(function) or "").splitlines()
    return [line.strip() for line, underline in zip(lines, lines[1:] + [""], strict=True)
            if underline.strip() and set(underline.strip()) == {"-"}]


def signature_parameters(function) -> list[str]:
    parameters = list(inspect.signature(function).parameters.values())
    return [p.name for p in parameters if p.name != "self"]


def _mujoco_methods():
    try:
        from forceinv.plants import MujocoPlant
    except ImportError:  # pragma: no cover - mujoco is a dependency; keep the rest testable
        return []
    return [MujocoPlant.__init__, MujocoPlant.reset, MujocoPlant.step]


PUBLIC = [control.make, control.controller_class, base.register, base.check_number,
          ModelPlant.__init__, ModelPlant.reset, ModelPlant.step,
          FrontEnd.__init__, FrontEnd.prepare, rollout,
          interfaces.check_controller, interfaces.check_plant, cli.main,
          path_module.first_reversal, path_module.reversal_message,
          kinematic.derivatives, kinematic.inverse, kinematic_body.derivatives,
          single_track.derivatives, dynamic.derivatives, enhanced.derivatives,
          inputs.checked_vector, inputs.checked_params, inputs.model_inputs,
          parameter_vector.validate, params.check_plausible, *_mujoco_methods()]


@pytest.mark.parametrize("function", PUBLIC, ids=lambda f: f.__qualname__)
def test_every_parameter_is_documented_and_every_documented_one_exists(function):
    in_signature = signature_parameters(function)
    in_doc = documented_parameters(function)
    assert sorted(in_doc) == sorted(set(in_doc)), f"{function.__qualname__}: documented twice"
    assert set(in_signature) - set(in_doc) == set(), "undocumented parameters"
    assert set(in_doc) - set(in_signature) == set(), "documented but not accepted"


@pytest.mark.parametrize("function", PUBLIC, ids=lambda f: f.__qualname__)
def test_sections_are_numpydoc_ones_in_order(function):
    headers = section_headers(function)
    assert headers, f"{function.__qualname__} has no numpydoc sections"
    assert all(header in SECTIONS for header in headers), headers
    assert headers == sorted(headers, key=SECTIONS.index)
    if signature_parameters(function):
        assert "Parameters" in headers


def test_the_parser_sees_a_missing_parameter():
    def documented_badly(speed: float, steer: float) -> None:
        """Nothing.

        Parameters
        ----------
        speed : float
            Speed.
        stear : float
            A typo.
        """

    assert documented_parameters(documented_badly) == ["speed", "stear"]
    documented = set(documented_parameters(documented_badly))
    assert set(signature_parameters(documented_badly)) != documented
