"""The four analytic benchmark references of thesis sec. 8.1."""

import numpy as np
import pytest

from forceinv.paths import circle, ellipse, figure8, make, names, slalom


def wrapped(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def closing_heading_change(path):
    """Total heading change over one lap, including the closing segment."""
    return path.polyline.heading[-1] - path.polyline.heading[0]


ALL_REFERENCES = [ellipse, circle, figure8, slalom]


class TestCircle:
    @pytest.mark.parametrize("radius", [15.0, 2.5, 100.0])
    def test_curvature_is_one_over_radius_everywhere(self, radius):
        path = circle(radius=radius)
        np.testing.assert_allclose(path.curvature, 1.0 / radius, rtol=1e-12)
        np.testing.assert_allclose(np.hypot(path.x, path.y), radius, rtol=1e-12)

    def test_arc_length_is_two_pi_r(self):
        path = circle(radius=15.0)
        assert path.length == pytest.approx(2 * np.pi * 15.0, rel=1e-3)
        assert path.closed

    def test_counter_clockwise_from_positive_x(self):
        path = circle()
        assert (path.x[0], path.y[0]) == pytest.approx((15.0, 0.0))
        assert path.heading[0] == pytest.approx(np.pi / 2)
        assert closing_heading_change(path) == pytest.approx(2 * np.pi, abs=1e-9)


class TestEllipse:
    def test_curvature_at_ends_and_sides(self):
        a, b = 20.0, 10.0
        path = ellipse(semi_major=a, semi_minor=b)
        end = path.at(0.0)
        side = path.at(path.length / 4)
        opposite_end = path.at(path.length / 2)
        assert end.curvature == pytest.approx(a / b**2, rel=1e-6)  # radius b^2/a = 5 m
        assert opposite_end.curvature == pytest.approx(a / b**2, rel=1e-3)
        assert side.curvature == pytest.approx(b / a**2, rel=1e-3)
        assert path.curvature.max() == pytest.approx(a / b**2, rel=1e-6)
        assert path.curvature.min() == pytest.approx(b / a**2, rel=1e-5)

    def test_points_lie_on_the_ellipse(self):
        path = ellipse(semi_major=30.0, semi_minor=12.0)
        np.testing.assert_allclose((path.x / 30.0) ** 2 + (path.y / 12.0) ** 2, 1.0, rtol=1e-12)

    def test_start_and_direction(self):
        path = ellipse()
        assert (path.x[0], path.y[0], path.heading[0]) == pytest.approx((20.0, 0.0, np.pi / 2))
        assert closing_heading_change(path) == pytest.approx(2 * np.pi, abs=1e-9)

    def test_perimeter_matches_ramanujan(self):
        a, b = 20.0, 10.0
        h = ((a - b) / (a + b)) ** 2
        perimeter = np.pi * (a + b) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))
        assert ellipse(a, b).length == pytest.approx(perimeter, rel=1e-6)


class TestFigure8:
    def test_two_loops_of_opposite_curvature(self):
        radius = 10.0
        path = figure8(radius=radius)
        first_loop = path.s < path.length / 2
        np.testing.assert_allclose(path.curvature[first_loop], 1 / radius)
        np.testing.assert_allclose(path.curvature[~first_loop], -1 / radius)
        assert path.length == pytest.approx(4 * np.pi * radius, rel=1e-9)

    def test_total_heading_change_is_zero(self):
        path = figure8()
        assert closing_heading_change(path) == pytest.approx(0.0, abs=1e-9)
        assert np.ptp(path.heading) == pytest.approx(2 * np.pi, abs=0.02)

    def test_passes_the_origin_twice_heading_plus_y(self):
        path = figure8()
        for s in (0.0, path.length / 2):
            point = path.at(s)
            assert (point.x, point.y) == pytest.approx((0.0, 0.0), abs=1e-9)
            # linear interpolation between samples: heading within one sample's turn (kappa * ds)
            assert wrapped(point.heading - np.pi / 2) == pytest.approx(0.0, abs=path.spacing / 10.0)
        assert path.x[path.s < path.length / 2].max() <= 1e-9  # left loop stays at x <= 0
        assert path.x[path.s > path.length / 2].min() >= -1e-9


