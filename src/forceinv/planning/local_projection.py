"""Projection onto a path near a known arc length.

:func:`project_near` finds each point's foot on the path within a reach of
arc length around a hint, so a point near a crossing (figure-8) stays on its
own branch; the reshape and the front end use it to relate a new path to the
original.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.paths import Path


@njit(cache=True)
def _project_local(knot_x, knot_y, qx, qy, hints, reach, closed):
    """For each query point, the nearest point on segments ``hint - reach .. hint + reach``.

    Returns (segment index, fraction along it, signed offset, positive left of the segment).
    """
    segments = knot_x.size - 1
    count = qx.size
    seg_out = np.empty(count, dtype=np.int64)
    frac_out = np.empty(count)
    off_out = np.empty(count)
    for q in range(count):
        best = np.inf
        best_seg, best_frac, best_off = 0, 0.0, 0.0
        for k in range(hints[q] - reach, hints[q] + reach + 1):
            if closed:
                j = k % segments
            else:
                if k < 0 or k >= segments:
                    continue
                j = k
            ex = knot_x[j + 1] - knot_x[j]
            ey = knot_y[j + 1] - knot_y[j]
            length_sq = ex * ex + ey * ey
            px = qx[q] - knot_x[j]
            py = qy[q] - knot_y[j]
            t = 0.0 if length_sq == 0.0 else min(1.0, max(0.0, (px * ex + py * ey) / length_sq))
            dx = px - t * ex
            dy = py - t * ey
            d = dx * dx + dy * dy
            if d < best:
                best = d
                best_seg = j
                best_frac = t
                length = math.sqrt(length_sq)
                best_off = 0.0 if length == 0.0 else (ex * py - ey * px) / length
        seg_out[q] = best_seg
        frac_out[q] = best_frac
        off_out[q] = best_off
    return seg_out, frac_out, off_out


def project_near(path: Path, x, y, s_hint, reach_m: float = 20.0):
    """Project points onto ``path`` searching within ``reach_m`` of arc length around ``s_hint``.

    Returns ``(s, lateral)`` arrays: the foot point's arc length and the signed
    offset of each point (positive left of the path, ISO). The local search
    keeps a point near a crossing (figure-8) on its own branch.
    """
    x = np.atleast_1d(np.asarray(x, dtype=np.float64))
    y = np.atleast_1d(np.asarray(y, dtype=np.float64))
    s_hint = np.broadcast_to(np.asarray(s_hint, dtype=np.float64), x.shape)
    poly = path.polyline
    spacing = path.spacing
    hints = np.clip(
        np.round(np.asarray(s_hint) / spacing).astype(np.int64), -10 * len(path), 10 * len(path)
    )
    reach = int(min(len(path), max(3, math.ceil(reach_m / spacing))))
    segment, fraction, lateral = _project_local(
        np.ascontiguousarray(poly.x), np.ascontiguousarray(poly.y), x, y, hints, reach, path.closed
    )
    s = poly.s[segment] + fraction * (poly.s[segment + 1] - poly.s[segment])
    if path.closed:
        s = np.mod(s, path.length)
    return s, lateral


__all__ = ["project_near"]
