"""What the benchmark report shows, as plain data (no matplotlib).

:func:`bar_data` and :func:`heat_map_data` reduce the rows of a
``metrics.csv`` to the bars and the grid the figures draw; :func:`kept_runs`
joins the kept trajectories to their rows and groups them per reference;
:func:`ranking` orders the groups the way the report calls one "best".
Diverged and failed runs are counted, never averaged.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path as FilePath

import numpy as np

from forceinv.bench.circuits_table import circuit_label, is_circuit_path
from forceinv.bench.experiment import RunSpec, build_path, resolve_vehicle
from forceinv.bench.sweep import is_error_row, keep_trajectory, trajectory_file
from forceinv.errors import ForceinvError

__all__ = ["Bar", "HeatMap", "KeptRun", "Reference", "bar_data", "cell_label", "finite_or_nan",
           "group_label", "heat_map_data", "kept_runs", "metres", "ranking", "read_trajectory",
           "row_status"]

LEVELS = ("kinematic", "kinematic_friction", "dynamic", "enhanced", "enhanced_calibrated")
"""Internal-model levels in order of fidelity (the order of the bars)."""


def _mu_text(value) -> str:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return ""
    return "" if math.isnan(number) else f"mu {number:g}"


def group_label(entry: dict, *, with_mode: bool = False) -> str:
    """``controller / internal model, mu`` of a metrics row or summary entry (``[mode]`` added
    when the report holds several modes)."""
    extras = [entry.get("internal_model") or "", _mu_text(entry.get("mu_assumed"))]
    label = entry["controller"] + "".join(f" / {e}" for e in extras if e)
    return label + (f" [{entry['mode']}]" if with_mode else "")


def metres(value: float) -> str:
    """A length in metres for the report: three decimals, two significant digits below 1 cm."""
    if not math.isfinite(value):
        return "N/A"
    if abs(value) >= 0.01 or value == 0:
        return f"{value:.3f}"
    return np.format_float_positional(value, precision=2, fractional=False, trim="-")


def finite_or_nan(value) -> float:
    """``value`` as a float, NaN when it is missing, not a number or not finite."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        return math.nan
    return number if math.isfinite(number) else math.nan


def ranking(summary: list[dict]) -> list[dict]:
    """Summary entries best first: fewest diverged plus failed runs, then the lowest mean RMS
    CTE of the completed runs (a group with no completed run last)."""
    def key(entry):
        mean = finite_or_nan(entry.get("mean_rms_cte"))
        return (entry["n_diverged"] + entry["n_failed"], math.isnan(mean),
                0.0 if math.isnan(mean) else mean, group_label(entry))
    return sorted(summary, key=key)


@dataclass(frozen=True)
class Bar:
    """One bar: a controller at one internal-model level (and assumed mu).

    ``series`` is the level (and mu) the bar stands for; it is empty for a
    controller without an internal model, which gets a single bar.
    ``mean_rms_cte`` is the mean over completed, non-diverged runs (NaN when
    there is none); ``n_diverged`` and ``n_failed`` are written on the bar.
    """

    controller: str
    series: str
    mean_rms_cte: float
    n_runs: int
    n_diverged: int
    n_failed: int


def _series(entry: dict) -> str:
    parts = [entry.get("internal_model") or "", _mu_text(entry.get("mu_assumed"))]
    return ", ".join(p for p in parts if p)


def _series_order(series: str) -> tuple:
    level = series.split(", ")[0]
    return (LEVELS.index(level) if level in LEVELS else len(LEVELS), series)


def bar_data(summary: list[dict], mode: str) -> list[Bar]:
    """The bars of one mode: per controller one bar per internal-model level (and mu).

    Parameters
    ----------
    summary : list of dict
        Entries of :func:`forceinv.bench.sweep.summarize` (one per controller,
        internal model, mode and assumed mu).
    mode : str
        ``"default"`` or ``"faithful"``: the entries drawn.

    Returns
    -------
    list of Bar
        Grouped by controller, the controllers best first (by their best
        bar: fewest diverged and failed runs, then the lowest mean), the
        bars of a controller in order of model fidelity.  A controller
        without an internal model has one bar with an empty ``series``.
    """
    bars: dict[str, list[Bar]] = {}
    for entry in summary:
        if entry["mode"] != mode:
            continue
        bars.setdefault(entry["controller"], []).append(Bar(
            controller=entry["controller"], series=_series(entry),
            mean_rms_cte=finite_or_nan(entry.get("mean_rms_cte")), n_runs=int(entry["n_runs"]),
            n_diverged=int(entry["n_diverged"]), n_failed=int(entry["n_failed"])))

    def best(group: list[Bar]) -> tuple:
        return min((b.n_diverged + b.n_failed, math.isnan(b.mean_rms_cte),
                    0.0 if math.isnan(b.mean_rms_cte) else b.mean_rms_cte) for b in group)

    ordered = sorted(bars.values(), key=lambda group: (best(group), group[0].controller))
    return [bar for group in ordered
            for bar in sorted(group, key=lambda b: _series_order(b.series))]


