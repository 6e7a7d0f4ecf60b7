"""Sweeps: many independent runs on a local process pool, saved as they finish.

No finished result is ever lost:

* each finished run is appended to ``DIR/metrics.csv`` at once (flushed and
  synced), so an interrupted sweep loses at most the runs in flight;
* ``resume=True`` skips the runs whose ``run_id`` is already there, retries
  the runs recorded as errors, and keeps the rows of runs outside the
  current grid (a note says how many);
* every other file (the rewritten ``metrics.csv``, ``summary.json``,
  ``table.md``, ``command.txt``, trajectories) is written atomically
  (:mod:`forceinv.files`): complete or absent, never truncated;
* the sweep holds a lock on ``DIR`` (:func:`folder_lock`): a second sweep on
  the same folder fails at once naming the first one's PID;
* an environment failure while saving (a full disk, a permission), SIGTERM
  or Ctrl-C stops the sweep with a :class:`~forceinv.errors.SweepError`
  (its workers stopped) instead of being recorded as a run's result; pool
  workers also exit by themselves when the sweep that started them dies.

When the sweep completes ``metrics.csv`` is rewritten in spec order (the grid's
rows, then any kept from outside it), so a resumed sweep ends with the same
rows as an uninterrupted one (all but the wall-clock columns
``step_time_us_*`` and ``solve_time_us_*``, which are measurements of the
machine, not results of the run).  A ``metrics.csv`` written before a column of
:data:`LATER_COLUMNS` existed resumes as it is: its rows read NaN there.
``summary.json`` and ``table.md`` aggregate per controller / internal model /
mode / assumed mu, counting diverged and failed runs instead of averaging them.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path as FilePath

from forceinv import params as parameters
from forceinv.bench.circuits_table import circuit_label, is_circuit_path
from forceinv.bench.experiment import RunSpec, build_path, execute, make_controller
from forceinv.bench.folder_lock import LOCK_NAME, folder_lock
from forceinv.bench.metrics import METRIC_COLUMNS
from forceinv.bench.metrics_file import (
    CSV_COLUMNS,
    EXTRA_COLUMNS,
    LATER_COLUMNS,
    csv_fields,
    read_metrics,
    write_metrics,
)
from forceinv.bench.sweep_pool import PARENT_POLL, Stopped, stop_on_signals, terminate, worker_init
from forceinv.bench.sweep_summary import (
    GROUP_KEYS,
    MEAN_KEYS,
    markdown_table,
    summarize,
    write_summary,
)
from forceinv.errors import OptionError, SweepError
from forceinv.files import atomic_write_text
from forceinv.paths import generators
from forceinv.progress import Progress, is_quiet

KEPT_SPEED = 7.0
"""The grid speed whose trajectories a sweep keeps for its report (thesis Table 11's)."""


def keep_trajectory(spec: RunSpec) -> bool:
    """Trajectories kept for the report: every sec. 8.1 reference at ``KEPT_SPEED`` (the
    report's paths driven, per reference) and every circuit lap (the lap plots with their
    speed profiles)."""
    return ((spec.path in generators.names() and spec.speed == KEPT_SPEED)
            or is_circuit_path(spec.path))


def trajectory_file(spec: RunSpec, folder: FilePath) -> FilePath:
    """Where a sweep keeps the trajectory of ``spec`` (see :func:`keep_trajectory`).

    Parameters
    ----------
    spec : RunSpec
        The run.
    folder : pathlib.Path
        The sweep's output folder.

    Returns
    -------
    pathlib.Path
        ``folder/trajectories/NAME.csv`` for the ellipse (its name since the first
        sweeps), ``folder/trajectories/PATH/NAME.csv`` for the other references and
        ``folder/trajectories/circuits/CIRCUIT/NAME.csv`` for circuit laps.
    """
    parts = [spec.controller, spec.internal_model or "geometric", spec.mode,
             "" if spec.mu_assumed is None else f"mu{spec.mu_assumed:g}"]
    if is_circuit_path(spec.path):  # one lap per circuit: the circuit names its own sub-folder
        name = "__".join(p for p in parts if p)
        return folder / "trajectories" / "circuits" / circuit_label(spec.path) / f"{name}.csv"
    name = "__".join(parts).rstrip("_")
    if spec.path == "ellipse":  # the name it always had (folders written before keep it)
        return folder / "trajectories" / f"{name}.csv"
    return folder / "trajectories" / spec.path / f"{name}.csv"


def _started_from_the_command_line() -> bool:
    """True when this process is the ``forceinv`` command (or ``python -m forceinv.cli``)."""
    program = FilePath(sys.argv[0]) if sys.argv and sys.argv[0] else FilePath("")
    return program.name == "forceinv" or program.parts[-2:] == ("forceinv", "cli.py")


def is_error_row(row: dict) -> bool:
    """True for the row of a run that raised (``stop_reason`` "error: ..."): it is retried
    on resume and counted as failed in summaries."""
    return str(row.get("stop_reason", "")).startswith("error:")


def _run_one(spec: RunSpec, out_dir: str | None = None) -> dict:
    """Run one spec; a run that raises becomes an ``error:`` row.

    Writing its trajectory is not part of the run: an OSError there (a full
    disk, a permission) propagates, so the sweep stops instead of recording
    an environment failure as the run's result.
    """
    try:
        row, trajectory, _ = execute(spec)
    except Exception as exc:  # the run's own failure is a result: recorded and counted
        row = {name: math.nan for name in METRIC_COLUMNS}
        row.update(spec.labels())
        row.update(
            {
                "diverged": False,
                "completed": False,
                "stop_reason": f"error: {type(exc).__name__}: {exc}",
                "plant": spec.plant,
                "preset": spec.preset,
                "seed": spec.seed,
                "infeasible": "",
            }
        )
        trajectory = None
    if trajectory is not None and out_dir is not None and keep_trajectory(spec):
        trajectory.downsampled(5).to_csv(trajectory_file(spec, FilePath(out_dir)))
    row["run_id"] = spec.run_id()
    return row


def validate(specs: list[RunSpec]) -> None:
    """Catch configuration mistakes before any run starts (one clear error)."""
    if not specs:
        raise OptionError("the sweep has no runs (check the filters)")
    checked = set()
    for spec in specs:
        key = (
            spec.controller,
            spec.internal_model,
            spec.preset,
            spec.path,
            spec.options,
            spec.distance,
        )
        if key in checked:
            continue
        checked.add(key)
        vehicle = parameters.resolve(spec.preset)
        make_controller(spec, vehicle)
        build_path(spec.path, spec.speed, spec.distance)


def _unique(specs: list[RunSpec]) -> list[RunSpec]:
    seen, unique = set(), []
    for spec in specs:
        if spec.run_id() not in seen:
            seen.add(spec.run_id())
            unique.append(spec)
    return unique


def run_sweep(
    specs: list[RunSpec],
    out_dir,
    *,
    workers: int | None = None,
    resume: bool = False,
    progress: bool = True,
    label: str = "sweep",
) -> list[dict]:
    """Run every spec (skipping finished ones with ``resume``); returns rows in spec order.

    Parameters
    ----------
    specs : list of RunSpec
        The runs; a repeated spec runs once.
    out_dir : str or pathlib.Path
        The output folder: ``metrics.csv`` (a row appended and flushed as each
        run finishes), ``summary.json``, ``table.md``, ``command.txt`` and the
        kept trajectories.  The sweep holds a lock on it while it runs.
    workers : int or None, default None
        Processes (None: every core; more than the cores are capped, with a note).
    resume : bool, default False
        Continue in a folder that already holds ``metrics.csv``: finished runs
        are skipped, runs recorded as errors are retried, and rows of runs
        outside this grid are kept (and counted in a note).
    progress : bool, default True
        Report on stderr: a :class:`~forceinv.progress.Progress` line (runs
        done / total with rate and ETA; resumed runs count as done) and a
        result line per finished run (silenced by
        :func:`forceinv.progress.set_quiet`, as the progress is).
    label : str, default "sweep"
        What the progress line calls the sweep.

    Returns
    -------
    list of dict
        One row per unique spec, in spec order.

    Raises
    ------
    OptionError
        A configuration mistake (before any run), or ``metrics.csv`` exists
        without ``resume``.
    SweepError
        The folder is held by another sweep, a signal stopped the sweep, or an
        environment failure (OSError: full disk, permission) happened while
        saving results; every run finished before stays in ``metrics.csv``.
    """
    specs = _unique(list(specs))
    validate(specs)
    out = FilePath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    metrics_file = out / "metrics.csv"
    with folder_lock(out):
        return _run_locked(specs, out, metrics_file, workers, resume, progress, label)


def _result_line(row: dict) -> str:
    """One finished run's result for the log (its count and the timing are on the progress
    line)."""
    status = "DIVERGED" if row["diverged"] else row["stop_reason"]
    mu = row.get("mu_assumed")
    mu_text = f" mu={mu:g}" if isinstance(mu, float) and math.isfinite(mu) else ""
    return (f"{row['controller']:<30} {row['internal_model'] or '-':<20} {row['path']:<8} "
            f"{row['speed']:>4} {row['mode']:<8}{mu_text} rms_cte={row['rms_cte']:.3f} {status}")


def _write_line(text: str) -> None:
    """A line on stderr above a terminal progress bar (``tqdm.write`` keeps the bar whole)."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        print(text, file=sys.stderr, flush=True)
    else:
        tqdm.write(text, file=sys.stderr)


def _run_locked(specs, out, metrics_file, workers, resume, progress, label) -> list[dict]:
    existing: list[dict] = []
    if metrics_file.exists():
        if not resume:
            raise OptionError(
                f"{metrics_file} already exists: pass --resume to continue that sweep "
                "or choose another --out"
            )
        existing = read_metrics(metrics_file, skip_partial=True)
        write_metrics(metrics_file, existing)  # drop a cut-off last line, keep every row
    atomic_write_text(out / "command.txt", "forceinv " + " ".join(sys.argv[1:]) + "\n"
                      if _started_from_the_command_line()
                      else "run_sweep(...) from Python\n")
    done = {row["run_id"]: row for row in existing if not is_error_row(row)}
    grid = {spec.run_id() for spec in specs}
    outside = list({row["run_id"]: row for row in existing if row["run_id"] not in grid}.values())
    if outside and progress:
        print(f"note: {metrics_file} also holds {len(outside)} rows of runs outside this grid; "
              "they are kept", file=sys.stderr)
    todo = [spec for spec in specs if spec.run_id() not in done]
    cores = os.cpu_count() or 1
    if workers is not None and workers > cores:
        if progress:
            print(f"note: --workers {workers} capped to os.cpu_count() = {cores}",
                  file=sys.stderr)
        workers = cores
    workers = max(1, min(workers or cores, len(todo) or 1))
    new_file = not metrics_file.exists()
    bar = (Progress(len(specs), label, unit="run", initial=len(specs) - len(todo))
           if progress and todo else None)
    with open(metrics_file, "a", newline="") as handle, stop_on_signals(), \
            contextlib.ExitStack() as closing:
        if bar is not None:
            closing.callback(bar.close)
        writer = csv.writer(handle)
        if new_file:
            writer.writerow(CSV_COLUMNS)
            handle.flush()

        def record(row: dict) -> None:
            writer.writerow(csv_fields(row))
            handle.flush()
            os.fsync(handle.fileno())
            done[row["run_id"]] = row
            if bar is not None:
                if not is_quiet():
                    _write_line(_result_line(row))
                bar.update(1)

        def stopped(why: str) -> SweepError:
            finished = sum(1 for spec in specs if spec.run_id() in done)
            return SweepError(f"sweep stopped ({why}); the {finished} finished runs of this grid "
                              f"are in {metrics_file}: continue with --resume")

        try:
            if workers == 1:
                for spec in todo:
                    record(_run_one(spec, str(out)))
            else:
                pool = ProcessPoolExecutor(max_workers=workers, initializer=worker_init)
                try:
                    futures = [pool.submit(_run_one, spec, str(out)) for spec in todo]
                    for future in as_completed(futures):
                        record(future.result())
                except BaseException:
                    terminate(pool)
                    raise
                pool.shutdown()
        except Stopped as signal_name:
            raise stopped(f"{signal_name}") from None
        except BrokenProcessPool:
            raise stopped("a worker process died (killed, or out of memory)") from None
        except OSError as exc:
            raise stopped(f"an environment failure while saving results, not a run result: "
                          f"{exc}") from None
    rows = [done[spec.run_id()] for spec in specs]
    write_metrics(metrics_file, rows + outside)
    write_summary(rows, out)
    return rows


__all__ = ["CSV_COLUMNS", "EXTRA_COLUMNS", "GROUP_KEYS", "KEPT_SPEED", "LATER_COLUMNS", "LOCK_NAME",
           "MEAN_KEYS", "PARENT_POLL", "folder_lock", "is_error_row", "keep_trajectory",
           "markdown_table", "read_metrics", "run_sweep", "summarize", "trajectory_file",
           "validate", "write_summary"]
