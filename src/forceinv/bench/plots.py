"""Figures for runs and sweeps (matplotlib, Agg backend: files only, no screen)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from forceinv.files import atomic_write  # noqa: E402


def xy_and_cte(trajectory, original, tracked, file, title: str = "") -> str:
    """XY overlay (Fig. 30 style), CTE time series (Fig. 31 style) and speed against distance.

    The speed panel plots, against the distance along the tracked path (the
    trajectory's ``progress`` column: arc length travelled along it since the
    start, laps included), the original reference's speed (``original.v_ref``
    at the point of the original nearest to each tracked sample), the
    achievable profile the controller tracked (``tracked.v_ref``) and the
    driven body-frame speed ``v_x``.  Every legend sits outside its axes.
    """
    fig = plt.figure(figsize=(13, 8), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.25))
    ax_xy = fig.add_subplot(grid[:, 0])
    ax_cte = fig.add_subplot(grid[0, 1])
    ax_speed = fig.add_subplot(grid[1, 1])
    ax_xy.plot(original.x, original.y, "k--", lw=1, label="reference")
    if tracked is not original:
        ax_xy.plot(tracked.x, tracked.y, color="0.6", lw=1, label="tracked (front end)")
    ax_xy.plot(trajectory["x"], trajectory["y"], "C0", lw=1.5, label="vehicle CG")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_xlabel("x [m]")
    ax_xy.set_ylabel("y [m]")
    ax_xy.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=3, fontsize=8,
                 frameon=False)
    ax_cte.plot(trajectory["time"], trajectory["cte"], "C1", lw=1)
    ax_cte.axhline(0.0, color="k", lw=0.5)
    ax_cte.set_xlabel("time [s]")
    ax_cte.set_ylabel("cross-track error (tracked path) [m]")
    speed_vs_distance(ax_speed, trajectory, original, tracked)
    fig.suptitle(title)
    _save(fig, file)
    return str(file)


SPEED_LABELS = ("reference speed", "achievable profile (tracked)", "driven v_x")
"""Labels of the three lines of :func:`speed_vs_distance`, in drawing order."""


def _laps(path, distance: float) -> int:
    """How many times a closed path's profile is drawn to cover ``distance`` (1 when open)."""
    if not path.closed or not np.isfinite(distance) or distance <= path.length:
        return 1
    return int(np.ceil(distance / path.length))


def _reference_on_tracked(original, tracked) -> np.ndarray:
    """The original reference speed at each sample of the tracked path."""
    same = (len(original) == len(tracked) and np.array_equal(original.x, tracked.x)
            and np.array_equal(original.y, tracked.y))
    if same:
        return np.asarray(original.v_ref, float)
    from forceinv.bench.metrics import project_on
    return project_on(original, tracked.x, tracked.y, tracked.heading)[2]


def speed_vs_distance(ax, trajectory, original, tracked) -> None:
    """Draw reference speed, achievable profile and driven v_x against distance on ``ax``.

    Distance is the arc length along ``tracked`` (the trajectory's ``progress``);
    a closed path's profiles repeat for every lap the run drove.
    """
    progress = np.asarray(trajectory["progress"], float)
    driven = float(np.max(progress)) if progress.size else 0.0
    reference = _reference_on_tracked(original, tracked)
    laps = _laps(tracked, driven)
    s = np.concatenate([tracked.s + lap * tracked.length for lap in range(laps)])
    ax.plot(s, np.tile(reference, laps), "k--", lw=1, label=SPEED_LABELS[0])
    ax.plot(s, np.tile(tracked.v_ref, laps), color="0.55", lw=1.5, label=SPEED_LABELS[1])
    ax.plot(progress, trajectory["v_x"], "C0", lw=1.2, label=SPEED_LABELS[2])
    ax.set_xlabel("distance along the tracked path [m]")
    ax.set_ylabel("speed [m/s]")
    ax.set_ylim(bottom=0.0)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=8, frameon=False)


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