def cell_label(row: dict) -> str:
    """The heat map's column of a row: the circuit, or ``path @ speed``."""
    if is_circuit_path(row["path"]):
        return circuit_label(row["path"])
    return f"{row['path']} @ {float(row['speed']):g} m/s"


def row_status(row: dict) -> str:
    """``"diverged"``, ``"failed"`` (stopped or raised before the end) or ``"ok"``."""
    if row.get("diverged"):
        return "diverged"
    return "ok" if row.get("completed", True) else "failed"


@dataclass
class HeatMap:
    """RMS CTE per group (row) and cell (column); ``status`` is ``"ok"``, ``"diverged"``,
    ``"failed"`` or ``""`` (no run), ``infeasible`` the reason a cell's demand is out of
    reach (empty when it is not)."""

    groups: list[str]
    cells: list[str]
    values: np.ndarray
    status: np.ndarray
    infeasible: np.ndarray


def heat_map_data(rows: list[dict], summary: list[dict], mode: str | None = None) -> HeatMap:
    """The groups x cells grid of RMS CTE, groups ordered as :func:`ranking` orders them.

    Parameters
    ----------
    rows : list of dict
        The rows of ``metrics.csv``.
    summary : list of dict
        Their :func:`forceinv.bench.sweep.summarize` entries (the row order).
    mode : str or None, default None
        Only the rows and groups of this mode (None: all, each group's label
        naming its mode where there are several).

    Returns
    -------
    HeatMap
        A diverged or failed cell keeps NaN as its value and says so in
        ``status``; a cell with several runs shows the last one.
    """
    if mode is not None:
        rows = [r for r in rows if r["mode"] == mode]
        summary = [e for e in summary if e["mode"] == mode]
    with_mode = len({r["mode"] for r in rows}) > 1
    groups = [group_label(e, with_mode=with_mode) for e in ranking(summary)]
    seen = {}
    for row in rows:
        key = (0 if is_circuit_path(row["path"]) else 1, row["path"], float(row["speed"]))
        seen.setdefault(key, cell_label(row))
    cells = [seen[key] for key in sorted(seen)]
    values = np.full((len(groups), len(cells)), np.nan)
    status = np.full((len(groups), len(cells)), "", dtype=object)
    infeasible = np.full((len(groups), len(cells)), "", dtype=object)
    index = {g: i for i, g in enumerate(groups)}
    column = {c: j for j, c in enumerate(cells)}
    for row in rows:
        i = index.get(group_label(row, with_mode=with_mode))
        if i is None:
            continue
        j = column[cell_label(row)]
        status[i, j] = row_status(row)
        values[i, j] = finite_or_nan(row.get("rms_cte")) if status[i, j] == "ok" else np.nan
        infeasible[i, j] = str(row.get("infeasible") or "")
    return HeatMap(groups, cells, values, status, infeasible)


@dataclass
class KeptRun:
    """A kept trajectory joined to its metrics row (``row`` is None when no row names it)."""

    file: FilePath
    label: str
    data: np.ndarray
    row: dict | None
    rms_cte: float
    status: str


@dataclass
class Reference:
    """The kept runs on one reference path, and that path (None where it cannot be rebuilt;
    ``note`` says why)."""

    name: str
    runs: list[KeptRun] = field(default_factory=list)
    path: object = None
    tracked: object = None
    """The path the front end prepared for default mode (None in faithful mode or when it
    leaves the reference as it is)."""
    note: str = ""

    def best(self, count: int) -> list[KeptRun]:
        """The best runs of the ``count`` best controllers, one run per controller (its best
        internal model): completed, non-diverged runs first, then the lowest RMS CTE."""
        def key(run):
            return (run.status != "ok", math.isnan(run.rms_cte),
                    0.0 if math.isnan(run.rms_cte) else run.rms_cte, run.label)
        chosen: dict[str, KeptRun] = {}
        for run in sorted(self.runs, key=key):
            controller = run.row["controller"] if run.row else run.label
            chosen.setdefault(controller, run)
        return list(chosen.values())[:count]


def _spec(row: dict) -> RunSpec | None:
    """The spec a row was run from (its ``run_id``), or None for a row from another version."""
    try:
        fields = json.loads(row["run_id"])
        fields["options"] = tuple(tuple(o) if isinstance(o, list) else o
                                  for o in fields.get("options", ()))
        return RunSpec(**fields)
    except (KeyError, TypeError, ValueError, ForceinvError):
        return None


