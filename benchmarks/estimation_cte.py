"""What driving from the EKF estimate costs in RMS CTE on the sec. 8.1 grid (never in tests).

Usage::

    python benchmarks/estimation_cte.py --estimator none --out est_none.csv
    python benchmarks/estimation_cte.py --estimator ekf --out est_ekf.csv
    python benchmarks/estimation_cte.py --estimator ekf --mocap-rate 0 --out est_imu.csv
    python benchmarks/estimation_cte.py --estimator ekf --mocap-rate 0 \
        --odometry 'svd_icp[metric=line]' --arena-width 3 --out est_lidar.csv
    python benchmarks/estimation_cte.py --table est_none.csv est_ekf.csv est_imu.csv est_lidar.csv

Each run is ``forceinv run --plant mujoco --controller CONTROLLER --path P
--speed V [--estimator ekf]`` for the 4 x 4 grid (ellipse, circle, figure8,
slalom at 4, 5.5, 7 and 8.5 m/s), one row per run appended to ``--out`` as it
finishes (a rerun skips the runs already there); ``--mocap-rate 0`` drops the
motion-capture fixes (IMUs and wheel speeds alone: dead reckoning); ``--odometry METHOD``
adds the LiDAR and feeds its odometry increments to the EKF, in walls ``--arena-width`` m
either side of the path (default 3 m with ``--odometry``).  ``--table`` prints the per-run
RMS CTE of each file side by side (the first file the reference), with the estimate's
position error and the divergences.
"""

from __future__ import annotations

import argparse
import csv
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from forceinv.bench.experiment import RunSpec, default_internal_model, resolve
from forceinv.bench.suites import PATHS, SPEEDS
from forceinv.estimation import EstimatingController, EstimatorSettings
from forceinv.progress import Progress

FIELDS = ("path", "speed", "estimator", "internal_model", "diverged", "completed", "rms_cte",
          "max_cte", "rms_speed_error", "est_rms_position", "est_rms_yaw_deg", "est_rms_v_x",
          "est_rms_v_y", "rejected")


def _rms(values) -> float:
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values ** 2))) if values.size else math.nan


def run_one(controller: str, path: str, speed: float, estimator: str, internal: str,
            settings: EstimatorSettings | None = None, **spec_options) -> dict:
    extra = {} if estimator == "none" else {"estimator": estimator}
    spec = RunSpec(controller, path, speed, internal_model=internal, plant="mujoco", **extra,
                   **spec_options)
    resolved = resolve(spec)
    if settings is not None and estimator != "none":
        inner = resolved.controller.controller
        resolved = replace(resolved, controller=EstimatingController(inner, resolved.plant,
                                                                      settings))
    row, trajectory, _ = resolved.execute()
    out = {"path": path, "speed": speed, "estimator": estimator, "internal_model": internal,
           "diverged": row["diverged"], "completed": row["completed"],
           "rms_cte": row["rms_cte"], "max_cte": row["max_cte"],
           "rms_speed_error": row["rms_speed_error"]}
    if estimator != "none":
        ex = trajectory.info_series("estimate_error_x")
        ey = trajectory.info_series("estimate_error_y")
        out.update(est_rms_position=_rms(np.hypot(ex, ey)),
                   est_rms_yaw_deg=math.degrees(_rms(trajectory.info_series(
                       "estimate_error_yaw"))),
                   est_rms_v_x=_rms(trajectory.info_series("estimate_error_v_x")),
                   est_rms_v_y=_rms(trajectory.info_series("estimate_error_v_y")),
                   rejected=int(np.nanmax(trajectory.info_series("estimate_rejected"))))
    return out


def table(files) -> None:
    """Per run: RMS CTE of each file (diverged runs marked ``*``), the estimate's RMS position
    error of each estimating file, then per file the mean RMS CTE, its mean difference to
    the first file over the runs both completed, and the divergences."""
    tables = []
    for file in files:
        with open(file, newline="") as handle:
            tables.append({(r["path"], float(r["speed"])): r for r in csv.DictReader(handle)})
    names = [Path(file).stem for file in files]
    width = max(10, *(len(n) + 1 for n in names))
    print(f"{'path':<9}{'speed':>6}" + "".join(f"{n:>{width}}" for n in names)
          + "   position error [m] (estimating files)")
    keys = sorted(set().union(*tables))
    for key in keys:
        cells, errors = [], []
        for rows in tables:
            row = rows.get(key)
            if row is None:
                cells.append(f"{'-':>{width}}")
                continue
            mark = "*" if row["diverged"] == "True" else " "
            cells.append(f"{float(row['rms_cte']):>{width - 1}.3f}{mark}")
            if row["estimator"] != "none":
                errors.append(f"{float(row['est_rms_position']):.3f}")
        print(f"{key[0]:<9}{key[1]:>6.1f}" + "".join(cells) + "   " + " ".join(errors))
    print("* diverged")
    for name, rows in zip(names, tables, strict=True):
        ok = [k for k in keys if k in rows and rows[k]["diverged"] != "True"]
        both = [k for k in ok if k in tables[0] and tables[0][k]["diverged"] != "True"]
        mean = np.mean([float(rows[k]["rms_cte"]) for k in ok]) if ok else math.nan
        delta = (np.mean([float(rows[k]["rms_cte"]) - float(tables[0][k]["rms_cte"])
                          for k in both]) if both else math.nan)
        diverged = sum(rows[k]["diverged"] == "True" for k in rows)
        print(f"{name}: mean RMS CTE {mean:.3f} m over {len(ok)} completed runs, "
              f"{delta:+.3f} m vs {names[0]} over {len(both)}, diverged {diverged}/{len(rows)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--estimator", default="ekf", choices=["none", "ekf"])
    parser.add_argument("--controller", default="curvature_feedback_inverse")
    parser.add_argument("--internal-model", default=None,
                        help="default: the controller's own on MuJoCo (enhanced_calibrated)")
    parser.add_argument("--mocap-rate", type=float, default=20.0,
                        help="[Hz] motion-capture pose updates (0: none, IMU and wheels only)")
    parser.add_argument("--odometry", default=None, metavar="METHOD",
                        help="feed the EKF LiDAR odometry of METHOD (e.g. 'svd_icp[metric=line]')")
    parser.add_argument("--arena-width", type=float, default=None, metavar="M",
                        help="walls M metres either side of the path (default 3 with --odometry)")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--table", nargs="+", default=None, metavar="CSV")
    args = parser.parse_args()
    if args.table:
        table(args.table)
        return
    if args.out is None:
        parser.error("--out is required unless --table is given")
    internal = args.internal_model or default_internal_model(args.controller, "mujoco")
    done = set()
    if args.out.exists():
        with open(args.out, newline="") as handle:
            done = {(r["path"], float(r["speed"])) for r in csv.DictReader(handle)}
    todo = [(p, v) for p in PATHS for v in SPEEDS if (p, v) not in done]
    options = {}
    if args.estimator != "none":
        options["mocap_rate"] = args.mocap_rate
    if args.odometry:
        options["odometry"] = args.odometry
    width = args.arena_width if args.arena_width is not None else (3.0 if args.odometry else None)
    if width is not None:
        options["arena_width"] = width
    bar = Progress(len(todo), f"estimator {args.estimator}", unit="run")
    for path, speed in todo:
        row = run_one(args.controller, path, speed, args.estimator, internal, **options)
        new = not args.out.exists()
        with open(args.out, "a", newline="") as handle:
            writer = csv.DictWriter(handle, FIELDS)
            if new:
                writer.writeheader()
            writer.writerow(row)
        bar.update(1)
    bar.close()


if __name__ == "__main__":
    main()
