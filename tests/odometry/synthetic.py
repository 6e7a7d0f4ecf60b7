"""Ray-cast scans of a small synthetic room (walls + boxes) for the odometry tests."""

from __future__ import annotations

import numpy as np

from forceinv.odometry import Scan, se2

ROOM = ((-4.0, -2.5), (4.0, -2.5), (4.0, 2.5), (-4.0, 2.5))
BOXES = ((1.0, 1.2, 0.4), (-2.0, -1.0, 0.3), (2.5, -1.6, 0.25))


def segments():
    segs = [(ROOM[i], ROOM[(i + 1) % 4]) for i in range(4)]
    for cx, cy, h in BOXES:
        c = [(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h)]
        segs += [(c[i], c[(i + 1) % 4]) for i in range(4)]
    return segs


def cast(origins, headings) -> np.ndarray:
    """Range of each ray (origin (n, 2), world heading (n,)) to the room; inf for none."""
    origins = np.broadcast_to(np.asarray(origins, float), (len(headings), 2))
    d = np.column_stack((np.cos(headings), np.sin(headings)))
    best = np.full(len(headings), np.inf)
    for (ax, ay), (bx, by) in segments():
        ex, ey = bx - ax, by - ay
        den = d[:, 0] * ey - d[:, 1] * ex
        rx, ry = ax - origins[:, 0], ay - origins[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (rx * ey - ry * ex) / den
            u = (rx * d[:, 1] - ry * d[:, 0]) / den
        hit = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
        best = np.where(hit & (t < best), t, best)
    return best


def room_scan(pose, time: float = 0.0, beams: int = 360, *, noise: float = 0.0,
              motion=None, period: float = 0.1, rng=None) -> Scan:
    """A scan of the room from ``pose``; with ``motion`` (the increment over ``period``)
    each beam is taken at its own time, clockwise as the LD08 turns, and carries ``offsets``."""
    iso = -2.0 * np.pi * np.arange(beams) / beams
    angles = (iso + np.pi) % (2 * np.pi) - np.pi
    if motion is None:
        poses = np.tile(np.asarray(pose, float), (beams, 1))
        offsets = None
    else:
        offsets = np.arange(beams) * period / beams
        poses = se2.compose(np.asarray(pose, float), se2.interpolate(motion, offsets / period))
    ranges = cast(poses[:, :2], poses[:, 2] + angles)
    if noise:
        ranges = ranges + noise * (rng or np.random.default_rng(0)).standard_normal(beams)
    return Scan(time, angles, ranges, offsets=offsets)