def read_trajectory(file: FilePath, skipped: list[str]):
    """A kept trajectory's columns, or None (its name added to ``skipped``) when the file
    is empty, cut short or not a trajectory CSV."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = np.genfromtxt(file, delimiter=",", names=True)
        if data.size < 2 or not {"x", "y", "time", "cte"} <= set(data.dtype.names or ()):
            raise ValueError("no trajectory rows")
    except (OSError, ValueError, IndexError, TypeError) as exc:
        skipped.append(f"{file.relative_to(file.parents[1])} ({exc})")
        return None
    return data


def _reference_paths(spec: RunSpec, front_end: bool):
    """(original, tracked or None, note): the reference as named and as the front end
    prepared it for default mode."""
    from forceinv.planning import FrontEnd

    try:
        original = build_path(spec.path, spec.speed, spec.distance)
    except (ForceinvError, OSError, ValueError) as exc:
        return None, None, f"reference {spec.path!r} not drawn ({exc})"
    if not front_end:
        return original, None, ""
    try:
        vehicle = resolve_vehicle(spec.preset)
        tracked = FrontEnd(vehicle, enabled=True).prepare(
            original, start_speed=spec.start_speed).tracked
    except (ForceinvError, OSError, ValueError) as exc:
        return original, None, f"the front end's tracked path not drawn ({exc})"
    changed = tracked.x.size != original.x.size or not (
        np.allclose(tracked.x, original.x) and np.allclose(tracked.y, original.y))
    return original, tracked if changed else None, ""


def kept_runs(folder, rows: list[dict], skipped: list[str], *,
              unmatched: bool = True) -> list[Reference]:
    """The readable trajectories under ``folder/trajectories``, grouped per reference.

    With both modes in ``rows``, each mode's runs on a path form their own
    reference.  A file is matched to the row whose spec names it (``row`` None for a file
    no row names: it is shown under its folder's name, ranked by the RMS of
    its own CTE column); unreadable files, and the files of kept runs that are
    not there, are added to ``skipped``.

    Parameters
    ----------
    folder : path-like
        The results folder.
    rows : list of dict
        Its ``metrics.csv`` rows.
    skipped : list of str
        Gets one ``"file (reason)"`` entry per file that cannot be read or is missing.
    unmatched : bool, default True
        Show the files no row names; False skips them into ``skipped`` (while
        a sweep runs, such a file is a finished run whose row is not yet in).

    Returns
    -------
    list of Reference
        In order of their first row in ``rows``, then the unmatched groups.
    """
    root = FilePath(folder) / "trajectories"
    with_mode = len({r["mode"] for r in rows}) > 1

    def reference_name(row: dict) -> str:  # with both modes, one reference per mode
        return cell_label(row) + (f", {row['mode']} mode" if with_mode else "")
    owners: dict[FilePath, tuple[RunSpec, dict]] = {}
    for row in rows:
        spec = _spec(row)
        if spec is not None and keep_trajectory(spec) and not is_error_row(row):
            owners[trajectory_file(spec, FilePath(folder)).resolve()] = (spec, row)
    for file in owners:
        if not file.is_file():
            skipped.append(f"{file.relative_to(root.resolve())} (missing)")
    references: dict[str, Reference] = {}
    specs: dict[str, RunSpec] = {}
    for spec, row in owners.values():
        name = reference_name(row)
        references.setdefault(name, Reference(name))
        specs.setdefault(name, spec)
    # the ellipse at the top level (its name since the first sweeps), the other references in
    # a folder each, circuit laps under circuits/
    references_folders = sorted(p for p in root.glob("*") if p.is_dir() and p.name != "circuits")
    files = (sorted(root.glob("*.csv"))
             + [f for folder in references_folders for f in sorted(folder.glob("*.csv"))]
             + sorted(root.glob("circuits/*/*.csv")))
    for file in files:
        data = read_trajectory(file, skipped)
        if data is None:
            continue
        spec, row = owners.get(file.resolve(), (None, None))
        if row is None and not unmatched:
            skipped.append(f"{file.relative_to(root)} (no row in metrics.csv yet)")
            continue
        if row is None:
            name = ("unmatched: " + (file.parent.name if file.parent != root else "trajectories"))
            run = KeptRun(file, file.stem.replace("__", " / "), data, None,
                          float(np.sqrt(np.mean(data["cte"] ** 2))), "ok")
        else:
            name = reference_name(row)
            run = KeptRun(file, group_label(row), data, row,
                          finite_or_nan(row.get("rms_cte")), row_status(row))
        references.setdefault(name, Reference(name)).runs.append(run)
    kept = [ref for ref in references.values() if ref.runs]
    for ref in kept:
        if ref.name in specs:
            front_end = any(run.row and run.row["mode"] == "default" for run in ref.runs)
            ref.path, ref.tracked, ref.note = _reference_paths(specs[ref.name], front_end)
    return kept
