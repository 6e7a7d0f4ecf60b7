"""Reference paths sampled evenly in arc length.

A :class:`Path` carries everything a tracking controller reads from its
reference (thesis sec. 6.1): position, tangent heading and the reference
curvature ``kappa_ref = dphi_r/ds``, which equals eq. (85)
``phi_r_dot / v_r`` for a vehicle moving along the path at speed ``v_r``.

Conventions (ISO 8855): x forward, y left; heading measured from +x,
counter-clockwise positive, stored *unwrapped* (continuous, may leave
[-pi, pi)); curvature positive for a left (counter-clockwise) turn.

A closed path does not repeat its first sample: the closing segment runs
from the last sample back to the first, and ``length`` includes it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property
from typing import NamedTuple

import numpy as np
from numba import njit

from forceinv.errors import PathError
from forceinv.paths.sampling import MAX_SAMPLES, MIN_SAMPLES, even_arc_lengths, sample_count
from forceinv.paths.waypoints import (
    MAX_WAYPOINT_TURN,
    first_reversal,
    fit_spline,
    non_duplicate_mask,
    reversal_message,
)

DEFAULT_SPACING = 0.1
"""Default distance between samples, m."""

DEFAULT_SPEED = 5.0
"""Default constant reference speed, m/s (inside the 4.0-8.5 m/s range of thesis sec. 8.1)."""

SpeedSpec = float | np.ndarray | Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PathPoint:
    """Path quantities interpolated at arc length ``s`` (floats, or arrays for array queries)."""

    s: float | np.ndarray
    x: float | np.ndarray
    y: float | np.ndarray
    heading: float | np.ndarray
    curvature: float | np.ndarray
    v_ref: float | np.ndarray


class Polyline(NamedTuple):
    """A path's samples as a polyline; a closed path repeats its first sample at ``s = length``."""

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    v_ref: np.ndarray


def _finite_vector(name: str, values, expected_size: int | None = None) -> np.ndarray:
    """Return ``values`` as a new float64 1-D array, or raise ValueError naming ``name``."""
    try:
        array = np.array(values, dtype=np.float64).reshape(-1) if np.ndim(values) <= 1 else None
    except (TypeError, ValueError) as error:
        raise PathError(f"{name} must be a sequence of numbers ({error})") from None
    if array is None:
        raise PathError(f"{name} must be one-dimensional, got shape {np.shape(values)}")
    if expected_size is not None and array.size != expected_size:
        raise PathError(
            f"{name} has {array.size} values but x has {expected_size}: lengths must match"
        )
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise PathError(f"{name} contains NaN or infinite values (first at index {bad[0]})")
    return array


