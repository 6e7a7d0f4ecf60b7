"""`forceinv tracks` lists every name `--path` accepts, with honest geometry."""

from __future__ import annotations

import math

from forceinv.bench.tracks_command import catalog
from forceinv.paths import generators
from forceinv.paths.circuits import circuit_names


def test_catalog_lists_every_named_path():
    names = [e["name"] for e in catalog()]
    assert names == circuit_names() + generators.names()


def test_catalog_geometry_matches_the_generators():
    entries = {e["name"]: e for e in catalog()}
    circle = entries["circle"]
    assert circle["closed"] and circle["kind"] == "generator"
    # the thesis circle: radius 15 m, so 2 pi 15 long and 15 m tightest radius
    assert math.isclose(circle["length"], 2 * math.pi * 15.0, rel_tol=1e-3)
    assert math.isclose(circle["min_radius"], 15.0, rel_tol=1e-3)
    assert not entries["slalom"]["closed"]
    monza = entries["Monza"]
    assert monza["kind"] == "circuit" and "LGPL" in monza["source"]
    assert 5000.0 < monza["length"] < 6500.0  # Monza is 5.79 km
