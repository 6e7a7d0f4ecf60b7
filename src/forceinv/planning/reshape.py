"""Curvature-limited reshaping of a reference path (thesis sec. 6.6 / 8.4).

A kinematic bicycle cannot follow curvature above ``kappa_max =
tan(steer_max) / L`` at any speed; when a reference asks for more (the 20 x
10 m ellipse's 5 m end radius against the 5.6 m minimum of ``thesis_sedan``),
the reference itself has to change before the inverse controller can meet it.

Method (in curvature space):

1. Find each stretch where ``|kappa| > limit`` (``limit = curvature_margin *
   kappa_max``) and open a window around it, ``transition`` metres on each
   side (default half the limit radius; it doubles while the window cannot
   rejoin, so the window stays as short as the corner allows).
2. In the window, clip the curvature to ``+-limit`` and give the turning
   removed by the clip back where there is headroom: a weighted minimum-norm
   Gauss-Newton correction ``delta_kappa = W G^T (G W G^T)^-1 (-r)`` that
   drives the residual ``r`` to zero. ``r`` is the heading error and the
   lateral offset of the window's end point from the original path (the end
   may slide along the original: a corner cut short rejoins further on).
   ``G`` is the sensitivity of ``r`` to each sample's curvature (a curvature
   change at ``p_k`` turns everything after it about ``p_k``); ``W`` is
   ``headroom^2 * sin^2`` taper, so no correction lands on clipped samples and
   the correction fades to zero at the window ends (curvature stays
   continuous). Clip again and repeat.
3. Heading is integrated by the trapezoid rule in curvature, position by exact
   chords of the circular arcs between samples, from the window start. The
   window end meets the original path in position and heading; outside the
   windows the path is untouched. The pieces are joined and resampled evenly
   at the original spacing (linear interpolation, which cannot raise
   ``|kappa|``), starting at the image of the original start point; a
   closed path stays closed (its length changes by what the windows cut).

If a window cannot be closed (not enough headroom, or it would run into the
next one), the transitions double and the solve repeats, up to the whole lap
(closed) or path (open). An open path whose offending stretch reaches its end
keeps a free end (clip only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.params import VehicleParams
from forceinv.paths import Path
from forceinv.planning.budget import check_margin, curvature_limit, segment_lengths
from forceinv.planning.local_projection import project_near
from forceinv.planning.reshape_report import ReshapeReport, read_only_copy

DEFAULT_CURVATURE_MARGIN = 0.95
"""Reshaped curvature stays below this share of the kinematic limit ``tan(steer_max)/L``."""

_MAX_ITERATIONS = 200
_HEADING_TOLERANCE = 1e-10  # rad
_POSITION_TOLERANCE = 1e-8  # m


# ---------------------------------------------------------------------- integration
def _integrate(kappa: np.ndarray, ds: np.ndarray, x0: float, y0: float, heading0: float):
    """Heading by the trapezoid rule in curvature; position by exact chords of each
    segment's arc.
    """
    turn = 0.5 * (kappa[1:] + kappa[:-1]) * ds
    heading = heading0 + np.concatenate(([0.0], np.cumsum(turn)))
    mid = 0.5 * (heading[1:] + heading[:-1])
    chord = ds * np.sinc(turn / (2.0 * math.pi))  # np.sinc(x) = sin(pi x)/(pi x): sin(t/2)/(t/2)
    x = x0 + np.concatenate(([0.0], np.cumsum(chord * np.cos(mid))))
    y = y0 + np.concatenate(([0.0], np.cumsum(chord * np.sin(mid))))
    return x, y, heading


def _trapezoid_weights(ds: np.ndarray) -> np.ndarray:
    weights = np.zeros(ds.size + 1)
    weights[:-1] += 0.5 * ds
    weights[1:] += 0.5 * ds
    return weights


class _Original:
    """The original path as a polyline over unwrapped arc length (two laps when closed)."""

    def __init__(self, path: Path):
        self.n = len(path)
        self.closed = path.closed
        self.length = path.length
        self.x, self.y, self.heading, self.kappa, self.ds, self.s = _lap_tables(path)

    def at(self, s: float):
        """Position and heading at unwrapped arc length ``s`` (linear between samples)."""
        return (
            float(np.interp(s, self.s, self.x)),
            float(np.interp(s, self.s, self.y)),
            float(np.interp(s, self.s, self.heading)),
            float(np.interp(s, self.s, self.kappa)),
        )


@dataclass(frozen=True)
class _Window:
    """A solved window: samples ``first .. last`` of the original replaced by a new curve.

    The new curve starts at original arc length ``s_start`` (sample ``first``)
    and rejoins the original at arc length ``s_join`` (may differ from the
    arc length of sample ``last`` by the slide along the original).
    """

    first: int
    last: int
    s_start: float
    s_join: float
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    kappa: np.ndarray
    ds: np.ndarray


def _solve_window(
    original: _Original, first: int, last: int, limit: float, free_end: bool, slide: bool
) -> _Window | None:
    """Curvature on samples ``first..last`` within ``+-limit`` whose curve rejoins the
    original; None on failure.

    ``slide=False``: the curve must end exactly at the original pose of sample
    ``last`` (same arc length, three conditions). ``slide=True``: it may rejoin
    anywhere along the original near there (heading and lateral offset only),
    which a corner needs when the limited curve is shorter or longer.
    """
    kappa = np.clip(original.kappa[first : last + 1], -limit, limit)
    ds = original.ds[first:last]
    start = (original.x[first], original.y[first], original.heading[first])
    s_start, s_end = original.s[first], original.s[last]
    if free_end:
        x, y, heading = _integrate(kappa, ds, *start)
        return _Window(first, last, s_start, s_end, x, y, heading, kappa, ds)
    s_max = original.s[-1] if not original.closed else s_start + original.length
    weights_ds = _trapezoid_weights(ds)
    s_local = np.concatenate(([0.0], np.cumsum(ds)))
    taper = np.sin(math.pi * s_local / s_local[-1]) ** 2
    s_join = s_end
    for _ in range(_MAX_ITERATIONS):
        x, y, heading = _integrate(kappa, ds, *start)
        if slide:  # foot of the end point on the original, sliding along it from the previous join
            for _ in range(3):
                px, py, join_heading, join_kappa = original.at(s_join)
                s_join += (x[-1] - px) * math.cos(join_heading) + (y[-1] - py) * math.sin(
                    join_heading
                )
                if not (s_start < s_join < s_max):
                    return None
        px, py, join_heading, join_kappa = original.at(s_join)
        tangent = np.array([math.cos(join_heading), math.sin(join_heading)])
        normal = np.array([-tangent[1], tangent[0]])
        offset = np.array([x[-1] - px, y[-1] - py])
        # d(end point)/d kappa_k = w_k z x (p_end - p_k): a curvature change turns the
        # rest about p_k.
        lever = np.vstack((-(y[-1] - y), x[-1] - x)) * weights_ds
        along = tangent @ lever
        if slide:  # the join slides with the tangential part, turning the target heading with it
            residual = np.array([heading[-1] - join_heading, offset @ normal])
            jacobian = np.vstack((weights_ds - join_kappa * along, normal @ lever))
        else:
            residual = np.array([heading[-1] - join_heading, offset @ tangent, offset @ normal])
            jacobian = np.vstack((weights_ds, along, normal @ lever))
        if abs(residual[0]) < _HEADING_TOLERANCE and np.all(
            np.abs(residual[1:]) < _POSITION_TOLERANCE
        ):
            return _Window(first, last, s_start, s_join, x, y, heading, kappa, ds)
        headroom = np.clip(limit - np.abs(kappa), 0.0, None) / limit
        weighted = jacobian * (taper * headroom**2)
        normal_matrix = weighted @ jacobian.T
        regular = 1e-14 * np.trace(normal_matrix) * np.eye(residual.size)
        try:
            multipliers = np.linalg.solve(normal_matrix + regular, -residual)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(multipliers)):
            return None
        kappa = np.clip(kappa + weighted.T @ multipliers, -limit, limit)
    return None


# ---------------------------------------------------------------------- windows
def _offending_runs(mask: np.ndarray, closed: bool) -> list[tuple[int, int]]:
    """Index runs ``[start, end]`` (inclusive, unwrapped: end may exceed n - 1 on a
    closed path) where mask holds.
    """
    n = mask.size
    if mask.all():
        return [(0, n - 1)]
    edges = np.diff(mask.astype(np.int8))
    starts = list(np.flatnonzero(edges == 1) + 1)
    ends = list(np.flatnonzero(edges == -1))
    if mask[0]:
        starts.insert(0, 0)
    if mask[-1]:
        ends.append(n - 1)
    runs = list(zip(starts, ends, strict=True))
    if closed and len(runs) > 1 and mask[0] and mask[-1]:
        first = runs.pop(0)
        last = runs.pop()
        runs.append((last[0], first[1] + n))
    return [(int(a), int(b)) for a, b in runs]


def _windows(runs, pad: int, n: int, closed: bool) -> list[tuple[int, int]] | None:
    """Pad runs by ``pad`` samples and merge overlaps; None when a closed path's windows
    cover the whole lap.
    """
    windows = []
    for a, b in runs:
        a, b = a - pad, b + pad
        if not closed:
            a, b = max(a, 0), min(b, n - 1)
        elif a < 0:
            a, b = a + n, b + n
        windows.append((a, b))
    windows.sort()
    merged = []
    for a, b in windows:
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], b))
        else:
            merged.append((a, b))
    if closed and merged:
        if any(b - a >= n - 1 for a, b in merged):
            return None
        # A window wrapping past the start can overlap the first one.
        while len(merged) > 1 and merged[-1][1] >= merged[0][0] + n:
            first = merged.pop(0)
            last = merged.pop()
            merged.append((last[0], max(last[1], first[1] + n)))
            if merged[-1][1] - merged[-1][0] >= n - 1:
                return None
    return merged


def _lap_tables(path: Path):
    """Sample tables indexable with unwrapped indices ``0 .. 2n`` (closed: second lap
    continues heading and s).
    """
    n = len(path)
    ds = segment_lengths(path)
    if not path.closed:
        return path.x, path.y, path.heading, path.curvature, ds, path.s
    turn = path.polyline.heading[-1] - path.polyline.heading[0]
    index = np.arange(2 * n + 1) % n
    lap = np.arange(2 * n + 1) // n
    return (
        path.x[index],
        path.y[index],
        path.heading[index] + lap * turn,
        path.curvature[index],
        ds[index],
        path.s[index] + lap * path.length,
    )


# ---------------------------------------------------------------------- public
def reshape_path(
    path: Path,
    params: VehicleParams,
    curvature_margin: float = DEFAULT_CURVATURE_MARGIN,
    transition: float | None = None,
) -> tuple[Path, ReshapeReport]:
    """Limit ``path``'s curvature to ``curvature_margin * tan(steer_max) / L`` where it exceeds it.

    Returns ``(path, report)``; the path is returned unchanged (same object)
    when no sample exceeds the limit. ``transition`` [m]: initial length on
    each side of an offending stretch over which the reshaped path rejoins the
    original (default: half the limit radius, ``0.5 / limit``; doubled until
    the stretch can rejoin). The reshaped path is resampled at the original
    spacing, starts where the original does (or at the image of that point
    when the start lies in a reshaped stretch), keeps ``closed``, takes
    ``v_ref`` and the track widths from the matching original point (widths
    shifted by the lateral deviation), and gets the name suffix
    ``" (reshaped)"``. Raises ValueError when the turning does not fit under
    the limit anywhere on the path (e.g. a circle tighter than the minimum
    radius).
    """
    curvature_margin = check_margin(curvature_margin, "curvature_margin")
    kappa_max = curvature_limit(params)
    limit = curvature_margin * kappa_max
    kappa = np.asarray(path.curvature, dtype=np.float64)
    if float(np.max(np.abs(kappa))) <= limit:
        return path, ReshapeReport.unchanged(
            path, f"curvature within {curvature_margin:.0%} of the steering limit", limit, kappa_max
        )
    if transition is None:
        transition = 0.5 / limit
    if not (math.isfinite(transition) and transition > 0.0):
        raise ValueError(f"transition must be a positive length in m, got {transition!r}")

    n = len(path)
    runs = _offending_runs(np.abs(kappa) > limit, path.closed)
    original = _Original(path)
    pad = first_pad = max(2, math.ceil(transition / path.spacing))
    while True:
        spans = _windows(runs, pad, n, path.closed)
        whole = spans is None
        if whole:  # one window around the whole lap, from the sample with the most headroom
            start = int(np.argmin(np.abs(kappa)))
            spans = [(start, start + n)]
        solved = _solve_all(original, spans, limit, path.closed)
        if solved is not None:
            break
        if whole or (not path.closed and spans == [(0, n - 1)]):
            raise ValueError(
                f"cannot reshape {path.name or 'path'}: its turning does not fit under the "
                f"curvature limit "
                f"{limit:.4f} 1/m (radius {1 / limit:.2f} m) anywhere on the path"
            )
        pad *= 2
    if not path.closed and solved[-1].last == n - 1 and runs[-1][1] < n - 1 - first_pad:
        # Only a window running out to the end of the path fitted: the reshaped path would
        # leave the original for good instead of rejoining it after the tight stretch.
        raise ValueError(
            f"cannot reshape {path.name or 'path'}: under the curvature limit {limit:.4f} 1/m "
            f"(radius {1 / limit:.2f} m) the reshaped stretch does not rejoin the path "
            f"before it ends"
        )
    return _assemble(path, original, solved, limit, kappa_max)


def _solve_all(original: _Original, spans, limit: float, closed: bool) -> list[_Window] | None:
    """Solve every window; None if one fails or a window's join runs into the next window."""
    windows = []
    for first, last in spans:
        free_end = (not closed) and last == original.n - 1
        # Keep the arc length if possible (smallest change); otherwise let the join slide.
        window = _solve_window(original, first, last, limit, free_end, slide=False)
        if window is None:
            window = _solve_window(original, first, last, limit, free_end, slide=True)
        if window is None:
            return None
        windows.append(window)
    starts = [w.s_start for w in windows[1:]]
    if closed:
        starts.append(windows[0].s_start + original.length)
    else:
        starts.append(np.inf)
        if windows[-1].s_join > original.s[-1]:
            return None
    gap = 1e-6 * original.ds.min()
    for window, start in zip(windows, starts, strict=True):
        if window.s_join > start + gap:  # runs into the next window (meeting it is fine)
            return None
        kept = _original_between(original, window.s_join, start)[3]
        if kept.size and np.max(np.abs(kept)) > limit:  # slid back into the tight stretch
            return None
    return windows


