"""Circuits: the real race tracks bundled with the package and a synthetic test circuit.

* :func:`bundled_circuits`: the TUMFTM centre lines shipped in
  ``forceinv/data/tracks`` (Monza, Silverstone, Spielberg; LGPL-3.0, see the
  README there), loaded by name with :func:`load_circuit`;
* :func:`chicane_circuit`: a 2.2 km synthetic lap (two long straights, a
  chicane at speed, two hairpins) that takes a car from its top speed to
  its grip limit in a few seconds: small enough for tests on MuJoCo.

:func:`circuit_names` lists both; :func:`load_circuit` takes either.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path as FilePath

import numpy as np

from forceinv.errors import PathError
from forceinv.paths.path import DEFAULT_SPACING, Path
from forceinv.paths.tracks import load_path

SYNTHETIC = ("chicane_circuit",)
"""Synthetic circuits, by name."""

_WAYPOINT_STEP = 5.0
"""Waypoint spacing of the synthetic circuit before its spline fit [m]."""


def _data_folder() -> FilePath:
    return FilePath(str(resources.files("forceinv") / "data" / "tracks"))


def bundled_circuits() -> list[str]:
    """Names of the real circuits shipped with the package (sorted; their centre lines)."""
    return sorted(file.stem for file in _data_folder().glob("*.csv")
                  if not file.stem.endswith("_raceline"))


def data_folder() -> FilePath:
    """The folder of the bundled track files (centre lines and ``NAME_raceline.csv``)."""
    return _data_folder()


def bundled_circuit_file(name: str) -> FilePath:
    """The bundled centre-line file of circuit ``name`` (PathError for an unknown name)."""
    for known in bundled_circuits():
        if known.lower() == str(name).lower():
            return _data_folder() / f"{known}.csv"
    raise PathError(f"unknown circuit {name!r}; bundled: {', '.join(bundled_circuits())}")


def circuit_names() -> list[str]:
    """Every circuit :func:`load_circuit` knows: the bundled ones, then the synthetic ones."""
    return bundled_circuits() + list(SYNTHETIC)


def is_circuit(name: str) -> bool:
    """True when ``name`` names a bundled or synthetic circuit (case-insensitive)."""
    return str(name).lower() in {n.lower() for n in circuit_names()}


def load_circuit(name: str, speed: float | None = None) -> Path:
    """The circuit ``name`` (bundled or synthetic) as a closed :class:`Path`.

    ``speed``: its constant reference speed (the cap the front end plans
    under); None keeps the loader's default.
    """
    if str(name).lower() == "chicane_circuit":
        return chicane_circuit() if speed is None else chicane_circuit(speed=speed)
    path = load_path(bundled_circuit_file(name))
    return path if speed is None else path.with_speed(speed)


def chicane_circuit(straight: float = 900.0, chicane_at: float = 450.0,
                    chicane_length: float = 60.0, offset: float = 6.0, radius: float = 60.0,
                    speed: float = 60.0, spacing: float = DEFAULT_SPACING) -> Path:
    """A closed synthetic lap, counter-clockwise from the origin along +x.

    A ``straight`` [m] with, from ``chicane_at``, a cosine S-bend moving the
    line ``offset`` to the left over ``chicane_length`` (a left-right
    direction change whose curvature steps at its entry and exit to
    +-pi^2 offset / (2 chicane_length^2), a 122 m radius by default: taken
    near the grip limit at ~30 m/s after a run-up); a half circle of ``radius``; the return
    straight; and a half circle of radius (offset + 2 radius) / 2 back to the
    start.  ``speed`` is the constant reference speed (the cap).
    """
    for label, value in (("straight", straight), ("chicane_length", chicane_length),
                         ("radius", radius), ("speed", speed), ("spacing", spacing)):
        if not (math.isfinite(value) and value > 0):
            raise PathError(f"{label} must be a positive finite number, got {value!r}")
    if not (math.isfinite(offset) and 0 <= offset < radius):
        raise PathError(f"offset must lie in [0, radius), got {offset!r}")
    if not (math.isfinite(chicane_at) and 0 < chicane_at
            and chicane_at + chicane_length < straight):
        raise PathError("the chicane must lie inside the straight: "
                        f"0 < chicane_at={chicane_at!r} and chicane_at + chicane_length < "
                        f"straight={straight!r}")

    def lateral(x: float) -> float:
        share = min(max((x - chicane_at) / chicane_length, 0.0), 1.0)
        return offset * 0.5 * (1.0 - math.cos(math.pi * share))

    points = [(x, lateral(x)) for x in np.arange(0.0, straight, _WAYPOINT_STEP)]
    centre = offset + radius
    points += [(straight + radius * math.cos(a), centre + radius * math.sin(a))
               for a in np.arange(-0.5 * math.pi, 0.5 * math.pi, _WAYPOINT_STEP / radius)]
    top = offset + 2.0 * radius
    points += [(x, top) for x in np.arange(straight, 0.0, -_WAYPOINT_STEP)]
    back = 0.5 * top
    points += [(back * math.cos(a), back + back * math.sin(a))
               for a in np.arange(0.5 * math.pi, 1.5 * math.pi, _WAYPOINT_STEP / back)]
    x, y = np.array(points).T
    return Path.from_waypoints(x, y, closed=True, v_ref=speed, spacing=spacing,
                               name="chicane_circuit")
