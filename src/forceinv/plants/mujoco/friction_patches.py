"""Low-friction patches on the ground ("ice", "oil", ...): :class:`FrictionPatch` and
:func:`as_patches`, which accepts patches or plain tuples."""

from __future__ import annotations

import math
from dataclasses import dataclass

from forceinv.errors import OptionError


@dataclass(frozen=True)
class FrictionPatch:
    """An axis-aligned low-friction rectangle on the ground ("ice", "oil", ...).

    ``x``, ``y`` is the centre in the world frame [m]; ``size_x``, ``size_y``
    are the patch's full side lengths [m] (not MuJoCo half-sizes); ``mu`` is
    the tire-road friction coefficient inside it.
    """

    name: str
    x: float
    y: float
    size_x: float
    size_y: float
    mu: float

    def __post_init__(self) -> None:
        if not self.name or not all(c.isalnum() or c in "_-" for c in self.name):
            raise OptionError(f"invalid patch name {self.name!r}: use letters, digits, '_' or '-'")
        for field in ("x", "y", "size_x", "size_y", "mu"):
            value = getattr(self, field)
            if not math.isfinite(value):
                raise OptionError(f"invalid patch {self.name!r}: {field}={value!r} must be finite")
        if self.size_x <= 0 or self.size_y <= 0:
            raise OptionError(f"invalid patch {self.name!r}: sizes must be > 0 m")
        if not 0.0 < self.mu <= 3.0:
            raise OptionError(f"invalid patch {self.name!r}: mu={self.mu!r} must lie in (0, 3]")

    def contains(self, x: float, y: float) -> bool:
        return abs(x - self.x) <= 0.5 * self.size_x and abs(y - self.y) <= 0.5 * self.size_y


def as_patches(patches) -> tuple[FrictionPatch, ...]:
    """``FrictionPatch`` objects or ``(name, x, y, size_x, size_y, mu)`` tuples -> patches."""
    result = []
    for patch in patches or ():
        if not isinstance(patch, FrictionPatch):
            try:
                name, x, y, size_x, size_y, mu = patch
            except (TypeError, ValueError):
                raise OptionError(
                    f"invalid patch {patch!r}: expected (name, x, y, size_x, size_y, mu)"
                ) from None
            patch = FrictionPatch(
                str(name), float(x), float(y), float(size_x), float(size_y), float(mu)
            )
        result.append(patch)
    names = [p.name for p in result]
    if len(set(names)) != len(names):
        raise OptionError(f"patch names must be unique, got {names}")
    return tuple(result)


__all__ = ["FrictionPatch", "as_patches"]
