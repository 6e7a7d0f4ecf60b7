"""Front end: faithful mode is a pass-through, default mode tracks an achievable reference."""

import dataclasses

import numpy as np
import pytest

from forceinv.paths import circle, ellipse, slalom
from forceinv.planning import (
    FrontEnd,
    PreparedReference,
    curvature_limit,
    minimum_lap_time,
    traverse_time,
)

from ._helpers import envelope_violation


def test_faithful_mode_leaves_path_untouched_but_reports(sedan):
    path = ellipse(speed=8.5)
    prepared = FrontEnd(sedan, enabled=False).prepare(path)
    assert prepared.mode == "faithful"
    assert prepared.tracked is path and prepared.original is path and not prepared.modified
    assert prepared.report.max_lateral_g == pytest.approx(1.473, abs=0.005)
    assert prepared.report.exceeds_steering.any()
    assert not prepared.reshape_report.changed and "faithful" in prepared.reshape_report.reason
    assert "faithful" in prepared.describe()


def test_default_mode_tracks_an_achievable_reference(sedan):
    path = ellipse(speed=8.5)
    prepared = FrontEnd(sedan, margin=0.9).prepare(path)
    tracked = prepared.tracked
    assert prepared.mode == "default" and prepared.modified
    assert tracked.name == "ellipse (reshaped)"
    # The report describes the ORIGINAL demand ...
    assert prepared.report.max_lateral_g == pytest.approx(8.5**2 / 5.0 / 9.81, rel=1e-3)
    assert not prepared.report.feasible
    # ... the tracked reference fits steering and the 90 % friction margin, under the
    # original speed.
    assert np.max(np.abs(tracked.curvature)) <= curvature_limit(sedan)
    assert np.all(tracked.v_ref <= 8.5) and tracked.v_ref.max() == pytest.approx(8.5)
    assert envelope_violation(tracked, tracked.v_ref, sedan, 0.9) <= 1e-9
    assert prepared.tracked_report.feasible
    assert prepared.tracked_report.max_utilisation <= 0.9 + 1e-9
    assert prepared.minimum_time <= prepared.planned_time
    assert prepared.minimum_time == pytest.approx(minimum_lap_time(tracked, sedan, v_cap=8.5))
    text = prepared.describe()
    assert "1.47 g" in text and "reshaped" in text and "Tracked speed" in text
    row = prepared.summary()
    assert (
        row["mode"] == "default"
        and row["reshape_reshaped"]
        and row["tracked_max_utilisation"] <= 0.9 + 1e-9
    )


def test_feasible_reference_passes_through(sedan):
    path = circle(speed=7.0)
    prepared = FrontEnd(sedan).prepare(path)
    assert prepared.tracked is path and not prepared.modified
    assert prepared.planned_time == pytest.approx(traverse_time(path, path.v_ref))


def test_speed_only_change_keeps_geometry(sedan):
    path = slalom(speed=8.5)  # 1.01 mu g at the peaks, radii well above the minimum
    prepared = FrontEnd(sedan).prepare(path)
    assert not prepared.reshape_report.changed
    np.testing.assert_array_equal(prepared.tracked.x, path.x)
    assert prepared.tracked.v_ref.min() < 8.5 and prepared.tracked.v_ref[0] == 8.5


def test_to_original_maps_back_with_the_deviation(sedan):
    prepared = FrontEnd(sedan).prepare(ellipse(speed=7.0))
    s = prepared.tracked.s[::20]
    s_original, lateral = prepared.to_original(s)
    np.testing.assert_allclose(lateral, prepared.reshape_report.lateral_deviation[::20], atol=1e-9)
    # the reshaped ends are shorter than the 5 m arcs they replace: the two arc lengths
    # drift apart by under a metre over the lap (1 % of it)
    assert np.all(
        np.abs(np.angle(np.exp(2j * np.pi * (s_original - s) / prepared.original.length))) < 0.065
    )
    single = prepared.to_original(0.0)
    assert isinstance(single[0], float) and single[1] == pytest.approx(
        prepared.reshape_report.lateral_deviation[0]
    )


