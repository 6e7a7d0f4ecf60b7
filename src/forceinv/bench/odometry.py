"""`forceinv bench odometry`: every odometry method on every session (thesis Table 16 layout).

Sessions are the synthetic MuJoCo ones of :mod:`forceinv.odometry.sessions`
(driven once and cached as ``OUT/sessions/<name>.npz``; ``--quick``: four
shorter ones), or the recorded ones in ``--sessions DIR`` (``*.npz`` in that
layout, or ``<name>_scans.csv`` with ``<name>_truth.csv``: see
:func:`forceinv.odometry.sessions.load_csv_session`; hardware recordings ``*.mcap`` and
the thesis' ``lidar_stream_log<TS>.csv`` with ``Telemetry_<TS>.csv``, whose truth is a
motion capture body (``--body-id``) carrying the LiDAR at ``--lidar-offset``: see
:mod:`forceinv.odometry.recorded`).

Each method runs on each session from the first scan (pose = identity); the
metrics are those of App. C.2.4 (:func:`forceinv.odometry.evaluate`): ATE
after SE(2) alignment, RTE, HDG, and the drift (final error over distance).
``update`` is timed per scan with the process pinned to one CPU: the table
gives the median CPU time of the calling thread (``median_ms``; it does not
grow when other processes share the core), ``metrics.csv`` also the median
wall-clock time (``wall_ms``).  The anchors are run with one thread.
A method that raises on a session is a ``failed`` row with the reason; one
whose package is missing is ``skipped`` with the reason.
Wins: the sessions on which a method has the lowest ATE.

A method may carry settings: ``svd_icp[metric=line,map_keyframes=8]`` runs
``svd_icp`` with those settings under that label.  The default list is every
method of :data:`~forceinv.odometry.METHODS` with its defaults plus
:data:`VARIANTS`.

Writes ``OUT/metrics.csv`` (one row per session and method),
``OUT/summary.json`` (the table, the goals, the rows), ``OUT/table.md`` and
``OUT/figures/<session>.png`` (XY, ATE over time, heading error over time).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from forceinv.errors import ForceinvError, OptionError
from forceinv.files import atomic_write, atomic_write_text

COLUMNS = ("session", "method", "status", "reason", "ate", "rte", "hdg_deg", "drift",
           "distance", "frames", "median_ms", "p90_ms", "wall_ms", "deskews", "degenerate")
VARIANTS = ("svd_icp[metric=line]",)
"""Labelled settings the default run adds: SVD-ICP's loop with point-to-line steps."""
REAL_TIME_MS = 5.0
"""[ms] Median time per scan under which a method counts as real-time (issue 16's goal)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from forceinv.odometry import METHODS

    parser.add_argument("--quick", action="store_true",
                        help="four short sessions (a smoke run that finishes in minutes)")
    parser.add_argument("--methods", default=",".join((*METHODS, *VARIANTS)),
                        help="comma-separated methods, each optionally with settings "
                             "(name[key=value,...]); default: all, plus "
                             f"{', '.join(VARIANTS)}")
    parser.add_argument("--sessions", type=Path, default=None, metavar="DIR",
                        help="recorded sessions (*.npz, <name>_scans.csv + <name>_truth.csv, "
                             "*.mcap, lidar_stream_log<TS>.csv + Telemetry_<TS>.csv) "
                             "instead of the synthetic ones")
    parser.add_argument("--body-id", type=int, default=None,
                        help="motion capture rigid body of the recorded sessions' ground truth "
                             "(default: the first one seen)")
    parser.add_argument("--lidar-offset", default=None, metavar="X,Y,YAW_DEG",
                        help="the LiDAR's mount on that rigid body: x, y [m] and yaw [deg] "
                             "(default: the MCAP session's lidar_mount metadata, else 0,0,0)")
    parser.add_argument("--no-beam-offsets", action="store_true",
                        help="drop the MCAP scans' beam offsets (revolutions taken at one "
                             "instant, as the twin's LD08: nothing to de-skew)")
    parser.add_argument("--names", default=None,
                        help="comma-separated synthetic session names (default: all, or the "
                             "quick ones)")
    parser.add_argument("--no-figures", action="store_true", help="skip the per-session figures")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="output folder (sessions are cached in DIR/sessions)")


def _value(text: str):
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip()


def parse_methods(text: str) -> list[tuple[str, str, dict]]:
    """``"a,b[k=v,k2=v2]"`` -> [(label, name, settings)], labels as written.

    Raises
    ------
    OptionError
        For an empty list, unbalanced brackets or a setting without ``=``.
    """
    entries, depth, current = [], 0, ""
    for char in text:
        depth += {"[": 1, "]": -1}.get(char, 0)
        if depth < 0 or depth > 1:
            raise OptionError(f"unbalanced brackets in --methods {text!r}")
        if char == "," and depth == 0:
            entries.append(current)
            current = ""
        else:
            current += char
    if depth:
        raise OptionError(f"unbalanced brackets in --methods {text!r}")
    entries.append(current)
    methods = []
    for entry in (e.strip() for e in entries):
        if not entry:
            continue
        name, _, rest = entry.partition("[")
        settings = {}
        if rest:
            for item in rest.rstrip("]").split(","):
                key, equals, value = item.partition("=")
                if not equals or not key.strip():
                    raise OptionError(f"invalid setting {item!r} in {entry!r}: expected key=value")
                settings[key.strip()] = _value(value)
        methods.append((entry, name.strip(), settings))
    if not methods:
        raise OptionError("the list of methods is empty")
    return methods


def _names(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise OptionError("the list of names is empty")
    return names


def synthetic_sessions(out: Path, quick: bool, names=None, progress=None) -> list:
    """The synthetic sessions, generated or read from ``out/sessions`` (rebuilt when stale)."""
    from dataclasses import asdict

    from forceinv.odometry import sessions as sessions_module

    result = []
    for spec in sessions_module.session_specs(quick, names):
        file = out / "sessions" / f"{spec.name}{'_quick' if quick else ''}.npz"
        session = None
        if file.exists():
            try:
                session = sessions_module.load_session(file)
            except ForceinvError:
                session = None
            if session is not None and (session.meta or {}).get("spec") != asdict(spec):
                session = None
        if session is None:
            session = sessions_module.generate(spec)
            sessions_module.save_session(session, file)
        result.append(session)
        if progress is not None:
            progress.update(1, note=f"session {spec.name}")
    return result


def run_method(method: str, session, settings=None, label: str | None = None
               ) -> tuple[dict, object]:
    """One method on one session: the metrics row and the estimate (None when it did not run)."""
    import forceinv.odometry as odometry
    from forceinv.odometry import PoseTrajectory, evaluate, se2

    row = {"session": session.name, "method": label or method, "status": "ok", "reason": "",
           "degenerate": bool(session.degenerate)}
    try:
        algorithm = odometry.make(method, **(settings or {}))
    except OptionError as error:
        row.update(status="skipped", reason=str(error))
        return row, None
    row["deskews"] = bool(getattr(algorithm, "deskews", False))
    times = np.empty(len(session.scans))
    wall = np.empty(len(session.scans))
    poses = np.zeros((len(session.scans), 3))
    pose = np.zeros(3)
    try:
        for k, scan in enumerate(session.scans):
            started, cpu = time.perf_counter(), time.thread_time()
            increment = algorithm.update(scan)
            times[k] = time.thread_time() - cpu
            wall[k] = time.perf_counter() - started
            increment = np.asarray(increment, float)
            if increment.shape != (3,) or not np.all(np.isfinite(increment)):
                raise FloatingPointError(f"scan {k}: increment {increment!r} is not 3 finite "
                                         "numbers")
            if k:
                pose = se2.compose(pose, increment)
            poses[k] = pose
        trajectory = PoseTrajectory.from_poses([s.time for s in session.scans], poses)
        metrics = evaluate(trajectory, session.truth)
    except Exception as error:  # a method's failure is a result, never a dropped row
        row.update(status="failed", reason=f"{type(error).__name__}: {error}")
        return row, None
    row.update(metrics.as_dict())
    later = slice(1, None) if len(times) > 1 else slice(None)  # the first scan only stores
    row["median_ms"] = 1e3 * float(np.median(times[later]))
    row["p90_ms"] = 1e3 * float(np.percentile(times[later], 90))
    row["wall_ms"] = 1e3 * float(np.median(wall[later]))
    return row, metrics


def table(rows: list[dict], methods: list[str]) -> list[dict]:
    """Table 16: per method the mean ATE, RTE, HDG over its sessions, wins, drift and runtime."""
    ok = [r for r in rows if r["status"] == "ok"]
    sessions = sorted({r["session"] for r in rows})
    wins = dict.fromkeys(methods, 0)
    for name in sessions:
        candidates = [r for r in ok if r["session"] == name]
        if candidates:
            wins[min(candidates, key=lambda r: r["ate"])["method"]] += 1
    lines = []
    for method in methods:
        mine = [r for r in ok if r["method"] == method]
        structured = [r for r in mine if not r["degenerate"]]
        status = [r for r in rows if r["method"] == method]

        def mean(key, items):
            return float(np.mean([r[key] for r in items])) if items else math.nan

        lines.append({
            "method": method, "ate": mean("ate", mine), "rte": mean("rte", mine),
            "hdg_deg": mean("hdg_deg", mine), "wins": wins[method],
            "drift_structured": mean("drift", structured),
            "max_drift_structured": max((r["drift"] for r in structured), default=math.nan),
            "ate_structured": mean("ate", structured),
            "median_ms": (float(np.median([r["median_ms"] for r in mine])) if mine
                          else math.nan),
            "ok": len(mine), "failed": sum(r["status"] == "failed" for r in status),
            "skipped": sum(r["status"] == "skipped" for r in status),
            "deskews": next((r.get("deskews") for r in status if "deskews" in r), None),
            "reasons": sorted({r["reason"] for r in status if r["reason"]}),
        })
    return lines


def _fmt(value, digits: int) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else (
        f"{value:.{digits}f}")


def table_text(lines: list[dict], markdown: bool = False) -> str:
    """The table as aligned text (or a markdown table)."""
    header = ["Algorithm", "ATE (m)", "RTE (m)", "HDG (deg)", "Wins", "drift (%)",
              "CPU ms/scan", "de-skews", "ok/failed/skipped"]
    body = [[line["method"], _fmt(line["ate"], 3), _fmt(line["rte"], 3),
             _fmt(line["hdg_deg"], 1), str(line["wins"]),
             _fmt(100 * line["drift_structured"], 2), _fmt(line["median_ms"], 2),
             {True: "yes", False: "no", None: "-"}[line["deskews"]],
             f"{line['ok']}/{line['failed']}/{line['skipped']}"] for line in lines]
    if markdown:
        out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        out += ["| " + " | ".join(row) + " |" for row in body]
        return "\n".join(out) + "\n"
    widths = [max(len(r[i]) for r in [header, *body]) for i in range(len(header))]
    return "\n".join("  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                               for i, (c, w) in enumerate(zip(r, widths, strict=True)))
                     for r in [header, *body]) + "\n"


def goals(lines: list[dict]) -> dict:
    """The issue's goals, measured: best ATE vs KISS-ICP's, drift, the real-time methods."""
    ran = [line for line in lines if line["ok"] and not math.isnan(line["ate"])]
    ours = [line for line in ran
            if line["method"].partition("[")[0] not in ("kiss_icp", "small_gicp")]
    best = min(ours, key=lambda line: line["ate"], default=None)
    kiss = next((line for line in ran if line["method"] == "kiss_icp"), None)  # its defaults
    return {
        "best_method": best and best["method"], "best_ate": best and best["ate"],
        "kiss_icp_ate": kiss and kiss["ate"],
        "best_at_or_below_kiss_icp": (None if best is None or kiss is None
                                      else bool(best["ate"] <= kiss["ate"])),
        "drift_structured_percent": {line["method"]: 100 * line["drift_structured"]
                                     for line in ran},
        "drift_goal_percent": 1.0,
        "real_time_methods": [line["method"] for line in ran
                              if line["median_ms"] <= REAL_TIME_MS],
        "real_time_ms": REAL_TIME_MS,
    }


def figure(session, results: dict, file: Path, command: str) -> None:
    """Three panels: XY (aligned estimates over the truth), ATE over time, heading error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (xy, ate, hdg) = plt.subplots(1, 3, figsize=(15, 4.6))
    for line in session.boundaries:
        closed = np.vstack((line, line[:1]))
        xy.plot(closed[:, 0], closed[:, 1], color="0.7", lw=0.8)
    truth = next(iter(results.values())).truth if results else None
    if truth is not None:
        xy.plot(truth[:, 0], truth[:, 1], color="k", lw=2.0, label="ground truth")
    for method, metrics in results.items():
        t = metrics.times - metrics.times[0]
        xy.plot(metrics.aligned[:, 0], metrics.aligned[:, 1], lw=1.0, label=method)
        ate.plot(t, metrics.position_error, lw=1.0, label=method)
        hdg.plot(t, np.degrees(metrics.heading_error), lw=1.0, label=method)
    xy.set(xlabel="x [m]", ylabel="y [m]", title=f"{session.name}: XY (SE(2)-aligned)")
    if truth is not None:  # the walls of a whole circuit would dwarf the drive
        low, high = truth[:, :2].min(axis=0) - 2.0, truth[:, :2].max(axis=0) + 2.0
        xy.set_xlim(low[0], high[0])
        xy.set_ylim(low[1], high[1])
    xy.set_aspect("equal", adjustable="box")
    ate.set(xlabel="time [s]", ylabel="position error [m]", title="ATE over time")
    hdg.set(xlabel="time [s]", ylabel="heading error [deg]",
            title="heading error (zeroed at frame 0)")
    for axis in (xy, ate, hdg):
        axis.grid(True, alpha=0.3)
    ate.legend(fontsize=7, loc="upper left")
    fig.suptitle(command, fontsize=8, y=0.01, va="bottom")
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    file.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(file, "wb") as handle:
        fig.savefig(handle, format="png", dpi=110)
    plt.close(fig)


