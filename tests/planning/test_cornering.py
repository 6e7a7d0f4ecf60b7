"""The steady-state cornering envelope and the speed cap it puts on the front end."""

import math

import numpy as np
import pytest

from forceinv.params import GRAVITY, load_preset
from forceinv.planning import FrontEnd
from forceinv.planning.budget import curvature_limit
from forceinv.planning.cornering import cornering_envelope, speed_grid
from forceinv.planning.steady_state import steady_state

SEDAN = load_preset("thesis_sedan")


@pytest.fixture(scope="module")
def envelope():
    return cornering_envelope(SEDAN, 12.0)


def test_envelope_shrinks_with_speed_and_starts_at_the_kinematic_limit(envelope):
    reach = envelope.max_curvature
    assert np.all(np.diff(reach) <= 0.0)
    share_limit = math.tan(envelope.steer_share * SEDAN.steer_max) / SEDAN.wheelbase
    assert reach[0] == pytest.approx(share_limit, rel=2e-3)  # a crawl turns kinematically
    assert reach[0] < curvature_limit(SEDAN)
    # load transfer and the front/rear balance keep the steady lateral acceleration below mu g
    assert np.max(envelope.peak_lateral_accel) < SEDAN.mu * GRAVITY
    assert np.max(envelope.peak_lateral_accel) > 0.7 * SEDAN.mu * GRAVITY


@pytest.mark.parametrize("curvature", [0.06, 0.1, 0.14, 0.16])
def test_at_the_speed_limit_the_car_holds_the_curvature_within_the_steer_share(envelope, curvature):
    speed = float(envelope.speed_limit(curvature))
    assert math.isfinite(speed) and 1.0 < speed < 12.0
    steer = envelope.steer_share * SEDAN.steer_max
    below = steady_state("enhanced", SEDAN, speed=0.97 * speed, steer=steer)
    assert below.converged and below.yaw_rate / below.speed >= curvature * 0.995
    # and a clearly faster car cannot: even full lock does not hold the curve at 1.15 x
    faster = steady_state("enhanced", SEDAN, speed=1.15 * speed, steer=SEDAN.steer_max)
    if faster.converged:
        assert faster.yaw_rate / faster.speed < curvature or faster.lateral_accel > (
            envelope.margin * np.interp(1.15 * speed, envelope.speeds, envelope.peak_lateral_accel))


def test_speed_limit_is_monotone_and_free_on_gentle_curves(envelope):
    kappa = np.linspace(0.0, 0.2, 81)
    limit = envelope.speed_limit(kappa)
    assert np.all(np.diff(limit[np.isfinite(limit)]) <= 1e-12)
    assert np.isinf(envelope.speed_limit(0.0)) and np.isinf(envelope.speed_limit(-0.01))
    assert envelope.speed_limit(0.2) == envelope.speeds[0]  # tighter than any steer: crawl
    np.testing.assert_array_equal(envelope.speed_limit(-kappa), limit)  # left-right symmetric


def test_speed_grid_covers_the_cap():
    for top in (0.7, 3.0, 8.5, 10.0, 45.0, 100.0):
        grid = speed_grid(top)
        assert grid[0] == 0.5 and grid[-1] >= top and np.all(np.diff(grid) > 0)


@pytest.mark.parametrize("bad", [dict(top_speed=0.0), dict(top_speed=math.nan),
                                 dict(top_speed=8.0, steer_share=1.2),
                                 dict(top_speed=8.0, margin=0.0)])
def test_bad_envelope_options_are_rejected(bad):
    with pytest.raises(ValueError):
        cornering_envelope(SEDAN, **bad)


def test_front_end_slows_the_reshaped_ellipse_ends_to_what_the_steering_allows():
    from forceinv.paths import ellipse

    path = ellipse(speed=7.0)
    front_end = FrontEnd(SEDAN)
    capped = front_end.prepare(path)
    free = FrontEnd(SEDAN, cornering=False).prepare(path)
    tracked = capped.tracked
    envelope = cornering_envelope(SEDAN, 7.0, front_end.steer_share, front_end.cornering_margin)
    cap = envelope.speed_limit(tracked.curvature)
    assert np.all(tracked.v_ref <= cap + 1e-9)
    assert np.min(tracked.v_ref[10:]) < np.min(free.tracked.v_ref[10:]) - 0.3
    assert capped.tracked_report.max_utilisation <= 0.9 + 1e-9


def test_front_end_falls_back_to_a_gentler_reshape_when_the_first_cannot_rejoin():
    from ._helpers import path_from_curvature

    s = np.arange(0.0, 40.0 + 4 * math.pi, 0.1)
    hairpin = path_from_curvature(np.where((s > 20.0) & (s < 20.0 + 4 * math.pi), 0.25, 0.0),
                                  name="hairpin")
    prepared = FrontEnd(SEDAN).prepare(hairpin)
    report = prepared.reshape_report
    assert report.changed
    assert report.curvature_limit == pytest.approx(0.95 * report.kappa_max)
    for field in ("x", "y", "heading"):  # rejoins the straight after the U-turn
        assert getattr(prepared.tracked, field)[-1] == pytest.approx(
            getattr(hairpin, field)[-1], abs=1e-6
        )
