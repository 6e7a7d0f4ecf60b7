"""From waypoints to a curve: the reversal check and the spline fit.

:func:`first_reversal` finds a waypoint where the polyline turns back by more
than :data:`MAX_WAYPOINT_TURN` (a cusp no tracker can follow) and
:func:`reversal_message` describes it; :func:`fit_spline` fits the
interpolating or smoothing spline that :meth:`forceinv.paths.path.Path.from_waypoints`
resamples, over the points :func:`non_duplicate_mask` keeps.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline, make_smoothing_spline

from forceinv.errors import PathError

MAX_WAYPOINT_TURN = 150.0
"""Largest direction change between two consecutive waypoint segments, degrees: a path
turning back more sharply than this at one waypoint (a cusp, or a straight line closed on
itself) has no usable heading or curvature there, and :meth:`Path.from_waypoints` refuses it."""


def fit_spline(x: np.ndarray, y: np.ndarray, closed: bool, smoothing: float):
    """Fit ``(x(u), y(u))`` over chord length ``u``; return the knots and ``curve(u, derivative)``.

    ``smoothing == 0``: interpolating cubic spline (periodic when closed).
    ``smoothing = l > 0``: penalised smoothing spline minimising
    ``sum w_i |r_i - r(u_i)|^2 + lam * integral |r''(u)|^2 du`` with
    ``lam = l**4 / h`` (``h`` the mean waypoint spacing, ``w_i`` the local
    spacing over ``h``). Its transfer function is ``1 / (1 + (l * omega)^4)``:
    features shorter than about ``2 pi l`` are removed, longer ones kept. Closed
    paths are padded periodically by ``20 l`` on each side before fitting.
    """
    chord = np.hypot(np.diff(x), np.diff(y))
    if closed:
        chord = np.append(chord, math.hypot(x[0] - x[-1], y[0] - y[-1]))
    knots = np.concatenate(([0.0], np.cumsum(chord)))
    total = knots[-1]
    if total <= 0.0:
        raise PathError("waypoints span zero length")
    if smoothing == 0.0:
        points = np.column_stack((x, y))
        if closed:
            points = np.vstack((points, points[:1]))
        spline = CubicSpline(knots, points, bc_type="periodic" if closed else "not-a-knot")
        return knots, lambda u, derivative: tuple(spline(u, derivative).T)

    count = x.size
    mean_spacing = total / (count if closed else count - 1)
    if closed:
        pad = min(3 * count, math.ceil(20.0 * smoothing / mean_spacing) + 4)
        index = np.arange(-pad, count + pad)
        u = knots[index % count] + total * np.floor_divide(index, count)
        index = index % count
        local_spacing = 0.5 * (chord + np.roll(chord, 1))[index]
    else:
        index = np.arange(count)
        u = knots
        local_spacing = np.gradient(knots)
    weights = local_spacing / mean_spacing
    penalty = smoothing**4 / mean_spacing
    fits = [make_smoothing_spline(u, values[index], w=weights, lam=penalty) for values in (x, y)]
    return knots, lambda u, derivative: tuple(fit(u, derivative) for fit in fits)


def first_reversal(x: np.ndarray, y: np.ndarray, closed: bool,
                   max_turn: float = MAX_WAYPOINT_TURN) -> tuple[int, float] | None:
    """The first waypoint where the polyline turns back by more than ``max_turn``.

    Parameters
    ----------
    x : numpy.ndarray
        Waypoint x coordinates [m]; consecutive duplicates (and a closing
        repeat of the first point) are skipped.
    y : numpy.ndarray
        Waypoint y coordinates [m], as many as ``x``.
    closed : bool
        Whether the closing segment from the last waypoint back to the first
        belongs to the polyline (its two ends are checked too, the last
        waypoint before the first).
    max_turn : float
        Largest allowed direction change at one waypoint [degrees].

    Returns
    -------
    tuple of (int, float) or None
        The waypoint's index into ``x`` and ``y`` and its turn [degrees], or
        None when no waypoint turns back by more than ``max_turn``.
    """
    keep = np.flatnonzero(non_duplicate_mask(x, y, closed))
    if keep.size < 3:
        return None
    px, py = x[keep], y[keep]
    if closed:
        dx, dy = np.diff(px, append=px[0]), np.diff(py, append=py[0])
        before = np.arange(keep.size) - 1          # segment into waypoint k ...
        after = np.arange(keep.size)               # ... and out of it
        order = np.roll(np.arange(keep.size), -1)  # waypoints 1, ..., n - 1, then 0
    else:
        dx, dy = np.diff(px), np.diff(py)
        before = np.arange(keep.size - 2)
        after = before + 1
        order = np.arange(keep.size - 2)
    turn = np.degrees(np.abs(np.arctan2(dx[before] * dy[after] - dy[before] * dx[after],
                                        dx[before] * dx[after] + dy[before] * dy[after])))
    waypoint = np.arange(keep.size) if closed else np.arange(1, keep.size - 1)
    for k in order:
        if turn[k] > max_turn:
            return int(keep[waypoint[k]]), float(turn[k])
    return None


def reversal_message(label: str, x: float, y: float, turn: float, closed: bool) -> str:
    """The one-line description of a waypoint found by :func:`first_reversal`.

    Parameters
    ----------
    label : str
        How the waypoint is named (``"waypoint 3"``, ``"this point"``).
    x : float
        Its x coordinate [m].
    y : float
        Its y coordinate [m].
    turn : float
        Its direction change [degrees].
    closed : bool
        Whether the polyline was closed (the message then says that a line
        that is not a loop may be loaded open).

    Returns
    -------
    str
        The message, naming the waypoint, its coordinates and the turn.
    """
    hint = " (a line that is not a loop needs closed=False)" if closed else ""
    return (f"the path reverses at {label} ({x:.6g}, {y:.6g}): consecutive segments "
            f"turn by {turn:.0f} degrees (more than {MAX_WAYPOINT_TURN:.0f}){hint}")


def non_duplicate_mask(x: np.ndarray, y: np.ndarray, closed: bool) -> np.ndarray:
    """Mask that drops points equal to their predecessor (and a closing repeat of the first)."""
    tolerance = 1e-9 * max(1.0, float(np.ptp(x)), float(np.ptp(y)))
    keep = np.ones(x.size, dtype=bool)
    keep[1:] = np.hypot(np.diff(x), np.diff(y)) > tolerance
    if closed:
        last = np.flatnonzero(keep)[-1]
        if last > 0 and math.hypot(x[last] - x[0], y[last] - y[0]) <= tolerance:
            keep[last] = False
    return keep


__all__ = ["MAX_WAYPOINT_TURN", "first_reversal", "fit_spline", "non_duplicate_mask",
           "reversal_message"]
