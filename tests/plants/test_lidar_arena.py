"""The LiDAR and the arenas: analytic ranges in a room, angle forms, dropouts, walls on a
track's boundaries, boundary contact ending a rollout, bad arena input."""

import math

import numpy as np
import pytest

from forceinv import params
from forceinv.control import make
from forceinv.control.base import Command, Observation
from forceinv.errors import OptionError, PathError
from forceinv.paths import Path, circle
from forceinv.plants.mujoco import Arena, LidarConfig, MujocoPlant, SensorConfig, as_arena
from forceinv.plants.mujoco.arena import simplify
from forceinv.sim.rollout import rollout

SEDAN = params.load_preset("thesis_sedan")
F1TENTH = params.load_preset("f1tenth")


def _lidar_only(**lidar):
    return SensorConfig(imu=None, wheel_speeds=None, lidar=LidarConfig(**lidar), seed=5)


def _scan(plant, x=0.0, y=0.0, yaw=0.0, steps=30):
    plant.reset(Observation(time=0.0, x=x, y=y, yaw=yaw, v_x=0.0))
    for _ in range(steps):
        plant.step(Command(0.0, 0.0))
    return plant.sensors.pop().lidar


def _room_ranges(angles, x, y, length, width):
    """Distance from (x, y) along each world angle to the inside of a centred rectangle."""
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (0.5 * length - x) / c, np.where(c < 0, (-0.5 * length - x) / c,
                                                                np.inf))
        ty = np.where(s > 0, (0.5 * width - y) / s, np.where(s < 0, (-0.5 * width - y) / s,
                                                               np.inf))
    return np.minimum(tx, ty)


def test_lidar_in_a_room_returns_the_analytic_distances():
    offset = 0.3
    plant = MujocoPlant(SEDAN, sensors=_lidar_only(position=(offset, 0.0, 0.25)),
                        arena=("room", 10.0, 6.0))
    scans = _scan(plant)
    assert len(scans) == 2  # 10 Hz: revolutions at 0 and 0.1 s
    scan = scans[-1]
    assert scan.time == pytest.approx(0.1)
    assert scan.origin == pytest.approx((offset, 0.0, 0.0), abs=1e-3)
    forward = scan.ranges[np.argmin(np.abs(scan.angles))]
    left = scan.ranges[np.argmin(np.abs(scan.angles - math.pi / 2))]
    right = scan.ranges[np.argmin(np.abs(scan.angles + math.pi / 2))]
    back = scan.ranges[np.argmin(np.abs(np.abs(scan.angles) - math.pi))]
    assert forward == pytest.approx(5.0 - offset, abs=0.01)
    assert back == pytest.approx(5.0 + offset, abs=0.01)
    assert left == pytest.approx(3.0, abs=0.01) and right == pytest.approx(3.0, abs=0.01)
    expected = _room_ranges(scan.angles, offset, 0.0, 10.0, 6.0)
    np.testing.assert_allclose(scan.ranges, expected, atol=0.02)
    assert scan.truth.time == scan.time


def test_lidar_angle_forms_iso_and_raw_clockwise_agree():
    plant = MujocoPlant(SEDAN, sensors=_lidar_only(), arena=("room", 10.0, 6.0))
    scan = _scan(plant, x=1.0, y=-0.5, yaw=0.3)[-1]
    n = 360
    assert scan.angles.shape == scan.ranges.shape == (n,)
    assert np.all(np.diff(scan.angles) > 0) and -math.pi <= scan.angles[0] < scan.angles[-1]
    np.testing.assert_allclose(scan.raw_angles, 2 * np.pi * np.arange(n) / n)
    # raw beam k (k degrees clockwise) is the ISO beam at -k degrees
    for k in (0, 1, 45, 90, 180, 270, 359):
        iso = (-scan.raw_angles[k] + math.pi) % (2 * math.pi) - math.pi
        j = int(np.argmin(np.abs(np.angle(np.exp(1j * (scan.angles - iso))))))
        assert scan.ranges[j] == scan.raw_ranges[k]
    # raw 90 degrees is the car's right: the wall 2.5 m to the right of the CG, seen rotated
    world = scan.angles + scan.origin[2]
    expected = _room_ranges(world, scan.origin[0], scan.origin[1], 10.0, 6.0)
    np.testing.assert_allclose(scan.ranges, expected, atol=0.02)
    points = scan.points("world")
    assert np.all(np.abs(points[:, 0]) <= 5.0 + 0.02) and np.all(np.abs(points[:, 1]) <= 3.02)
    assert set(scan.as_dict()) == {"time", "angles", "ranges", "origin"}