def _speed_vector(speed: SpeedSpec, s: np.ndarray) -> np.ndarray:
    """Evaluate a constant, per-sample array or callable-of-s speed on ``s``; check it is >= 0."""
    values = speed(s.copy()) if callable(speed) else speed
    if np.ndim(values) == 0:
        values = np.full(s.size, float(values))
    v_ref = _finite_vector("v_ref", values, s.size)
    if np.any(v_ref < 0.0):
        raise PathError(f"v_ref must be non-negative, got minimum {v_ref.min():.6g} m/s")
    return v_ref


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False, repr=False)
class Path:
    """An immutable reference path: float64 arrays over arc length ``s`` (m).

    Build one with :meth:`from_waypoints` (measured or hand-drawn points),
    :meth:`from_samples` (analytic curves, files that carry heading and
    curvature) or the generators in :mod:`forceinv.paths.generators`.
    The constructor validates everything and stores read-only copies.
    """

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    v_ref: np.ndarray
    closed: bool
    length: float
    width_left: np.ndarray | None = None
    width_right: np.ndarray | None = None
    name: str = ""

    def __post_init__(self):
        x = _finite_vector("x", self.x)
        n = x.size
        if n < MIN_SAMPLES:
            raise PathError(f"a path needs at least {MIN_SAMPLES} points, got {n}")
        fields = {"x": x}
        for field in ("s", "y", "heading", "curvature", "v_ref"):
            fields[field] = _finite_vector(field, getattr(self, field), n)
        for field in ("width_left", "width_right"):
            if getattr(self, field) is not None:
                fields[field] = _finite_vector(field, getattr(self, field), n)
                if np.any(fields[field] < 0.0):
                    raise PathError(f"{field} must be non-negative")
        s = fields["s"]
        if np.any(np.diff(s) <= 0.0):
            raise PathError("s must be strictly increasing")
        if np.any(fields["v_ref"] < 0.0):
            raise PathError(
                f"v_ref must be non-negative, got minimum {fields['v_ref'].min():.6g} m/s"
            )
        length = float(self.length)
        if not math.isfinite(length) or length <= 0.0:
            raise PathError(f"path length must be positive and finite, got {length}")
        end = s[-1] - s[0]
        if self.closed and not length > end:
            raise PathError(
                "a closed path's length must exceed s[-1] - s[0] (it includes the closing segment)"
            )
        if not self.closed and not math.isclose(length, end, rel_tol=1e-9, abs_tol=1e-12):
            raise PathError(f"an open path's length ({length}) must equal s[-1] - s[0] ({end})")
        object.__setattr__(self, "closed", bool(self.closed))
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "name", str(self.name))
        for field, array in fields.items():
            object.__setattr__(self, field, _read_only(array))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_waypoints(
        cls,
        x,
        y,
        closed: bool,
        v_ref: SpeedSpec | None = None,
        smoothing: float = 0.0,
        spacing: float = DEFAULT_SPACING,
        name: str = "",
        width_left=None,
        width_right=None,
    ) -> Path:
        """Fit a cubic spline through waypoints and resample it evenly in arc length.

        The spline (periodic when ``closed``) is parameterised by chord length;
        heading and curvature come from its first and second derivatives, so
        curvature is ``(x' y'' - y' x'') / |r'|^3`` (sec. 6.1's kappa_ref).

        ``smoothing`` (m) is the length scale of a penalised smoothing spline
        (see :func:`~forceinv.paths.waypoints.fit_spline`): 0 interpolates the waypoints exactly; a
        value ``l > 0`` removes wiggles shorter than about ``2 pi l`` so a
        noisy measured centre line gives usable curvature (a few metres for
        a circuit surveyed every 5 m).
        ``v_ref`` and the widths may be given per waypoint (interpolated onto
        the new samples); ``v_ref`` may also be a constant or a callable of s,
        and defaults to :data:`DEFAULT_SPEED`. A repeated closing point and
        consecutive duplicate points are dropped.

        A waypoint where the polyline turns back by more than
        :data:`MAX_WAYPOINT_TURN` (including, when ``closed``, at the closing
        segment from the last waypoint to the first) raises :class:`PathError`
        naming its index and coordinates: a spline through such a cusp has a
        zero-curvature kink the tracking controllers cannot follow.
        """
        x = _finite_vector("x", x)
        y = _finite_vector("y", y, x.size)
        if x.size < MIN_SAMPLES:
            raise PathError(f"a path needs at least {MIN_SAMPLES} points, got {x.size}")
        if not (math.isfinite(smoothing) and smoothing >= 0.0):
            raise PathError(f"smoothing must be a non-negative length in m, got {smoothing}")
        if not (math.isfinite(spacing) and spacing > 0.0):
            raise PathError(f"spacing must be positive, got {spacing}")
        per_waypoint = {}
        for field, values in (
            ("v_ref", v_ref),
            ("width_left", width_left),
            ("width_right", width_right),
        ):
            if (
                values is not None
                and not callable(values)
                and (np.ndim(values) > 0 or field != "v_ref")
            ):
                values = np.full(x.size, values, dtype=float) if np.ndim(values) == 0 else values
                per_waypoint[field] = _finite_vector(field, values, x.size)

        reversal = first_reversal(x, y, closed)
        if reversal is not None:
            index, turn = reversal
            raise PathError(reversal_message(f"waypoint {index}", x[index], y[index], turn,
                                             closed))
        keep = non_duplicate_mask(x, y, closed)
        x, y = x[keep], y[keep]
        per_waypoint = {field: values[keep] for field, values in per_waypoint.items()}
        if x.size < MIN_SAMPLES:
            raise PathError(f"a path needs at least {MIN_SAMPLES} distinct points, got {x.size}")

        knots, curve = fit_spline(x, y, closed, smoothing)
        sample_count(knots[-1], spacing, closed)  # refuse a huge grid before building it
        # Arc length of the spline by the trapezoid rule on a dense parameter grid.
        dense_count = int(max(20 * x.size, 4 * knots[-1] / spacing, 2001))
        dense_u = np.linspace(0.0, knots[-1], dense_count)
        speed = np.hypot(*curve(dense_u, 1))
        dense_s = np.concatenate(
            ([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(dense_u)))
        )
        length = float(dense_s[-1])
        s = even_arc_lengths(length, spacing, closed)
        u = np.interp(s, dense_s, dense_u)
        px, py = curve(u, 0)
        dx, dy = curve(u, 1)
        ddx, ddy = curve(u, 2)
        curvature = (dx * ddy - dy * ddx) / np.hypot(dx, dy) ** 3

        waypoint_s = np.interp(knots[: x.size], dense_u, dense_s)
        period = length if closed else None
        resampled = {f: np.interp(s, waypoint_s, v, period=period) for f, v in per_waypoint.items()}
        speed_spec = resampled.get("v_ref", DEFAULT_SPEED if v_ref is None else v_ref)
        return cls(
            s=s,
            x=px,
            y=py,
            heading=np.unwrap(np.arctan2(dy, dx)),
            curvature=curvature,
            v_ref=_speed_vector(speed_spec, s),
            closed=closed,
            length=length,
            width_left=resampled.get("width_left", width_left),
            width_right=resampled.get("width_right", width_right),
            name=name,
        )

    @classmethod
    def from_samples(
        cls,
        s,
        x,
        y,
        heading,
        curvature,
        closed: bool,
        v_ref: SpeedSpec | None = None,
        name: str = "",
        width_left=None,
        width_right=None,
        length: float | None = None,
    ) -> Path:
        """Wrap already-sampled path quantities (analytic curves, raceline files).

        ``s`` is shifted to start at 0 and must increase strictly; ``heading``
        may be wrapped (it is unwrapped here). For a closed path the closing
        segment (last sample back to the first, as a chord unless ``length``
        gives the exact total) is added to the length; a last sample that
        repeats the first is dropped. ``v_ref`` defaults to
        :data:`DEFAULT_SPEED`. The samples are kept as given, not resampled.
        """
        x = _finite_vector("x", x)
        arrays = {"s": _finite_vector("s", s, x.size), "x": x}
        for field, values in (("y", y), ("heading", heading), ("curvature", curvature)):
            arrays[field] = _finite_vector(field, values, x.size)
        for field, values in (
            ("width_left", width_left),
            ("width_right", width_right),
            ("v_ref", v_ref),
        ):
            if values is not None and not callable(values) and np.ndim(values) > 0:
                arrays[field] = _finite_vector(field, values, x.size)
        if x.size < MIN_SAMPLES:
            raise PathError(f"a path needs at least {MIN_SAMPLES} points, got {x.size}")
        arrays["s"] = arrays["s"] - arrays["s"][0]
        total_length = float(arrays["s"][-1])
        if closed:
            gap = math.hypot(x[-1] - x[0], arrays["y"][-1] - arrays["y"][0])
            if gap <= 1e-3 * float(
                np.median(np.diff(arrays["s"]))
            ):  # last sample repeats the first
                arrays = {field: values[:-1] for field, values in arrays.items()}
            else:
                total_length += gap
            if length is not None:
                total_length = float(length)
        arrays["heading"] = np.unwrap(arrays["heading"])
        speed_spec = arrays.pop("v_ref", DEFAULT_SPEED if v_ref is None else v_ref)
        arrays.setdefault("width_left", width_left)
        arrays.setdefault("width_right", width_right)
        return cls(
            **arrays,
            v_ref=_speed_vector(speed_spec, arrays["s"]),
            closed=closed,
            length=total_length,
            name=name,
        )

    # ------------------------------------------------------------------ queries
    def __len__(self) -> int:
        return self.s.size

    def __repr__(self) -> str:
        kind = "closed" if self.closed else "open"
        return f"Path(name={self.name!r}, {kind}, length={self.length:.3f} m, {len(self)} samples)"

    @property
    def spacing(self) -> float:
        """Mean distance between consecutive samples, m."""
        return self.length / (len(self) if self.closed else len(self) - 1)

    def with_speed(self, speed: SpeedSpec) -> Path:
        """Return a copy with a new reference speed: constant, per-sample array or callable of s."""
        return replace(self, v_ref=_speed_vector(speed, self.s))

    def opening(self, length: float, name: str | None = None) -> Path:
        """The open stretch of this path from s = 0 to ``length`` (wrapping a closed path).

        Used to run a fixed distance of a large reference (e.g. the 100 m
        radius circle of the speed-tracking benchmark) instead of a whole lap.
        """
        if not (math.isfinite(length) and length > 4 * self.spacing):
            raise PathError(f"length must be finite and longer than 4 samples, got {length!r}")
        sample_count(length, self.spacing, False)
        s = np.arange(0.0, length + 0.5 * self.spacing, self.spacing)
        point = self.at(s)
        return Path.from_samples(
            s,
            point.x,
            point.y,
            point.heading,
            point.curvature,
            closed=False,
            v_ref=point.v_ref,
            name=name or f"{self.name} (first {length:g} m)",
        )

    def at(self, s_query) -> PathPoint:
        """Interpolate the path linearly at arc length(s) ``s_query``.

        Closed paths wrap ``s_query`` modulo ``length`` (the returned ``s`` is
        the wrapped value); open paths clamp it to ``[0, length]``.
        """
        if isinstance(s_query, (float, int)) and not isinstance(s_query, bool):
            # Scalar fast path (controllers ask this every step): one compiled lookup.
            if not math.isfinite(s_query):
                raise PathError("s_query contains NaN or infinite values")
            return PathPoint(*_interpolate_point(self._polyline_table, float(s_query), self.length,
                                                 self.closed))
        s_query = np.asarray(s_query, dtype=np.float64)
        if not np.all(np.isfinite(s_query)):
            raise PathError("s_query contains NaN or infinite values")
        polyline = self.polyline
        s_query = (
            np.mod(s_query, self.length) if self.closed else np.clip(s_query, 0.0, self.length)
        )
        values = [np.interp(s_query, polyline.s, table) for table in polyline[1:]]
        if s_query.ndim == 0:
            return PathPoint(float(s_query), *(float(v) for v in values))
        return PathPoint(s_query, *values)

    @cached_property
    def _polyline_table(self) -> np.ndarray:
        """The polyline as one (6, n) float64 array for the compiled scalar lookup."""
        return np.ascontiguousarray(np.vstack(self.polyline))

    @cached_property
    def polyline(self) -> Polyline:
        """The samples as a polyline. A closed path gets its first sample again at
        ``s = length``, its heading continued by the lap's total turning, so
        ``polyline.heading[-1] - polyline.heading[0]`` is the heading change of a lap."""
        tables = Polyline(self.s, self.x, self.y, self.heading, self.curvature, self.v_ref)
        if not self.closed:
            return tables
        closing_turn = (self.heading[0] - self.heading[-1] + math.pi) % (2 * math.pi) - math.pi
        ends = (
            self.length,
            self.x[0],
            self.y[0],
            self.heading[-1] + closing_turn,
            self.curvature[0],
            self.v_ref[0],
        )
        return Polyline(
            *(_read_only(np.append(table, end)) for table, end in zip(tables, ends, strict=True))
        )



