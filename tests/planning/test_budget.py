"""Friction-budget screen: the numbers the issue quotes, and the physics of the demand."""

import math

import numpy as np
import pytest

from forceinv.params import GRAVITY
from forceinv.paths import circle, ellipse, slalom
from forceinv.planning import curvature_limit, friction_report, longitudinal_demand

from ._helpers import path_from_curvature


def test_sedan_kinematic_limit_is_5_6_m(sedan):
    assert curvature_limit(sedan) == pytest.approx(math.tan(math.radians(24.0)) / 2.5)
    assert 1.0 / curvature_limit(sedan) == pytest.approx(5.615, abs=1e-3)


@pytest.mark.parametrize("speed, lateral_g", [(7.0, 1.0), (8.5, 1.47)])
def test_ellipse_demand_matches_issue(sedan, speed, lateral_g):
    report = friction_report(ellipse(speed=speed), sedan)
    # End radius b^2/a = 5 m: v^2 / 5 m.
    assert report.max_lateral_g == pytest.approx(speed**2 / 5.0 / GRAVITY, rel=1e-3)
    assert report.max_lateral_g == pytest.approx(lateral_g, rel=0.03)
    assert report.min_radius == pytest.approx(5.0, rel=1e-3)
    assert report.max_utilisation == pytest.approx(report.max_lateral_g / sedan.mu, rel=1e-6)
    assert not report.feasible
    assert report.exceeds_friction.any() and report.exceeds_steering.any()
    # The peak demand is at an end of the major axis (s = 0 or half a lap).
    assert min(report.max_lateral_s, abs(report.max_lateral_s - 0.5 * ellipse().length)) < 0.2
    text = report.describe()
    assert f"{lateral_g:.2f} g" in text or f"{report.max_lateral_g:.2f} g" in text
    assert "friction budget 0.90 g" in text
    assert "5.0 m tightest radius is below the 5.6 m kinematic minimum" in text


def test_ellipse_steering_flag_marks_both_ends_at_any_speed(sedan):
    path = ellipse(speed=4.0)
    report = friction_report(path, sedan)
    assert not report.exceeds_friction.any()  # 0.33 g is fine ...
    flagged = path.s[report.exceeds_steering]
    near_start = np.minimum(flagged, path.length - flagged) < 3.0
    near_half = np.abs(flagged - 0.5 * path.length) < 3.0
    assert (
        np.all(near_start | near_half) and near_start.any() and near_half.any()
    )  # ... the 5 m ends are not
    assert np.all(np.abs(path.curvature[report.exceeds_steering]) > curvature_limit(sedan))
    assert (
        "kinematic minimum" in report.describe()
        and "within the friction budget" in report.describe()
    )


def test_circle_at_thesis_top_speed(sedan):
    # Thesis sec. 8.1: ~4.8 m/s^2 on the 15 m circle at 8.5 m/s.
    report = friction_report(circle(speed=8.5), sedan)
    np.testing.assert_allclose(report.lateral_accel, 8.5**2 / 15.0, rtol=1e-9)
    assert report.lateral_accel[0] > 0  # counter-clockwise = left turn = positive (ISO)
    np.testing.assert_allclose(report.longitudinal_accel, 0.0, atol=1e-9)
    assert report.feasible and not report.exceeds_margin.any()
    assert report.infeasible_fraction == 0.0


def test_clockwise_turn_gives_negative_lateral_demand(sedan):
    path = path_from_curvature(np.full(400, -0.05), v_ref=6.0)
    report = friction_report(path, sedan)
    np.testing.assert_allclose(report.lateral_accel, -36.0 * 0.05)


def test_longitudinal_demand_is_v_dv_ds(sedan):
    path = slalom()
    accel = 1.2
    speed = np.sqrt(16.0 + 2.0 * accel * path.s)  # constant acceleration in s
    report = friction_report(path, sedan, speed=speed)
    np.testing.assert_allclose(report.longitudinal_accel, accel, rtol=1e-9)
    expected = np.hypot(speed**2 * path.curvature, accel) / (sedan.mu * GRAVITY)
    np.testing.assert_allclose(report.utilisation, expected, rtol=1e-9)
    assert not report.exceeds_drive.any()
    strong = friction_report(path, sedan, speed=np.sqrt(16.0 + 2.0 * 4.0 * path.s))
    assert strong.exceeds_drive.all()  # 4 m/s^2 > accel_max 2.5
    assert "drive/brake limits" in strong.describe()


def test_longitudinal_demand_is_periodic_on_closed_paths():
    path = circle()
    speed = np.sqrt(40.0 + 10.0 * np.sin(2 * math.pi * path.s / path.length))
    expected = 5.0 * (2 * math.pi / path.length) * np.cos(2 * math.pi * path.s / path.length)
    np.testing.assert_allclose(longitudinal_demand(path, speed), expected, atol=1e-5)


def test_margin_flag_sits_between_feasible_and_infeasible(sedan):
    # 15 m circle at 0.85 mu g: above the 90 % margin? no; at 0.95 mu g: above margin,
    # inside budget.
    for share, over_margin in ((0.85, False), (0.95, True)):
        speed = math.sqrt(share * sedan.mu * GRAVITY * 15.0)
        report = friction_report(circle(speed=speed), sedan, margin=0.9)
        assert report.exceeds_margin.all() == over_margin
        assert report.feasible
    assert "planning margin" in report.describe()


def test_summary_and_bad_input(sedan):
    report = friction_report(ellipse(speed=8.5), sedan)
    row = report.summary()
    assert row["max_lateral_g"] == pytest.approx(1.473, abs=0.005)
    assert row["min_turn_radius"] == pytest.approx(5.615, abs=1e-3)
    assert 0.0 < row["infeasible_fraction"] < 0.5
    with pytest.raises(ValueError, match="margin"):
        friction_report(circle(), sedan, margin=1.5)
    with pytest.raises(ValueError, match="speed"):
        friction_report(circle(), sedan, speed=np.ones(3))
    with pytest.raises(ValueError):
        report.utilisation[0] = 0.0  # read-only arrays
