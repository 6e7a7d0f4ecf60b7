"""Validation helpers for the sensor and arena options: one clear OptionError naming the field."""

from __future__ import annotations

import math
from dataclasses import fields

from forceinv.errors import OptionError


def finite_option(owner: str, name: str, value, low=None, high=None, *, low_open=False) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"invalid {owner}.{name}={value!r}: must be a number") from None
    if not math.isfinite(value):
        raise OptionError(f"invalid {owner}.{name}={value!r}: must be finite")
    if low is not None and (value < low or (low_open and value == low)):
        raise OptionError(f"invalid {owner}.{name}={value!r}: must be {'>' if low_open else '>='}"
                          f" {low}")
    if high is not None and value > high:
        raise OptionError(f"invalid {owner}.{name}={value!r}: must be <= {high}")
    return value


def position_option(owner: str, name: str, value):
    if value is None:
        return None
    try:
        values = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise OptionError(f"invalid {owner}.{name}={value!r}: expected (x, y, z) in m") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise OptionError(f"invalid {owner}.{name}={value!r}: expected three finite numbers [m]")
    return values


def check_options(cls, options, owner: str) -> dict:
    """``options`` as keyword arguments of dataclass ``cls``; unknown keys raise OptionError."""
    if options is None:
        return {}
    if not hasattr(options, "items"):
        raise OptionError(f"invalid {owner} options {options!r}: expected a mapping")
    known = {f.name for f in fields(cls)}
    for key in options:
        if key not in known:
            raise OptionError(f"unknown sensor option {owner}.{key!s}; "
                              f"known: {', '.join(sorted(known))}")
    return dict(options)