def _pin_one_cpu():
    if not hasattr(os, "sched_setaffinity"):
        return None
    previous = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(previous)})
    return previous


def run_benchmark(methods: list, out: Path, *, quick: bool = False, session_dir=None,
                  names=None, figures: bool = True, command: str = "forceinv bench odometry",
                  body_id: int | None = None, lidar_mount=None, beam_offsets: bool = True
                  ) -> dict:
    """Run ``methods`` on the sessions and write the outputs (module docstring); the summary.

    ``methods``: names, or (label, name, settings) tuples as :func:`parse_methods` gives.
    ``body_id``, ``lidar_mount`` (x [m], y [m], yaw [rad]) and ``beam_offsets`` are passed
    to :func:`forceinv.odometry.sessions.load_sessions` for recorded sessions.
    """
    from forceinv.odometry import METHODS
    from forceinv.odometry import sessions as sessions_module
    from forceinv.progress import Progress

    specs = [m if isinstance(m, tuple) else (m, m, {}) for m in methods]
    unknown = [name for _, name, _ in specs if name not in METHODS]
    if unknown:
        raise OptionError(f"unknown odometry method {unknown[0]!r}; choose from "
                          f"{', '.join(METHODS)}")
    labels = [label for label, _, _ in specs]
    out.mkdir(parents=True, exist_ok=True)
    if session_dir is not None:
        sessions = sessions_module.load_sessions(session_dir, body_id=body_id,
                                                 mount=lidar_mount, beam_offsets=beam_offsets)
    else:
        count = len(sessions_module.session_specs(quick, names))
        with Progress(count, "odometry sessions", unit="session") as progress:
            sessions = synthetic_sessions(out, quick, names, progress)
    rows = []
    previous = _pin_one_cpu()
    try:
        with Progress(len(sessions) * len(specs), "bench odometry", unit="run") as progress:
            for session in sessions:
                results = {}
                for label, method, settings in specs:
                    row, metrics = run_method(method, session, settings, label)
                    rows.append(row)
                    if metrics is not None:
                        results[label] = metrics
                    progress.update(1, note=f"{session.name} {label} {row['status']}")
                if figures:
                    figure(session, results, out / "figures" / f"{session.name}.png", command)
    finally:
        if previous is not None:
            os.sched_setaffinity(0, previous)
    lines = table(rows, labels)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS, extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: row.get(k, "") for k in COLUMNS})
    atomic_write_text(out / "metrics.csv", buffer.getvalue())
    summary = {
        "command": command, "quick": quick,
        "sessions": [{"name": s.name, "scans": len(s.scans), "distance": s.distance,
                      "degenerate": bool(s.degenerate)} for s in sessions],
        "methods": labels, "table": lines, "goals": goals(lines), "rows": rows,
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))
    atomic_write_text(out / "table.md", f"`{command}`\n\n" + table_text(lines, markdown=True))
    return summary


