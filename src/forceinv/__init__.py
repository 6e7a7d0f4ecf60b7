"""forceinv: force-consistent inverse control of racing vehicles.

ISO 8855 axes throughout (x forward, y left, z up; positive steer = left turn),
SI units, radians inside the code.

The contract (:class:`Observation`, :class:`Command`, :class:`Controller`,
:class:`Plant`) and the exceptions (:class:`ForceinvError` and its
subclasses) are importable from here; the subpackages (``forceinv.control``,
``forceinv.plants``, ``forceinv.paths``, ``forceinv.planning``,
``forceinv.sim``, ...) are imported on first access.
"""

from __future__ import annotations

import importlib
from importlib import metadata

from forceinv.errors import (
    CommandError,
    ContractError,
    ForceinvError,
    ObservationError,
    OptionError,
    ParameterError,
    PathError,
    SolverError,
)
from forceinv.interfaces import Command, Controller, Observation, Plant

try:
    __version__ = metadata.version("forceinv")
except metadata.PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

SUBPACKAGES = ("bench", "calibration", "control", "interfaces", "errors", "inverse", "params",
               "paths", "planning", "plants", "sim", "vehicle")

__all__ = ["Command", "CommandError", "ContractError", "Controller", "ForceinvError",
           "Observation", "ObservationError", "OptionError", "ParameterError", "PathError",
           "Plant", "SolverError", "__version__"]


def __getattr__(name: str):
    if name not in SUBPACKAGES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return importlib.import_module(f"forceinv.{name}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(SUBPACKAGES))