class TestSlalom:
    def test_shape_and_curvature(self):
        amplitude, pitch = 5.0, 40.0
        path = slalom(amplitude=amplitude, pitch=pitch, periods=3)
        assert not path.closed
        np.testing.assert_allclose(
            path.y, amplitude * np.sin(2 * np.pi * path.x / pitch), atol=1e-12
        )
        assert path.x[-1] == pytest.approx(3 * pitch)
        peak_curvature = amplitude * (2 * np.pi / pitch) ** 2
        assert path.curvature.max() == pytest.approx(peak_curvature, rel=1e-4)
        assert path.curvature.min() == pytest.approx(-peak_curvature, rel=1e-4)
        # right turn (negative curvature) at the first crest, y = +A
        crest = np.argmax(path.y[: len(path) // 3])
        assert path.curvature[crest] < 0

    def test_periods_scale_length(self):
        assert slalom(periods=2).length == pytest.approx(2 / 3 * slalom(periods=3).length, rel=1e-9)


@pytest.mark.parametrize("generator", ALL_REFERENCES)
class TestAllReferences:
    def test_even_spacing(self, generator):
        path = generator(spacing=0.25)
        steps = np.diff(path.s)
        np.testing.assert_allclose(steps, steps[0], rtol=1e-9)
        assert steps[0] == pytest.approx(0.25, rel=0.01)
        chords = np.hypot(np.diff(path.x), np.diff(path.y))
        np.testing.assert_allclose(chords, steps, rtol=2e-3)

    def test_heading_matches_finite_differences(self, generator):
        path = generator()
        chord_heading = np.arctan2(np.diff(path.y), np.diff(path.x))
        midpoint_heading = 0.5 * (path.heading[1:] + path.heading[:-1])
        jump = np.abs(np.diff(path.curvature)) > 1e-9  # figure-8 loop change
        np.testing.assert_allclose(wrapped(chord_heading - midpoint_heading)[~jump], 0.0, atol=1e-5)

    def test_analytic_curvature_matches_heading_rate(self, generator):
        path = generator()
        heading_rate = np.diff(path.heading) / np.diff(path.s)
        midpoint_curvature = 0.5 * (path.curvature[1:] + path.curvature[:-1])
        jump = np.abs(np.diff(path.curvature)) > 0.05
        np.testing.assert_allclose(heading_rate[~jump], midpoint_curvature[~jump], atol=2e-4)

    def test_constant_speed(self, generator):
        np.testing.assert_allclose(generator(speed=8.5).v_ref, 8.5)
        np.testing.assert_allclose(generator().v_ref, 5.0)

    def test_rejects_bad_parameters(self, generator):
        with pytest.raises(ValueError, match="spacing"):
            generator(spacing=-0.1)
        with pytest.raises(ValueError, match="speed"):
            generator(speed=-1.0)


def test_registry():
    assert names() == ["ellipse", "circle", "figure8", "slalom"]
    assert make("circle", radius=7.0).curvature[0] == pytest.approx(1 / 7.0)
    assert make("Figure-8").name == "figure8"
    with pytest.raises(ValueError, match="ellipse, circle, figure8, slalom"):
        make("hairpin")
    with pytest.raises(ValueError, match="radius"):
        make("circle", radius=0.0)


# Issue 12, finding 11: sample counts are bounded before anything is allocated (a circle of
# radius 1e9 m at 0.1 m spacing used to ask for terabytes and die with a MemoryError).
@pytest.mark.parametrize("make_path", [
    lambda: circle(radius=1e9),
    lambda: ellipse(spacing=1e-9),
    lambda: slalom(periods=1e12),
    lambda: figure8(radius=1e300),
], ids=["huge_circle", "tiny_spacing", "long_slalom", "overflowing_figure8"])
def test_a_path_with_too_many_samples_is_a_path_error(make_path):
    from forceinv.errors import PathError
    from forceinv.paths.path import MAX_SAMPLES

    with pytest.raises(PathError, match=f"at most {MAX_SAMPLES}") as info:
        make_path()
    assert "spacing" in str(info.value)


def test_a_path_speed_above_the_maximum_is_a_path_error():
    from forceinv.errors import PathError

    with pytest.raises(PathError, match="speed=1e\\+300.*200"):
        circle(speed=1e300)
