"""What a reshape did: :class:`ReshapeReport` (curvature before and after, the
windows changed, where each new sample lies relative to the original path)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.paths import Path


@dataclass(frozen=True, eq=False)
class ReshapeReport:
    """What reshaping changed.

    ``changed``: whether a new geometry was produced; ``reason``: why not, or
    ``"curvature limited"``; ``stretches``: ``(s_start, s_end)`` on the
    ORIGINAL path of each window that was replaced (``s_end`` may exceed the
    length on a closed path when a window wraps past the start);
    ``original_s``: for each sample of the reshaped path, the arc length of
    its foot point on the original; ``lateral_deviation``: its signed offset
    from the original (positive left, m); ``length_change``: reshaped minus
    original length (m, negative when corners were cut).
    """

    path_name: str
    changed: bool
    reason: str
    curvature_limit: float
    kappa_max: float
    max_abs_curvature_before: float
    max_abs_curvature_after: float
    stretches: tuple[tuple[float, float], ...]
    original_s: np.ndarray
    lateral_deviation: np.ndarray
    max_lateral_deviation: float
    max_deviation_s: float
    length_change: float = 0.0

    @classmethod
    def unchanged(cls, path: Path, reason: str, limit: float, kappa_max: float) -> ReshapeReport:
        """The report for a path that was left as it is."""
        curvature = float(np.max(np.abs(path.curvature)))
        return cls(path.name, False, reason, limit, kappa_max, curvature, curvature, (),
                   read_only_copy(path.s), read_only_copy(np.zeros(len(path))), 0.0, 0.0, 0.0)

    @property
    def min_radius_before(self) -> float:
        return (
            math.inf if self.max_abs_curvature_before == 0 else 1.0 / self.max_abs_curvature_before
        )

    @property
    def min_radius_after(self) -> float:
        return math.inf if self.max_abs_curvature_after == 0 else 1.0 / self.max_abs_curvature_after

    def summary(self) -> dict:
        return {
            "path": self.path_name,
            "reshaped": self.changed,
            "reason": self.reason,
            "min_radius_before": self.min_radius_before,
            "min_radius_after": self.min_radius_after,
            "curvature_limit": self.curvature_limit,
            "max_lateral_deviation": self.max_lateral_deviation,
            "max_deviation_s": self.max_deviation_s,
            "length_change": self.length_change,
            "stretches": len(self.stretches),
        }

    def describe(self) -> str:
        name = self.path_name or "path"
        if not self.changed:
            return f"{name} not reshaped ({self.reason})."
        spans = ", ".join(f"{a:.1f}-{b:.1f} m" for a, b in self.stretches)
        return (
            f"{name} reshaped on {len(self.stretches)} stretch(es) (s = {spans}): tightest radius "
            f"{self.min_radius_before:.2f} m -> {self.min_radius_after:.2f} m "
            f"(limit {1.0 / self.curvature_limit:.2f} m); max lateral deviation "
            f"{self.max_lateral_deviation:.2f} m at s = {self.max_deviation_s:.1f} m; "
            f"length {self.length_change:+.2f} m."
        )

    def __str__(self) -> str:
        return self.describe()


def read_only_copy(array) -> np.ndarray:
    """A read-only float64 copy of ``array``."""
    array = np.array(array, dtype=np.float64)
    array.setflags(write=False)
    return array


__all__ = ["ReshapeReport", "read_only_copy"]
