"""The benchmark report's figures, each returned as an embedded ``<img>`` (base64 PNG).

Drawn from the plain data of :mod:`forceinv.bench.report_data`: grouped bars
of mean RMS CTE with the divergence count on each bar (thesis Fig. 29 style),
a groups x cells heat map with diverged cells marked, small multiples of the
paths driven (one axes per reference, the best few runs), and per reference
the cross-track error and the speed against distance.  Legends sit outside
the axes so they cover neither the data nor the titles.
"""

from __future__ import annotations

import base64
import html
import io
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm, Normalize  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402

from forceinv.bench.report_data import LEVELS, Bar, HeatMap, Reference, metres  # noqa: E402

__all__ = ["bars_figure", "heat_map_figure", "paths_figure", "profiles_figure"]

DIVERGED_COLOUR = "#3b3b3b"
FAILED_COLOUR = "#8e5ea2"
NO_MODEL_COLOUR = "#9e9e9e"
HATCH_COLOUR = "#8c8c8c"
BELOW = 4.5
"""Gap between an axes and the legend under it, in legend font sizes (clears the tick labels
and the axis label whatever the axes' height)."""
TALL = 15
"""A heat map with more rows than this repeats its column names above the grid."""
ANNOTATE_LIMIT = 600
"""The most heat-map cells annotated with their value."""