def run(args) -> int:
    methods = parse_methods(args.methods)
    names = _names(args.names)
    parts = ["forceinv bench odometry"] + (["--quick"] if args.quick else [])
    if args.sessions is not None:
        parts.append(f"--sessions {args.sessions}")
    mount = None
    if args.lidar_offset is not None:
        from forceinv.odometry.recorded import parse_lidar_offset

        mount = parse_lidar_offset(args.lidar_offset)
    if ((args.body_id is not None or mount is not None or args.no_beam_offsets)
            and args.sessions is None):
        raise OptionError("--body-id, --lidar-offset and --no-beam-offsets apply to recorded "
                          "sessions: give --sessions DIR")
    if args.body_id is not None:
        parts.append(f"--body-id {args.body_id}")
    if mount is not None:
        parts.append(f"--lidar-offset {args.lidar_offset}")
    if args.no_beam_offsets:
        parts.append("--no-beam-offsets")
    if names:
        parts.append(f"--names {','.join(names)}")
    labels = ",".join(label for label, _, _ in methods)
    command = " ".join(parts + [f"--methods '{labels}'", f"--out {args.out}"])
    summary = run_benchmark(methods, args.out, quick=args.quick, session_dir=args.sessions,
                            names=names, figures=not args.no_figures, command=command,
                            body_id=args.body_id, lidar_mount=mount,
                            beam_offsets=not args.no_beam_offsets)
    print(f"LiDAR odometry, {len(summary['sessions'])} sessions (Table 16 layout; drift on the "
          "non-degenerate sessions; CPU ms/scan: median on one core)")
    print(table_text(summary["table"]), end="")
    g = summary["goals"]
    if g["best_method"] is not None:
        kiss = "-" if g["kiss_icp_ate"] is None else f"{g['kiss_icp_ate']:.3f} m"
        print(f"best ATE: {g['best_method']} {g['best_ate']:.3f} m; KISS-ICP: {kiss}")
    for line in summary["table"]:
        for reason in line["reasons"]:
            print(f"{line['method']}: {reason}")
    print(f"wrote {args.out / 'metrics.csv'}, {args.out / 'summary.json'}")
    return 0
