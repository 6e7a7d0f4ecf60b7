"""The thesis' polynomial, cluster and flux odometry algorithms (App. C.2.4) recover known
motions between synthetic scans ray-cast in a room and a corridor."""

from __future__ import annotations

import numpy as np
import pytest

from forceinv.errors import OptionError
from forceinv.odometry.circulation import CirculationFlux
from forceinv.odometry.fused import Fused
from forceinv.odometry.polynomial import PolyFitShi, PolyRansac
from forceinv.odometry.scan import Scan
from forceinv.odometry.se2 import compose, relative
from forceinv.odometry.temporal_cluster import TemporalCluster

ALGORITHMS = [PolyRansac, PolyFitShi, Fused, TemporalCluster, CirculationFlux]
BEAMS = 360


def box(x, y, w, h):
    return [(x, y, x + w, y), (x + w, y, x + w, y + h), (x + w, y + h, x, y + h), (x, y + h, x, y)]


def room():
    """An 8 m x 5 m room with a box, a pillar and a short partition."""
    segments = box(-4.0, -2.5, 8.0, 5.0) + box(1.5, 0.8, 0.5, 0.4) + box(-2.0, -1.4, 0.3, 0.3)
    segments.append((-1.0, 2.5, -1.0, 1.6))
    return np.array(segments, float)


def corridor():
    """A 2.4 m wide, 20 m long corridor with 0.6 m deep alcoves and a pillar on each side."""
    segments = []
    for side, sign in ((1.2, 1.0), (-1.2, -1.0)):
        xs = [-10.0, -3.5, -2.0, 2.0, 3.2, 10.0] if sign > 0 else [-10.0, -1.2, 0.2, 10.0]
        for k in range(0, len(xs) - 1):
            if k % 2 == 0:
                segments.append((xs[k], side, xs[k + 1], side))
            else:  # an alcove
                deep = side + 0.6 * sign
                segments += [(xs[k], side, xs[k], deep), (xs[k], deep, xs[k + 1], deep),
                             (xs[k + 1], deep, xs[k + 1], side)]
    segments += box(1.0, 0.6, 0.4, 0.4) + box(-4.0, -1.0, 0.4, 0.4)
    return np.array(segments, float)


def cast(segments, poses, noise=0.0, rng=None, range_max=8.0):
    """Ranges of ``BEAMS`` beams, beam k cast from ``poses[k]`` (one pose: all beams)."""
    poses = np.broadcast_to(np.asarray(poses, float), (BEAMS, 3))
    angles = -np.pi + 2.0 * np.pi * np.arange(BEAMS) / BEAMS
    heading = angles + poses[:, 2]
    d = np.column_stack((np.cos(heading), np.sin(heading)))[:, None, :]
    start, edge = segments[None, :, :2], segments[None, :, 2:] - segments[None, :, :2]
    q = start - poses[:, None, :2]
    den = d[..., 0] * -edge[..., 1] + d[..., 1] * edge[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (q[..., 0] * -edge[..., 1] + q[..., 1] * edge[..., 0]) / den
        s = (d[..., 0] * q[..., 1] - d[..., 1] * q[..., 0]) / den
    hit = (np.abs(den) > 1e-12) & (t > 1e-6) & (s >= 0.0) & (s <= 1.0)
    ranges = np.where(hit, t, np.inf).min(axis=1)
    if noise:
        ranges = ranges + rng.normal(0.0, noise, BEAMS)
    ranges[~(ranges <= range_max)] = np.nan
    return angles, ranges


def scan_at(segments, pose, time, rng, noise=0.005):
    return Scan(time, *cast(segments, pose, noise, rng))


SCENES = {"room": (room, np.array([0.3, -0.2, 0.1])),
          "corridor": (corridor, np.array([0.0, 0.1, 0.05]))}


@pytest.mark.parametrize("scene", sorted(SCENES))
@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.name)
def test_recovers_a_small_known_motion(cls, scene):
    make, start = SCENES[scene]
    segments, rng = make(), np.random.default_rng(10)
    motion = np.array([0.08, 0.03, 0.03])  # 0.8 m/s and 0.3 rad/s over one 10 Hz revolution
    end = compose(start, motion)
    algorithm = cls()
    assert isinstance(algorithm.deskews, bool)
    np.testing.assert_array_equal(algorithm.update(scan_at(segments, start, 0.0, rng)),
                                  np.zeros(3))
    increment = algorithm.update(scan_at(segments, end, 0.1, rng))
    assert increment.shape == (3,)
    truth = relative(start, end)
    assert np.hypot(*(increment[:2] - truth[:2])) < 0.01, (increment, truth)
    assert abs(increment[2] - truth[2]) < np.radians(0.5), (increment, truth)