def test_untrackable_geometry_is_reported_not_raised(sedan):
    from forceinv.paths import figure8

    prepared = FrontEnd(sedan).prepare(figure8(radius=5.0, speed=8.5))
    assert "reshaping failed" in prepared.reshape_report.reason
    assert prepared.tracked.v_ref.max() < 8.5  # the speed is still made achievable
    assert prepared.tracked_report.exceeds_steering.all()


def test_bad_configuration_is_rejected(sedan):
    with pytest.raises(ValueError, match="margin"):
        FrontEnd(sedan, margin=1.2)
    with pytest.raises(ValueError, match="params"):
        FrontEnd("thesis_sedan")
    with pytest.raises(ValueError, match="path"):
        FrontEnd(sedan).prepare([1, 2, 3])
    prepared = FrontEnd(sedan).prepare(circle())
    assert isinstance(prepared, PreparedReference)
    with pytest.raises(dataclasses.FrozenInstanceError):
        prepared.mode = "faithful"


@pytest.mark.parametrize("name", ["ellipse", "circle", "figure8", "slalom"])
@pytest.mark.parametrize("speed", [4.0, 5.5, 7.0, 8.5])
def test_every_protocol_cell_becomes_achievable(sedan, name, speed):
    """Thesis sec. 8.1 grid: after the front end, no cell exceeds the margin or the
    steering limit.
    """
    from forceinv.paths import make

    prepared = FrontEnd(sedan).prepare(make(name, speed=speed))
    assert prepared.tracked_report.feasible
    assert prepared.tracked_report.max_utilisation <= 0.9 + 1e-9
    assert np.max(np.abs(prepared.tracked.curvature)) <= curvature_limit(sedan)
    assert np.all(prepared.tracked.v_ref <= speed)
    # The original demand is explained either way: infeasible exactly where the thesis grid is.
    original_infeasible = speed**2 * np.max(np.abs(prepared.original.curvature)) > sedan.mu * 9.81
    assert prepared.report.exceeds_friction.any() == original_infeasible
    assert prepared.reshape_report.changed == (name == "ellipse")


def test_curvature_jump_at_the_figure8_junction_slows_the_car():
    """The junction flips the curvature from +1/R to -1/R: the lateral-acceleration step
    v^2 * 2/R must fit the planning budget, so the profile slows down there only."""
    import numpy as np

    from forceinv.params import GRAVITY, load_preset
    from forceinv.paths import figure8
    from forceinv.planning import FrontEnd

    params = load_preset("thesis_sedan")
    path = figure8(radius=10.0, speed=8.5)
    prepared = FrontEnd(params).prepare(path)
    junction_cap = np.sqrt(0.9 * params.mu * GRAVITY / (2.0 / 10.0))
    v = prepared.tracked.v_ref
    assert v[0] <= junction_cap + 1e-6
    assert np.max(v) > junction_cap + 1.0  # away from the junction the car runs faster
    off = FrontEnd(params, transition_time=0.0).prepare(path)
    assert off.tracked.v_ref[0] > junction_cap + 1.0


@pytest.mark.parametrize("longitudinal_margin", [0.85, 0.6, 1.0])
def test_the_profile_plans_with_a_share_of_the_acceleration_range(sedan, longitudinal_margin):
    """A straight run-up into a hairpin: the tracked profile launches and brakes with at most
    ``longitudinal_margin`` of accel_max and -accel_min, and uses that much (braking is the
    binding limit on the long straight)."""
    from forceinv.paths import chicane_circuit
    from forceinv.planning import segment_accelerations

    prepared = FrontEnd(sedan, longitudinal_margin=longitudinal_margin).prepare(
        chicane_circuit(offset=0.0, speed=60.0), start_speed=0.0)
    accel = segment_accelerations(prepared.tracked, prepared.tracked.v_ref)[:-1]  # not the wrap
    assert np.max(accel) <= longitudinal_margin * sedan.accel_max + 1e-6
    assert np.min(accel) >= longitudinal_margin * sedan.accel_min - 1e-6
    assert np.min(accel) < 0.97 * longitudinal_margin * sedan.accel_min


def test_the_longitudinal_margin_is_validated(sedan):
    with pytest.raises(ValueError, match="longitudinal_margin"):
        FrontEnd(sedan, longitudinal_margin=1.5)