def test_beams_beyond_range_max_and_below_range_min_are_nan():
    plant = MujocoPlant(SEDAN, sensors=_lidar_only(), arena=("room", 20.0, 6.0))
    scan = _scan(plant)[-1]
    expected = _room_ranges(scan.angles, 0.0, 0.0, 20.0, 6.0)
    far = expected > 8.0
    assert far.sum() > 20
    assert np.all(np.isnan(scan.ranges[far]))
    np.testing.assert_allclose(scan.ranges[~far], expected[~far], atol=0.02)
    # no arena at all: nothing but (missed) ground, every beam NaN
    empty = MujocoPlant(SEDAN, sensors=_lidar_only())
    assert np.all(np.isnan(_scan(empty)[-1].ranges))
    near = MujocoPlant(SEDAN, sensors=_lidar_only(range_min=3.5), arena=("room", 10.0, 6.0))
    scan = _scan(near)[-1]
    assert np.all(np.isnan(scan.ranges[_room_ranges(scan.angles, 0, 0, 10, 6) < 3.5]))


def test_dropout_rate_and_range_noise():
    plant = MujocoPlant(SEDAN, sensors=_lidar_only(dropout=0.3, range_noise=0.02),
                        arena=("room", 10.0, 6.0))
    scans = _scan(plant, steps=500)  # 2 s: 20 revolutions
    ranges = np.array([s.ranges for s in scans])
    assert np.isnan(ranges).mean() == pytest.approx(0.3, abs=0.02)
    residual = ranges - _room_ranges(scans[0].angles, 0.0, 0.0, 10.0, 6.0)
    assert np.nanstd(residual) == pytest.approx(0.02, rel=0.1)
    assert abs(np.nanmean(residual)) < 0.003


def test_the_car_does_not_see_itself():
    plant = MujocoPlant(SEDAN, sensors=_lidar_only(position=(0.0, 0.0, 0.0)),
                        arena=("room", 10.0, 6.0))
    scan = _scan(plant)[-1]  # the sensor sits inside the chassis shell and bumper
    assert np.nanmin(scan.ranges) > 2.9


def _ring_track(radius=20.0, left=3.0, right=2.0):
    base = circle(radius)
    n = base.x.size
    return Path(s=base.s, x=base.x, y=base.y, heading=base.heading, curvature=base.curvature,
                v_ref=base.v_ref, closed=True, length=base.length,
                width_left=np.full(n, left), width_right=np.full(n, right), name="ring")


def test_walls_from_a_track_lie_on_its_boundaries():
    arena = Arena.from_track(_ring_track(), thickness=0.2, tolerance=0.02)
    inner, outer = arena.boundaries  # left of a counter-clockwise ring is the inside
    assert np.allclose(np.hypot(*inner[0].T), 17.0) and np.allclose(np.hypot(*outer[0].T), 22.0)
    # every wall's face toward the track is on the boundary circle (to the chord sagitta)
    for wall in arena.walls:
        centre = math.hypot(wall.x, wall.y)
        assert min(abs(centre + 0.1 - 17.0), abs(centre - 0.1 - 22.0)) < 0.025  # outside
    plant = MujocoPlant(SEDAN, sensors=_lidar_only(), arena=arena)
    scan = _scan(plant, x=20.0, y=0.0, yaw=math.pi / 2)[-1]  # on the centre line, heading +y
    left = scan.ranges[np.argmin(np.abs(scan.angles - math.pi / 2))]
    right = scan.ranges[np.argmin(np.abs(scan.angles + math.pi / 2))]
    assert left == pytest.approx(3.0, abs=0.03) and right == pytest.approx(2.0, abs=0.03)


