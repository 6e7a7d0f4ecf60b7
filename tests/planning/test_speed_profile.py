"""Forward-backward speed profile.

Inside the friction envelope, under the cap, periodic when closed.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from forceinv.params import GRAVITY
from forceinv.paths import Path, circle, ellipse, figure8, load_tumftm, slalom
from forceinv.planning import (
    achievable_speed_profile,
    minimum_lap_time,
    segment_accelerations,
    traverse_time,
)

from ._helpers import circle_speed_limit, envelope_violation, path_from_curvature

TOLERANCE = 1e-9


@pytest.mark.parametrize("make", [ellipse, circle, figure8, slalom])
@pytest.mark.parametrize("speed", [4.0, 5.5, 7.0, 8.5])
def test_benchmark_references_stay_in_envelope(sedan, make, speed):
    path = make(speed=speed)
    profile = achievable_speed_profile(path, sedan)
    assert envelope_violation(path, profile, sedan, 0.9) <= TOLERANCE
    assert np.all(profile <= path.v_ref)
    assert np.all(np.isfinite(profile)) and np.all(profile > 0)


def test_circle_below_limit_keeps_v_ref(sedan):
    path = circle(speed=8.5)  # 0.49 g < 0.81 g
    np.testing.assert_array_equal(achievable_speed_profile(path, sedan), path.v_ref)


def test_circle_above_limit_runs_at_margin_speed(sedan):
    no_drag = sedan.replace(drag_coefficient=0.0)
    path = circle(speed=20.0)
    expected = circle_speed_limit(sedan, 0.9, 15.0)
    np.testing.assert_allclose(
        achievable_speed_profile(path, no_drag, margin=0.9), expected, rtol=1e-9
    )
    # With drag the tires also push forward, so slightly (< 0.1 %) below.
    with_drag = achievable_speed_profile(path, sedan, margin=0.9)
    assert np.all(with_drag < expected) and np.all(with_drag > expected * 0.999)
    np.testing.assert_allclose(
        achievable_speed_profile(path, no_drag, margin=0.6),
        circle_speed_limit(sedan, 0.6, 15.0),
        rtol=1e-9,
    )


def test_ellipse_slows_only_for_its_ends(sedan):
    path = ellipse(speed=8.5)
    profile = achievable_speed_profile(path, sedan)
    # Minimum speed at the 5 m ends: sqrt(0.9 mu g 5) = 6.30 m/s; the flanks reach the 8.5 m/s cap.
    assert profile.min() == pytest.approx(circle_speed_limit(sedan, 0.9, 5.0), rel=1e-3)
    assert profile.max() == pytest.approx(8.5)
    assert profile[0] == pytest.approx(profile.min(), rel=1e-3)
    # It brakes before the end at (almost) the brake limit available next to the lateral demand.
    assert segment_accelerations(path, profile).min() < -0.5


def test_closed_profile_is_periodic(sedan):
    path = ellipse(speed=8.5)
    profile = achievable_speed_profile(path, sedan)
    shift = 237
    rolled = Path.from_samples(
        np.arange(len(path)) * path.spacing,
        np.roll(path.x, -shift),
        np.roll(path.y, -shift),
        np.roll(path.heading, -shift),
        np.roll(path.curvature, -shift),
        closed=True,
        v_ref=np.roll(path.v_ref, -shift),
        length=path.length,
    )
    # The same loop started elsewhere gives the same speeds: the start/finish joins.
    np.testing.assert_allclose(
        achievable_speed_profile(rolled, sedan), np.roll(profile, -shift), rtol=1e-9
    )
    # The closing segment (last sample back to the first) is inside the envelope.
    assert envelope_violation(path, profile, sedan, 0.9) <= TOLERANCE
    # Without drag (which makes braking in and driving out differ) the profile is symmetric
    # about s = 0, start and finish, and both ends of the ellipse get the same speed.
    profile = achievable_speed_profile(path, sedan.replace(drag_coefficient=0.0))
    assert profile[0] == pytest.approx(
        profile[np.argmin(np.abs(path.s - 0.5 * path.length))], rel=1e-4
    )
    assert profile[-1] == pytest.approx(profile[1], rel=1e-6)  # symmetric about s = 0


def test_open_path_starts_at_v_ref_and_ends_free(sedan):
    # Straight, then a 10 m arc at the end of the path: the profile starts at v_ref and
    # brakes into the arc, the end speed set only by the arc.
    curvature = np.concatenate((np.zeros(1000), np.full(300, 0.1)))
    path = path_from_curvature(curvature, v_ref=15.0)
    profile = achievable_speed_profile(path, sedan)
    assert profile[0] == 15.0
    assert profile[-1] == pytest.approx(circle_speed_limit(sedan, 0.9, 10.0), rel=1e-3)
    assert envelope_violation(path, profile, sedan, 0.9) <= TOLERANCE


def test_straight_line_acceleration_matches_drive_limit(sedan):
    no_drag = sedan.replace(drag_coefficient=0.0)
    path = path_from_curvature(np.zeros(1001), v_ref=np.where(np.arange(1001) == 0, 5.0, 50.0))
    profile = achievable_speed_profile(path, no_drag)
    expected = np.minimum(np.sqrt(25.0 + 2 * sedan.accel_max * path.s), 50.0)
    np.testing.assert_allclose(profile, expected, rtol=1e-9)
    # Drag eats into the drive force: slower, never faster.
    assert np.all(achievable_speed_profile(path, sedan) <= profile + 1e-12)


def test_v_max_overrides_the_cap(sedan):
    path = circle(speed=3.0)
    np.testing.assert_allclose(achievable_speed_profile(path, sedan, v_max=6.0), 6.0)
    np.testing.assert_allclose(
        achievable_speed_profile(path, sedan, v_max=100.0),
        achievable_speed_profile(path.with_speed(100.0), sedan),
    )
    with pytest.raises(ValueError, match="envelope"):
        achievable_speed_profile(path, sedan, envelope="box")
    with pytest.raises(ValueError, match="margin"):
        achievable_speed_profile(path, sedan, margin=0.0)


curvature_profiles = st.lists(st.floats(-0.4, 0.4), min_size=2, max_size=12)


@given(
    knots=curvature_profiles,
    length=st.floats(20.0, 300.0),
    closed=st.booleans(),
    caps=st.lists(st.floats(0.0, 40.0), min_size=2, max_size=8),
    mu=st.floats(0.3, 1.3),
    margin=st.floats(0.3, 1.0),
    envelope=st.sampled_from(["ellipse", "circle"]),
)
def test_random_profiles_never_leave_envelope_or_exceed_cap(
    sedan, knots, length, closed, caps, mu, margin, envelope
):
    count = int(length / 0.25)
    s = np.linspace(0.0, 1.0, count)
    curvature = np.interp(s, np.linspace(0, 1, len(knots)), knots)
    v_ref = np.interp(s, np.linspace(0, 1, len(caps)), caps)
    path = path_from_curvature(
        curvature, spacing=0.25, closed=closed, v_ref=v_ref, length=count * 0.25 if closed else None
    )
    params = sedan.replace(mu=mu)
    profile = achievable_speed_profile(path, params, margin=margin, envelope=envelope)
    assert np.all(np.isfinite(profile)) and np.all(profile >= 0.0)
    assert np.all(profile <= path.v_ref)
    if envelope == "ellipse":
        assert envelope_violation(path, profile, params, margin) <= TOLERANCE
    else:  # friction circle, actuator limits separately
        ds = np.diff(path.s) if not closed else np.append(np.diff(path.s), path.length - path.s[-1])
        nxt = np.roll(profile, -1) if closed else profile[1:]
        this = profile if closed else profile[:-1]
        k_next = np.roll(np.abs(curvature), -1) if closed else np.abs(curvature)[1:]
        k_this = np.abs(curvature) if closed else np.abs(curvature)[:-1]
        a_x = (nxt**2 - this**2) / (2 * ds)
        a_y = np.maximum(this**2 * k_this, nxt**2 * k_next)
        assert np.all(np.hypot(a_x, a_y) <= margin * mu * GRAVITY * (1 + TOLERANCE) + TOLERANCE)
        assert np.all(a_x <= params.accel_max * (1 + TOLERANCE))
        assert np.all(a_x >= params.accel_min * (1 + TOLERANCE))


def test_minimum_lap_time_on_feasible_circle_is_length_over_speed(sedan):
    path = circle(speed=8.5)
    assert minimum_lap_time(path, sedan) == pytest.approx(path.length / 8.5, rel=1e-12)
    # Above the limit: the full budget (margin 1) sets the speed.
    fast = circle(speed=30.0)
    v_limit = circle_speed_limit(sedan, 1.0, 15.0)
    assert minimum_lap_time(fast, sedan) == pytest.approx(fast.length / v_limit, rel=1e-3)
    assert minimum_lap_time(fast, sedan) < traverse_time(
        fast, achievable_speed_profile(fast, sedan)
    )


def test_minimum_lap_time_is_a_lower_bound_of_the_margin_profile(sedan):
    for speed in (4.0, 7.0, 8.5):
        for make in (ellipse, slalom, figure8):
            path = make(speed=speed)
            planned = traverse_time(path, achievable_speed_profile(path, sedan))
            assert minimum_lap_time(path, sedan) <= planned * (1 + 1e-12)
            assert minimum_lap_time(path, sedan) >= path.length / speed * (1 - 1e-12)


def test_monza_lap_time_bound(sedan, tracks_dir):
    monza = load_tumftm(tracks_dir / "Monza.csv")
    bound = minimum_lap_time(monza, sedan, v_cap=100.0)
    # thesis_sedan: 2.5 m/s^2 drive, 0.9 g grip, drag-limited top speed ~89 m/s: about
    # three minutes.
    assert 150.0 < bound < 240.0
    profile = achievable_speed_profile(monza, sedan, v_max=100.0)
    assert envelope_violation(monza, profile, sedan, 0.9) <= TOLERANCE
    assert traverse_time(monza, profile) > bound
    # The capped reference (default 5 m/s) is below the grip limit everywhere.
    assert minimum_lap_time(monza, sedan) == pytest.approx(monza.length / 5.0, rel=1e-9)
    assert math.sqrt(0.9 * sedan.mu * GRAVITY / np.abs(monza.curvature).max()) < profile.max()


def test_the_profile_plans_with_the_drive_limit_above_the_switching_speed():
    """The F1TENTH car (v_switch 7.319 m/s, v_max 20 m/s) accelerates at most
    a_max v_switch / v above v_switch on a straight, and never past v_max."""
    import numpy as np

    from forceinv.params import load_preset
    from forceinv.paths import Path
    from forceinv.planning.speed_profile import achievable_speed_profile

    params = load_preset("f1tenth")
    straight = Path.from_waypoints(np.linspace(0.0, 400.0, 81), np.zeros(81), closed=False,
                                   v_ref=40.0)
    v = achievable_speed_profile(straight, params, start_speed=0.0, margin=1.0)
    ds = np.diff(straight.s)
    accel = (v[1:] ** 2 - v[:-1] ** 2) / (2.0 * ds)
    fast = v[1:] > params.accel_switch_speed * 1.05
    assert fast.any() and v.max() <= params.speed_max + 1e-9
    assert np.isclose(v.max(), params.speed_max)
    allowed = params.accel_max * params.accel_switch_speed / v[1:][fast]
    assert np.all(accel[fast] <= allowed * (1 + 1e-6))
    # the limit binds: well above v_switch the car gets close to it, not to accel_max
    band = (v[1:] > 1.5 * params.accel_switch_speed) & (v[1:] < 0.95 * params.speed_max)
    assert band.any()
    assert np.all(accel[band] < 0.7 * params.accel_max)  # a_max v_switch / v < 0.67 a_max
    # ... and uses all of it: acceleration plus drag and rolling resistance meet the limit
    from forceinv.params import GRAVITY

    resist = (params.rolling_resistance * GRAVITY
              + params.drag_factor / params.mass * v[1:] ** 2)
    limit = params.accel_max * params.accel_switch_speed / v[1:]
    assert np.allclose(accel[band] + resist[band], limit[band], rtol=1e-6)


def test_presets_without_the_switch_plan_as_before():
    """Without accel_switch_speed the actuator share is the plain accel_max."""
    import numpy as np

    from forceinv.params import load_preset
    from forceinv.paths import Path
    from forceinv.planning.speed_profile import achievable_speed_profile

    params = load_preset("thesis_sedan")
    assert params.accel_switch_speed is None
    straight = Path.from_waypoints(np.linspace(0.0, 400.0, 81), np.zeros(81), closed=False,
                                   v_ref=30.0)
    v = achievable_speed_profile(straight, params, start_speed=0.0, margin=1.0,
                                 longitudinal_margin=0.85)
    accel = (v[1:] ** 2 - v[:-1] ** 2) / (2.0 * np.diff(straight.s))
    driving = v[1:] < 29.0
    from forceinv.params import GRAVITY

    resist = (params.rolling_resistance * GRAVITY
              + params.drag_factor / params.mass * v[1:] ** 2)
    expected = min(0.85 * params.accel_max, params.mu * GRAVITY) - resist
    assert np.allclose(accel[driving], expected[driving], rtol=1e-6, atol=1e-6)
