"""Parameter files: the TOML layout, the shipped presets and name resolution.

Presets ship as TOML files in ``forceinv/presets`` and load with :func:`load_preset`; a
user's own file (same layout) loads with :func:`load`.  The layout is two tables,
``[vehicle]`` and ``[tire]``, plus an optional top-level ``name`` and ``description``.
Every name here is also importable from :mod:`forceinv.params`, whose dataclasses this
module builds; it imports them inside the functions that need them, because
:mod:`forceinv.params` imports (and re-exports) this module.
"""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import tomli_w

from forceinv.errors import ParameterError
from forceinv.files import atomic_write_text

if TYPE_CHECKING:
    from forceinv.params import VehicleParams

def _field_names() -> tuple[set[str], set[str]]:
    """The keys of the ``[vehicle]`` and ``[tire]`` tables: the dataclasses' fields."""
    from forceinv.params import TireParams, VehicleParams

    vehicle = {f.name for f in dataclasses.fields(VehicleParams)} - {"tire", "name"}
    return vehicle, {f.name for f in dataclasses.fields(TireParams)}


def from_dict(data: dict, source: str = "<dict>") -> VehicleParams:
    """Build parameters from the TOML layout; unknown or missing keys are errors."""
    from forceinv.params import TireParams, VehicleParams

    if not isinstance(data, dict):
        raise ParameterError(f"{source}: parameter data must be a table")
    # [hardware] (PWM maps, read by forceinv.hardware.pwm) passes through untouched
    unknown_top = set(data) - {"name", "description", "vehicle", "tire", "hardware"}
    if unknown_top:
        raise ParameterError(f"{source}: unknown top-level key(s) {sorted(unknown_top)}; "
                             "expected [vehicle], [tire], [hardware], name, description")
    vehicle = dict(data.get("vehicle", {}))
    tire = dict(data.get("tire", {}))
    vehicle_fields, tire_fields = _field_names()
    for table, known, label in (
        (vehicle, vehicle_fields, "vehicle"),
        (tire, tire_fields, "tire"),
    ):
        unknown = set(table) - known
        if unknown:
            raise ParameterError(f"{source}: unknown [{label}] key(s) {sorted(unknown)}")
        for key, value in table.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{source}: [{label}] {key}={value!r} must be a number")
            table[key] = float(value)
    try:
        tire_params = TireParams(**tire)
        return VehicleParams(tire=tire_params, name=str(data.get("name", "custom")), **vehicle)
    except TypeError as exc:  # missing required field
        missing = str(exc).split("argument")[-1].strip(": ")
        raise ParameterError(f"{source}: missing required parameter(s) {missing}") from None
    except ValueError as exc:
        raise ParameterError(f"{source}: {exc}") from None


def load(path: str | Path) -> VehicleParams:
    """Load a parameter file (TOML, the preset layout)."""
    path = Path(path)
    if not path.is_file():
        raise ParameterError(f"parameter file not found: {path}")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{path}: not a valid TOML file ({exc})") from None
    data.setdefault("name", path.stem)
    return from_dict(data, source=str(path))


def save(params: VehicleParams, path: str | Path, description: str = "") -> Path:
    """Write parameters as TOML in the preset layout (round-trips with :func:`load`)."""
    path = Path(path)
    data = params.to_dict()
    if description:
        data = {
            "name": data["name"],
            "description": description,
            "vehicle": data["vehicle"],
            "tire": data["tire"],
        }
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, tomli_w.dumps(data))
    return path


def preset_names() -> list[str]:
    """Names of the presets shipped with the package."""
    folder = resources.files("forceinv") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def preset_description(name: str) -> str:
    return str(_preset_data(name).get("description", ""))


def _preset_data(name: str) -> dict:
    names = preset_names()
    if name not in names:
        raise ParameterError(f"unknown preset {name!r}; available presets: {', '.join(names)}")
    text = (resources.files("forceinv") / "presets" / f"{name}.toml").read_text()
    return tomllib.loads(text)


def load_preset(name: str) -> VehicleParams:
    """Load a shipped preset by name (see :func:`preset_names`)."""
    data = _preset_data(name)
    data.setdefault("name", name)
    return from_dict(data, source=f"preset {name}")


def resolve(spec: str | Path | VehicleParams) -> VehicleParams:
    """A preset name, a TOML path, or parameters -> parameters."""
    from forceinv.params import VehicleParams

    if isinstance(spec, VehicleParams):
        return spec
    text = str(spec)
    if text in preset_names():
        return load_preset(text)
    if text.endswith(".toml") or Path(text).is_file():
        return load(text)
    raise ParameterError(
        f"{text!r} is neither a preset ({', '.join(preset_names())}) nor a parameter file"
    )


__all__ = ["from_dict", "load", "save", "load_preset", "preset_names", "preset_description",
           "resolve"]
