"""The four analytic reference paths of the simulation benchmark (thesis sec. 8.1).

Each is a closed-form curve ``(X(t), Y(t))`` with an analytic curvature,
resampled evenly in arc length (the arc length of the parametric curve is
integrated numerically; curvature is the closed-form value at the resampled
parameter). All take ``speed`` (constant reference speed, m/s) and
``spacing`` (m between samples) and scale with their size parameters.

- ellipse: semi-axes 20 m x 10 m, sustained cornering with slowly varying
  curvature (tightest radius b^2/a = 5 m at the ends of the major axis);
- circle: 15 m radius, constant curvature;
- figure8: two 10 m circles meeting at the origin, lateral acceleration
  reverses once per lap;
- slalom: 5 m sinusoidal lateral offset with 40 m pitch.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable

import numpy as np

from forceinv.errors import PathError
from forceinv.params import MAX_SPEED
from forceinv.paths.path import (
    DEFAULT_SPACING,
    DEFAULT_SPEED,
    MAX_SAMPLES,
    Path,
    even_arc_lengths,
    sample_count,
)

# curve(t) -> (x, y, dx/dt, dy/dt, curvature)
ParametricCurve = Callable[[np.ndarray], tuple[np.ndarray, ...]]


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0):
            raise PathError(f"{name} must be a positive finite number, got {value!r}")


def _sample_parametric(
    curve: ParametricCurve, t_end: float, closed: bool, speed: float, spacing: float, name: str
) -> Path:
    """Resample ``curve`` on ``t in [0, t_end]`` evenly in arc length and wrap it as a Path."""
    _check_positive(spacing=spacing)
    if not (math.isfinite(speed) and 0.0 <= speed <= MAX_SPEED):
        raise PathError(f"invalid speed={speed!r}: must be a finite speed in "
                        f"[0, {MAX_SPEED:g}] m/s")
    coarse = np.linspace(0.0, t_end, 1001)
    with np.errstate(over="ignore", invalid="ignore"):  # an absurd size is refused just below
        rough_length = float(np.sum(np.hypot(*np.diff(curve(coarse)[:2], axis=1))))
    sample_count(rough_length, spacing, closed)  # refuse a huge path before the fine grid
    fine_count = min(10 * math.ceil(rough_length / spacing), 4 * MAX_SAMPLES)
    fine_t = np.linspace(0.0, t_end, max(100_001, fine_count))
    _, _, dx, dy, _ = curve(fine_t)
    parameter_speed = np.hypot(dx, dy)
    fine_s = np.concatenate(
        ([0.0], np.cumsum(0.5 * (parameter_speed[1:] + parameter_speed[:-1]) * np.diff(fine_t)))
    )
    length = float(fine_s[-1])
    s = even_arc_lengths(length, spacing, closed)
    x, y, dx, dy, curvature = curve(np.interp(s, fine_s, fine_t))
    heading = np.arctan2(dy, dx)
    return Path.from_samples(
        s, x, y, heading, curvature, closed=closed, v_ref=speed, name=name, length=length
    )


def ellipse(
    semi_major: float = 20.0,
    semi_minor: float = 10.0,
    *,
    speed: float = DEFAULT_SPEED,
    spacing: float = DEFAULT_SPACING,
) -> Path:
    """Closed counter-clockwise ellipse centred at the origin, major axis along x.

    Starts at ``(semi_major, 0)`` heading +y. Curvature
    ``kappa(t) = a b / (a^2 sin^2 t + b^2 cos^2 t)^(3/2)``: ``a / b^2`` at the
    ends of the major axis, ``b / a^2`` at the ends of the minor axis.
    """
    _check_positive(semi_major=semi_major, semi_minor=semi_minor)
    a, b = float(semi_major), float(semi_minor)

    def curve(t):
        sin_t, cos_t = np.sin(t), np.cos(t)
        curvature = a * b / (a**2 * sin_t**2 + b**2 * cos_t**2) ** 1.5
        return a * cos_t, b * sin_t, -a * sin_t, b * cos_t, curvature

    return _sample_parametric(curve, 2 * math.pi, True, speed, spacing, "ellipse")


def circle(
    radius: float = 15.0, *, speed: float = DEFAULT_SPEED, spacing: float = DEFAULT_SPACING
) -> Path:
    """Closed counter-clockwise circle about the origin, starting at ``(radius, 0)`` heading +y."""
    _check_positive(radius=radius)
    r = float(radius)

    def curve(t):
        return (
            r * np.cos(t),
            r * np.sin(t),
            -r * np.sin(t),
            r * np.cos(t),
            np.full(np.shape(t), 1.0 / r),
        )

    return _sample_parametric(curve, 2 * math.pi, True, speed, spacing, "circle")


def figure8(
    radius: float = 10.0, *, speed: float = DEFAULT_SPEED, spacing: float = DEFAULT_SPACING
) -> Path:
    """Closed figure-8 of two circles of ``radius`` touching at the origin.

    Starts at the origin heading +y, runs the left loop (centre ``(-radius, 0)``)
    counter-clockwise (curvature ``+1/radius``), passes the origin again heading
    +y and runs the right loop (centre ``(+radius, 0)``) clockwise (curvature
    ``-1/radius``). Total heading change over a lap is zero; the path passes
    the crossing twice with the same heading, which is what the monotone
    projection search of sec. 6.1 must not confuse.
    """
    _check_positive(radius=radius)
    r = float(radius)

    def curve(t):
        on_left_loop = t < 2 * math.pi
        angle = np.where(on_left_loop, t, t - 2 * math.pi)
        sin_a, cos_a = np.sin(angle), np.cos(angle)
        side = np.where(on_left_loop, -1.0, 1.0)  # centre at (side * r, 0)
        x = side * r * (1.0 - cos_a)
        dx = side * r * sin_a
        return x, r * sin_a, dx, r * cos_a, np.where(on_left_loop, 1.0 / r, -1.0 / r)

    return _sample_parametric(curve, 4 * math.pi, True, speed, spacing, "figure8")


def slalom(
    amplitude: float = 5.0,
    pitch: float = 40.0,
    periods: float = 3,
    *,
    speed: float = DEFAULT_SPEED,
    spacing: float = DEFAULT_SPACING,
) -> Path:
    """Open sinusoid ``y = amplitude * sin(2 pi x / pitch)`` along +x for ``periods`` pitches.

    Curvature ``kappa = y'' / (1 + y'^2)^(3/2)`` with derivatives in x; the
    tightest radius is ``pitch^2 / (4 pi^2 amplitude)`` at the peaks.
    """
    _check_positive(amplitude=amplitude, pitch=pitch, periods=periods)
    amplitude, wavenumber = float(amplitude), 2 * math.pi / float(pitch)

    def curve(t):
        slope = amplitude * wavenumber * np.cos(wavenumber * t)
        second = -amplitude * wavenumber**2 * np.sin(wavenumber * t)
        curvature = second / (1.0 + slope**2) ** 1.5
        return t, amplitude * np.sin(wavenumber * t), np.ones(np.shape(t)), slope, curvature

    return _sample_parametric(curve, float(periods) * float(pitch), False, speed, spacing, "slalom")


_GENERATORS: dict[str, Callable[..., Path]] = {
    "ellipse": ellipse,
    "circle": circle,
    "figure8": figure8,
    "slalom": slalom,
}


def names() -> list[str]:
    """Names accepted by :func:`make`, in thesis sec. 8.1 order."""
    return list(_GENERATORS)


def make(name: str, **kwargs) -> Path:
    """Build a reference path by name (``figure-8`` and ``Figure_8`` are read as ``figure8``)."""
    key = str(name).lower().replace("-", "").replace("_", "")
    if key not in _GENERATORS:
        raise PathError(f"unknown reference path {name!r}; valid names: {', '.join(names())}")
    return _GENERATORS[key](**kwargs)