@njit(cache=True)
def _interpolate_point(table, s_query, length, closed):
    """Linear interpolation of every polyline column at one arc length (as ``Path.at``)."""
    if closed:
        s_query = s_query % length
    else:
        s_query = min(max(s_query, 0.0), length)
    knots = table[0]
    n = knots.shape[0]
    i = np.searchsorted(knots, s_query, side="right") - 1
    i = min(max(i, 0), n - 2)
    span = knots[i + 1] - knots[i]
    w = (s_query - knots[i]) / span if span > 0.0 else 0.0
    w = min(max(w, 0.0), 1.0)
    return (s_query,
            table[1, i] + w * (table[1, i + 1] - table[1, i]),
            table[2, i] + w * (table[2, i + 1] - table[2, i]),
            table[3, i] + w * (table[3, i + 1] - table[3, i]),
            table[4, i] + w * (table[4, i + 1] - table[4, i]),
            table[5, i] + w * (table[5, i + 1] - table[5, i]))


__all__ = ["DEFAULT_SPACING", "DEFAULT_SPEED", "MAX_SAMPLES", "MAX_WAYPOINT_TURN", "MIN_SAMPLES",
           "Path", "PathPoint", "Polyline", "SpeedSpec", "even_arc_lengths", "first_reversal",
           "reversal_message", "sample_count"]