def _original_between(original: _Original, s_from: float, s_to: float):
    """Original samples strictly between two unwrapped arc lengths, as (x, y, heading, kappa, s)."""
    gap = 1e-6 * original.ds.min()
    keep = (original.s > s_from + gap) & (original.s < s_to - gap)
    return (
        original.x[keep],
        original.y[keep],
        original.heading[keep],
        original.kappa[keep],
        original.s[keep],
    )


def _assemble(
    path: Path, original: _Original, windows: list[_Window], limit: float, kappa_max: float
):
    """Join original stretches and solved windows, resample evenly, and report the deviation."""
    pieces = []  # (sigma = new arc length, x, y, heading, kappa, tag = original arc length)
    if path.closed:
        lap_end = windows[0].s_start + original.length
        shift = -windows[0].s_start  # outside windows, sigma = tag + shift
    else:
        lap_end = original.s[-1] + 1.0  # past the last sample: keep it
        shift = 0.0
        x, y, heading, kappa, tag = _original_between(original, -1.0, windows[0].s_start)
        pieces.append((tag + shift, x, y, heading, kappa, tag))
    for index, window in enumerate(windows):
        local = np.concatenate(([0.0], np.cumsum(window.ds)))
        sigma0 = window.s_start + shift
        scale = (window.s_join - window.s_start) / local[-1]
        next_start = windows[index + 1].s_start if index + 1 < len(windows) else lap_end
        # The last sample is dropped where the window meets the next one (or closes the lap).
        keep = (
            slice(None)
            if window.s_join < next_start - 1e-6 * original.ds.min()
            else slice(None, -1)
        )
        pieces.append(
            (
                sigma0 + local[keep],
                window.x[keep],
                window.y[keep],
                window.heading[keep],
                window.kappa[keep],
                window.s_start + local[keep] * scale,
            )
        )
        shift = sigma0 + local[-1] - window.s_join
        x, y, heading, kappa, tag = _original_between(original, window.s_join, next_start)
        pieces.append((tag + shift, x, y, heading, kappa, tag))
    sigma, x, y, heading, kappa, tag = (
        np.concatenate(parts) for parts in zip(*pieces, strict=True)
    )

    spacing = path.spacing
    if path.closed:
        new_length = float(windows[0].s_start + original.length + shift)
        turn = original.heading[original.n] - original.heading[0]
        # Two laps, so the even resampling may start anywhere on the first.
        sigma2 = np.concatenate((sigma, sigma + new_length, [sigma[0] + 2 * new_length]))
        tags2 = np.concatenate((tag, tag + path.length, [tag[0] + 2 * path.length]))
        tables = [
            np.concatenate((v, v + offset, [v[0] + 2 * offset]))
            for v, offset in ((x, 0.0), (y, 0.0), (heading, turn), (kappa, 0.0))
        ]
        target = 0.0 if windows[0].s_start <= 0.0 else path.length  # the original start point
        sigma_start = float(np.interp(target, tags2, sigma2))
        count = max(4, round(new_length / spacing))
        grid = sigma_start + np.arange(count) * (new_length / count)
        new_s = grid - sigma_start
    else:
        new_length = float(sigma[-1])
        sigma2, tags2, tables = sigma, tag, [x, y, heading, kappa]
        count = max(4, round(new_length / spacing) + 1)
        grid = np.linspace(0.0, new_length, count)
        new_s = grid
    new_x, new_y, new_heading, new_kappa = (np.interp(grid, sigma2, table) for table in tables)
    new_tag = np.interp(grid, sigma2, tags2)
    period = path.length if path.closed else None
    if path.closed:
        new_tag = np.mod(new_tag, path.length)

    point = path.at(new_tag)
    reach = 3.0 * float(np.max(np.hypot(new_x - point.x, new_y - point.y))) + 20.0 * spacing
    foot_s, lateral = project_near(path, new_x, new_y, new_tag, reach_m=reach)
    widths = {}
    for field, sign in (("width_left", -1.0), ("width_right", 1.0)):
        width = getattr(path, field)
        if width is not None:
            widths[field] = np.clip(
                np.interp(foot_s, path.s, width, period=period) + sign * lateral, 0.0, None
            )
    reshaped = Path.from_samples(
        new_s,
        new_x,
        new_y,
        new_heading,
        new_kappa,
        closed=path.closed,
        v_ref=np.interp(foot_s, path.s, path.v_ref, period=period),
        name=f"{path.name} (reshaped)" if path.name else "reshaped",
        length=new_length if path.closed else None,
        **widths,
    )
    worst = int(np.argmax(np.abs(lateral)))
    report = ReshapeReport(
        path_name=path.name,
        changed=True,
        reason="curvature limited",
        curvature_limit=limit,
        kappa_max=kappa_max,
        max_abs_curvature_before=float(np.max(np.abs(path.curvature))),
        max_abs_curvature_after=float(np.max(np.abs(reshaped.curvature))),
        stretches=tuple((float(w.s_start), float(w.s_join)) for w in windows),
        original_s=read_only_copy(foot_s),
        lateral_deviation=read_only_copy(lateral),
        max_lateral_deviation=float(abs(lateral[worst])),
        max_deviation_s=float(reshaped.s[worst]),
        length_change=float(reshaped.length - path.length),
    )
    return reshaped, report


__all__ = ["DEFAULT_CURVATURE_MARGIN", "ReshapeReport", "project_near", "reshape_path"]
