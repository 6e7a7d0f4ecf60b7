"""Curvature-limited reshaping: within the steering limit, continuous, close to the original."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from forceinv.paths import Path, circle, ellipse, figure8, slalom
from forceinv.planning import curvature_limit, project_near, reshape_path

from ._helpers import path_from_curvature


def assert_continuous(path, original, limit, same_grid=True):
    """No position or heading jumps: chords within the spacing, heading steps within limit * ds."""
    chord = np.hypot(np.diff(path.polyline.x), np.diff(path.polyline.y))
    ds = np.diff(path.polyline.s)
    assert np.all(chord <= ds * (1 + 1e-9))
    assert np.all(chord >= ds * (1 - 1e-3))
    turn = np.diff(path.polyline.heading)
    assert np.all(np.abs(turn) <= limit * ds * (1 + 1e-9) + 1e-12)
    # Heading agrees with the direction of travel between samples.
    direction = np.arctan2(np.diff(path.polyline.y), np.diff(path.polyline.x))
    mid = 0.5 * (path.polyline.heading[1:] + path.polyline.heading[:-1])
    assert np.all(
        np.abs(np.angle(np.exp(1j * (direction - mid)))) < 1e-3
    )  # sub-sample junction error only
    if same_grid:
        np.testing.assert_allclose(path.s, original.s, rtol=0, atol=1e-9)
    else:
        assert (
            np.ptp(np.diff(path.s)) < 1e-9
            and abs(path.spacing - original.spacing) < 0.01 * original.spacing
        )


def test_reshaped_ellipse_fits_steering_limit(sedan):
    original = ellipse(speed=8.5)
    reshaped, report = reshape_path(original, sedan)
    kappa_max = curvature_limit(sedan)
    assert report.changed and reshaped.name == "ellipse (reshaped)"
    assert np.max(np.abs(reshaped.curvature)) <= 0.95 * kappa_max * (1 + 1e-12)
    assert report.min_radius_before == pytest.approx(5.0, rel=1e-3)
    assert report.min_radius_after == pytest.approx(1 / (0.95 * kappa_max), rel=1e-9)
    # Closed, about as long (cutting the ends short changes the length by centimetres).
    assert reshaped.closed and abs(reshaped.length - original.length) < 0.5
    assert report.length_change == pytest.approx(reshaped.length - original.length)
    assert reshaped.polyline.heading[-1] - reshaped.polyline.heading[0] == pytest.approx(
        2 * math.pi, abs=1e-9
    )
    assert_continuous(reshaped, original, 0.95 * kappa_max, same_grid=False)
    np.testing.assert_allclose(reshaped.v_ref, 8.5)
    # It still starts at the original start (the image of the apex at s = 0).
    assert reshaped.y[0] == pytest.approx(0.0, abs=1e-4) and 19.5 < reshaped.x[0] < 20.0
    # Within a few metres of the original (in fact centimetres: the ends get blunter by ~9 cm).
    assert 0.01 < report.max_lateral_deviation < 2.0
    fine = ellipse(spacing=0.005)
    distance, _ = cKDTree(np.column_stack((fine.x, fine.y))).query(
        np.column_stack((reshaped.x, reshaped.y))
    )
    assert distance.max() == pytest.approx(report.max_lateral_deviation, abs=2e-3)
    # The ends move inward (left of a counter-clockwise path), untouched on the flanks.
    worst = np.argmax(np.abs(report.lateral_deviation))
    assert report.lateral_deviation[worst] > 0
    flank = np.abs(report.original_s - 0.25 * original.length) < 5.0
    assert flank.sum() > 50
    np.testing.assert_allclose(report.lateral_deviation[flank], 0.0, atol=1e-9)
    assert len(report.stretches) == 2
    assert "reshaped" in report.describe() and "5.00 m" in report.describe()


def test_feasible_paths_are_returned_unchanged(sedan):
    for path in (circle(), figure8(), slalom()):
        reshaped, report = reshape_path(path, sedan)
        assert reshaped is path
        assert not report.changed and report.max_lateral_deviation == 0.0
        assert "not reshaped" in report.describe()


def test_open_hairpin_rejoins_the_original(sedan):
    # Straight, 4 m-radius U-turn (below the 5.6 m minimum), straight.
    s = np.arange(0.0, 40.0 + 4 * math.pi, 0.1)
    curvature = np.where((s > 20.0) & (s < 20.0 + 4 * math.pi), 0.25, 0.0)
    original = path_from_curvature(curvature, name="hairpin")
    reshaped, report = reshape_path(original, sedan)
    limit = 0.95 * curvature_limit(sedan)
    assert np.max(np.abs(reshaped.curvature)) <= limit * (1 + 1e-12)
    assert_continuous(reshaped, original, limit, same_grid=False)
    # Same start and same end pose: the reshaped stretch rejoins the straights.
    for field in ("x", "y", "heading"):
        assert getattr(reshaped, field)[0] == pytest.approx(getattr(original, field)[0], abs=1e-9)
        assert getattr(reshaped, field)[-1] == pytest.approx(getattr(original, field)[-1], abs=1e-6)
    # An 8 m wide U-turn needs a bulb to fit a 5.9 m radius: a couple of metres out.
    assert 0.5 < report.max_lateral_deviation < 4.0


def test_open_path_with_tight_end_keeps_a_free_end(sedan):
    curvature = np.concatenate((np.zeros(200), np.full(100, 0.3)))
    original = path_from_curvature(curvature)
    reshaped, report = reshape_path(original, sedan)
    assert np.max(np.abs(reshaped.curvature)) <= 0.95 * curvature_limit(sedan) * (1 + 1e-12)
    np.testing.assert_allclose(reshaped.x[:100], original.x[:100], atol=1e-12)
    assert report.changed


def test_closed_rounded_square_stays_closed(sedan):
    # 30 m straights joined by quarter turns of radius 5 m / (pi / 2) = 3.18 m (50 samples each).
    corner = np.full(50, 0.5 * math.pi / 5.0)
    side = np.concatenate((np.zeros(150), corner, np.zeros(150)))
    curvature = np.tile(side, 4)
    length = curvature.size * 0.1
    original = path_from_curvature(curvature, closed=True, name="square", length=length)
    closing = math.hypot(original.x[0] - original.x[-1], original.y[0] - original.y[-1])
    assert closing == pytest.approx(0.1, abs=1e-9)  # a consistent closed loop
    reshaped, report = reshape_path(original, sedan)
    limit = 0.95 * curvature_limit(sedan)
    assert np.max(np.abs(reshaped.curvature)) <= limit * (1 + 1e-12)
    assert_continuous(reshaped, original, limit, same_grid=False)
    gap = math.hypot(reshaped.x[0] - reshaped.x[-1], reshaped.y[0] - reshaped.y[-1])
    assert gap == pytest.approx(
        reshaped.spacing, rel=1e-3
    )  # the closing segment is an ordinary one
    assert reshaped.polyline.heading[-1] - reshaped.polyline.heading[0] == pytest.approx(
        2 * math.pi, abs=1e-9
    )
    assert len(report.stretches) == 4
    assert report.max_lateral_deviation < 3.0


def test_path_tight_everywhere_cannot_be_reshaped(sedan):
    with pytest.raises(ValueError, match="cannot reshape figure8"):
        reshape_path(figure8(radius=5.0), sedan)


def test_project_near_recovers_offsets():
    path = circle()
    s = np.linspace(0.0, path.length, 50, endpoint=False)
    point = path.at(s)
    normal = np.column_stack((-np.sin(point.heading), np.cos(point.heading)))
    offset = np.linspace(-1.0, 1.0, s.size)
    s_foot, lateral = project_near(
        path, point.x + offset * normal[:, 0], point.y + offset * normal[:, 1], s
    )
    np.testing.assert_allclose(lateral, offset, atol=1e-3)
    np.testing.assert_allclose(s_foot, s, atol=0.15)


@settings(max_examples=25)
@given(
    mean_radius=st.floats(8.0, 30.0),
    harmonics=st.lists(
        st.tuples(st.floats(-0.15, 0.15), st.floats(0.0, 2 * math.pi)), min_size=4, max_size=4
    ),
)
def test_random_closed_shapes_are_limited_or_refused(sedan, mean_radius, harmonics):
    angle = np.linspace(0.0, 2 * math.pi, 60, endpoint=False)
    radius = mean_radius * (
        1 + sum(a * np.cos((k + 2) * angle + phase) for k, (a, phase) in enumerate(harmonics))
    )
    original = Path.from_waypoints(
        radius * np.cos(angle), radius * np.sin(angle), closed=True, spacing=0.2
    )
    limit = 0.95 * curvature_limit(sedan)
    try:
        reshaped, report = reshape_path(original, sedan)
    except ValueError as error:
        assert "cannot reshape" in str(error)
        return
    assert np.max(np.abs(reshaped.curvature)) <= limit * (1 + 1e-12)
    poly = reshaped.polyline
    chord = np.hypot(np.diff(poly.x), np.diff(poly.y))
    assert np.all(chord <= np.diff(poly.s) * (1 + 1e-5))  # spline arc length is accurate to ~1e-6
    # The reshaped stretches are built to the limit; the original waypoint spline kept
    # elsewhere may turn up to a few 0.1 % faster between its samples than its sampled
    # curvature says (found by hypothesis), which reshaping neither causes nor touches.
    if report.changed:
        foot = np.asarray(report.original_s)  # per reshaped sample, on the original
        inside = np.zeros(len(reshaped) - 1, dtype=bool)
        for start, end in report.stretches:
            for lap in (0.0, original.length):
                within = (foot + lap >= start) & (foot + lap <= end)
                inside |= within[:-1] & within[1:]
        steps = np.abs(np.diff(reshaped.heading))[inside]
        assert np.all(steps <= limit * np.diff(reshaped.s)[inside] * (1 + 1e-6) + 1e-9)
    assert np.all(np.abs(np.diff(poly.heading)) <= limit * np.diff(poly.s) * 1.01 + 1e-9)
    assert poly.heading[-1] - poly.heading[0] == pytest.approx(2 * math.pi, abs=1e-6)
    assert report.changed == (np.max(np.abs(original.curvature)) > limit)
