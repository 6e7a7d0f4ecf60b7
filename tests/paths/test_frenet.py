"""Monotone nearest-point projection (thesis sec. 6.1)."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from forceinv.paths import (
    FrenetProjector,
    Path,
    Projection,
    circle,
    ellipse,
    figure8,
    heading_error,
    nearest_index,
    slalom,
)


def offset_point(path, s, offset):
    """The point ``offset`` metres to the LEFT of the path at arc length ``s``."""
    point = path.at(s)
    return point.x - offset * math.sin(point.heading), point.y + offset * math.cos(point.heading)


def drive_along(path, distance, step=0.04, offset=0.0, start=0.0):
    """Reset on the path at ``start``, then project points moving along it ``offset`` m
    to the left.
    """
    projector = FrenetProjector(path)
    projector.reset(*offset_point(path, start, 0.0))
    return [
        projector.project(*offset_point(path, s, offset))
        for s in np.arange(start, start + distance, step)
    ]


class TestFigure8Crossing:
    @pytest.mark.parametrize(
        "spacing", [0.1, 0.5]
    )  # at 0.5 m the 500-sample window spans both loops
    @pytest.mark.parametrize("offset", [0.0, -0.6, 0.6])
    def test_progress_is_monotone_and_match_stays_on_its_loop(self, offset, spacing):
        path = figure8(radius=10.0, spacing=spacing)
        distance = 2 * path.length  # two laps, four passes through the crossing
        results = drive_along(path, distance, offset=offset)
        progress = np.array([r.progress for r in results])
        travelled = np.arange(len(results)) * 0.04
        assert np.all(np.diff(progress) > 0.0)
        # the foot point moves with the vehicle: no jump to the other loop
        # (on a circle the foot point of an offset point moves at the same arc rate)
        np.testing.assert_allclose(progress, travelled, atol=0.02)
        s = np.array([r.s for r in results])
        np.testing.assert_allclose(
            np.mod(s - travelled + path.length / 2, path.length) - path.length / 2, 0.0, atol=0.02
        )
        np.testing.assert_allclose([r.cross_track_error for r in results], offset, atol=1e-3)
        index_steps = np.mod(np.diff([r.index for r in results]), len(path))
        assert index_steps.max() <= 1  # 4 cm per call: the index advances by at most one sample
        expected_curvature = path.at(travelled).curvature
        away_from_junction = np.abs(expected_curvature) > 0.05
        matched_curvature = np.array([r.curvature for r in results])
        np.testing.assert_array_equal(
            np.sign(matched_curvature[away_from_junction]),
            np.sign(expected_curvature[away_from_junction]),
        )

    def test_global_search_would_jump_at_the_crossing(self):
        """The same points searched globally match the other loop: the window is what
        prevents it.
        """
        path = figure8(radius=10.0)
        s_near_crossing = path.length / 2 - 1.0  # end of the left loop, 1 m before the origin
        x, y = offset_point(
            path, s_near_crossing, -0.6
        )  # 0.6 m to the right, towards the right loop
        wrong_loop = path.s[nearest_index(path, x, y)]
        assert abs(wrong_loop - s_near_crossing) > 1.0
        start = s_near_crossing - 2.0
        approach = drive_along(
            path, 2.0 + 1e-9, offset=-0.6, start=start
        )  # ends at s_near_crossing
        assert approach[-1].s == pytest.approx(s_near_crossing, abs=1e-3)
        assert approach[-1].cross_track_error == pytest.approx(-0.6, abs=1e-3)


class TestCrossTrackError:
    def test_point_toward_centre_of_counter_clockwise_circle_is_left(self):
        path = circle(radius=15.0)
        projector = FrenetProjector(path)
        inside = projector.reset(14.2, 0.0)  # 0.8 m toward the centre = left of a CCW lap
        assert inside.cross_track_error == pytest.approx(0.8, abs=1e-4)
        outside = projector.project(15.5, 0.0)
        assert outside.cross_track_error == pytest.approx(-0.5, abs=1e-4)

    def test_clockwise_loop_left_is_outward(self):
        path = figure8(radius=10.0)
        projector = FrenetProjector(path)
        far_side = path.at(0.75 * path.length)  # far side of the clockwise right loop, (20, 0)
        projector.reset(far_side.x, far_side.y)
        assert projector.project(21.0, 0.0).cross_track_error == pytest.approx(1.0, abs=1e-4)

    def test_interpolates_between_samples(self):
        path = Path.from_waypoints(
            [0.0, 1.0, 2.0, 3.0, 4.0], [0, 0, 0, 0, 0], closed=False, spacing=1.0
        )
        result = FrenetProjector(path).reset(2.37, -0.25)
        assert result.index == 2
        assert result.s == pytest.approx(2.37)
        assert result.cross_track_error == pytest.approx(-0.25)

    @settings(deadline=None)  # example count from the suite profile (tests/conftest.py)
    @given(
        reference=st.sampled_from(["circle", "ellipse", "slalom"]),
        fraction=st.floats(0.0, 1.0),
        offset=st.floats(-2.0, 2.0),
    )
    def test_cross_track_error_equals_the_offset(self, reference, fraction, offset):
        path = REFERENCES[reference]
        s = fraction * path.length
        projector = FrenetProjector(path)
        projector.reset(*offset_point(path, s, 0.0))
        result = projector.project(*offset_point(path, s, offset))
        assert result.cross_track_error == pytest.approx(offset, abs=1e-3)
        # foot point: at s, up to half a sample's turn times the offset away on a polyline
        s_difference = (result.s - s + path.length / 2) % path.length - path.length / 2
        assert abs(s_difference) < 1e-3 + abs(offset) * path.spacing * np.abs(path.curvature).max()
        # the global search agrees at these offsets (all smaller than the radius of curvature)
        assert projector.reset(*offset_point(path, s, offset)).cross_track_error == pytest.approx(
            offset, abs=1e-3
        )


REFERENCES = {"circle": circle(), "ellipse": ellipse(), "slalom": slalom()}


class TestProgress:
    @pytest.mark.parametrize("make_path", [circle, ellipse, figure8])
    def test_one_lap_gives_progress_equal_to_length(self, make_path):
        path = make_path()
        start = 0.3 * path.length
        results = drive_along(path, path.length + 0.01, step=0.05, start=start)
        assert results[-1].progress == pytest.approx(path.length, abs=0.06)
        assert results[-1].s == pytest.approx(start, abs=0.06)

    def test_laps_accumulate(self):
        path = circle(radius=5.0)
        results = drive_along(path, 3 * path.length, step=0.05, offset=0.3)
        assert results[-1].progress == pytest.approx(3 * path.length, abs=0.06)
        assert all(0.0 <= r.s < path.length for r in results)

    def test_small_backward_motion_is_followed(self):
        path = circle()
        projector = FrenetProjector(path)
        projector.reset(*offset_point(path, 10.0, 0.0))
        back = projector.project(*offset_point(path, 9.7, 0.0))  # 3 samples back, inside the window
        assert back.progress == pytest.approx(-0.3, abs=1e-3)

    def test_match_does_not_jump_beyond_the_window(self):
        path = slalom()  # open, 0.1 m spacing: the window reaches 50 m ahead
        projector = FrenetProjector(path)
        projector.reset(0.0, 0.0)
        far = projector.project(*offset_point(path, 100.0, 0.0))
        assert far.index == 500  # the end of the window, not the true position 100 m ahead
        assert path.s[500] <= far.s <= path.s[501]

    def test_open_path_end_is_clamped(self):
        path = slalom()
        end = path.at(path.length)
        results = drive_along(path, path.length + 3.0, step=0.1)
        assert results[-1].s == pytest.approx(path.length)
        assert results[-1].index == len(path) - 2
        assert results[-1].progress == pytest.approx(path.length)
        assert abs(results[-1].cross_track_error) < 1e-6  # points run on the extended tangent
        assert end.x == pytest.approx(path.x[-1])

    def test_window_parameters_are_validated(self):
        with pytest.raises(ValueError, match="window_back"):
            FrenetProjector(circle(), window_back=-1)
        with pytest.raises(ValueError, match="window_ahead"):
            FrenetProjector(circle(), window_ahead=0)
        with pytest.raises(TypeError, match="Path"):
            FrenetProjector([(0, 0), (1, 1)])
        with pytest.raises(ValueError, match="finite"):
            FrenetProjector(circle()).reset(math.nan, 0.0)


class TestHeadingError:
    def test_wraps_to_minus_pi_pi(self):
        assert heading_error(math.pi - 0.1, -math.pi + 0.1) == pytest.approx(-0.2)
        assert heading_error(0.1, 2 * math.pi) == pytest.approx(0.1)
        assert heading_error(math.pi, 0.0) == pytest.approx(-math.pi)
        values = heading_error(np.linspace(-10, 10, 101), 0.3)
        assert np.all(values >= -math.pi) and np.all(values < math.pi)

    def test_projection_reports_vehicle_pointing_left_as_positive(self):
        path = circle(radius=15.0)
        projector = FrenetProjector(path)
        aligned = projector.reset(15.0, 0.0, vehicle_heading=math.pi / 2 + 2 * math.pi)
        assert aligned.heading_error == pytest.approx(0.0, abs=1e-9)
        left = projector.project(15.0, 0.0, vehicle_heading=math.pi / 2 + 0.2)
        assert left.heading_error == pytest.approx(0.2, abs=1e-9)
        assert projector.project(15.0, 0.0).heading_error is None

    def test_projection_is_frozen(self):
        result = FrenetProjector(circle()).reset(15.0, 0.0)
        assert isinstance(result, Projection)
        with pytest.raises(dataclasses.FrozenInstanceError):
            result.s = 1.0


class TestNearestIndex:
    def test_vectorised_global_search(self):
        path = ellipse()
        rng = np.random.default_rng(3)
        x, y = rng.uniform(-25, 25, (2, 7, 3))
        indices = nearest_index(path, x, y)
        assert indices.shape == (7, 3)
        brute = np.argmin((x[..., None] - path.x) ** 2 + (y[..., None] - path.y) ** 2, axis=-1)
        np.testing.assert_array_equal(indices, brute)
        assert (
            isinstance(nearest_index(path, 20.0, 0.0), int) and nearest_index(path, 20.0, 0.0) == 0
        )
        with pytest.raises(ValueError, match="same shape"):
            nearest_index(path, [1.0, 2.0], [1.0])


def test_reset_from_start_picks_the_first_loop_at_the_figure8_junction():
    from forceinv.paths import FrenetProjector, figure8

    path = figure8(radius=10.0)
    projector = FrenetProjector(path)
    # a point just ahead of the junction is equidistant from both loops
    first = projector.reset_from_start(0.0, 1.25, math.pi / 2)
    assert first.s < 5.0 and first.curvature > 0
    # and it keeps following the first (left, counter-clockwise) loop
    later = projector.project(-0.5, 3.0, math.pi / 2 + 0.3)
    assert later.curvature > 0 and later.progress > first.progress


def test_reset_from_start_finds_a_point_behind_the_start_of_a_closed_path():
    from forceinv.paths import FrenetProjector, circle

    path = circle(15.0)
    start = path.at(0.0)
    # a rear axle 1.25 m behind the start, on the circle
    behind = path.at(-1.25)
    projection = FrenetProjector(path).reset_from_start(
        float(behind.x), float(behind.y), float(behind.heading)
    )
    assert abs(projection.cross_track_error) < 1e-3
    assert abs(projection.s - (path.length - 1.25)) < 1e-2
    assert start.s == 0.0