def embed(fig, alt: str) -> str:
    """``fig`` as an ``<img>`` with a base64 PNG (legends outside the axes included); closes it."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)
    data = base64.b64encode(buffer.getvalue()).decode()
    return f"<img alt='{html.escape(alt)}' src='data:image/png;base64,{data}'/>"


def _series_colours(bars: list[Bar]) -> dict[str, str]:
    named = sorted({b.series for b in bars if b.series},
                   key=lambda s: (LEVELS.index(s.split(", ")[0])
                                  if s.split(", ")[0] in LEVELS else len(LEVELS), s))
    colours = {s: f"C{i % 10}" for i, s in enumerate(named)}
    colours[""] = NO_MODEL_COLOUR
    return colours


def _count_text(bar: Bar) -> str:
    text = f"{bar.n_diverged}/{bar.n_runs}"
    return text + (f"+{bar.n_failed}f" if bar.n_failed else "")


def bars_figure(bars: list[Bar], title: str) -> str:
    """Grouped bars of mean RMS CTE per controller, one bar per internal-model level, the
    count of diverged runs out of all written above each bar (a controller whose runs all
    diverged gets no bar, only its count)."""
    controllers = list(dict.fromkeys(b.controller for b in bars))
    colours = _series_colours(bars)
    widest = max(sum(b.controller == c for b in bars) for c in controllers)
    width = 0.8 / widest
    fig, ax = plt.subplots(figsize=(min(15.0, 3.0 + 0.3 * len(bars) + 0.3 * len(controllers)),
                                    5.0))
    heights = [b.mean_rms_cte for b in bars if not math.isnan(b.mean_rms_cte)]
    top = max(heights) if heights else 1.0
    for index, controller in enumerate(controllers):
        mine = [b for b in bars if b.controller == controller]
        start = index - width * (len(mine) - 1) / 2
        for k, bar in enumerate(mine):
            x = start + k * width
            height = 0.0 if math.isnan(bar.mean_rms_cte) else bar.mean_rms_cte
            ax.bar(x, height, width=width * 0.92, color=colours[bar.series],
                   edgecolor="black", linewidth=0.4)
            if math.isnan(bar.mean_rms_cte):
                ax.plot(x, top * 0.02, marker="x", color="red", markersize=6)
                height = top * 0.04  # the count goes above the cross
            bad = bar.n_diverged or bar.n_failed
            ax.text(x, height + top * 0.02, _count_text(bar), ha="center", va="bottom",
                    rotation=90 if widest > 2 else 0, fontsize=7,
                    color="red" if bad else "0.25", fontweight="bold" if bad else "normal")
    ax.set_ylim(0, top * 1.25)
    ax.set_xticks(range(len(controllers)), controllers, rotation=30, ha="right")
    ax.set_xlim(-0.6, len(controllers) - 0.4)
    ax.set_ylabel("mean RMS CTE of completed runs [m]")
    ax.set_title(title)
    ax.grid(axis="y", lw=0.4, alpha=0.5)
    ax.set_axisbelow(True)
    mu = any("mu " in b.series for b in bars)
    handles = [Patch(facecolor=colour, edgecolor="black", linewidth=0.4,
                     label=series or "no internal model")
               for series, colour in colours.items() if any(b.series == series for b in bars)]
    handles.append(plt.Line2D([], [], ls="", marker="x", color="red",
                              label="every run diverged or failed (no mean)"))
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0),
               ncol=min(len(handles), 6), fontsize=8, frameon=False,
               title=f"bar colour: internal model{', assumed mu' if mu else ''}; above each "
                     "bar: diverged / runs (+ failed), red when not zero", title_fontsize=8)
    fig.tight_layout()
    return embed(fig, title)


def heat_map_figure(grid: HeatMap, title: str) -> str:
    """The groups x cells grid of RMS CTE (log colour scale where the values span a decade),
    diverged cells dark and hatched with an x, failed cells purple, values written in
    the cells when the grid is small enough."""
    rows, cols = grid.values.shape
    rotate = cols > 3
    labels = []
    for j, cell in enumerate(grid.cells):
        reasons = {r for r in grid.infeasible[:, j] if r}
        labels.append(cell + (f"\n({', '.join(sorted(reasons))})" if reasons else ""))
    longest = max(len(line) for label in labels for line in label.split("\n"))
    below = 0.5 + (0.045 * longest if rotate else 0.15 * max(lab.count("\n") + 1
                                                              for lab in labels))
    fig, ax = plt.subplots(figsize=(min(15.0, 3.5 + 1.1 * cols),
                                    max(2.0, 0.3 * rows + 0.8) + below))
    finite = grid.values[np.isfinite(grid.values) & (grid.values > 0)]
    if finite.size and finite.max() / finite.min() > 10:
        norm = LogNorm(finite.min(), finite.max())
    else:
        norm = Normalize(finite.min() if finite.size else 0.0,
                         finite.max() if finite.size else 1.0)
    cmap = plt.get_cmap("YlOrRd").with_extremes(bad="white")
    image = ax.imshow(np.ma.masked_invalid(grid.values), cmap=cmap, norm=norm, aspect="auto")
    annotate = rows * cols <= ANNOTATE_LIMIT
    for i in range(rows):
        for j in range(cols):
            status = grid.status[i, j]
            if status in ("diverged", "failed"):
                colour = DIVERGED_COLOUR if status == "diverged" else FAILED_COLOUR
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor=colour,
                                       hatch="xx", edgecolor=HATCH_COLOUR, linewidth=0))
                ax.text(j, i, "div." if status == "diverged" else "fail", ha="center",
                        va="center", color="white", fontsize=7, fontweight="bold",
                        bbox={"facecolor": colour, "edgecolor": "none", "pad": 1.0})
            elif status == "ok" and annotate and np.isfinite(grid.values[i, j]):
                value = grid.values[i, j]
                dark = norm(value) > 0.6
                ax.text(j, i, metres(value), ha="center", va="center", fontsize=7,
                        color="white" if dark else "black")
    ax.set_xticks(range(cols), labels, rotation=30 if rotate else 0,
                  ha="right" if rotate else "center", fontsize=8)
    ax.set_yticks(range(rows), grid.groups, fontsize=8)
    if rows > TALL:  # the column names above the grid too, not only a long scroll away
        ax.tick_params(top=True, labeltop=True)
        for tick in ax.xaxis.get_major_ticks():
            tick.label2.set(rotation=30 if rotate else 0, ha="left" if rotate else "center",
                            fontsize=8)
    ax.set_xticks(np.arange(-0.5, cols, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, rows, 1), minor=True)
    ax.grid(which="minor", color="white", linewidth=1)
    ax.tick_params(which="minor", length=0)
    ax.set_title(title)
    bar = fig.colorbar(image, ax=ax, fraction=0.04, pad=0.02, anchor=(0.0, 1.0),
                       shrink=min(1.0, 12.0 / max(rows, 1)))
    if isinstance(norm, LogNorm):
        decades = math.log10(norm.vmax / norm.vmin)
        steps = (1, 2, 5) if decades <= 1.5 else ((1, 3) if decades <= 3.5 else (1,))
        ticks = [m * 10.0 ** e for e in range(-6, 3) for m in steps
                 if norm.vmin <= m * 10.0 ** e <= norm.vmax]
        bar.set_ticks(ticks, labels=[f"{t:g}" for t in ticks])
        bar.minorticks_off()
    bar.set_label("RMS CTE [m]" + (" (log scale)" if isinstance(norm, LogNorm) else ""))
    handles = [Patch(facecolor=DIVERGED_COLOUR, hatch="xx", edgecolor=HATCH_COLOUR,
                     label="diverged (|e| > 2 m)"),
               Patch(facecolor=FAILED_COLOUR, hatch="xx", edgecolor=HATCH_COLOUR,
                     label="failed (stopped or raised)"),
               Patch(facecolor="white", edgecolor="0.6", label="no run")]
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=3,
               fontsize=8, frameon=False)
    fig.tight_layout()
    return embed(fig, title)


def _run_label(run) -> str:
    if run.status != "ok":
        return f"{run.label} ({run.status})"
    return f"{run.label} ({metres(run.rms_cte)} m)" if math.isfinite(run.rms_cte) else run.label


def _limits(ax, reference: Reference, runs) -> None:
    """Frame the reference (with a margin), so a run that left it does not shrink the view."""
    if reference.path is not None:
        x, y = np.asarray(reference.path.x), np.asarray(reference.path.y)
    else:
        x = np.concatenate([run.data["x"] for run in runs])
        y = np.concatenate([run.data["y"] for run in runs])
    margin = 0.08 * max(np.ptp(x), np.ptp(y), 1.0)
    ax.set_xlim(x.min() - margin, x.max() + margin)
    ax.set_ylim(y.min() - margin, y.max() + margin)


def paths_figure(references: list[Reference], count: int = 3) -> str:
    """Small multiples: one equal-aspect axes per reference with the reference and the
    ``count`` best runs on it (by RMS CTE, completed runs first), each with its own legend
    below it."""
    ncols = min(3, len(references))
    nrows = math.ceil(len(references) / ncols)
    size = 6.5 if len(references) == 1 else 4.6
    fig, axes = plt.subplots(nrows, ncols, figsize=(size * ncols, (size + 0.3) * nrows),
                             squeeze=False)
    for ax in axes.flat[len(references):]:
        ax.set_visible(False)
    for ax, reference in zip(axes.flat, references, strict=False):
        best = reference.best(count)
        if reference.path is not None:
            ax.plot(reference.path.x, reference.path.y, color="black", ls="--", lw=1.0,
                    label="reference")
        if reference.tracked is not None:
            ax.plot(reference.tracked.x, reference.tracked.y, color="0.6", lw=2.5, alpha=0.6,
                    label="tracked (front end, default mode)", zorder=1)
        for k, run in enumerate(best):
            ax.plot(run.data["x"], run.data["y"], color=f"C{k}", lw=1.3, alpha=0.85,
                    label=_run_label(run), zorder=3 + len(best) - k)  # the best on top
            if run.status != "ok":  # where it stopped
                ax.plot(run.data["x"][-1], run.data["y"][-1], marker="X", color=f"C{k}",
                        markersize=9, markeredgecolor="black", linestyle="")
        _limits(ax, reference, best)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{reference.name}\nbest {len(best)} of {len(reference.runs)} kept runs",
                     fontsize=10)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, 0.0), borderaxespad=BELOW,
                  fontsize=7, frameon=False)
    fig.tight_layout(h_pad=3.0)
    return embed(fig, "paths driven per reference")


def _has(run, *names: str) -> bool:
    return set(names) <= set(run.data.dtype.names or ())


def profiles_figure(reference: Reference, count: int = 3) -> str:
    """Cross-track error of the ``count`` best runs and, for the best one, the demanded
    speed, the achievable profile it tracked and the speed driven, all against distance
    along the path (an empty string when the trajectories lack those columns)."""
    best = [run for run in reference.best(count) if _has(run, "progress")]
    if not best:
        return ""
    fig, (ax_cte, ax_v) = plt.subplots(1, 2, figsize=(13, 3.8))
    for k, run in enumerate(best):
        ax_cte.plot(run.data["progress"], run.data["cte"], color=f"C{k}", lw=1.0,
                    label=_run_label(run), zorder=3 + len(best) - k)
    ax_cte.axhline(0.0, color="black", lw=0.5)
    ax_cte.set_xlabel("distance along the path [m]")
    ax_cte.set_ylabel("CTE to the tracked path [m]")
    ax_cte.set_title(f"{reference.name}: cross-track error, best {len(best)}", fontsize=10)
    ax_cte.legend(loc="upper center", bbox_to_anchor=(0.5, 0.0), borderaxespad=BELOW,
                  fontsize=7, frameon=False)
    run = best[0]
    if reference.path is not None:
        ax_v.plot(reference.path.s, reference.path.v_ref, color="0.55", lw=1.2, ls=":",
                  label="demanded speed (reference)")
    if _has(run, "speed_ref"):
        ax_v.plot(run.data["progress"], run.data["speed_ref"], color="black", ls="--", lw=1.0,
                  label="achievable profile (tracked)")
    if _has(run, "v_x"):
        ax_v.plot(run.data["progress"], run.data["v_x"], color="C0", lw=1.2,
                  label=f"driven v_x: {run.label}")
    ax_v.set_xlabel("distance along the path [m]")
    ax_v.set_ylabel("speed [m/s]")
    ax_v.set_ylim(bottom=0)
    ax_v.set_title(f"{reference.name}: speed of the best run", fontsize=10)
    ax_v.legend(loc="upper center", bbox_to_anchor=(0.5, 0.0), borderaxespad=BELOW,
                fontsize=7, frameon=False, ncol=2)
    fig.tight_layout()
    return embed(fig, f"{reference.name}: error and speed along the path")
