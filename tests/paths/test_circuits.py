"""The bundled circuits and the synthetic chicane circuit."""

import math

import numpy as np
import pytest

from forceinv.errors import PathError
from forceinv.paths import bundled_circuits, chicane_circuit, circuit_names, load_circuit
from forceinv.paths.circuits import bundled_circuit_file, data_folder


def test_the_three_tumftm_circuits_ship_with_their_licence():
    assert bundled_circuits() == ["Monza", "Silverstone", "Spielberg"]
    assert "chicane_circuit" in circuit_names()
    assert "LESSER GENERAL PUBLIC LICENSE" in (data_folder() / "LICENSE").read_text()
    for name in bundled_circuits():
        assert (data_folder() / f"{name}_raceline.csv").is_file()


@pytest.mark.parametrize("name", ["Monza", "monza", "SPIELBERG"])
def test_a_bundled_circuit_loads_by_name_in_any_case(name):
    path = load_circuit(name, speed=30.0)
    assert path.closed and path.length > 4000.0
    np.testing.assert_allclose(path.v_ref, 30.0)
    assert bundled_circuit_file(name).name.lower() == f"{name.lower()}.csv"


def test_an_unknown_circuit_names_the_known_ones():
    with pytest.raises(PathError, match="unknown circuit 'Imola'.*Monza"):
        load_circuit("Imola")


def test_chicane_circuit_geometry():
    path = chicane_circuit()
    assert path.closed
    # straights 2 x 900 m, chicane S (~60 m), half circles of 60 m and 63 m radius
    expected = 900.0 + 900.0 + math.pi * 60.0 + math.pi * 63.0
    assert path.length == pytest.approx(expected, rel=0.01)
    chicane = (path.s > 445.0) & (path.s < 515.0)  # the S-bend; tightest at its ends
    radius = 1.0 / np.max(np.abs(path.curvature[chicane]))
    assert radius == pytest.approx(2 * 60.0**2 / (math.pi**2 * 6.0), rel=0.15)
    middle = np.abs(path.curvature[(path.s > 478.0) & (path.s < 482.0)])
    assert np.all(middle < 0.2 / radius)  # the S changes direction half way
    assert np.all(np.abs(path.curvature[(path.s > 60) & (path.s < 350)]) < 1e-3)  # straight


@pytest.mark.parametrize("bad", [dict(offset=70.0), dict(chicane_at=880.0), dict(speed=-1.0),
                                 dict(radius=math.nan)])
def test_chicane_circuit_rejects_impossible_geometry(bad):
    with pytest.raises(PathError):
        chicane_circuit(**bad)