def test_walls_from_a_bundled_tumftm_circuit(tracks_dir):
    from forceinv.paths import load_path

    path = load_path(tracks_dir / "Monza.csv")
    arena = as_arena(tracks_dir / "Monza.csv")
    assert 50 < len(arena.walls) < 2 * path.x.size  # thinned, but both boundaries present
    normal = np.column_stack((-np.sin(path.heading), np.cos(path.heading)))
    boundary = np.column_stack((path.x, path.y)) + path.width_left[:, None] * normal
    line, closed = arena.boundaries[0]
    assert closed
    # every original boundary point is within the tolerance of the thinned polyline
    segments = np.stack((line, np.roll(line, -1, axis=0)), axis=1)
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    for p in boundary[::25]:
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
        assert np.min(np.hypot(*(a + t[:, None] * ab - p).T)) < 0.021


def test_douglas_peucker_keeps_corners_and_drops_collinear_points():
    square = np.array([[0, 0], [0.5, 0], [1, 0], [1, 0.5], [1, 1], [0.5, 1.001], [0, 1],
                       [0, 0.5]], float)
    kept = simplify(square, 0.01, closed=True)
    assert len(kept) == 4
    assert {tuple(p) for p in kept} == {(0, 0), (1, 0), (1, 1), (0, 1)}


def test_polygon_walls_and_boundary_contact():
    # a triangle ahead of the car: driving into it is a boundary contact
    obstacle = [[(6.0, -1.0), (7.0, 0.0), (6.0, 1.0)]]
    plant = MujocoPlant(F1TENTH, arena=obstacle)
    plant.reset(Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=3.0))
    assert not plant.boundary_contact
    for _ in range(1000):
        plant.step(Command(0.0, 0.0))
        if plant.boundary_contact:
            break
    assert plant.boundary_contact
    assert 5.5 < plant.observe().x < 6.2
    plant.reset(Observation(time=0.0, x=0.0, y=0.0, yaw=math.pi, v_x=3.0))
    assert not plant.boundary_contact  # the latch clears on reset


def test_boundary_contact_ends_a_rollout_as_diverged():
    path = circle(5.0, speed=2.0)
    controller = make("pure_pursuit")
    walled = MujocoPlant(F1TENTH, arena=("room", 9.0, 9.0))  # the circle leaves the room
    trajectory = rollout(walled, controller, path, F1TENTH, max_time=30.0)
    assert trajectory.diverged and trajectory.stop_reason == "boundary_contact"
    assert trajectory.duration < 10.0
    open_field = MujocoPlant(F1TENTH)  # same run without an arena: no contact, it completes
    trajectory = rollout(open_field, make("pure_pursuit"), path, F1TENTH, max_time=30.0)
    assert not trajectory.diverged and trajectory.completed


def test_sensors_and_arena_leave_the_plain_scene_unchanged():
    plain = MujocoPlant(SEDAN)
    assert plain.sensors is None and plain.arena is None and not plain.boundary_contact
    assert "front_camera" not in plain.xml and "wall_" not in plain.xml
    assert "group=" not in plain.xml  # the plain MJCF (and so its calibration hash) is as it was


@pytest.mark.parametrize("spec, error, field", [
    ([[(0, 0), (1, 0)]], OptionError, "polygon 0"),
    ([[(0, 0), (1, 0), (1, 1)], [(0, 0), (1, float("nan")), (2, 2)]], OptionError,
     "polygon 1: vertex 1"),
    ([[(0, 0), (1, 0), (0, 0)]], OptionError, "at least 3 vertices"),
    ([[(0, 0, 0), (1, 0, 0), (1, 1, 0)]], OptionError, r"\(x, y\) pair"),
    ([], OptionError, "empty"),
    (("room", -1.0, 3.0), OptionError, "room length"),
    (("room", 4.0, float("inf")), OptionError, "room width"),
    (("hall", 4.0, 3.0), OptionError, "room"),
    (circle(10.0), PathError, "no boundary widths"),
])
def test_bad_arenas_raise_one_clear_error(spec, error, field):
    with pytest.raises(error, match=field):
        as_arena(spec)
    with pytest.raises(error):
        MujocoPlant(F1TENTH, arena=spec)


def test_a_raceline_file_without_widths_cannot_make_walls(tracks_dir):
    with pytest.raises(PathError, match="no boundary widths"):
        as_arena(tracks_dir / "Monza_raceline.csv")