@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.name)
def test_follows_a_turning_path_through_the_room(cls):
    segments, rng = room(), np.random.default_rng(11)
    twist = np.array([0.1, 0.0, 0.04])  # 1 m/s forward, turning left at 0.4 rad/s
    poses = [np.array([-2.5, -0.8, 0.2])]
    for _ in range(15):
        poses.append(compose(poses[-1], twist))
    algorithm = cls()
    estimate = np.zeros(3)
    for k, pose in enumerate(poses):
        estimate = compose(estimate, algorithm.update(scan_at(segments, pose, 0.1 * k, rng)))
    truth = relative(poses[0], poses[-1])
    # 1.5 m travelled: within 3 cm and 1 degree
    assert np.hypot(*(estimate[:2] - truth[:2])) < 0.03, (estimate, truth)
    assert abs(estimate[2] - truth[2]) < np.radians(1.0), (estimate, truth)


@pytest.mark.parametrize("cls", [PolyRansac, CirculationFlux], ids=lambda c: c.name)
def test_deskewing_removes_the_motion_during_the_revolution(cls):
    segments, rng = room(), np.random.default_rng(12)
    twist = np.array([0.25, 0.0, 0.1])  # 2.5 m/s and 1 rad/s: a tenth of that per revolution
    fractions = np.arange(BEAMS) / BEAMS
    errors = {}
    for deskew in (True, False):
        algorithm = cls(deskew=deskew)
        start = np.array([-2.0, -1.0, 0.3])
        poses = [start]
        for _ in range(5):
            poses.append(compose(poses[-1], twist))
        estimate = np.zeros(3)
        for k, pose in enumerate(poses):
            beam_poses = np.array([compose(pose, f * twist) for f in fractions])
            angles, ranges = cast(segments, beam_poses, 0.003, rng)
            scan = Scan(0.1 * k, angles, ranges, offsets=0.1 * fractions)
            estimate = compose(estimate, algorithm.update(scan))
        truth = relative(start, poses[-1])
        errors[deskew] = np.hypot(*(estimate[:2] - truth[:2]))
    assert errors[True] < 0.5 * errors[False], errors


def test_circulation_flux_moments_recover_a_motion_beyond_the_prior():
    segments, rng = room(), np.random.default_rng(13)
    start = np.array([0.2, 0.3, 0.0])
    end = compose(start, np.array([0.6, -0.3, 0.6]))  # 34 degrees in one revolution
    algorithm = CirculationFlux()
    algorithm.update(scan_at(segments, start, 0.0, rng))
    increment = algorithm.update(scan_at(segments, end, 0.1, rng))
    truth = relative(start, end)
    assert "moments" in algorithm.last_status
    assert np.hypot(*(increment[:2] - truth[:2])) < 0.01
    assert abs(increment[2] - truth[2]) < np.radians(0.5)


@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.name)
def test_a_featureless_corridor_keeps_the_prior_along_its_axis(cls):
    segments = np.array([(-40.0, 1.2, 40.0, 1.2), (-40.0, -1.2, 40.0, -1.2)])
    rng = np.random.default_rng(15)
    twist = np.array([0.15, 0.01, 0.01])
    poses = [np.array([0.0, 0.2, 0.0])]
    for _ in range(4):
        poses.append(compose(poses[-1], twist))
    algorithm = cls()
    increments = [algorithm.update(scan_at(segments, pose, 0.1 * k, rng))
                  for k, pose in enumerate(poses)]
    # the axis is unobservable: the first increment keeps its zero prior there, the later
    # ones that prior; never a jump
    for k, increment in enumerate(increments[1:], start=1):
        truth = relative(poses[k - 1], poses[k])
        assert abs(increment[0]) < 0.2, increment
        assert abs(increment[1] - truth[1]) < 0.015, (increment, truth)
        assert abs(increment[2] - truth[2]) < np.radians(0.5), (increment, truth)


@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.name)
def test_reset_repeats_the_estimate_and_time_must_increase(cls):
    segments = room()
    scans = [scan_at(segments, np.array([0.1 * k, 0.0, 0.02 * k]), 0.1 * k,
                     np.random.default_rng(k)) for k in range(3)]
    algorithm = cls()
    first = [algorithm.update(scan) for scan in scans]
    algorithm.reset()
    second = [algorithm.update(scan) for scan in scans]
    np.testing.assert_allclose(first, second, atol=1e-12)
    with pytest.raises(OptionError, match="increase"):
        algorithm.update(scans[0])


@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.name)
def test_a_scan_without_returns_gives_the_prior_not_an_error(cls):
    segments, rng = room(), np.random.default_rng(14)
    algorithm = cls()
    algorithm.update(scan_at(segments, np.zeros(3), 0.0, rng))
    step = algorithm.update(scan_at(segments, np.array([0.05, 0.0, 0.0]), 0.1, rng))
    blind = Scan(0.2, np.linspace(-np.pi, np.pi, BEAMS, endpoint=False), np.full(BEAMS, np.nan))
    np.testing.assert_allclose(algorithm.update(blind), step, atol=1e-9)
    algorithm.reset()  # a blind first scan, then a normal one: no error either
    np.testing.assert_array_equal(algorithm.update(Scan(0.3, blind.angles, blind.ranges)),
                                  np.zeros(3))
    algorithm.update(scan_at(segments, np.zeros(3), 0.4, rng))
