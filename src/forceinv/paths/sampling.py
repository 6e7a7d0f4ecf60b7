"""Even arc-length sampling: how many samples a path gets, and where.

The sample-count bounds (:data:`MIN_SAMPLES`, :data:`MAX_SAMPLES`, checked
before anything is allocated), :func:`sample_count` and
:func:`even_arc_lengths`, shared by :class:`forceinv.paths.path.Path` and the
generators.
"""

from __future__ import annotations

import math

import numpy as np

from forceinv.errors import PathError

MIN_SAMPLES = 4
"""The fewest samples a path may have."""

MAX_SAMPLES = 2_000_000
"""The most samples a path may have (200 km at the default spacing).  Checked before
anything is allocated, so a typing slip (a radius of 1e9 m, a spacing of 1e-9 m) is a
:class:`~forceinv.errors.PathError` instead of a request for terabytes."""


def sample_count(length: float, spacing: float, closed: bool) -> int:
    """How many samples :func:`even_arc_lengths` gives a path; checked, nothing allocated.

    Parameters
    ----------
    length : float
        The path length [m], finite and >= 0.
    spacing : float
        The distance between samples [m], finite and > 0.
    closed : bool
        A closed path has no sample at ``length`` (it repeats the first).

    Returns
    -------
    int
        The sample count, at least :data:`MIN_SAMPLES`.

    Raises
    ------
    PathError
        A non-finite or negative length, a non-positive spacing, or more than
        :data:`MAX_SAMPLES` samples.
    """
    if not (math.isfinite(length) and length >= 0.0):
        raise PathError(f"path length must be finite and >= 0, got {length!r} m")
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise PathError(f"spacing must be a positive finite distance, got {spacing!r} m")
    ratio = length / spacing
    if not ratio <= MAX_SAMPLES:
        raise PathError(f"a path of {length:.6g} m at spacing {spacing:.6g} m needs {ratio:.3g} "
                        f"samples; at most {MAX_SAMPLES} are allowed (use a larger spacing or "
                        "a shorter path)")
    return max(MIN_SAMPLES, round(ratio) + (0 if closed else 1))


def even_arc_lengths(length: float, spacing: float, closed: bool) -> np.ndarray:
    """Evenly spaced arc lengths: ``[0, length)`` when closed, ``[0, length]`` when open.

    Parameters
    ----------
    length : float
        The path length [m].
    spacing : float
        The target distance between samples [m].
    closed : bool
        Leave out the sample at ``length`` (it is the first one again).

    Returns
    -------
    numpy.ndarray
        :func:`sample_count` arc lengths.

    Raises
    ------
    PathError
        See :func:`sample_count`.
    """
    count = sample_count(length, spacing, closed)
    if closed:
        return np.arange(count) * (length / count)
    return np.linspace(0.0, length, count)


__all__ = ["MAX_SAMPLES", "MIN_SAMPLES", "even_arc_lengths", "sample_count"]
