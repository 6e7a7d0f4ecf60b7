"""Path construction, resampling, interpolation and validation (thesis sec. 6.1)."""

import dataclasses
import math

import numpy as np
import pytest

from forceinv.paths import Path


def sampled_circle(radius=15.0, count=60, closed_repeat=False, centre=(0.0, 0.0)):
    angle = np.linspace(0.0, 2 * np.pi, count, endpoint=closed_repeat)
    return centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle)


def chord_headings(path):
    return np.arctan2(np.diff(path.y), np.diff(path.x))


def wrapped(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


class TestFromWaypoints:
    def test_sampled_circle_has_curvature_one_over_radius(self):
        x, y = sampled_circle(radius=15.0, count=60)
        path = Path.from_waypoints(x, y, closed=True)
        np.testing.assert_allclose(path.curvature, 1 / 15.0, rtol=2e-3)

    def test_sampled_circle_length_and_even_spacing(self):
        x, y = sampled_circle(radius=15.0, count=60)
        path = Path.from_waypoints(x, y, closed=True, spacing=0.2)
        assert path.length == pytest.approx(2 * np.pi * 15.0, rel=1e-4)
        steps = np.diff(path.s)
        np.testing.assert_allclose(steps, path.length / len(path), rtol=1e-9)
        assert path.spacing == pytest.approx(0.2, rel=0.01)
        # samples lie on the circle and are evenly spaced in space too
        np.testing.assert_allclose(np.hypot(path.x, path.y), 15.0, atol=1e-4)
        np.testing.assert_allclose(np.hypot(np.diff(path.x), np.diff(path.y)), steps, rtol=1e-3)

    def test_clockwise_circle_has_negative_curvature(self):
        x, y = sampled_circle(radius=10.0, count=40)
        path = Path.from_waypoints(x[::-1], y[::-1], closed=True)
        np.testing.assert_allclose(path.curvature, -0.1, rtol=5e-3)
        lap_heading = path.polyline.heading  # includes the closing segment
        assert lap_heading[-1] - lap_heading[0] == pytest.approx(-2 * np.pi, abs=1e-9)

    def test_heading_matches_finite_differences_and_is_unwrapped(self):
        x, y = sampled_circle(radius=8.0, count=30, centre=(3.0, -2.0))
        path = Path.from_waypoints(x, y, closed=True, spacing=0.05)
        midpoint_heading = 0.5 * (path.heading[1:] + path.heading[:-1])
        np.testing.assert_allclose(wrapped(chord_headings(path) - midpoint_heading), 0.0, atol=1e-5)
        assert np.all(np.abs(np.diff(path.heading)) < 0.1), "heading must be continuous (unwrapped)"
        assert path.heading[-1] - path.heading[0] > 6.0

    def test_repeated_closing_point_is_ignored(self):
        x, y = sampled_circle(count=60)
        x_repeat, y_repeat = np.append(x, x[0]), np.append(y, y[0])
        assert Path.from_waypoints(x_repeat, y_repeat, closed=True).length == pytest.approx(
            Path.from_waypoints(x, y, closed=True).length, rel=1e-9
        )

    def test_open_straight_line(self):
        path = Path.from_waypoints(
            [0, 1, 2, 3, 4, 5], [1, 1, 1, 1, 1, 1], closed=False, spacing=0.25
        )
        assert not path.closed
        assert path.length == pytest.approx(5.0)
        assert path.s[-1] == pytest.approx(5.0)
        np.testing.assert_allclose(path.curvature, 0.0, atol=1e-12)
        np.testing.assert_allclose(path.heading, 0.0, atol=1e-12)
        np.testing.assert_allclose(path.y, 1.0)

    def test_smoothing_gives_usable_curvature_on_noisy_points(self):
        rng = np.random.default_rng(0)
        x, y = sampled_circle(radius=20.0, count=126)  # ~1 m apart
        noisy_x = x + rng.normal(0.0, 0.02, x.size)
        noisy_y = y + rng.normal(0.0, 0.02, y.size)
        raw = Path.from_waypoints(noisy_x, noisy_y, closed=True)
        smooth = Path.from_waypoints(noisy_x, noisy_y, closed=True, smoothing=3.0)
        assert np.max(np.abs(raw.curvature * 20.0 - 1.0)) > 0.5, (
            "2 cm noise should spoil interpolated curvature"
        )
        np.testing.assert_allclose(smooth.curvature, 1 / 20.0, rtol=0.05)
        np.testing.assert_allclose(np.hypot(smooth.x, smooth.y), 20.0, atol=0.05)

    def test_per_waypoint_speed_and_widths_are_resampled(self):
        x = np.linspace(0.0, 30.0, 7)
        speed = np.linspace(2.0, 8.0, 7)
        path = Path.from_waypoints(
            x, 0 * x, closed=False, v_ref=speed, width_left=2.0, width_right=x / 10
        )
        np.testing.assert_allclose(path.v_ref, 2.0 + path.s * 0.2, atol=1e-9)
        np.testing.assert_allclose(path.width_left, 2.0)
        np.testing.assert_allclose(path.width_right, path.s / 10, atol=1e-9)

    def test_unknown_widths_are_none(self):
        x, y = sampled_circle()
        path = Path.from_waypoints(x, y, closed=True, name="loop")
        assert path.width_left is None and path.width_right is None
        assert path.name == "loop"


class TestFromSamples:
    def test_keeps_samples_and_closes_with_chord(self):
        angle = np.linspace(0, 2 * np.pi, 100, endpoint=False)
        s = 5.0 + 10.0 * angle  # offset s is shifted to start at 0
        path = Path.from_samples(
            s, 10 * np.cos(angle), 10 * np.sin(angle), wrapped(angle + np.pi / 2), 0.1 + 0 * s, True
        )
        assert len(path) == 100
        assert path.s[0] == 0.0
        arc_step = 10.0 * (2 * np.pi / 100)
        closing_chord = 2 * 10.0 * math.sin(np.pi / 100)
        assert path.length == pytest.approx(99 * arc_step + closing_chord, rel=1e-12)
        assert np.all(np.diff(path.heading) > 0), "wrapped input heading is unwrapped"

    def test_repeated_last_sample_is_dropped(self):
        angle = np.linspace(0, 2 * np.pi, 101)
        path = Path.from_samples(
            10 * angle,
            10 * np.cos(angle),
            10 * np.sin(angle),
            angle + np.pi / 2,
            0.1 + 0 * angle,
            True,
        )
        assert len(path) == 100
        assert path.length == pytest.approx(20 * np.pi)


class TestQueries:
    def test_at_interpolates_and_wraps_closed_paths(self):
        x, y = sampled_circle(radius=15.0)
        path = Path.from_waypoints(x, y, closed=True)
        point = path.at(path.s[10])
        assert point.x == pytest.approx(path.x[10]) and point.y == pytest.approx(path.y[10])
        assert isinstance(point.x, float)
        wrapped_point = path.at(path.s[10] + 2 * path.length)
        assert wrapped_point.x == pytest.approx(point.x) and wrapped_point.s == pytest.approx(
            point.s
        )
        halfway = path.at(0.5 * (path.s[3] + path.s[4]))
        assert halfway.x == pytest.approx(0.5 * (path.x[3] + path.x[4]))
        # the closing segment is interpolated too, with continuous heading
        closing = path.at(path.length - 0.5 * path.spacing)
        assert closing.y == pytest.approx(0.5 * path.y[-1], abs=1e-9)
        assert closing.heading == pytest.approx(
            path.heading[-1] + 0.5 * path.spacing / 15.0, abs=1e-4
        )

    def test_at_clamps_open_paths_and_vectorises(self):
        path = Path.from_waypoints([0, 1, 2, 3, 4], [0, 0, 0, 0, 0], closed=False)
        points = path.at(np.array([-1.0, 2.5, 9.0]))
        np.testing.assert_allclose(points.x, [0.0, 2.5, 4.0])
        np.testing.assert_allclose(points.v_ref, 5.0)

    def test_with_speed_returns_new_path(self):
        x, y = sampled_circle()
        path = Path.from_waypoints(x, y, closed=True)
        assert path.with_speed(7.0).v_ref == pytest.approx(np.full(len(path), 7.0))
        ramp = path.with_speed(lambda s: 1.0 + s / 10)
        np.testing.assert_allclose(ramp.v_ref, 1.0 + path.s / 10)
        per_sample = path.with_speed(np.arange(len(path), dtype=float))
        assert per_sample.v_ref[5] == 5.0
        np.testing.assert_allclose(path.v_ref, 5.0)  # original untouched
        np.testing.assert_array_equal(ramp.x, path.x)
        with pytest.raises(ValueError, match="non-negative"):
            path.with_speed(-1.0)
        with pytest.raises(ValueError, match="lengths must match"):
            path.with_speed(np.ones(3))

    def test_path_is_immutable(self):
        x, y = sampled_circle()
        path = Path.from_waypoints(x, y, closed=True)
        with pytest.raises(dataclasses.FrozenInstanceError):
            path.length = 3.0
        with pytest.raises(ValueError):
            path.x[0] = 1.0
        assert path.x.dtype == np.float64

    def test_len_is_sample_count(self):
        x, y = sampled_circle()
        path = Path.from_waypoints(x, y, closed=True, spacing=0.5)
        assert len(path) == path.s.size == round(path.length / 0.5)


class TestValidation:
    @pytest.mark.parametrize(
        "x, y, message",
        [
            ([0, 1, 2], [0, 1, 2], "at least 4"),
            ([0, 1, np.nan, 3], [0, 0, 0, 0], "NaN or infinite"),
            ([0, 1, np.inf, 3], [0, 0, 0, 0], "NaN or infinite"),
            ([0, 1, 2, 3], [0, 0, 0], "lengths must match"),
            ([1, 1, 1, 1, 1], [2, 2, 2, 2, 2], "at least 4 distinct"),
            (["a", 1, 2, 3], [0, 0, 0, 0], "sequence of numbers"),
        ],
    )
    def test_bad_waypoints(self, x, y, message):
        with pytest.raises(ValueError, match=message):
            Path.from_waypoints(x, y, closed=False)

    def test_bad_options(self):
        x, y = sampled_circle()
        with pytest.raises(ValueError, match="v_ref must be non-negative"):
            Path.from_waypoints(x, y, closed=True, v_ref=-2.0)
        with pytest.raises(ValueError, match="smoothing"):
            Path.from_waypoints(x, y, closed=True, smoothing=-1.0)
        with pytest.raises(ValueError, match="spacing"):
            Path.from_waypoints(x, y, closed=True, spacing=0.0)

    def test_bad_samples(self):
        s = np.array([0.0, 1.0, 1.0, 2.0])
        with pytest.raises(ValueError, match="strictly increasing"):
            Path.from_samples(s, s, 0 * s, 0 * s, 0 * s, closed=False)
        s = np.arange(5.0)
        with pytest.raises(ValueError, match="curvature"):
            Path.from_samples(s, s, 0 * s, 0 * s, [0, 0, np.nan, 0, 0], closed=False)
        with pytest.raises(ValueError, match="non-negative"):
            Path.from_samples(s, s, 0 * s, 0 * s, 0 * s, closed=False, v_ref=-s)


class TestReversals:
    """A path that turns back on itself between two waypoints (a cusp) has no usable
    heading or curvature there; from_waypoints refuses it, naming the waypoint."""

    def test_open_back_and_forth_line_is_refused(self):
        from forceinv.errors import PathError

        with pytest.raises(PathError, match=r"waypoint 3 \(3, 0\).*180 degrees") as caught:
            Path.from_waypoints([0, 1, 2, 3, 2, 1], [0, 0, 0, 0, 0, 0], closed=False)
        assert "\n" not in str(caught.value)

    def test_closing_segment_of_a_straight_line_is_refused(self):
        from forceinv.errors import PathError

        with pytest.raises(PathError, match=r"waypoint 4 \(4, 0\)"):
            Path.from_waypoints([0, 1, 2, 3, 4], [0, 0, 0, 0, 0], closed=True)

    def test_index_counts_dropped_duplicates(self):
        from forceinv.errors import PathError

        with pytest.raises(PathError, match=r"waypoint 4 \(3, 0\)"):
            Path.from_waypoints([0, 1, 2, 2, 3, 2, 1], [0, 0, 0, 0, 0, 0, 0], closed=False)

    def test_sharp_but_legitimate_turns_are_kept(self):
        # A hairpin of 90-degree corners and a coarse closed polygon still load.
        Path.from_waypoints([0, 10, 10, 0, 0], [0, 0, 1, 1, 2], closed=False, spacing=0.5)
        angle = np.linspace(0, 2 * np.pi, 6, endpoint=False)
        Path.from_waypoints(np.cos(angle), np.sin(angle), closed=True)


# Issue 12, finding 11: the arc-length grids are bounded before they are allocated.
def test_sample_counts_are_bounded_before_allocating():
    from forceinv.errors import PathError
    from forceinv.paths.path import MAX_SAMPLES, even_arc_lengths

    for closed in (True, False):
        with pytest.raises(PathError, match=f"at most {MAX_SAMPLES}"):
            even_arc_lengths(1e12, 0.1, closed)
        with pytest.raises(PathError, match="finite"):
            even_arc_lengths(math.inf, 0.1, closed)
    x = np.array([0.0, 10.0, 20.0, 30.0, 40.0])
    with pytest.raises(PathError, match=f"at most {MAX_SAMPLES}"):
        Path.from_waypoints(x, np.zeros(5), closed=False, spacing=1e-9)
    circle = Path.from_waypoints(20 * np.cos(np.linspace(0, 6, 12)),
                                 20 * np.sin(np.linspace(0, 6, 12)), closed=True)
    with pytest.raises(PathError, match=f"at most {MAX_SAMPLES}"):
        circle.opening(1e12)
