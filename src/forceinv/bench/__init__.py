"""Benchmarks: sweeps, metrics and speed measurements.

Benchmark modules that back a ``forceinv bench ...`` subcommand expose
``add_arguments(parser)`` and ``run(args) -> int`` (e.g. :mod:`forceinv.bench.solvers`,
the inverse-solver comparison of thesis sec. 5.1).  The names below are
loaded on first access (the benchmark pulls in every layer and matplotlib).
"""

from __future__ import annotations

import importlib

_LAZY_ATTRIBUTES = {
    "RunSpec": "forceinv.bench.experiment",
    "execute": "forceinv.bench.experiment",
    "compute_metrics": "forceinv.bench.metrics",
    "run_sweep": "forceinv.bench.sweep",
    "write_report": "forceinv.bench.report",
}

__all__ = sorted(_LAZY_ATTRIBUTES)


def __getattr__(name: str):
    module = _LAZY_ATTRIBUTES.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY_ATTRIBUTES))
