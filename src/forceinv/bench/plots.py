"""Figures for runs and sweeps (matplotlib, Agg backend: files only, no screen)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from forceinv.files import atomic_write  # noqa: E402


def xy_and_cte(trajectory, original, tracked, file, title: str = "") -> str:
    """XY overlay (Fig. 30 style) and CTE time series (Fig. 31 style) of one run."""
    fig, (ax_xy, ax_cte) = plt.subplots(1, 2, figsize=(12, 5))
    ax_xy.plot(original.x, original.y, "k--", lw=1, label="reference")
    if tracked is not original:
        ax_xy.plot(tracked.x, tracked.y, color="0.6", lw=1, label="tracked (front end)")
    ax_xy.plot(trajectory["x"], trajectory["y"], "C0", lw=1.5, label="vehicle CG")
    ax_xy.set_aspect("equal")
    ax_xy.set_xlabel("x [m]")
    ax_xy.set_ylabel("y [m]")
    ax_xy.legend(loc="best", fontsize=8)
    ax_cte.plot(trajectory["time"], trajectory["cte"], "C1", lw=1)
    ax_cte.axhline(0.0, color="k", lw=0.5)
    ax_cte.set_xlabel("time [s]")
    ax_cte.set_ylabel("cross-track error (tracked path) [m]")
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, file)
    return str(file)


def _save(fig, file) -> None:
    """Save ``fig`` as PNG atomically (:func:`forceinv.files.atomic_write`) and close it."""
    with atomic_write(file, "wb") as handle:
        fig.savefig(handle, format="png", dpi=110)
    plt.close(fig)


def cte_vs_model_level(summary: list[dict], file) -> str:
    """Mean RMS CTE against internal-model level per controller (Fig. 33 style)."""
    levels = sorted({e["internal_model"] for e in summary if e["internal_model"]})
    fig, ax = plt.subplots(figsize=(8, 5))
    controllers = sorted({e["controller"] for e in summary})
    for name in controllers:
        entries = {e["internal_model"]: e for e in summary if e["controller"] == name}
        if "" in entries:  # geometric: one value at every level
            values = [entries[""]["mean_rms_cte"]] * len(levels)
        else:
            values = [entries.get(level, {}).get("mean_rms_cte", np.nan) for level in levels]
        ax.plot(range(len(levels)), values, marker="o", label=name)
    ax.set_xticks(range(len(levels)), levels, rotation=20)
    ax.set_ylabel("mean RMS CTE, non-diverged runs [m]")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    _save(fig, file)
    return str(file)
